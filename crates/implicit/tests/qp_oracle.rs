//! The Riccati interior-point QP solver against Clarabel on random OCP-structured QPs.

mod common;

use clarabel::solver::SolverStatus;
use common::{check_against_clarabel, clarabel_solve, feasible_qp, random_qp};
use mca_implicit::qp::{QpStatus, VecZ};
use mca_implicit::{IpmSettings, RiccatiIpm};
use proptest::prelude::*;

/// Tight settings: near-degenerate active rows make the solution error about `sqrt(mu)`, so a
/// 1e-6 comparison needs `mu` near 1e-13 (the defaults stop at 1e-10, ample for the SQP).
fn tight() -> IpmSettings {
    IpmSettings {
        tol_mu: 1e-13,
        ..IpmSettings::default()
    }
}

fn solve_ipm(qp: &mca_implicit::OcpQp) -> (mca_implicit::QpInfo, Vec<VecZ>) {
    solve_ipm_with(qp, tight())
}

fn solve_ipm_with(
    qp: &mca_implicit::OcpQp,
    settings: IpmSettings,
) -> (mca_implicit::QpInfo, Vec<VecZ>) {
    let mut ipm = <RiccatiIpm>::new(qp.horizon(), &qp.a, &qp.bm, settings);
    let rep = ipm.solve(qp, None);
    let zs = (0..=qp.horizon()).map(|k| ipm.solution().z[k]).collect();
    (rep, zs)
}

/// Relative 1e-6 agreement with Clarabel (the requirement), objective to 1e-6.
///
/// `1e-13` is beyond what the method reaches on every QP: on about one random QP in 3000 the
/// barrier weights (1e13) cost the Newton systems the digits the last iterations need, the
/// stationarity residual grows as `mu` falls and the solve ends not solved (`NonFinite` where
/// the factorisation fails, `MaxIterations`), never with a wrong point reported solved. Such a
/// QP is solved again to `1e-11` (the SQP's QPs stop at 1e-10) and must then meet the same
/// 1e-6 (seed 7418631098755534223 in the regressions file: 3.7e-7 off at 1e-11). A solve that
/// ends `AlmostSolved` is held to the distance its objective certifies instead
/// ([`degenerate_cases_at_the_accuracy_limit_say_so`]).
fn check(seed: u64, n: usize, soft: bool, rows: usize) -> Result<(), TestCaseError> {
    let qp = random_qp(seed, n, soft, rows);
    let (mut rep, mut z) = solve_ipm(&qp);
    if matches!(rep.status, QpStatus::NonFinite | QpStatus::MaxIterations) {
        (rep, z) = solve_ipm_with(
            &qp,
            IpmSettings {
                tol_mu: 1e-11,
                ..IpmSettings::default()
            },
        );
    }
    check_against_clarabel(&qp, &rep, &z, 1e-6)?;
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn hard_rows_equal_clarabel(seed in any::<u64>()) {
        check(seed, 8, false, 6)?;
    }

    #[test]
    fn soft_rows_equal_clarabel(seed in any::<u64>()) {
        check(seed, 8, true, 10)?;
    }
}

#[test]
fn some_rows_are_active() {
    // guard that the random problems exercise the inequality handling
    let qp = feasible_qp(7, 8, false, 6);
    let (_, z) = solve_ipm(&qp);
    let mut active = 0;
    for (k, st) in qp.stages.iter().enumerate() {
        for (_, d) in st.sides() {
            if st.side_value(&d, &z[k]).abs() < 1e-6 {
                active += 1;
            }
        }
    }
    assert!(active >= 3, "only {active} active rows");
}

#[test]
fn infeasible_problem_is_detected() {
    use mca_implicit::qp::QpRow;
    for seed in 0..5u64 {
        let mut qp = random_qp(seed, 6, false, 2);
        // x_3[0] >= 1e3 cannot be reached with |u| <= 1.3 from |x0| <= 1 in three steps
        let st = &mut qp.stages[3];
        assert!(st.push_row(QpRow::upper(&[(0, -1.0)], -1e3, false)));
        let (rep, _) = solve_ipm(&qp);
        let (_, _, cst) = clarabel_solve(&qp);
        assert_eq!(cst, SolverStatus::PrimalInfeasible);
        assert_eq!(rep.status, QpStatus::Infeasible, "seed {seed}: {rep:?}");
    }
}

