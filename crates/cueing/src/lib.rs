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
//!
//! ```
//! use mca_cueing::{washout::ClassicalWashout, Controller, StepStatus};
//! use mca_model::{Config, Input, Output, State};
//! let mut c = ClassicalWashout::new(&Config::default());
//! let mut u = Input::zeros();
//! let report = c.step(&State::zeros(), &[Output::new(1.0, 0.0)], &mut u);
//! assert_eq!(report.status, StepStatus::Ok);
//! assert!(u[0] > 0.0 && u[0] <= 5.0);
//! ```
#![warn(missing_docs)]

pub mod nmpc;
pub mod washout;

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
    /// The problem was found infeasible; a fallback command was used.
    Infeasible,
    /// A state or reference was not finite; the previous command was kept.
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
        }
    }
}

/// A motion cueing controller: one step in, one command out.
pub trait Controller {
    /// The controller's name (`washout`, `nmpc`, `hybrid`).
    fn name(&self) -> &'static str;

    /// The warm-start strategy, where the controller has one.
    fn strategy(&self) -> Option<&str> {
        None
    }

    /// The solver mode, where the controller has one.
    fn mode(&self) -> Option<&str> {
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
}
