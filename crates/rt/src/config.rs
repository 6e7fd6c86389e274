//! `[serve]` (the real-time loop), `[input]` (the vehicle simulation's stream), `[output]` (the
//! motion system's) and `[motion_computer]` (what `mca emulator` does as a motion computer),
//! defaulted and checked here.

use std::net::SocketAddr;

use mca_model::config::{in_range, non_negative, positive, Invalid};
use mca_model::{check_key, section};
use serde::{Deserialize, Serialize};

/// The longest run `serve.duration_s` (and `mca emulator --duration`) may ask for, s.
pub const MAX_DURATION_S: f64 = 1e7;

/// The most memory the logging ring of `mca serve` may take, bytes.
pub const MAX_LOG_RING_BYTES: f64 = 256e6;

/// The vehicle simulation's packet format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum InputKind {
    /// The generic packet (`docs/realtime.md`).
    Generic,
    /// BeamNG.drive's MotionSim packet ("BNG1", 88 bytes).
    Beamng,
}

impl InputKind {
    /// The name, as in the configuration.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Generic => "generic",
            Self::Beamng => "beamng",
        }
    }
}

/// The motion system's packet format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum OutputKind {
    /// The Moog 6DOF2000E's Ethernet DOF mode (big-endian).
    Moog,
    /// The generic pose packet (`docs/realtime.md`).
    Generic,
}

impl OutputKind {
    /// The name, as in the configuration.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Moog => "moog",
            Self::Generic => "generic",
        }
    }
}

section! {
    /// The real-time loop of `mca serve`.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct ServeConfig {
        /// Ask for `SCHED_FIFO` at `priority` and lock the process's memory (`mlockall`); where
        /// the system refuses, a warning, and the loop runs without.
        pub realtime: bool,
        /// The `SCHED_FIFO` priority (1 to 99) with `realtime`.
        pub priority: i64,
        /// The loop sleeps until this long before each deadline, then spins to it, ms.
        pub spin_ms: f64,
        /// Stop (wash out, park, write the summary) after this long; 0 for until SIGINT or
        /// SIGTERM, s.
        pub duration_s: f64,
        /// Rows the lock-free ring to the logging thread holds (a full ring drops rows, counted).
        pub log_capacity: i64,
        /// The live status line's refresh rate on a terminal, Hz.
        pub status_hz: f64,
        /// The longest a shutdown waits for the washout and the platform's park, s.
        pub shutdown_timeout_s: f64,
    }
}

impl Default for ServeConfig {
    fn default() -> Self {
        Self {
            realtime: false,
            priority: 50,
            spin_ms: 0.2,
            duration_s: 0.0,
            log_capacity: 16384,
            status_hz: 2.0,
            shutdown_timeout_s: 15.0,
        }
    }
}

fn address(key: &str, v: &str) -> Result<SocketAddr, Invalid> {
    v.parse()
        .map_err(|_| Invalid::new(key, v, "is not an IP address with a port (127.0.0.1:4444)"))
}

impl ServeConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        if !(1..=99).contains(&self.priority) {
            return Err(Invalid::new(
                "serve.priority",
                self.priority,
                "must be between 1 and 99",
            ));
        }
        check_key!(in_range, "serve": self.spin_ms, 0.0, 5.0, "ms")?;
        check_key!(in_range, "serve": self.duration_s, 0.0, MAX_DURATION_S, "s")?;
        if !(64..=1 << 24).contains(&self.log_capacity) {
            return Err(Invalid::new(
                "serve.log_capacity",
                self.log_capacity,
                "must be between 64 and 16777216",
            ));
        }
        let ring = self.log_capacity as f64 * std::mem::size_of::<crate::serve::Record>() as f64;
        if ring > MAX_LOG_RING_BYTES {
            return Err(Invalid::new(
                "serve.log_capacity",
                self.log_capacity,
                &format!(
                    "its ring would take {}, more than the {} allowed",
                    mca_model::config::bytes(ring),
                    mca_model::config::bytes(MAX_LOG_RING_BYTES)
                ),
            ));
        }
        check_key!(in_range, "serve": self.status_hz, 0.1, 100.0, "Hz")?;
        check_key!(in_range, "serve": self.shutdown_timeout_s, 0.1, 600.0, "s")?;
        Ok(())
    }
}

