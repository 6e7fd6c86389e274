//! `mca compare`: every warm-start strategy on every scenario of a grid, one run after another,
//! `--jobs N` at once, or `--shard K/N` a deterministic part of the grid at a time (on as many
//! machines as there are parts), joined by `mca compare merge` into the tables and figures of one
//! run.
//!
//! Both ways end in [`write_outputs`]: a whole run hands it its runs, a merge the runs it read
//! back from the parts, so the merged `compare.csv` is the whole run's (but for the step times,
//! which each part measured on its own machine).
//!
//! A part is a JSON Lines file, `part-K-of-N.jsonl`: the first line its [`PartHeader`] (the
//! grid, with the configuration's TOML text and the table's fingerprint, so that parts of other
//! grids are refused), then one [`CaseRun`] per line. An error while reading names the file, the
//! line and the field.

use std::fmt::Write as _;
use std::io::{BufRead, Write as _};
use std::path::{Path, PathBuf};

use mca_cueing::hybrid::HybridController;
use mca_cueing::nmpc::WarmStart;
use mca_explicit::Table;
use mca_implicit::{Mode, NmpcSettings, QpSolverKind};
use serde::{Deserialize, Serialize};

use crate::args::{CompareAction, CompareArgs, GridArg, Shard};
use crate::common::{load_config, progress, table_for, CliResult};
use mca_config::Config;
use mca_scenarios::{Scenario, ScenarioParams};
use mca_sim::check::{CheckStats, Checker, CHECK_STEP_TOLERANCE, CHECK_TOLERANCE};
use mca_sim::faults::Faults;
use mca_sim::metrics::{percentile, Summary};
use mca_sim::runner::Plant;
use mca_sim::Trace;
use plotters::prelude::*;

/// The `format` of a part's header.
const PART_FORMAT: &str = "mca-compare-part";
/// The version of the part's layout.
const PART_VERSION: u32 = 1;

/// What makes two runs parts of one grid: everything that changes a figure but the step times.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridSpec {
    /// `paper`, `quick` or `track`.
    pub grid: String,
    /// The NMPC's mode.
    pub mode: Mode,
    /// The QP solvers, in the table's order.
    pub qp: Vec<QpSolverKind>,
    /// `model` or `emulator`.
    pub plant: String,
    /// The cap on every scenario's duration, s.
    pub duration_s: Option<f64>,
    /// `--check-every`, where `--check` was given.
    pub check_every: Option<u64>,
    /// The configuration, as TOML text.
    pub config: String,
    /// FNV-1a of the explicit table's bytes, hex.
    pub table: String,
    /// The cases of the whole grid.
    pub cases: usize,
    /// The warm-start strategies compared, in the table's order.
    #[serde(default = "paper_strategies")]
    pub strategies: Vec<WarmStart>,
}

fn paper_strategies() -> Vec<WarmStart> {
    WarmStart::ALL.to_vec()
}

/// The first line of a part.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PartHeader {
    /// [`PART_FORMAT`].
    pub format: String,
    /// [`PART_VERSION`].
    pub version: u32,
    /// The version of `mca` that wrote it.
    pub mca: String,
    /// `[K, N]`.
    pub shard: [u64; 2],
    /// Its `--jobs`.
    pub jobs: u64,
    /// The cores of the machine it ran on.
    pub cores: usize,
    /// The grid it is part of.
    pub grid: GridSpec,
}

/// The reference and the achieved force of a run drawn in the tracking figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FigureTrace {
    /// Time, s.
    pub t: Vec<f64>,
    /// Specific force, `[long, lat]`, m/s^2.
    pub f: [Vec<f64>; 2],
    /// Reference, `[long, lat]`, m/s^2.
    pub f_ref: [Vec<f64>; 2],
}

impl FigureTrace {
    fn of(trace: &Trace) -> Self {
        let col = |g: &dyn Fn(&mca_sim::Row) -> f64| trace.rows.iter().map(g).collect();
        Self {
            t: col(&|r| r.t),
            f: [col(&|r| r.f[0]), col(&|r| r.f[1])],
            f_ref: [col(&|r| r.f_ref[0]), col(&|r| r.f_ref[1])],
        }
    }
}

