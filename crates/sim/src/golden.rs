//! Golden traces: runs whose every step is kept in `crates/sim/tests/golden/` and compared step
//! by step, so that a change of behaviour shows where it happens, not only in a mean.
//!
//! Written by `mca golden --out crates/sim/tests/golden` (after a change that is meant, with
//! its reason in `docs/decisions.md`), read by the test `golden`. The cases: multi-event in
//! rti and sqp with each QP choice, the warm starts of the paper's comparison in sqp (shift,
//! cold, hold-first, hybrid-first, hybrid-all), the washout filter, and the first 30 s of the
//! Hockenheim lap in rti.
//!
//! # Tolerances, and why
//!
//! - every force, state and input within `1e-6 + 1e-6 |v|` in its SI unit: the same algorithm
//!   with its sums reordered (another compiler, another CPU's fused multiply-add) moves a value
//!   by about 1e-9; a changed iterate or QP stop moves it by 1e-5 and more;
//! - the fallback rung and the supervisor's state equal on every step (a decision, not a
//!   number);
//! - the SQP and QP iteration counts equal on at least 99% of the steps, and the QP iterations
//!   summed within 2%: a QP that stops one iteration sooner on a reordered sum changes its count
//!   and nothing else of the step.

use std::io::Write;

use mca_config::Config;
use mca_cueing::nmpc::WarmStart;
use mca_cueing::{Controller, ControllerKind, ControllerSpec};
use mca_implicit::{Mode, QpSolverKind};
use mca_scenarios::{Scenario, ScenarioParams};

use crate::faults::Faults;
use crate::Trace;

/// A golden case.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    /// Its file's name, without `.csv`.
    pub name: &'static str,
    /// The scenario, by name.
    pub scenario: &'static str,
    /// Its duration, s (`None`: the scenario's own).
    pub duration_s: Option<f64>,
    /// The controller.
    pub spec: ControllerSpec,
}

fn nmpc(mode: Mode, qp: QpSolverKind) -> ControllerSpec {
    ControllerSpec {
        mode: Some(mode),
        qp: Some(qp),
        ..ControllerSpec::of(ControllerKind::Nmpc)
    }
}

/// The cases, on the built-in configuration.
pub fn cases() -> Vec<Case> {
    let me = |name, spec| Case {
        name,
        scenario: "multi-event",
        duration_s: None,
        spec,
    };
    vec![
        me("multi-event-rti-ipm", nmpc(Mode::Rti, QpSolverKind::Ipm)),
        me(
            "multi-event-rti-active-set",
            nmpc(Mode::Rti, QpSolverKind::ActiveSet),
        ),
        me("multi-event-rti-auto", nmpc(Mode::Rti, QpSolverKind::Auto)),
        me("multi-event-sqp-ipm", nmpc(Mode::Sqp, QpSolverKind::Ipm)),
        me(
            "multi-event-sqp-active-set",
            nmpc(Mode::Sqp, QpSolverKind::ActiveSet),
        ),
        me("multi-event-sqp-auto", nmpc(Mode::Sqp, QpSolverKind::Auto)),
        me(
            "multi-event-hybrid-first-sqp",
            ControllerSpec {
                kind: ControllerKind::Hybrid,
                strategy: WarmStart::HybridFirst,
                ..nmpc(Mode::Sqp, QpSolverKind::Ipm)
            },
        ),
        me(
            "multi-event-hybrid-all-sqp",
            ControllerSpec {
                kind: ControllerKind::Hybrid,
                strategy: WarmStart::HybridAll,
                ..nmpc(Mode::Sqp, QpSolverKind::Ipm)
            },
        ),
        me(
            "multi-event-cold-sqp",
            ControllerSpec {
                strategy: WarmStart::Cold,
                ..nmpc(Mode::Sqp, QpSolverKind::Ipm)
            },
        ),
        me(
            "multi-event-hold-first-sqp",
            ControllerSpec {
                strategy: WarmStart::HoldFirst,
                ..nmpc(Mode::Sqp, QpSolverKind::Ipm)
            },
        ),
        me(
            "multi-event-washout",
            ControllerSpec::of(ControllerKind::Washout),
        ),
        Case {
            name: "hockenheim-30s-rti",
            scenario: "hockenheim",
            duration_s: Some(30.0),
            spec: nmpc(Mode::Rti, QpSolverKind::Auto),
        },
    ]
}

/// Runs `case` on the built-in configuration; `table` for the hybrid case (the configuration's
/// explicit table).
pub fn run(case: &Case, table: Option<mca_table::Table>) -> Result<Trace, String> {
    let cfg = Config::default();
    let params = ScenarioParams {
        duration: case.duration_s,
        ..ScenarioParams::default()
    };
    let sc = Scenario::parse(case.scenario, &params).map_err(|e| e.to_string())?;
    let reference = sc
        .reference_for(&cfg.scenario())
        .map_err(|e| e.to_string())?;
    let mut c: Box<dyn Controller + Send> = case
        .spec
        .build(&cfg.cueing(), table)
        .map_err(|e| e.to_string())?;
    let (trace, _) = crate::runner::run(
        &cfg,
        c.as_mut(),
        case.name,
        &reference,
        &Faults::none(),
        |_, _, _| {},
    )
    .map_err(|e| e.to_string())?;
    Ok(trace)
}

