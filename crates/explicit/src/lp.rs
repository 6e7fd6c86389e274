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
    if a.len() != m * d || !a.iter().chain(b).chain(c).all(|v| v.is_finite()) {
        return LpResult::Unbounded;
    }
    // where every variable has a coordinate bound of the objective's sign, those rows are a
    // dual-feasible basis to start the dual simplex from (every LP of a critical region)
    let mut start = Vec::with_capacity(d);
    for j in 0..d {
        let want = if c[j] < 0.0 { -1.0 } else { 1.0 };
        let row = (0..m).find(|&i| {
            let r = &a[i * d..(i + 1) * d];
            r[j] * want > 0.0 && r.iter().enumerate().all(|(k, v)| k == j || *v == 0.0)
        });
        match row {
            Some(i) => start.push(i),
            None => break,
        }
    }
    if start.len() == d {
        return finish(c, a, b, &mut start);
    }
    maximize_tableau(c, a, b)
}

/// Runs the dual simplex from a dual-feasible basis and checks the result.
fn finish(c: &[f64], a: &[f64], b: &[f64], rows: &mut [usize]) -> LpResult {
    match dual_simplex(c, a, b, rows) {
        Some(Some(x)) => {
            let value = c.iter().zip(&x).map(|(a, b)| a * b).sum();
            LpResult::Optimal { x, value }
        }
        Some(None) => LpResult::Infeasible,
        None => LpResult::Unbounded,
    }
}

