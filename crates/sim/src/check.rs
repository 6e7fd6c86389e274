//! Every step's solution checked by an independent solver (`mca compare --check`).
//!
//! [`Checker`] runs after each step (outside its timing): where the step's solve converged, it
//! hands the solver's point to [`mca_implicit::oracle::check_solution`], which solves the QP at
//! that point with Clarabel. At a KKT point of the OCP that QP's solution is the zero step; the
//! objective Clarabel's step gains is how far the returned point is from the optimum of the OCP's
//! local model. A gain above [`CHECK_TOLERANCE`] of the objective counts as a failed check, unless
//! Clarabel's step is within [`CHECK_STEP_TOLERANCE`] in every entry (one point). Off the
//! real-time path: it allocates, and a check takes longer than the solve.

use mca_cueing::{Controller, StepStatus};
use mca_implicit::oracle::check_solution;
use mca_implicit::{AnySolverMut, Mode};

use crate::Row;

/// The largest suboptimality ([`mca_implicit::oracle::SolutionCheck::suboptimality`]) a checked
/// solution may show, relative to `1 + objective`. Measured on multi-event: converged solves at
/// most 4e-7; solves stopped after one SQP iteration 3e-3 to 0.9.
pub const CHECK_TOLERANCE: f64 = 1e-5;

/// The largest entry of Clarabel's step (any input or state, over the horizon) with which a
/// check passes whatever its suboptimality: the two solutions are then one point. The active-set
/// QP keeps soft rows hard, and its solutions can end 1e-9 outside a soft side, where the
/// penalty's slope (1000 times the row's weight) makes Clarabel's step of 5e-8 gain 1.6e-5 of a
/// small objective (multi-event, shift); a solve stopped short moves by 1e-3 or more.
pub const CHECK_STEP_TOLERANCE: f64 = 1e-6;

/// What the checks of a run found.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CheckStats {
    /// Steps whose converged solution was checked.
    pub checked: usize,
    /// Steps due for a check but not checked: the solve did not converge (its status says why),
    /// the mode is `rti` (one QP a step, not a solution), or no solver.
    pub unchecked: usize,
    /// Checks Clarabel could not solve (counted as failed).
    pub oracle_failures: usize,
    /// Checks failed: suboptimality above [`CHECK_TOLERANCE`] with a step above
    /// [`CHECK_STEP_TOLERANCE`], or Clarabel's failure.
    pub failed: usize,
    /// Checks passed as one point (a step within [`CHECK_STEP_TOLERANCE`]) whose suboptimality
    /// exceeded [`CHECK_TOLERANCE`].
    pub equal_points: usize,
    /// The largest suboptimality over the checks.
    #[serde(deserialize_with = "crate::metrics::f64_or_nan")]
    pub max_suboptimality: f64,
    /// The largest step in the first input (the command) over the checks.
    #[serde(deserialize_with = "crate::metrics::f64_or_nan")]
    pub max_first_input_step: f64,
    /// The largest step in any input over the checks.
    #[serde(deserialize_with = "crate::metrics::f64_or_nan")]
    pub max_input_step: f64,
    /// The largest step in any state over the checks.
    #[serde(deserialize_with = "crate::metrics::f64_or_nan")]
    pub max_state_step: f64,
    /// The step with the largest suboptimality, or the last that Clarabel could not solve.
    pub worst_step: Option<usize>,
}

impl CheckStats {
    /// Whether every checked step passed.
    pub fn passed(&self) -> bool {
        self.failed == 0
    }
}

/// Checks the converged solutions of a closed loop against Clarabel: call
/// [`Self::after_step`] after each step (the `on_step` of [`crate::simulate`], outside the
/// step's timing).
#[derive(Clone, Debug)]
pub struct Checker {
    every: usize,
    /// The checks so far.
    pub stats: CheckStats,
}

impl Checker {
    /// A checker of every `every`-th step (every step for 1; 0 is taken as 1).
    pub fn new(every: usize) -> Self {
        Self {
            every: every.max(1),
            stats: CheckStats::default(),
        }
    }

    /// Checks step `k` (its `row`) where it is due: the controller's solve converged in `sqp`
    /// mode, and its solver still holds that solution.
    pub fn after_step(&mut self, k: usize, row: &Row, controller: &mut dyn Controller) {
        if !k.is_multiple_of(self.every) {
            return;
        }
        let converged = row.report.status == StepStatus::Converged;
        let sqp = controller.mode() == Some(Mode::Sqp);
        match controller.nmpc_solver_mut() {
            Some(solver) if converged && sqp => self.check(k, solver),
            _ => self.stats.unchecked += 1,
        }
    }

    fn check(&mut self, k: usize, solver: AnySolverMut<'_>) {
        let c = match solver {
            AnySolverMut::Four(s) => check_solution(s),
            AnySolverMut::Six(s) => check_solution(s),
        };
        let s = &mut self.stats;
        s.checked += 1;
        if !c.solved {
            s.oracle_failures += 1;
            s.failed += 1;
            s.worst_step = Some(k);
            return;
        }
        let gains = c.suboptimality.is_nan() || c.suboptimality > CHECK_TOLERANCE;
        let step = c.max_input_step.max(c.max_state_step);
        let moves = step.is_nan() || step > CHECK_STEP_TOLERANCE;
        if gains && moves {
            s.failed += 1;
        } else if gains {
            s.equal_points += 1;
        }
        if c.suboptimality > s.max_suboptimality || s.worst_step.is_none() {
            s.worst_step = Some(k);
            s.max_suboptimality = c.suboptimality;
        }
        s.max_first_input_step = s.max_first_input_step.max(c.first_input_step);
        s.max_input_step = s.max_input_step.max(c.max_input_step);
        s.max_state_step = s.max_state_step.max(c.max_state_step);
    }
}
