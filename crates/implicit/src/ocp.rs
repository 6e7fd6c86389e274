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
    ix, Bound, Config, ConstraintShape, Constraints, Input, Limits, LinearForm, Output,
    PlatformModel, ReferenceMode, State, StateConstraint, WashoutWeight, NU, NX,
};
use nalgebra::SMatrix;

use crate::qp::{QpRow, QpStage, VecZ, MAX_ROWS, MAX_ROW_NNZ, NZ};
use crate::sqp::SetupError;

/// The problem data: model, weights, limits, horizon.
#[derive(Clone, Debug, PartialEq)]
pub struct NmpcProblem {
    /// The 12-state model.
    pub model: PlatformModel,
    /// Horizon `N` (the row layout is built for it, so it is fixed when the problem is made).
    horizon: usize,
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
    /// The hard limits and the braking coefficients the rows were built from.
    constraints: Constraints,
    /// The constraint rows of each stage.
    layout: RowLayout,
}

impl NmpcProblem {
    /// The problem of a (validated) configuration; fails when its rows do not fit a stage.
    pub fn new(cfg: &Config) -> Result<Self, SetupError> {
        let constraints = Constraints::new(cfg);
        let horizon = cfg.horizon();
        if horizon == 0 {
            return Err(SetupError::Setting {
                name: "horizon",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        Ok(Self {
            model: PlatformModel::new(cfg),
            horizon,
            reference: cfg.nmpc.reference,
            w_f: cfg.cost.w_f,
            w_u: cfg.cost.w_u,
            washout_s: WashoutWeight::displacement(&cfg.cost),
            washout_omega: WashoutWeight::tilt_rate(&cfg.cost),
            layout: RowLayout::new(&constraints, horizon)?,
            constraints,
        })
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
        // the Hessian semidefinite and gives the SQP its fast local convergence (the
        // Gauss-Newton `2 rho'^2` converges only linearly: docs/decisions.md D5)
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

    /// Horizon `N`.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The row layout of the stages' constraints.
    pub fn layout(&self) -> &RowLayout {
        &self.layout
    }

    /// Writes the linearisation at `z` of stage `k`'s constraints into `stage.rows`, in the
    /// order of [`RowLayout::rows`]: each row is `grad g(z)' dz <= -g(z)`, so `-ub` is the
    /// constraint's value at `z`.
    pub fn linearise_rows(&self, k: usize, z: &VecZ, stage: &mut QpStage) {
        let x: State = z.fixed_rows::<NX>(0).into_owned();
        let rows = self.layout.defs(k);
        // the layout was checked against the capacity when it was made
        stage.n_rows = rows.len();
        for (row, def) in stage.rows.iter_mut().zip(rows) {
            *row = def.linearise(z, &x);
        }
    }

    /// Adds the curvature of the disc constraints, weighted by their multipliers, to the stage
    /// Hessian `h` (the exact Lagrangian Hessian of those rows; positive semidefinite since the
    /// discs are convex and the multipliers nonnegative). Without it the SQP converges only
    /// linearly along the workspace boundary.
    pub fn add_circle_curvature(&self, k: usize, lam: &[f64], h: &mut SMatrix<f64, NZ, NZ>) {
        for &(row, long, lat, r) in self.layout.discs(k) {
            let m = lam.get(row).copied().unwrap_or(0.0).max(0.0);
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

/// What one constraint row of a stage's QP constrains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowKind {
    /// The upper (`upper`) or lower end of input `input`'s box (stages before `N`, hard).
    Input {
        /// Index into the input vector ([`mca_model::iu`]).
        input: usize,
        /// Upper end.
        upper: bool,
    },
    /// An end of an interval state constraint (stages after 0, soft).
    Interval {
        /// The constraint.
        constraint: StateConstraint,
        /// Upper end.
        upper: bool,
    },
    /// A disc constraint `(|p|^2 - R^2) / R^2 <= 0`, linearised (stages after 0, soft).
    Disc(StateConstraint),
    /// Tangent `tangent` (of 8, at `phi = tangent pi/4`) of the octagon around a disc,
    /// `(cos phi p_long + sin phi p_lat - R) / R <= 0` (stages after 0, soft; implied by the
    /// disc, it keeps the disc visible to a QP linearised at its centre, where the disc's
    /// gradient vanishes).
    Octagon {
        /// The disc.
        constraint: StateConstraint,
        /// Which tangent.
        tangent: u8,
    },
}

/// A row's definition: what [`NmpcProblem::linearise_rows`] evaluates.
#[derive(Clone, Copy, Debug, PartialEq)]
enum RowDef {
    /// `sign (v - end) / scale <= 0` for `v = form(z)`.
    End {
        form: LinearForm,
        /// Index offset of the form's terms in `z` (0 for states, `NX` for inputs).
        offset: usize,
        end: f64,
        sign: f64,
        scale: f64,
        soft: bool,
    },
    Disc {
        long: LinearForm,
        lat: LinearForm,
        radius: f64,
    },
    Tangent {
        long: LinearForm,
        lat: LinearForm,
        radius: f64,
        cos: f64,
        sin: f64,
    },
}

impl RowDef {
    fn linearise(&self, z: &VecZ, x: &State) -> QpRow {
        match *self {
            Self::End {
                form,
                offset,
                end,
                sign,
                scale,
                soft,
            } => {
                let v: f64 = form.terms().iter().map(|&(i, c)| c * z[offset + i]).sum();
                let mut row = QpRow {
                    ub: -(sign * (v - end)) / scale,
                    soft,
                    ..QpRow::default()
                };
                for &(i, c) in form.terms() {
                    row.push(offset + i, sign * c / scale);
                }
                row
            }
            Self::Disc { long, lat, radius } => {
                let (pl, pa) = (long.eval(x), lat.eval(x));
                let r2 = radius * radius;
                let mut row = QpRow {
                    ub: -(pl * pl + pa * pa - r2) / r2,
                    soft: true,
                    ..QpRow::default()
                };
                for &(i, c) in long.terms() {
                    row.push(i, 2.0 * pl * c / r2);
                }
                for &(i, c) in lat.terms() {
                    row.push(i, 2.0 * pa * c / r2);
                }
                row
            }
            Self::Tangent {
                long,
                lat,
                radius,
                cos,
                sin,
            } => {
                let (pl, pa) = (long.eval(x), lat.eval(x));
                let mut row = QpRow {
                    ub: -(cos * pl + sin * pa - radius) / radius,
                    soft: true,
                    ..QpRow::default()
                };
                if cos.abs() > 1e-12 {
                    for &(i, c) in long.terms() {
                        row.push(i, cos * c / radius);
                    }
                }
                if sin.abs() > 1e-12 {
                    for &(i, c) in lat.terms() {
                        row.push(i, sin * c / radius);
                    }
                }
                row
            }
        }
    }

    fn nnz(&self) -> usize {
        match self {
            Self::End { form, .. } => form.terms().len(),
            Self::Disc { long, lat, .. } => long.terms().len() + lat.terms().len(),
            Self::Tangent {
                long,
                lat,
                cos,
                sin,
                ..
            } => {
                usize::from(cos.abs() > 1e-12) * long.terms().len()
                    + usize::from(sin.abs() > 1e-12) * lat.terms().len()
            }
        }
    }
}

/// The rows of each stage, built from the constraints when the problem is made: stage 0 holds
/// the input rows (its state is fixed), stages `1..N-1` the input rows and then the state
/// rows, stage `N` the state rows. Rows are found by what they constrain ([`Self::find`]), never
/// by position; a layout that does not fit a stage's capacity is a set-up error.
#[derive(Clone, Debug, PartialEq)]
pub struct RowLayout {
    horizon: usize,
    /// Per stage class (first, middle, last): kinds and definitions, in row order.
    kinds: [Vec<RowKind>; 3],
    defs: [Vec<RowDef>; 3],
    /// Per stage class: the disc rows with their coordinates and radius.
    discs: [Vec<(usize, LinearForm, LinearForm, f64)>; 3],
}

impl RowLayout {
    /// The layout of the platform's constraints over `horizon` stages.
    pub fn new(cons: &Constraints, horizon: usize) -> Result<Self, SetupError> {
        Self::with_capacity(cons, horizon, MAX_ROWS)
    }

    fn with_capacity(
        cons: &Constraints,
        horizon: usize,
        capacity: usize,
    ) -> Result<Self, SetupError> {
        let mut inputs = Vec::new();
        let mut input_defs = Vec::new();
        for (j, b) in cons.limits.u.iter().enumerate() {
            for upper in [true, false] {
                inputs.push(RowKind::Input { input: j, upper });
                input_defs.push(end_def(LinearForm::of(&[(j, 1.0)]), NX, *b, upper, false));
            }
        }
        let mut states = Vec::new();
        let mut state_defs = Vec::new();
        let mut discs = Vec::new();
        // intervals first, then each disc with its octagon (the order of the spec's table)
        for c in StateConstraint::ALL {
            if let ConstraintShape::Interval { form, bound } = cons.shape(c) {
                for upper in [true, false] {
                    states.push(RowKind::Interval {
                        constraint: c,
                        upper,
                    });
                    state_defs.push(end_def(form, 0, bound, upper, true));
                }
            }
        }
        for c in StateConstraint::ALL {
            if let ConstraintShape::Disc { long, lat, radius } = cons.shape(c) {
                discs.push((states.len(), long, lat, radius));
                states.push(RowKind::Disc(c));
                state_defs.push(RowDef::Disc { long, lat, radius });
                for t in 0..8u8 {
                    let (sin, cos) = (f64::from(t) * std::f64::consts::FRAC_PI_4).sin_cos();
                    states.push(RowKind::Octagon {
                        constraint: c,
                        tangent: t,
                    });
                    state_defs.push(RowDef::Tangent {
                        long,
                        lat,
                        radius,
                        cos,
                        sin,
                    });
                }
            }
        }
        let n_in = inputs.len();
        let shifted: Vec<_> = discs
            .iter()
            .map(|&(i, a, b, r)| (i + n_in, a, b, r))
            .collect();
        let layout = Self {
            horizon,
            kinds: [
                inputs.clone(),
                [inputs.clone(), states.clone()].concat(),
                states.clone(),
            ],
            defs: [
                input_defs.clone(),
                [input_defs, state_defs.clone()].concat(),
                state_defs,
            ],
            discs: [Vec::new(), shifted, discs],
        };
        for (class, defs) in layout.defs.iter().enumerate() {
            let stage = ["0", "1..N-1", "N"][class];
            if defs.len() > capacity {
                return Err(SetupError::TooManyRows {
                    stage,
                    rows: defs.len(),
                    capacity,
                });
            }
            if let Some(d) = defs.iter().find(|d| d.nnz() > MAX_ROW_NNZ) {
                return Err(SetupError::RowTooLong {
                    stage,
                    entries: d.nnz(),
                    capacity: MAX_ROW_NNZ,
                });
            }
        }
        Ok(layout)
    }

    fn class(&self, k: usize) -> usize {
        if k == 0 {
            0
        } else if k < self.horizon {
            1
        } else {
            2
        }
    }

    /// The rows of stage `k`, in order.
    pub fn rows(&self, k: usize) -> &[RowKind] {
        &self.kinds[self.class(k)]
    }

    fn defs(&self, k: usize) -> &[RowDef] {
        &self.defs[self.class(k)]
    }

    fn discs(&self, k: usize) -> &[(usize, LinearForm, LinearForm, f64)] {
        &self.discs[self.class(k)]
    }

    /// The index of the row of stage `k` that constrains `kind` (`None`: that stage has none).
    pub fn find(&self, k: usize, kind: RowKind) -> Option<usize> {
        self.rows(k).iter().position(|&r| r == kind)
    }
}

/// The row of one end of `lo <= form <= hi`, normalised by the larger end.
fn end_def(form: LinearForm, offset: usize, b: Bound, upper: bool, soft: bool) -> RowDef {
    RowDef::End {
        form,
        offset,
        end: if upper { b.max } else { b.min },
        sign: if upper { 1.0 } else { -1.0 },
        scale: b.min.abs().max(b.max.abs()).max(f64::MIN_POSITIVE),
        soft,
    }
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
        let p = NmpcProblem::new(&Config::default()).unwrap();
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
    fn rows_are_found_by_what_they_constrain() {
        let p = NmpcProblem::new(&Config::default()).unwrap();
        let mut z = z_sample();
        z[ix::S_LONG] = 0.3;
        z[ix::S_LAT] = -0.2;
        let disc = RowKind::Disc(StateConstraint::Displacement);
        assert_eq!(p.layout().find(0, disc), None);
        for k in [1, p.horizon] {
            let mut st = QpStage::default();
            p.linearise_rows(k, &z, &mut st);
            let c = p.layout().find(k, disc).unwrap();
            // the displacement circle: value (0.09 + 0.04) / 0.25 - 1
            assert!((-st.rows[c].ub - (0.13 / 0.25 - 1.0)).abs() < 1e-12);
            // its curvature: 2 m / R^2 on s_long and s_lat, and on nothing else
            let mut lam = [0.0; crate::qp::MAX_ROWS];
            lam[c] = 0.5;
            let mut h = SMatrix::zeros();
            p.add_circle_curvature(k, &lam, &mut h);
            assert!((h[(ix::S_LONG, ix::S_LONG)] - 4.0).abs() < 1e-12);
            assert!((h[(ix::S_LAT, ix::S_LAT)] - 4.0).abs() < 1e-12);
            assert_eq!(h.iter().filter(|v| **v != 0.0).count(), 2);
            // an input's upper end: (u - 3) / 3 at u_long_tran = z[NX]
            let up = p
                .layout()
                .find(
                    k.min(p.horizon - 1),
                    RowKind::Input {
                        input: 0,
                        upper: true,
                    },
                )
                .unwrap();
            if k < p.horizon {
                let b = p.limits().u[0];
                assert!(
                    (-st.rows[up].ub - (z[NX] - b.max) / b.max.abs().max(b.min.abs())).abs()
                        < 1e-12
                );
                assert!(!st.rows[up].soft);
            }
        }
    }

    #[test]
    fn a_layout_beyond_the_capacity_is_a_set_up_error() {
        // the middle stages hold 8 + 16 + 4 + 18 = 46 rows
        let p = NmpcProblem::new(&Config::default()).unwrap();
        assert_eq!(p.layout().rows(0).len(), 8);
        assert_eq!(p.layout().rows(1).len(), 46);
        assert_eq!(p.layout().rows(p.horizon).len(), 38);
        let cons = Constraints::new(&Config::default());
        assert!(RowLayout::with_capacity(&cons, 50, 46).is_ok());
        let e = RowLayout::with_capacity(&cons, 50, 45).unwrap_err();
        assert_eq!(
            e,
            SetupError::TooManyRows {
                stage: "1..N-1",
                rows: 46,
                capacity: 45
            }
        );
        assert!(e.to_string().contains("46 constraint rows"), "{e}");
    }

    #[test]
    fn row_gradients_match_finite_differences() {
        let p = NmpcProblem::new(&Config::default()).unwrap();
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
