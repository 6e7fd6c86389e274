//! A dual active-set solver for OCP-structured QPs, warm-started with a working set.
//!
//! Why a second QP solver: an interior-point method hardly profits from a good guess (its
//! iterates must stay interior), while an active-set method started from the right working set
//! has nothing left to do. This is the method of DAQP (Arnström, Bemporad and Axehill, 2022) in
//! its range-space form, written on the Riccati recursion of the stage-wise problem instead of a
//! condensed Hessian, because no Rust crate solves QPs by active sets on this structure:
//!
//! - `z(lambda) = z_u + sum_{j in W} lambda_j d_j`: the unconstrained (dynamics only) minimiser
//!   `z_u` plus, per working row `j` with normal `c_j`, the primal response `d_j = -H^-1 c_j`
//!   (`H` the Hessian reduced to the dynamics, applied by one Riccati vector pass; the Riccati
//!   factors of the stage Hessians are computed once per QP);
//! - the working rows are equalities: `M lambda* = c_W(z_u)` with `M_ij = -c_i' d_j`, positive
//!   definite while the working normals are independent, Cholesky-factored and updated as rows
//!   enter (a new last row) and leave (the rows after it refactored);
//! - `lambda* >= 0`: the primal `z(lambda*)` is checked and the most violated row enters; else
//!   the multipliers move from `lambda` towards `lambda*` until one reaches zero, and that row
//!   leaves. A row dependent on the working set enters by the dual ray (the working multipliers
//!   move along `-M^-1 m_p`, pushing one out); without a blocking row the QP is infeasible.
//!
//! A "row" here is one side of a QP constraint ([`crate::qp::Side`]: a bound's or a general row's
//! finite end), indexed as the QP layer indexes them; the two ends of one constraint are two
//! rows with opposite normals (never both in the working set unless the ends coincide).
//!
//! Soft rows are treated as hard: a QP whose hard version is infeasible is reported
//! [`QpStatus::Infeasible`], and the SQP solver then solves it with the interior-point method.
//!
//! One iteration is one pass of the loop above (a solve for `lambda*` and a row entering, a row
//! leaving, or the optimality test), so a warm start from the optimal working set takes exactly
//! one. All memory is allocated in [`ActiveSetQp::new`]; [`ActiveSetQp::solve`] allocates nothing.

use std::time::Instant;

use nalgebra::SMatrix;

use crate::qp::cpu;
use crate::qp::riccati::{self, Scratch, StageFactor, Transitions};
use crate::qp::{
    stage_stationarity, OcpQp, QpInfo, QpResiduals, QpSolution, QpSolver, QpStatus, VecZ, MAX_SIDES,
};

use crate::qp::riccati::{MatX, VecU, VecX};

/// Settings of the active-set method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActiveSetSettings {
    /// Most iterations (passes of the loop).
    pub max_iterations: u32,
    /// A row violated by at most this is satisfied.
    pub tol_primal: f64,
    /// A row whose Cholesky pivot is below this share of its diagonal is dependent.
    pub tol_pivot: f64,
    /// Rows with slack below this at the linearisation point form the working set that
    /// [`WarmSet::FromData`] starts from.
    pub tol_active: f64,
    /// A multiplier above this marks the QP infeasible: near-dependent rows can pass the pivot
    /// test, and the dual ray then shows as multipliers that grow without bound.
    pub infeasible_multiplier: f64,
}

impl Default for ActiveSetSettings {
    fn default() -> Self {
        Self {
            max_iterations: 1000,
            tol_primal: 1e-9,
            tol_pivot: 1e-10,
            tol_active: 1e-6,
            infeasible_multiplier: 1e9,
        }
    }
}

/// The working set the next solve starts from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WarmSet {
    /// No rows: a cold start.
    Empty,
    /// The last solve's final working set (the next SQP iteration of the same problem).
    Keep,
    /// The last solve's final working set moved one stage earlier, the last stages repeated
    /// (the next control step after a shift of the solution).
    Shift,
    /// The rows the QP's data make active: `|ub| <= tol_active`, i.e. the rows active at the
    /// point the QP was linearised at (the guess). Rows the guess violates are left out: a guess
    /// rolled out far from the solution violates hundreds of rows, most of them inactive at the
    /// optimum (docs/decisions.md D13).
    FromData,
    /// The last solve's final working set with its factors: the caller promises that the QP's
    /// matrices (the Hessians, the transitions and every constraint's normal) are the last
    /// solve's, and only its vectors changed (gradients, offsets, `x0`, the constraints' ends).
    /// The Riccati factors, the working rows' responses and the factor of `M` are kept, so the
    /// solve starts at the iteration loop (a second-order correction's QP: docs/decisions.md
    /// D54). Where the last solve left no factors (it
    /// did not end solved, or the working set was replaced since), or a working side is absent
    /// from this QP, it starts as [`WarmSet::Keep`].
    SameMatrices,
}

/// Rows of a starting working set whose primal responses one batched Riccati pass computes
/// ([`ActiveSetQp::responses`]).
const CHUNK: usize = 8;

/// `sum_j m(j) x_j` over the `J` rows of `x`, per column, in the order of nalgebra's matrix
/// times vector (gemv: the first product, then each next one added; `y = m x + y` and
/// `y += m x` are one floating-point sum), so that each column equals the single pass's.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
fn combine<const J: usize>(m: impl Fn(usize) -> f64, x: &[[f64; CHUNK]; J]) -> [f64; CHUNK] {
    let mut y = [0.0f64; CHUNK];
    let m0 = m(0);
    for c in 0..CHUNK {
        y[c] = m0 * x[0][c];
    }
    for j in 1..J {
        let mj = m(j);
        for c in 0..CHUNK {
            y[c] += mj * x[j][c];
        }
    }
    y
}

/// `sum a_i b_i` over the shorter slice in eight interleaved partial sums, so that the
/// products run four lanes at a time (a single running sum is one chain of dependent
/// additions, which the compiler may not reorder); the result differs from the sequential
/// sum by rounding only.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut s = [0.0f64; 8];
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            s[l] += x[l] * y[l];
        }
    }
    let mut t = ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]));
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

/// The solver and its workspace for one horizon.
#[derive(Clone, Debug)]
pub struct ActiveSetQp<
    const NX: usize = { mca_model::NX4 },
    const NU: usize = { mca_model::NU4 },
    const NZ: usize = { mca_model::NX4 + mca_model::NU4 },
