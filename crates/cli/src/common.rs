//! What the commands share: the configuration, the progress bar, the controller and its table.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use mca_config::Config;
use mca_cueing::hybrid::HybridController;
use mca_cueing::nmpc::NmpcController;
use mca_cueing::{washout::ClassicalWashout, Controller};
use mca_explicit::{LinearMpc, Table};
use mca_implicit::NmpcSettings;

use crate::args::{ControllerArgs, ControllerKind};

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

pub fn make_controller(args: &ControllerArgs, cfg: &Config) -> CliResult<Box<dyn Controller>> {
    Ok(match args.controller {
        ControllerKind::Washout => Box::new(ClassicalWashout::new(&cfg.cueing())),
        ControllerKind::Nmpc | ControllerKind::Hybrid => {
            let mut settings = NmpcSettings::from_config(&cfg.nmpc);
            if let Some(m) = args.mode {
                settings.mode = m;
            }
            if let Some(q) = args.qp {
                settings.qp_solver = q;
            }
            if let Some(ms) = args.time_budget_ms {
                let max = mca_implicit::config::MAX_TIME_BUDGET_MS;
                if !(ms.is_finite() && (0.0..=max).contains(&ms)) {
                    return Err(format!(
                        "--time-budget-ms {}: must be a number of ms between 0 and {max}",
                        mca_model::config::num(ms)
                    )
                    .into());
                }
                settings.time_budget = (ms > 0.0).then(|| Duration::from_secs_f64(ms * 1e-3));
            }
            let strategy = args.strategy;
            if args.controller == ControllerKind::Hybrid {
                let table = table_for(cfg, args.table.as_deref())?;
                Box::new(HybridController::new(
                    &cfg.cueing(),
                    settings,
                    strategy,
                    table,
                )?)
            } else if strategy.uses_table() {
                return Err(format!(
                    "--strategy {} needs the explicit table: use --controller hybrid",
                    strategy.as_str()
                )
                .into());
            } else {
                Box::new(NmpcController::new(&cfg.cueing(), settings, strategy)?)
            }
        }
    })
}

/// The table of a configuration: the given file (checked against it), else the cached build in
/// `.mca-cache/`, else a fresh build (then cached).
pub fn table_for(cfg: &Config, file: Option<&Path>) -> CliResult<Table> {
    let mpc = LinearMpc::paper(&cfg.model(), &cfg.explicit);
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
