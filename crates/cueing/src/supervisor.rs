//! The safety supervisor: the one component between every controller and the platform.
//!
//! # The rule
//!
//! A command `u` is *admissible* at the measured state `x` when
//!
//! 1. `u` is finite and inside the input bounds;
//! 2. the next state `x+ = Ad x + Bd u` keeps every hard limit of the platform (the boxes, both
//!    circles and the braking quantities `s_br`, `theta_br`) to within `tolerance` in the limit's
//!    own SI unit (1 mm, 1e-3 rad, 1e-3 rad/s, 1e-3 m/s, 1e-3 m/s^2 by default);
//! 3. (with `stop_check`, the default) the [`BrakingLaw`] rolled out from `x+` keeps every hard
//!    limit at every step until it reaches its *rest set* (below), within `stop_horizon_s`.
//!
//! Item 3 makes "a way to stop inside the limits" a certificate rather than a hope: when `x` was
//! reached by an admissible command, the braking law's own command at `x` is admissible again
//! (its next state lies on the rollout that certified `x`, and the rest of that rollout certifies
//! it), so the last rung of the fallback chain always exists as long as the plant follows the
//! model.
//!
//! The rest set is a box around the neutral point inside which the braking law is linear (no
//! input saturated, the tilt-rate demand unsaturated) and the closed loop it makes provably keeps
//! every limit forever: for each of the four chains (`s, v, a_tran` and `theta, omega, a_rot` of
//! each channel) [`BrakingLaw::new`] computes the largest response of every limited quantity to
//! each state over the whole decay of the linear closed loop, and scales the box so that the sum
//! of the responses stays inside the limits (the two circles are kept by their inscribed squares).
//!
//! # The braking law
//!
//! Translational chain of a channel: the command that makes the braking displacement decay,
//! `s_br(x+) = exp(-lambda Ts) s_br(x)` (exact, in one step, for both channels together, so the
//! braking circle is kept whenever the command is not clamped). With `s_br` held the displacement
//! follows `c_u T^2/2 s'' + c_v T s' + s = s_br`, which is overdamped for the spec's coefficients.
//! Rotational chain: a tilt-rate demand `omega_d = clamp(-theta / T_theta, share * omega bounds)`
//! followed by `a_rot_cmd = (omega_d - omega) / T_omega` (overdamped for `T_omega > 4 tau`).
//! Every command is clamped into the input bounds.
//!
//! # The fallback chain
//!
//! When a controller's command is not admissible, or its solve ended `Deadline`,
//! `MaxIterations`, `Stalled`, `Infeasible` or `NonFinite`, the supervisor tries in order: the
//! solver's best iterate ([`Rung::BestIterate`], the command of a `Deadline`, `MaxIterations` or
//! `Stalled` solve), the
//! explicit table's law at the current parameter ([`Rung::Table`]), the previous plan's input for
//! this step ([`Rung::PreviousPlan`]) and the braking law ([`Rung::Brake`]); the first admissible
//! one is sent. The last command is never held.
//!
//! # States
//!
//! `idle -> engaging` (the reference fades in over `engage_s`) `-> engaged -> washing-out` (the
//! braking law to rest: on request, on stale or invalid input, after `max_fallbacks` consecutive
//! steps on the `previous-plan` or `brake` rung, or when the state is found outside the limits)
//! `-> parked` (at rest; engages again after `reengage_s` of valid fresh input when that is not
//! 0). A non-finite measured state is a `fault`: the braking law runs on the supervisor's own
//! prediction of the state, and the state latches until [`Supervisor::reset`].
//!
//! # Freshness
//!
//! A step is *fresh* when its caller says the reference updated (for `mca serve`: the newest
//! sample is younger than two input periods and a step). A real network loses, delays and
//! reorders samples, so no rule asks for an unbroken run of fresh steps except the one that
//! must catch a dead stream:
//! - engaged, more than `stale_s` of steps in a row without a fresh one washes out (a dead or
//!   frozen stream: within `stale_s` and a step of its last fresh step);
//! - engaged, a share of fresh steps below `hold_fresh_share` over the last `reengage_s` washes
//!   out (a stream too thin to follow);
//! - parked, the platform engages again once it has been parked for `reengage_s`, the input
//!   valid throughout, fresh on at least `engage_fresh_share` of those steps and on this one
//!   (the hysteresis: engaging asks for more than staying engaged);
//! - a washout for stale input goes back to the state it came from (cause `input resumed`:
//!   `engaged` without park or ramp; `engaging`, the ramp again, without park) where, within
//!   `resume_s`, the input is fresh and valid again, its share
//!   at least `hold_fresh_share`, its reference within `resume_jump_mps2` of the last one before
//!   the drop-out, and the state inside the limits. Every command is checked by the rule as
//!   always.
//!
//! The step allocates nothing: every buffer is made in [`Supervisor::new`].

// `!(v <= tol)` is meant: a NaN must fail every check
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::config::{CueingConfig, GuardConfig};
use mca_model::{
    Bound, ChainCoefficients, Channel, Constraints, Input, Output, PlatformModel, State,
    StateConstraint, CHANNELS, NU,
};

use crate::{Controller, StepReport, StepStatus};

/// Which command of the fallback chain was sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rung {
    /// The controller's own command (a converged solve, or a controller without a solver).
    Primary,
    /// The best iterate of a solve that ended `Deadline`, `MaxIterations` or `Stalled`.
    BestIterate,
    /// The explicit table's law at the current parameter.
    Table,
    /// The previous plan's input for this step.
    PreviousPlan,
    /// The braking law.
    Brake,
}

