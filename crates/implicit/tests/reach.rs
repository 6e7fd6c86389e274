//! Leaving the unreachable constraints out of the QPs (docs/decisions.md D32) changes no
//! solution: the SQP with and without it reaches the same point from random states (inside the
//! limits and out of them) under random references, and where it leaves a constraint out, that
//! constraint holds at the solution.

mod common;

use common::{inside_limits, state_from_draws};
use mca_implicit::qp::QpStage;
use mca_implicit::{
    Guess, Mode, NmpcConfig, NmpcProblem, NmpcSettings, NmpcSolver, RowKind, SolveStatus,
};
use mca_model::{ix, Constraints, ModelConfig, Output, State, StateConstraint};

/// The SQP solver, with or without the leaving out, converged to the KKT tolerance `tol`.
fn solver(leave_out: bool, tol: f64) -> NmpcSolver {
    let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
    let settings = NmpcSettings {
        mode: Mode::Sqp,
        leave_out_unreachable: leave_out,
        tol,
        ..NmpcSettings::from_config(&nmpc)
    };
    <NmpcSolver>::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap()
}

/// The largest violation of any state constraint along the solver's planned states, in each
/// constraint's unit.
fn plan_violation(s: &NmpcSolver) -> f64 {
    let cons = Constraints::new(&ModelConfig::default());
    (1..s.states().len())
        .flat_map(|k| StateConstraint::ALL.map(|c| cons.eval(c, &s.state(k)).1))
        .fold(0.0, f64::max)
}

proptest::proptest! {
    #![proptest_config(proptest::test_runner::Config {
        cases: 24,
        ..proptest::test_runner::Config::default()
    })]

    /// The SQP with the unreachable constraints left out ends where the SQP with every
    /// constraint ends: the same objective and the same violations, and from a state inside
    /// the limits the same commanded input (the QPs' solutions are the same, so the iterates
    /// differ only by the interior point's inexactness); one step on from the shifted solution
    /// the same again. (Far outside the limits the L1 penalties make the optimum flat in some
    /// inputs: equal objectives to 1e-15 with inputs 7e-4 apart were seen there.)
    #[test]
    fn leaving_out_changes_no_solution(
        d in proptest::array::uniform12(0.0f64..1.0),
        grow in proptest::prop_oneof![proptest::strategy::Just(1.0), 1.0f64..1.5],
        level in proptest::array::uniform2(-3.0f64..3.0),
        ramp in proptest::array::uniform2(-2.0f64..2.0),
    ) {
        let x0 = state_from_draws(&d, grow);
        let window: Vec<Output> = (0..52)
            .map(|k| {
                let t = k as f64 * 0.01;
                mca_model::planar(level[0] + ramp[0] * t, level[1] + ramp[1] * t)
            })
            .collect();
        // From a state inside the limits the inputs are compared, and the optimum is flat in
        // them (their weight is 1e-3): at the default KKT tolerance 1e-6 two solves of one
        // problem stopped with commanded inputs 8.3e-4 of their bounds apart, objectives 1.1e-9
        // apart (the seed kept in the regressions file); at 1e-8 they lay at most 8e-6 apart
        // in 900 cases. So those solve to 1e-8, and the inputs are compared only there. (At 1e-9 one solve from inside the limits reached the 200-iteration
        // cap with its complementarity stuck at 1.7e-9; far outside, where the L1 penalties
        // dominate, the merit's rounding stalled solves short of 1e-8: the default holds there.)
        let tight = inside_limits(&x0);
        let tol = if tight { 1e-8 } else { NmpcConfig::default().tol };
        let (mut with, mut without) = (solver(true, tol), solver(false, tol));
        let mut x = x0;
        let mut left_out = 0;
        for step in 0..2 {
            let guess = if step == 0 { Guess::Cold } else { Guess::Shift };
            let mut reps = Vec::new();
            for s in [&mut with, &mut without] {
                s.warm_start(&x, guess);
                reps.push(s.solve(&x, &window[step..step + 51]));
            }
            for rep in &reps {
                proptest::prop_assert_eq!(rep.status, SolveStatus::Converged, "step {}: {:?}", step, reps);
            }
            left_out += with.left_out();
            proptest::prop_assert_eq!(without.left_out(), 0);
            let dcost = (reps[0].cost - reps[1].cost).abs() / (1.0 + reps[1].cost.abs());
            // a complementarity residual just under 1e-6 left one objective 2.4e-9 above the other
            proptest::prop_assert!(dcost < 1e-7, "step {}: objectives {:?}", step, reps);
            let (vw, vo) = (plan_violation(&with), plan_violation(&without));
            proptest::prop_assert!((vw - vo).abs() < 1e-6, "violations {:e} {:e}", vw, vo);
            if tight && inside_limits(&x) {
                // each input's difference as a share of its bound: the commanded one (stage 0)
                // and the plan's largest. Both solves converged to the scaled KKT residual 1e-6
                // from the same guess, which leaves the inputs (weight 1e-3) some freedom: up
                // to 7e-6 of their bounds for the commanded one (seen), more for the plan's last
                // ones, which barely move the cost (one step of lag to the horizon's end); with
                // the tolerance 1e-7 they lay 3e-4 apart where the commanded inputs agreed to
                // 3e-9 and the objectives to 1e-11. A constraint wrongly left out moves the
                // inputs by its multiplier over that weight and shows in the objective.
                let lim = with.problem().limits().u;
                let share = |k: usize| {
                    (0..4)
                        .map(|j| (with.inputs()[k][j] - without.inputs()[k][j]).abs() / lim[j].max)
                        .fold(0.0, f64::max)
                };
                let du0 = share(0);
                let du = (0..with.inputs().len()).map(share).fold(0.0, f64::max);
                proptest::prop_assert!(du0 < 5e-5 && du < 1e-3, "step {}: du0 {:e} du {:e}", step, du0, du);
            }
            x = with.problem().model.step(&x, &with.input(0));
        }
        // something was left out (the speed and acceleration bounds at least)
        proptest::prop_assert!(left_out > 0);
    }
}

