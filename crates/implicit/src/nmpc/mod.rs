//! The NMPC: the optimal control problem as stage functions ([`problem`]) over each stage's
//! constraint layout ([`layout`]), the constraints no admissible input reaches ([`reach`]), the
//! solver's settings ([`settings`]) and report ([`report`]), and the SQP that solves it every
//! step ([`solver`]: guess and warm start, merit function, line search, second-order
//! corrections) on the QP layer of [`crate::qp`].
//!
//! Imports run one way: `layout` and `reach` below `problem`, `problem` below `merit` (the
//! line search's merit function), both below `solver`; the
//! set-up error is the crate's ([`crate::error`]).

pub mod layout;
mod merit;
pub mod problem;
pub mod reach;
pub mod report;
pub mod settings;
pub mod solver;

pub use layout::{RowKind, RowLayout};
pub use problem::NmpcProblem;
pub use reach::Reach;
pub use report::{KktResiduals, PhaseTimes, SolveReport, SolveStatus};
pub use settings::NmpcSettings;
pub use solver::{AnySolverMut, AsAnySolver, Guess, NmpcSolver, NmpcSolver6};