impl Rung {
    /// Every rung, in the chain's order.
    pub const ALL: [Rung; 5] = [
        Self::Primary,
        Self::BestIterate,
        Self::Table,
        Self::PreviousPlan,
        Self::Brake,
    ];

    /// The name written in traces and summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Primary => "primary",
            Self::BestIterate => "best-iterate",
            Self::Table => "table",
            Self::PreviousPlan => "previous-plan",
            Self::Brake => "brake",
        }
    }

    /// Index in [`Self::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The supervisor's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SupervisorState {
    /// At neutral, not driven by a controller.
    Idle,
    /// The reference fades in.
    Engaging,
    /// The controller drives the platform.
    Engaged,
    /// The braking law brings the platform back to neutral.
    WashingOut,
    /// At rest after a washout.
    Parked,
    /// Latched until reset.
    Fault,
}

impl SupervisorState {
    /// The name written in traces and events.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Engaging => "engaging",
            Self::Engaged => "engaged",
            Self::WashingOut => "washing-out",
            Self::Parked => "parked",
            Self::Fault => "fault",
        }
    }
}

/// Why the supervisor changed state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Cause {
    /// An engage request.
    EngageRequest,
    /// The engaging ramp ended.
    Ramped,
    /// A washout request.
    WashoutRequest,
    /// The reference stopped updating.
    StaleInput,
    /// The reference was not finite for too long.
    InvalidInput,
    /// Too many consecutive fallbacks.
    Fallbacks,
    /// The measured state lies outside the hard limits (a disturbance).
    StateOutside,
    /// The measured state is not finite.
    NonFiniteState,
    /// The platform came to rest.
    AtRest,
    /// Valid input for long enough after parking.
    Reengage,
    /// Too few fresh samples over the freshness window while engaged.
    SparseInput,
    /// The input came back soon after a drop-out, continuous with what it was.
    Resumed,
    /// A reset.
    Reset,
}

impl Cause {
    /// The name written in events.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::EngageRequest => "engage request",
            Self::Ramped => "ramp done",
            Self::WashoutRequest => "washout request",
            Self::StaleInput => "stale input",
            Self::InvalidInput => "invalid input",
            Self::Fallbacks => "too many fallbacks",
            Self::StateOutside => "state outside the limits",
            Self::NonFiniteState => "non-finite state",
            Self::AtRest => "at rest",
            Self::Reengage => "input valid again",
            Self::SparseInput => "too few fresh samples",
            Self::Resumed => "input resumed",
            Self::Reset => "reset",
        }
    }
}

/// One state change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// The supervisor's time, s.
    pub t: f64,
    /// The state left.
    pub from: SupervisorState,
    /// The state entered.
    pub to: SupervisorState,
    /// Why.
    pub cause: Cause,
}

/// What the input guard did to this step's reference sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GuardFlags {
    /// A non-finite value was replaced.
    pub replaced: bool,
    /// A value beyond the plausible bound was clipped.
    pub clipped: bool,
    /// A jump beyond the rate bound was limited.
    pub rate_limited: bool,
}

/// What one supervised step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupervisorReport {
    /// The state after this step's transition.
    pub state: SupervisorState,
    /// The rung of the command sent.
    pub rung: Rung,
    /// Whether the command sent is admissible (false only where nothing is: a state already
    /// outside the limits, or a fault).
    pub admissible: bool,
    /// This step's transition, if any (the last, where there were several).
    pub transition: Option<Transition>,
    /// The transitions of this step before `transition`, in order (a step can wash out on a
    /// request and find its state outside, say).
    pub earlier: [Option<Transition>; 2],
    /// This step's reference sample after the guard (what the controller was asked to track,
    /// before the engaging ramp).
    pub reference: Output,
    /// The guard's work on this step's reference.
    pub guard: GuardFlags,
}

/// One 3-state chain `q' = r, r' = a, a' = (u - a) / tau` of the model, by its indices.
#[derive(Clone, Copy, Debug)]
struct Chain {
    q: usize,
    r: usize,
    a: usize,
    u: usize,
}

fn chains() -> [Chain; 4] {
    let t = |c: Channel| Chain {
        q: c.s,
        r: c.v,
        a: c.a_tran,
        u: c.u_tran,
    };
    let rot = |c: Channel| Chain {
        q: c.theta,
        r: c.omega,
        a: c.a_rot,
        u: c.u_rot,
    };
    [
        t(CHANNELS[0]),
        rot(CHANNELS[0]),
        t(CHANNELS[1]),
        rot(CHANNELS[1]),
    ]
}

/// `v` clamped into `b`, a non-finite `v` taken as 0.
fn finite_clamp(v: f64, b: Bound) -> f64 {
    b.clamp(if v.is_finite() { v } else { 0.0 })
}

/// The smaller distance from 0 to an end of a bound (bounds contain 0, validated).
fn reach(b: Bound) -> f64 {
    (-b.min).min(b.max).max(0.0)
}

