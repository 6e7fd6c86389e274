//! The OCP-structured QP, the layer between the NMPC and its QP solvers (the shape of HPIPM's
//! `ocp_qp`): per stage `z_k = [x_k; u_k]` with the Hessian `H_k`, the gradient `g_k`, the
//! transition offset `b_k`, box bounds on single variables and sparse general rows, both
//! two-sided, some of them soft:
//!
//! ```text
//! minimise    sum_{k=0}^{N} 1/2 z_k' H_k z_k + g_k' z_k  +  sum_{soft sides} w_j (rho1 xi + rho2/2 xi^2)
//! subject to  x_0 = x0 (fixed),   x_{k+1} = A x_k + B u_k + b_k        (k = 0..N-1)
//!             lb_j <= d_j z_k[i_j] <= ub_j        (bounds: a diagonal term)
//!             lg_j <= c_j' z_k <= ug_j            (general rows)
//! ```
//!
//! A soft constraint's violation of either end is a penalised slack `xi >= 0`, its penalty
//! weighted per constraint (`w_j`, [`QpBound::weight`], [`QpRow::weight`]); an infinite end is
//! absent. (`u_N` is not a variable: stage `N` may weigh and constrain only `x_N`.)
//!
//! The solvers see each finite end as a one-sided *side* `s` of constraint `j = s / 2` (the
//! bounds first, then the rows): the upper end `c' z <= ub` at `s = 2j`, the lower end
//! `-c' z <= -lb` at `s = 2j + 1`. Multipliers are per side ([`QpSolution::lambda`]), so the
//! two ends of a constraint keep their own (at most one of them nonzero at a solution).
//!
//! The layer and both solvers are generic over the stage's dimensions (`NX` states, `NU` inputs,
//! `NZ = NX + NU` variables, checked by [`OcpQp::new`]; fixed-size blocks, so each dimension is
//! compiled for); the platform's are the defaults, and a test solves QPs of other dimensions
//! against Clarabel.
//!
//! Beside the data: the solution ([`QpSolution`]), the named residuals and the outcome of a
//! solve ([`QpInfo`], [`QpStatus`]), the one implementation of a stage's stationarity residual
//! ([`stage_stationarity`]), and the trait both solvers implement ([`QpSolver`]): the
//! interior-point method of [`crate::ipm`] and the active-set method of [`crate::active`].

use std::time::Instant;

use nalgebra::SMatrix;

pub use super::riccati::VecZ;
use super::riccati::{self, MatX, MatZ, Transitions, VecU, VecX};

/// The platform's stage variables `[x; u]`, the dimensions the NMPC's QPs have (the QP layer is
/// generic over `NX`, `NU` and `NZ = NX + NU`; these are its defaults).
pub const NZ: usize = mca_model::NX4 + mca_model::NU4;
/// Most nonzeros of one general row.
pub const MAX_ROW_NNZ: usize = 6;
/// Most general rows of one stage.
pub const MAX_ROWS: usize = 24;
/// Most box bounds of one stage (one per variable, so at most `NZ`).
pub const MAX_BOUNDS: usize = 24;
/// Most constraints (bounds and rows) of one stage.
pub const MAX_CONS: usize = MAX_BOUNDS + MAX_ROWS;
/// Most one-sided sides of one stage: two per constraint.
pub const MAX_SIDES: usize = 2 * MAX_CONS;

/// A box bound `lower <= coef z[idx] <= upper` (`coef` scales the variable, so that the bound's
/// residuals and slack penalty are those of the normalised limit; an infinite end is absent).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpBound {
    /// Index into `z = [x; u]`.
    pub idx: usize,
    /// Coefficient (nonzero).
    pub coef: f64,
    /// Lower end.
    pub lower: f64,
    /// Upper end.
    pub upper: f64,
    /// Whether a violation of either end is a penalised slack.
    pub soft: bool,
    /// The weight of its slacks' penalty: `weight (rho1 xi + rho2/2 xi^2)` with the QP's
    /// `rho1`, `rho2` (positive; 1 unless set with [`Self::weighted`]).
    pub weight: f64,
}

impl QpBound {
    /// The bound `lower <= coef z[idx] <= upper`.
    pub fn new(idx: usize, coef: f64, lower: f64, upper: f64, soft: bool) -> Self {
        Self {
            idx,
            coef,
            lower,
            upper,
            soft,
            weight: 1.0,
        }
    }

    /// The same bound with its slack penalty weighted by `weight`.
    pub fn weighted(self, weight: f64) -> Self {
        Self { weight, ..self }
    }
}

