//! Test helpers: random OCP-structured QPs and Clarabel as the oracle.
#![allow(dead_code)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use mca_implicit::qp::{OcpQp, QpBound, QpRow};
use nalgebra::{SMatrix, SVector};

/// A small deterministic generator (xorshift64*), seeded by proptest.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [-1, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A lower bound on the smallest eigenvalue of [`random_qp`]'s Hessian in every variable (the
/// states' and inputs' diagonal shifts; the slacks' `weight * rho_l2` is at least 1).
pub const MIN_CURVATURE: f64 = 0.05;

/// A random OCP QP: random (marginally stable) dynamics, PSD state and PD input Hessians, input
/// boxes that bind (bounds), random sparse state rows (hard, or soft when `soft`) that bind,
/// one-sided or two-sided, and on some stages a scaled bound on a state.
pub fn random_qp(seed: u64, n: usize, soft: bool, rows_per_stage: usize) -> OcpQp {
    random_qp_of::<{ mca_model::NX4 }, { mca_model::NU4 }, { mca_implicit::qp::NZ }>(
        seed,
        n,
        soft,
        rows_per_stage,
    )
}

/// [`random_qp`] of other dimensions (`NZ = NX + NU`).
pub fn random_qp_of<const NX: usize, const NU: usize, const NZ: usize>(
    seed: u64,
    n: usize,
    soft: bool,
    rows_per_stage: usize,
) -> OcpQp<NX, NU, NZ> {
    let mut g = Rng::new(seed);
    let mut a = SMatrix::<f64, NX, NX>::identity();
    for i in 0..NX {
        for j in 0..NX {
            if g.below(4) == 0 {
                a[(i, j)] += 0.15 * g.unit();
            }
        }
    }
    let mut b = SMatrix::<f64, NX, NU>::zeros();
    for v in b.iter_mut() {
        *v = 0.5 * g.unit();
    }
    let mut qp = OcpQp::<NX, NU, NZ>::new(n, a, b).unwrap();
    qp.rho_l1 = 50.0;
    qp.rho_l2 = 2.0;
    for v in qp.x0.iter_mut() {
        *v = g.unit();
    }
    for k in 0..=n {
        let st = &mut qp.stages[k];
        let mut m = SMatrix::<f64, NZ, NZ>::zeros();
        for v in m.iter_mut() {
            *v = g.unit();
        }
        let mut h = m * m.transpose() * 0.1;
        // strictly convex (smallest eigenvalue >= MIN_CURVATURE), so the solution is unique and
        // can be compared entry by entry
        for i in 0..NX {
            h[(i, i)] += 0.05 + 0.05 * (g.unit() + 1.0);
        }
        for i in NX..NZ {
            h[(i, i)] += 0.5;
        }
        if k == n {
            for i in NX..NZ {
                for j in 0..NZ {
                    h[(i, j)] = 0.0;
                    h[(j, i)] = 0.0;
                }
                h[(i, i)] = 1.0;
            }
        }
        st.h = h;
        for i in 0..NZ {
            st.g[i] = if k == n && i >= NX {
                0.0
            } else {
                3.0 * g.unit()
            };
        }
        for i in 0..NX {
            st.b[i] = 0.1 * g.unit();
        }
        if k < n {
            for j in 0..NU {
                let ub = 0.3 + 0.5 * (g.unit() + 1.0);
                assert!(st.push_bound(QpBound::new(NX + j, 1.0, -ub, ub, false)));
            }
        }
        if k > 0 {
            for _ in 0..rows_per_stage {
                let nnz = 1 + g.below(4);
                let mut entries = [(0usize, 0.0f64); 4];
                for e in entries.iter_mut().take(nnz) {
                    *e = (g.below(NX), g.unit());
                }
                let ub = 0.2 + 0.3 * (g.unit() + 1.0);
                let lb = if g.below(2) == 0 {
                    f64::NEG_INFINITY
                } else {
                    -(1.0 + 0.5 * (g.unit() + 1.0))
                };
                // soft rows' penalties weighted per row
                let weight = 0.5 + 0.75 * (g.unit() + 1.0);
                let row = QpRow::new(&entries[..nnz], lb, ub, soft).weighted(weight);
                assert!(st.push_row(row));
            }
            if g.below(3) == 0 {
                // lower <= coef x_i <= upper, the coefficient a scaling as the NMPC's bounds
                let (i, coef) = (g.below(NX), 0.5 + g.unit().abs());
                let (lb, ub) = (-(1.0 + g.unit().abs()), 1.0 + g.unit().abs());
                assert!(st.push_bound(QpBound::new(i, coef, lb, ub, soft)));
            }
        }
    }
    qp
}

