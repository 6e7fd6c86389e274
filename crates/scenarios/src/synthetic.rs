//! The heave and yaw channels' synthetic scenarios: bumps through a quarter-car, and a slalom
//! and a double lane change whose lateral force and yaw rate are those of one path.
//!
//! A path `y(t)` driven at the forward speed `v` has the heading `psi = atan(y' / v)`, the
//! speed `V = sqrt(v^2 + y'^2)`, the yaw rate `psi' = v y'' / V^2`, the lateral acceleration
//! (normal to the path, positive to the left) `V psi'` and the longitudinal one (along it)
//! `V' = y' y'' / V`: the car's specific force and yaw rate of one motion, without tyre slip.

use std::f64::consts::PI;

use mca_model::Output;

use crate::road::QuarterCar;
use crate::steps;

/// The specific force and yaw rate of the path `(y', y'')` at forward speed `v`.
pub fn path_motion(v: f64, dy: f64, ddy: f64) -> Output {
    let speed2 = v * v + dy * dy;
    let yaw_rate = v * ddy / speed2;
    let speed = speed2.sqrt();
    Output::new(dy * ddy / speed, speed * yaw_rate, 0.0, yaw_rate)
}

/// Three cosine bumps of `height` (m), each 0.6 m long, met at 36 km/h at 2, 6 and 10 s, as
/// the car's body feels them through the default [`QuarterCar`]: `[0, 0, a_vert, 0]`.
pub fn bumps(height: f64, duration_s: f64, ts: f64) -> Vec<Output> {
    let (v, length) = (10.0, 0.6);
    let n = steps(duration_s, ts);
    let h: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * ts;
            [2.0, 6.0, 10.0]
                .iter()
                .map(|&t0| {
                    let x = (t - t0) * v;
                    if (0.0..length).contains(&x) {
                        0.5 * height * (1.0 - (2.0 * PI * x / length).cos())
                    } else {
                        0.0
                    }
                })
                .sum()
        })
        .collect();
    QuarterCar::default()
        .accelerations(&h, ts)
        .into_iter()
        .map(|a| Output::new(0.0, 0.0, a, 0.0))
        .collect()
}

/// A slalom at 60 km/h: `y = A sin(2 pi f (t - 1))` from 1 s on, faded in over its first
/// period and out over its last (so that the path starts and ends straight).
pub fn slalom(amplitude: f64, frequency_hz: f64, duration_s: f64, ts: f64) -> Vec<Output> {
    let v = 60.0 / 3.6;
    let w = 2.0 * PI * frequency_hz;
    let (t0, t1) = (1.0, (duration_s - 1.0).max(1.0));
    let period = 1.0 / frequency_hz;
    (0..steps(duration_s, ts))
        .map(|k| {
            let t = k as f64 * ts;
            if !(t0..t1).contains(&t) {
                return Output::zeros();
            }
            // y = A e(t) sin(w s), s = t - t0, with the envelope e a raised cosine at each end
            let s = t - t0;
            let (e, de, dde) = envelope(s, t1 - t0, period);
            let (sn, cs) = (w * s).sin_cos();
            let dy = amplitude * (de * sn + e * w * cs);
            let ddy = amplitude * (dde * sn + 2.0 * de * w * cs - e * w * w * sn);
            path_motion(v, dy, ddy)
        })
        .collect()
}

/// A smooth ramp from 0 to 1 over `ramp` at each end of `[0, span]`, with its first two
/// derivatives: `(1 - cos(pi s / ramp)) / 2`.
fn envelope(s: f64, span: f64, ramp: f64) -> (f64, f64, f64) {
    let ramp = ramp.min(0.5 * span);
    let rise = |u: f64| {
        let a = PI / ramp;
        (
            0.5 * (1.0 - (a * u).cos()),
            0.5 * a * (a * u).sin(),
            0.5 * a * a * (a * u).cos(),
        )
    };
    if s < ramp {
        rise(s)
    } else if s > span - ramp {
        let (e, de, dde) = rise(span - s);
        (e, -de, dde)
    } else {
        (1.0, 0.0, 0.0)
    }
}

/// A double lane change at 80 km/h: out by `offset` (m) from 2 s, back from 6 s, each over
/// 2.5 s along `D (u - sin(2 pi u) / (2 pi))`, `u` the share of the manoeuvre done (its
/// lateral acceleration is continuous and zero at both ends).
pub fn lane_change(offset: f64, duration_s: f64, ts: f64) -> Vec<Output> {
    let v = 80.0 / 3.6;
    let span = 2.5;
    (0..steps(duration_s, ts))
        .map(|k| {
            let t = k as f64 * ts;
            let mut dy = 0.0;
            let mut ddy = 0.0;
            for (t0, sign) in [(2.0, 1.0), (6.0, -1.0)] {
                let u = (t - t0) / span;
                if (0.0..1.0).contains(&u) {
                    let a = 2.0 * PI * u;
                    dy += sign * offset / span * (1.0 - a.cos());
                    ddy += sign * offset / (span * span) * 2.0 * PI * a.sin();
                }
            }
            path_motion(v, dy, ddy)
        })
        .collect()
}