impl Default for QpBound {
    fn default() -> Self {
        Self::new(0, 1.0, f64::NEG_INFINITY, f64::INFINITY, false)
    }
}

// `with_nnz!` has an arm for each entry count up to the capacity
const _: () = assert!(MAX_ROW_NNZ == 6, "with_nnz! covers 1 to 6 entries");

/// Runs `$body` with the const `$n` equal to the row's entry count `$nnz` (1 to
/// [`MAX_ROW_NNZ`]); `$empty` for none.
macro_rules! with_nnz {
    ($nnz:expr, $n:ident, $body:expr, $empty:expr) => {
        match $nnz {
            1 => {
                const $n: usize = 1;
                $body
            }
            2 => {
                const $n: usize = 2;
                $body
            }
            3 => {
                const $n: usize = 3;
                $body
            }
            4 => {
                const $n: usize = 4;
                $body
            }
            5 => {
                const $n: usize = 5;
                $body
            }
            6 => {
                const $n: usize = MAX_ROW_NNZ;
                $body
            }
            _ => $empty,
        }
    };
}

/// One sparse two-sided row `lower <= c' z <= upper` (an infinite end is absent).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpRow {
    /// Indices into `z = [x; u]`.
    pub idx: [u8; MAX_ROW_NNZ],
    /// Coefficients.
    pub coef: [f64; MAX_ROW_NNZ],
    /// Number of used entries.
    pub nnz: u8,
    /// Lower end.
    pub lower: f64,
    /// Upper end.
    pub upper: f64,
    /// Whether a violation of either end is a penalised slack.
    pub soft: bool,
    /// The weight of its slacks' penalty (as [`QpBound::weight`]).
    pub weight: f64,
}

impl Default for QpRow {
    fn default() -> Self {
        Self {
            idx: [0; MAX_ROW_NNZ],
            coef: [0.0; MAX_ROW_NNZ],
            nnz: 0,
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            soft: false,
            weight: 1.0,
        }
    }
}

impl QpRow {
    /// The same row with its slack penalty weighted by `weight`.
    pub fn weighted(self, weight: f64) -> Self {
        Self { weight, ..self }
    }

    /// A row from `(index, coefficient)` pairs (at most [`MAX_ROW_NNZ`]; more are ignored).
    pub fn new(entries: &[(usize, f64)], lower: f64, upper: f64, soft: bool) -> Self {
        let mut r = Self {
            lower,
            upper,
            soft,
            ..Self::default()
        };
        for &(i, c) in entries.iter().take(MAX_ROW_NNZ) {
            r.push(i, c);
        }
        r
    }

    /// The one-sided row `c' z <= upper`.
    pub fn upper(entries: &[(usize, f64)], upper: f64, soft: bool) -> Self {
        Self::new(entries, f64::NEG_INFINITY, upper, soft)
    }

    /// Adds an entry (no-op when full or `i` beyond 255; a stage refuses a row with an index
    /// outside its `z`, see [`QpStage::push_row`]).
    pub fn push(&mut self, i: usize, c: f64) {
        let n = self.nnz as usize;
        if n < MAX_ROW_NNZ && i <= u8::MAX as usize {
            self.idx[n] = i as u8;
            self.coef[n] = c;
            self.nnz += 1;
        }
    }

    /// `c' z`.
    #[inline(always)]
    pub fn dot<const NZ: usize>(&self, z: &VecZ<NZ>) -> f64 {
        with_nnz!(self.nnz, N, self.dot_n::<N, NZ>(z), 0.0)
    }

    /// `out += a c`.
    #[inline(always)]
    pub fn axpy<const NZ: usize>(&self, a: f64, out: &mut VecZ<NZ>) {
        with_nnz!(self.nnz, N, self.axpy_n::<N, NZ>(a, out), ())
    }

    /// `m += w c c'`.
    #[inline(always)]
    pub(crate) fn add_outer<const NZ: usize>(&self, w: f64, m: &mut MatZ<NZ>) {
        with_nnz!(self.nnz, N, self.add_outer_n::<N, NZ>(w, m), ())
    }

    // The kernels for a row of exactly `N` entries: loops of a constant trip count, unrolled
    // by the compiler. A loop over `nnz` entries, whose count changes from row to row,
    // mispredicts its exit on nearly every row: 40% of an rti run's mispredicted branches
    // (callgrind's simulation), about 5% of its time (docs/decisions.md D33).
    #[inline(always)]
    fn dot_n<const N: usize, const NZ: usize>(&self, z: &VecZ<NZ>) -> f64 {
        let mut s = 0.0;
        for j in 0..N {
            s += self.coef[j] * z[self.idx[j] as usize];
        }
        s
    }

