//! The input guard: what the reference passes through before any controller sees it.

use crate::config::GuardConfig;
use mca_model::{iy, Dof, Output};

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
    /// The yaw rate's bound and largest change a step, rad/s (6-DoF).
    max_yaw: f64,
    max_yaw_step: f64,
    /// The channels that are cued: the others are 0 (heave and yaw in 4-DoF).
    dof: Dof,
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
            max_yaw: g.max_yaw_rate_deg_s.to_radians(),
            max_yaw_step: g.max_yaw_accel_deg_s2.to_radians() * ts,
            dof: Dof::Four,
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

    /// The guard of the channels `dof` cues (the others' samples become 0).
    pub fn with_dof(mut self, dof: Dof) -> Self {
        self.dof = dof;
        self
    }

    /// Steps in a row whose sample was not finite.
    pub fn bad_steps(&self) -> usize {
        self.bad_steps
    }

    /// The guarded value of this step's sample `r`.
    pub fn filter(&mut self, r: &Output) -> (Output, GuardFlags) {
        let mut flags = GuardFlags::default();
        let ny = self.dof.ny();
        let mut r = *r;
        r.as_mut_slice()[ny..].fill(0.0);
        let finite = r.iter().all(|v| v.is_finite());
        let mut v = if finite {
            self.bad_steps = 0;
            r
        } else {
            flags.replaced = true;
            self.bad_steps += 1;
            if self.bad_steps <= self.hold_steps {
                self.last
            } else {
                self.last * self.decay
            }
        };
        let bound = |i: usize| {
            if i == iy::OMEGA_YAW {
                (self.max_yaw, self.max_yaw_step)
            } else {
                (self.max, self.max_step)
            }
        };
        for (i, c) in v.iter_mut().enumerate() {
            let max = bound(i).0;
            if c.abs() > max {
                *c = c.signum() * max;
                flags.clipped = true;
            }
        }
        if self.started {
            for i in 0..ny {
                let max_step = bound(i).1;
                let d = v[i] - self.last[i];
                if d.abs() > max_step {
                    v[i] = self.last[i] + d.signum() * max_step;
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
