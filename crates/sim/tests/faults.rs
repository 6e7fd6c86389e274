//! Faults injected into supervised closed loops: each kind on purpose, random faults under
//! random references and budgets (a property test), and a short soak of every controller.
//! Every command sent must be finite, inside the input bounds, and lead from a state inside the
//! limits to a state inside them to the supervisor's tolerance.

use std::sync::OnceLock;
use std::time::Duration;

use mca_config::Config;
use mca_cueing::hybrid::HybridController;
use mca_cueing::nmpc::{NmpcController, WarmStart};
use mca_cueing::supervisor::{Rung, Supervisor, SupervisorState};
use mca_cueing::washout::ClassicalWashout;
use mca_cueing::{Controller, StepStatus};
use mca_explicit::{build, LinearMpc, Table};
use mca_implicit::{Mode, NmpcSettings, QpSolverKind};
use mca_model::{Constraints, PlatformModel, State};
use mca_scenarios::Scenario;
use mca_sim::faults::{Fault, FaultKind, Faults};
use mca_sim::metrics::SafetyStats;
use mca_sim::soak::{soak, SoakSettings};
use mca_sim::{simulate, Setup, Trace};
use proptest::prelude::*;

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

fn nmpc(mode: Mode, budget: Option<Duration>) -> NmpcController {
    let cfg = Config::default();
    let settings = NmpcSettings {
        mode,
        time_budget: budget,
        ..NmpcSettings::from_config(&cfg.nmpc)
    };
    <NmpcController>::new(&cfg.cueing(), settings, WarmStart::Shift).unwrap()
}

fn run(
    c: &mut (dyn Controller + Send),
    scenario: Scenario,
    faults: &Faults,
) -> (Trace, SafetyStats) {
    run_on(&Config::default(), c, scenario, faults)
}

/// [`run`] under a configuration; its figures count the legs where it holds them.
fn run_on(
    cfg: &Config,
    c: &mut (dyn Controller + Send),
    scenario: Scenario,
    faults: &Faults,
) -> (Trace, SafetyStats) {
    let r = scenario.reference(cfg.platform.ts_s).unwrap();
    run_reference(cfg, c, &r, faults)
}

/// [`run_on`] of a reference.
fn run_reference(
    cfg: &Config,
    c: &mut (dyn Controller + Send),
    r: &mca_scenarios::Reference,
    faults: &Faults,
) -> (Trace, SafetyStats) {
    let r = r.clone();
    let model = PlatformModel::new(&cfg.model());
    let sup = Supervisor::new(&cfg.cueing(), cfg.horizon()).unwrap();
    let setup = Setup {
        model: &model,
        reference: &r,
        x0: State::zeros(),
        preview: cfg.horizon(),
        faults,
        emulator: None,
    };
    let trace = simulate(
        &mut mca_cueing::SupervisedController::borrowing(c, sup),
        &setup,
        |_, _, _| {},
    );
    let mut s = SafetyStats::of(&cfg.cueing());
    for row in &trace.rows {
        s.push(&model, &row.x, &row.u, row.rung, row.admissible);
    }
    (trace, s)
}

