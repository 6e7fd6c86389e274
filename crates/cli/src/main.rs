//! `mca`: the motion cueing command-line tool.

mod compare;
mod plot;
mod soak;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::time::Duration;

use mca_cueing::hybrid::HybridController;
use mca_cueing::nmpc::{NmpcController, WarmStart};
use mca_cueing::{washout::ClassicalWashout, Controller};
use mca_explicit::{LinearMpc, Table};
use mca_implicit::{Mode, NmpcSettings};
use mca_model::{Config, QpSolverKind};
use mca_scenarios::{Scenario, ScenarioParams, SCENARIOS};
use mca_sim::metrics::Summary;

/// Motion cueing for driving simulators by model predictive control.
#[derive(Parser, Debug)]
#[command(name = "mca", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one controller in closed loop on one scenario; writes trace.csv, summary.json and
    /// tracking.svg.
    Run(RunArgs),
    /// List the built-in scenarios and their parameters.
    Scenarios,
    /// Inspect the configuration.
    Config {
        #[command(subcommand)]
        action: ConfigAction,
    },
    /// Run every warm-start strategy on every scenario of a grid (the paper's experiment).
    Compare(CompareArgs),
    /// Build, inspect and check the explicit MPC's look-up table.
    Table {
        #[command(subcommand)]
        action: TableAction,
    },
    /// Random faults of every kind on random references, on a virtual clock: the limits'
    /// figures of the supervised controller.
    Soak(SoakArgs),
    /// Inspect a track drive.
    Track {
        #[command(subcommand)]
        action: TrackAction,
    },
}

#[derive(Subcommand, Debug)]
enum TrackAction {
    /// Length, lap time, speeds and accelerations of a lap at the config's speed profile.
    Info {
        /// `hockenheim`, `track:PATH`, or a track file's path.
        name: String,
        /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
        #[arg(long)]
        config: Option<PathBuf>,
    },
}

