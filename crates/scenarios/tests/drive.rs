//! Track drives and drive logs as scenarios: the round trip of a log, the perception model on
//! the reference, the built-in Hockenheim lap.

use mca_scenarios::ScenarioConfig as Config;
use mca_scenarios::{read_drive_log, DriveConfig, Scenario, ScenarioParams, Track};

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("mca-drive-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn no_perception() -> Config {
    let mut cfg = Config::default();
    cfg.perception.enabled = false;
    cfg
}

fn drive(path: &std::path::Path) -> Scenario {
    Scenario::parse(
        &format!("drive:{}", path.display()),
        &ScenarioParams::default(),
    )
    .unwrap()
}

/// A known piecewise-linear signal written at 20 Hz comes back exactly at the 100 Hz step.
#[test]
fn drive_log_round_trip() {
    let mut text = String::from("t,a_lat,speed,a_long\n");
    for k in 0..=200 {
        let t = 0.05 * k as f64;
        text += &format!("{t},{},{},{}\n", 2.0 - 0.5 * t, 10.0 + t, 0.3 * t);
    }
    let p = write("round.csv", &text);
    let log = read_drive_log(&p, &DriveConfig::default()).unwrap();
    assert_eq!(log.t.len(), 201);
    assert_eq!(log.speed.as_ref().map(Vec::len), Some(201));
    let r = drive(&p).reference_for(&no_perception()).unwrap();
    assert_eq!(r.len(), 1000);
    for (k, f) in r.samples.iter().enumerate() {
        let t = 0.01 * k as f64;
        assert!((f[0] - 0.3 * t).abs() < 1e-9, "t {t}: {}", f[0]);
        assert!((f[1] - (2.0 - 0.5 * t)).abs() < 1e-9, "t {t}: {}", f[1]);
    }
}

#[test]
fn drive_log_without_speed_and_cut() {
    let p = write("nospeed.csv", "t,a_long,a_lat\n0,1,2\n1,1,2\n2,1,2\n");
    assert!(read_drive_log(&p, &DriveConfig::default())
        .unwrap()
        .speed
        .is_none());
    let s = Scenario::parse(
        &format!("drive:{}", p.display()),
        &ScenarioParams {
            duration: Some(1.5),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(s.reference_for(&no_perception()).unwrap().len(), 150);
}

#[test]
fn perception_scales_a_sustained_force_to_k() {
    let mut text = String::from("t,a_long,a_lat\n");
    for k in 0..=100 {
        text += &format!("{},1.0,-2.0\n", k as f64);
    }
    let p = write("const.csv", &text);
    let cfg = Config::default();
    let r = drive(&p).reference_for(&cfg).unwrap();
    let last = r.samples.last().unwrap();
    assert!(
        (last[0] - 0.4).abs() < 1e-6 && (last[1] + 0.8).abs() < 1e-6,
        "{last:?}"
    );
    // the onset is perceived at about K tau_a / tau_L = 0.8 of the step: the step response
    // c_L (1 - exp(-t / tau_L)) + c_s (1 - exp(-t / tau_s)) of the partial fractions, at 0.2 s
    // (the exact discretisation is exact at the samples for a held input)
    let (k, ta, tl, tsh) = (0.4, 10.0, 5.0, 0.016);
    let step = |t: f64| {
        k * (tl - ta) / (tl - tsh) * (1.0 - (-t / tl).exp())
            + k * (ta - tsh) / (tl - tsh) * (1.0 - (-t / tsh).exp())
    };
    let early = r.samples[20];
    assert!((early[0] - step(0.2)).abs() < 1e-6, "{early:?}");
    assert!((early[0] - 0.8).abs() < 0.02);
    let mut scaled = cfg.clone();
    scaled.perception.scale = 0.5;
    let r2 = drive(&p).reference_for(&scaled).unwrap();
    assert!((r2.samples.last().unwrap()[0] - 0.2).abs() < 1e-6);
}

/// A 10 Hz vibration on a log is removed by the low-pass at 1 Hz, the level kept.
#[test]
fn lowpass_removes_vibration_from_a_log() {
    let mut text = String::from("t,a_long,a_lat\n");
    for k in 0..=1000 {
        let t = 0.01 * k as f64;
        let buzz = (2.0 * std::f64::consts::PI * 10.0 * t).sin();
        text += &format!("{t},{},0\n", 1.0 + buzz);
    }
    let p = write("buzz.csv", &text);
    let raw = drive(&p).reference_for(&no_perception()).unwrap();
    let mut cfg = no_perception();
    cfg.drive.lowpass_hz = 1.0;
    let r = drive(&p).reference_for(&cfg).unwrap();
    let spread = |r: &mca_scenarios::Reference| {
        r.samples[200..800]
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), f| {
                (lo.min(f[0]), hi.max(f[0]))
            })
    };
    let (lo, hi) = spread(&raw);
    assert!(hi - lo > 1.9);
    let (lo, hi) = spread(&r);
    assert!(hi - lo < 0.02 && (lo - 1.0).abs() < 0.01, "{lo} {hi}");
}