/// The numbers a golden file keeps of a step, by column: the forces, the positions and tilts,
/// the inputs.
const VALUES: [&str; 12] = [
    "f_ref_long",
    "f_ref_lat",
    "f_long",
    "f_lat",
    "s_long",
    "s_lat",
    "theta_long",
    "theta_lat",
    "u_long_tran",
    "u_long_rot",
    "u_lat_tran",
    "u_lat_rot",
];

fn values(trace: &Trace) -> Vec<[f64; 12]> {
    use mca_model::ix;
    trace
        .rows
        .iter()
        .map(|r| {
            [
                r.f_ref[0],
                r.f_ref[1],
                r.f[0],
                r.f[1],
                r.x[ix::S_LONG],
                r.x[ix::S_LAT],
                r.x[ix::THETA_LONG],
                r.x[ix::THETA_LAT],
                r.u[0],
                r.u[1],
                r.u[2],
                r.u[3],
            ]
        })
        .collect()
}

/// Writes the golden file of `trace`: `t`, the forces, positions, tilts and inputs, `iterations,qp_iterations,fallback,
/// supervisor`.
pub fn write<W: Write>(trace: &Trace, w: W) -> csv::Result<()> {
    let mut out = csv::Writer::from_writer(w);
    let mut head = vec!["t"];
    head.extend(VALUES);
    head.extend(["iterations", "qp_iterations", "fallback", "supervisor"]);
    out.write_record(&head)?;
    for (r, v) in trace.rows.iter().zip(values(trace)) {
        let mut rec = vec![format!("{:.4}", r.t)];
        // eight digits: a hundredth of the tolerance
        rec.extend(v.iter().map(|x| format!("{x:.7e}")));
        let opt = |v: Option<u32>| v.map(|v| v.to_string()).unwrap_or_default();
        rec.push(opt(r.report.iterations));
        rec.push(opt(r.report.qp_iterations));
        rec.push(r.rung.as_str().into());
        rec.push(r.state.as_str().into());
        out.write_record(&rec)?;
    }
    out.flush()?;
    Ok(())
}

/// How a run compares with its golden file.
#[derive(Clone, Debug, Default)]
pub struct Comparison {
    /// Steps compared.
    pub steps: usize,
    /// The largest difference of a value over its tolerance (at most 1 passes), its column and
    /// time.
    pub worst: (f64, &'static str, f64),
    /// Steps whose rung or supervisor state differ (the first's time).
    pub decisions: (usize, f64),
    /// Steps whose iteration counts differ.
    pub iteration_steps: usize,
    /// QP iterations summed: run, golden.
    pub qp_iterations: (u64, u64),
}

impl Comparison {
    /// Whether it passes the module's tolerances; what failed, if not.
    pub fn verdict(&self) -> Result<(), String> {
        let mut bad = Vec::new();
        if self.worst.0 > 1.0 {
            bad.push(format!(
                "{} at t = {} s off by {:.3} times its tolerance",
                self.worst.1, self.worst.2, self.worst.0
            ));
        }
        if self.decisions.0 > 0 {
            bad.push(format!(
                "{} steps with another rung or supervisor state, the first at t = {} s",
                self.decisions.0, self.decisions.1
            ));
        }
        if self.iteration_steps * 100 > self.steps {
            bad.push(format!(
                "iteration counts differ on {} of {} steps",
                self.iteration_steps, self.steps
            ));
        }
        let (a, b) = self.qp_iterations;
        if (a as f64 - b as f64).abs() > 0.02 * b as f64 {
            bad.push(format!("{a} QP iterations against {b}"));
        }
        if bad.is_empty() {
            Ok(())
        } else {
            Err(bad.join("; "))
        }
    }
}

/// Compares `trace` with the golden file's text; an error where the file does not parse or
/// its steps are not the run's.
pub fn compare(trace: &Trace, golden: &str) -> Result<Comparison, String> {
    let mut rd = csv::Reader::from_reader(golden.as_bytes());
    let rows: Vec<csv::StringRecord> = rd
        .records()
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    if rows.len() != trace.rows.len() {
        return Err(format!(
            "{} steps in the golden file, {} in the run",
            rows.len(),
            trace.rows.len()
        ));
    }
    let mut c = Comparison {
        steps: rows.len(),
        ..Comparison::default()
    };
    let num = |s: &str| s.parse::<f64>().map_err(|e| format!("`{s}`: {e}"));
    for ((g, r), v) in rows.iter().zip(&trace.rows).zip(values(trace)) {
        for (i, col) in VALUES.iter().enumerate() {
            let want = num(&g[1 + i])?;
            let tol = 1e-6 + 1e-6 * want.abs();
            // a NaN on either side is as far off as can be
            let off = match (v[i] - want).abs() / tol {
                o if o.is_nan() => f64::INFINITY,
                o => o,
            };
            if off > c.worst.0 {
                c.worst = (off, col, r.t);
            }
        }
        let k = 1 + VALUES.len();
        let count = |s: &str| s.parse::<u32>().ok();
        if (count(&g[k]), count(&g[k + 1])) != (r.report.iterations, r.report.qp_iterations) {
            c.iteration_steps += 1;
        }
        c.qp_iterations.0 += u64::from(r.report.qp_iterations.unwrap_or(0));
        c.qp_iterations.1 += u64::from(count(&g[k + 1]).unwrap_or(0));
        if &g[k + 2] != r.rung.as_str() || &g[k + 3] != r.state.as_str() {
            if c.decisions.0 == 0 {
                c.decisions.1 = r.t;
            }
            c.decisions.0 += 1;
        }
    }
    Ok(c)
}
