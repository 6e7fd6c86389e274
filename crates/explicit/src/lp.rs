//! A small dense LP solver for the mpQP's many tiny LPs (Chebyshev balls, redundancy tests).
//!
//! Hand-written because the mpQP needs thousands of LPs of 5 to 12 variables per table: a general
//! solver's set-up dominates at that size. It solves `max c'x s.t. A x <= b` (x free) through its
//! dual `min b'y s.t. A'y = c, y >= 0` by the two-phase tableau simplex (Dantzig's rule, Bland's
//! rule after many pivots against cycling); the primal solution is the dual's equality
//! multipliers, read off the artificial columns.

/// Outcome of an LP.
#[derive(Clone, Debug, PartialEq)]
pub enum LpResult {
    /// An optimal point and the optimal value.
    Optimal {
        /// The maximiser.
        x: Vec<f64>,
        /// `c'x`.
        value: f64,
    },
    /// No point satisfies `A x <= b`.
    Infeasible,
    /// The objective is unbounded above (or the LP degenerate beyond this solver).
    Unbounded,
}

const TOL: f64 = 1e-10;

/// `max c'x s.t. A x <= b`, with `A` given row-major (`m` rows of `c.len()` entries).
pub fn maximize(c: &[f64], a: &[f64], b: &[f64]) -> LpResult {
    let d = c.len();
    let m = b.len();
    if a.len() != m * d {
        return LpResult::Unbounded;
    }
    // tableau: d rows, columns y (m), artificials (d), rhs
    let w = m + d + 1;
    let mut t = vec![0.0; d * w];
    let mut sign = vec![1.0; d];
    for j in 0..d {
        sign[j] = if c[j] < 0.0 { -1.0 } else { 1.0 };
        for i in 0..m {
            t[j * w + i] = sign[j] * a[i * d + j];
        }
        t[j * w + m + j] = 1.0;
        t[j * w + m + d] = sign[j] * c[j];
    }
    let mut basis: Vec<usize> = (m..m + d).collect();

    // phase 1: minimise the sum of the artificials
    let mut cost = vec![0.0; m + d];
    for v in cost.iter_mut().skip(m) {
        *v = 1.0;
    }
    if !simplex(&mut t, &mut basis, &cost, d, m, w, m + d) {
        return LpResult::Unbounded;
    }
    let infeas: f64 = (0..d)
        .filter(|&r| basis[r] >= m)
        .map(|r| t[r * w + m + d])
        .sum();
    let scale = 1.0 + c.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    if infeas > 1e-9 * scale {
        // the dual is infeasible: the primal is unbounded (or infeasible)
        return LpResult::Unbounded;
    }
    // drive artificials out of the basis where possible
    for r in 0..d {
        if basis[r] >= m {
            if let Some(col) = (0..m).find(|&col| t[r * w + col].abs() > 1e-9) {
                pivot(&mut t, &mut basis, d, w, r, col);
            }
        }
    }
    // phase 2: minimise b'y over the y columns only
    let mut cost2 = vec![0.0; m + d];
    cost2[..m].copy_from_slice(b);
    if !simplex(&mut t, &mut basis, &cost2, d, m, w, m) {
        // the dual is unbounded: the primal is infeasible
        return LpResult::Infeasible;
    }
    let mut x = vec![0.0; d];
    for (j, xj) in x.iter_mut().enumerate() {
        let mut pi = 0.0;
        for r in 0..d {
            pi += cost2[basis[r]] * t[r * w + m + j];
        }
        *xj = sign[j] * pi;
    }
    let value = c.iter().zip(&x).map(|(a, b)| a * b).sum();
    LpResult::Optimal { x, value }
}

fn pivot(t: &mut [f64], basis: &mut [usize], d: usize, w: usize, r: usize, col: usize) {
    let p = t[r * w + col];
    for v in &mut t[r * w..(r + 1) * w] {
        *v /= p;
    }
    for rr in 0..d {
        if rr == r {
            continue;
        }
        let f = t[rr * w + col];
        if f != 0.0 {
            for k in 0..w {
                t[rr * w + k] -= f * t[r * w + k];
            }
        }
    }
    basis[r] = col;
}

