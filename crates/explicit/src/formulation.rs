//! Linear MPC problems and their condensed multi-parametric QP.
//!
//! A [`LinearMpc`] is `x+ = A x + B u`, `y = C x + D u`, cost
//! `sum_{k<N} (y_k - r)' W_y (y_k - r) + u_k' W_u u_k`, bounds on `x_1..x_N` and on the inputs,
//! parameter `p = [x_0, r]` (the reference held over the horizon). Condensing the states away gives
//! the mpQP `min 1/2 U'HU + (F p + f)'U  s.t.  G U <= w + S p` over `U = [u_0; ..; u_{N-1}]`
//! ([`MpQp`]), for `p` in a box.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use mca_table::LinearMpc;
use nalgebra::{DMatrix, DVector};

/// `min 1/2 U'HU + (F p + f)'U  s.t.  G U <= w + S p`, `p` in `param_box`.
#[derive(Clone, Debug, PartialEq)]
pub struct MpQp {
    /// Hessian (nU x nU), positive definite.
    pub h: DMatrix<f64>,
    /// Parameter gradient (nU x np).
    pub f: DMatrix<f64>,
    /// Constant gradient (nU).
    pub f0: DVector<f64>,
    /// Constraint matrix (m x nU).
    pub g: DMatrix<f64>,
    /// Constraint offsets (m).
    pub w: DVector<f64>,
    /// Constraint parameter matrix (m x np).
    pub s: DMatrix<f64>,
    /// Parameter box.
    pub param_box: Vec<(f64, f64)>,
}

/// The condensing of a linear MPC into its mpQP (an extension of [`LinearMpc`], which the
/// online table crate defines).
pub trait Condense {
    /// The condensed mpQP.
    fn condense(&self) -> MpQp;
}

impl Condense for LinearMpc {
    fn condense(&self) -> MpQp {
        let (nx, nu, ny, n) = (self.nx(), self.nu(), self.ny(), self.horizon);
        let np = nx + ny;
        let nuu = nu * n;
        // powers of A
        let mut apow = vec![DMatrix::identity(nx, nx)];
        for k in 1..=n {
            let next = &self.a * &apow[k - 1];
            apow.push(next);
        }
        let wy = DMatrix::from_diagonal(&DVector::from_vec(self.w_y.clone()));
        let mut h = DMatrix::zeros(nuu, nuu);
        let mut f = DMatrix::zeros(nuu, np);
        for k in 0..n {
            // residual_k = E_k p + Gamma_k U
            let mut e = DMatrix::zeros(ny, np);
            e.view_mut((0, 0), (ny, nx))
                .copy_from(&(&self.c * &apow[k]));
            for i in 0..ny {
                e[(i, nx + i)] = -1.0;
            }
            let mut gam = DMatrix::zeros(ny, nuu);
            for j in 0..k {
                gam.view_mut((0, j * nu), (ny, nu))
                    .copy_from(&(&self.c * &apow[k - 1 - j] * &self.b));
            }
            gam.view_mut((0, k * nu), (ny, nu)).copy_from(&self.d);
            h += gam.transpose() * &wy * &gam * 2.0;
            f += gam.transpose() * &wy * &e * 2.0;
        }
        for k in 0..n {
            for i in 0..nu {
                h[(k * nu + i, k * nu + i)] += 2.0 * self.w_u[i];
            }
        }
        let mut g_rows: Vec<Vec<f64>> = Vec::new();
        let mut w = Vec::new();
        let mut s_rows: Vec<Vec<f64>> = Vec::new();
        for k in 1..=n {
            for (i, bound) in self.x_bounds.iter().enumerate() {
                let Some((lo, hi)) = *bound else { continue };
                let mut grow = vec![0.0; nuu];
                for j in 0..k {
                    let m = &apow[k - 1 - j] * &self.b;
                    for c in 0..nu {
                        grow[j * nu + c] = m[(i, c)];
                    }
                }
                let mut srow = vec![0.0; np];
                for c in 0..nx {
                    srow[c] = -apow[k][(i, c)];
                }
                // x <= hi: G U <= hi + S p with S = -A^k row
                g_rows.push(grow.clone());
                w.push(hi);
                s_rows.push(srow.clone());
                // -x <= -lo
                g_rows.push(grow.iter().map(|v| -v).collect());
                w.push(-lo);
                s_rows.push(srow.iter().map(|v| -v).collect());
            }
        }
        for k in 0..n {
            for (i, &(lo, hi)) in self.u_bounds.iter().enumerate() {
                let mut grow = vec![0.0; nuu];
                grow[k * nu + i] = 1.0;
                g_rows.push(grow.clone());
                w.push(hi);
                s_rows.push(vec![0.0; np]);
                g_rows.push(grow.iter().map(|v| -v).collect());
                w.push(-lo);
                s_rows.push(vec![0.0; np]);
            }
        }
        let m = g_rows.len();
        MpQp {
            h: (h.clone() + h.transpose()) * 0.5,
            f,
            f0: DVector::zeros(nuu),
            g: DMatrix::from_fn(m, nuu, |r, c| g_rows[r][c]),
            w: DVector::from_vec(w),
            s: DMatrix::from_fn(m, np, |r, c| s_rows[r][c]),
            param_box: self.param_box.clone(),
        }
    }
}

