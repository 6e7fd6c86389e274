//! # mca-rt: real time over UDP
//!
//! What puts the motion cueing between a vehicle simulation and a motion system: the packets
//! both sides speak ([`packet`]), sequence numbers ([`sequence`]), the `[serve]`, `[input]`,
//! `[output]` and `[motion_computer]` sections ([`config`]), the fixed-rate loop of `mca serve`
//! ([`serve`]), the motion computer that `mca emulator` runs ([`motion`]) and the clock that
//! paces `mca replay` ([`clock`]). Layouts, states and the loop's design are in
//! `docs/realtime.md`.
#![warn(missing_docs)]

pub mod clock;
/// The real-time link's configuration sections, defined in `mca-config`.
pub use mca_config::link as config;
pub mod machine;
pub mod motion;
pub mod packet;
pub mod record;
pub mod replay;
pub mod sequence;
pub mod serve;
pub mod ui;

pub use config::{
    InputConfig, InputKind, MotionComputerConfig, OutputConfig, OutputKind, ServeConfig,
};
