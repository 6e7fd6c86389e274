//! An independent check of a solution: the OCP's QP solved by Clarabel (feature `oracle`).
//!
//! The solvers of this crate are hand-written (a Riccati interior point, a dual active set, the
//! SQP around them), so their results are checked against a solver that shares no code with
//! them. [`clarabel_solve`] solves an [`OcpQp`] as a general sparse QP with Clarabel (every
//! stage's variables stacked, the dynamics as equalities, each soft side with its own slack);
//! [`check_solution`] uses it on the QP the SQP builds at its returned point, with the
//! multipliers it returned: at a KKT point of the OCP the zero step is that QP's solution, so
//! the objective Clarabel's step gains is how far the returned point is from the optimum of the
//! OCP's local model, and a solve that stopped short (a cap, a stall, a loose test) shows as a
//! gain that is not zero.
//!
//! Off the real-time path: it allocates and takes milliseconds a QP.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::SVector;

use crate::qp::OcpQp;
use crate::NmpcSolver;

/// Clarabel's solution of a QP.
#[derive(Clone, Debug, PartialEq)]
pub struct OracleSolution<const NZ: usize = { crate::qp::NZ }> {
    /// Clarabel's status.
    pub status: SolverStatus,
    /// The objective (with the slacks' penalties), constants included.
    pub objective: f64,
    /// Every stage's `z_k = [x_k; u_k]` (`x_0` the fixed initial state; `u_N` zero).
    pub z: Vec<SVector<f64, NZ>>,
}

impl<const NZ: usize> OracleSolution<NZ> {
    /// Whether Clarabel solved it (to its full or reduced tolerances).
    pub fn solved(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
    }
}

/// Solves `qp` with Clarabel (gaps and feasibility to 1e-10).
pub fn clarabel_solve<const NX: usize, const NU: usize, const NZ: usize>(
    qp: &OcpQp<NX, NU, NZ>,
) -> OracleSolution<NZ> {
    let n = qp.horizon();
    // variables: x_1..x_N, u_0..u_{N-1}, then one slack per soft side
    let var = |k: usize, i: usize| -> Option<usize> {
        if i < NX {
            (k > 0).then(|| (k - 1) * NX + i)
        } else {
            (k < n).then(|| n * NX + k * NU + i - NX)
        }
    };
    let fixed = |k: usize, i: usize| if k == 0 && i < NX { qp.x0[i] } else { 0.0 };
    let n_soft: usize = qp
        .stages
        .iter()
        .map(|st| st.sides().filter(|(_, d)| d.soft).count())
        .sum();
    let nv = n * NZ + n_soft;

    // objective: P upper triangular
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let mut q = vec![0.0; nv];
    let mut constant = 0.0;
    for (k, st) in qp.stages.iter().enumerate() {
        for i in 0..NZ {
            match var(k, i) {
                Some(vi) => {
                    q[vi] += st.g[i];
                    for j in 0..NZ {
                        let h = st.h[(i, j)];
                        if h == 0.0 {
                            continue;
                        }
                        match var(k, j) {
                            Some(vj) if vi <= vj => {
                                pi.push(vi);
                                pj.push(vj);
                                pv.push(h);
                            }
                            Some(_) => {}
                            None => q[vi] += h * fixed(k, j),
                        }
                    }
                }
                None => {
                    constant += st.g[i] * fixed(k, i);
                    for j in 0..NZ {
                        if var(k, j).is_none() {
                            constant += 0.5 * st.h[(i, j)] * fixed(k, i) * fixed(k, j);
                        }
                    }
                }
            }
        }
    }

    // constraints: A v + s = b, the dynamics in the zero cone, then the sides and the slacks'
    // signs in the nonnegative cone
    let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::new();
    let mut push = |row: usize, col: usize, v: f64| {
        if v != 0.0 {
            ai.push(row);
            aj.push(col);
            av.push(v);
        }
    };
    for k in 0..n {
        for r in 0..NX {
            let row = b.len();
            // x_{k+1}'s entry r
            push(row, k * NX + r, 1.0);
            let mut rhs = qp.stages[k].b[r];
            for c in 0..NX {
                match var(k, c) {
                    Some(v) => push(row, v, -qp.a[(r, c)]),
                    None => rhs += qp.a[(r, c)] * fixed(k, c),
                }
            }
            for c in 0..NU {
                if let Some(v) = var(k, NX + c) {
                    push(row, v, -qp.bm[(r, c)]);
                }
            }
            b.push(rhs);
        }
    }
    let n_eq = b.len();
    let mut slack = n * NZ;
    let mut slacks = Vec::new();
    for (k, st) in qp.stages.iter().enumerate() {
        for (_, d) in st.sides() {
            let mut c = SVector::<f64, NZ>::zeros();
            st.con_axpy(d.con, d.sign, &mut c);
            let row = b.len();
            let mut rhs = d.ub;
            for i in 0..NZ {
                if c[i] == 0.0 {
                    continue;
                }
                match var(k, i) {
                    Some(v) => push(row, v, c[i]),
                    None => rhs -= c[i] * fixed(k, i),
                }
            }
            if d.soft {
                push(row, slack, -1.0);
                slacks.push((slack, d.weight));
                slack += 1;
            }
            b.push(rhs);
        }
    }
    for &(s, weight) in &slacks {
        push(b.len(), s, -1.0);
        b.push(0.0);
        q[s] += weight * qp.rho_l1;
        pi.push(s);
        pj.push(s);
        pv.push(weight * qp.rho_l2);
    }
    let m = b.len();
    let p = CscMatrix::new_from_triplets(nv, nv, pi, pj, pv);
    let a = CscMatrix::new_from_triplets(m, nv, ai, aj, av);
    let cones = [
        SupportedConeT::ZeroConeT(n_eq),
        SupportedConeT::NonnegativeConeT(m - n_eq),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .max_iter(200)
        .build()
        .expect("valid Clarabel settings");
    let mut z = vec![SVector::<f64, NZ>::zeros(); n + 1];
    let Ok(mut solver) = DefaultSolver::new(&p, &q, &a, &b, &cones, settings) else {
        return OracleSolution {
            status: SolverStatus::NumericalError,
            objective: f64::NAN,
            z,
        };
    };
    solver.solve();
    let x = &solver.solution.x;
    for (k, zk) in z.iter_mut().enumerate() {
        for i in 0..NZ {
            zk[i] = var(k, i).map_or(fixed(k, i), |v| x[v]);
        }
    }
    OracleSolution {
        status: solver.solution.status,
        objective: solver.solution.obj_val + constant,
        z,
    }
}

/// The QP's objective at the zero step: the penalties of the soft sides the point violates.
fn zero_step_objective<const NX: usize, const NU: usize, const NZ: usize>(
    qp: &OcpQp<NX, NU, NZ>,
) -> f64 {
    let mut f = 0.0;
    for st in &qp.stages {
        for (_, d) in st.sides().filter(|(_, d)| d.soft) {
            let s = (-d.ub).max(0.0);
            f += d.weight * (qp.rho_l1 * s + 0.5 * qp.rho_l2 * s * s);
        }
    }
    f
}

/// What [`check_solution`] found at a returned point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolutionCheck {
    /// Whether Clarabel solved the QP at the point.
    pub solved: bool,
    /// The objective (with the soft sides' penalties) at the point.
    pub objective: f64,
    /// How much lower the local model's optimum (Clarabel's) lies than the point, relative to
    /// `1 + objective`: zero at a KKT point; the check's measure. The model is the OCP's
    /// second-order model there, so this is the optimality gap the solve left, to first order.
    pub suboptimality: f64,
    /// The largest entry of Clarabel's step in the first input (the command sent), m/s^2 or
    /// rad/s^2.
    pub first_input_step: f64,
    /// The largest entry of Clarabel's step in any input over the horizon.
    pub max_input_step: f64,
    /// The largest entry of Clarabel's step in any state over the horizon (SI units).
    pub max_state_step: f64,
}