fn track_info(name: &str, config: Option<&Path>) -> CliResult<()> {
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
    let r = scenario.reference_for(&cfg)?;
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

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum GridArg {
    /// The paper's test set: 16 sines, 4 steps, multi-event.
    Paper,
    /// Multi-event and four sines.
    Quick,
    /// A flying lap of Hockenheim (the paper's track test).
    Track,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum QpArg {
    /// The Riccati interior-point QP solver.
    Ipm,
    /// The dual active-set QP solver, warm-started with a working set.
    ActiveSet,
    /// Both, one after the other (compare only).
    Both,
}

impl QpArg {
    /// The solvers this choice runs.
    fn kinds(self) -> &'static [QpSolverKind] {
        match self {
            Self::Ipm => &[QpSolverKind::Ipm],
            Self::ActiveSet => &[QpSolverKind::ActiveSet],
            Self::Both => &[QpSolverKind::Ipm, QpSolverKind::ActiveSet],
        }
    }
}

#[derive(Args, Debug)]
struct CompareArgs {
    /// The scenario grid.
    #[arg(long, value_enum, default_value_t = GridArg::Paper)]
    grid: GridArg,
    /// NMPC mode.
    #[arg(long, value_enum, default_value_t = ModeArg::Sqp)]
    mode: ModeArg,
    /// Inner QP solver.
    #[arg(long, value_enum, default_value_t = QpArg::Ipm)]
    qp: QpArg,
    /// Cap every scenario's duration, s (for a quicker look).
    #[arg(long)]
    duration: Option<f64>,
    /// The explicit table (default: built and cached in .mca-cache/).
    #[arg(long)]
    table: Option<PathBuf>,
    /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/compare")]
    out: PathBuf,
}

fn compare_command(a: &CompareArgs) -> CliResult<()> {
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(format!("--duration {d}: must be a positive number of seconds").into());
        }
    }
    let cfg = load_config(a.config.as_deref())?;
    let table = table_for(&cfg, a.table.as_deref())?;
    let mut settings = NmpcSettings::from_config(&cfg);
    settings.mode = match a.mode {
        ModeArg::Rti => Mode::Rti,
        ModeArg::Sqp => Mode::Sqp,
    };
    let grid_name = match a.grid {
        GridArg::Paper => "paper",
        GridArg::Quick => "quick",
        GridArg::Track => "track",
    };
    let scenarios = compare::grid(grid_name, a.duration)?;
    let kinds = a.qp.kinds();
    let total = scenarios.len() * WarmStart::ALL.len() * kinds.len();
    let pb = progress(total, "compare", "runs");
    let mut rows = Vec::with_capacity(total);
    let mut multi: Vec<(WarmStart, mca_sim::Trace)> = Vec::new();
    let mut figure_name = String::new();
    for (qi, &kind) in kinds.iter().enumerate() {
        settings.qp_solver = kind;
        for sc in &scenarios {
            for s in WarmStart::ALL {
                pb.set_message(format!(
                    "{} / {} / {}",
                    sc.label(),
                    s.as_str(),
                    kind.as_str()
                ));
                let (r, trace) = compare::run_one(&cfg, settings, s, &table, sc)?;
                // the tracking figures show the first qp solver's runs
                if qi == 0 && matches!(sc, Scenario::MultiEvent { .. } | Scenario::Track { .. }) {
                    figure_name = sc.label();
                    multi.push((s, trace));
                }
                rows.push((kind.as_str().to_owned(), r));
                pb.inc(1);
            }
        }
    }
    pb.finish_and_clear();
    std::fs::create_dir_all(&a.out)
        .map_err(|e| format!("cannot create output folder {}: {e}", a.out.display()))?;
    compare::write_csv(&a.out.join("compare.csv"), &rows)?;
    let pooled = compare::pool(&rows);
    let md = compare::markdown(&pooled, grid_name, settings.mode, rows.len());
    std::fs::write(a.out.join("compare.md"), &md)?;
    compare::iterations_svg(&a.out.join("iterations.svg"), &pooled)
        .map_err(|e| format!("cannot draw iterations.svg: {e}"))?;
    let mut figures = String::new();
    if !multi.is_empty() {
        for (ch, side) in [(0, "long"), (1, "lat")] {
            let name = format!("{figure_name}-{side}.svg");
            compare::tracking_channel_svg(&a.out.join(&name), &figure_name, ch, &multi)
                .map_err(|e| format!("cannot draw {name}: {e}"))?;
            figures += &format!(", {name}");
        }
    }
    print!("{md}");
    println!(
        "wrote {0}/compare.csv, {0}/compare.md, {0}/iterations.svg{figures}",
        a.out.display()
    );
    Ok(())
}

