//! Locates parameters read from stdin (one per line, space-separated, the table's full
//! parameter) in a table file and prints, per line, `inside` or `outside` and the inputs:
//! `cargo run --release -p mca-explicit --example lookup_points -- FILE < points.txt`

use std::io::BufRead;

use mca_explicit::{Lookup, Table};

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: lookup_points TABLE_FILE < points");
        std::process::exit(2);
    };
    let bytes = std::fs::read(&path).expect("read the table file");
    let t = Table::from_bytes(&bytes, &path).expect("a valid table file");
    let mut u = vec![0.0; t.n_u];
    for line in std::io::stdin().lock().lines().map_while(Result::ok) {
        let p: Vec<f64> = line
            .split_whitespace()
            .filter_map(|s| s.parse().ok())
            .collect();
        if p.len() != t.n_p {
            println!("bad line: {} numbers, the table takes {}", p.len(), t.n_p);
            continue;
        }
        let r = t.evaluate(&p, &mut u);
        let s: Vec<String> = u.iter().map(|v| format!("{v:.6e}")).collect();
        println!(
            "{} {}",
            if matches!(r, Lookup::Inside(_)) {
                "inside"
            } else {
                "outside"
            },
            s.join(" ")
        );
    }
}