/// The first of the random QPs from `seed` on that Clarabel solves (about 4 in 10 of the hard
/// ones are infeasible: the deterministic tests need a feasible one).
pub fn feasible_qp(seed: u64, n: usize, soft: bool, rows_per_stage: usize) -> OcpQp {
    (seed..seed + 100)
        .map(|s| random_qp(s, n, soft, rows_per_stage))
        .find(|qp| clarabel_solve(qp).2 == SolverStatus::Solved)
        .expect("a feasible QP among 100 seeds")
}

/// Checks a solver's result on `qp` against Clarabel's (polished) solution: `Infeasible` where
/// Clarabel finds the QP infeasible (returns `None`); else `Solved`, every entry of `z` within
/// 1e-6 of the solution's largest entry (both solvers run to gaps near 1e-12, so a 1e-6
/// difference would be another solution, not rounding) and the objective within `obj_tol`
/// relative (returns that largest entry).
pub fn check_against_clarabel<const NX: usize, const NU: usize, const NZ: usize>(
    qp: &OcpQp<NX, NU, NZ>,
    rep: &mca_implicit::QpInfo,
    z: &[SVector<f64, NZ>],
    obj_tol: f64,
) -> Result<Option<f64>, proptest::test_runner::TestCaseError> {
    use mca_implicit::QpStatus;
    use proptest::{prop_assert, prop_assert_eq};
    let (obj, zc, st) = clarabel_solve(qp);
    if st == SolverStatus::PrimalInfeasible {
        prop_assert_eq!(rep.status, QpStatus::Infeasible, "{:?}", rep);
        return Ok(None);
    }
    prop_assert_eq!(st, SolverStatus::Solved);
    prop_assert!(rep.status.is_solved(), "{:?}", rep);
    let scale = zc.iter().fold(1.0f64, |m, v| m.max(v.amax()));
    let err = z
        .iter()
        .zip(&zc)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).amax()));
    let mut allowed = 1e-6 * scale;
    if rep.status == QpStatus::AlmostSolved {
        // the solver says it stopped short of its tolerance: what its point is worth is what
        // its objective certifies. For a feasible z of a QP whose Hessian is at least
        // `MIN_CURVATURE` in every variable, f(z) - f* >= MIN_CURVATURE / 2 |z - z*|^2 (the
        // optimum's first-order condition holds along z - z*), so |z - z*| is at most
        // sqrt(2 (f(z) - f*) / MIN_CURVATURE). On a near-degenerate QP an interior point's
        // error is about sqrt(mu): 5.8e-6 at mu 1e-13 (seed 11919590078511108179 in the
        // regressions file, about one random QP in 20 000), which this bound (4e-5) certifies
        let (f, infeasible) = objective_at(qp, z);
        prop_assert!(infeasible <= 1e-10, "infeasible by {}", infeasible);
        // 1e-12: more than the two objectives' rounding (ulps of about 1e-15 at these sizes)
        let certified = (2.0 * ((f - obj).max(0.0) + 1e-12) / MIN_CURVATURE).sqrt();
        allowed = allowed.max(certified);
    }
    prop_assert!(
        err <= allowed,
        "max difference {} (scale {}, allowed {}, {:?})",
        err,
        scale,
        allowed,
        rep.status
    );
    prop_assert!(
        (rep.objective - obj).abs() <= obj_tol * (1.0 + obj.abs()),
        "objective {} vs {}",
        rep.objective,
        obj
    );
    Ok(Some(scale))
}

