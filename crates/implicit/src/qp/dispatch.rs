//! The choice between the two QP solvers, written once: [`QpDispatch`] owns the interior point
//! ([`RiccatiIpm`]) and the active set ([`ActiveSetQp`]), solves each QP of an SQP solve with
//! one of them, and says which ([`QpDispatch::solved_by`]).
//!
//! The rules (`qp_solver` of the settings; `ipm` and `active-set` are the one solver always):
//!
//! 1. **Who starts a solve.** Under `auto` the active set starts only from a shifted solution
//!    (its working set is then nearly right). In `sqp` mode it then takes every QP; in `rti`
//!    mode only while the shifted working set holds at most `rti_active_set_rows` rows, since
//!    the active set's cost grows with the rows it starts from (a response and a factor row
//!    each) and the interior point's does not. From any other guess the interior point starts.
//! 2. **The budget.** In an `rti` step that `auto` gave the active set, its iterations over all
//!    the step's QPs are at most `rti_active_set_max_iterations`; otherwise each QP has the
//!    active set's own cap.
//! 3. **Falling back.** Where the active set cannot solve a QP (the hard QP infeasible, so the
//!    soft rows are needed; the cap; a numerical failure) the interior point solves it, and the
//!    failure is counted ([`QpDispatch::fallbacks`]). In an `rti` step under `auto` the step's
//!    further QPs then go to the interior point too.
//! 4. **Handing over.** In `sqp` mode under `auto`, the interior point's QP number
//!    `sqp_ipm_qps` of a solve (not after the active set failed one) hands the solve's further
//!    QPs to the active set, started from the rows the interior point found active: far from
//!    the solution the active set's first QPs change many rows, near it, started from the right
//!    rows, it takes an iteration or two where the interior point takes six to ten. In `rti`
//!    mode under `auto` the interior point's active rows start the next step's working set.
//! 5. **Warm duals.** A later QP of a solve, near a solution (the last KKT test at most
//!    `qp_dual_warm_kkt`), starts the interior point from the iterate's multipliers (each kept at
//!    least `qp_dual_warm_floor`); where that start fails, a cold start solves it, so the warm
//!    start never costs a QP that a cold start solves.
//! 6. **Corrections.** A second-order correction's QP has the matrices of the QP before it:
//!    the active set resumes from its factors where it solved that QP.
//! 7. **Duals on the bounds.** With `rti_duals_on_bounds`, the interior point starts an `rti`
//!    step's first QP from its cold start but for the sides on their bounds, which take the
//!    shifted solution's multipliers ([`RiccatiIpm::set_duals_on_bounds`]); where that start
//!    fails, a cold start solves it, as in rule 5.

use std::time::Instant;

use nalgebra::SVector;

use super::active::{ActiveSetQp, ActiveSetSettings, WarmSet};
use super::ipm::{IpmSettings, RiccatiIpm};
use super::riccati::VecZ;
use super::{OcpQp, QpError, QpInfo, QpSolution, QpSolver, QpStatus, MAX_SIDES};
use crate::config::{Mode, QpSolverKind};

/// What the choice between the solvers reads (the NMPC's settings hand them over).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DispatchSettings {
    /// The solver, or `auto`.
    pub qp_solver: QpSolverKind,
    /// The SQP's mode: the rules of `auto` differ between `rti` and `sqp`.
    pub mode: Mode,
    /// The interior point's settings.
    pub ipm: IpmSettings,
    /// The active set's settings.
    pub active: ActiveSetSettings,
    /// Rule 1: the most rows of a shifted working set that `auto` gives the active set in rti.
    pub rti_active_set_rows: usize,
    /// Rule 2: the active set's iterations over one rti step's QPs under `auto`.
    pub rti_active_set_max_iterations: u32,
    /// Rule 4: the interior point's QP of an sqp solve that hands over (0: never).
    pub sqp_ipm_qps: u32,
    /// Rule 5: the least a warm dual keeps (0: no warm duals).
    pub qp_dual_warm_floor: f64,
    /// Rule 5: the largest KKT residual at which a QP starts from the iterate's multipliers.
    pub qp_dual_warm_kkt: f64,
    /// Rule 7: an rti step's first QP starts the interior point's sides on their bounds from
    /// the shifted solution's multipliers.
    pub rti_duals_on_bounds: bool,
}

