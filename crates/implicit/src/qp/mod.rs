//! The QP layer: the OCP-structured QP the NMPC builds every iteration (`data`), the Riccati
//! kernel and the fixed-size blocks both solvers run on ([`riccati`]), the two solvers (the
//! interior point of [`ipm`], the active set of [`active`]), and the choice between them
//! ([`dispatch`]).
//!
//! Imports run one way: `riccati` imports nothing of the crate; `data` imports `riccati`; the
//! solvers import both; `dispatch` imports the solvers.

pub mod active;
pub mod cpu;
mod data;
pub mod dispatch;
pub mod ipm;
pub mod riccati;

pub use data::*;
