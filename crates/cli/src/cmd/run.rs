//! `mca run`: one controller in closed loop on one scenario.

use std::path::Path;

use mca_config::Config;
use mca_scenarios::{Scenario, ScenarioParams};
use mca_sim::metrics::Summary;

use crate::args::RunArgs;
use crate::common::{load_config, make_controller, progress, CliResult};
use crate::plot;

pub fn command(args: &RunArgs) -> CliResult<()> {
    let cfg = load_config(args.config.as_deref())?;
    let params = ScenarioParams {
        amplitude: args.amplitude,
        frequency: args.frequency,
        duration: args.duration,
    };
    let scenario = Scenario::parse(&args.scenario, &params)?;
    if let Some(f) = scenario.highest_frequency_hz() {
        let nyquist = 0.5 / cfg.platform.ts_s;
        if f >= nyquist {
            eprintln!(
                "warning: {}: its content at {f} Hz lies at or above the Nyquist frequency \
                 {nyquist} Hz of the {} s step; sampled, it aliases (a sine at exactly the \
                 Nyquist frequency samples to zeros)",
                scenario.label(),
                cfg.platform.ts_s
            );
        }
    }
    let faults = match &args.faults {
        Some(spec) => mca_sim::faults::Faults::parse(spec)?,
        None => mca_sim::faults::Faults::none(),
    };
    let reference = scenario.reference_for(&cfg.scenario())?;
    let mut controller = make_controller(&args.ctl, &cfg)?;
    let label = scenario.label();
    let pb = progress(reference.len(), &label, "steps");
    let (trace, summary) = mca_sim::runner::run_on(
        &cfg,
        args.plant,
        controller.as_mut(),
        &label,
        &reference,
        &faults,
        |k, _, _| {
            if k % 64 == 0 {
                pb.set_position(k as u64)
            }
        },
    )?;
    pb.finish_and_clear();
    write_outputs(&args.out, &trace, &summary, &cfg)?;
    crate::common::Provenance::of(&cfg, args.config.as_deref()).stamp(&args.out)?;
    crate::common::write_recording(args.record.as_deref(), &args.out, &cfg)?;
    print_summary(&summary, &trace, &args.out);
    if args.ctl.phase_times {
        print_phases(&trace);
    }
    let tol = cfg.supervisor.tolerance;
    let broken = |v: f64| v.is_nan() || v > tol;
    if broken(summary.max_commanded_violation) {
        // never report success when a command took the platform out
        return Err(format!(
            "a command broke a hard limit by {:.3e} (tolerance {tol:e}): see {}/trace.csv",
            summary.max_commanded_violation,
            args.out.display()
        )
        .into());
    }
    if broken(summary.max_violation) {
        eprintln!(
            "warning: the state left a hard limit by {:.3e} ({}), by a disturbance and not by a command",
            summary.max_violation,
            summary.worst_constraint.unwrap_or("?")
        );
    }
    if summary.steps > 0 && summary.fallbacks.primary == 0 {
        // a controller whose every command the supervisor replaced is no cueing at all
        return Err(format!(
            "{} was never the primary command over the run ({} of {} steps braked, {} on other \
             fallbacks): its every step failed or was refused; see {}/trace.csv",
            summary.controller,
            summary.fallbacks.brake,
            summary.steps,
            summary.steps as u64 - summary.fallbacks.brake,
            args.out.display()
        )
        .into());
    }
    if let Some(e) = summary.emulator.as_ref().filter(|e| e.end_stop_hits > 0) {
        // the legs reached their ends: said, not buried in summary.json
        eprintln!(
            "warning: the emulator's legs struck their end-stops {} times (stroke use {:.0}% at most){}",
            e.end_stop_hits,
            100.0 * e.stroke_use.iter().fold(0.0f64, |m, u| m.max(*u)),
            if cfg.nmpc.leg_limits {
                ""
            } else {
                ": nmpc.leg_limits = true holds the legs"
            }
        );
    }
    Ok(())
}
fn write_outputs(out: &Path, trace: &mca_sim::Trace, s: &Summary, cfg: &Config) -> CliResult<()> {
    std::fs::create_dir_all(out)
        .map_err(|e| format!("cannot create output folder {}: {e}", out.display()))?;
    let trace_path = out.join("trace.csv");
    let f = std::fs::File::create(&trace_path)
        .map_err(|e| format!("cannot write {}: {e}", trace_path.display()))?;
    trace.write_csv(std::io::BufWriter::new(f))?;
    let columns_path = out.join("trace.columns.csv");
    let f = std::fs::File::create(&columns_path)
        .map_err(|e| format!("cannot write {}: {e}", columns_path.display()))?;
    trace.write_columns_csv(std::io::BufWriter::new(f))?;
    let events_path = out.join("events.csv");
    let f = std::fs::File::create(&events_path)
        .map_err(|e| format!("cannot write {}: {e}", events_path.display()))?;
    trace.write_events_csv(std::io::BufWriter::new(f))?;
    let json = serde_json::to_string_pretty(s)?;
    std::fs::write(out.join("summary.json"), json + "\n")?;
    crate::common::write_config(out, cfg)?;
    let title = format!(
        "{} / {}{}",
        s.scenario,
        s.controller,
        s.strategy
            .map(|s| s.as_str())
            .map(|x| format!(" ({x})"))
            .unwrap_or_default()
    );
    plot::tracking_svg(
        &out.join("tracking.svg"),
        &title,
        trace,
        &mca_model::Constraints::new(&cfg.model()),
    )
    .map_err(|e| format!("cannot draw tracking.svg: {e}"))?;
    if trace.has_plant() {
        let hex = mca_hexapod::Hexapod::new(&cfg.hexapod).map_err(|e| e.to_string())?;
        plot::legs_svg(&out.join("legs.svg"), &title, trace, &hex)
            .map_err(|e| format!("cannot draw legs.svg: {e}"))?;
    }
    Ok(())
}
fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map(|v| format!("{v:.digits$}"))
        .unwrap_or_else(|| "-".into())
}
fn print_summary(s: &Summary, trace: &mca_sim::Trace, out: &Path) {
    println!("{} / {}: {} steps", s.scenario, s.controller, s.steps);
    println!(
        "  rmse  long {} lat {} m/s^2   corr long {} lat {}",
        fmt_opt(s.rmse_long, 4),
        fmt_opt(s.rmse_lat, 4),
        fmt_opt(s.corr_long, 3),
        fmt_opt(s.corr_lat, 3)
    );
    if let Some(d) = &s.six_dof {
        let pct = |v: &[f64]| {
            v.iter()
                .map(|u| format!("{:.0}%", 100.0 * u))
                .collect::<Vec<_>>()
                .join(" ")
        };
        println!(
            "  rmse  vert {} m/s^2 yaw {} deg/s   corr vert {} yaw {}   perceived rmse long {} lat {} vert {} yaw {} deg/s",
            fmt_opt(d.rmse_vert, 4),
            fmt_opt(d.rmse_yaw.map(f64::to_degrees), 3),
            fmt_opt(d.corr_vert, 3),
            fmt_opt(d.corr_yaw, 3),
            fmt_opt(d.rmse_perceived[0], 4),
            fmt_opt(d.rmse_perceived[1], 4),
            fmt_opt(d.rmse_perceived[2], 4),
            fmt_opt(d.rmse_perceived[3].map(f64::to_degrees), 3),
        );
        println!(
            "  yaw false cues {} steps ({:.2} s, above {:.1} deg/s)   workspace use s_long s_lat s_vert theta_long theta_lat psi {}   legs {}",
            d.yaw_false_cues,
            d.yaw_false_cue_s,
            d.yaw_threshold.to_degrees(),
            pct(&d.workspace_use),
            pct(&d.leg_stroke_use)
        );
    }
    if s.iterations.mean.is_some() {
        println!(
            "  iterations mean {} std {} p50 {} p99 {} max {}   qp iterations mean {} max {}",
            fmt_opt(s.iterations.mean, 2),
            fmt_opt(s.iterations.std, 2),
            fmt_opt(s.iterations.p50, 0),
            fmt_opt(s.iterations.p99, 0),
            fmt_opt(s.iterations.max, 0),
            fmt_opt(s.qp_iterations.mean, 1),
            fmt_opt(s.qp_iterations.max, 0)
        );
    }
    println!(
        "  step time p50 {} us  p99 {} us  max {} us   deadline misses (> Ts) {}  budget hits {}  cap hits {}  stalls {}",
        fmt_opt(s.solve_us.p50, 1),
        fmt_opt(s.solve_us.p99, 1),
        fmt_opt(s.solve_us.max, 1),
        s.deadline_misses,
        s.budget_hits,
        s.cap_hits,
        s.stalls
    );
    println!(
        "  max violation {:.3e}{}   commanded {:.3e}   clamped commands {}",
        s.max_violation,
        s.worst_constraint
            .map(|c| format!(" ({c})"))
            .unwrap_or_default(),
        s.max_commanded_violation,
        s.clamped
    );
    let f = &s.fallbacks;
    println!(
        "  commands: primary {}  best-iterate {}  table {}  previous-plan {}  brake {}   not admissible {}",
        f.primary, f.best_iterate, f.table, f.previous_plan, f.brake, s.inadmissible
    );
    let g = &s.guard;
    if g.replaced + g.clipped + g.rate_limited + s.faults > 0 {
        println!(
            "  faults injected {}   guard: replaced {}  clipped {}  rate-limited {}",
            s.faults, g.replaced, g.clipped, g.rate_limited
        );
    }
    for e in &trace.events {
        println!(
            "  supervisor {:>9.2} s  {} -> {}  ({})",
            e.t,
            e.from.as_str(),
            e.to.as_str(),
            e.cause.as_str()
        );
    }
    if let Some(m) = s.explicit_misses {
        println!("  explicit table misses {m}");
    }
    if let Some(e) = &s.emulator {
        println!(
            "  emulator: rmse long {} lat {} m/s^2 (model's y(x) to the achieved: {} / {})   corr long {} lat {}",
            fmt_opt(e.rmse_long, 4),
            fmt_opt(e.rmse_lat, 4),
            fmt_opt(e.rmse_to_model[0], 4),
            fmt_opt(e.rmse_to_model[1], 4),
            fmt_opt(e.corr_long, 3),
            fmt_opt(e.corr_lat, 3)
        );
        let uses: Vec<String> = e
            .stroke_use
            .iter()
            .map(|u| format!("{:.0}%", 100.0 * u))
            .collect();
        println!(
            "  emulator: stroke use per leg {}   end-stop hits {}{}",
            uses.join(" "),
            e.end_stop_hits,
            if e.fk_failures > 0 {
                format!("   forward kinematics failed {} times", e.fk_failures)
            } else {
                String::new()
            }
        );
    }
    println!(
        "  wrote {0}/trace.csv (units in {0}/trace.columns.csv), {0}/summary.json, {0}/events.csv, {0}/tracking.svg{1}",
        out.display(),
        if s.emulator.is_some() { format!(", {}/legs.svg", out.display()) } else { String::new() }
    );
}

