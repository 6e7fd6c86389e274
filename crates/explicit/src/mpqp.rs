//! The multi-parametric QP solver: every optimal active set and its critical region.
//!
//! Hand-written because no Rust crate solves mpQPs (the references are MPT3, PPOPT,
//! ParametricDAQP). The method is the combinatorial adjacency exploration of ParametricDAQP
//! (Arnstrom and Axehill): from one critical region, each facet leads to a neighbour whose active
//! set differs by one constraint (a dual facet `lambda_i = 0` removes `i`, a primal facet adds it).
//! For an active set `A` (LICQ: `G_A H^-1 G_A'` definite):
//!
//! ```text
//! lambda_A(p) = -M^-1 (S_A p + w_A + G_A H^-1 (F p + f)),   M = G_A H^-1 G_A'
//! U(p)        = -H^-1 (F p + f + G_A' lambda_A(p))
//! CR_A        = { p : lambda_A(p) >= 0,  G_i U(p) <= w_i + S_i p (i not in A),  p in the box }
//! ```
//!
//! A region counts when its Chebyshev ball (in parameters scaled to `[-1, 1]`) has a radius above
//! 1e-7. Degeneracy is handled without losing parameter space: where adding a constraint breaks
//! LICQ, the exchanges `A + i - j` are tried; where no candidate across a facet gives a region,
//! the QP is solved just across the facet (Clarabel) and its active set explored.
//!
//! Before exploring, the problem is split into independent blocks (connected components of the
//! variables, parameters and constraints), and redundant constraints are removed by LPs.

use std::collections::{HashSet, VecDeque};

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::formulation::MpQp;
use crate::lp::{chebyshev, maximize, LpResult};

/// The smallest Chebyshev radius of a region, in scaled parameters.
pub const MIN_RADIUS: f64 = 1e-7;

/// Where a half-plane of a critical region comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Facet {
    /// `lambda_i >= 0` of active constraint `i`.
    Dual(usize),
    /// Primal feasibility of inactive constraint `i`.
    Primal(usize),
    /// The parameter box.
    Box,
}

/// A critical region in scaled parameters `q` (`p = centre + half_width * q`).
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    /// The optimal active set (block-local constraint indices, sorted).
    pub active: Vec<usize>,
    /// Non-redundant half-planes `h' q <= k` (unit `h`), with their origin.
    pub halfplanes: Vec<(Vec<f64>, f64, Facet)>,
    /// Origins of half-planes that coincide with a facet (dropped as duplicates).
    pub also: Vec<Facet>,
    /// The law `U = K q + k`.
    pub k_mat: DMatrix<f64>,
    /// Its offset.
    pub k_vec: DVector<f64>,
    /// Chebyshev centre and radius.
    pub centre: Vec<f64>,
    /// Radius.
    pub radius: f64,
}

/// One independent sub-problem and its solution.
#[derive(Clone, Debug, PartialEq)]
pub struct SolvedBlock {
    /// Indices of the full problem's parameters this block depends on.
    pub p_idx: Vec<usize>,
    /// Indices of the full problem's decision variables it determines.
    pub u_idx: Vec<usize>,
    /// Parameter scaling: centre of the box.
    pub centre: Vec<f64>,
    /// Parameter scaling: half-widths of the box.
    pub half_width: Vec<f64>,
    /// Constraints kept (indices into the full problem's rows) after redundancy removal.
    pub rows: Vec<usize>,
    /// The critical regions.
    pub regions: Vec<Region>,
    /// LPs solved.
    pub lps: usize,
}

/// Progress of a build, for a progress bar.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Block being explored.
    pub block: usize,
    /// Number of blocks.
    pub blocks: usize,
    /// Regions found in this block.
    pub regions: usize,
    /// Candidates waiting.
    pub queued: usize,
}

/// An independent block: `(inputs, parameters, rows)` of the full problem.
pub type BlockSpec = (Vec<usize>, Vec<usize>, Vec<usize>);