/// One case of a grid: the QP solver (and its place in the list), the scenario, the strategy.
#[derive(Clone, Debug)]
pub struct Case {
    qi: usize,
    kind: QpSolverKind,
    scenario: Scenario,
    strategy: WarmStart,
}

/// A case's run, as a part holds it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CaseRun {
    /// The case's index in the grid's order.
    pub case: usize,
    /// The QP solver's name.
    pub qp: String,
    /// The figures.
    pub result: RunResult,
    /// The reference and force, for the runs the tracking figures draw.
    pub figure: Option<FigureTrace>,
}

/// The cases of a grid, in the table's order (QP solver, scenario, strategy).
pub fn cases(spec: &GridSpec) -> Result<Vec<Case>, String> {
    let scenarios = grid(&spec.grid, spec.duration_s)?;
    let mut v = Vec::with_capacity(spec.qp.len() * scenarios.len() * spec.strategies.len());
    for (qi, &kind) in spec.qp.iter().enumerate() {
        for sc in &scenarios {
            for &s in &spec.strategies {
                v.push(Case {
                    qi,
                    kind,
                    scenario: sc.clone(),
                    strategy: s,
                });
            }
        }
    }
    Ok(v)
}

/// Whether case `i` is in `shard`: round robin, so that each part gets its share of every
/// scenario and strategy (and of the slow ones).
pub fn in_shard(i: usize, shard: Shard) -> bool {
    i as u64 % shard.n == shard.k - 1
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(0, |n| n.get())
}

pub fn command(a: &CompareArgs) -> CliResult<()> {
    if let Some(CompareAction::Merge { parts, out }) = &a.action {
        return merge(parts, out);
    }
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
        GridArg::SixDof => "six-dof",
    };
    let mut spec = GridSpec {
        grid: grid_name.to_owned(),
        mode: a.mode,
        qp: a.qp.kinds().to_vec(),
        plant: a.plant.as_str().to_owned(),
        duration_s: a.duration,
        check_every: a.check.then_some(a.check_every),
        config: cfg.to_toml(),
        table: format!("{:016x}", mca_model::checksum::fnv1a(&table.to_bytes())),
        cases: 0,
        strategies: a.strategies.clone(),
    };
    let all = cases(&spec)?;
    spec.cases = all.len();
    let mine: Vec<usize> = (0..all.len())
        .filter(|&i| a.shard.is_none_or(|s| in_shard(i, s)))
        .collect();
    let pb = progress(mine.len(), "compare", "runs");
    let check_every = a.check.then_some(a.check_every as usize);
    let run = |&i: &usize| {
        let c = &all[i];
        if a.jobs == 1 {
            pb.set_message(format!(
                "{} / {} / {}",
                c.scenario.label(),
                c.strategy.as_str(),
                c.kind.as_str()
            ));
        }
        let settings = NmpcSettings {
            qp_solver: c.kind,
            ..settings
        };
        let (r, trace) = run_one(
            &cfg,
            a.plant,
            settings,
            c.strategy,
            &table,
            &c.scenario,
            check_every,
        )
        .map_err(|e| e.to_string())?;
        pb.inc(1);
        // the tracking figures show the first QP solver's runs
        let keep = c.qi == 0
            && matches!(
                c.scenario,
                Scenario::MultiEvent { .. } | Scenario::Track { .. }
            );
        Ok::<_, String>(CaseRun {
            case: i,
            qp: c.kind.as_str().to_owned(),
            result: r,
            figure: keep.then(|| FigureTrace::of(&trace)),
        })
    };
    let results: Vec<Result<CaseRun, String>> = if a.jobs == 1 {
        mine.iter().map(run).collect()
    } else {
        use rayon::prelude::*;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(a.jobs as usize)
            .build()
            .map_err(|e| format!("cannot start {} threads: {e}", a.jobs))?;
        pool.install(|| mine.par_iter().map(run).collect())
    };
    let runs = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    pb.finish_and_clear();
    std::fs::create_dir_all(&a.out)
        .map_err(|e| format!("cannot create output folder {}: {e}", a.out.display()))?;
    if let Some(shard) = a.shard {
        let header = PartHeader {
            format: PART_FORMAT.to_owned(),
            version: PART_VERSION,
            mca: env!("CARGO_PKG_VERSION").to_owned(),
            shard: [shard.k, shard.n],
            jobs: a.jobs,
            cores: cores(),
            grid: spec,
        };
        let path = a.out.join(format!("part-{}-of-{}.jsonl", shard.k, shard.n));
        write_part(&path, &header, &runs)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        println!(
            "wrote {} ({} of the grid's {} runs; join the parts with `mca compare merge`)",
            path.display(),
            runs.len(),
            header.grid.cases
        );
        return check_failures(&runs, &path.display().to_string());
    }
    let notes = Notes {
        jobs: a.jobs,
        parts: 0,
    };
    write_outputs(&spec, &runs, &notes, &a.out, a.config.as_deref())
}