/// A case CI's fixed seed found: from a state far outside the limits
/// (cost 36 930) the cold solve with the screen stalled at its 17th iteration, stationarity
/// 1.7e-6 against the tolerance 1e-6, every one of 30 halvings 2e-10 to 3e-9 above the merit
/// with a predicted decrease of 2.3e-9: the defects' rounding under their weight 5e5. The full
/// step taken there (the merit's rounding, `NmpcSolver`'s line search) ends it converged, at
/// the objective of the solve without the screen.
#[test]
fn a_step_at_the_merits_rounding_far_outside_converges() {
    let d = [
        0.8041834812493353,
        0.3401045851086831,
        0.6654760951330028,
        0.00687159506054173,
        0.22139617383234253,
        0.9473667164126202,
        0.8482055947149312,
        0.9474429838687162,
        0.011505802086065789,
        0.5949376566712494,
        0.9711670430234852,
        0.8140494018274629,
    ];
    let x0 = state_from_draws(&d, 1.3403715649099228);
    assert!(!inside_limits(&x0));
    let window = vec![mca_model::planar(-2.141081719726369, -0.5963287742616156); 51];
    let mut costs = Vec::new();
    for leave_out in [true, false] {
        let mut s = solver(leave_out, NmpcConfig::default().tol);
        s.warm_start(&x0, Guess::Cold);
        let rep = s.solve(&x0, &window);
        assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
        assert!(rep.iterations <= 50, "{rep:?}");
        costs.push(rep.cost);
    }
    assert!((costs[0] - costs[1]).abs() < 1e-7 * costs[1], "{costs:?}");
}

/// At rest the screen leaves out what no input can reach: the speed and translational
/// acceleration bounds of every stage (5 m/s^2 of input cannot take the platform to 7.2 m/s in
/// half a second, nor its acceleration beyond 9.81 m/s^2), the tilt rate's and the
/// displacement disc's of the first stages; near a limit it keeps the constraint, and a
/// constraint the iterate violates stays.
#[test]
fn the_screen_leaves_out_only_what_no_input_reaches() {
    let p = NmpcProblem::new(&ModelConfig::default(), &NmpcConfig::default()).unwrap();
    let n = p.horizon();
    let z0: mca_implicit::qp::VecZ = mca_implicit::qp::VecZ::zeros();
    let screen = |x0: &State| {
        let mut stages = vec![QpStage::default(); n + 1];
        for (k, st) in stages.iter_mut().enumerate() {
            let mut z = z0;
            z.fixed_rows_mut::<{ mca_model::NX4 }>(0)
                .copy_from(&x0.fixed_rows::<{ mca_model::NX4 }>(0));
            p.linearise_rows(k, &z, st);
        }
        let dropped = p.reach().screen(x0, &mut stages);
        (dropped, stages)
    };
    let absent = |stages: &[QpStage], k: usize, kind: RowKind| {
        let j = p.layout().find(k, kind).unwrap();
        stages[k].side(2 * j).is_none() && stages[k].side(2 * j + 1).is_none()
    };
    let v_long = RowKind::Interval(StateConstraint::VLong);
    let a_long = RowKind::Interval(StateConstraint::ALongTran);
    let disc = RowKind::Disc(StateConstraint::Displacement);
    let omega = RowKind::Interval(StateConstraint::OmegaLong);
    let (dropped, stages) = screen(&State::zeros());
    for k in 1..=n {
        assert!(
            absent(&stages, k, v_long) && absent(&stages, k, a_long),
            "stage {k}"
        );
    }
    // the lagged 300 deg/s^2 reaches the 3 deg/s tilt-rate bound within a few steps
    assert!(absent(&stages, 1, omega) && !absent(&stages, 5, omega) && !absent(&stages, n, omega));
    assert!(absent(&stages, 1, disc) && !absent(&stages, n, disc));
    assert!(dropped >= 4 * n, "{dropped}");
    // moving at 7 m/s the speed bound is within reach and stays; at 7.5 m/s the state
    // violates it: it stays too
    // (one step moves the speed by at most 0.03 m/s: from 7 m/s stage 1 cannot reach 7.2)
    let mut x = State::zeros();
    x[ix::V_LONG] = 7.0;
    let (_, stages) = screen(&x);
    assert!(absent(&stages, 1, v_long) && !absent(&stages, 10, v_long));
    x[ix::V_LONG] = 7.5;
    let (_, stages) = screen(&x);
    assert!(!absent(&stages, 1, v_long));
}
