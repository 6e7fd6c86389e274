//! `mca compare`: every warm-start strategy on every scenario of a grid, one run after another
//! or `--jobs N` at once.

use std::fmt::Write as _;
use std::path::Path;

use mca_cueing::hybrid::HybridController;
use mca_cueing::nmpc::WarmStart;
use mca_explicit::Table;
use mca_implicit::{Mode, NmpcSettings, QpSolverKind};

use crate::args::{CompareArgs, GridArg};
use crate::common::{load_config, progress, table_for, CliResult};
use mca_scenarios::Scenario;
use mca_sim::check::{CheckStats, Checker, CHECK_STEP_TOLERANCE, CHECK_TOLERANCE};
use mca_sim::faults::Faults;
use mca_sim::metrics::{percentile, Summary};
use mca_sim::runner::Plant;
use mca_sim::Config;
use mca_sim::Trace;
use plotters::prelude::*;

pub fn command(a: &CompareArgs) -> CliResult<()> {
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(format!("--duration {d}: must be a positive number of seconds").into());
        }
    }
    let cfg = load_config(a.config.as_deref())?;
    let table = table_for(&cfg, a.table.as_deref())?;
    let mut settings = NmpcSettings::from_config(&cfg.nmpc);
    settings.mode = a.mode;
    let grid_name = match a.grid {
        GridArg::Paper => "paper",
        GridArg::Quick => "quick",
        GridArg::Track => "track",
    };
    let scenarios = grid(grid_name, a.duration)?;
    let kinds = a.qp.kinds();
    let total = scenarios.len() * WarmStart::ALL.len() * kinds.len();
    let pb = progress(total, "compare", "runs");
    // every case in the order of the table (QP solver, scenario, strategy)
    let mut cases = Vec::with_capacity(total);
    for (qi, &kind) in kinds.iter().enumerate() {
        for sc in &scenarios {
            for s in WarmStart::ALL {
                cases.push((qi, kind, sc, s));
            }
        }
    }
    let check_every = a.check.then_some(a.check_every as usize);
    let run = |&(qi, kind, sc, s): &(usize, QpSolverKind, &Scenario, WarmStart)| {
        if a.jobs == 1 {
            pb.set_message(format!(
                "{} / {} / {}",
                sc.label(),
                s.as_str(),
                kind.as_str()
            ));
        }
        let settings = NmpcSettings {
            qp_solver: kind,
            ..settings
        };
        let (r, trace) = run_one(&cfg, a.plant, settings, s, &table, sc, check_every)
            .map_err(|e| e.to_string())?;
        pb.inc(1);
        // the tracking figures show the first QP solver's runs
        let keep = qi == 0 && matches!(sc, Scenario::MultiEvent { .. } | Scenario::Track { .. });
        Ok::<_, String>((kind.as_str().to_owned(), r, keep.then_some((s, trace))))
    };
    let results: Vec<Result<_, String>> = if a.jobs == 1 {
        cases.iter().map(run).collect()
    } else {
        use rayon::prelude::*;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(a.jobs as usize)
            .build()
            .map_err(|e| format!("cannot start {} threads: {e}", a.jobs))?;
        pool.install(|| cases.par_iter().map(run).collect())
    };
    let mut rows = Vec::with_capacity(total);
    let mut multi: Vec<(WarmStart, mca_sim::Trace)> = Vec::new();
    let mut figure_name = String::new();
    for ((_, _, sc, _), res) in cases.iter().zip(results) {
        let (qp, r, trace) = res?;
        if let Some(t) = trace {
            figure_name = sc.label();
            multi.push(t);
        }
        rows.push((qp, r));
    }
    pb.finish_and_clear();
    std::fs::create_dir_all(&a.out)
        .map_err(|e| format!("cannot create output folder {}: {e}", a.out.display()))?;
    write_csv(&a.out.join("compare.csv"), &rows)?;
    let pooled = pool(&rows);
    let mut md = markdown(&pooled, grid_name, settings.mode, rows.len());
    if a.jobs > 1 {
        let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
        md += &format!(
            "\nStep times measured with {} runs in parallel on {cores} cores: each carries the \
             load of the others (the iterations, RMSE and every other figure are those of \
             `--jobs 1`).\n",
            a.jobs
        );
    }
    if a.plant == Plant::Emulator {
        md += &emulator_markdown(&pooled);
    }
    let mut outputs = String::new();
    if a.check {
        write_check_csv(&a.out.join("check.csv"), &rows)?;
        md += &check_markdown(&rows);
        outputs += &format!(", {}/check.csv", a.out.display());
    }
    std::fs::write(a.out.join("compare.md"), &md)?;
    iterations_svg(&a.out.join("iterations.svg"), &pooled)
        .map_err(|e| format!("cannot draw iterations.svg: {e}"))?;
    let mut figures = String::new();
    if !multi.is_empty() {
        for (ch, side) in [(0, "long"), (1, "lat")] {
            let name = format!("{figure_name}-{side}.svg");
            tracking_channel_svg(&a.out.join(&name), &figure_name, ch, &multi)
                .map_err(|e| format!("cannot draw {name}: {e}"))?;
            figures += &format!(", {name}");
        }
    }
    print!("{md}");
    println!(
        "wrote {0}/compare.csv, {0}/compare.md, {0}/iterations.svg{figures}{outputs}",
        a.out.display()
    );
    let failed: usize = rows
        .iter()
        .filter_map(|(_, r)| r.check)
        .map(|c| c.failed)
        .sum();
    if failed > 0 {
        return Err(format!(
            "{failed} steps failed the check against Clarabel (see {}/check.csv)",
            a.out.display()
        )
        .into());
    }
    Ok(())
}

