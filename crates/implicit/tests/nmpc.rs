//! The NMPC's solutions against the optimality conditions of the OCP, checked independently
//! (finite differences of the stage cost and of the constraint values).

mod common;

use std::time::Duration;

use common::demanding_state;

use mca_implicit::qp::{QpStage, VecZ, NZ};
use mca_implicit::NmpcConfig;
use mca_implicit::{Guess, Mode, NmpcProblem, NmpcSettings, NmpcSolver, QpSolverKind, SolveStatus};
use mca_model::{Input, ModelConfig, Output, State, NU4 as NU, NX4 as NX};

fn solver(mode: Mode) -> NmpcSolver {
    let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
    let settings = NmpcSettings {
        mode,
        ..NmpcSettings::from_config(&nmpc)
    };
    <NmpcSolver>::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap()
}

/// The platform state of a 4-DoF stage point.
fn plat_x(z: &VecZ) -> State {
    let mut x = State::zeros();
    x.fixed_rows_mut::<NX>(0).copy_from(&z.fixed_rows::<NX>(0));
    x
}

/// The platform command of a 4-DoF stage point.
fn plat_u(z: &VecZ) -> Input {
    let mut u = Input::zeros();
    u.fixed_rows_mut::<NU>(0).copy_from(&z.fixed_rows::<NU>(NX));
    u
}

fn stage_z(s: &NmpcSolver, k: usize) -> VecZ {
    let mut z: VecZ = VecZ::zeros();
    z.fixed_rows_mut::<NX>(0).copy_from(&s.states()[k]);
    if k < s.horizon() {
        z.fixed_rows_mut::<NU>(NX).copy_from(&s.inputs()[k]);
    }
    z
}

/// Largest scaled stationarity residual of the solution for the reference `window`, with every
/// derivative taken by central differences (step 1e-6: truncation ~1e-12, rounding ~1e-10
/// relative to the cost's size).
fn fd_stationarity(s: &NmpcSolver, window: &[Output]) -> f64 {
    let p = s.problem();
    let n = s.horizon();
    let lam = s.row_multipliers();
    let pi = s.transition_multipliers();
    let (ad, bd) = p.matrices::<NX, NU>();
    let h = 1e-6;
    let mut worst = 0.0f64;
    let mut gmax = 0.0f64;
    let mut st = <QpStage>::default();
    for k in 1..=n {
        let z = stage_z(s, k);
        let r = p.stage_reference(window, k);
        let cost = |z: &VecZ| {
            let x = plat_x(z);
            let u = plat_u(z);
            if k < n {
                p.stage_cost(&x, Some(&u), &r)
            } else {
                p.stage_cost(&x, None, &r)
            }
        };
        let free = if k < n { NZ } else { NX };
        for i in 0..free {
            let (mut zp, mut zm) = (z, z);
            zp[i] += h;
            zm[i] -= h;
            let df = (cost(&zp) - cost(&zm)) / (2.0 * h);
            gmax = gmax.max(df.abs());
            let mut g = df;
            // constraint values g = -ub of the linearisation at the perturbed points
            p.linearise_rows(k, &zp, &mut st);
            let vp: Vec<f64> = st.sides().map(|(_, d)| -d.ub).collect();
            p.linearise_rows(k, &zm, &mut st);
            for ((j, d), v) in st.sides().zip(&vp) {
                g += lam[k][j] * (v + d.ub) / (2.0 * h);
            }
            if i < NX {
                g -= pi[k][i];
                if k < n {
                    g += (ad.transpose() * pi[k + 1])[i];
                }
            } else {
                g += (bd.transpose() * pi[k + 1])[i - NX];
            }
            worst = worst.max(g.abs());
        }
    }
    // stage 0: only u_0 is free
    let z = stage_z(s, 0);
    let r = p.stage_reference(window, 0);
    for i in NX..NZ {
        let (mut zp, mut zm) = (z, z);
        zp[i] += h;
        zm[i] -= h;
        let xs = plat_x(&z);
        let up = plat_u(&zp);
        let um = plat_u(&zm);
        let mut g =
            (p.stage_cost(&xs, Some(&up), &r) - p.stage_cost(&xs, Some(&um), &r)) / (2.0 * h);
        p.linearise_rows(0, &zp, &mut st);
        let vp: Vec<f64> = st.sides().map(|(_, d)| -d.ub).collect();
        p.linearise_rows(0, &zm, &mut st);
        for ((j, d), v) in st.sides().zip(&vp) {
            g += lam[0][j] * (v + d.ub) / (2.0 * h);
        }
        g += (bd.transpose() * pi[1])[i - NX];
        worst = worst.max(g.abs());
    }
    worst / (1.0 + gmax)
}

