//! The hybrid controller: each strategy's guess matches its definition, every strategy reaches
//! the same optimum in sqp mode, and every fallback yields a finite command within the limits.

use std::sync::OnceLock;
use std::time::Duration;

use mca_cueing::config::CueingConfig;
use mca_cueing::hybrid::HybridController;
use mca_cueing::nmpc::WarmStart;
use mca_cueing::supervisor::Rung;
use mca_cueing::{Controller, StepStatus};
use mca_explicit::{build, LinearMpc, Table};
use mca_implicit::QpSolverKind;
use mca_implicit::{Mode, NmpcSettings};
use mca_model::{ix, Constraints, Input, PlatformModel, State};
use mca_scenarios::Scenario;

fn table() -> Table {
    static T: OnceLock<Table> = OnceLock::new();
    T.get_or_init(|| {
        build(
            &LinearMpc::paper(
                &mca_model::ModelConfig::default(),
                &mca_table::ExplicitConfig::default(),
            ),
            &mut |_| {},
        )
    })
    .clone()
}

fn hybrid(mode: Mode, strategy: WarmStart) -> HybridController {
    hybrid_with(mode, strategy, QpSolverKind::Ipm)
}

fn hybrid_with(mode: Mode, strategy: WarmStart, qp: QpSolverKind) -> HybridController {
    let cfg = CueingConfig::default();
    let settings = NmpcSettings {
        mode,
        qp_solver: qp,
        ..NmpcSettings::from_config(&cfg.nmpc)
    };
    <HybridController>::new(&cfg, settings, strategy, table()).unwrap()
}

fn moving_state() -> State {
    let mut x = State::zeros();
    x[ix::V_LONG] = 0.05;
    x[ix::THETA_LAT] = -0.01;
    x
}

/// The solver's plan as platform commands.
fn plan(c: &HybridController) -> Vec<Input> {
    let s = c.nmpc().solver();
    (0..s.inputs().len()).map(|k| s.input(k)).collect()
}

fn assert_rollout(c: &HybridController, x0: &State) {
    let model = PlatformModel::new(&CueingConfig::default().model);
    let s = c.nmpc().solver();
    assert_eq!(s.state(0), *x0);
    for k in 0..s.inputs().len() {
        let next = model.step(&s.state(k), &s.input(k));
        assert!(
            (next - s.state(k + 1)).amax() <= 1e-12,
            "rollout breaks at {k}"
        );
    }
}

#[test]
fn hybrid_all_holds_each_explicit_input_for_25_steps() {
    let mut c = hybrid(Mode::Rti, WarmStart::HybridAll);
    let x = moving_state();
    assert!(c.guess_for(&x, &mca_model::planar(0.8, -0.4)));
    let (e0, e1) = (c.explicit_input(0), c.explicit_input(1));
    assert!(
        (e0 - e1).amax() > 1e-6,
        "the two explicit inputs differ here"
    );
    let u = plan(&c);
    for (k, uk) in u.iter().enumerate() {
        let want = if k < 25 { e0 } else { e1 };
        assert_eq!(*uk, want, "step {k}");
    }
    assert_rollout(&c, &x);
}

#[test]
fn hybrid_first_holds_the_first_explicit_input() {
    let mut c = hybrid(Mode::Rti, WarmStart::HybridFirst);
    let x = moving_state();
    assert!(c.guess_for(&x, &mca_model::planar(0.8, -0.4)));
    let e0 = c.explicit_input(0);
    assert!(plan(&c).iter().all(|u| *u == e0));
    assert_rollout(&c, &x);
}

#[test]
fn cold_and_hold_first_guesses() {
    let x = moving_state();
    let r = [mca_model::planar(0.8, -0.4)];
    let mut c = hybrid(Mode::Rti, WarmStart::Cold);
    c.guess_for(&x, &r[0]);
    assert!(plan(&c).iter().all(|u| *u == Input::zeros()));
    assert_rollout(&c, &x);
    let mut c = hybrid(Mode::Rti, WarmStart::HoldFirst);
    let mut u = Input::zeros();
    c.step(&x, &r, &mut u);
    let first = c.nmpc().solver().input(0);
    c.guess_for(&x, &r[0]);
    assert!(plan(&c).iter().all(|v| *v == first));
    assert_rollout(&c, &x);
}

#[test]
fn shift_repeats_the_last_stage() {
    let mut c = hybrid(Mode::Rti, WarmStart::Shift);
    let x = moving_state();
    let mut u = Input::zeros();
    c.step(&x, &[mca_model::planar(0.8, -0.4)], &mut u);
    let (xs, us) = (
        c.nmpc().solver().states().to_vec(),
        c.nmpc().solver().inputs().to_vec(),
    );
    c.guess_for(&x, &mca_model::planar(0.8, -0.4));
    let (xs2, us2) = (c.nmpc().solver().states(), c.nmpc().solver().inputs());
    let n = us.len();
    for k in 0..n - 1 {
        assert_eq!(us2[k], us[k + 1]);
        assert_eq!(xs2[k], xs[k + 1]);
    }
    assert_eq!(us2[n - 1], us[n - 1]);
    assert_eq!(xs2[n], xs[n]);
}

