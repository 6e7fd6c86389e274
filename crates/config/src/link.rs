//! `[serve]` (the real-time loop), `[input]` (the vehicle simulation's stream), `[output]` (the
//! motion system's) and `[motion_computer]` (what `mca emulator` does as a motion computer),
//! defaulted and checked here.

use std::net::{IpAddr, SocketAddr};

use mca_model::config::{in_range, non_negative, positive, Invalid};
use mca_model::{check_key, section};
use serde::{Deserialize, Serialize};

/// The longest run `serve.duration_s` (and `mca emulator --duration`) may ask for, s.
pub const MAX_DURATION_S: f64 = 1e7;

/// The most memory the logging ring of `mca serve` may take, bytes.
pub const MAX_LOG_RING_BYTES: f64 = 256e6;

/// The size of one record on that ring, bytes, as an upper bound (the network crate asserts at
/// compile time that its record fits), so that the ring's size is checked with the file.
pub const LOG_RECORD_BYTES: usize = 416;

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
        let ring = self.log_capacity as f64 * LOG_RECORD_BYTES as f64;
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
        /// The senders accepted: IP addresses (`192.168.1.20`), addresses with a port
        /// (`192.168.1.20:5000`) or networks (`192.168.1.0/24`); empty: the loopback host only
        /// (127.0.0.1 and ::1). A non-loopback `listen` needs it. Packets from anyone else are
        /// refused and counted.
        pub from: Vec<String>,
        /// A file holding the shared key (hex, at least 32 digits) that authenticates every
        /// generic packet (version 2: an HMAC-SHA256 over the packet); empty: none (version 1,
        /// plain). BeamNG's packets carry no key: with `kind = "beamng"` it must be empty.
        pub key_file: String,
        /// A jump in the sequence number beyond this many packets is the sender's restart.
        pub restart_after: i64,
        /// The sender's rate: BeamNG's packets carry no sequence number, so an interval beyond
        /// 1.5 periods counts the packets missing, Hz.
        pub rate_hz: f64,
        /// Gain on the longitudinal specific force (negative flips the axis).
        pub scale_long: f64,
        /// Gain on the lateral specific force (negative flips the axis).
        pub scale_lat: f64,
        /// Gain on the vertical specific force (6-DoF; negative flips the axis).
        pub scale_vert: f64,
        /// Gain on the yaw rate (6-DoF; negative flips the axis).
        pub scale_yaw: f64,
        /// BeamNG: add the share of gravity of the car's pitch and roll to the specific force.
        pub tilt_gravity: bool,
    }
}

impl Default for InputConfig {
    fn default() -> Self {
        Self {
            kind: InputKind::Generic,
            listen: "127.0.0.1:4444".into(),
            from: Vec::new(),
            key_file: String::new(),
            restart_after: 1000,
            rate_hz: 100.0,
            scale_long: 1.0,
            scale_lat: 1.0,
            scale_vert: 1.0,
            scale_yaw: 1.0,
            tilt_gravity: true,
        }
    }
}

/// A sender `[input] from` accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sender {
    /// Any port of this address.
    Host(IpAddr),
    /// This address and port.
    Addr(SocketAddr),
    /// Any address of this network (address, prefix length).
    Net(IpAddr, u8),
}

impl Sender {
    /// The sender of a `from` entry.
    pub fn parse(v: &str) -> Option<Self> {
        if let Ok(a) = v.parse::<SocketAddr>() {
            return Some(Self::Addr(a));
        }
        if let Ok(ip) = v.parse::<IpAddr>() {
            return Some(Self::Host(ip));
        }
        let (ip, len) = v.split_once('/')?;
        let ip: IpAddr = ip.parse().ok()?;
        let len: u8 = len.parse().ok()?;
        let max = if ip.is_ipv4() { 32 } else { 128 };
        (len <= max).then_some(Self::Net(ip, len))
    }

    /// Whether a packet from `a` is this sender's.
    pub fn matches(&self, a: &SocketAddr) -> bool {
        let ip = canonical(a.ip());
        match *self {
            Self::Host(h) => canonical(h) == ip,
            Self::Addr(s) => canonical(s.ip()) == ip && s.port() == a.port(),
            Self::Net(n, len) => match (canonical(n), ip) {
                (IpAddr::V4(n), IpAddr::V4(ip)) => {
                    let mask = u32::MAX.checked_shl(32 - u32::from(len)).unwrap_or(0);
                    u32::from(n) & mask == u32::from(ip) & mask
                }
                (IpAddr::V6(n), IpAddr::V6(ip)) => {
                    let mask = u128::MAX.checked_shl(128 - u32::from(len)).unwrap_or(0);
                    u128::from(n) & mask == u128::from(ip) & mask
                }
                _ => false,
            },
        }
    }
}

/// An IPv4 address written as IPv6 (`::ffff:a.b.c.d`) as the IPv4 address it is.
fn canonical(ip: IpAddr) -> IpAddr {
    match ip {
        IpAddr::V6(v6) => v6.to_ipv4_mapped().map_or(IpAddr::V6(v6), IpAddr::V4),
        v4 => v4,
    }
}

/// The senders of the default (an empty `from`): the loopback host.
pub const LOOPBACK_SENDERS: [Sender; 2] = [
    Sender::Host(IpAddr::V4(std::net::Ipv4Addr::LOCALHOST)),
    Sender::Host(IpAddr::V6(std::net::Ipv6Addr::LOCALHOST)),
];