/// A configuration file of the project's `config/`.
fn config_file(name: &str) -> Config {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config")
        .join(name);
    Config::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn assert_held(s: &SafetyStats, what: &str) {
    let (v, c) = s.worst();
    assert!(s.held(), "{what}: {} by {v:.3e}, {s:?}", c.name());
}

#[test]
fn each_fault_kind_keeps_the_platform_inside() {
    let me = Scenario::MultiEvent { duration_s: 12.0 };
    let cases: [(&str, FaultKind); 6] = [
        ("nan", FaultKind::Nan),
        ("spike", FaultKind::Spike(1e30)),
        ("spike-negative", FaultKind::Spike(-50.0)),
        ("stall", FaultKind::Stall(0.5)),
        ("solver-slow", FaultKind::SolverSlow(1.0)),
        ("state-jump", FaultKind::StateJump(0.05)),
    ];
    for (name, kind) in cases {
        let faults = Faults::new(vec![Fault { t: 3.0, kind }]);
        let mut c = nmpc(Mode::Rti, None);
        let (trace, s) = run(&mut c, me.clone(), &faults);
        assert_held(&s, name);
        let k = trace.rows.iter().position(|r| r.fault.is_some()).unwrap();
        assert_eq!(k, 300, "{name}");
        let after = &trace.rows[k..k + 150];
        match kind {
            FaultKind::Nan => assert!(trace.rows[k].guard.replaced),
            FaultKind::Spike(_) => assert!(trace.rows[k].guard.clipped),
            // 0.5 s without a fresh sample: washed out (stale after 0.1 s)
            FaultKind::Stall(_) => {
                assert!(after.iter().any(|r| r.state == SupervisorState::WashingOut));
                assert!(trace
                    .events
                    .iter()
                    .any(|e| e.cause.as_str() == "stale input"));
            }
            // every solve ends at its deadline: the best iterate (the shifted plan), or a rung
            // below it, never the controller's primary command
            FaultKind::SolverSlow(_) => {
                assert!(after[..90].iter().all(|r| r.rung != Rung::Primary));
                assert!(after[..90].iter().all(|r| {
                    r.report.status == mca_cueing::StepStatus::Deadline
                        || r.state != SupervisorState::Engaged
                }));
            }
            FaultKind::StateJump(v) => {
                let dx = trace.rows[k].x[mca_model::ix::S_LONG]
                    - trace.rows[k - 1].x[mca_model::ix::S_LONG];
                // the step's own motion adds |v| Ts, a few mm at multi-event's speeds
                assert!((dx - v).abs() < 0.02, "{dx}");
            }
        }
    }
}

#[test]
fn a_jump_out_of_the_workspace_is_brought_back() {
    let faults = Faults::new(vec![Fault {
        t: 2.0,
        kind: FaultKind::StateJump(0.6),
    }]);
    let mut c = nmpc(Mode::Rti, None);
    let (trace, s) = run(&mut c, Scenario::MultiEvent { duration_s: 20.0 }, &faults);
    assert_held(&s, "jump");
    assert!(s.steps_outside > 0);
    assert!(trace
        .events
        .iter()
        .any(|e| e.cause.as_str() == "state outside the limits"));
    // back inside, and engaged again, before the end
    let cfg = Config::default();
    let cons = Constraints::new(&cfg.model());
    let last = trace.rows.last().unwrap();
    assert!(cons.max_state_violation(&last.x).0 <= 1e-3);
    assert!(trace
        .rows
        .iter()
        .skip(1000)
        .any(|r| r.state == SupervisorState::Engaged));
}

/// The hybrid case (1 ms budget, hybrid-all: a frozen command, 78.8 m of drift) made
/// deterministic with a zero budget.
#[test]
fn hybrid_with_no_time_keeps_the_platform_inside() {
    let cfg = Config::default();
    for mode in [Mode::Rti, Mode::Sqp] {
        let settings = NmpcSettings {
            mode,
            time_budget: Some(Duration::ZERO),
            ..NmpcSettings::from_config(&cfg.nmpc)
        };
        let mut c = <HybridController>::new(&cfg.cueing(), settings, WarmStart::HybridAll, table())
            .unwrap();
        let (_, s) = run(
            &mut c,
            Scenario::MultiEvent { duration_s: 20.0 },
            &Faults::none(),
        );
        assert_held(&s, "hybrid-all, zero budget");
    }
}

/// In rti mode every hard state limit holds to 1 mm (1e-3 rad, 1e-3 rad/s) by the controller's
/// own commands (the `primary` rung), every strategy.
#[test]
fn rti_keeps_the_workspace_on_every_strategy() {
    let cfg = Config::default();
    let cons = Constraints::new(&cfg.model());
    let model = PlatformModel::new(&cfg.model());
    for strategy in WarmStart::ALL {
        let settings = NmpcSettings::from_config(&cfg.nmpc);
        let mut c: Box<dyn Controller + Send> = if strategy.uses_table() {
            Box::new(<HybridController>::new(&cfg.cueing(), settings, strategy, table()).unwrap())
        } else {
            Box::new(<NmpcController>::new(&cfg.cueing(), settings, strategy).unwrap())
        };
        let (trace, s) = run(
            c.as_mut(),
            Scenario::MultiEvent { duration_s: 20.0 },
            &Faults::none(),
        );
        assert_held(&s, strategy.as_str());
        for r in trace.rows.iter().filter(|r| r.rung == Rung::Primary) {
            let (v, c) = cons.max_state_violation(&model.step(&r.x, &r.u));
            assert!(v <= 1e-3, "{}: {} by {v}", strategy.as_str(), c.name());
        }
    }
}

/// The `shift` NMPC with `settings` on the lap's first 20 s (the circles and tilt rates
/// active), supervised, every command checked against the hard limits (`assert_held`).
fn rti_on_the_lap(cfg: &Config, settings: NmpcSettings, what: &str) -> NmpcController {
    let mut c = <NmpcController>::new(&cfg.cueing(), settings, WarmStart::Shift).unwrap();
    let lap = Scenario::Track {
        path: None,
        duration_s: Some(20.0),
    };
    let (_, s) = run(&mut c, lap, &Faults::none());
    assert_held(&s, what);
    c
}

/// rti's QP tolerances are settings (`nmpc.rti_qp_tol_mu`, `nmpc.rti_qp_tol_residual`): set
/// far looser than their defaults (a QP then stops after one or two iterations, its plan's rows
/// accepted at 1 of their bounds), every command sent on the lap's first 20 s, where the
/// circles and tilt rates are active, still holds the limits.
#[test]
fn rti_with_loose_qps_keeps_the_platform_inside() {
    let cfg = Config::default();
    for (tol_mu, tol_residual) in [(1e-3, 1e-2), (1e-1, 1e-2)] {
        let settings = NmpcSettings {
            mode: Mode::Rti,
            rti_qp_tol_mu: tol_mu,
            rti_qp_tol_residual: tol_residual,
            ..NmpcSettings::from_config(&cfg.nmpc)
        };
        rti_on_the_lap(
            &cfg,
            settings,
            &format!("rti, tol_mu {tol_mu}, tol_residual {tol_residual}"),
        );
    }
}

/// `config/six-dof.toml` (the 6-DoF default, its rti QPs stopped at looser tolerances than the
/// paper's, docs/decisions.md D78, and started from the shifted multipliers on their bounds,
/// D80) on the lap's first 20 s and on the heave and yaw events, with the cold QP start on the
/// lap, and with its tolerances ten times looser still on the lap: every command sent holds
/// every limit of the six degrees of freedom, and every leg its stroke. `config/serve.toml`
/// runs the same QP settings.
#[test]
fn six_dof_rti_with_its_qp_tolerances_keeps_the_platform_and_the_legs_inside() {
    let cfg = config_file("six-dof.toml");
    assert!(cfg.nmpc.leg_limits && cfg.platform.dof == 6);
    // `mca serve`'s file names the same tolerances, so these runs hold for it too
    let serve = config_file("serve.toml");
    assert_eq!(
        (
            serve.nmpc.rti_qp_tol_mu,
            serve.nmpc.rti_qp_tol_residual,
            serve.nmpc.rti_qp_duals_on_bounds
        ),
        (
            cfg.nmpc.rti_qp_tol_mu,
            cfg.nmpc.rti_qp_tol_residual,
            cfg.nmpc.rti_qp_duals_on_bounds
        ),
        "config/serve.toml and config/six-dof.toml"
    );
    // both starts of rti's QPs (D80 and the cold one of D52) are run below
    assert!(cfg.nmpc.rti_qp_duals_on_bounds);
    let lap = || Scenario::Track {
        path: None,
        duration_s: Some(20.0),
    };
    let events = Scenario::MultiEventSix { duration_s: 20.0 };
    let base = NmpcSettings::from_config(&cfg.nmpc);
    let looser = NmpcSettings {
        rti_qp_tol_mu: 10.0 * base.rti_qp_tol_mu,
        rti_qp_tol_residual: 10.0 * base.rti_qp_tol_residual,
        ..base
    };
    let cold = NmpcSettings {
        rti_qp_duals_on_bounds: false,
        ..base
    };
    for (settings, scenario, what) in [
        (base, lap(), "six-dof.toml on the lap"),
        (cold, lap(), "six-dof.toml, cold QP starts, on the lap"),
        (base, events, "six-dof.toml on multi-event-6dof"),
        (looser, lap(), "six-dof.toml, tolerances x10, on the lap"),
    ] {
        assert_eq!(settings.mode, Mode::Rti);
        let mut c =
            mca_cueing::nmpc::NmpcController6::new(&cfg.cueing(), settings, WarmStart::Shift)
                .unwrap();
        let (_, s) = run_on(&cfg, &mut c, scenario, &Faults::none());
        assert!(s.counts_legs(), "{what}");
        assert_held(&s, what);
    }
}

/// With `qp = "auto"` rti hands each step to the active set or the interior point by the size
/// of its shifted working set (`nmpc.rti_active_set_rows`, D46), the active set's iterations in
/// a step bounded (`nmpc.rti_active_set_max_iterations`, D48): at thresholds that make it
/// switch often on the lap's first 20 s (the circles and tilt rates active), and at a budget
/// so small that most of its steps end in the interior point, every command sent still holds
/// the limits, and both solvers did solve steps.
#[test]
fn rti_switching_between_the_qp_solvers_keeps_the_platform_inside() {
    let cfg = Config::default();
    for (rows, budget) in [(40, 1000), (100, 80), (1000, 3)] {
        let settings = NmpcSettings {
            mode: Mode::Rti,
            qp_solver: QpSolverKind::Auto,
            rti_active_set_rows: rows,
            rti_active_set_max_iterations: budget,
            ..NmpcSettings::from_config(&cfg.nmpc)
        };
        let c = rti_on_the_lap(
            &cfg,
            settings,
            &format!("rti, auto, at most {rows} rows, {budget} iterations"),
        );
        let (ipm, active) = c.solver().qp_solves();
        assert!(
            ipm > 100 && active > 100,
            "{rows} rows, {budget} iterations: {ipm} IPM, {active} active-set QPs"
        );
        if budget == 3 {
            // the budget ended the active set's solve in many steps
            assert!(
                c.solver().qp_fallbacks() > 100,
                "{}",
                c.solver().qp_fallbacks()
            );
        }
    }
}

/// With `qp = "auto"` an sqp solve from a guess other than the shifted solution starts with
/// the interior point and hands its further QPs to the active set (`nmpc.sqp_ipm_qps`, D49):
/// from `cold` and from the table's guess (`hybrid-first`) on multi-event's first 10 s (the
/// step at 1 s and its end at 8 s), every step converges, both solvers solve QPs, and every
/// command sent holds the limits.
#[test]
fn sqp_handing_over_to_the_active_set_keeps_the_platform_inside() {
    let cfg = Config::default();
    let settings = NmpcSettings {
        mode: Mode::Sqp,
        qp_solver: QpSolverKind::Auto,
        ..NmpcSettings::from_config(&cfg.nmpc)
    };
    assert_eq!(settings.sqp_ipm_qps, 2);
    for strategy in [WarmStart::Cold, WarmStart::HybridFirst] {
        let me = Scenario::MultiEvent { duration_s: 10.0 };
        let ((trace, s), (ipm, active), fallbacks) = if strategy.uses_table() {
            let mut c =
                <HybridController>::new(&cfg.cueing(), settings, strategy, table()).unwrap();
            let r = run(&mut c, me, &Faults::none());
            let solver = c.nmpc().solver();
            (r, solver.qp_solves(), solver.qp_fallbacks())
        } else {
            let mut c = <NmpcController>::new(&cfg.cueing(), settings, strategy).unwrap();
            let r = run(&mut c, me, &Faults::none());
            (r, c.solver().qp_solves(), c.solver().qp_fallbacks())
        };
        let what = strategy.as_str();
        assert_held(&s, what);
        for r in &trace.rows {
            assert_eq!(r.report.status, StepStatus::Converged, "{what} at {}", r.t);
            assert_eq!(r.rung, Rung::Primary, "{what} at {}", r.t);
        }
        // two interior-point QPs a step where the reference moves, the rest the active set's
        assert!(
            ipm > 1000 && active > 1000,
            "{what}: {ipm} IPM, {active} AS"
        );
        assert_eq!(fallbacks, 0, "{what}");
    }
}

#[test]
fn the_washout_baseline_goes_through_the_supervisor_on_the_lap() {
    let lap = || Scenario::Track {
        path: None,
        duration_s: Some(40.0),
    };
    // the values tuned on multi-event alone leave the workspace by metres: the supervisor
    // brakes them
    let classic = config_file("washout-classic.toml");
    let mut w = ClassicalWashout::new(&classic.cueing());
    let (_, s) = run_on(&classic, &mut w, lap(), &Faults::none());
    assert_held(&s, "washout-classic on the lap");
    assert!(s.rungs[Rung::Brake.index()] > 100);
    // the tuned defaults keep the limits by their own command
    let mut w = ClassicalWashout::new(&Config::default().cueing());
    let (_, s) = run(&mut w, lap(), &Faults::none());
    assert_held(&s, "washout on the lap");
    assert_eq!(s.rungs[Rung::Primary.index()], s.steps, "{:?}", s.rungs);
}

fn arb_faults() -> impl Strategy<Value = Vec<(f64, u8, f64)>> {
    proptest::collection::vec((0.0..6.0f64, 0u8..5, 0.0..1.0f64), 0..6)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// Random sines and steps, random faults, a random (deterministic) budget: zero or none, in
    /// both modes and for the washout.
    #[test]
    fn never_a_violation_nor_a_non_finite_command(
        amp in -3.0..3.0f64,
        freq in 0.05..2.0f64,
        sine in any::<bool>(),
        faults in arb_faults(),
        which in 0u8..4,
    ) {
        let scenario = if sine {
            Scenario::Sine { amplitude: amp, frequency_hz: freq, duration_s: 6.0 }
        } else {
            Scenario::Step { amplitude: amp, duration_s: 6.0 }
        };
        let faults = Faults::from_draws(&faults);
        let mut c: Box<dyn Controller + Send> = match which {
            0 => Box::new(nmpc(Mode::Rti, None)),
            1 => Box::new(nmpc(Mode::Rti, Some(Duration::ZERO))),
            2 => Box::new(nmpc(Mode::Sqp, None)),
            _ => Box::new(ClassicalWashout::new(&Config::default().cueing())),
        };
        let (_, s) = run(c.as_mut(), scenario, &faults);
        let (v, con) = s.worst();
        prop_assert!(s.held(), "{} by {:.3e}: {:?}", con.name(), v, s);
    }

    /// The same with the legs' stroke a limit (`nmpc.leg_limits`): the legs counted in every
    /// figure, and held.
    #[test]
    fn with_leg_limits_no_leg_leaves_its_stroke(
        amp in -3.0..3.0f64,
        freq in 0.05..2.0f64,
        sine in any::<bool>(),
        faults in arb_faults(),
        which in 0u8..3,
    ) {
        let mut cfg = Config::default();
        cfg.nmpc.leg_limits = true;
        let scenario = if sine {
            Scenario::Sine { amplitude: amp, frequency_hz: freq, duration_s: 6.0 }
        } else {
            Scenario::Step { amplitude: amp, duration_s: 6.0 }
        };
        let faults = Faults::from_draws(&faults);
        let settings = |budget| NmpcSettings {
            time_budget: budget,
            ..NmpcSettings::from_config(&cfg.nmpc)
        };
        let mut c: Box<dyn Controller + Send> = match which {
            0 => Box::new(<NmpcController>::new(&cfg.cueing(), settings(None), WarmStart::Shift).unwrap()),
            1 => Box::new(
                <NmpcController>::new(&cfg.cueing(), settings(Some(Duration::ZERO)), WarmStart::Shift)
                    .unwrap(),
            ),
            _ => Box::new(ClassicalWashout::new(&cfg.cueing())),
        };
        let (_, s) = run_on(&cfg, c.as_mut(), scenario, &faults);
        prop_assert!(s.counts_legs());
        prop_assert!(
            s.held(),
            "legs by {:.3e} m, {:?} by {:.3e}: {:?}",
            s.max_leg_violation,
            s.worst().1.name(),
            s.worst().0,
            s
        );
    }
}

/// A random 6-DoF reference: sines of their own amplitude and frequency on every channel (the
/// yaw rate's up to 0.6 rad/s, the vertical force's up to 4 m/s^2).
fn six_dof_sines(amp: [f64; 4], freq: [f64; 4], ts: f64) -> mca_scenarios::Reference {
    let n = mca_scenarios::steps(6.0, ts);
    let samples = (0..n)
        .map(|k| {
            let t = k as f64 * ts;
            mca_model::Output::from_fn(|i, _| {
                amp[i] * (2.0 * std::f64::consts::PI * freq[i] * t).sin()
            })
        })
        .collect();
    mca_scenarios::Reference { ts, samples }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10, ..ProptestConfig::default() })]

    /// In 6-DoF, random sines on all four channels, random faults, a random budget, with and
    /// without the legs: every limit of all six degrees of freedom held, every leg in its
    /// stroke where the legs are held, never a non-finite command.
    #[test]
    fn six_dof_never_a_violation_nor_a_leg_out_of_its_stroke(
        amp in proptest::array::uniform4(-1.0..1.0f64),
        freq in proptest::array::uniform4(0.05..2.0f64),
        faults in arb_faults(),
        which in 0u8..4,
        legs in any::<bool>(),
    ) {
        let mut cfg = Config::default();
        cfg.platform.dof = 6;
        cfg.nmpc.leg_limits = legs;
        let scale = [3.0, 3.0, 4.0, 0.6];
        let amp = [0, 1, 2, 3].map(|i| amp[i] * scale[i]);
        let r = six_dof_sines(amp, freq, cfg.platform.ts_s);
        let settings = |mode, budget| NmpcSettings {
            mode,
            time_budget: budget,
            ..NmpcSettings::from_config(&cfg.nmpc)
        };
        let c6 = |s| mca_cueing::nmpc::NmpcController6::new(&cfg.cueing(), s, WarmStart::Shift).unwrap();
        let mut c: Box<dyn Controller + Send> = match which {
            0 => Box::new(c6(settings(Mode::Rti, None))),
            1 => Box::new(c6(settings(Mode::Rti, Some(Duration::ZERO)))),
            2 => Box::new(c6(settings(Mode::Sqp, None))),
            _ => Box::new(ClassicalWashout::new(&cfg.cueing())),
        };
        let (_, s) = run_reference(&cfg, c.as_mut(), &r, &Faults::from_draws(&faults));
        prop_assert_eq!(s.counts_legs(), legs);
        prop_assert!(
            s.held(),
            "legs by {:.3e} m, {:?} by {:.3e}: {:?}",
            s.max_leg_violation,
            s.worst().1.name(),
            s.worst().0,
            s
        );
    }
}