/// How a QP of a solve starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpStart {
    /// The solve's first QP: the active set from the guess's working set.
    First,
    /// A further QP at a new iterate: the active set from its last working set.
    Next,
    /// A second-order correction's QP (rule 6).
    Correction,
}

/// An iterate's multipliers: per stage the rows' (by side) and the transitions'.
pub type Duals<'a, const NX: usize> = (&'a [[f64; MAX_SIDES]], &'a [SVector<f64, NX>]);

/// What the caller knows about the SQP when it asks for a QP.
#[derive(Clone, Copy, Debug)]
pub struct QpCall<'a, const NX: usize = { mca_model::NX4 }> {
    /// How the QP starts.
    pub start: QpStart,
    /// SQP iterations of this solve so far (the QP to solve is number `iteration + 1`).
    pub iteration: u32,
    /// The last KKT test's largest residual (infinite before any).
    pub kkt: f64,
    /// The iterate's multipliers (rows and transitions), where it has any.
    pub duals: Option<Duals<'a, NX>>,
}

impl<const NX: usize> Default for QpCall<'_, NX> {
    fn default() -> Self {
        Self {
            start: QpStart::First,
            iteration: 0,
            kkt: f64::INFINITY,
            duals: None,
        }
    }
}

/// Both QP solvers and the choice between them (the module's rules).
#[derive(Clone, Debug)]
pub struct QpDispatch<
    const NX: usize = { mca_model::NX4 },
    const NU: usize = { mca_model::NU4 },
    const NZ: usize = { mca_model::NX4 + mca_model::NU4 },
> {
    settings: DispatchSettings,
    ipm: RiccatiIpm<NX, NU, NZ>,
    active: ActiveSetQp<NX, NU, NZ>,
    /// The solver whose solution is the last QP's.
    solved_by: QpSolverKind,
    /// How the next solve's first QP starts the active set (from the guess).
    first_warm: WarmSet,
    /// This solve's: whether its QPs go to the active set first, whether the active set failed
    /// one, its iterations left (rule 2), and whether its factors are the last QP's (rule 6).
    active_first: bool,
    active_failed: bool,
    budget: u32,
    factors_current: bool,
    /// Active-set failures, and QPs solved by the interior point and by the active set.
    fallbacks: u64,
    solves: (u64, u64),
}

impl<const NX: usize, const NU: usize, const NZ: usize> QpDispatch<NX, NU, NZ> {
    /// Both solvers for the QPs of horizon `n` of the dynamics `(ad, bd)`.
    pub fn new(
        n: usize,
        ad: &nalgebra::SMatrix<f64, NX, NX>,
        bd: &nalgebra::SMatrix<f64, NX, NU>,
        settings: DispatchSettings,
    ) -> Result<Self, QpError> {
        let ipm = RiccatiIpm::<NX, NU, NZ>::new(n, ad, bd, settings.ipm);
        let mut active = ActiveSetQp::<NX, NU, NZ>::new(n, settings.active);
        active.set_transitions(ad, bd);
        active.warm = WarmSet::Empty;
        Ok(Self {
            settings,
            ipm,
            active,
            solved_by: QpSolverKind::Ipm,
            first_warm: WarmSet::FromData,
            active_first: false,
            active_failed: false,
            budget: u32::MAX,
            factors_current: false,
            fallbacks: 0,
            solves: (0, 0),
        })
    }

    /// New settings (the solvers' memory kept).
    pub fn set_settings(&mut self, settings: DispatchSettings) {
        self.ipm.settings = settings.ipm;
        self.active.settings = settings.active;
        self.settings = settings;
    }