/// How the runs were made, for the notes of compare.md.
struct Notes {
    /// The largest `--jobs` of any part.
    jobs: u64,
    /// The parts merged (0: one run).
    parts: usize,
}

/// An error where a check against Clarabel failed.
fn check_failures(runs: &[CaseRun], see: &str) -> CliResult<()> {
    let failed: usize = runs
        .iter()
        .filter_map(|r| r.result.check)
        .map(|c| c.failed)
        .sum();
    if failed > 0 {
        return Err(format!("{failed} steps failed the check against Clarabel (see {see})").into());
    }
    Ok(())
}

/// `compare.csv`, `compare.md`, `iterations.svg`, the tracking figures (and `check.csv`) of a
/// grid's runs, in the grid's order.
fn write_outputs(
    spec: &GridSpec,
    runs: &[CaseRun],
    notes: &Notes,
    out: &Path,
    config_file: Option<&Path>,
) -> CliResult<()> {
    std::fs::create_dir_all(out)
        .map_err(|e| format!("cannot create output folder {}: {e}", out.display()))?;
    let all = cases(spec)?;
    let rows: Vec<(String, RunResult)> = runs
        .iter()
        .map(|r| (r.qp.clone(), r.result.clone()))
        .collect();
    let mut multi: Vec<(WarmStart, &FigureTrace)> = Vec::new();
    let mut figure_name = String::new();
    for r in runs {
        if let Some(f) = &r.figure {
            figure_name = all[r.case].scenario.label();
            multi.push((all[r.case].strategy, f));
        }
    }
    write_csv(&out.join("compare.csv"), &rows)?;
    let pooled = pool(&rows);
    let mut md = markdown(&pooled, &spec.grid, spec.mode, rows.len());
    if notes.jobs > 1 {
        let on = if notes.parts > 0 {
            "in a part".to_owned()
        } else {
            format!("on {} cores", cores())
        };
        md += &format!(
            "\nStep times measured with up to {} runs in parallel {on}: each carries the \
             load of the others (the iterations, RMSE and every other figure are those of \
             `--jobs 1`).\n",
            notes.jobs
        );
    }
    if notes.parts > 0 {
        md += &format!(
            "\nMerged from {} parts (`mca compare --shard K/N`, `mca compare merge`): each \
             part's step times were measured on the machine that ran it.\n",
            notes.parts
        );
    }
    if spec.plant == Plant::Emulator.as_str() {
        md += &emulator_markdown(&pooled);
    }
    if pooled.iter().any(|p| p.six_dof.is_some()) {
        md += &six_dof_markdown(&pooled);
    }
    let mut outputs = String::new();
    if spec.check_every.is_some() {
        write_check_csv(&out.join("check.csv"), &rows)?;
        md += &check_markdown(&rows);
        outputs += &format!(", {}/check.csv", out.display());
    }
    let provenance = crate::common::Provenance::of_toml(&spec.config, config_file);
    md += &provenance.markdown();
    std::fs::write(out.join("compare.md"), &md)?;
    provenance.stamp(out)?;
    std::fs::write(
        out.join("config.toml"),
        format!(
            "# the effective configuration of this comparison (mca {}, {})\n{}",
            env!("CARGO_PKG_VERSION"),
            crate::common::utc_now(),
            spec.config
        ),
    )?;
    iterations_svg(&out.join("iterations.svg"), &pooled)
        .map_err(|e| format!("cannot draw iterations.svg: {e}"))?;
    let mut figures = String::new();
    if !multi.is_empty() {
        for (ch, side) in [(0, "long"), (1, "lat")] {
            let name = format!("{figure_name}-{side}.svg");
            tracking_channel_svg(&out.join(&name), &figure_name, ch, &multi)
                .map_err(|e| format!("cannot draw {name}: {e}"))?;
            figures += &format!(", {name}");
        }
    }
    print!("{md}");
    println!(
        "wrote {0}/compare.csv, {0}/compare.md, {0}/iterations.svg{figures}{outputs}",
        out.display()
    );
    check_failures(runs, &format!("{}/check.csv", out.display()))
}

