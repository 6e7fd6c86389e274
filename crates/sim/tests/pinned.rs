//! The figures the redesign must keep: the multi-event scenario's RMSE and iteration counts in
//! `rti` and `sqp` with both QP solvers and rti's per-step choice of them, a hybrid run, the
//! paper's warm-start comparison (SQP iterations per step of every strategy) and the explicit
//! table's region counts,
//! pinned as they were measured before the redesign (issue 11). A change to any of them must be
//! intended, and written in `docs/decisions.md` with the new figure.
//!
//! Tolerances: the RMSE to 2e-6 m/s^2 (a reordered sum in a solver moves it by 1e-9; a changed
//! iterate by 1e-5 and more); the SQP iterations per step to 0.01 (exact for the same algorithm);
//! the QP iterations per step to 2% (a solver may reorder its arithmetic and, on a few of 2000
//! QPs, stop one iteration sooner or later).
#![allow(clippy::approx_constant)] // 6.28 iterations per step is a measurement, not tau

use mca_config::Config;
use mca_cueing::hybrid::HybridController;
use mca_cueing::nmpc::{NmpcController, WarmStart};
use mca_cueing::Controller;
use mca_explicit::{build, LinearMpc};
use mca_implicit::{Mode, NmpcSettings, QpSolverKind};
use mca_scenarios::Scenario;
use mca_sim::faults::Faults;
use mca_sim::metrics::Summary;

fn run(c: &mut dyn Controller) -> Summary {
    let cfg = Config::default();
    let r = Scenario::MultiEvent { duration_s: 20.0 }
        .reference(cfg.platform.ts_s)
        .unwrap();
    let (_, s) =
        mca_sim::runner::run(&cfg, c, "multi-event", &r, &Faults::none(), |_, _, _| {}).unwrap();
    // every pinned figure was measured with every command inside the hard limits
    assert_eq!(s.steps, 2000);
    assert!(
        s.max_commanded_violation <= cfg.supervisor.tolerance,
        "a command broke a limit by {}",
        s.max_commanded_violation
    );
    s
}

fn settings(mode: Mode, qp: QpSolverKind) -> NmpcSettings {
    NmpcSettings {
        mode,
        qp_solver: qp,
        ..NmpcSettings::from_config(&Config::default().nmpc)
    }
}

/// `(rmse_long, rmse_lat, sqp iterations per step, qp iterations per step)`.
fn figures(s: &Summary) -> (f64, f64, f64, f64) {
    (
        s.rmse_long.unwrap(),
        s.rmse_lat.unwrap(),
        s.iterations.mean.unwrap(),
        s.qp_iterations.mean.unwrap(),
    )
}

fn assert_pinned(what: &str, got: (f64, f64, f64, f64), want: (f64, f64, f64, f64)) {
    eprintln!("PIN {what}: {got:?}");
    let ok = (got.0 - want.0).abs() <= 2e-6
        && (got.1 - want.1).abs() <= 2e-6
        && (got.2 - want.2).abs() <= 0.01
        && (got.3 - want.3).abs() <= 0.02 * want.3;
    if std::env::var("PIN_PRINT").is_err() {
        assert!(ok, "{what}: got {got:?}, pinned {want:?}");
    }
}

#[test]
fn multi_event_figures_are_kept() {
    let cfg = Config::default();
    let cases = [
        (Mode::Rti, QpSolverKind::Ipm, PIN_RTI_IPM),
        (Mode::Rti, QpSolverKind::ActiveSet, PIN_RTI_AS),
        (Mode::Rti, QpSolverKind::Auto, PIN_RTI_AUTO),
        (Mode::Sqp, QpSolverKind::Ipm, PIN_SQP_IPM),
        (Mode::Sqp, QpSolverKind::ActiveSet, PIN_SQP_AS),
    ];
    for (mode, qp, want) in cases {
        let mut c =
            NmpcController::new(&cfg.cueing(), settings(mode, qp), WarmStart::Shift).unwrap();
        let s = run(&mut c);
        assert_eq!(s.steps, 2000);
        assert!(
            s.max_commanded_violation <= cfg.supervisor.tolerance,
            "{mode:?} {qp:?}"
        );
        assert_pinned(&format!("{mode:?} {qp:?}"), figures(&s), want);
    }
}

#[test]
fn hybrid_figures_are_kept() {
    let cfg = Config::default();
    let table = build(&LinearMpc::paper(&cfg.model(), &cfg.explicit), &mut |_| {});
    let mut c = HybridController::new(
        &cfg.cueing(),
        settings(Mode::Sqp, QpSolverKind::Ipm),
        WarmStart::HybridFirst,
        table,
    )
    .unwrap();
    let s = run(&mut c);
    assert_pinned("hybrid-first sqp", figures(&s), PIN_HYBRID_FIRST_SQP);
    assert_eq!(s.explicit_misses, Some(PIN_HYBRID_MISSES));
}

/// The paper's experiment on its multi-event figure: SQP iterations per step of each warm start
/// (sqp, IPM, the hybrid controller), the figure the warm starts are compared by; one test per
/// strategy, so that they run side by side. Re-pinned with the globalised SQP (docs/decisions.md
/// D26; the figures before are beside each).
fn warm_start_iterations(strategy: WarmStart, want: f64) {
    let cfg = Config::default();
    let table = build(&LinearMpc::paper(&cfg.model(), &cfg.explicit), &mut |_| {});
    let settings = settings(Mode::Sqp, QpSolverKind::Ipm);
    let mut c = HybridController::new(&cfg.cueing(), settings, strategy, table).unwrap();
    let s = run(&mut c);
    let it = s.iterations.mean.unwrap();
    eprintln!("PIN {strategy}: {it}");
    if std::env::var("PIN_PRINT").is_err() {
        assert!(
            (it - want).abs() <= 0.01,
            "{strategy}: {it} iterations per step, pinned {want}"
        );
    }
}

