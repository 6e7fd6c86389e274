//! `mca serve`, `mca emulator` and `mca replay`: the real-time chain over UDP.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use mca_hexapod::Hexapod;
use mca_rt::config::MAX_DURATION_S;
use mca_rt::motion::MotionComputer;
use mca_rt::serve::{Controls, ServeSetup, ServeSummary};
use mca_scenarios::{Scenario, ScenarioParams};

use crate::args::{ControllerKind, EmulatorArgs, ReplayArgs, ServeArgs};
use crate::common::{load_config, make_controller, CliResult};

/// A flag that SIGINT and SIGTERM set (the loops poll it and shut down in order); a second
/// SIGINT or SIGTERM ends the process at once (exit 1), whatever it is doing.
pub(crate) fn stop_flag() -> CliResult<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    #[cfg(unix)]
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // registered first, so that it sees the flag before this signal sets it
        signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&stop))
            .map_err(|e| format!("cannot handle signal {sig}: {e}"))?;
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .map_err(|e| format!("cannot handle signal {sig}: {e}"))?;
    }
    Ok(stop)
}

/// `mca serve`'s controls: [`stop_flag`], and SIGUSR1 for the reset of a platform-link fault.
fn serve_controls() -> CliResult<Controls> {
    let c = Controls {
        stop: stop_flag()?,
        ..Controls::default()
    };
    #[cfg(unix)]
    signal_hook::flag::register(signal_hook::consts::SIGUSR1, Arc::clone(&c.reset_link))
        .map_err(|e| format!("cannot handle signal SIGUSR1: {e}"))?;
    Ok(c)
}

fn duration_arg(d: Option<f64>) -> CliResult<Option<Duration>> {
    match d {
        None => Ok(None),
        Some(s) if s.is_finite() && s > 0.0 && s <= MAX_DURATION_S => {
            Ok(Some(Duration::from_secs_f64(s)))
        }
        Some(s) => Err(format!(
            "--duration {}: must be a positive number of seconds, at most {}",
            mca_model::config::num(s),
            mca_model::config::num(MAX_DURATION_S)
        )
        .into()),
    }
}

pub fn serve(a: &ServeArgs) -> CliResult<()> {
    let mut cfg = load_config(a.config.as_deref())?;
    if let Some(l) = &a.listen {
        cfg.input.listen = l.clone();
    }
    if let Some(t) = &a.to {
        cfg.output.to = t.clone();
    }
    if let Some(k) = a.input {
        cfg.input.kind = k;
    }
    if let Some(k) = a.output {
        cfg.output.kind = k;
    }
    if let Some(u) = &a.ui {
        cfg.ui.addr = u.clone();
    }
    if let Some(d) = a.duration {
        if !(d.is_finite() && d >= 0.0) {
            return Err(format!("--duration {d}: must be a non-negative number of seconds").into());
        }
        cfg.serve.duration_s = d;
    }
    // the overrides are checked like the file's keys
    cfg.validate()?;
    let hex = Hexapod::new(&cfg.hexapod)?;
    if a.ctl.controller != ControllerKind::Washout && !cfg.nmpc.leg_limits {
        eprintln!(
            "note: nmpc.leg_limits = false: a pose beyond the legs' stroke is pulled inside before \
             it is sent (counted in summary.json); nmpc.leg_limits = true plans inside them"
        );
    }
    if a.ctl.controller != ControllerKind::Washout
        && cfg.nmpc.time_budget_ms == 0.0
        && a.ctl.time_budget_ms.is_none()
    {
        // a solve must end before the tick does: half the step, unless the config says
        cfg.nmpc.time_budget_ms = 0.5 * cfg.platform.ts_s * 1e3;
        eprintln!(
            "note: nmpc.time_budget_ms = 0 (none): serve gives each solve {} ms (half the step); \
             a solve that reaches it sends its best iterate or a fallback",
            cfg.nmpc.time_budget_ms
        );
    }
    let mut controller = make_controller(&a.ctl, &cfg)?;
    let controls = serve_controls()?;
    let cueing = cfg.cueing();
    eprintln!(
        "mca serve: {} input on {}, {} output to {}, cueing at {} Hz, sending at {} Hz; \
         SIGINT or SIGTERM washes out, parks and stops (a second one ends it at once); SIGUSR1 \
         resets a platform-link fault",
        cfg.input.kind.as_str(),
        cfg.input.listen,
        cfg.output.kind.as_str(),
        cfg.output.to,
        1.0 / cfg.platform.ts_s,
        cfg.output.send_hz
    );
    let setup = ServeSetup {
        cueing: &cueing,
        serve: &cfg.serve,
        input: &cfg.input,
        output: &cfg.output,
        hexapod: &hex,
        perception: &cfg.perception,
        ui: &cfg.ui,
        out: &a.out,
        verbose: true,
    };
    let mut run = mca_rt::serve::Serve::new(setup, controller.as_mut(), &controls)?;
    if let Some((addr, token)) = run.console() {
        eprintln!(
            "mca serve: operator's console on http://{addr}/ (controls need the token {token}, \
             sent in the {} header; the page asks for it)",
            mca_rt::ui::TOKEN_HEADER
        );
    }
    run.run(&controls);
    let s = run.finish()?;
    crate::common::write_config(&a.out, &cfg)?;
    crate::common::Provenance::of(&cfg, a.config.as_deref()).stamp(&a.out)?;
    print_serve(&s, &a.out);
    crate::common::write_recording(a.record.as_deref(), &a.out, &cfg)?;
    if s.engaged_ticks > 0 && s.rungs[0] == 0 {
        return Err(format!(
            "the controller was never the primary command over {} engaged ticks: every one fell \
             back (see {}/trace.csv's status column)",
            s.engaged_ticks,
            a.out.display()
        )
        .into());
    }
    let tol = cfg.supervisor.tolerance;
    if s.max_violation.is_nan() || s.max_violation > tol {
        // never report success when a command took the platform out
        return Err(format!(
            "a command broke a hard limit by {:.3e} (tolerance {tol:e}): see {}/trace.csv",
            s.max_violation,
            a.out.display()
        )
        .into());
    }
    Ok(())
}

