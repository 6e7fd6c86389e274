//! `mca golden`: the golden traces written, or this build compared with them.

use std::path::Path;

use mca_config::Config;
use mca_cueing::ControllerKind;
use mca_sim::golden;

use crate::common::{table_for, CliResult};

pub fn command(dir: &Path, check: bool) -> CliResult<()> {
    if !check {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let mut failed = 0;
    for case in golden::cases() {
        let table = if case.spec.kind == ControllerKind::Hybrid {
            Some(table_for(&Config::default(), None)?)
        } else {
            None
        };
        let trace = golden::run(&case, table)?;
        let path = dir.join(format!("{}.csv", case.name));
        if check {
            let text =
                std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let c =
                golden::compare(&trace, &text).map_err(|e| format!("{}: {e}", path.display()))?;
            match c.verdict() {
                Ok(()) => println!(
                    "{:<32} same: {} steps, worst {:.3} of its tolerance",
                    case.name, c.steps, c.worst.0
                ),
                Err(e) => {
                    failed += 1;
                    println!("{:<32} differs: {e}", case.name);
                }
            }
        } else {
            let f = std::fs::File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            golden::write(&trace, std::io::BufWriter::new(f))?;
            println!(
                "{:<32} {} steps -> {}",
                case.name,
                trace.rows.len(),
                path.display()
            );
        }
    }
    if failed > 0 {
        return Err(format!("{failed} golden traces differ").into());
    }
    Ok(())
}