#[test]
fn bad_drive_logs_are_refused_with_file_line_and_column() {
    let e = read_drive_log(
        &write("miss.csv", "t,a_long\n0,1\n1,1\n"),
        &DriveConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("miss.csv") && e.contains("`a_lat`"), "{e}");
    let e = read_drive_log(
        &write("nn.csv", "t,a_long,a_lat\n0,1,1\n1,x,1\n"),
        &DriveConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("line 3") && e.contains("`a_long`") && e.contains('x'),
        "{e}"
    );
    let e = read_drive_log(
        &write("tt.csv", "t,a_long,a_lat\n0,1,1\n0,1,1\n"),
        &DriveConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("line 3") && e.contains("does not increase"),
        "{e}"
    );
    let e = read_drive_log(
        &write("sp.csv", "t,a_long,a_lat,speed\n0,1,1,3\n1,1,1,nan\n"),
        &DriveConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("line 3") && e.contains("`speed`"), "{e}");
    let e = read_drive_log(
        &write("neg.csv", "t,a_long,a_lat,speed\n0,1,1,3\n1,1,1,-2\n"),
        &DriveConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`speed`") && e.contains("negative"), "{e}");
}

#[test]
fn hockenheim_lap_reference() {
    let cfg = Config::default();
    let lap = Track::hockenheim().lap(&cfg.track);
    let s = Scenario::parse("hockenheim", &ScenarioParams::default()).unwrap();
    assert_eq!(s.label(), "hockenheim");
    let r = s.reference_for(&cfg).unwrap();
    assert_eq!(r.len(), (lap.lap_time / 0.01 + 1e-9).floor() as usize);
    // the reference is the lap's accelerations through the otolith model
    // K (tau_a s + 1) / ((tau_L s + 1)(tau_s s + 1)), checked against an independent solution of
    // that ODE: RK4 in 100 substeps per step with the input held (the exact discretisation's
    // assumption), in controllable canonical form
    let vehicle = lap.sampled(0.01);
    let p = &cfg.perception;
    assert_eq!(p.discretisation, mca_scenarios::Discretisation::Exact);
    let (k, ta, tl, tsh) = (p.k, p.tau_a_s, p.tau_l_s, p.tau_s_s);
    for ch in 0..2 {
        let (mut x1, mut x2) = (0.0f64, 0.0f64);
        let h = 0.01 / 100.0;
        let f = |x1: f64, x2: f64, u: f64| (x2, (u - x1 - (tl + tsh) * x2) / (tl * tsh));
        for (i, (fr, fv)) in r.samples.iter().zip(&vehicle).enumerate() {
            let y = k * (x1 + ta * x2);
            assert!(
                (fr[ch] - y).abs() < 1e-7,
                "channel {ch}, step {i}: {} vs {y}",
                fr[ch]
            );
            let u = fv[ch];
            for _ in 0..100 {
                let (a1, a2) = f(x1, x2, u);
                let (b1, b2) = f(x1 + 0.5 * h * a1, x2 + 0.5 * h * a2, u);
                let (c1, c2) = f(x1 + 0.5 * h * b1, x2 + 0.5 * h * b2, u);
                let (d1, d2) = f(x1 + h * c1, x2 + h * c2, u);
                x1 += h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1);
                x2 += h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2);
            }
        }
    }
    // perceived below the car's: a sustained corner at 0.4 of its lateral acceleration
    let peak = |ch: usize| r.samples.iter().fold(0.0f64, |m, f| m.max(f[ch].abs()));
    let car = vehicle.iter().fold(0.0f64, |m, f| m.max(f[1].abs()));
    assert!((car - cfg.track.a_lat_max_mps2).abs() < 1e-3, "{car}");
    assert!(peak(1) < car && peak(1) > 2.0, "{}", peak(1));
    let cut = Scenario::parse(
        "hockenheim",
        &ScenarioParams {
            duration: Some(10.0),
            ..Default::default()
        },
    )
    .unwrap();
    let cut = cut.reference_for(&cfg).unwrap();
    assert_eq!(cut.len(), 1000);
    // the filter is causal: the cut lap is the whole lap's first 10 s, sample for sample
    assert_eq!(cut.samples[..], r.samples[..1000]);
    // a track file: the race line, through `track:PATH`
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/tracks/Hockenheim_raceline.csv"
    );
    let t = Scenario::parse(&format!("track:{path}"), &ScenarioParams::default()).unwrap();
    assert!(t.reference_for(&cfg).unwrap().len() > 10_000);
}

