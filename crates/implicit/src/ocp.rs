//! The optimal control problem of spec section 2, as stage functions for the SQP.
//!
//! Cost per stage (no factor 1/2): `|sqrt(W_f) (y(x) - r)|^2 + sum rho(z)^2 + |sqrt(W_u) u|^2` with
//! the washout residuals `rho(z) = sqrt(W(|z|)) z` of `s_long, s_lat, omega_long, omega_lat`; the
//! terminal stage has no input term. The Hessian is Gauss-Newton, `2 J' J`, for the tracking and
//! input residuals, and exact for the washout terms `W(|z|) z^2` (convex in `z`; a generalised
//! Gauss-Newton Hessian, still positive semidefinite); the gradient is exact.
//!
//! Constraints, each written `g(z) <= 0` and normalised so that its bound is 1 (a box row is
//! divided by the larger end of its interval, a circle by `R^2`, an octagon row by `R`):
//!
//! - inputs (stages `0..N-1`, hard): the box of each commanded acceleration;
//! - states (stages `1..N`, soft): boxes on `omega, theta, v, a_tran` of both channels, the braking
//!   tilts, the braking-displacement and displacement circles `(p_long^2 + p_lat^2 - R^2)/R^2`, and
//!   for each circle the eight tangent rows `(cos phi_j p_long + sin phi_j p_lat - R)/R`,
//!   `phi_j = j pi/4`, of the octagon around it, which keep the circle visible to a QP linearised at
//!   the origin, where the circle's gradient vanishes (implied by the circle, so they change no
//!   solution).

use mca_model::{
    config::Bound, iu, ix, BrakingCoefficients, Channel, Config, Input, Limits, Output,
    PlatformModel, ReferenceMode, State, WashoutWeight, LAT, LONG, NU, NX,
};
use nalgebra::SMatrix;

use crate::qp::{QpRow, QpStage, VecZ, MAX_ROW_NNZ, NZ};

/// The problem data: model, weights, limits, horizon.
#[derive(Clone, Debug, PartialEq)]
pub struct NmpcProblem {
    /// The 12-state model.
    pub model: PlatformModel,
    /// Horizon `N`.
    pub horizon: usize,
    /// Reference over the horizon.
    pub reference: ReferenceMode,
    /// `W_f` diagonal.
    pub w_f: [f64; 2],
    /// `W_u` diagonal.
    pub w_u: [f64; 4],
    /// Adaptive displacement weight.
    pub washout_s: WashoutWeight,
    /// Adaptive tilt-rate weight.
    pub washout_omega: WashoutWeight,
    /// Hard limits (SI).
    pub limits: Limits,
    /// Braking coefficients.
    pub braking: BrakingCoefficients,
}

/// A linear function of the state, `sum coef x[idx]` (at most 3 entries).
#[derive(Clone, Copy, Debug)]
struct Lin {
    idx: [usize; 3],
    coef: [f64; 3],
    n: usize,
}

impl Lin {
    fn eval(&self, x: &State) -> f64 {
        (0..self.n).map(|j| self.coef[j] * x[self.idx[j]]).sum()
    }
}

impl NmpcProblem {
    /// The problem of a (validated) configuration.
    pub fn new(cfg: &Config) -> Self {
        Self {
            model: PlatformModel::new(cfg),
            horizon: cfg.horizon(),
            reference: cfg.nmpc.reference,
            w_f: cfg.cost.w_f,
            w_u: cfg.cost.w_u,
            washout_s: WashoutWeight::displacement(&cfg.cost),
            washout_omega: WashoutWeight::tilt_rate(&cfg.cost),
            limits: cfg.limits(),
            braking: BrakingCoefficients::new(&cfg.braking),
        }
    }

    /// The reference of stage `k` from the window given to the controller (`window[0]` is now).
    pub fn stage_reference(&self, window: &[Output], k: usize) -> Output {
        match (self.reference, window.len()) {
            (_, 0) => Output::zeros(),
            (ReferenceMode::Hold, _) => window[0],
            (ReferenceMode::Preview, n) => window[k.min(n - 1)],
        }
    }

