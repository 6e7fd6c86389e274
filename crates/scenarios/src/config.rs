//! The scenario crate's sections: `[track]` (a lap's speed profile), `[perception]` (the otolith
//! model that forms the reference), `[drive]` (drive logs), with their defaults and checks.

use mca_model::config::{finite, non_negative, positive, Invalid};
use mca_model::{check_key, section};
use serde::{Deserialize, Serialize};

section! {
    /// Track drives: the quasi-steady-state speed profile along a track's centre line.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct TrackConfig {
        /// Top speed, km/h.
        pub v_max_kmh: f64,
        /// Largest lateral acceleration, m/s^2.
        pub a_lat_max_mps2: f64,
        /// Largest longitudinal acceleration (driving), m/s^2.
        pub a_long_max_mps2: f64,
        /// Largest deceleration (braking, positive), m/s^2.
        pub a_brake_max_mps2: f64,
        /// Combine the lateral and longitudinal limits in a friction ellipse
        /// `(a_long / a_long_limit)^2 + (a_lat / a_lat_max)^2 <= 1` instead of applying each alone.
        pub friction_ellipse: bool,
        /// Arc-length step of the resampled centre line, m.
        pub step_m: f64,
        /// Length of the periodic Gaussian (its standard deviation) smoothing the centre line, m.
        pub smoothing_m: f64,
        /// The road's roughness for the heave channel: an ISO 8608 class `"A"` (smoothest) to
        /// `"H"` through a quarter-car, or `""` for a level road (no vertical reference).
        pub road_class: String,
        /// The seed of the road profile's random phases.
        pub road_seed: u64,
    }
}

section! {
    /// The otolith perception model `K (1 + tau_a s) / ((1 + tau_L s)(1 + tau_s s))` applied to a
    /// drive's specific force to form the reference.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct PerceptionConfig {
        /// Apply the model (false: the vehicle's specific force, times `scale`, is the reference).
        pub enabled: bool,
        /// Static gain `K`.
        pub k: f64,
        /// Lead time constant `tau_a`, s.
        pub tau_a_s: f64,
        /// Lag time constant `tau_L`, s.
        pub tau_l_s: f64,
        /// Short lag time constant `tau_s`, s.
        pub tau_s_s: f64,
        /// `exact` (zero-order hold) or `tustin` (bilinear).
        pub discretisation: Discretisation,
        /// An extra factor on the reference.
        pub scale: f64,
        /// A further factor on the longitudinal reference (times `scale`).
        pub scale_long: f64,
        /// A further factor on the lateral reference (times `scale`).
        pub scale_lat: f64,
        /// A further factor on the vertical reference (times `scale`; 6-DoF).
        pub scale_vert: f64,
        /// A further factor on the yaw-rate reference (times `scale`; 6-DoF).
        pub scale_yaw: f64,
        /// The semicircular canals' adaptation time constant `tau_a` of
        /// `tau_a tau_L s^2 / ((1 + tau_a s)(1 + tau_L s))`, the yaw rate's model, s.
        pub canal_tau_a_s: f64,
        /// The canals' time constant `tau_L`, s.
        pub canal_tau_l_s: f64,
        /// The yaw-rate perception threshold (a platform yaw rate above it of the other sign to
        /// the reference's, or while the reference is below it, is a false cue), deg/s.
        pub yaw_threshold_deg_s: f64,
    }
}

/// How a continuous filter is discretised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Discretisation {
    /// Exact for inputs held over each step (zero-order hold).
    Exact,
    /// The bilinear (Tustin) transform.
    Tustin,
}

section! {
    /// Drive logs (`drive:PATH`).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct DriveConfig {
        /// Cut-off of the zero-phase low-pass applied to the logged accelerations (0 for none), Hz.
        pub lowpass_hz: f64,
        /// Largest magnitude an acceleration of a drive log or a force of a reference file
        /// (`csv:PATH`) may have; a larger value is refused with its line (a glitch, or a file in
        /// another unit), m/s^2.
        pub max_accel_mps2: f64,
        /// Largest magnitude a drive log's yaw rate may have; a larger value is refused with its
        /// line (a log in deg/s reads as rad/s), deg/s.
        pub max_yaw_rate_deg_s: f64,
    }
}

impl Default for TrackConfig {
    fn default() -> Self {
        Self {
            v_max_kmh: 120.0,
            a_lat_max_mps2: 8.0,
            a_long_max_mps2: 4.0,
            a_brake_max_mps2: 8.0,
            friction_ellipse: false,
            step_m: 1.0,
            smoothing_m: 10.0,
            road_class: String::new(),
            road_seed: 1,
        }
    }
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            k: 0.4,
            tau_a_s: 10.0,
            tau_l_s: 5.0,
            tau_s_s: 0.016,
            discretisation: Discretisation::Exact,
            scale: 1.0,
            scale_long: 1.0,
            scale_lat: 1.0,
            scale_vert: 1.0,
            scale_yaw: 1.0,
            canal_tau_a_s: 80.0,
            canal_tau_l_s: 5.73,
            yaw_threshold_deg_s: 2.6,
        }
    }
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            lowpass_hz: 0.0,
            // 10 g: above any road vehicle's acceleration, below a unit error's (mm/s^2, ft/s^2
            // at speed) or a sensor's spike
            max_accel_mps2: 100.0,
            // a spinning car turns at about 180 deg/s; a log in deg/s gives values far above
            // its rad/s reading
            max_yaw_rate_deg_s: 360.0,
        }
    }
}

