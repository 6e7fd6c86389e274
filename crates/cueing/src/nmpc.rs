//! The implicit NMPC as a controller, alone (`nmpc`) or warm-started by the explicit table
//! (`hybrid`, the paper's scheme), with the warm-start strategies of spec section 4.

use mca_explicit::{Lookup, Table};
use mca_implicit::{
    NmpcProblem, NmpcSettings, NmpcSolver, SetupError, SolveReport, SolveStatus, WarmSet,
};
use mca_model::{Config, Constraints, Input, Output, State, NU};

use crate::supervisor::Rung;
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
    /// The explicit law's first input held over the horizon (needs a table).
    HybridFirst,
    /// Every explicit input `k` held for `Ts_e / Ts` steps (needs a table).
    HybridAll,
}

impl WarmStart {
    /// The name used on the command line and in summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Cold => "cold",
            Self::HoldFirst => "hold-first",
            Self::Shift => "shift",
            Self::HybridFirst => "hybrid-first",
            Self::HybridAll => "hybrid-all",
        }
    }

    /// Every strategy, in the order of the paper's comparison.
    pub const ALL: [WarmStart; 5] = [
        Self::Cold,
        Self::HoldFirst,
        Self::HybridFirst,
        Self::HybridAll,
        Self::Shift,
    ];

    /// Whether the strategy reads the explicit table.
    pub fn uses_table(self) -> bool {
        matches!(self, Self::HybridFirst | Self::HybridAll)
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

/// The implicit NMPC controller, optionally with the explicit table (the hybrid controller).
///
/// Each step with a table, the parameter `[x0[0..8], r_long, r_lat]` is located in it; the
/// `hybrid-*` strategies build their guess from the explicit inputs, and a miss falls back to
/// `hold-first` for that step (counted in the report).
///
/// The command of a step is the solution's first input for `Converged`, the best iterate's for
/// `MaxIterations` and `Deadline`, and zero (not usable) for `Infeasible` and `NonFinite`; the
/// supervisor ([`crate::supervisor`]) decides what is sent, asking [`Controller::fallback`] for
/// the table's law (hybrid) and the previous plan's input for this step (the last converged
/// solution, `k` steps on). The command is always clamped into the input bounds.
#[derive(Clone, Debug)]
pub struct NmpcController {
    solver: NmpcSolver,
    strategy: WarmStart,
    constraints: Constraints,
    table: Option<Table>,
    /// Steps of `Ts` per explicit step `Ts_e`.
    hold_steps: usize,
    param: Vec<f64>,
    explicit_u: Vec<f64>,
    has_previous: bool,
    previous_first: Input,
    last: Option<SolveReport>,
    /// The inputs of the last converged solve, and how many steps ago it was made.
    plan: Vec<Input>,
    plan_age: usize,
    has_plan: bool,
    inside: bool,
    budget: Option<std::time::Duration>,
    forced: bool,
}

impl NmpcController {
    /// The controller of a configuration, with explicit settings and strategy.
    pub fn new(
        cfg: &Config,
        settings: NmpcSettings,
        strategy: WarmStart,
    ) -> Result<Self, SetupError> {
        let hold_steps = (cfg.explicit.ts_s / cfg.platform.ts_s).round().max(1.0) as usize;
        Ok(Self {
            solver: NmpcSolver::new(NmpcProblem::new(cfg)?, settings)?,
            strategy,
            constraints: Constraints::new(cfg),
            table: None,
            hold_steps,
            param: Vec::new(),
            explicit_u: Vec::new(),
            has_previous: false,
            previous_first: Input::zeros(),
            last: None,
            plan: vec![Input::zeros(); cfg.horizon()],
            plan_age: 0,
            has_plan: false,
            inside: false,
            budget: settings.time_budget,
            forced: false,
        })
    }

    /// The hybrid controller: the NMPC with the explicit table (any strategy; the `hybrid-*`
    /// ones read the table for their guess, every one uses it for its fallback).
    pub fn hybrid(
        cfg: &Config,
        settings: NmpcSettings,
        strategy: WarmStart,
        table: Table,
    ) -> Result<Self, SetupError> {
        let mut c = Self::new(cfg, settings, strategy)?;
        c.param = vec![0.0; table.n_p];
        c.explicit_u = vec![0.0; table.n_u];
        c.table = Some(table);
        Ok(c)
    }

    /// Locates the step's parameter in the table; true when inside (its inputs are then in
    /// `explicit_u`).
    fn locate(&mut self, x: &State, r: &Output) -> bool {
        let Some(t) = &self.table else {
            return false;
        };
        let nx = t.n_p.saturating_sub(2).min(self.param.len()).min(8);
        for i in 0..nx {
            self.param[i] = x[i];
        }
        if self.param.len() >= nx + 2 {
            self.param[nx] = r[0];
            self.param[nx + 1] = r[1];
        }
        matches!(
            t.evaluate(&self.param, &mut self.explicit_u),
            Lookup::Inside(_)
        )
    }

    /// The explicit law's input `k` of its horizon (the last one beyond it).
    pub fn explicit_input(&self, k: usize) -> Input {
        let mut u = Input::zeros();
        let n = self.explicit_u.len() / NU;
        if n > 0 {
            let k = k.min(n - 1);
            for j in 0..NU {
                u[j] = self.explicit_u[k * NU + j];
            }
        }
        u
    }

    /// Locates `(x, r)` in the table and builds the strategy's guess (as a step would); returns
    /// whether the parameter was inside the table. For tests and inspection.
    pub fn guess_for(&mut self, x: &State, r: &Output) -> bool {
        let inside = self.locate(x, r);
        self.prepare_guess(x, inside);
        inside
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

    /// Builds the guess of the strategy for the measured state `x` (states rolled out from `x`
    /// where the strategy names only inputs). `inside`: the table located this step's parameter.
    /// Returns whether the strategy fell back because of a table miss.
    pub fn prepare_guess(&mut self, x: &State, inside: bool) -> bool {
        let hold = |c: &mut Self, u0: Input| {
            let (_, u) = c.solver.guess_mut();
            u.iter_mut().for_each(|u| *u = u0);
            c.solver.rollout(x);
        };
        let mut miss = false;
        match self.strategy {
            WarmStart::Shift if self.has_previous => self.solver.shift(),
            WarmStart::HybridFirst | WarmStart::HybridAll if inside => {
                let all = self.strategy == WarmStart::HybridAll;
                let steps = self.hold_steps;
                // the explicit inputs (at most 16 explicit steps are kept on the stack; a longer
                // explicit horizon holds its 16th input)
                let ne = (self.explicit_u.len() / NU).clamp(1, 16);
                let mut inputs = [Input::zeros(); 16];
                for (k, v) in inputs.iter_mut().enumerate().take(ne) {
                    *v = self.explicit_input(k);
                }
                let (_, u) = self.solver.guess_mut();
                for (k, u) in u.iter_mut().enumerate() {
                    *u = if all {
                        inputs[(k / steps).min(ne - 1)]
                    } else {
                        inputs[0]
                    };
                }
                self.solver.rollout(x);
            }
            WarmStart::HoldFirst | WarmStart::HybridFirst | WarmStart::HybridAll
                if self.has_previous =>
            {
                miss = self.strategy.uses_table();
                hold(self, self.previous_first);
            }
            s => {
                miss = s.uses_table();
                hold(self, Input::zeros());
            }
        }
        // the active-set QP's working set follows the guess: the shifted one for `shift`, none
        // for `cold`, else the rows the (rolled-out) guess makes active, which for the hybrid
        // strategies are the explicit law's saturated inputs and the states its rollout puts
        // on their limits
        self.solver.set_qp_warm_start(match self.strategy {
            WarmStart::Shift if self.has_previous => WarmSet::Shift,
            WarmStart::Cold => WarmSet::Empty,
            _ => WarmSet::FromData,
        });
        miss
    }
}

impl Controller for NmpcController {
    fn name(&self) -> &'static str {
        if self.table.is_some() {
            "hybrid"
        } else {
            "nmpc"
        }
    }

    fn strategy(&self) -> Option<&str> {
        Some(self.strategy.as_str())
    }

    fn mode(&self) -> Option<&str> {
        Some(self.solver.settings().mode.as_str())
    }

    fn step(&mut self, x: &State, reference: &[Output], u: &mut Input) -> StepReport {
        self.plan_age = self.plan_age.saturating_add(1);
        self.inside = false;
        let finite = x.iter().all(|v| v.is_finite())
            && !reference.is_empty()
            && reference.iter().all(|r| r.iter().all(|v| v.is_finite()));
        if !finite {
            u.fill(0.0);
            return StepReport::simple(StepStatus::NonFinite, false);
        }
        let inside = self.locate(x, &reference[0]);
        self.inside = inside;
        let miss = self.prepare_guess(x, inside) || (self.table.is_some() && !inside);
        let rep = self.solver.solve(x, reference);
        self.last = Some(rep);
        let status = step_status(rep.status);
        let usable = matches!(
            rep.status,
            SolveStatus::Converged | SolveStatus::MaxIterations | SolveStatus::Deadline
        );
        let converged = rep.status == SolveStatus::Converged;
        if usable {
            // the solution, or the best iterate of a solve cut short
            *u = self.solver.inputs()[0];
        } else {
            u.fill(0.0);
        }
        if converged || (usable && self.table.is_none()) {
            self.previous_first = self.solver.inputs()[0];
            self.has_previous = true;
        } else if !usable {
            // the next step starts afresh
            self.has_previous = false;
        }
        if converged {
            self.plan.copy_from_slice(self.solver.inputs());
            self.plan_age = 0;
            self.has_plan = true;
        }
        let clamped = self.constraints.clamp_input(u);
        StepReport {
            status,
            iterations: Some(rep.iterations),
            qp_iterations: Some(rep.qp_iterations),
            clamped,
            explicit_miss: self.table.is_some() && miss,
        }
    }

    fn fallback(&mut self, rung: Rung, _x: &State, u: &mut Input) -> bool {
        match rung {
            Rung::Table if self.table.is_some() && self.inside => {
                *u = self.explicit_input(0);
            }
            Rung::PreviousPlan if self.has_plan && self.plan_age < self.plan.len() => {
                *u = self.plan[self.plan_age];
            }
            _ => return false,
        }
        self.constraints.clamp_input(u);
        true
    }

    fn force_deadline(&mut self, on: bool) {
        if on == self.forced {
            return;
        }
        self.forced = on;
        let mut s = *self.solver.settings();
        s.time_budget = if on {
            Some(std::time::Duration::ZERO)
        } else {
            self.budget
        };
        // the same settings but the budget: valid
        let _ = self.solver.set_settings(s);
    }

    fn reset(&mut self) {
        self.has_previous = false;
        self.previous_first = Input::zeros();
        self.last = None;
        self.has_plan = false;
        self.plan_age = 0;
        self.inside = false;
    }
}
