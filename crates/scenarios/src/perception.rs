//! The perception models (the otolith for specific force, the semicircular canals for rotation)
//! and the low-pass of drive logs.
//!
//! The otolith (Telban and Cardullo's form, as used in open NMPC cueing code) maps the specific
//! force the vehicle feels to the one the driver perceives:
//!
//! ```text
//! G(s) = K (1 + tau_a s) / ((1 + tau_L s) (1 + tau_s s)),   K = 0.4, tau_a = 10 s, tau_L = 5 s, tau_s = 0.016 s
//! ```
//!
//! What it does to the signal: a sustained specific force is perceived at `K` (0.4) of its size
//! (static gain); between `1/tau_L` (0.03 Hz) and `1/tau_s` (10 Hz), where every driving manoeuvre
//! lies, the lead and the lag cancel to a flat gain `K tau_a / tau_L` (0.8): transients are
//! perceived at twice the weight of a steady force, which then fades to 0.4 with the time constant
//! `tau_L`; above 10 Hz it falls off as `1/f` (vibrations are filtered). Both gains are below 1,
//! which also scales the car's accelerations into the platform's reach.
//!
//! Two discretisations at the step `T`: `exact` (zero-order hold, from the partial fractions
//! `G = c_L / (1 + tau_L s) + c_s / (1 + tau_s s)`: at the samples it equals the continuous
//! response to the input held over each step; the output at `t_k` depends on inputs before
//! `t_k` only, as for any strictly proper system) and `tustin` (the bilinear transform, a biquad
//! with feed-through).

use crate::config::{Discretisation, PerceptionConfig};

/// A second-order section `y = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) u`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    u1: f64,
    u2: f64,
    y1: f64,
    y2: f64,
}

impl Biquad {
    /// From its coefficients.
    pub fn new(b: [f64; 3], a: [f64; 2]) -> Self {
        Self {
            b,
            a,
            u1: 0.0,
            u2: 0.0,
            y1: 0.0,
            y2: 0.0,
        }
    }

    /// A second-order Butterworth low-pass with cut-off `fc` Hz at step `ts` (Tustin with the
    /// cut-off pre-warped, so the gain there is exactly `1/sqrt(2)`).
    pub fn butterworth_lowpass(fc: f64, ts: f64) -> Self {
        let w = (std::f64::consts::PI * fc * ts).tan();
        let q = std::f64::consts::SQRT_2;
        let n = 1.0 + q * w + w * w;
        let b0 = w * w / n;
        Self::new(
            [b0, 2.0 * b0, b0],
            [2.0 * (w * w - 1.0) / n, (1.0 - q * w + w * w) / n],
        )
    }

    /// One sample.
    pub fn step(&mut self, u: f64) -> f64 {
        let y = self.b[0] * u + self.b[1] * self.u1 + self.b[2] * self.u2
            - self.a[0] * self.y1
            - self.a[1] * self.y2;
        self.u2 = self.u1;
        self.u1 = u;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }

    /// Sets the state to the steady state of the constant input `u`.
    pub fn settle(&mut self, u: f64) {
        let gain = (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1]);
        self.u1 = u;
        self.u2 = u;
        self.y1 = gain * u;
        self.y2 = gain * u;
    }
}

/// Zero-phase low-pass (forward then backward through a Butterworth section, each pass started
/// settled at its first sample so the ends carry no start-up transient). Offline only: logs are
/// known in advance, and the forward-backward pass has no delay.
pub fn zero_phase_lowpass(x: &[f64], fc: f64, ts: f64) -> Vec<f64> {
    let Some(&first) = x.first() else {
        return Vec::new();
    };
    let mut f = Biquad::butterworth_lowpass(fc, ts);
    f.settle(first);
    let mut y: Vec<f64> = x.iter().map(|&v| f.step(v)).collect();
    let last = *y.last().unwrap_or(&first);
    let mut f = Biquad::butterworth_lowpass(fc, ts);
    f.settle(last);
    for v in y.iter_mut().rev() {
        *v = f.step(*v);
    }
    y
}