/// The objective of `qp` at `z` with each soft side's slack at its violation (the slack a
/// solver would choose there), and the largest violation of the dynamics and the hard sides.
pub fn objective_at<const NX: usize, const NU: usize, const NZ: usize>(
    qp: &OcpQp<NX, NU, NZ>,
    z: &[SVector<f64, NZ>],
) -> (f64, f64) {
    let n = qp.horizon();
    let mut f = 0.0;
    let mut infeasible = (0..NX).fold(0.0f64, |m, i| m.max((z[0][i] - qp.x0[i]).abs()));
    for (k, st) in qp.stages.iter().enumerate() {
        let zk = &z[k];
        f += 0.5 * zk.dot(&(st.h * zk)) + st.g.dot(zk);
        for (_, d) in st.sides() {
            let v = st.side_value(&d, zk);
            if d.soft {
                let s = v.max(0.0);
                f += d.weight * (qp.rho_l1 * s + 0.5 * qp.rho_l2 * s * s);
            } else {
                infeasible = infeasible.max(v);
            }
        }
        if k < n {
            let x: SVector<f64, NX> = zk.fixed_rows::<NX>(0).into_owned();
            let u: SVector<f64, NU> = zk.fixed_rows::<NU>(NX).into_owned();
            let next = qp.a * x + qp.bm * u + st.b;
            infeasible = infeasible.max((z[k + 1].fixed_rows::<NX>(0) - next).amax());
        }
    }
    (f, infeasible)
}

