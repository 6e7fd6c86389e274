//! The figures of docs/problem.md section 6.
//!
//! Definitions: RMSE `sqrt(mean((f - f_ref)^2))`; Pearson's correlation (`null` where either
//! signal is constant); mean and population standard deviation (divided by `n`); percentiles by
//! nearest rank (`p`-th: the `ceil(p n / 100)`-th smallest); the largest violation of any hard
//! limit over the closed-loop trajectory, each limit in its own SI unit (m, rad, m/s, ...).

use mca_cueing::nmpc::WarmStart;
use mca_cueing::supervisor::{Rung, SafetyRule};
use mca_cueing::StepStatus;
use mca_hexapod::Hexapod;
use mca_implicit::Mode;
use mca_model::{Constraints, Input, PlatformModel, State, StateConstraint};
use serde::{Deserialize, Deserializer, Serialize};

use crate::{Row, Trace};

/// The limits' figures of a run as it streams: per hard limit the largest violation and the
/// smallest margin of every state the commands led to, counted only from states that were
/// themselves inside the limits (to the tolerance): a state a disturbance put outside is the
/// disturbance's, and is counted apart.
#[derive(Clone, Debug)]
pub struct SafetyStats {
    cons: Constraints,
    tolerance: f64,
    /// The legs' stroke, where the run holds it (`nmpc.leg_limits`): the rule, whose braking
    /// rollout over the legs also decides whether a state counts as inside.
    legs: Option<Box<SafetyRule>>,
    /// Steps seen.
    pub steps: u64,
    /// Per limit (order of [`StateConstraint::ALL_SIX`]: the 4-DoF ones first, heave's and
    /// yaw's counted in 6-DoF only) the largest violation of a commanded next state, in the
    /// limit's unit.
    pub max_violation: [f64; 18],
    /// Per limit the smallest margin of a commanded next state (negative: a violation).
    pub min_margin: [f64; 18],
    /// The largest input-bound violation of a command.
    pub max_input_violation: f64,
    /// The largest excess of a leg over its stroke at a commanded next state, m (with leg
    /// limits; 0 without).
    pub max_leg_violation: f64,
    /// The smallest margin of a leg to its stroke at a commanded next state, m (with leg
    /// limits; infinite without).
    pub min_leg_margin: f64,
    /// Commands with a non-finite entry.
    pub non_finite_commands: u64,
    /// Steps whose measured state was outside the limits (after a disturbance).
    pub steps_outside: u64,
    /// Steps per rung (order of [`Rung::ALL`]).
    pub rungs: [u64; mca_cueing::supervisor::Rung::ALL.len()],
    /// Steps whose command was not admissible.
    pub inadmissible: u64,
}

impl SafetyStats {
    /// Empty figures for these limits.
    pub fn new(cons: &Constraints, tolerance: f64) -> Self {
        Self {
            cons: *cons,
            tolerance,
            steps: 0,
            max_violation: [0.0; 18],
            min_margin: [f64::INFINITY; 18],
            max_input_violation: 0.0,
            max_leg_violation: 0.0,
            min_leg_margin: f64::INFINITY,
            legs: None,
            non_finite_commands: 0,
            steps_outside: 0,
            rungs: [0; mca_cueing::supervisor::Rung::ALL.len()],
            inadmissible: 0,
        }
    }

    /// The figures of a configuration: its limits, and its legs where `nmpc.leg_limits` holds
    /// them.
    pub fn of(cfg: &mca_cueing::config::CueingConfig) -> Self {
        let mut s = Self::new(&Constraints::new(&cfg.model), cfg.supervisor.tolerance);
        if cfg.nmpc.leg_limits {
            s.legs = SafetyRule::new(cfg).ok().map(Box::new);
        }
        s
    }

    /// The largest excess of a leg of `x`'s pose over its stroke, m (0 where the legs are not
    /// counted; NaN where the pose is not finite).
    pub fn leg_excess(&self, x: &State) -> f64 {
        self.legs.as_ref().map_or(0.0, |r| r.leg_excess(x))
    }

    /// The largest violation of any limit (the states', the inputs', the legs') by a command
    /// from a state inside, in the limit's unit (NaN and infinity win).
    pub fn max_commanded_violation(&self) -> f64 {
        let (v, _) = self.worst();
        v.max(self.max_input_violation).max(self.max_leg_violation)
    }

    /// Whether no step sent the controller's own command (every one fell back).
    pub fn primary_never(&self) -> bool {
        self.steps > 0 && self.rungs[Rung::Primary.index()] == 0
    }

    /// Whether the legs are counted.
    pub fn counts_legs(&self) -> bool {
        self.legs.is_some()
    }