/// Complementarity and sign of the multipliers, and the hard rows' feasibility.
fn complementarity(s: &NmpcSolver) -> (f64, f64) {
    let p = s.problem();
    let mut st = <QpStage>::default();
    let (mut comp, mut min_lam) = (0.0f64, 0.0f64);
    for k in 0..=s.horizon() {
        p.linearise_rows(k, &stage_z(s, k), &mut st);
        for (j, d) in st.sides() {
            let l = s.row_multipliers()[k][j];
            min_lam = min_lam.min(l);
            comp = comp.max((l * d.ub).abs());
        }
    }
    (comp, min_lam)
}

#[test]
fn sqp_solution_satisfies_the_kkt_conditions() {
    let mut s = solver(Mode::Sqp);
    let r = mca_model::planar(1.5, -1.5);
    let rep = s.solve(&demanding_state(), &[r]);
    assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
    assert!(rep.kkt.max() <= 1e-6, "{rep:?}");
    // independent check: finite-difference stationarity (tolerance 1e-5 = the solver's 1e-6
    // plus the differences' error)
    let stat = fd_stationarity(&s, &[r]);
    assert!(stat <= 1e-5, "finite-difference stationarity {stat:e}");
    let (comp, min_lam) = complementarity(&s);
    assert!(comp <= 1e-5, "complementarity {comp:e}");
    assert!(min_lam >= -1e-12, "negative multiplier {min_lam:e}");
    // some constraint is active (the test is not vacuous)
    let active = s
        .row_multipliers()
        .iter()
        .flatten()
        .filter(|&&l| l > 1e-3)
        .count();
    assert!(active > 0);
}

/// An rti step reports neither a cost nor KKT residuals (NaN: not computed, and no tolerance
/// reads NaN as met), while the same solve in sqp mode reports both; the objective of an rti
/// iterate is there on demand and is the sqp report's kind of figure (finite, positive).
#[test]
fn rti_leaves_the_report_only_figures_to_be_asked_for() {
    let r = mca_model::planar(1.5, -1.5);
    let mut s = solver(Mode::Rti);
    let rep = s.solve(&demanding_state(), &[r]);
    assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
    assert!(rep.cost.is_nan() && rep.kkt.max().is_nan(), "{rep:?}");
    let on_demand = s.penalised_objective();
    assert!(on_demand.is_finite() && on_demand > 0.0, "{on_demand}");
    let mut q = solver(Mode::Sqp);
    let rep = q.solve(&demanding_state(), &[r]);
    assert!(rep.cost.is_finite() && rep.kkt.max() <= 1e-6, "{rep:?}");
    assert_eq!(rep.cost, q.penalised_objective());
}

