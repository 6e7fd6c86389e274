//! A primal-dual interior-point solver for the OCP-structured QPs of [`crate::qp`], with
//! Riccati-recursion Newton steps.
//!
//! Hand-written because no Rust crate solves stage-wise QPs: a generic sparse solver (Clarabel,
//! kept as the test oracle) needs milliseconds for this size, where the Riccati recursion costs
//! `O(N (nx^3 + nu^3))` per Newton step on fixed-size blocks. The method follows HPIPM's IPM:
//!
//! ```text
//! minimise    sum_{k=0}^{N} 1/2 z_k' H_k z_k + g_k' z_k  +  sum_{soft i} rho1 xi_i + rho2/2 xi_i^2
//! subject to  x_0 = x0 (fixed),   x_{k+1} = A x_k + B u_k + b_k        (k = 0..N-1)
//!             c_i' z_k <= ub_i    (hard rows)
//!             c_i' z_k <= ub_i + xi_i,  xi_i >= 0   (soft rows)
//! ```
//!
//! with `z_k = [x_k; u_k]` (`u_N` is not a variable: stage `N` may weigh and constrain only `x_N`).
//! Each row is sparse (at most [`crate::qp::MAX_ROW_NNZ`] entries). Per row the slack `t`, the multiplier
//! `lambda`, and for soft rows `xi` and its multiplier `nu` are eliminated from the Newton system,
//! which leaves a diagonal weight `w_i = 1 / (1/(rho2 + nu/xi) + t/lambda)` (`lambda/t` for hard
//! rows) on `c_i c_i'`; the resulting equality-constrained QP is solved by a Riccati recursion.
//! Mehrotra's predictor-corrector uses one factorisation for both solves.
//!
//! All memory is allocated in [`RiccatiIpm::new`]; [`RiccatiIpm::solve`] allocates nothing.

use std::time::Instant;

use nalgebra::{SMatrix, SVector};

use crate::qp::cpu;
use crate::qp::riccati::{self, Transitions};
use crate::qp::{
    OcpQp, QpInfo, QpResiduals, QpSolution, QpSolver, QpStage, QpStatus, VecZ, MAX_CONS, MAX_SIDES,
};

use crate::qp::riccati::{MatX, MatZ, VecU, VecX};

/// The level of the linear residuals below which they are recomputed from the iterate rather
/// than carried by the step (or the acceptable level of a tighter tolerance): the steps' own
/// rounding error near it (docs/decisions.md D12, D43).
const CARRY_FLOOR: f64 = 1e-7;

/// The least slack of a soft side's violation in the cold start (D52).
const COLD_XI_MIN: f64 = 1e-8;

/// Settings of the interior-point method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IpmSettings {
    /// Most iterations.
    pub max_iterations: u32,
    /// Tolerance on the infinity norms of the equality and inequality residuals, and of the
    /// stationarity residual relative to `1 + |g|_inf`.
    pub tol_residual: f64,
    /// Tolerance on the mean complementarity `mu`.
    pub tol_mu: f64,
    /// Fraction of the distance to the boundary a step may go.
    pub fraction_to_boundary: f64,
    /// A multiplier above this marks the problem infeasible.
    pub infeasible_multiplier: f64,
    /// Below this mean complementarity each step gets one round of iterative refinement of the
    /// stationarity equations: the barrier weights `lambda / t` then reach 1e10 and more and the
    /// Riccati factors lose that many digits (docs/decisions.md D10).
    pub refine_below_mu: f64,
    /// The complementarity of the cold start: every slack at least this, every product of a
    /// slack and its multiplier equal to it (docs/decisions.md D52; a value that is not positive
    /// and finite is taken as the default's).
    pub cold_mu: f64,
    /// Whether a solve computes [`QpInfo::objective`] (a pass over every stage's Hessian); where
    /// not, it stays NaN (the NMPC reads a QP's step, not its objective).
    pub objective: bool,
}

impl Default for IpmSettings {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            tol_residual: 1e-9,
            tol_mu: 1e-10,
            fraction_to_boundary: 0.995,
            infeasible_multiplier: 1e9,
            refine_below_mu: 1e-8,
            cold_mu: 3e-3,
            objective: true,
        }
    }
}

/// One stage's iterate and Newton system. The row arrays hold the stage's present sides
/// (the finite ends of its constraints) packed, `0..n_sides`, the hard sides first
/// (`0..n_hard`), then the soft ones, each kind in the QP's order: side `i` is side `slot[i]` of
/// the QP, of constraint `con[i]`. A loop over one kind has no branch per side and runs over
/// four sides at a time (docs/decisions.md D51); the soft-only arrays (`xi`, `nu`, their steps,
/// residuals and weights, `r1`, `r2`) are read only for `n_hard..n_sides`.
#[derive(Clone, Debug)]
struct StageWork<const NX: usize, const NU: usize, const NZ: usize> {
    /// Constraints of the stage's QP.
    n_cons: usize,
    n_sides: usize,
    n_hard: usize,
    /// Per side: its index in the QP, its constraint, sign, right-hand side (copied from the QP
    /// at the start of a solve).
    slot: [u8; MAX_SIDES],
    con: [u8; MAX_SIDES],
    sgn: [f64; MAX_SIDES],
    ub: [f64; MAX_SIDES],
    /// Per soft side: its slack's penalties `rho1 w_j`, `rho2 w_j`.
    r1: [f64; MAX_SIDES],
    r2: [f64; MAX_SIDES],
    /// Per constraint (scratch): `c_j' v` of the vector at hand, and sums over its sides.
    cv: [f64; MAX_CONS],
    cw: [f64; MAX_CONS],
    cg: [f64; MAX_CONS],
    z: VecZ<NZ>,
    dz: VecZ<NZ>,
    pi: VecX<NX>,
    dpi: VecX<NX>,
    lam: [f64; MAX_SIDES],
    t: [f64; MAX_SIDES],
    xi: [f64; MAX_SIDES],
    nu: [f64; MAX_SIDES],
    dlam: [f64; MAX_SIDES],
    dt: [f64; MAX_SIDES],
    dxi: [f64; MAX_SIDES],
    dnu: [f64; MAX_SIDES],
    /// The step before refinement (see [`RiccatiIpm::refine`]).
    saved: StepCopy<NX, NU, NZ>,
    w: [f64; MAX_SIDES],
    rhat: [f64; MAX_SIDES],
    /// `1 / (rho2 + nu/xi)` for soft rows, 0 for hard.
    inv_dxi: [f64; MAX_SIDES],
    inv_lam: [f64; MAX_SIDES],
    inv_xi: [f64; MAX_SIDES],
    rp: [f64; MAX_SIDES],
    rxi: [f64; MAX_SIDES],
    rt: [f64; MAX_SIDES],
    rnu: [f64; MAX_SIDES],
    rz: VecZ<NZ>,
    rdyn: VecX<NX>,
    /// `P_{k+1} rdyn` of the last factorisation (see [`Self::vectors_from`]).
    pb: VecX<NX>,
    gmod: VecZ<NZ>,
    hmod: MatZ<NZ>,
    f: riccati::StageFactor<NX, NU>,
    pvec: VecX<NX>,
    kff: VecU<NU>,
}

impl<const NX: usize, const NU: usize, const NZ: usize> StageWork<NX, NU, NZ> {
    fn new() -> Self {
        let z = [0.0; MAX_SIDES];
        Self {
            n_cons: 0,
            n_sides: 0,
            n_hard: 0,
            slot: [0; MAX_SIDES],
            con: [0; MAX_SIDES],
            sgn: z,
            ub: z,
            r1: z,
            r2: z,
            cv: [0.0; MAX_CONS],
            cw: [0.0; MAX_CONS],
            cg: [0.0; MAX_CONS],
            z: VecZ::<NZ>::zeros(),
            dz: VecZ::<NZ>::zeros(),
            pi: VecX::<NX>::zeros(),
            dpi: VecX::<NX>::zeros(),
            lam: z,
            t: z,
            xi: z,
            nu: z,
            dlam: z,
            dt: z,
            dxi: z,
            dnu: z,
            saved: StepCopy::new(),
            w: z,
            rhat: z,
            inv_dxi: z,
            inv_lam: z,
            inv_xi: z,
            rp: z,
            rxi: z,
            rt: z,
            rnu: z,
            rz: VecZ::<NZ>::zeros(),
            rdyn: VecX::<NX>::zeros(),
            pb: VecX::<NX>::zeros(),
            gmod: VecZ::<NZ>::zeros(),
            hmod: MatZ::<NZ>::zeros(),
            f: riccati::StageFactor::new(),
            pvec: VecX::<NX>::zeros(),
            kff: VecU::<NU>::zeros(),
        }
    }
}