    fn washout_terms(&self) -> [(usize, WashoutWeight); 4] {
        [
            (ix::S_LONG, self.washout_s),
            (ix::S_LAT, self.washout_s),
            (ix::OMEGA_LONG, self.washout_omega),
            (ix::OMEGA_LAT, self.washout_omega),
        ]
    }

    /// The stage cost `l(x, u, r)` (`u = None` for the terminal cost).
    pub fn stage_cost(&self, x: &State, u: Option<&Input>, r: &Output) -> f64 {
        let y = self.model.output(x);
        let mut c = 0.0;
        for i in 0..2 {
            let e = y[i] - r[i];
            c += self.w_f[i] * e * e;
        }
        for (i, w) in self.washout_terms() {
            let (rho, _) = w.residual(x[i]);
            c += rho * rho;
        }
        if let Some(u) = u {
            for j in 0..NU {
                c += self.w_u[j] * u[j] * u[j];
            }
        }
        c
    }

    /// The (generalised) Gauss-Newton Hessian and the exact gradient of the stage cost at `z`
    /// (`terminal`: no input term; the input block then holds an identity so that it stays
    /// definite, and its gradient is zero).
    pub fn cost_derivatives(
        &self,
        z: &VecZ,
        r: &Output,
        terminal: bool,
        h: &mut SMatrix<f64, NZ, NZ>,
        g: &mut VecZ,
    ) {
        h.fill(0.0);
        g.fill(0.0);
        let x: State = z.fixed_rows::<NX>(0).into_owned();
        let y = self.model.output(&x);
        let c = self.model.output_jacobian(&x);
        for i in 0..2 {
            let sw = self.w_f[i].sqrt();
            let e = sw * (y[i] - r[i]);
            let row = c.row(i) * sw;
            for a in 0..NX {
                if row[a] == 0.0 {
                    continue;
                }
                g[a] += 2.0 * row[a] * e;
                for b in 0..NX {
                    h[(a, b)] += 2.0 * row[a] * row[b];
                }
            }
        }
        // the washout terms are convex scalar functions: their exact second derivative keeps
        // the Hessian semidefinite and gives the SQP its fast local convergence (with the
        // Gauss-Newton `2 rho'^2` instead, which underestimates it by about a quarter, the
        // iterations converge only linearly: 10-80 per step on the multi-event scenario)
        for (i, w) in self.washout_terms() {
            let (_, d1, d2) = w.term(x[i]);
            h[(i, i)] += d2;
            g[i] += d1;
        }
        for j in 0..NU {
            if terminal {
                h[(NX + j, NX + j)] = 1.0;
            } else {
                h[(NX + j, NX + j)] = 2.0 * self.w_u[j];
                g[NX + j] = 2.0 * self.w_u[j] * z[NX + j];
            }
        }
    }

    fn braking_s(&self, ch: Channel) -> Lin {
        Lin {
            idx: [ch.s, ch.v, ch.a_tran],
            coef: [1.0, self.braking.s_v, self.braking.s_a],
            n: 3,
        }
    }

    fn braking_theta(&self, ch: Channel) -> Lin {
        Lin {
            idx: [ch.theta, ch.omega, ch.a_rot],
            coef: [1.0, self.braking.theta_omega, self.braking.theta_a],
            n: 3,
        }
    }

    fn displacement(ch: Channel) -> Lin {
        Lin {
            idx: [ch.s, 0, 0],
            coef: [1.0, 0.0, 0.0],
            n: 1,
        }
    }

