//! The implicit NMPC as a controller (`nmpc`), with the warm-start strategies of docs/problem.md section 4
//! that need no table; [`crate::hybrid`] adds the explicit table (the paper's scheme).

use crate::config::CueingConfig;
use mca_implicit::{
    AnySolverMut, AsAnySolver, Guess, NmpcProblem, NmpcSettings, NmpcSolver, SetupError,
    SolveReport, SolveStatus,
};
use mca_model::{Constraints, Input, Output, State};

use crate::supervisor::Rung;
use crate::{Controller, StepReport, StepStatus};

/// The initial guess handed to the NMPC each step (docs/problem.md section 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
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
    /// The shifted plan, except on a step where the reference moved by more than
    /// `explicit.shift_jump_mps2` since the last one (or no plan is there to shift): there
    /// `hybrid-all`'s guess (needs a table).
    HybridShift,
}

impl std::fmt::Display for WarmStart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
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
            Self::HybridShift => "hybrid-shift",
        }
    }

    /// Every strategy of the paper's comparison, in its order (`hybrid-shift`, this project's,
    /// is measured against `shift` apart: `docs/explicit.md`).
    pub const ALL: [WarmStart; 5] = [
        Self::Cold,
        Self::HoldFirst,
        Self::HybridFirst,
        Self::HybridAll,
        Self::Shift,
    ];

    /// Whether the strategy reads the explicit table.
    pub fn uses_table(self) -> bool {
        matches!(
            self,
            Self::HybridFirst | Self::HybridAll | Self::HybridShift
        )
    }
}

/// Maps a solver status to a step status.
pub fn step_status(s: SolveStatus) -> StepStatus {
    match s {
        SolveStatus::Converged => StepStatus::Converged,
        SolveStatus::MaxIterations => StepStatus::MaxIterations,
        SolveStatus::Deadline => StepStatus::Deadline,
        SolveStatus::Stalled => StepStatus::Stalled,
        SolveStatus::Infeasible => StepStatus::Infeasible,
        SolveStatus::NonFinite => StepStatus::NonFinite,
    }
}

/// Why a controller could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The solver refused its problem or settings.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// A strategy that reads the explicit table, on a controller without one.
    #[error("strategy {0} needs the explicit table: use the hybrid controller")]
    NeedsTable(&'static str),
    /// A table of other degrees of freedom than the configuration's.
    #[error("the explicit table has {got} parameters, a {dof}-DoF configuration's has {want}: build it for this configuration (mca table build)")]
    TableDof {
        /// The configuration's degrees of freedom.
        dof: u8,
        /// Its table's parameters.
        want: usize,
        /// The table's.
        got: usize,
    },
    /// `nmpc.leg_limits` with a `[hexapod]` that makes no hexapod.
    #[error("nmpc.leg_limits: {0}")]
    Hexapod(String),
}

/// The NMPC's problem of a configuration: the platform's rows, and with `nmpc.leg_limits` the
/// hexapod's legs.
pub fn problem(cfg: &CueingConfig) -> Result<NmpcProblem, ControllerError> {
    let p = NmpcProblem::new(&cfg.model, &cfg.nmpc)?;
    if !cfg.nmpc.leg_limits {
        return Ok(p);
    }
    let hex = mca_hexapod::Hexapod::new(&cfg.hexapod)
        .map_err(|e| ControllerError::Hexapod(e.to_string()))?;
    Ok(p.with_leg_limits(&hex)?)
}

/// The implicit NMPC controller.
///
/// The command of a step is the solution's first input for `Converged`, the best iterate's for
/// `MaxIterations`, `Deadline` and `Stalled`, and zero (not usable) for `Infeasible` and `NonFinite`; the
/// supervisor ([`crate::supervisor`]) decides what is sent, asking [`Controller::fallback`] for
/// the previous plan's input for this step (the last converged solution, `k` steps on). The
/// command is always clamped into the input bounds.
///
/// Its dimensions are its solver's ([`NmpcSolver`]): the paper's 4-DoF by default,
/// [`NmpcController6`] for all six degrees of freedom.
#[derive(Clone, Debug)]
pub struct NmpcController<
    const NX: usize = { mca_model::NX4 },
    const NU: usize = { mca_model::NU4 },
    const NZ: usize = { mca_model::NX4 + mca_model::NU4 },
