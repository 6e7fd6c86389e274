//! `mca washout tune`: the classical washout filter's parameters searched so that its own
//! command keeps the limits (the supervisor brakes as few of its steps as can be, none where
//! possible), then for the best tracking; the result against the filter as it was and against
//! the NMPC.
//!
//! A random search over the parameters (log-uniform where a parameter spans decades), then
//! perturbations around the best: the objective is lexicographic, the braked steps over every
//! scenario first, then the mean RMSE relative to each channel's reference RMS plus the share of
//! the time with a false cue (a filter that lags its reference into anti-phase has a fair RMSE
//! and a wrong cue). Seeded, so a search is repeated exactly.

use std::fmt::Write as _;
use std::path::PathBuf;

use mca_config::Config;
use mca_cueing::config::WashoutConfig;
use mca_cueing::ControllerSpec;
use mca_scenarios::{Reference, Scenario, ScenarioParams};
use mca_sim::faults::Faults;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

use crate::common::{load_config, CliResult};

/// `mca washout tune`'s arguments.
#[derive(clap::Args, Debug)]
pub struct TuneArgs {
    /// A TOML configuration file (default: the built-in values); its `[washout]` is where the
    /// search starts from and what the result is compared with.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The scenarios searched on, comma-separated (`paper`: the paper's 21; any scenario of
    /// `mca scenarios`).
    #[arg(long, default_value = "paper,hockenheim")]
    pub scenarios: String,
    /// Scenarios only compared on afterwards (not searched on), comma-separated: a drive log
    /// (`drive:PATH`), another track.
    #[arg(long, default_value = "")]
    pub compare: String,
    /// Random candidates, then as many perturbations of the best again.
    #[arg(long, default_value_t = 96)]
    pub samples: usize,
    /// Seed of the search.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder: tune.csv (every candidate), tune.md (the comparison), washout.toml (the
    /// best `[washout]`).
    #[arg(long, default_value = "out/washout-tune")]
    pub out: PathBuf,
}

/// The perception threshold of a false cue, m/s^2: a felt force above it against the
/// reference's sign, or while the reference is below it.
pub const FALSE_CUE_MPS2: f64 = 0.1;

/// One run's figures.
#[derive(Clone, Debug, Default)]
struct Figures {
    steps: usize,
    braked: u64,
    rmse: [f64; 2],
    corr: [Option<f64>; 2],
    /// False cues, s (both channels).
    false_cue_s: f64,
    /// The largest commanded violation of a limit.
    violation: f64,
}

/// A candidate's figures over the scenarios: the braked steps, and the score (per scenario and
/// channel, the RMSE relative to the reference's RMS plus the share of the time with a false
/// cue: a false cue counts as an error of the reference's size).
#[derive(Clone, Debug)]
struct Eval {
    washout: WashoutConfig,
    per: Vec<Figures>,
    braked: u64,
    /// The mean of RMSE / reference RMS plus the false cues' share of the time, over the
    /// scenarios and both channels.
    score: f64,
}

impl Eval {
    fn better(&self, other: &Self) -> bool {
        (self.braked, self.score) < (other.braked, other.score)
    }
}

fn scenarios(list: &str) -> CliResult<Vec<Scenario>> {
    let mut v = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if name == "paper" {
            v.extend(Scenario::paper_test_set());
        } else {
            v.push(Scenario::parse(name, &ScenarioParams::default())?);
        }
    }
    Ok(v)
}

fn rms(r: &Reference, ch: usize) -> f64 {
    let n = r.len().max(1) as f64;
    (r.samples.iter().map(|s| s[ch] * s[ch]).sum::<f64>() / n).sqrt()
}

