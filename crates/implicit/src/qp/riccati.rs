//! The Riccati recursion of an OCP-structured QP, shared by the interior-point and the
//! active-set solver: for the equality-constrained stage problem
//!
//! ```text
//! minimise sum_k 1/2 z_k' H_k z_k + g_k' z_k   subject to  x_{k+1} = A x_k + B u_k + b_k
//! ```
//!
//! the backward factorisation `R_e = H_uu + B'PB = L L'`, `S_e = H_ux + B'PA`, `K = -R_e^{-1} S_e`,
//! `P_k = H_xx + A'PA - S_e' R_e^{-1} S_e` (`factor_stage`), the backward vector pass
//! `e = P b + p`, `k_ff = -R_e^{-1} (g_u + B'e)`, `p_k = g_x + A'e + K'(g_u + B'e)`
//! (`backward_stage`), and the forward pass `u = K x + k_ff`, `x+ = A x + B u + b` (in each
//! solver, since each carries other variables along). The products with `A` and `B` run over
//! their nonzeros (`Sparse`).

use nalgebra::{SMatrix, SVector};

/// The QP layer's block types (the platform's dimensions), shared by its solvers.
pub(crate) type MatX<const NX: usize> = SMatrix<f64, NX, NX>;
pub(crate) type MatUX<const NU: usize, const NX: usize> = SMatrix<f64, NU, NX>;
pub(crate) type MatU<const NU: usize> = SMatrix<f64, NU, NU>;
pub(crate) type MatZ<const NZ: usize> = SMatrix<f64, NZ, NZ>;
pub(crate) type VecX<const NX: usize> = SVector<f64, NX>;
pub(crate) type VecU<const NU: usize> = SVector<f64, NU>;
/// A stage vector `[x; u]` (the platform's by default).
pub type VecZ<const NZ: usize = { mca_model::NX4 + mca_model::NU4 }> = SVector<f64, NZ>;

/// Sparsity of a fixed matrix: its nonzero entries `(row, col, value)`.
///
/// The products below index the dense operands without bounds checks: these 12x12 products are
/// the Riccati recursion's inner loops, and the checks (two compares per entry, nalgebra's
/// `(i, j)` indexing) cost a tenth of the solve. Sound because `nz` is private and built only by
/// [`Sparse::of`], whose entries lie within `R x C`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Sparse<const R: usize, const C: usize> {
    nz: Vec<(usize, usize, f64)>,
    /// Column `j`'s entries are `nz[cols[j]..cols[j + 1]]` (`nz` is by column, then row).
    cols: Vec<usize>,
}

impl<const R: usize, const C: usize> Sparse<R, C> {
    pub(crate) fn of(m: &SMatrix<f64, R, C>) -> Self {
        let mut nz = Vec::new();
        let mut cols = vec![0];
        for j in 0..C {
            for i in 0..R {
                if m[(i, j)] != 0.0 {
                    nz.push((i, j, m[(i, j)]));
                }
            }
            cols.push(nz.len());
        }
        Self { nz, cols }
    }

    /// `P M` for square `P` (R x R).
    #[inline(always)]
    pub(crate) fn right_mul(&self, p: &SMatrix<f64, R, R>, out: &mut SMatrix<f64, R, C>) {
        let o = out.as_mut_slice();
        let p = p.as_slice();
        // column j of the product is the sum of v times column k of P over column j's entries,
        // from zero in the entries' order, summed in registers and stored once
        for j in 0..C {
            let mut acc = [0.0f64; R];
            // SAFETY: `cols` has C + 1 ascending ends within `nz` (built by `of`), and every
            // entry's k < R
            let entries = unsafe { self.nz.get_unchecked(self.cols[j]..self.cols[j + 1]) };
            for &(k, _, v) in entries {
                let pc = unsafe { p.get_unchecked(k * R..k * R + R) };
                for (a, b) in acc.iter_mut().zip(pc) {
                    *a += b * v;
                }
            }
            o[j * R..j * R + R].copy_from_slice(&acc);
        }
    }