#[derive(Subcommand, Debug)]
enum TableAction {
    /// Solve the explicit MPC's mpQP and write its table.
    Build {
        /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The table file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Print a table's size: blocks, regions, half-planes, bytes, build time.
    Info {
        /// The table file.
        file: PathBuf,
    },
    /// Compare a table with the online QP (Clarabel) at random parameters of its box.
    Check {
        /// The table file.
        file: PathBuf,
        /// Number of random parameters.
        #[arg(long, default_value_t = 10_000)]
        samples: usize,
        /// The configuration the table must match (default: the built-in values, those of config/paper.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Seed of the random parameters.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

#[derive(Subcommand, Debug)]
enum ConfigAction {
    /// Print the effective configuration (the defaults, or FILE validated).
    Show {
        /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
        #[arg(long)]
        config: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum ControllerKind {
    /// Classical washout filter with tilt coordination (the baseline).
    Washout,
    /// The implicit nonlinear MPC.
    Nmpc,
    /// The implicit NMPC warm-started by the explicit MPC's table (the paper's scheme).
    Hybrid,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum ModeArg {
    /// One SQP iteration per step (real-time iteration).
    Rti,
    /// SQP to the KKT tolerance or the iteration cap.
    Sqp,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum StrategyArg {
    /// All inputs zero.
    Cold,
    /// The previous first input held over the horizon.
    HoldFirst,
    /// The previous solution shifted by one step.
    Shift,
    /// The explicit law's first input held (hybrid controller).
    HybridFirst,
    /// Every explicit input held for Ts_e / Ts steps (hybrid controller).
    HybridAll,
}

#[derive(Args, Debug)]
struct SoakArgs {
    /// Simulated hours.
    #[arg(long, default_value_t = 1.0)]
    hours: f64,
    /// Seed of the random references and faults.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Mean time between faults, s.
    #[arg(long, default_value_t = 10.0)]
    fault_every: f64,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Args, Debug)]
struct RunArgs {
    /// Scenario name (`mca scenarios` lists them), or csv:PATH.
    #[arg(long, default_value = "multi-event")]
    scenario: String,
    /// Amplitude, m/s^2.
    #[arg(long)]
    amplitude: Option<f64>,
    /// Frequency, Hz.
    #[arg(long)]
    frequency: Option<f64>,
    /// Duration, s.
    #[arg(long)]
    duration: Option<f64>,
    /// The controller.
    #[arg(long, value_enum, default_value_t = ControllerKind::Nmpc)]
    controller: ControllerKind,
    /// NMPC solver mode (default: the config's `nmpc.mode`).
    #[arg(long, value_enum)]
    mode: Option<ModeArg>,
    /// NMPC warm start.
    #[arg(long, value_enum, default_value_t = StrategyArg::Shift)]
    strategy: StrategyArg,
    /// The NMPC's inner QP solver (default: the config's `nmpc.qp`).
    #[arg(long, value_enum)]
    qp: Option<QpArg>,
    /// Time budget of one NMPC solve, ms (default: the config's `nmpc.time_budget_ms`).
    #[arg(long)]
    time_budget_ms: Option<f64>,
    /// The explicit table for the hybrid controller (default: built and cached in .mca-cache/).
    #[arg(long)]
    table: Option<PathBuf>,
    /// Faults to inject: comma-separated `nan@T`, `spike@T:VALUE`, `stall@T:DURATION`,
    /// `solver-slow@T:DURATION`, `state-jump@T:VALUE` (T and DURATION in s, VALUE in m/s^2 or m).
    #[arg(long)]
    faults: Option<String>,
    /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

type CliResult<T> = Result<T, Box<dyn std::error::Error>>;

fn load_config(path: Option<&Path>) -> CliResult<Config> {
    Ok(match path {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    })
}

fn progress(n: usize, what: &str, unit: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(n as u64);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{{msg}} [{{bar:40}}] {{pos}}/{{len}} {unit} ({{eta}})"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_message(what.to_owned());
    pb
}

fn run(args: &RunArgs) -> CliResult<()> {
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
    let reference = scenario.reference_for(&cfg)?;
    let mut controller = make_controller(args, &cfg)?;
    let label = scenario.label();
    let pb = progress(reference.len(), &label, "steps");
    let (trace, summary) = mca_sim::runner::run(
        &cfg,
        controller.as_mut(),
        &label,
        &reference,
        &faults,
        |k| {
            if k % 64 == 0 {
                pb.set_position(k as u64)
            }
        },
    )?;
    pb.finish_and_clear();
    write_outputs(&args.out, &trace, &summary, &cfg)?;
    print_summary(&summary, &trace, &args.out);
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
    Ok(())
}

fn make_controller(args: &RunArgs, cfg: &Config) -> CliResult<Box<dyn Controller>> {
    Ok(match args.controller {
        ControllerKind::Washout => Box::new(ClassicalWashout::new(cfg)),
        ControllerKind::Nmpc | ControllerKind::Hybrid => {
            let mut settings = NmpcSettings::from_config(cfg);
            match args.mode {
                Some(ModeArg::Rti) => settings.mode = Mode::Rti,
                Some(ModeArg::Sqp) => settings.mode = Mode::Sqp,
                None => {}
            }
            match args.qp {
                Some(QpArg::Ipm) => settings.qp_solver = QpSolverKind::Ipm,
                Some(QpArg::ActiveSet) => settings.qp_solver = QpSolverKind::ActiveSet,
                Some(QpArg::Both) => return Err(
                    "--qp both: a single run uses one QP solver; `mca compare --qp both` runs both"
                        .into(),
                ),
                None => {}
            }
            if let Some(ms) = args.time_budget_ms {
                if !(ms.is_finite() && ms >= 0.0) {
                    return Err(
                        format!("--time-budget-ms {ms}: must be a non-negative number").into(),
                    );
                }
                settings.time_budget = (ms > 0.0).then(|| Duration::from_secs_f64(ms * 1e-3));
            }
            let strategy = match args.strategy {
                StrategyArg::Cold => WarmStart::Cold,
                StrategyArg::HoldFirst => WarmStart::HoldFirst,
                StrategyArg::Shift => WarmStart::Shift,
                StrategyArg::HybridFirst => WarmStart::HybridFirst,
                StrategyArg::HybridAll => WarmStart::HybridAll,
            };
            if args.controller == ControllerKind::Hybrid {
                let table = table_for(cfg, args.table.as_deref())?;
                Box::new(HybridController::new(cfg, settings, strategy, table)?)
            } else if strategy.uses_table() {
                return Err(format!(
                    "--strategy {} needs the explicit table: use --controller hybrid",
                    strategy.as_str()
                )
                .into());
            } else {
                Box::new(NmpcController::new(cfg, settings, strategy)?)
            }
        }
    })
}

/// The table of a configuration: the given file (checked against it), else the cached build in
/// `.mca-cache/`, else a fresh build (then cached).
fn table_for(cfg: &Config, file: Option<&Path>) -> CliResult<Table> {
    let mpc = LinearMpc::paper(cfg);
    if let Some(f) = file {
        return Ok(Table::load(f, &mpc)?);
    }
    let key = {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in format!("{mpc:?}").bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        h
    };
    let dir = PathBuf::from(".mca-cache");
    let path = dir.join(format!("table-{key:016x}.mcat"));
    if let Ok(t) = Table::load(&path, &mpc) {
        return Ok(t);
    }
    let t = mca_explicit::build(&mpc, &mut |_| {});
    if std::fs::create_dir_all(&dir).is_ok() {
        // a cache that cannot be written is only slower next time
        let _ = t.save(&path);
    }
    Ok(t)
}

fn write_outputs(out: &Path, trace: &mca_sim::Trace, s: &Summary, cfg: &Config) -> CliResult<()> {
    std::fs::create_dir_all(out)
        .map_err(|e| format!("cannot create output folder {}: {e}", out.display()))?;
    let trace_path = out.join("trace.csv");
    let f = std::fs::File::create(&trace_path)
        .map_err(|e| format!("cannot write {}: {e}", trace_path.display()))?;
    trace.write_csv(std::io::BufWriter::new(f))?;
    let events_path = out.join("events.csv");
    let f = std::fs::File::create(&events_path)
        .map_err(|e| format!("cannot write {}: {e}", events_path.display()))?;
    trace.write_events_csv(std::io::BufWriter::new(f))?;
    let json = serde_json::to_string_pretty(s)?;
    std::fs::write(out.join("summary.json"), json + "\n")?;
    let title = format!(
        "{} / {}{}",
        s.scenario,
        s.controller,
        s.strategy
            .as_deref()
            .map(|x| format!(" ({x})"))
            .unwrap_or_default()
    );
    plot::tracking_svg(&out.join("tracking.svg"), &title, trace, &cfg.limits())
        .map_err(|e| format!("cannot draw tracking.svg: {e}"))?;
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
    if s.iterations.mean.is_some() {
        println!(
            "  iterations mean {} std {} max {}   qp iterations mean {} max {}",
            fmt_opt(s.iterations.mean, 2),
            fmt_opt(s.iterations.std, 2),
            fmt_opt(s.iterations.max, 0),
            fmt_opt(s.qp_iterations.mean, 1),
            fmt_opt(s.qp_iterations.max, 0)
        );
    }
    println!(
        "  step time p50 {} us  p99 {} us  max {} us   deadline misses (> Ts) {}  budget hits {}  cap hits {}",
        fmt_opt(s.solve_us.p50, 1),
        fmt_opt(s.solve_us.p99, 1),
        fmt_opt(s.solve_us.max, 1),
        s.deadline_misses,
        s.budget_hits,
        s.cap_hits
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
    println!(
        "  wrote {0}/trace.csv, {0}/summary.json, {0}/events.csv, {0}/tracking.svg",
        out.display()
    );
}

fn table_command(action: &TableAction) -> CliResult<()> {
    match action {
        TableAction::Build { config, out } => {
            let cfg = load_config(config.as_deref())?;
            let mpc = LinearMpc::paper(&cfg);
            let pb = if std::io::stderr().is_terminal() {
                let pb = ProgressBar::new_spinner();
                pb.set_style(
                    ProgressStyle::with_template("{spinner} {msg}")
                        .unwrap_or_else(|_| ProgressStyle::default_spinner()),
                );
                pb
            } else {
                ProgressBar::hidden()
            };
            let table = mca_explicit::build(&mpc, &mut |p| {
                if p.regions % 16 == 0 {
                    pb.set_message(format!(
                        "block {}/{}: {} regions, {} candidates queued",
                        p.block + 1,
                        p.blocks,
                        p.regions,
                        p.queued
                    ));
                    pb.tick();
                }
            });
            pb.finish_and_clear();
            table.save(out)?;
            print_table_info(&table, out);
            Ok(())
        }
        TableAction::Info { file } => {
            let bytes = std::fs::read(file)
                .map_err(|e| format!("cannot read table file {}: {e}", file.display()))?;
            let table = Table::from_bytes(&bytes, &file.display().to_string())?;
            print_table_info(&table, file);
            Ok(())
        }
        TableAction::Check {
            file,
            samples,
            config,
            seed,
        } => {
            let cfg = load_config(config.as_deref())?;
            let mpc = LinearMpc::paper(&cfg);
            let table = Table::load(file, &mpc)?;
            let qp = mpc.condense();
            let r = mca_explicit::check::compare(&table, &qp, *samples, *seed);
            println!("{} samples of the parameter box:", r.samples);
            println!(
                "  feasible {}: inside a region {} ({:.2}%)",
                r.feasible,
                r.feasible_inside,
                100.0 * r.feasible_inside as f64 / r.feasible.max(1) as f64
            );
            println!(
                "  infeasible {}: reported outside {} ({:.2}%)",
                r.samples - r.feasible,
                r.infeasible_outside,
                100.0 * r.infeasible_outside as f64 / (r.samples - r.feasible).max(1) as f64
            );
            println!(
                "  largest difference: first input {:.3e}, whole sequence {:.3e}, objective (relative) {:.3e}",
                r.max_u0_diff, r.max_u_diff, r.max_objective_rel
            );
            Ok(())
        }
    }
}

fn print_table_info(t: &Table, path: &Path) {
    let bytes = t.to_bytes().len();
    println!(
        "{}: explicit MPC, horizon {}, {} parameters, {} inputs over the horizon",
        path.display(),
        t.mpc.horizon,
        t.n_p,
        t.n_u
    );
    for (i, b) in t.blocks.iter().enumerate() {
        println!(
            "  block {i}: parameters {:?}, inputs {:?}: {} regions, {} half-planes ({} references), {} laws, tree of {} nodes",
            b.p_idx,
            b.u_idx,
            b.regions.len(),
            b.k.len(),
            b.refs.len(),
            b.laws.len() / (b.u_idx.len() * b.p_idx.len() + b.u_idx.len()).max(1),
            b.tree.len()
        );
    }
    println!(
        "  {} regions in all, {} bytes, built in {:.1} ms ({} LPs)",
        t.region_count(),
        bytes,
        t.meta.build_ms,
        t.meta.lps
    );
}

/// Printing into a closed pipe (`mca track info hockenheim | head -1`) ends the process quietly,
/// as other command-line tools do, instead of a panic in `println!`: Rust starts with SIGPIPE
/// ignored, so the write fails; the default action is restored here.
fn quiet_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to its default before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    quiet_on_closed_pipe();
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Run(a) => run(a),
        Command::Scenarios => {
            for s in SCENARIOS {
                println!(
                    "{:<12} {}\n{:<12} parameters: {}",
                    s.name, s.description, "", s.parameters
                );
            }
            Ok(())
        }
        Command::Config {
            action: ConfigAction::Show { config },
        } => load_config(config.as_deref()).map(|c| print!("{}", c.to_toml())),
        Command::Table { action } => table_command(action),
        Command::Compare(a) => compare_command(a),
        Command::Soak(a) => soak::command(a.hours, a.seed, a.fault_every, &a.run),
        Command::Track {
            action: TrackAction::Info { name, config },
        } => track_info(name, config.as_deref()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