    /// How the next solve's first QP starts the active set: [`WarmSet::Shift`] after a shifted
    /// guess, [`WarmSet::Empty`] after a cold one, [`WarmSet::FromData`] otherwise.
    pub fn set_first_warm(&mut self, warm: WarmSet) {
        self.first_warm = warm;
    }

    /// The QP's matrices changed: the active set's factors are no longer its (rule 6).
    pub fn matrices_changed(&mut self) {
        self.factors_current = false;
    }

    /// Starts a solve: who takes its QPs first (rule 1), and the active set's budget (rule 2).
    pub fn begin_solve(&mut self) {
        self.active_first = self.uses_active_set();
        self.active_failed = false;
        self.budget = if self.rti_auto() {
            self.settings
                .active
                .max_iterations
                .min(self.settings.rti_active_set_max_iterations)
        } else {
            u32::MAX
        };
    }

    /// Solves `qp` by the rules; the iterations are those of every attempt.
    pub fn solve_with(
        &mut self,
        qp: &OcpQp<NX, NU, NZ>,
        deadline: Option<Instant>,
        call: QpCall<NX>,
    ) -> QpInfo {
        let warm = match call.start {
            QpStart::First => self.first_warm,
            QpStart::Next => WarmSet::Keep,
            QpStart::Correction if self.factors_current => WarmSet::SameMatrices,
            QpStart::Correction => WarmSet::Keep,
        };
        let mut iterations = 0;
        let mut solved = None;
        if self.active_first && self.budget > 0 {
            self.active.warm = warm;
            let r = self.active.solve_within(qp, deadline, self.budget);
            iterations += r.iterations;
            self.budget = self.budget.saturating_sub(r.iterations);
            match r.status {
                QpStatus::Solved | QpStatus::AlmostSolved | QpStatus::Deadline => solved = Some(r),
                // rule 3
                _ => {
                    self.fallbacks += 1;
                    self.active_failed = true;
                    if self.rti_auto() {
                        self.active_first = false;
                    }
                }
            }
        }
        self.solved_by = if solved.is_some() {
            QpSolverKind::ActiveSet
        } else {
            QpSolverKind::Ipm
        };
        let mut info = match solved {
            Some(r) => r,
            None => {
                // rule 5
                let duals = call.duals.filter(|_| {
                    self.settings.qp_dual_warm_floor > 0.0
                        && call.iteration > 0
                        && call.kkt <= self.settings.qp_dual_warm_kkt
                });
                // rule 7
                let on_bounds = call.duals.filter(|_| {
                    duals.is_none()
                        && self.settings.rti_duals_on_bounds
                        && self.settings.mode == Mode::Rti
                        && call.iteration == 0
                });
                let mut r = match on_bounds {
                    Some((lam, pi)) => {
                        self.zero_primal(qp);
                        self.ipm.set_duals_on_bounds(lam, pi);
                        self.ipm.solve(qp, deadline)
                    }
                    None => self.solve_ipm(qp, duals, deadline),
                };
                iterations += r.iterations;
                if (duals.is_some() || on_bounds.is_some())
                    && matches!(
                        r.status,
                        QpStatus::MaxIterations | QpStatus::Infeasible | QpStatus::NonFinite
                    )
                {
                    r = self.solve_ipm(qp, None, deadline);
                    iterations += r.iterations;
                }
                r
            }
        };
        info.iterations = iterations;
        if matches!(
            info.status,
            QpStatus::Solved | QpStatus::AlmostSolved | QpStatus::MaxIterations
        ) {
            if self.solved_by == QpSolverKind::Ipm {
                // rule 4: the rows the interior point found active start the active set
                let rti_next = self.rti_auto() && self.settings.rti_active_set_rows > 0;
                let hand_over = self.sqp_hands_over(call.iteration + 1);
                if rti_next || hand_over {
                    let ipm = &self.ipm;
                    self.active.set_working_set(|k, s| ipm.active_sides(k, s));
                }
                self.active_first |= hand_over;
            }
            match self.solved_by {
                QpSolverKind::ActiveSet => self.solves.1 += 1,
                _ => self.solves.0 += 1,
            }
        }
        self.factors_current =
            self.solved_by == QpSolverKind::ActiveSet && self.active.has_factors();
        info
    }