/// Runs `spec` with `cfg` on `r`: its figures, or the error that stopped it.
fn figures(
    cfg: &Config,
    spec: &ControllerSpec,
    label: &str,
    r: &Reference,
) -> Result<Figures, String> {
    let mut ctrl = spec.build(&cfg.cueing(), None).map_err(|e| e.to_string())?;
    let (trace, s) =
        mca_sim::runner::run(cfg, ctrl.as_mut(), label, r, &Faults::none(), |_, _, _| {})
            .map_err(|e| format!("{label}: {e}"))?;
    let f = &s.fallbacks;
    let mut false_cues = 0usize;
    for row in &trace.rows {
        for ch in 0..2 {
            let (y, r) = (row.f[ch], row.f_ref[ch]);
            if y.abs() > FALSE_CUE_MPS2 && (r.abs() < FALSE_CUE_MPS2 || y * r < 0.0) {
                false_cues += 1;
            }
        }
    }
    Ok(Figures {
        steps: s.steps,
        braked: f.best_iterate + f.table + f.previous_plan + f.brake,
        rmse: [
            s.rmse_long.unwrap_or(f64::NAN),
            s.rmse_lat.unwrap_or(f64::NAN),
        ],
        corr: [s.corr_long, s.corr_lat],
        false_cue_s: false_cues as f64 * trace.ts,
        violation: s.max_commanded_violation,
    })
}

fn evaluate(
    base: &Config,
    w: &WashoutConfig,
    refs: &[(String, Reference, [f64; 2])],
) -> Result<Eval, String> {
    let mut cfg = base.clone();
    cfg.washout = w.clone();
    cfg.washout.validate().map_err(|e| e.to_string())?;
    let spec =
        ControllerSpec::from_names("washout", None, None, None).map_err(|e| e.to_string())?;
    let mut per = Vec::with_capacity(refs.len());
    let mut score = 0.0;
    for (label, r, rms) in refs {
        let f = figures(&cfg, &spec, label, r)?;
        for (e, m) in f.rmse.iter().zip(rms) {
            score += e / m.max(1e-3);
        }
        // a false cue counts as much as an error of the reference's size over its time
        score += 2.0 * f.false_cue_s / (2.0 * f.steps.max(1) as f64 * r.ts);
        per.push(f);
    }
    let braked = per.iter().map(|f| f.braked).sum();
    Ok(Eval {
        washout: w.clone(),
        per,
        braked,
        score: score / (2 * refs.len()).max(1) as f64,
    })
}

/// The searched parameters: name, range, and whether drawn log-uniformly (a range of decades).
const SEARCH: [(&str, f64, f64, bool); 9] = [
    ("hp_cutoff_hz", 0.05, 2.0, true),
    ("hp_damping", 0.5, 3.0, false),
    ("return_stiffness_1_s2", 0.2, 20.0, true),
    ("return_damping_1_s", 0.5, 20.0, true),
    ("lp_cutoff_hz", 0.1, 3.0, true),
    ("tilt_gain_1_s", 1.0, 20.0, true),
    ("tilt_rate_margin", 0.5, 0.95, false),
    ("tran_scale", 0.0, 1.0, false),
    ("tilt_scale", 0.3, 1.0, false),
];

/// The searched parameters of `w`, in [`SEARCH`]'s order.
fn fields(w: &mut WashoutConfig) -> [&mut f64; 9] {
    [
        &mut w.hp_cutoff_hz,
        &mut w.hp_damping,
        &mut w.return_stiffness_1_s2,
        &mut w.return_damping_1_s,
        &mut w.lp_cutoff_hz,
        &mut w.tilt_gain_1_s,
        &mut w.tilt_rate_margin,
        &mut w.tran_scale,
        &mut w.tilt_scale,
    ]
}

fn values(w: &WashoutConfig) -> [f64; 9] {
    fields(&mut w.clone()).map(|v| *v)
}

/// A random candidate: the searched parameters drawn from their ranges (the others as `base`).
fn draw(rng: &mut impl Rng, base: &WashoutConfig) -> WashoutConfig {
    let mut w = base.clone();
    for (&(_, lo, hi, log), v) in SEARCH.iter().zip(fields(&mut w)) {
        let u = rng.random::<f64>();
        *v = if log {
            (lo.ln() + u * (hi.ln() - lo.ln())).exp()
        } else {
            lo + u * (hi - lo)
        };
    }
    w
}