/// The QP's solution by Clarabel: (objective, z per stage, status).
pub fn clarabel_solve<const NX: usize, const NU: usize, const NZ: usize>(
    qp: &OcpQp<NX, NU, NZ>,
) -> (f64, Vec<SVector<f64, NZ>>, SolverStatus) {
    let n = qp.horizon();
    // variables: x_1..x_N (NX each), u_0..u_{N-1} (NU each), then one slack per soft row
    let xi = |k: usize| (k - 1) * NX;
    let ui = |k: usize| n * NX + k * NU;
    let mut n_soft = 0;
    for st in &qp.stages {
        n_soft += st.sides().filter(|(_, d)| d.soft).count();
    }
    let nv = n * (NX + NU) + n_soft;
    let mut p = vec![vec![0.0; nv]; nv];
    let mut q = vec![0.0; nv];
    let mut const_obj = 0.0;
    // map stage index entry -> variable (None: fixed x_0 or absent u_N)
    let var = |k: usize, i: usize| -> Option<usize> {
        if i < NX {
            (k > 0).then(|| xi(k) + i)
        } else {
            (k < n).then(|| ui(k) + i - NX)
        }
    };
    let fixed = |k: usize, i: usize| -> f64 {
        if k == 0 && i < NX {
            qp.x0[i]
        } else {
            0.0
        }
    };
    for (k, st) in qp.stages.iter().enumerate() {
        for i in 0..NZ {
            match var(k, i) {
                Some(vi) => {
                    q[vi] += st.g[i];
                    for j in 0..NZ {
                        match var(k, j) {
                            Some(vj) => p[vi][vj] += st.h[(i, j)],
                            None => q[vi] += st.h[(i, j)] * fixed(k, j),
                        }
                    }
                }
                None => {
                    const_obj += st.g[i] * fixed(k, i);
                    for j in 0..NZ {
                        if var(k, j).is_none() {
                            const_obj += 0.5 * st.h[(i, j)] * fixed(k, i) * fixed(k, j);
                        }
                    }
                }
            }
        }
    }
    let mut s_idx = n * (NX + NU);
    let mut a_rows: Vec<Vec<f64>> = Vec::new();
    let mut b_vec: Vec<f64> = Vec::new();
    // equalities x_{k+1} - A x_k - B u_k = b_k
    for k in 0..n {
        for r in 0..NX {
            let mut row = vec![0.0; nv];
            row[xi(k + 1) + r] = 1.0;
            let mut rhs = qp.stages[k].b[r];
            for c in 0..NX {
                if k == 0 {
                    rhs += qp.a[(r, c)] * qp.x0[c];
                } else {
                    row[xi(k) + c] -= qp.a[(r, c)];
                }
            }
            for c in 0..NU {
                row[ui(k) + c] -= qp.bm[(r, c)];
            }
            a_rows.push(row);
            b_vec.push(rhs);
        }
    }
    let n_eq = a_rows.len();
    let mut soft_slack = Vec::new();
    for (k, st) in qp.stages.iter().enumerate() {
        // each side `sign c' z <= ub` of each bound and row
        for (_, d) in st.sides() {
            let mut c = SVector::<f64, NZ>::zeros();
            st.con_axpy(d.con, d.sign, &mut c);
            let mut row = vec![0.0; nv];
            let mut rhs = d.ub;
            for i in 0..NZ {
                if c[i] == 0.0 {
                    continue;
                }
                match var(k, i) {
                    Some(v) => row[v] += c[i],
                    None => rhs -= c[i] * fixed(k, i),
                }
            }
            if d.soft {
                row[s_idx] = -1.0;
                soft_slack.push((s_idx, d.weight));
                s_idx += 1;
            }
            a_rows.push(row);
            b_vec.push(rhs);
        }
    }
    for &(s, weight) in &soft_slack {
        let mut row = vec![0.0; nv];
        row[s] = -1.0;
        a_rows.push(row);
        b_vec.push(0.0);
        q[s] += weight * qp.rho_l1;
        p[s][s] += weight * qp.rho_l2;
    }
    let n_ineq = a_rows.len() - n_eq;
    let p_csc = dense_to_csc(&p, true);
    let a_csc = dense_to_csc(&a_rows, false);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .max_iter(400)
        .build()
        .unwrap();
    let cones = [
        SupportedConeT::ZeroConeT(n_eq),
        SupportedConeT::NonnegativeConeT(n_ineq),
    ];
    let mut solver = DefaultSolver::new(&p_csc, &q, &a_csc, &b_vec, &cones, settings).unwrap();
    solver.solve();
    let polished = polish(
        &p,
        &q,
        &a_rows,
        &b_vec,
        n_eq,
        &solver.solution.z,
        &solver.solution.s,
    );
    let x = polished.as_ref().unwrap_or(&solver.solution.x);
    let mut zs = vec![SVector::<f64, NZ>::zeros(); n + 1];
    for (k, z) in zs.iter_mut().enumerate() {
        for i in 0..NZ {
            z[i] = match var(k, i) {
                Some(v) => x[v],
                None => fixed(k, i),
            };
        }
    }
    let obj = match &polished {
        Some(x) => {
            let mut f = 0.0;
            for i in 0..nv {
                f += q[i] * x[i];
                for j in 0..nv {
                    f += 0.5 * x[i] * p[i][j] * x[j];
                }
            }
            f
        }
        None => solver.solution.obj_val,
    };
    // a polished solution satisfies the KKT conditions exactly (checked in `polish`), which
    // certifies it where Clarabel stopped at its reduced tolerances (seen: 1 in 10 000 QPs)
    let status = match solver.solution.status {
        SolverStatus::AlmostSolved if polished.is_some() => SolverStatus::Solved,
        st => st,
    };
    (obj + const_obj, zs, status)
}