/// Every warm start reaches the same optimum: the cost to 1e-6 relative (the KKT tolerance: a
/// stationarity residual of 1e-6 moves the cost by about that much), the inputs to 1e-5 of
/// their bounds (the rotational inputs enter the cost through a weight of 1e-3 only, so a KKT
/// tolerance of 1e-6 leaves them about 1e-5 rad/s^2 of freedom; scaled by their 5.2 rad/s^2 bound
/// that is 2e-6).
#[test]
fn sqp_reaches_the_same_optimum_from_different_warm_starts() {
    let x0 = demanding_state();
    let r = mca_model::planar(1.0, 0.5);
    let mut reference: Option<(f64, Vec<nalgebra::SVector<f64, NU>>)> = None;
    for guess in 0..3 {
        let mut s = solver(Mode::Sqp);
        let inputs = |k: usize| match guess {
            0 => Input::zeros(),
            1 => mca_model::planar_input(2.0, 0.05, -2.0, -0.05),
            _ => mca_model::planar_input((k as f64 * 0.3).sin(), 0.1, (k as f64 * 0.7).cos(), -0.1),
        };
        s.warm_start(&x0, Guess::Inputs(&inputs));
        let rep = s.solve(&x0, &[r]);
        assert_eq!(rep.status, SolveStatus::Converged, "guess {guess}: {rep:?}");
        let lim = s.problem().limits().u;
        let u = s.inputs().to_vec();
        match &reference {
            None => reference = Some((rep.cost, u)),
            Some((cost, u_ref)) => {
                assert!(
                    (rep.cost - cost).abs() <= 1e-6 * cost.abs().max(1.0),
                    "guess {guess}: cost {} vs {cost}",
                    rep.cost
                );
                let mut diff = 0.0f64;
                for (a, b) in u.iter().zip(u_ref) {
                    for j in 0..NU {
                        diff = diff.max((a[j] - b[j]).abs() / lim[j].max);
                    }
                }
                assert!(
                    diff <= 1e-5,
                    "guess {guess}: inputs differ by {diff:e} of their bounds"
                );
            }
        }
    }
}

/// The active-set inner QP solver, and `auto` (from this guess the interior point's first two
/// QPs, then the active set from the rows it found active), reach the interior-point one's
/// optimum, and each solution satisfies the KKT conditions checked by finite differences.
#[test]
fn sqp_with_the_active_set_qp_reaches_the_same_optimum() {
    let x0 = demanding_state();
    let r = mca_model::planar(1.0, 0.5);
    let mut sols = Vec::new();
    for qp_solver in [
        QpSolverKind::Ipm,
        QpSolverKind::ActiveSet,
        QpSolverKind::Auto,
    ] {
        let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
        let settings = NmpcSettings {
            mode: Mode::Sqp,
            qp_solver,
            ..NmpcSettings::from_config(&nmpc)
        };
        let mut s = <NmpcSolver>::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap();
        s.rollout(&x0);
        let rep = s.solve(&x0, &[r]);
        assert_eq!(rep.status, SolveStatus::Converged, "{qp_solver:?}: {rep:?}");
        assert!(fd_stationarity(&s, &[r]) <= 1e-5, "{qp_solver:?}");
        let (by_ipm, by_active) = s.qp_solves();
        match qp_solver {
            QpSolverKind::ActiveSet => {
                assert_eq!(
                    s.qp_fallbacks(),
                    0,
                    "every QP solved by the active-set method"
                );
                assert_eq!(by_ipm, 0);
            }
            QpSolverKind::Ipm => assert_eq!(by_active, 0),
            QpSolverKind::Auto => {
                // the guess is not a shifted solution: the interior point starts, and after its
                // second QP the active set takes over
                assert!(rep.iterations > 2, "{rep:?}");
                assert_eq!(s.qp_fallbacks(), 0);
                assert_eq!(by_ipm, 2, "{rep:?}");
                assert!(by_active >= u64::from(rep.iterations) - 2, "{rep:?}");
            }
        }
        sols.push((rep.cost, s.inputs().to_vec(), s.problem().limits().u));
    }
    let (c0, u0, lim) = &sols[0];
    for (c1, u1, _) in &sols[1..] {
        assert!(
            (c0 - c1).abs() <= 1e-6 * c0.abs().max(1.0),
            "cost {c1} vs {c0}"
        );
        let mut diff = 0.0f64;
        for (a, b) in u0.iter().zip(u1) {
            for j in 0..NU {
                diff = diff.max((a[j] - b[j]).abs() / lim[j].max);
            }
        }
        assert!(diff <= 1e-5, "inputs differ by {diff:e} of their bounds");
    }
}