/// A perturbation of `w`: each searched parameter times `exp(0.25 n)` (`n` uniform in
/// [-1, 1]), kept in its range (one at 0 starts from a hundredth of its range's top).
fn perturb(rng: &mut impl Rng, w: &WashoutConfig) -> WashoutConfig {
    let mut w = w.clone();
    for (&(_, lo, hi, _), v) in SEARCH.iter().zip(fields(&mut w)) {
        let n = 2.0 * rng.random::<f64>() - 1.0;
        *v = (v.max(0.01 * hi) * (0.25 * n).exp()).clamp(lo, hi);
    }
    w
}

/// The `[washout]` section of `w`, for a configuration file.
fn section(w: &WashoutConfig, comment: &str) -> String {
    let mut s = format!("# {comment}\n[washout]\n");
    for ((k, ..), v) in SEARCH.iter().zip(values(w)) {
        let _ = writeln!(s, "{k} = {}", round(v));
    }
    let _ = writeln!(s, "lp_damping = {}", round(w.lp_damping));
    let _ = writeln!(s, "tilt_rate_gain_1_s = {}", round(w.tilt_rate_gain_1_s));
    s
}

/// Four significant digits: a parameter file a person reads.
fn round(v: f64) -> f64 {
    if v == 0.0 {
        return 0.0;
    }
    let e = 10f64.powi(3 - v.abs().log10().floor() as i32);
    (v * e).round() / e
}

pub fn tune(a: &TuneArgs) -> CliResult<()> {
    let cfg = load_config(a.config.as_deref())?;
    let sc = cfg.scenario();
    let make = |list: &str| -> CliResult<Vec<(String, Reference, [f64; 2])>> {
        scenarios(list)?
            .into_iter()
            .map(|s| {
                let r = s.reference_for(&sc)?;
                let m = [rms(&r, 0), rms(&r, 1)];
                Ok((s.label(), r, m))
            })
            .collect()
    };
    let refs = make(&a.scenarios)?;
    let extra = make(&a.compare)?;
    if refs.is_empty() {
        return Err("--scenarios: no scenario".into());
    }
    std::fs::create_dir_all(&a.out)?;
    let start = cfg.washout.clone();
    let mut rng = rand::rngs::StdRng::seed_from_u64(a.seed);
    let mut cands: Vec<WashoutConfig> = vec![start.clone()];
    cands.extend((0..a.samples).map(|_| draw(&mut rng, &start)));
    let clock = std::time::Instant::now();
    let mut evals: Vec<Eval> = cands
        .par_iter()
        .map(|w| evaluate(&cfg, w, &refs))
        .collect::<Result<Vec<_>, String>>()?;
    let mut best =
        evals.iter().skip(1).fold(
            evals[0].clone(),
            |b, e| if e.better(&b) { e.clone() } else { b },
        );
    // perturbations around the best, in rounds of one per core's share
    let rounds = 4;
    for _ in 0..rounds {
        let round: Vec<WashoutConfig> = (0..a.samples / rounds)
            .map(|_| perturb(&mut rng, &best.washout))
            .collect();
        let more: Vec<Eval> = round
            .par_iter()
            .map(|w| evaluate(&cfg, w, &refs))
            .collect::<Result<Vec<_>, String>>()?;
        for e in &more {
            if e.better(&best) {
                best = e.clone();
            }
        }
        evals.extend(more);
    }
    let secs = clock.elapsed().as_secs_f64();
    let start_eval = &evals[0];

    // every candidate
    let names: Vec<&str> = SEARCH.iter().map(|s| s.0).collect();
    let mut csv = names.join(",");
    csv.push_str(",braked,score\n");
    for e in &evals {
        let v: Vec<String> = values(&e.washout).iter().map(|x| format!("{x}")).collect();
        let _ = writeln!(csv, "{},{},{}", v.join(","), e.braked, e.score);
    }
    std::fs::write(a.out.join("tune.csv"), csv)?;
    std::fs::write(
        a.out.join("washout.toml"),
        section(
            &best.washout,
            &format!(
                "the classical washout tuned by `mca washout tune --scenarios {} --samples {} --seed {}`",
                a.scenarios, a.samples, a.seed
            ),
        ),
    )?;

    // the comparison: the filter as configured, as tuned, and the NMPC
    let mut tuned_cfg = cfg.clone();
    tuned_cfg.washout = rounded(&best.washout);
    let washout = ControllerSpec::from_names("washout", None, None, None)?;
    let nmpc = ControllerSpec::from_names("nmpc", None, None, None)?;
    let all: Vec<&(String, Reference, [f64; 2])> = refs.iter().chain(&extra).collect();
    let rows: Vec<[Figures; 3]> = all
        .par_iter()
        .map(|(label, r, _)| {
            Ok([
                figures(&cfg, &washout, label, r)?,
                figures(&tuned_cfg, &washout, label, r)?,
                figures(&cfg, &nmpc, label, r)?,
            ])
        })
        .collect::<Result<Vec<_>, String>>()?;
    let md = report(a, &all, &rows, start_eval, &best, evals.len(), secs, &cfg);
    std::fs::write(a.out.join("tune.md"), &md)?;
    print!("{md}");
    println!("\nwritten: {}", a.out.join("washout.toml").display());
    Ok(())
}