/// Writes a part: its header, then a run per line.
fn write_part(path: &Path, header: &PartHeader, runs: &[CaseRun]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    serde_json::to_writer(&mut w, header)?;
    w.write_all(b"\n")?;
    for r in runs {
        serde_json::to_writer(&mut w, r)?;
        w.write_all(b"\n")?;
    }
    w.flush()
}

/// A line of a part as `T`; the error names the file, the line and the field.
fn parse_line<T: serde::de::DeserializeOwned>(
    file: &Path,
    n: usize,
    line: &str,
) -> Result<T, String> {
    let de = &mut serde_json::Deserializer::from_str(line);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let at = if path == "." {
            String::new()
        } else {
            format!(" field `{path}`:")
        };
        format!("{}: line {n}:{at} {}", file.display(), e.into_inner())
    })
}

/// Reads a part: its header and runs.
fn read_part(path: &Path) -> Result<(PartHeader, Vec<CaseRun>), String> {
    let f =
        std::fs::File::open(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = std::io::BufReader::new(f).lines();
    let mut next = |n: usize| -> Result<Option<String>, String> {
        lines
            .next()
            .transpose()
            .map_err(|e| format!("{}: line {n}: cannot read: {e}", path.display()))
    };
    let first = next(1)?.ok_or_else(|| {
        format!(
            "{}: empty (not a part of `mca compare --shard`)",
            path.display()
        )
    })?;
    // the format first, so that another file is named as such rather than by a missing field
    let format: serde_json::Value = serde_json::from_str(&first).map_err(|e| {
        format!(
            "{}: line 1: not a part of `mca compare --shard` ({e})",
            path.display()
        )
    })?;
    if format.get("format").and_then(|v| v.as_str()) != Some(PART_FORMAT) {
        return Err(format!(
            "{}: line 1: not a part of `mca compare --shard` (no `\"format\": \"{PART_FORMAT}\"`)",
            path.display()
        ));
    }
    let header: PartHeader = parse_line(path, 1, &first)?;
    if header.version != PART_VERSION {
        return Err(format!(
            "{}: line 1: version {} of the part layout; this mca reads version {PART_VERSION}",
            path.display(),
            header.version
        ));
    }
    let mut runs = Vec::new();
    let mut n = 1;
    while let Some(line) = next(n + 1)? {
        n += 1;
        if line.trim().is_empty() {
            continue;
        }
        runs.push(parse_line::<CaseRun>(path, n, &line)?);
    }
    Ok((header, runs))
}

/// The part files named: files as given, folders' `part-*.jsonl` in name order.
fn part_files(given: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut files = Vec::new();
    for p in given {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("cannot read folder {}: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("part-") && n.ends_with(".jsonl"))
                })
                .collect();
            if found.is_empty() {
                return Err(format!(
                    "{}: no part files (part-K-of-N.jsonl) in it",
                    p.display()
                ));
            }
            found.sort();
            files.extend(found);
        } else if p.exists() {
            files.push(p.clone());
        } else {
            return Err(format!("{}: no such file or folder", p.display()));
        }
    }
    Ok(files)
}

/// The first field in which two grids differ.
fn grid_difference(a: &GridSpec, b: &GridSpec) -> Option<&'static str> {
    if a.grid != b.grid {
        Some("grid")
    } else if a.mode != b.mode {
        Some("mode")
    } else if a.qp != b.qp {
        Some("qp")
    } else if a.plant != b.plant {
        Some("plant")
    } else if a.duration_s.map(f64::to_bits) != b.duration_s.map(f64::to_bits) {
        Some("duration")
    } else if a.check_every != b.check_every {
        Some("check")
    } else if a.config != b.config {
        Some("configuration")
    } else if a.table != b.table {
        Some("explicit table")
    } else if a.strategies != b.strategies {
        Some("strategies")
    } else if a.cases != b.cases {
        Some("number of cases")
    } else {
        None
    }
}