    #[inline(always)]
    fn axpy_n<const N: usize, const NZ: usize>(&self, a: f64, out: &mut VecZ<NZ>) {
        for j in 0..N {
            out[self.idx[j] as usize] += a * self.coef[j];
        }
    }

    #[inline(always)]
    fn add_outer_n<const N: usize, const NZ: usize>(&self, w: f64, m: &mut MatZ<NZ>) {
        for a in 0..N {
            let ia = self.idx[a] as usize;
            let ca = w * self.coef[a];
            for b in 0..N {
                m[(ia, self.idx[b] as usize)] += ca * self.coef[b];
            }
        }
    }
}

/// One side of a stage's constraint, as the solvers see it: `sign c' z <= ub`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Side {
    /// The constraint (`j = s / 2`; bounds first, then rows).
    pub con: usize,
    /// `1` for the upper end, `-1` for the lower.
    pub sign: f64,
    /// The side's right-hand side: `upper`, or `-lower`.
    pub ub: f64,
    /// Whether it is soft.
    pub soft: bool,
    /// The weight of its slack's penalty.
    pub weight: f64,
}

/// The data of one stage (the platform's dimensions by default).
#[derive(Clone, Debug, PartialEq)]
pub struct QpStage<
    const NX: usize = { mca_model::NX4 },
    const NU: usize = { mca_model::NU4 },
    const NZ: usize = { mca_model::NX4 + mca_model::NU4 },
> {
    /// Hessian of `z_k = [x; u]` (symmetric positive semidefinite; its `u` block definite).
    pub h: MatZ<NZ>,
    /// Gradient.
    pub g: VecZ<NZ>,
    /// Offset of the transition to the next stage: `x_{k+1} = A x_k + B u_k + b_k`.
    pub b: VecX<NX>,
    /// Bounds; only `bounds[..n_bounds()]` are used.
    pub(crate) bounds: [QpBound; MAX_BOUNDS],
    pub(crate) n_bounds: usize,
    /// Rows; only `rows[..n_rows()]` are used.
    pub(crate) rows: [QpRow; MAX_ROWS],
    /// Number of rows (at most [`MAX_ROWS`] by construction: set by [`Self::push_row`] and the
    /// NMPC's row layout, checked at set-up).
    pub(crate) n_rows: usize,
}