/// The shortest shared key, bytes.
pub const MIN_KEY_BYTES: usize = 16;

/// The shared key of a key file's text (hex digits, whitespace around them ignored).
pub fn parse_key(text: &str) -> Result<Vec<u8>, String> {
    let t = text.trim();
    if !t.len().is_multiple_of(2) || !t.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err("is not a key: an even number of hex digits is expected".into());
    }
    let key: Vec<u8> = (0..t.len())
        .step_by(2)
        .filter_map(|i| u8::from_str_radix(&t[i..i + 2], 16).ok())
        .collect();
    if key.len() < MIN_KEY_BYTES {
        return Err(format!(
            "holds {} bytes; a key has at least {MIN_KEY_BYTES} ({} hex digits)",
            key.len(),
            2 * MIN_KEY_BYTES
        ));
    }
    Ok(key)
}

/// The key of a key file.
pub fn read_key(key: &str, path: &str) -> Result<Vec<u8>, Invalid> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Invalid::new(key, path, &format!("cannot be read: {e}")))?;
    parse_key(&text).map_err(|e| Invalid::new(key, path, &e))
}

impl InputConfig {
    /// The senders accepted (validated).
    pub fn senders(&self) -> Result<Vec<Sender>, Invalid> {
        if self.from.is_empty() {
            return Ok(LOOPBACK_SENDERS.to_vec());
        }
        self.from
            .iter()
            .enumerate()
            .map(|(i, v)| {
                Sender::parse(v).ok_or_else(|| {
                    Invalid::new(
                        &format!("input.from[{i}]"),
                        v,
                        "is not an IP address, an address with a port or a network (10.0.0.0/24)",
                    )
                })
            })
            .collect()
    }

    /// The shared key, where `key_file` names one (read and checked).
    pub fn key(&self) -> Result<Option<Vec<u8>>, Invalid> {
        if self.key_file.is_empty() {
            return Ok(None);
        }
        read_key("input.key_file", &self.key_file).map(Some)
    }

    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let listen = address("input.listen", &self.listen)?;
        self.senders()?;
        if self.from.is_empty() && !listen.ip().is_loopback() {
            return Err(Invalid::new(
                "input.listen",
                &self.listen,
                "listens beyond this host: input.from must name the senders it accepts (the \
                 vehicle simulation's address or network), or anyone on the network could \
                 drive the platform",
            ));
        }
        if !self.key_file.is_empty() && self.kind == InputKind::Beamng {
            return Err(Invalid::new(
                "input.key_file",
                &self.key_file,
                "BeamNG's packets carry no key: with kind = \"beamng\" it must be empty (input.from \
                 names BeamNG's host instead)",
            ));
        }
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
        check_key!(in_range, "input": self.scale_vert, -10.0, 10.0, "")?;
        check_key!(in_range, "input": self.scale_yaw, -10.0, 10.0, "")?;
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

/// The most operator's-console clients served at once (a further one is refused, so that
/// browsers left open cannot pile up threads).
pub const MAX_UI_CLIENTS: i64 = 16;

section! {
    /// The operator's console of `mca serve` (`--ui`): a web page the serve process serves
    /// itself, live from the logging side of the loop, with engage, wash out, park, stop and
    /// reset for the holder of the token.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct UiConfig {
        /// The console's address (`IP:PORT`); empty: no console. An address other than
        /// loopback needs `token`.
        pub addr: String,
        /// The operators' token, sent by the page in the `X-MCA-Token` header with each
        /// control; empty: a random one each run, printed by serve (loopback only). Without it
        /// the page is read-only.
        pub token: String,
        /// The live stream's rate, Hz.
        pub rate_hz: f64,
        /// The history a page is given when it connects, s.
        pub history_s: f64,
        /// The most pages connected at once.
        pub max_clients: i64,
    }
}

impl Default for UiConfig {
    fn default() -> Self {
        Self {
            addr: String::new(),
            token: String::new(),
            rate_hz: 30.0,
            history_s: 20.0,
            max_clients: 8,
        }
    }
}

impl UiConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        if !self.addr.is_empty() {
            let a = address("ui.addr", &self.addr)?;
            if !a.ip().is_loopback() && self.token.is_empty() {
                return Err(Invalid::new(
                    "ui.addr",
                    &self.addr,
                    "is not a loopback address: an operator's console on the network needs \
                     ui.token (anyone who can reach it could otherwise move the platform)",
                ));
            }
        }
        if !self.token.is_empty()
            && (self.token.len() < 8
                || !self
                    .token
                    .chars()
                    .all(|c| c.is_ascii_graphic() && c != '"' && c != '\\'))
        {
            return Err(Invalid::new(
                "ui.token",
                "(not shown)",
                "must be at least 8 printable ASCII characters without quotes or backslashes",
            ));
        }
        check_key!(in_range, "ui": self.rate_hz, 30.0, 100.0, "Hz")?;
        check_key!(in_range, "ui": self.history_s, 1.0, 120.0, "s")?;
        if !(1..=MAX_UI_CLIENTS).contains(&self.max_clients) {
            return Err(Invalid::new(
                "ui.max_clients",
                self.max_clients,
                &format!("must be between 1 and {MAX_UI_CLIENTS}"),
            ));
        }
        Ok(())
    }

    /// The console's address, where one is asked for (validated).
    pub fn socket_addr(&self) -> Result<Option<SocketAddr>, Invalid> {
        if self.addr.is_empty() {
            return Ok(None);
        }
        address("ui.addr", &self.addr).map(Some)
    }
}