/// Splits an mpQP into independent blocks: `(u_idx, p_idx, rows)` per block.
pub fn blocks(qp: &MpQp) -> Vec<BlockSpec> {
    let (nu, np, m) = (qp.n_u(), qp.n_p(), qp.n_rows());
    let mut parent: Vec<usize> = (0..nu + np).collect();
    fn find(p: &mut [usize], i: usize) -> usize {
        let mut r = i;
        while p[r] != r {
            r = p[r];
        }
        let mut c = i;
        while p[c] != r {
            let n = p[c];
            p[c] = r;
            c = n;
        }
        r
    }
    let union = |p: &mut Vec<usize>, a: usize, b: usize| {
        let (ra, rb) = (find(p, a), find(p, b));
        if ra != rb {
            p[ra] = rb;
        }
    };
    for i in 0..nu {
        for j in 0..nu {
            if qp.h[(i, j)] != 0.0 {
                union(&mut parent, i, j);
            }
        }
        for l in 0..np {
            if qp.f[(i, l)] != 0.0 {
                union(&mut parent, i, nu + l);
            }
        }
    }
    for r in 0..m {
        let nodes: Vec<usize> = (0..nu)
            .filter(|&j| qp.g[(r, j)] != 0.0)
            .chain((0..np).filter(|&l| qp.s[(r, l)] != 0.0).map(|l| nu + l))
            .collect();
        for w in nodes.windows(2) {
            union(&mut parent, w[0], w[1]);
        }
    }
    // (root, inputs, parameters, rows) per component
    type Component = (usize, Vec<usize>, Vec<usize>, Vec<usize>);
    let mut out: Vec<Component> = Vec::new();
    for i in 0..nu {
        let root = find(&mut parent, i);
        match out.iter_mut().find(|b| b.0 == root) {
            Some(b) => b.1.push(i),
            None => out.push((root, vec![i], Vec::new(), Vec::new())),
        }
    }
    for l in 0..np {
        let root = find(&mut parent, nu + l);
        if let Some(b) = out.iter_mut().find(|b| b.0 == root) {
            b.2.push(l);
        }
    }
    for r in 0..m {
        let node = (0..nu).find(|&j| qp.g[(r, j)] != 0.0);
        if let Some(j) = node {
            let root = find(&mut parent, j);
            if let Some(b) = out.iter_mut().find(|b| b.0 == root) {
                b.3.push(r);
            }
        }
    }
    out.into_iter().map(|(_, u, p, r)| (u, p, r)).collect()
}

/// A block-local problem in scaled parameters.
struct Local {
    h_inv: DMatrix<f64>,
    f: DMatrix<f64>,
    f0: DVector<f64>,
    g: DMatrix<f64>,
    w: DVector<f64>,
    s: DMatrix<f64>,
    np: usize,
}

enum Outcome {
    Licq,
    Empty,
    Found(Region),
}

impl Local {
    /// Whether the rows of `active` satisfy LICQ (`G_A H^-1 G_A'` safely definite).
    fn licq(&self, active: &[usize]) -> bool {
        let (nu, na) = (self.h_inv.nrows(), active.len());
        if na == 0 {
            return true;
        }
        if na > nu {
            return false;
        }
        let ga = DMatrix::from_fn(na, nu, |r, c| self.g[(active[r], c)]);
        let mm = &ga * &self.h_inv * ga.transpose();
        let scale = mm.diagonal().amax().max(1e-300);
        match mm.cholesky() {
            Some(ch) => {
                ch.l()
                    .diagonal()
                    .iter()
                    .fold(f64::INFINITY, |a, v| a.min(v * v))
                    >= 1e-10 * scale
            }
            None => false,
        }
    }