/// Minimises `cost' y` over the columns `0..enter_limit` from the current basis; false if
/// unbounded (or out of pivots).
fn simplex(
    t: &mut [f64],
    basis: &mut [usize],
    cost: &[f64],
    d: usize,
    m: usize,
    w: usize,
    enter_limit: usize,
) -> bool {
    let rhs = m + d;
    let max_pivots = 50 * (m + d) + 100;
    for it in 0..max_pivots {
        // reduced costs
        let mut enter = None;
        let mut best = -TOL;
        for col in 0..enter_limit {
            if basis.contains(&col) {
                continue;
            }
            let mut rc = cost[col];
            for r in 0..d {
                rc -= cost[basis[r]] * t[r * w + col];
            }
            if it > 10 * (m + d) {
                // Bland: the first improving column
                if rc < -TOL {
                    enter = Some(col);
                    break;
                }
            } else if rc < best {
                best = rc;
                enter = Some(col);
            }
        }
        let Some(col) = enter else {
            return true;
        };
        // ratio test
        let mut leave = None;
        let mut ratio = f64::INFINITY;
        for r in 0..d {
            let a = t[r * w + col];
            if a > 1e-12 {
                let q = t[r * w + rhs] / a;
                if q < ratio - 1e-14
                    || (q <= ratio + 1e-14 && leave.is_some_and(|l: usize| basis[r] < basis[l]))
                {
                    ratio = q;
                    leave = Some(r);
                }
            }
        }
        let Some(r) = leave else {
            return false;
        };
        pivot(t, basis, d, w, r, col);
    }
    false
}

/// The Chebyshev ball of `{x : A x <= b}` (rows need not be normalised): its centre and radius,
/// the radius capped at `cap`; `None` when the set is empty.
pub fn chebyshev(a: &[f64], b: &[f64], d: usize, cap: f64) -> Option<(Vec<f64>, f64)> {
    let m = b.len();
    let mut aa = Vec::with_capacity((m + 1) * (d + 1));
    let mut bb = Vec::with_capacity(m + 1);
    for i in 0..m {
        let row = &a[i * d..(i + 1) * d];
        let norm = row.iter().map(|v| v * v).sum::<f64>().sqrt();
        aa.extend_from_slice(row);
        aa.push(norm);
        bb.push(b[i]);
    }
    aa.extend(std::iter::repeat_n(0.0, d));
    aa.push(1.0);
    bb.push(cap);
    let mut c = vec![0.0; d + 1];
    c[d] = 1.0;
    match maximize(&c, &aa, &bb) {
        LpResult::Optimal { x, value } if value >= 0.0 => Some((x[..d].to_vec(), value)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_lp() {
        // max x + 2y s.t. x <= 1, y <= 2, -x <= 0, -y <= 0, x + y <= 2.5  -> (0.5, 2), 4.5
        let a = [1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0, -1.0, 1.0, 1.0];
        let b = [1.0, 2.0, 0.0, 0.0, 2.5];
        match maximize(&[1.0, 2.0], &a, &b) {
            LpResult::Optimal { x, value } => {
                assert!((value - 4.5).abs() < 1e-12);
                assert!((x[0] - 0.5).abs() < 1e-12 && (x[1] - 2.0).abs() < 1e-12);
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn negative_objective_and_free_variables() {
        // max -x - y s.t. -x <= 3, -y <= -1 (y >= 1), x >= -3  -> x = -3, y = 1, value 2
        let a = [-1.0, 0.0, 0.0, -1.0];
        let b = [3.0, -1.0];
        match maximize(&[-1.0, -1.0], &a, &b) {
            LpResult::Optimal { x, value } => {
                assert!((value - 2.0).abs() < 1e-12, "{value}");
                assert!((x[0] + 3.0).abs() < 1e-12 && (x[1] - 1.0).abs() < 1e-12);
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn infeasible_and_unbounded() {
        // x <= -1 and -x <= -1 (x >= 1)
        assert_eq!(
            maximize(&[1.0], &[1.0, -1.0], &[-1.0, -1.0]),
            LpResult::Infeasible
        );
        // max x s.t. -x <= 0
        assert_eq!(maximize(&[1.0], &[-1.0], &[0.0]), LpResult::Unbounded);
    }

    #[test]
    fn chebyshev_of_a_square() {
        // [-1, 3] x [0, 2]: radius 1, centre y = 1
        let a = [1.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0, -1.0];
        let b = [3.0, 1.0, 2.0, 0.0];
        let (c, r) = chebyshev(&a, &b, 2, 10.0).unwrap();
        assert!((r - 1.0).abs() < 1e-12);
        assert!((c[1] - 1.0).abs() < 1e-12 && c[0] >= 0.0 - 1e-12 && c[0] <= 2.0 + 1e-12);
        // empty
        assert!(chebyshev(&[1.0, -1.0], &[-1.0, -1.0], 1, 1.0).is_none());
    }
}
