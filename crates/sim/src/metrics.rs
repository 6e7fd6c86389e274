//! The figures of spec section 6.
//!
//! Definitions: RMSE `sqrt(mean((f - f_ref)^2))`; Pearson's correlation (`null` where either
//! signal is constant); mean and population standard deviation (divided by `n`); percentiles by
//! nearest rank (`p`-th: the `ceil(p n / 100)`-th smallest); the largest violation of any hard
//! limit over the closed-loop trajectory, each limit in its own SI unit (m, rad, m/s, ...).

use mca_cueing::StepStatus;
use mca_model::Constraints;
use serde::Serialize;

use crate::Trace;

/// Mean, standard deviation and maximum of a per-step count (`null` where it does not apply).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Mean.
    pub mean: Option<f64>,
    /// Population standard deviation.
    pub std: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

impl Stats {
    /// Of a sample; all `None` when empty.
    pub fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
        Self {
            mean: Some(mean),
            std: Some(var.sqrt()),
            max: v.iter().copied().reduce(f64::max),
        }
    }
}

/// Median, 99th percentile and maximum of the solve time, us.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: Option<f64>,
    /// 99th percentile.
    pub p99: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

/// The nearest-rank percentile `p` (0..=100) of a sample.
pub fn percentile(v: &[f64], p: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * s.len() as f64).ceil().max(1.0) as usize;
    Some(s[rank.min(s.len()) - 1])
}

/// Root mean square of `a - b`.
pub fn rmse(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.is_empty() || a.len() != b.len() {
        return None;
    }
    let s: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    Some((s / a.len() as f64).sqrt())
}

/// Pearson's correlation of `a` and `b`; `None` where either is constant.
pub fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() < 2 || a.len() != b.len() {
        return None;
    }
    let n = a.len() as f64;
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return None;
    }
    Some(sab / (saa * sbb).sqrt())
}

/// The run's summary: the keys of `summary.json` (scripts depend on them).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario label.
    pub scenario: String,
    /// Controller name.
    pub controller: String,
    /// Warm-start strategy, where the controller has one.
    pub strategy: Option<String>,
    /// Solver mode, where the controller has one.
    pub mode: Option<String>,
    /// Number of steps.
    pub steps: usize,
    /// RMSE of `f_long - f_ref_long`, m/s^2.
    pub rmse_long: Option<f64>,
    /// RMSE of `f_lat - f_ref_lat`, m/s^2.
    pub rmse_lat: Option<f64>,
    /// Pearson correlation of `f_long` and `f_ref_long`.
    pub corr_long: Option<f64>,
    /// Pearson correlation of `f_lat` and `f_ref_lat`.
    pub corr_lat: Option<f64>,
    /// Outer iterations per step.
    pub iterations: Stats,
    /// QP iterations per step.
    pub qp_iterations: Stats,
    /// Controller step time, us.
    pub solve_us: Percentiles,
    /// Largest violation of any hard limit, in the limit's own unit.
    pub max_violation: f64,
    /// Steps that hit the iteration cap.
    pub cap_hits: usize,
    /// Steps that hit the deadline or took longer than it.
    pub deadline_misses: usize,
    /// Steps whose parameter was outside every region of the explicit table (`null` without one).
    pub explicit_misses: Option<usize>,
    /// Steps whose command was clamped (not in `summary.json`).
    #[serde(skip)]
    pub clamped: usize,
    /// The limit with the largest violation (not in `summary.json`).
    #[serde(skip)]
    pub worst_constraint: Option<&'static str>,
}

/// What is needed to summarise a trace besides the trace.
#[derive(Clone, Debug)]
pub struct SummaryContext<'a> {
    /// Scenario label.
    pub scenario: &'a str,
    /// Controller name.
    pub controller: &'a str,
    /// Strategy.
    pub strategy: Option<&'a str>,
    /// Mode.
    pub mode: Option<&'a str>,
    /// Whether the controller uses an explicit table (`explicit_misses` is then a count).
    pub uses_table: bool,
    /// Real-time deadline per step, us.
    pub deadline_us: f64,
}

