//! The soak: random faults of every kind on random references, on a virtual clock (the loop runs
//! as fast as it can; time is the step count times `Ts`).
//!
//! The reference is a chain of segments of 5-60 s, each drawn per channel from: a sine
//! (0-3 m/s^2, 0.05-2 Hz), a step (+-3 m/s^2), a low-passed random walk (up to about 4 m/s^2),
//! the paper's multi-event shape scaled by 0.5-4, and silence. Faults arrive as a Poisson
//! process (on average one every `fault_every_s`), each of a kind drawn uniformly: `nan`,
//! `spike` (a value of magnitude 1 to 1e30 m/s^2, either sign), `stall` (0.05-1 s),
//! `solver-slow` (0.05-2 s), `state-jump` (+-0.05 m of surge; in 6-DoF of heave and rad of yaw
//! too). In 6-DoF the vertical force and the yaw rate get segments of their own (the yaw rate's
//! a tenth of the others' in rad/s). Nothing is recorded per step; the figures stream into
//! [`SafetyStats`].

use mca_config::Config;
use mca_cueing::supervisor::{Request, Supervisor, SupervisorState};
use mca_cueing::Controller;
use mca_model::{Output, PlatformModel, State};
use mca_scenarios::Reference;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::faults::{Fault, FaultKind, Faults};
use crate::metrics::{percentile, SafetyStats};
use crate::{ClosedLoop, Setup};
use mca_cueing::SupervisedController;

/// What a soak runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoakSettings {
    /// Simulated time, s.
    pub duration_s: f64,
    /// Seed of the references and faults.
    pub seed: u64,
    /// Mean time between faults, s.
    pub fault_every_s: f64,
}

/// What a soak found.
#[derive(Clone, Debug)]
pub struct SoakReport {
    /// The limits' figures.
    pub safety: SafetyStats,
    /// Faults injected per kind (order of [`crate::faults::FAULT_KINDS`]).
    pub faults: [u64; 5],
    /// The supervisor's state changes.
    pub transitions: u64,
    /// Resets of a latched fault (by the soak, as an operator would, once at rest).
    pub resets: u64,
    /// Steps per supervisor state (idle, engaging, engaged, washing-out, parked, fault).
    pub states: [u64; 6],
    /// Step time percentiles, us: p50, p99, max.
    pub step_us: [f64; 3],
    /// Wall-clock time of the whole soak, s.
    pub wall_s: f64,
    /// Per rung (order of [`mca_cueing::supervisor::Rung::ALL`]), the RMSE of the felt
    /// longitudinal and lateral force against the reference over the engaged steps it sent
    /// whose sample no fault and no guard changed, m/s^2 (`None` where it sent none): how much
    /// cue each rung keeps.
    pub rung_rmse: [Option<f64>; mca_cueing::supervisor::Rung::ALL.len()],
    /// Steps per rung while the controller drives (engaging or engaged): the others are the
    /// braking law's by the supervisor's state (washing out, parked, fault).
    pub driving_rungs: [u64; mca_cueing::supervisor::Rung::ALL.len()],
}

fn state_index(s: SupervisorState) -> usize {
    match s {
        SupervisorState::Idle => 0,
        SupervisorState::Engaging => 1,
        SupervisorState::Engaged => 2,
        SupervisorState::WashingOut => 3,
        SupervisorState::Parked => 4,
        SupervisorState::Fault => 5,
    }
}

/// The random reference of a soak, `ts` apart, on the first `channels` of [`Output`] (2: the
/// paper's; 4 in 6-DoF, the yaw rate's segments a tenth of the others' in rad/s, up to about
/// 0.4 rad/s).
pub fn random_reference(rng: &mut StdRng, duration_s: f64, ts: f64, channels: usize) -> Reference {
    let n = (duration_s / ts).floor() as usize + 1;
    let mut samples = vec![Output::zeros(); n];
    let mut k = 0;
    while k < n {
        let len = ((rng.random_range(5.0..60.0) / ts) as usize).max(1);
        let end = (k + len).min(n);
        for ch in 0..channels.min(4) {
            let unit = if ch == mca_model::iy::OMEGA_YAW {
                0.1
            } else {
                1.0
            };
            let kind = rng.random_range(0..5);
            let a = rng.random_range(-3.0..3.0);
            let f = rng.random_range(0.05..2.0);
            let scale = rng.random_range(0.5..4.0);
            let mut walk = 0.0;
            let mut lp = 0.0;
            for (j, s) in samples[k..end].iter_mut().enumerate() {
                let t = j as f64 * ts;
                s[ch] = unit
                    * match kind {
                        0 => a * (2.0 * std::f64::consts::PI * f * t).sin(),
                        1 if t >= 1.0 => a,
                        1 => 0.0,
                        2 => {
                            walk += rng.random_range(-1.0..1.0) * 0.3;
                            walk *= 0.999;
                            lp += (walk - lp) * 0.05;
                            lp
                        }
                        3 => scale * mca_scenarios::multi_event(t % 20.0),
                        _ => 0.0,
                    };
            }
        }
        k = end;
    }
    Reference { ts, samples }
}

