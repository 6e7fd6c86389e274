//! Writes the condensed mpQP of a configuration's explicit MPC as JSON (`h, f, f0, g, w, s`
//! row-major, `param_box`), for an independent mpQP solver (PPOPT):
//! `cargo run --release -p mca-explicit --example export_mpqp -- [horizon] [ts] [reference_bound] > qp.json`

use mca_explicit::{Condense, LinearMpc};
use mca_model::ModelConfig;
use mca_table::ExplicitConfig;
use nalgebra::{DMatrix, DVector};

fn mat(m: &DMatrix<f64>) -> String {
    let rows: Vec<String> = (0..m.nrows())
        .map(|i| {
            let r: Vec<String> = (0..m.ncols()).map(|j| format!("{:e}", m[(i, j)])).collect();
            format!("[{}]", r.join(","))
        })
        .collect();
    format!("[{}]", rows.join(","))
}

fn vec(v: &DVector<f64>) -> String {
    let r: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
    format!("[{}]", r.join(","))
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (model, mut cfg) = (ModelConfig::default(), ExplicitConfig::default());
    if let Some(n) = args.next().and_then(|s| s.parse().ok()) {
        cfg.horizon = n;
    }
    if let Some(t) = args.next().and_then(|s| s.parse().ok()) {
        cfg.ts_s = t;
    }
    if let Some(r) = args.next().and_then(|s| s.parse().ok()) {
        cfg.reference_bound_mps2 = r;
    }
    let qp = LinearMpc::paper(&model, &cfg).condense();
    let bx: Vec<String> = qp
        .param_box
        .iter()
        .map(|(a, b)| format!("[{a:e},{b:e}]"))
        .collect();
    println!(
        "{{\"h\":{},\"f\":{},\"f0\":{},\"g\":{},\"w\":{},\"s\":{},\"param_box\":[{}]}}",
        mat(&qp.h),
        mat(&qp.f),
        vec(&qp.f0),
        mat(&qp.g),
        vec(&qp.w),
        mat(&qp.s),
        bx.join(",")
    );
}