/// The braking law and its rest set (see the module docs).
#[derive(Clone, Debug)]
pub struct BrakingLaw {
    c: ChainCoefficients,
    /// `s_br = q + s_v r + s_a a`.
    s_v: f64,
    s_a: f64,
    /// One-step decay factor of `s_br`.
    rho: f64,
    /// `s_br(x+) = free . (q, r, a) + gain u`.
    free: [f64; 3],
    gain: f64,
    t_theta: f64,
    t_omega: f64,
    /// The lag `tau`: `omega + tau a_rot` is the tilt rate the chain settles at with no command.
    tau: f64,
    /// Tilt-rate demand bounds per channel (long, lat).
    omega_d: [Bound; 2],
    u_bounds: [Bound; NU],
    /// Rest-set half-widths per chain (order of [`chains`]) and state (q, r, a).
    rest: [[f64; 3]; 4],
}

impl BrakingLaw {
    /// The law of a (validated) configuration; `None` when its linear closed loop does not decay
    /// (a configuration the supervisor cannot protect).
    pub fn new(cfg: &CueingConfig) -> Option<Self> {
        let sv = &cfg.supervisor;
        let h = cfg.model.platform.ts_s;
        let c = ChainCoefficients::new(h, cfg.model.platform.lag_tau_s);
        let bc = mca_model::BrakingCoefficients::new(&cfg.model.braking);
        let limits = cfg.model.limits();
        let (s_v, s_a) = (bc.s_v, bc.s_a);
        let free = [1.0, c.q_r + s_v, c.q_a + s_v * c.r_a + s_a * c.a_a];
        let gain = c.q_u + s_v * c.r_u + s_a * c.a_u;
        if !(gain.abs() > 1e-12) {
            return None;
        }
        let share = sv.brake_tilt_rate_share;
        let mut law = Self {
            c,
            s_v,
            s_a,
            rho: (-sv.brake_rate_1_s * h).exp(),
            free,
            gain,
            t_theta: sv.brake_tilt_time_s,
            t_omega: sv.brake_tilt_rate_time_s,
            tau: cfg.model.platform.lag_tau_s,
            omega_d: [
                limits.omega_long.scaled(share),
                limits.omega_lat.scaled(share),
            ],
            u_bounds: limits.u,
            rest: [[0.0; 3]; 4],
        };
        // the rest set, per chain: the linear closed loop z+ = M z and the quantities it must
        // keep, y = g' z, with their limits
        let ch = chains();
        let circle = limits
            .displacement_radius
            .min(limits.braking_displacement_radius)
            / std::f64::consts::SQRT_2;
        for (i, chain) in ch.iter().enumerate() {
            let tran = i % 2 == 0;
            let lat = i >= 2;
            let ub = limits.u[chain.u];
            // the law's command as a linear function of (q, r, a)
            let k = if tran {
                let sb = [1.0, s_v, s_a];
                [
                    (law.rho * sb[0] - free[0]) / gain,
                    (law.rho * sb[1] - free[1]) / gain,
                    (law.rho * sb[2] - free[2]) / gain,
                ]
            } else {
                // u = (-q / T_theta - r - tau a) / T_omega
                [
                    -1.0 / (law.t_theta * law.t_omega),
                    -1.0 / law.t_omega,
                    -law.tau / law.t_omega,
                ]
            };
            // rows: q, r, a, braking quantity, command, tilt-rate demand (rotational)
            let (bq, br, ba, bb, bd) = if tran {
                let v = if lat { limits.v_lat } else { limits.v_long };
                let a = if lat {
                    limits.a_lat_tran
                } else {
                    limits.a_long_tran
                };
                (circle, reach(v), reach(a), circle, f64::INFINITY)
            } else {
                let (th, om, thb, od) = if lat {
                    (
                        limits.theta_lat,
                        limits.omega_lat,
                        limits.braking_theta_lat,
                        law.omega_d[1],
                    )
                } else {
                    (
                        limits.theta_long,
                        limits.omega_long,
                        limits.braking_theta_long,
                        law.omega_d[0],
                    )
                };
                (reach(th), reach(om), f64::INFINITY, reach(thb), reach(od))
            };
            let braking_row = if tran {
                [1.0, s_v, s_a]
            } else {
                [1.0, bc.theta_omega, bc.theta_a]
            };
            let rows: [([f64; 3], f64); 6] = [
                ([1.0, 0.0, 0.0], bq),
                ([0.0, 1.0, 0.0], br),
                ([0.0, 0.0, 1.0], ba),
                (braking_row, bb),
                (k, reach(ub)),
                ([-1.0 / law.t_theta, 0.0, 0.0], bd),
            ];
            // closed loop per chain (the law unclamped)
            let step = |z: [f64; 3]| c.advance(z, k[0] * z[0] + k[1] * z[1] + k[2] * z[2]);
            // m[row][j]: the largest |g_row' M^k e_j| over k
            let mut m = [[0.0f64; 3]; 6];
            let mut decayed = [false; 3];
            for (j, dec) in decayed.iter_mut().enumerate() {
                let mut z = [0.0; 3];
                z[j] = 1.0;
                let mut steps = 0usize;
                let max_steps = ((600.0 / h) as usize).max(1000);
                loop {
                    for (r, (g, _)) in rows.iter().enumerate() {
                        let y = g[0] * z[0] + g[1] * z[1] + g[2] * z[2];
                        m[r][j] = m[r][j].max(y.abs());
                    }
                    let norm = z[0].abs() + z[1].abs() + z[2].abs();
                    if steps > 10 && norm < 1e-12 {
                        *dec = true;
                        break;
                    }
                    if steps >= max_steps || !norm.is_finite() {
                        break;
                    }
                    z = step(z);
                    steps += 1;
                }
            }
            if !decayed.iter().all(|d| *d) {
                return None;
            }
            // the box |z_j| <= w_j: each state gets a third of every limit, with a 10% margin,
            // so that sum_j m[row][j] w_j <= 0.9 limit for every row
            let mut w = [f64::INFINITY; 3];
            for (r, (_, lim)) in rows.iter().enumerate() {
                if !lim.is_finite() {
                    continue;
                }
                for (j, wj) in w.iter_mut().enumerate() {
                    if m[r][j] > 0.0 {
                        *wj = wj.min(0.3 * lim / m[r][j]);
                    }
                }
            }
            if !w.iter().all(|v| v.is_finite() && *v > 0.0) {
                return None;
            }
            law.rest[i] = w;
        }
        Some(law)
    }