#[test]
fn warm_start_cold_is_kept() {
    warm_start_iterations(WarmStart::Cold, 5.908); // was 10.7565, 5.941 before D31, 5.951 before D52
}

#[test]
fn warm_start_hold_first_is_kept() {
    warm_start_iterations(WarmStart::HoldFirst, 6.095); // was 8.983, 6.16 before D31, 6.167 before D52
}

#[test]
fn warm_start_hybrid_all_is_kept() {
    warm_start_iterations(WarmStart::HybridAll, 5.6065); // was 6.4645, 5.632 before D31, 5.6385 before D52
}

#[test]
fn warm_start_shift_is_kept() {
    warm_start_iterations(WarmStart::Shift, 2.5675); // was 2.4735, 2.6005 before D31, 2.6045 before D52
}

#[test]
fn table_region_counts_are_kept() {
    let t = build(
        &LinearMpc::paper(
            &mca_model::ModelConfig::default(),
            &mca_table::ExplicitConfig::default(),
        ),
        &mut |_| {},
    );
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

// measured on 2026-12-16 at commit "pinned figures" (2000 steps: the 20 s scenario without the
// step at t = 20 s, see `mca_scenarios::steps`)
// rti with the interior-point QP re-pinned on 2026-12-17 when the QP's constraints became
// two-sided bounds and rows (docs/decisions.md D24): its QPs stop at mu = 1e-4, so the
// rounding of the new sums moves them (was 0.192041325, 0.203408196, 1.0, 4.0765); the other
// figures did not move
// re-pinned when each QP left out the constraints no input can reach (docs/decisions.md D32):
// the same QP solutions, but the interior point's central path runs without their barrier
// terms, and rti's QPs stop at mu = 1e-4 on it (was 0.192030366, 0.203444453, 1.0, 4.094); the
// converged figures moved within their tolerances (sqp IPM 2.6045 to 2.607 SQP and 17.2815 to
// 17.258 QP iterations per step, RMSE by 2e-8), the active set's did not move
// re-pinned when rti's QPs came to stop at mu = 1e-3 (docs/decisions.md D41; was 0.192008781,
// 0.203459421, 1.0, 4.083): 23% fewer IPM iterations, RMSE +0.19% / -1.04%
// re-pinned when rti's QPs came to accept residuals at 100 times 1e-6 (docs/decisions.md D42;
// was 0.192366645, 0.201353012, 1.0, 3.124): 16% fewer IPM iterations, RMSE -0.06% / +0.18%
// re-pinned when the interior point's cold start became central at mu = 3e-3 (docs/decisions.md
// D52; was 0.192247129, 0.201721732, 1.0, 2.6265): 57% fewer IPM iterations in rti, RMSE
// -0.65% / +0.51%, 0.5% / 0.4% below the converged sqp's
const PIN_RTI_IPM: (f64, f64, f64, f64) = (0.190990347, 0.202743242, 1.0, 1.138);
const PIN_RTI_AS: (f64, f64, f64, f64) = (0.192025140, 0.203518128, 1.0, 3.531);
// the default solver choice of rti (docs/decisions.md D46, D48: the active set while its
// shifted working set held at most 100 rows, within 80 iterations a step, pinned at (0.192517374,
// 0.203505701, 1.0, 3.25) when it was made the default); since D52 the interior point's, the
// active set's row limit being 0
const PIN_RTI_AUTO: (f64, f64, f64, f64) = PIN_RTI_IPM;
// re-pinned with the SQP's globalisation (docs/decisions.md D26): sqp IPM was (0.191994139,
// 0.203506620, 2.4735, 19.975), active set (0.191994073, 0.203506802, 2.485, 5.6665), hybrid-first
// (0.191991137, 0.203508569, 6.28, 54.7935)
// re-pinned when the interior point's later QPs of one solve started from the last QP's
// multipliers (docs/decisions.md D31): sqp IPM was (0.191994145, 0.203506605, 2.6005, 20.9805),
// hybrid-first (0.191994185, 0.203506531, 5.563, 49.629); the active set's figures did not move
// re-pinned when the interior point's cold start became central (docs/decisions.md D52): sqp IPM
// was (0.191994103, 0.203506674, 2.6045, 17.2815), hybrid-first (0.191994035, 0.203506811,
// 5.5685, 43.6205): 23% and 10% fewer IPM iterations, RMSE within 8e-8; the active set's
// figures did not move
const PIN_SQP_IPM: (f64, f64, f64, f64) = (0.191994027, 0.203506655, 2.5675, 13.2475);
// D54's correction of an accepted full step near a solution (off by default) gives (0.191994070,
// 0.203506803, 2.2805, 6.461): 15% fewer SQP iterations, the correction QPs' iterations counted
const PIN_SQP_AS: (f64, f64, f64, f64) = (0.191994073, 0.203506798, 2.6805, 5.8635);
const PIN_HYBRID_FIRST_SQP: (f64, f64, f64, f64) = (0.191993973, 0.203506810, 5.532, 39.296);
const PIN_HYBRID_MISSES: usize = 0;
