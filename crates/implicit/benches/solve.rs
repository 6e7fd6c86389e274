//! Benchmarks of one NMPC solve (rti and sqp) and of one QP, at a state of the multi-event
//! scenario's plateau (t = 1.5 s) where the braking and workspace constraints are active; and
//! the same solves in six degrees of freedom (18 states, 6 inputs) at a state of
//! multi-event-6dof's heave sine and yaw step (t = 4.5 s), without and with the legs' rows.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use mca_implicit::NmpcConfig;
use mca_implicit::{
    ActiveSetQp, ActiveSetSettings, IpmSettings, Mode, NmpcProblem, NmpcSettings, NmpcSolver,
    NmpcSolver6, RiccatiIpm, WarmSet,
};
use mca_model::{ModelConfig, State};
use mca_scenarios::{Scenario, ScenarioParams};

fn warmed_up(mode: Mode) -> (NmpcSolver, State, Vec<mca_model::Output>) {
    let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
    let settings = NmpcSettings {
        mode,
        ..NmpcSettings::from_config(&nmpc)
    };
    let problem = NmpcProblem::new(&cfg, &nmpc).unwrap();
    let model = problem.model.clone();
    let s = <NmpcSolver>::new(problem, settings).unwrap();
    along(s, &model, cfg.platform.ts_s, "multi-event", 150)
}

/// The solver `s` in closed loop with `model` (step `ts`) along `scenario` to step `k_end`,
/// shifted for the next solve: the solver, the state there and the reference window.
fn along<const NX: usize, const NU: usize, const NZ: usize>(
    mut s: NmpcSolver<NX, NU, NZ>,
    model: &mca_model::PlatformModel,
    ts: f64,
    scenario: &str,
    k_end: usize,
) -> (NmpcSolver<NX, NU, NZ>, State, Vec<mca_model::Output>) {
    let r = Scenario::parse(scenario, &ScenarioParams::default())
        .unwrap()
        .reference(ts)
        .unwrap();
    let mut x = State::zeros();
    for k in 0..k_end {
        if k > 0 {
            s.shift();
        }
        s.solve(&x, &r.samples[k..k + 51]);
        x = model.step(&x, &s.input(0));
    }
    s.shift();
    (s, x, r.samples[k_end..k_end + 51].to_vec())
}

/// The 6-DoF solver warmed up along multi-event-6dof to `t = 4.5 s`, the state there and the
/// reference window; `legs`: with `nmpc.leg_limits`.
fn warmed_up_six(mode: Mode, legs: bool) -> (NmpcSolver6, State, Vec<mca_model::Output>) {
    let mut cfg = ModelConfig::default();
    cfg.platform.dof = 6;
    let nmpc = NmpcConfig {
        leg_limits: legs,
        ..NmpcConfig::default()
    };
    let settings = NmpcSettings {
        mode,
        ..NmpcSettings::from_config(&nmpc)
    };
    let mut problem = NmpcProblem::new(&cfg, &nmpc).unwrap();
    if legs {
        let hexapod = mca_hexapod::Hexapod::new(&Default::default()).unwrap();
        problem = problem.with_leg_limits(&hexapod).unwrap();
    }
    let model = problem.model.clone();
    let s = NmpcSolver6::new(problem, settings).unwrap();
    along(s, &model, cfg.platform.ts_s, "multi-event-6dof", 450)
}

fn bench(c: &mut Criterion) {
    for mode in [Mode::Rti, Mode::Sqp] {
        let (s, x, r) = warmed_up(mode);
        c.bench_function(&format!("nmpc_solve_{}", mode.as_str()), |b| {
            b.iter_batched_ref(|| s.clone(), |s| s.solve(&x, &r), BatchSize::LargeInput)
        });
    }
    for legs in [false, true] {
        for mode in [Mode::Rti, Mode::Sqp] {
            let (s, x, r) = warmed_up_six(mode, legs);
            let name = format!(
                "nmpc6_solve_{}{}",
                mode.as_str(),
                if legs { "_legs" } else { "" }
            );
            c.bench_function(&name, |b| {
                b.iter_batched_ref(|| s.clone(), |s| s.solve(&x, &r), BatchSize::LargeInput)
            });
        }
    }
    let (mut s, x, r) = warmed_up(Mode::Rti);
    s.solve(&x, &r);
    let qp = s.last_qp().clone();
    let mut ipm = <RiccatiIpm>::new(qp.horizon(), &qp.a, &qp.bm, IpmSettings::default());
    c.bench_function("riccati_ipm_qp_n50", |b| b.iter(|| ipm.solve(&qp, None)));
    // the active-set QP on the same QP: cold, and from its own optimal working set
    let mut active = <ActiveSetQp>::new(qp.horizon(), ActiveSetSettings::default());
    active.warm = WarmSet::Empty;
    c.bench_function("active_set_qp_n50_cold", |b| {
        b.iter(|| active.solve(&qp, None))
    });
    active.warm = WarmSet::Keep;
    c.bench_function("active_set_qp_n50_optimal_working_set", |b| {
        b.iter(|| active.solve(&qp, None))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
