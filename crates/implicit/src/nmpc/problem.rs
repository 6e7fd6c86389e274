//! The optimal control problem of docs/problem.md section 2, as stage functions for the SQP.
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
//!
//! With `nmpc.leg_limits` ([`NmpcProblem::with_leg_limits`]) stages `1..N` also hold the
//! hexapod's six legs, soft like the other state rows: `-1 <= (L_i(x) - L_0) / (stroke/2) <= 1`
//! with `L_i` the inverse kinematics of the state's pose ([`mca_hexapod::Hexapod::mca_pose`]),
//! linearised at each SQP iterate with the exact Jacobian (twelve sides a stage; their
//! curvature is left out of the Hessian).
//!
//! In each stage's QP ([`RowLayout`]) an interval is one two-sided constraint (a box bound where
//! it constrains a single variable, else a row), a circle a one-sided row, and the octagon's
//! tangents `j` and `j + 4` one two-sided row; the `g_i` above are its sides.

use mca_model::{
    ix, Constraints, Dof, Input, Limits, ModelConfig, Output, PlatformModel, State, WashoutWeight,
};
use nalgebra::{SMatrix, SVector};

use mca_hexapod::Hexapod;

use crate::config::{NmpcConfig, ReferenceMode};
use crate::error::SetupError;
use crate::nmpc::layout::RowLayout;
use crate::nmpc::reach::Reach;
use crate::qp::{QpStage, MAX_ROWS};

/// The platform state of a stage point's first `nx` entries (the states a controller of fewer
/// degrees of freedom does not plan are 0: they are held at neutral).
#[inline(always)]
pub(crate) fn state_of_point<const NZ: usize>(z: &SVector<f64, NZ>, nx: usize) -> State {
    let mut x = State::zeros();
    x.as_mut_slice()[..nx].copy_from_slice(&z.as_slice()[..nx]);
    x
}

/// The problem data: model, weights, limits, horizon. Its degrees of freedom
/// ([`Self::dof`]) fix the states and inputs it plans, a prefix of the platform's: 12 and 4 in
/// 4-DoF, 18 and 6 in 6-DoF (the solver's dimensions, [`crate::NmpcSolver`]).
#[derive(Clone, Debug, PartialEq)]
pub struct NmpcProblem {
    /// The platform model.
    pub model: PlatformModel,
    /// Horizon `N` (the row layout is built for it, so it is fixed when the problem is made).
    horizon: usize,
    /// Reference over the horizon.
    pub reference: ReferenceMode,
    /// `W_f` diagonal, by output ([`mca_model::iy`]; only the first [`Dof::ny`] count).
    pub w_f: [f64; 4],
    /// `W_u` diagonal.
    pub w_u: [f64; 6],
    /// The adaptive washout terms: state and weight (surge, sway, pitch and roll rates; in
    /// 6-DoF heave and yaw angle as well).
    washout: [(usize, WashoutWeight); 6],
    /// How many of them apply.
    n_washout: usize,
    /// The hard limits and the braking coefficients the rows were built from.
    constraints: Constraints,
    /// The constraint rows of each stage.
    layout: RowLayout,
    /// The hexapod whose legs the rows hold (`None`: no leg rows).
    legs: Option<Hexapod>,
    /// How far inside each end of its stroke a leg row keeps its leg, m.
    leg_margin: f64,
    /// The reach of the QPs' states, which leaves out the constraints no input can reach.
    reach: Reach,
}

