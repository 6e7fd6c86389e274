//! Assembling the look-up table from the solved mpQP: half-planes and laws stored once, the k-d
//! tree over the regions' bounding boxes (by LPs). The table itself, its file format and its
//! point location are the online crate's ([`mca_table`]).

use mca_table::{LinearMpc, Node, Table, TableBlock, TableMeta, TableRegion};

use crate::lp::{maximize, LpResult};
use crate::mpqp::SolvedBlock;

/// Blocks with at most twice this many regions are searched in sequence; a tree's leaves hold
/// at most this many.
const LEAF_SIZE: usize = 8;

/// A vector (and an offset) rounded to 1e-9, for de-duplication.
fn key(v: &[f64], k: f64) -> Vec<i64> {
    v.iter()
        .chain(std::iter::once(&k))
        .map(|x| (x * 1e9).round() as i64)
        .collect()
}

/// The table of a solved mpQP.
pub fn assemble(mpc: &LinearMpc, solved: &[SolvedBlock], build_ms: f64) -> Table {
    let n_p = mpc.nx() + mpc.ny();
    let n_u = mpc.nu() * mpc.horizon;
    let mut lps = 0u64;
    let mut blocks = Vec::with_capacity(solved.len());
    for sb in solved {
        let np = sb.p_idx.len();
        let nu = sb.u_idx.len();
        let mut hp_index: std::collections::HashMap<Vec<i64>, i32> = Default::default();
        let mut law_index: std::collections::HashMap<Vec<i64>, u32> = Default::default();
        let mut b = TableBlock {
            p_idx: sb.p_idx.iter().map(|&i| i as u16).collect(),
            u_idx: sb.u_idx.iter().map(|&i| i as u16).collect(),
            centre: sb.centre.clone(),
            inv_half: sb.half_width.iter().map(|h| 1.0 / h).collect(),
            h: Vec::new(),
            k: Vec::new(),
            refs: Vec::new(),
            regions: Vec::new(),
            laws: Vec::new(),
            tree: Vec::new(),
            leaf_regions: Vec::new(),
        };
        for reg in &sb.regions {
            let start = b.refs.len() as u32;
            for (h, k, _) in &reg.halfplanes {
                let pos = key(h, *k);
                let neg: Vec<i64> = pos.iter().map(|v| -v).collect();
                let r = if let Some(&i) = hp_index.get(&pos) {
                    i
                } else if let Some(&i) = hp_index.get(&neg) {
                    -i
                } else {
                    b.h.extend_from_slice(h);
                    b.k.push(*k);
                    let i = b.k.len() as i32;
                    hp_index.insert(pos, i);
                    i
                };
                b.refs.push(r);
            }
            let mut law = Vec::with_capacity(nu * np + nu);
            for r in 0..nu {
                for c in 0..np {
                    law.push(reg.k_mat[(r, c)]);
                }
            }
            law.extend(reg.k_vec.iter());
            let lk = key(&law, 0.0);
            let li = *law_index.entry(lk).or_insert_with(|| {
                let i = (b.laws.len() / (nu * np + nu)) as u32;
                b.laws.extend_from_slice(&law);
                i
            });
            b.regions.push(TableRegion {
                start,
                len: b.refs.len() as u32 - start,
                law: li,
            });
        }
        if b.regions.len() > 2 * LEAF_SIZE {
            lps += build_tree(&mut b);
        }
        blocks.push(b);
    }
    let lps = lps + solved.iter().map(|b| b.lps as u64).sum::<u64>();
    Table {
        mpc: mpc.clone(),
        meta: TableMeta { build_ms, lps },
        n_p,
        n_u,
        blocks,
    }
}

/// The bounding box of a region, by LPs; returns the LP count.
fn bounding_box(blk: &TableBlock, ri: usize, lo: &mut [f64], hi: &mut [f64]) -> u64 {
    let np = blk.p_idx.len();
    let reg = &blk.regions[ri];
    let mut a = Vec::new();
    let mut b = Vec::new();
    for &r in &blk.refs[reg.start as usize..(reg.start + reg.len) as usize] {
        let i = (r.unsigned_abs() - 1) as usize;
        let s = if r > 0 { 1.0 } else { -1.0 };
        a.extend(blk.h[i * np..(i + 1) * np].iter().map(|v| s * v));
        b.push(s * blk.k[i]);
    }
    for t in 0..np {
        let mut e = vec![0.0; np];
        e[t] = 1.0;
        a.extend_from_slice(&e);
        b.push(1.0);
        e[t] = -1.0;
        a.extend_from_slice(&e);
        b.push(1.0);
    }
    for t in 0..np {
        let mut c = vec![0.0; np];
        c[t] = 1.0;
        hi[t] = match maximize(&c, &a, &b) {
            LpResult::Optimal { value, .. } => value,
            _ => 1.0,
        };
        c[t] = -1.0;
        lo[t] = match maximize(&c, &a, &b) {
            LpResult::Optimal { value, .. } => -value,
            _ => -1.0,
        };
    }
    2 * np as u64
}

