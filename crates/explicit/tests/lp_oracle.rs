//! The dense LP solver against Clarabel on random bounded LPs, degenerate ones included.

use mca_explicit::lp::{maximize, maximize_clarabel, LpResult};
use proptest::prelude::*;

fn clarabel_max(c: &[f64], a: &[f64], b: &[f64]) -> Option<f64> {
    match maximize_clarabel(c, a, b) {
        LpResult::Optimal { value, .. } => Some(value),
        _ => None,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]
    #[test]
    fn lp_equals_clarabel(
        d in 2usize..7,
        rows in proptest::collection::vec(proptest::collection::vec(-3i32..4, 7), 1..30),
        rhs in proptest::collection::vec(-2i32..6, 30),
        c in proptest::collection::vec(-3i32..4, 7),
    ) {
        // small integers make degenerate vertices (several rows through one point) common
        let mut a = Vec::new();
        let mut b = Vec::new();
        for (i, r) in rows.iter().enumerate() {
            a.extend(r[..d].iter().map(|&v| v as f64));
            b.push(rhs[i] as f64 * 0.5);
        }
        for j in 0..d {
            let mut e = vec![0.0; d];
            e[j] = 1.0;
            a.extend_from_slice(&e);
            b.push(3.0);
            e[j] = -1.0;
            a.extend_from_slice(&e);
            b.push(3.0);
        }
        let c: Vec<f64> = c[..d].iter().map(|&v| v as f64).collect();
        let ours = maximize(&c, &a, &b);
        let theirs = clarabel_max(&c, &a, &b);
        match (ours, theirs) {
            (LpResult::Optimal { value, .. }, Some(v)) => prop_assert!((value - v).abs() <= 1e-6 * (1.0 + v.abs()), "{} vs {}", value, v),
            (LpResult::Infeasible, None) => {}
            (o, t) => prop_assert!(false, "ours {:?} theirs {:?}", o, t),
        }
    }
}