/// Checks the solver's current point (its last solution, with its multipliers) against Clarabel:
/// the QP at that point ([`NmpcSolver::qp_at_solution`]) solved independently. Allocates.
///
/// The check's measure is the objective, not the step: the OCP has directions along which its
/// objective hardly changes (a converged solve and Clarabel differed by 6e-4 m/s^2 in a first
/// input at a cost difference of 1e-8, 5e-9 of the objective), while a solve stopped short
/// left 3e-3 to 0.9 of the objective to gain (multi-event, stopped after one SQP iteration).
pub fn check_solution<const NX: usize, const NU: usize, const NZ: usize>(
    solver: &mut NmpcSolver<NX, NU, NZ>,
) -> SolutionCheck {
    let n = solver.horizon();
    let objective = solver.penalised_objective();
    let sol = clarabel_solve(solver.qp_at_solution());
    let mut c = SolutionCheck {
        solved: sol.solved(),
        objective,
        suboptimality: f64::INFINITY,
        first_input_step: f64::INFINITY,
        max_input_step: f64::INFINITY,
        max_state_step: f64::INFINITY,
    };
    if !c.solved || !objective.is_finite() {
        return c;
    }
    let decrease = zero_step_objective(solver.last_qp()) - sol.objective;
    c.suboptimality = decrease.max(0.0) / (1.0 + objective.abs());
    c.first_input_step = 0.0;
    c.max_input_step = 0.0;
    c.max_state_step = 0.0;
    for (k, z) in sol.z.iter().enumerate() {
        let (x, u) = (z.fixed_rows::<NX>(0), z.fixed_rows::<NU>(NX));
        if k > 0 {
            c.max_state_step = c.max_state_step.max(x.amax());
        }
        if k < n {
            c.max_input_step = c.max_input_step.max(u.amax());
        }
        if k == 0 {
            c.first_input_step = u.amax();
        }
    }
    c
}
