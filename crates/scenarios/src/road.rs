//! A road's vertical profile and what it does to the car: the source of the heave channel's
//! reference on track drives.
//!
//! The profile is a random road of an ISO 8608 class: its displacement power spectral density is
//! `Gd(n) = Gd(n0) (n / n0)^-2` over the spatial frequency `n` (cycles/m), `n0 = 0.1`, with
//! `Gd(n0)` the class's geometric mean (A 16e-6 m^3, each class after it four times the one
//! before). It is drawn as a sum of cosines at equally spaced frequencies between `n_min` and
//! `n_max`, each of the amplitude `sqrt(2 Gd(n_i) dn)` the spectrum gives and a random phase, so
//! that its variance is the spectrum's integral over the band.
//!
//! The car is a quarter-car: the sprung mass on the suspension's spring and damper, the wheel on
//! the tyre's spring, the road under it. Its state `(z_s, v_s, z_u, v_u)` moves under the road's
//! height as an input held over each step, discretised exactly (the matrix exponential of the
//! augmented system); the output is the sprung mass's vertical acceleration, what the driver
//! feels of the road.

use nalgebra::{Matrix4, Matrix5, Vector4};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// The ISO 8608 reference spatial frequency, cycles/m.
pub const ISO_N0: f64 = 0.1;

/// The lowest spatial frequency of a track's road profile, cycles/m (a 100 m wave: longer ones
/// are the track's own elevation, which the car follows without feeling it).
pub const ROAD_N_MIN: f64 = 0.01;
/// The highest, cycles/m (a 0.33 m wave: shorter ones the tyre's contact patch smooths out).
pub const ROAD_N_MAX: f64 = 3.0;
/// The components of a track's road profile.
pub const ROAD_COMPONENTS: usize = 600;

/// `Gd(n0)` of an ISO 8608 class, m^3 (`'A'` to `'H'`, the class's geometric mean); `None` for
/// another letter.
pub fn iso_8608_gd(class: char) -> Option<f64> {
    let i = "ABCDEFGH".find(class.to_ascii_uppercase())?;
    Some(16e-6 * 4f64.powi(i as i32))
}

/// A road profile: a sum of cosines (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct RoadProfile {
    /// Per component: spatial frequency (cycles/m), amplitude (m), phase (rad); the
    /// frequencies equally spaced, `n_first + i dn`.
    components: Vec<(f64, f64, f64)>,
    n_first: f64,
    dn: f64,
}

/// Components between two phasors computed directly in [`RoadProfile::heights`]: the product
/// recurrence between them drifts by about one rounding per component.
const ANCHOR_EVERY: usize = 32;

impl RoadProfile {
    /// A random road of the class's `Gd(n0)` (m^3) between `n_min` and `n_max` (cycles/m) in
    /// `count` components, drawn from `seed`; `None` where the band or the count is empty or a
    /// value not finite and positive.
    pub fn iso_8608(gd_n0: f64, n_min: f64, n_max: f64, count: usize, seed: u64) -> Option<Self> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !(ok(gd_n0) && ok(n_min) && ok(n_max)) || n_max <= n_min || count == 0 {
            return None;
        }
        let mut rng = StdRng::seed_from_u64(seed);
        let dn = (n_max - n_min) / count as f64;
        let components = (0..count)
            .map(|i| {
                let n = n_min + (i as f64 + 0.5) * dn;
                let gd = gd_n0 * (n / ISO_N0).powi(-2);
                let phase = rng.random_range(0.0..std::f64::consts::TAU);
                (n, (2.0 * gd * dn).sqrt(), phase)
            })
            .collect();
        Some(Self {
            components,
            n_first: n_min + 0.5 * dn,
            dn,
        })
    }

    /// The height at distance `x` along the road, m.
    pub fn height(&self, x: f64) -> f64 {
        self.components
            .iter()
            .map(|&(n, a, p)| a * (std::f64::consts::TAU * n * x + p).cos())
            .sum()
    }

    /// The heights at the distances `xs`, m: [`Self::height`] of each, to the rounding of the
    /// phases (a few ulps of `2 pi n x` per component). A lap's road is hundreds of components
    /// at every one of its samples, and a cosine each would be most of the time it takes to
    /// make the lap's reference; at equally spaced frequencies component `i`'s phasor
    /// `exp(2 pi j n_i x)` is the previous one's times `exp(2 pi j dn x)`, so a sample costs a
    /// complex product per component and a sine and cosine per 32 of them.
    pub fn heights(&self, xs: &[f64]) -> Vec<f64> {
        // a cos(theta + p) = (a cos p) cos theta - (a sin p) sin theta
        let weights: Vec<(f64, f64)> = self
            .components
            .iter()
            .map(|&(_, a, p)| (a * p.cos(), a * p.sin()))
            .collect();
        xs.iter()
            .map(|&x| {
                let (ws, wc) = (std::f64::consts::TAU * self.dn * x).sin_cos();
                let mut h = 0.0;
                for (c, chunk) in weights.chunks(ANCHOR_EVERY).enumerate() {
                    let n = self.n_first + (c * ANCHOR_EVERY) as f64 * self.dn;
                    let (mut es, mut ec) = (std::f64::consts::TAU * n * x).sin_cos();
                    for &(wa, wb) in chunk {
                        h += wa * ec - wb * es;
                        (ec, es) = (ec * wc - es * ws, es * wc + ec * ws);
                    }
                }
                h
            })
            .collect()
    }

    /// The profile's variance over an infinitely long road, m^2: the sum of its components'.
    pub fn variance(&self) -> f64 {
        self.components.iter().map(|c| 0.5 * c.1 * c.1).sum()
    }
}

