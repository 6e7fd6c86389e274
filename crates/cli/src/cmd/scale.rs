//! `mca scale-sweep`: one controller on a track drive or drive log at a range of reference
//! scales (`[perception] scale`), on the model or the emulator plant: the RMSE and correlation
//! against the scale, and the per-channel scales whose reference RMS is a given amplitude.

use std::fmt::Write as _;

use mca_scenarios::{Scenario, ScenarioParams};
use mca_sim::faults::Faults;

use crate::args::ScaleArgs;
use crate::common::{load_config, make_controller, progress, CliResult};
use crate::plot;

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

pub fn command(a: &ScaleArgs) -> CliResult<()> {
    let base = load_config(a.run.config.as_deref())?;
    let params = ScenarioParams {
        amplitude: a.run.amplitude,
        frequency: a.run.frequency,
        duration: a.run.duration,
    };
    let scenario = Scenario::parse(&a.run.scenario, &params)?;
    if !matches!(scenario, Scenario::Track { .. } | Scenario::Drive { .. }) {
        return Err(format!(
            "{}: the reference scale applies to track drives and drive logs (hockenheim, track:PATH, drive:PATH)",
            scenario.label()
        )
        .into());
    }
    let mut scales = Vec::new();
    for part in a.scales.split(',') {
        let v: f64 = part
            .trim()
            .parse()
            .map_err(|_| format!("--scales: `{part}` is not a number"))?;
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("--scales: {v} must be a positive number").into());
        }
        scales.push(v);
    }
    // the reference at the configured scale: the per-channel scales of the target amplitudes
    let r1 = scenario.reference_for(&base.scenario())?;
    let rms1 = [0, 1].map(|c| rms(r1.samples.iter().map(|f| f[c])));
    let pb = progress(scales.len(), "scale", "runs");
    let mut rows = Vec::new();
    let mut csv = String::from(
        "scale,ref_rms_long,ref_rms_lat,rmse_long,rmse_lat,corr_long,corr_lat,emulator_rmse_long,emulator_rmse_lat,emulator_corr_long,emulator_corr_lat,end_stop_hits,max_commanded_violation\n",
    );
    let mut md = format!(
        "{} / {} ({}), plant {}: the reference scaled by each factor (on top of the configuration's).\n\n| scale | reference RMS long / lat | RMSE long / lat | corr long / lat | emulator RMSE long / lat | emulator corr long / lat | end-stop hits |\n|---|---|---|---|---|---|---|\n",
        scenario.label(),
        format!("{:?}", a.run.ctl.controller).to_lowercase(),
        a.run.ctl.strategy.as_str(),
        a.run.plant.as_str()
    );
    let o = |v: Option<f64>| v.map(|v| format!("{v:.4}")).unwrap_or_else(|| "-".into());
    for &k in &scales {
        let mut cfg = base.clone();
        cfg.perception.scale *= k;
        let r = scenario.reference_for(&cfg.scenario())?;
        let mut c = make_controller(&a.run.ctl, &cfg)?;
        let label = format!("{} x{k}", scenario.label());
        pb.set_message(label.clone());
        let (_, s) = mca_sim::runner::run_on(
            &cfg,
            a.run.plant,
            c.as_mut(),
            &label,
            &r,
            &Faults::none(),
            |_, _, _| {},
        )?;
        let ref_rms = [0, 1].map(|c| rms(r.samples.iter().map(|f| f[c])));
        // the run's figures once: rmse long, lat, corr long, lat, on the model and the emulator
        let model = [s.rmse_long, s.rmse_lat, s.corr_long, s.corr_lat];
        let emu = s
            .emulator
            .as_ref()
            .map(|e| [e.rmse_long, e.rmse_lat, e.corr_long, e.corr_lat]);
        let hits = s.emulator.as_ref().map(|e| e.end_stop_hits);
        let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
        let plain = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        let emu_csv = emu.map_or([None; 4], |e| e).map(plain);
        let _ = writeln!(
            csv,
            "{k},{},{},{},{},{},{},{},{},{},{},{},{}",
            ref_rms[0],
            ref_rms[1],
            nan(model[0]),
            nan(model[1]),
            nan(model[2]),
            nan(model[3]),
            emu_csv[0],
            emu_csv[1],
            emu_csv[2],
            emu_csv[3],
            hits.map_or(String::new(), |h| h.to_string()),
            s.max_commanded_violation,
        );
        let emu_md = emu.map_or([None; 4], |e| e).map(o);
        let _ = writeln!(
            md,
            "| {k} | {:.3} / {:.3} | {} / {} | {} / {} | {} / {} | {} / {} | {} |",
            ref_rms[0],
            ref_rms[1],
            o(model[0]),
            o(model[1]),
            o(model[2]),
            o(model[3]),
            emu_md[0],
            emu_md[1],
            emu_md[2],
            emu_md[3],
            hits.map_or("-".into(), |h| h.to_string()),
        );
        rows.push((
            k,
            [nan(model[0]), nan(model[1])],
            [nan(model[2]), nan(model[3])],
            emu.map(|e| [nan(e[0]), nan(e[1])]),
            emu.map(|e| [nan(e[2]), nan(e[3])]),
        ));
        pb.inc(1);
    }
    pb.finish_and_clear();
    let (tl, ta) = match a.target_rms[..] {
        [l, t] if l > 0.0 && t > 0.0 && l.is_finite() && t.is_finite() => (l, t),
        _ => return Err("--target-rms: two positive numbers, long and lat".into()),
    };
    let per = |target: f64, now: f64, cfg: f64| {
        if now > 1e-9 {
            format!("{:.4}", target / now * cfg)
        } else {
            "- (the channel is zero)".to_owned()
        }
    };
    let _ = writeln!(
        md,
        "\nAt the configuration's scale the reference's RMS is {:.4} / {:.4} m/s^2; the per-channel scales whose RMS is {tl} / {ta} m/s^2 are `[perception] scale_long = {}`, `scale_lat = {}` (the configuration's `scale_long` / `scale_lat` included).",
        rms1[0],
        rms1[1],
        per(tl, rms1[0], base.perception.scale_long),
        per(ta, rms1[1], base.perception.scale_lat),
    );
    std::fs::create_dir_all(&a.run.out)
        .map_err(|e| format!("cannot create output folder {}: {e}", a.run.out.display()))?;
    std::fs::write(a.run.out.join("scale.csv"), csv)?;
    std::fs::write(a.run.out.join("scale.md"), &md)?;
    plot::scale_svg(
        &a.run.out.join("scale.svg"),
        &format!(
            "{}: RMSE and correlation against the reference's scale",
            scenario.label()
        ),
        &rows,
    )
    .map_err(|e| format!("cannot draw scale.svg: {e}"))?;
    print!("{md}");
    println!(
        "wrote {0}/scale.csv, {0}/scale.md, {0}/scale.svg",
        a.run.out.display()
    );
    Ok(())
}
