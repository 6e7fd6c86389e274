//! # mca-model: the motion platform
//!
//! The 12-state, 4-input platform of a driving simulator's motion system as in
//! `docs/problem.md` section 1. Two channels, longitudinal (surge `s_long`, pitch tilt
//! `theta_long`) and lateral (sway `s_lat`, roll tilt `theta_lat`); per channel
//!
//! ```text
//! theta' = omega,  omega' = a_rot,  s' = v,  v' = a_tran,  a' = (a_cmd - a) / tau
//! ```
//!
//! discretised exactly (zero-order hold) over `Ts`. The driver feels the specific force
//! `f_long = a_long_tran + g sin(theta_long)`, `f_lat = a_lat_tran - g cos(theta_long) sin(theta_lat)`.
//! SI units throughout (rad, rad/s, m, m/s, m/s^2); the configuration file writes angles in degrees
//! where a key says `_deg`.
//!
//! ```
//! use mca_model::{ModelConfig, PlatformModel, State, Input, ix};
//! let model = PlatformModel::new(&ModelConfig::default());
//! let mut x = State::zeros();
//! x[ix::THETA_LONG] = 0.1;
//! let f = model.output(&x);
//! assert!((f[0] - 9.81 * 0.1f64.sin()).abs() < 1e-12);
//! let x1 = model.step(&x, &Input::new(1.0, 0.0, 0.0, 0.0));
//! assert!(x1[ix::A_LONG_TRAN] > 0.0);
//! ```
#![warn(missing_docs)]

pub mod checksum;
pub mod config;
pub mod json;
pub mod platform;

pub use config::{Bound, ConfigError, Limits, ModelConfig};
pub use platform::{
    iu, ix, Braking, BrakingCoefficients, ChainCoefficients, Channel, ConstraintShape, Constraints,
    Input, LinearForm, Output, PlatformModel, State, StateConstraint, WashoutWeight, CHANNELS,
    INPUT_NAMES, INPUT_UNITS, LAT, LONG, NU, NX, NY, STATE_NAMES, STATE_UNITS,
};