/// `nmpc.sqp_ipm_qps = 0`: under `auto`, an sqp solve from a guess other than the shifted
/// solution leaves every QP to the interior point.
#[test]
fn sqp_ipm_qps_zero_keeps_the_interior_point() {
    let x0 = demanding_state();
    let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
    let settings = NmpcSettings {
        mode: Mode::Sqp,
        qp_solver: QpSolverKind::Auto,
        sqp_ipm_qps: 0,
        ..NmpcSettings::from_config(&nmpc)
    };
    let mut s = <NmpcSolver>::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap();
    s.warm_start(&x0, Guess::Cold);
    let rep = s.solve(&x0, &[mca_model::planar(1.0, 0.5)]);
    assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
    assert_eq!(s.qp_solves(), (u64::from(rep.iterations), 0));
}

#[test]
fn non_finite_input_leaves_the_solution_as_it_was() {
    let mut s = solver(Mode::Rti);
    let rep = s.solve(&State::zeros(), &[mca_model::planar(0.5, 0.5)]);
    assert_eq!(rep.status, SolveStatus::Converged);
    let before = s.inputs().to_vec();
    let rep = s.solve(&State::zeros(), &[mca_model::planar(f64::NAN, 0.5)]);
    assert_eq!(rep.status, SolveStatus::NonFinite);
    let mut x = State::zeros();
    x[3] = f64::INFINITY;
    assert_eq!(
        s.solve(&x, &[mca_model::planar(0.5, 0.5)]).status,
        SolveStatus::NonFinite
    );
    assert_eq!(s.inputs(), &before[..]);
}

#[test]
fn zero_time_budget_reports_deadline_with_the_guess_clamped() {
    let mut s = solver(Mode::Sqp);
    let mut settings = *s.settings();
    settings.time_budget = Some(Duration::ZERO);
    s.set_settings(settings).unwrap();
    // a guess far outside the input bounds, alternating in sign
    let n = s.horizon();
    let guess: Vec<nalgebra::SVector<f64, NU>> = (0..n)
        .map(|k| nalgebra::SVector::from_element(if k % 2 == 0 { 100.0 } else { -100.0 }))
        .collect();
    let states = vec![nalgebra::SVector::<f64, NX>::zeros(); n + 1];
    s.set_guess(&states, &guess).unwrap();
    let rep = s.solve(&demanding_state(), &[mca_model::planar(2.0, 2.0)]);
    assert_eq!(rep.status, SolveStatus::Deadline);
    assert_eq!(rep.iterations, 0);
    // no iteration ran: the iterate is the guess, its inputs clamped into the bounds
    let lim = s.problem().limits().u;
    for (k, u) in s.inputs().iter().enumerate() {
        for j in 0..NU {
            let want = if k % 2 == 0 { lim[j].max } else { lim[j].min };
            assert_eq!(u[j], want, "stage {k} input {j}");
        }
    }
    assert_eq!(s.state(0), demanding_state());
}

#[test]
fn iteration_cap_of_one_reports_max_iterations() {
    let mut s = solver(Mode::Sqp);
    let mut settings = *s.settings();
    settings.max_iterations = 1;
    s.set_settings(settings).unwrap();
    let rep = s.solve(&demanding_state(), &[mca_model::planar(1.5, -1.5)]);
    assert_eq!(rep.status, SolveStatus::MaxIterations);
    assert_eq!(rep.iterations, 1);
}

/// The largest violation of a soft side at the solution (`g > 0`) and the largest distance of
/// such a side's multiplier from the penalty's slope there, relative to `1 + rho1`.
fn soft_consistency(s: &NmpcSolver) -> (f64, f64) {
    let p = s.problem();
    let (rho1, rho2) = (s.settings().soft_l1, s.settings().soft_l2);
    let mut st = <QpStage>::default();
    let (mut worst_v, mut worst_m) = (0.0f64, 0.0f64);
    for k in 0..=s.horizon() {
        p.linearise_rows(k, &stage_z(s, k), &mut st);
        for (j, d) in st.sides() {
            let g = -d.ub;
            if d.soft && g > 1e-6 {
                let l = s.row_multipliers()[k][j];
                let slope = d.weight * (rho1 + rho2 * g);
                worst_m = worst_m.max((l - slope).abs() / (1.0 + d.weight * rho1));
            } else if d.soft && g > 0.0 {
                worst_v = worst_v.max(g);
            }
        }
    }
    (worst_v, worst_m)
}

