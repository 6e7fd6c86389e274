//! The leg servo against its closed form, its limits, and the emulator at rest and at an end-stop.

use mca_hexapod::servo::{LegLimits, LegState, Servo};
use mca_hexapod::{Emulator, EmulatorConfig, Hexapod, HexapodConfig};
use mca_model::{iu, Input, State};

const FREE: LegLimits = LegLimits {
    min: -1e9,
    max: 1e9,
    velocity: f64::INFINITY,
    acceleration: f64::INFINITY,
};

#[test]
fn the_step_response_is_the_second_order_closed_form() {
    for (hz, zeta) in [(12.0, 0.7), (5.0, 0.2), (20.0, 1.5)] {
        let dt = 1e-3;
        let servo = Servo::new(hz, zeta, dt);
        let w: f64 = 2.0 * std::f64::consts::PI * hz;
        let mut s = LegState::default();
        let mut worst = 0.0f64;
        for k in 1..=500 {
            servo.step(&mut s, 1.0, 1.0, &FREE);
            let t = k as f64 * dt;
            let want = if zeta < 1.0 {
                let wd = w * (1.0 - zeta * zeta).sqrt();
                1.0 - (-zeta * w * t).exp()
                    * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin())
            } else {
                // overdamped: two real poles
                let r = (zeta * zeta - 1.0).sqrt();
                let (p1, p2) = (-w * (zeta - r), -w * (zeta + r));
                1.0 + (p2 * (p1 * t).exp() - p1 * (p2 * t).exp()) / (p1 - p2)
            };
            worst = worst.max((s.length - want).abs());
        }
        assert!(worst < 1e-12, "{hz} Hz, zeta {zeta}: {worst:e}");
    }
}

#[test]
fn a_ramp_command_is_followed_with_the_closed_form_lag() {
    // a ramp at rate r: the steady-state lag of x'' = w^2 (c - x) - 2 zeta w x' is 2 zeta r / w
    let (hz, zeta, dt, r) = (12.0, 0.7, 1e-3, 0.2);
    let servo = Servo::new(hz, zeta, dt);
    let w = 2.0 * std::f64::consts::PI * hz;
    let mut s = LegState::default();
    let mut c = 0.0;
    for _ in 0..3000 {
        let next = c + r * dt;
        servo.step(&mut s, c, next, &FREE);
        c = next;
    }
    assert!((c - s.length - 2.0 * zeta * r / w).abs() < 1e-9);
    assert!((s.velocity - r).abs() < 1e-9 && s.acceleration.abs() < 1e-6);
}

#[test]
fn saturation_and_end_stops_hold() {
    let lim = LegLimits {
        min: -0.3,
        max: 0.3,
        velocity: 0.7,
        acceleration: 10.0,
    };
    let servo = Servo::new(12.0, 0.7, 1e-3);
    let mut s = LegState::default();
    let mut hits = 0;
    let mut peak_v = 0.0f64;
    let mut peak_a = 0.0f64;
    // a command far past the end-stop, then back and past the other one
    for k in 0..4000 {
        let c = if k < 2000 { 2.0 } else { -2.0 };
        hits += u32::from(servo.step(&mut s, c, c, &lim));
        peak_v = peak_v.max(s.velocity.abs());
        peak_a = peak_a.max(s.acceleration.abs());
        assert!((lim.min..=lim.max).contains(&s.length), "{k}: {}", s.length);
        if k == 1999 {
            assert_eq!(s.length, lim.max);
            assert_eq!(s.velocity, 0.0);
        }
    }
    assert_eq!(hits, 2, "one strike per end-stop");
    assert!(peak_v <= 0.7 + 1e-12 && peak_v > 0.69, "{peak_v}");
    assert!(peak_a <= 10.0 + 1e-9, "{peak_a}");
    assert_eq!(s.length, lim.min);
}

fn emulator(cfg: &EmulatorConfig, x0: &State) -> Emulator {
    let hex = Hexapod::new(&HexapodConfig::default()).unwrap();
    Emulator::new(&hex, cfg, 0.01, 0.01, 9.81, x0).unwrap()
}

#[test]
fn the_emulator_at_rest_stays_at_rest_and_feels_gravity() {
    let mut e = emulator(&EmulatorConfig::default(), &State::zeros());
    for _ in 0..100 {
        e.advance(&State::zeros(), &Input::zeros());
    }
    let s = e.sample();
    let hex = e.hexapod();
    assert!(s.legs.iter().all(|l| (l - hex.neutral_leg).abs() < 1e-12));
    assert!((s.force - nalgebra::Vector3::new(0.0, 0.0, 9.81)).amax() < 1e-9);
    assert_eq!(s.hits, 0);
}

#[test]
fn the_emulator_counts_end_stop_strikes_and_keeps_its_legs_in_their_stroke() {
    let model = mca_model::PlatformModel::with_step(0.01, 0.01, 9.81);
    let mut e = emulator(&EmulatorConfig::default(), &State::zeros());
    let mut x = State::zeros();
    let mut u = Input::zeros();
    u[iu::LONG_TRAN] = 3.0;
    let mut hits = 0;
    for _ in 0..150 {
        let s = e.sample();
        hits += s.hits;
        let hex = e.hexapod();
        assert!(s
            .legs
            .iter()
            .all(|l| (hex.leg_min..=hex.leg_max).contains(l)));
        e.advance(&x, &u);
        x = model.step(&x, &u);
    }
    // 3 m/s^2 for 1.5 s is 3.4 m of surge: far past any leg's stroke
    assert!(hits > 0);
    assert_eq!(e.hits_per_leg().iter().sum::<u64>(), hits as u64);
}

#[test]
fn a_bad_emulator_section_is_refused_by_key() {
    let hex = Hexapod::new(&HexapodConfig::default()).unwrap();
    for (cfg, key) in [
        (
            EmulatorConfig {
                servo_hz: 0.0,
                ..EmulatorConfig::default()
            },
            "emulator.servo_hz",
        ),
        (
            EmulatorConfig {
                substeps: 0,
                ..EmulatorConfig::default()
            },
            "emulator.substeps",
        ),
        (
            EmulatorConfig {
                delay_ms: f64::NAN,
                ..EmulatorConfig::default()
            },
            "emulator.delay_ms",
        ),
    ] {
        let e = Emulator::new(&hex, &cfg, 0.01, 0.01, 9.81, &State::zeros()).unwrap_err();
        assert_eq!(e.key, key);
    }
}
