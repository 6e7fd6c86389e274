//! The implicit NMPC as a controller, with the warm starts that need no explicit table.

use mca_implicit::{NmpcProblem, NmpcSettings, NmpcSolver, SetupError, SolveReport, SolveStatus};
use mca_model::{Config, Constraints, Input, Output, State};

use crate::{Controller, StepReport, StepStatus};

/// The initial guess handed to the NMPC each step (spec section 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WarmStart {
    /// All inputs zero, states rolled out.
    Cold,
    /// The previous step's first input held over the horizon, states rolled out.
    HoldFirst,
    /// The previous solution shifted by one step (primal and dual), last stage repeated.
    Shift,
}

impl WarmStart {
    /// The name used on the command line and in summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Cold => "cold",
            Self::HoldFirst => "hold-first",
            Self::Shift => "shift",
        }
    }
}

/// Maps a solver status to a step status.
pub fn step_status(s: SolveStatus) -> StepStatus {
    match s {
        SolveStatus::Converged => StepStatus::Converged,
        SolveStatus::MaxIterations => StepStatus::MaxIterations,
        SolveStatus::Deadline => StepStatus::Deadline,
        SolveStatus::Infeasible => StepStatus::Infeasible,
        SolveStatus::NonFinite => StepStatus::NonFinite,
    }
}

/// The implicit NMPC controller.
///
/// Fallbacks: a non-finite state or reference keeps the previous command; an `Infeasible` or
/// `NonFinite` solve commands the previous solution's next input (the shifted solution), or zero
/// without one; `MaxIterations` and `Deadline` use the best iterate. The command is always clamped
/// into the input bounds.
#[derive(Clone, Debug)]
pub struct NmpcController {
    solver: NmpcSolver,
    strategy: WarmStart,
    constraints: Constraints,
    has_previous: bool,
    previous_first: Input,
    previous_next: Input,
    last: Option<SolveReport>,
}

impl NmpcController {
    /// The controller of a configuration, with explicit settings and strategy.
    pub fn new(
        cfg: &Config,
        settings: NmpcSettings,
        strategy: WarmStart,
    ) -> Result<Self, SetupError> {
        Ok(Self {
            solver: NmpcSolver::new(NmpcProblem::new(cfg), settings)?,
            strategy,
            constraints: Constraints::new(cfg),
            has_previous: false,
            previous_first: Input::zeros(),
            previous_next: Input::zeros(),
            last: None,
        })
    }

    /// The solver (its solution, settings).
    pub fn solver(&self) -> &NmpcSolver {
        &self.solver
    }

    /// Mutable access to the solver (e.g. to change its settings).
    pub fn solver_mut(&mut self) -> &mut NmpcSolver {
        &mut self.solver
    }

    /// The report of the last solve.
    pub fn last_report(&self) -> Option<&SolveReport> {
        self.last.as_ref()
    }

    fn prepare_guess(&mut self, x: &State) {
        match (self.strategy, self.has_previous) {
            (WarmStart::Shift, true) => self.solver.shift(),
            (WarmStart::HoldFirst, true) => {
                let u0 = self.previous_first;
                let (_, u) = self.solver.guess_mut();
                u.iter_mut().for_each(|u| *u = u0);
                self.solver.rollout(x);
            }
            _ => {
                let (_, u) = self.solver.guess_mut();
                u.iter_mut().for_each(|u| u.fill(0.0));
                self.solver.rollout(x);
            }
        }
    }
}

impl Controller for NmpcController {
    fn name(&self) -> &'static str {
        "nmpc"
    }

    fn strategy(&self) -> Option<&str> {
        Some(self.strategy.as_str())
    }

    fn mode(&self) -> Option<&str> {
        Some(self.solver.settings().mode.as_str())
    }

    fn step(&mut self, x: &State, reference: &[Output], u: &mut Input) -> StepReport {
        let finite = x.iter().all(|v| v.is_finite())
            && !reference.is_empty()
            && reference.iter().all(|r| r.iter().all(|v| v.is_finite()));
        if !finite {
            let clamped = self.constraints.clamp_input(u);
            return StepReport::simple(StepStatus::NonFinite, clamped);
        }
        self.prepare_guess(x);
        let rep = self.solver.solve(x, reference);
        self.last = Some(rep);
        let status = step_status(rep.status);
        match rep.status {
            SolveStatus::Converged | SolveStatus::MaxIterations | SolveStatus::Deadline => {
                let sol = self.solver.inputs();
                *u = sol[0];
                self.previous_first = sol[0];
                self.previous_next = if sol.len() > 1 { sol[1] } else { sol[0] };
                self.has_previous = true;
            }
            SolveStatus::Infeasible | SolveStatus::NonFinite => {
                *u = if self.has_previous {
                    self.previous_next
                } else {
                    Input::zeros()
                };
                // the next step starts afresh
                self.has_previous = false;
            }
        }
        let clamped = self.constraints.clamp_input(u);
        StepReport {
            status,
            iterations: Some(rep.iterations),
            qp_iterations: Some(rep.qp_iterations),
            clamped,
            explicit_miss: false,
        }
    }

    fn reset(&mut self) {
        self.has_previous = false;
        self.previous_first = Input::zeros();
        self.previous_next = Input::zeros();
        self.last = None;
    }
}
