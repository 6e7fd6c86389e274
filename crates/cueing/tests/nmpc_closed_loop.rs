//! The NMPC in closed loop: every command within its bound exactly, every hard state constraint
//! within 1e-6 (sqp mode), and a disturbed platform brought back.

use mca_cueing::config::CueingConfig;
use mca_cueing::nmpc::{NmpcController, WarmStart};
use mca_cueing::{Controller, StepStatus};
use mca_implicit::{Mode, NmpcSettings};
use mca_model::{ix, Constraints, Input, PlatformModel, State, StateConstraint};
use mca_scenarios::Scenario;

fn controller(mode: Mode, strategy: WarmStart) -> NmpcController {
    let cfg = CueingConfig::default();
    let settings = NmpcSettings {
        mode,
        ..NmpcSettings::from_config(&cfg.nmpc)
    };
    <NmpcController>::new(&cfg, settings, strategy).unwrap()
}

/// The most the solver's final clamp may move an input onto its box, m/s^2 or rad/s^2: the QP
/// meets the bounds to its tolerance, 1e-8 of a bound normalised to one (bounds of a few units),
/// so a move beyond 1e-6 is a QP step outside its bounds.
const CLAMP_TOL: f64 = 1e-6;

/// Returns (largest move of the solver's final clamp, largest state violation, worst
/// constraint).
fn run(c: &mut NmpcController, s: &Scenario) -> (f64, f64, &'static str) {
    let cfg = CueingConfig::default();
    let model = PlatformModel::new(&cfg.model);
    let cons = Constraints::new(&cfg.model);
    let r = s.reference(cfg.model.platform.ts_s).unwrap();
    let mut x = State::zeros();
    let mut u = Input::zeros();
    let (mut du, mut dx, mut worst) = (0.0f64, 0.0f64, "");
    for k in 0..r.len() {
        let end = (k + 51).min(r.len());
        let rep = c.step(&x, &r.samples[k..end], &mut u);
        assert!(
            matches!(rep.status, StepStatus::Converged),
            "{} step {k}: {:?}",
            s.label(),
            rep.status
        );
        // how far the solver's final clamp moved its inputs onto their box (the command sent
        // is clamped by construction, so only this move shows a QP step outside the bounds)
        assert!(u.iter().all(|v| v.is_finite()));
        du = du.max(c.last_report().map_or(f64::NAN, |r| r.clamped));
        x = model.step(&x, &u);
        let (v, which) = cons.max_state_violation(&x);
        if v > dx {
            dx = v;
            worst = which.name();
        }
    }
    (du, dx, worst)
}

fn paper_set_part(amplitude: f64) {
    for s in Scenario::paper_test_set() {
        let a = match s {
            Scenario::Sine { amplitude, .. } | Scenario::Step { amplitude, .. } => amplitude,
            _ => 0.5,
        };
        let include_multi = amplitude == 0.5 && matches!(s, Scenario::MultiEvent { .. });
        if a != amplitude && !include_multi {
            continue;
        }
        if matches!(s, Scenario::MultiEvent { .. }) && !include_multi {
            continue;
        }
        let mut c = controller(Mode::Sqp, WarmStart::Shift);
        let (du, dx, worst) = run(&mut c, &s);
        assert!(
            du <= CLAMP_TOL,
            "{}: the clamp moved an input by {du:e}",
            s.label()
        );
        assert!(dx <= 1e-6, "{}: {worst} violated by {dx:e}", s.label());
    }
}

#[test]
fn paper_set_amplitude_0_5_and_multi_event() {
    paper_set_part(0.5);
}

#[test]
fn paper_set_amplitude_1() {
    paper_set_part(1.0);
}

#[test]
fn paper_set_amplitude_1_5() {
    paper_set_part(1.5);
}

#[test]
fn paper_set_amplitude_2() {
    paper_set_part(2.0);
}

#[test]
fn rti_commands_stay_within_bounds_on_the_multi_event_scenario() {
    // rti: one QP per step; inputs exact, states up to the linearisation error of the circles
    let mut c = controller(Mode::Rti, WarmStart::Shift);
    let (du, dx, _) = run(&mut c, &Scenario::MultiEvent { duration_s: 20.0 });
    assert!(du <= CLAMP_TOL, "the clamp moved an input by {du:e}");
    assert!(dx <= 1e-2, "rti violation {dx:e}");
}

#[test]
fn platform_outside_the_workspace_is_brought_back() {
    let cfg = CueingConfig::default();
    let model = PlatformModel::new(&cfg.model);
    let cons = Constraints::new(&cfg.model);
    for mode in [Mode::Rti, Mode::Sqp] {
        let mut c = controller(mode, WarmStart::Shift);
        // 0.67 m off centre, moving outwards, tilted beyond the rate limit
        let mut x = State::zeros();
        x[ix::S_LONG] = 0.6;
        x[ix::S_LAT] = -0.3;
        x[ix::V_LONG] = 0.4;
        x[ix::OMEGA_LAT] = 0.08;
        let mut u = Input::zeros();
        let r = [mca_model::planar(0.0, 0.0)];
        let mut last_violation = f64::INFINITY;
        for k in 0..500 {
            let rep = c.step(&x, &r, &mut u);
            assert!(
                u.iter().all(|v| v.is_finite()),
                "{mode:?} step {k}: {rep:?}"
            );
            // the QP's own step, not the clamped command
            let moved = c.last_report().map_or(f64::NAN, |r| r.clamped);
            assert!(
                moved <= CLAMP_TOL,
                "{mode:?} step {k}: the clamp moved an input by {moved:e}"
            );
            x = model.step(&x, &u);
            last_violation = cons.max_state_violation(&x).0;
        }
        let (_, disp) = cons.eval(StateConstraint::Displacement, &x);
        assert_eq!(disp, 0.0, "{mode:?}: still outside the workspace: {x:?}");
        assert!(
            last_violation <= 1e-6,
            "{mode:?}: violation {last_violation:e} after 5 s"
        );
    }
}

/// The active set's iteration cap (`nmpc.active_set_max_iterations`) hands a QP to the interior
/// point: with a cap of 3, most of multi-event's QPs go that way, and every command still holds
/// its bound exactly and every state its constraints (to 1e-6 in sqp, to rti's linearisation
/// error of the circles in rti).
#[test]
fn qps_past_the_active_set_cap_are_solved_within_the_limits() {
    use mca_implicit::QpSolverKind;
    for (mode, state_tol) in [(Mode::Sqp, 1e-6), (Mode::Rti, 1e-2)] {
        let cfg = CueingConfig::default();
        let mut settings = NmpcSettings {
            mode,
            qp_solver: QpSolverKind::ActiveSet,
            ..NmpcSettings::from_config(&cfg.nmpc)
        };
        settings.active.max_iterations = 3;
        let mut c = <NmpcController>::new(&cfg, settings, WarmStart::Shift).unwrap();
        let (du, dx, worst) = run(&mut c, &Scenario::MultiEvent { duration_s: 10.0 });
        assert!(
            c.solver().qp_fallbacks() > 100,
            "{mode:?}: {} QPs past the cap",
            c.solver().qp_fallbacks()
        );
        assert!(
            du <= CLAMP_TOL,
            "{mode:?}: the clamp moved an input by {du:e}"
        );
        assert!(dx <= state_tol, "{mode:?}: {worst} violated by {dx:e}");
    }
}