/// Two simulated minutes of random faults on random references per controller.
#[test]
fn short_soak_of_every_controller() {
    let cfg = Config::default();
    let settings = SoakSettings {
        duration_s: 120.0,
        seed: 7,
        fault_every_s: 5.0,
    };
    let base = NmpcSettings::from_config(&cfg.nmpc);
    let mut controllers: Vec<(&str, Box<dyn Controller + Send>)> = vec![
        ("washout", Box::new(ClassicalWashout::new(&cfg.cueing()))),
        ("nmpc rti", Box::new(nmpc(Mode::Rti, None))),
        ("nmpc sqp", Box::new(nmpc(Mode::Sqp, None))),
        (
            "hybrid rti",
            Box::new(
                <HybridController>::new(&cfg.cueing(), base, WarmStart::HybridAll, table())
                    .unwrap(),
            ),
        ),
    ];
    for (name, c) in &mut controllers {
        let r = soak(&cfg, c.as_mut(), &settings, |_| {}).unwrap();
        assert_held(&r.safety, name);
        assert_eq!(r.safety.steps, 12_001);
        assert!(r.faults.iter().sum::<u64>() > 10, "{name}: {:?}", r.faults);
        assert!(
            r.faults.iter().all(|n| *n > 0),
            "{name}: every kind: {:?}",
            r.faults
        );
    }
}

