//! `Checker`: every converged step's solution checked against Clarabel in a closed loop. It must
//! pass on the default solver, find a solver whose tolerance is too loose, and leave runs it
//! cannot check (rti, a controller without a solver) unchecked.

use mca_config::Config;
use mca_cueing::nmpc::{NmpcController, WarmStart};
use mca_cueing::washout::ClassicalWashout;
use mca_cueing::Controller;
use mca_implicit::{Mode, NmpcSettings, QpSolverKind};
use mca_scenarios::Scenario;
use mca_sim::check::{CheckStats, Checker, CHECK_TOLERANCE};
use mca_sim::faults::Faults;

fn nmpc(mode: Mode, tol: Option<f64>) -> NmpcController {
    nmpc_with(mode, tol, QpSolverKind::Ipm, WarmStart::Cold)
}

fn nmpc_with(mode: Mode, tol: Option<f64>, qp: QpSolverKind, s: WarmStart) -> NmpcController {
    let cfg = Config::default();
    let mut settings = NmpcSettings {
        mode,
        qp_solver: qp,
        ..NmpcSettings::from_config(&cfg.nmpc)
    };
    if let Some(t) = tol {
        settings.tol = t;
    }
    <NmpcController>::new(&cfg.cueing(), settings, s).unwrap()
}

/// The multi-event scenario's first 1.5 s (the braking event from 1 s on), checked every step.
fn checked_run(c: &mut (dyn Controller + Send)) -> (CheckStats, usize) {
    checked_run_for(c, 1.5)
}

fn checked_run_for(c: &mut (dyn Controller + Send), duration_s: f64) -> (CheckStats, usize) {
    let cfg = Config::default();
    let r = Scenario::MultiEvent { duration_s }
        .reference(cfg.platform.ts_s)
        .unwrap();
    let mut checker = Checker::new(1);
    let (trace, _) = mca_sim::runner::run(&cfg, c, "check", &r, &Faults::none(), |k, row, c| {
        checker.after_step(k, row, c)
    })
    .unwrap();
    (checker.stats, trace.rows.len())
}

#[test]
fn converged_solutions_pass() {
    let (s, steps) = checked_run(&mut nmpc(Mode::Sqp, None));
    assert_eq!(s.checked + s.unchecked, steps);
    assert_eq!(s.checked, steps, "{s:?}");
    assert!(s.passed(), "{s:?}");
    assert!(s.max_suboptimality <= CHECK_TOLERANCE / 10.0, "{s:?}");
}

/// The active-set QP's solutions on the braking event (shift) pass too (its solutions can end
/// 1e-9 outside a soft side, the case [`mca_sim::check::CHECK_STEP_TOLERANCE`] is for).
#[test]
fn active_set_solutions_pass() {
    let mut c = nmpc_with(Mode::Sqp, None, QpSolverKind::ActiveSet, WarmStart::Shift);
    let (s, steps) = checked_run_for(&mut c, 1.8);
    assert_eq!(s.checked, steps, "{s:?}");
    assert!(s.passed(), "{s:?}");
    assert!(s.max_input_step <= 1e-3, "{s:?}");
}

#[test]
fn a_loose_tolerance_fails() {
    // a KKT test at 0.05: the solves stop several iterations short
    let (s, _) = checked_run(&mut nmpc(Mode::Sqp, Some(0.05)));
    assert!(s.checked > 0);
    assert!(!s.passed(), "{s:?}");
    assert!(s.max_suboptimality > 10.0 * CHECK_TOLERANCE, "{s:?}");
    assert!(s.worst_step.is_some());
}

#[test]
fn what_cannot_be_checked_is_not() {
    let (s, steps) = checked_run(&mut nmpc(Mode::Rti, None));
    assert_eq!((s.checked, s.unchecked), (0, steps));
    let cfg = Config::default();
    let (s, steps) = checked_run(&mut ClassicalWashout::new(&cfg.cueing()));
    assert_eq!((s.checked, s.unchecked), (0, steps));
}

/// The 6-DoF OCP's converged solutions (18 states, 6 inputs, the legs held) pass the check
/// against Clarabel, with both QP solvers, on multi-event's heave and yaw events.
#[test]
fn six_dof_converged_solutions_pass() {
    let mut cfg = Config::default();
    cfg.platform.dof = 6;
    cfg.nmpc.leg_limits = true;
    let r = Scenario::MultiEventSix { duration_s: 6.0 }
        .reference(cfg.platform.ts_s)
        .unwrap();
    for (qp, s) in [
        (QpSolverKind::Ipm, WarmStart::Cold),
        (QpSolverKind::Auto, WarmStart::Shift),
    ] {
        let settings = NmpcSettings {
            mode: Mode::Sqp,
            qp_solver: qp,
            ..NmpcSettings::from_config(&cfg.nmpc)
        };
        let mut c = mca_cueing::nmpc::NmpcController6::new(&cfg.cueing(), settings, s).unwrap();
        let mut checker = Checker::new(5);
        let (trace, summary) =
            mca_sim::runner::run(&cfg, &mut c, "check6", &r, &Faults::none(), |k, row, c| {
                checker.after_step(k, row, c)
            })
            .unwrap();
        let st = checker.stats;
        assert_eq!(st.checked + st.unchecked, trace.rows.len().div_ceil(5));
        assert!(st.checked >= trace.rows.len() / 5 - 2, "{qp:?}: {st:?}");
        assert!(st.passed(), "{qp:?}: {st:?}");
        // the heave and yaw events moved the platform
        let d = summary.six_dof.unwrap();
        assert!(
            d.workspace_use[2] > 0.05 && d.workspace_use[5] > 0.05,
            "{d:?}"
        );
    }
}
