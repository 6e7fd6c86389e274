//! # mca-model: the motion platform
//!
//! The platform of a driving simulator's motion system as in `docs/problem.md` section 1: 18
//! states and 6 inputs. The paper's two channels, longitudinal (surge `s_long`, pitch tilt
//! `theta_long`) and lateral (sway `s_lat`, roll tilt `theta_lat`), are the first 12 states and
//! 4 inputs; heave (`s_vert`) and yaw (`psi`) follow, cued when `platform.dof = 6`. Per channel
//!
//! ```text
//! theta' = omega,  omega' = a_rot,  s' = v,  v' = a_tran,  a' = (a_cmd - a) / tau
//! ```
//!
//! discretised exactly (zero-order hold) over `Ts`. The driver feels the specific force
//! `f_long = a_long_tran + g sin(theta_long)`, `f_lat = a_lat_tran - g cos(theta_long) sin(theta_lat)`
//! (in 6-DoF turned by the yaw), `f_vert - g` and the yaw rate ([`PlatformModel::output`]).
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
//! let x1 = model.step(&x, &mca_model::planar_input(1.0, 0.0, 0.0, 0.0));
//! assert!(x1[ix::A_LONG_TRAN] > 0.0);
//! ```
#![warn(missing_docs)]

pub mod checksum;
pub mod config;
pub mod json;
pub mod platform;

pub use config::{Bound, ConfigError, Limits, ModelConfig};
pub use platform::{
    iu, ix, iy, planar, planar_input, Braking, BrakingCoefficients, Chain, ChainCoefficients,
    Channel, ConstraintShape, Constraints, Dof, Input, LinearForm, Output, PlatformModel, State,
    StateConstraint, WashoutWeight, CHAINS, CHANNELS, HEAVE, INPUT_NAMES, INPUT_UNITS, LAT, LONG,
    NU, NU4, NX, NX4, NY, OUTPUT_NAMES, OUTPUT_UNITS, STATE_NAMES, STATE_UNITS, YAW,
};