/// One run's figures with what pooling needs.
pub struct RunResult {
    /// The summary of the run.
    pub summary: Summary,
    /// Per-step iterations, QP iterations, step times (us).
    pub iterations: Vec<f64>,
    /// QP iterations per step.
    pub qp_iterations: Vec<f64>,
    /// Step times, us.
    pub solve_us: Vec<f64>,
    /// The checks of its solutions against Clarabel, where asked for.
    pub check: Option<CheckStats>,
}

/// The scenarios of a grid, durations capped at `duration` where given.
pub fn grid(name: &str, duration: Option<f64>) -> Result<Vec<Scenario>, String> {
    let mut v = match name {
        "paper" => Scenario::paper_test_set(),
        "quick" => {
            let mut v = vec![Scenario::MultiEvent { duration_s: 20.0 }];
            for (a, f) in [(0.5, 0.1), (1.0, 0.2), (1.5, 0.4), (2.0, 0.8)] {
                v.push(Scenario::Sine {
                    amplitude: a,
                    frequency_hz: f,
                    duration_s: 10.0,
                });
            }
            v
        }
        "track" => vec![Scenario::Track {
            path: None,
            duration_s: None,
        }],
        other => return Err(format!("unknown grid `{other}` (paper, quick, track)")),
    };
    if let Some(d) = duration {
        for s in &mut v {
            match s {
                Scenario::Sine { duration_s, .. }
                | Scenario::Step { duration_s, .. }
                | Scenario::MultiEvent { duration_s } => *duration_s = duration_s.min(d),
                Scenario::Track { duration_s, .. } | Scenario::Drive { duration_s, .. } => {
                    *duration_s = Some(duration_s.map_or(d, |x| x.min(d)))
                }
                Scenario::Csv { duration_s, .. } => {
                    *duration_s = Some(duration_s.map_or(d, |x| x.min(d)))
                }
            }
        }
    }
    Ok(v)
}