    /// The translational command at `[s, v, a_tran]`: `s_br(x+) = rho s_br(x)`, clamped into `ub`.
    fn tran_command(&self, [q, r, a]: [f64; 3], ub: Bound) -> f64 {
        let sb = q + self.s_v * r + self.s_a * a;
        let free = self.free[0] * q + self.free[1] * r + self.free[2] * a;
        finite_clamp((self.rho * sb - free) / self.gain, ub)
    }

    /// The tilt command of channel `ch` (0 long, 1 lat) at `[theta, omega, a_rot]`, clamped into
    /// `ub`.
    fn rot_command(&self, ch: usize, [q, r, a]: [f64; 3], ub: Bound) -> f64 {
        let od = self.omega_d[ch].clamp(-q / self.t_theta);
        finite_clamp((od - (r + self.tau * a)) / self.t_omega, ub)
    }

    /// The braking command at `x`.
    pub fn command(&self, x: &State, u: &mut Input) {
        for (i, ch) in chains().iter().enumerate() {
            let z = [x[ch.q], x[ch.r], x[ch.a]];
            let ub = self.u_bounds[ch.u];
            u[ch.u] = if i % 2 == 0 {
                self.tran_command(z, ub)
            } else {
                self.rot_command(i / 2, z, ub)
            };
        }
    }

    /// Whether `x` lies in the rest set.
    pub fn at_rest(&self, x: &State) -> bool {
        chains()
            .iter()
            .zip(&self.rest)
            .all(|(ch, w)| x[ch.q].abs() <= w[0] && x[ch.r].abs() <= w[1] && x[ch.a].abs() <= w[2])
    }

    /// The rest set's half-widths per chain (`s, v, a_tran` long, `theta, omega, a_rot` long,
    /// then lat), for inspection.
    pub fn rest_set(&self) -> [[f64; 3]; 4] {
        self.rest
    }
}

/// The rule of the module docs.
#[derive(Clone, Debug)]
pub struct SafetyRule {
    constraints: Constraints,
    model: PlatformModel,
    law: BrakingLaw,
    tolerance: f64,
    stop_check: bool,
    max_stop_steps: usize,
    /// The hexapod whose legs the rule holds too (with `nmpc.leg_limits`).
    legs: Option<mca_hexapod::Hexapod>,
}

/// Why a command is not admissible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Refusal {
    /// Not finite, or outside the input bounds.
    Input,
    /// The next state breaks a limit by this much.
    NextState(StateConstraint, f64),
    /// The braking law's rollout breaks a limit (after this many steps) or does not reach rest.
    NoWayToStop(usize),
    /// The next state's pose takes a leg out of its stroke by this much, m (with
    /// `nmpc.leg_limits`).
    Leg(f64),
}

impl SafetyRule {
    /// The rule of a (validated) configuration; `None` where the braking law cannot be made.
    pub fn new(cfg: &CueingConfig) -> Option<Self> {
        let law = BrakingLaw::new(cfg)?;
        Some(Self {
            constraints: Constraints::new(&cfg.model),
            model: PlatformModel::new(&cfg.model),
            law,
            tolerance: cfg.supervisor.tolerance,
            stop_check: cfg.supervisor.stop_check,
            max_stop_steps: (cfg.supervisor.stop_horizon_s / cfg.model.platform.ts_s).ceil()
                as usize,
            legs: if cfg.nmpc.leg_limits {
                Some(mca_hexapod::Hexapod::new(&cfg.hexapod).ok()?)
            } else {
                None
            },
        })
    }

    /// The largest excess of a leg of `x`'s pose over its stroke, m (0 inside, or without leg
    /// limits; NaN where the pose is not finite).
    pub fn leg_excess(&self, x: &State) -> f64 {
        match &self.legs {
            Some(hex) => hex.state_leg_excess(x),
            None => 0.0,
        }
    }

    /// The braking law's rollout from `x`, all four chains together, keeps every leg in its
    /// stroke until it reaches rest (the legs couple the chains that [`Self::way_to_stop`]
    /// rolls out apart).
    pub fn legs_on_the_way_to_stop(&self, x: &State) -> Result<(), Refusal> {
        if self.legs.is_none() {
            return Ok(());
        }
        let mut x = *x;
        let mut u = Input::zeros();
        let mut k = 0;
        while !self.law.at_rest(&x) {
            if k >= self.max_stop_steps {
                return Err(Refusal::NoWayToStop(k));
            }
            self.law.command(&x, &mut u);
            x = self.model.step(&x, &u);
            k += 1;
            if !(self.leg_excess(&x) <= self.tolerance) {
                return Err(Refusal::NoWayToStop(k));
            }
        }
        Ok(())
    }