/// A log's optional `a_vert` and `yaw_rate` columns: read into the reference's vertical and
/// yaw channels (the yaw rate through the canals, the vertical force through the otolith, as
/// the others), absent columns 0, and a malformed value refused by file, line and column.
#[test]
fn drive_logs_carry_heave_and_yaw_and_refuse_them_malformed() {
    let mut text = String::from("t,yaw_rate,a_long,a_lat,a_vert\n");
    for k in 0..=200 {
        let t = k as f64 * 0.05;
        text += &format!(
            "{t},{},0.5,-0.5,{}\n",
            0.2 * (t).sin(),
            0.3 * (2.0 * t).cos()
        );
    }
    let p = write("six.csv", &text);
    let log = read_drive_log(&p, &DriveConfig::default()).unwrap();
    assert_eq!(log.a[10][3], 0.2 * 0.5f64.sin());
    assert_eq!(log.a[10][2], 0.3 * 1.0f64.cos());
    let r = drive(&p).reference_for(&no_perception()).unwrap();
    assert!((r.samples[100][3] - 0.2 * 1.0f64.sin()).abs() < 1e-3);
    assert!((r.samples[100][2] - 0.3 * 2.0f64.cos()).abs() < 2e-3);
    // through the canals a held yaw rate fades: its reference is the canal model's
    let held = write(
        "held.csv",
        "t,a_long,a_lat,yaw_rate\n0,0,0,0.2\n60,0,0,0.2\n",
    );
    let r = drive(&held).reference_for(&Config::default()).unwrap();
    let early = r.samples[10][3];
    let late = r.samples[5999][3];
    assert!(early > 0.19 && late.abs() < 0.1 * early, "{early} {late}");
    // a log without the columns: 0 there
    let planar = read_drive_log(
        &write("planar.csv", "t,a_long,a_lat\n0,1,2\n1,1,2\n"),
        &DriveConfig::default(),
    )
    .unwrap();
    assert!(planar.a.iter().all(|a| a[2] == 0.0 && a[3] == 0.0));
    for (name, text, col) in [
        (
            "badv.csv",
            "t,a_long,a_lat,a_vert\n0,1,1,0\n1,1,1,up\n",
            "`a_vert`",
        ),
        (
            "nany.csv",
            "t,a_long,a_lat,yaw_rate\n0,1,1,0\n1,1,1,nan\n",
            "`yaw_rate`",
        ),
        (
            "infv.csv",
            "t,a_long,a_lat,a_vert\n0,1,1,inf\n1,1,1,0\n",
            "`a_vert`",
        ),
        (
            "emptyy.csv",
            "t,a_long,a_lat,yaw_rate\n0,1,1,\n1,1,1,0\n",
            "`yaw_rate`",
        ),
    ] {
        let e = read_drive_log(&write(name, text), &DriveConfig::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(name) && e.contains(col) && e.contains("line"),
            "{name}: {e}"
        );
    }
}