/// A copy of a Newton step.
#[derive(Clone, Debug)]
struct StepCopy<const NX: usize, const NU: usize, const NZ: usize> {
    dz: VecZ<NZ>,
    dpi: VecX<NX>,
    dlam: [f64; MAX_SIDES],
    dt: [f64; MAX_SIDES],
    dxi: [f64; MAX_SIDES],
    dnu: [f64; MAX_SIDES],
}

impl<const NX: usize, const NU: usize, const NZ: usize> StepCopy<NX, NU, NZ> {
    fn new() -> Self {
        let z = [0.0; MAX_SIDES];
        Self {
            dz: VecZ::<NZ>::zeros(),
            dpi: VecX::<NX>::zeros(),
            dlam: z,
            dt: z,
            dxi: z,
            dnu: z,
        }
    }
}

/// A copy of an iterate (primal, transition multipliers, row variables).
#[derive(Clone, Debug)]
struct Snapshot<const NX: usize, const NU: usize, const NZ: usize> {
    z: VecZ<NZ>,
    pi: VecX<NX>,
    lam: [f64; MAX_SIDES],
    t: [f64; MAX_SIDES],
    xi: [f64; MAX_SIDES],
    nu: [f64; MAX_SIDES],
}

impl<const NX: usize, const NU: usize, const NZ: usize> Snapshot<NX, NU, NZ> {
    fn new() -> Self {
        Self {
            z: VecZ::<NZ>::zeros(),
            pi: VecX::<NX>::zeros(),
            lam: [0.0; MAX_SIDES],
            t: [0.0; MAX_SIDES],
            xi: [0.0; MAX_SIDES],
            nu: [0.0; MAX_SIDES],
        }
    }
}

/// The complementarity right-hand side of a Newton step.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rhs {
    /// The affine step: `t lambda` (and `xi nu`).
    Predictor,
    /// The centred step: `t lambda - target`, plus the predictor's products `dt dlambda` when
    /// `second_order` (Mehrotra's corrector).
    Corrector { target: f64, second_order: bool },
}

/// The lanes of the side loops' reductions: four doubles, one AVX2 register (D51).
const LANES: usize = 4;

/// What the forward pass learns of a step on the way (saving two passes over the rows): the
/// longest step in (0, 1] that keeps every `t, lambda, xi, nu` above `1 - tau` of its value, and
/// the sum of the complementarity products along the step, `c0 + c1 alpha + c2 alpha^2`. Each
/// is reduced over [`LANES`] lanes (side `i` in lane `i % LANES`), so that the loops over the
/// sides run four at a time; the lanes are summed, and their minimum taken, at the end.
#[derive(Clone, Copy, Debug)]
struct StepScan {
    alpha: [f64; LANES],
    c0: [f64; LANES],
    c1: [f64; LANES],
    c2: [f64; LANES],
    m: usize,
}

impl StepScan {
    fn new() -> Self {
        Self {
            alpha: [1.0; LANES],
            c0: [0.0; LANES],
            c1: [0.0; LANES],
            c2: [0.0; LANES],
            m: 0,
        }
    }

    /// Adds the pairs `(t + alpha dt)(lambda + alpha dlambda)` (slices of one length).
    #[inline(always)]
    fn add(&mut self, tau: f64, t: &[f64], dt: &[f64], lam: &[f64], dlam: &[f64]) {
        step_limit(tau, t, dt, &mut self.alpha);
        step_limit(tau, lam, dlam, &mut self.alpha);
        let n = t.len().min(dt.len()).min(lam.len()).min(dlam.len());
        let full = n / LANES * LANES;
        for c in (0..full).step_by(LANES) {
            let (t, dt, lam, dlam) = (lanes(t, c), lanes(dt, c), lanes(lam, c), lanes(dlam, c));
            for l in 0..LANES {
                self.c0[l] += t[l] * lam[l];
                self.c1[l] += t[l] * dlam[l] + dt[l] * lam[l];
                self.c2[l] += dt[l] * dlam[l];
            }
        }
        let (t, dt, lam, dlam) = (&t[..n], &dt[..n], &lam[..n], &dlam[..n]);
        for i in full..n {
            let l = i - full;
            self.c0[l] += t[i] * lam[i];
            self.c1[l] += t[i] * dlam[i] + dt[i] * lam[i];
            self.c2[l] += dt[i] * dlam[i];
        }
        self.m += n;
    }

    /// The longest step.
    #[inline(always)]
    fn alpha(&self) -> f64 {
        lane_min(&self.alpha)
    }

    /// The mean complementarity after a step of length `alpha`.
    #[inline(always)]
    fn mu(&self, alpha: f64) -> f64 {
        if self.m > 0 {
            let (c0, c1, c2) = (lane_sum(&self.c0), lane_sum(&self.c1), lane_sum(&self.c2));
            (c0 + alpha * (c1 + alpha * c2)) / self.m as f64
        } else {
            0.0
        }
    }
}

/// Lowers each lane's `alpha` to the longest step keeping `v + alpha dv >= (1 - tau) v` of the
/// entries in that lane (side `i` in lane `i % LANES`). The full lanes without a branch (every
/// ratio formed, the ones of entries that do not decrease dropped); the at most three entries
/// after them one by one, dividing only where an entry shortens the step.
#[inline(always)]
fn step_limit(tau: f64, v: &[f64], dv: &[f64], alpha: &mut [f64; LANES]) {
    // a function rather than a closure, so that it inlines into the solver's copy for the CPU
    // at hand (crate::qp::cpu)
    #[inline(always)]
    fn limit(tau: f64, v: &[f64; LANES], dv: &[f64; LANES], alpha: &mut [f64; LANES]) {
        for l in 0..LANES {
            let q = -tau * v[l] / dv[l];
            let r = if dv[l] < 0.0 { q } else { 1.0 };
            alpha[l] = if r < alpha[l] { r } else { alpha[l] };
        }
    }
    let n = v.len().min(dv.len());
    let full = n / LANES * LANES;
    for c in (0..full).step_by(LANES) {
        limit(tau, lanes(v, c), lanes(dv, c), alpha);
    }
    let (v, dv) = (&v[..n], &dv[..n]);
    for i in full..n {
        if tau * v[i] + alpha[i - full] * dv[i] < 0.0 {
            alpha[i - full] = -tau * v[i] / dv[i];
        }
    }
}

/// `v[c..c + LANES]` as an array (`c + LANES <= v.len()`: the callers' full lanes, so the
/// conversion cannot fail).
#[inline(always)]
fn lanes(v: &[f64], c: usize) -> &[f64; LANES] {
    v[c..c + LANES].try_into().expect("a full chunk of lanes")
}

/// `sum a_i b_i` over [`LANES`] lanes.
#[inline(always)]
fn lane_dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let mut acc = [0.0f64; LANES];
    let full = n / LANES * LANES;
    for c in (0..full).step_by(LANES) {
        let (a, b) = (lanes(a, c), lanes(b, c));
        for l in 0..LANES {
            acc[l] += a[l] * b[l];
        }
    }
    let (a, b) = (&a[..n], &b[..n]);
    for i in full..n {
        acc[i - full] += a[i] * b[i];
    }
    lane_sum(&acc)
}