/// The otolith model, discretised.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Otolith {
    /// Zero-order hold: two first-order modes `y_i+ = phi_i y_i + c_i (1 - phi_i) u`, `y = sum y_i`.
    Exact {
        /// Pole factors `exp(-T / tau)` of the `tau_L` and `tau_s` modes.
        phi: [f64; 2],
        /// Residues `c_L, c_s` (they sum to `K`).
        c: [f64; 2],
        /// Mode states.
        y: [f64; 2],
        /// Extra scale.
        scale: f64,
    },
    /// Tustin: a biquad.
    Tustin {
        /// The section.
        f: Biquad,
        /// Extra scale.
        scale: f64,
    },
}

impl Otolith {
    /// The model of `cfg` at step `ts` (a validated config: `tau_L != tau_s`).
    pub fn new(cfg: &PerceptionConfig, ts: f64) -> Self {
        let (k, ta, tl, tsh) = (cfg.k, cfg.tau_a_s, cfg.tau_l_s, cfg.tau_s_s);
        match cfg.discretisation {
            Discretisation::Exact => Self::Exact {
                phi: [(-ts / tl).exp(), (-ts / tsh).exp()],
                c: [k * (tl - ta) / (tl - tsh), k * (ta - tsh) / (tl - tsh)],
                y: [0.0; 2],
                scale: cfg.scale,
            },
            Discretisation::Tustin => {
                let c = 2.0 / ts;
                let a0 = 1.0 + (tl + tsh) * c + tl * tsh * c * c;
                let b = [
                    k * (1.0 + ta * c) / a0,
                    2.0 * k / a0,
                    k * (1.0 - ta * c) / a0,
                ];
                let a = [
                    (2.0 - 2.0 * tl * tsh * c * c) / a0,
                    (1.0 - (tl + tsh) * c + tl * tsh * c * c) / a0,
                ];
                Self::Tustin {
                    f: Biquad::new(b, a),
                    scale: cfg.scale,
                }
            }
        }
    }

    /// One sample of specific force in, the perceived one (times `scale`) out.
    pub fn step(&mut self, u: f64) -> f64 {
        match self {
            Self::Exact { phi, c, y, scale } => {
                let out = y[0] + y[1];
                for i in 0..2 {
                    y[i] = phi[i] * y[i] + c[i] * (1.0 - phi[i]) * u;
                }
                *scale * out
            }
            Self::Tustin { f, scale } => *scale * f.step(u),
        }
    }

    /// A whole signal from rest.
    pub fn filter(mut self, x: &[f64]) -> Vec<f64> {
        x.iter().map(|&v| self.step(v)).collect()
    }
}

/// `|G(j omega)|` of the continuous model (without the extra scale).
pub fn otolith_gain(cfg: &PerceptionConfig, omega: f64) -> f64 {
    let m = |tau: f64| (1.0 + (tau * omega).powi(2)).sqrt();
    cfg.k * m(cfg.tau_a_s) / (m(cfg.tau_l_s) * m(cfg.tau_s_s))
}

/// The semicircular canals' model of the perception of rotation (the yaw reference's pre-filter,
/// as the otolith is the specific force's):
///
/// ```text
/// G(s) = tau_a tau_L s^2 / ((1 + tau_a s) (1 + tau_L s)),   tau_a = 80 s (adaptation), tau_L = 5.73 s
/// ```
///
/// A rate held for long is no longer felt (static gain 0: the canals adapt); above `1/tau_L`
/// (0.03 Hz) a change of rate is felt as it is (gain 1). Discretised exactly for an input held
/// over each step (zero-order hold): with `a = 1/tau_a`, `b = 1/tau_L`,
/// `G = 1 + a^2 / (b - a) / (s + a) - b^2 / (b - a) / (s + b)`, the feed-through and two
/// first-order modes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Canal {
    /// Pole factors `exp(-T p)` of the `a` and `b` modes.
    phi: [f64; 2],
    /// Each mode's response to a held unit input over one step: `r (1 - phi) / p`.
    gain: [f64; 2],
    /// Mode states.
    y: [f64; 2],
}

