//! # mca-hexapod: the 6-DoF platform under the cockpit
//!
//! A 6-6 Stewart-Gough platform ([`kinematics::Hexapod`], from `[hexapod]`): inverse kinematics
//! in closed form, the leg Jacobian, forward kinematics by Newton's method from the last pose,
//! leg velocities and accelerations, the map from the motion cueing algorithm's four degrees of
//! freedom to a pose, and the specific force at the head in full 3-D; each leg's servo
//! ([`servo::Servo`]); the emulator plant ([`emulator::Emulator`], from `[emulator]`); and the
//! workspace as the MCA sees it ([`workspace`]). Frames, angles and the default geometry are
//! documented in `docs/hexapod.md`.
//!
//! ```
//! use mca_hexapod::{config::HexapodConfig, kinematics::Hexapod};
//! let hex = Hexapod::new(&HexapodConfig::default()).unwrap();
//! let neutral = hex.neutral_pose();
//! let legs = hex.legs(&neutral);
//! assert!(legs.iter().all(|l| (l - hex.neutral_leg).abs() < 1e-12));
//! let back = hex.forward(&legs, &neutral).unwrap();
//! assert!((back.position - neutral.position).norm() < 1e-12);
//! ```
#![warn(missing_docs)]

pub mod config;
pub mod emulator;
pub mod kinematics;
pub mod servo;
pub mod workspace;

pub use config::{EmulatorConfig, HexapodConfig};
pub use emulator::{Emulator, EmulatorSample};
pub use kinematics::{Hexapod, Motion, Pose, Twist, LEG_STATES};