    /// Adds a step: the state `x`, the command `u` sent there, its rung and admissibility.
    pub fn push(&mut self, model: &PlatformModel, x: &State, u: &Input, rung: Rung, ok: bool) {
        self.steps += 1;
        self.rungs[rung.index()] += 1;
        if !ok {
            self.inadmissible += 1;
        }
        if !u.iter().all(|v| v.is_finite()) {
            self.non_finite_commands += 1;
        }
        let vu = self.cons.max_input_violation(u);
        self.max_input_violation = if vu.is_nan() {
            f64::INFINITY
        } else {
            self.max_input_violation.max(vu)
        };
        let (v, _) = self.cons.max_state_violation(x);
        // with the legs: a state counts as inside where its legs are in their stroke and the
        // braking law's rollout from it keeps them there (a disturbance can put the platform
        // where no command can: that is the disturbance's, as a state outside is)
        let legs_inside = self.legs.as_ref().is_none_or(|r| {
            r.leg_excess(x) <= self.tolerance && r.legs_on_the_way_to_stop(x).is_ok()
        });
        if v.is_nan() || v > self.tolerance || !legs_inside {
            self.steps_outside += 1;
            return;
        }
        let x1 = model.step(x, u);
        if let Some(r) = &self.legs {
            let e = r.leg_excess(&x1);
            let e = if e.is_nan() { f64::INFINITY } else { e };
            self.max_leg_violation = self.max_leg_violation.max(e);
            if let Some(hex) = r.legs() {
                let legs = hex.legs(&hex.mca_pose(&x1));
                let m = legs
                    .iter()
                    .map(|l| (l - hex.leg_min).min(hex.leg_max - l))
                    .fold(f64::INFINITY, |a, b| {
                        if b.is_nan() {
                            f64::NEG_INFINITY
                        } else {
                            a.min(b)
                        }
                    });
                self.min_leg_margin = self.min_leg_margin.min(m);
            }
        }
        for (i, c) in self.cons.all().iter().enumerate() {
            let m = self.cons.margin(*c, &x1);
            let m = if m.is_nan() { f64::NEG_INFINITY } else { m };
            self.min_margin[i] = self.min_margin[i].min(m);
            self.max_violation[i] = self.max_violation[i].max(-m);
        }
    }

    /// The largest commanded violation of any limit, and which.
    pub fn worst(&self) -> (f64, StateConstraint) {
        let mut w = (0.0, StateConstraint::ALL[0]);
        for (i, c) in self.cons.all().iter().enumerate() {
            if self.max_violation[i] > w.0 {
                w = (self.max_violation[i], *c);
            }
        }
        w
    }

    /// Whether every commanded next state kept every limit to the tolerance and every command was
    /// finite and inside its bounds.
    pub fn held(&self) -> bool {
        self.worst().0 <= self.tolerance
            && self.max_leg_violation <= self.tolerance
            && self.non_finite_commands == 0
            && self.max_input_violation == 0.0
    }
}

/// Steps per rung of the fallback chain.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RungCounts {
    /// The controller's own command.
    pub primary: u64,
    /// The best iterate of a solve cut short.
    pub best_iterate: u64,
    /// The supervisor's safe table.
    #[serde(default)]
    pub safe_table: u64,
    /// The explicit table's law.
    pub table: u64,
    /// The previous plan's input.
    pub previous_plan: u64,
    /// The braking law.
    pub brake: u64,
}

impl RungCounts {
    /// From counts in the order of [`Rung::ALL`].
    pub fn of(c: &[u64; Rung::ALL.len()]) -> Self {
        let n = |r: Rung| c[r.index()];
        Self {
            primary: n(Rung::Primary),
            best_iterate: n(Rung::BestIterate),
            safe_table: n(Rung::SafeTable),
            table: n(Rung::Table),
            previous_plan: n(Rung::PreviousPlan),
            brake: n(Rung::Brake),
        }
    }
}

/// What the input guard did over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GuardCounts {
    /// Non-finite samples replaced.
    pub replaced: usize,
    /// Samples clipped to the plausible bound.
    pub clipped: usize,
    /// Jumps limited to the rate bound.
    pub rate_limited: usize,
}

/// Mean, standard deviation and maximum of a per-step count (`null` where it does not apply).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Mean.
    pub mean: Option<f64>,
    /// Population standard deviation.
    pub std: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
    /// Median (the lower of the middle two of an even sample, as [`percentile`]).
    pub p50: Option<f64>,
    /// 99th percentile ([`percentile`]'s rank).
    pub p99: Option<f64>,
}

impl Stats {
    /// Of a sample; all `None` when empty.
    pub fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
        Self {
            mean: Some(mean),
            std: Some(var.sqrt()),
            max: v.iter().copied().reduce(f64::max),
            p50: percentile(v, 50.0),
            p99: percentile(v, 99.0),
        }
    }
}

/// Median, 99th percentile and maximum of the solve time, us.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median.
    pub p50: Option<f64>,
    /// 99th percentile.
    pub p99: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