/// Random faults over `duration_s`.
pub fn random_faults(rng: &mut StdRng, duration_s: f64, every_s: f64) -> Faults {
    let mut list = Vec::new();
    let mut t = 0.0;
    loop {
        // exponential gaps: a Poisson process
        t += -every_s * (1.0 - rng.random::<f64>()).ln();
        if t >= duration_s {
            break;
        }
        let kind = match rng.random_range(0..5) {
            0 => FaultKind::Nan,
            1 => {
                let m = 10f64.powf(rng.random_range(0.0..30.0));
                FaultKind::Spike(if rng.random::<bool>() { m } else { -m })
            }
            2 => FaultKind::Stall(rng.random_range(0.05..1.0)),
            3 => FaultKind::SolverSlow(rng.random_range(0.05..2.0)),
            _ => FaultKind::StateJump(rng.random_range(-0.05..0.05)),
        };
        list.push(Fault { t, kind });
    }
    Faults::new(list)
}

/// Runs the soak of `controller` under the configuration's supervisor; `on_step` gets the step
/// index every step (for a progress bar); an error where the supervisor cannot be made.
pub fn soak(
    cfg: &Config,
    controller: &mut (dyn Controller + Send),
    settings: &SoakSettings,
    mut on_step: impl FnMut(usize),
) -> Result<SoakReport, mca_cueing::supervisor::SupervisorError> {
    let clock = std::time::Instant::now();
    let ts = cfg.platform.ts_s;
    let mut rng = StdRng::seed_from_u64(settings.seed);
    let reference = random_reference(&mut rng, settings.duration_s, ts, cfg.model().dof().ny());
    let faults = random_faults(&mut rng, settings.duration_s, settings.fault_every_s);
    let model = PlatformModel::new(&cfg.model());
    let sup = Supervisor::new(&cfg.cueing(), cfg.horizon())?;
    let mut supervised = SupervisedController::borrowing(controller, sup);
    let setup = Setup {
        model: &model,
        reference: &reference,
        x0: State::zeros(),
        preview: cfg.horizon(),
        faults: &faults,
        emulator: None,
    };
    let mut safety = SafetyStats::of(&cfg.cueing());
    let mut lp = ClosedLoop::new(&setup);
    let (mut faults_seen, mut transitions, mut resets) = ([0u64; 5], 0u64, 0u64);
    let mut states = [0u64; 6];
    let mut times = Vec::with_capacity(reference.len());
    let mut fault_steps = 0usize;
    let mut rung_sq = [(0.0f64, 0u64); mca_cueing::supervisor::Rung::ALL.len()];
    let mut driving_rungs = [0u64; mca_cueing::supervisor::Rung::ALL.len()];
    while let Some(row) = lp.step(&mut supervised, &setup, Request::None) {
        safety.push(&model, &row.x, &row.u, row.rung, row.admissible);
        if matches!(
            row.state,
            SupervisorState::Engaging | SupervisorState::Engaged
        ) {
            driving_rungs[row.rung.index()] += 1;
        }
        // the tracking of the reference as it was meant: not where a fault or the guard
        // changed the sample
        let g = row.guard;
        if row.state == SupervisorState::Engaged
            && row.fault.is_none()
            && !(g.replaced || g.clipped || g.rate_limited)
        {
            let e = &mut rung_sq[row.rung.index()];
            for ch in 0..2 {
                let d = row.f[ch] - row.f_ref[ch];
                if d.is_finite() {
                    e.0 += d * d;
                    e.1 += 1;
                }
            }
        }
        if let Some(f) = row.fault {
            faults_seen[f] += 1;
        }
        transitions += row
            .earlier
            .iter()
            .chain([&row.transition])
            .filter(|t| t.is_some())
            .count() as u64;
        states[state_index(row.state)] += 1;
        times.push(row.solve_us);
        // an operator resets a latched fault once the platform rests
        if row.state == SupervisorState::Fault {
            fault_steps += 1;
            if fault_steps as f64 * ts > 2.0
                && supervised.supervisor().rule().law().at_rest(lp.state())
            {
                supervised.reset();
                resets += 1;
                fault_steps = 0;
            }
        }
        on_step(lp.steps());
    }
    let report = SoakReport {
        safety,
        faults: faults_seen,
        transitions,
        resets,
        states,
        step_us: [
            percentile(&times, 50.0).unwrap_or(0.0),
            percentile(&times, 99.0).unwrap_or(0.0),
            percentile(&times, 100.0).unwrap_or(0.0),
        ],
        wall_s: clock.elapsed().as_secs_f64(),
        rung_rmse: rung_sq.map(|(sq, n)| (n > 0).then(|| (sq / n as f64).sqrt())),
        driving_rungs,
    };
    Ok(report)
}