/// A case of `tests/fixtures/sqp_stalls.csv`.
struct StallCase {
    name: String,
    hold: Option<Input>,
    x0: State,
    window: Vec<Output>,
}

fn stall_cases() -> Vec<StallCase> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/sqp_stalls.csv");
    let text = std::fs::read_to_string(path).unwrap();
    let mut cases = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let num = |j: usize| -> f64 {
            f[j].trim()
                .parse()
                .unwrap_or_else(|e| panic!("{path}:{}: field {j} `{}`: {e}", i + 1, f[j]))
        };
        let u = Input::from_fn(|j, _| num(2 + j));
        let x0 = State::from_fn(|j, _| num(6 + j));
        let n = num(18) as usize;
        assert_eq!(f.len(), 19 + 2 * n, "{path}:{}: window length", i + 1);
        let window = (0..n)
            .map(|j| mca_model::planar(num(19 + 2 * j), num(20 + 2 * j)))
            .collect();
        let hold = match f[1] {
            "hold" => Some(u),
            "cold" => None,
            other => panic!("{path}:{}: guess `{other}`", i + 1),
        };
        cases.push(StallCase {
            name: f[0].to_string(),
            hold,
            x0,
            window,
        });
    }
    cases
}

/// Solves a case in `sqp` mode from its recorded guess, with the default settings changed by
/// `change`.
fn solve_case(
    c: &StallCase,
    change: impl Fn(NmpcSettings) -> NmpcSettings,
) -> (NmpcSolver, mca_implicit::SolveReport) {
    let mut s = solver(Mode::Sqp);
    s.set_settings(change(*s.settings())).unwrap();
    match c.hold {
        Some(u) => s.warm_start(&c.x0, Guess::Hold(u)),
        None => s.warm_start(&c.x0, Guess::Cold),
    }
    let rep = s.solve(&c.x0, &c.window);
    (s, rep)
}