impl TrackConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check_key!(positive, "track": self.v_max_kmh)?;
        check_key!(positive, "track": self.a_lat_max_mps2)?;
        check_key!(positive, "track": self.a_long_max_mps2)?;
        check_key!(positive, "track": self.a_brake_max_mps2)?;
        check_key!(positive, "track": self.step_m)?;
        check_key!(non_negative, "track": self.smoothing_m)?;
        if !self.road_class.is_empty() && self.road_class_gd().is_none() {
            return Err(Invalid::new(
                "track.road_class",
                format!("\"{}\"", self.road_class),
                "must be an ISO 8608 class \"A\" to \"H\", or \"\" for a level road",
            ));
        }
        Ok(())
    }
}

impl TrackConfig {
    /// `Gd(n0)` of the road class, m^3 (`None`: a level road, or not a class).
    pub fn road_class_gd(&self) -> Option<f64> {
        let mut c = self.road_class.chars();
        match (c.next(), c.next()) {
            (Some(l), None) => crate::road::iso_8608_gd(l),
            _ => None,
        }
    }
}

impl PerceptionConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check_key!(positive, "perception": self.k)?;
        check_key!(non_negative, "perception": self.tau_a_s)?;
        check_key!(positive, "perception": self.tau_l_s)?;
        check_key!(positive, "perception": self.tau_s_s)?;
        if (self.tau_l_s - self.tau_s_s).abs() <= 1e-9 * self.tau_l_s {
            return Err(Invalid::new(
                "perception.tau_s_s",
                self.tau_s_s,
                "must differ from perception.tau_l_s",
            ));
        }
        check_key!(finite, "perception": self.scale)?;
        check_key!(finite, "perception": self.scale_long)?;
        check_key!(finite, "perception": self.scale_lat)?;
        check_key!(finite, "perception": self.scale_vert)?;
        check_key!(finite, "perception": self.scale_yaw)?;
        check_key!(positive, "perception": self.canal_tau_a_s)?;
        check_key!(positive, "perception": self.canal_tau_l_s)?;
        check_key!(positive, "perception": self.yaw_threshold_deg_s)?;
        if (self.canal_tau_a_s - self.canal_tau_l_s).abs() <= 1e-9 * self.canal_tau_a_s {
            return Err(Invalid::new(
                "perception.canal_tau_l_s",
                self.canal_tau_l_s,
                "must differ from perception.canal_tau_a_s",
            ));
        }
        Ok(())
    }
}

impl DriveConfig {
    /// Checks every value for a sampling step of `ts_s` (the low-pass must lie below its
    /// Nyquist frequency); the first refusal names its key.
    pub fn validate(&self, ts_s: f64) -> Result<(), Invalid> {
        check_key!(non_negative, "drive": self.lowpass_hz)?;
        check_key!(positive, "drive": self.max_accel_mps2)?;
        check_key!(positive, "drive": self.max_yaw_rate_deg_s)?;
        if self.lowpass_hz > 0.0 && self.lowpass_hz >= 0.5 / ts_s {
            return Err(Invalid::new(
                "drive.lowpass_hz",
                mca_model::config::num(self.lowpass_hz),
                "must lie below the Nyquist frequency 1 / (2 platform.ts_s)",
            ));
        }
        Ok(())
    }
}

impl DriveConfig {
    /// The bound of an acceleration column (`max_accel_mps2`).
    pub fn accel_bound(&self) -> crate::csvref::Bound<'static> {
        crate::csvref::Bound {
            max_abs: self.max_accel_mps2,
            key: "drive.max_accel_mps2",
            written: self.max_accel_mps2,
            unit: "m/s^2",
            to_key_unit: 1.0,
        }
    }

    /// The bound of the yaw-rate column, in rad/s (`max_yaw_rate_deg_s`).
    pub fn yaw_rate_bound(&self) -> crate::csvref::Bound<'static> {
        crate::csvref::Bound {
            max_abs: self.max_yaw_rate_deg_s.to_radians(),
            key: "drive.max_yaw_rate_deg_s",
            written: self.max_yaw_rate_deg_s,
            unit: "rad/s",
            to_key_unit: 180.0 / std::f64::consts::PI,
        }
    }
}

/// What a scenario is built with: the platform's step and this crate's sections (the whole file
/// hands them over, `mca_config::Config::scenario`).
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioConfig {
    /// The control and sampling step `Ts`, s.
    pub ts_s: f64,
    /// `[track]`.
    pub track: TrackConfig,
    /// `[perception]`.
    pub perception: PerceptionConfig,
    /// `[drive]`.
    pub drive: DriveConfig,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            ts_s: mca_model::config::PlatformConfig::default().ts_s,
            track: TrackConfig::default(),
            perception: PerceptionConfig::default(),
            drive: DriveConfig::default(),
        }
    }
}