fn print_serve(s: &ServeSummary, out: &std::path::Path) {
    println!(
        "{} ticks in {:.1} s ({} engaged); lateness p50 {:.1} us, p99 {:.1} us, max {:.1} us; \
         {} deadline misses, {} overruns",
        s.ticks,
        s.wall_s,
        s.engaged_ticks,
        s.lateness_us.p50,
        s.lateness_us.p99,
        s.lateness_us.max,
        s.deadline_misses,
        s.overruns
    );
    println!(
        "solve p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; input -> output latency p50 {:.2} ms, \
         p99 {:.2} ms; CPU {:.0}% of a core",
        s.solve_us.p50 * 1e-3,
        s.solve_us.p99 * 1e-3,
        s.solve_us.max * 1e-3,
        s.latency_ms.p50,
        s.latency_ms.p99,
        100.0 * s.cpu_share
    );
    let i = &s.input;
    println!(
        "input: {} received, {} used ({} superseded within a tick), {} old, {} duplicates, {} \
         lost, invalid {} (size {}, magic {}, version {}); refused: {} from senders not in \
         input.from, {} not authenticated, {} from a second sender",
        i.received,
        i.used,
        i.superseded,
        i.old,
        i.duplicates,
        i.gaps,
        i.bad_size + i.bad_magic + i.bad_version,
        i.bad_size,
        i.bad_magic,
        i.bad_version,
        i.refused_sender,
        i.unauthenticated,
        i.other_sender
    );
    let o = &s.output;
    println!(
        "output: {} sent, {} feedback, {} invalid, {} foreign, {} poses pulled inside the stroke \
         (largest stroke use {:.0}%)",
        o.sent,
        o.feedback,
        o.invalid,
        o.foreign,
        o.clamped,
        100.0 * s.max_stroke_use
    );
    println!(
        "link {}{}; platform {}, faults {}; RMSE engaged {:.4} / {:.4} m/s^2; rungs primary {} \
         best-iterate {} safe-table {} table {} previous-plan {} brake {}",
        s.link,
        s.link_fault
            .as_ref()
            .map(|f| format!(" (fault: {f})"))
            .unwrap_or_default(),
        s.platform_state,
        s.platform_faults,
        s.rmse[0],
        s.rmse[1],
        s.rungs[0],
        s.rungs[1],
        s.rungs[5],
        s.rungs[2],
        s.rungs[3],
        s.rungs[4]
    );
    println!(
        "wrote {}/trace.csv, sends.csv, events.csv, summary.json",
        out.display()
    );
    if s.max_leg_excess > 0.0 {
        eprintln!(
            "warning: the model's pose took a leg {:.3e} m beyond its stroke (counted in \
             max_violation with nmpc.leg_limits)",
            s.max_leg_excess
        );
    }
    if let Some(f) = &s.link_fault {
        eprintln!("warning: the platform link faulted ({f}): the supervisor washed out and the platform was sent park");
    }
}