impl<const NX: usize, const NU: usize, const NZ: usize> Default for QpStage<NX, NU, NZ> {
    fn default() -> Self {
        Self {
            h: MatZ::<NZ>::zeros(),
            g: VecZ::<NZ>::zeros(),
            b: VecX::<NX>::zeros(),
            bounds: [QpBound::default(); MAX_BOUNDS],
            n_bounds: 0,
            rows: [QpRow::default(); MAX_ROWS],
            n_rows: 0,
        }
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize> QpStage<NX, NU, NZ> {
    /// Number of general rows.
    pub fn n_rows(&self) -> usize {
        self.n_rows
    }

    /// Number of bounds.
    pub fn n_bounds(&self) -> usize {
        self.n_bounds
    }

    /// Number of constraints (bounds and rows).
    #[inline]
    pub fn n_cons(&self) -> usize {
        self.n_bounds + self.n_rows
    }

    /// The rows in use.
    pub fn used_rows(&self) -> &[QpRow] {
        &self.rows[..self.n_rows]
    }

    /// The bounds in use.
    pub fn used_bounds(&self) -> &[QpBound] {
        &self.bounds[..self.n_bounds]
    }

    /// Removes every bound and row.
    pub fn clear_constraints(&mut self) {
        self.n_bounds = 0;
        self.n_rows = 0;
    }

    /// Appends a row; returns false when the stage is full, the row's entry count exceeds
    /// [`MAX_ROW_NNZ`] (its fields are public), an index lies outside `z` or the
    /// penalty weight is not positive and finite (the NMPC's rows are written by their layout,
    /// checked against the capacity at set-up; this is for hand-made QPs).
    #[must_use = "a full stage drops the row"]
    pub fn push_row(&mut self, r: QpRow) -> bool {
        let inside = r
            .idx
            .get(..r.nnz as usize)
            .is_some_and(|ix| ix.iter().all(|&i| (i as usize) < NZ));
        if self.n_rows < MAX_ROWS && inside && usable_weight(r.weight) {
            self.rows[self.n_rows] = r;
            self.n_rows += 1;
            true
        } else {
            false
        }
    }

    /// Appends a bound; returns false when the stage is full, the index is outside `z`, its
    /// variable is already bounded, the coefficient is zero or not finite, or the penalty weight
    /// is not positive and finite.
    #[must_use = "a refused bound is dropped"]
    pub fn push_bound(&mut self, b: QpBound) -> bool {
        let fine = self.n_bounds < MAX_BOUNDS
            && b.idx < NZ
            && b.coef != 0.0
            && b.coef.is_finite()
            && usable_weight(b.weight)
            && !self.used_bounds().iter().any(|o| o.idx == b.idx);
        if fine {
            self.bounds[self.n_bounds] = b;
            self.n_bounds += 1;
        }
        fine
    }

    /// `c_j' z` of constraint `j` (bounds first, then rows).
    #[inline(always)]
    pub fn con_dot(&self, j: usize, z: &VecZ<NZ>) -> f64 {
        if j < self.n_bounds {
            let b = &self.bounds[j];
            b.coef * z[b.idx]
        } else {
            self.rows[j - self.n_bounds].dot(z)
        }
    }

    /// `out += a c_j`.
    #[inline(always)]
    pub fn con_axpy(&self, j: usize, a: f64, out: &mut VecZ<NZ>) {
        if j < self.n_bounds {
            let b = &self.bounds[j];
            out[b.idx] += a * b.coef;
        } else {
            self.rows[j - self.n_bounds].axpy(a, out);
        }
    }

    /// `out += sum_j a_j c_j` over the stage's constraints (`a` per constraint: bounds, then
    /// rows).
    #[inline(always)]
    pub(crate) fn add_normals(&self, a: &[f64], out: &mut VecZ<NZ>) {
        let nb = self.n_bounds;
        for (b, &a) in self.bounds[..nb].iter().zip(a) {
            out[b.idx] += a * b.coef;
        }
        for (r, &a) in self.rows[..self.n_rows].iter().zip(&a[nb.min(a.len())..]) {
            r.axpy(a, out);
        }
    }

    /// Each constraint's net multiplier `lambda_2j - lambda_2j+1` (upper side less lower) from
    /// multipliers by side.
    #[inline(always)]
    pub(crate) fn net_multipliers(&self, lam: &[f64]) -> [f64; MAX_CONS] {
        let mut net = [0.0; MAX_CONS];
        for (j, v) in net.iter_mut().enumerate().take(self.n_cons()) {
            *v = lam[2 * j] - lam[2 * j + 1];
        }
        net
    }

    /// Leaves constraint `j` out of the QP: both its ends infinite, so that it has no sides
    /// (a constraint no feasible point can reach, [`crate::nmpc::reach`]).
    pub fn leave_out(&mut self, j: usize) {
        let (lo, hi) = (f64::NEG_INFINITY, f64::INFINITY);
        if j < self.n_bounds {
            let b = &mut self.bounds[j];
            (b.lower, b.upper) = (lo, hi);
        } else if let Some(r) = self.rows[..self.n_rows].get_mut(j - self.n_bounds) {
            (r.lower, r.upper) = (lo, hi);
        }
    }

    /// `(lower, upper, soft, weight)` of constraint `j`.
    #[inline(always)]
    pub fn con_ends(&self, j: usize) -> (f64, f64, bool, f64) {
        if j < self.n_bounds {
            let b = &self.bounds[j];
            (b.lower, b.upper, b.soft, b.weight)
        } else {
            let r = &self.rows[j - self.n_bounds];
            (r.lower, r.upper, r.soft, r.weight)
        }
    }

    /// Side `s` (`None`: past the constraints, or its end is infinite, so absent).
    #[inline(always)]
    pub fn side(&self, s: usize) -> Option<Side> {
        let con = s / 2;
        if con >= self.n_cons() {
            return None;
        }
        let (lower, upper, soft, weight) = self.con_ends(con);
        let (sign, ub) = if s.is_multiple_of(2) {
            (1.0, upper)
        } else {
            (-1.0, -lower)
        };
        // a NaN end stays present, so that the solver sees it and reports it
        (ub != f64::INFINITY).then_some(Side {
            con,
            sign,
            ub,
            soft,
            weight,
        })
    }

    /// Number of side indices (`2 n_cons`; some may be absent).
    #[inline]
    pub fn n_side_slots(&self) -> usize {
        2 * self.n_cons()
    }

    /// The present sides with their indices.
    #[inline(always)]
    pub fn sides(&self) -> impl Iterator<Item = (usize, Side)> + '_ {
        (0..self.n_side_slots()).filter_map(|s| self.side(s).map(|d| (s, d)))
    }

    /// Calls `f(slot, side)` for each present side, in the order of [`Self::sides`] and the
    /// same sides, but the bounds apart from the rows (no branch per side on which it is: the
    /// interior point packs the sides at the start of every solve).
    #[inline(always)]
    pub fn for_each_side(&self, mut f: impl FnMut(usize, Side)) {
        let mut ends = |con: usize, lower: f64, upper: f64, soft: bool, weight: f64| {
            // absent where the end is infinite (a NaN end stays present, as in `side`)
            if upper != f64::INFINITY {
                let ub = upper;
                f(
                    2 * con,
                    Side {
                        con,
                        sign: 1.0,
                        ub,
                        soft,
                        weight,
                    },
                );
            }
            if -lower != f64::INFINITY {
                let ub = -lower;
                f(
                    2 * con + 1,
                    Side {
                        con,
                        sign: -1.0,
                        ub,
                        soft,
                        weight,
                    },
                );
            }
        };
        let nb = self.n_bounds;
        for (j, b) in self.bounds[..nb].iter().enumerate() {
            ends(j, b.lower, b.upper, b.soft, b.weight);
        }
        for (j, r) in self.rows[..self.n_rows].iter().enumerate() {
            ends(nb + j, r.lower, r.upper, r.soft, r.weight);
        }
    }

    /// `sign c' z - ub` of side `d`.
    #[inline(always)]
    pub fn side_value(&self, d: &Side, z: &VecZ<NZ>) -> f64 {
        d.sign * self.con_dot(d.con, z) - d.ub
    }

    /// Calls `f(slot, value)` for each present side with [`Self::side_value`] at `z`, in the
    /// order of [`Self::sides`] and bit for bit the same values (the sign's product is exact),
    /// but each constraint's `c' z` formed once for its two ends, and the bounds apart from
    /// the rows (no branch per side: the scan of the active set's every iteration,
    /// docs/decisions.md D54).
    #[inline(always)]
    pub fn for_each_side_value(&self, z: &VecZ<NZ>, mut f: impl FnMut(usize, f64)) {
        let mut ends = |j: usize, v: f64, lower: f64, upper: f64| {
            // absent where the end is infinite (a NaN end stays present, as in `side`)
            if upper != f64::INFINITY {
                f(2 * j, v - upper);
            }
            if -lower != f64::INFINITY {
                f(2 * j + 1, -v - -lower);
            }
        };
        let nb = self.n_bounds;
        for (j, b) in self.bounds[..nb].iter().enumerate() {
            ends(j, b.coef * z[b.idx], b.lower, b.upper);
        }
        for (j, r) in self.rows[..self.n_rows].iter().enumerate() {
            ends(nb + j, r.dot(z), r.lower, r.upper);
        }
    }
}

/// A slack penalty weight the solvers can use: positive and finite.
fn usable_weight(w: f64) -> bool {
    w > 0.0 && w.is_finite()
}

/// An OCP-structured QP over `N` stages (`stages.len() == N + 1`).
#[derive(Clone, Debug, PartialEq)]
pub struct OcpQp<
    const NX: usize = { mca_model::NX4 },
    const NU: usize = { mca_model::NU4 },
    const NZ: usize = { mca_model::NX4 + mca_model::NU4 },
> {
    /// State transition matrix.
    pub a: MatX<NX>,
    /// Input matrix.
    pub bm: SMatrix<f64, NX, NU>,
    /// The fixed initial state.
    pub x0: VecX<NX>,
    /// Stages `0..=N`.
    pub stages: Vec<QpStage<NX, NU, NZ>>,
    /// L1 penalty of a soft side's slack (times its constraint's weight).
    pub rho_l1: f64,
    /// L2 penalty of a soft side's slack (times its constraint's weight).
    pub rho_l2: f64,
}

/// A QP that cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// A horizon of no stage.
    #[error("a QP needs a horizon of at least one stage")]
    EmptyHorizon,
    /// A non-finite transition matrix.
    #[error("the transition matrices must be finite")]
    NonFiniteTransition,
    /// Stage dimensions that do not add up (`NZ` must be `NX + NU`).
    #[error("a stage of {nx} states and {nu} inputs has {want} variables, not {nz}")]
    Dimensions {
        /// States.
        nx: usize,
        /// Inputs.
        nu: usize,
        /// Variables asked for.
        nz: usize,
        /// `nx + nu`.
        want: usize,
    },
}