/// In sqp mode every strategy converges to the same optimum each step, so the closed loops are
/// the same and their RMSEs agree (to 1%, the figure; they agree far closer), with
/// either inner QP solver.
#[test]
fn every_strategy_reaches_the_same_tracking_in_sqp_mode() {
    let base = same_tracking(QpSolverKind::Ipm);
    let with_active_set = same_tracking(QpSolverKind::ActiveSet);
    // both solve every step's OCP to the KKT tolerance (1e-6), so the closed loops coincide up to
    // the SQP's different paths to it (on multi-event the RMSEs agreed to 1e-6); 1e-3 is a
    // bound well inside the strategies' 1%
    assert!(
        (with_active_set - base).abs() <= 1e-3 * base,
        "active-set {with_active_set} vs ipm {base}"
    );
}

/// The strategies' RMSEs (long) agree to 1%; returns cold's.
fn same_tracking(qp: QpSolverKind) -> f64 {
    let cfg = CueingConfig::default();
    let model = PlatformModel::new(&cfg.model);
    let r = Scenario::MultiEvent { duration_s: 6.0 }
        .reference(0.01)
        .unwrap();
    let mut rmse = Vec::new();
    for s in WarmStart::ALL {
        let mut c = hybrid_with(Mode::Sqp, s, qp);
        let mut x = State::zeros();
        let mut u = Input::zeros();
        let mut se = 0.0;
        for k in 0..r.len() {
            let end = (k + 51).min(r.len());
            c.step(&x, &r.samples[k..end], &mut u);
            // the QP's step met the input bounds: the solver's final clamp moved nothing
            // beyond the QP's tolerance (1e-8 of a bound of a few m/s^2)
            let moved = c.nmpc().last_report().map_or(f64::NAN, |r| r.clamped);
            assert!(
                moved <= 1e-6,
                "{} step {k}: clamp moved {moved:e}",
                s.as_str()
            );
            let f = model.output(&x);
            se += (f[0] - r.samples[k][0]).powi(2);
            x = model.step(&x, &u);
        }
        rmse.push((s, (se / r.len() as f64).sqrt()));
    }
    let base = rmse[0].1;
    for (s, v) in &rmse {
        assert!(
            (v - base).abs() <= 0.01 * base,
            "{} ({qp:?}): rmse {v} vs cold {base}",
            s.as_str()
        );
    }
    base
}

fn bounded(u: &Input) -> bool {
    let cons = Constraints::new(&CueingConfig::default().model);
    u.iter().all(|v| v.is_finite()) && cons.max_input_violation(u) == 0.0
}

#[test]
fn nan_reference_keeps_a_bounded_command() {
    let mut c = hybrid(Mode::Rti, WarmStart::HybridAll);
    let mut u = mca_model::planar_input(7.0, 0.0, 0.0, 0.0);
    let rep = c.step(&State::zeros(), &[mca_model::planar(f64::NAN, 0.0)], &mut u);
    assert_eq!(rep.status, StepStatus::NonFinite);
    assert!(bounded(&u));
}

#[test]
fn state_outside_the_table_is_a_counted_miss() {
    let mut c = hybrid(Mode::Rti, WarmStart::HybridAll);
    let mut x = State::zeros();
    x[ix::V_LONG] = 7.0; // fast, near the displacement bound: no explicit solution
    x[ix::S_LONG] = 0.3;
    let mut u = Input::zeros();
    let rep = c.step(&x, &[mca_model::planar(0.5, 0.5)], &mut u);
    assert!(rep.explicit_miss);
    // the solver's own input (before the controller's clamp) keeps the bounds
    assert!(bounded(&c.nmpc().solver().input(0)));
    // and inside, no miss
    let rep = c.step(&State::zeros(), &[mca_model::planar(0.5, 0.5)], &mut u);
    assert!(!rep.explicit_miss);
}

#[test]
fn iteration_cap_of_one_gives_the_best_iterate_and_the_table_as_fallback() {
    let cfg = CueingConfig::default();
    let settings = NmpcSettings {
        mode: Mode::Sqp,
        max_iterations: 1,
        ..NmpcSettings::from_config(&cfg.nmpc)
    };
    let mut c = <HybridController>::new(&cfg, settings, WarmStart::Cold, table()).unwrap();
    let x = moving_state();
    let mut u = Input::zeros();
    let rep = c.step(&x, &[mca_model::planar(1.5, -1.5)], &mut u);
    assert_eq!(rep.status, StepStatus::MaxIterations);
    // the command is the best iterate's first input
    let mut best = c.nmpc().solver().input(0);
    Constraints::new(&cfg.model).clamp_input(&mut best);
    assert_eq!(u, best);
    assert!(bounded(&u));
    // the supervisor's table rung is the explicit law's first input at this parameter
    let mut e = c.explicit_input(0);
    Constraints::new(&cfg.model).clamp_input(&mut e);
    let mut f = Input::zeros();
    assert!(c.fallback(Rung::Table, &x, &mut f));
    assert_eq!(f, e);
    assert!(bounded(&f));
    // no converged plan yet: no previous-plan rung
    assert!(!c.fallback(Rung::PreviousPlan, &x, &mut f));
}

#[test]
fn zero_deadline_commands_a_bounded_fallback() {
    let cfg = CueingConfig::default();
    let settings = NmpcSettings {
        mode: Mode::Sqp,
        time_budget: Some(Duration::ZERO),
        ..NmpcSettings::from_config(&cfg.nmpc)
    };
    for strategy in [WarmStart::HybridAll, WarmStart::Shift] {
        let mut c = <HybridController>::new(&cfg, settings, strategy, table()).unwrap();
        let mut u = Input::zeros();
        for _ in 0..3 {
            let rep = c.step(&moving_state(), &[mca_model::planar(1.0, 1.0)], &mut u);
            assert_eq!(rep.status, StepStatus::Deadline);
            assert!(bounded(&u));
        }
    }
}