pub fn emulator(a: &EmulatorArgs) -> CliResult<()> {
    let cfg = load_config(a.config.as_deref())?;
    let listen: std::net::SocketAddr = a
        .listen
        .parse()
        .map_err(|_| format!("--listen {}: not an IP address with a port", a.listen))?;
    let duration = duration_arg(a.duration)?;
    let hex = Hexapod::new(&cfg.hexapod)?;
    let m = MotionComputer::new(&hex, &cfg.emulator, &cfg.motion_computer)?;
    let stop = stop_flag()?;
    eprintln!(
        "mca emulator: a {:?} motion computer on {listen} (watchdog {} ms); SIGINT or SIGTERM stops",
        a.protocol, cfg.motion_computer.watchdog_ms
    );
    let setup = mca_rt::machine::MachineSetup {
        listen,
        protocol: a.protocol,
        host: mca_rt::machine::Host::parse(&a.host).ok_or_else(|| {
            format!(
                "--host {}: not an IP address, with or without a port (127.0.0.1:5000)",
                a.host
            )
        })?,
        out: &a.out,
        duration,
        verbose: true,
    };
    let s = mca_rt::machine::run_machine(m, &setup, &stop)?;
    println!(
        "{:.1} s: host {}, {} commands, {} invalid, {} foreign (first {}), {} answered, {} \
         refused; engaged {:.1} s; faults {}; state {}; {} end-stop hits, largest stroke use \
         {:.0}%, largest leg excess {:.3e} m",
        s.wall_s,
        s.host.as_deref().unwrap_or("none"),
        s.commands,
        s.invalid,
        s.foreign,
        s.first_foreign.as_deref().unwrap_or("none"),
        s.answered,
        s.refused,
        s.engaged_s,
        s.faults,
        s.state,
        s.end_stop_hits,
        100.0 * s.max_stroke_use,
        s.max_leg_excess_m
    );
    println!(
        "wrote {}/executed.csv, events.csv, summary.json",
        a.out.display()
    );
    crate::common::write_config(&a.out, &cfg)?;
    crate::common::Provenance::of(&cfg, a.config.as_deref()).stamp(&a.out)?;
    crate::common::write_recording(a.record.as_deref(), &a.out, &cfg)?;
    Ok(())
}

pub fn replay(a: &ReplayArgs) -> CliResult<()> {
    let cfg = load_config(a.config.as_deref())?;
    let params = ScenarioParams {
        amplitude: a.amplitude,
        frequency: a.frequency,
        duration: a.duration,
    };
    let scenario = Scenario::parse(&a.scenario, &params)?;
    let reference = scenario.reference_for(&cfg.scenario())?;
    let to: std::net::SocketAddr =
        a.to.parse()
            .map_err(|_| format!("--to {}: not an IP address with a port", a.to))?;
    if !(a.rate.is_finite() && (1.0..=10_000.0).contains(&a.rate)) {
        return Err(format!("--rate {}: must be between 1 and 10000 Hz", a.rate).into());
    }
    if !(a.lead_in.is_finite() && a.lead_in >= 0.0) {
        return Err(format!(
            "--lead-in {}: must be a non-negative number of seconds",
            a.lead_in
        )
        .into());
    }
    let key = match &a.key_file {
        Some(f) => {
            if a.protocol == mca_rt::replay::ReplayProtocol::Beamng {
                return Err("--key-file: BeamNG's packets carry no key".into());
            }
            Some(mca_rt::config::read_key("--key-file", f)?)
        }
        None => None,
    };
    let stop = stop_flag()?;
    eprintln!(
        "mca replay: {} ({:.1} s) to {to} at {} Hz after {} s of lead-in",
        scenario.label(),
        reference.len() as f64 * reference.ts,
        a.rate,
        a.lead_in
    );
    let s = mca_rt::replay::replay(
        &reference,
        to,
        a.protocol,
        a.rate,
        a.lead_in,
        key.as_deref(),
        &stop,
    )
    .map_err(|e| format!("cannot send to {to}: {e}"))?;
    println!(
        "sent {} packets ({} failed), largest lateness {:.0} us",
        s.sent, s.errors, s.max_lateness_us
    );
    Ok(())
}