/// `mca compare merge`: every part of one grid, each once, into the outputs of one run.
pub fn merge(given: &[PathBuf], out: &Path) -> CliResult<()> {
    let files = part_files(given)?;
    let mut parts: Vec<(PathBuf, PartHeader, Vec<CaseRun>)> = Vec::new();
    for f in files {
        let (h, runs) = read_part(&f)?;
        if let Some((first, h0, _)) = parts.first() {
            if let Some(field) = grid_difference(&h0.grid, &h.grid) {
                return Err(format!(
                    "{} and {}: parts of different grids (their {field} differs); merge the parts \
                     of one `mca compare` only",
                    first.display(),
                    f.display()
                )
                .into());
            }
            if h.shard[1] != h0.shard[1] {
                return Err(format!(
                    "{} is part {} of {}, {} part {} of {}: every part must be of the same split",
                    first.display(),
                    h0.shard[0],
                    h0.shard[1],
                    f.display(),
                    h.shard[0],
                    h.shard[1]
                )
                .into());
            }
            if h.mca != h0.mca {
                return Err(format!(
                    "{} was written by mca {}, {} by mca {}: merge parts of one version",
                    first.display(),
                    h0.mca,
                    f.display(),
                    h.mca
                )
                .into());
            }
        }
        if let Some((other, _, _)) = parts.iter().find(|(_, o, _)| o.shard == h.shard) {
            return Err(format!(
                "{} and {} are both part {} of {}",
                other.display(),
                f.display(),
                h.shard[0],
                h.shard[1]
            )
            .into());
        }
        parts.push((f, h, runs));
    }
    let Some((_, h0, _)) = parts.first() else {
        return Err("no parts to merge".into());
    };
    let (spec, n) = (h0.grid.clone(), h0.shard[1]);
    let all = cases(&spec).map_err(|e| format!("{}: {e}", parts[0].0.display()))?;
    if all.len() != spec.cases {
        return Err(format!(
            "{}: the grid `{}` has {} cases here, {} where the part was written",
            parts[0].0.display(),
            spec.grid,
            all.len(),
            spec.cases
        )
        .into());
    }
    let missing: Vec<String> = (1..=n)
        .filter(|k| !parts.iter().any(|(_, h, _)| h.shard[0] == *k))
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "part {} of the grid missing (run `mca compare --shard K/N` for {} and merge again)",
            missing.join(", "),
            if missing.len() == 1 { "it" } else { "each" }
        )
        .into());
    }
    let mut slots: Vec<Option<CaseRun>> = vec![None; all.len()];
    let mut jobs = 1;
    for (f, h, runs) in &parts {
        let shard = Shard {
            k: h.shard[0],
            n: h.shard[1],
        };
        if shard.k == 0 || shard.k > shard.n {
            return Err(format!(
                "{}: line 1: part {} of {}: no such part",
                f.display(),
                shard.k,
                shard.n
            )
            .into());
        }
        jobs = jobs.max(h.jobs);
        for (line, r) in runs.iter().enumerate().map(|(i, r)| (i + 2, r)) {
            let bad = |what: String| format!("{}: line {line}: {what}", f.display());
            let Some(c) = all.get(r.case) else {
                return Err(bad(format!("case {} of a grid of {}", r.case, all.len())).into());
            };
            if !in_shard(r.case, shard) {
                return Err(bad(format!(
                    "case {} is not in part {}/{}",
                    r.case, shard.k, shard.n
                ))
                .into());
            }
            let s = &r.result.summary;
            if r.qp != c.kind.as_str()
                || s.scenario != c.scenario.label()
                || s.strategy != Some(c.strategy)
            {
                return Err(bad(format!(
                    "case {} is {} / {} / {} in the grid, the part has {} / {} / {}",
                    r.case,
                    c.scenario.label(),
                    c.strategy.as_str(),
                    c.kind.as_str(),
                    s.scenario,
                    s.strategy.map_or("-", WarmStart::as_str),
                    r.qp
                ))
                .into());
            }
            if r.result.solve_us.len() != s.steps {
                return Err(bad(format!(
                    "{} step times for a run of {} steps",
                    r.result.solve_us.len(),
                    s.steps
                ))
                .into());
            }
            if slots[r.case].is_some() {
                return Err(bad(format!("case {} twice", r.case)).into());
            }
            slots[r.case] = Some(r.clone());
        }
    }
    let absent: Vec<usize> = (0..all.len()).filter(|&i| slots[i].is_none()).collect();
    if let Some(&i) = absent.first() {
        let n_of = |i: usize| i as u64 % n + 1;
        return Err(format!(
            "{} of the grid's {} runs missing, the first case {i} ({} / {}) of part {}/{n}: was \
             that part cut short?",
            absent.len(),
            all.len(),
            all[i].scenario.label(),
            all[i].strategy.as_str(),
            n_of(i)
        )
        .into());
    }
    let runs: Vec<CaseRun> = slots.into_iter().flatten().collect();
    let notes = Notes {
        jobs,
        parts: parts.len(),
    };
    // the parts' configuration is the one of each part's own command (all the same: checked)
    write_outputs(&spec, &runs, &notes, out, None)
}