/// A value beyond the plausible (a sensor's spike, a log in mm/s^2 or in deg/s) is refused with
/// its line, its column and the key that bounds it; the bound is the configuration's.
#[test]
fn implausible_values_are_refused_with_their_line_and_key() {
    let d = DriveConfig::default();
    for (name, text, col, key) in [
        (
            "spike.csv",
            "t,a_long,a_lat\n0,1,1\n0.1,1e6,1\n0.2,1,1\n",
            "`a_long` (column 2)",
            "drive.max_accel_mps2 = 100",
        ),
        (
            "lat.csv",
            "t,a_lat,a_long\n0,-101,1\n0.1,1,1\n",
            "`a_lat` (column 2)",
            "drive.max_accel_mps2 = 100",
        ),
        (
            "vert.csv",
            "t,a_long,a_lat,a_vert\n0,1,1,0\n0.1,1,1,-250\n",
            "`a_vert` (column 4)",
            "drive.max_accel_mps2 = 100",
        ),
        (
            "degs.csv",
            "t,a_long,a_lat,yaw_rate\n0,1,1,0\n0.1,1,1,0\n0.2,1,1,45\n",
            "`yaw_rate` (column 4)",
            "drive.max_yaw_rate_deg_s = 360",
        ),
    ] {
        let e = read_drive_log(&write(name, text), &d)
            .unwrap_err()
            .to_string();
        let line = if name == "degs.csv" {
            "line 4"
        } else {
            "line 3"
        };
        let line = if name == "lat.csv" { "line 2" } else { line };
        assert!(
            e.contains(name) && e.contains(col) && e.contains(key) && e.contains(line),
            "{name}: {e}"
        );
    }
    // at the bound it is read; a configuration that allows more reads more
    let at = write(
        "at.csv",
        "t,a_long,a_lat,yaw_rate\n0,100,-100,6.2\n1,0,0,-6.2\n",
    );
    let log = read_drive_log(&at, &d).unwrap();
    assert_eq!(log.a[0][0], 100.0);
    let wide = DriveConfig {
        max_accel_mps2: 2e6,
        ..DriveConfig::default()
    };
    let spike = write("spike2.csv", "t,a_long,a_lat\n0,1,1\n0.1,1e6,1\n0.2,1,1\n");
    assert_eq!(read_drive_log(&spike, &wide).unwrap().a[1][0], 1e6);
    // and a reference file's forces are held to the same bound
    let r = write("ref.csv", "t,f_long,f_lat\n0,0,0\n1,0,150\n");
    let e = mca_scenarios::read_reference_csv(&r, &d)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 3") && e.contains("`f_lat`") && e.contains("drive.max_accel_mps2"),
        "{e}"
    );
}

/// An accelerometer's vertical reading with gravity in it (+g at rest) is refused, saying so;
/// a vertical acceleration about 0, bumps and all, is read.
#[test]
fn a_vertical_column_with_gravity_in_it_is_refused() {
    let d = DriveConfig::default();
    let mut with_g = String::from("t,a_long,a_lat,a_vert\n");
    let mut without = with_g.clone();
    for k in 0..200 {
        let t = k as f64 * 0.05;
        let bump = 3.0 * (7.0 * t).sin();
        with_g.push_str(&format!("{t},0.5,0.2,{}\n", 9.81 + bump));
        without.push_str(&format!("{t},0.5,0.2,{bump}\n"));
    }
    let e = read_drive_log(&write("g.csv", &with_g), &d)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("g.csv") && e.contains("`a_vert`") && e.contains("exclude gravity"),
        "{e}"
    );
    // an axis pointing down reads -g: the same mistake
    let minus_g: String = with_g
        .lines()
        .enumerate()
        .map(|(k, l)| {
            if k == 0 {
                format!("{l}\n")
            } else {
                let (head, v) = l.rsplit_once(',').unwrap();
                format!("{head},{}\n", -v.parse::<f64>().unwrap())
            }
        })
        .collect();
    let e = read_drive_log(&write("minus_g.csv", &minus_g), &d)
        .unwrap_err()
        .to_string();
    assert!(e.contains("exclude gravity"), "{e}");
    let log = read_drive_log(&write("nog.csv", &without), &d).unwrap();
    assert!((log.a[10][2] - 3.0 * (3.5f64).sin()).abs() < 1e-12);
}