impl<const NX: usize, const NU: usize, const NZ: usize> OcpQp<NX, NU, NZ> {
    /// An empty QP over `n >= 1` stages (`n + 1` stage records) with finite transition matrices.
    pub fn new(n: usize, a: MatX<NX>, bm: SMatrix<f64, NX, NU>) -> Result<Self, QpError> {
        if NZ != NX + NU {
            return Err(QpError::Dimensions {
                nx: NX,
                nu: NU,
                nz: NZ,
                want: NX + NU,
            });
        }
        if n == 0 {
            return Err(QpError::EmptyHorizon);
        }
        if !a.iter().chain(bm.iter()).all(|v| v.is_finite()) {
            return Err(QpError::NonFiniteTransition);
        }
        Ok(Self {
            a,
            bm,
            x0: VecX::<NX>::zeros(),
            stages: vec![QpStage::default(); n + 1],
            rho_l1: 1e3,
            rho_l2: 1.0,
        })
    }

    /// Horizon `N`.
    pub fn horizon(&self) -> usize {
        self.stages.len().saturating_sub(1)
    }
}

/// How a QP solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpStatus {
    /// Every residual below its tolerance.
    Solved,
    /// Every residual within 100 times its tolerance (the best such iterate, where the solver
    /// could not get further: the IPM's last Newton systems lose digits to weights of 1e15).
    AlmostSolved,
    /// The iteration cap was hit first.
    MaxIterations,
    /// The time budget was used up first.
    Deadline,
    /// The problem has no feasible point (multipliers diverge while the rows stay violated).
    Infeasible,
    /// A non-finite number appeared (or the Newton system was not definite).
    NonFinite,
}

