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
//! each channel; in 6-DoF also heave's `s_vert, v_vert, a_vert_tran` and yaw's
//! `psi, omega_yaw, a_yaw_rot`) [`BrakingLaw::new`] computes the largest response of every limited quantity to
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
//! Heave brakes as a translation (its braking displacement `s_vert + c_v T_brk_vert v_vert +
//! c_u T_brk_vert^2/2 a_vert_tran` decays), yaw as a tilt (a rate demand
//! `clamp(-psi / T_theta, share * omega_yaw bounds)`), each alone; in 4-DoF both are held at 0
//! (their command is 0, their input bounds `[0, 0]`). Every command is clamped into the input
//! bounds.
//!
//! # The fallback chain
//!
//! When a controller's command is not admissible, or its solve ended `Deadline`,
//! `MaxIterations`, `Stalled`, `Infeasible` or `NonFinite`, the supervisor tries in order: the
//! solver's best iterate ([`Rung::BestIterate`], the command of a `Deadline`, `MaxIterations` or
//! `Stalled` solve), the
//! supervisor's safe table ([`Rung::SafeTable`]: its law's first move projected into the braking
//! law's polyhedral viable set, chain by chain, a chain outside it on the braking law's input;
//! admissible by construction from a state reached by admissible commands, see
//! [`SafetyRule::viable_polytopes`]; with `supervisor.safe_table` where the host installed a
//! builder, [`install_safe_table_builder`]), the
//! explicit table's law at the current parameter ([`Rung::Table`]; where it is refused, with
//! `supervisor.table_blend` the law blended toward the braking law's command, the largest share
//! of it down to 1/16 that the rule accepts),
//! the previous plan's input for
//! this step ([`Rung::PreviousPlan`]; where it is refused, with `supervisor.plan_blend` blended
//! toward the braking law in the same way) and the braking law ([`Rung::Brake`]); the first
//! admissible one is sent. The last command is never held.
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

mod braking;
mod guard;
mod rule;
mod state;
mod viable;

pub use braking::BrakingLaw;
pub use guard::{GuardFlags, InputGuard};
pub use mca_table::SafeTable;
pub use rule::{Refusal, SafetyRule};
pub use state::{Cause, Rung, SupervisorReport, SupervisorState, Transition};
pub use viable::ChainPolytope;

use crate::config::CueingConfig;

/// The bisection steps of a rung's blend toward the braking law (the table's, the previous
/// plan's): its share of the candidate is found to `2^-TABLE_BLEND_STEPS`, the smallest share
/// it sends.
pub const TABLE_BLEND_STEPS: usize = 4;
use mca_model::{Input, Output, State};

use crate::{Controller, StepReport, StepStatus};

/// Why a configuration cannot be supervised.
#[derive(Clone, Debug, PartialEq)]
pub enum SupervisorError {
    /// The braking law's command does not move the braking displacement (its one-step gain
    /// is zero for these lag and braking coefficients), so no braking law can be made.
    NoBrakingGain,
    /// The braking law's linear closed loop does not decay, so it has no rest set.
    NoRestSet,
    /// The hexapod whose legs the rule holds (`nmpc.leg_limits`) could not be built.
    Hexapod(String),
    /// A safe table that is not this configuration's.
    SafeTable(String),
}

impl std::fmt::Display for SupervisorError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoBrakingGain => write!(
                f,
                "the supervisor's braking law has no gain for this model (model.platform.lag_tau_s, model.braking)"
            ),
            Self::NoRestSet => write!(
                f,
                "the supervisor's braking law does not come to rest for this configuration (supervisor.brake_*)"
            ),
            Self::Hexapod(m) => write!(f, "the supervisor's leg limits: {m}"),
            Self::SafeTable(m) => write!(f, "the supervisor's safe table: {m}"),
        }
    }
}

impl std::error::Error for SupervisorError {}

/// A builder of a configuration's safe table (from its rule's [`SafetyRule::viable_polytopes`]).
pub type SafeTableBuilder = fn(&CueingConfig, &SafetyRule) -> Option<SafeTable>;

/// The host's builder of safe tables: the mpQP solver that makes one is not linked by this
/// crate (an embedded host links no solver), so a host that has it installs it once, and every
/// [`Supervisor::new`] with `supervisor.safe_table` then gets its table from it.
static SAFE_TABLE_BUILDER: std::sync::OnceLock<SafeTableBuilder> = std::sync::OnceLock::new();

/// Installs the host's builder of safe tables (the first one installed stays).
pub fn install_safe_table_builder(build: SafeTableBuilder) {
    let _ = SAFE_TABLE_BUILDER.set(build);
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
    /// `supervisor.table_blend`.
    table_blend: bool,
    /// `supervisor.plan_blend`.
    plan_blend: bool,
    /// The safe table (with `supervisor.safe_table` and a builder installed).
    safe: Option<SafeTable>,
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
    time_controller: bool,
}