/// The largest of 0 and `f(v_i)` over [`LANES`] lanes: the value of the fold
/// `m.max(f(v_i))` from 0 (a NaN left out as there), where that fold is one chain of dependent
/// maxima.
#[inline(always)]
fn lane_max(v: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut acc = [0.0f64; LANES];
    let full = v.len() / LANES * LANES;
    for c in (0..full).step_by(LANES) {
        let x = lanes(v, c);
        for l in 0..LANES {
            let y = f(x[l]);
            if y > acc[l] {
                acc[l] = y;
            }
        }
    }
    for (i, &x) in v[full..].iter().enumerate() {
        let y = f(x);
        if y > acc[i] {
            acc[i] = y;
        }
    }
    acc.iter().fold(0.0f64, |m, &x| if x > m { x } else { m })
}

#[inline(always)]
fn lane_sum(v: &[f64; LANES]) -> f64 {
    (v[0] + v[1]) + (v[2] + v[3])
}

#[inline(always)]
fn lane_min(v: &[f64; LANES]) -> f64 {
    v.iter().fold(1.0f64, |m, &x| if x < m { x } else { m })
}

/// The interior-point solver and its workspace for one horizon.
#[derive(Clone, Debug)]
pub struct RiccatiIpm<
    const NX: usize = { mca_model::NX4 },
    const NU: usize = { mca_model::NU4 },
    const NZ: usize = { mca_model::NX4 + mca_model::NU4 },
> {
    /// Settings.
    pub settings: IpmSettings,
    work: Vec<StageWork<NX, NU, NZ>>,
    best: Vec<Snapshot<NX, NU, NZ>>,
    have_best: bool,
    tr: Transitions<NX, NU>,
    scratch: riccati::Scratch<NX, NU>,
    solution: QpSolution<NX, NZ>,
    /// Multipliers by slot and transition multipliers to start the next solve from, and how
    /// ([`Self::set_duals`], [`Self::set_duals_on_bounds`]).
    warm_lam: Vec<[f64; MAX_SIDES]>,
    warm_pi: Vec<VecX<NX>>,
    warm: Option<WarmStart>,
}

/// How the next solve reads the multipliers it was given.
#[derive(Clone, Copy, Debug, PartialEq)]
enum WarmStart {
    /// Every multiplier and slack from the given ones, kept at least this floor (D31).
    Floored(f64),
    /// The cold start, except that a side on or beyond its bound at the zero step starts from
    /// its given multiplier where that is larger, its slack then the cold complementarity over
    /// it (D80).
    OnBounds,
}

/// Which side vector [`StageWork::net`] sums.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Net {
    /// The multipliers.
    Lambda,
    /// Their step.
    Step,
}

/// Which stage vector [`StageWork::con_values`] reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Vector {
    /// The iterate `z`.
    Iterate,
    /// The step `dz`.
    Step,
}

impl<const NX: usize, const NU: usize, const NZ: usize> StageWork<NX, NU, NZ> {
    /// Packs the present sides of `st`, hard first, then soft (slack penalties `rho1`, `rho2`
    /// times each constraint's weight). Every side array is written before it is read in a
    /// solve (the iterate by [`RiccatiIpm::initialise`], the rest by the pass that uses it).
    #[inline(always)]
    fn load_sides(&mut self, st: &QpStage<NX, NU, NZ>, rho1: f64, rho2: f64) {
        self.n_cons = st.n_cons();
        let mut i = 0;
        for soft in [false, true] {
            if soft {
                self.n_hard = i;
            }
            st.for_each_side(|s, d| {
                if d.soft == soft {
                    self.slot[i] = s as u8;
                    self.con[i] = d.con as u8;
                    self.sgn[i] = d.sign;
                    self.ub[i] = d.ub;
                    self.r1[i] = rho1 * d.weight;
                    self.r2[i] = rho2 * d.weight;
                    i += 1;
                }
            });
        }
        self.n_sides = i;
    }

    /// The side ranges: all, and the soft ones.
    #[inline(always)]
    fn ranges(&self) -> (usize, usize) {
        let m = self.n_sides.min(MAX_SIDES);
        (m, self.n_hard.min(m))
    }

    /// The vector recursion through this stage from the next one's: `k_ff`, and `p_k` where
    /// `with_p` (not at stage 0, whose state is fixed). With `new_offset` the product
    /// `P_{k+1} b_k` of the dynamics residual is computed and kept, else the kept one is used:
    /// the corrector's system has the predictor's factors and dynamics residual, so the same
    /// product.
    #[inline(always)]
    fn vectors_from(
        &mut self,
        tr: &Transitions<NX, NU>,
        next: &Self,
        with_p: bool,
        new_offset: bool,
    ) {
        if new_offset {
            self.pb = riccati::mat_vec(&next.f.p, &self.rdyn);
        }
        let e = riccati::plus(self.pb, &next.pvec);
        let pvec = with_p.then_some(&mut self.pvec);
        riccati::backward_stage_from(tr, e, &self.gmod, &self.f, &mut self.kff, pvec);
    }

    /// The complementarity residuals `rt = t lambda (+ dt dlambda) - target` (and `rnu` of the
    /// soft sides' `xi nu`) and the condensed right-hand side `rhat` of every side.
    #[inline(always)]
    fn condensed_rhs<const SECOND_ORDER: bool>(&mut self, target: f64) {
        let (m, nh) = self.ranges();
        for i in 0..nh {
            let mut rt = self.t[i] * self.lam[i];
            if SECOND_ORDER {
                rt += self.dt[i] * self.dlam[i];
            }
            let rt = rt - target;
            self.rt[i] = rt;
            self.rhat[i] = self.rp[i] - rt * self.inv_lam[i];
        }
        for i in nh..m {
            let (mut rt, mut rn) = (self.t[i] * self.lam[i], self.xi[i] * self.nu[i]);
            if SECOND_ORDER {
                rt += self.dt[i] * self.dlam[i];
                rn += self.dxi[i] * self.dnu[i];
            }
            let (rt, rn) = (rt - target, rn - target);
            self.rt[i] = rt;
            self.rnu[i] = rn;
            self.rhat[i] = self.rp[i] - rt * self.inv_lam[i]
                + (self.rxi[i] + rn * self.inv_xi[i]) * self.inv_dxi[i];
        }
    }

    /// Per constraint, the sum over its sides of `sign v_i` (the net multiplier of a
    /// constraint's normal, for `v` the multipliers or their step), into `cg`.
    #[inline(always)]
    fn net(&mut self, which: Net) {
        let n = self.n_sides.min(MAX_SIDES);
        self.cg[..self.n_cons].fill(0.0);
        let v = match which {
            Net::Lambda => &self.lam,
            Net::Step => &self.dlam,
        };
        for ((&c, &sg), &v) in self.con[..n].iter().zip(&self.sgn[..n]).zip(&v[..n]) {
            self.cg[c as usize] += sg * v;
        }
    }

    /// `cv[j] = c_j' v` for every constraint, `v` the iterate or the step.
    #[inline(always)]
    fn con_values(&mut self, st: &QpStage<NX, NU, NZ>, which: Vector) {
        let v = match which {
            Vector::Iterate => &self.z,
            Vector::Step => &self.dz,
        };
        let nb = st.n_bounds;
        for (c, b) in self.cv.iter_mut().zip(&st.bounds[..nb]) {
            *c = b.coef * v[b.idx];
        }
        for (c, r) in self.cv[nb..].iter_mut().zip(&st.rows[..st.n_rows]) {
            *c = r.dot(v);
        }
    }
}

#[inline(always)]
fn inf_norm<const D: usize>(v: &SVector<f64, D>) -> f64 {
    lane_max(v.as_slice(), f64::abs)
}

impl<const NX: usize, const NU: usize, const NZ: usize> RiccatiIpm<NX, NU, NZ> {
    /// A solver for QPs of horizon `n` with transition matrices `a`, `b`, whose sparsity the
    /// Riccati recursion exploits (a QP with other matrices is re-analysed, see [`Self::solve`]).
    pub fn new(n: usize, a: &MatX<NX>, b: &SMatrix<f64, NX, NU>, settings: IpmSettings) -> Self {
        // the CPU's copy chosen here, at set-up: the first choice reads the environment, which
        // allocates, and a solve allocates nothing
        cpu::wide();
        Self {
            settings,
            work: (0..=n).map(|_| StageWork::new()).collect(),
            best: (0..=n).map(|_| Snapshot::new()).collect(),
            have_best: false,
            tr: Transitions::new(a, b),
            scratch: riccati::Scratch::new(),
            solution: QpSolution::zeros(n),
            warm_lam: vec![[0.0; MAX_SIDES]; n + 1],
            warm_pi: vec![VecX::<NX>::zeros(); n + 1],
            warm: None,
        }
    }

