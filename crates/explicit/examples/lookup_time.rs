//! Times lookups in a table file at random parameters of its box (median of 7 rounds of 20 000).
//! `cargo run --release -p mca-explicit --example lookup_time -- FILE`

use std::time::Instant;

use mca_explicit::{Lookup, Table};

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: lookup_time TABLE_FILE");
        std::process::exit(2);
    };
    let bytes = std::fs::read(&path).expect("read the table file");
    let table = Table::from_bytes(&bytes, &path).expect("a valid table file");
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let params: Vec<Vec<f64>> = (0..20_000)
        .map(|_| {
            table
                .mpc
                .param_box
                .iter()
                .map(|&(lo, hi)| lo + (hi - lo) * rnd())
                .collect()
        })
        .collect();
    let mut u = vec![0.0; table.n_u];
    let mut rounds = Vec::new();
    let mut inside = 0;
    for _ in 0..7 {
        let t = Instant::now();
        inside = 0;
        for p in &params {
            if let Lookup::Inside(_) = table.evaluate(p, &mut u) {
                inside += 1;
            }
        }
        rounds.push(t.elapsed().as_secs_f64() * 1e9 / params.len() as f64);
    }
    rounds.sort_by(f64::total_cmp);
    println!(
        "{path}: {} regions, {} bytes; lookup median {:.0} ns ({} of {} inside)",
        table.region_count(),
        bytes.len(),
        rounds[3],
        inside,
        params.len()
    );
}