    /// Writes the linearisation at `z` of stage `k`'s constraints into `stage.rows`: each row is
    /// `grad g(z)' dz <= -g(z)`, so `-ub` is the constraint's value at `z`.
    pub fn linearise_rows(&self, k: usize, z: &VecZ, stage: &mut QpStage) {
        stage.n_rows = 0;
        let x: State = z.fixed_rows::<NX>(0).into_owned();
        let l = &self.limits;
        if k < self.horizon {
            for (j, b) in [
                (iu::LONG_TRAN, l.u[0]),
                (iu::LONG_ROT, l.u[1]),
                (iu::LAT_TRAN, l.u[2]),
                (iu::LAT_ROT, l.u[3]),
            ] {
                push_box(stage, NX + j, z[NX + j], b, false);
            }
        }
        if k == 0 {
            return;
        }
        for (i, b) in [
            (ix::OMEGA_LONG, l.omega_long),
            (ix::OMEGA_LAT, l.omega_lat),
            (ix::THETA_LONG, l.theta_long),
            (ix::THETA_LAT, l.theta_lat),
            (ix::V_LONG, l.v_long),
            (ix::V_LAT, l.v_lat),
            (ix::A_LONG_TRAN, l.a_long_tran),
            (ix::A_LAT_TRAN, l.a_lat_tran),
        ] {
            push_box(stage, i, x[i], b, true);
        }
        for (ch, b) in [(LONG, l.braking_theta_long), (LAT, l.braking_theta_lat)] {
            let lin = self.braking_theta(ch);
            let v = lin.eval(&x);
            let scale = b.min.abs().max(b.max.abs()).max(f64::MIN_POSITIVE);
            let mut up = QpRow {
                ub: -(v - b.max) / scale,
                soft: true,
                ..QpRow::default()
            };
            let mut lo = QpRow {
                ub: -(b.min - v) / scale,
                soft: true,
                ..QpRow::default()
            };
            for j in 0..lin.n {
                up.push(lin.idx[j], lin.coef[j] / scale);
                lo.push(lin.idx[j], -lin.coef[j] / scale);
            }
            stage.push_row(up);
            stage.push_row(lo);
        }
        for (p_long, p_lat, r) in [
            (
                self.braking_s(LONG),
                self.braking_s(LAT),
                l.braking_displacement_radius,
            ),
            (
                Self::displacement(LONG),
                Self::displacement(LAT),
                l.displacement_radius,
            ),
        ] {
            let (pl, pa) = (p_long.eval(&x), p_lat.eval(&x));
            // circle
            let r2 = r * r;
            let mut circ = QpRow {
                ub: -(pl * pl + pa * pa - r2) / r2,
                soft: true,
                ..QpRow::default()
            };
            for j in 0..p_long.n {
                circ.push(p_long.idx[j], 2.0 * pl * p_long.coef[j] / r2);
            }
            for j in 0..p_lat.n {
                circ.push(p_lat.idx[j], 2.0 * pa * p_lat.coef[j] / r2);
            }
            stage.push_row(circ);
            // octagon
            for j in 0..8 {
                let phi = j as f64 * std::f64::consts::FRAC_PI_4;
                let (s, c) = phi.sin_cos();
                let mut row = QpRow {
                    ub: -(c * pl + s * pa - r) / r,
                    soft: true,
                    ..QpRow::default()
                };
                for m in 0..p_long.n {
                    if c.abs() > 1e-12 {
                        row.push(p_long.idx[m], c * p_long.coef[m] / r);
                    }
                }
                for m in 0..p_lat.n {
                    if s.abs() > 1e-12 {
                        row.push(p_lat.idx[m], s * p_lat.coef[m] / r);
                    }
                }
                debug_assert!(row.nnz as usize <= MAX_ROW_NNZ);
                stage.push_row(row);
            }
        }
    }
}

impl NmpcProblem {
    /// Index of the braking-displacement circle's row in stage `k` (the displacement circle's is
    /// 9 further): after the input rows (8, stages before `N`), the state boxes (16) and the
    /// braking tilts (4).
    pub fn circle_row(&self, k: usize) -> usize {
        if k < self.horizon {
            28
        } else {
            20
        }
    }

    /// Adds the curvature of the two circle constraints, weighted by their multipliers, to the
    /// stage Hessian `h` (the exact Lagrangian Hessian of those rows; positive semidefinite since
    /// the circles are convex and the multipliers nonnegative). Without it the SQP converges only
    /// linearly along the workspace boundary.
    pub fn add_circle_curvature(&self, k: usize, lam: &[f64], h: &mut SMatrix<f64, NZ, NZ>) {
        if k == 0 {
            return;
        }
        let base = self.circle_row(k);
        let l = &self.limits;
        for (row, p_long, p_lat, r) in [
            (
                base,
                self.braking_s(LONG),
                self.braking_s(LAT),
                l.braking_displacement_radius,
            ),
            (
                base + 9,
                Self::displacement(LONG),
                Self::displacement(LAT),
                l.displacement_radius,
            ),
        ] {
            let m = lam.get(row).copied().unwrap_or(0.0).max(0.0);
            if m == 0.0 {
                continue;
            }
            let w = 2.0 * m / (r * r);
            for p in [p_long, p_lat] {
                for a in 0..p.n {
                    for b in 0..p.n {
                        h[(p.idx[a], p.idx[b])] += w * p.coef[a] * p.coef[b];
                    }
                }
            }
        }
    }
}