    /// Starts the next solve (only the next) from these multipliers (by the QP's slot) and
    /// transition multipliers, each multiplier and slack kept at least `floor` (a point on the
    /// boundary cannot move). An entry that is not finite, and every entry of a stage beyond the
    /// given slices, starts from a row multiplier of 1 and a transition multiplier of 0.
    pub fn set_duals(&mut self, lam: &[[f64; MAX_SIDES]], pi: &[VecX<NX>], floor: f64) {
        for (k, w) in self.warm_lam.iter_mut().enumerate() {
            *w = lam.get(k).copied().unwrap_or([f64::NAN; MAX_SIDES]);
        }
        for (k, w) in self.warm_pi.iter_mut().enumerate() {
            *w = pi.get(k).copied().unwrap_or(VecX::<NX>::repeat(f64::NAN));
        }
        self.warm = (floor > 0.0 && floor.is_finite()).then_some(WarmStart::Floored(floor));
    }

    /// Starts the next solve (only the next) from its cold start (D52) but for the sides on or
    /// beyond their bound at the zero step, where the cold start guesses a multiplier of 1: such
    /// a side starts from its given multiplier (by the QP's slot) where that is larger, capped
    /// as [`Self::set_duals`] caps it (a soft side's at half its penalty, so that its slack's
    /// bound multiplier stays positive), and its slack from the cold start's complementarity
    /// over it, so that the start stays central. The transition multipliers start from `pi`.
    /// A real-time iteration's shifted solution keeps most of its active sides, and their
    /// multipliers' scale, which the cold start's 1 does not know: where it is far off, the
    /// first steps are short and the QP creeps (D80). Entries as in [`Self::set_duals`].
    pub fn set_duals_on_bounds(&mut self, lam: &[[f64; MAX_SIDES]], pi: &[VecX<NX>]) {
        self.set_duals(lam, pi, 0.0);
        self.warm = Some(WarmStart::OnBounds);
    }

    /// Horizon this workspace was made for.
    pub fn horizon(&self) -> usize {
        self.work.len() - 1
    }

    /// Sets the primal starting point of every stage (`x_0` is taken from the QP).
    pub fn set_primal(&mut self, k: usize, z: &VecZ<NZ>) {
        if let Some(w) = self.work.get_mut(k) {
            w.z = *z;
        }
    }

    /// Solves `qp` from the primal point set by [`Self::set_primal`] (or zero); `deadline` stops
    /// it early with [`QpStatus::Deadline`]. Allocates nothing (unless `qp`'s transition matrices
    /// differ from the ones given at set-up, which re-analyses their sparsity once).
    pub fn solve(&mut self, qp: &OcpQp<NX, NU, NZ>, deadline: Option<Instant>) -> QpInfo {
        let info = self.iterate(qp, deadline);
        for (k, w) in self.work.iter().enumerate() {
            self.solution.z[k] = w.z;
            self.solution.pi[k] = w.pi;
            let lam = &mut self.solution.lambda[k];
            lam.fill(0.0);
            for i in 0..w.n_sides {
                lam[w.slot[i] as usize] = w.lam[i];
            }
        }
        info
    }

    /// Marks in `out` (by side slot) the sides of stage `k` active at the last solve's iterate:
    /// those whose multiplier is above their slack (on the central path `lambda t = mu`, an
    /// active side's multiplier tends to its optimal value and its slack to zero, an inactive
    /// side's the other way); the rest false.
    pub fn active_sides(&self, k: usize, out: &mut [bool; MAX_SIDES]) {
        out.fill(false);
        if let Some(w) = self.work.get(k) {
            for i in 0..w.n_sides.min(MAX_SIDES) {
                if w.lam[i] > w.t[i] {
                    out[w.slot[i] as usize] = true;
                }
            }
        }
    }

    cpu::dispatch! {
        /// One solve's iterations, in the copy the CPU runs ([`cpu`]).
        fn iterate / iterate_wide / iterate_body
            (&mut self, qp: &OcpQp<NX, NU, NZ>, deadline: Option<Instant>) -> QpInfo
    }

    #[inline(always)]
    fn iterate_body(&mut self, qp: &OcpQp<NX, NU, NZ>, deadline: Option<Instant>) -> QpInfo {
        let n = self.horizon();
        let mut report = QpInfo::failed();
        // a stage with more rows than its arrays hold is malformed (the fields are public)
        if qp.horizon() != n || qp.stages.iter().any(|st| st.n_cons() > MAX_CONS) {
            return report;
        }
        self.tr.refresh(&qp.a, &qp.bm);
        self.initialise(qp);
        let s = self.settings;
        // stationarity is tested relative to the gradient's size
        let gscale = 1.0
            + qp.stages
                .iter()
                .fold(0.0f64, |m, st| m.max(inf_norm(&st.g)));
        // The best iterate at the acceptable level (every residual within 100 times its
        // tolerance) is kept: near the end the Newton systems lose accuracy (weights lambda/t of
        // 1e15), and a later iterate can be worse or the factorisation can fail.
        self.have_best = false;
        let mut best_score = f64::INFINITY;
        let mut it = 0;
        // After a step of length alpha every linear residual (stationarity, dynamics, rows,
        // soft-slack) is (1 - alpha) times the last one, since the Newton step solves those
        // equations exactly; only the complementarity changes otherwise. So the residuals are
        // carried by the step (`carried`: their norms, the arrays scaled in `take_step`) while
        // they are above their acceptable level, and recomputed from the iterate before a
        // decision to stop, near that level, and after a refined step (whose solve overwrites
        // the arrays). docs/decisions.md D12.
        let mut carried: Option<(f64, f64, f64, f64, f64)> = None;
        let status = loop {
            let was_carried = carried.is_some();
            let (rs, re, ri, mu, lam_max) = match carried.take() {
                Some(c) => c,
                None => self.residuals(qp),
            };
            report.residuals = QpResiduals {
                stationarity: rs,
                equality: re,
                inequality: ri,
                complementarity: mu,
            };
            report.iterations = it;
            if !(rs.is_finite() && re.is_finite() && ri.is_finite() && mu.is_finite()) {
                break QpStatus::NonFinite;
            }
            let score = (rs / (gscale * s.tol_residual))
                .max(re / s.tol_residual)
                .max(ri / s.tol_residual)
                .max(mu / s.tol_mu);
            let converged = mu <= s.tol_mu && score <= 100.0;
            // infeasible: the multipliers diverge while the primal residuals stay beyond their
            // acceptable level (a random QP infeasible by 1e-5 kept them near 1e-5, its
            // complementarity at 1e67 after the iteration cap)
            let primal = re.max(ri);
            let last_infeasible =
                lam_max > s.infeasible_multiplier.sqrt() && primal > 100.0 * s.tol_residual;
            let infeasible = lam_max > s.infeasible_multiplier && primal > 100.0 * s.tol_residual;
            let stop = converged
                || infeasible
                || it == s.max_iterations
                || deadline.is_some_and(|d| Instant::now() >= d);
            if stop && was_carried {
                // decide on the residuals of the iterate itself
                continue;
            }
            // converged: complementarity at its tolerance, the residuals acceptable
            if converged {
                self.have_best = false;
                break QpStatus::Solved;
            }
            if score <= 100.0 && score < best_score {
                best_score = score;
                self.save_best();
            }
            if infeasible {
                break QpStatus::Infeasible;
            }
            if it == s.max_iterations {
                break if last_infeasible {
                    QpStatus::Infeasible
                } else {
                    QpStatus::MaxIterations
                };
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                break QpStatus::Deadline;
            }
            // a factorisation that fails while the multipliers diverge over violated rows is
            // the divergence's end (the weights `lambda / t` beyond what the factor holds): the
            // same evidence as at the cap (a random QP of 3 states, Clarabel infeasible: the
            // multipliers at 1.3e8 after 15 iterations, then the factor failed)
            let failed = if last_infeasible {
                QpStatus::Infeasible
            } else {
                QpStatus::NonFinite
            };
            // predictor
            let Some(affine) = self.factor_and_solve(qp, Rhs::Predictor, 1.0) else {
                break failed;
            };
            let mu_aff = affine.mu(affine.alpha());
            let sigma = (mu_aff / mu).powi(3).clamp(0.0, 1.0);
            // corrector; the centring target is kept above a tenth of the tolerance so that the
            // complementarity products are not driven into rounding
            let target = (sigma * mu).max(0.1 * s.tol_mu);
            // Mehrotra's second-order term, except after a short predictor (below 0.1) at a
            // primal-feasible iterate: there it is a poor guess, and on one random QP (1 in
            // about 2000) it made `mu` cycle between 2e-4 and 4e-4 until the cap (17 iterations
            // without it). Kept while the rows are violated: on infeasible QPs it drives the
            // multipliers to the divergence that reports them, where pure centring creeps.
            let rhs = Rhs::Corrector {
                target,
                second_order: affine.alpha() >= 0.1 || re.max(ri) > s.tol_residual.sqrt(),
            };
            let Some(step) = self.factor_and_solve(qp, rhs, s.fraction_to_boundary) else {
                break failed;
            };
            let refined = mu < s.refine_below_mu;
            if refined && !self.refine(qp) {
                break failed;
            }
            let alpha = if refined {
                self.max_step(s.fraction_to_boundary)
            } else {
                step.alpha()
            };
            // carried only while every residual stays above its acceptable level, and above
            // 1e-7 (the acceptable level of the 1e-9 that `sqp` solves to): near that the
            // rounding the scaling leaves out matters (one random QP failed without this),
            // while a looser tolerance (rti's, D42) is decided on recomputed residuals anyway
            let c = 1.0 - alpha;
            let (rs, re, ri) = (c * rs, c * re, c * ri);
            let carry_above = (100.0 * s.tol_residual).min(CARRY_FLOOR);
            let carry = !refined && (rs / gscale).min(re).min(ri) > carry_above;
            let (mu, lam_max) = self.take_step(alpha, carry);
            if carry {
                carried = Some((rs, re, ri, mu, lam_max));
            }
            it += 1;
        };
        report.status = status;
        if status != QpStatus::Solved && status != QpStatus::Infeasible && self.have_best {
            self.restore_best();
            let (rs, re, ri, mu, _) = self.residuals(qp);
            report.residuals = QpResiduals {
                stationarity: rs,
                equality: re,
                inequality: ri,
                complementarity: mu,
            };
            report.status = QpStatus::AlmostSolved;
        }
        if s.objective
            && matches!(
                report.status,
                QpStatus::Solved
                    | QpStatus::AlmostSolved
                    | QpStatus::MaxIterations
                    | QpStatus::Deadline
            )
        {
            report.objective = self.objective(qp);
        }
        report
    }