/// One run's figures with what pooling needs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunResult {
    /// The summary of the run.
    pub summary: Summary,
    /// SQP iterations per step (steps with a solve).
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
        "six-dof" => ["multi-event-6dof", "bumps", "slalom", "lane-change"]
            .iter()
            .map(|n| Scenario::parse(n, &ScenarioParams::default()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())?,
        other => {
            return Err(format!(
                "unknown grid `{other}` (paper, quick, track, six-dof)"
            ))
        }
    };
    if let Some(d) = duration {
        for s in &mut v {
            match s {
                Scenario::Sine { duration_s, .. }
                | Scenario::Step { duration_s, .. }
                | Scenario::MultiEvent { duration_s }
                | Scenario::MultiEventSix { duration_s }
                | Scenario::Bumps { duration_s, .. }
                | Scenario::Slalom { duration_s, .. }
                | Scenario::LaneChange { duration_s, .. } => *duration_s = duration_s.min(d),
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
    let cueing = cfg.cueing();
    let mut c: Box<dyn mca_cueing::Controller + Send> = match cfg.model().dof() {
        mca_model::Dof::Four => Box::new(<HybridController>::new(
            &cueing,
            settings,
            strategy,
            table.clone(),
        )?),
        mca_model::Dof::Six => Box::new(mca_cueing::hybrid::HybridController6::new(
            &cueing,
            settings,
            strategy,
            table.clone(),
        )?),
    };
    let label = scenario.label();
    let none = Faults::none();
    let mut checker = check_every.map(Checker::new);
    let (trace, summary) = mca_sim::runner::run_on(
        cfg,
        plant,
        c.as_mut(),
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
    /// In 6-DoF: the mean RMSE of the vertical force (m/s^2) and of the yaw rate (rad/s), the
    /// mean correlation of each, the false yaw cues' time summed over the runs (s) and the
    /// largest leg stroke use.
    pub six_dof: Option<SixDofPooled>,
}

/// The 6-DoF figures of a strategy's runs, pooled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SixDofPooled {
    /// Mean RMSE of the vertical force, m/s^2, and of the yaw rate, rad/s.
    pub rmse: (f64, f64),
    /// Mean correlation of each (over the runs where it is defined).
    pub corr: (f64, f64),
    /// The false yaw cues' time over all runs, s.
    pub false_yaw_s: f64,
    /// The largest stroke use of a leg over all runs.
    pub legs: f64,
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
    let mut strategies: Vec<WarmStart> = Vec::new();
    for s in rows.iter().filter_map(|r| r.1.summary.strategy) {
        if !strategies.contains(&s) {
            strategies.push(s);
        }
    }
    let mut out = Vec::new();
    for (q, s) in qps
        .iter()
        .flat_map(|q| strategies.iter().map(move |s| (*q, *s)))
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
            six_dof: runs
                .iter()
                .map(|r| r.summary.six_dof.as_ref())
                .collect::<Option<Vec<_>>>()
                .map(|ds| {
                    // NaN where no run has the figure (a channel the scenarios never moved)
                    let mean = |v: Vec<f64>| {
                        if v.is_empty() {
                            f64::NAN
                        } else {
                            v.iter().sum::<f64>() / v.len() as f64
                        }
                    };
                    SixDofPooled {
                        rmse: (
                            mean(ds.iter().filter_map(|d| d.rmse_vert).collect()),
                            mean(ds.iter().filter_map(|d| d.rmse_yaw).collect()),
                        ),
                        corr: (
                            mean(ds.iter().filter_map(|d| d.corr_vert).collect()),
                            mean(ds.iter().filter_map(|d| d.corr_yaw).collect()),
                        ),
                        false_yaw_s: ds.iter().map(|d| d.yaw_false_cue_s).sum(),
                        legs: ds.iter().flat_map(|d| d.leg_stroke_use).fold(0.0, f64::max),
                    }
                }),
        });
    }
    out
}