> {
    /// Settings.
    pub settings: ActiveSetSettings,
    /// Where the next solve starts.
    pub warm: WarmSet,
    n: usize,
    cap: usize,
    // Riccati factors of the stage Hessians
    f: Vec<StageFactor<NX, NU>>,
    scratch: Scratch<NX, NU>,
    pvec: Vec<VecX<NX>>,
    kff: Vec<VecU<NU>>,
    // unconstrained minimiser and current solution
    z0: Vec<VecZ<NZ>>,
    /// The solution: `z`, `pi` and the row multipliers (zero off the working set).
    sol: QpSolution<NX, NZ>,
    zero_rows: [f64; MAX_SIDES],
    // working set, by position; `slot` indexes the response pool
    ws: Vec<(usize, usize)>,
    slot: Vec<usize>,
    free: Vec<usize>,
    in_ws: Vec<[bool; MAX_SIDES]>,
    start: Vec<[bool; MAX_SIDES]>,
    dz: Vec<VecZ<NZ>>,
    chol: Vec<f64>,
    lam: Vec<f64>,
    lam_star: Vec<f64>,
    c0: Vec<f64>,
    col: Vec<f64>,
    /// The batched responses' feedforward terms, per stage and column (see
    /// [`Self::responses`]).
    chunk_kff: Vec<[[f64; CHUNK]; NU]>,
    /// A batch's new columns of `M` against the working rows, and their forward substitution
    /// (see [`Self::append_slots`]), per working position and column.
    batch_col: Vec<[f64; CHUNK]>,
    batch_y: Vec<[f64; CHUNK]>,
    tr: Transitions<NX, NU>,
    /// Whether the factors (Riccati, responses, `M`) are those of the last solve's QP and its
    /// final working set ([`WarmSet::SameMatrices`]).
    factored: bool,
    /// Whether the last solve started from the factors before it.
    resumed: bool,
    /// The gradient of [`Self::primal`]'s pass, per stage.
    gw: Vec<VecZ<NZ>>,
}

/// What a vector pass solves for ([`ActiveSetQp::pass`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Pass {
    /// The QP's data: the unconstrained minimiser `z0`.
    Data,
    /// Side `(stage, side)`'s normal alone: its primal response.
    Row(usize, usize),
    /// The gradient `g + sum lambda_j c_j` of the working rows, with the QP's offsets: the
    /// solution.
    Lagrangian,
}

impl<const NX: usize, const NU: usize, const NZ: usize> ActiveSetQp<NX, NU, NZ> {
    /// A solver for QPs of horizon `n`.
    pub fn new(n: usize, settings: ActiveSetSettings) -> Self {
        // the CPU's copy chosen at set-up (see `RiccatiIpm::new`)
        cpu::wide();
        // independent rows in the reduced space are at most its dimension, N nu
        let cap = n * NU + 1;
        Self {
            settings,
            warm: WarmSet::Empty,
            n,
            cap,
            f: vec![StageFactor::new(); n + 1],
            scratch: Scratch::new(),
            pvec: vec![VecX::<NX>::zeros(); n + 1],
            kff: vec![VecU::<NU>::zeros(); n + 1],
            z0: vec![VecZ::<NZ>::zeros(); n + 1],
            sol: QpSolution::zeros(n),
            zero_rows: [0.0; MAX_SIDES],
            ws: Vec::with_capacity(cap),
            slot: Vec::with_capacity(cap),
            free: Vec::with_capacity(cap),
            in_ws: vec![[false; MAX_SIDES]; n + 1],
            start: vec![[false; MAX_SIDES]; n + 1],
            dz: vec![VecZ::<NZ>::zeros(); cap * (n + 1)],
            chol: vec![0.0; cap * cap],
            lam: vec![0.0; cap],
            lam_star: vec![0.0; cap],
            c0: vec![0.0; cap],
            col: vec![0.0; cap],
            chunk_kff: vec![[[0.0; CHUNK]; NU]; n + 1],
            batch_col: vec![[0.0; CHUNK]; cap],
            batch_y: vec![[0.0; CHUNK]; cap],
            tr: Transitions::new(&MatX::<NX>::zeros(), &SMatrix::zeros()),
            factored: false,
            resumed: false,
            gw: vec![VecZ::<NZ>::zeros(); n + 1],
        }
    }

    /// Horizon.
    pub fn horizon(&self) -> usize {
        self.n
    }

    /// Analyses the sparsity of the transition matrices the QPs will bring, as
    /// [`crate::qp::ipm::RiccatiIpm::new`] does, so that the first solve with them allocates
    /// nothing (a solver first used many steps into a run: `qp = "auto"` in rti, D46).
    pub fn set_transitions(&mut self, a: &MatX<NX>, b: &SMatrix<f64, NX, NU>) {
        self.tr.refresh(a, b);
        self.factored = false;
    }

    /// Whether the next solve can start from the last one's factors
    /// ([`WarmSet::SameMatrices`]): the last solve ended solved, and its working set was not
    /// replaced since.
    pub fn has_factors(&self) -> bool {
        self.factored
    }

    /// Whether the last solve started from the factors of the one before it
    /// ([`WarmSet::SameMatrices`] where they stood).
    pub fn resumed(&self) -> bool {
        self.resumed
    }

    /// The slacks of stage `k`'s soft rows: always zero (soft rows are kept hard).
    pub fn xi(&self, _k: usize) -> &[f64] {
        &self.zero_rows
    }

    /// Size of the final working set of the last solve.
    pub fn working_set_size(&self) -> usize {
        self.ws.len()
    }

    /// Whether side `i` of stage `k` is in the final working set of the last solve.
    pub fn in_working_set(&self, k: usize, i: usize) -> bool {
        self.in_ws.get(k).is_some_and(|s| i < MAX_SIDES && s[i])
    }

    /// How many rows [`WarmSet::Shift`] would start the next solve from: the last working set
    /// moved one stage earlier, the last stages repeated (as the solve's start builds it).
    pub fn shifted_size(&self) -> usize {
        (0..=self.n)
            .map(|k| self.shifted_from(k).iter().filter(|&&b| b).count())
            .sum()
    }

    /// The sides of the last working set that [`WarmSet::Shift`] puts at stage `k`: stage
    /// `k + 1`'s, the last two stages keeping their own (the horizon's end repeated).
    #[inline(always)]
    fn shifted_from(&self, k: usize) -> &[bool; MAX_SIDES] {
        if k + 1 < self.n {
            &self.in_ws[k + 1]
        } else {
            &self.in_ws[k]
        }
    }

    /// Replaces the last working set, from which [`WarmSet::Keep`] and [`WarmSet::Shift`]
    /// start, by the sides `active(k, sides)` marks per stage `k`: the rows another solver
    /// found active in the same QP (the interior point's,
    /// [`crate::qp::ipm::RiccatiIpm::active_sides`]), so that the next step can start from them
    /// shifted. The next solve rebuilds the working set's factor and the solution.
    pub fn set_working_set(&mut self, mut active: impl FnMut(usize, &mut [bool; MAX_SIDES])) {
        self.factored = false;
        for (k, s) in self.in_ws.iter_mut().enumerate() {
            active(k, s);
        }
    }