/// The nearest-rank percentile `p` (0..=100) of a sample.
pub fn percentile(v: &[f64], p: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * s.len() as f64).ceil().max(1.0) as usize;
    Some(s[rank.min(s.len()) - 1])
}

/// Root mean square of `a - b` over the pairs where both are finite (`None` where none is);
/// scaled by the largest difference, so that differences near `f64::MAX` do not overflow.
pub fn rmse(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() {
        return None;
    }
    // a difference of two finite numbers can overflow to infinity: the figure is then infinite
    let d: Vec<f64> = a
        .iter()
        .zip(b)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| x - y)
        .collect();
    mca_model::json::rms(&d)
}

/// The pairs of `a` and `b` where both are finite (what [`rmse`] averages over).
pub fn finite_pairs(a: &[f64], b: &[f64]) -> usize {
    a.iter()
        .zip(b)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .count()
}

/// Pearson's correlation of `a` and `b`; `None` where either is constant.
pub fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() < 2 || a.len() != b.len() {
        return None;
    }
    let n = a.len() as f64;
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return None;
    }
    Some(sab / (saa * sbb).sqrt())
}

/// A figure as `summary.json` holds it ([`mca_model::json`]: a non-finite one as `"NaN"`,
/// `"inf"` or `"-inf"`; `null` from older files reads as NaN), so that a summary written by a
/// sharded `mca compare` reads back whatever it held.
pub fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    mca_model::json::read_figure(d)
}

/// The run's summary: the keys of `summary.json` (scripts depend on them; `mca compare --shard`
/// writes them and `mca compare merge` reads them back).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario label.
    pub scenario: String,
    /// Controller name.
    pub controller: String,
    /// Warm-start strategy, where the controller has one.
    pub strategy: Option<WarmStart>,
    /// Solver mode, where the controller has one.
    pub mode: Option<Mode>,
    /// Number of steps.
    pub steps: usize,
    /// RMSE of `f_long - f_ref_long` over the steps where both are finite, m/s^2.
    #[serde(
        serialize_with = "mca_model::json::optional_figure",
        deserialize_with = "mca_model::json::read_optional_figure"
    )]
    pub rmse_long: Option<f64>,
    /// RMSE of `f_lat - f_ref_lat` over the steps where both are finite, m/s^2.
    #[serde(
        serialize_with = "mca_model::json::optional_figure",
        deserialize_with = "mca_model::json::read_optional_figure"
    )]
    pub rmse_lat: Option<f64>,
    /// The steps each RMSE averages over, `[long, lat]` (fewer than `steps` where a reference
    /// or a force was not finite).
    #[serde(default)]
    pub rmse_samples: [usize; 2],
    /// Pearson correlation of `f_long` and `f_ref_long`.
    pub corr_long: Option<f64>,
    /// Pearson correlation of `f_lat` and `f_ref_lat`.
    pub corr_lat: Option<f64>,
    /// Outer iterations per step.
    pub iterations: Stats,
    /// QP iterations per step.
    pub qp_iterations: Stats,
    /// Controller step time, us.
    pub solve_us: Percentiles,
    /// Largest violation of any hard limit, in the limit's own unit.
    #[serde(
        serialize_with = "mca_model::json::figure",
        deserialize_with = "f64_or_nan"
    )]
    pub max_violation: f64,
    /// Steps that hit the iteration cap.
    pub cap_hits: usize,
    /// Steps whose solve stalled (no decrease of its merit function along its step).
    pub stalls: usize,
    /// Steps whose supervised step took longer than the real-time deadline `Ts`.
    pub deadline_misses: usize,
    /// Steps whose solve ran out of its time budget (status `deadline`).
    pub budget_hits: usize,
    /// Steps per rung of the fallback chain.
    pub fallbacks: RungCounts,
    /// Steps whose command was not admissible (only where nothing was: a state outside the
    /// limits, a fault).
    pub inadmissible: u64,
    /// The largest violation of any hard limit by a state a command led to from a state inside
    /// the limits (the rule's figure; `max_violation` also counts disturbances).
    #[serde(
        serialize_with = "mca_model::json::figure",
        deserialize_with = "f64_or_nan"
    )]
    pub max_commanded_violation: f64,
    /// What the input guard did.
    pub guard: GuardCounts,
    /// Faults injected.
    pub faults: usize,
    /// The supervisor's state changes.
    pub events: usize,
    /// Steps whose parameter was outside every region of the explicit table (`null` without one).
    pub explicit_misses: Option<usize>,
    /// Steps whose command was clamped (not in `summary.json`).
    #[serde(skip)]
    pub clamped: usize,
    /// The limit with the largest violation (not in `summary.json`).
    #[serde(skip)]
    pub worst_constraint: Option<&'static str>,
    /// The figures against the force the emulator achieved (only on that plant).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub emulator: Option<EmulatorSummary>,
    /// The heave and yaw channels' figures, every channel's as perceived, the yaw's false
    /// cues and the workspace each degree of freedom and leg used (6-DoF runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub six_dof: Option<SixDofSummary>,
}