impl NmpcProblem {
    /// The problem of the platform's (validated) sections and the `[nmpc]` section; fails when
    /// its rows do not fit a stage.
    pub fn new(cfg: &ModelConfig, nmpc: &NmpcConfig) -> Result<Self, SetupError> {
        let constraints = Constraints::new(cfg);
        if nmpc.horizon <= 0 {
            return Err(SetupError::Setting {
                name: "horizon",
                value: nmpc.horizon as f64,
                reason: "must be at least 1",
            });
        }
        let horizon = nmpc.horizon();
        let model = PlatformModel::new(cfg);
        let layout = RowLayout::new(&constraints, horizon)?;
        let reach = Reach::new(&model.ad, &model.bd, &constraints, &layout, horizon);
        let c = &cfg.cost;
        let (s, omega) = (WashoutWeight::displacement(c), WashoutWeight::tilt_rate(c));
        Ok(Self {
            horizon,
            reference: nmpc.reference,
            w_f: [c.w_f[0], c.w_f[1], c.w_f_vert, c.w_omega_yaw],
            w_u: [
                c.w_u[0],
                c.w_u[1],
                c.w_u[2],
                c.w_u[3],
                c.w_u_heave_yaw[0],
                c.w_u_heave_yaw[1],
            ],
            washout: [
                (ix::S_LONG, s),
                (ix::S_LAT, s),
                (ix::OMEGA_LONG, omega),
                (ix::OMEGA_LAT, omega),
                (ix::S_VERT, WashoutWeight::heave(c)),
                (ix::PSI, WashoutWeight::yaw(c)),
            ],
            n_washout: match model.dof {
                Dof::Four => 4,
                Dof::Six => 6,
            },
            model,
            layout,
            constraints,
            legs: None,
            leg_margin: nmpc.leg_margin_m,
            reach,
        })
    }

    /// The problem with the hexapod's leg lengths as soft rows of stages `1..N`, each
    /// `nmpc.leg_margin_m` inside both ends of its stroke.
    pub fn with_leg_limits(mut self, hex: &Hexapod) -> Result<Self, SetupError> {
        if !(0.0..0.5 * (hex.leg_max - hex.leg_min)).contains(&self.leg_margin) {
            return Err(SetupError::Setting {
                name: "leg_margin_m",
                value: self.leg_margin,
                reason: "must be at least 0 and less than half the stroke",
            });
        }
        self.layout = RowLayout::with_legs(
            &self.constraints,
            self.horizon,
            Some((hex, self.leg_margin)),
            MAX_ROWS,
        )?;
        self.reach = Reach::new(
            &self.model.ad,
            &self.model.bd,
            &self.constraints,
            &self.layout,
            self.horizon,
        );
        self.legs = Some(hex.clone());
        Ok(self)
    }

    /// The degrees of freedom it cues.
    pub fn dof(&self) -> Dof {
        self.model.dof
    }