> {
    solver: NmpcSolver<NX, NU, NZ>,
    strategy: WarmStart,
    constraints: Constraints,
    has_previous: bool,
    previous_first: Input,
    /// Whether only a converged solve's first input becomes the next `hold-first` guess (the
    /// hybrid controller's rule; alone, a usable iterate's counts too).
    previous_needs_convergence: bool,
    last: Option<SolveReport>,
    /// The inputs of the last converged solve, and how many steps ago it was made.
    plan: Vec<Input>,
    plan_age: usize,
    has_plan: bool,
}

/// The 6-DoF NMPC controller.
pub type NmpcController6 = NmpcController<{ mca_model::NX }, { mca_model::NU }, 24>;

impl<const NX: usize, const NU: usize, const NZ: usize> NmpcController<NX, NU, NZ>
where
    NmpcSolver<NX, NU, NZ>: AsAnySolver,
{
    /// The controller of a configuration, with explicit settings and a strategy that needs no
    /// table (`cold`, `hold-first`, `shift`).
    pub fn new(
        cfg: &CueingConfig,
        settings: NmpcSettings,
        strategy: WarmStart,
    ) -> Result<Self, ControllerError> {
        if strategy.uses_table() {
            return Err(ControllerError::NeedsTable(strategy.as_str()));
        }
        Self::with_any_strategy(cfg, settings, strategy, false)
    }

    /// As [`Self::new`], any strategy (the hybrid controller supplies the table's guesses);
    /// `previous_needs_convergence`: only a converged solve's first input becomes the next
    /// `hold-first` guess (the hybrid controller's rule; alone, a usable iterate's counts too).
    pub(crate) fn with_any_strategy(
        cfg: &CueingConfig,
        settings: NmpcSettings,
        strategy: WarmStart,
        previous_needs_convergence: bool,
    ) -> Result<Self, ControllerError> {
        Ok(Self {
            solver: NmpcSolver::<NX, NU, NZ>::new(problem(cfg)?, settings)?,
            strategy,
            constraints: Constraints::new(&cfg.model),
            has_previous: false,
            previous_first: Input::zeros(),
            previous_needs_convergence,
            last: None,
            plan: vec![Input::zeros(); cfg.horizon()],
            plan_age: 0,
            has_plan: false,
        })
    }

    /// The strategy.
    pub fn warm_start(&self) -> WarmStart {
        self.strategy
    }

    /// The solver (its solution, settings).
    pub fn solver(&self) -> &NmpcSolver<NX, NU, NZ> {
        &self.solver
    }

    /// Mutable access to the solver (e.g. to change its settings).
    pub fn solver_mut(&mut self) -> &mut NmpcSolver<NX, NU, NZ> {
        &mut self.solver
    }

    /// The report of the last solve.
    pub fn last_report(&self) -> Option<&SolveReport> {
        self.last.as_ref()
    }

    /// One step from the guess of its strategy, or from `inputs` (the hybrid controller's
    /// guess from its table) where given: what [`Controller::step`] does.
    pub fn step_from(
        &mut self,
        x: &State,
        reference: &[Output],
        u: &mut Input,
        inputs: Option<&dyn Fn(usize) -> Input>,
    ) -> StepReport {
        self.age_plan();
        if !Self::inputs_finite(x, reference) {
            u.fill(0.0);
            return StepReport::simple(StepStatus::NonFinite, false);
        }
        self.set_guess_from(x, inputs);
        self.solve_and_command(x, reference, u)
    }

    /// Whether a previous solution is there to shift or hold.
    pub fn has_previous(&self) -> bool {
        self.has_previous
    }

    /// Sets the guess a step would for the measured state `x`: from `inputs` where given, else
    /// the strategy's own ([`NmpcSolver::warm_start`]).
    pub fn set_guess_from(&mut self, x: &State, inputs: Option<&dyn Fn(usize) -> Input>) {
        let guess = match inputs {
            Some(f) => Guess::Inputs(f),
            None => self.own_guess(),
        };
        self.solver.warm_start(x, guess);
    }

    /// The guess of a strategy that needs no table, or of a table strategy whose table missed
    /// (`hold-first`'s: the previous first input, else zero).
    fn own_guess(&self) -> Guess<'static> {
        match self.strategy {
            WarmStart::Shift | WarmStart::HybridShift if self.has_previous => Guess::Shift,
            WarmStart::Cold => Guess::Cold,
            _ if self.has_previous => Guess::Hold(self.previous_first),
            _ => Guess::Hold(Input::zeros()),
        }
    }

    /// Whether `(x, reference)` are finite and the window not empty.
    pub(crate) fn inputs_finite(x: &State, reference: &[Output]) -> bool {
        x.iter().all(|v| v.is_finite())
            && !reference.is_empty()
            && reference.iter().all(|r| r.iter().all(|v| v.is_finite()))
    }

    /// Solves from the guess set and writes the command (the step after the guess).
    fn solve_and_command(&mut self, x: &State, reference: &[Output], u: &mut Input) -> StepReport {
        let rep = self.solver.solve(x, reference);
        self.last = Some(rep);
        let status = step_status(rep.status);
        let usable = matches!(
            rep.status,
            SolveStatus::Converged
                | SolveStatus::MaxIterations
                | SolveStatus::Deadline
                | SolveStatus::Stalled
        );
        let converged = rep.status == SolveStatus::Converged;
        if usable {
            // the solution, or the best iterate of a solve cut short
            *u = self.solver.input(0);
        } else {
            u.fill(0.0);
        }
        if converged || (usable && !self.previous_needs_convergence) {
            self.previous_first = self.solver.input(0);
            self.has_previous = true;
        } else if !usable {
            // the next step starts afresh
            self.has_previous = false;
        }
        if converged {
            for (k, p) in self.plan.iter_mut().enumerate() {
                *p = self.solver.input(k);
            }
            self.plan_age = 0;
            self.has_plan = true;
        }
        let clamped = self.constraints.clamp_input(u);
        StepReport {
            status,
            iterations: Some(rep.iterations),
            qp_iterations: Some(rep.qp_iterations),
            clamped,
            explicit_miss: false,
            phases: self.solver.settings().time_phases.then(|| {
                let us = |d: std::time::Duration| d.as_secs_f64() * 1e6;
                crate::SolverPhases {
                    linearise_us: us(rep.phases.linearise),
                    qp_us: us(rep.phases.qp),
                    line_search_us: us(rep.phases.line_search),
                    solve_us: us(rep.solve_time),
                }
            }),
        }
    }

    /// Counts a step for the previous plan's age (at the start of every step).
    fn age_plan(&mut self) {
        self.plan_age = self.plan_age.saturating_add(1);
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize> Controller for NmpcController<NX, NU, NZ>
where
    NmpcSolver<NX, NU, NZ>: AsAnySolver,
{
    fn name(&self) -> &'static str {
        "nmpc"
    }

    fn strategy(&self) -> Option<WarmStart> {
        Some(self.strategy)
    }

    fn mode(&self) -> Option<mca_implicit::Mode> {
        Some(self.solver.settings().mode)
    }

    fn step(&mut self, x: &State, reference: &[Output], u: &mut Input) -> StepReport {
        self.step_from(x, reference, u, None)
    }

    fn fallback(&mut self, rung: Rung, _x: &State, u: &mut Input) -> bool {
        match rung {
            Rung::PreviousPlan if self.has_plan && self.plan_age < self.plan.len() => {
                *u = self.plan[self.plan_age];
            }
            _ => return false,
        }
        self.constraints.clamp_input(u);
        true
    }

    fn nmpc_solver_mut(&mut self) -> Option<AnySolverMut<'_>> {
        Some(self.solver.as_any_solver())
    }

    fn reset(&mut self) {
        self.has_previous = false;
        self.previous_first = Input::zeros();
        self.last = None;
        self.has_plan = false;
        self.plan_age = 0;
    }
}