/// Runs one strategy on one scenario; returns its result and trace.
pub fn run_one(
    cfg: &Config,
    plant: Plant,
    settings: NmpcSettings,
    strategy: WarmStart,
    table: &Table,
    scenario: &Scenario,
    check_every: Option<usize>,
) -> Result<(RunResult, Trace), Box<dyn std::error::Error>> {
    let reference = scenario.reference_for(&cfg.scenario())?;
    let mut c = HybridController::new(&cfg.cueing(), settings, strategy, table.clone())?;
    let label = scenario.label();
    let none = Faults::none();
    let mut checker = check_every.map(Checker::new);
    let (trace, summary) = mca_sim::runner::run_on(
        cfg,
        plant,
        &mut c,
        &label,
        &reference,
        &none,
        |k, row, c| {
            if let Some(ch) = checker.as_mut() {
                ch.after_step(k, row, c);
            }
        },
    )?;
    let check = checker.map(|c| c.stats);
    let col = |f: &dyn Fn(&mca_sim::Row) -> Option<f64>| trace.rows.iter().filter_map(f).collect();
    let result = RunResult {
        summary,
        iterations: col(&|r| r.report.iterations.map(f64::from)),
        qp_iterations: col(&|r| r.report.qp_iterations.map(f64::from)),
        solve_us: col(&|r| Some(r.solve_us)),
        check,
    };
    Ok((result, trace))
}

fn opt(v: Option<f64>) -> String {
    v.map(|v| format!("{v}")).unwrap_or_default()
}

/// `compare.csv`: one row per scenario x strategy x qp solver x mode.
pub fn write_csv(path: &Path, rows: &[(String, RunResult)]) -> std::io::Result<()> {
    let mut s = String::from(
        "scenario,strategy,qp,mode,steps,rmse_long,rmse_lat,corr_long,corr_lat,iterations_mean,iterations_std,iterations_p50,iterations_p99,iterations_max,qp_iterations_mean,qp_iterations_std,qp_iterations_max,solve_us_p50,solve_us_p99,solve_us_max,max_violation,max_commanded_violation,cap_hits,stalls,deadline_misses,budget_hits,explicit_misses,primary,best_iterate,table,previous_plan,brake,emulator_rmse_long,emulator_rmse_lat,emulator_corr_long,emulator_corr_lat,end_stop_hits\n",
    );
    for (qp, r) in rows {
        let m = &r.summary;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            m.scenario,
            m.strategy.map_or("", WarmStart::as_str),
            qp,
            m.mode.map_or("", Mode::as_str),
            m.steps,
            opt(m.rmse_long),
            opt(m.rmse_lat),
            opt(m.corr_long),
            opt(m.corr_lat),
            opt(m.iterations.mean),
            opt(m.iterations.std),
            opt(m.iterations.p50),
            opt(m.iterations.p99),
            opt(m.iterations.max),
            opt(m.qp_iterations.mean),
            opt(m.qp_iterations.std),
            opt(m.qp_iterations.max),
            opt(m.solve_us.p50),
            opt(m.solve_us.p99),
            opt(m.solve_us.max),
            m.max_violation,
            m.max_commanded_violation,
            m.cap_hits,
            m.stalls,
            m.deadline_misses,
            m.budget_hits,
            m.explicit_misses.map(|v| v.to_string()).unwrap_or_default(),
            m.fallbacks.primary,
            m.fallbacks.best_iterate,
            m.fallbacks.table,
            m.fallbacks.previous_plan,
            m.fallbacks.brake,
            opt(m.emulator.as_ref().and_then(|e| e.rmse_long)),
            opt(m.emulator.as_ref().and_then(|e| e.rmse_lat)),
            opt(m.emulator.as_ref().and_then(|e| e.corr_long)),
            opt(m.emulator.as_ref().and_then(|e| e.corr_lat)),
            m.emulator
                .as_ref()
                .map(|e| e.end_stop_hits.to_string())
                .unwrap_or_default(),
        );
    }
    std::fs::write(path, s)
}