    /// Riccati factors of the stage Hessians under the dynamics (no rows).
    #[inline(always)]
    fn factor(&mut self, qp: &OcpQp<NX, NU, NZ>) -> bool {
        let n = self.n;
        self.f[n].p = qp.stages[n].h.fixed_view::<NX, NX>(0, 0).into_owned();
        for k in (0..n).rev() {
            let (head, tail) = self.f.split_at_mut(k + 1);
            let h = &qp.stages[k].h;
            if !riccati::factor_stage(
                &self.tr,
                h,
                &tail[0].p,
                &mut self.scratch,
                &mut head[k],
                true,
            ) {
                return false;
            }
        }
        true
    }

    /// One Riccati vector pass: the minimiser of `1/2 z'Hz + g'z` under the dynamics (offsets
    /// `b_k` and initial state `x0` of the QP) into `z0`; with `only = (stage, row)` the gradient
    /// is that single row of the QP, the offsets and `x0` are zero, and the result goes to the
    /// response pool's `slot` (the sparse transition matrices are used throughout).
    #[inline(always)]
    fn vector_pass(
        &mut self,
        qp: &OcpQp<NX, NU, NZ>,
        only: Option<(usize, usize)>,
        slot: usize,
    ) -> bool {
        match only {
            None => self.pass(qp, Pass::Data, slot),
            Some((k, i)) => self.pass(qp, Pass::Row(k, i), slot),
        }
    }

    /// The vector pass of [`Self::vector_pass`] for the gradient `source` names, into `z0`
    /// ([`Pass::Data`]), the pool's `slot` ([`Pass::Row`]) or the solution
    /// ([`Pass::Lagrangian`]).
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn pass(&mut self, qp: &OcpQp<NX, NU, NZ>, source: Pass, slot: usize) -> bool {
        let n = self.n;
        let only = match source {
            Pass::Row(k, i) => Some((k, i)),
            _ => None,
        };
        // a function rather than a closure, so that it inlines into the solver's copy for the
        // CPU at hand (crate::qp::cpu)
        #[inline(always)]
        fn gradient<const NX: usize, const NU: usize, const NZ: usize>(
            source: Pass,
            qp: &OcpQp<NX, NU, NZ>,
            gw: &[VecZ<NZ>],
            k: usize,
        ) -> VecZ<NZ> {
            match source {
                Pass::Data => qp.stages[k].g,
                Pass::Lagrangian => gw[k],
                Pass::Row(s, i) if s == k => {
                    let mut g = VecZ::<NZ>::zeros();
                    let st = &qp.stages[k];
                    if let Some(d) = st.side(i) {
                        st.con_axpy(d.con, d.sign, &mut g);
                    }
                    g
                }
                Pass::Row(..) => VecZ::<NZ>::zeros(),
            }
        }
        let gw = &self.gw;
        let grad = |k: usize| gradient(source, qp, gw, k);
        let top = only.map_or(n, |(s, _)| s);
        for k in top + 1..=n {
            self.pvec[k].fill(0.0);
            self.kff[k].fill(0.0);
        }
        if top == n {
            self.pvec[n] = grad(n).fixed_rows::<NX>(0).into_owned();
        }
        // backward from `top` (or N - 1) down to 0
        let first = if top == n { n } else { top + 1 };
        for k in (0..first).rev() {
            let g = grad(k);
            let (head, tail) = self.pvec.split_at_mut(k + 1);
            let offset = only.is_none().then_some(&qp.stages[k].b);
            let pvec = (k > 0).then_some(&mut head[k]);
            riccati::backward_stage(
                &self.tr,
                &self.f[k + 1].p,
                &tail[0],
                offset,
                &g,
                &self.f[k],
                &mut self.kff[k],
                pvec,
            );
        }
        // forward
        let w = n + 1;
        let zs = match source {
            Pass::Data => &mut self.z0[..],
            Pass::Lagrangian => &mut self.sol.z[..],
            Pass::Row(..) => &mut self.dz[slot * w..(slot + 1) * w],
        };
        let mut x = if only.is_none() {
            qp.x0
        } else {
            VecX::<NX>::zeros()
        };
        let mut ok = true;
        for k in 0..=n {
            let u = if k < n {
                riccati::plus(riccati::mat_vec(&self.f[k].k, &x), &self.kff[k])
            } else {
                VecU::<NU>::zeros()
            };
            zs[k].fixed_rows_mut::<NX>(0).copy_from(&x);
            zs[k].fixed_rows_mut::<NU>(NX).copy_from(&u);
            ok &= zs[k].iter().all(|v| v.is_finite());
            if k < n {
                let mut xn = if only.is_none() {
                    qp.stages[k].b
                } else {
                    VecX::<NX>::zeros()
                };
                self.tr.a.mul_vec_add(&x, &mut xn);
                self.tr.b.mul_vec_add(&u, &mut xn);
                x = xn;
            }
        }
        ok
    }

    /// The transition multipliers of the solution, from stationarity in the states, backwards:
    /// `pi_k = H_xx x_k + H_xu u_k + g_x + sum lambda_i c_i,x + A' pi_{k+1}` (`pi_N` without the
    /// last term).
    #[inline(always)]
    fn multipliers(&mut self, qp: &OcpQp<NX, NU, NZ>) {
        let n = self.n;
        let mut atp = VecX::<NX>::zeros();
        for k in (1..=n).rev() {
            let st = &qp.stages[k];
            let mut s = riccati::mat_vec(&st.h, &self.sol.z[k]) + st.g;
            st.add_normals(&st.net_multipliers(&self.sol.lambda[k]), &mut s);
            let mut pk = s.fixed_rows::<NX>(0).into_owned();
            if k < n {
                self.tr.a.tr_mul_vec(&self.sol.pi[k + 1], &mut atp);
                pk += atp;
            }
            self.sol.pi[k] = pk;
        }
        self.sol.pi[0].fill(0.0);
    }

    /// `sign c' z` of side `i` of stage `k` (0 for an absent side, which never enters).
    #[inline(always)]
    fn row_value(qp: &OcpQp<NX, NU, NZ>, k: usize, i: usize, z: &VecZ<NZ>) -> f64 {
        let st = &qp.stages[k];
        st.side(i).map_or(0.0, |d| d.sign * st.con_dot(d.con, z))
    }