/// The general path: a tableau phase 1 for a dual-feasible basis, then the dual simplex.
fn maximize_tableau(c: &[f64], a: &[f64], b: &[f64]) -> LpResult {
    let d = c.len();
    let m = b.len();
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
    // phase 2: the dual simplex on the primal from phase 1's basis, with every quantity
    // computed from the original data (an LU of the d x d basis per pivot): the tableau's
    // inverse drifts in thin regions bounded by nearly opposite rows, and its reduced costs then
    // call a vertex optimal that is not even feasible.
    let mut rows: Vec<usize> = basis.iter().copied().filter(|&i| i < m).collect();
    let dual_feasible = rows.len() == d && {
        let ab = nalgebra::DMatrix::from_fn(d, d, |r, col| a[rows[r] * d + col]);
        let cv = nalgebra::DVector::from_column_slice(c);
        ab.transpose()
            .lu()
            .solve(&cv)
            .is_some_and(|y| y.iter().all(|v| *v >= -1e-9 * scale))
    };
    let x = if dual_feasible {
        match dual_simplex(c, a, b, &mut rows) {
            Some(Some(x)) => x,
            Some(None) => return LpResult::Infeasible,
            None => return LpResult::Unbounded,
        }
    } else {
        // an artificial stayed basic (a redundant equality): finish on the tableau
        let mut cost2 = vec![0.0; m + d];
        cost2[..m].copy_from_slice(b);
        if !simplex(&mut t, &mut basis, &cost2, d, m, w, m) {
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
        x
    };
    // a safety net against numerical trouble: the point must satisfy the rows
    let bscale = 1.0 + b.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    for i in 0..m {
        let lhs: f64 = (0..d).map(|j| a[i * d + j] * x[j]).sum();
        if lhs > b[i] + 1e-7 * bscale {
            return LpResult::Unbounded;
        }
    }
    let value = c.iter().zip(&x).map(|(a, b)| a * b).sum();
    LpResult::Optimal { x, value }
}

/// The dual simplex method on `max c'x s.t. A x <= b` from a dual-feasible basis `rows` (d
/// rows whose multipliers `A_rows^-T c` are nonnegative). `Some(Some(x))`: optimal; `Some(None)`:
/// infeasible; `None`: numerical failure.
fn dual_simplex(c: &[f64], a: &[f64], b: &[f64], rows: &mut [usize]) -> Option<Option<Vec<f64>>> {
    use nalgebra::{DMatrix, DVector};
    let d = c.len();
    let m = b.len();
    let cv = DVector::from_column_slice(c);
    let max_it = 20 * (m + d) + 50;
    for it in 0..max_it {
        let ab = DMatrix::from_fn(d, d, |r, col| a[rows[r] * d + col]);
        let bb = DVector::from_fn(d, |r, _| b[rows[r]]);
        let lu = ab.clone().lu();
        let x = lu.solve(&bb)?;
        let y = ab.transpose().lu().solve(&cv)?;
        if !x.iter().chain(y.iter()).all(|v| v.is_finite()) {
            return None;
        }
        // the row to enter: most violated (the first violated after many pivots: Bland)
        // (each row's tolerance is relative to its own offset: one far-away row must not
        // blunt the test of the others)
        let mut enter = None;
        let mut worst = 0.0;
        for i in 0..m {
            if rows.contains(&i) {
                continue;
            }
            let v: f64 = (0..d).map(|j| a[i * d + j] * x[j]).sum::<f64>() - b[i];
            if v > 1e-10 * (1.0 + b[i].abs()) && v > worst {
                enter = Some(i);
                if it > 10 * (m + d) {
                    break;
                }
                worst = v;
            }
        }
        let Some(j) = enter else {
            return Some(Some(x.iter().copied().collect()));
        };
        // A_j = v' A_rows: the multipliers move as y - t v
        let aj = DVector::from_fn(d, |col, _| a[j * d + col]);
        let v = ab.transpose().lu().solve(&aj)?;
        let mut leave = None;
        let mut ratio = f64::INFINITY;
        for k in 0..d {
            if v[k] > 1e-12 {
                let q = y[k].max(0.0) / v[k];
                if q < ratio - 1e-15
                    || (q <= ratio + 1e-15 && leave.is_some_and(|l: usize| rows[k] < rows[l]))
                {
                    ratio = q;
                    leave = Some(k);
                }
            }
        }
        let Some(k) = leave else {
            return Some(None);
        };
        rows[k] = j;
    }
    None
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
        // ratio test; an artificial still basic (at zero) leaves first wherever the entering
        // column touches its row, so that the equalities stay satisfied
        let mut leave = None;
        let mut ratio = f64::INFINITY;
        if enter_limit == m {
            leave = (0..d).find(|&r| basis[r] >= m && t[r * w + col].abs() > 1e-12);
            if leave.is_some() {
                ratio = 0.0;
            }
        }
        for r in 0..d {
            if leave.is_some() && ratio == 0.0 {
                break;
            }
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
    // a dual-feasible start: the cap row and, per coordinate, a row `q_j + r <= ..` (y = e_cap)
    let mut start: Vec<usize> = (0..d)
        .filter_map(|j| {
            (0..m).find(|&i| {
                let r = &a[i * d..(i + 1) * d];
                r[j] > 0.0 && r.iter().enumerate().all(|(k, v)| k == j || *v == 0.0)
            })
        })
        .collect();
    let result = if start.len() == d {
        start.push(m);
        finish(&c, &aa, &bb, &mut start)
    } else {
        maximize(&c, &aa, &bb)
    };
    match result {
        LpResult::Optimal { x, value } if value >= 0.0 => Some((x[..d].to_vec(), value)),
        _ => None,
    }
}

/// `max c'x s.t. A x <= b` by Clarabel, for the few LPs where robustness matters more than
/// speed (redundancy of the mpQP's constraints in the joint space of inputs and parameters).
pub fn maximize_clarabel(c: &[f64], a: &[f64], b: &[f64]) -> LpResult {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    };
    let d = c.len();
    let m = b.len();
    let mut colptr = vec![0];
    let mut rowval = vec![];
    let mut nzval = vec![];
    for j in 0..d {
        for i in 0..m {
            if a[i * d + j] != 0.0 {
                rowval.push(i);
                nzval.push(a[i * d + j]);
            }
        }
        colptr.push(rowval.len());
    }
    let am = CscMatrix::new(m, d, colptr, rowval, nzval);
    let p = CscMatrix::<f64>::zeros((d, d));
    let q: Vec<f64> = c.iter().map(|v| -v).collect();
    let Ok(settings) = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .build()
    else {
        return LpResult::Unbounded;
    };
    let Ok(mut solver) = DefaultSolver::new(
        &p,
        &q,
        &am,
        b,
        &[SupportedConeT::NonnegativeConeT(m)],
        settings,
    ) else {
        return LpResult::Unbounded;
    };
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => LpResult::Optimal {
            x: solver.solution.x.clone(),
            value: -solver.solution.obj_val,
        },
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            LpResult::Infeasible
        }
        _ => LpResult::Unbounded,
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

    #[test]
    fn regression_chebyshev_of_a_thin_region() {
        // a critical region of the paper's table whose Chebyshev LP was once reported unbounded
        let a = vec![
            -0.0005652352086158765,
            -0.1847029061095323,
            -0.9577485130764114,
            -0.09311443877131775,
            -0.19982993763717574,
            0.010832697683265115,
            0.9999413246090507,
            -7.823888619688725e-14,
            -7.606558380252926e-15,
            2.4372220575464598e-14,
            -0.00046336753187442657,
            -0.17108955023056333,
            -0.960245808552884,
            -0.09335723138708592,
            -0.19985135875642726,
            0.010832697683264681,
            0.9999413246090507,
            0.0,
            0.0,
            0.0,
            -0.010832697683264681,
            -0.9999413246090507,
            0.0,
            0.0,
            0.0,
            -0.0006838049198838461,
            -0.04208030276208418,
            0.9447084125354004,
            0.3214632792655181,
            -0.04915440874414054,
            0.0006838049198838461,
            0.04208030276208418,
            -0.9447084125354004,
            -0.3214632792655181,
            0.04915440874414054,
            -0.010832697683265148,
            -0.9999413246090507,
            7.823888619688778e-14,
            7.606558380252978e-15,
            -2.4372220575464765e-14,
            0.010832697683265148,
            0.9999413246090507,
            -7.823888619688778e-14,
            -7.606558380252978e-15,
            2.4372220575464765e-14,
            -0.0004797911124170451,
            -0.02952560691797295,
            -0.9942807231565985,
            -0.09666618141800264,
            -0.03448914707364107,
            0.0004797911124170451,
            0.02952560691797295,
            0.9942807231565985,
            0.09666618141800264,
            0.03448914707364107,
            0.00400079927654676,
            0.2462030324028768,
            -0.921215155452305,
            -0.08956258455786324,
            0.2875921439349098,
            -0.00400079927654676,
            -0.2462030324028768,
            0.921215155452305,
            0.08956258455786324,
            -0.2875921439349098,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.0,
        ];
        let b = vec![
            -0.08044178432140277,
            -0.9674432315592647,
            -0.09382059891896039,
            1.0107740222923087,
            0.989108626925779,
            0.3207794743456342,
            0.5976870378415603,
            0.989108626925801,
            -0.9674432315592715,
            0.18508475357392734,
            0.37937669863476675,
            0.6989104955335459,
            0.8700340660961792,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
        ];
        let r = chebyshev(&a, &b, 5, 1.0);
        assert!(r.as_ref().is_some_and(|(_, r)| *r > 1e-7), "{r:?}");
    }

    #[test]
    fn regression_chebyshev_of_a_region_with_nearly_parallel_rows() {
        let a = vec![
            -0.0006521944369569673,
            -0.1847028963325814,
            0.9577484623795363,
            0.0931144338424549,
            0.1998299270594998,
            0.012499023551925137,
            0.9999218841540816,
            7.823736510809282e-14,
            7.606410496620135e-15,
            -2.4371746740605554e-14,
            -0.000534654825451119,
            -0.17108954414436656,
            0.9602457743939016,
            0.09335722806607374,
            0.19985135164708195,
            0.012499023551925443,
            0.9999218841540815,
            0.0,
            0.0,
            0.0,
            -0.012499023551925443,
            -0.9999218841540815,
            0.0,
            0.0,
            0.0,
            0.0007890056156644667,
            0.04208029950210689,
            0.9447083393484752,
            0.3214632543616338,
            -0.04915440493612953,
            -0.0007890056156644667,
            -0.04208029950210689,
            -0.9447083393484752,
            -0.3214632543616338,
            0.04915440493612953,
            -0.012499023551925715,
            -0.9999218841540815,
            -7.823736510809335e-14,
            -7.606410496620187e-15,
            2.437174674060572e-14,
            0.012499023551925715,
            0.9999218841540815,
            7.823736510809335e-14,
            7.606410496620187e-15,
            -2.437174674060572e-14,
            0.0005536051085977094,
            0.029525605791879232,
            -0.9942806852351672,
            -0.09666617773119682,
            -0.0344891457582401,
            -0.0005536051085977094,
            -0.029525605791879232,
            0.9942806852351672,
            0.09666617773119682,
            0.0344891457582401,
            -0.004616294615400939,
            -0.2462023794880622,
            -0.9212127124481854,
            -0.08956234704357383,
            0.2875913812587985,
            0.004616294615400939,
            0.2462023794880622,
            0.9212127124481854,
            0.08956234704357383,
            -0.2875913812587985,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.0,
        ];
        let b = vec![
            -0.08058932462576213,
            -0.9624248134983114,
            -0.09389188289152493,
            1.012420907705999,
            0.9874228606021503,
            0.5977921922872702,
            0.3206742487459692,
            0.9874228606021687,
            -0.9624248134983162,
            0.37945049817998533,
            0.18501093250039616,
            0.8694162528723394,
            0.6995241480159944,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
            1.0,
        ];
        let d = 5;
        let m = b.len();
        let mut aa = Vec::new();
        let mut bb = Vec::new();
        for i in 0..m {
            let row = &a[i * d..(i + 1) * d];
            aa.extend_from_slice(row);
            aa.push(row.iter().map(|v| v * v).sum::<f64>().sqrt());
            bb.push(b[i]);
        }
        aa.extend(std::iter::repeat_n(0.0, d));
        aa.push(1.0);
        bb.push(1.0);
        let mut c = vec![0.0; d + 1];
        c[d] = 1.0;
        let r = maximize(&c, &aa, &bb);
        assert!(
            matches!(r, LpResult::Optimal { value, .. } if value > 1e-7),
            "{r:?}"
        );
    }
}