    /// `M' X` for `X` (R x D).
    #[inline(always)]
    pub(crate) fn tr_mul<const D: usize>(
        &self,
        x: &SMatrix<f64, R, D>,
        out: &mut SMatrix<f64, C, D>,
    ) {
        let o = out.as_mut_slice();
        o.fill(0.0);
        let x = x.as_slice();
        // the entries outside, the D columns inside: a loop of a constant trip count, unrolled,
        // where a loop over the entries per column mispredicted its exit on every column
        // (docs/decisions.md D33). Each output sums its terms in the same order.
        for &(k, i, v) in &self.nz {
            for j in 0..D {
                // SAFETY: k < R and i < C for every entry (see the type's docs), j < D
                unsafe {
                    *o.get_unchecked_mut(j * C + i) += v * x.get_unchecked(j * R + k);
                }
            }
        }
    }

    /// `M' v`.
    #[inline(always)]
    pub(crate) fn tr_mul_vec(&self, v: &SVector<f64, R>, out: &mut SVector<f64, C>) {
        let o = out.as_mut_slice();
        o.fill(0.0);
        let v = v.as_slice();
        for &(k, i, a) in &self.nz {
            // SAFETY: k < R and i < C for every entry (see the type's docs)
            unsafe {
                *o.get_unchecked_mut(i) += a * v.get_unchecked(k);
            }
        }
    }

    /// `out = M' X` for `CH` columns stored by row (`x[r][c]`): per column the sums of
    /// [`Self::tr_mul_vec`], in its order.
    #[inline(always)]
    pub(crate) fn tr_mul_cols<const CH: usize>(
        &self,
        x: &[[f64; CH]; R],
        out: &mut [[f64; CH]; C],
    ) {
        for o in out.iter_mut() {
            *o = [0.0; CH];
        }
        for &(k, i, a) in &self.nz {
            // SAFETY: k < R and i < C for every entry (see the type's docs)
            let (o, v) = unsafe { (out.get_unchecked_mut(i), x.get_unchecked(k)) };
            for (o, v) in o.iter_mut().zip(v) {
                *o += a * v;
            }
        }
    }

    /// `out += M X` for `CH` columns stored by row: per column the sums of
    /// [`Self::mul_vec_add`], in its order.
    #[inline(always)]
    pub(crate) fn mul_add_cols<const CH: usize>(
        &self,
        x: &[[f64; CH]; C],
        out: &mut [[f64; CH]; R],
    ) {
        for &(i, j, a) in &self.nz {
            // SAFETY: i < R and j < C for every entry (see the type's docs)
            let (o, v) = unsafe { (out.get_unchecked_mut(i), x.get_unchecked(j)) };
            for (o, v) in o.iter_mut().zip(v) {
                *o += a * v;
            }
        }
    }

    /// `out += M v`.
    #[inline(always)]
    pub(crate) fn mul_vec_add(&self, v: &SVector<f64, C>, out: &mut SVector<f64, R>) {
        let o = out.as_mut_slice();
        let v = v.as_slice();
        for &(i, j, a) in &self.nz {
            // SAFETY: i < R and j < C for every entry (see the type's docs)
            unsafe {
                *o.get_unchecked_mut(i) += a * v.get_unchecked(j);
            }
        }
    }
}

/// A QP's transition matrices by their nonzeros (the Riccati recursions' products), with the
/// dense matrices they were taken from, to notice when a QP brings other ones.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Transitions<const NX: usize, const NU: usize> {
    pub(crate) a: Sparse<NX, NX>,
    pub(crate) b: Sparse<NX, NU>,
    a_dense: MatX<NX>,
    b_dense: SMatrix<f64, NX, NU>,
}

impl<const NX: usize, const NU: usize> Transitions<NX, NU> {
    pub(crate) fn new(a: &MatX<NX>, b: &SMatrix<f64, NX, NU>) -> Self {
        Self {
            a: Sparse::of(a),
            b: Sparse::of(b),
            a_dense: *a,
            b_dense: *b,
        }
    }

