//! `mca`: the motion cueing command-line tool. Arguments in [`args`], one module per command in
//! [`cmd`], what they share in [`common`].

mod args;
mod cmd;
mod common;
mod plot;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use mca_scenarios::SCENARIOS;

use args::{
    CompareArgs, ConfigAction, EmulatorArgs, HexapodAction, ReplayArgs, ReportArgs, RunArgs,
    ScaleArgs, ServeArgs, SoakArgs, TableAction, TrackAction, ViewArgs,
};

/// Motion cueing for driving simulators by model predictive control.
#[derive(Parser, Debug)]
#[command(
    name = "mca",
    version,
    about = "Motion cueing for driving simulators by model predictive control: simulate, compare, \
             build the explicit table, and drive a motion platform in real time"
)]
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
    /// One controller on a track drive or drive log at a range of reference scales: RMSE and
    /// correlation against the scale (scale.csv, scale.md, scale.svg), and the per-channel
    /// scales of a target reference RMS.
    ScaleSweep(ScaleArgs),
    /// Inspect the hexapod under the cockpit (`[hexapod]`).
    Hexapod {
        #[command(subcommand)]
        action: HexapodAction,
    },
    /// The real-time loop between a vehicle simulation and a motion system over UDP: input
    /// packets in, the supervised controller at the config's step, poses out at the platform's
    /// rate; writes trace.csv, sends.csv, events.csv and summary.json when stopped.
    Serve(ServeArgs),
    /// The hexapod as a motion computer on a UDP socket (Moog-like states, watchdog, latched
    /// faults): the other end of `mca serve`; writes executed.csv, events.csv, summary.json.
    Emulator(EmulatorArgs),
    /// Stream a scenario in real time to `mca serve`, as a vehicle simulation would.
    Replay(ReplayArgs),
    /// The operator's console's page over recorded runs (`mca run`, `mca serve`, `mca
    /// emulator` output folders): play, pause, a time slider, two runs side by side.
    View(ViewArgs),
    /// The MCAP recording of a run's output folder (what `--record` writes when the run ends),
    /// afterwards.
    Record {
        /// The run's output folder (`mca run`, `mca serve`, `mca emulator`).
        dir: std::path::PathBuf,
        /// The recording.
        file: std::path::PathBuf,
        /// The configuration the run was made with (its hexapod and perception model; default:
        /// the folder's config.toml, else the built-in values).
        #[arg(long)]
        config: Option<std::path::PathBuf>,
    },
    /// A self-contained HTML report of a run or a comparison (its figures, its summary
    /// tables, the configuration it ran), one file to mail.
    Report(ReportArgs),
    /// The classical washout filter: its parameters searched so that its own command keeps the
    /// limits, then for tracking, against the NMPC.
    Washout {
        #[command(subcommand)]
        action: WashoutAction,
    },
    /// Build an FMI 2.0 co-simulation FMU of the supervised controller (Simulink, CarMaker,
    /// Dymola and other FMI importers run it: docs/fmu.md).
    Fmu {
        #[command(subcommand)]
        action: args::FmuAction,
    },
    /// Write the golden traces (every step of the reference runs the test `golden` compares
    /// against), or compare this build with them (`--check`).
    Golden {
        /// The folder of the golden files.
        #[arg(long, default_value = "crates/sim/tests/golden")]
        dir: std::path::PathBuf,
        /// Compare with the files instead of writing them.
        #[arg(long)]
        check: bool,
    },
}
#[derive(Subcommand, Debug)]
enum WashoutAction {
    /// Search the `[washout]` parameters on scenarios (the supervisor's braked steps first,
    /// then the tracking); writes tune.md, tune.csv and washout.toml.
    Tune(cmd::washout::TuneArgs),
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
    mca_cueing::supervisor::install_safe_table_builder(common::safe_table);
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Run(a) => cmd::run::command(a),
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
            action:
                ConfigAction::Show {
                    config,
                    keys,
                    reference,
                    diff,
                },
        } => cmd::config::show(config.as_deref(), *keys, *reference, *diff),
        Command::Table { action } => cmd::table::command(action),
        Command::Compare(a) => cmd::compare::command(a),
        Command::Soak(a) => cmd::soak::command(a.hours, a.seed, a.fault_every, &a.run),
        Command::Track {
            action: TrackAction::Info { name, config },
        } => cmd::track::command(name, config.as_deref()),
        Command::ScaleSweep(a) => cmd::scale::command(a),
        Command::Hexapod {
            action: HexapodAction::Info { config, out },
        } => cmd::hexapod::info(config.as_deref(), out),
        Command::Serve(a) => cmd::realtime::serve(a),
        Command::Emulator(a) => cmd::realtime::emulator(a),
        Command::Replay(a) => cmd::realtime::replay(a),
        Command::View(a) => cmd::view::view(a),
        Command::Record { dir, file, config } => cmd::view::record(dir, file, config.as_deref()),
        Command::Report(a) => cmd::view::report(a),
        Command::Fmu { action } => cmd::fmu::command(action),
        Command::Washout {
            action: WashoutAction::Tune(a),
        } => cmd::washout::tune(a),
        Command::Golden { dir, check } => cmd::golden::command(dir, *check),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