    #[inline(always)]
    fn save_best(&mut self) {
        for (w, b) in self.work.iter().zip(self.best.iter_mut()) {
            b.z = w.z;
            b.pi = w.pi;
            let m = w.n_sides;
            b.lam[..m].copy_from_slice(&w.lam[..m]);
            b.t[..m].copy_from_slice(&w.t[..m]);
            b.xi[..m].copy_from_slice(&w.xi[..m]);
            b.nu[..m].copy_from_slice(&w.nu[..m]);
        }
        self.have_best = true;
    }

    #[inline(always)]
    fn restore_best(&mut self) {
        for (w, b) in self.work.iter_mut().zip(self.best.iter()) {
            w.z = b.z;
            w.pi = b.pi;
            let m = w.n_sides;
            w.lam[..m].copy_from_slice(&b.lam[..m]);
            w.t[..m].copy_from_slice(&b.t[..m]);
            w.xi[..m].copy_from_slice(&b.xi[..m]);
            w.nu[..m].copy_from_slice(&b.nu[..m]);
        }
    }

    #[inline(always)]
    fn initialise(&mut self, qp: &OcpQp<NX, NU, NZ>) {
        let n = self.horizon();
        // the cap of the given multipliers and slacks (with the floor of a floored start)
        let start = self.warm.take();
        let cap = |floor: f64| self.settings.infeasible_multiplier.sqrt().max(floor);
        let warm = match start {
            Some(WarmStart::Floored(d)) => Some((d, cap(d))),
            _ => None,
        };
        let on_bounds = (start == Some(WarmStart::OnBounds)).then(|| cap(0.0));
        let mu0 = match self.settings.cold_mu {
            m if m > 0.0 && m.is_finite() => m,
            _ => IpmSettings::default().cold_mu,
        };
        for k in 0..=n {
            let st = &qp.stages[k];
            let w = &mut self.work[k];
            if k == 0 {
                w.z.fixed_rows_mut::<NX>(0).copy_from(&qp.x0);
            }
            if k == n {
                w.z.fixed_rows_mut::<NU>(NX).fill(0.0);
            }
            w.pi.fill(0.0);
            w.load_sides(st, qp.rho_l1, qp.rho_l2);
            if start.is_some() {
                w.pi = self.warm_pi[k].map(|v| if v.is_finite() { v } else { 0.0 });
            }
            let (m, nh) = w.ranges();
            for i in 0..m {
                let v = w.sgn[i] * st.con_dot(w.con[i] as usize, &w.z) - w.ub[i];
                match warm {
                    Some((floor, cap)) => {
                        // Warm (D31): the given multipliers, not trusted: an entry not finite
                        // starts at 1, each multiplier and slack kept at least the floor and
                        // below the level that reads as divergence (an infeasible QP); a soft
                        // side's slack `floor` above its violation and its bound multiplier
                        // `nu` at the value that makes `rho1 + rho2 xi - lambda - nu` vanish
                        // (D9).
                        let given = self.warm_lam[k][w.slot[i] as usize];
                        w.lam[i] = if given.is_finite() {
                            given.max(floor).min(cap)
                        } else {
                            1.0
                        };
                        if i >= nh {
                            w.xi[i] = v.max(0.0) + floor;
                            w.t[i] = w.xi[i] - v;
                            w.nu[i] = (w.r1[i] + w.r2[i] * w.xi[i] - w.lam[i]).max(floor).min(cap);
                        } else {
                            w.t[i] = (-v).max(floor);
                        }
                    }
                    None => {
                        // Cold (D52): central, every product `t lambda` and `xi nu` at `mu0`.
                        // A side's slack is its distance from the bound, at least `mu0`, and
                        // its multiplier `mu0 / t` (1 on the bound, small far from it); a soft
                        // side's `xi` is its violation plus `mu0 / rho1`, so that `nu`, which
                        // makes `rho1 + rho2 xi - lambda - nu` vanish (D9), keeps `xi nu`
                        // near `mu0`.
                        // With `on_bounds` (D80), a side whose slack is at the floor `mu0`
                        // (on or beyond its bound) takes its given multiplier where larger,
                        // and the slack that keeps their product at `mu0`.
                        let slot = w.slot[i] as usize;
                        let larger = |lam: f64, top: f64| {
                            let cap = on_bounds?;
                            let given = self.warm_lam[k][slot];
                            (given.is_finite() && given > lam)
                                .then(|| given.min(cap).min(top))
                                .filter(|&l| l > lam)
                        };
                        if i >= nh {
                            let r1 = w.r1[i];
                            let xi = v.max(0.0) + (mu0 / r1.max(1.0)).max(COLD_XI_MIN);
                            let mut t = (xi - v).max(mu0);
                            let mut lam = mu0 / t;
                            if xi - v <= mu0 {
                                if let Some(l) = larger(lam, 0.5 * (r1 + w.r2[i] * xi)) {
                                    lam = l;
                                    t = mu0 / l;
                                }
                            }
                            w.xi[i] = xi;
                            w.t[i] = t;
                            w.lam[i] = lam;
                            w.nu[i] = (r1 + w.r2[i] * xi - lam).max(mu0 / xi);
                        } else {
                            let mut t = (-v).max(mu0);
                            let mut lam = mu0 / t;
                            if -v <= mu0 {
                                if let Some(l) = larger(lam, f64::INFINITY) {
                                    lam = l;
                                    t = mu0 / l;
                                }
                            }
                            w.t[i] = t;
                            w.lam[i] = lam;
                        }
                    }
                }
            }
        }
    }

