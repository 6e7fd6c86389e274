//! Closed loop of the NMPC on the paper's multi-event scenario, printing per-step figures.
//!
//! `cargo run --release -p mca-implicit --example closed_loop -- [rti|sqp] [steps]`

use mca_implicit::NmpcConfig;
use mca_implicit::{Mode, NmpcProblem, NmpcSettings, NmpcSolver};
use mca_model::{ModelConfig, State};
use mca_scenarios::{Scenario, ScenarioParams};

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = match args.next().as_deref() {
        Some("sqp") => Mode::Sqp,
        _ => Mode::Rti,
    };
    let steps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(2000);
    let verbose = args.next().is_some();
    let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
    let mut settings = NmpcSettings {
        mode,
        ..NmpcSettings::from_config(&nmpc)
    };
    if let Some(t) = std::env::var("QPTOL")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
    {
        settings.qp.tol_mu = t;
        settings.qp.tol_residual = t * 10.0;
    }
    let problem = NmpcProblem::new(&cfg, &nmpc).unwrap();
    let model = problem.model.clone();
    let mut solver = <NmpcSolver>::new(problem, settings).expect("settings");
    let reference = Scenario::parse("multi-event", &ScenarioParams::default())
        .expect("scenario")
        .reference(cfg.platform.ts_s)
        .expect("reference");
    // `REPEAT_AT=k:reps`: solve step k `reps` times from the same solver and stop (a step to
    // profile)
    let repeat = std::env::var("REPEAT_AT").ok().and_then(|v| {
        let (a, b) = v.split_once(':')?;
        Some((a.parse::<usize>().ok()?, b.parse::<usize>().ok()?))
    });
    let mut x = State::zeros();
    let (mut it, mut qp, mut corr, mut times) = (0u64, 0u64, 0u64, Vec::new());
    for k in 0..steps.min(reference.len()) {
        if k > 0 {
            solver.shift();
        }
        if let Some((_, reps)) = repeat.filter(|&(at, _)| at == k) {
            let mut last = None;
            let mut spent = std::time::Duration::ZERO;
            for _ in 0..reps {
                let mut s = solver.clone();
                let t = std::time::Instant::now();
                last = Some(s.solve(&x, &reference.samples[k..]));
                spent += t.elapsed();
            }
            let rep = last.expect("at least one repetition");
            println!(
                "step {k} x{reps}: {:.1} us each, it {} qp {} {:?}",
                spent.as_secs_f64() * 1e6 / reps as f64,
                rep.iterations,
                rep.qp_iterations,
                rep.status
            );
            return;
        }
        let rep = solver.solve(&x, &reference.samples[k..]);
        if verbose {
            println!(
                "{k}: {:?} it {} qp {} kkt {:?} {:?}",
                rep.status, rep.iterations, rep.qp_iterations, rep.kkt, rep.solve_time
            );
        }
        it += u64::from(rep.iterations);
        qp += u64::from(rep.qp_iterations);
        corr += u64::from(rep.corrections);
        times.push(rep.solve_time.as_secs_f64() * 1e6);
        x = model.step(&x, &solver.input(0));
    }
    times.sort_by(f64::total_cmp);
    let n = times.len();
    println!(
        "{} steps: iterations {:.2}/step, qp iterations {:.1}/step, corrections {}, solve p50 {:.0} us p99 {:.0} us max {:.0} us",
        n,
        it as f64 / n as f64,
        qp as f64 / n as f64,
        corr,
        times[n / 2],
        times[(n * 99) / 100],
        times[n - 1]
    );
}