    /// The last QP's solution, from the solver that solved it.
    pub fn solution(&self) -> &QpSolution<NX, NZ> {
        match self.solved_by {
            QpSolverKind::ActiveSet => self.active.solution(),
            // `solved_by` is a solver, never `Auto`
            QpSolverKind::Ipm | QpSolverKind::Auto => self.ipm.solution(),
        }
    }

    /// Whether the active set solved the last QP and holds its factors (a correction's QP then
    /// resumes from them, rule 6).
    pub fn factors_current(&self) -> bool {
        self.factors_current
    }

    /// The solver that solved the last QP ([`QpSolverKind::Ipm`] or
    /// [`QpSolverKind::ActiveSet`]).
    pub fn solved_by(&self) -> QpSolverKind {
        self.solved_by
    }

    /// QPs the active set failed and the interior point solved (rule 3), since set-up.
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// QPs solved (a solution taken) by the interior point and by the active set, since set-up.
    pub fn solves(&self) -> (u64, u64) {
        self.solves
    }

    /// Rule 4 in sqp mode: whether the interior point's QP number `qp` (from 1) hands over.
    fn sqp_hands_over(&self, qp: u32) -> bool {
        self.settings.qp_solver == QpSolverKind::Auto
            && self.settings.mode == Mode::Sqp
            && self.settings.sqp_ipm_qps > 0
            && qp >= self.settings.sqp_ipm_qps
            && !self.active_failed
    }

    /// Whether `auto` chooses per step of rti mode.
    fn rti_auto(&self) -> bool {
        self.settings.qp_solver == QpSolverKind::Auto && self.settings.mode == Mode::Rti
    }

    /// Rule 1.
    fn uses_active_set(&self) -> bool {
        match self.settings.qp_solver {
            QpSolverKind::ActiveSet => true,
            QpSolverKind::Ipm => false,
            QpSolverKind::Auto => {
                self.first_warm == WarmSet::Shift
                    && match self.settings.mode {
                        Mode::Sqp => true,
                        Mode::Rti => {
                            let most = self.settings.rti_active_set_rows;
                            most > 0 && self.active.shifted_size() <= most
                        }
                    }
            }
        }
    }

    /// The interior point's next solve starts from a zero step.
    fn zero_primal(&mut self, qp: &OcpQp<NX, NU, NZ>) {
        for k in 0..=qp.horizon() {
            self.ipm.set_primal(k, &VecZ::<NZ>::zeros());
        }
    }

    /// One interior-point solve from a zero step, its duals from `duals` where given (rule 5),
    /// else from the solver's cold start.
    fn solve_ipm(
        &mut self,
        qp: &OcpQp<NX, NU, NZ>,
        duals: Option<Duals<'_, NX>>,
        deadline: Option<Instant>,
    ) -> QpInfo {
        self.zero_primal(qp);
        if let Some((lam, pi)) = duals {
            self.ipm
                .set_duals(lam, pi, self.settings.qp_dual_warm_floor);
        }
        self.ipm.solve(qp, deadline)
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize> QpSolver<NX, NU, NZ>
    for QpDispatch<NX, NU, NZ>
{
    /// The first QP of a solve, without multipliers: [`QpDispatch::begin_solve`] and
    /// [`QpDispatch::solve_with`] with the default call.
    fn solve(&mut self, qp: &OcpQp<NX, NU, NZ>, deadline: Option<Instant>) -> QpInfo {
        self.begin_solve();
        self.solve_with(qp, deadline, QpCall::default())
    }

    fn solution(&self) -> &QpSolution<NX, NZ> {
        QpDispatch::solution(self)
    }
}