/// `w` with the values as `washout.toml` writes them, so that the comparison is of the file.
fn rounded(w: &WashoutConfig) -> WashoutConfig {
    let mut w = w.clone();
    for v in fields(&mut w) {
        *v = round(*v);
    }
    w
}

#[allow(clippy::too_many_arguments)]
fn report(
    a: &TuneArgs,
    all: &[&(String, Reference, [f64; 2])],
    rows: &[[Figures; 3]],
    start: &Eval,
    best: &Eval,
    n: usize,
    secs: f64,
    cfg: &Config,
) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# The classical washout tuned\n\n`mca washout tune --scenarios {} --samples {} --seed {}`: {n} candidates in {secs:.0} s. \
         Objective: the steps the supervisor braked (any command not the filter's own) over the searched scenarios, \
         then the mean of RMSE / reference RMS plus the false cues' share of the time. Limits: the configuration's (tolerance {}); every command checked by the rule.\n",
        a.scenarios, a.samples, a.seed, cfg.supervisor.tolerance
    );
    let _ = writeln!(md, "| parameter | as configured | tuned |\n|---|---|---|");
    for ((k, ..), (x, y)) in SEARCH
        .iter()
        .zip(values(&start.washout).iter().zip(values(&best.washout)))
    {
        let _ = writeln!(md, "| `{k}` | {} | {} |", round(*x), round(y));
    }
    let _ = writeln!(
        md,
        "\nOver the searched scenarios: braked steps {} as configured, {} tuned; score {:.3} and {:.3}.\n",
        start.braked, best.braked, start.score, best.score
    );
    let _ = writeln!(
        md,
        "Per scenario (RMSE m/s^2 long / lat, correlation long / lat, false cues s (a felt force above {FALSE_CUE_MPS2} m/s^2 against the reference's sign or while it is below), braked steps of all steps; `*`: compared only, not searched on):\n"
    );
    let _ = writeln!(
        md,
        "| scenario | washout as configured | washout tuned | NMPC ({}) |\n|---|---|---|---|",
        cfg.nmpc.mode.as_str()
    );
    let cell = |f: &Figures| {
        let c = |x: Option<f64>| x.map_or("-".to_owned(), |v| format!("{v:.3}"));
        format!(
            "{:.3} / {:.3}, {} / {}, {:.1} s, {} of {}",
            f.rmse[0],
            f.rmse[1],
            c(f.corr[0]),
            c(f.corr[1]),
            f.false_cue_s,
            f.braked,
            f.steps
        )
    };
    for (i, ((label, _, _), r)) in all.iter().map(|x| (&x.0, &x.1, &x.2)).zip(rows).enumerate() {
        let mark = if i >= best.per.len() { " *" } else { "" };
        let _ = writeln!(
            md,
            "| {label}{mark} | {} | {} | {} |",
            cell(&r[0]),
            cell(&r[1]),
            cell(&r[2])
        );
    }
    let worst = rows
        .iter()
        .flat_map(|r| r.iter().map(|f| f.violation))
        .fold(0.0f64, f64::max);
    let _ = writeln!(
        md,
        "\nThe largest commanded violation of any limit in these runs: {worst:.2e} (tolerance {}).",
        cfg.supervisor.tolerance
    );
    md
}