impl Canal {
    /// The model of the time constants `tau_a` (adaptation) and `tau_l`, s, at the step `ts`;
    /// `None` where they are not finite and positive, or equal (the partial fractions need two
    /// poles).
    pub fn new(tau_a: f64, tau_l: f64, ts: f64) -> Option<Self> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !(ok(tau_a) && ok(tau_l) && ok(ts)) || tau_a == tau_l {
            return None;
        }
        let (a, b) = (1.0 / tau_a, 1.0 / tau_l);
        let r = [a * a / (b - a), -b * b / (b - a)];
        let p = [a, b];
        let phi = [(-ts * a).exp(), (-ts * b).exp()];
        Some(Self {
            phi,
            // (1 - exp(-p T)) / p by expm1, for accuracy at small p T
            gain: [
                r[0] * -(-ts * p[0]).exp_m1() / p[0],
                r[1] * -(-ts * p[1]).exp_m1() / p[1],
            ],
            y: [0.0; 2],
        })
    }

    /// One sample of angular rate in (rad/s), the perceived one out: the feed-through of this
    /// sample and the modes' response to the samples before.
    pub fn step(&mut self, u: f64) -> f64 {
        let out = u + self.y[0] + self.y[1];
        for i in 0..2 {
            self.y[i] = self.phi[i] * self.y[i] + self.gain[i] * u;
        }
        out
    }

    /// A whole signal from rest.
    pub fn filter(mut self, x: &[f64]) -> Vec<f64> {
        x.iter().map(|&v| self.step(v)).collect()
    }
}