impl QpStatus {
    /// Solved, or almost.
    pub fn is_solved(self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }
}

/// The residuals of a QP iterate, by name (infinity norms).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpResiduals {
    /// Stationarity of the Lagrangian.
    pub stationarity: f64,
    /// Dynamics defects.
    pub equality: f64,
    /// Row residuals (violation, or with slacks the slack equations).
    pub inequality: f64,
    /// Mean complementarity (IPM) or the largest `|lambda_s (sign c' z - ub_s)|` (active set).
    pub complementarity: f64,
}

impl QpResiduals {
    /// All infinite: nothing computed yet.
    pub const UNKNOWN: Self = Self {
        stationarity: f64::INFINITY,
        equality: f64::INFINITY,
        inequality: f64::INFINITY,
        complementarity: f64::INFINITY,
    };

    /// The largest of the four.
    pub fn max(&self) -> f64 {
        self.stationarity
            .max(self.equality)
            .max(self.inequality)
            .max(self.complementarity)
    }
}

/// What a QP solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpInfo {
    /// Outcome.
    pub status: QpStatus,
    /// Iterations.
    pub iterations: u32,
    /// Final residuals.
    pub residuals: QpResiduals,
    /// Objective value (with the slack penalties; NaN where no iterate is returned, or where
    /// the interior point's settings leave it out).
    pub objective: f64,
}

impl QpInfo {
    /// The report a solve starts from: `NonFinite`, nothing done, residuals infinite.
    pub(crate) fn failed() -> Self {
        Self {
            status: QpStatus::NonFinite,
            iterations: 0,
            residuals: QpResiduals::UNKNOWN,
            objective: f64::NAN,
        }
    }
}

/// A QP's primal-dual solution, per stage `0..=N`.
#[derive(Clone, Debug, PartialEq)]
pub struct QpSolution<
    const NX: usize = { mca_model::NX4 },
    const NZ: usize = { mca_model::NX4 + mca_model::NU4 },
> {
    /// `[x_k; u_k]` (`u_N` zero).
    pub z: Vec<VecZ<NZ>>,
    /// Multiplier of the transition into stage `k` (`pi_0` zero).
    pub pi: Vec<VecX<NX>>,
    /// Multipliers of stage `k`'s sides, by side index (absent sides and entries past the
    /// constraints zero).
    pub lambda: Vec<[f64; MAX_SIDES]>,
}

impl<const NX: usize, const NZ: usize> QpSolution<NX, NZ> {
    /// Zeros over `n` stages.
    pub fn zeros(n: usize) -> Self {
        Self {
            z: vec![VecZ::<NZ>::zeros(); n + 1],
            pi: vec![VecX::<NX>::zeros(); n + 1],
            lambda: vec![[0.0; MAX_SIDES]; n + 1],
        }
    }
}

/// A solver of OCP-structured QPs. `solve` allocates nothing.
pub trait QpSolver<const NX: usize, const NU: usize, const NZ: usize> {
    /// Solves `qp` (of the horizon the solver was made for); `deadline` stops it early with
    /// [`QpStatus::Deadline`].
    fn solve(&mut self, qp: &OcpQp<NX, NU, NZ>, deadline: Option<Instant>) -> QpInfo;
    /// The solution (or the last iterate) of the last solve.
    fn solution(&self) -> &QpSolution<NX, NZ>;
}

