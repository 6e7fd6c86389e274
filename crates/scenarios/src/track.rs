//! Track drives: a car driven around a closed track at a quasi-steady-state speed profile.
//!
//! From the centre line (a closed polyline `x_m, y_m`) to the car's accelerations:
//!
//! 1. the polyline is resampled at an even arc-length step (`track.step_m`);
//! 2. the curvature is the heading change per length at each vertex, smoothed by a periodic
//!    Gaussian of standard deviation `track.smoothing_m` (smoothing the curvature rather than the
//!    points keeps a circle's curvature exact and the total turning of the lap at `2 pi`);
//! 3. the speed limit of each point is `min(v_max, sqrt(a_lat_max / |kappa|))`; a forward pass
//!    from the slowest point limits acceleration (`v'^2 <= v^2 + 2 a ds`) and a backward pass
//!    braking, so that every segment keeps `-a_brake <= a_long <= a_long_max`; with the friction
//!    ellipse the longitudinal limit shrinks to `a_max sqrt(1 - (a_lat / a_lat_max)^2)`;
//! 4. the time along the lap is `dt = 2 ds / (v_i + v_{i+1})` (constant acceleration per segment),
//!    and the accelerations `a_long = dv/dt`, `a_lat = v^2 kappa` (positive to the left; the
//!    Hockenheim file runs clockwise, so most of its turns are negative) are sampled at the
//!    controller's step by linear interpolation.
//!
//! The flying lap starts at the file's first point at the profile's speed there.

use std::path::Path;

use crate::config::TrackConfig;
use mca_model::Output;

use crate::csvref::resample;
use crate::ScenarioError;

/// The built-in Hockenheim centre line (`crates/scenarios/data/tracks/Hockenheim_centerline.csv`, TUMFTM
/// racetrack-database, LGPL-3.0; see `crates/scenarios/data/tracks/SOURCE.md`).
const HOCKENHEIM: &str = include_str!("../data/tracks/Hockenheim_centerline.csv");

/// A closed track: its centre line's points (the last connects back to the first).
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Name (file or built-in).
    pub name: String,
    /// Points `[x, y]`, m.
    pub points: Vec<[f64; 2]>,
}

/// A lap driven along a track.
#[derive(Clone, Debug, PartialEq)]
pub struct Lap {
    /// Arc-length step, m.
    pub ds: f64,
    /// Curvature at each resampled point, 1/m (positive to the left).
    pub curvature: Vec<f64>,
    /// Speed at each point, m/s.
    pub speed: Vec<f64>,
    /// Time at each point from the start, s.
    pub time: Vec<f64>,
    /// Longitudinal acceleration at each point, m/s^2 (the mean of its two segments').
    pub a_long: Vec<f64>,
    /// Lateral acceleration at each point, m/s^2.
    pub a_lat: Vec<f64>,
    /// Lap time, s.
    pub lap_time: f64,
}

/// The most points a resampled track may have (2000 km at 1 m).
pub const MAX_TRACK_POINTS: usize = 2_000_000;

impl Track {
    /// The built-in Hockenheim centre line.
    pub fn hockenheim() -> Self {
        Self::parse(HOCKENHEIM, "hockenheim").expect("the built-in track parses")
    }