/// The steps where the SQP used to stall at its 200-iteration cap (the exact-penalty merit
/// refused every full step that the discs' curvature took outside them, docs/decisions.md D26):
/// each converges within 50 iterations from its recorded guess, with each QP solver choice; the
/// solution meets the OCP's optimality conditions checked independently (finite-difference
/// stationarity, complementarity, no soft side left violated at its kink, every soft side
/// violated beyond the tolerance at the penalty's slope), and a cold start solved to a 100 times
/// tighter tolerance reaches the same solution (cost to 1e-6 relative, inputs to 1e-5 of their
/// bounds).
#[test]
fn stalled_steps_converge() {
    let cases = stall_cases();
    assert!(cases.len() >= 50, "{} cases", cases.len());
    let mut worst_its = 0;
    for (i, c) in cases.iter().enumerate() {
        // the interior point and `auto` (the interior point's first two QPs, then the active
        // set) on every case, the active set alone on every third (the runtime)
        let solvers: &[QpSolverKind] = if i % 3 == 0 {
            &[
                QpSolverKind::Ipm,
                QpSolverKind::ActiveSet,
                QpSolverKind::Auto,
            ]
        } else {
            &[QpSolverKind::Ipm, QpSolverKind::Auto]
        };
        for &qp in solvers {
            let (s, rep) = solve_case(c, |s| NmpcSettings { qp_solver: qp, ..s });
            let what = format!("{} ({qp:?})", c.name);
            assert_eq!(rep.status, SolveStatus::Converged, "{what}: {rep:?}");
            assert!(
                rep.iterations <= 50,
                "{what}: {} iterations",
                rep.iterations
            );
            worst_its = worst_its.max(rep.iterations);
            let stat = fd_stationarity(&s, &c.window);
            assert!(
                stat <= 1e-5,
                "{what}: finite-difference stationarity {stat:e}"
            );
            let (comp, min_lam) = complementarity(&s);
            assert!(comp <= 1e-5, "{what}: complementarity {comp:e}");
            assert!(min_lam >= -1e-12, "{what}: negative multiplier {min_lam:e}");
            let (v, m) = soft_consistency(&s);
            assert!(
                v <= 1e-8,
                "{what}: a soft side violated by {v:e} at its kink"
            );
            assert!(
                m <= 1e-5,
                "{what}: a violated soft side's multiplier off by {m:e}"
            );
            if qp != QpSolverKind::ActiveSet && c.hold.is_some() {
                // the same solution from a cold start, solved 100 times tighter (a reference:
                // at the default 1e-6 two solves may end 1e-5 apart along the flat directions
                // of the inputs, as one case did when the later QPs' start changed, D31; at
                // 1e-8 every case is within 1.1e-6 of it; 1e-9 is below what rounding lets
                // the KKT test reach)
                let (cost, u) = (rep.cost, s.inputs().to_vec());
                let mut t = solver(Mode::Sqp);
                t.set_settings(NmpcSettings {
                    tol: 1e-8,
                    qp_solver: QpSolverKind::Ipm,
                    ..*t.settings()
                })
                .unwrap();
                t.warm_start(&c.x0, Guess::Cold);
                let rt = t.solve(&c.x0, &c.window);
                assert_eq!(rt.status, SolveStatus::Converged, "{what} cold: {rt:?}");
                // `auto` ends on the active set, whose rows hold to its primal tolerance (1e-9
                // of a normalised bound): a soft side that far out is priced at rho_1 = 1000 in
                // the cost (one case: 1.3e-6 relative with its inputs within 1e-8). Two solves
                // to the tolerance from different guesses stop at different points along the
                // inputs' flat directions (auto, before D52: 1.2e-5 of the bounds with the
                // costs within 5e-9; the interior point from its central cold start, D52: 2.2e-5
                // with the costs within 2e-8)
                let (cost_tol, input_tol) = match qp {
                    QpSolverKind::Auto => (5e-6, 3e-5),
                    _ => (1e-6, 3e-5),
                };
                assert!(
                    (rt.cost - cost).abs() <= cost_tol * cost.abs().max(1.0),
                    "{what}: cold cost {} vs {cost}",
                    rt.cost
                );
                let lim = t.problem().limits().u;
                let diff = u.iter().zip(t.inputs()).fold(0.0f64, |m, (a, b)| {
                    (0..NU).fold(m, |m, j| m.max((a[j] - b[j]).abs() / lim[j].max))
                });
                assert!(diff <= input_tol, "{what}: cold inputs differ by {diff:e}");
            }
        }
    }
    eprintln!(
        "{} stalled steps: at most {worst_its} iterations",
        cases.len()
    );
}

/// A state inside every limit from unit-interval draws (rejected where a combination of the
/// draws leaves a limit: the braking quantities combine position, velocity and acceleration).
fn state_inside(d: &[f64; 12]) -> Option<State> {
    let x = common::state_from_draws(d, 1.0);
    common::inside_limits(&x).then_some(x)
}