/// A random QP of 3 states and 2 inputs that Clarabel finds infeasible (seed
/// 9949628783732660365 of `other_dimensions_equal_clarabel`): the
/// multipliers diverge to 1.3e8 over 15 iterations, below the 1e9 that reports infeasibility,
/// and then the factorisation fails. The interior point says `Infeasible` there, as it does at
/// its cap with multipliers beyond `sqrt(1e9)` (it said `NonFinite`).
#[test]
fn a_factorisation_failing_as_the_multipliers_diverge_says_infeasible() {
    let seed = 9_949_628_783_732_660_365;
    let qp = common::random_qp_of::<3, 2, 5>(seed, 8, false, 4);
    assert_eq!(clarabel_solve(&qp).2, SolverStatus::PrimalInfeasible);
    let mut ipm = RiccatiIpm::<3, 2, 5>::new(qp.horizon(), &qp.a, &qp.bm, tight());
    let rep = ipm.solve(&qp, None);
    assert_eq!(rep.status, QpStatus::Infeasible, "{rep:?}");
}

/// The known limit: on near-degenerate random QPs with soft rows the IPM may not reach `mu`
/// 1e-13 (below it the barrier weights of 1e13 leave each step's multipliers few digits, and
/// refinement does not recover them). Seed 11919590078511108179 (about one random QP in
/// 20 000) ends 3.1e-6 relative from Clarabel's solution, beyond the 1e-6 asked of a solved QP,
/// and the IPM says so: it ends `AlmostSolved` (its best iterate, within the acceptable level),
/// its point within what its objective certifies (`check_against_clarabel`). Seed
/// 5517634010490801484, once 1.24e-6 off, now ends
/// `Solved` and meets the 1e-6.
#[test]
fn degenerate_cases_at_the_accuracy_limit_say_so() {
    let seed = 11_919_590_078_511_108_179;
    let (rep, _) = solve_ipm(&random_qp(seed, 8, true, 10));
    assert_eq!(rep.status, QpStatus::AlmostSolved, "{rep:?}");
    check(seed, 8, true, 10).unwrap();
    let seed = 5_517_634_010_490_801_484;
    let (rep, _) = solve_ipm(&random_qp(seed, 8, true, 10));
    assert_eq!(rep.status, QpStatus::Solved, "{rep:?}");
    check(seed, 8, true, 10).unwrap();
}

/// A start of a solve: the primal steps, the row multipliers by slot, the transition
/// multipliers.
type Start = (
    Vec<VecZ>,
    Vec<[f64; mca_implicit::qp::MAX_SIDES]>,
    Vec<nalgebra::SVector<f64, { mca_model::NX4 }>>,
);

/// The starts the warm solves are tried from, by name: the QP's own solution, a neighbouring
/// QP's (gradients moved by a tenth, the next SQP iteration's), the own duals of the first
/// three stages only (the rest from the default multipliers), and starts that are no guess at
/// all (zeros, huge, negative, not finite). `ipm` is left having solved the neighbour.
fn starts(qp: &mca_implicit::OcpQp, ipm: &mut RiccatiIpm) -> Vec<(&'static str, Start)> {
    let n = qp.horizon();
    let solved = |ipm: &RiccatiIpm| -> Start {
        (
            ipm.solution().z.clone(),
            ipm.solution().lambda.clone(),
            ipm.solution().pi.clone(),
        )
    };
    let _ = ipm.solve(qp, None);
    let own = solved(ipm);
    let mut near = qp.clone();
    for st in near.stages.iter_mut() {
        st.g *= 1.1;
    }
    let _ = ipm.solve(&near, None);
    let neighbour = solved(ipm);
    let junk = |v: f64| -> Start {
        (
            vec![VecZ::zeros(); n + 1],
            vec![[v; mca_implicit::qp::MAX_SIDES]; n + 1],
            vec![nalgebra::SVector::<f64, { mca_model::NX4 }>::repeat(v); n + 1],
        )
    };
    let short = (
        vec![VecZ::zeros(); n + 1],
        own.1[..3].to_vec(),
        own.2[..3].to_vec(),
    );
    vec![
        ("own", own),
        ("short", short),
        ("neighbour", neighbour),
        ("zeros", junk(0.0)),
        ("huge", junk(1e12)),
        ("negative", junk(-5.0)),
        ("nan", junk(f64::NAN)),
    ]
}