    /// The hexapod whose legs the rule holds (with `nmpc.leg_limits`).
    pub fn legs(&self) -> Option<&mca_hexapod::Hexapod> {
        self.legs.as_ref()
    }

    /// The braking law.
    pub fn law(&self) -> &BrakingLaw {
        &self.law
    }

    /// The tolerance, in each limit's own SI unit.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Whether `x` keeps every hard state limit to the tolerance.
    pub fn inside(&self, x: &State) -> bool {
        let (v, _) = self.constraints.max_state_violation(x);
        v <= self.tolerance && self.leg_excess(x) <= self.tolerance
    }

    /// Checks `u` at `x`.
    pub fn check(&self, x: &State, u: &Input) -> Result<(), Refusal> {
        if !u.iter().all(|v| v.is_finite()) || self.constraints.max_input_violation(u) > 0.0 {
            return Err(Refusal::Input);
        }
        let x1 = self.model.step(x, u);
        let (v, c) = self.constraints.max_state_violation(&x1);
        if !(v <= self.tolerance) {
            return Err(Refusal::NextState(c, v));
        }
        let legs = self.leg_excess(&x1);
        if !(legs <= self.tolerance) {
            return Err(Refusal::Leg(legs));
        }
        if self.stop_check {
            self.way_to_stop(&x1)?;
            self.legs_on_the_way_to_stop(&x1)?;
        }
        Ok(())
    }

    /// The braking law's rollout from `x` keeps the limits until it reaches rest. The four
    /// chains evolve independently under the law; the two tilt chains are rolled out alone
    /// (their limits are their own), the two translational chains together (the circles couple
    /// them), each until it is in its part of the rest set.
    pub fn way_to_stop(&self, x: &State) -> Result<(), Refusal> {
        let tol = self.tolerance;
        let l = &self.constraints.limits;
        let b = &self.constraints.braking;
        let law = &self.law;
        let c = &law.c;
        let ch = chains();
        let max = self.max_stop_steps;
        // tilt chains
        for (i, (th, om, thb)) in [
            (1usize, (l.theta_long, l.omega_long, l.braking_theta_long)),
            (3usize, (l.theta_lat, l.omega_lat, l.braking_theta_lat)),
        ] {
            let chain = ch[i];
            let (mut q, mut r, mut a) = (x[chain.q], x[chain.r], x[chain.a]);
            let w = law.rest[i];
            let ub = law.u_bounds[chain.u];
            let od = law.omega_d[i / 2];
            let mut k = 0;
            while !(q.abs() <= w[0] && r.abs() <= w[1] && a.abs() <= w[2]) {
                if k >= max {
                    return Err(Refusal::NoWayToStop(k));
                }
                let u = law.rot_command(i / 2, [q, r, a], ub);
                [q, r, a] = c.advance([q, r, a], u);
                k += 1;
                let tb = q + b.theta_omega * r + b.theta_a * a;
                if !(th.violation(q) <= tol && om.violation(r) <= tol && thb.violation(tb) <= tol) {
                    return Err(Refusal::NoWayToStop(k));
                }
                // cruise: with the demand saturated, the tilt rate on it and the angular
                // acceleration gone (to 1e-12), every further step only moves the tilt by
                // `Ts omega` towards 0 (the command is 0 to rounding) until the demand leaves
                // saturation. The tilt, the rate and the braking tilt are linear in the tilt
                // along that stretch, so their extremes are at its two ends: the stretch is
                // skipped and its end checked (the lap's tilted states: 35 us -> a few us)
                let d = -q / law.t_theta;
                let od_q = od.clamp(d);
                if od_q != d && a.abs() <= 1e-12 && (r - od_q).abs() <= 1e-12 && r * q < 0.0 {
                    let q_b = od_q.abs() * law.t_theta;
                    let n = ((q.abs() - q_b) / (r.abs() * c.q_r)).floor() - 1.0;
                    if n >= 1.0 && n < max as f64 {
                        q += n * c.q_r * r;
                        k += n as usize;
                        let tb = q + b.theta_omega * r;
                        if !(th.violation(q) <= tol && thb.violation(tb) <= tol) {
                            return Err(Refusal::NoWayToStop(k));
                        }
                    }
                }
            }
        }
        // translational chains, together
        let (lo, la) = (ch[0], ch[2]);
        let mut z = [[x[lo.q], x[lo.r], x[lo.a]], [x[la.q], x[la.r], x[la.a]]];
        let bounds = [
            (l.v_long, l.a_long_tran, law.u_bounds[lo.u]),
            (l.v_lat, l.a_lat_tran, law.u_bounds[la.u]),
        ];
        let w = law.rest[0];
        let r_disp = (l.displacement_radius + tol).powi(2);
        let r_brk = (l.braking_displacement_radius + tol).powi(2);
        let rest = |z: &[f64; 3]| z[0].abs() <= w[0] && z[1].abs() <= w[1] && z[2].abs() <= w[2];
        let mut k = 0;
        while !(rest(&z[0]) && rest(&z[1])) {
            if k >= max {
                return Err(Refusal::NoWayToStop(k));
            }
            let mut sbr = [0.0; 2];
            for (zc, (vb, ab, ub)) in z.iter_mut().zip(bounds) {
                *zc = c.advance(*zc, law.tran_command(*zc, ub));
                if !(vb.violation(zc[1]) <= tol && ab.violation(zc[2]) <= tol) {
                    return Err(Refusal::NoWayToStop(k + 1));
                }
            }
            for (sb, zc) in sbr.iter_mut().zip(&z) {
                *sb = zc[0] + law.s_v * zc[1] + law.s_a * zc[2];
            }
            k += 1;
            if !(z[0][0] * z[0][0] + z[1][0] * z[1][0] <= r_disp
                && sbr[0] * sbr[0] + sbr[1] * sbr[1] <= r_brk)
            {
                return Err(Refusal::NoWayToStop(k));
            }
        }
        Ok(())
    }
}