    /// Re-analyses the sparsity if `qp`'s matrices differ from the last ones (allocates only
    /// then).
    pub(crate) fn refresh(&mut self, a: &MatX<NX>, b: &SMatrix<f64, NX, NU>) {
        if *a != self.a_dense || *b != self.b_dense {
            *self = Self::new(a, b);
        }
    }
}

/// `a + b` elementwise, in a loop that inlines into the solver's copy for the CPU at hand
/// ([`crate::qp::cpu`]), where nalgebra's `+` is a call compiled for the baseline.
#[inline(always)]
pub(crate) fn plus<const R: usize>(mut a: SVector<f64, R>, b: &SVector<f64, R>) -> SVector<f64, R> {
    for (x, y) in a.as_mut_slice().iter_mut().zip(b.as_slice()) {
        *x += y;
    }
    a
}

/// Entries `off..off + N` of `v` (see [`plus`]).
#[inline(always)]
pub(crate) fn part<const N: usize, const R: usize>(
    v: &SVector<f64, R>,
    off: usize,
) -> SVector<f64, N> {
    let mut out = SVector::<f64, N>::zeros();
    out.as_mut_slice()
        .copy_from_slice(&v.as_slice()[off..off + N]);
    out
}

/// `a - b` elementwise (see [`plus`]).
#[inline(always)]
pub(crate) fn minus<const R: usize>(
    mut a: SVector<f64, R>,
    b: &SVector<f64, R>,
) -> SVector<f64, R> {
    for (x, y) in a.as_mut_slice().iter_mut().zip(b.as_slice()) {
        *x -= y;
    }
    a
}

/// `a += b c` elementwise, `b c` formed first as nalgebra's `a += b * c` does (see [`plus`]).
#[inline(always)]
pub(crate) fn add_scaled<const R: usize>(a: &mut SVector<f64, R>, b: &SVector<f64, R>, c: f64) {
    for (x, y) in a.as_mut_slice().iter_mut().zip(b.as_slice()) {
        *x += y * c;
    }
}

/// `a *= c` elementwise (see [`plus`]).
#[inline(always)]
pub(crate) fn scale<const R: usize>(a: &mut SVector<f64, R>, c: f64) {
    for x in a.as_mut_slice() {
        *x *= c;
    }
}

/// `m v`, column by column: nalgebra's order of the sums (so its bits), in a loop that inlines
/// into the solver's copy for the CPU at hand ([`crate::qp::cpu`]), where nalgebra's product is
/// a call compiled for the baseline.
#[inline(always)]
pub(crate) fn mat_vec<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    v: &SVector<f64, C>,
) -> SVector<f64, R> {
    // the first column's products assigned, the others added: nalgebra's gemv (a product of
    // -0 stays -0)
    let (ms, vs) = (m.as_slice(), v.as_slice());
    let mut acc = [0.0f64; R];
    if C > 0 {
        for (a, &mij) in acc.iter_mut().zip(&ms[..R]) {
            *a = mij * vs[0];
        }
    }
    for j in 1..C {
        let vj = vs[j];
        for (a, &mij) in acc.iter_mut().zip(&ms[j * R..j * R + R]) {
            *a += mij * vj;
        }
    }
    SVector::<f64, R>::from(acc)
}

/// The transition's defect `A x + B u - x_next`, summed as nalgebra's `a * x + b * u - x_next`
/// (see [`mat_vec`]): the QP's offsets and the merit's defects.
#[inline(always)]
pub(crate) fn defect<const NX: usize, const NU: usize>(
    a: &MatX<NX>,
    b: &SMatrix<f64, NX, NU>,
    x: &VecX<NX>,
    u: &VecU<NU>,
    x_next: &VecX<NX>,
) -> VecX<NX> {
    minus(plus(mat_vec(a, x), &mat_vec(b, u)), x_next)
}

