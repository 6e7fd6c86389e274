//! The emulator plant in closed loop: with ideal servos it reproduces the model's specific force
//! to the linearisation's error; with the default servos its legs stay inside their stroke on
//! multi-event, and with leg limits on the whole lap.

use mca_config::Config;
use mca_cueing::nmpc::{NmpcController, WarmStart};
use mca_hexapod::{EmulatorConfig, Hexapod};
use mca_implicit::NmpcSettings;
use mca_model::PlatformModel;
use mca_scenarios::Scenario;
use mca_sim::faults::Faults;
use mca_sim::runner::{run_on, Plant};
use mca_sim::{Summary, Trace};

/// The NMPC (`shift`, the configuration's mode) through the emulator on a scenario.
fn on_the_emulator(cfg: &Config, scenario: Scenario, label: &str) -> (Trace, Summary) {
    let r = scenario.reference_for(&cfg.scenario()).unwrap();
    let settings = NmpcSettings::from_config(&cfg.nmpc);
    let mut c = <NmpcController>::new(&cfg.cueing(), settings, WarmStart::Shift).unwrap();
    run_on(
        cfg,
        Plant::Emulator,
        &mut c,
        label,
        &r,
        &Faults::none(),
        |_, _, _| {},
    )
    .unwrap()
}

#[test]
fn ideal_servos_reproduce_the_models_force_to_the_linearisations_error() {
    // an ideal servo: no delay, no saturation, a bandwidth far above the motion's (its lag,
    // 2 zeta / w = 74 us, and the command's kinks between nodes, w dt = 0.094, cost about
    // 2e-3 m/s^2 at the head: measured 2.2e-3; 1.5e-2 at 1 kHz and 100 substeps)
    let cfg = Config {
        emulator: EmulatorConfig {
            servo_hz: 3000.0,
            servo_damping: 0.7,
            delay_ms: 0.0,
            substeps: 2000,
            saturate: false,
        },
        ..Config::default()
    };
    let (trace, summary) =
        on_the_emulator(&cfg, Scenario::MultiEvent { duration_s: 20.0 }, "ideal");
    let hex = Hexapod::new(&cfg.hexapod).unwrap();
    let model = PlatformModel::new(&cfg.model());
    let g = cfg.platform.gravity_mps2;
    // the exact 3-D force of the motion the model commands, against the linearised y(x) and
    // against what the ideal servos achieved
    let (mut lin, mut servo, mut total, mut excess) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for row in &trace.rows {
        let p = row.plant.unwrap();
        let f3 = hex.head_specific_force(&hex.mca_motion(&row.x), g);
        let y = model.output(&row.x);
        for ch in 0..2 {
            let l = (f3[ch] - y[ch]).abs();
            let s = (p.f[ch] - f3[ch]).abs();
            let t = (p.f[ch] - y[ch]).abs();
            lin = lin.max(l);
            servo = servo.max(s);
            total = total.max(t);
            excess = excess.max(t - l);
        }
    }
    eprintln!("linearisation {lin:.3e}, ideal servo {servo:.3e}, emulator to y(x) {total:.3e}");
    let e = summary.emulator.unwrap();
    assert_eq!(e.end_stop_hits, 0);
    assert_eq!(e.fk_failures, 0);
    // the linearisation's error: y(x) drops the tilt's turn of the translational acceleration
    // (a (1 - cos theta)); on multi-event it is 2.2e-3 m/s^2 at most
    assert!(lin > 1e-4 && lin < 5e-3, "{lin}");
    // the ideal servos follow the commanded legs, so the achieved force is the 3-D force, and
    // it differs from y(x) by the linearisation's error and the servos' residual
    assert!(servo < 3e-3, "{servo}");
    assert!(excess < 3e-3 && total < lin + 3e-3, "{excess} {total}");
}

#[test]
fn the_default_emulator_keeps_its_legs_in_their_stroke_on_multi_event() {
    let cfg = Config::default();
    let (trace, summary) =
        on_the_emulator(&cfg, Scenario::MultiEvent { duration_s: 20.0 }, "default");
    let hex = Hexapod::new(&cfg.hexapod).unwrap();
    for row in &trace.rows {
        let p = row.plant.unwrap();
        assert!(hex.in_stroke(&p.legs), "{}: {:?}", row.t, p.legs);
    }
    let e = summary.emulator.unwrap();
    assert!(e.stroke_use.iter().all(|u| *u < 1.0), "{:?}", e.stroke_use);
    // the servos' lag costs tracking, but the achieved force still follows the reference
    assert!(e.corr_long.unwrap() > 0.7 && e.corr_lat.unwrap() > 0.7);
    assert!(e.rmse_to_model[0].unwrap() < 0.1 && e.rmse_to_model[1].unwrap() < 0.1);
}

#[test]
fn with_leg_limits_no_leg_leaves_its_stroke_on_the_lap() {
    // the lap through the emulator: without the leg rows its legs strike their end-stops (18
    // times, measured); with them no leg reaches one, and no command's next pose leaves it
    let mut cfg = Config::default();
    cfg.nmpc.leg_limits = true;
    let lap = Scenario::Track {
        path: None,
        duration_s: None,
    };
    let (trace, summary) = on_the_emulator(&cfg, lap, "lap");
    let hex = Hexapod::new(&cfg.hexapod).unwrap();
    let mut worst_model = f64::NEG_INFINITY;
    for row in &trace.rows {
        let p = row.plant.unwrap();
        assert!(
            p.legs.iter().all(|l| *l > hex.leg_min && *l < hex.leg_max),
            "{}: {:?}",
            row.t,
            p.legs
        );
        for l in hex.legs(&hex.mca_pose(&row.x)) {
            worst_model = worst_model.max((hex.leg_min - l).max(l - hex.leg_max));
        }
    }
    let e = summary.emulator.unwrap();
    assert_eq!(e.end_stop_hits, 0);
    assert!(e.stroke_use.iter().all(|u| *u < 1.0), "{:?}", e.stroke_use);
    // the model's own poses keep the stroke to the supervisor's tolerance
    assert!(worst_model <= cfg.supervisor.tolerance, "{worst_model}");
    assert!(summary.max_commanded_violation <= cfg.supervisor.tolerance);
}