    /// Residuals; returns (stationarity, equality, inequality, mu, max multiplier).
    #[inline(always)]
    fn residuals(&mut self, qp: &OcpQp<NX, NU, NZ>) -> (f64, f64, f64, f64, f64) {
        let n = self.horizon();
        let (mut rs, mut re, mut ri) = (0.0f64, 0.0f64, 0.0f64);
        let mut comp = 0.0;
        let mut m = 0usize;
        let mut lam_max = 0.0f64;
        for k in 0..=n {
            let st = &qp.stages[k];
            // split borrow: the next stage's pi
            let pi_next = if k < n {
                self.work[k + 1].pi
            } else {
                VecX::<NX>::zeros()
            };
            let x_next = if k < n {
                riccati::part::<NX, NZ>(&self.work[k + 1].z, 0)
            } else {
                VecX::<NX>::zeros()
            };
            let w = &mut self.work[k];
            w.net(Net::Lambda);
            // at a zero iterate (the NMPC's QPs start from a zero step) `H z` is zero: not formed
            let z = w.z.iter().any(|&v| v != 0.0).then_some(&w.z);
            w.rz = crate::qp::stationarity(qp, &self.tr, k, &st.g, z, &w.cg, &w.pi, &pi_next);
            w.con_values(st, Vector::Iterate);
            let (ms, nh) = w.ranges();
            for i in 0..nh {
                w.rp[i] = w.sgn[i] * w.cv[w.con[i] as usize] - w.ub[i] + w.t[i];
            }
            for i in nh..ms {
                w.rp[i] = w.sgn[i] * w.cv[w.con[i] as usize] - w.ub[i] - w.xi[i] + w.t[i];
                w.rxi[i] = w.r1[i] + w.r2[i] * w.xi[i] - w.lam[i] - w.nu[i];
                ri = ri.max(w.rxi[i].abs() / (1.0 + w.r1[i]));
                comp += w.xi[i] * w.nu[i];
            }
            for i in 0..ms {
                comp += w.t[i] * w.lam[i];
            }
            ri = ri.max(lane_max(&w.rp[..ms], f64::abs));
            lam_max = lam_max.max(lane_max(&w.lam[..ms], |l| l));
            m += 2 * ms - nh;
            if k < n {
                // dynamics residual
                let x = riccati::part::<NX, NZ>(&w.z, 0);
                let u = riccati::part::<NU, NZ>(&w.z, NX);
                let mut rd = riccati::minus(st.b, &x_next);
                self.tr.a.mul_vec_add(&x, &mut rd);
                self.tr.b.mul_vec_add(&u, &mut rd);
                w.rdyn = rd;
                re = re.max(inf_norm(&rd));
            }
            rs = rs.max(inf_norm(&w.rz));
        }
        let mu = if m > 0 { comp / m as f64 } else { 0.0 };
        (rs, re, ri, mu, lam_max)
    }

    /// Builds the condensed stage systems for the right-hand side `rhs` (the predictor factors
    /// them, the corrector reuses the factors) and computes the step. Returns the forward pass's
    /// scan of the step with fraction to boundary `tau` (`None`: not finite, or the
    /// factorisation failed). One backward sweep condenses each stage, factors it and runs the
    /// vector recursion through it while its data are in cache, where three sweeps (condense,
    /// factor, vectors) read the horizon's workspace, larger than the core's cache, three times
    /// (docs/decisions.md D51); each stage's operations are the same, in the same order.
    #[inline(always)]
    fn factor_and_solve(&mut self, qp: &OcpQp<NX, NU, NZ>, rhs: Rhs, tau: f64) -> Option<StepScan> {
        let n = self.horizon();
        let factor = rhs == Rhs::Predictor;
        for k in (0..=n).rev() {
            self.condense(qp, k, rhs);
            let (head, tail) = self.work.split_at_mut(k + 1);
            let w = &mut head[k];
            match tail.first() {
                None => {
                    if factor {
                        w.f.p = w.hmod.fixed_view::<NX, NX>(0, 0).into_owned();
                    }
                    w.pvec = riccati::part::<NX, NZ>(&w.gmod, 0);
                }
                Some(next) => {
                    if factor
                        && !riccati::factor_stage(
                            &self.tr,
                            &w.hmod,
                            &next.f.p,
                            &mut self.scratch,
                            &mut w.f,
                            k > 0,
                        )
                    {
                        return None;
                    }
                    w.vectors_from(&self.tr, next, k > 0, factor);
                }
            }
        }
        // the predictor's transition multipliers are never read (the corrector's step is the
        // one taken, and refined)
        self.forward(qp, tau, rhs != Rhs::Predictor)
    }

    /// Stage `k`'s condensed system for `rhs`: with the predictor its Hessian `hmod` (the
    /// weights, which depend only on the iterate, computed with it and reused by the corrector
    /// and the forward pass), and for every right-hand side its gradient `gmod`.
    #[inline(always)]
    fn condense(&mut self, qp: &OcpQp<NX, NU, NZ>, k: usize, rhs: Rhs) {
        let factor = rhs == Rhs::Predictor;
        let st = &qp.stages[k];
        let w = &mut self.work[k];
        if factor {
            w.hmod = st.h;
        }
        w.gmod = w.rz;
        let (m, nh) = w.ranges();
        if factor {
            for i in 0..nh {
                w.inv_lam[i] = 1.0 / w.lam[i];
                w.w[i] = w.lam[i] / w.t[i];
            }
            for i in nh..m {
                // 1/(rho2 + nu/xi) = xi/d and 1/(xi/d + t/lam) = lam d/(xi lam + t d)
                // with d = rho2 xi + nu: independent divisions rather than a chain
                let (lam, xi, t) = (w.lam[i], w.xi[i], w.t[i]);
                let d = w.r2[i] * xi + w.nu[i];
                w.inv_lam[i] = 1.0 / lam;
                w.inv_xi[i] = 1.0 / xi;
                w.inv_dxi[i] = xi / d;
                w.w[i] = lam * d / (xi * lam + t * d);
            }
            // both ends of a constraint act on one normal: one diagonal term per bound,
            // one outer product per row, with the sum of its sides' weights
            w.cw[..w.n_cons].fill(0.0);
            for i in 0..m {
                w.cw[w.con[i] as usize] += w.w[i];
            }
            let nb = st.n_bounds;
            for (b, &cw) in st.bounds[..nb].iter().zip(&w.cw) {
                w.hmod[(b.idx, b.idx)] += cw * b.coef * b.coef;
            }
            for (r, &cw) in st.rows[..st.n_rows].iter().zip(&w.cw[nb..]) {
                r.add_outer(cw, &mut w.hmod);
            }
        }
        // the complementarity right-hand sides; the predictor's is the corrector's without
        // the second-order term at target 0 (`v - 0.0 == v`)
        match rhs {
            Rhs::Predictor => w.condensed_rhs::<false>(0.0),
            Rhs::Corrector {
                target,
                second_order: false,
            } => w.condensed_rhs::<false>(target),
            Rhs::Corrector {
                target,
                second_order: true,
            } => w.condensed_rhs::<true>(target),
        }
        w.cg[..w.n_cons].fill(0.0);
        for i in 0..m {
            w.cg[w.con[i] as usize] += w.sgn[i] * w.w[i] * w.rhat[i];
        }
        st.add_normals(&w.cg, &mut w.gmod);
    }