    /// Reads a track file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::File {
            path: path.display().to_string(),
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses a track CSV: a header naming the columns (a plain first line, or a first comment
    /// line `# x_m,y_m,...` as in the TUMFTM files) with `x_m` and `y_m` among them, then one
    /// point per line; other columns are ignored, as are blank lines and further comments.
    pub fn parse(text: &str, name: &str) -> Result<Self, ScenarioError> {
        let err = |message: String| ScenarioError::File {
            path: name.to_owned(),
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            return Err(err("empty file: needs a header with x_m,y_m".into()));
        };
        let cols: Vec<&str> = header
            .trim_start_matches('#')
            .split(',')
            .map(str::trim)
            .collect();
        let find = |c: &str| {
            cols.iter().position(|h| *h == c).ok_or_else(|| {
                err(format!(
                    "line 1: missing column `{c}` (header has: {})",
                    cols.join(",")
                ))
            })
        };
        let (ix, iy) = (find("x_m")?, find("y_m")?);
        let mut points = Vec::new();
        for (i, line) in lines {
            if line.trim_start().starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let value = |j: usize, c: &str| -> Result<f64, ScenarioError> {
                let s = fields
                    .get(j)
                    .ok_or_else(|| err(format!("line {}, column `{c}`: missing value", i + 1)))?;
                let v: f64 = s.parse().map_err(|_| {
                    err(format!(
                        "line {}, column `{c}`: `{s}` is not a number",
                        i + 1
                    ))
                })?;
                if !v.is_finite() {
                    return Err(err(format!(
                        "line {}, column `{c}`: {v} is not finite",
                        i + 1
                    )));
                }
                Ok(v)
            };
            points.push([value(ix, "x_m")?, value(iy, "y_m")?]);
        }
        if points.len() < 3 {
            return Err(err(format!(
                "a closed track needs at least 3 points, found {}",
                points.len()
            )));
        }
        let t = Self {
            name: name.to_owned(),
            points,
        };
        if t.length() <= 0.0 {
            return Err(err("the points do not span any length".into()));
        }
        Ok(t)
    }

    /// Refuses a track whose resampled centre line would hold more than
    /// [`MAX_TRACK_POINTS`] points at `cfg.step_m` (before anything is allocated).
    pub fn check_size(&self, cfg: &TrackConfig) -> Result<(), ScenarioError> {
        let n = self.length() / cfg.step_m;
        if n.is_finite() && n <= MAX_TRACK_POINTS as f64 {
            Ok(())
        } else {
            Err(ScenarioError::File {
                path: self.name.clone(),
                message: format!(
                    "a lap of {:.3e} m at track.step_m = {} m is {n:.3e} points, more than the {MAX_TRACK_POINTS} a track may have",
                    self.length(),
                    cfg.step_m
                ),
            })
        }
    }

    /// Length of the closed polyline, m.
    pub fn length(&self) -> f64 {
        let n = self.points.len();
        (0..n)
            .map(|i| dist(self.points[i], self.points[(i + 1) % n]))
            .sum()
    }

    /// The polyline resampled at an even step near `step` (an integer number of steps per lap).
    fn resampled(&self, step: f64) -> (Vec<[f64; 2]>, f64) {
        let total = self.length();
        let n = (total / step).round().max(3.0) as usize;
        let ds = total / n as f64;
        let m = self.points.len();
        let mut out = Vec::with_capacity(n);
        let (mut seg, mut seg_start) = (0usize, 0.0f64);
        for i in 0..n {
            let s = i as f64 * ds;
            loop {
                let len = dist(self.points[seg], self.points[(seg + 1) % m]);
                if s <= seg_start + len || seg + 1 == m {
                    let w = if len > 0.0 {
                        ((s - seg_start) / len).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let (a, b) = (self.points[seg], self.points[(seg + 1) % m]);
                    out.push([a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]);
                    break;
                }
                seg_start += len;
                seg += 1;
            }
        }
        (out, ds)
    }

    /// Curvature at the points of the resampled line (step `ds` returned), smoothed.
    pub fn curvature(&self, step: f64, smoothing: f64) -> (Vec<f64>, f64) {
        let (p, ds) = self.resampled(step);
        let n = p.len();
        let heading = |i: usize| {
            let (a, b) = (p[i % n], p[(i + 1) % n]);
            (b[1] - a[1]).atan2(b[0] - a[0])
        };
        let raw: Vec<f64> = (0..n)
            .map(|i| {
                let d = heading(i) - heading(i + n - 1);
                // wrapped into (-pi, pi]
                let d = d
                    - (2.0 * std::f64::consts::PI)
                        * ((d + std::f64::consts::PI) / (2.0 * std::f64::consts::PI)).floor();
                d / ds
            })
            .collect();
        (periodic_gaussian(&raw, smoothing / ds), ds)
    }

    /// The lap at the speed profile of `cfg`.
    pub fn lap(&self, cfg: &TrackConfig) -> Lap {
        let (kappa, ds) = self.curvature(cfg.step_m, cfg.smoothing_m);
        let n = kappa.len();
        let v_max = cfg.v_max_kmh / 3.6;
        let lim: Vec<f64> = kappa
            .iter()
            .map(|k| {
                if k.abs() > 1e-12 {
                    v_max.min((cfg.a_lat_max_mps2 / k.abs()).sqrt())
                } else {
                    v_max
                }
            })
            .collect();
        let ellipse = |a: f64, v: f64, k: f64| {
            if cfg.friction_ellipse {
                let r = (v * v * k / cfg.a_lat_max_mps2).min(1.0);
                a * (1.0 - r * r).max(0.0).sqrt()
            } else {
                a
            }
        };
        // start at the slowest point, where the limit itself is a valid speed
        let start = (0..n)
            .min_by(|&a, &b| lim[a].total_cmp(&lim[b]))
            .unwrap_or(0);
        let mut v = lim.clone();
        for j in 0..n {
            let (i, i1) = ((start + j) % n, (start + j + 1) % n);
            if j + 1 < n {
                let a = ellipse(cfg.a_long_max_mps2, v[i], kappa[i]);
                v[i1] = v[i1].min((v[i] * v[i] + 2.0 * a * ds).sqrt());
            }
        }
        for j in (0..n).rev() {
            let (i, i1) = ((start + j) % n, (start + j + 1) % n);
            let a = ellipse(cfg.a_brake_max_mps2, v[i1], kappa[i1]);
            v[i] = v[i].min((v[i1] * v[i1] + 2.0 * a * ds).sqrt());
        }
        let mut time = Vec::with_capacity(n);
        let mut t = 0.0;
        for i in 0..n {
            time.push(t);
            t += 2.0 * ds / (v[i] + v[(i + 1) % n]);
        }
        let seg = |i: usize| (v[(i + 1) % n].powi(2) - v[i].powi(2)) / (2.0 * ds);
        let a_long = (0..n)
            .map(|i| 0.5 * (seg(i) + seg((i + n - 1) % n)))
            .collect();
        let a_lat = (0..n).map(|i| v[i] * v[i] * kappa[i]).collect();
        Lap {
            ds,
            curvature: kappa,
            speed: v,
            time,
            a_long,
            a_lat,
            lap_time: t,
        }
    }
}

impl Lap {
    /// The longitudinal acceleration of segment `i` (from point `i` to the next), m/s^2.
    pub fn segment_a_long(&self, i: usize) -> f64 {
        let n = self.speed.len();
        (self.speed[(i + 1) % n].powi(2) - self.speed[i].powi(2)) / (2.0 * self.ds)
    }

    /// The yaw rate at each point, rad/s: `v kappa` (positive to the left, as the curvature),
    /// the car's rotation along the line at the lap's speed.
    pub fn yaw_rate(&self) -> Vec<f64> {
        self.speed
            .iter()
            .zip(&self.curvature)
            .map(|(v, k)| v * k)
            .collect()
    }

    /// The yaw rate at `t_k = k ts` over the lap (closing back to its first point), rad/s.
    pub fn sampled_yaw_rate(&self, ts: f64) -> Vec<f64> {
        let mut t = self.time.clone();
        t.push(self.lap_time);
        let mut r = self.yaw_rate();
        r.push(r[0]);
        resample(&t, &r, ts)
    }

    /// `[a_long, a_lat, 0, yaw_rate]` at `t_k = k ts` over the lap (closing back to its first
    /// point): the car's specific force in the plane and its yaw rate `v kappa` (the vertical,
    /// a level road's 0: [`Self::sampled_distance`] gives where a road profile is met).
    pub fn sampled(&self, ts: f64) -> Vec<Output> {
        let mut t = self.time.clone();
        t.push(self.lap_time);
        let mut f: Vec<Output> = self
            .a_long
            .iter()
            .zip(&self.a_lat)
            .zip(self.yaw_rate())
            .map(|((&a, &b), r)| Output::new(a, b, 0.0, r))
            .collect();
        f.push(f[0]);
        resample(&t, &f, ts)
    }

    /// The distance driven at `t_k = k ts` over the lap, m.
    pub fn sampled_distance(&self, ts: f64) -> Vec<f64> {
        let mut t = self.time.clone();
        t.push(self.lap_time);
        let d: Vec<f64> = (0..t.len()).map(|i| i as f64 * self.ds).collect();
        resample(&t, &d, ts)
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

/// Periodic Gaussian smoothing with standard deviation `sigma` samples (none below 0.5).
fn periodic_gaussian(x: &[f64], sigma: f64) -> Vec<f64> {
    let n = x.len();
    if sigma < 0.5 || n == 0 {
        return x.to_vec();
    }
    let half = ((4.0 * sigma).ceil() as usize).min(n / 2);
    let w: Vec<f64> = (0..=half)
        .map(|j| (-0.5 * (j as f64 / sigma).powi(2)).exp())
        .collect();
    let norm = w[0] + 2.0 * w[1..].iter().sum::<f64>();
    (0..n)
        .map(|i| {
            let mut s = w[0] * x[i];
            for (j, wj) in w.iter().enumerate().skip(1) {
                s += wj * (x[(i + j) % n] + x[(i + n - j) % n]);
            }
            s / norm
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn circle(r: f64, n: usize, clockwise: bool) -> Track {
        let sign = if clockwise { -1.0 } else { 1.0 };
        Track {
            name: "circle".into(),
            points: (0..n)
                .map(|i| {
                    let a = sign * 2.0 * PI * i as f64 / n as f64;
                    [r * a.cos(), r * a.sin()]
                })
                .collect(),
        }
    }

    #[test]
    fn curvature_of_a_sampled_circle_is_one_over_r() {
        for (r, clockwise) in [(50.0, false), (200.0, true)] {
            let t = circle(r, 1000, clockwise);
            let (k, _) = t.curvature(1.0, 10.0);
            let want = if clockwise { -1.0 / r } else { 1.0 / r };
            for v in &k {
                // the polyline's chords shorten the lap by (pi/n)^2/6 of it: 1e-5 here
                assert!((v - want).abs() <= 1e-4 * want.abs(), "{v} vs {want}");
            }
        }
    }

    #[test]
    fn constant_speed_circle_gives_the_exact_lap_time() {
        let r = 100.0;
        let t = circle(r, 2000, false);
        let cfg = TrackConfig {
            v_max_kmh: 72.0, // 20 m/s, below sqrt(8 * 100) = 28.3 m/s
            ..TrackConfig::default()
        };
        let lap = t.lap(&cfg);
        assert!(lap.speed.iter().all(|v| (v - 20.0).abs() < 1e-9));
        let want = 2.0 * PI * r / 20.0;
        assert!(
            (lap.lap_time - want).abs() < 1e-5 * want,
            "{} vs {want}",
            lap.lap_time
        );
        // a_lat = v^2 / r
        assert!(lap.a_lat.iter().all(|a| (a - 4.0).abs() < 1e-3));
        // a circle too tight for v_max runs at the lateral limit
        let fast = TrackConfig {
            v_max_kmh: 200.0,
            ..TrackConfig::default()
        };
        let lap = t.lap(&fast);
        let v = (8.0 * r).sqrt();
        assert!(lap.speed.iter().all(|s| (s - v).abs() < 1e-3 * v));
    }

    /// On a circle at constant speed the yaw rate is `v / r` everywhere, and over any closed
    /// lap it integrates to one turn (`2 pi`, negative clockwise): the car comes back heading
    /// as it started.
    #[test]
    fn the_yaw_rate_is_v_over_r_and_a_lap_turns_once() {
        let r = 100.0;
        let cfg = TrackConfig {
            v_max_kmh: 72.0,
            ..TrackConfig::default()
        };
        for clockwise in [false, true] {
            let lap = circle(r, 2000, clockwise).lap(&cfg);
            let want = if clockwise { -20.0 / r } else { 20.0 / r };
            assert!(lap
                .yaw_rate()
                .iter()
                .all(|w| (w - want).abs() < 1e-4 * want.abs()));
            let turn: f64 = lap.sampled_yaw_rate(0.01).iter().sum::<f64>() * 0.01;
            let one = if clockwise { -2.0 * PI } else { 2.0 * PI };
            assert!((turn - one).abs() < 1e-3 * 2.0 * PI, "{turn}");
        }
        // Hockenheim, driven: one turn too, whatever its speeds
        let lap = Track::hockenheim().lap(&TrackConfig::default());
        let w = lap.yaw_rate();
        let turn: f64 = (0..w.len())
            .map(|i| {
                let dt = lap.time.get(i + 1).unwrap_or(&lap.lap_time) - lap.time[i];
                0.5 * (w[i] + w[(i + 1) % w.len()]) * dt
            })
            .sum();
        assert!(
            (turn.abs() - 2.0 * PI).abs() < 0.05,
            "Hockenheim turns {turn} rad"
        );
    }

    fn assert_within_limits(lap: &Lap, cfg: &TrackConfig) {
        let v_max = cfg.v_max_kmh / 3.6;
        let tol = 1e-9;
        for i in 0..lap.speed.len() {
            assert!(lap.speed[i] <= v_max + tol);
            assert!(
                lap.a_lat[i].abs() <= cfg.a_lat_max_mps2 + tol,
                "a_lat {}",
                lap.a_lat[i]
            );
            let a = lap.segment_a_long(i);
            assert!(
                a <= cfg.a_long_max_mps2 + tol && a >= -cfg.a_brake_max_mps2 - tol,
                "a_long {a}"
            );
            assert!(lap.a_long[i] <= cfg.a_long_max_mps2 + tol);
            assert!(lap.a_long[i] >= -cfg.a_brake_max_mps2 - tol);
        }
    }

    #[test]
    fn hockenheim_profile_respects_every_limit() {
        let t = Track::hockenheim();
        assert_eq!(t.points.len(), 914);
        assert!((t.length() - 4569.2).abs() < 0.1, "{}", t.length());
        let cfg = TrackConfig::default();
        let lap = t.lap(&cfg);
        assert_within_limits(&lap, &cfg);
        // somewhere each limit binds (the test is not vacuous)
        let v_max = cfg.v_max_kmh / 3.6;
        assert!(lap.speed.iter().any(|v| (v - v_max).abs() < 1e-9));
        assert!(lap
            .a_lat
            .iter()
            .any(|a| a.abs() > cfg.a_lat_max_mps2 - 1e-6));
        let segs: Vec<f64> = (0..lap.speed.len())
            .map(|i| lap.segment_a_long(i))
            .collect();
        assert!(segs.iter().any(|a| (a + cfg.a_brake_max_mps2).abs() < 1e-6));
        assert!(segs.iter().any(|a| (a - cfg.a_long_max_mps2).abs() < 1e-6));
        // the whole turn of a clockwise lap
        let turn: f64 = lap.curvature.iter().sum::<f64>() * lap.ds;
        assert!((turn + 2.0 * PI).abs() < 1e-6, "{turn}");
    }

    #[test]
    fn friction_ellipse_combines_the_limits() {
        let t = Track::hockenheim();
        let cfg = TrackConfig {
            friction_ellipse: true,
            ..TrackConfig::default()
        };
        let lap = t.lap(&cfg);
        assert_within_limits(&lap, &cfg);
        let free = t.lap(&TrackConfig::default());
        assert!(lap.lap_time > free.lap_time);
        // per segment, the ellipse at the segment's end the braking pass used, or its start
        for i in 0..lap.speed.len() {
            let a = lap.segment_a_long(i);
            let n = lap.speed.len();
            let util = |j: usize, lim: f64| {
                (a / lim).powi(2) + (lap.a_lat[j] / cfg.a_lat_max_mps2).powi(2)
            };
            let lim = if a >= 0.0 {
                cfg.a_long_max_mps2
            } else {
                cfg.a_brake_max_mps2
            };
            assert!(
                util(i, lim).min(util((i + 1) % n, lim)) <= 1.0 + 1e-6,
                "segment {i}"
            );
        }
    }

    #[test]
    fn bad_track_files_are_refused_with_line_and_column() {
        let e = Track::parse("x_m,z\n1,2\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.csv") && e.contains("`y_m`"), "{e}");
        let e = Track::parse("# x_m,y_m\n0,0\n1,abc\n2,0\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 3") && e.contains("`y_m`") && e.contains("abc"),
            "{e}"
        );
        let e = Track::parse("x_m,y_m\n0,0\n1,inf\n0,1\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("not finite"), "{e}");
        let e = Track::parse("x_m,y_m\n0,0\n1,1\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least 3 points"), "{e}");
        let e = Track::parse("x_m,y_m\n0,0\n1\n0,1\n", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("missing value"), "{e}");
    }
}