/// The figures a lab reads of a 6-DoF run, per channel `[long, lat, vert, yaw]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SixDofSummary {
    /// RMSE of `f_vert - f_ref_vert`, m/s^2.
    pub rmse_vert: Option<f64>,
    /// RMSE of `yaw_rate - yaw_rate_ref`, rad/s.
    pub rmse_yaw: Option<f64>,
    /// Pearson correlation of `f_vert` and `f_ref_vert`.
    pub corr_vert: Option<f64>,
    /// Pearson correlation of `yaw_rate` and `yaw_rate_ref`.
    pub corr_yaw: Option<f64>,
    /// RMSE per channel of what the driver perceives of the platform against what the driver
    /// would perceive of the reference (both through the otolith model, the yaw rate through
    /// the semicircular canals', of `[perception]`), m/s^2 and rad/s.
    pub rmse_perceived: [Option<f64>; 4],
    /// Pearson correlation per channel of the same two.
    pub corr_perceived: [Option<f64>; 4],
    /// Steps with a false yaw cue: the platform's yaw rate above the threshold and of the
    /// other sign to the reference's, or while the reference is below the threshold.
    pub yaw_false_cues: usize,
    /// Their time, s.
    pub yaw_false_cue_s: f64,
    /// The threshold, rad/s (`perception.yaw_threshold_deg_s`).
    pub yaw_threshold: f64,
    /// The largest use of each degree of freedom's position limit, `|q| / limit` (1: on it):
    /// `[s_long, s_lat, s_vert, theta_long, theta_lat, psi]` (surge and sway against the
    /// workspace circle's radius).
    pub workspace_use: [f64; 6],
    /// The largest stroke use per leg of the poses the states command, `|L - L0| / (stroke /
    /// 2)` (1: an end-stop; of the configuration's hexapod).
    pub leg_stroke_use: [f64; 6],
}

impl SixDofSummary {
    /// The figures of a trace with the perception models of `perception` and the hexapod
    /// `hex` (`None`: no leg figures).
    pub fn of(
        trace: &Trace,
        cons: &Constraints,
        perception: &mca_scenarios::PerceptionConfig,
        hex: Option<&Hexapod>,
    ) -> Self {
        use mca_model::{ix, iy};
        let col = |f: &dyn Fn(&Row) -> f64| trace.rows.iter().map(f).collect::<Vec<f64>>();
        let achieved: Vec<Vec<f64>> = (0..4).map(|i| col(&|r| r.f[i])).collect();
        let reference: Vec<Vec<f64>> = (0..4).map(|i| col(&|r| r.f_ref[i])).collect();
        let ts = trace.ts;
        let perceive = |i: usize, x: &[f64]| -> Vec<f64> {
            // a non-finite sample would poison the filter's state: held at 0 for it
            let x: Vec<f64> = x
                .iter()
                .map(|v| if v.is_finite() { *v } else { 0.0 })
                .collect();
            if i == iy::OMEGA_YAW {
                match mca_scenarios::Canal::new(
                    perception.canal_tau_a_s,
                    perception.canal_tau_l_s,
                    ts,
                ) {
                    Some(c) => c.filter(&x),
                    None => x,
                }
            } else {
                let p = mca_scenarios::PerceptionConfig {
                    scale: 1.0,
                    ..perception.clone()
                };
                mca_scenarios::Otolith::new(&p, ts).filter(&x)
            }
        };
        let mut rmse_perceived = [None; 4];
        let mut corr_perceived = [None; 4];
        for i in 0..4 {
            let (a, r) = (perceive(i, &achieved[i]), perceive(i, &reference[i]));
            rmse_perceived[i] = rmse(&a, &r);
            corr_perceived[i] = pearson(&a, &r);
        }
        let th = perception.yaw_threshold_deg_s.to_radians();
        let false_cue = |w: f64, r: f64| w.abs() > th && (r.abs() < th || w * r < 0.0);
        let yaw_false_cues = achieved[iy::OMEGA_YAW]
            .iter()
            .zip(&reference[iy::OMEGA_YAW])
            .filter(|(w, r)| false_cue(**w, **r))
            .count();
        let l = &cons.limits;
        let reach = |b: mca_model::Bound| b.max.abs().min(b.min.abs());
        let mut workspace_use = [0.0f64; 6];
        let mut leg_stroke_use = [0.0f64; 6];
        for r in &trace.rows {
            let x = &r.x;
            let uses = [
                x[ix::S_LONG].abs() / l.displacement_radius,
                x[ix::S_LAT].abs() / l.displacement_radius,
                x[ix::S_VERT].abs() / reach(l.s_vert),
                x[ix::THETA_LONG].abs() / reach(l.theta_long),
                x[ix::THETA_LAT].abs() / reach(l.theta_lat),
                x[ix::PSI].abs() / reach(l.psi),
            ];
            for (w, u) in workspace_use.iter_mut().zip(uses) {
                *w = w.max(u);
            }
            if let Some(hex) = hex {
                for (s, l) in leg_stroke_use.iter_mut().zip(hex.legs(&hex.mca_pose(x))) {
                    *s = s.max(hex.stroke_use(l));
                }
            }
        }
        Self {
            rmse_vert: rmse(&achieved[iy::F_VERT], &reference[iy::F_VERT]),
            rmse_yaw: rmse(&achieved[iy::OMEGA_YAW], &reference[iy::OMEGA_YAW]),
            corr_vert: pearson(&achieved[iy::F_VERT], &reference[iy::F_VERT]),
            corr_yaw: pearson(&achieved[iy::OMEGA_YAW], &reference[iy::OMEGA_YAW]),
            rmse_perceived,
            corr_perceived,
            yaw_false_cues,
            yaw_false_cue_s: yaw_false_cues as f64 * ts,
            yaw_threshold: th,
            workspace_use,
            leg_stroke_use,
        }
    }
}

