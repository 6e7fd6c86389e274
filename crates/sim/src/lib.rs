//! # mca-sim: closed-loop simulation
//!
//! The plant is the 12-state model itself, discretised exactly, starting at rest (spec section 5).
//! Each step `k` at `t_k = k Ts`: the controller sees `x_k` and the reference from `t_k` on, and
//! commands `u_k`; the recorder stores `t_k`, the reference, the achieved specific force
//! `y(x_k)`, `x_k`, `u_k`, the step report and the wall-clock time of the controller's step; the
//! plant moves to `x_{k+1} = Ad x_k + Bd u_k`.
//!
//! [`metrics::Summary`] holds the figures of spec section 6.
//!
//! ```
//! use mca_cueing::washout::ClassicalWashout;
//! use mca_model::{Config, PlatformModel, State};
//! use mca_scenarios::Scenario;
//! let cfg = Config::default();
//! let r = Scenario::Step { amplitude: 1.0, duration_s: 2.0 }.reference(0.01).unwrap();
//! let mut c = ClassicalWashout::new(&cfg);
//! let trace = mca_sim::simulate(&mut c, &PlatformModel::new(&cfg), &r, State::zeros(), 50, |_| {});
//! assert_eq!(trace.rows.len(), 201);
//! ```
#![warn(missing_docs)]

pub mod metrics;
pub mod trace;

use std::time::Instant;

use mca_cueing::{Controller, StepReport};
use mca_model::{Input, Output, PlatformModel, State};
use mca_scenarios::Reference;

pub use metrics::Summary;
pub use trace::Trace;

/// One recorded step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// Time, s.
    pub t: f64,
    /// Reference specific force, m/s^2.
    pub f_ref: Output,
    /// Achieved specific force `y(x_k)`, m/s^2.
    pub f: Output,
    /// Measured state.
    pub x: State,
    /// Command sent.
    pub u: Input,
    /// The controller's report.
    pub report: StepReport,
    /// Wall-clock time of the controller's step, us.
    pub solve_us: f64,
}

/// Runs `controller` in closed loop over the whole reference, starting from `x0`.
///
/// `preview` is how many future samples the controller is shown besides the current one (the
/// horizon); `on_step` is called after every step with its index (for a progress bar).
pub fn simulate(
    controller: &mut dyn Controller,
    model: &PlatformModel,
    reference: &Reference,
    x0: State,
    preview: usize,
    mut on_step: impl FnMut(usize),
) -> Trace {
    let n = reference.len();
    let mut rows = Vec::with_capacity(n);
    let mut x = x0;
    let mut u = Input::zeros();
    for k in 0..n {
        let end = (k + preview + 1).min(n);
        let window = &reference.samples[k..end];
        let start = Instant::now();
        let report = controller.step(&x, window, &mut u);
        let solve_us = start.elapsed().as_secs_f64() * 1e6;
        rows.push(Row {
            t: k as f64 * reference.ts,
            f_ref: reference.samples[k],
            f: model.output(&x),
            x,
            u,
            report,
            solve_us,
        });
        x = model.step(&x, &u);
        on_step(k);
    }
    Trace {
        ts: reference.ts,
        rows,
    }
}