    /// Adds side `(k, i)` at the end of the working set if it is independent of it; returns
    /// false (and leaves the set unchanged) otherwise. `col` holds `M`'s new column on return.
    #[inline(always)]
    fn try_append(&mut self, qp: &OcpQp<NX, NU, NZ>, k: usize, i: usize) -> Result<bool, ()> {
        let q = self.ws.len();
        if q >= self.cap {
            return Ok(false);
        }
        let Some(s) = self.free.pop() else {
            return Ok(false);
        };
        if !self.vector_pass(qp, Some((k, i)), s) {
            self.free.push(s);
            return Err(());
        }
        Ok(self.append_slot(qp, k, i, s))
    }

    /// Adds side `(k, i)`, whose response is in the pool's slot `s`, at the end of the working
    /// set if it is independent of it; otherwise frees the slot and returns false.
    #[inline(always)]
    fn append_slot(&mut self, qp: &OcpQp<NX, NU, NZ>, k: usize, i: usize, s: usize) -> bool {
        let q = self.ws.len();
        let w = self.n + 1;
        let d = &self.dz[s * w..(s + 1) * w];
        for (j, &(kj, ij)) in self.ws.iter().enumerate() {
            self.col[j] = -Self::row_value(qp, kj, ij, &d[kj]);
        }
        let mpp = -Self::row_value(qp, k, i, &d[k]);
        // forward substitution L y = col, pivot mpp - y'y: over row slices (the indexed loop's
        // bounds checks were a sixth of the active set's instructions), each sum in the same
        // order as before
        let col = &self.col;
        let piv = Self::substitute(&mut self.chol, self.cap, q, 0, mpp, |j| col[j]);
        self.accept(qp, (k, i), s, piv, mpp)
    }

    /// The entries `from..q` of the factor's new row `q` by forward substitution, each
    /// `(col(j) - sum_{m<j} L_jm y_m) / L_jj` (the entries before `from` already in place), and
    /// the pivot: `piv` less the squares of those entries, in order.
    #[inline(always)]
    fn substitute(
        chol: &mut [f64],
        cap: usize,
        q: usize,
        from: usize,
        mut piv: f64,
        mut col: impl FnMut(usize) -> f64,
    ) -> f64 {
        let (done, rest) = chol.split_at_mut(q * cap);
        let row_q = &mut rest[..=q];
        for j in from..q {
            let row_j = &done[j * cap..=j * cap + j];
            let mut v = col(j);
            for (a, b) in row_j[..j].iter().zip(&row_q[..j]) {
                v -= a * b;
            }
            let y = v / row_j[j];
            row_q[j] = y;
            piv -= y * y;
        }
        piv
    }

    /// Side `(k, i)`, its response in slot `s` and its factor row substituted up to the pivot
    /// `piv` (of `M`'s diagonal entry `mpp`), enters at the end of the working set where the
    /// pivot shows it independent; otherwise its slot is freed. Whether it entered.
    #[inline(always)]
    fn accept(
        &mut self,
        qp: &OcpQp<NX, NU, NZ>,
        (k, i): (usize, usize),
        s: usize,
        piv: f64,
        mpp: f64,
    ) -> bool {
        if piv.is_nan() || piv <= self.settings.tol_pivot * mpp.abs() || !piv.is_finite() {
            self.free.push(s);
            return false;
        }
        let q = self.ws.len();
        self.chol[q * self.cap + q] = piv.sqrt();
        self.ws.push((k, i));
        self.slot.push(s);
        self.lam[q] = 0.0;
        let ub = qp.stages[k].side(i).map_or(0.0, |d| d.ub);
        self.c0[q] = Self::row_value(qp, k, i, &self.z0[k]) - ub;
        self.in_ws[k][i] = true;
        true
    }

    /// Appends the sides `rows` (at most [`CHUNK`], in order) as [`Self::try_append`] does one
    /// at a time, their responses computed together by [`Self::responses`]; near the capacity,
    /// one at a time. `Err` where a response is not finite.
    #[inline(always)]
    fn append_batch(&mut self, qp: &OcpQp<NX, NU, NZ>, rows: &[(usize, usize)]) -> Result<(), ()> {
        let m = rows.len();
        if self.ws.len() + m > self.cap || self.free.len() < m {
            for &(k, i) in rows {
                self.try_append(qp, k, i)?;
            }
            return Ok(());
        }
        let mut slots = [0usize; CHUNK];
        for s in slots.iter_mut().take(m) {
            *s = self.free.pop().ok_or(())?;
        }
        if !self.responses(qp, rows, &slots[..m]) {
            return Err(());
        }
        self.append_slots(qp, rows, &slots[..m]);
        Ok(())
    }

