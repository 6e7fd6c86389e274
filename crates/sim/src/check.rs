//! Every step's solution checked by an independent solver (`mca compare --check`).
//!
//! [`Checked`] wraps a controller: after each step whose solve converged, it hands the solver's
//! point to [`mca_implicit::oracle::check_solution`], which solves the QP at that point with
//! Clarabel. At a KKT point of the OCP that QP's solution is the zero step; the objective
//! Clarabel's step gains is how far the returned point is from the optimum of the OCP's local
//! model. A gain above [`CHECK_TOLERANCE`] of the objective counts as a failed check. Off the real-time
//! path (it allocates, and a check takes longer than the solve): the step times of a checked run
//! include it.

use mca_cueing::supervisor::Rung;
use mca_cueing::{Controller, StepReport, StepStatus};
use mca_implicit::oracle::check_solution;
use mca_implicit::Mode;
use mca_model::{Input, Output, State};

/// The largest suboptimality ([`mca_implicit::oracle::SolutionCheck::suboptimality`]) a checked
/// solution may show, relative to `1 + objective`. Measured on multi-event: converged solves at
/// most 4e-7; solves stopped after one SQP iteration 2e-3 to 10^3.
pub const CHECK_TOLERANCE: f64 = 1e-5;

/// What the checks of a run found.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct CheckStats {
    /// Steps whose converged solution was checked.
    pub checked: usize,
    /// Steps due for a check but not checked: the solve did not converge (its status says why), the mode is `rti`
    /// (one QP a step, not a solution), or no solver.
    pub unchecked: usize,
    /// Checks Clarabel could not solve (counted as failed).
    pub oracle_failures: usize,
    /// Checks whose suboptimality exceeded [`CHECK_TOLERANCE`] (failures included).
    pub failed: usize,
    /// The largest suboptimality over the checks.
    pub max_suboptimality: f64,
    /// The largest step in the first input (the command) over the checks.
    pub max_first_input_step: f64,
    /// The largest step in any input over the checks.
    pub max_input_step: f64,
    /// The largest step in any state over the checks.
    pub max_state_step: f64,
    /// The controller's step (counted from 0 over the steps it was asked for) with the largest
    /// suboptimality, or the last that Clarabel could not solve.
    pub worst_step: Option<usize>,
}

impl CheckStats {
    /// Whether every checked step passed.
    pub fn passed(&self) -> bool {
        self.failed == 0
    }
}

/// A controller whose converged solutions are checked against Clarabel after every step.
pub struct Checked<'a> {
    inner: &'a mut dyn Controller,
    every: usize,
    step: usize,
    /// The checks so far.
    pub stats: CheckStats,
}

impl<'a> Checked<'a> {
    /// Wraps `inner`, checking every `every`-th step (every step for 1; 0 is taken as 1).
    pub fn new(inner: &'a mut dyn Controller, every: usize) -> Self {
        Self {
            inner,
            every: every.max(1),
            step: 0,
            stats: CheckStats::default(),
        }
    }

    fn check(&mut self) {
        let Some(solver) = self.inner.nmpc_solver_mut() else {
            self.stats.unchecked += 1;
            return;
        };
        let c = check_solution(solver);
        let s = &mut self.stats;
        s.checked += 1;
        if !c.solved {
            s.oracle_failures += 1;
            s.failed += 1;
            s.worst_step = Some(self.step);
            return;
        }
        if c.suboptimality.is_nan() || c.suboptimality > CHECK_TOLERANCE {
            s.failed += 1;
        }
        if c.suboptimality > s.max_suboptimality || s.worst_step.is_none() {
            s.worst_step = Some(self.step);
            s.max_suboptimality = c.suboptimality;
        }
        s.max_first_input_step = s.max_first_input_step.max(c.first_input_step);
        s.max_input_step = s.max_input_step.max(c.max_input_step);
        s.max_state_step = s.max_state_step.max(c.max_state_step);
    }
}

impl Controller for Checked<'_> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn strategy(&self) -> Option<mca_cueing::nmpc::WarmStart> {
        self.inner.strategy()
    }

    fn mode(&self) -> Option<mca_implicit::Mode> {
        self.inner.mode()
    }

    fn step(&mut self, x: &State, reference: &[Output], u: &mut Input) -> StepReport {
        let rep = self.inner.step(x, reference, u);
        if self.step.is_multiple_of(self.every) {
            if rep.status == StepStatus::Converged && self.inner.mode() == Some(Mode::Sqp) {
                self.check();
            } else {
                self.stats.unchecked += 1;
            }
        }
        self.step += 1;
        rep
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    fn fallback(&mut self, rung: Rung, x: &State, u: &mut Input) -> bool {
        self.inner.fallback(rung, x, u)
    }

    fn nmpc_solver_mut(&mut self) -> Option<&mut mca_implicit::NmpcSolver> {
        self.inner.nmpc_solver_mut()
    }

    fn force_deadline(&mut self, on: bool) {
        self.inner.force_deadline(on);
    }
}
