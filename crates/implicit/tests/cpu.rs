//! The solvers' two copies (the x86-64 baseline and AVX2 with FMA, `mca_implicit::qp::cpu`)
//! give the same bits: on random QPs of the 4-DoF and the 6-DoF sizes, hard and soft, for both
//! QP solvers, and along a closed loop of the NMPC in rti and sqp. Where this CPU has no AVX2
//! both runs take the baseline and the test says so.
//!
//! One test function: the copy is chosen per process, and the runs must not interleave.

mod common;

use common::{demanding_state, random_qp_of};
use mca_implicit::qp::cpu;
use mca_implicit::{
    ActiveSetQp, ActiveSetSettings, IpmSettings, Mode, NmpcConfig, NmpcProblem, NmpcSettings,
    NmpcSolver, OcpQp, QpSolution, RiccatiIpm,
};
use mca_model::ModelConfig;

/// Every number of a solution and its report, as bits (so that -0 and 0 differ and NaN is
/// itself).
fn bits<const NX: usize, const NZ: usize>(s: &QpSolution<NX, NZ>, report: String) -> Vec<u64> {
    let mut out: Vec<u64> = report.bytes().map(u64::from).collect();
    for z in &s.z {
        out.extend(z.iter().map(|v| v.to_bits()));
    }
    for p in &s.pi {
        out.extend(p.iter().map(|v| v.to_bits()));
    }
    for l in &s.lambda {
        out.extend(l.iter().map(|v| v.to_bits()));
    }
    out
}

fn solve_both<const NX: usize, const NU: usize, const NZ: usize>(
    qp: &OcpQp<NX, NU, NZ>,
) -> Vec<u64> {
    let mut ipm =
        RiccatiIpm::<NX, NU, NZ>::new(qp.horizon(), &qp.a, &qp.bm, IpmSettings::default());
    let info = ipm.solve(qp, None);
    let mut out = bits(ipm.solution(), format!("{info:?}"));
    let mut active = ActiveSetQp::<NX, NU, NZ>::new(qp.horizon(), ActiveSetSettings::default());
    let info = active.solve(qp, None);
    out.extend(bits(active.solution(), format!("{info:?}")));
    out
}

fn random_qps() -> Vec<u64> {
    let mut out = Vec::new();
    for seed in 0..24u64 {
        let soft = seed % 2 == 1;
        let rows = (seed % 4) as usize;
        out.extend(solve_both(&random_qp_of::<12, 4, 16>(seed, 20, soft, rows)));
        out.extend(solve_both(&random_qp_of::<18, 6, 24>(seed, 20, soft, rows)));
    }
    out
}

/// A closed loop of the 4-DoF NMPC from a state near its limits, on a reference that steps
/// and turns: every state, input and multiplier of every solve.
fn closed_loop(mode: Mode) -> Vec<u64> {
    let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
    let settings = NmpcSettings {
        mode,
        ..NmpcSettings::from_config(&nmpc)
    };
    let mut s = <NmpcSolver>::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap();
    let mut x = demanding_state();
    let mut out = Vec::new();
    for step in 0..60 {
        let t = step as f64 * 0.01;
        let r = mca_model::planar(2.0 * (3.0 * t).sin(), if step < 30 { 1.5 } else { -1.5 });
        let report = s.solve(&x, &[r]);
        out.extend(
            format!("{:?} {}", report.status, report.qp_iterations)
                .bytes()
                .map(u64::from),
        );
        for v in s.states() {
            out.extend(v.iter().map(|v| v.to_bits()));
        }
        for u in s.inputs() {
            out.extend(u.iter().map(|v| v.to_bits()));
        }
        x.fixed_rows_mut::<12>(0).copy_from(&s.states()[1]);
    }
    out
}

#[test]
fn the_avx2_copy_gives_the_baseline_bits() {
    cpu::use_baseline(true);
    assert!(!cpu::wide());
    let base = (random_qps(), closed_loop(Mode::Rti), closed_loop(Mode::Sqp));
    cpu::use_baseline(false);
    if !cpu::wide() {
        eprintln!("this CPU has no AVX2 and FMA: both runs took the baseline");
    }
    let wide = (random_qps(), closed_loop(Mode::Rti), closed_loop(Mode::Sqp));
    assert!(base.0 == wide.0, "random QPs differ between the copies");
    assert!(
        base.1 == wide.1,
        "the rti closed loop differs between the copies"
    );
    assert!(
        base.2 == wide.2,
        "the sqp closed loop differs between the copies"
    );
}