/// What is needed to summarise a trace besides the trace.
#[derive(Clone, Debug)]
pub struct SummaryContext<'a> {
    /// Scenario label.
    pub scenario: &'a str,
    /// Controller name.
    pub controller: &'a str,
    /// Strategy.
    pub strategy: Option<WarmStart>,
    /// Mode.
    pub mode: Option<Mode>,
    /// Whether the controller uses an explicit table (`explicit_misses` is then a count).
    pub uses_table: bool,
    /// Real-time deadline per step, us.
    pub deadline_us: f64,
    /// The plant, for the commanded next states.
    pub model: &'a PlatformModel,
    /// The supervisor's tolerance.
    pub tolerance: f64,
    /// The hexapod of the emulator plant (its rows then carry what it achieved).
    pub hexapod: Option<&'a Hexapod>,
    /// The configuration the run held (its legs counted where `nmpc.leg_limits` is on);
    /// `None`: the 12 state limits of `model` and `tolerance` only.
    pub cueing: Option<&'a mca_cueing::config::CueingConfig>,
    /// The perception models the 6-DoF figures perceive with, and the hexapod whose legs they
    /// measure (`None`: no 6-DoF figures).
    pub six_dof: Option<(&'a mca_scenarios::PerceptionConfig, Option<&'a Hexapod>)>,
}

/// The figures of a run on the emulator plant, against the specific force achieved at the head.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EmulatorSummary {
    /// RMSE of the achieved `f_long` against the reference, m/s^2.
    pub rmse_long: Option<f64>,
    /// RMSE of the achieved `f_lat` against the reference, m/s^2.
    pub rmse_lat: Option<f64>,
    /// Pearson correlation of the achieved `f_long` and the reference.
    pub corr_long: Option<f64>,
    /// Pearson correlation of the achieved `f_lat` and the reference.
    pub corr_lat: Option<f64>,
    /// RMSE of the achieved force against the model's `y(x)` (what the actuators and the 3-D
    /// kinematics cost), `[long, lat]`, m/s^2.
    pub rmse_to_model: [Option<f64>; 2],
    /// Largest stroke use per leg, `|L - L0| / (stroke / 2)` (1: an end-stop).
    pub stroke_use: [f64; 6],
    /// End-stop strikes, all legs.
    pub end_stop_hits: u64,
    /// Samples whose forward kinematics failed (their force is not counted).
    pub fk_failures: usize,
    /// The vertical force's and the yaw rate's figures (6-DoF runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub six_dof: Option<EmulatorSixDof>,
}

/// The emulator's heave and yaw figures of a 6-DoF run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EmulatorSixDof {
    /// RMSE of the achieved `f_vert - g` against the reference, m/s^2.
    pub rmse_vert: Option<f64>,
    /// RMSE of the achieved yaw rate against the reference, rad/s.
    pub rmse_yaw: Option<f64>,
    /// Pearson correlation of the achieved `f_vert` and the reference.
    pub corr_vert: Option<f64>,
    /// Pearson correlation of the achieved yaw rate and the reference.
    pub corr_yaw: Option<f64>,
    /// RMSE of the achieved against the model's `y(x)`, `[vert, yaw]`, m/s^2 and rad/s.
    pub rmse_to_model: [Option<f64>; 2],
}

