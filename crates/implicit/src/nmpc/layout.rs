//! Each stage's constraints as the QP sees them ([`RowLayout`]): which are bounds, which rows,
//! in which order, found by what they constrain ([`RowKind`]), and each row's definition, which
//! the problem evaluates and linearises at an iterate.

use mca_model::{Bound, ConstraintShape, Constraints, Dof, LinearForm, State};
use nalgebra::SVector;

use mca_hexapod::{Hexapod, LEG_STATES};

use crate::error::SetupError;
use crate::qp::{QpBound, QpRow, MAX_BOUNDS, MAX_ROWS, MAX_ROW_NNZ};

/// The legs' lengths and their gradients with respect to [`LEG_STATES`].
pub(crate) type Legs = ([f64; 6], [[f64; 6]; 6]);

/// What one constraint of a stage's QP constrains (a bound or a general row, both ends).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowKind {
    /// Input `input`'s box (stages before `N`, hard; a bound).
    Input {
        /// Index into the input vector ([`mca_model::iu`]).
        input: usize,
    },
    /// An interval state constraint (stages after 0, soft; a bound when its form is a single
    /// state, else a row).
    Interval(mca_model::StateConstraint),
    /// A disc constraint `(|p|^2 - R^2) / R^2 <= 0`, linearised (stages after 0, soft; only
    /// its upper end).
    Disc(mca_model::StateConstraint),
    /// Leg `leg`'s length within its stroke (stages after 0, soft; with `nmpc.leg_limits`).
    Leg {
        /// The leg, 0 to 5.
        leg: u8,
    },
    /// Tangents `pair` and `pair + 4` (of 8, at `phi = pair pi/4` and `phi + pi`) of the
    /// octagon around a disc: `-1 <= (cos phi p_long + sin phi p_lat) / R <= 1` (stages after
    /// 0, soft; implied by the disc, it keeps the disc visible to a QP linearised at its centre,
    /// where the disc's gradient vanishes).
    Octagon {
        /// The disc.
        constraint: mca_model::StateConstraint,
        /// Which pair of opposite tangents (0 to 3).
        pair: u8,
    },
}

/// A bound's definition: `lo <= c z[idx] <= hi`, normalised by the larger end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct BoundDef {
    pub(crate) idx: usize,
    pub(crate) coef: f64,
    pub(crate) lo: f64,
    pub(crate) hi: f64,
    pub(crate) scale: f64,
    pub(crate) soft: bool,
}

impl BoundDef {
    /// The bound's ends in step form at `z`: `(lower, upper)` of `c dz / scale`.
    #[inline]
    pub(crate) fn ends<const NZ: usize>(&self, z: &SVector<f64, NZ>) -> (f64, f64) {
        let v = self.coef * z[self.idx];
        ((self.lo - v) / self.scale, (self.hi - v) / self.scale)
    }

    #[inline(always)]
    pub(crate) fn linearise<const NZ: usize>(&self, z: &SVector<f64, NZ>) -> QpBound {
        let (lower, upper) = self.ends(z);
        QpBound::new(self.idx, self.coef / self.scale, lower, upper, self.soft)
    }
}

/// A general row's definition: what [`NmpcProblem::linearise_rows`] evaluates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum RowDef {
    /// `lo <= form(z) <= hi`, normalised by the larger end.
    Interval {
        form: LinearForm,
        /// Index offset of the form's terms in `z` (0 for states, `NX` for inputs).
        offset: usize,
        lo: f64,
        hi: f64,
        scale: f64,
        soft: bool,
    },
    Disc {
        long: LinearForm,
        lat: LinearForm,
        radius: f64,
    },
    Tangents {
        long: LinearForm,
        lat: LinearForm,
        radius: f64,
        cos: f64,
        sin: f64,
    },
    /// `min <= L_leg(x) <= max`, normalised by the half-stroke about the neutral length, over
    /// the first `states` of [`LEG_STATES`] (4 in 4-DoF, 6 in 6-DoF).
    Leg {
        leg: usize,
        min: f64,
        max: f64,
        half: f64,
        states: usize,
    },
}

impl RowDef {
    /// The row's ends in step form at `z`, `(lower, upper, soft)`: what [`Self::linearise`]
    /// puts in its row, without the gradient (`legs`: the legs' lengths at `x`, where the stage
    /// has leg rows; a leg row without them has no ends).
    #[inline(always)]
    pub(crate) fn ends<const NZ: usize>(
        &self,
        z: &SVector<f64, NZ>,
        x: &State,
        legs: Option<&[f64; 6]>,
    ) -> (f64, f64, bool) {
        match *self {
            Self::Leg {
                leg,
                min,
                max,
                half,
                ..
            } => match legs {
                Some(len) => ((min - len[leg]) / half, (max - len[leg]) / half, true),
                None => (f64::NEG_INFINITY, f64::INFINITY, false),
            },
            Self::Interval {
                form,
                offset,
                lo,
                hi,
                scale,
                soft,
            } => {
                let v: f64 = form.terms().iter().map(|&(i, c)| c * z[offset + i]).sum();
                ((lo - v) / scale, (hi - v) / scale, soft)
            }
            Self::Disc { long, lat, radius } => {
                let (pl, pa) = (long.eval(x), lat.eval(x));
                let r2 = radius * radius;
                (f64::NEG_INFINITY, -(pl * pl + pa * pa - r2) / r2, true)
            }
            Self::Tangents {
                long,
                lat,
                radius,
                cos,
                sin,
            } => {
                let f = (cos * long.eval(x) + sin * lat.eval(x)) / radius;
                (-1.0 - f, 1.0 - f, true)
            }
        }
    }