    /// One round of iterative refinement of the step just computed. The condensed system is
    /// exact in every equation but stationarity (the row, complementarity, slack and dynamics
    /// equations are solved for their variables in the forward pass), so the error is
    /// `e = H dz + sum r dlambda + [A' dpi+ - dpi; B' dpi+] + rz`; the correction solves the same
    /// system with `e` as its only right-hand side and is added to the step. Overwrites the
    /// residual arrays, so it must be the last solve before the step is taken.
    #[inline(always)]
    fn refine(&mut self, qp: &OcpQp<NX, NU, NZ>) -> bool {
        let n = self.horizon();
        for k in 0..=n {
            let dpi_next = if k < n {
                self.work[k + 1].dpi
            } else {
                VecX::<NX>::zeros()
            };
            let w = &mut self.work[k];
            // the stationarity residual of the step, with the residual `rz` as its gradient
            let e = {
                w.net(Net::Step);
                crate::qp::stationarity(
                    qp,
                    &self.tr,
                    k,
                    &w.rz,
                    Some(&w.dz),
                    &w.cg,
                    &w.dpi,
                    &dpi_next,
                )
            };
            let m = w.n_sides;
            w.saved.dz = w.dz;
            w.saved.dpi = w.dpi;
            w.saved.dlam[..m].copy_from_slice(&w.dlam[..m]);
            w.saved.dt[..m].copy_from_slice(&w.dt[..m]);
            w.saved.dxi[..m].copy_from_slice(&w.dxi[..m]);
            w.saved.dnu[..m].copy_from_slice(&w.dnu[..m]);
            w.gmod = e;
            w.rdyn.fill(0.0);
            w.rhat[..m].fill(0.0);
            w.rt[..m].fill(0.0);
            w.rxi[..m].fill(0.0);
            w.rnu[..m].fill(0.0);
        }
        self.backward_vectors();
        if self.forward(qp, 1.0, true).is_none() {
            return false;
        }
        for w in &mut self.work {
            w.dz = riccati::plus(w.dz, &w.saved.dz);
            w.dpi = riccati::plus(w.dpi, &w.saved.dpi);
            for i in 0..w.n_sides.min(MAX_SIDES) {
                w.dlam[i] += w.saved.dlam[i];
                w.dt[i] += w.saved.dt[i];
                w.dxi[i] += w.saved.dxi[i];
                w.dnu[i] += w.saved.dnu[i];
            }
        }
        true
    }

    /// Backward pass of the vectors for the current right-hand side.
    #[inline(always)]
    fn backward_vectors(&mut self) {
        let n = self.horizon();
        {
            let w = &mut self.work[n];
            w.pvec = riccati::part::<NX, NZ>(&w.gmod, 0);
        }
        for k in (0..n).rev() {
            let (head, tail) = self.work.split_at_mut(k + 1);
            head[k].vectors_from(&self.tr, &tail[0], k > 0, true);
        }
    }

    /// Forward pass: the primal step, the transition multipliers (where `multipliers`) and the
    /// row variables, and on the way the step's scan with fraction to boundary `tau` (`None`:
    /// not finite).
    #[inline(always)]
    fn forward(&mut self, qp: &OcpQp<NX, NU, NZ>, tau: f64, multipliers: bool) -> Option<StepScan> {
        let n = self.horizon();
        let mut dx = VecX::<NX>::zeros();
        let mut ok = true;
        let mut scan = StepScan::new();
        for k in 0..=n {
            let st = &qp.stages[k];
            let w = &mut self.work[k];
            if k > 0 && multipliers {
                w.dpi = riccati::plus(riccati::mat_vec(&w.f.p, &dx), &w.pvec);
            }
            let du = if k < n {
                riccati::plus(riccati::mat_vec(&w.f.k, &dx), &w.kff)
            } else {
                VecU::<NU>::zeros()
            };
            w.dz.fixed_rows_mut::<NX>(0).copy_from(&dx);
            w.dz.fixed_rows_mut::<NU>(NX).copy_from(&du);
            w.con_values(st, Vector::Step);
            let (m, nh) = w.ranges();
            for i in 0..m {
                w.dlam[i] = w.w[i] * (w.sgn[i] * w.cv[w.con[i] as usize] + w.rhat[i]);
            }
            for i in 0..m {
                w.dt[i] = -(w.rt[i] + w.t[i] * w.dlam[i]) * w.inv_lam[i];
            }
            for i in nh..m {
                let rxi_t = w.rxi[i] + w.rnu[i] * w.inv_xi[i];
                let dxi = (w.dlam[i] - rxi_t) * w.inv_dxi[i];
                w.dxi[i] = dxi;
                w.dnu[i] = -(w.rnu[i] + w.nu[i] * dxi) * w.inv_xi[i];
            }
            scan.add(tau, &w.t[..m], &w.dt[..m], &w.lam[..m], &w.dlam[..m]);
            scan.add(
                tau,
                &w.xi[nh..m],
                &w.dxi[nh..m],
                &w.nu[nh..m],
                &w.dnu[nh..m],
            );
            if k < n {
                let mut nx = w.rdyn;
                self.tr.a.mul_vec_add(&dx, &mut nx);
                self.tr.b.mul_vec_add(&du, &mut nx);
                dx = nx;
            }
            ok &= w.dz.iter().all(|v| v.is_finite());
        }
        ok.then_some(scan)
    }

    /// Largest step in (0, 1] keeping `t, lambda, xi, nu` above `(1 - tau)` of their values.
    #[inline(always)]
    fn max_step(&self, tau: f64) -> f64 {
        let mut alpha = [1.0f64; LANES];
        for w in &self.work {
            let (m, nh) = w.ranges();
            step_limit(tau, &w.t[..m], &w.dt[..m], &mut alpha);
            step_limit(tau, &w.lam[..m], &w.dlam[..m], &mut alpha);
            step_limit(tau, &w.xi[nh..m], &w.dxi[nh..m], &mut alpha);
            step_limit(tau, &w.nu[nh..m], &w.dnu[nh..m], &mut alpha);
        }
        lane_min(&alpha)
    }

    /// Takes the step of length `alpha`; with `carry`, scales the linear residual arrays by
    /// `1 - alpha` (see [`Self::solve`]). Returns the new mean complementarity and the largest
    /// multiplier.
    #[inline(always)]
    fn take_step(&mut self, alpha: f64, carry: bool) -> (f64, f64) {
        let n = self.horizon();
        let c = 1.0 - alpha;
        let mut comp = 0.0;
        let mut m = 0usize;
        let mut lam_max = 0.0f64;
        for (k, w) in self.work.iter_mut().enumerate() {
            if k > 0 {
                riccati::add_scaled(&mut w.z, &w.dz, alpha);
                riccati::add_scaled(&mut w.pi, &w.dpi, alpha);
            } else {
                let du = w.dz.fixed_rows::<NU>(NX) * alpha;
                let mut u = w.z.fixed_rows_mut::<NU>(NX);
                u += du;
            }
            if k == n {
                w.z.fixed_rows_mut::<NU>(NX).fill(0.0);
            }
            let (ms, nh) = w.ranges();
            for i in 0..ms {
                w.t[i] += alpha * w.dt[i];
                w.lam[i] += alpha * w.dlam[i];
            }
            for i in nh..ms {
                w.xi[i] += alpha * w.dxi[i];
                w.nu[i] += alpha * w.dnu[i];
            }
            comp += lane_dot(&w.t[..ms], &w.lam[..ms]) + lane_dot(&w.xi[nh..ms], &w.nu[nh..ms]);
            m += 2 * ms - nh;
            lam_max = lam_max.max(lane_max(&w.lam[..ms], |l| l));
            if carry {
                riccati::scale(&mut w.rz, c);
                riccati::scale(&mut w.rdyn, c);
                for v in &mut w.rp[..ms] {
                    *v *= c;
                }
                for v in &mut w.rxi[nh..ms] {
                    *v *= c;
                }
            }
        }
        let mu = if m > 0 { comp / m as f64 } else { 0.0 };
        (mu, lam_max)
    }

