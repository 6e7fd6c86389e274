//! The independent check of solutions (`oracle`): Clarabel on the OCP's QP, assembled sparsely,
//! against the tests' own dense assembly; and the check of an SQP solution, which must pass at
//! a converged solve and fail at one stopped short.
#![cfg(feature = "oracle")]

mod common;

use clarabel::solver::SolverStatus;
use common::demanding_state;
use mca_implicit::oracle::{check_solution, clarabel_solve};
use mca_implicit::{
    Guess, Mode, NmpcConfig, NmpcProblem, NmpcSettings, NmpcSolver, QpSolverKind, SolveStatus,
};
use mca_model::{ModelConfig, Output, State};
use proptest::prelude::*;

fn solver(max_iterations: u32) -> NmpcSolver {
    solver_with(max_iterations, QpSolverKind::Ipm)
}

fn solver_with(max_iterations: u32, qp_solver: QpSolverKind) -> NmpcSolver {
    let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
    let settings = NmpcSettings {
        mode: Mode::Sqp,
        max_iterations,
        qp_solver,
        ..NmpcSettings::from_config(&nmpc)
    };
    <NmpcSolver>::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// The sparse assembly and the tests' dense one (with its polish) give one optimum: the
    /// objectives agree, hard rows, soft rows and bounds alike.
    #[test]
    fn sparse_assembly_matches_the_dense_one(seed in 0u64..1_000_000, soft in any::<bool>()) {
        let qp = common::random_qp(seed, 6, soft, 3);
        let (obj, z, st) = common::clarabel_solve(&qp);
        let sol = clarabel_solve(&qp);
        if st == SolverStatus::PrimalInfeasible {
            prop_assert_eq!(sol.status, SolverStatus::PrimalInfeasible);
            return Ok(());
        }
        prop_assert_eq!(st, SolverStatus::Solved);
        prop_assert!(sol.solved(), "{:?}", sol.status);
        prop_assert!((sol.objective - obj).abs() <= 1e-7 * (1.0 + obj.abs()), "{} vs {}", sol.objective, obj);
        // strictly convex: one solution, which the two solves (the library's to 1e-10, the
        // tests' to 1e-12) find to their tolerances: on a random QP whose Hessian's eigenvalues
        // start at 0.1 they lay up to 1.2e-5 apart (seed 173111, soft, kept in the regressions
        // file; the objectives within 1e-7 as asserted); a wrong assembly is off by far more
        let err = z.iter().zip(&sol.z).fold(0.0f64, |m, (a, b)| m.max((a - b).amax()));
        prop_assert!(err <= 5e-5, "max difference {}", err);
    }
}

/// A converged solve passes the check; the same solve stopped after one SQP iteration fails it
/// by orders of magnitude.
#[test]
fn a_converged_solve_passes_and_a_short_one_fails() {
    let x0 = demanding_state();
    let window = vec![mca_model::planar(1.5, -1.0); 51];
    let mut s = solver(50);
    s.warm_start(&x0, Guess::Cold);
    let rep = s.solve(&x0, &window);
    assert_eq!(rep.status, SolveStatus::Converged);
    let c = check_solution(&mut s);
    assert!(c.solved);
    assert!((c.objective - rep.cost).abs() <= 1e-12 * (1.0 + rep.cost));
    assert!(c.suboptimality <= 1e-6, "{c:?}");
    assert!(c.first_input_step <= 1e-3, "{c:?}");

    let mut short = solver(1);
    short.warm_start(&x0, Guess::Cold);
    let rep = short.solve(&x0, &window);
    assert_eq!(rep.status, SolveStatus::MaxIterations);
    let c = check_solution(&mut short);
    assert!(c.solved);
    assert!(c.suboptimality >= 1e-3, "{c:?}");
}

/// Why the check lets a step within 1e-6 pass (docs/decisions.md D27): the active-set QP keeps
/// soft rows hard, and on the multi-event braking with a lateral reference of -0.8 times the
/// longitudinal (shift) some of its converged solutions end 1e-10 to 1e-9 outside a soft side,
/// where Clarabel's tiny step gains more than 1e-5 of the objective at the penalty's slope. Every
/// solution there passes the check's criterion, and such one-point cases occur.
#[test]
fn active_set_solutions_outside_a_soft_side_by_1e_9_are_one_point() {
    let cap = NmpcSettings::from_config(&NmpcConfig::default()).max_iterations;
    let mut s = solver_with(cap, QpSolverKind::ActiveSet);
    let model = mca_model::PlatformModel::new(&ModelConfig::default());
    let n = s.horizon();
    let refs: Vec<Output> = (0..800)
        .map(|k| {
            let v = mca_scenarios::multi_event(k as f64 * 0.01);
            mca_model::planar(v, -0.8 * v)
        })
        .collect();
    let mut x = State::zeros();
    let mut one_point = 0;
    for k in 0..700 {
        s.warm_start(&x, Guess::Shift);
        let rep = s.solve(&x, &refs[k..k + n + 1]);
        assert_eq!(rep.status, SolveStatus::Converged, "step {k}");
        if k >= 150 {
            let c = check_solution(&mut s);
            let step = c.max_input_step.max(c.max_state_step);
            assert!(c.suboptimality <= 1e-5 || step <= 1e-6, "step {k}: {c:?}");
            if c.suboptimality > 1e-5 {
                one_point += 1;
            }
        }
        x = model.step(&x, &s.input(0));
    }
    assert!(
        one_point > 0,
        "no active-set solution needed the step criterion"
    );
}