/// The lap case: rti's own commands kept the braking circle to 41 mm only; now to 1 mm
/// (the lap's first 30 s, `shift` and `cold`), with the default QP choice, which in rti is the
/// interior point's every QP since its central cold start (D52: `rti_active_set_rows` 0).
#[test]
fn rti_keeps_the_workspace_on_the_lap() {
    let cfg = Config::default();
    let cons = Constraints::new(&cfg.model());
    let model = PlatformModel::new(&cfg.model());
    for strategy in [WarmStart::Shift, WarmStart::Cold] {
        let mut c = <NmpcController>::new(
            &cfg.cueing(),
            NmpcSettings::from_config(&cfg.nmpc),
            strategy,
        )
        .unwrap();
        let lap = Scenario::Track {
            path: None,
            duration_s: Some(30.0),
        };
        let (trace, s) = run(&mut c, lap, &Faults::none());
        assert_held(&s, strategy.as_str());
        let (ipm, active) = c.solver().qp_solves();
        assert!(
            ipm >= 3000 && active == 0,
            "{ipm} IPM, {active} active-set QPs"
        );
        for r in trace.rows.iter().filter(|r| r.rung == Rung::Primary) {
            let (v, c) = cons.max_state_violation(&model.step(&r.x, &r.u));
            assert!(v <= 1e-3, "{}: {} by {v}", strategy.as_str(), c.name());
        }
    }
}