/// A solve started from given multipliers (`RiccatiIpm::set_duals`, the SQP's later QPs,
/// docs/decisions.md D31) reaches Clarabel's solution from every start: the duals of the QP's
/// own solution, of a perturbed QP's solution, of only its first stages, and starts that are no
/// guess at all (zeros, huge, negative, not finite); and from its own solution it needs fewer
/// iterations than cold.
fn warm_check(seed: u64, soft: bool) -> Result<(), TestCaseError> {
    let n = 8;
    let qp = feasible_qp(seed, n, soft, 6);
    let (cold, _) = solve_ipm(&qp);
    let mut ipm = <RiccatiIpm>::new(n, &qp.a, &qp.bm, tight());
    // the SQP's QPs are in step form: near a solution the zero step is nearly optimal; here the
    // primal start of "own" is the solution the duals come from
    let starts = starts(&qp, &mut ipm);
    for (what, (z0, lam, pi)) in starts {
        for (k, z) in z0.iter().enumerate() {
            ipm.set_primal(k, z);
        }
        ipm.set_duals(&lam, &pi, 1e-6);
        let rep = ipm.solve(&qp, None);
        let z: Vec<VecZ> = (0..=n).map(|k| ipm.solution().z[k]).collect();
        check_against_clarabel(&qp, &rep, &z, 1e-6)
            .map_err(|e| TestCaseError::fail(format!("start {what}: {e}")))?;
        if what == "own" {
            prop_assert!(
                rep.iterations < cold.iterations,
                "from its own duals {} iterations, cold {}",
                rep.iterations,
                cold.iterations
            );
        }
    }
    // the warm start is for one solve: the next starts cold again
    for k in 0..=n {
        ipm.set_primal(k, &VecZ::zeros());
    }
    let again = ipm.solve(&qp, None);
    prop_assert_eq!(again.iterations, cold.iterations);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    #[test]
    fn warm_started_solves_equal_clarabel(seed in any::<u64>(), soft in any::<bool>()) {
        warm_check(seed, soft)?;
    }
}

/// A solve started from the cold start but for the sides on their bounds at the zero step,
/// which take given multipliers (`RiccatiIpm::set_duals_on_bounds`, rti's first QP,
/// docs/decisions.md D80), reaches Clarabel's solution from every start: the duals of the QP's
/// own solution, of a neighbouring QP's, of only its first stages, and starts that are no guess
/// at all (zeros, huge, negative, not finite); the start is for one solve only.
fn on_bounds_check(seed: u64, soft: bool) -> Result<(), TestCaseError> {
    let n = 8;
    let qp = feasible_qp(seed, n, soft, 6);
    let (cold, _) = solve_ipm(&qp);
    let mut ipm = <RiccatiIpm>::new(n, &qp.a, &qp.bm, tight());
    let starts = starts(&qp, &mut ipm);
    for (what, (_, lam, pi)) in starts {
        for k in 0..=n {
            ipm.set_primal(k, &VecZ::zeros());
        }
        ipm.set_duals_on_bounds(&lam, &pi);
        let rep = ipm.solve(&qp, None);
        let z: Vec<VecZ> = (0..=n).map(|k| ipm.solution().z[k]).collect();
        check_against_clarabel(&qp, &rep, &z, 1e-6)
            .map_err(|e| TestCaseError::fail(format!("start {what}: {e}")))?;
    }
    for k in 0..=n {
        ipm.set_primal(k, &VecZ::zeros());
    }
    let again = ipm.solve(&qp, None);
    prop_assert_eq!(again.iterations, cold.iterations);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    #[test]
    fn solves_started_from_the_duals_on_the_bounds_equal_clarabel(
        seed in any::<u64>(),
        soft in any::<bool>(),
    ) {
        on_bounds_check(seed, soft)?;
    }
}
