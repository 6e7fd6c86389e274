//! `mca table build | info | safe | check`: the explicit MPC's look-up tables.

use std::io::IsTerminal;
use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};
use mca_explicit::{Condense, LinearMpc, Table};

use crate::args::TableAction;
use crate::common::{load_config, CliResult};

pub fn command(action: &TableAction) -> CliResult<()> {
    match action {
        TableAction::Build { config, out } => {
            let cfg = load_config(config.as_deref())?;
            let mpc = LinearMpc::of(&cfg.model(), &cfg.explicit);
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
        TableAction::Safe { config, samples } => {
            let cfg = load_config(config.as_deref())?;
            let cueing = cfg.cueing();
            let rule =
                mca_cueing::supervisor::SafetyRule::new(&cueing).map_err(|e| e.to_string())?;
            let sets = rule
                .viable_polytopes()
                .ok_or("the braking law has no polyhedral viable set for this configuration")?;
            let t = mca_explicit::safe::for_model(&cueing.model, &sets, cueing.guard.max_mps2);
            let names = ["surge", "pitch", "sway", "roll", "heave", "yaw"];
            println!(
                "the supervisor's safe table ({} chains, {}-step prediction, two moves):",
                sets.len(),
                mca_explicit::safe::HORIZON_STEPS
            );
            for ((n, full), pruned) in names.iter().zip(&sets).zip(&t.sets) {
                println!(
                    "  {n:<6} viable set: {} rows, {} after pruning",
                    full.rows.len(),
                    pruned.rows.len()
                );
            }
            let rows: usize = t.sets.iter().map(|s| s.rows.len()).sum();
            let table_bytes = t.table.to_bytes().len();
            for (i, b) in t.table.blocks.iter().enumerate() {
                println!(
                    "  block {i}: parameters {:?}, inputs {:?}: {} regions",
                    b.p_idx,
                    b.u_idx,
                    b.regions.len()
                );
            }
            println!(
                "  {} regions, {} bytes of table and {} of polytope rows, built in {:.1} ms",
                t.table.region_count(),
                table_bytes,
                rows * 4 * 8,
                t.table.meta.build_ms
            );
            let (_, qp) =
                mca_explicit::safe::problem_for_model(&cueing.model, &sets, cueing.guard.max_mps2);
            let r = mca_explicit::check::compare(&t.table, &qp, *samples, 1);
            println!(
                "  against Clarabel at {} parameters: {} inside a region, largest |u| difference {:.1e}",
                r.samples, r.feasible_inside, r.max_u_diff
            );
            let failures = r.failures();
            if failures.is_empty() {
                Ok(())
            } else {
                Err(failures.join("; ").into())
            }
        }
        TableAction::Check {
            file,
            samples,
            config,
            seed,
        } => {
            let cfg = load_config(config.as_deref())?;
            let mpc = LinearMpc::of(&cfg.model(), &cfg.explicit);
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
            let failures = r.failures();
            if failures.is_empty() {
                println!("passed");
                Ok(())
            } else {
                Err(format!(
                    "{} failed its check against the online QP: {}",
                    file.display(),
                    failures.join("; ")
                )
                .into())
            }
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
        // the channel a block cues, by the first state it reads (the tables' state layouts:
        // the paper's [omega, theta, v, s] per channel, then heave's [v, s] and yaw's [omega, psi])
        let name = match b.p_idx.first() {
            Some(0..=3) => "surge-pitch",
            Some(4..=7) => "sway-roll",
            Some(8..=9) if t.n_p == 16 => "heave",
            Some(10..=11) if t.n_p == 16 => "yaw",
            _ => "-",
        };
        println!(
            "  block {i} ({name}): parameters {:?}, inputs {:?}: {} regions, {} half-planes ({} references), {} laws, tree of {} nodes",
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