/// The guard on the reference (see [`GuardConfig`]): each sample of the current time passes
/// through it once per step.
#[derive(Clone, Debug)]
pub struct InputGuard {
    max: f64,
    max_step: f64,
    hold_steps: usize,
    decay: f64,
    lowpass: Option<f64>,
    last: Output,
    filtered: Output,
    bad_steps: usize,
    started: bool,
}

impl InputGuard {
    /// The guard of a configuration.
    pub fn new(g: &GuardConfig, ts: f64) -> Self {
        Self {
            max: g.max_mps2,
            max_step: g.max_rate_mps3 * ts,
            hold_steps: (g.hold_s / ts).round() as usize,
            decay: (-ts / g.decay_s).exp(),
            lowpass: (g.lowpass_hz > 0.0)
                .then(|| -(-2.0 * std::f64::consts::PI * g.lowpass_hz * ts).exp_m1()),
            last: Output::zeros(),
            filtered: Output::zeros(),
            bad_steps: 0,
            started: false,
        }
    }

    /// Steps in a row whose sample was not finite.
    pub fn bad_steps(&self) -> usize {
        self.bad_steps
    }

    /// The guarded value of this step's sample `r`.
    pub fn filter(&mut self, r: &Output) -> (Output, GuardFlags) {
        let mut flags = GuardFlags::default();
        let finite = r.iter().all(|v| v.is_finite());
        let mut v = if finite {
            self.bad_steps = 0;
            *r
        } else {
            flags.replaced = true;
            self.bad_steps += 1;
            if self.bad_steps <= self.hold_steps {
                self.last
            } else {
                self.last * self.decay
            }
        };
        for c in v.iter_mut() {
            if c.abs() > self.max {
                *c = c.signum() * self.max;
                flags.clipped = true;
            }
        }
        if self.started {
            for i in 0..2 {
                let d = v[i] - self.last[i];
                if d.abs() > self.max_step {
                    v[i] = self.last[i] + d.signum() * self.max_step;
                    flags.rate_limited = true;
                }
            }
        }
        self.started = true;
        self.last = v;
        let out = match self.lowpass {
            Some(k) => {
                self.filtered += (v - self.filtered) * k;
                self.filtered
            }
            None => v,
        };
        (out, flags)
    }

    /// Back to the start (zero history).
    pub fn reset(&mut self) {
        self.last = Output::zeros();
        self.filtered = Output::zeros();
        self.bad_steps = 0;
        self.started = false;
    }
}

/// What the caller tells the supervisor besides the state and reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Request {
    /// Nothing.
    None,
    /// Engage (from idle or parked).
    Engage,
    /// Wash out to neutral.
    Washout,
}

/// The supervisor (see the module docs).
#[derive(Clone, Debug)]
pub struct Supervisor {
    rule: SafetyRule,
    guard: InputGuard,
    ts: f64,
    engage_steps: usize,
    stale_steps_max: usize,
    invalid_steps_max: usize,
    max_fallbacks: usize,
    reengage_steps: usize,
    engage_share: f64,
    hold_share: f64,
    resume_steps: usize,
    resume_jump: f64,
    start_engaged: bool,
    state: SupervisorState,
    step_index: u64,
    in_state: usize,
    stale: usize,
    valid_run: usize,
    /// Whether each of the last `fresh_ring.len()` steps was fresh (a ring at `ring_at`).
    fresh_ring: Vec<bool>,
    ring_at: usize,
    fresh_in_ring: usize,
    /// Steps since the last entry into `engaging` (a resume does not restart it): the share
    /// rule waits for a window of them.
    live_steps: usize,
    /// The reference at the last fresh step while engaged (for the continuity of a resume).
    last_fresh_ref: Output,
    /// Why the last washout began, and the state it began from.
    washout: Option<(Cause, SupervisorState)>,
    /// This step's transitions before the last.
    earlier: [Option<Transition>; 2],
    fallbacks_in_row: usize,
    predicted: Option<State>,
    window: Vec<Output>,
}