    /// The model's transition matrices over the states and inputs the problem plans (`NX`,
    /// `NU`: [`Dof::nx`], [`Dof::nu`]; the other chains are decoupled from them).
    pub fn matrices<const NX: usize, const NU: usize>(
        &self,
    ) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        (
            self.model.ad.fixed_view::<NX, NX>(0, 0).into_owned(),
            self.model.bd.fixed_view::<NX, NU>(0, 0).into_owned(),
        )
    }

    /// The hexapod whose legs the rows hold, if any.
    pub fn leg_limits(&self) -> Option<&Hexapod> {
        self.legs.as_ref()
    }

    /// The hard limits (SI).
    pub fn limits(&self) -> &Limits {
        &self.constraints.limits
    }

    /// The hard limits and braking coefficients.
    pub fn constraints(&self) -> &Constraints {
        &self.constraints
    }

    /// The reference of stage `k` from the window given to the controller (`window[0]` is now).
    pub fn stage_reference(&self, window: &[Output], k: usize) -> Output {
        match (self.reference, window.len()) {
            (_, 0) => Output::zeros(),
            (ReferenceMode::Hold, _) => window[0],
            (ReferenceMode::Preview, n) => window[k.min(n - 1)],
        }
    }

    /// The adaptive washout terms that apply: state index and weight.
    #[inline(always)]
    pub fn washout_terms(&self) -> &[(usize, WashoutWeight)] {
        &self.washout[..self.n_washout]
    }

    /// The stage cost `l(x, u, r)` (`u = None` for the terminal cost).
    #[inline(always)]
    pub fn stage_cost(&self, x: &State, u: Option<&Input>, r: &Output) -> f64 {
        let y = self.model.output(x);
        let mut c = 0.0;
        for i in 0..self.dof().ny() {
            let e = y[i] - r[i];
            c += self.w_f[i] * e * e;
        }
        for &(i, w) in self.washout_terms() {
            let (rho, _) = w.residual(x[i]);
            c += rho * rho;
        }
        if let Some(u) = u {
            for j in 0..self.dof().nu() {
                c += self.w_u[j] * u[j] * u[j];
            }
        }
        c
    }

    /// The (generalised) Gauss-Newton Hessian and the exact gradient of the stage cost at `z`
    /// (`terminal`: no input term; the input block then holds an identity so that it stays
    /// definite, and its gradient is zero).
    #[inline(always)]
    pub fn cost_derivatives<const NZ: usize>(
        &self,
        z: &SVector<f64, NZ>,
        r: &Output,
        terminal: bool,
        h: &mut SMatrix<f64, NZ, NZ>,
        g: &mut SVector<f64, NZ>,
    ) {
        // assigned whole (a store of zeros), where `fill` walked nalgebra's element iterator
        // (3.6% of an sqp run's instructions)
        *h = SMatrix::zeros();
        *g = SVector::zeros();
        let (nx, nu) = (self.dof().nx(), self.dof().nu());
        debug_assert_eq!(nx + nu, NZ);
        let x = state_of_point(z, nx);
        let (y, c) = self.model.output_and_jacobian(&x);
        for i in 0..self.dof().ny() {
            let sw = self.w_f[i].sqrt();
            let e = sw * (y[i] - r[i]);
            let row = c.row(i) * sw;
            for a in 0..nx {
                if row[a] == 0.0 {
                    continue;
                }
                g[a] += 2.0 * row[a] * e;
                for b in 0..nx {
                    h[(a, b)] += 2.0 * row[a] * row[b];
                }
            }
        }
        // the washout terms are convex scalar functions: their exact second derivative keeps
        // the Hessian semidefinite and gives the SQP its fast local convergence (the
        // Gauss-Newton `2 rho'^2` converges only linearly: docs/decisions.md D5)
        for &(i, w) in self.washout_terms() {
            let (_, d1, d2) = w.term(x[i]);
            h[(i, i)] += d2;
            g[i] += d1;
        }
        for j in 0..nu {
            if terminal {
                h[(nx + j, nx + j)] = 1.0;
            } else {
                h[(nx + j, nx + j)] = 2.0 * self.w_u[j];
                g[nx + j] = 2.0 * self.w_u[j] * z[nx + j];
            }
        }
    }

    /// Horizon `N`.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The reach of the QPs' states from their initial state, which leaves out of a QP the
    /// constraints no input can reach ([`Reach::screen`]).
    pub fn reach(&self) -> &Reach {
        &self.reach
    }

    /// The row layout of the stages' constraints.
    pub fn layout(&self) -> &RowLayout {
        &self.layout
    }

    /// Writes the linearisation at `z` of stage `k`'s constraints into `stage`'s bounds and
    /// rows, in the order of [`RowLayout::rows`]: each constraint is
    /// `lo(z) <= grad g(z)' dz <= hi(z)` with its ends measured from the value at `z`, so a
    /// side's right-hand side `ub` is minus that side's value at `z`.
    #[inline(always)]
    pub fn linearise_rows<const NX: usize, const NU: usize, const NZ: usize>(
        &self,
        k: usize,
        z: &SVector<f64, NZ>,
        stage: &mut QpStage<NX, NU, NZ>,
    ) {
        let x = state_of_point(z, NX);
        let (bounds, rows) = self.layout.defs(k);
        // the layout was checked against the capacities when it was made
        stage.n_bounds = bounds.len();
        for (b, def) in stage.bounds.iter_mut().zip(bounds) {
            *b = def.linearise(z);
        }
        stage.n_rows = rows.len();
        // the legs' lengths and gradients once a stage, where it has leg rows
        let legs = match &self.legs {
            Some(hex) if self.layout.class(k).has_legs => Some(hex.legs_with_gradient(&x)),
            _ => None,
        };
        for (row, def) in stage.rows.iter_mut().zip(rows) {
            *row = def.linearise(z, &x, legs.as_ref());
        }
    }

    /// Calls `f(slot, excess)` for each present soft side of stage `k`'s constraints at `z`:
    /// its slot as [`QpStage::side`] numbers them (`2 j` the upper end of constraint `j`,
    /// `2 j + 1` the lower) and its violation at `z`, `max(value, 0)`. The values
    /// [`Self::linearise_rows`] gives the same sides, without their gradients (the merit
    /// function reads only these).
    #[inline(always)]
    pub fn soft_excess<const NZ: usize>(
        &self,
        k: usize,
        z: &SVector<f64, NZ>,
        mut f: impl FnMut(usize, f64),
    ) {
        let x = state_of_point(z, self.dof().nx());
        let (bounds, rows) = self.layout.defs(k);
        let legs = match &self.legs {
            // the lengths exactly as the linearisation computes them
            Some(hex) if self.layout.class(k).has_legs => Some(hex.legs_with_gradient(&x).0),
            _ => None,
        };
        let ends = bounds
            .iter()
            .map(|b| {
                let (lo, hi) = b.ends(z);
                (lo, hi, b.soft)
            })
            .chain(rows.iter().map(|r| r.ends(z, &x, legs.as_ref())));
        for (j, (lo, hi, soft)) in ends.enumerate() {
            if !soft {
                continue;
            }
            // a side is present unless its end is infinite ([`QpStage::side`])
            if hi != f64::INFINITY {
                f(2 * j, (-hi).max(0.0));
            }
            if -lo != f64::INFINITY {
                f(2 * j + 1, lo.max(0.0));
            }
        }
    }

    /// The second-order correction of stage `k`'s disc rows for the step `dz` from `z`: each
    /// disc row's ends move by the part of the disc's value at `z + dz` that the linearisation
    /// at `z` misses, `c(z + dz) - c(z) - c'(z) dz` (the curvature `|dp|^2 / R^2`), so that a QP
    /// solved again from `z` with the same normals aims at the disc as the full step met it
    /// (Nocedal and Wright, section 18.3; IPOPT's correction). `stage` holds the rows
    /// linearised at `z`; the other rows are linear and stay as they are. Returns the largest
    /// correction.
    pub fn correct_discs<const NX: usize, const NU: usize, const NZ: usize>(
        &self,
        k: usize,
        z: &SVector<f64, NZ>,
        dz: &SVector<f64, NZ>,
        stage: &mut QpStage<NX, NU, NZ>,
    ) -> f64 {
        let (_, rows) = self.layout.defs(k);
        let zt = z + dz;
        let xt = state_of_point(&zt, NX);
        let nb = stage.n_bounds;
        let mut largest = 0.0f64;
        for &(con, ..) in self.layout.discs(k) {
            let r = con - nb;
            let (Some(def), Some(row)) = (rows.get(r), stage.rows.get_mut(r)) else {
                continue;
            };
            // a disc left out of this QP as out of reach (crate::nmpc::reach) has no end to correct
            // (its infinite end would turn into NaN)
            if !row.upper.is_finite() {
                continue;
            }
            // the rows' ends are in the step's coordinates: upper = hi - c(z)
            let at_trial = def.linearise(&zt, &xt, None);
            let delta = (row.upper - at_trial.upper) - row.dot(dz);
            row.upper -= delta;
            largest = largest.max(delta.abs());
        }
        largest
    }

    /// Adds the curvature of the disc constraints, weighted by their multipliers (by side, as
    /// [`crate::qp::QpSolution::lambda`]), to the stage Hessian `h` (the exact Lagrangian
    /// Hessian of those rows; positive semidefinite since the discs are convex and the
    /// multipliers nonnegative). Without it the SQP converges only linearly along the workspace
    /// boundary.
    #[inline(always)]
    pub fn add_circle_curvature<const NZ: usize>(
        &self,
        k: usize,
        lam: &[f64],
        h: &mut SMatrix<f64, NZ, NZ>,
    ) {
        for &(con, long, lat, r) in self.layout.discs(k) {
            // a disc has only its upper side, 2j
            let m = lam.get(2 * con).copied().unwrap_or(0.0).max(0.0);
            if m == 0.0 {
                continue;
            }
            let w = 2.0 * m / (r * r);
            for p in [long, lat] {
                for &(a, ca) in p.terms() {
                    for &(b, cb) in p.terms() {
                        h[(a, b)] += w * ca * cb;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nmpc::layout::RowKind;
    use crate::qp::{QpRow, VecZ, NZ};
    use approx::assert_relative_eq;
    use mca_model::{StateConstraint, NU4 as NU, NX4 as NX};

    fn z_sample() -> VecZ {
        let mut z: VecZ = VecZ::zeros();
        for (i, v) in z.iter_mut().enumerate() {
            *v = 0.05 * ((i as f64) * 1.7 + 0.3).sin();
        }
        z
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let p = NmpcProblem::new(&ModelConfig::default(), &NmpcConfig::default()).unwrap();
        let z = z_sample();
        let r = mca_model::planar(0.4, -0.2);
        let mut h = SMatrix::zeros();
        let mut g = VecZ::zeros();
        p.cost_derivatives(&z, &r, false, &mut h, &mut g);
        let f = |z: &VecZ| {
            let x = state_of_point(z, NX);
            let mut u = Input::zeros();
            u.fixed_rows_mut::<NU>(0).copy_from(&z.fixed_rows::<NU>(NX));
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
    fn rows_are_found_by_what_they_constrain() {
        let p = NmpcProblem::new(&ModelConfig::default(), &NmpcConfig::default()).unwrap();
        let mut z = z_sample();
        z[ix::S_LONG] = 0.3;
        z[ix::S_LAT] = -0.2;
        let disc = RowKind::Disc(StateConstraint::Displacement);
        assert_eq!(p.layout().find(0, disc), None);
        for k in [1, p.horizon] {
            let mut st = <QpStage>::default();
            p.linearise_rows(k, &z, &mut st);
            let c = p.layout().find(k, disc).unwrap();
            // a row, after the bounds, with only its upper end
            assert!(c >= st.n_bounds());
            let side = st.side(2 * c).unwrap();
            assert!(st.side(2 * c + 1).is_none());
            // the displacement circle: value (0.09 + 0.04) / 0.25 - 1
            assert!((-side.ub - (0.13 / 0.25 - 1.0)).abs() < 1e-12);
            // its curvature: 2 m / R^2 on s_long and s_lat, and on nothing else
            let mut lam = [0.0; crate::qp::MAX_SIDES];
            lam[2 * c] = 0.5;
            let mut h = SMatrix::<f64, NZ, NZ>::zeros();
            p.add_circle_curvature(k, &lam, &mut h);
            assert!((h[(ix::S_LONG, ix::S_LONG)] - 4.0).abs() < 1e-12);
            assert!((h[(ix::S_LAT, ix::S_LAT)] - 4.0).abs() < 1e-12);
            assert_eq!(h.iter().filter(|v| **v != 0.0).count(), 2);
            // an input's box, a bound: its upper end's value (u - max) / scale at
            // u_long_tran = z[NX], its lower end's (min - u) / scale
            let input = p.layout().find(k, RowKind::Input { input: 0 });
            assert_eq!(input.is_some(), k < p.horizon);
            if let Some(j) = input {
                assert!(j < st.n_bounds());
                let b = p.limits().u[0];
                let scale = b.max.abs().max(b.min.abs());
                let (up, lo) = (st.side(2 * j).unwrap(), st.side(2 * j + 1).unwrap());
                assert!((-up.ub - (z[NX] - b.max) / scale).abs() < 1e-12);
                assert!((-lo.ub - (b.min - z[NX]) / scale).abs() < 1e-12);
                assert!(!up.soft && !lo.soft);
                assert_eq!(st.used_bounds()[j].idx, NX);
            }
        }
    }

    /// The merit function's values-only pass gives each soft side of the linearised stage,
    /// by its slot, bit for bit, and no other side: with and without the leg rows, at points
    /// inside and outside the limits.
    #[test]
    fn soft_excess_is_the_linearised_stages_soft_sides() {
        let hex = Hexapod::new(&mca_hexapod::HexapodConfig::default()).unwrap();
        let plain = NmpcProblem::new(&ModelConfig::default(), &NmpcConfig::default()).unwrap();
        let legs = plain.clone().with_leg_limits(&hex).unwrap();
        let mut next = crate::uniform_for_tests(0x2545f4914f6cdd1d);
        let mut checked = 0;
        for p in [&plain, &legs] {
            for case in 0..40 {
                // up to twice the limits: many sides violated, the others inside
                let scale = if case < 20 { 0.5 } else { 2.0 };
                let l = p.limits();
                let mut z = z_sample();
                for (i, m) in [
                    (ix::OMEGA_LONG, l.omega_long.max),
                    (ix::THETA_LONG, l.theta_long.max),
                    (ix::V_LONG, 1.0),
                    (ix::OMEGA_LAT, l.omega_lat.max),
                    (ix::THETA_LAT, l.theta_lat.max),
                    (ix::V_LAT, 1.0),
                    (ix::A_LONG_TRAN, l.a_long_tran.max),
                    (ix::A_LAT_TRAN, l.a_lat_tran.max),
                    (ix::A_LONG_ROT, 1.0),
                    (ix::A_LAT_ROT, 1.0),
                ] {
                    z[i] = scale * m * next();
                }
                for (j, b) in l.u.iter().take(NU).enumerate() {
                    z[NX + j] = scale * b.max * next();
                }
                z[ix::S_LONG] = 0.6 * scale * next();
                z[ix::S_LAT] = 0.6 * scale * next();
                for k in [0, 1, p.horizon / 2, p.horizon] {
                    let mut st = <QpStage>::default();
                    p.linearise_rows(k, &z, &mut st);
                    let want: Vec<(usize, u64)> = st
                        .sides()
                        .filter(|(_, d)| d.soft)
                        .map(|(i, d)| (i, (-d.ub).max(0.0).to_bits()))
                        .collect();
                    assert!(st
                        .sides()
                        .filter(|(_, d)| d.soft)
                        .all(|(_, d)| d.weight == 1.0));
                    let mut got = Vec::new();
                    p.soft_excess(k, &z, |i, v| got.push((i, v.to_bits())));
                    assert_eq!(got, want, "stage {k}, case {case}");
                    checked += got.iter().filter(|(_, v)| f64::from_bits(*v) > 0.0).count();
                }
            }
        }
        // the cases reach outside the limits
        assert!(checked > 100, "{checked} violated sides");
    }

    #[test]
    fn leg_rows_are_the_legs_linearised_with_their_exact_gradient() {
        let hex = Hexapod::new(&mca_hexapod::HexapodConfig::default()).unwrap();
        let p = NmpcProblem::new(&ModelConfig::default(), &NmpcConfig::default())
            .unwrap()
            .with_leg_limits(&hex)
            .unwrap();
        // six leg rows after the twelve others of stages 1..N, none at stage 0
        assert_eq!(p.layout().rows(1).len(), 24 + 6);
        assert_eq!(p.layout().rows(p.horizon()).len(), 20 + 6);
        assert!(p.layout().find(0, RowKind::Leg { leg: 0 }).is_none());
        let mut z = z_sample();
        z[ix::S_LONG] = 0.3;
        z[ix::THETA_LAT] = -0.2;
        let x = state_of_point(&z, NX);
        let legs = hex.legs(&hex.mca_pose(&x));
        let half = 0.5 * (hex.leg_max - hex.leg_min);
        for k in [1, p.horizon()] {
            let mut st = <QpStage>::default();
            p.linearise_rows(k, &z, &mut st);
            for leg in 0..6u8 {
                let j = p.layout().find(k, RowKind::Leg { leg }).unwrap();
                let (up, lo) = (st.side(2 * j).unwrap(), st.side(2 * j + 1).unwrap());
                let l = legs[leg as usize];
                // the default margin, 0.02 m inside each end
                let m = NmpcConfig::default().leg_margin_m;
                assert!((-up.ub - (l - hex.leg_max + m) / half).abs() < 1e-12);
                assert!((-lo.ub - (hex.leg_min + m - l) / half).abs() < 1e-12);
                assert!(up.soft && lo.soft);
                // the row's gradient against central differences of the leg's length
                let row: QpRow = st.rows[j - st.n_bounds()];
                for i in [ix::S_LONG, ix::S_LAT, ix::THETA_LONG, ix::THETA_LAT] {
                    let eps = 1e-6;
                    let (mut xp, mut xm) = (x, x);
                    xp[i] += eps;
                    xm[i] -= eps;
                    let fd = (hex.legs(&hex.mca_pose(&xp))[leg as usize]
                        - hex.legs(&hex.mca_pose(&xm))[leg as usize])
                        / (2.0 * eps * half);
                    let mut e: VecZ = VecZ::zeros();
                    e[i] = 1.0;
                    assert!((row.dot(&e) - fd).abs() < 1e-8, "leg {leg} state {i}");
                }
            }
        }
    }

    /// In 6-DoF the leg rows hold the whole pose: their gradients with respect to all six
    /// position states (heave and yaw too) against central differences of the legs' lengths,
    /// and the cost's gradient against central differences of the 6-DoF stage cost.
    #[test]
    fn six_dof_leg_rows_and_cost_match_finite_differences() {
        const NX6: usize = mca_model::NX;
        const NU6: usize = mca_model::NU;
        const NZ6: usize = NX6 + NU6;
        type Z6 = SVector<f64, NZ6>;
        let hex = Hexapod::new(&mca_hexapod::HexapodConfig::default()).unwrap();
        let mut cfg = ModelConfig::default();
        cfg.platform.dof = 6;
        let p = NmpcProblem::new(&cfg, &NmpcConfig::default())
            .unwrap()
            .with_leg_limits(&hex)
            .unwrap();
        assert_eq!(p.dof(), Dof::Six);
        let mut z = Z6::zeros();
        for (i, v) in z.iter_mut().enumerate() {
            *v = 0.03 * ((i as f64) * 1.3 + 0.7).sin();
        }
        z[ix::S_VERT] = 0.08;
        z[ix::PSI] = 0.2;
        let x = state_of_point(&z, NX6);
        let half = 0.5 * (hex.leg_max - hex.leg_min);
        let mut st = QpStage::<NX6, NU6, NZ6>::default();
        p.linearise_rows(1, &z, &mut st);
        for leg in 0..6u8 {
            let j = p.layout().find(1, RowKind::Leg { leg }).unwrap();
            let row: QpRow = st.rows[j - st.n_bounds()];
            for i in mca_hexapod::LEG_STATES {
                let eps = 1e-6;
                let (mut xp, mut xm) = (x, x);
                xp[i] += eps;
                xm[i] -= eps;
                let fd = (hex.legs(&hex.mca_pose(&xp))[leg as usize]
                    - hex.legs(&hex.mca_pose(&xm))[leg as usize])
                    / (2.0 * eps * half);
                let mut e = Z6::zeros();
                e[i] = 1.0;
                assert!((row.dot(&e) - fd).abs() < 1e-8, "leg {leg} state {i}");
            }
        }
        // the heave and yaw bounds and braking rows are there
        for c in mca_model::StateConstraint::HEAVE_YAW {
            assert!(p.layout().find(1, RowKind::Interval(c)).is_some(), "{c:?}");
        }
        assert!(p.layout().find(0, RowKind::Input { input: 5 }).is_some());
        // the cost: 4 outputs, 6 washout terms, 6 inputs
        let r = Output::new(0.4, -0.2, 0.3, 0.1);
        let mut h = SMatrix::<f64, NZ6, NZ6>::zeros();
        let mut g = Z6::zeros();
        p.cost_derivatives(&z, &r, false, &mut h, &mut g);
        let f = |z: &Z6| {
            let x = state_of_point(z, NX6);
            let u = Input::from_fn(|j, _| z[NX6 + j]);
            p.stage_cost(&x, Some(&u), &r)
        };
        for i in 0..NZ6 {
            let step = 1e-6;
            let (mut zp, mut zm) = (z, z);
            zp[i] += step;
            zm[i] -= step;
            let fd = (f(&zp) - f(&zm)) / (2.0 * step);
            assert_relative_eq!(g[i], fd, epsilon = 1e-6, max_relative = 1e-6);
        }
        assert!(g[ix::PSI].abs() > 0.0 && g[ix::S_VERT].abs() > 0.0);
    }

    #[test]
    fn the_correction_leaves_a_disc_left_out_as_it_is() {
        // at rest the displacement disc of stage 1 is out of reach and left out; a second-order
        // correction along any step keeps it out, and corrects the discs that stay
        let p = NmpcProblem::new(&ModelConfig::default(), &NmpcConfig::default()).unwrap();
        let n = p.horizon();
        let mut stages = vec![<QpStage>::default(); n + 1];
        for (k, st) in stages.iter_mut().enumerate() {
            p.linearise_rows(k, &VecZ::zeros(), st);
        }
        assert!(p.reach().screen(&State::zeros(), &mut stages) > 0);
        let disc = p
            .layout()
            .find(1, RowKind::Disc(StateConstraint::Displacement))
            .unwrap();
        assert!(stages[1].side(2 * disc).is_none());
        let mut dz = VecZ::zeros();
        dz[ix::S_LONG] = 0.3;
        dz[ix::S_LAT] = 0.2;
        let z = VecZ::zeros();
        let largest = p.correct_discs(1, &z, &dz, &mut stages[1]);
        assert!(largest.is_finite());
        assert!(stages[1].side(2 * disc).is_none());
        let (_, upper, ..) = stages[1].con_ends(disc);
        assert_eq!(upper, f64::INFINITY);
        // at the horizon's end the disc is within reach: it stays and is corrected
        let disc_n = p
            .layout()
            .find(n, RowKind::Disc(StateConstraint::Displacement))
            .unwrap();
        let before = stages[n].side(2 * disc_n).unwrap().ub;
        let c = p.correct_discs(n, &z, &dz, &mut stages[n]);
        let after = stages[n].side(2 * disc_n).unwrap().ub;
        // the curvature |dp|^2 / R^2 = 0.13 / 0.25
        assert!((c - 0.52).abs() < 1e-12 && (before - after - 0.52).abs() < 1e-12);
    }

    #[test]
    fn a_layout_beyond_the_capacity_is_a_set_up_error() {
        // the middle stages: 4 input and 8 state bounds (omega, theta, v, a_tran of both
        // channels), and 2 braking-tilt intervals + 2 x (disc + 4 octagon pairs) = 12 rows
        let p = NmpcProblem::new(&ModelConfig::default(), &NmpcConfig::default()).unwrap();
        let l = p.layout();
        assert_eq!((l.rows(0).len(), l.n_bounds(0)), (4, 4));
        assert_eq!((l.rows(1).len(), l.n_bounds(1)), (24, 12));
        assert_eq!((l.rows(p.horizon).len(), l.n_bounds(p.horizon)), (20, 8));
        // 46 sides in all: every constraint has both ends but the discs
        let mut st = <QpStage>::default();
        p.linearise_rows(1, &z_sample(), &mut st);
        assert_eq!(st.sides().count(), 46);
        let cons = Constraints::new(&ModelConfig::default());
        assert!(RowLayout::with_capacity(&cons, 50, 12).is_ok());
        let e = RowLayout::with_capacity(&cons, 50, 11).unwrap_err();
        assert_eq!(
            e,
            SetupError::TooManyRows {
                stage: "1..N-1",
                rows: 12,
                capacity: 11
            }
        );
        assert!(e.to_string().contains("12 constraint rows"), "{e}");
    }

    #[test]
    fn row_gradients_match_finite_differences() {
        let p = NmpcProblem::new(&ModelConfig::default(), &NmpcConfig::default()).unwrap();
        let z = z_sample();
        let mut st = <QpStage>::default();
        p.linearise_rows(3, &z, &mut st);
        assert_eq!(st.n_cons(), 24);
        let mut sp = <QpStage>::default();
        let mut sm = <QpStage>::default();
        for i in 0..NZ {
            let h = 1e-6;
            let mut zp = z;
            let mut zm = z;
            zp[i] += h;
            zm[i] -= h;
            p.linearise_rows(3, &zp, &mut sp);
            p.linearise_rows(3, &zm, &mut sm);
            for (s, d) in st.sides() {
                // a side's value is -ub; its gradient sign c
                let (dp, dm) = (sp.side(s).unwrap(), sm.side(s).unwrap());
                let fd = (-dp.ub + dm.ub) / (2.0 * h);
                let mut e = VecZ::zeros();
                e[i] = 1.0;
                assert_relative_eq!(d.sign * st.con_dot(d.con, &e), fd, epsilon = 1e-6);
            }
        }
    }
}