/// `check.csv`: the checks against Clarabel, one row per run.
pub fn write_check_csv(path: &Path, rows: &[(String, RunResult)]) -> std::io::Result<()> {
    let mut s = String::from(
        "scenario,strategy,qp,steps,checked,unchecked,failed,equal_points,oracle_failures,max_suboptimality,max_first_input_step,max_input_step,max_state_step,worst_step,iterations_max,cap_hits,stalls\n",
    );
    for (qp, r) in rows {
        let (m, c) = (&r.summary, r.check.unwrap_or_default());
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{:e},{:e},{:e},{:e},{},{},{},{}",
            m.scenario,
            m.strategy.map_or("", WarmStart::as_str),
            qp,
            m.steps,
            c.checked,
            c.unchecked,
            c.failed,
            c.equal_points,
            c.oracle_failures,
            c.max_suboptimality,
            c.max_first_input_step,
            c.max_input_step,
            c.max_state_step,
            c.worst_step.map(|k| k.to_string()).unwrap_or_default(),
            opt(m.iterations.max),
            m.cap_hits,
            m.stalls,
        );
    }
    std::fs::write(path, s)
}

/// The checks pooled per qp solver and strategy, for compare.md.
pub fn check_markdown(rows: &[(String, RunResult)]) -> String {
    let mut s = format!(
        "Converged solutions checked against Clarabel (the QP at the returned point, solved independently; a check fails where its optimum lies more than {CHECK_TOLERANCE:e} of the objective below the point, unless Clarabel's step is within {CHECK_STEP_TOLERANCE:e} in every entry: one point, counted as `equal points`). Clarabel's step is given too: the objective is nearly flat along some directions, so the step can be 1e-3 where the objectives agree to 1e-8.\n\n"
    );
    s.push_str("| qp | strategy | steps checked | not converged | failed | equal points | largest suboptimality | largest step: first input / any input / any state | SQP iterations max |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|\n");
    let mut keys: Vec<(&str, WarmStart)> = Vec::new();
    for (q, r) in rows {
        if let Some(st) = r.summary.strategy {
            if !keys.contains(&(q.as_str(), st)) {
                keys.push((q.as_str(), st));
            }
        }
    }
    for (q, st) in keys {
        let runs = rows
            .iter()
            .filter(|(rq, r)| rq == q && r.summary.strategy == Some(st));
        let mut c = CheckStats::default();
        let mut it_max = 0.0f64;
        for (_, r) in runs {
            let rc = r.check.unwrap_or_default();
            c.checked += rc.checked;
            c.unchecked += rc.unchecked;
            c.failed += rc.failed;
            c.equal_points += rc.equal_points;
            c.max_suboptimality = c.max_suboptimality.max(rc.max_suboptimality);
            c.max_first_input_step = c.max_first_input_step.max(rc.max_first_input_step);
            c.max_input_step = c.max_input_step.max(rc.max_input_step);
            c.max_state_step = c.max_state_step.max(rc.max_state_step);
            it_max = it_max.max(r.summary.iterations.max.unwrap_or(0.0));
        }
        let _ = writeln!(
            s,
            "| {q} | {} | {} | {} | {} | {} | {:.1e} | {:.1e} / {:.1e} / {:.1e} | {it_max:.0} |",
            st.as_str(),
            c.checked,
            c.unchecked,
            c.failed,
            c.equal_points,
            c.max_suboptimality,
            c.max_first_input_step,
            c.max_input_step,
            c.max_state_step,
        );
    }
    s.push('\n');
    s
}