impl Supervisor {
    /// The supervisor of a (validated) configuration, for a controller previewing `horizon`
    /// samples; `None` where the braking law cannot be made for it.
    pub fn new(cfg: &CueingConfig, horizon: usize) -> Option<Self> {
        let sv = &cfg.supervisor;
        let ts = cfg.model.platform.ts_s;
        let steps = |s: f64| (s / ts).round() as usize;
        let mut s = Self {
            rule: SafetyRule::new(cfg)?,
            guard: InputGuard::new(&cfg.guard, ts),
            ts,
            engage_steps: steps(sv.engage_s),
            stale_steps_max: steps(sv.stale_s),
            invalid_steps_max: steps(sv.invalid_s),
            max_fallbacks: sv.max_fallbacks.max(1) as usize,
            reengage_steps: steps(sv.reengage_s),
            engage_share: sv.engage_fresh_share,
            hold_share: sv.hold_fresh_share,
            resume_steps: steps(sv.resume_s),
            resume_jump: sv.resume_jump_mps2,
            start_engaged: sv.start_engaged,
            state: SupervisorState::Idle,
            step_index: 0,
            in_state: 0,
            stale: 0,
            valid_run: 0,
            fresh_ring: vec![false; steps(sv.reengage_s).max(1)],
            ring_at: 0,
            fresh_in_ring: 0,
            live_steps: 0,
            last_fresh_ref: Output::zeros(),
            washout: None,
            earlier: [None; 2],
            fallbacks_in_row: 0,
            predicted: None,
            window: vec![Output::zeros(); horizon + 1],
        };
        s.reset();
        Some(s)
    }

    /// The rule.
    pub fn rule(&self) -> &SafetyRule {
        &self.rule
    }

    /// The current state.
    pub fn state(&self) -> SupervisorState {
        self.state
    }

    /// Back to the start: `engaged` when the configuration starts engaged, else `idle` with an
    /// engage request pending on the next step. Clears a fault.
    pub fn reset(&mut self) {
        self.state = if self.start_engaged {
            SupervisorState::Engaged
        } else {
            SupervisorState::Idle
        };
        self.step_index = 0;
        self.in_state = 0;
        self.stale = 0;
        self.valid_run = 0;
        self.fresh_ring.fill(false);
        self.ring_at = 0;
        self.fresh_in_ring = 0;
        self.live_steps = 0;
        self.last_fresh_ref = Output::zeros();
        self.washout = None;
        self.fallbacks_in_row = 0;
        self.predicted = None;
        self.guard.reset();
    }

    /// Back to the start, `parked` at rest: it engages (through the ramp) after `reengage_s` of
    /// valid, fresh input, or on an engage request. For a loop that waits for its input before
    /// it engages (`mca serve`). Clears a fault.
    pub fn park(&mut self) {
        self.reset();
        self.state = SupervisorState::Parked;
    }

    fn go(
        &mut self,
        to: SupervisorState,
        cause: Cause,
        tr: &mut Option<Transition>,
        ctrl: &mut dyn Controller,
    ) {
        if to == self.state {
            return;
        }
        if let Some(prev) = tr.take() {
            // a step makes at most three transitions (a request, the state's rule, the
            // fallbacks' count)
            let slot = usize::from(self.earlier[0].is_some());
            self.earlier[slot] = Some(prev);
        }
        *tr = Some(Transition {
            t: self.step_index as f64 * self.ts,
            from: self.state,
            to,
            cause,
        });
        if to == SupervisorState::Engaging {
            ctrl.reset();
            self.guard.reset();
            self.live_steps = 0;
        }
        if to == SupervisorState::WashingOut {
            self.washout = Some((cause, self.state));
        }
        self.state = to;
        self.in_state = 0;
        self.fallbacks_in_row = 0;
    }