/// `m' v` in the order of nalgebra's `m.transpose() * v` (see [`mat_vec`]).
#[inline(always)]
pub(crate) fn tr_mat_vec<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    v: &SVector<f64, R>,
) -> SVector<f64, C> {
    let mut out = SVector::<f64, C>::zeros();
    let ms = m.as_slice();
    for (j, &vj) in v.iter().enumerate() {
        for (i, a) in out.iter_mut().enumerate() {
            let p = ms[i * R + j] * vj;
            *a = if j == 0 { p } else { *a + p };
        }
    }
    out
}

/// Cholesky factor (lower) of the `NU x NU` symmetric matrix `m` (4 x 4 for the platform); false
/// if not positive definite.
#[inline(always)]
pub(crate) fn chol_u<const NU: usize>(m: &MatU<NU>, l: &mut MatU<NU>) -> bool {
    l.fill(0.0);
    for j in 0..NU {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        for i in j + 1..NU {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / d;
        }
    }
    true
}

/// Solves `L L' x = b` in place for a column vector.
#[inline(always)]
pub(crate) fn chol_solve_u<const NU: usize>(l: &MatU<NU>, b: &mut VecU<NU>) {
    for i in 0..NU {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..NU).rev() {
        let mut s = b[i];
        for k in i + 1..NU {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// [`chol_solve_u`] for `CH` columns stored by row (`b[i][c]`), each column in its order.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
pub(crate) fn chol_solve_u_cols<const NU: usize, const CH: usize>(
    l: &MatU<NU>,
    b: &mut [[f64; CH]; NU],
) {
    for i in 0..NU {
        let mut v = b[i];
        for j in 0..i {
            let lij = l[(i, j)];
            for c in 0..CH {
                v[c] -= lij * b[j][c];
            }
        }
        let lii = l[(i, i)];
        for c in 0..CH {
            b[i][c] = v[c] / lii;
        }
    }
    for i in (0..NU).rev() {
        let mut v = b[i];
        for j in i + 1..NU {
            let lji = l[(j, i)];
            for c in 0..CH {
                v[c] -= lji * b[j][c];
            }
        }
        let lii = l[(i, i)];
        for c in 0..CH {
            b[i][c] = v[c] / lii;
        }
    }
}

/// The factors of one stage: `P_k`, the feedback `K_k` and the Cholesky factor `L_k` of `R_e`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct StageFactor<const NX: usize, const NU: usize> {
    pub(crate) p: MatX<NX>,
    pub(crate) k: MatUX<NU, NX>,
    pub(crate) l: MatU<NU>,
}

impl<const NX: usize, const NU: usize> StageFactor<NX, NU> {
    pub(crate) fn new() -> Self {
        Self {
            p: MatX::<NX>::zeros(),
            k: MatUX::<NU, NX>::zeros(),
            l: MatU::<NU>::zeros(),
        }
    }
}

/// Products the factorisation needs, kept between stages to avoid reallocation.
#[derive(Clone, Debug)]
pub(crate) struct Scratch<const NX: usize, const NU: usize> {
    pa: MatX<NX>,
    pat: MatX<NX>,
    pb: SMatrix<f64, NX, NU>,
    atpa: MatX<NX>,
    btpat: SMatrix<f64, NX, NU>,
    btpb: MatU<NU>,
}

impl<const NX: usize, const NU: usize> Scratch<NX, NU> {
    pub(crate) fn new() -> Self {
        Self {
            pa: MatX::<NX>::zeros(),
            pat: MatX::<NX>::zeros(),
            pb: SMatrix::zeros(),
            atpa: MatX::<NX>::zeros(),
            btpat: SMatrix::zeros(),
            btpb: MatU::<NU>::zeros(),
        }
    }
}

/// One step of the backward factorisation: the factors of stage `k` from its Hessian `h` and
/// `P_{k+1}`; `need_p` false skips `P_k` (stage 0, whose state is fixed). False when `R_e` is
/// not definite even after a regularisation of `1e-12 (1 + max diag)` (near the end of an IPM
/// the weights reach 1e15 and rounding can take the definiteness).
#[inline(always)]
pub(crate) fn factor_stage<const NX: usize, const NU: usize, const NZ: usize>(
    tr: &Transitions<NX, NU>,
    h: &MatZ<NZ>,
    p_next: &MatX<NX>,
    s: &mut Scratch<NX, NU>,
    f: &mut StageFactor<NX, NU>,
    need_p: bool,
) -> bool {
    tr.a.right_mul(p_next, &mut s.pa);
    // (PA)': its columns are PA's rows, which B'PA and A'PA combine. Each product below forms
    // the transpose of what `M' (PA)` would, entry by entry the same sum in the same order,
    // four lanes at a time down a column where `M' X` wrote one strided entry at a time.
    {
        let (pa, pat) = (s.pa.as_slice(), s.pat.as_mut_slice());
        for j in 0..NX {
            for i in 0..NX {
                pat[i * NX + j] = pa[j * NX + i];
            }
        }
    }
    tr.b.right_mul(p_next, &mut s.pb);
    tr.b.tr_mul(&s.pb, &mut s.btpb);
    // `btpat[(j, i)]` is B'PA's `(i, j)`
    tr.b.right_mul(&s.pat, &mut s.btpat);
    // R_e = H_uu + B'PB, entry by entry (nalgebra's `+` of a view is a call compiled for the
    // baseline)
    let mut re = s.btpb;
    for j in 0..NU {
        for i in 0..NU {
            re[(i, j)] += h[(NX + i, NX + j)];
        }
    }
    if !chol_u(&re, &mut f.l) {
        let d = 1e-12 * (1.0 + re.diagonal().amax());
        let reg = re + MatU::<NU>::identity() * d;
        if !chol_u(&reg, &mut f.l) {
            return false;
        }
    }
    // Y = L^{-1} Se, K = -L^{-T} Y, P = Qe - Y'Y (symmetric by construction), by rows of
    // `Y` and `K`: each row's operations run over the NX columns at once (independent lanes,
    // vectorised), where the loops per column indexed single entries (docs/decisions.md D47)
    let l = &f.l;
    let mut y = [[0.0f64; NX]; NU];
    for i in 0..NU {
        let mut v = [0.0f64; NX];
        // S_e = H_ux + B'PA
        for (j, v) in v.iter_mut().enumerate() {
            *v = h[(NX + i, j)] + s.btpat[(j, i)];
        }
        for m in 0..i {
            let lim = l[(i, m)];
            for (v, ym) in v.iter_mut().zip(&y[m]) {
                *v -= lim * ym;
            }
        }
        let d = l[(i, i)];
        for (yi, v) in y[i].iter_mut().zip(&v) {
            *yi = v / d;
        }
    }
    let mut kr = [[0.0f64; NX]; NU];
    for i in (0..NU).rev() {
        let mut v = [0.0f64; NX];
        for (v, yi) in v.iter_mut().zip(&y[i]) {
            *v = -yi;
        }
        for m in i + 1..NU {
            let lmi = l[(m, i)];
            for (v, km) in v.iter_mut().zip(&kr[m]) {
                *v -= lmi * km;
            }
        }
        let d = l[(i, i)];
        for (ki, v) in kr[i].iter_mut().zip(&v) {
            *ki = v / d;
        }
    }
    for (i, row) in kr.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            f.k[(i, j)] = v;
        }
    }
    if need_p {
        // `atpa[(j, i)]` is A'PA's `(i, j)`
        tr.a.right_mul(&s.pat, &mut s.atpa);
        // stored in column c: P(c, r) = H(c, r) + A'PA(c, r) - sum_m Y_mc Y_mr (contiguous in
        // `atpa` and in `Y`'s rows), of which the triangle r >= c is kept and mirrored: the
        // entries of P(i, j) for i <= j computed column by column, the same sums in the same
        // order. Each column is computed from row `c` rounded down to a multiple of four (whole
        // AVX2 registers), so about half the products; the rows above `c` it computes are
        // overwritten by the mirror.
        let p = f.p.as_mut_slice();
        let (hs, atpa) = (h.as_slice(), s.atpa.as_slice());
        for c in 0..NX {
            // the start a constant of each copy, so that the loops keep a constant length
            match c / 4 {
                0 => p_column::<NX, NU, NZ, 0>(c, hs, atpa, &y, p),
                1 => p_column::<NX, NU, NZ, 4>(c, hs, atpa, &y, p),
                2 => p_column::<NX, NU, NZ, 8>(c, hs, atpa, &y, p),
                3 => p_column::<NX, NU, NZ, 12>(c, hs, atpa, &y, p),
                _ => p_column::<NX, NU, NZ, 16>(c, hs, atpa, &y, p),
            }
        }
        for c in 0..NX {
            for r in c + 1..NX {
                p[r * NX + c] = p[c * NX + r];
            }
        }
    }
    true
}

