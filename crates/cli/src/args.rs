//! The command line's arguments: one struct or enum per command; the library's own enums
//! (`Mode`, `QpSolverKind`, `WarmStart`) are used as values directly.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use mca_cueing::nmpc::WarmStart;
use mca_implicit::{Mode, QpSolverKind};
use mca_sim::runner::Plant;

#[derive(Subcommand, Debug)]
pub enum HexapodAction {
    /// The geometry, the neutral leg length, each degree of freedom's reach alone, and the
    /// largest tilt reachable at each surge/sway offset against the MCA's own workspace;
    /// writes workspace.csv and workspace.svg.
    Info {
        /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
pub enum TrackAction {
    /// Length, lap time, speeds and accelerations of a lap at the config's speed profile.
    Info {
        /// `hockenheim`, `track:PATH`, or a track file's path.
        name: String,
        /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
        #[arg(long)]
        config: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum GridArg {
    /// The paper's test set: 16 sines, 4 steps, multi-event.
    Paper,
    /// Multi-event and four sines.
    Quick,
    /// A flying lap of Hockenheim (the paper's track test).
    Track,
    /// Multi-event with heave and yaw events, bumps, a slalom and a double lane change (with
    /// `platform.dof = 6`, the heave and yaw channels' test).
    SixDof,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum QpChoice {
    /// The per-QP choice between them (`nmpc.qp = "auto"`), as `mca run` and the configuration
    /// default to.
    Auto,
    /// The Riccati interior-point QP solver.
    Ipm,
    /// The dual active-set QP solver, warm-started with a working set.
    ActiveSet,
    /// The interior point and the active set, one after the other.
    Both,
}

impl QpChoice {
    /// The solvers this choice runs.
    pub fn kinds(self) -> &'static [QpSolverKind] {
        match self {
            Self::Auto => &[QpSolverKind::Auto],
            Self::Ipm => &[QpSolverKind::Ipm],
            Self::ActiveSet => &[QpSolverKind::ActiveSet],
            Self::Both => &[QpSolverKind::Ipm, QpSolverKind::ActiveSet],
        }
    }
}

/// `--shard K/N`: the K-th of N parts of a grid (1-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This part, 1..=n.
    pub k: u64,
    /// The number of parts.
    pub n: u64,
}

/// Parses `K/N` with `1 <= K <= N`.
pub fn parse_shard(s: &str) -> Result<Shard, String> {
    let bad = || format!("`{s}`: expected K/N with 1 <= K <= N (the 2nd of 3 parts: 2/3)");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (u64, u64) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if k == 0 || n == 0 || k > n {
        return Err(bad());
    }
    Ok(Shard { k, n })
}

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct CompareArgs {
    #[command(subcommand)]
    pub action: Option<CompareAction>,
    /// The scenario grid.
    #[arg(long, value_enum, default_value_t = GridArg::Paper)]
    pub grid: GridArg,
    /// NMPC mode.
    #[arg(long, value_enum, default_value_t = Mode::Sqp)]
    pub mode: Mode,
    /// Inner QP solver.
    #[arg(long, value_enum, default_value_t = QpChoice::Auto)]
    pub qp: QpChoice,
    /// The warm-start strategies, comma-separated, in the table's order (default: the paper's
    /// five; `hybrid-shift` is this project's).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = WarmStart::ALL.to_vec())]
    pub strategies: Vec<WarmStart>,
    /// Cap every scenario's duration, s (for a quicker look).
    #[arg(long)]
    pub duration: Option<f64>,
    /// The explicit table (default: built and cached in .mca-cache/).
    #[arg(long)]
    pub table: Option<PathBuf>,
    /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// What the commands move: the 12-state model, or the hexapod's emulator (the figures then
    /// add the RMSE against the force achieved at the head and the end-stop hits).
    #[arg(long, value_enum, default_value_t = Plant::Model)]
    pub plant: Plant,
    /// Check every converged step's solution against Clarabel (the QP at the returned point,
    /// solved independently: its optimum may lie at most 1e-5 of the objective below the
    /// point); writes check.csv, and fails where a check failed. Slow (a check takes longer
    /// than a solve): step times then include the checks.
    #[arg(long)]
    pub check: bool,
    /// With --check, check every N-th step only (1: every step).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub check_every: u64,
    /// Runs at once, each on a thread of its own (1: one after another). Iterations, RMSE and
    /// every other figure but the step times are those of `--jobs 1`; the step times are then
    /// measured under the parallel load (compare.md says so).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: u64,
    /// Run only the K-th of N parts of the grid (case i of the table's order is in part
    /// `i mod N + 1`) and write `part-K-of-N.jsonl` to the output folder instead of the
    /// tables; `mca compare merge` joins the parts into the tables and figures of one run.
    #[arg(long, value_parser = parse_shard, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Output folder.
    #[arg(long, default_value = "out/compare")]
    pub out: PathBuf,
}

#[derive(Subcommand, Debug)]
pub enum CompareAction {
    /// Join the parts written by `mca compare --shard K/N` (every part of one grid, each once)
    /// into compare.csv, compare.md and the figures of one run.
    Merge {
        /// Part files (`part-K-of-N.jsonl`), or folders whose part files are all read.
        #[arg(required = true, num_args = 1..)]
        parts: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out/compare")]
        out: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
pub enum TableAction {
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
    /// Build the supervisor's safe table of a configuration and print its size (the chains'
    /// polytopes, regions, bytes, build time), checked against Clarabel at random parameters.
    Safe {
        /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Number of random parameters of the check.
        #[arg(long, default_value_t = 2_000)]
        samples: usize,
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
pub enum FmuAction {
    /// Pack the FMU: its model description, the FMI library (`libmca_fmu`, from `cargo build
    /// --release -p mca-fmu`) and the configuration.
    Build {
        /// A TOML configuration file (default: the built-in values, those of config/paper.toml);
        /// its main keys become the FMU's parameters.
        #[arg(long)]
        config: Option<PathBuf>,
        /// The FMU to write.
        #[arg(long, default_value = "mca.fmu")]
        out: PathBuf,
        /// The FMI library to pack (default: `libmca_fmu` beside this program, as `cargo build
        /// --release` leaves them).
        #[arg(long)]
        lib: Option<PathBuf>,
        /// The state as 18 inputs `x_measured[1..18]` (a real motion system's measurement)
        /// instead of the FMU's own model of the platform.
        #[arg(long)]
        measured_state: bool,
        /// The model's name in the importer.
        #[arg(long, default_value = "mca")]
        name: String,
    },
}

#[derive(Subcommand, Debug)]
pub enum ConfigAction {
    /// Print the effective configuration (the defaults, or FILE validated) as TOML; with
    /// `--keys`, every key with its unit, default and meaning.
    Show {
        /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// List every key with its unit, default and meaning instead.
        #[arg(long, conflicts_with = "reference")]
        keys: bool,
        /// Print the configuration reference in Markdown (`docs/config.md`).
        #[arg(long)]
        reference: bool,
        /// Print only the keys whose value differs from the built-in one, with the default
        /// beside each.
        #[arg(long, conflicts_with_all = ["keys", "reference"])]
        diff: bool,
    },
}

pub use mca_cueing::ControllerKind;

#[derive(Args, Debug)]
pub struct ScaleArgs {
    /// The reference scales, comma-separated (each times the configuration's `[perception]
    /// scale`).
    #[arg(long, default_value = "0.05,0.1,0.15,0.2,0.3,0.4,0.5,0.6,0.8,1.0")]
    pub scales: String,
    /// The reference RMS, long and lat (m/s^2), whose per-channel scales are reported (the
    /// amplitude at which the paper's RMSE of 0.42 / 0.21 is reached).
    #[arg(long, num_args = 2, value_names = ["LONG", "LAT"], default_values_t = vec![0.5, 0.4])]
    pub target_rms: Vec<f64>,
    #[command(flatten)]
    pub run: RunArgs,
}

#[derive(Args, Debug)]
pub struct SoakArgs {
    /// Simulated hours.
    #[arg(long, default_value_t = 1.0)]
    pub hours: f64,
    /// Seed of the random references and faults.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Mean time between faults, s.
    #[arg(long, default_value_t = 10.0)]
    pub fault_every: f64,
    #[command(flatten)]
    pub run: RunArgs,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Scenario name (`mca scenarios` lists them), or csv:PATH.
    #[arg(long, default_value = "multi-event")]
    pub scenario: String,
    /// Amplitude, m/s^2.
    #[arg(long)]
    pub amplitude: Option<f64>,
    /// Frequency, Hz.
    #[arg(long)]
    pub frequency: Option<f64>,
    /// Duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
    #[command(flatten)]
    pub ctl: ControllerArgs,
    /// Faults to inject: comma-separated `nan@T`, `spike@T:VALUE`, `stall@T:DURATION`,
    /// `solver-slow@T:DURATION`, `state-jump@T:VALUE` (T and DURATION in s, VALUE in m/s^2 or m).
    #[arg(long)]
    pub faults: Option<String>,
    /// What the commands move: the 12-state model, or the hexapod's emulator (legs as servos,
    /// `[hexapod]` and `[emulator]`).
    #[arg(long, value_enum, default_value_t = Plant::Model)]
    pub plant: Plant,
    /// A TOML configuration file (default: the built-in values, those of config/paper.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also write an MCAP recording of the run here (Foxglove, PlotJuggler: docs/recordings.md),
    /// made of its trace and events when it ends.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
}

/// The controller and its solver's settings (`mca run`, `mca serve`, ...).
#[derive(Args, Debug)]
pub struct ControllerArgs {
    /// The controller.
    #[arg(long, value_enum, default_value_t = ControllerKind::Nmpc)]
    pub controller: ControllerKind,
    /// NMPC solver mode (default: the config's `nmpc.mode`).
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// NMPC warm start.
    #[arg(long, value_enum, default_value_t = WarmStart::Shift)]
    pub strategy: WarmStart,
    /// The NMPC's inner QP solver (default: the config's `nmpc.qp`).
    #[arg(long, value_enum)]
    pub qp: Option<QpSolverKind>,
    /// Time budget of one NMPC solve, ms (default: the config's `nmpc.time_budget_ms`).
    #[arg(long)]
    pub time_budget_ms: Option<f64>,
    /// The explicit table for the hybrid controller (default: built and cached in .mca-cache/).
    #[arg(long)]
    pub table: Option<PathBuf>,
    /// Time each step's phases (linearise, QP, line search, and the supervisor's share of the
    /// step) and print their spread after the run.
    #[arg(long)]
    pub phase_times: bool,
}

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// A TOML configuration file (default: the built-in values, those of config/paper.toml);
    /// `[serve]`, `[input]`, `[output]` set the loop and its sockets.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Listen for the vehicle simulation here (default: the config's `input.listen`).
    #[arg(long)]
    pub listen: Option<String>,
    /// The motion computer's address (default: the config's `output.to`).
    #[arg(long)]
    pub to: Option<String>,
    /// The input's format (default: the config's `input.kind`).
    #[arg(long, value_enum)]
    pub input: Option<mca_rt::InputKind>,
    /// The output's format (default: the config's `output.kind`).
    #[arg(long, value_enum)]
    pub output: Option<mca_rt::OutputKind>,
    /// Serve the operator's console on this address (`IP:PORT`; `--ui` alone:
    /// 127.0.0.1:8080; default: the config's `ui.addr`, none). An address other than loopback
    /// needs `ui.token`.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8080")]
    pub ui: Option<String>,
    /// Stop after this long, s (default: the config's `serve.duration_s`; 0 for until SIGINT or
    /// SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    #[command(flatten)]
    pub ctl: ControllerArgs,
    /// Also write an MCAP recording of the run here (Foxglove, PlotJuggler: docs/recordings.md),
    /// made of its trace and events when it ends.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/serve")]
    pub out: PathBuf,
}

#[derive(Args, Debug)]
pub struct EmulatorArgs {
    /// The address to listen on (`IP:PORT`).
    #[arg(long, default_value = "127.0.0.1:7000")]
    pub listen: String,
    /// The protocol it speaks.
    #[arg(long, value_enum, default_value_t = mca_rt::machine::Protocol::Moog)]
    pub protocol: mca_rt::machine::Protocol,
    /// The one host it obeys: `IP:PORT` (serve's `output.bind`), or `IP` for the first port of
    /// that address to send a valid command; every other sender is refused and counted.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// A TOML configuration file: `[hexapod]`, `[emulator]`, `[motion_computer]`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Stop after this long, s (default: until SIGINT or SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Also write an MCAP recording of the run here (Foxglove, PlotJuggler: docs/recordings.md),
    /// made of its trace and events when it ends.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/emulator")]
    pub out: PathBuf,
}

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// Scenario name (`mca scenarios` lists them), `csv:PATH`, `drive:PATH`.
    pub scenario: String,
    /// Where to send (`IP:PORT`).
    #[arg(long, default_value = "127.0.0.1:4444")]
    pub to: String,
    /// The packet format.
    #[arg(long, value_enum, default_value_t = mca_rt::replay::ReplayProtocol::Generic)]
    pub protocol: mca_rt::replay::ReplayProtocol,
    /// Packets per second.
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Zeros sent first, s (time negative): lets the platform engage before the drive.
    #[arg(long, default_value_t = 0.0)]
    pub lead_in: f64,
    /// Amplitude, m/s^2.
    #[arg(long)]
    pub amplitude: Option<f64>,
    /// Frequency, Hz.
    #[arg(long)]
    pub frequency: Option<f64>,
    /// Duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// A TOML configuration file (the scenario's `[track]`, `[perception]`, `[drive]`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A file holding the shared key (hex) that `mca serve`'s `input.key_file` names: the
    /// generic packets are then sent authenticated (version 2)
    #[arg(long)]
    pub key_file: Option<String>,
}

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// A run's output folder (its trace.csv or executed.csv, events.csv).
    pub dir: PathBuf,
    /// A second run's folder, shown beside the first (two warm starts, 4-DoF against 6-DoF).
    pub dir2: Option<PathBuf>,
    /// The page's address (`IP:PORT`; port 0: any free one).
    #[arg(long, default_value = "127.0.0.1:8090")]
    pub addr: String,
    /// The configuration the runs were made with (its hexapod and perception model; default:
    /// the built-in values).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Serve for this long, s (default: until SIGINT or SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// A run's output folder (`mca run`, `mca serve`, `mca emulator`) or a comparison's
    /// (`mca compare`).
    pub dir: PathBuf,
    /// The report's file (default: DIR/report.html).
    #[arg(long)]
    pub out: Option<PathBuf>,
}