/// The spread of each phase of the steps whose solver timed them, ms.
fn print_phases(trace: &mca_sim::Trace) {
    let mut phases: [(&str, Vec<f64>); 6] = [
        ("linearise", Vec::new()),
        ("QP", Vec::new()),
        ("line search", Vec::new()),
        ("rest of the solve", Vec::new()),
        ("controller, not solving", Vec::new()),
        ("supervisor", Vec::new()),
    ];
    for r in &trace.rows {
        if let Some(p) = r.report.phases {
            let rest = p.solve_us - p.linearise_us - p.qp_us - p.line_search_us;
            let controller = r.controller_us.unwrap_or(p.solve_us);
            let around = controller - p.solve_us;
            let supervisor = r.solve_us - controller;
            for (i, v) in [
                p.linearise_us,
                p.qp_us,
                p.line_search_us,
                rest,
                around,
                supervisor,
            ]
            .into_iter()
            .enumerate()
            {
                phases[i].1.push(v.max(0.0));
            }
        }
    }
    if phases[0].1.is_empty() {
        println!("phases: no step was solved by a timed solver");
        return;
    }
    println!(
        "{:<24} {:>7}   {:>7}   {:>7}",
        "phase", "p50 ms", "p99 ms", "max ms"
    );
    for (name, v) in &phases {
        // the summary's nearest-rank percentiles, ms
        let q = |p: f64| mca_sim::metrics::percentile(v, p).unwrap_or(f64::NAN) * 1e-3;
        println!(
            "{name:<24} {:>7.3}   {:>7.3}   {:>7.3}",
            q(50.0),
            q(99.0),
            q(100.0)
        );
    }
}