/// Pushes the two rows of `lo <= v <= hi` on `z[i]`, normalised by the larger end.
fn push_box(stage: &mut QpStage, i: usize, v: f64, b: Bound, soft: bool) {
    let scale = b.min.abs().max(b.max.abs()).max(f64::MIN_POSITIVE);
    stage.push_row(QpRow::new(&[(i, 1.0 / scale)], -(v - b.max) / scale, soft));
    stage.push_row(QpRow::new(&[(i, -1.0 / scale)], -(b.min - v) / scale, soft));
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn z_sample() -> VecZ {
        let mut z = VecZ::zeros();
        for (i, v) in z.iter_mut().enumerate() {
            *v = 0.05 * ((i as f64) * 1.7 + 0.3).sin();
        }
        z
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let p = NmpcProblem::new(&Config::default());
        let z = z_sample();
        let r = Output::new(0.4, -0.2);
        let mut h = SMatrix::zeros();
        let mut g = VecZ::zeros();
        p.cost_derivatives(&z, &r, false, &mut h, &mut g);
        let f = |z: &VecZ| {
            let x: State = z.fixed_rows::<NX>(0).into_owned();
            let u: Input = z.fixed_rows::<NU>(NX).into_owned();
            p.stage_cost(&x, Some(&u), &r)
        };
        for i in 0..NZ {
            let hstep = 1e-6;
            let mut zp = z;
            let mut zm = z;
            zp[i] += hstep;
            zm[i] -= hstep;
            let fd = (f(&zp) - f(&zm)) / (2.0 * hstep);
            // central difference error O(h^2) ~ 1e-12 and rounding eps f / h ~ 1e-10
            assert_relative_eq!(g[i], fd, epsilon = 1e-7, max_relative = 1e-6);
        }
    }

    #[test]
    fn circle_rows_are_where_the_curvature_expects_them() {
        let p = NmpcProblem::new(&Config::default());
        let mut z = z_sample();
        z[ix::S_LONG] = 0.3;
        z[ix::S_LAT] = -0.2;
        for k in [1, p.horizon] {
            let mut st = QpStage::default();
            p.linearise_rows(k, &z, &mut st);
            let c = p.circle_row(k);
            // the displacement circle: value (0.09 + 0.04) / 0.25 - 1
            assert!((-st.rows[c + 9].ub - (0.13 / 0.25 - 1.0)).abs() < 1e-12);
            // its curvature: 2 m / R^2 on s_long and s_lat
            let mut lam = [0.0; crate::qp::MAX_ROWS];
            lam[c + 9] = 0.5;
            let mut h = SMatrix::zeros();
            p.add_circle_curvature(k, &lam, &mut h);
            assert!((h[(ix::S_LONG, ix::S_LONG)] - 4.0).abs() < 1e-12);
            assert!((h[(ix::S_LAT, ix::S_LAT)] - 4.0).abs() < 1e-12);
        }
    }

    #[test]
    fn row_gradients_match_finite_differences() {
        let p = NmpcProblem::new(&Config::default());
        let z = z_sample();
        let mut st = QpStage::default();
        p.linearise_rows(3, &z, &mut st);
        assert_eq!(st.n_rows, 8 + 16 + 4 + 18);
        let mut sp = QpStage::default();
        let mut sm = QpStage::default();
        for i in 0..NZ {
            let h = 1e-6;
            let mut zp = z;
            let mut zm = z;
            zp[i] += h;
            zm[i] -= h;
            p.linearise_rows(3, &zp, &mut sp);
            p.linearise_rows(3, &zm, &mut sm);
            for r in 0..st.n_rows {
                // g = -ub
                let fd = (-sp.rows[r].ub + sm.rows[r].ub) / (2.0 * h);
                let mut e = VecZ::zeros();
                e[i] = 1.0;
                assert_relative_eq!(st.rows[r].dot(&e), fd, epsilon = 1e-6);
            }
        }
    }
}