    /// [`Self::append_slot`] for the sides `rows` (at most [`CHUNK`]) in order, their responses
    /// in `slots`: the same operations per row, bit for bit, but the forward substitution
    /// through the rows already in the working set runs for all of them together, `CHUNK`
    /// independent sums per factor entry where one row at a time was one chain of dependent
    /// subtractions (a third of a warm start's re-entry, docs/decisions.md D38); only the
    /// entries against the batch's own earlier rows are done row by row.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn append_slots(&mut self, qp: &OcpQp<NX, NU, NZ>, rows: &[(usize, usize)], slots: &[usize]) {
        let m = rows.len().min(CHUNK);
        let (q0, cap, w) = (self.ws.len(), self.cap, self.n + 1);
        // M's new columns against the working rows, and each row's own entry
        let mut mpp = [0.0f64; CHUNK];
        for p in 0..m {
            let (k, i) = rows[p];
            mpp[p] = -Self::row_value(qp, k, i, &self.dz[slots[p] * w + k]);
        }
        for (j, &(kj, ij)) in self.ws.iter().enumerate() {
            let st = &qp.stages[kj];
            let c = &mut self.batch_col[j];
            *c = [0.0; CHUNK];
            if let Some(d) = st.side(ij) {
                for p in 0..m {
                    c[p] = -(d.sign * st.con_dot(d.con, &self.dz[slots[p] * w + kj]));
                }
            }
        }
        // L y = col over the working rows, every column at once, each in append_slot's order
        let mut piv = mpp;
        for j in 0..q0 {
            let row_j = &self.chol[j * cap..=j * cap + j];
            let mut v = self.batch_col[j];
            for (mm, &l) in row_j[..j].iter().enumerate() {
                let y = &self.batch_y[mm];
                for p in 0..CHUNK {
                    v[p] -= l * y[p];
                }
            }
            let dj = row_j[j];
            let y = &mut self.batch_y[j];
            for p in 0..CHUNK {
                y[p] = v[p] / dj;
                piv[p] -= y[p] * y[p];
            }
        }
        for p in 0..m {
            let s = slots[p];
            let q = self.ws.len();
            for j in 0..q0 {
                self.chol[q * cap + j] = self.batch_y[j][p];
            }
            // the batch's rows that entered before this one
            let (ws, dz) = (&self.ws, &self.dz);
            let col = |j: usize| {
                let (kj, ij) = ws[j];
                -Self::row_value(qp, kj, ij, &dz[s * w + kj])
            };
            let pv = Self::substitute(&mut self.chol, cap, q, q0, piv[p], col);
            self.accept(qp, rows[p], s, pv, mpp[p]);
        }
    }

    /// The primal responses of up to [`CHUNK`] sides `rows` into the pool's `slots`, in one
    /// Riccati vector pass over [`CHUNK`] columns: per column exactly the operations of
    /// [`Self::vector_pass`] for that side, in its order (so the responses are bit-identical),
    /// but each sparse entry and each factor loaded once for all columns. A warm start re-enters
    /// some fifty rows a step on multi-event, each one pass (docs/decisions.md D36). Columns
    /// past `rows` compute zeros. False if a response is not finite.
    ///
    /// The forward half stops at the last stage of these rows and of the working set's: a
    /// response is read only where a working row or one of these lies (`M`'s new columns; the
    /// solution is the Lagrangian pass's, [`Self::primal`]), and a row entering later reads its
    /// own response, never these (docs/decisions.md D54). The pool's entries past that stage
    /// are left as they were.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn responses(
        &mut self,
        qp: &OcpQp<NX, NU, NZ>,
        rows: &[(usize, usize)],
        slots: &[usize],
    ) -> bool {
        let n = self.n;
        // each column's stage and gradient (the rest: stage 0, gradient zero)
        let mut top = [0usize; CHUNK];
        let mut grad = [VecZ::<NZ>::zeros(); CHUNK];
        for (c, &(k, i)) in rows.iter().enumerate().take(CHUNK) {
            top[c] = k;
            let st = &qp.stages[k];
            if let Some(d) = st.side(i) {
                st.con_axpy(d.con, d.sign, &mut grad[c]);
            }
        }
        // backward: `e` is p_{k+1} per state (rows) and column; zero past a column's stage
        let mut e = [[0.0f64; CHUNK]; NX];
        for r in 0..NX {
            for c in 0..CHUNK {
                e[r][c] = if top[c] == n { grad[c][r] } else { 0.0 };
            }
        }
        // past the last column's stage every column is zero (p and kff): the pass starts there
        let last = top
            .iter()
            .take(rows.len())
            .copied()
            .max()
            .unwrap_or(0)
            .min(n.saturating_sub(1));
        for kf in &mut self.chunk_kff[last + 1..n] {
            *kf = [[0.0; CHUNK]; NU];
        }
        for k in (0..=last).rev() {
            let f = &self.f[k];
            let mut btv = [[0.0f64; CHUNK]; NU];
            self.tr.b.tr_mul_cols(&e, &mut btv);
            let mut re = [[0.0f64; CHUNK]; NU];
            for i in 0..NU {
                for c in 0..CHUNK {
                    let g = if top[c] == k { grad[c][NX + i] } else { 0.0 };
                    re[i][c] = g + btv[i][c];
                }
            }
            // kff = -R_e^{-1} re
            let mut kf = [[0.0f64; CHUNK]; NU];
            for (kf, re) in kf.iter_mut().zip(&re) {
                for (k, r) in kf.iter_mut().zip(re) {
                    *k = -r;
                }
            }
            riccati::chol_solve_u_cols(&f.l, &mut kf);
            for i in 0..NU {
                for c in 0..CHUNK {
                    if k > top[c] {
                        kf[i][c] = 0.0;
                    }
                }
            }
            self.chunk_kff[k] = kf;
            if k > 0 {
                // p_k = (g_x + A' e) + K' re
                let mut atv = [[0.0f64; CHUNK]; NX];
                self.tr.a.tr_mul_cols(&e, &mut atv);
                let mut next = [[0.0f64; CHUNK]; NX];
                for r in 0..NX {
                    let y = combine(|j| f.k[(j, r)], &re);
                    for c in 0..CHUNK {
                        let g = if top[c] == k { grad[c][r] } else { 0.0 };
                        next[r][c] = if k > top[c] {
                            0.0
                        } else {
                            (g + atv[r][c]) + y[c]
                        };
                    }
                }
                e = next;
            }
        }
        // forward from x_0 = 0: u = K x + kff, x+ = A x + B u, up to the last stage read
        let upto = self
            .ws
            .iter()
            .map(|&(k, _)| k)
            .chain(rows.iter().map(|&(k, _)| k))
            .max()
            .unwrap_or(0)
            .min(n);
        let w = n + 1;
        let mut x = [[0.0f64; CHUNK]; NX];
        let mut ok = true;
        for k in 0..=upto {
            let mut u = [[0.0f64; CHUNK]; NU];
            if k < n {
                let f = &self.f[k];
                let kf = &self.chunk_kff[k];
                for i in 0..NU {
                    let y = combine(|j| f.k[(i, j)], &x);
                    for c in 0..CHUNK {
                        u[i][c] = y[c] + kf[i][c];
                    }
                }
            }
            // finite: every column at once, without a branch (the columns past `rows` are
            // zeros where the others are finite)
            let mut finite = true;
            for c in x.iter().chain(&u) {
                for v in c {
                    finite &= v.is_finite();
                }
            }
            ok &= finite;
            for (c, &s) in slots.iter().enumerate().take(CHUNK) {
                let z = &mut self.dz[s * w + k];
                for r in 0..NX {
                    z[r] = x[r][c];
                }
                for i in 0..NU {
                    z[NX + i] = u[i][c];
                }
            }
            if k < upto {
                let mut xn = [[0.0f64; CHUNK]; NX];
                self.tr.a.mul_add_cols(&x, &mut xn);
                self.tr.b.mul_add_cols(&u, &mut xn);
                x = xn;
            }
        }
        ok
    }

    /// Removes working position `j`: the factor's row and column `j` are dropped and the
    /// trailing block gets the rank-one update by the dropped column (`O(q^2)`, no refactoring).
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn remove(&mut self, j: usize) -> bool {
        let q = self.ws.len();
        let cap = self.cap;
        let (k, i) = self.ws[j];
        self.in_ws[k][i] = false;
        self.free.push(self.slot[j]);
        self.ws.remove(j);
        self.slot.remove(j);
        for r in j..q - 1 {
            self.lam[r] = self.lam[r + 1];
            self.c0[r] = self.c0[r + 1];
        }
        // the dropped column below the diagonal, then the rows after j moved up, their column j
        // dropped
        let v = &mut self.col;
        for r in j + 1..q {
            v[r - j - 1] = self.chol[r * cap + j];
        }
        for r in j + 1..q {
            let (src, dst) = (r * cap, (r - 1) * cap);
            self.chol.copy_within(src..src + j, dst);
            self.chol.copy_within(src + j + 1..src + r + 1, dst + j);
        }
        // L33' L33'^T = L33 L33^T + v v^T (the classical update by rotations)
        let m = q - 1 - j;
        for a in 0..m {
            let ia = (j + a) * cap + j + a;
            let d = self.chol[ia];
            let r = d.hypot(v[a]);
            if !(r > 0.0 && r.is_finite()) {
                return false;
            }
            let (c, s) = (r / d, v[a] / d);
            self.chol[ia] = r;
            for b in a + 1..m {
                let ib = (j + b) * cap + j + a;
                let l = (self.chol[ib] + s * v[b]) / c;
                self.chol[ib] = l;
                v[b] = c * v[b] - s * l;
            }
        }
        true
    }

    /// Solves `M x = rhs` (the first `q` entries) with the Cholesky factor, in place.
    #[allow(clippy::needless_range_loop)]
    /// (The factor `chol`, row stride `cap`, of a working set of `q` rows.)
    #[inline(always)]
    fn chol_solve(chol: &[f64], cap: usize, q: usize, x: &mut [f64]) {
        // over slices rather than indices (no bounds checks in the inner loops), both passes
        // along rows of the factor (docs/decisions.md D45)
        let x = &mut x[..q];
        for r in 0..q {
            let (done, rest) = x.split_at_mut(r);
            let row = &chol[r * cap..=r * cap + r];
            rest[0] = (rest[0] - dot(&row[..r], done)) / row[r];
        }
        // L' x = y by rows of L: x_r final, then subtracted from the entries before it (row r
        // read in order, where a column of L strides by `cap`)
        for r in (0..q).rev() {
            let row = &chol[r * cap..=r * cap + r];
            let (head, tail) = x.split_at_mut(r);
            let xr = tail[0] / row[r];
            tail[0] = xr;
            for (v, a) in head.iter_mut().zip(&row[..r]) {
                *v -= a * xr;
            }
        }
    }

    /// `z = z0 + sum lambda_j d_j`, computed as the minimiser for the gradient `g + sum lambda_j
    /// c_j` in one vector pass (the same point by linearity; the responses' sum read the whole
    /// pool, some 0.9 MB at 130 working rows, per call, docs/decisions.md D54). False where it
    /// is not finite.
    #[inline(always)]
    fn primal(&mut self, qp: &OcpQp<NX, NU, NZ>) -> bool {
        for (g, st) in self.gw.iter_mut().zip(&qp.stages) {
            *g = st.g;
        }
        for (j, &(k, i)) in self.ws.iter().enumerate() {
            let l = self.lam[j];
            if l == 0.0 {
                continue;
            }
            let st = &qp.stages[k];
            if let Some(d) = st.side(i) {
                st.con_axpy(d.con, d.sign * l, &mut self.gw[k]);
            }
        }
        self.pass(qp, Pass::Lagrangian, 0)
    }

    /// The starting working set for [`WarmSet`] `warm`.
    #[inline(always)]
    fn choose_start(&mut self, qp: &OcpQp<NX, NU, NZ>) {
        let n = self.n;
        match self.warm {
            WarmSet::Empty => self.start.iter_mut().for_each(|s| *s = [false; MAX_SIDES]),
            WarmSet::Keep | WarmSet::SameMatrices => self.start.copy_from_slice(&self.in_ws),
            WarmSet::Shift => {
                for k in 0..=n {
                    self.start[k] = *self.shifted_from(k);
                }
            }
            WarmSet::FromData => {
                for (k, st) in qp.stages.iter().enumerate() {
                    self.start[k] = [false; MAX_SIDES];
                    for (i, d) in st.sides() {
                        self.start[k][i] = d.ub.abs() <= self.settings.tol_active;
                    }
                }
            }
        }
    }

    /// Builds the starting working set chosen by [`Self::warm`] from nothing: the Riccati
    /// factors, the unconstrained minimiser, and the rows entering a batch of responses at a
    /// time. False where a factor or a response is not finite.
    #[inline(always)]
    fn start_from_scratch(&mut self, qp: &OcpQp<NX, NU, NZ>) -> bool {
        let n = self.n;
        self.choose_start(qp);
        self.ws.clear();
        self.slot.clear();
        self.free.clear();
        self.free.extend((0..self.cap).rev());
        self.in_ws.iter_mut().for_each(|s| *s = [false; MAX_SIDES]);
        self.tr.refresh(&qp.a, &qp.bm);
        if !self.factor(qp) || !self.vector_pass(qp, None, 0) {
            return false;
        }
        // the starting working set, its dependent rows left out, the responses of CHUNK rows
        // at a time in one pass
        let mut batch = [(0usize, 0usize); CHUNK];
        let mut m = 0;
        for k in 0..=n {
            for i in 0..qp.stages[k].n_side_slots() {
                // a side of the last working set may be absent from this QP (left out as
                // unreachable, crate::nmpc::reach): only present sides enter
                if self.start[k][i] && qp.stages[k].side(i).is_some() {
                    batch[m] = (k, i);
                    m += 1;
                    if m == CHUNK {
                        if self.append_batch(qp, &batch).is_err() {
                            return false;
                        }
                        m = 0;
                    }
                }
            }
        }
        m == 0 || self.append_batch(qp, &batch[..m]).is_ok()
    }

    /// Solves `qp` from the working set chosen by [`Self::warm`]; `deadline` stops it with
    /// [`QpStatus::Deadline`], the cap of its settings with [`QpStatus::MaxIterations`].
    /// Allocates nothing.
    pub fn solve(&mut self, qp: &OcpQp<NX, NU, NZ>, deadline: Option<Instant>) -> QpInfo {
        self.solve_within(qp, deadline, self.settings.max_iterations)
    }

    /// [`Self::solve`] with at most `iterations` iterations (the lower of them and the
    /// settings' cap): what a caller with a budget over several QPs has left.
    pub fn solve_within(
        &mut self,
        qp: &OcpQp<NX, NU, NZ>,
        deadline: Option<Instant>,
        iterations: u32,
    ) -> QpInfo {
        self.solve_within_cpu(qp, deadline, iterations)
    }

    cpu::dispatch! {
        /// [`Self::solve_within`] in the copy the CPU runs ([`cpu`]).
        fn solve_within_cpu / solve_within_wide / solve_within_body
            (&mut self, qp: &OcpQp<NX, NU, NZ>, deadline: Option<Instant>, iterations: u32)
            -> QpInfo
    }

    #[inline(always)]
    fn solve_within_body(
        &mut self,
        qp: &OcpQp<NX, NU, NZ>,
        deadline: Option<Instant>,
        iterations: u32,
    ) -> QpInfo {
        let cap = iterations.min(self.settings.max_iterations);
        let n = self.n;
        let mut report = QpInfo::failed();
        if qp.horizon() != n {
            (self.factored, self.resumed) = (false, false);
            return report;
        }
        let resume = self.warm == WarmSet::SameMatrices
            && self.factored
            && self.ws.iter().all(|&(k, i)| qp.stages[k].side(i).is_some());
        (self.factored, self.resumed) = (false, resume);
        if resume {
            // the factors stand: the unconstrained minimiser of the new vectors, and the
            // working rows' right-hand sides at it, their multipliers from zero as at a start
            if !self.vector_pass(qp, None, 0) {
                return report;
            }
            for (j, &(k, i)) in self.ws.iter().enumerate() {
                let ub = qp.stages[k].side(i).map_or(0.0, |d| d.ub);
                self.c0[j] = Self::row_value(qp, k, i, &self.z0[k]) - ub;
                self.lam[j] = 0.0;
            }
        } else if !self.start_from_scratch(qp) {
            return report;
        }
        let mut it = 0u32;
        let status = loop {
            if it >= cap {
                break QpStatus::MaxIterations;
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                break QpStatus::Deadline;
            }
            it += 1;
            let q = self.ws.len();
            self.lam_star[..q].copy_from_slice(&self.c0[..q]);
            Self::chol_solve(&self.chol, self.cap, q, &mut self.lam_star);
            if !self.lam_star[..q].iter().all(|v| v.is_finite()) {
                break QpStatus::NonFinite;
            }
            let big = self.settings.infeasible_multiplier;
            if self.lam_star[..q].iter().any(|v| *v > big) || self.lam[..q].iter().any(|v| *v > big)
            {
                break QpStatus::Infeasible;
            }
            // blocking: the first multiplier to reach zero on the way to lambda*
            let mut block = None;
            let mut t_min = 1.0f64;
            for j in 0..q {
                let ls = self.lam_star[j];
                if ls < 0.0 {
                    let t = self.lam[j] / (self.lam[j] - ls);
                    if t < t_min {
                        t_min = t;
                        block = Some(j);
                    }
                }
            }
            if let Some(j) = block {
                for r in 0..q {
                    self.lam[r] += t_min * (self.lam_star[r] - self.lam[r]);
                }
                if !self.remove(j) {
                    break QpStatus::NonFinite;
                }
                continue;
            }
            self.lam[..q].copy_from_slice(&self.lam_star[..q]);
            if !self.primal(qp) {
                break QpStatus::NonFinite;
            }
            // most violated row outside the working set
            let mut worst = self.settings.tol_primal;
            let mut enter = None;
            for (k, st) in qp.stages.iter().enumerate() {
                let in_ws = &self.in_ws[k];
                st.for_each_side_value(&self.sol.z[k], |i, v| {
                    if v > worst && !in_ws[i] {
                        worst = v;
                        enter = Some((k, i));
                    }
                });
            }
            let Some((k, i)) = enter else {
                break QpStatus::Solved;
            };
            match self.try_append(qp, k, i) {
                Err(()) => break QpStatus::NonFinite,
                Ok(true) => {}
                Ok(false) => {
                    // dependent: the dual ray alpha = M^-1 m_p; the working multipliers move
                    // along -alpha while the new one grows, until one reaches zero
                    Self::chol_solve(&self.chol, self.cap, q, &mut self.col);
                    let alpha = &self.col;
                    let mut block = None;
                    let mut t_min = f64::INFINITY;
                    for (j, &a) in alpha.iter().enumerate().take(q) {
                        if a > 1e-12 {
                            let t = self.lam[j] / a;
                            if t < t_min {
                                t_min = t;
                                block = Some(j);
                            }
                        }
                    }
                    let Some(jb) = block else {
                        break QpStatus::Infeasible;
                    };
                    for (l, a) in self.lam.iter_mut().zip(&self.col).take(q) {
                        *l -= t_min * a;
                    }
                    if !self.remove(jb) {
                        break QpStatus::NonFinite;
                    }
                    match self.try_append(qp, k, i) {
                        Ok(true) => {
                            let q = self.ws.len();
                            self.lam[q - 1] = t_min;
                        }
                        // still dependent: the next pass re-tests from lambda*
                        Ok(false) => {}
                        Err(()) => break QpStatus::NonFinite,
                    }
                }
            }
        };
        report.status = status;
        report.iterations = it;
        // the factors are this QP's and the final working set's (no removal failed); a solved
        // loop ended on the primal of its final multipliers (checked finite there), any other
        // exit forms it for the multipliers it stopped at
        self.factored = status == QpStatus::Solved;
        if status != QpStatus::Solved && !self.primal(qp) {
            report.status = QpStatus::NonFinite;
        }
        self.sol
            .lambda
            .iter_mut()
            .for_each(|l| *l = [0.0; MAX_SIDES]);
        for (j, &(k, i)) in self.ws.iter().enumerate() {
            self.sol.lambda[k][i] = self.lam[j].max(0.0);
        }
        self.multipliers(qp);
        report.residuals = self.residuals(qp);
        if matches!(
            status,
            QpStatus::Solved | QpStatus::MaxIterations | QpStatus::Deadline
        ) {
            let mut f = 0.0;
            for (k, st) in qp.stages.iter().enumerate() {
                f += 0.5 * self.sol.z[k].dot(&(st.h * self.sol.z[k])) + st.g.dot(&self.sol.z[k]);
            }
            report.objective = f;
        }
        report
    }

    /// The residuals of the current solution (complementarity: the largest
    /// `|lambda_i (c_i' z - ub_i)|`).
    #[inline(always)]
    fn residuals(&self, qp: &OcpQp<NX, NU, NZ>) -> QpResiduals {
        let n = self.n;
        let zero = VecX::<NX>::zeros();
        let (mut rs, mut re, mut ri, mut rc) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for (k, st) in qp.stages.iter().enumerate() {
            let z = &self.sol.z[k];
            let lam = &self.sol.lambda[k];
            st.for_each_side_value(z, |i, v| {
                ri = ri.max(v);
                rc = rc.max((lam[i] * v).abs());
            });
            let pi_next = self.sol.pi.get(k + 1).unwrap_or(&zero);
            let s = stage_stationarity(qp, &self.tr, k, Some(z), lam, &self.sol.pi[k], pi_next);
            rs = rs.max(s.amax());
            if k < n {
                let mut d = st.b - self.sol.z[k + 1].fixed_rows::<NX>(0);
                self.tr
                    .a
                    .mul_vec_add(&z.fixed_rows::<NX>(0).into_owned(), &mut d);
                self.tr
                    .b
                    .mul_vec_add(&z.fixed_rows::<NU>(NX).into_owned(), &mut d);
                re = re.max(d.amax());
            }
        }
        QpResiduals {
            stationarity: rs,
            equality: re,
            inequality: ri.max(0.0),
            complementarity: rc,
        }
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize> ActiveSetQp<NX, NU, NZ> {
    /// The solution (or the last iterate) of the last solve.
    pub fn solution(&self) -> &QpSolution<NX, NZ> {
        &self.sol
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize> QpSolver<NX, NU, NZ>
    for ActiveSetQp<NX, NU, NZ>
{
    fn solve(&mut self, qp: &OcpQp<NX, NU, NZ>, deadline: Option<Instant>) -> QpInfo {
        ActiveSetQp::solve(self, qp, deadline)
    }

    fn solution(&self) -> &QpSolution<NX, NZ> {
        ActiveSetQp::solution(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::{QpBound, QpRow};

    /// `shifted_size` counts the rows `WarmSet::Shift` starts from, for working sets given by
    /// `set_working_set` with rows at the first, the last and the other stages.
    #[test]
    fn shifted_size_is_the_shifted_start() {
        let n = 9;
        let (qp, _) = random_qp::<12, 4, 16>(n);
        let mut s = ActiveSetQp::<12, 4, 16>::new(n, ActiveSetSettings::default());
        let mut rnd = crate::uniform_for_tests(7);
        for _ in 0..20 {
            let marks: Vec<[bool; MAX_SIDES]> = (0..=n)
                .map(|_| std::array::from_fn(|_| rnd() < 0.3))
                .collect();
            s.set_working_set(|k, out| *out = marks[k]);
            assert_eq!(s.in_ws, marks);
            s.warm = WarmSet::Shift;
            s.choose_start(&qp);
            let started = s.start.iter().flatten().filter(|&&b| b).count();
            assert_eq!(s.shifted_size(), started);
            // the first stage's rows are dropped, the last stage's counted twice
            let count = |k: usize| marks[k].iter().filter(|&&b| b).count();
            let expect: usize = (1..n).map(count).sum::<usize>() + count(n - 1) + count(n);
            assert_eq!(started, expect);
        }
    }

    /// The batched responses are the single passes' bit for bit, for rows at every stage
    /// (the last included), of bounds and of general rows, in full and partial chunks.
    #[test]
    fn batched_responses_are_the_single_passes_exactly() {
        responses_match::<12, 4, 16>();
        responses_match::<3, 2, 5>();
    }

    /// A random QP of horizon `n` whose stages each have two bounds and a general row, and its
    /// sides, stage by stage.
    fn random_qp<const NX: usize, const NU: usize, const NZ: usize>(
        n: usize,
    ) -> (OcpQp<NX, NU, NZ>, Vec<(usize, usize)>) {
        let mut rnd = crate::uniform_for_tests(0x2545_f491_4f6c_dd1d);
        let mut qp = crate::random_ocp_for_tests::<NX, NU, NZ>(n, true, &mut rnd);
        for st in qp.stages.iter_mut() {
            assert!(st.push_bound(QpBound::new(NX, 1.0, -1.0, 1.0, false)));
            assert!(st.push_bound(QpBound::new(1, 2.0, -0.5, 0.5, true)));
            let (i1, i2) = (0, NZ - 1);
            assert!(st.push_row(QpRow::upper(&[(i1, 1.0), (i2, rnd())], 0.5, false)));
        }
        let mut rows = Vec::new();
        for k in 0..=n {
            for (i, _) in qp.stages[k].sides() {
                rows.push((k, i));
            }
        }
        (qp, rows)
    }

    fn responses_match<const NX: usize, const NU: usize, const NZ: usize>() {
        let n = 20;
        let (qp, rows) = random_qp::<NX, NU, NZ>(n);
        let mut s = ActiveSetQp::<NX, NU, NZ>::new(n, ActiveSetSettings::default());
        s.tr.refresh(&qp.a, &qp.bm);
        assert!(s.factor(&qp));
        let w = n + 1;
        // 8, 8, ..., then a partial chunk
        let rows = &rows[..rows.len().min(5 * CHUNK + 3)];
        for chunk in rows.chunks(CHUNK) {
            let slots: Vec<usize> = (0..chunk.len()).collect();
            assert!(s.responses(&qp, chunk, &slots));
            // (no working set: the forward half runs to the chunk's last stage)
            let upto = chunk.iter().map(|&(k, _)| k).max().unwrap();
            for (&(k, i), &slot) in chunk.iter().zip(&slots) {
                let single = slot + CHUNK;
                assert!(s.vector_pass(&qp, Some((k, i)), single));
                for st in 0..=upto {
                    let (x, y) = (s.dz[slot * w + st], s.dz[single * w + st]);
                    for (u, v) in x.iter().zip(y.iter()) {
                        assert_eq!(u.to_bits(), v.to_bits(), "row ({k}, {i}), stage {st}");
                    }
                }
            }
        }
    }

    /// Rows entering in batches build the working set one at a time would: the same rows
    /// kept and dropped as dependent, the factor of `M` and the multipliers' right-hand sides
    /// bit for bit. Both ends of every bound and row are offered, so that the opposite end of a
    /// row already in is dependent, and the rows outnumber the reduced space's dimension.
    #[test]
    fn batched_appends_are_the_single_appends_exactly() {
        appends_match::<12, 4, 16>();
        appends_match::<3, 2, 5>();
    }

    fn appends_match<const NX: usize, const NU: usize, const NZ: usize>() {
        let n = 12;
        let (qp, rows) = random_qp::<NX, NU, NZ>(n);
        let solver = || {
            let mut s = ActiveSetQp::<NX, NU, NZ>::new(n, ActiveSetSettings::default());
            s.tr.refresh(&qp.a, &qp.bm);
            assert!(s.factor(&qp));
            assert!(s.vector_pass(&qp, None, 0));
            s.free.extend((0..s.cap).rev());
            s
        };
        let (mut one, mut batched) = (solver(), solver());
        for &(k, i) in &rows {
            assert!(one.try_append(&qp, k, i).is_ok());
        }
        for chunk in rows.chunks(CHUNK) {
            assert!(batched.append_batch(&qp, chunk).is_ok());
        }
        assert!(
            one.ws.len() > n && one.ws.len() < rows.len(),
            "{}",
            one.ws.len()
        );
        assert_eq!(one.ws, batched.ws);
        let (q, cap) = (one.ws.len(), one.cap);
        for r in 0..q {
            for c in 0..=r {
                let (x, y) = (one.chol[r * cap + c], batched.chol[r * cap + c]);
                assert_eq!(x.to_bits(), y.to_bits(), "factor entry ({r}, {c})");
            }
            assert_eq!(one.c0[r].to_bits(), batched.c0[r].to_bits(), "c0[{r}]");
        }
    }
}