/// The stationarity residual of stage `k` of `qp` at `z_k` with side multipliers `lam` (by side
/// index), transition multipliers `pi` (into `k`) and `pi_next` (into `k + 1`; ignored at `N`):
/// `H z + g + sum_j (lambda_2j - lambda_2j+1) c_j + [A' pi_next - pi; B' pi_next]`, with the fixed `x_0`'s part
/// and `u_N`'s part zero. The one implementation of the residual: the IPM, the active-set
/// solver's report and the SQP's KKT test read it.
#[inline(always)]
pub(crate) fn stage_stationarity<const NX: usize, const NU: usize, const NZ: usize>(
    qp: &OcpQp<NX, NU, NZ>,
    tr: &Transitions<NX, NU>,
    k: usize,
    z: Option<&VecZ<NZ>>,
    lam: &[f64],
    pi: &VecX<NX>,
    pi_next: &VecX<NX>,
) -> VecZ<NZ> {
    let st = &qp.stages[k];
    stationarity(qp, tr, k, &st.g, z, &st.net_multipliers(lam), pi, pi_next)
}

/// [`stage_stationarity`] with the gradient `g` given and the multipliers as each constraint's
/// net multiplier `lambda_upper - lambda_lower` (`net[j]`; the IPM's iterative refinement takes
/// the residual of its Newton system as the gradient, and the step as `z`). `z` `None` is a zero
/// step, `H z` not formed (the SQP's KKT test at its iterate).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn stationarity<const NX: usize, const NU: usize, const NZ: usize>(
    qp: &OcpQp<NX, NU, NZ>,
    tr: &Transitions<NX, NU>,
    k: usize,
    g: &VecZ<NZ>,
    z: Option<&VecZ<NZ>>,
    net: &[f64],
    pi: &VecX<NX>,
    pi_next: &VecX<NX>,
) -> VecZ<NZ> {
    let st = &qp.stages[k];
    let mut r = match z {
        Some(z) => riccati::plus(riccati::mat_vec(&st.h, z), g),
        None => *g,
    };
    st.add_normals(net, &mut r);
    if k < qp.horizon() {
        let (mut atp, mut btp) = (VecX::<NX>::zeros(), VecU::<NU>::zeros());
        tr.a.tr_mul_vec(pi_next, &mut atp);
        tr.b.tr_mul_vec(pi_next, &mut btp);
        for i in 0..NX {
            r[i] += atp[i];
        }
        for i in 0..NU {
            r[NX + i] += btp[i];
        }
    } else {
        r.fixed_rows_mut::<NU>(NX).fill(0.0);
    }
    if k > 0 {
        for i in 0..NX {
            r[i] -= pi[i];
        }
    } else {
        r.fixed_rows_mut::<NX>(0).fill(0.0);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use mca_model::{NU4 as NU, NX4 as NX};

    #[test]
    fn row_kernels_equal_the_dense_row_for_every_entry_count() {
        // rows of 0 to MAX_ROW_NNZ entries (repeated indices too) against the dense normal
        let z = VecZ::<NZ>::from_fn(|i, _| 0.3 * (i as f64 + 1.0).sin());
        for n in 0..=MAX_ROW_NNZ {
            let entries: Vec<(usize, f64)> = (0..n)
                .map(|j| {
                    (
                        (5 * j + 3) % (NZ - 2),
                        1.0 + 0.25 * j as f64 - 0.1 * (j * j) as f64,
                    )
                })
                .collect();
            let row = QpRow::new(&entries, -1.0, 1.0, true);
            assert_eq!(row.nnz as usize, n);
            let mut c = VecZ::<NZ>::zeros();
            for &(i, v) in &entries {
                c[i] += v;
            }
            assert!((row.dot(&z) - c.dot(&z)).abs() < 1e-14, "dot, {n} entries");
            let mut out = z;
            row.axpy(-0.7, &mut out);
            assert!((out - (z - 0.7 * c)).amax() < 1e-14, "axpy, {n} entries");
            let mut m = MatZ::<NZ>::identity();
            row.add_outer(2.5, &mut m);
            let want = MatZ::<NZ>::identity() + 2.5 * c * c.transpose();
            assert!((m - want).amax() < 1e-13, "outer product, {n} entries");
        }
        // a row whose count was set beyond the capacity (the fields are public) is refused
        let bad = QpRow {
            nnz: MAX_ROW_NNZ as u8 + 1,
            ..QpRow::new(&[(1, 1.0)], 0.0, 1.0, false)
        };
        assert!(!<QpStage>::default().push_row(bad));
    }

    #[test]
    fn a_qp_is_checked_when_it_is_made() {
        let (a, b) = (MatX::<NX>::identity(), SMatrix::<f64, NX, NU>::zeros());
        assert_eq!(<OcpQp>::new(0, a, b).unwrap_err(), QpError::EmptyHorizon);
        let mut bad = a;
        bad[(2, 3)] = f64::NAN;
        assert_eq!(
            <OcpQp>::new(5, bad, b).unwrap_err(),
            QpError::NonFiniteTransition
        );
        let qp: OcpQp = <OcpQp>::new(5, a, b).unwrap();
        // the stage's variables must be its states and inputs
        let e = OcpQp::<{ NX }, { NU }, 15>::new(5, a, b).unwrap_err();
        assert_eq!(
            e,
            QpError::Dimensions {
                nx: NX,
                nu: NU,
                nz: 15,
                want: NX + NU
            }
        );
        assert_eq!(qp.horizon(), 5);
        // a stage holds MAX_ROWS rows and refuses one more
        let mut st = <QpStage>::default();
        for _ in 0..MAX_ROWS {
            assert!(st.push_row(QpRow::upper(&[(0, 1.0)], 1.0, false)));
        }
        assert!(!st.push_row(QpRow::upper(&[(0, 1.0)], 1.0, false)));
        assert_eq!(st.n_rows(), MAX_ROWS);
        // one bound per variable, inside z, with a usable coefficient
        assert!(st.push_bound(QpBound::new(3, 2.0, -1.0, 1.0, false)));
        assert!(!st.push_bound(QpBound::new(3, 1.0, -1.0, 1.0, false)));
        assert!(!st.push_bound(QpBound::new(NZ, 1.0, -1.0, 1.0, false)));
        assert!(!st.push_bound(QpBound::new(4, 0.0, -1.0, 1.0, false)));
        assert!(!st.push_bound(QpBound::new(4, f64::NAN, -1.0, 1.0, false)));
        assert!(!st.push_bound(QpBound::new(5, 1.0, -1.0, 1.0, true).weighted(0.0)));
        assert!(!st.push_bound(QpBound::new(5, 1.0, -1.0, 1.0, true).weighted(f64::NAN)));
        assert_eq!(st.n_bounds(), 1);
    }

    #[test]
    fn sides_are_the_finite_ends_bounds_first() {
        let mut st = <QpStage>::default();
        assert!(st.push_row(QpRow::upper(&[(0, 1.0), (5, -2.0)], 0.5, true)));
        assert!(st.push_bound(QpBound::new(NX + 1, 4.0, -2.0, f64::INFINITY, false)));
        assert!(st.push_row(QpRow::new(&[(2, 1.0)], -0.25, 0.75, false)));
        // constraint 0 is the bound, 1 and 2 the rows
        let sides: Vec<(usize, Side)> = st.sides().collect();
        let idx: Vec<usize> = sides.iter().map(|(s, _)| *s).collect();
        // the bound's upper end (0) and the first row's lower end (3) are absent
        assert_eq!(idx, vec![1, 2, 4, 5]);
        let mut z = VecZ::<NZ>::zeros();
        z[0] = 1.0;
        z[5] = 0.25;
        z[2] = -1.0;
        z[NX + 1] = -1.0;
        // lower end of the bound: -4 u_1 <= 2
        assert_eq!(st.side_value(&sides[0].1, &z), 4.0 - 2.0);
        // the first row: 1 - 0.5 - 0.5
        assert_eq!(st.side_value(&sides[1].1, &z), 0.0);
        assert!(sides[1].1.soft);
        // the second row: upper -1 - 0.75, lower 1 - 0.25
        assert_eq!(st.side_value(&sides[2].1, &z), -1.75);
        assert_eq!(st.side_value(&sides[3].1, &z), 0.75);
        // a NaN end stays, so that a solver reports it
        assert!(st.push_row(QpRow::new(&[(1, 1.0)], f64::NAN, 1.0, false)));
        assert!(st.side(7).is_some_and(|d| d.ub.is_nan()));
        // the packing's walk finds the same sides in the same order
        let mut walked = Vec::new();
        st.for_each_side(|s, d| walked.push((s, d)));
        let listed: Vec<(usize, Side)> = st.sides().collect();
        assert_eq!(walked.len(), listed.len());
        for ((s, d), (t, e)) in walked.iter().zip(&listed) {
            assert_eq!(
                (s, d.con, d.sign, d.soft, d.weight),
                (t, e.con, e.sign, e.soft, e.weight)
            );
            assert_eq!(d.ub.to_bits(), e.ub.to_bits());
        }
    }
}