/// Clarabel's solution refined to the exact optimum of its active set: an interior-point
/// solution is accurate to its tolerance only, and on problems with large transition multipliers
/// (500 here) a 1e-12 infeasibility moves the primal by 1e-5. The rows whose multiplier exceeds
/// their slack are taken as equalities and the KKT system is solved densely (LU); the result is
/// kept only if it is primal feasible and dual feasible, which makes it the exact optimum.
fn polish(
    p: &[Vec<f64>],
    q: &[f64],
    a: &[Vec<f64>],
    b: &[f64],
    n_eq: usize,
    z: &[f64],
    s: &[f64],
) -> Option<Vec<f64>> {
    let nv = q.len();
    let active: Vec<usize> = (0..a.len()).filter(|&i| i < n_eq || z[i] > s[i]).collect();
    let m = active.len();
    let dim = nv + m;
    let mut kkt = nalgebra::DMatrix::<f64>::zeros(dim, dim);
    let mut rhs = nalgebra::DVector::<f64>::zeros(dim);
    for i in 0..nv {
        for j in 0..nv {
            kkt[(i, j)] = p[i][j];
        }
        rhs[i] = -q[i];
    }
    for (r, &i) in active.iter().enumerate() {
        for j in 0..nv {
            kkt[(nv + r, j)] = a[i][j];
            kkt[(j, nv + r)] = a[i][j];
        }
        rhs[nv + r] = b[i];
    }
    let sol = kkt.lu().solve(&rhs)?;
    let x: Vec<f64> = sol.iter().take(nv).copied().collect();
    let feasible = (n_eq..a.len()).all(|i| {
        let v: f64 = (0..nv).map(|j| a[i][j] * x[j]).sum();
        v <= b[i] + 1e-9
    });
    let dual_ok = active
        .iter()
        .enumerate()
        .all(|(r, &i)| i < n_eq || sol[nv + r] >= -1e-9);
    (feasible && dual_ok && x.iter().all(|v| v.is_finite())).then_some(x)
}

fn dense_to_csc(m: &[Vec<f64>], upper: bool) -> CscMatrix<f64> {
    let rows = m.len();
    let cols = if rows > 0 { m[0].len() } else { 0 };
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..cols {
        for (i, row) in m.iter().enumerate() {
            if upper && i > j {
                continue;
            }
            if row[j] != 0.0 {
                rowval.push(i);
                nzval.push(row[j]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// A state near the workspace boundary, moving outwards: the circles and the braking
/// constraints are active in the solution.
pub fn demanding_state() -> mca_model::State {
    use mca_model::ix;
    let mut x = mca_model::State::zeros();
    x[ix::S_LONG] = 0.25;
    x[ix::S_LAT] = 0.2;
    x[ix::V_LONG] = 0.05;
    x[ix::THETA_LONG] = 0.05;
    x[ix::OMEGA_LONG] = 0.02;
    x
}

/// A state from unit-interval draws over ranges of each state inside its limits (tilt rates to
/// 2.8 and 2.4 deg/s, tilts to 25 deg, speeds to 0.15 m/s, displacements to 0.35 m, lagged
/// accelerations to 1 m/s^2 and 10 deg/s^2), times `grow`. At `grow` 1 some combinations still
/// leave a braking quantity (it combines position, speed and acceleration); above 1 more of them
/// leave the limits, as after a disturbance.
pub fn state_from_draws(d: &[f64; 12], grow: f64) -> mca_model::State {
    use mca_model::ix;
    let deg = std::f64::consts::PI / 180.0;
    let c = |v: f64, half: f64| grow * (2.0 * v - 1.0) * half;
    let mut x = mca_model::State::zeros();
    x[ix::OMEGA_LONG] = c(d[0], 2.8 * deg);
    x[ix::THETA_LONG] = c(d[1], 25.0 * deg);
    x[ix::V_LONG] = c(d[2], 0.15);
    x[ix::S_LONG] = c(d[3], 0.35);
    x[ix::OMEGA_LAT] = c(d[4], 2.4 * deg);
    x[ix::THETA_LAT] = c(d[5], 25.0 * deg);
    x[ix::V_LAT] = c(d[6], 0.15);
    x[ix::S_LAT] = c(d[7], 0.35);
    x[ix::A_LONG_TRAN] = c(d[8], 1.0);
    x[ix::A_LONG_ROT] = c(d[9], 10.0 * deg);
    x[ix::A_LAT_TRAN] = c(d[10], 1.0);
    x[ix::A_LAT_ROT] = c(d[11], 10.0 * deg);
    x
}

/// Whether `x` is inside every state limit of the default configuration.
pub fn inside_limits(x: &mca_model::State) -> bool {
    let cons = mca_model::Constraints::new(&mca_model::ModelConfig::default());
    mca_model::StateConstraint::ALL
        .iter()
        .all(|&c| cons.eval(c, x).1 <= 0.0)
}
