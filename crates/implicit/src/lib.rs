//! # mca-implicit: the implicit nonlinear MPC
//!
//! The optimal control problem of `docs/problem.md` section 2, solved every `Ts` by
//! sequential quadratic programming over a multiple-shooting horizon of `N` stages:
//!
//! ```text
//! minimise    sum_{k<N} l(x_k, u_k, r_k) + l_N(x_N, r_N)
//! subject to  x_0 = x0,  x_{k+1} = Ad x_k + Bd u_k,  u_min <= u_k <= u_max,  x_k in X (k >= 1)
//! ```
//!
//! with the tracking, adaptive-washout and input residuals of [`nmpc::problem`], the state constraints `X`
//! softened by an exact L1 (plus small L2) penalty so that a disturbed state still yields a
//! solution, and each QP solved by the Riccati interior-point method of [`qp`].
//!
//! Units: SI (rad, rad/s, m, m/s, m/s^2, rad/s^2).
//!
//! ```
//! use mca_implicit::{NmpcConfig, NmpcProblem, NmpcSettings, NmpcSolver, SolveStatus};
//! use mca_model::{ModelConfig, Output, State};
//! let problem = NmpcProblem::new(&ModelConfig::default(), &NmpcConfig::default()).unwrap();
//! let mut solver = <NmpcSolver>::new(problem, NmpcSettings::default()).unwrap();
//! let report = solver.solve(&State::zeros(), &[mca_model::planar(0.5, 0.5)]);
//! assert_eq!(report.status, SolveStatus::Converged);
//! assert!(solver.inputs()[0][0] > 0.0);
//! ```
#![warn(missing_docs)]

pub mod config;
pub mod error;
pub mod nmpc;
#[cfg(feature = "oracle")]
pub mod oracle;
pub mod qp;

pub use config::{Mode, NmpcConfig, QpSolverKind, ReferenceMode, MAX_HORIZON};
pub use error::SetupError;
pub use nmpc::{
    AnySolverMut, AsAnySolver, Guess, KktResiduals, NmpcProblem, NmpcSettings, NmpcSolver,
    NmpcSolver6, PhaseTimes, Reach, RowKind, RowLayout, SolveReport, SolveStatus,
};
pub use qp::active::{ActiveSetQp, ActiveSetSettings, WarmSet};
pub use qp::ipm::{IpmSettings, RiccatiIpm};
pub use qp::{OcpQp, QpError, QpInfo, QpResiduals, QpRow, QpSolution, QpSolver, QpStage, QpStatus};

/// Deterministic numbers uniform in [-1, 1) for the unit tests (xorshift64 from `seed`).
#[cfg(test)]
pub(crate) fn uniform_for_tests(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// A QP of horizon `n` for the unit tests: `A` the identity plus `0.2 rnd()` in each entry (in
/// about two thirds of them, by one more draw each, where `sparse`), `B` random, and the stage
/// Hessians `M M' + 0.1 I` of random `M` (positive definite); the gradients, offsets and
/// constraints are the caller's.
#[cfg(test)]
pub(crate) fn random_ocp_for_tests<const NX: usize, const NU: usize, const NZ: usize>(
    n: usize,
    sparse: bool,
    rnd: &mut impl FnMut() -> f64,
) -> OcpQp<NX, NU, NZ> {
    use nalgebra::SMatrix;
    let mut a = SMatrix::<f64, NX, NX>::identity();
    for v in a.iter_mut() {
        if !sparse || rnd() > 0.3 {
            *v += 0.2 * rnd();
        }
    }
    let mut b = SMatrix::<f64, NX, NU>::zeros();
    for v in b.iter_mut() {
        *v = rnd();
    }
    let mut qp = OcpQp::<NX, NU, NZ>::new(n, a, b).unwrap();
    for st in qp.stages.iter_mut() {
        let mut m = SMatrix::<f64, NZ, NZ>::zeros();
        for v in m.iter_mut() {
            *v = rnd();
        }
        st.h = m * m.transpose() + SMatrix::<f64, NZ, NZ>::identity() * 0.1;
    }
    qp
}