/// The quarter-car's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuarterCar {
    /// Sprung mass (a quarter of the body), kg.
    pub sprung_kg: f64,
    /// Unsprung mass (the wheel), kg.
    pub unsprung_kg: f64,
    /// Suspension spring, N/m.
    pub spring_n_m: f64,
    /// Suspension damper, N s/m.
    pub damper_n_s_m: f64,
    /// Tyre spring, N/m.
    pub tyre_n_m: f64,
}

impl Default for QuarterCar {
    /// A passenger car's corner: 250 kg on a 16 kN/m spring and a 1 kN s/m damper (body mode
    /// about 1.2 Hz), a 35 kg wheel on a 160 kN/m tyre (wheel hop about 11 Hz).
    fn default() -> Self {
        Self {
            sprung_kg: 250.0,
            unsprung_kg: 35.0,
            spring_n_m: 16e3,
            damper_n_s_m: 1e3,
            tyre_n_m: 160e3,
        }
    }
}

impl QuarterCar {
    /// `x' = A x + B h` of the state `(z_s, v_s, z_u, v_u)` under the road height `h`.
    fn system(&self) -> (Matrix4<f64>, Vector4<f64>) {
        let (ms, mu) = (self.sprung_kg, self.unsprung_kg);
        let (k, c, kt) = (self.spring_n_m, self.damper_n_s_m, self.tyre_n_m);
        #[rustfmt::skip]
        let a = Matrix4::new(
            0.0, 1.0, 0.0, 0.0,
            -k / ms, -c / ms, k / ms, c / ms,
            0.0, 0.0, 0.0, 1.0,
            k / mu, c / mu, -(k + kt) / mu, -c / mu,
        );
        (a, Vector4::new(0.0, 0.0, 0.0, kt / mu))
    }

    /// The sprung mass's acceleration at state `x`, m/s^2 (it does not depend on the road:
    /// the road reaches the body through the wheel).
    fn acceleration(&self, x: &Vector4<f64>) -> f64 {
        let (ms, k, c) = (self.sprung_kg, self.spring_n_m, self.damper_n_s_m);
        (-k * (x[0] - x[2]) - c * (x[1] - x[3])) / ms
    }

    /// The steady gain from the road's height to the sprung mass's acceleration at the angular
    /// frequency `omega` (rad/s), (m/s^2)/m, of the continuous model.
    pub fn gain(&self, omega: f64) -> f64 {
        let (ms, mu) = (self.sprung_kg, self.unsprung_kg);
        let (k, c, kt) = (self.spring_n_m, self.damper_n_s_m, self.tyre_n_m);
        // Z_s / H = kt (k + j w c) / D, D = (k + j w c - ms w^2)(k + kt + j w c - mu w^2)
        // - (k + j w c)^2; the acceleration is -w^2 Z_s
        let w2 = omega * omega;
        let (sr, si) = (k, omega * c);
        let (ar, ai) = (k - ms * w2, omega * c);
        let (br, bi) = (k + kt - mu * w2, omega * c);
        let dr = ar * br - ai * bi - (sr * sr - si * si);
        let di = ar * bi + ai * br - 2.0 * sr * si;
        w2 * kt * (sr * sr + si * si).sqrt() / (dr * dr + di * di).sqrt()
    }

