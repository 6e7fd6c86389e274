//! # mca-explicit: the explicit MPC, offline
//!
//! The offline half of the hybrid scheme (docs/problem.md section 3): a linear MPC condensed to the mpQP
//! `min 1/2 U'HU + (F p + f)'U  s.t.  G U <= w + S p` over the parameter `p = [x (8 states),
//! r_long, r_lat]`, solved for every `p` at once ([`mpqp`]). Its piecewise-affine solution
//! `U(p) = F_i p + G_i  if  H_i p <= k_i` is stored as a look-up [`Table`] per independent
//! block (the paper's linearised channels); the table, its file format and its point location
//! are the online crate's, `mca-table`, which the controllers use without linking a solver.
//!
//! Units: SI (rad, rad/s, m, m/s, m/s^2); the inputs are accelerations `[a_long_tran,
//! a_long_rot, a_lat_tran, a_lat_rot]`.
//!
//! ```
//! use mca_explicit::{build, LinearMpc, Lookup};
//! use mca_model::ModelConfig;
//! use mca_table::ExplicitConfig;
//! let mpc = LinearMpc::paper(&ModelConfig::default(), &ExplicitConfig::default());
//! let table = build(&mpc, &mut |_| {});
//! assert_eq!(table.blocks.len(), 2); // the two channels
//! // at rest, asked for 0.5 m/s^2 on both channels
//! let mut p = [0.0; 10];
//! p[8] = 0.5;
//! p[9] = 0.5;
//! let mut u = [0.0; 8];
//! assert!(matches!(table.evaluate(&p, &mut u), Lookup::Inside(_)));
//! assert!(u[0] > 0.0); // surge acceleration first
//! ```
#![warn(missing_docs)]

pub mod assemble;
pub mod check;
pub mod formulation;
pub mod lp;
pub mod mpqp;
pub mod safe;

pub use formulation::{Condense, MpQp};
pub use mca_table::{LinearMpc, Lookup, Table, TableError};
pub use mpqp::Progress;

/// Builds the table of a linear MPC: condense, solve the mpQP, store. `observer` sees progress.
pub fn build(mpc: &LinearMpc, observer: &mut dyn FnMut(Progress)) -> Table {
    let start = std::time::Instant::now();
    let qp = mpc.condense();
    let solved = mpqp::solve(&qp, observer);
    let mut table = assemble::assemble(mpc, &solved, 0.0);
    // the whole build's wall time: condensing, the mpQP and the assembly with its tree's LPs
    table.meta.build_ms = start.elapsed().as_secs_f64() * 1e3;
    table
}