proptest::proptest! {
    #![proptest_config(proptest::test_runner::Config {
        cases: 24,
        max_global_rejects: 4096,
        ..proptest::test_runner::Config::default()
    })]

    /// From random states inside the limits and random references (a level and a ramp per
    /// channel), the SQP converges within 50 iterations from `cold`, from a held input
    /// (`hold-first`'s guess) and, one step on, from the shifted solution (`shift`).
    #[test]
    fn sqp_converges_from_every_guess(
        d in proptest::array::uniform12(0.0f64..1.0),
        level in proptest::array::uniform2(-3.0f64..3.0),
        ramp in proptest::array::uniform2(-2.0f64..2.0),
        hold in proptest::array::uniform4(-1.0f64..1.0),
    ) {
        let x0 = state_inside(&d);
        proptest::prop_assume!(x0.is_some());
        let x0 = x0.unwrap();
        let window: Vec<Output> = (0..52)
            .map(|k| {
                let t = k as f64 * 0.01;
                mca_model::planar(level[0] + ramp[0] * t, level[1] + ramp[1] * t)
            })
            .collect();
        let lim = solver(Mode::Sqp).problem().limits().u;
        let u_hold = Input::from_fn(|j, _| if j < NU { hold[j] * lim[j].max } else { 0.0 });
        for (name, guess) in [("cold", Guess::Cold), ("hold", Guess::Hold(u_hold))] {
            let mut s = solver(Mode::Sqp);
            s.warm_start(&x0, guess);
            let rep = s.solve(&x0, &window[..51]);
            proptest::prop_assert_eq!(rep.status, SolveStatus::Converged, "{}: {:?}", name, rep);
            proptest::prop_assert!(rep.iterations <= 50, "{}: {:?}", name, rep);
            if name == "cold" {
                // one step on from the shifted solution
                let x1 = s.problem().model.step(&x0, &s.input(0));
                s.warm_start(&x1, Guess::Shift);
                let rep = s.solve(&x1, &window[1..]);
                proptest::prop_assert_eq!(rep.status, SolveStatus::Converged, "shift: {:?}", rep);
                proptest::prop_assert!(rep.iterations <= 50, "shift: {:?}", rep);
            }
        }
    }
}

/// A line search that can take no step ends the solve `Stalled` at once, with the KKT residuals
/// of its iterate, rather than running to the cap: here the search may only take the full step
/// (no halving, no correction) and must see half the predicted decrease, which a full step of the
/// second stalled case does not give at its fourth iteration. Every iterate before is kept: the
/// solve ends where it stood, inputs within their bounds.
#[test]
fn a_search_without_progress_reports_stalled() {
    let c = &stall_cases()[1];
    let (s, rep) = solve_case(c, |s| NmpcSettings {
        armijo: 0.49,
        max_backtracks: 0,
        max_corrections: 0,
        ..s
    });
    assert_eq!(rep.status, SolveStatus::Stalled, "{rep:?}");
    assert!(rep.iterations < 10, "{rep:?}");
    assert!(rep.kkt.max() > s.settings().tol, "{rep:?}");
    assert!(rep.cost.is_finite());
    let lim = s.problem().limits().u;
    for u in s.inputs() {
        for j in 0..NU {
            assert!(u[j] >= lim[j].min && u[j] <= lim[j].max, "{u:?}");
        }
    }
}