impl Supervisor {
    /// The supervisor of a (validated) configuration, for a controller previewing `horizon`
    /// samples; an error where the braking law or the legs cannot be made for it.
    pub fn new(cfg: &CueingConfig, horizon: usize) -> Result<Self, SupervisorError> {
        let sv = &cfg.supervisor;
        let ts = cfg.model.platform.ts_s;
        let steps = |s: f64| (s / ts).round() as usize;
        let mut s = Self {
            rule: SafetyRule::new(cfg)?,
            guard: InputGuard::new(&cfg.guard, ts).with_dof(cfg.model.dof()),
            ts,
            engage_steps: steps(sv.engage_s),
            stale_steps_max: steps(sv.stale_s),
            invalid_steps_max: steps(sv.invalid_s),
            max_fallbacks: sv.max_fallbacks.max(1) as usize,
            table_blend: sv.table_blend,
            plan_blend: sv.plan_blend,
            safe: None,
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
            time_controller: false,
        };
        if sv.safe_table {
            if let Some(build) = SAFE_TABLE_BUILDER.get() {
                if let Some(t) = build(cfg, &s.rule) {
                    s.set_safe_table(t)?;
                }
            }
        }
        s.reset();
        Ok(s)
    }

    /// Installs `t` as the safe table's rung. An error where its polytopes are not (pruned
    /// from) this rule's own or its dimensions are not this configuration's: a table built for
    /// other limits would not be admissible by construction.
    pub fn set_safe_table(&mut self, t: SafeTable) -> Result<(), SupervisorError> {
        self.rule.owns(&t).map_err(SupervisorError::SafeTable)?;
        self.safe = Some(t);
        Ok(())
    }

    /// The safe table, where one is installed.
    pub fn safe_table(&self) -> Option<&SafeTable> {
        self.safe.as_ref()
    }

    /// Times the controller's step within each supervised step
    /// ([`SupervisorReport::controller_us`]): one clock read more per step when on.
    pub fn set_time_controller(&mut self, on: bool) {
        self.time_controller = on;
    }

    /// The horizon the supervisor was made for (its window is one sample longer).
    pub fn horizon(&self) -> usize {
        self.window.len() - 1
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

    /// A rung's candidate in `u` (the table's law, the previous plan's input): whether it, or
    /// where `blend` a blend of it toward the braking law, passes the rule; `u` is then the
    /// command. The blend `u_brake + a (u - u_brake)` takes the largest `a` of a bisection over
    /// `(0, 1)` to 1/16 that passes ([`TABLE_BLEND_STEPS`] checks): it keeps some of the
    /// candidate's cue where the candidate itself would leave the braking law no way to rest
    /// (the braking law's command passes from every state inside, so the blends near it often
    /// do).
    fn blended_rung(&self, xs: &State, u: &mut Input, blend: bool) -> bool {
        if self.rule.check(xs, u).is_ok() {
            return true;
        }
        if !blend {
            return false;
        }
        let candidate = *u;
        let mut brake = Input::zeros();
        self.rule.law().command(xs, &mut brake);
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..TABLE_BLEND_STEPS {
            let a = 0.5 * (lo + hi);
            if self
                .rule
                .check(xs, &(brake + (candidate - brake) * a))
                .is_ok()
            {
                lo = a;
            } else {
                hi = a;
            }
        }
        if lo > 0.0 {
            *u = brake + (candidate - brake) * lo;
            true
        } else {
            *u = candidate;
            false
        }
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
            None => self.guard.filter(&mca_model::planar(f64::NAN, f64::NAN)),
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
        let mut controller_us = None;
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
            let clock = self.time_controller.then(std::time::Instant::now);
            report = ctrl.step(&xs, &self.window[..n], u);
            controller_us = clock.map(|c| c.elapsed().as_secs_f64() * 1e6);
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
                if let Some(t) = &self.safe {
                    let (mut v, mut brake) = (Input::zeros(), Input::zeros());
                    self.rule.law().command(&xs, &mut brake);
                    if t.command(
                        xs.as_slice(),
                        self.window[0].as_slice(),
                        brake.as_slice(),
                        v.as_mut_slice(),
                    ) && self.rule.check(&xs, &v).is_ok()
                    {
                        *u = v;
                        rung = Rung::SafeTable;
                        admissible = true;
                    }
                }
            }
            if !admissible && ctrl.fallback(Rung::Table, &xs, u) {
                admissible = self.blended_rung(&xs, u, self.table_blend);
                if admissible {
                    rung = Rung::Table;
                }
            }
            if !admissible
                && ctrl.fallback(Rung::PreviousPlan, &xs, u)
                && self.blended_rung(&xs, u, self.plan_blend)
            {
                rung = Rung::PreviousPlan;
                admissible = true;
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
                controller_us,
            },
        )
    }
}
