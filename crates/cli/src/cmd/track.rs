//! `mca track info`: a lap's length, time, speeds and accelerations.

use std::path::Path;

use mca_scenarios::{Scenario, ScenarioParams};

use crate::common::{load_config, CliResult};

pub fn command(name: &str, config: Option<&Path>) -> CliResult<()> {
    let cfg = load_config(config)?;
    // `hockenheim`, `track:PATH`, or a bare path
    let spec = if name == "hockenheim" || name.starts_with("track:") {
        name.to_owned()
    } else {
        format!("track:{name}")
    };
    let scenario = Scenario::parse(&spec, &ScenarioParams::default())?;
    let track = match &scenario {
        Scenario::Track { path: Some(p), .. } => mca_scenarios::Track::load(p)?,
        _ => mca_scenarios::Track::hockenheim(),
    };
    track.check_size(&cfg.track)?;
    let lap = track.lap(&cfg.track);
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let peak = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (vmin, vmax) = lap
        .speed
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    let r = scenario.reference_for(&cfg.scenario())?;
    let ch = |c: usize| r.samples.iter().map(|f| f[c]).collect::<Vec<f64>>();
    let (pl, pa) = (ch(0), ch(1));
    let t = &cfg.track;
    println!("track       {} ({} points)", track.name, track.points.len());
    println!(
        "length      {:.1} m (resampled every {:.3} m)",
        track.length(),
        lap.ds
    );
    println!(
        "limits      {} km/h, lateral {} m/s^2, longitudinal +{} / -{} m/s^2{}",
        t.v_max_kmh,
        t.a_lat_max_mps2,
        t.a_long_max_mps2,
        t.a_brake_max_mps2,
        if t.friction_ellipse {
            ", friction ellipse"
        } else {
            ""
        }
    );
    println!("lap time    {:.2} s", lap.lap_time);
    println!(
        "speed       top {:.1} km/h, lowest {:.1} km/h",
        vmax * 3.6,
        vmin * 3.6
    );
    println!(
        "car         a_long peak {:.2} rms {:.2} m/s^2, a_lat peak {:.2} rms {:.2} m/s^2",
        peak(&lap.a_long),
        rms(&lap.a_long),
        peak(&lap.a_lat),
        rms(&lap.a_lat)
    );
    println!(
        "reference   f_long peak {:.2} rms {:.2} m/s^2, f_lat peak {:.2} rms {:.2} m/s^2 ({}, {} samples at {} s)",
        peak(&pl),
        rms(&pl),
        peak(&pa),
        rms(&pa),
        if cfg.perception.enabled { "through the otolith model" } else { "perception off" },
        r.len(),
        cfg.platform.ts_s
    );
    Ok(())
}