    /// The sprung mass's vertical acceleration at each of the road heights `h` (one per step of
    /// `ts`, each held over its step), from rest on a level road, m/s^2.
    pub fn accelerations(&self, h: &[f64], ts: f64) -> Vec<f64> {
        let (a, b) = self.system();
        let mut aug = Matrix5::zeros();
        aug.fixed_view_mut::<4, 4>(0, 0).copy_from(&(a * ts));
        aug.fixed_view_mut::<4, 1>(0, 4).copy_from(&(b * ts));
        let e = aug.exp();
        let (ad, bd) = (
            e.fixed_view::<4, 4>(0, 0).into_owned(),
            e.fixed_view::<4, 1>(0, 4).into_owned(),
        );
        let mut x = Vector4::zeros();
        h.iter()
            .map(|&hk| {
                let acc = self.acceleration(&x);
                x = ad * x + bd * hk;
                acc
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    /// The classes' `Gd(n0)`, and the profile's variance is the spectrum's integral over its
    /// band, `Gd(n0) n0^2 (1/n_min - 1/n_max)`, to the midpoint rule's error; a long stretch
    /// of road has that variance too.
    #[test]
    fn the_profile_has_its_class_spectrum() {
        assert_eq!(iso_8608_gd('A'), Some(16e-6));
        assert_eq!(iso_8608_gd('c'), Some(256e-6));
        assert_eq!(iso_8608_gd('H'), Some(16e-6 * 4f64.powi(7)));
        assert_eq!(iso_8608_gd('X'), None);
        let (gd, n_min, n_max) = (256e-6, 0.05, 10.0);
        let road = RoadProfile::iso_8608(gd, n_min, n_max, 2_000, 7).unwrap();
        let integral = gd * ISO_N0 * ISO_N0 * (1.0 / n_min - 1.0 / n_max);
        assert!(
            (road.variance() - integral).abs() < 0.01 * integral,
            "{} against {integral}",
            road.variance()
        );
        // 5 km sampled every 0.05 m: the sample variance within 10% (the longest wavelength,
        // 20 m, has 250 periods in it)
        let h: Vec<f64> = (0..100_000).map(|i| road.height(i as f64 * 0.05)).collect();
        let mean = h.iter().sum::<f64>() / h.len() as f64;
        let var = h.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / h.len() as f64;
        assert!(
            (var - integral).abs() < 0.1 * integral,
            "{var} against {integral}"
        );
        // the lap's sums by recurrence are the direct sums
        let xs: Vec<f64> = (0..2_000)
            .map(|i| 0.37 * i as f64 + 0.01 * (i % 7) as f64)
            .collect();
        for (x, h) in xs.iter().zip(road.heights(&xs)) {
            let d = road.height(*x);
            // both to the rounding of their phases: a few ulps of `2 pi n x` (and of the
            // recurrence's products) per component
            let tol: f64 = road
                .components
                .iter()
                .map(|&(n, a, _)| 4.0 * f64::EPSILON * a * (TAU * n * x + ANCHOR_EVERY as f64))
                .sum();
            assert!(
                (h - d).abs() <= tol,
                "{x}: {h} against {d} (tolerance {tol:e})"
            );
        }
        assert!(RoadProfile::iso_8608(gd, 1.0, 0.5, 10, 1).is_none());
        assert!(RoadProfile::iso_8608(f64::NAN, 0.1, 1.0, 10, 1).is_none());
    }

    /// The quarter-car's steady response to a sine road equals the continuous transfer
    /// function's gain (the discretisation is exact for an input held over the step: at 100 Hz
    /// the hold's own lag is small below the wheel-hop mode); its body mode lies near
    /// `sqrt(k kt / (k + kt) / ms) / 2 pi`, 1.2 Hz.
    #[test]
    fn the_quarter_car_follows_its_transfer_function() {
        let car = QuarterCar::default();
        let ts = 0.001;
        for f in [0.5, 1.2, 3.0] {
            let omega = TAU * f;
            let steps = (20.0 / ts) as usize;
            let h: Vec<f64> = (0..steps)
                .map(|k| 0.01 * (omega * k as f64 * ts).sin())
                .collect();
            let a = car.accelerations(&h, ts);
            let tail = &a[steps / 2..];
            let amp = tail.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let want = 0.01 * car.gain(omega);
            assert!(
                (amp - want).abs() < 0.01 * want,
                "{f} Hz: {amp} against {want}"
            );
        }
        // the body mode: the gain's peak below 2 Hz sits near the two springs in series
        let body =
            (car.spring_n_m * car.tyre_n_m / (car.spring_n_m + car.tyre_n_m) / car.sprung_kg)
                .sqrt()
                / (2.0 * PI);
        let peak = (50..200)
            .map(|i| i as f64 * 0.01)
            .max_by(|a, b| {
                (car.gain(TAU * a) / (TAU * a).powi(2))
                    .total_cmp(&(car.gain(TAU * b) / (TAU * b).powi(2)))
            })
            .unwrap();
        assert!(
            (peak - body).abs() < 0.15 * body,
            "peak {peak} Hz, body {body} Hz"
        );
        // a level road moves nothing
        assert!(car
            .accelerations(&[0.0; 1000], 0.01)
            .iter()
            .all(|v| *v == 0.0));
    }
}
