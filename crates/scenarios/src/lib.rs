//! # mca-scenarios: reference signals
//!
//! A scenario is the specific force `[f_long, f_lat]` (m/s^2) the driver should feel, sampled at the
//! controller's step `Ts` from `t = 0`. The paper's test set (docs/problem.md section 5) applies the same
//! signal to both channels, so that they compete for the shared circular workspace:
//!
//! - `sine`: `A sin(2 pi f t)`;
//! - `step`: `A` from `t = 1 s` on;
//! - `multi-event`: 0.5 from 1 s to 8 s, then `0.5 sin(2 pi 0.25 (t - 10))` from 10 s to 18 s.
//!
//! A reference file `csv:PATH` has the columns `t,f_long,f_lat` (s, m/s^2; any order, other
//! columns ignored) and is resampled to `Ts` by linear interpolation; its first time maps to `t = 0`.
//!
//! ```
//! use mca_scenarios::{Scenario, ScenarioParams};
//! let s = Scenario::parse("sine", &ScenarioParams { amplitude: Some(1.0), ..Default::default() }).unwrap();
//! let r = s.reference(0.01).unwrap();
//! assert_eq!(r.len(), 1000);
//! ```
#![warn(missing_docs)]

pub mod config;
mod csvref;
pub mod perception;
pub mod road;
pub mod synthetic;
pub mod track;

use std::path::{Path, PathBuf};

use mca_model::Output;

pub use config::{Discretisation, DriveConfig, PerceptionConfig, ScenarioConfig, TrackConfig};
pub use csvref::{
    has_column, read_columns, read_columns_within, read_reference_csv, resample, Bound,
};
pub use perception::{canal_gain, otolith_gain, zero_phase_lowpass, Canal, Otolith};
pub use track::{Lap, Track};

/// A reference signal sampled at a fixed step.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// Step between samples, s.
    pub ts: f64,
    /// `[f_long, f_lat, f_vert - g, omega_yaw]` at `t_k = k ts`, m/s^2 and rad/s (the
    /// paper's scenarios have only the first two).
    pub samples: Vec<Output>,
}

impl Reference {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// From a function of time, at `t_k = k ts` for the [`steps`] that cover `[0, duration)`.
    pub fn from_fn(ts: f64, duration_s: f64, f: impl Fn(f64) -> f64) -> Self {
        let n = steps(duration_s, ts);
        let samples = (0..n)
            .map(|k| {
                let v = f(k as f64 * ts);
                mca_model::planar(v, v)
            })
            .collect();
        Self { ts, samples }
    }
}

/// The control steps that cover a span of `span_s` at a step of `ts`: `t_k = k ts` for
/// `t_k < span` (at least one). A 20 s scenario at 10 ms is 2000 steps, `t` = 0 to 19.99 s; the
/// sample at `t = span` would start a step beyond the span (a decision: before, both ends were
/// included, 2001 steps, and the extra step moved the RMSE in the fifth digit against an
/// independent solver's 2000).
pub fn steps(span_s: f64, ts: f64) -> usize {
    ((span_s / ts + 1e-9).floor() as usize).max(1)
}

/// Optional parameters given on the command line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ScenarioParams {
    /// Amplitude, m/s^2.
    pub amplitude: Option<f64>,
    /// Frequency, Hz.
    pub frequency: Option<f64>,
    /// Duration, s.
    pub duration: Option<f64>,
}