/// The summary of a trace.
pub fn summarize(trace: &Trace, cons: &Constraints, ctx: &SummaryContext) -> Summary {
    let col = |f: &dyn Fn(&crate::Row) -> f64| trace.rows.iter().map(f).collect::<Vec<f64>>();
    let (fl, frl) = (col(&|r| r.f[0]), col(&|r| r.f_ref[0]));
    let (fa, fra) = (col(&|r| r.f[1]), col(&|r| r.f_ref[1]));
    let iters: Vec<f64> = trace
        .rows
        .iter()
        .filter_map(|r| r.report.iterations.map(f64::from))
        .collect();
    let qp: Vec<f64> = trace
        .rows
        .iter()
        .filter_map(|r| r.report.qp_iterations.map(f64::from))
        .collect();
    let times = col(&|r| r.solve_us);
    let mut max_violation = 0.0f64;
    let mut worst = None;
    for r in &trace.rows {
        let (v, c) = cons.max_state_violation(&r.x);
        if v > max_violation || v.is_nan() {
            max_violation = v;
            worst = Some(c.name());
        }
        let vu = cons.max_input_violation(&r.u);
        if vu > max_violation || vu.is_nan() {
            max_violation = vu;
            worst = Some("input");
        }
    }
    let count = |p: &dyn Fn(&crate::Row) -> bool| trace.rows.iter().filter(|r| p(r)).count();
    Summary {
        scenario: ctx.scenario.to_owned(),
        controller: ctx.controller.to_owned(),
        strategy: ctx.strategy.map(str::to_owned),
        mode: ctx.mode.map(str::to_owned),
        steps: trace.rows.len(),
        rmse_long: rmse(&fl, &frl),
        rmse_lat: rmse(&fa, &fra),
        corr_long: pearson(&fl, &frl),
        corr_lat: pearson(&fa, &fra),
        iterations: Stats::of(&iters),
        qp_iterations: Stats::of(&qp),
        solve_us: Percentiles {
            p50: percentile(&times, 50.0),
            p99: percentile(&times, 99.0),
            max: percentile(&times, 100.0),
        },
        max_violation,
        cap_hits: count(&|r| r.report.status == StepStatus::MaxIterations),
        deadline_misses: count(&|r| {
            r.report.status == StepStatus::Deadline || r.solve_us > ctx.deadline_us
        }),
        explicit_misses: ctx.uses_table.then(|| count(&|r| r.report.explicit_miss)),
        clamped: count(&|r| r.report.clamped),
        worst_constraint: worst,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Row;
    use approx::assert_relative_eq;
    use mca_cueing::StepReport;
    use mca_model::{ix, Config, Input, Output, State};

    #[test]
    fn rmse_by_hand() {
        // errors 1, -1, 2, 0: sqrt((1 + 1 + 4 + 0) / 4) = sqrt(1.5)
        let r = rmse(&[1.0, 0.0, 3.0, 5.0], &[0.0, 1.0, 1.0, 5.0]).unwrap();
        assert_relative_eq!(r, 1.5f64.sqrt(), max_relative = 1e-15);
    }

    #[test]
    fn pearson_by_hand() {
        assert_relative_eq!(
            pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]).unwrap(),
            1.0,
            max_relative = 1e-15
        );
        assert_relative_eq!(
            pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap(),
            -1.0,
            max_relative = 1e-15
        );
        // x = (1,2,3,4), y = (1,3,2,4): cov = 4/4... sum dx dy = 4, sum dx^2 = 5, sum dy^2 = 5
        assert_relative_eq!(
            pearson(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]).unwrap(),
            0.8,
            max_relative = 1e-15
        );
        assert_eq!(pearson(&[1.0, 1.0], &[1.0, 2.0]), None);
    }

    #[test]
    fn percentiles_and_stats_by_hand() {
        let v: Vec<f64> = (1..=200).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), Some(100.0));
        assert_eq!(percentile(&v, 99.0), Some(198.0));
        assert_eq!(percentile(&v, 100.0), Some(200.0));
        assert_eq!(percentile(&[], 50.0), None);
        let s = Stats::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(s.mean, Some(5.0));
        assert_eq!(s.std, Some(2.0));
        assert_eq!(s.max, Some(9.0));
    }

    #[test]
    fn summary_counts_and_violation() {
        let cfg = Config::default();
        let cons = Constraints::new(&cfg);
        let mut rows = Vec::new();
        for k in 0..4 {
            let mut x = State::zeros();
            if k == 2 {
                x[ix::THETA_LONG] = 31f64.to_radians(); // 1 deg beyond 30 (braking tilt too)
            }
            let mut report = StepReport::simple(StepStatus::Converged, false);
            report.iterations = Some(k);
            if k == 3 {
                report.status = StepStatus::MaxIterations;
            }
            rows.push(Row {
                t: k as f64 * 0.01,
                f_ref: Output::new(1.0, 0.0),
                f: Output::new(0.0, 0.0),
                x,
                u: Input::zeros(),
                report,
                solve_us: [100.0, 20000.0, 50.0, 10.0][k as usize],
            });
        }
        let trace = Trace { ts: 0.01, rows };
        let ctx = SummaryContext {
            scenario: "s",
            controller: "c",
            strategy: None,
            mode: None,
            uses_table: false,
            deadline_us: 10_000.0,
        };
        let s = summarize(&trace, &cons, &ctx);
        assert_relative_eq!(s.max_violation, 1f64.to_radians(), max_relative = 1e-12);
        assert_eq!(s.worst_constraint, Some("theta_long"));
        assert_eq!(s.cap_hits, 1);
        assert_eq!(s.deadline_misses, 1);
        assert_eq!(s.explicit_misses, None);
        assert_eq!(s.rmse_long, Some(1.0));
        assert_eq!(s.corr_long, None);
        assert_eq!(s.iterations.mean, Some(1.5));
        assert_eq!(s.solve_us.p50, Some(50.0));
        let json: serde_json::Value = serde_json::to_value(&s).unwrap();
        let mut keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        keys.sort_unstable();
        let mut expected = vec![
            "scenario",
            "controller",
            "strategy",
            "mode",
            "steps",
            "rmse_long",
            "rmse_lat",
            "corr_long",
            "corr_lat",
            "iterations",
            "qp_iterations",
            "solve_us",
            "max_violation",
            "cap_hits",
            "deadline_misses",
            "explicit_misses",
        ];
        expected.sort_unstable();
        assert_eq!(keys, expected);
        assert!(json["explicit_misses"].is_null());
        assert!(json["iterations"]["mean"].is_number());
    }
}