section! {
    /// The vehicle simulation's stream into `mca serve`.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct InputConfig {
        /// The packet format: `generic` or `beamng`.
        pub kind: InputKind,
        /// The address the loop listens on (`IP:PORT`).
        pub listen: String,
        /// A jump in the sequence number beyond this many packets is the sender's restart.
        pub restart_after: i64,
        /// The sender's rate: BeamNG's packets carry no sequence number, so an interval beyond
        /// 1.5 periods counts the packets missing, Hz.
        pub rate_hz: f64,
        /// Gain on the longitudinal specific force (negative flips the axis).
        pub scale_long: f64,
        /// Gain on the lateral specific force (negative flips the axis).
        pub scale_lat: f64,
        /// BeamNG: add the share of gravity of the car's pitch and roll to the specific force.
        pub tilt_gravity: bool,
    }
}

impl Default for InputConfig {
    fn default() -> Self {
        Self {
            kind: InputKind::Generic,
            listen: "127.0.0.1:4444".into(),
            restart_after: 1000,
            rate_hz: 100.0,
            scale_long: 1.0,
            scale_lat: 1.0,
            tilt_gravity: true,
        }
    }
}

impl InputConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        address("input.listen", &self.listen)?;
        if !(1..=1 << 30).contains(&self.restart_after) {
            return Err(Invalid::new(
                "input.restart_after",
                self.restart_after,
                "must be between 1 and 1073741824",
            ));
        }
        check_key!(in_range, "input": self.rate_hz, 1.0, 10_000.0, "Hz")?;
        check_key!(in_range, "input": self.scale_long, -10.0, 10.0, "")?;
        check_key!(in_range, "input": self.scale_lat, -10.0, 10.0, "")?;
        Ok(())
    }

    /// The listening address (validated).
    pub fn listen_addr(&self) -> Result<SocketAddr, Invalid> {
        address("input.listen", &self.listen)
    }
}

section! {
    /// The motion system's stream out of `mca serve`.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct OutputConfig {
        /// The packet format: `moog` or `generic`.
        pub kind: OutputKind,
        /// The motion computer's address (`IP:PORT`); only its answers are read.
        pub to: String,
        /// The local address the loop sends from and hears the feedback on (`IP:PORT`, port 0:
        /// any).
        pub bind: String,
        /// The rate the motion system is sent at (the Moog's 60 Hz), Hz.
        pub send_hz: f64,
        /// No feedback for this long is the platform's silence: a fault, ms.
        pub feedback_timeout_ms: f64,
        /// The longest the platform may take to engage, s.
        pub engage_timeout_s: f64,
    }
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            kind: OutputKind::Moog,
            to: "127.0.0.1:7000".into(),
            bind: "0.0.0.0:0".into(),
            send_hz: 60.0,
            feedback_timeout_ms: 200.0,
            engage_timeout_s: 10.0,
        }
    }
}

impl OutputConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        address("output.to", &self.to)?;
        address("output.bind", &self.bind)?;
        check_key!(in_range, "output": self.send_hz, 1.0, 2000.0, "Hz")?;
        check_key!(in_range, "output": self.feedback_timeout_ms, 10.0, 10_000.0, "ms")?;
        check_key!(in_range, "output": self.engage_timeout_s, 0.1, 600.0, "s")?;
        Ok(())
    }

    /// The motion computer's and the local address (validated).
    pub fn addrs(&self) -> Result<(SocketAddr, SocketAddr), Invalid> {
        Ok((
            address("output.to", &self.to)?,
            address("output.bind", &self.bind)?,
        ))
    }
}

section! {
    /// `mca emulator` as a motion computer: its state machine's times and watchdog (its legs
    /// are `[hexapod]`'s, its servos `[emulator]`'s).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct MotionComputerConfig {
        /// No command for longer than this while engaged latches the watchdog fault, ms.
        pub watchdog_ms: f64,
        /// The rise from the settled pose to neutral when engaging, s.
        pub engage_s: f64,
        /// The descent to the settled pose when parking (on a park command or a fault), s.
        pub park_s: f64,
        /// How far below neutral the settled (parked) pose lies, m.
        pub settle_m: f64,
        /// The servos' integration rate, Hz.
        pub servo_rate_hz: f64,
    }
}

impl Default for MotionComputerConfig {
    fn default() -> Self {
        Self {
            watchdog_ms: 100.0,
            engage_s: 2.0,
            park_s: 3.0,
            settle_m: 0.25,
            servo_rate_hz: 1000.0,
        }
    }
}

impl MotionComputerConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check_key!(in_range, "motion_computer": self.watchdog_ms, 5.0, 10_000.0, "ms")?;
        check_key!(positive, "motion_computer": self.engage_s)?;
        check_key!(positive, "motion_computer": self.park_s)?;
        check_key!(non_negative, "motion_computer": self.settle_m)?;
        check_key!(in_range, "motion_computer": self.servo_rate_hz, 100.0, 100_000.0, "Hz")?;
        Ok(())
    }
}