/// Builds the k-d tree over the regions' bounding boxes; returns the LP count.
fn build_tree(blk: &mut TableBlock) -> u64 {
    let np = blk.p_idx.len();
    let n = blk.regions.len();
    let mut lo = vec![0.0; n * np];
    let mut hi = vec![0.0; n * np];
    let mut lps = 0;
    for ri in 0..n {
        let (l, h) = (
            &mut lo[ri * np..(ri + 1) * np],
            &mut hi[ri * np..(ri + 1) * np],
        );
        // split borrows: compute into temporaries
        let mut lt = vec![0.0; np];
        let mut ht = vec![0.0; np];
        lps += bounding_box(blk, ri, &mut lt, &mut ht);
        l.copy_from_slice(&lt);
        h.copy_from_slice(&ht);
    }
    let all: Vec<u32> = (0..n as u32).collect();
    let mut tree = Vec::new();
    let mut leaves = Vec::new();
    let bounds_lo = vec![-1.0; np];
    let bounds_hi = vec![1.0; np];
    build_node(
        &all,
        &lo,
        &hi,
        np,
        &bounds_lo,
        &bounds_hi,
        0,
        &mut tree,
        &mut leaves,
    );
    blk.tree = tree;
    blk.leaf_regions = leaves;
    lps
}

#[allow(clippy::too_many_arguments)]
fn build_node(
    regions: &[u32],
    lo: &[f64],
    hi: &[f64],
    np: usize,
    cell_lo: &[f64],
    cell_hi: &[f64],
    depth: usize,
    tree: &mut Vec<Node>,
    leaves: &mut Vec<u32>,
) -> u32 {
    let me = tree.len() as u32;
    tree.push(Node::Leaf { start: 0, len: 0 });
    let leaf = |tree: &mut Vec<Node>, leaves: &mut Vec<u32>| {
        let start = leaves.len() as u32;
        leaves.extend_from_slice(regions);
        tree[me as usize] = Node::Leaf {
            start,
            len: regions.len() as u32,
        };
        me
    };
    if regions.len() <= LEAF_SIZE || depth >= 24 {
        return leaf(tree, leaves);
    }
    // the axis and value (a median of box ends) that best balance the two sides
    let mut best: Option<(usize, f64, usize)> = None;
    for axis in 0..np {
        let mut ends: Vec<f64> = regions
            .iter()
            .flat_map(|&r| [lo[r as usize * np + axis], hi[r as usize * np + axis]])
            .filter(|v| *v > cell_lo[axis] && *v < cell_hi[axis])
            .collect();
        if ends.is_empty() {
            continue;
        }
        ends.sort_by(f64::total_cmp);
        let value = ends[ends.len() / 2];
        let left = regions
            .iter()
            .filter(|&&r| lo[r as usize * np + axis] <= value)
            .count();
        let right = regions
            .iter()
            .filter(|&&r| hi[r as usize * np + axis] > value)
            .count();
        let cost = left.max(right);
        if best.is_none_or(|b| cost < b.2) {
            best = Some((axis, value, cost));
        }
    }
    let Some((axis, value, cost)) = best else {
        return leaf(tree, leaves);
    };
    // a split must leave each side with less than 31/32 of the regions: with overlapping
    // bounding boxes a split that separates almost nothing duplicates them all (a million
    // nodes, 204 MB, at Np_e = 4 on the default box; docs/decisions.md D16)
    if 32 * cost >= 31 * regions.len() {
        return leaf(tree, leaves);
    }
    let left: Vec<u32> = regions
        .iter()
        .copied()
        .filter(|&r| lo[r as usize * np + axis] <= value)
        .collect();
    let right: Vec<u32> = regions
        .iter()
        .copied()
        .filter(|&r| hi[r as usize * np + axis] > value)
        .collect();
    let mut lhi = cell_hi.to_vec();
    lhi[axis] = value;
    let mut rlo = cell_lo.to_vec();
    rlo[axis] = value;
    let l = build_node(&left, lo, hi, np, cell_lo, &lhi, depth + 1, tree, leaves);
    let r = build_node(&right, lo, hi, np, &rlo, cell_hi, depth + 1, tree, leaves);
    tree[me as usize] = Node::Split {
        axis: axis as u16,
        value,
        left: l,
        right: r,
    };
    me
}