/// The paper's multi-event on both planar channels with heave and yaw events of their own:
/// vertically a 1 Hz sine of 1 m/s^2 from 2 s to 4 s and a plateau of 0.5 m/s^2 from 12 s to
/// 14 s; in yaw a pulse of 0.2 rad/s from 4 s to 5 s and a 0.5 Hz sine of 0.3 rad/s from 14 s
/// to 18 s (a reference as given, as multi-event's).
pub fn multi_event_six(t: f64) -> Output {
    let m = crate::multi_event(t);
    let vert = if (2.0..4.0).contains(&t) {
        (2.0 * PI * (t - 2.0)).sin()
    } else if (12.0..14.0).contains(&t) {
        0.5
    } else {
        0.0
    };
    let yaw = if (4.0..5.0).contains(&t) {
        0.2
    } else if (14.0..18.0).contains(&t) {
        0.3 * (PI * (t - 14.0)).sin()
    } else {
        0.0
    };
    Output::new(m, m, vert, yaw)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use mca_model::iy;

    /// The lateral acceleration is the speed times the yaw rate on every sample, and the
    /// heading the yaw rate integrates to is the path's: `atan(y' / v)`, back to 0 after a
    /// double lane change (out and back) and after a slalom.
    #[test]
    fn lateral_force_and_yaw_rate_are_one_motion() {
        let ts = 0.01;
        for (name, r) in [
            ("lane change", lane_change(3.5, 10.0, ts)),
            ("slalom", slalom(1.0, 0.4, 12.0, ts)),
        ] {
            let mut heading = 0.0;
            let mut peak: f64 = 0.0;
            for f in &r {
                heading += f[iy::OMEGA_YAW] * ts;
                peak = peak.max(heading.abs());
            }
            assert!(heading.abs() < 2e-3, "{name}: heading {heading} at the end");
            assert!(peak > 0.02, "{name}: peak heading {peak}");
        }
        // the lane change's heading peaks where y' does: atan(2 D / (span v))
        let r = lane_change(3.5, 10.0, ts);
        let v = 80.0 / 3.6;
        let heading: f64 = r[..325].iter().map(|f| f[iy::OMEGA_YAW] * ts).sum();
        assert_relative_eq!(
            heading,
            (2.0f64 * 3.5 / (2.5 * v)).atan(),
            max_relative = 1e-2
        );
        // its largest lateral force is the path's largest y'' = 2 pi D / T^2 (3.52 m/s^2),
        // less the share the heading turns away, y'' / sqrt(1 + (y'/v)^2) at y' = D / T
        let peak = r.iter().fold(0.0f64, |m, f| m.max(f[iy::F_LAT].abs()));
        let ddy = 2.0 * std::f64::consts::PI * 3.5 / (2.5 * 2.5);
        let want = ddy / (1.0 + (3.5 / 2.5 / v).powi(2)).sqrt();
        assert_relative_eq!(peak, want, max_relative = 1e-3);
        // a_lat = V psi' with V = sqrt(v^2 + y'^2): at the peak heading V = v / cos(psi)
        let f = path_motion(v, 1.0, 0.5);
        assert_relative_eq!(
            f[iy::F_LAT],
            (v * v + 1.0f64).sqrt() * f[iy::OMEGA_YAW],
            max_relative = 1e-14
        );
    }

    /// The bumps' vertical force has no mean (the body returns to the road's level), peaks
    /// where the bumps are, and grows with their height.
    #[test]
    fn bumps_are_felt_where_they_are() {
        let ts = 0.01;
        let r = bumps(0.05, 14.0, ts);
        assert_eq!(r.len(), 1400);
        let a: Vec<f64> = r.iter().map(|f| f[iy::F_VERT]).collect();
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        assert!(mean.abs() < 1e-3, "mean {mean}");
        let peak = |from: usize, to: usize| a[from..to].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(peak(0, 190) < 1e-12);
        assert!(peak(200, 300) > 1.0, "{}", peak(200, 300));
        assert!(peak(600, 700) > 1.0);
        let higher = bumps(0.1, 14.0, ts);
        assert_relative_eq!(
            higher[250][iy::F_VERT],
            2.0 * r[250][iy::F_VERT],
            max_relative = 1e-12
        );
        assert!(r
            .iter()
            .all(|f| f[iy::F_LONG] == 0.0 && f[iy::OMEGA_YAW] == 0.0));
    }
}
