//! The emulator plant in closed loop: with ideal servos it reproduces the model's specific force
//! to the linearisation's error; with the default servos its legs stay inside their stroke on
//! multi-event, and with leg limits on the whole lap.

use mca_config::Config;
use mca_cueing::nmpc::WarmStart;
use mca_hexapod::{EmulatorConfig, Hexapod};
use mca_model::PlatformModel;
use mca_scenarios::Scenario;
use mca_sim::faults::Faults;
use mca_sim::runner::{run_on, Plant};
use mca_sim::{Summary, Trace};

/// The NMPC (`shift`, the configuration's mode and degrees of freedom) through the emulator on
/// a scenario.
fn on_the_emulator(cfg: &Config, scenario: Scenario, label: &str) -> (Trace, Summary) {
    let r = scenario.reference_for(&cfg.scenario()).unwrap();
    let spec = mca_cueing::ControllerSpec {
        strategy: WarmStart::Shift,
        ..mca_cueing::ControllerSpec::of(mca_cueing::ControllerKind::Nmpc)
    };
    let mut c = spec.build(&cfg.cueing(), None).unwrap();
    run_on(
        cfg,
        Plant::Emulator,
        c.as_mut(),
        label,
        &r,
        &Faults::none(),
        |_, _, _| {},
    )
    .unwrap()
}

/// The built-in configuration on ideal servos: no delay, no saturation, a bandwidth far above
/// the motion's (their lag, 2 zeta / w = 74 us, and the command's kinks between nodes,
/// w dt = 0.094, cost about 2e-3 m/s^2 at the head: measured 2.2e-3; 1.5e-2 at 1 kHz and 100
/// substeps).
fn ideal_servos() -> Config {
    Config {
        emulator: EmulatorConfig {
            servo_hz: 3000.0,
            servo_damping: 0.7,
            delay_ms: 0.0,
            substeps: 2000,
            saturate: false,
        },
        ..Config::default()
    }
}

#[test]
fn ideal_servos_reproduce_the_models_force_to_the_linearisations_error() {
    let cfg = ideal_servos();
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

/// In 6-DoF, ideal servos reproduce the model's every output to the error of what the model
/// leaves out, channel by channel: the head force's three components (the tilts' turn of the
/// translational acceleration and the head's offset from the rotation centre are left out)
/// and the head frame's yaw rate (the tilts' share of it). Measured on a slalom and bumps; the
/// largest differences are stated.
#[test]
fn in_six_dof_ideal_servos_reproduce_every_output_to_what_the_model_leaves_out() {
    let mut cfg = ideal_servos();
    cfg.platform.dof = 6;
    cfg.nmpc.leg_limits = true;
    let hex = Hexapod::new(&cfg.hexapod).unwrap();
    let model = PlatformModel::new(&cfg.model());
    let g = cfg.platform.gravity_mps2;
    // the bounds: model to the exact output (what it leaves out), ideal servos to it, per
    // channel [long, lat, vert, yaw]; measured on the slalom 1.2e-4, 4.6e-4, 1.9e-2 (the
    // tilts' turn of the lateral acceleration into the vertical), 1.4e-3 rad/s and 2.2e-4,
    // 1.1e-3, 6e-5, 1.5e-4; on the bumps 3.3e-4, 2e-4, 1.2e-5, 1.3e-6 and 7e-6, 4e-6, 5.6e-3
    // (the servos' lag on the bumps' 16 Hz), 2e-9
    for (scenario, lin_bound, servo_bound) in [
        (
            Scenario::Slalom {
                amplitude_m: 1.0,
                frequency_hz: 0.4,
                duration_s: 8.0,
            },
            [1e-3, 2e-3, 0.04, 3e-3],
            [1e-3, 3e-3, 1e-3, 1e-3],
        ),
        (
            Scenario::Bumps {
                height_m: 0.05,
                duration_s: 8.0,
            },
            [1e-3, 1e-3, 1e-3, 1e-4],
            [1e-4, 1e-4, 0.012, 1e-6],
        ),
    ] {
        let label = scenario.label();
        let (trace, summary) = on_the_emulator(&cfg, scenario, &label);
        let mut lin = [0.0f64; 4];
        let mut servo = [0.0f64; 4];
        let mut moved = [0.0f64; 4];
        for row in &trace.rows {
            let p = row.plant.unwrap();
            let m = hex.mca_motion(&row.x);
            let f3 = hex.head_specific_force(&m, g);
            let w = (m.pose.rotation().transpose() * m.velocity.angular).z;
            let exact = [f3.x, f3.y, f3.z - g, w];
            let y = model.output(&row.x);
            for ch in 0..4 {
                lin[ch] = lin[ch].max((exact[ch] - y[ch]).abs());
                servo[ch] = servo[ch].max((p.f[ch] - exact[ch]).abs());
                moved[ch] = moved[ch].max(y[ch].abs());
            }
        }
        eprintln!("{label}: model to the exact 3-D output {lin:?}, ideal servos to it {servo:?}, largest output {moved:?}");
        let e = summary.emulator.unwrap();
        assert_eq!((e.end_stop_hits, e.fk_failures), (0, 0), "{label}");
        assert!(e.six_dof.is_some(), "{label}");
        for ch in 0..4 {
            assert!(
                lin[ch] < lin_bound[ch],
                "{label}: channel {ch}: model {}",
                lin[ch]
            );
            assert!(
                servo[ch] < servo_bound[ch],
                "{label}: channel {ch}: servos {}",
                servo[ch]
            );
        }
        // the run moves the channel it is about
        let main = if label.starts_with("slalom") { 3 } else { 2 };
        assert!(moved[main] > 10.0 * lin[main], "{label}: {moved:?} {lin:?}");
    }
}
