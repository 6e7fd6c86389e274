//! What the commands share: the configuration, the progress bar, the controller and its table.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use mca_config::Config;
use mca_cueing::{Controller, ControllerSpec, SpecError};
use mca_explicit::{LinearMpc, Table};

use crate::args::ControllerArgs;

/// A command's result: any error, printed as `error: ...` with exit status 1.
pub type CliResult<T> = Result<T, Box<dyn std::error::Error>>;

pub fn load_config(path: Option<&Path>) -> CliResult<Config> {
    let cfg = match path {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    for w in cfg.supervisor.warnings() {
        eprintln!("warning: {w}");
    }
    Ok(cfg)
}

pub fn progress(n: usize, what: &str, unit: &str) -> ProgressBar {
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

/// The controller the arguments name, by the one factory ([`ControllerSpec::build`]).
pub fn make_controller(
    args: &ControllerArgs,
    cfg: &Config,
) -> CliResult<Box<dyn Controller + Send>> {
    let spec = ControllerSpec {
        kind: args.controller,
        mode: args.mode,
        qp: args.qp,
        strategy: args.strategy,
        time_budget_ms: args.time_budget_ms,
        time_phases: args.phase_times,
    };
    let table = if spec.needs_table() {
        Some(table_for(cfg, args.table.as_deref())?)
    } else {
        None
    };
    Ok(spec.build(&cfg.cueing(), table).map_err(|e| match e {
        // the command line's names for what the factory names
        SpecError::TimeBudget(ms) => format!(
            "--time-budget-ms {}: must be a number of ms between 0 and {}",
            mca_model::config::num(ms),
            mca_implicit::config::MAX_TIME_BUDGET_MS
        ),
        SpecError::NeedsTable(s) => format!(
            "--strategy {} needs the explicit table: use --controller hybrid",
            s.as_str()
        ),
        other => other.to_string(),
    })?)
}

/// The table of a configuration: the given file (checked against it), else the cached build in
/// `.mca-cache/`, else a fresh build (then cached).
pub fn table_for(cfg: &Config, file: Option<&Path>) -> CliResult<Table> {
    let mpc = LinearMpc::of(&cfg.model(), &cfg.explicit);
    if let Some(f) = file {
        return Ok(Table::load(f, &mpc)?);
    }
    let key = mpc.key();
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

/// Writes the MCAP recording of the run in `dir` to `file`, where one is asked for.
pub fn write_recording(
    file: Option<&std::path::Path>,
    dir: &std::path::Path,
    cfg: &mca_config::Config,
) -> CliResult<()> {
    let Some(file) = file else {
        return Ok(());
    };
    let hex = mca_hexapod::Hexapod::new(&cfg.hexapod)?;
    let setup = mca_rt::record::RecordSetup {
        hexapod: &hex,
        perception: &cfg.perception,
        ts: cfg.platform.ts_s,
    };
    let r = mca_rt::record::record(dir, file, &setup)?;
    println!(
        "recorded {} ({} rows, {} messages, {})",
        file.display(),
        r.rows,
        r.messages,
        mca_model::config::bytes(r.bytes as f64)
    );
    Ok(())
}

/// Writes the effective configuration a run was made with to `dir/config.toml` (what `mca
/// report` shows, and what makes a result found later traceable to its settings).
pub fn write_config(dir: &std::path::Path, cfg: &mca_config::Config) -> CliResult<()> {
    let path = dir.join("config.toml");
    let text = format!(
        "# the effective configuration of this run (mca {}, {})\n{}",
        env!("CARGO_PKG_VERSION"),
        utc_now(),
        cfg.to_toml()
    );
    std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()).into())
}

/// The current time in UTC, `YYYY-MM-DD HH:MM:SS UTC`.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // the proleptic Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Where an output came from: what made it, of what, when and where. Carried by every
/// `summary.json`, `compare.md` and, beside the trace, `provenance.json`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Provenance {
    /// The project's version.
    pub version: &'static str,
    /// The commit the binary was built from (`null` outside a git checkout).
    pub commit: Option<&'static str>,
    /// SHA-256 of the effective configuration (`config.toml` beside the output, without its
    /// first comment line).
    pub config_sha256: String,
    /// The configuration file given (`null`: the built-in values, or a merged comparison's
    /// parts, each of which ran the same configuration: its hash).
    pub config_file: Option<String>,
    /// When, UTC.
    pub date: String,
    /// The machine: its host name, CPU and cores, and the operating system.
    pub machine: String,
    /// The command line.
    pub command: Vec<String>,
}