/// Pooled figures of one strategy over the grid.
pub struct Pooled {
    /// Strategy.
    pub strategy: WarmStart,
    /// Inner QP solver.
    pub qp_solver: String,
    /// Mean and std of the SQP iterations per step.
    pub it: (f64, f64),
    /// Median and 99th percentile of the SQP iterations per step.
    pub it_pct: (f64, f64),
    /// Mean and std of the QP iterations per step.
    pub qp: (f64, f64),
    /// Mean RMSE over the runs, long and lat.
    pub rmse: (f64, f64),
    /// Median and p99 step time, us.
    pub time: (f64, f64),
    /// Steps that hit the iteration cap.
    pub cap_hits: usize,
    /// Steps whose solve stalled.
    pub stalls: usize,
    /// Table misses.
    pub misses: usize,
    /// On the emulator plant: the mean RMSE against the achieved force, long and lat, and the
    /// end-stop hits.
    pub emulator: Option<((f64, f64), u64)>,
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Pools the runs of each qp solver and strategy (qp solvers in their first-seen order).
pub fn pool(rows: &[(String, RunResult)]) -> Vec<Pooled> {
    let mut qps: Vec<&str> = Vec::new();
    for (q, _) in rows {
        if !qps.contains(&q.as_str()) {
            qps.push(q);
        }
    }
    let mut out = Vec::new();
    for (q, s) in qps
        .iter()
        .flat_map(|q| WarmStart::ALL.iter().map(move |s| (*q, *s)))
    {
        let runs: Vec<&RunResult> = rows
            .iter()
            .filter(|r| r.0 == q)
            .map(|r| &r.1)
            .filter(|r| r.summary.strategy == Some(s))
            .collect();
        if runs.is_empty() {
            continue;
        }
        let cat = |f: &dyn Fn(&RunResult) -> &Vec<f64>| -> Vec<f64> {
            runs.iter().flat_map(|r| f(r).iter().copied()).collect()
        };
        let it = cat(&|r| &r.iterations);
        let qp = cat(&|r| &r.qp_iterations);
        let t = cat(&|r| &r.solve_us);
        let n = runs.len() as f64;
        out.push(Pooled {
            strategy: s,
            qp_solver: q.to_owned(),
            it: mean_std(&it),
            it_pct: (
                percentile(&it, 50.0).unwrap_or(0.0),
                percentile(&it, 99.0).unwrap_or(0.0),
            ),
            qp: mean_std(&qp),
            rmse: (
                runs.iter().filter_map(|r| r.summary.rmse_long).sum::<f64>() / n,
                runs.iter().filter_map(|r| r.summary.rmse_lat).sum::<f64>() / n,
            ),
            time: (
                percentile(&t, 50.0).unwrap_or(0.0),
                percentile(&t, 99.0).unwrap_or(0.0),
            ),
            cap_hits: runs.iter().map(|r| r.summary.cap_hits).sum(),
            stalls: runs.iter().map(|r| r.summary.stalls).sum(),
            misses: runs.iter().filter_map(|r| r.summary.explicit_misses).sum(),
            emulator: runs
                .iter()
                .map(|r| r.summary.emulator.as_ref())
                .collect::<Option<Vec<_>>>()
                .map(|es| {
                    (
                        (
                            es.iter().filter_map(|e| e.rmse_long).sum::<f64>() / n,
                            es.iter().filter_map(|e| e.rmse_lat).sum::<f64>() / n,
                        ),
                        es.iter().map(|e| e.end_stop_hits).sum(),
                    )
                }),
        });
    }
    out
}

/// The change of `v` against `base` in percent; `-` where `base` is too close to zero for a
/// ratio to mean anything (a change of +3e18% against a `cold` figure of 1e-19).
fn pct(v: f64, base: f64) -> String {
    if base.is_nan() || base.abs() < 1e-12 {
        "-".into()
    } else {
        format!("{:+.1}%", 100.0 * (v - base) / base)
    }
}

/// `compare.md`: the paper's comparison as a table per qp solver.
pub fn markdown(pooled: &[Pooled], grid: &str, mode: Mode, runs: usize) -> String {
    let mut s = String::new();
    let mut qps: Vec<&str> = Vec::new();
    for p in pooled {
        if !qps.contains(&p.qp_solver.as_str()) {
            qps.push(&p.qp_solver);
        }
    }
    // the runs are split evenly between the qp solvers
    let per_solver = runs / qps.len().max(1);
    for q in qps {
        let part: Vec<&Pooled> = pooled.iter().filter(|p| p.qp_solver == q).collect();
        markdown_one(&mut s, &part, grid, mode, q, per_solver);
    }
    s
}

fn markdown_one(s: &mut String, pooled: &[&Pooled], grid: &str, mode: Mode, qp: &str, runs: usize) {
    let _ = writeln!(
        s,
        "Grid `{grid}`, mode `{}`, QP `{qp}`, {runs} runs in all. Iterations are per control step, pooled over every step of every scenario (QP iterations: interior-point iterations, or active-set iterations plus those of any QP the IPM solved instead); RMSE is the mean over the scenarios; the change is against `cold`.\n",
        mode.as_str()
    );
    s.push_str("| strategy | SQP iterations mean (std) | p50 / p99 | change | QP iterations mean (std) | change | RMSE long / lat (m/s^2) | change long / lat | step time p50 / p99 (ms) | cap hits | stalls | table misses |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let base = pooled.iter().find(|p| p.strategy == WarmStart::Cold);
    for p in pooled.iter() {
        let (bi, bq, bl, ba) = base.map_or((0.0, 0.0, 0.0, 0.0), |b| {
            (b.it.0, b.qp.0, b.rmse.0, b.rmse.1)
        });
        let _ = writeln!(
            s,
            "| {} | {:.2} ({:.2}) | {:.0} / {:.0} | {} | {:.1} ({:.1}) | {} | {:.4} / {:.4} | {} / {} | {:.2} / {:.2} | {} | {} | {} |",
            p.strategy.as_str(),
            p.it.0,
            p.it.1,
            p.it_pct.0,
            p.it_pct.1,
            pct(p.it.0, bi),
            p.qp.0,
            p.qp.1,
            pct(p.qp.0, bq),
            p.rmse.0,
            p.rmse.1,
            pct(p.rmse.0, bl),
            pct(p.rmse.1, ba),
            p.time.0 / 1e3,
            p.time.1 / 1e3,
            p.cap_hits,
            p.stalls,
            p.misses
        );
    }
    s.push('\n');
}

/// On the emulator plant: each strategy's RMSE on the model beside its RMSE against the force
/// achieved at the head, and the end-stop hits.
pub fn emulator_markdown(pooled: &[Pooled]) -> String {
    let mut s = String::from(
        "On the emulator plant (the hexapod's legs as servos, `[emulator]`): RMSE on the model's `y(x)` beside the RMSE against the specific force achieved at the head (full 3-D), and the legs' end-stop hits.\n\n| qp | strategy | RMSE model long / lat | RMSE emulator long / lat | end-stop hits |\n|---|---|---|---|---|\n",
    );
    for p in pooled {
        if let Some(((el, ea), hits)) = p.emulator {
            let _ = writeln!(
                s,
                "| {} | {} | {:.4} / {:.4} | {el:.4} / {ea:.4} | {hits} |",
                p.qp_solver,
                p.strategy.as_str(),
                p.rmse.0,
                p.rmse.1
            );
        }
    }
    s.push('\n');
    s
}

fn short_qp(q: &str) -> &str {
    if q == "active-set" {
        "as"
    } else {
        q
    }
}

type PlotResult = Result<(), Box<dyn std::error::Error>>;

/// `iterations.svg`: mean iterations per strategy with standard-deviation bars.
pub fn iterations_svg(path: &Path, pooled: &[Pooled]) -> PlotResult {
    let n = pooled.len();
    // horizontal bars: each strategy's (and QP solver's) name on its own line of the axis
    let height = (120 + 34 * n as u32).max(360);
    let root = SVGBackend::new(path, (1100, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, 2));
    let several = pooled.iter().any(|p| p.qp_solver != pooled[0].qp_solver);
    let names: Vec<String> = pooled
        .iter()
        .map(|p| {
            if several {
                format!("{} ({})", p.strategy.as_str(), short_qp(&p.qp_solver))
            } else {
                p.strategy.as_str().to_owned()
            }
        })
        .collect();
    let longest = names.iter().map(|s| s.len()).max().unwrap_or(1) as u32;
    for (area, (title, get)) in areas.iter().zip([
        (
            "SQP iterations per step",
            &(|p: &Pooled| p.it) as &dyn Fn(&Pooled) -> (f64, f64),
        ),
        ("QP iterations per step", &|p: &Pooled| p.qp),
    ]) {
        let top = pooled
            .iter()
            .map(|p| get(p).0 + get(p).1)
            .fold(1.0, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(16 + 7 * longest)
            // `a..b` of integers has the segments a..=b: n rows are 0..n-1
            .build_cartesian_2d(0.0..top, (0..n.saturating_sub(1)).into_segmented())?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(n)
            .y_label_formatter(&|y| match y {
                // the first bar at the top
                SegmentValue::CenterOf(i) => names
                    .get(n.saturating_sub(1 + *i))
                    .cloned()
                    .unwrap_or_default(),
                _ => String::new(),
            })
            .x_desc("iterations per step (bar: mean, line: +- one std)")
            .draw()?;
        for (i, p) in pooled.iter().enumerate() {
            let (m, sd) = get(p);
            let row = n - 1 - i;
            let bar = Rectangle::new(
                [
                    (0.0, SegmentValue::Exact(row)),
                    (m, SegmentValue::Exact(row + 1)),
                ],
                BLUE.mix(0.6).filled(),
            );
            // a white frame between neighbouring bars
            let frame = Rectangle::new(
                [
                    (0.0, SegmentValue::Exact(row)),
                    (m, SegmentValue::Exact(row + 1)),
                ],
                WHITE.stroke_width(6),
            );
            chart.draw_series([bar, frame])?;
            chart.draw_series(std::iter::once(PathElement::new(
                vec![
                    ((m - sd).max(0.0), SegmentValue::CenterOf(row)),
                    (m + sd, SegmentValue::CenterOf(row)),
                ],
                BLACK.stroke_width(2),
            )))?;
        }
    }
    root.present()?;
    Ok(())
}

/// `<scenario>-long.svg` / `-lat.svg`: reference and the specific force of each strategy.
pub fn tracking_channel_svg(
    path: &Path,
    scenario: &str,
    channel: usize,
    traces: &[(WarmStart, Trace)],
) -> PlotResult {
    let root = SVGBackend::new(path, (1000, 450)).into_drawing_area();
    root.fill(&WHITE)?;
    let Some((_, first)) = traces.first() else {
        return Ok(());
    };
    let t_end = first.rows.last().map_or(1.0, |r| r.t);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, tr) in traces {
        for r in &tr.rows {
            for v in [r.f[channel], r.f_ref[channel]] {
                if v.is_finite() {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
    }
    let (lo, hi) = crate::plot::value_range(lo, hi, 0.1, 1e-3);
    let t_end = t_end.clamp(1e-3, crate::plot::CLIP);
    let name = if channel == 0 {
        "longitudinal"
    } else {
        "lateral"
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{scenario}: {name} specific force"),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(if channel == 0 {
            "f_long (m/s^2)"
        } else {
            "f_lat (m/s^2)"
        })
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            crate::plot::drawable(first.rows.iter().map(|r| (r.t, r.f_ref[channel]))),
            BLACK.stroke_width(2),
        ))?
        .label("reference")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2)));
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN];
    for (i, (s, tr)) in traces.iter().enumerate() {
        let c = colors[i % colors.len()];
        chart
            .draw_series(LineSeries::new(
                crate::plot::drawable(tr.rows.iter().map(|r| (r.t, r.f[channel]))),
                c.stroke_width(1),
            ))?
            .label(s.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::pct;

    #[test]
    fn change_against_a_near_zero_base_is_not_a_number() {
        assert_eq!(pct(1.5, 1.0), "+50.0%");
        assert_eq!(pct(0.5, 1.0), "-50.0%");
        assert_eq!(pct(1.0, 3e-19), "-");
        assert_eq!(pct(1.0, 0.0), "-");
        assert_eq!(pct(1.0, f64::NAN), "-");
    }
}
