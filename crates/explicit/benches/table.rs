//! Benchmarks: building the paper's table, and one lookup at parameters drawn from the box
//! (feasible ones: inside a region; infeasible ones: a full search that ends outside).

use criterion::{criterion_group, criterion_main, Criterion};
use mca_explicit::{build, Condense, LinearMpc, Lookup};
use mca_model::ModelConfig;
use mca_table::ExplicitConfig;

fn bench(c: &mut Criterion) {
    let mpc = LinearMpc::paper(&ModelConfig::default(), &ExplicitConfig::default());
    c.bench_function("table_build_paper", |b| b.iter(|| build(&mpc, &mut |_| {})));
    let table = build(&mpc, &mut |_| {});
    let qp = mpc.condense();
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut inside = Vec::new();
    let mut outside = Vec::new();
    let mut u = vec![0.0; table.n_u];
    while inside.len() < 512 || outside.len() < 512 {
        let p: Vec<f64> = qp
            .param_box
            .iter()
            .map(|&(lo, hi)| lo + (hi - lo) * rnd())
            .collect();
        match table.evaluate(&p, &mut u) {
            Lookup::Inside(_) if inside.len() < 512 => inside.push(p),
            Lookup::Outside if outside.len() < 512 => outside.push(p),
            _ => {}
        }
    }
    let mut i = 0;
    c.bench_function("table_lookup_inside", |b| {
        b.iter(|| {
            i = (i + 1) % inside.len();
            table.evaluate(&inside[i], &mut u)
        })
    });
    c.bench_function("table_lookup_outside", |b| {
        b.iter(|| {
            i = (i + 1) % outside.len();
            table.evaluate(&outside[i], &mut u)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
