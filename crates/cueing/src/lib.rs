//! # mca-cueing: motion cueing controllers
//!
//! A [`Controller`] turns the measured platform state and the specific-force reference (m/s^2)
//! into commanded accelerations, one step of `Ts` at a time, and says how the step went in a
//! [`StepReport`]. A numerical outcome (a solver that hit its cap, a non-finite input) is a
//! [`StepStatus`], never an error or a panic; the command written is always within the platform's
//! input bounds.
//!
//! Controllers: the classical washout baseline ([`washout::ClassicalWashout`]) and the implicit
//! NMPC ([`nmpc::NmpcController`]), alone or with the explicit table (the hybrid controller).
//! None of them talks to the platform directly: the [`supervisor::Supervisor`] sits between
//! every controller and the platform, guards the reference, checks each command against the rule
//! (the next state inside the hard limits and a certified way to stop), and walks the fallback
//! chain down to its braking law when a command breaks it.
//!
//! ```
//! use mca_cueing::{washout::ClassicalWashout, Controller, StepStatus};
//! use mca_cueing::config::CueingConfig;
//! use mca_model::{Input, Output, State};
//! let mut c = ClassicalWashout::new(&CueingConfig::default());
//! let mut u = Input::zeros();
//! let report = c.step(&State::zeros(), &[mca_model::planar(1.0, 0.0)], &mut u);
//! assert_eq!(report.status, StepStatus::Ok);
//! assert!(u[0] > 0.0 && u[0] <= 5.0);
//! ```
#![warn(missing_docs)]

pub mod config;
pub mod hybrid;
pub mod nmpc;
pub mod spec;
pub mod supervised;
pub mod supervisor;
pub mod testing;
pub mod trace;
pub mod washout;

pub use spec::{ControllerKind, ControllerSpec, SpecError};
pub use supervised::{ControllerRef, Stepped, SupervisedController};

use mca_model::{Input, Output, State};

/// How one controller step ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StepStatus {
    /// A controller without a solver computed its command.
    Ok,
    /// The solver converged to its tolerance (or finished its fixed iterations in real-time mode).
    Converged,
    /// The solver hit its iteration cap; the best iterate was used.
    MaxIterations,
    /// The solver hit its time budget; the best iterate was used.
    Deadline,
    /// The solver could not decrease its merit function along its step before converging; the
    /// iterate was used.
    Stalled,
    /// The problem was found infeasible; the command is not usable.
    Infeasible,
    /// A state or reference was not finite, or the solver met a non-finite number; the command
    /// is not usable (the supervisor's fallback chain replaces it).
    NonFinite,
}

impl StepStatus {
    /// The name written in traces.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Converged => "converged",
            Self::MaxIterations => "max-iterations",
            Self::Deadline => "deadline",
            Self::Stalled => "stalled",
            Self::Infeasible => "infeasible",
            Self::NonFinite => "non-finite",
        }
    }
}

/// What one controller step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// The outcome.
    pub status: StepStatus,
    /// Outer (SQP) iterations, where the controller iterates.
    pub iterations: Option<u32>,
    /// Inner QP iterations in total, where the controller solves QPs.
    pub qp_iterations: Option<u32>,
    /// Whether the command had to be clamped into the input bounds.
    pub clamped: bool,
    /// Whether the explicit table had no region for this step's parameter.
    pub explicit_miss: bool,
    /// The solver's time by phase, where its settings ask for it
    /// ([`mca_implicit::NmpcSettings::time_phases`]).
    pub phases: Option<SolverPhases>,
}

/// A step's solver time by phase, us.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolverPhases {
    /// Linearising at the iterates into QPs.
    pub linearise_us: f64,
    /// Solving the QPs.
    pub qp_us: f64,
    /// The line search (or rti's trial point).
    pub line_search_us: f64,
    /// The whole solve (the phases and the rest: the guess, the KKT tests, the clamp).
    pub solve_us: f64,
}

impl StepReport {
    /// A report of a step without iterations.
    pub fn simple(status: StepStatus, clamped: bool) -> Self {
        Self {
            status,
            iterations: None,
            qp_iterations: None,
            clamped,
            explicit_miss: false,
            phases: None,
        }
    }
}

/// A motion cueing controller: one step in, one command out.
pub trait Controller {
    /// The controller's name (`washout`, `nmpc`, `hybrid`).
    fn name(&self) -> &'static str;

    /// The warm-start strategy, where the controller has one.
    fn strategy(&self) -> Option<nmpc::WarmStart> {
        None
    }

    /// The solver mode, where the controller has one.
    fn mode(&self) -> Option<mca_implicit::Mode> {
        None
    }

    /// Computes the command `u` for the measured state `x`.
    ///
    /// `reference` holds the specific-force reference from the current time on (at least one
    /// sample, at most horizon + 1); a controller that does not preview uses `reference[0]`.
    /// `u` holds the previous command on entry. Must not panic and should not allocate.
    fn step(&mut self, x: &State, reference: &[Output], u: &mut Input) -> StepReport;

    /// Forgets every internal state (filters, warm starts).
    fn reset(&mut self);

    /// A fallback command of the supervisor's chain, where the controller has one: the explicit
    /// table's law at the current parameter ([`supervisor::Rung::Table`]) or the previous plan's
    /// input for this step ([`supervisor::Rung::PreviousPlan`]). Writes it into `u` and returns
    /// true, or returns false. Called after [`Self::step`] in the same control step.
    fn fallback(&mut self, rung: supervisor::Rung, x: &State, u: &mut Input) -> bool {
        let _ = (rung, x, u);
        false
    }

    /// The NMPC solver behind the controller, where it has one: how work off the real-time
    /// path reaches it (the check of its solutions against Clarabel, `mca compare --check`;
    /// the simulator's `solver-slow` fault, which sets its time budget to zero).
    fn nmpc_solver_mut(&mut self) -> Option<mca_implicit::AnySolverMut<'_>> {
        None
    }
}

/// Sets the time budget of the NMPC solver behind `controller` and returns the one it had
/// (`None` for a controller without a solver, which is left as it is). The simulator's
/// `solver-slow` fault sets it to zero for the fault's length and puts it back after.
pub fn set_time_budget(
    controller: &mut dyn Controller,
    budget: Option<std::time::Duration>,
) -> Option<std::time::Duration> {
    let mut solver = controller.nmpc_solver_mut()?;
    let mut s = *solver.settings();
    let before = s.time_budget;
    s.time_budget = budget;
    // the same settings but the budget, which any value may take: valid
    let _ = solver.set_settings(s);
    before
}