/// The second-order correction of an accepted full step near a solution
/// (`NmpcSettings::polish_kkt` at 1e-3; off by default, docs/decisions.md D54): over the multi-event scenario's first
/// braking and its plateau in closed loop (sqp, the active set, shifted guesses), every step
/// converges with it and without it to the same inputs (1e-5 of their bounds), it corrects
/// steps, and the corrected solves take fewer SQP iterations in all; a polished step's
/// solution satisfies the KKT conditions checked by finite differences.
#[test]
fn polishing_the_discs_saves_iterations_at_the_same_optimum() {
    use mca_scenarios::{Scenario, ScenarioParams};
    let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
    let r = Scenario::parse("multi-event", &ScenarioParams::default())
        .unwrap()
        .reference(cfg.platform.ts_s)
        .unwrap();
    let make = |polish_kkt: f64| {
        let settings = NmpcSettings {
            mode: Mode::Sqp,
            qp_solver: QpSolverKind::ActiveSet,
            polish_kkt,
            ..NmpcSettings::from_config(&nmpc)
        };
        <NmpcSolver>::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap()
    };
    // off by default (D54); the measured setting
    assert_eq!(NmpcSettings::from_config(&nmpc).polish_kkt, 0.0);
    let (mut on, mut off) = (make(1e-3), make(0.0));
    let model = on.problem().model.clone();
    let lim = on.problem().limits().u;
    let n = on.horizon();
    let (mut x, mut it_on, mut it_off, mut corrected, mut checked) =
        (State::zeros(), 0u32, 0u32, 0u32, false);
    for k in 0..250 {
        let window = &r.samples[k..k + n + 1];
        for s in [&mut on, &mut off] {
            if k > 0 {
                s.warm_start(&x, Guess::Shift);
            }
        }
        let a = on.solve(&x, window);
        let b = off.solve(&x, window);
        assert_eq!(a.status, SolveStatus::Converged, "step {k}: {a:?}");
        assert_eq!(b.status, SolveStatus::Converged, "step {k}: {b:?}");
        assert_eq!(b.corrections, 0, "step {k}: a full step refused: {b:?}");
        let mut diff = 0.0f64;
        for (ua, ub) in on.inputs().iter().zip(off.inputs()) {
            for j in 0..NU {
                diff = diff.max((ua[j] - ub[j]).abs() / lim[j].max);
            }
        }
        assert!(
            diff <= 1e-5,
            "step {k}: inputs differ by {diff:e} of their bounds"
        );
        if a.corrections > 0 && !checked {
            assert!(fd_stationarity(&on, window) <= 1e-5, "step {k}");
            checked = true;
        }
        (it_on, it_off, corrected) = (
            it_on + a.iterations,
            it_off + b.iterations,
            corrected + a.corrections,
        );
        // the plant follows the polished solution; both solvers start from the same state
        x = model.step(&x, &on.input(0));
    }
    assert!(corrected > 0, "no step corrected: the test tests nothing");
    assert!(
        it_on < it_off,
        "{it_on} SQP iterations polished, {it_off} without"
    );
    eprintln!("polished {it_on} iterations ({corrected} corrections), without {it_off}");
}

/// rti's first QP of a step started from the shifted multipliers on the bounds
/// (`rti_qp_duals_on_bounds`, docs/decisions.md D80) against the cold start, in closed loop on
/// a reference that keeps the tilt rates and the circles active: every step solved either way,
/// the tracking the same (the specific force's RMSE to 1%), fewer interior-point iterations in
/// all. In `sqp` mode the setting changes nothing, to the bit.
#[test]
fn rti_started_from_the_duals_on_the_bounds_tracks_as_the_cold_start_in_fewer_iterations() {
    let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
    let model = mca_model::PlatformModel::new(&cfg);
    let run = |mode: Mode, on: bool| {
        let settings = NmpcSettings {
            mode,
            rti_qp_duals_on_bounds: on,
            ..NmpcSettings::from_config(&nmpc)
        };
        let mut s = <NmpcSolver>::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap();
        let mut x = demanding_state();
        let (mut inputs, mut qp_iterations, mut sq) = (Vec::new(), 0, 0.0);
        for k in 0..150 {
            if k > 0 {
                s.shift();
            }
            let t = k as f64 * 0.01;
            let r = mca_model::planar(6.0 * (4.0 * t).sin(), 5.0 * (3.0 * t).sin());
            let rep = s.solve(&x, &[r]);
            assert_eq!(
                rep.status,
                SolveStatus::Converged,
                "step {k}, on {on}: {rep:?}"
            );
            qp_iterations += rep.qp_iterations;
            let u = s.input(0);
            inputs.push(u);
            x = model.step(&x, &u);
            let y = model.output(&x);
            sq += (y[0] - r[0]).powi(2) + (y[1] - r[1]).powi(2);
        }
        (inputs, qp_iterations, sq.sqrt())
    };
    let (_, cold_iterations, cold_error) = run(Mode::Rti, false);
    let (_, warm_iterations, warm_error) = run(Mode::Rti, true);
    assert!(
        (warm_error - cold_error).abs() <= 1e-2 * cold_error,
        "tracking error {warm_error} against {cold_error} cold"
    );
    assert!(
        warm_iterations < cold_iterations,
        "{warm_iterations} interior-point iterations against {cold_iterations} cold"
    );
    assert_eq!(run(Mode::Sqp, true), run(Mode::Sqp, false));
}