impl MpQp {
    /// Number of decision variables.
    pub fn n_u(&self) -> usize {
        self.h.nrows()
    }

    /// Number of parameters.
    pub fn n_p(&self) -> usize {
        self.f.ncols()
    }

    /// Number of constraints.
    pub fn n_rows(&self) -> usize {
        self.g.nrows()
    }

    /// The objective `1/2 U'HU + (F p + f)'U`.
    pub fn objective(&self, p: &[f64], u: &[f64]) -> f64 {
        let pv = DVector::from_column_slice(p);
        let uv = DVector::from_column_slice(u);
        0.5 * uv.dot(&(&self.h * &uv)) + (&self.f * pv + &self.f0).dot(&uv)
    }

    /// The QP at `p` solved by Clarabel (the oracle): `Some((U, objective))`, or `None` where it is
    /// infeasible.
    pub fn solve_oracle(&self, p: &[f64]) -> Option<(Vec<f64>, f64)> {
        let (nu, m) = (self.n_u(), self.n_rows());
        let pv = DVector::from_column_slice(p);
        let q = &self.f * &pv + &self.f0;
        let b = &self.w + &self.s * &pv;
        let pm = csc(&self.h, true);
        let am = csc(&self.g, false);
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-12)
            .tol_gap_rel(1e-12)
            .tol_feas(1e-12)
            .max_iter(300)
            .build()
            .ok()?;
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let mut solver =
            DefaultSolver::new(&pm, q.as_slice(), &am, b.as_slice(), &cones, settings).ok()?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let mut u = solver.solution.x[..nu].to_vec();
                // polish: solve the KKT system of the active set exactly (an interior point
                // leaves about 1e-6 in the weakly weighted inputs, see the spec's note)
                if let Some(up) = self.polish(&q, &b, &u, &solver.solution.z) {
                    u = up;
                }
                let obj = self.objective(p, &u);
                Some((u, obj))
            }
            _ => None,
        }
    }
}

impl MpQp {
    /// Refines an interior-point solution to the exact optimum: a primal-dual active-set
    /// iteration from the rows tight at `u` (solve the equality-constrained QP, drop a negative
    /// multiplier or add the most violated row, repeat). `None` if it does not settle.
    fn polish(
        &self,
        q: &DVector<f64>,
        b: &DVector<f64>,
        u: &[f64],
        _z: &[f64],
    ) -> Option<Vec<f64>> {
        let (nu, m) = (self.n_u(), self.n_rows());
        let uv = DVector::from_column_slice(u);
        let slack = b - &self.g * &uv;
        let mut active: Vec<usize> = (0..m)
            .filter(|&i| slack[i] < 1e-7 * (1.0 + b[i].abs()))
            .collect();
        let tol = 1e-11 * (1.0 + b.amax());
        for _ in 0..4 * m {
            let na = active.len();
            let mut k = DMatrix::zeros(nu + na, nu + na);
            k.view_mut((0, 0), (nu, nu)).copy_from(&self.h);
            for (t, &i) in active.iter().enumerate() {
                for j in 0..nu {
                    k[(nu + t, j)] = self.g[(i, j)];
                    k[(j, nu + t)] = self.g[(i, j)];
                }
            }
            let mut rhs = DVector::zeros(nu + na);
            for j in 0..nu {
                rhs[j] = -q[j];
            }
            for (t, &i) in active.iter().enumerate() {
                rhs[nu + t] = b[i];
            }
            let sol = k.lu().solve(&rhs)?;
            if !sol.iter().all(|v| v.is_finite()) {
                return None;
            }
            // the multipliers of G U <= b are the last entries (sign: H U + q + G_A' lambda = 0)
            let (t_min, l_min) = (0..na).fold((0, 0.0f64), |(bt, bl), t| {
                if sol[nu + t] < bl {
                    (t, sol[nu + t])
                } else {
                    (bt, bl)
                }
            });
            if l_min < -1e-10 {
                active.remove(t_min);
                continue;
            }
            let up = DVector::from_iterator(nu, sol.iter().take(nu).copied());
            let viol = &self.g * &up - b;
            let (i_max, v_max) =
                (0..m)
                    .filter(|i| !active.contains(i))
                    .fold((usize::MAX, tol), |(bi, bv), i| {
                        if viol[i] > bv {
                            (i, viol[i])
                        } else {
                            (bi, bv)
                        }
                    });
            if i_max == usize::MAX || v_max <= tol {
                return Some(up.iter().copied().collect());
            }
            active.push(i_max);
        }
        None
    }
}

fn csc(m: &DMatrix<f64>, upper: bool) -> CscMatrix<f64> {
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            if upper && i > j {
                continue;
            }
            if m[(i, j)] != 0.0 {
                rowval.push(i);
                nzval.push(m[(i, j)]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m.nrows(), m.ncols(), colptr, rowval, nzval)
}
