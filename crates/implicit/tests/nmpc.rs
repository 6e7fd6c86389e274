//! The NMPC's solutions against the optimality conditions of the OCP, checked independently
//! (finite differences of the stage cost and of the constraint values).

use std::time::Duration;

use mca_implicit::qp::{QpStage, VecZ, NZ};
use mca_implicit::NmpcConfig;
use mca_implicit::{Guess, Mode, NmpcProblem, NmpcSettings, NmpcSolver, QpSolverKind, SolveStatus};
use mca_model::{ix, Input, ModelConfig, Output, State, NU, NX};

fn solver(mode: Mode) -> NmpcSolver {
    let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
    let settings = NmpcSettings {
        mode,
        ..NmpcSettings::from_config(&nmpc)
    };
    NmpcSolver::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap()
}

/// A state near the workspace boundary, moving outwards: the circles and the braking
/// constraints are active in the solution.
fn demanding_state() -> State {
    let mut x = State::zeros();
    x[ix::S_LONG] = 0.25;
    x[ix::S_LAT] = 0.2;
    x[ix::V_LONG] = 0.05;
    x[ix::THETA_LONG] = 0.05;
    x[ix::OMEGA_LONG] = 0.02;
    x
}

fn stage_z(s: &NmpcSolver, k: usize) -> VecZ {
    let mut z: VecZ = VecZ::zeros();
    z.fixed_rows_mut::<NX>(0).copy_from(&s.states()[k]);
    if k < s.horizon() {
        z.fixed_rows_mut::<NU>(NX).copy_from(&s.inputs()[k]);
    }
    z
}

/// Largest scaled stationarity residual of the solution, with every derivative taken by central
/// differences (step 1e-6: truncation ~1e-12, rounding ~1e-10 relative to the cost's size).
fn fd_stationarity(s: &NmpcSolver, r: Output) -> f64 {
    let p = s.problem();
    let n = s.horizon();
    let lam = s.row_multipliers();
    let pi = s.transition_multipliers();
    let ad = p.model.ad;
    let bd = p.model.bd;
    let h = 1e-6;
    let mut worst = 0.0f64;
    let mut gmax = 0.0f64;
    let mut st = <QpStage>::default();
    for k in 1..=n {
        let z = stage_z(s, k);
        let cost = |z: &VecZ| {
            let x: State = z.fixed_rows::<NX>(0).into_owned();
            let u: Input = z.fixed_rows::<NU>(NX).into_owned();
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
    for i in NX..NZ {
        let (mut zp, mut zm) = (z, z);
        zp[i] += h;
        zm[i] -= h;
        let xs: State = z.fixed_rows::<NX>(0).into_owned();
        let up: Input = zp.fixed_rows::<NU>(NX).into_owned();
        let um: Input = zm.fixed_rows::<NU>(NX).into_owned();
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
    let r = Output::new(1.5, -1.5);
    let rep = s.solve(&demanding_state(), &[r]);
    assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
    assert!(rep.kkt.max() <= 1e-6, "{rep:?}");
    // independent check: finite-difference stationarity (tolerance 1e-5 = the solver's 1e-6
    // plus the differences' error)
    let stat = fd_stationarity(&s, r);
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

/// Every warm start reaches the same optimum: the cost to 1e-6 relative (the KKT tolerance: a
/// stationarity residual of 1e-6 moves the cost by about that much), the inputs to 1e-5 of
/// their bounds (the rotational inputs enter the cost through a weight of 1e-3 only, so a KKT
/// tolerance of 1e-6 leaves them about 1e-5 rad/s^2 of freedom; scaled by their 5.2 rad/s^2 bound
/// that is 2e-6).
#[test]
fn sqp_reaches_the_same_optimum_from_different_warm_starts() {
    let x0 = demanding_state();
    let r = Output::new(1.0, 0.5);
    let mut reference: Option<(f64, Vec<Input>)> = None;
    for guess in 0..3 {
        let mut s = solver(Mode::Sqp);
        let inputs = |k: usize| match guess {
            0 => Input::zeros(),
            1 => Input::new(2.0, 0.05, -2.0, -0.05),
            _ => Input::new((k as f64 * 0.3).sin(), 0.1, (k as f64 * 0.7).cos(), -0.1),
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

/// The active-set inner QP solver reaches the interior-point one's optimum, and its solution
/// satisfies the KKT conditions checked by finite differences.
#[test]
fn sqp_with_the_active_set_qp_reaches_the_same_optimum() {
    let x0 = demanding_state();
    let r = Output::new(1.0, 0.5);
    let mut sols = Vec::new();
    for qp_solver in [QpSolverKind::Ipm, QpSolverKind::ActiveSet] {
        let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
        let settings = NmpcSettings {
            mode: Mode::Sqp,
            qp_solver,
            ..NmpcSettings::from_config(&nmpc)
        };
        let mut s = NmpcSolver::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap();
        s.rollout(&x0);
        let rep = s.solve(&x0, &[r]);
        assert_eq!(rep.status, SolveStatus::Converged, "{qp_solver:?}: {rep:?}");
        assert!(fd_stationarity(&s, r) <= 1e-5, "{qp_solver:?}");
        if qp_solver == QpSolverKind::ActiveSet {
            assert_eq!(
                s.qp_fallbacks(),
                0,
                "every QP solved by the active-set method"
            );
        }
        sols.push((rep.cost, s.inputs().to_vec(), s.problem().limits().u));
    }
    let (c0, u0, lim) = &sols[0];
    let (c1, u1, _) = &sols[1];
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

#[test]
fn non_finite_input_leaves_the_solution_as_it_was() {
    let mut s = solver(Mode::Rti);
    let rep = s.solve(&State::zeros(), &[Output::new(0.5, 0.5)]);
    assert_eq!(rep.status, SolveStatus::Converged);
    let before = s.inputs().to_vec();
    let rep = s.solve(&State::zeros(), &[Output::new(f64::NAN, 0.5)]);
    assert_eq!(rep.status, SolveStatus::NonFinite);
    let mut x = State::zeros();
    x[3] = f64::INFINITY;
    assert_eq!(
        s.solve(&x, &[Output::new(0.5, 0.5)]).status,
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
    let guess: Vec<Input> = (0..n)
        .map(|k| Input::from_element(if k % 2 == 0 { 100.0 } else { -100.0 }))
        .collect();
    let states = vec![State::zeros(); n + 1];
    s.set_guess(&states, &guess).unwrap();
    let rep = s.solve(&demanding_state(), &[Output::new(2.0, 2.0)]);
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
    assert_eq!(s.states()[0], demanding_state());
}

#[test]
fn iteration_cap_of_one_reports_max_iterations() {
    let mut s = solver(Mode::Sqp);
    let mut settings = *s.settings();
    settings.max_iterations = 1;
    s.set_settings(settings).unwrap();
    let rep = s.solve(&demanding_state(), &[Output::new(1.5, -1.5)]);
    assert_eq!(rep.status, SolveStatus::MaxIterations);
    assert_eq!(rep.iterations, 1);
}