    fn region(&self, active: &[usize], lps: &mut usize) -> Outcome {
        let (nu, np, m) = (self.h_inv.nrows(), self.np, self.g.nrows());
        let na = active.len();
        let mut hps: Vec<(Vec<f64>, f64, Facet)> = Vec::with_capacity(m + 2 * np);
        let (k_mat, k_vec);
        if na == 0 {
            k_mat = -&self.h_inv * &self.f;
            k_vec = -&self.h_inv * &self.f0;
        } else {
            let ga = DMatrix::from_fn(na, nu, |r, c| self.g[(active[r], c)]);
            let gh = &ga * &self.h_inv;
            let mm = &gh * ga.transpose();
            let scale = mm.diagonal().amax().max(1e-300);
            let Some(ch) = mm.clone().cholesky() else {
                return Outcome::Licq;
            };
            let lmin = ch
                .l()
                .diagonal()
                .iter()
                .fold(f64::INFINITY, |a, v| a.min(v * v));
            if lmin < 1e-10 * scale {
                return Outcome::Licq;
            }
            let sa = DMatrix::from_fn(na, np, |r, c| self.s[(active[r], c)]);
            let wa = DVector::from_fn(na, |r, _| self.w[active[r]]);
            let lmat = -ch.solve(&(sa + &gh * &self.f));
            let lvec = -ch.solve(&(wa + &gh * &self.f0));
            k_mat = -&self.h_inv * (&self.f + ga.transpose() * &lmat);
            k_vec = -&self.h_inv * (&self.f0 + ga.transpose() * &lvec);
            for (t, &i) in active.iter().enumerate() {
                let row: Vec<f64> = (0..np).map(|c| -lmat[(t, c)]).collect();
                hps.push((row, lvec[t], Facet::Dual(i)));
            }
        }
        for i in 0..m {
            if active.contains(&i) {
                continue;
            }
            let gi = self.g.row(i);
            let row: Vec<f64> = (0..np)
                .map(|c| (gi * k_mat.column(c))[(0, 0)] - self.s[(i, c)])
                .collect();
            let rhs = self.w[i] - (gi * &k_vec)[(0, 0)];
            hps.push((row, rhs, Facet::Primal(i)));
        }
        for c in 0..np {
            let mut e = vec![0.0; np];
            e[c] = 1.0;
            hps.push((e.clone(), 1.0, Facet::Box));
            e[c] = -1.0;
            hps.push((e, 1.0, Facet::Box));
        }
        // a numerically singular active set shows as non-finite rows: treat it as degenerate
        if !hps
            .iter()
            .all(|(h, k, _)| k.is_finite() && h.iter().all(|v| v.is_finite()))
        {
            return Outcome::Licq;
        }
        // normalise; drop zero rows (refuse the region if one is violated)
        let mut kept: Vec<(Vec<f64>, f64, Facet)> = Vec::with_capacity(hps.len());
        for (mut h, mut k, tag) in hps {
            // a row whose coefficients vanish to rounding carries no direction: it holds
            // everywhere or nowhere
            let n = h.iter().map(|v| v * v).sum::<f64>().sqrt();
            if n < 1e-9 * (1.0 + k.abs()) {
                if k < -1e-9 {
                    return Outcome::Empty;
                }
                continue;
            }
            h.iter_mut().for_each(|v| *v /= n);
            k /= n;
            kept.push((h, k, tag));
        }
        let a: Vec<f64> = kept.iter().flat_map(|h| h.0.iter().copied()).collect();
        let b: Vec<f64> = kept.iter().map(|h| h.1).collect();
        *lps += 1;
        let Some((centre, radius)) = chebyshev(&a, &b, np, 1.0) else {
            return Outcome::Empty;
        };
        if radius < MIN_RADIUS {
            return Outcome::Empty;
        }
        // redundancy removal: a half-plane is kept if relaxing it lets the others reach past it
        let mut facets = Vec::new();
        let mut is_dup = vec![false; kept.len()];
        for i in 0..kept.len() {
            for j in 0..i {
                if !is_dup[j]
                    && (kept[i].1 - kept[j].1).abs() < 1e-12
                    && kept[i]
                        .0
                        .iter()
                        .zip(&kept[j].0)
                        .all(|(x, y)| (x - y).abs() < 1e-12)
                {
                    is_dup[i] = true;
                    break;
                }
            }
        }
        for j in 0..kept.len() {
            if is_dup[j] {
                continue;
            }
            // quick accept: the Chebyshev ball touches it
            let slack = kept[j].1 - dot(&kept[j].0, &centre);
            if slack <= radius * (1.0 + 1e-9) {
                facets.push(j);
                continue;
            }
            let mut bb = b.clone();
            bb[j] += 1.0;
            let mut aa = a.clone();
            for (i, d) in is_dup.iter().enumerate() {
                if *d {
                    // neutralise duplicates of j (they would keep it redundant)
                    for c in 0..np {
                        aa[i * np + c] = 0.0;
                    }
                    bb[i] = 1.0;
                }
            }
            *lps += 1;
            match maximize(&kept[j].0, &aa, &bb) {
                LpResult::Optimal { value, .. } if value > kept[j].1 + 1e-9 => facets.push(j),
                _ => {}
            }
        }
        // half-planes that coincide with a facet (parallel constraints, or a dual and a primal
        // facet on the same hyperplane) lead to neighbours too: keep their origins
        let mut coincident = Vec::new();
        for &j in &facets {
            for (i, row) in kept.iter().enumerate() {
                if i != j
                    && (row.1 - kept[j].1).abs() < 1e-8
                    && row
                        .0
                        .iter()
                        .zip(&kept[j].0)
                        .all(|(x, y)| (x - y).abs() < 1e-8)
                {
                    coincident.push((j, row.2));
                }
            }
        }
        let also: Vec<Facet> = coincident.iter().map(|c| c.1).collect();
        let halfplanes = facets.into_iter().map(|j| kept[j].clone()).collect();
        Outcome::Found(Region {
            active: active.to_vec(),
            also,
            halfplanes,
            k_mat,
            k_vec,
            centre,
            radius,
        })
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Removes redundant constraints of a block: row `i` is redundant when, with the others and the
/// parameter box, `G_i U - S_i p` cannot exceed `w_i`.
fn non_redundant_rows(
    qp: &MpQp,
    u_idx: &[usize],
    p_idx: &[usize],
    rows: &[usize],
    lps: &mut usize,
) -> Vec<usize> {
    let (nu, np) = (u_idx.len(), p_idx.len());
    let d = nu + np;
    // rows of [G_i, -S_i] z <= w_i, then the parameter box
    let mut a = Vec::new();
    let mut b = Vec::new();
    for &r in rows {
        for &j in u_idx {
            a.push(qp.g[(r, j)]);
        }
        for &l in p_idx {
            a.push(-qp.s[(r, l)]);
        }
        b.push(qp.w[r]);
    }
    for (t, &l) in p_idx.iter().enumerate() {
        let (lo, hi) = qp.param_box[l];
        let mut e = vec![0.0; d];
        e[nu + t] = 1.0;
        a.extend_from_slice(&e);
        b.push(hi);
        e[nu + t] = -1.0;
        a.extend_from_slice(&e);
        b.push(-lo);
    }
    let mut keep = Vec::new();
    for (t, &r) in rows.iter().enumerate() {
        let c: Vec<f64> = a[t * d..(t + 1) * d].to_vec();
        let mut bb = b.clone();
        bb[t] += 1.0 + b[t].abs();
        *lps += 1;
        match crate::lp::maximize_clarabel(&c, &a, &bb) {
            LpResult::Optimal { value, .. } if value <= b[t] - 1e-7 * (1.0 + b[t].abs()) => {}
            _ => keep.push(r),
        }
    }
    keep
}

/// Solves the mpQP: every block's critical regions. `observer` sees the progress.
pub fn solve(qp: &MpQp, observer: &mut dyn FnMut(Progress)) -> Vec<SolvedBlock> {
    let bl = blocks(qp);
    let nb = bl.len();
    let mut out = Vec::with_capacity(nb);
    for (bi, (u_idx, p_idx, rows)) in bl.into_iter().enumerate() {
        let mut lps = 0;
        let rows = non_redundant_rows(qp, &u_idx, &p_idx, &rows, &mut lps);
        let (nu, np) = (u_idx.len(), p_idx.len());
        let (local, centre, half) = local_problem(qp, &u_idx, &p_idx, &rows);
        let mut regions: Vec<Region> = Vec::new();
        let mut seen: HashSet<Vec<usize>> = HashSet::new();
        let mut queue: VecDeque<Vec<usize>> = VecDeque::new();
        seen.insert(Vec::new());
        queue.push_back(Vec::new());
        let mut fallback_points: Vec<Vec<f64>> = Vec::new();
        if let Outcome::Empty | Outcome::Licq = local.region(&[], &mut lps) {
            // the unconstrained law is nowhere optimal: start from the QP at the box centre
            fallback_points.push(vec![0.0; np]);
        }
        loop {
            while !queue.is_empty() {
                // a wave of candidates, their regions computed in parallel (the region of an
                // active set depends on nothing else), then merged in order
                let wave: Vec<Vec<usize>> = queue.drain(..).collect();
                // rayon keeps the order, and a panic in one region's computation propagates
                // (the hand-made thread waves before dropped a panicked worker's regions)
                let results: Vec<(Vec<usize>, Outcome, usize)> = wave
                    .par_iter()
                    .map(|a| {
                        let mut n = 0;
                        let o = local.region(a, &mut n);
                        (a.clone(), o, n)
                    })
                    .collect();
                for (a, outcome, n) in results {
                    lps += n;
                    let Outcome::Found(reg) = outcome else {
                        continue;
                    };
                    let tags = reg
                        .halfplanes
                        .iter()
                        .map(|(h, k, t)| (Some((h, *k)), *t))
                        .chain(reg.also.iter().map(|t| (None, *t)));
                    for (geom, tag) in tags {
                        let push =
                            |cand: Vec<usize>,
                             seen: &mut HashSet<Vec<usize>>,
                             q: &mut VecDeque<Vec<usize>>| {
                                if seen.insert(cand.clone()) {
                                    q.push_back(cand);
                                }
                            };
                        match tag {
                            Facet::Box => continue,
                            Facet::Dual(i) => {
                                let cand: Vec<usize> =
                                    a.iter().copied().filter(|&j| j != i).collect();
                                push(cand, &mut seen, &mut queue);
                            }
                            Facet::Primal(i) => {
                                let mut cand = a.clone();
                                cand.push(i);
                                cand.sort_unstable();
                                let independent = cand.len() <= nu && local.licq(&cand);
                                if cand.len() <= nu {
                                    push(cand.clone(), &mut seen, &mut queue);
                                }
                                if !independent {
                                    // degenerate: exchange one active constraint for i
                                    for &j in &a {
                                        let mut c2: Vec<usize> =
                                            cand.iter().copied().filter(|&x| x != j).collect();
                                        c2.sort_unstable();
                                        push(c2, &mut seen, &mut queue);
                                    }
                                }
                            }
                        }
                        let Some((hh, k)) = geom else { continue };
                        // a point just across the facet, for the oracle fallback
                        let d = dot(hh, &reg.centre) - k;
                        let step = -d + 1e-6;
                        let q: Vec<f64> = reg
                            .centre
                            .iter()
                            .zip(hh)
                            .map(|(c, h)| c + step * h)
                            .collect();
                        if q.iter().all(|v| v.abs() <= 1.0) {
                            fallback_points.push(q);
                        }
                    }
                    regions.push(reg);
                    observer(Progress {
                        block: bi,
                        blocks: nb,
                        regions: regions.len(),
                        queued: queue.len(),
                    });
                }
            }
            // fallback: points across facets not covered by any region get the QP's active set
            let mut added = false;
            while let Some(q) = fallback_points.pop() {
                if regions.iter().any(|r| inside(r, &q, 1e-9)) {
                    continue;
                }
                let p_full = scaled_to_full(qp, &p_idx, &centre, &half, &q);
                let Some(a) = oracle_active_set(qp, &u_idx, &p_idx, &rows, &p_full) else {
                    continue;
                };
                if seen.insert(a.clone()) {
                    queue.push_back(a);
                    added = true;
                    break;
                }
            }
            if !added {
                break;
            }
        }
        out.push(SolvedBlock {
            p_idx,
            u_idx,
            centre,
            half_width: half,
            rows,
            regions,
            lps,
        });
    }
    out
}

/// The block-local problem in scaled parameters `q` (`p = centre + half q`).
fn local_problem(
    qp: &MpQp,
    u_idx: &[usize],
    p_idx: &[usize],
    rows: &[usize],
) -> (Local, Vec<f64>, Vec<f64>) {
    let (nu, np, m) = (u_idx.len(), p_idx.len(), rows.len());
    let centre: Vec<f64> = p_idx
        .iter()
        .map(|&l| 0.5 * (qp.param_box[l].0 + qp.param_box[l].1))
        .collect();
    let half: Vec<f64> = p_idx
        .iter()
        .map(|&l| (0.5 * (qp.param_box[l].1 - qp.param_box[l].0)).max(1e-300))
        .collect();
    let h = DMatrix::from_fn(nu, nu, |r, c| qp.h[(u_idx[r], u_idx[c])]);
    let h_inv = match h.clone().cholesky() {
        Some(c) => c.inverse(),
        None => h
            .clone()
            .try_inverse()
            .unwrap_or_else(|| DMatrix::identity(nu, nu)),
    };
    let f_raw = DMatrix::from_fn(nu, np, |r, c| qp.f[(u_idx[r], p_idx[c])]);
    let s_raw = DMatrix::from_fn(m, np, |r, c| qp.s[(rows[r], p_idx[c])]);
    let cvec = DVector::from_vec(centre.clone());
    let dmat = DMatrix::from_diagonal(&DVector::from_vec(half.clone()));
    let local = Local {
        f: &f_raw * &dmat,
        f0: DVector::from_fn(nu, |r, _| qp.f0[u_idx[r]]) + &f_raw * &cvec,
        g: DMatrix::from_fn(m, nu, |r, c| qp.g[(rows[r], u_idx[c])]),
        w: DVector::from_fn(m, |r, _| qp.w[rows[r]]) + &s_raw * &cvec,
        s: &s_raw * &dmat,
        h_inv,
        np,
    };
    (local, centre, half)
}

/// The whole problem as one block, every row kept.
fn whole(qp: &MpQp) -> Local {
    let all = |n: usize| (0..n).collect::<Vec<_>>();
    local_problem(qp, &all(qp.n_u()), &all(qp.n_p()), &all(qp.n_rows())).0
}

/// Brute force, for tests on small problems: every active set of at most `n_u` rows whose
/// critical region is full-dimensional (the whole problem as one block, no redundancy removal).
pub fn enumerate_all(qp: &MpQp) -> Vec<Vec<usize>> {
    let (nu, m) = (qp.n_u(), qp.n_rows());
    let local = whole(qp);
    let mut out = Vec::new();
    let mut lps = 0;
    let mut set: Vec<usize> = Vec::new();
    fn rec(
        start: usize,
        m: usize,
        nu: usize,
        set: &mut Vec<usize>,
        local: &Local,
        lps: &mut usize,
        out: &mut Vec<Vec<usize>>,
    ) {
        if let Outcome::Found(_) = local.region(set, lps) {
            out.push(set.clone());
        }
        if set.len() == nu {
            return;
        }
        for i in start..m {
            set.push(i);
            rec(i + 1, m, nu, set, local, lps, out);
            set.pop();
        }
    }
    rec(0, m, nu, &mut set, &local, &mut lps, &mut out);
    out
}

/// The critical region of one active set of the whole problem taken as one block (scaled
/// parameters), or `None` where LICQ fails or the region is not full-dimensional.
pub fn region_of(qp: &MpQp, active: &[usize]) -> Option<Region> {
    let local = whole(qp);
    match local.region(active, &mut 0) {
        Outcome::Found(r) => Some(r),
        _ => None,
    }
}

/// Whether scaled point `q` satisfies every half-plane of `r` within `tol`.
pub fn inside(r: &Region, q: &[f64], tol: f64) -> bool {
    r.halfplanes.iter().all(|(h, k, _)| dot(h, q) <= k + tol)
}

fn scaled_to_full(qp: &MpQp, p_idx: &[usize], centre: &[f64], half: &[f64], q: &[f64]) -> Vec<f64> {
    let mut p: Vec<f64> = qp.param_box.iter().map(|b| 0.5 * (b.0 + b.1)).collect();
    for (t, &l) in p_idx.iter().enumerate() {
        p[l] = centre[t] + half[t] * q[t];
    }
    p
}

/// The active set (block-local row positions) of the QP's solution at `p`, by the oracle.
fn oracle_active_set(
    qp: &MpQp,
    u_idx: &[usize],
    p_idx: &[usize],
    rows: &[usize],
    p: &[f64],
) -> Option<Vec<usize>> {
    let (u, _) = qp.solve_oracle(p)?;
    let _ = p_idx;
    let mut a = Vec::new();
    for (t, &r) in rows.iter().enumerate() {
        let mut lhs = 0.0;
        for &j in u_idx {
            lhs += qp.g[(r, j)] * u[j];
        }
        let mut rhs = qp.w[r];
        for (l, pv) in p.iter().enumerate() {
            rhs += qp.s[(r, l)] * pv;
        }
        if (lhs - rhs).abs() <= 1e-7 * (1.0 + rhs.abs()) {
            a.push(t);
        }
    }
    if a.len() > u_idx.len() {
        return None;
    }
    Some(a)
}
