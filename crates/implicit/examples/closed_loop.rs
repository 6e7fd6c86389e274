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
    let mut solver = NmpcSolver::new(problem, settings).expect("settings");
    let reference = Scenario::parse("multi-event", &ScenarioParams::default())
        .expect("scenario")
        .reference(cfg.platform.ts_s)
        .expect("reference");
    let mut x = State::zeros();
    let (mut it, mut qp, mut times) = (0u64, 0u64, Vec::new());
    for k in 0..steps.min(reference.len()) {
        if k > 0 {
            solver.shift();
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
        times.push(rep.solve_time.as_secs_f64() * 1e6);
        x = model.step(&x, &solver.inputs()[0]);
    }
    times.sort_by(f64::total_cmp);
    let n = times.len();
    println!(
        "{} steps: iterations {:.2}/step, qp iterations {:.1}/step, solve p50 {:.0} us p99 {:.0} us max {:.0} us",
        n,
        it as f64 / n as f64,
        qp as f64 / n as f64,
        times[n / 2],
        times[(n * 99) / 100],
        times[n - 1]
    );
}
