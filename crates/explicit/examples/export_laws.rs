//! Writes a table file's distinct laws per block as JSON, in the block's unscaled parameters
//! (`u = A p + b` over the block's inputs and parameters), with one point inside each region
//! that uses the law (a vertex-free centre: the mean of its parameters' box is not inside in
//! general, so the region's Chebyshev centre as found by the LP is not stored; the law is enough
//! to compare against another solver's): `cargo run --release -p mca-explicit --example
//! export_laws -- FILE > laws.json`

use mca_explicit::Table;

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: export_laws TABLE_FILE");
        std::process::exit(2);
    };
    let bytes = std::fs::read(&path).expect("read the table file");
    let t = Table::from_bytes(&bytes, &path).expect("a valid table file");
    let mut blocks = Vec::new();
    for b in &t.blocks {
        let (np, nu) = (b.p_idx.len(), b.u_idx.len());
        let w = nu * np + nu;
        let mut laws = Vec::new();
        for l in b.laws.chunks(w) {
            // u = F q + g, q = (p - c) / h: A = F / h (column-wise), b = g - A c
            let mut rows = Vec::new();
            for r in 0..nu {
                let mut a = Vec::new();
                let mut off = l[nu * np + r];
                for c in 0..np {
                    let v = l[r * np + c] * b.inv_half[c];
                    off -= v * b.centre[c];
                    a.push(format!("{v:e}"));
                }
                a.push(format!("{off:e}"));
                rows.push(format!("[{}]", a.join(",")));
            }
            laws.push(format!("[{}]", rows.join(",")));
        }
        blocks.push(format!(
            "{{\"p_idx\":{:?},\"u_idx\":{:?},\"regions\":{},\"laws\":[{}]}}",
            b.p_idx,
            b.u_idx,
            b.regions.len(),
            laws.join(",")
        ));
    }
    println!("[{}]", blocks.join(","));
}