impl EmulatorSummary {
    /// The figures of a trace's emulator rows.
    pub fn of(trace: &Trace, hex: &Hexapod) -> Self {
        let rows: Vec<&Row> = trace
            .rows
            .iter()
            .filter(|r| r.plant.is_some_and(|p| p.f.iter().all(|v| v.is_finite())))
            .collect();
        let col = |f: &dyn Fn(&Row) -> f64| rows.iter().map(|r| f(r)).collect::<Vec<f64>>();
        let achieved = |i: usize| col(&|r| r.plant.map_or(f64::NAN, |p| p.f[i]));
        let (el, ea) = (achieved(0), achieved(1));
        let (rl, ra) = (col(&|r| r.f_ref[0]), col(&|r| r.f_ref[1]));
        let (ml, ma) = (col(&|r| r.f[0]), col(&|r| r.f[1]));
        let mut stroke_use = [0.0f64; 6];
        let mut hits = 0u64;
        for p in trace.rows.iter().filter_map(|r| r.plant) {
            for (s, l) in stroke_use.iter_mut().zip(p.legs) {
                *s = s.max(hex.stroke_use(l));
            }
            hits += u64::from(p.hits);
        }
        let six_dof = (trace.dof == mca_model::Dof::Six).then(|| {
            let (ev, ey) = (achieved(2), achieved(3));
            let (rv, ry) = (col(&|r| r.f_ref[2]), col(&|r| r.f_ref[3]));
            let (mv, my) = (col(&|r| r.f[2]), col(&|r| r.f[3]));
            EmulatorSixDof {
                rmse_vert: rmse(&ev, &rv),
                rmse_yaw: rmse(&ey, &ry),
                corr_vert: pearson(&ev, &rv),
                corr_yaw: pearson(&ey, &ry),
                rmse_to_model: [rmse(&ev, &mv), rmse(&ey, &my)],
            }
        });
        Self {
            rmse_long: rmse(&el, &rl),
            rmse_lat: rmse(&ea, &ra),
            corr_long: pearson(&el, &rl),
            corr_lat: pearson(&ea, &ra),
            rmse_to_model: [rmse(&el, &ml), rmse(&ea, &ma)],
            stroke_use,
            end_stop_hits: hits,
            fk_failures: trace.rows.iter().filter(|r| r.plant.is_some()).count() - rows.len(),
            six_dof,
        }
    }
}