/// Column `c` of `P` from row `R0` on (see [`factor_stage`]); `R0 <= c`, and `R0 < NX`
/// wherever it is called.
#[inline(always)]
fn p_column<const NX: usize, const NU: usize, const NZ: usize, const R0: usize>(
    c: usize,
    hs: &[f64],
    atpa: &[f64],
    y: &[[f64; NX]; NU],
    p: &mut [f64],
) {
    if R0 >= NX {
        return;
    }
    let mut col = [0.0f64; NX];
    for r in R0..NX {
        col[r] = hs[r * NZ + c] + atpa[c * NX + r];
    }
    for ym in y {
        let ymc = ym[c];
        for r in R0..NX {
            col[r] -= ymc * ym[r];
        }
    }
    p[c * NX + R0..c * NX + NX].copy_from_slice(&col[R0..]);
}

/// One step of the backward vector pass: `k_ff` of stage `k` and, where asked, `p_k`, from
/// `P_{k+1}`, `p_{k+1}`, the transition's offset (`None`: zero) and the stage gradient `g`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn backward_stage<const NX: usize, const NU: usize, const NZ: usize>(
    tr: &Transitions<NX, NU>,
    p_next: &MatX<NX>,
    pvec_next: &VecX<NX>,
    offset: Option<&VecX<NX>>,
    g: &VecZ<NZ>,
    f: &StageFactor<NX, NU>,
    kff: &mut VecU<NU>,
    pvec: Option<&mut VecX<NX>>,
) {
    let e = match offset {
        Some(b) => plus(mat_vec(p_next, b), pvec_next),
        None => *pvec_next,
    };
    backward_stage_from(tr, e, g, f, kff, pvec);
}

/// [`backward_stage`] from its `e = P_{k+1} b_k + p_{k+1}` (for a solver that keeps
/// `P_{k+1} b_k` between right-hand sides of one factorisation).
#[inline(always)]
pub(crate) fn backward_stage_from<const NX: usize, const NU: usize, const NZ: usize>(
    tr: &Transitions<NX, NU>,
    e: VecX<NX>,
    g: &VecZ<NZ>,
    f: &StageFactor<NX, NU>,
    kff: &mut VecU<NU>,
    pvec: Option<&mut VecX<NX>>,
) {
    let mut btv = VecU::<NU>::zeros();
    tr.b.tr_mul_vec(&e, &mut btv);
    let re = plus(part::<NU, NZ>(g, NX), &btv);
    let mut k = -re;
    chol_solve_u(&f.l, &mut k);
    *kff = k;
    if let Some(pv) = pvec {
        let mut atv = VecX::<NX>::zeros();
        tr.a.tr_mul_vec(&e, &mut atv);
        *pv = plus(plus(part::<NX, NZ>(g, 0), &atv), &tr_mat_vec(&f.k, &re));
    }
}