    /// Objective of the current iterate, slack penalties included.
    #[inline(always)]
    pub fn objective(&self, qp: &OcpQp<NX, NU, NZ>) -> f64 {
        let mut f = 0.0;
        for (k, w) in self.work.iter().enumerate() {
            let st = &qp.stages[k];
            f += 0.5 * w.z.dot(&riccati::mat_vec(&st.h, &w.z)) + st.g.dot(&w.z);
            let (m, nh) = w.ranges();
            for i in nh..m {
                f += w.r1[i] * w.xi[i] + 0.5 * w.r2[i] * w.xi[i] * w.xi[i];
            }
        }
        f
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize> RiccatiIpm<NX, NU, NZ> {
    /// The solution (or the last iterate) of the last solve.
    pub fn solution(&self) -> &QpSolution<NX, NZ> {
        &self.solution
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize> QpSolver<NX, NU, NZ>
    for RiccatiIpm<NX, NU, NZ>
{
    fn solve(&mut self, qp: &OcpQp<NX, NU, NZ>, deadline: Option<Instant>) -> QpInfo {
        RiccatiIpm::solve(self, qp, deadline)
    }

    fn solution(&self) -> &QpSolution<NX, NZ> {
        RiccatiIpm::solution(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::{QpBound, QpRow};

    /// The Riccati recursion solves the condensed Newton system: its residual, scaled by the
    /// system's size `n`, `eps` and the sizes of the data and the solution, stays of order one
    /// (a backward-stable solve); for the platform's dimensions and for others (the QP layer is
    /// generic over them).
    #[test]
    fn riccati_solves_the_newton_system() {
        newton_system_is_solved::<{ mca_model::NX4 }, { mca_model::NU4 }, { crate::qp::NZ }>();
        newton_system_is_solved::<{ mca_model::NX }, { mca_model::NU }, 24>();
        newton_system_is_solved::<3, 2, 5>();
        newton_system_is_solved::<7, 1, 8>();
    }

    /// The cold start is central (D52): every slack at least `mu0` and every product of a
    /// slack and its multiplier `mu0`, a soft side's `xi nu` at least `mu0` with its slack's
    /// stationarity met; hard sides packed before soft ones, each kind in the QP's order.
    #[test]
    fn the_cold_start_is_central() {
        let n = 20;
        let mut rnd = crate::uniform_for_tests(0x0dd_ba11_5eed);
        let mut qp = crate::random_ocp_for_tests::<
            { mca_model::NX4 },
            { mca_model::NU4 },
            { crate::qp::NZ },
        >(n, true, &mut rnd);
        let nx = mca_model::NX4;
        for st in qp.stages[..n].iter_mut() {
            // rows with an input each (the hard ones on inputs 1 and 3, which nothing else
            // bounds, so the QP stays feasible), ends on either side of zero: some violated at
            // the zero start
            for j in 0..6 {
                let ub = 2.0 * rnd() - 0.5;
                let row = QpRow::upper(&[(j, rnd()), (nx + j % 4, 1.0)], ub, j % 2 == 0);
                assert!(st.push_row(row));
            }
            assert!(st.push_bound(QpBound::new(nx, 1.0, -2.0, 2.0, false)));
            assert!(st.push_bound(QpBound::new(6, 1.0, -1.0, 0.5, true)));
        }
        let mu0 = 2e-3;
        let settings = IpmSettings {
            cold_mu: mu0,
            ..IpmSettings::default()
        };
        let mut ipm = RiccatiIpm::new(n, &qp.a, &qp.bm, settings);
        ipm.initialise(&qp);
        let (mut hard, mut soft) = (0, 0);
        for (k, w) in ipm.work.iter().enumerate() {
            let st = &qp.stages[k];
            let (m, nh) = w.ranges();
            let slots: Vec<usize> = st.sides().map(|(s, _)| s).collect();
            assert_eq!(m, slots.len(), "stage {k}: every present side packed");
            let (h, s): (Vec<usize>, Vec<usize>) =
                slots.iter().partition(|&&s| !st.side(s).unwrap().soft);
            let packed: Vec<usize> = w.slot[..m].iter().map(|&s| s as usize).collect();
            assert_eq!(
                packed,
                [h.clone(), s].concat(),
                "stage {k}: hard first, in order"
            );
            assert_eq!(nh, h.len());
            for i in 0..m {
                assert!(w.t[i] >= mu0 && w.lam[i] > 0.0, "stage {k} side {i}");
                let c = w.t[i] * w.lam[i];
                assert!(
                    (c - mu0).abs() <= 1e-14,
                    "stage {k} side {i}: t lambda {c:e}"
                );
                if i >= nh {
                    assert!(w.xi[i] > 0.0 && w.xi[i] * w.nu[i] >= mu0 * (1.0 - 1e-14));
                    let rxi = w.r1[i] + w.r2[i] * w.xi[i] - w.lam[i] - w.nu[i];
                    let floor = w.nu[i] == mu0 / w.xi[i];
                    assert!(floor || rxi.abs() <= 1e-12 * w.r1[i], "stage {k} side {i}");
                    soft += 1;
                } else {
                    hard += 1;
                }
            }
        }
        assert!(hard > 0 && soft > 0, "{hard} hard, {soft} soft sides");
        // and the solve from it ends at the same optimum as from a start at complementarity 1
        // (only the path differs)
        let mut one = RiccatiIpm::new(
            n,
            &qp.a,
            &qp.bm,
            IpmSettings {
                cold_mu: 1.0,
                ..settings
            },
        );
        let (a, b) = (ipm.solve(&qp, None), one.solve(&qp, None));
        assert_eq!((a.status, b.status), (QpStatus::Solved, QpStatus::Solved));
        let scale = 1.0 + b.objective.abs();
        assert!(
            (a.objective - b.objective).abs() <= 1e-7 * scale,
            "{a:?} {b:?}"
        );
    }

    fn newton_system_is_solved<const NX: usize, const NU: usize, const NZ: usize>() {
        let n = 30;
        let mut rnd = crate::uniform_for_tests(0x1234_5678_9abc_def1);
        let mut qp = crate::random_ocp_for_tests::<NX, NU, NZ>(n, false, &mut rnd);
        for st in qp.stages.iter_mut() {
            for v in st.g.iter_mut() {
                *v = rnd();
            }
            for v in st.b.iter_mut() {
                *v = rnd();
            }
            for j in 0..6 {
                let (i1, i2) = (j % NZ, (j + 3) % NZ);
                assert!(st.push_row(QpRow::upper(&[(i1, 1.0), (i2, rnd())], 0.5, j % 2 == 0)));
            }
        }
        let (a, b) = (qp.a, qp.bm);
        let mut ipm = RiccatiIpm::new(n, &a, &b, IpmSettings::default());
        ipm.initialise(&qp);
        let _ = ipm.residuals(&qp);
        assert!(ipm.factor_and_solve(&qp, Rhs::Predictor, 1.0).is_some());
        // the predictor leaves the transition multipliers out; the corrector without centring
        // or second-order term solves the same system on the predictor's factors, and computes
        // them
        let affine = Rhs::Corrector {
            target: 0.0,
            second_order: false,
        };
        assert!(ipm.factor_and_solve(&qp, affine, 1.0).is_some());

        let mut worst = 0.0f64;
        let mut scale = 0.0f64;
        for k in 0..=n {
            let w = &ipm.work[k];
            let mut r = w.hmod * w.dz + w.gmod;
            if k < n {
                let dpi1 = ipm.work[k + 1].dpi;
                let atp = a.transpose() * dpi1;
                let btp = b.transpose() * dpi1;
                for i in 0..NX {
                    r[i] += atp[i];
                }
                for i in 0..NU {
                    r[NX + i] += btp[i];
                }
                let dx = w.dz.fixed_rows::<NX>(0).into_owned();
                let du = w.dz.fixed_rows::<NU>(NX).into_owned();
                let next = ipm.work[k + 1].dz.fixed_rows::<NX>(0).into_owned();
                let rd = a * dx + b * du + w.rdyn - next;
                worst = worst.max(rd.amax());
            } else {
                r.fixed_rows_mut::<NU>(NX).fill(0.0);
            }
            if k > 0 {
                for i in 0..NX {
                    r[i] -= w.dpi[i];
                }
            } else {
                r.fixed_rows_mut::<NX>(0).fill(0.0);
            }
            worst = worst.max(r.amax());
            scale = scale
                .max(w.hmod.amax() * w.dz.amax())
                .max(w.gmod.amax())
                .max(w.dpi.amax() * (1.0 + a.amax()));
        }
        let dim = (n * (NX + NU)) as f64;
        let ratio = worst / (dim * f64::EPSILON * scale);
        assert!(ratio < 1.0, "scaled residual {ratio} (residual {worst:e})");
    }
}
