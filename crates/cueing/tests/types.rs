//! What the types promise beyond one step: the ones that cross threads are `Send`, settings
//! changed on a solver act as a solver built with them, and a short preview window is the
//! long one with its last sample held.

use mca_cueing::config::CueingConfig;
use mca_cueing::nmpc::{NmpcController, WarmStart};
use mca_cueing::supervisor::Supervisor;
use mca_cueing::{Controller, SupervisedController};
use mca_implicit::{Mode, NmpcSettings, NmpcSolver, QpSolverKind};
use mca_model::{Input, Output, PlatformModel, State};
use mca_scenarios::Scenario;

fn is_send<T: Send>() {}

/// A controller goes to `mca serve`'s thread, the C library's caller's or Python's.
#[test]
fn the_types_that_cross_threads_are_send() {
    is_send::<NmpcController>();
    is_send::<mca_cueing::hybrid::HybridController>();
    is_send::<mca_cueing::washout::ClassicalWashout>();
    is_send::<NmpcSolver>();
    is_send::<Supervisor>();
    is_send::<Box<dyn Controller + Send>>();
    is_send::<SupervisedController<'static>>();
}

fn commands(c: &mut NmpcController, steps: usize) -> Vec<Input> {
    let cfg = CueingConfig::default();
    let model = PlatformModel::new(&cfg.model);
    let r = Scenario::MultiEvent { duration_s: 20.0 }
        .reference(cfg.model.platform.ts_s)
        .unwrap();
    let mut x = State::zeros();
    let mut u = Input::zeros();
    let mut out = Vec::new();
    for k in 0..steps {
        let end = (k + 51).min(r.len());
        c.step(&x, &r.samples[k..end], &mut u);
        out.push(u);
        x = model.step(&x, &u);
    }
    out
}

/// `set_settings` leaves nothing of the old settings behind: from the same start, a controller
/// whose settings were changed commands bit for bit what one built with them does.
#[test]
fn settings_updated_equal_settings_built_fresh() {
    let cfg = CueingConfig::default();
    let base = NmpcSettings::from_config(&cfg.nmpc);
    let a = NmpcSettings {
        mode: Mode::Rti,
        qp_solver: QpSolverKind::ActiveSet,
        ..base
    };
    let b = NmpcSettings {
        mode: Mode::Sqp,
        qp_solver: QpSolverKind::Ipm,
        soft_l1: base.soft_l1 * 2.0,
        ..base
    };
    let mut changed = <NmpcController>::new(&cfg, a, WarmStart::Shift).unwrap();
    changed.solver_mut().set_settings(b).unwrap();
    let mut fresh = <NmpcController>::new(&cfg, b, WarmStart::Shift).unwrap();
    let (x, y) = (commands(&mut changed, 300), commands(&mut fresh, 300));
    for (k, (p, q)) in x.iter().zip(&y).enumerate() {
        assert_eq!(p, q, "step {k}");
    }
}

/// The preview reference (`nmpc.reference = "preview"`): a window shorter than the horizon
/// holds its last sample, so one sample commands what fifty-one copies of it do, and a window
/// whose future differs commands otherwise; with `hold` (the paper's) only the first sample
/// counts.
#[test]
fn the_preview_reference_reads_the_window_and_holds_its_last_sample() {
    use mca_implicit::ReferenceMode;
    let first_command = |mode: ReferenceMode, window: &[Output]| {
        let mut cfg = CueingConfig::default();
        cfg.nmpc.reference = mode;
        let settings = NmpcSettings::from_config(&cfg.nmpc);
        let mut c = <NmpcController>::new(&cfg, settings, WarmStart::Shift).unwrap();
        let mut u = Input::zeros();
        // a state away from rest, so that no input sits on its bound
        let mut x = State::zeros();
        x[mca_model::ix::V_LONG] = 0.1;
        c.step(&x, window, &mut u);
        u
    };
    let cfg = CueingConfig::default();
    let r = mca_model::planar(0.3, -0.2);
    let held = vec![r; cfg.horizon() + 1];
    let mut changing = held.clone();
    for (k, s) in changing.iter_mut().enumerate().skip(5) {
        *s = mca_model::planar(-0.3 + 0.01 * k as f64, 0.2);
    }
    let p = ReferenceMode::Preview;
    assert_eq!(first_command(p, &[r]), first_command(p, &held));
    assert_ne!(
        first_command(p, &changing),
        first_command(p, &held),
        "the preview beyond the first sample changed nothing"
    );
    let h = ReferenceMode::Hold;
    assert_eq!(first_command(h, &changing), first_command(h, &held));
}

/// The per-phase times are off by default (no report carries them) and, switched on, change
/// no command and add up to at most the solve's time.
#[test]
fn phase_times_are_off_by_default_and_change_nothing_when_on() {
    let cfg = CueingConfig::default();
    let base = NmpcSettings {
        mode: Mode::Sqp,
        ..NmpcSettings::from_config(&cfg.nmpc)
    };
    let timed = NmpcSettings {
        time_phases: true,
        ..base
    };
    let mut off = <NmpcController>::new(&cfg, base, WarmStart::Shift).unwrap();
    let mut on = <NmpcController>::new(&cfg, timed, WarmStart::Shift).unwrap();
    let r = vec![mca_model::planar(0.5, -0.3); cfg.horizon() + 1];
    let mut x = State::zeros();
    let model = PlatformModel::new(&cfg.model);
    let (mut u, mut v) = (Input::zeros(), Input::zeros());
    for k in 0..50 {
        let a = off.step(&x, &r, &mut u);
        let b = on.step(&x, &r, &mut v);
        assert_eq!(u, v, "step {k}");
        assert!(a.phases.is_none());
        let p = b.phases.expect("timed");
        let parts = p.linearise_us + p.qp_us + p.line_search_us;
        assert!(p.qp_us > 0.0 && p.linearise_us > 0.0, "{p:?}");
        assert!(parts <= p.solve_us * (1.0 + 1e-9), "{p:?}");
        x = model.step(&x, &u);
    }
}

/// The supervisor's share of a step is timed with the solver's phases (one switch) and not
/// without.
#[test]
fn the_supervisors_share_is_timed_with_the_phases() {
    use mca_cueing::supervisor::Request;
    let cfg = CueingConfig::default();
    for timed in [false, true] {
        let settings = NmpcSettings {
            time_phases: timed,
            ..NmpcSettings::from_config(&cfg.nmpc)
        };
        let c = <NmpcController>::new(&cfg, settings, WarmStart::Shift).unwrap();
        let mut sc = SupervisedController::new(Box::new(c), &cfg).unwrap();
        let mut engaged = 0;
        for _ in 0..100 {
            sc.window_mut()[0] = mca_model::planar(0.4, 0.2);
            let s = sc.step(&State::zeros(), 1, true, Request::None);
            if s.report.phases.is_some() {
                engaged += 1;
                let sup = s.supervisor_us().expect("timed with the phases");
                assert!(sup >= 0.0 && sup <= s.solve_us, "{sup} of {}", s.solve_us);
            } else {
                assert!(s.supervisor_us().is_none() || timed);
            }
        }
        assert_eq!(engaged > 0, timed);
    }
}