    /// The row linearised at `z` (`legs`: the legs' lengths and gradients at `x`, where the
    /// stage has leg rows).
    #[inline(always)]
    pub(crate) fn linearise<const NZ: usize>(
        &self,
        z: &SVector<f64, NZ>,
        x: &State,
        legs: Option<&Legs>,
    ) -> QpRow {
        let (lower, upper, soft) = self.ends(z, x, legs.map(|l| &l.0));
        let mut row = QpRow {
            lower,
            upper,
            soft,
            ..QpRow::default()
        };
        match *self {
            Self::Leg {
                leg, half, states, ..
            } => {
                // the stage's legs are evaluated wherever its class has leg rows
                let Some((_, grad)) = legs else {
                    return QpRow::default();
                };
                for (c, &i) in LEG_STATES[..states].iter().enumerate() {
                    row.push(i, grad[leg][c] / half);
                }
                row
            }
            Self::Interval {
                form,
                offset,
                scale,
                ..
            } => {
                for &(i, c) in form.terms() {
                    row.push(offset + i, c / scale);
                }
                row
            }
            Self::Disc { long, lat, radius } => {
                let (pl, pa) = (long.eval(x), lat.eval(x));
                let r2 = radius * radius;
                for &(i, c) in long.terms() {
                    row.push(i, 2.0 * pl * c / r2);
                }
                for &(i, c) in lat.terms() {
                    row.push(i, 2.0 * pa * c / r2);
                }
                row
            }
            Self::Tangents {
                long,
                lat,
                radius,
                cos,
                sin,
            } => {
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

    pub(crate) fn nnz(&self) -> usize {
        match self {
            Self::Leg { states, .. } => *states,
            Self::Interval { form, .. } => form.terms().len(),
            Self::Disc { long, lat, .. } => long.terms().len() + lat.terms().len(),
            Self::Tangents {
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

/// The constraints of one class of stages: kinds in constraint order (the bounds, then the
/// rows), and their definitions.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct ClassLayout {
    pub(crate) kinds: Vec<RowKind>,
    pub(crate) bounds: Vec<BoundDef>,
    pub(crate) rows: Vec<RowDef>,
    /// The disc rows: constraint index, coordinates, radius.
    pub(crate) discs: Vec<(usize, LinearForm, LinearForm, f64)>,
    /// Whether the class holds the legs' rows.
    pub(crate) has_legs: bool,
}

impl ClassLayout {
    /// Adds `lo <= form(z[offset..]) <= hi`: a bound where the form is one variable not yet
    /// bounded, else a row.
    pub(crate) fn interval(
        &mut self,
        kind: RowKind,
        form: LinearForm,
        offset: usize,
        b: Bound,
        soft: bool,
    ) {
        let scale = b.min.abs().max(b.max.abs()).max(f64::MIN_POSITIVE);
        match form.terms() {
            &[(i, c)] if !self.bounds.iter().any(|d| d.idx == offset + i) => {
                self.bounds.push(BoundDef {
                    idx: offset + i,
                    coef: c,
                    lo: b.min,
                    hi: b.max,
                    scale,
                    soft,
                });
                // the bounds precede the rows
                self.kinds.insert(self.bounds.len() - 1, kind);
            }
            _ => {
                self.rows.push(RowDef::Interval {
                    form,
                    offset,
                    lo: b.min,
                    hi: b.max,
                    scale,
                    soft,
                });
                self.kinds.push(kind);
            }
        }
    }

    pub(crate) fn row(&mut self, kind: RowKind, def: RowDef) {
        self.rows.push(def);
        self.kinds.push(kind);
    }
}

/// The constraints of each stage, built from the platform's limits when the problem is made:
/// stage 0 holds the input bounds (its state is fixed), stages `1..N-1` the input bounds and then
/// the state constraints, stage `N` the state constraints. Single-variable intervals are bounds
/// (a diagonal term in the QP), the others rows; constraints are found by what they constrain
/// ([`Self::find`]), never by position; a layout that does not fit a stage's capacity is a set-up
/// error.
#[derive(Clone, Debug, PartialEq)]
pub struct RowLayout {
    pub(crate) horizon: usize,
    /// Per stage class (first, middle, last).
    pub(crate) classes: [ClassLayout; 3],
}

impl RowLayout {
    /// The layout of the platform's constraints over `horizon` stages.
    pub fn new(cons: &Constraints, horizon: usize) -> Result<Self, SetupError> {
        Self::with_legs(cons, horizon, None, MAX_ROWS)
    }

    #[cfg(test)]
    pub(crate) fn with_capacity(
        cons: &Constraints,
        horizon: usize,
        capacity: usize,
    ) -> Result<Self, SetupError> {
        Self::with_legs(cons, horizon, None, capacity)
    }

    /// The layout with `hex`'s six leg rows (each `margin` inside its stroke) after the other
    /// state rows of stages `1..N`.
    pub(crate) fn with_legs(
        cons: &Constraints,
        horizon: usize,
        hex: Option<(&Hexapod, f64)>,
        capacity: usize,
    ) -> Result<Self, SetupError> {
        let mut classes: [ClassLayout; 3] = Default::default();
        let (nx, nu) = (cons.dof.nx(), cons.dof.nu());
        for (class, layout) in classes.iter_mut().enumerate() {
            if class < 2 {
                for (j, b) in cons.limits.u[..nu].iter().enumerate() {
                    let form = LinearForm::of(&[(j, 1.0)]);
                    layout.interval(RowKind::Input { input: j }, form, nx, *b, false);
                }
            }
            if class == 0 {
                continue;
            }
            // intervals first, then each disc with its octagon (the order of the spec's table)
            for &c in cons.all() {
                if let ConstraintShape::Interval { form, bound } = cons.shape(c) {
                    layout.interval(RowKind::Interval(c), form, 0, bound, true);
                }
            }
            for &c in cons.all() {
                if let ConstraintShape::Disc { long, lat, radius } = cons.shape(c) {
                    let con = layout.bounds.len() + layout.rows.len();
                    layout.discs.push((con, long, lat, radius));
                    layout.row(RowKind::Disc(c), RowDef::Disc { long, lat, radius });
                    for pair in 0..4u8 {
                        let (sin, cos) = (f64::from(pair) * std::f64::consts::FRAC_PI_4).sin_cos();
                        let kind = RowKind::Octagon {
                            constraint: c,
                            pair,
                        };
                        let def = RowDef::Tangents {
                            long,
                            lat,
                            radius,
                            cos,
                            sin,
                        };
                        layout.row(kind, def);
                    }
                }
            }
            if let Some((hex, margin)) = hex {
                let half = 0.5 * (hex.leg_max - hex.leg_min);
                for leg in 0..6 {
                    let def = RowDef::Leg {
                        leg,
                        min: hex.leg_min + margin,
                        max: hex.leg_max - margin,
                        half,
                        states: match cons.dof {
                            Dof::Four => 4,
                            Dof::Six => LEG_STATES.len(),
                        },
                    };
                    layout.row(RowKind::Leg { leg: leg as u8 }, def);
                }
                layout.has_legs = true;
            }
        }
        for (class, layout) in classes.iter().enumerate() {
            let stage = ["0", "1..N-1", "N"][class];
            if layout.rows.len() > capacity {
                return Err(SetupError::TooManyRows {
                    stage,
                    rows: layout.rows.len(),
                    capacity,
                });
            }
            // one bound per variable by construction, so at most MAX_BOUNDS
            debug_assert!(layout.bounds.len() <= MAX_BOUNDS);
            if let Some(d) = layout.rows.iter().find(|d| d.nnz() > MAX_ROW_NNZ) {
                return Err(SetupError::RowTooLong {
                    stage,
                    entries: d.nnz(),
                    capacity: MAX_ROW_NNZ,
                });
            }
        }
        Ok(Self { horizon, classes })
    }

    pub(crate) fn class(&self, k: usize) -> &ClassLayout {
        &self.classes[if k == 0 {
            0
        } else if k < self.horizon {
            1
        } else {
            2
        }]
    }

    /// The constraints of stage `k`, in order (bounds, then rows).
    pub fn rows(&self, k: usize) -> &[RowKind] {
        &self.class(k).kinds
    }

    /// The number of bounds of stage `k` (its first constraints).
    pub fn n_bounds(&self, k: usize) -> usize {
        self.class(k).bounds.len()
    }

    #[inline(always)]
    pub(crate) fn defs(&self, k: usize) -> (&[BoundDef], &[RowDef]) {
        let c = self.class(k);
        (&c.bounds, &c.rows)
    }

    pub(crate) fn discs(&self, k: usize) -> &[(usize, LinearForm, LinearForm, f64)] {
        &self.class(k).discs
    }

    /// The index of the constraint of stage `k` that constrains `kind` (`None`: that stage has
    /// none); its sides are `2j` (upper end) and `2j + 1` (lower end).
    pub fn find(&self, k: usize, kind: RowKind) -> Option<usize> {
        self.rows(k).iter().position(|&r| r == kind)
    }
}
