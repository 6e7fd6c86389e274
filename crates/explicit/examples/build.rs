//! Builds the paper's explicit MPC and prints its size: `cargo run --release -p mca-explicit --example build -- [horizon] [ts]`
use mca_explicit::{mpqp, Condense, LinearMpc};
use mca_model::ModelConfig;
use mca_table::ExplicitConfig;

fn main() {
    let mut args = std::env::args().skip(1);
    let (model, mut cfg) = (ModelConfig::default(), ExplicitConfig::default());
    if let Some(n) = args.next().and_then(|s| s.parse().ok()) {
        cfg.horizon = n;
    }
    if let Some(t) = args.next().and_then(|s| s.parse().ok()) {
        cfg.ts_s = t;
    }
    let qp = LinearMpc::paper(&model, &cfg).condense();
    let t = std::time::Instant::now();
    let sol = mpqp::solve(&qp, &mut |_| {});
    let dt = t.elapsed();
    for b in &sol {
        println!(
            "block u {:?} p {:?}: {} rows kept, {} regions, {} LPs",
            b.u_idx,
            b.p_idx,
            b.rows.len(),
            b.regions.len(),
            b.lps
        );
    }
    println!("built in {:?}", dt);
}
