//! The input guard: what the reference passes through before any controller sees it.

use crate::config::GuardConfig;
use mca_model::Output;

/// What the input guard did to this step's reference sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GuardFlags {
    /// A non-finite value was replaced.
    pub replaced: bool,
    /// A value beyond the plausible bound was clipped.
    pub clipped: bool,
    /// A jump beyond the rate bound was limited.
    pub rate_limited: bool,
}

/// The guard on the reference (see [`GuardConfig`]): each sample of the current time passes
/// through it once per step.
#[derive(Clone, Debug)]
pub struct InputGuard {
    pub(super) max: f64,
    max_step: f64,
    hold_steps: usize,
    decay: f64,
    lowpass: Option<f64>,
    last: Output,
    filtered: Output,
    bad_steps: usize,
    started: bool,
}

impl InputGuard {
    /// The guard of a configuration.
    pub fn new(g: &GuardConfig, ts: f64) -> Self {
        Self {
            max: g.max_mps2,
            max_step: g.max_rate_mps3 * ts,
            hold_steps: (g.hold_s / ts).round() as usize,
            decay: (-ts / g.decay_s).exp(),
            lowpass: (g.lowpass_hz > 0.0)
                .then(|| -(-2.0 * std::f64::consts::PI * g.lowpass_hz * ts).exp_m1()),
            last: Output::zeros(),
            filtered: Output::zeros(),
            bad_steps: 0,
            started: false,
        }
    }

    /// Steps in a row whose sample was not finite.
    pub fn bad_steps(&self) -> usize {
        self.bad_steps
    }

    /// The guarded value of this step's sample `r`.
    pub fn filter(&mut self, r: &Output) -> (Output, GuardFlags) {
        let mut flags = GuardFlags::default();
        let finite = r.iter().all(|v| v.is_finite());
        let mut v = if finite {
            self.bad_steps = 0;
            *r
        } else {
            flags.replaced = true;
            self.bad_steps += 1;
            if self.bad_steps <= self.hold_steps {
                self.last
            } else {
                self.last * self.decay
            }
        };
        for c in v.iter_mut() {
            if c.abs() > self.max {
                *c = c.signum() * self.max;
                flags.clipped = true;
            }
        }
        if self.started {
            for i in 0..2 {
                let d = v[i] - self.last[i];
                if d.abs() > self.max_step {
                    v[i] = self.last[i] + d.signum() * self.max_step;
                    flags.rate_limited = true;
                }
            }
        }
        self.started = true;
        self.last = v;
        let out = match self.lowpass {
            Some(k) => {
                self.filtered += (v - self.filtered) * k;
                self.filtered
            }
            None => v,
        };
        (out, flags)
    }

    /// Back to the start (zero history).
    pub fn reset(&mut self) {
        self.last = Output::zeros();
        self.filtered = Output::zeros();
        self.bad_steps = 0;
        self.started = false;
    }
}