impl Provenance {
    /// The provenance of an output made now with `cfg` (from `file`, where one was given).
    pub fn of(cfg: &mca_config::Config, file: Option<&std::path::Path>) -> Self {
        Self::of_toml(&cfg.to_toml(), file)
    }

    /// The same of a configuration as TOML (`Config::to_toml`).
    pub fn of_toml(toml: &str, file: Option<&std::path::Path>) -> Self {
        use sha2::Digest as _;
        let hash = sha2::Sha256::digest(toml.as_bytes());
        let commit = env!("MCA_COMMIT");
        Self {
            version: env!("CARGO_PKG_VERSION"),
            commit: (!commit.is_empty()).then_some(commit),
            config_sha256: hash.iter().map(|b| format!("{b:02x}")).collect(),
            config_file: file.map(|f| f.display().to_string()),
            date: utc_now(),
            machine: machine(),
            command: std::env::args().collect(),
        }
    }

    /// The provenance as the lines of a Markdown section.
    pub fn markdown(&self) -> String {
        format!(
            "\n## Provenance\n\n- mca {}{}\n- configuration: {} (sha256 {})\n- date: {}\n- machine: {}\n- command: `{}`\n",
            self.version,
            self.commit.map_or(String::new(), |c| format!(", commit {c}")),
            self.config_file.as_deref().unwrap_or("the built-in values"),
            self.config_sha256,
            self.date,
            self.machine,
            self.command.join(" ")
        )
    }

    /// Writes `provenance.json` into `dir` and adds it to `dir/summary.json` where there is one.
    pub fn stamp(&self, dir: &std::path::Path) -> CliResult<()> {
        let json = serde_json::to_value(self)?;
        std::fs::write(
            dir.join("provenance.json"),
            serde_json::to_string_pretty(&json)? + "\n",
        )?;
        let summary = dir.join("summary.json");
        if let Ok(text) = std::fs::read_to_string(&summary) {
            if let Ok(serde_json::Value::Object(mut m)) = serde_json::from_str(&text) {
                m.insert("provenance".into(), json);
                std::fs::write(&summary, serde_json::to_string_pretty(&m)? + "\n")?;
            }
        }
        Ok(())
    }
}

/// The host name, the CPU's model and cores, and the operating system, as one line.
fn machine() -> String {
    let host = std::fs::read_to_string("/etc/hostname")
        .map(|h| h.trim().to_owned())
        .unwrap_or_else(|_| "unknown host".into());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_owned())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_owned());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{host}: {cpu}, {cores} cores, {}", std::env::consts::OS)
}

/// The supervisor's safe table of a configuration (`supervisor.safe_table`): built once per
/// configuration ([`mca_explicit::safe::for_model`] on the rule's polytopes, over the guard's
/// plausible references) and cached in `.mca-cache/` and in this process. A cached file that is
/// not this configuration's is refused when the supervisor installs it (its polytopes must be
/// the rule's own; the table's law only proposes, the projection into them decides). Installed
/// as the supervisor's builder in `main`.
pub fn safe_table(
    cfg: &mca_cueing::config::CueingConfig,
    rule: &mca_cueing::supervisor::SafetyRule,
) -> Option<mca_table::SafeTable> {
    use std::collections::HashMap;
    use std::sync::Mutex;
    static CACHE: Mutex<Option<HashMap<String, mca_table::SafeTable>>> = Mutex::new(None);
    let key = format!(
        "{:?}{:?}{:?}{}",
        cfg.model,
        cfg.supervisor,
        cfg.guard.max_mps2,
        mca_table::FORMAT_VERSION
    );
    let mut cache = CACHE.lock().ok()?;
    let map = cache.get_or_insert_with(HashMap::new);
    if let Some(t) = map.get(&key) {
        return Some(t.clone());
    }
    let dir = PathBuf::from(".mca-cache");
    let path = dir.join(format!(
        "safe-{:016x}.bin",
        mca_model::checksum::fnv1a(key.as_bytes())
    ));
    let t = match std::fs::read(&path)
        .ok()
        .and_then(|b| mca_table::SafeTable::from_bytes(&b, &path.display().to_string()).ok())
        .filter(|t| rule.owns(t).is_ok())
    {
        Some(t) => t,
        None => {
            let sets = rule.viable_polytopes()?;
            let t = mca_explicit::safe::for_model(&cfg.model, &sets, cfg.guard.max_mps2);
            if std::fs::create_dir_all(&dir).is_ok() {
                // a cache that cannot be written is only slower next time
                let _ = std::fs::write(&path, t.to_bytes());
            }
            t
        }
    };
    map.insert(key, t.clone());
    Some(t)
}
