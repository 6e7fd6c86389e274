//! Every step of the reference runs against its golden trace (`mca_sim::golden`, whose module
//! docs give the tolerances and their reasons; `mca golden` writes the files).

use mca_config::Config;
use mca_cueing::ControllerKind;
use mca_explicit::{build, LinearMpc};
use mca_sim::golden;

fn check(name: &str) {
    let case = golden::cases()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no golden case {name}"));
    let table = (case.spec.kind == ControllerKind::Hybrid).then(|| {
        let cfg = Config::default();
        build(&LinearMpc::paper(&cfg.model(), &cfg.explicit), &mut |_| {})
    });
    let trace = golden::run(&case, table).unwrap();
    let path = format!("{}/tests/golden/{name}.csv", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let c = golden::compare(&trace, &text).unwrap();
    if let Err(e) = c.verdict() {
        panic!("{name}: {e} (mca golden --check shows every case; mca golden rewrites them where the change is meant)");
    }
}

macro_rules! golden_tests {
    ($($test:ident => $name:literal,)*) => {
        $(#[test] fn $test() { check($name); })*

        #[test]
        fn every_case_has_its_test() {
            let tested = [$($name),*];
            for c in golden::cases() {
                assert!(tested.contains(&c.name), "{} has no test", c.name);
            }
        }
    };
}

golden_tests! {
    rti_ipm => "multi-event-rti-ipm",
    rti_active_set => "multi-event-rti-active-set",
    rti_auto => "multi-event-rti-auto",
    sqp_ipm => "multi-event-sqp-ipm",
    sqp_active_set => "multi-event-sqp-active-set",
    sqp_auto => "multi-event-sqp-auto",
    hybrid_first_sqp => "multi-event-hybrid-first-sqp",
    hybrid_all_sqp => "multi-event-hybrid-all-sqp",
    cold_sqp => "multi-event-cold-sqp",
    hold_first_sqp => "multi-event-hold-first-sqp",
    washout => "multi-event-washout",
    lap_rti => "hockenheim-30s-rti",
}

/// The comparison fails for a real change: a command moved by a hundredth of a m/s^3 at one
/// step, and a rung changed at another.
#[test]
fn a_changed_step_fails() {
    let case = golden::cases()[0];
    let mut trace = golden::run(&case, None).unwrap();
    let path = format!(
        "{}/tests/golden/{}.csv",
        env!("CARGO_MANIFEST_DIR"),
        case.name
    );
    let text = std::fs::read_to_string(path).unwrap();
    assert!(golden::compare(&trace, &text).unwrap().verdict().is_ok());
    trace.rows[700].u[1] += 1e-2;
    let c = golden::compare(&trace, &text).unwrap();
    assert!(c.verdict().is_err());
    assert_eq!(c.worst.1, "u_long_rot");
    trace.rows[700].u[1] -= 1e-2;
    trace.rows[900].rung = mca_cueing::supervisor::Rung::Brake;
    let c = golden::compare(&trace, &text).unwrap();
    assert_eq!(c.decisions.0, 1);
    assert!(c.verdict().is_err());
}

/// The explicit table of the built-in configuration: its regions and distinct laws per block,
/// exact (the mpQP's enumeration is deterministic).
#[test]
fn table_region_counts_are_kept() {
    let cfg = Config::default();
    let t = build(&LinearMpc::paper(&cfg.model(), &cfg.explicit), &mut |_| {});
    let counts: Vec<(usize, usize)> = t
        .blocks
        .iter()
        .map(|b| {
            let laws: std::collections::HashSet<_> = b.regions.iter().map(|r| r.law).collect();
            (b.regions.len(), laws.len())
        })
        .collect();
    assert_eq!(counts, [(139, 111), (139, 111)]);
}