/// In 6-DoF: each strategy's heave and yaw figures.
pub fn six_dof_markdown(pooled: &[Pooled]) -> String {
    let mut s = String::from(
        "Heave and yaw (6-DoF): the mean RMSE and correlation of the vertical force and of the yaw rate over the scenarios, the false yaw cues' time over all runs (the platform's yaw rate above `perception.yaw_threshold_deg_s` against the reference's sign or while it is below it) and the largest stroke use of a leg.\n\n| qp | strategy | RMSE vert (m/s^2) / yaw (deg/s) | corr vert / yaw | false yaw (s) | legs |\n|---|---|---|---|---|---|\n",
    );
    for p in pooled {
        if let Some(d) = p.six_dof {
            let f = |v: f64, digits: usize| {
                if v.is_finite() {
                    format!("{v:.digits$}")
                } else {
                    "-".to_owned()
                }
            };
            let _ = writeln!(
                s,
                "| {} | {} | {} / {} | {} / {} | {:.2} | {:.0}% |",
                p.qp_solver,
                p.strategy.as_str(),
                f(d.rmse.0, 4),
                f(d.rmse.1.to_degrees(), 3),
                f(d.corr.0, 3),
                f(d.corr.1, 3),
                d.false_yaw_s,
                100.0 * d.legs
            );
        }
    }
    s.push('\n');
    s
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
    // the changes are against cold where it ran, else against the first strategy
    let base = pooled
        .iter()
        .find(|p| p.strategy == WarmStart::Cold)
        .or(pooled.first());
    let _ = writeln!(
        s,
        "Grid `{grid}`, mode `{}`, QP `{qp}`, {runs} runs in all. Iterations are per control step, pooled over every step of every scenario (QP iterations: interior-point iterations, or active-set iterations plus those of any QP the IPM solved instead); RMSE is the mean over the scenarios; the change is against `{}`.\n",
        mode.as_str(),
        base.map_or("cold", |p| p.strategy.as_str())
    );
    s.push_str("| strategy | SQP iterations mean (std) | p50 / p99 | change | QP iterations mean (std) | change | RMSE long / lat (m/s^2) | change long / lat | step time p50 / p99 (ms) | cap hits | stalls | table misses |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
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
    traces: &[(WarmStart, &FigureTrace)],
) -> PlotResult {
    let root = SVGBackend::new(path, (1000, 450)).into_drawing_area();
    root.fill(&WHITE)?;
    let Some((_, first)) = traces.first() else {
        return Ok(());
    };
    let t_end = first.t.last().copied().unwrap_or(1.0);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, tr) in traces {
        for (&f, &fr) in tr.f[channel].iter().zip(&tr.f_ref[channel]) {
            for v in [f, fr] {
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
            crate::plot::drawable(
                first
                    .t
                    .iter()
                    .copied()
                    .zip(first.f_ref[channel].iter().copied()),
            ),
            BLACK.stroke_width(2),
        ))?
        .label("reference")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2)));
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN];
    for (i, (s, tr)) in traces.iter().enumerate() {
        let c = colors[i % colors.len()];
        chart
            .draw_series(LineSeries::new(
                crate::plot::drawable(tr.t.iter().copied().zip(tr.f[channel].iter().copied())),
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