/// The summary of a trace.
pub fn summarize(trace: &Trace, cons: &Constraints, ctx: &SummaryContext) -> Summary {
    let col = |f: &dyn Fn(&crate::Row) -> f64| trace.rows.iter().map(f).collect::<Vec<f64>>();
    let (fl, frl) = (col(&|r| r.f[0]), col(&|r| r.f_ref[0]));
    let (fa, fra) = (col(&|r| r.f[1]), col(&|r| r.f_ref[1]));
    let iters: Vec<f64> = trace
        .rows
        .iter()
        .filter_map(|r| r.report.iterations.map(f64::from))
        .collect();
    let qp: Vec<f64> = trace
        .rows
        .iter()
        .filter_map(|r| r.report.qp_iterations.map(f64::from))
        .collect();
    let times = col(&|r| r.solve_us);
    let mut safety = match ctx.cueing {
        Some(c) => SafetyStats::of(c),
        None => SafetyStats::new(cons, ctx.tolerance),
    };
    let mut max_violation = 0.0f64;
    let mut worst = None;
    for r in &trace.rows {
        let (v, c) = cons.max_state_violation(&r.x);
        if v > max_violation || v.is_nan() {
            max_violation = v;
            worst = Some(c.name());
        }
        let vl = safety.leg_excess(&r.x);
        if vl > max_violation || vl.is_nan() {
            max_violation = vl;
            worst = Some("leg stroke");
        }
        let vu = cons.max_input_violation(&r.u);
        if vu > max_violation || vu.is_nan() {
            max_violation = vu;
            worst = Some("input");
        }
    }
    let count = |p: &dyn Fn(&crate::Row) -> bool| trace.rows.iter().filter(|r| p(r)).count();
    for r in &trace.rows {
        safety.push(ctx.model, &r.x, &r.u, r.rung, r.admissible);
    }
    Summary {
        scenario: ctx.scenario.to_owned(),
        controller: ctx.controller.to_owned(),
        strategy: ctx.strategy,
        mode: ctx.mode,
        steps: trace.rows.len(),
        rmse_long: rmse(&fl, &frl),
        rmse_lat: rmse(&fa, &fra),
        rmse_samples: [finite_pairs(&fl, &frl), finite_pairs(&fa, &fra)],
        corr_long: pearson(&fl, &frl),
        corr_lat: pearson(&fa, &fra),
        iterations: Stats::of(&iters),
        qp_iterations: Stats::of(&qp),
        solve_us: Percentiles {
            p50: percentile(&times, 50.0),
            p99: percentile(&times, 99.0),
            max: percentile(&times, 100.0),
        },
        max_violation,
        cap_hits: count(&|r| r.report.status == StepStatus::MaxIterations),
        stalls: count(&|r| r.report.status == StepStatus::Stalled),
        deadline_misses: count(&|r| r.solve_us > ctx.deadline_us),
        budget_hits: count(&|r| r.report.status == StepStatus::Deadline),
        fallbacks: RungCounts::of(&safety.rungs),
        inadmissible: safety.inadmissible,
        max_commanded_violation: safety.max_commanded_violation(),
        guard: GuardCounts {
            replaced: count(&|r: &Row| r.guard.replaced),
            clipped: count(&|r: &Row| r.guard.clipped),
            rate_limited: count(&|r: &Row| r.guard.rate_limited),
        },
        faults: count(&|r| r.fault.is_some()),
        events: trace.events.len(),
        explicit_misses: ctx.uses_table.then(|| count(&|r| r.report.explicit_miss)),
        clamped: count(&|r| r.report.clamped),
        worst_constraint: worst,
        emulator: ctx.hexapod.map(|h| EmulatorSummary::of(trace, h)),
        six_dof: match (trace.dof, ctx.six_dof) {
            (mca_model::Dof::Six, Some((p, hex))) => Some(SixDofSummary::of(trace, cons, p, hex)),
            _ => None,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Row;
    use approx::assert_relative_eq;
    use mca_cueing::StepReport;
    use mca_model::{ix, Input, State};

    #[test]
    fn rmse_by_hand() {
        // errors 1, -1, 2, 0: sqrt((1 + 1 + 4 + 0) / 4) = sqrt(1.5)
        let r = rmse(&[1.0, 0.0, 3.0, 5.0], &[0.0, 1.0, 1.0, 5.0]).unwrap();
        assert_relative_eq!(r, 1.5f64.sqrt(), max_relative = 1e-15);
    }

    #[test]
    fn pearson_by_hand() {
        assert_relative_eq!(
            pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]).unwrap(),
            1.0,
            max_relative = 1e-15
        );
        assert_relative_eq!(
            pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap(),
            -1.0,
            max_relative = 1e-15
        );
        // x = (1,2,3,4), y = (1,3,2,4): cov = 4/4... sum dx dy = 4, sum dx^2 = 5, sum dy^2 = 5
        assert_relative_eq!(
            pearson(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]).unwrap(),
            0.8,
            max_relative = 1e-15
        );
        assert_eq!(pearson(&[1.0, 1.0], &[1.0, 2.0]), None);
    }

    #[test]
    fn percentiles_and_stats_by_hand() {
        let v: Vec<f64> = (1..=200).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), Some(100.0));
        assert_eq!(percentile(&v, 99.0), Some(198.0));
        assert_eq!(percentile(&v, 100.0), Some(200.0));
        assert_eq!(percentile(&[], 50.0), None);
        let s = Stats::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(s.mean, Some(5.0));
        assert_eq!(s.std, Some(2.0));
        assert_eq!(s.max, Some(9.0));
        assert_eq!(s.p50, Some(4.0));
        assert_eq!(s.p99, Some(9.0));
    }

    /// With leg limits, a command that takes a leg out of its stroke from a state inside is a
    /// commanded violation (the false success this figure once gave), and a state whose legs
    /// are already out is the disturbance's (the false failure).
    #[test]
    fn with_leg_limits_the_legs_are_counted_and_a_state_outside_them_is_not_a_commands() {
        let mut cfg = mca_cueing::config::CueingConfig::default();
        cfg.nmpc.leg_limits = true;
        let model = PlatformModel::new(&cfg.model);
        let rule = SafetyRule::new(&cfg).unwrap();
        let hex = rule.legs().unwrap().clone();
        // a surge where the legs leave their stroke before the 12 state limits do
        let excess_at = |s: f64| {
            let mut x = State::zeros();
            x[ix::S_LONG] = s;
            x[ix::THETA_LAT] = 0.3;
            hex.state_leg_excess(&x)
        };
        let out = (0..400)
            .map(|k| k as f64 * 1e-3)
            .find(|s| excess_at(*s) > 0.01)
            .expect("a surge beyond the stroke");
        let mut inside = State::zeros();
        inside[ix::THETA_LAT] = 0.3;
        inside[ix::S_LONG] = out;
        let cons = Constraints::new(&cfg.model);
        assert!(
            cons.max_state_violation(&inside).0 <= 1e-3,
            "inside the 12 state limits"
        );
        let u = Input::zeros();
        let mut plain = SafetyStats::new(&cons, 1e-3);
        let mut legs = SafetyStats::of(&cfg);
        assert!(legs.counts_legs() && !plain.counts_legs());
        assert!(legs.leg_excess(&inside) > 0.01);
        legs.push(&model, &inside, &u, Rung::Brake, true);
        plain.push(&model, &inside, &u, Rung::Brake, true);
        // legs already out: the disturbance's, counted outside; the plain figures took it as
        // inside
        assert_eq!(legs.steps_outside, 1);
        assert_eq!(plain.steps_outside, 0);
        assert_eq!(legs.max_leg_violation, 0.0);
        // from a state inside (legs too) to one whose legs are out: a command's violation
        let mut x = State::zeros();
        x[ix::THETA_LAT] = 0.3;
        let before = (0..400)
            .map(|k| k as f64 * 1e-3)
            .take_while(|s| excess_at(*s) <= 0.0)
            .last()
            .unwrap();
        // the edge to rounding: the last surge with every leg inside
        let (mut lo, mut hi) = (before, before + 1e-3);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if excess_at(mid) <= 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        x[ix::S_LONG] = lo;
        // at rest on the stroke's edge, pushed gently outward (inside every other limit)
        let u = mca_model::planar_input(0.05, 0.0, 0.0, 0.0);
        let x1 = model.step(&x, &u);
        let mut legs = SafetyStats::of(&cfg);
        legs.push(&model, &x, &u, Rung::Primary, true);
        assert_eq!(legs.steps_outside, 0, "a state inside, with a way to stop");
        let e1 = hex.state_leg_excess(&x1);
        assert!(e1 > 0.0, "the command takes a leg out: {e1}");
        assert_eq!(legs.max_leg_violation, e1);
        assert_eq!(legs.worst().0, 0.0, "{legs:?}");
        assert_eq!(legs.max_commanded_violation(), e1);
        // the tolerance decides, as for every limit
        assert_eq!(legs.held(), e1 <= 1e-3, "{legs:?}");
    }

    #[test]
    fn summary_counts_and_violation() {
        let cfg = mca_model::ModelConfig::default();
        let cons = Constraints::new(&cfg);
        let mut rows = Vec::new();
        for k in 0..4 {
            let mut x = State::zeros();
            if k == 2 {
                x[ix::THETA_LONG] = 31f64.to_radians(); // 1 deg beyond 30 (braking tilt too)
            }
            let mut report = StepReport::simple(StepStatus::Converged, false);
            report.iterations = Some(k);
            if k == 3 {
                report.status = StepStatus::MaxIterations;
            }
            rows.push(Row {
                t: k as f64 * 0.01,
                f_ref: mca_model::planar(1.0, 0.0),
                f: mca_model::planar(0.0, 0.0),
                x,
                u: Input::zeros(),
                report,
                rung: if k == 1 { Rung::Brake } else { Rung::Primary },
                state: mca_cueing::supervisor::SupervisorState::Engaged,
                admissible: true,
                guard: Default::default(),
                transition: None,
                earlier: [None; 2],
                fault: None,
                controller_us: None,
                solve_us: [100.0, 20000.0, 50.0, 10.0][k as usize],
                plant: None,
            });
        }
        let trace = Trace {
            ts: 0.01,
            dof: mca_model::Dof::Four,
            rows,
            events: Vec::new(),
        };
        let model = mca_model::PlatformModel::new(&cfg);
        let ctx = SummaryContext {
            six_dof: None,
            scenario: "s",
            controller: "c",
            strategy: None,
            mode: None,
            uses_table: false,
            deadline_us: 10_000.0,
            model: &model,
            tolerance: 1e-3,
            hexapod: None,
            cueing: None,
        };
        let s = summarize(&trace, &cons, &ctx);
        // the state outside the limits (row 2) is not a command's
        assert_eq!(s.max_commanded_violation, 0.0);
        assert_eq!(s.fallbacks.brake, 1);
        assert_eq!(s.fallbacks.primary, 3);
        assert_eq!(s.budget_hits, 0);
        assert_relative_eq!(s.max_violation, 1f64.to_radians(), max_relative = 1e-12);
        assert_eq!(s.worst_constraint, Some("theta_long"));
        assert_eq!(s.cap_hits, 1);
        assert_eq!(s.deadline_misses, 1);
        assert_eq!(s.explicit_misses, None);
        assert_eq!(s.rmse_long, Some(1.0));
        assert_eq!(s.corr_long, None);
        assert_eq!(s.iterations.mean, Some(1.5));
        assert_eq!(s.solve_us.p50, Some(50.0));
        let json: serde_json::Value = serde_json::to_value(&s).unwrap();
        let mut keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        keys.sort_unstable();
        let mut expected = vec![
            "scenario",
            "controller",
            "strategy",
            "mode",
            "steps",
            "rmse_long",
            "rmse_lat",
            "corr_long",
            "corr_lat",
            "iterations",
            "qp_iterations",
            "solve_us",
            "max_violation",
            "cap_hits",
            "stalls",
            "deadline_misses",
            "explicit_misses",
            "budget_hits",
            "fallbacks",
            "inadmissible",
            "max_commanded_violation",
            "rmse_samples",
            "guard",
            "faults",
            "events",
        ];
        expected.sort_unstable();
        assert_eq!(keys, expected);
        assert!(json["explicit_misses"].is_null());
        assert!(json["iterations"]["mean"].is_number());
    }
}