/// `|G(j omega)|` of the continuous canal model.
pub fn canal_gain(tau_a: f64, tau_l: f64, omega: f64) -> f64 {
    let m = |tau: f64| (1.0 + (tau * omega).powi(2)).sqrt();
    tau_a * tau_l * omega * omega / (m(tau_a) * m(tau_l))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn cfg(d: Discretisation) -> PerceptionConfig {
        PerceptionConfig {
            discretisation: d,
            ..PerceptionConfig::default()
        }
    }

    /// The amplitude of the filter's steady response to a unit sine of `f` Hz.
    fn measured_gain(d: Discretisation, f: f64) -> f64 {
        let ts = 0.01;
        let c = cfg(d);
        // settle for 8 tau_L, then measure over whole periods
        let settle = (8.0 * c.tau_l_s / ts) as usize;
        let periods = (4.0 / (f * ts)).round() as usize;
        let x: Vec<f64> = (0..settle + periods)
            .map(|k| (2.0 * PI * f * k as f64 * ts).sin())
            .collect();
        let y = Otolith::new(&c, ts).filter(&x);
        y[settle..].iter().fold(0.0f64, |m, v| m.max(v.abs()))
    }

    #[test]
    fn static_gain_is_k() {
        for d in [Discretisation::Exact, Discretisation::Tustin] {
            let c = cfg(d);
            let y = Otolith::new(&c, 0.01).filter(&vec![1.0; 20_000]);
            let last = *y.last().unwrap();
            assert!((last - c.k).abs() < 1e-9, "{d:?}: {last}");
        }
    }

    /// Between 1/tau_L and 1/tau_s the gain is K tau_a / tau_L (0.8), within the continuous
    /// model's own distance from that asymptote (under 1% at 0.5 Hz).
    #[test]
    fn mid_band_gain_is_k_tau_a_over_tau_l() {
        let c = PerceptionConfig::default();
        let hf = c.k * c.tau_a_s / c.tau_l_s;
        assert!((hf - 0.8).abs() < 1e-12);
        let f = 0.5;
        let exact = otolith_gain(&c, 2.0 * PI * f);
        assert!((exact - hf).abs() < 0.01 * hf, "{exact}");
        for d in [Discretisation::Exact, Discretisation::Tustin] {
            let g = measured_gain(d, f);
            assert!((g - exact).abs() < 2e-3 * exact, "{d:?}: {g} vs {exact}");
        }
        // and it falls off above 1/tau_s
        assert!(otolith_gain(&c, 2.0 * PI * 50.0) < 0.25 * hf);
    }

    #[test]
    fn scale_multiplies_the_output() {
        let mut c = cfg(Discretisation::Exact);
        c.scale = 0.5;
        let y = Otolith::new(&c, 0.01).filter(&vec![1.0; 20_000]);
        assert!((y.last().unwrap() - 0.2).abs() < 1e-9);
    }

    #[test]
    fn zero_phase_lowpass_keeps_slow_signals_and_removes_fast_ones() {
        let ts = 0.01;
        let x: Vec<f64> = (0..4000)
            .map(|k| {
                let t = k as f64 * ts;
                (2.0 * PI * 0.2 * t).sin() + 0.5 * (2.0 * PI * 20.0 * t).sin()
            })
            .collect();
        let y = zero_phase_lowpass(&x, 2.0, ts);
        // mid-signal: the 0.2 Hz part passes without delay, the 20 Hz part is gone
        for (k, v) in y.iter().enumerate().take(3000).skip(1000) {
            let slow = (2.0 * PI * 0.2 * k as f64 * ts).sin();
            assert!((v - slow).abs() < 0.01, "k {k}: {v} vs {slow}");
        }
    }

    /// The canals' step response at the samples equals the continuous one,
    /// `y(t) = (a exp(-a t) - b exp(-b t)) / (a - b)` with `a = 1/tau_a`, `b = 1/tau_L` (a step
    /// held is a held input: the discretisation is exact), and a held rate fades to nothing.
    #[test]
    fn canal_step_response_is_the_closed_form() {
        let (ta, tl, ts) = (80.0, 5.73, 0.01);
        let (a, b) = (1.0 / ta, 1.0 / tl);
        let y = Canal::new(ta, tl, ts).unwrap().filter(&vec![1.0; 100_000]);
        for (k, v) in y.iter().enumerate().step_by(997) {
            let t = k as f64 * ts;
            let want = (a * (-a * t).exp() - b * (-b * t).exp()) / (a - b);
            assert!((v - want).abs() < 1e-12, "t = {t}: {v} against {want}");
        }
        assert!((y[0] - 1.0).abs() < 1e-15, "a step is felt at once");
        // after 1000 s (12.5 tau_a) of a held rate, a/(b - a) e^{-12.5}, 3e-7, is left
        assert!(y.last().unwrap().abs() < 1e-6);
    }

    /// The canals' steady gain to a sine is the continuous model's: about 1 at a yaw manoeuvre's
    /// 0.2 Hz, and small at 0.002 Hz, where a slow turn is not felt.
    #[test]
    fn canal_gain_matches_the_continuous_model() {
        let (ta, tl, ts) = (80.0, 5.73, 0.01);
        for f in [0.2, 0.02] {
            let omega = 2.0 * PI * f;
            // settle for 8 tau_a, then measure over four periods
            let settle = (8.0 * ta / ts) as usize;
            let periods = (4.0 / (f * ts)).round() as usize;
            let x: Vec<f64> = (0..settle + periods)
                .map(|k| (omega * k as f64 * ts).sin())
                .collect();
            let y = Canal::new(ta, tl, ts).unwrap().filter(&x);
            let g = y[settle..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let want = canal_gain(ta, tl, omega);
            assert!((g - want).abs() < 2e-3 * want, "{f} Hz: {g} against {want}");
        }
        assert!((canal_gain(ta, tl, 2.0 * PI * 0.2) - 1.0).abs() < 0.02);
        assert!(canal_gain(ta, tl, 2.0 * PI * 0.002) < 0.1);
        assert!(Canal::new(5.0, 5.0, ts).is_none());
        assert!(Canal::new(f64::NAN, 5.0, ts).is_none());
    }
}