    /// One step: the controller (where the state lets it drive) and the fallback chain; writes
    /// the command sent into `u`. `fresh`: whether the reference updated since the last step.
    /// `u` is always finite and inside the input bounds. Allocates nothing.
    pub fn step(
        &mut self,
        ctrl: &mut dyn Controller,
        x: &State,
        reference: &[Output],
        fresh: bool,
        request: Request,
        u: &mut Input,
    ) -> (StepReport, SupervisorReport) {
        let mut tr = None;
        self.earlier = [None; 2];
        let mut report = StepReport::simple(StepStatus::Ok, false);
        let state_finite = x.iter().all(|v| v.is_finite());
        if !state_finite {
            self.go(SupervisorState::Fault, Cause::NonFiniteState, &mut tr, ctrl);
        }
        // the state the supervisor acts on: the measurement, or in a fault its own prediction
        let xs = if state_finite {
            *x
        } else {
            self.predicted.unwrap_or_else(State::zeros)
        };

        // the guard, on every sample of the window (the current one through its history)
        let n = reference.len().min(self.window.len());
        let (r0, guard) = match reference.first() {
            Some(r) => self.guard.filter(r),
            None => self.guard.filter(&Output::new(f64::NAN, f64::NAN)),
        };
        self.window[0] = r0;
        let max = self.guard.max;
        // a later sample: clipped, and a non-finite one replaced by the sample before it
        for (k, r) in reference.iter().enumerate().take(n).skip(1) {
            self.window[k] = if r.iter().all(|v| v.is_finite()) {
                r.map(|v| v.clamp(-max, max))
            } else {
                self.window[k - 1]
            };
        }
        let n = n.max(1);
        self.stale = if fresh { 0 } else { self.stale + 1 };
        let valid = self.guard.bad_steps() == 0;
        self.valid_run = if valid { self.valid_run + 1 } else { 0 };
        // the share of fresh steps over the window: a lossy but live stream passes it, a dead
        // one fails the stale run above first
        let w = self.fresh_ring.len();
        if self.fresh_ring[self.ring_at] {
            self.fresh_in_ring -= 1;
        }
        self.fresh_ring[self.ring_at] = fresh;
        self.fresh_in_ring += usize::from(fresh);
        self.ring_at = (self.ring_at + 1) % w;
        self.live_steps = self.live_steps.saturating_add(1);
        let share = self.fresh_in_ring as f64 / w as f64;
        let raw = reference.first().copied().unwrap_or_else(Output::zeros);

        // transitions
        use SupervisorState as S;
        if self.state != S::Fault {
            match request {
                Request::Washout if matches!(self.state, S::Engaging | S::Engaged) => {
                    self.go(S::WashingOut, Cause::WashoutRequest, &mut tr, ctrl)
                }
                Request::Engage if matches!(self.state, S::Idle | S::Parked) => {
                    self.go(S::Engaging, Cause::EngageRequest, &mut tr, ctrl)
                }
                _ => {}
            }
        }
        match self.state {
            S::Idle if self.step_index == 0 && !self.start_engaged => {
                self.go(S::Engaging, Cause::EngageRequest, &mut tr, ctrl)
            }
            S::Engaging | S::Engaged => {
                if self.stale > self.stale_steps_max {
                    self.go(S::WashingOut, Cause::StaleInput, &mut tr, ctrl);
                } else if self.live_steps > w && share < self.hold_share {
                    self.go(S::WashingOut, Cause::SparseInput, &mut tr, ctrl);
                } else if self.guard.bad_steps() > self.invalid_steps_max {
                    self.go(S::WashingOut, Cause::InvalidInput, &mut tr, ctrl);
                } else if !self.rule.inside(&xs) {
                    self.go(S::WashingOut, Cause::StateOutside, &mut tr, ctrl);
                } else if self.state == S::Engaging && self.in_state >= self.engage_steps {
                    self.go(S::Engaged, Cause::Ramped, &mut tr, ctrl);
                }
            }
            // a short drop-out of a live stream: back where it was where the input returns soon,
            // valid, live and continuous with what it was (no park; from engaging, the ramp
            // again)
            S::WashingOut
                if request == Request::None
                    && matches!(
                        self.washout,
                        Some((Cause::StaleInput, S::Engaged | S::Engaging))
                    )
                    && self.in_state < self.resume_steps
                    && fresh
                    && valid
                    && share >= self.hold_share
                    && (raw - self.last_fresh_ref).amax() <= self.resume_jump
                    && self.rule.inside(&xs) =>
            {
                let back = self.washout.map_or(S::Engaged, |w| w.1);
                self.go(back, Cause::Resumed, &mut tr, ctrl)
            }
            S::WashingOut if self.rule.law().at_rest(&xs) => {
                self.go(S::Parked, Cause::AtRest, &mut tr, ctrl)
            }
            // `reengage_s` in the parked state, of valid input fresh on a share of its steps and
            // on this one (the ring then holds only parked steps)
            S::Parked
                if self.reengage_steps > 0
                    && self.in_state >= self.reengage_steps
                    && self.valid_run >= self.reengage_steps
                    && fresh
                    && share >= self.engage_share =>
            {
                self.go(S::Engaging, Cause::Reengage, &mut tr, ctrl)
            }
            _ => {}
        }
        if fresh && valid && matches!(self.state, S::Engaging | S::Engaged) {
            self.last_fresh_ref = raw;
        }

        // the command
        let mut rung = Rung::Brake;
        let mut admissible = false;
        if matches!(self.state, S::Engaging | S::Engaged) {
            let scale = if self.state == S::Engaging && self.engage_steps > 0 {
                (self.in_state as f64 / self.engage_steps as f64).min(1.0)
            } else {
                1.0
            };
            if scale < 1.0 {
                for r in &mut self.window[..n] {
                    *r *= scale;
                }
            }
            report = ctrl.step(&xs, &self.window[..n], u);
            let first = match report.status {
                StepStatus::Ok | StepStatus::Converged => Some(Rung::Primary),
                StepStatus::MaxIterations | StepStatus::Deadline | StepStatus::Stalled => {
                    Some(Rung::BestIterate)
                }
                StepStatus::Infeasible | StepStatus::NonFinite => None,
            };
            if let Some(r) = first {
                if self.rule.check(&xs, u).is_ok() {
                    rung = r;
                    admissible = true;
                }
            }
            if !admissible {
                for r in [Rung::Table, Rung::PreviousPlan] {
                    if ctrl.fallback(r, &xs, u) && self.rule.check(&xs, u).is_ok() {
                        rung = r;
                        admissible = true;
                        break;
                    }
                }
            }
            if matches!(rung, Rung::PreviousPlan | Rung::Brake) {
                self.fallbacks_in_row += 1;
            } else {
                self.fallbacks_in_row = 0;
            }
        }
        if !admissible {
            self.rule.law().command(&xs, u);
            rung = Rung::Brake;
            admissible = self.rule.check(&xs, u).is_ok();
        }
        if matches!(self.state, S::Engaging | S::Engaged)
            && self.fallbacks_in_row >= self.max_fallbacks
        {
            self.go(S::WashingOut, Cause::Fallbacks, &mut tr, ctrl);
        }
        // never a non-finite command or one outside the bounds (the chain's commands are both
        // already; this is the last line of defence)
        self.rule.constraints.clamp_input(u);
        self.predicted = Some(self.rule.model.step(&xs, u));
        self.step_index += 1;
        self.in_state += 1;
        (
            report,
            SupervisorReport {
                state: self.state,
                rung,
                admissible,
                transition: tr,
                earlier: self.earlier,
                reference: r0,
                guard,
            },
        )
    }
}