/// A reference signal to track.
#[derive(Clone, Debug, PartialEq)]
pub enum Scenario {
    /// `A sin(2 pi f t)` on both channels.
    Sine {
        /// Amplitude, m/s^2.
        amplitude: f64,
        /// Frequency, Hz.
        frequency_hz: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// `A` from 1 s on, both channels.
    Step {
        /// Amplitude, m/s^2.
        amplitude: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// The paper's figure: a plateau and a sine.
    MultiEvent {
        /// Duration, s.
        duration_s: f64,
    },
    /// The paper's figure with heave and yaw events ([`synthetic::multi_event_six`]).
    MultiEventSix {
        /// Duration, s.
        duration_s: f64,
    },
    /// A reference file with columns `t,f_long,f_lat`.
    Csv {
        /// The file.
        path: PathBuf,
        /// Cut after this many seconds.
        duration_s: Option<f64>,
    },
    /// A flying lap of a track through the perception model: the built-in Hockenheim centre
    /// line (`path` None) or a track file with columns `x_m,y_m`.
    Track {
        /// The track file; None for the built-in Hockenheim.
        path: Option<PathBuf>,
        /// Cut the lap after this many seconds.
        duration_s: Option<f64>,
    },
    /// A drive log with columns `t,a_long,a_lat[,speed][,a_vert][,yaw_rate]` through the
    /// perception model.
    Drive {
        /// The log.
        path: PathBuf,
        /// Cut after this many seconds.
        duration_s: Option<f64>,
    },
    /// Bumps in the road at a steady speed, through a quarter-car and the perception model
    /// (the heave channel's scenario).
    Bumps {
        /// Bump height, m.
        height_m: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// A slalom at a steady speed: lateral force and yaw rate of one motion (the yaw
    /// channel's scenario).
    Slalom {
        /// Lateral amplitude of the path, m.
        amplitude_m: f64,
        /// Weave frequency, Hz.
        frequency_hz: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// A double lane change (out and back) at a steady speed.
    LaneChange {
        /// Lateral offset, m.
        offset_m: f64,
        /// Duration, s.
        duration_s: f64,
    },
}

/// A scenario that cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// No such scenario name.
    #[error("unknown scenario `{0}` (try `mca scenarios`)")]
    Unknown(String),
    /// A parameter out of range or not applicable.
    #[error("scenario `{scenario}`: parameter {param} = {value}: {reason}")]
    Param {
        /// Scenario name.
        scenario: String,
        /// Parameter name.
        param: &'static str,
        /// The value.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// A reference file that could not be read.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What is wrong, with line and column where known.
        message: String,
    },
    /// A reference that would exceed the most samples a run may hold.
    #[error("{what}: {span_s} s at a {ts} s step is {samples:.3e} samples, more than the {max} a reference may hold (27.8 hours at 100 Hz)")]
    TooLong {
        /// The scenario or file.
        what: String,
        /// Its time span, s.
        span_s: f64,
        /// The step, s.
        ts: f64,
        /// Samples it would need.
        samples: f64,
        /// [`MAX_SAMPLES`].
        max: usize,
    },
}

/// The most samples a reference may hold (160 MB).
pub const MAX_SAMPLES: usize = 10_000_000;

/// Refuses a span that would need more than [`MAX_SAMPLES`] samples at `ts` (before anything
/// is allocated).
pub fn check_span(what: &str, span_s: f64, ts: f64) -> Result<(), ScenarioError> {
    let samples = span_s / ts;
    if samples.is_finite() && samples < MAX_SAMPLES as f64 {
        Ok(())
    } else {
        Err(ScenarioError::TooLong {
            what: what.to_owned(),
            span_s,
            ts,
            samples,
            max: MAX_SAMPLES,
        })
    }
}

/// Description of a built-in scenario for `mca scenarios`.
#[derive(Clone, Copy, Debug)]
pub struct ScenarioInfo {
    /// Name on the command line.
    pub name: &'static str,
    /// What it is.
    pub description: &'static str,
    /// Parameters and their defaults.
    pub parameters: &'static str,
}

/// The built-in scenarios.
pub const SCENARIOS: [ScenarioInfo; 11] = [
    ScenarioInfo {
        name: "sine",
        description: "A sin(2 pi f t) on both channels",
        parameters: "--amplitude 1 (m/s^2), --frequency 0.2 (Hz), --duration 10 (s)",
    },
    ScenarioInfo {
        name: "step",
        description: "A from t = 1 s to the end, both channels",
        parameters: "--amplitude 1 (m/s^2), --duration 10 (s)",
    },
    ScenarioInfo {
        name: "multi-event",
        description:
            "the paper's figure: 0.5 from 1 s to 8 s, 0.5 sin(2 pi 0.25 (t-10)) from 10 s to 18 s",
        parameters: "--duration 20 (s)",
    },
    ScenarioInfo {
        name: "multi-event-6dof",
        description: "multi-event with heave (1 Hz sine of 1 m/s^2 at 2-4 s, 0.5 m/s^2 at 12-14 s) and yaw events (0.2 rad/s at 4-5 s, a 0.5 Hz sine of 0.3 rad/s at 14-18 s)",
        parameters: "--duration 20 (s)",
    },
    ScenarioInfo {
        name: "csv:PATH",
        description: "reference file with columns t,f_long,f_lat (s, m/s^2), linearly resampled",
        parameters: "--duration (s, optional cut)",
    },
    ScenarioInfo {
        name: "hockenheim",
        description: "a flying lap of Hockenheim at up to 120 km/h ([track]), through the otolith model ([perception])",
        parameters: "--duration (s, optional cut of the 161.9 s lap at the default [track])",
    },
    ScenarioInfo {
        name: "track:PATH",
        description: "a flying lap of a closed track file with columns x_m,y_m (m), as hockenheim",
        parameters: "--duration (s, optional cut)",
    },
    ScenarioInfo {
        name: "drive:PATH",
        description: "a drive log with columns t,a_long,a_lat[,speed][,a_vert][,yaw_rate] (s, m/s^2, m/s, m/s^2 without g, rad/s), resampled, optionally low-passed ([drive]), through the otolith and canal models",
        parameters: "--duration (s, optional cut)",
    },
    ScenarioInfo {
        name: "bumps",
        description: "three cosine bumps at 36 km/h (at 2, 6 and 10 s) through a quarter-car: the vertical channel, through the otolith model",
        parameters: "--amplitude 0.05 (bump height, m), --duration 14 (s)",
    },
    ScenarioInfo {
        name: "slalom",
        description: "a sinusoidal slalom at 60 km/h from 1 s: lateral force and yaw rate of one path, through the otolith and canal models",
        parameters: "--amplitude 1 (path, m), --frequency 0.4 (Hz), --duration 12 (s)",
    },
    ScenarioInfo {
        name: "lane-change",
        description: "a double lane change at 80 km/h (out at 2 s, back at 6 s, 2.5 s each): lateral force and yaw rate of one path, through the otolith and canal models",
        parameters: "--amplitude 3.5 (offset, m), --duration 10 (s)",
    },
];

fn check(
    scenario: &str,
    param: &'static str,
    value: f64,
    positive: bool,
) -> Result<f64, ScenarioError> {
    let bad = |reason| ScenarioError::Param {
        scenario: scenario.to_owned(),
        param,
        value,
        reason,
    };
    if !value.is_finite() {
        return Err(bad("must be finite"));
    }
    if positive && value <= 0.0 {
        return Err(bad("must be positive"));
    }
    Ok(value)
}

impl Scenario {
    /// A scenario from its command-line name and parameters.
    pub fn parse(name: &str, p: &ScenarioParams) -> Result<Self, ScenarioError> {
        let not_applicable = |param: &'static str, value: Option<f64>| match value {
            Some(v) => Err(ScenarioError::Param {
                scenario: name.to_owned(),
                param,
                value: v,
                reason: "does not apply to this scenario",
            }),
            None => Ok(()),
        };
        let duration =
            |default: f64| check(name, "--duration", p.duration.unwrap_or(default), true);
        match name {
            "sine" => Ok(Self::Sine {
                amplitude: check(name, "--amplitude", p.amplitude.unwrap_or(1.0), false)?,
                frequency_hz: check(name, "--frequency", p.frequency.unwrap_or(0.2), true)?,
                duration_s: duration(10.0)?,
            }),
            "step" => {
                not_applicable("--frequency", p.frequency)?;
                Ok(Self::Step {
                    amplitude: check(name, "--amplitude", p.amplitude.unwrap_or(1.0), false)?,
                    duration_s: duration(10.0)?,
                })
            }
            "multi-event" => {
                not_applicable("--amplitude", p.amplitude)?;
                not_applicable("--frequency", p.frequency)?;
                Ok(Self::MultiEvent {
                    duration_s: duration(20.0)?,
                })
            }
            "multi-event-6dof" => {
                not_applicable("--amplitude", p.amplitude)?;
                not_applicable("--frequency", p.frequency)?;
                Ok(Self::MultiEventSix {
                    duration_s: duration(20.0)?,
                })
            }
            "bumps" => {
                not_applicable("--frequency", p.frequency)?;
                Ok(Self::Bumps {
                    height_m: check(name, "--amplitude", p.amplitude.unwrap_or(0.05), true)?,
                    duration_s: duration(14.0)?,
                })
            }
            "slalom" => Ok(Self::Slalom {
                amplitude_m: check(name, "--amplitude", p.amplitude.unwrap_or(1.0), false)?,
                frequency_hz: check(name, "--frequency", p.frequency.unwrap_or(0.4), true)?,
                duration_s: duration(12.0)?,
            }),
            "lane-change" => {
                not_applicable("--frequency", p.frequency)?;
                Ok(Self::LaneChange {
                    offset_m: check(name, "--amplitude", p.amplitude.unwrap_or(3.5), false)?,
                    duration_s: duration(10.0)?,
                })
            }
            _ => {
                let file = |prefix: &str| {
                    name.strip_prefix(prefix)
                        .filter(|p| !p.is_empty())
                        .map(PathBuf::from)
                };
                let cut = || -> Result<Option<f64>, ScenarioError> {
                    not_applicable("--amplitude", p.amplitude)?;
                    not_applicable("--frequency", p.frequency)?;
                    p.duration
                        .map(|d| check(name, "--duration", d, true))
                        .transpose()
                };
                if name == "hockenheim" {
                    Ok(Self::Track {
                        path: None,
                        duration_s: cut()?,
                    })
                } else if let Some(path) = file("track:") {
                    Ok(Self::Track {
                        path: Some(path),
                        duration_s: cut()?,
                    })
                } else if let Some(path) = file("drive:") {
                    Ok(Self::Drive {
                        path,
                        duration_s: cut()?,
                    })
                } else if let Some(path) = file("csv:") {
                    Ok(Self::Csv {
                        path,
                        duration_s: cut()?,
                    })
                } else {
                    Err(ScenarioError::Unknown(name.to_owned()))
                }
            }
        }
    }

    /// The paper's test set (docs/problem.md section 5): 16 sines, 4 steps and the multi-event scenario.
    pub fn paper_test_set() -> Vec<Self> {
        let amps = [0.5, 1.0, 1.5, 2.0];
        let mut v = Vec::new();
        for a in amps {
            for f in [0.1, 0.2, 0.4, 0.8] {
                v.push(Self::Sine {
                    amplitude: a,
                    frequency_hz: f,
                    duration_s: 10.0,
                });
            }
        }
        for a in amps {
            v.push(Self::Step {
                amplitude: a,
                duration_s: 10.0,
            });
        }
        v.push(Self::MultiEvent { duration_s: 20.0 });
        v
    }

    /// The highest frequency of a built-in scenario's content, Hz, where it has one (a sine's).
    pub fn highest_frequency_hz(&self) -> Option<f64> {
        match self {
            Self::Sine { frequency_hz, .. } => Some(*frequency_hz),
            _ => None,
        }
    }

    /// A short label naming the scenario and its parameters (`sine-A1-f0.2`).
    pub fn label(&self) -> String {
        match self {
            Self::Sine {
                amplitude,
                frequency_hz,
                ..
            } => format!("sine-A{amplitude}-f{frequency_hz}"),
            Self::Step { amplitude, .. } => format!("step-A{amplitude}"),
            Self::MultiEvent { .. } => "multi-event".to_owned(),
            Self::MultiEventSix { .. } => "multi-event-6dof".to_owned(),
            Self::Csv { path, .. } => format!("csv:{}", path.display()),
            Self::Track { path: None, .. } => "hockenheim".to_owned(),
            Self::Track { path: Some(p), .. } => format!("track:{}", p.display()),
            Self::Drive { path, .. } => format!("drive:{}", path.display()),
            Self::Bumps { height_m, .. } => format!("bumps-h{height_m}"),
            Self::Slalom {
                amplitude_m,
                frequency_hz,
                ..
            } => format!("slalom-A{amplitude_m}-f{frequency_hz}"),
            Self::LaneChange { offset_m, .. } => format!("lane-change-{offset_m}"),
        }
    }

    /// The reference sampled at `ts`, with the default track, perception and drive settings.
    pub fn reference(&self, ts: f64) -> Result<Reference, ScenarioError> {
        let cfg = ScenarioConfig {
            ts_s: ts,
            ..ScenarioConfig::default()
        };
        self.reference_for(&cfg)
    }

    /// The reference sampled at the config's `Ts`, track drives and drive logs built with its
    /// `[track]`, `[perception]` and `[drive]` settings.
    pub fn reference_for(&self, cfg: &ScenarioConfig) -> Result<Reference, ScenarioError> {
        use std::f64::consts::PI;
        let ts = cfg.ts_s;
        let label = self.label();
        match *self {
            Self::Sine { duration_s, .. }
            | Self::Step { duration_s, .. }
            | Self::MultiEvent { duration_s }
            | Self::MultiEventSix { duration_s }
            | Self::Bumps { duration_s, .. }
            | Self::Slalom { duration_s, .. }
            | Self::LaneChange { duration_s, .. } => check_span(&label, duration_s, ts)?,
            Self::Track {
                duration_s: Some(d),
                ..
            }
            | Self::Drive {
                duration_s: Some(d),
                ..
            } => check_span(&label, d, ts).map(|_| ())?,
            _ => {}
        }
        Ok(match *self {
            Self::Sine {
                amplitude,
                frequency_hz,
                duration_s,
            } => Reference::from_fn(ts, duration_s, |t| {
                amplitude * (2.0 * PI * frequency_hz * t).sin()
            }),
            Self::Step {
                amplitude,
                duration_s,
            } => Reference::from_fn(ts, duration_s, |t| if t >= 1.0 { amplitude } else { 0.0 }),
            Self::MultiEvent { duration_s } => Reference::from_fn(ts, duration_s, multi_event),
            Self::MultiEventSix { duration_s } => Reference {
                ts,
                samples: (0..steps(duration_s, ts))
                    .map(|k| synthetic::multi_event_six(k as f64 * ts))
                    .collect(),
            },
            Self::Csv {
                ref path,
                duration_s,
            } => {
                let (mut t, mut f) = read_reference_csv(path, &cfg.drive)?;
                if let (Some(d), Some(&t0)) = (duration_s, t.first()) {
                    // keep the samples up to the cut and the first one past it (for the
                    // interpolation up to the cut)
                    let keep = t
                        .iter()
                        .position(|&x| x - t0 > d)
                        .map_or(t.len(), |i| i + 1);
                    t.truncate(keep);
                    f.truncate(keep);
                }
                if let (Some(a), Some(b)) = (t.first(), t.last()) {
                    check_span(&label, b - a, ts)?;
                }
                let mut samples = resample(&t, &f, ts);
                let span = match (t.first(), t.last()) {
                    (Some(a), Some(b)) => b - a,
                    _ => 0.0,
                };
                samples.truncate(steps(duration_s.map_or(span, |d| d.min(span)), ts));
                Reference { ts, samples }
            }
            Self::Track {
                ref path,
                duration_s,
            } => {
                let track = match path {
                    None => Track::hockenheim(),
                    Some(p) => Track::load(p)?,
                };
                track.check_size(&cfg.track)?;
                let lap = track.lap(&cfg.track);
                check_span(&label, lap.lap_time, ts)?;
                let mut vehicle = lap.sampled(ts);
                if let Some(gd) = cfg.track.road_class_gd() {
                    // the road met along the lap, at the lap's speed, through the quarter-car
                    let road = road::RoadProfile::iso_8608(
                        gd,
                        road::ROAD_N_MIN,
                        road::ROAD_N_MAX,
                        road::ROAD_COMPONENTS,
                        cfg.track.road_seed,
                    )
                    .expect("the band and the count are constants, the class is checked");
                    let h = road.heights(&lap.sampled_distance(ts));
                    let a = road::QuarterCar::default().accelerations(&h, ts);
                    for (f, a) in vehicle.iter_mut().zip(a) {
                        f[mca_model::iy::F_VERT] = a;
                    }
                }
                perceived(cfg, vehicle, lap.lap_time, duration_s)
            }
            Self::Bumps {
                height_m,
                duration_s,
            } => perceived(
                cfg,
                synthetic::bumps(height_m, duration_s, ts),
                duration_s,
                None,
            ),
            Self::Slalom {
                amplitude_m,
                frequency_hz,
                duration_s,
            } => perceived(
                cfg,
                synthetic::slalom(amplitude_m, frequency_hz, duration_s, ts),
                duration_s,
                None,
            ),
            Self::LaneChange {
                offset_m,
                duration_s,
            } => perceived(
                cfg,
                synthetic::lane_change(offset_m, duration_s, ts),
                duration_s,
                None,
            ),
            Self::Drive {
                ref path,
                duration_s,
            } => {
                let log = read_drive_log(path, &cfg.drive)?;
                if let (Some(a), Some(b)) = (log.t.first(), log.t.last()) {
                    check_span(&label, b - a, ts)?;
                }
                let span = match (log.t.first(), log.t.last()) {
                    (Some(a), Some(b)) => b - a,
                    _ => 0.0,
                };
                let mut vehicle = resample(&log.t, &log.a, ts);
                if cfg.drive.lowpass_hz > 0.0 {
                    for ch in 0..mca_model::NY {
                        let x: Vec<f64> = vehicle.iter().map(|f| f[ch]).collect();
                        let y = zero_phase_lowpass(&x, cfg.drive.lowpass_hz, ts);
                        for (f, v) in vehicle.iter_mut().zip(y) {
                            f[ch] = v;
                        }
                    }
                }
                perceived(cfg, vehicle, span, duration_s)
            }
        })
    }
}

/// The perceived reference of a vehicle's motion (when `[perception] enabled`, the specific
/// force's three components through the otolith model and the yaw rate through the
/// semicircular canals'; times `scale` and the channel's `scale_long`, `scale_lat`,
/// `scale_vert`, `scale_yaw` either way) over the steps that cover its span `span_s`, cut to
/// `duration_s`.
fn perceived(
    cfg: &ScenarioConfig,
    mut vehicle: Vec<Output>,
    span_s: f64,
    duration_s: Option<f64>,
) -> Reference {
    let ts = cfg.ts_s;
    vehicle.truncate(steps(duration_s.map_or(span_s, |d| d.min(span_s)), ts));
    let p = &cfg.perception;
    for ch in 0..mca_model::NY {
        let x: Vec<f64> = vehicle.iter().map(|f| f[ch]).collect();
        let y = match (p.enabled, ch) {
            (true, mca_model::iy::OMEGA_YAW) => {
                // validated: positive and different time constants
                let canal = Canal::new(p.canal_tau_a_s, p.canal_tau_l_s, ts)
                    .expect("a validated [perception] makes a canal model");
                canal.filter(&x).iter().map(|v| v * p.scale).collect()
            }
            (true, _) => Otolith::new(p, ts).filter(&x),
            (false, _) => x.iter().map(|v| v * p.scale).collect(),
        };
        let channel = [p.scale_long, p.scale_lat, p.scale_vert, p.scale_yaw][ch];
        for (f, v) in vehicle.iter_mut().zip(y) {
            f[ch] = channel * v;
        }
    }
    Reference {
        ts,
        samples: vehicle,
    }
}

/// A drive log: times and `[a_long, a_lat, a_vert, yaw_rate]` (vehicle frame, gravity
/// excluded; the last two 0 where the log has no such column), and the speed where the log has
/// it.
#[derive(Clone, Debug, PartialEq)]
pub struct DriveLog {
    /// Times, s (strictly increasing).
    pub t: Vec<f64>,
    /// `[a_long, a_lat, a_vert, yaw_rate]`, m/s^2 and rad/s.
    pub a: Vec<Output>,
    /// Speed, m/s, when the log has a `speed` column.
    pub speed: Option<Vec<f64>>,
}

/// Reads a drive log with columns `t,a_long,a_lat` and optionally `speed`, `a_vert` (the
/// vertical acceleration without gravity, m/s^2, up positive) and `yaw_rate` (rad/s, positive
/// to the left), in any order, other columns ignored; errors name the file, the line and the
/// column. Every acceleration within `drive.max_accel_mps2`, the yaw rate within
/// `drive.max_yaw_rate_deg_s`, and `a_vert`'s time mean within [`VERT_MEAN_MAX_MPS2`] (a
/// column with gravity in it is refused).
pub fn read_drive_log(path: &Path, drive: &DriveConfig) -> Result<DriveLog, ScenarioError> {
    let mut log = read_planar_drive_log(path, drive)?;
    for (col, ch, bound) in [
        ("a_vert", mca_model::iy::F_VERT, drive.accel_bound()),
        ("yaw_rate", mca_model::iy::OMEGA_YAW, drive.yaw_rate_bound()),
    ] {
        if has_column(path, col)? {
            let (_, rows) = read_columns_within(path, "t", [col], [Some(bound)])?;
            for (a, r) in log.a.iter_mut().zip(rows) {
                a[ch] = r[0];
            }
            if ch == mca_model::iy::F_VERT {
                check_vertical_mean(path, &log)?;
            }
        }
    }
    Ok(log)
}

/// Gravity, as an accelerometer's vertical reading holds it at rest, m/s^2.
const G_MPS2: f64 = 9.81;

/// The largest time mean of a drive log's `a_vert` (half of g), m/s^2: see [`read_drive_log`].
pub const VERT_MEAN_MAX_MPS2: f64 = 0.5 * G_MPS2;

/// An accelerometer's vertical reading holds gravity (+g at rest): as a reference it would be
/// a held 1 g heave demand. Over a whole log the vertical acceleration of a road vehicle
/// averages to about 0, so a time mean beyond half of g is that mistake.
fn check_vertical_mean(path: &Path, log: &DriveLog) -> Result<(), ScenarioError> {
    let v = mca_model::iy::F_VERT;
    // at least two rows (read_columns)
    let dur = log.t[log.t.len() - 1] - log.t[0];
    let mean = log
        .t
        .windows(2)
        .zip(log.a.windows(2))
        .map(|(t, a)| 0.5 * (a[0][v] + a[1][v]) * (t[1] - t[0]))
        .sum::<f64>()
        / dur;
    if mean.abs() > VERT_MEAN_MAX_MPS2 {
        return Err(ScenarioError::File {
            path: path.display().to_string(),
            message: format!(
                "column `a_vert`: its time mean is {mean:.2} m/s^2, which a vehicle's vertical acceleration does not keep; the column must exclude gravity (0 at rest, subtract {G_MPS2:.2} where it reads +g)"
            ),
        });
    }
    Ok(())
}

fn read_planar_drive_log(path: &Path, drive: &DriveConfig) -> Result<DriveLog, ScenarioError> {
    let a = Some(drive.accel_bound());
    if !has_column(path, "speed")? {
        let (t, rows) = read_columns_within(path, "t", ["a_long", "a_lat"], [a, a])?;
        return Ok(DriveLog {
            a: rows.iter().map(|r| mca_model::planar(r[0], r[1])).collect(),
            speed: None,
            t,
        });
    }
    let (t, rows) = read_columns_within(path, "t", ["a_long", "a_lat", "speed"], [a, a, None])?;
    if let Some((k, r)) = rows.iter().enumerate().find(|(_, r)| r[2] < 0.0) {
        return Err(ScenarioError::File {
            path: path.display().to_string(),
            message: format!("data row {}, column `speed`: {} is negative", k + 1, r[2]),
        });
    }
    Ok(DriveLog {
        a: rows.iter().map(|r| mca_model::planar(r[0], r[1])).collect(),
        speed: Some(rows.iter().map(|r| r[2]).collect()),
        t,
    })
}

/// The paper's multi-event signal at time `t`, m/s^2.
pub fn multi_event(t: f64) -> f64 {
    if (1.0..8.0).contains(&t) {
        0.5
    } else if (10.0..18.0).contains(&t) {
        0.5 * (2.0 * std::f64::consts::PI * 0.25 * (t - 10.0)).sin()
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn paper_set_has_21_scenarios() {
        assert_eq!(Scenario::paper_test_set().len(), 21);
    }

    #[test]
    fn multi_event_pieces() {
        let r = Scenario::parse("multi-event", &ScenarioParams::default())
            .unwrap()
            .reference(0.01)
            .unwrap();
        assert_eq!(r.len(), 2000);
        assert_eq!(r.samples[99][0], 0.0);
        assert_eq!(r.samples[100][0], 0.5);
        assert_eq!(r.samples[799][1], 0.5);
        assert_eq!(r.samples[800][1], 0.0);
        // t = 11 s: 0.5 sin(pi/2) = 0.5
        assert_relative_eq!(r.samples[1100][0], 0.5, max_relative = 1e-12);
        assert_eq!(r.samples[1800][0], 0.0);
    }

    #[test]
    fn sine_and_step_values() {
        let p = ScenarioParams {
            amplitude: Some(2.0),
            frequency: Some(0.25),
            duration: Some(4.0),
        };
        let r = Scenario::parse("sine", &p)
            .unwrap()
            .reference(0.01)
            .unwrap();
        assert_eq!(r.len(), 400);
        assert_relative_eq!(r.samples[100][0], 2.0, max_relative = 1e-12);
        let p = ScenarioParams {
            amplitude: Some(1.5),
            ..Default::default()
        };
        let r = Scenario::parse("step", &p)
            .unwrap()
            .reference(0.01)
            .unwrap();
        assert_eq!(r.samples[99][1], 0.0);
        assert_eq!(r.samples[100][1], 1.5);
    }

    #[test]
    fn bad_parameters_are_named() {
        let p = ScenarioParams {
            duration: Some(-1.0),
            ..Default::default()
        };
        let e = Scenario::parse("sine", &p).unwrap_err().to_string();
        assert!(e.contains("--duration") && e.contains("-1"), "{e}");
        let p = ScenarioParams {
            frequency: Some(1.0),
            ..Default::default()
        };
        let e = Scenario::parse("step", &p).unwrap_err().to_string();
        assert!(e.contains("--frequency"), "{e}");
        let e = Scenario::parse("zigzag", &ScenarioParams::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("zigzag"), "{e}");
    }
}
