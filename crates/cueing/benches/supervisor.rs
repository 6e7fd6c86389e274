//! Benchmarks of the supervisor's hot paths: the rule's check (one step and the braking law's
//! rollout to rest) at rest, at a tilted and displaced state, and one whole supervised step of the
//! washout baseline (guard, controller, rule); the check with the hexapod's legs held.

use criterion::{criterion_group, criterion_main, Criterion};
use mca_cueing::config::CueingConfig;
use mca_cueing::supervisor::{Request, SafetyRule, Supervisor};
use mca_cueing::washout::ClassicalWashout;
use mca_model::{ix, Input, State};

fn bench(c: &mut Criterion) {
    let cfg = CueingConfig::default();
    let rule = SafetyRule::new(&cfg).unwrap();
    let rest = State::zeros();
    c.bench_function("rule check at rest", |b| {
        b.iter(|| rule.check(std::hint::black_box(&rest), &Input::zeros()))
    });
    // the lap's typical state: tilted 10 deg, 0.2 m out, moving
    let mut x = State::zeros();
    x[ix::THETA_LONG] = 0.17;
    x[ix::THETA_LAT] = -0.12;
    x[ix::S_LONG] = 0.2;
    x[ix::S_LAT] = -0.15;
    x[ix::V_LONG] = 0.05;
    x[ix::OMEGA_LONG] = 0.02;
    c.bench_function("rule check tilted and displaced", |b| {
        b.iter(|| rule.check(std::hint::black_box(&x), &Input::zeros()))
    });
    // full tilt: the longest rollout (30 deg back at 0.8 of the tilt-rate limit, about 12 s)
    let mut far = State::zeros();
    far[ix::THETA_LONG] = 0.5;
    c.bench_function("rule check at full tilt", |b| {
        b.iter(|| rule.check(std::hint::black_box(&far), &Input::zeros()))
    });
    // with the hexapod's legs held too: the braking rollout of all four chains together
    let mut legs_cfg = cfg.clone();
    legs_cfg.nmpc.leg_limits = true;
    let legs = SafetyRule::new(&legs_cfg).unwrap();
    let mut near = x;
    near[ix::THETA_LONG] = 0.08;
    near[ix::THETA_LAT] = -0.06;
    c.bench_function("rule check with legs, tilted and displaced", |b| {
        b.iter(|| legs.check(std::hint::black_box(&near), &Input::zeros()))
    });
    c.bench_function("rule check without legs, same state", |b| {
        b.iter(|| rule.check(std::hint::black_box(&near), &Input::zeros()))
    });
    let mut sup = Supervisor::new(&cfg, cfg.horizon()).unwrap();
    let mut w = ClassicalWashout::new(&cfg);
    let mut u = Input::zeros();
    let r = [mca_model::planar(0.5, 0.5)];
    c.bench_function("supervised washout step", |b| {
        b.iter(|| sup.step(&mut w, &rest, &r, true, Request::None, &mut u))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
