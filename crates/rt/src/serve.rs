//! The fixed-rate loop of `mca serve`: a vehicle simulation's packets in, the supervised
//! controller at the configuration's step, the motion system's packets out at its own rate.
//!
//! # The loop
//!
//! One thread (the caller's; `SCHED_FIFO` and locked memory with `[serve] realtime`, where the
//! system allows) waits for absolute deadlines: the cueing ticks `t0 + k Ts` and the send ticks
//! `t0 + j / send_hz`. It sleeps in `ppoll` on both sockets until `spin_ms` before the next
//! deadline, then spins to it; a packet that arrives while it sleeps is read at once (both
//! sockets are non-blocking) and stamped with its arrival. A tick that wakes after the next
//! one's deadline counts a deadline miss; ticks whose deadline passed altogether are skipped
//! (counted as overruns), never run in a burst to catch up.
//!
//! At a cueing tick the newest input sample (by sequence number) is the reference. The input is
//! fresh while that sample is younger than two input periods and a step (`2 / input.rate_hz +
//! Ts`): a sender at its own rate and clock (60 Hz, or 100 Hz beside the loop's 100 Hz, with
//! jitter) leaves some ticks without a new sample, which is no staleness. The supervisor
//! ([`mca_cueing::supervisor::Supervisor`]) steps the controller and sends the command through
//! its fallback chain to the loop's own copy of the 12-state model: the platform follows the
//! pose that model commands, and the model's state is what the controller measures (the MCA
//! plans on its model, as in front of any motion system). At a send tick the pose between the
//! last tick's state and the next one (interpolated at the send's time) goes out, its legs
//! checked against their stroke (a pose beyond is pulled toward neutral until inside, counted).
//!
//! # The platform link
//!
//! `connecting` (DOF mode at neutral until the platform answers) `-> resetting` (where it
//! answers with a latched fault: reset until idle) `-> engaging` (engage at neutral until it
//! reports engaged, within `engage_timeout_s`) `-> engaged` (new positions; the supervisor starts
//! parked and engages through its ramp once the input has been valid and fresh for
//! `supervisor.reengage_s`, the blend from neutral) `-> parking` (on shutdown, after the
//! supervisor washed out: park until the platform reports idle) `-> done`.
//! No answer for `feedback_timeout_ms`, a latched fault, or the platform leaving `engaged` is a
//! link `fault`: the supervisor washes out, and the loop sends park until it stops.
//!
//! # Logging
//!
//! Every tick, send and event goes as a fixed-size record through a lock-free ring
//! ([`rtrb`]) to a logging thread, which writes `trace.csv`, `sends.csv` and `events.csv`,
//! prints the events and, on a terminal, the live status line; a full ring drops records
//! (counted), never blocks the loop. The tick allocates nothing.

use std::io::{IsTerminal, Write};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mca_cueing::config::CueingConfig;
use mca_cueing::supervisor::{Request, Rung, Supervisor, SupervisorState};
use mca_cueing::{Controller, StepStatus};
use mca_hexapod::Hexapod;
use mca_model::{ix, Constraints, Input, Output, PlatformModel, State};
use serde::Serialize;

use crate::clock::{self, percentile, Woke};
use crate::config::{InputConfig, InputKind, OutputConfig, OutputKind, Sender, ServeConfig};
use crate::motion::{pose_of, Envelope};
use crate::packet::moog::{self, fault, state, Word};
use crate::packet::{beamng, generic_input, generic_output, Dofs, PacketError, VehicleSample};
use crate::sequence::{SequenceTracker, Verdict};

/// Why `mca serve` could not run.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// A refused configuration value.
    #[error("{0}")]
    Config(mca_model::config::Invalid),
    /// A socket could not be opened.
    #[error("cannot open the {what} socket on {addr}: {err}")]
    Socket {
        /// Which socket.
        what: &'static str,
        /// Its address.
        addr: SocketAddr,
        /// Why.
        err: std::io::Error,
    },
    /// The loop panicked (a defect): the platform was sent park and the summary written.
    #[error("the real-time loop panicked ({0}): the platform was sent park; see summary.json")]
    Panicked(String),
    /// The supervisor cannot be made of the configuration.
    #[error("the supervisor's braking law does not bring this configuration's platform to rest")]
    NoSupervisor,
    /// An output file could not be written.
    #[error("cannot write {path}: {err}")]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        err: std::io::Error,
    },
}

impl From<mca_model::config::Invalid> for ServeError {
    fn from(e: mca_model::config::Invalid) -> Self {
        Self::Config(e)
    }
}

/// The platform link's state (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Link {
    /// Waiting for the platform's first answer.
    Connecting,
    /// Resetting a latched fault.
    Resetting,
    /// Engaging.
    Engaging,
    /// Engaged: the cueing drives it.
    Engaged,
    /// Parking on shutdown.
    Parking,
    /// A fault of the link or the platform: parking.
    Fault,
    /// Parked after a shutdown: the loop ends.
    Done,
}

impl Link {
    /// The name written in logs.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Connecting => "connecting",
            Self::Resetting => "resetting",
            Self::Engaging => "engaging",
            Self::Engaged => "engaged",
            Self::Parking => "parking",
            Self::Fault => "fault",
            Self::Done => "done",
        }
    }
}

/// The generic pose packet's number of a supervisor state.
pub fn supervisor_code(s: Option<SupervisorState>) -> u16 {
    match s {
        None | Some(SupervisorState::Idle) => 0,
        Some(SupervisorState::Engaging) => 1,
        Some(SupervisorState::Engaged) => 2,
        Some(SupervisorState::WashingOut) => 3,
        Some(SupervisorState::Parked) => 4,
        Some(SupervisorState::Fault) => 5,
    }
}

/// The head's degrees of freedom relative to neutral that the model's state commands (as
/// [`Hexapod::mca_pose`]: `roll = -theta_lat`, `pitch = -theta_long`).
pub fn dofs_of_state(x: &State) -> Dofs {
    Dofs {
        q: [
            x[ix::S_LONG],
            x[ix::S_LAT],
            0.0,
            -x[ix::THETA_LAT],
            -x[ix::THETA_LONG],
            0.0,
        ],
    }
}

/// One cueing tick, as logged.
#[derive(Clone, Copy, Debug)]
pub struct TickRow {
    /// The tick's deadline since the loop's start, s.
    pub t: f64,
    /// How late the tick woke, us.
    pub lateness_us: f64,
    /// Wall time of the supervised step, us.
    pub solve_us: f64,
    /// The reference sample's simulation time (NaN where none).
    pub sample_t: f64,
    /// Whether a new sample arrived since the last tick.
    pub new: bool,
    /// Whether the input was fresh (the newest sample younger than two input periods and a
    /// step), as the supervisor was told.
    pub fresh: bool,
    /// The reference, m/s^2.
    pub f_ref: Output,
    /// The model's specific force, m/s^2.
    pub f: Output,
    /// The model's state.
    pub x: State,
    /// The command.
    pub u: Input,
    /// The supervisor's state (`None` before the platform engaged).
    pub supervisor: Option<SupervisorState>,
    /// The rung sent.
    pub rung: Rung,
    /// The controller's status.
    pub status: StepStatus,
    /// The link.
    pub link: Link,
    /// The platform's last reported machine state.
    pub platform: u32,
    /// Its latched faults.
    pub faults: u32,
    /// Input packets lost so far (sequence gaps).
    pub gaps: u64,
    /// Deadline misses so far.
    pub misses: u64,
    /// Steps on a fallback rung so far.
    pub fallbacks: u64,
    /// Invalid packets so far (both sockets).
    pub invalid: u64,
}

/// One send, as logged.
#[derive(Clone, Copy, Debug)]
pub struct SendRow {
    /// The send's deadline since the loop's start, s.
    pub t: f64,
    /// How late it woke, us.
    pub lateness_us: f64,
    /// The command word.
    pub word: Word,
    /// The pose sent.
    pub dofs: Dofs,
    /// Its legs, m.
    pub legs: [f64; 6],
    /// Whether it had to be pulled inside the stroke.
    pub clamped: bool,
    /// From the arrival of the input sample the pose answers to this send, us (NaN: none).
    pub latency_us: f64,
}

/// An event, as logged.
#[derive(Clone, Copy, Debug)]
pub struct EventRow {
    /// Since the loop's start, s.
    pub t: f64,
    /// What changed: `supervisor`, `link`, `platform`, `serve`.
    pub what: &'static str,
    /// From.
    pub from: &'static str,
    /// To.
    pub to: &'static str,
    /// Why.
    pub cause: &'static str,
    /// A number that goes with it (the latched faults for the platform, a count for a
    /// refused sender).
    pub value: u32,
    /// The address it concerns (a refused sender), where one does.
    pub addr: Option<SocketAddr>,
}

/// A record on the ring to the logging thread.
#[derive(Clone, Copy, Debug)]
pub enum Record {
    /// A tick.
    Tick(TickRow),
    /// A send.
    Send(SendRow),
    /// An event.
    Event(EventRow),
}

// the configuration bounds the logging ring's memory with this size
const _: () = assert!(std::mem::size_of::<Record>() <= crate::config::LOG_RECORD_BYTES);

/// Three percentiles of a series.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Spread {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl Spread {
    fn of(v: &mut [f64]) -> Self {
        v.sort_by(f64::total_cmp);
        Self {
            p50: percentile(v, 50.0),
            p99: percentile(v, 99.0),
            max: v.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// The input socket's counters.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct InputStats {
    /// Packets received.
    pub received: u64,
    /// Used (newer than every one before).
    pub used: u64,
    /// Used, but replaced by a newer one before any tick read it (two packets landed within one
    /// tick: a tick takes the newest sample only, so the older never drives the controller).
    pub superseded: u64,
    /// Dropped as older than the last used.
    pub old: u64,
    /// Dropped as repeats.
    pub duplicates: u64,
    /// Presumed lost (sequence gaps, or for BeamNG missing periods).
    pub gaps: u64,
    /// Sender restarts seen.
    pub restarts: u64,
    /// Refused: wrong size.
    pub bad_size: u64,
    /// Refused: wrong magic.
    pub bad_magic: u64,
    /// Refused: wrong version.
    pub bad_version: u64,
    /// Refused: from a sender `input.from` does not name.
    pub refused_sender: u64,
    /// Refused: not authenticated by the shared key (or plain where a key is configured).
    pub unauthenticated: u64,
    /// Refused: from an accepted sender other than the one the stream is taken from, while
    /// that one is live.
    pub other_sender: u64,
    /// Times the stream was taken from a new sender (its first, or after the last one was
    /// silent for [`SENDER_SILENCE`]).
    pub sender_changes: u64,
}

/// How long the sender a stream is taken from must be silent before another accepted sender
/// (a restarted simulation on a new port, say) takes it over.
pub const SENDER_SILENCE: Duration = Duration::from_secs(1);

/// How often a platform that does not answer while serve connects is reported (the first time
/// after a second).
pub const SILENT_EVERY: Duration = Duration::from_secs(5);

/// The least time between two events of one kind about refused packets.
const NOTE_EVERY: Duration = Duration::from_secs(1);

/// The output socket's counters.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct OutputStats {
    /// Packets sent.
    pub sent: u64,
    /// Sends that failed.
    pub send_errors: u64,
    /// Poses pulled inside the legs' stroke.
    pub clamped: u64,
    /// Feedback packets read.
    pub feedback: u64,
    /// Feedback refused (size, magic, version).
    pub invalid: u64,
    /// Packets from another address than the platform's, ignored.
    pub foreign: u64,
}

/// The supervisor's and the platform's controls while the loop runs (signals set them; an
/// operator's console would too).
#[derive(Debug, Default)]
pub struct Controls {
    /// Stop: wash out, park, write the summary.
    pub stop: std::sync::Arc<AtomicBool>,
    /// Reset a platform-link fault: where the link is in `fault` with the supervisor at rest,
    /// the loop connects again (the platform's own reset of its latched faults, its engage, and
    /// the supervisor parked, engaging only on live input as at start). Never into motion by
    /// itself: only on this request.
    pub reset_link: std::sync::Arc<AtomicBool>,
}

/// What `mca serve` writes to `summary.json`.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ServeSummary {
    /// The cueing step, s.
    pub ts_s: f64,
    /// Cueing ticks run.
    pub ticks: u64,
    /// Wall time of the loop, s.
    pub wall_s: f64,
    /// Ticks with the supervisor engaged.
    pub engaged_ticks: u64,
    /// The ticks' lateness, us.
    pub lateness_us: Spread,
    /// The sends' lateness, us.
    pub send_lateness_us: Spread,
    /// The supervised step's wall time, us.
    pub solve_us: Spread,
    /// From an input packet's arrival to the send of the pose that answers it, ms.
    pub latency_ms: Spread,
    /// Ticks that woke after the next tick's deadline.
    pub deadline_misses: u64,
    /// Ticks skipped because their deadline passed altogether.
    pub overruns: u64,
    /// Steps on each rung, in the chain's order.
    pub rungs: [u64; 5],
    /// Steps whose controller status was not converged or ok.
    pub solver_fallback_status: u64,
    /// RMSE of the model's specific force against the guarded reference over the engaged
    /// ticks where both are finite, `[long, lat]`, m/s^2 (`"NaN"` where there was none).
    #[serde(serialize_with = "mca_model::json::figures2")]
    pub rmse: [f64; 2],
    /// The ticks each RMSE averages over.
    pub rmse_samples: [u64; 2],
    /// The largest violation of a hard limit by the model's state (the commands' effect), in
    /// the limit's unit; with `nmpc.leg_limits` the legs' excess over their stroke too, m.
    #[serde(serialize_with = "mca_model::json::figure")]
    pub max_violation: f64,
    /// The largest excess of a leg of the model's pose over its stroke, m (counted in
    /// `max_violation` with `nmpc.leg_limits`).
    #[serde(serialize_with = "mca_model::json::figure")]
    pub max_leg_excess: f64,
    /// The largest stroke use of a pose sent (1: an end-stop).
    pub max_stroke_use: f64,
    /// The input's counters.
    pub input: InputStats,
    /// The output's counters.
    pub output: OutputStats,
    /// The link's last state.
    pub link: String,
    /// Why the link faulted, where it did (the last fault).
    pub link_fault: Option<String>,
    /// Link faults over the run.
    pub link_faults: u64,
    /// Link faults reset by the operator.
    pub link_resets: u64,
    /// A panic of the loop (a defect), where one happened: the platform was sent park.
    pub panic: Option<String>,
    /// The platform's last machine state.
    pub platform_state: String,
    /// Every latched fault the platform reported.
    pub platform_faults: String,
    /// Supervisor transitions.
    pub transitions: u64,
    /// Records the full ring dropped.
    pub log_dropped: u64,
    /// CPU time of the process over the loop's wall time (1: one core).
    pub cpu_share: f64,
    /// What became of `[serve] realtime` (`off`, `on`, or the refusal).
    pub realtime: String,
}

/// What `mca serve` is built of.
pub struct ServeSetup<'a> {
    /// The controllers' and supervisor's configuration.
    pub cueing: &'a CueingConfig,
    /// `[serve]`.
    pub serve: &'a ServeConfig,
    /// `[input]`.
    pub input: &'a InputConfig,
    /// `[output]`.
    pub output: &'a OutputConfig,
    /// The hexapod (its legs' stroke is checked on every pose sent).
    pub hexapod: &'a Hexapod,
    /// The output folder.
    pub out: &'a Path,
    /// Print the events and the status line to stderr.
    pub verbose: bool,
}

/// The message of a panic's payload.
fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".into()
    }
}

fn open(what: &'static str, addr: SocketAddr) -> Result<UdpSocket, ServeError> {
    let err = |err| ServeError::Socket { what, addr, err };
    let s = UdpSocket::bind(addr).map_err(err)?;
    s.set_nonblocking(true).map_err(err)?;
    Ok(s)
}

#[cfg(unix)]
fn fd(s: &UdpSocket) -> std::os::fd::RawFd {
    use std::os::fd::AsRawFd;
    s.as_raw_fd()
}
#[cfg(not(unix))]
fn fd(_: &UdpSocket) -> i32 {
    -1
}

/// Asks for `SCHED_FIFO` and locked memory; says what became of it.
fn go_realtime(cfg: &ServeConfig) -> String {
    if !cfg.realtime {
        return "off".into();
    }
    #[cfg(target_os = "linux")]
    {
        // SAFETY: plain system calls on the calling thread with valid arguments.
        let param = libc::sched_param {
            sched_priority: cfg.priority as libc::c_int,
        };
        let sched = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        let sched_err = std::io::Error::last_os_error();
        let lock = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        let lock_err = std::io::Error::last_os_error();
        match (sched, lock) {
            (0, 0) => format!("on (SCHED_FIFO {}, memory locked)", cfg.priority),
            (0, _) => format!("SCHED_FIFO {}, memory not locked: {lock_err}", cfg.priority),
            (_, 0) => format!("memory locked, SCHED_FIFO refused: {sched_err}"),
            _ => format!("refused: SCHED_FIFO: {sched_err}; mlockall: {lock_err}"),
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        "refused: not available on this system".into()
    }
}

/// The input side: the socket, the newest sample and its counters.
struct InputSide {
    socket: UdpSocket,
    kind: InputKind,
    senders: Vec<Sender>,
    mac: Option<generic_input::Tag>,
    /// The sender the stream is taken from, and its last accepted packet.
    owner: Option<(SocketAddr, Instant)>,
    /// When each kind of refusal was last told (refused sender, unauthenticated, other sender).
    noted: [Option<Instant>; 3],
    scale: [f64; 2],
    tilt_gravity: bool,
    g: f64,
    period: f64,
    seq: SequenceTracker,
    stats: InputStats,
    last_arrival: Option<Instant>,
    /// The newest sample and its arrival.
    sample: Option<(VehicleSample, Instant)>,
    fresh: bool,
}

impl InputSide {
    fn drain(&mut self, log: &mut Log) {
        let mut buf = [0u8; 2048];
        loop {
            let (n, from) = match self.socket.recv_from(&mut buf) {
                Ok(v) => v,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return,
                // ICMP errors and the like: nothing to read
                Err(_) => return,
            };
            let now = Instant::now();
            self.stats.received += 1;
            self.take(&buf[..n], from, now, log);
        }
    }

    /// Tells the log of a refusal of kind `i`, at most once per [`NOTE_EVERY`].
    fn note(&mut self, i: usize, cause: &'static str, count: u64, from: SocketAddr, log: &mut Log) {
        let now = Instant::now();
        if self.noted[i].is_none_or(|t| now - t >= NOTE_EVERY) {
            self.noted[i] = Some(now);
            let n = u32::try_from(count).unwrap_or(u32::MAX);
            log.event_at(now, "input", "-", "refused", cause, n, Some(from));
        }
    }

    fn refuse(&mut self, e: PacketError, from: SocketAddr, log: &mut Log) {
        match e {
            PacketError::Size { .. } => self.stats.bad_size += 1,
            PacketError::Magic => self.stats.bad_magic += 1,
            PacketError::Version(_) | PacketError::CommandWord(_) => self.stats.bad_version += 1,
            PacketError::Authentication => {
                self.stats.unauthenticated += 1;
                let n = self.stats.unauthenticated;
                self.note(1, "not authenticated by the key", n, from, log);
            }
        }
    }

    fn take(&mut self, b: &[u8], from: SocketAddr, now: Instant, log: &mut Log) {
        // who may send at all: a stranger's packet is not even decoded
        if !self.senders.iter().any(|s| s.matches(&from)) {
            self.stats.refused_sender += 1;
            let n = self.stats.refused_sender;
            return self.note(0, "sender not in input.from", n, from, log);
        }
        let sample = match self.kind {
            InputKind::Generic => {
                let d = match &self.mac {
                    Some(mac) => generic_input::decode_keyed(b, mac),
                    None => generic_input::decode(b),
                };
                match d {
                    Ok(s) => s,
                    Err(e) => return self.refuse(e, from, log),
                }
            }
            InputKind::Beamng => match beamng::decode(b) {
                Ok(p) => {
                    // no sequence number: every packet is new (a packet sent twice and a car
                    // standing still look the same), and an interval beyond 1.5 periods counts
                    // the packets missing
                    if let Some(last) = self.last_arrival {
                        let gap = (now - last).as_secs_f64() / self.period;
                        if gap > 1.5 {
                            self.stats.gaps += (gap.round() as u64).saturating_sub(1);
                        }
                    }
                    self.last_arrival = Some(now);
                    let v = p.velocity.map(f64::from);
                    VehicleSample {
                        seq: None,
                        time_s: None,
                        f: beamng::specific_force(&p, self.g, self.tilt_gravity),
                        speed: Some((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()),
                    }
                }
                Err(e) => return self.refuse(e, from, log),
            },
        };
        // one sender at a time: another accepted one takes the stream over only once the one
        // it is taken from has been silent for a while (a simulation restarted on a new port)
        match self.owner {
            Some((o, _)) if o == from => {}
            Some((_, last)) if now.saturating_duration_since(last) < SENDER_SILENCE => {
                self.stats.other_sender += 1;
                let n = self.stats.other_sender;
                return self.note(2, "another sender is live", n, from, log);
            }
            prev => {
                self.stats.sender_changes += 1;
                let cause = if prev.is_some() {
                    "sender changed"
                } else {
                    "first sender"
                };
                log.event_at(now, "input", "-", "sender", cause, 0, Some(from));
                if prev.is_some() {
                    // a new sender numbers afresh
                    self.seq = SequenceTracker::new(self.seq.restart_after());
                    self.last_arrival = None;
                }
            }
        }
        if let Some(seq) = sample.seq {
            match self.seq.accept(seq) {
                Verdict::New { lost } => self.stats.gaps += u64::from(lost),
                Verdict::Old => {
                    self.stats.old += 1;
                    return;
                }
                Verdict::Duplicate => {
                    self.stats.duplicates += 1;
                    return;
                }
            }
            self.stats.restarts = self.seq.restarts;
        }
        self.owner = Some((from, now));
        self.stats.used += 1;
        if self.fresh {
            self.stats.superseded += 1;
        }
        let mut s = sample;
        s.f = [s.f[0] * self.scale[0], s.f[1] * self.scale[1]];
        self.sample = Some((s, now));
        self.fresh = true;
    }
}

/// The output side: the socket, the link and the platform's last answer.
struct OutputSide {
    socket: UdpSocket,
    kind: OutputKind,
    to: SocketAddr,
    link: Link,
    link_since: Instant,
    link_fault: Option<&'static str>,
    platform: u32,
    faults: u32,
    faults_seen: u32,
    last_feedback: Option<Instant>,
    seq: u32,
    stats: OutputStats,
    /// When a stranger's packet was last told.
    noted: Option<Instant>,
    link_faults: u64,
    link_resets: u64,
}

impl OutputSide {
    fn drain(&mut self, log: &mut Log) -> Option<(u32, u32)> {
        let mut buf = [0u8; 2048];
        let mut last = None;
        loop {
            let (n, from) = match self.socket.recv_from(&mut buf) {
                Ok(v) => v,
                Err(_) => return last,
            };
            if from != self.to {
                self.stats.foreign += 1;
                let now = Instant::now();
                if self.noted.is_none_or(|t| now - t >= NOTE_EVERY) {
                    self.noted = Some(now);
                    let n = u32::try_from(self.stats.foreign).unwrap_or(u32::MAX);
                    log.event_at(
                        now,
                        "platform",
                        "-",
                        "refused",
                        "a packet from another address than output.to",
                        n,
                        Some(from),
                    );
                }
                continue;
            }
            let fb = match self.kind {
                OutputKind::Moog => moog::decode_response(&buf[..n]).map(|r| (r.state, r.faults)),
                OutputKind::Generic => {
                    generic_output::decode_feedback(&buf[..n]).map(|f| (f.state, f.faults))
                }
            };
            match fb {
                Ok(v) => {
                    self.stats.feedback += 1;
                    self.last_feedback = Some(Instant::now());
                    self.platform = v.0;
                    self.faults = v.1;
                    self.faults_seen |= v.1;
                    last = Some(v);
                }
                Err(_) => self.stats.invalid += 1,
            }
        }
    }
}

/// The logging thread's result.
struct LogResult {
    lateness: Vec<f64>,
    send_lateness: Vec<f64>,
    solve: Vec<f64>,
    latency: Vec<f64>,
    engaged: u64,
    /// The finite errors of the engaged ticks, per channel.
    err: [Vec<f64>; 2],
    max_violation: f64,
    max_leg: f64,
    max_stroke: f64,
    transitions: u64,
    error: Option<ServeError>,
}

struct Files {
    trace: std::io::BufWriter<std::fs::File>,
    sends: std::io::BufWriter<std::fs::File>,
    events: std::io::BufWriter<std::fs::File>,
}

fn create(path: PathBuf) -> Result<std::io::BufWriter<std::fs::File>, ServeError> {
    std::fs::File::create(&path)
        .map(std::io::BufWriter::new)
        .map_err(|err| ServeError::Output { path, err })
}

#[allow(clippy::too_many_arguments)]
fn logger(
    mut rx: rtrb::Consumer<Record>,
    mut files: Files,
    done: &AtomicBool,
    cons: Constraints,
    hex: Hexapod,
    leg_limits: bool,
    status_every: Duration,
    verbose: bool,
) -> LogResult {
    let tty = verbose && std::io::stderr().is_terminal();
    let mut r = LogResult {
        lateness: Vec::new(),
        send_lateness: Vec::new(),
        solve: Vec::new(),
        latency: Vec::new(),
        engaged: 0,
        err: [Vec::new(), Vec::new()],
        max_violation: 0.0,
        max_leg: 0.0,
        max_stroke: 0.0,
        transitions: 0,
        error: None,
    };
    let mut write_err: Option<std::io::Error> = None;
    let mut note = |e: std::io::Result<()>| {
        if let (Err(e), None) = (e, write_err.as_ref()) {
            write_err = Some(e);
        }
    };
    note(writeln!(
        files.trace,
        "t,lateness_us,solve_us,sample_t,new,fresh,f_ref_long,f_ref_lat,f_long,f_lat,s_long,s_lat,theta_long,theta_lat,u_long_tran,u_long_rot,u_lat_tran,u_lat_rot,supervisor,rung,status,link,platform,faults,gaps,misses,fallbacks,invalid"
    ));
    note(writeln!(
        files.sends,
        "t,lateness_us,word,x,y,z,roll,pitch,yaw,leg1,leg2,leg3,leg4,leg5,leg6,clamped,latency_us"
    ));
    note(writeln!(files.events, "t,what,from,to,cause,value"));
    let mut last_status = Instant::now();
    let mut window: Vec<f64> = Vec::new();
    let mut last: Option<TickRow> = None;
    let mut ticks_in_window = 0u32;
    loop {
        let finished = done.load(Ordering::Acquire);
        let mut got = false;
        while let Ok(rec) = rx.pop() {
            got = true;
            match rec {
                Record::Tick(t) => {
                    r.lateness.push(t.lateness_us);
                    r.solve.push(t.solve_us);
                    window.push(t.solve_us);
                    ticks_in_window += 1;
                    if t.supervisor == Some(SupervisorState::Engaged) {
                        r.engaged += 1;
                        for i in 0..2 {
                            if t.f[i].is_finite() && t.f_ref[i].is_finite() {
                                r.err[i].push(t.f[i] - t.f_ref[i]);
                            }
                        }
                    }
                    let (v, _) = cons.max_state_violation(&t.x);
                    let legs = hex.state_leg_excess(&t.x);
                    let counted = if leg_limits { v.max(legs) } else { v };
                    if v.is_nan() || legs.is_nan() && leg_limits || counted > r.max_violation {
                        r.max_violation = if v.is_nan() || legs.is_nan() {
                            f64::NAN
                        } else {
                            counted
                        };
                    }
                    if legs.is_nan() || legs > r.max_leg {
                        r.max_leg = legs;
                    }
                    let x = &t.x;
                    note(writeln!(
                        files.trace,
                        "{:.4},{:.1},{:.1},{:.4},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{},{},{},{},{},{},{}",
                        t.t, t.lateness_us, t.solve_us, t.sample_t, u8::from(t.new), u8::from(t.fresh),
                        t.f_ref[0], t.f_ref[1], t.f[0], t.f[1],
                        x[ix::S_LONG], x[ix::S_LAT], x[ix::THETA_LONG], x[ix::THETA_LAT],
                        t.u[0], t.u[1], t.u[2], t.u[3],
                        t.supervisor.map_or("inactive", |s| s.as_str()),
                        t.rung.as_str(), t.status.as_str(), t.link.as_str(),
                        state::name(t.platform), t.faults, t.gaps, t.misses, t.fallbacks, t.invalid,
                    ));
                    last = Some(t);
                }
                Record::Send(s) => {
                    r.send_lateness.push(s.lateness_us);
                    if s.latency_us.is_finite() {
                        r.latency.push(s.latency_us * 1e-3);
                    }
                    let use_ = s
                        .legs
                        .iter()
                        .map(|l| hex.stroke_use(*l))
                        .fold(0.0, f64::max);
                    if s.word == Word::NewPosition {
                        r.max_stroke = r.max_stroke.max(use_);
                    }
                    let q = s.dofs.q;
                    let l = s.legs;
                    note(writeln!(
                        files.sends,
                        "{:.4},{:.1},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{:.1}",
                        s.t, s.lateness_us, s.word.as_str(), q[0], q[1], q[2], q[3], q[4], q[5],
                        l[0], l[1], l[2], l[3], l[4], l[5], u8::from(s.clamped), s.latency_us
                    ));
                }
                Record::Event(e) => {
                    if e.what == "supervisor" {
                        r.transitions += 1;
                    }
                    let value = if e.what == "platform" && e.addr.is_none() {
                        fault::names(e.value)
                    } else {
                        e.value.to_string()
                    };
                    let cause = match e.addr {
                        Some(a) => format!("{} ({a})", e.cause),
                        None => e.cause.to_owned(),
                    };
                    note(writeln!(
                        files.events,
                        "{:.4},{},{},{},{},{}",
                        e.t, e.what, e.from, e.to, cause, value
                    ));
                    note(files.events.flush());
                    if verbose {
                        let clear = if tty { "\r\x1b[2K" } else { "" };
                        let extra = if e.what == "platform" {
                            format!(" [{value}]")
                        } else {
                            String::new()
                        };
                        eprintln!(
                            "{clear}{:9.3} s  {:<10} {} -> {} ({cause}){extra}",
                            e.t, e.what, e.from, e.to
                        );
                    }
                }
            }
        }
        if tty && last_status.elapsed() >= status_every {
            if let Some(t) = &last {
                let secs = last_status.elapsed().as_secs_f64();
                window.sort_by(f64::total_cmp);
                eprint!(
                    "\r\x1b[2K{} | link {} | platform {} | {:.1} Hz | solve p50 {:.2} ms p99 {:.2} ms | misses {} | fallbacks {} | input gaps {} | invalid {}",
                    t.supervisor.map_or("inactive", |s| s.as_str()),
                    t.link.as_str(),
                    state::name(t.platform),
                    f64::from(ticks_in_window) / secs,
                    percentile(&window, 50.0) * 1e-3,
                    percentile(&window, 99.0) * 1e-3,
                    t.misses,
                    t.fallbacks,
                    t.gaps,
                    t.invalid,
                );
            }
            window.clear();
            ticks_in_window = 0;
            last_status = Instant::now();
        }
        if finished && !got {
            break;
        }
        if !got {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    if tty {
        eprintln!();
    }
    for f in [&mut files.trace, &mut files.sends, &mut files.events] {
        note(f.flush());
    }
    if let Some(err) = write_err {
        r.error = Some(ServeError::Output {
            path: PathBuf::from("the output folder"),
            err,
        });
    }
    r
}

/// The real-time side of the ring.
struct Log {
    tx: rtrb::Producer<Record>,
    dropped: u64,
    t0: Instant,
}

impl Log {
    fn push(&mut self, r: Record) {
        if self.tx.push(r).is_err() {
            self.dropped += 1;
        }
    }

    fn event(
        &mut self,
        now: Instant,
        what: &'static str,
        from: &'static str,
        to: &'static str,
        cause: &'static str,
        value: u32,
    ) {
        self.event_at(now, what, from, to, cause, value, None);
    }

    #[allow(clippy::too_many_arguments)]
    fn event_at(
        &mut self,
        now: Instant,
        what: &'static str,
        from: &'static str,
        to: &'static str,
        cause: &'static str,
        value: u32,
        addr: Option<SocketAddr>,
    ) {
        let t = now.saturating_duration_since(self.t0).as_secs_f64();
        self.push(Record::Event(EventRow {
            t,
            what,
            from,
            to,
            cause,
            value,
            addr,
        }));
    }
}

fn set_link(out: &mut OutputSide, log: &mut Log, to: Link, cause: &'static str, now: Instant) {
    if out.link == to {
        return;
    }
    log.event(
        now,
        "link",
        out.link.as_str(),
        to.as_str(),
        cause,
        out.faults,
    );
    if to == Link::Fault {
        out.link_faults += 1;
    }
    out.link = to;
    out.link_since = now;
}

/// Runs the loop until `controls.stop` is set (or `[serve] duration_s` passes), then washes
/// out, parks and writes the summary; returns it. A panic of the loop (a defect) sends the
/// platform park, writes the summary and returns [`ServeError::Panicked`] within a second.
pub fn serve(
    setup: &ServeSetup,
    controller: &mut dyn Controller,
    controls: &Controls,
) -> Result<ServeSummary, ServeError> {
    let stop: &AtomicBool = &controls.stop;
    let cfg = setup.cueing;
    let sc = setup.serve;
    sc.validate()?;
    setup.input.validate()?;
    setup.output.validate()?;
    let ts = cfg.model.platform.ts_s;
    let model = PlatformModel::new(&cfg.model);
    let cons = Constraints::new(&cfg.model);
    let hex = setup.hexapod.clone();
    let envelope = Envelope::new(&hex);
    let mut sup = Supervisor::new(cfg, cfg.horizon()).ok_or(ServeError::NoSupervisor)?;
    let (to, bind) = setup.output.addrs()?;
    let mut input = InputSide {
        socket: open("input", setup.input.listen_addr()?)?,
        kind: setup.input.kind,
        senders: setup.input.senders()?,
        mac: setup.input.key()?.map(|k| generic_input::keyed(&k)),
        owner: None,
        noted: [None; 3],
        scale: [setup.input.scale_long, setup.input.scale_lat],
        tilt_gravity: setup.input.tilt_gravity,
        g: cfg.model.platform.gravity_mps2,
        period: 1.0 / setup.input.rate_hz,
        seq: SequenceTracker::new(setup.input.restart_after as u32),
        stats: InputStats::default(),
        last_arrival: None,
        sample: None,
        fresh: false,
    };
    let mut output = OutputSide {
        socket: open("output", bind)?,
        kind: setup.output.kind,
        to,
        link: Link::Connecting,
        link_since: Instant::now(),
        link_fault: None,
        platform: state::POWER_UP,
        faults: 0,
        faults_seen: 0,
        last_feedback: None,
        seq: 0,
        stats: OutputStats::default(),
        noted: None,
        link_faults: 0,
        link_resets: 0,
    };
    std::fs::create_dir_all(setup.out).map_err(|err| ServeError::Output {
        path: setup.out.to_path_buf(),
        err,
    })?;
    let files = Files {
        trace: create(setup.out.join("trace.csv"))?,
        sends: create(setup.out.join("sends.csv"))?,
        events: create(setup.out.join("events.csv"))?,
    };

    let (tx, rx) = rtrb::RingBuffer::<Record>::new(sc.log_capacity as usize);
    let done = AtomicBool::new(false);
    let status_every = Duration::from_secs_f64(1.0 / sc.status_hz);
    let verbose = setup.verbose;
    let fb_timeout = Duration::from_secs_f64(setup.output.feedback_timeout_ms * 1e-3);
    let engage_timeout = Duration::from_secs_f64(setup.output.engage_timeout_s);
    let shutdown_timeout = Duration::from_secs_f64(sc.shutdown_timeout_s);
    let spin = Duration::from_secs_f64(sc.spin_ms * 1e-3);
    let send_period = Duration::from_secs_f64(1.0 / setup.output.send_hz);
    let tick = Duration::from_secs_f64(ts);
    let live = Duration::from_secs_f64(2.0 / setup.input.rate_hz + ts);
    let duration = (sc.duration_s > 0.0).then(|| Duration::from_secs_f64(sc.duration_s));
    let reengage_on_request = cfg.supervisor.reengage_s <= 0.0;

    // a panic's report without the default hook's backtrace, which can take longer to write
    // than the motion computer's watchdog waits for the park that follows it
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|info| {
        eprintln!("error: the real-time loop panicked: {info}");
    }));
    let result = std::thread::scope(|scope| {
        let log_thread = scope.spawn(|| {
            logger(
                rx,
                files,
                &done,
                cons,
                hex.clone(),
                cfg.nmpc.leg_limits,
                status_every,
                verbose,
            )
        });
        // after the logging thread is made: it must not inherit the real-time policy
        let realtime = go_realtime(sc);
        if setup.verbose && sc.realtime && !realtime.starts_with("on") {
            eprintln!("warning: [serve] realtime: {realtime}");
        }
        let t0 = Instant::now();
        let since = |t: Instant| t.saturating_duration_since(t0).as_secs_f64();
        let mut log = Log { tx, dropped: 0, t0 };
        let mut x = State::zeros();
        let mut x_next = State::zeros();
        let mut u = Input::zeros();
        let mut t_tick = t0;
        let mut sample_arrival: Option<Instant> = None;
        let mut sup_active = false;
        let mut sup_engaged_once = false;
        let mut next_tick = t0 + tick;
        let mut next_send = t0;
        let mut k_tick: u64 = 0;
        let mut k_send: u64 = 0;
        let mut misses = 0u64;
        let mut overruns = 0u64;
        let mut rungs = [0u64; 5];
        let mut fallbacks = 0u64;
        let mut bad_status = 0u64;
        let mut shutting: Option<Instant> = None;
        let fds = [fd(&input.socket), fd(&output.socket)];
        let at = |k: u64, period: Duration| {
            t0 + period.saturating_mul(u32::try_from(k).unwrap_or(u32::MAX))
        };
        let mut panicked: Option<String> = None;
        let mut silent_told = output.link_since;
        loop {
            // every pass of the loop under catch_unwind: a defect that panics must still leave
            // the platform parked and the summary written (the logging thread ends with it)
            let pass = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> bool {
                let deadline = next_tick.min(next_send);
                // wait, reading every packet as it arrives
                loop {
                    match clock::wait(deadline, spin, &fds) {
                        Woke::Deadline => break,
                        Woke::Readable => {
                            input.drain(&mut log);
                            output.drain(&mut log);
                        }
                    }
                }
                input.drain(&mut log);
                let prev_platform = output.platform;
                if output.drain(&mut log).is_some() && output.platform != prev_platform {
                    log.event(
                        Instant::now(),
                        "platform",
                        state::name(prev_platform),
                        state::name(output.platform),
                        "feedback",
                        output.faults,
                    );
                }
                let now = Instant::now();

                // the link's state machine on the platform's last answer
                let (pstate, pfaults) = (output.platform, output.faults);
                let heard = output.last_feedback.is_some();
                let silent = output
                    .last_feedback
                    .is_some_and(|t| now.saturating_duration_since(t) > fb_timeout);
                // the operator's reset of a link fault, once the supervisor is at rest: connect
                // again as at start (the platform resets its faults and engages; the supervisor
                // waits parked for live input)
                if controls.reset_link.swap(false, Ordering::Relaxed) {
                    let at_rest = !sup_active
                        || matches!(sup.state(), SupervisorState::Parked | SupervisorState::Idle);
                    if output.link == Link::Fault && at_rest && shutting.is_none() {
                        output.link_resets += 1;
                        sup_active = false;
                        x = State::zeros();
                        x_next = State::zeros();
                        silent_told = now;
                        set_link(
                            &mut output,
                            &mut log,
                            Link::Connecting,
                            "operator reset",
                            now,
                        );
                    } else {
                        log.event(
                            now,
                            "link",
                            output.link.as_str(),
                            output.link.as_str(),
                            "reset refused: no link fault at rest",
                            0,
                        );
                    }
                }
                // no answer while connecting: said after a second, then every SILENT_EVERY
                let told_every = if silent_told == output.link_since {
                    Duration::from_secs(1)
                } else {
                    SILENT_EVERY
                };
                if output.link == Link::Connecting
                    && output
                        .last_feedback
                        .is_none_or(|t| now.saturating_duration_since(t) > fb_timeout)
                    && now.saturating_duration_since(silent_told) >= told_every
                {
                    silent_told = now;
                    log.event(
                    now,
                    "platform",
                    "-",
                    "silent",
                    "no answer from output.to: is it on, and does it accept this host's address and port?",
                    0,
                );
                }
                match output.link {
                    Link::Connecting if heard && !silent => {
                        if pfaults != 0 || state::is_fault(pstate) {
                            set_link(&mut output, &mut log, Link::Resetting, "latched fault", now);
                        } else if pstate == state::ENGAGED || pstate == state::IDLE {
                            set_link(&mut output, &mut log, Link::Engaging, "answered", now);
                        }
                    }
                    Link::Resetting | Link::Engaging | Link::Engaged | Link::Parking if silent => {
                        output.link_fault = Some("platform silent");
                        set_link(&mut output, &mut log, Link::Fault, "platform silent", now);
                    }
                    Link::Resetting if pstate == state::IDLE && pfaults == 0 => {
                        set_link(&mut output, &mut log, Link::Engaging, "reset", now);
                    }
                    Link::Engaging if pfaults != 0 || state::is_fault(pstate) => {
                        output.link_fault = Some("platform fault");
                        set_link(&mut output, &mut log, Link::Fault, "platform fault", now);
                    }
                    Link::Engaging if pstate == state::ENGAGED => {
                        set_link(
                            &mut output,
                            &mut log,
                            Link::Engaged,
                            "platform engaged",
                            now,
                        );
                        if !sup_active {
                            sup.park();
                            sup_active = true;
                            sup_engaged_once = false;
                            log.event(
                                now,
                                "supervisor",
                                "inactive",
                                "parked",
                                "platform engaged",
                                0,
                            );
                        }
                    }
                    Link::Engaging if now - output.link_since > engage_timeout => {
                        output.link_fault = Some("engage timeout");
                        set_link(&mut output, &mut log, Link::Fault, "engage timeout", now);
                    }
                    Link::Engaged if pfaults != 0 || pstate != state::ENGAGED => {
                        output.link_fault = Some("platform fault");
                        set_link(&mut output, &mut log, Link::Fault, "platform fault", now);
                    }
                    Link::Parking if pstate == state::IDLE || state::is_fault(pstate) => {
                        set_link(&mut output, &mut log, Link::Done, "platform parked", now);
                    }
                    Link::Parking if now - output.link_since > shutdown_timeout => {
                        set_link(&mut output, &mut log, Link::Done, "park timeout", now);
                    }
                    _ => {}
                }

                // shutdown
                if shutting.is_none()
                    && (stop.load(Ordering::Relaxed) || duration.is_some_and(|d| now - t0 >= d))
                {
                    shutting = Some(now);
                    log.event(now, "serve", "running", "stopping", "shutdown", 0);
                }
                let sup_at_rest = !sup_active
                    || matches!(sup.state(), SupervisorState::Parked | SupervisorState::Idle);
                if let Some(s) = shutting {
                    let late = now - s > shutdown_timeout;
                    match output.link {
                        Link::Connecting | Link::Resetting => {
                            set_link(&mut output, &mut log, Link::Done, "shutdown", now)
                        }
                        Link::Engaging => {
                            set_link(&mut output, &mut log, Link::Parking, "shutdown", now)
                        }
                        Link::Engaged if sup_at_rest || late => {
                            set_link(&mut output, &mut log, Link::Parking, "washed out", now)
                        }
                        Link::Fault if sup_at_rest || late => {
                            set_link(&mut output, &mut log, Link::Done, "shutdown", now)
                        }
                        _ => {}
                    }
                }

                let tick_due = now >= next_tick;
                if tick_due {
                    // the cueing tick
                    let new = std::mem::take(&mut input.fresh);
                    let fresh = input
                        .sample
                        .is_some_and(|(_, arrival)| now.saturating_duration_since(arrival) <= live);
                    let (r, sample_t) = match input.sample {
                        Some((s, arrival)) => {
                            if new {
                                sample_arrival = Some(arrival);
                            }
                            (Output::new(s.f[0], s.f[1]), s.time_s.unwrap_or(f64::NAN))
                        }
                        None => (Output::zeros(), f64::NAN),
                    };
                    x = x_next;
                    let mut report_status = StepStatus::Ok;
                    let mut guarded = r;
                    let mut rung = Rung::Brake;
                    let clock = Instant::now();
                    if sup_active {
                        let wash = shutting.is_some() || output.link == Link::Fault;
                        let request = if wash {
                            Request::Washout
                        } else if reengage_on_request
                            && !sup_engaged_once
                            && fresh
                            && sup.state() == SupervisorState::Parked
                        {
                            Request::Engage
                        } else {
                            Request::None
                        };
                        let window = [r];
                        let before = sup.state();
                        // while it must wash out, the input counts as stale: a parked supervisor
                        // must not engage again on it
                        let fresh_in = fresh && !wash;
                        let (rep, srep) =
                            sup.step(controller, &x, &window, fresh_in, request, &mut u);
                        report_status = rep.status;
                        rung = srep.rung;
                        guarded = srep.reference;
                        for tr in srep.earlier.into_iter().chain([srep.transition]).flatten() {
                            log.event(
                                now,
                                "supervisor",
                                tr.from.as_str(),
                                tr.to.as_str(),
                                tr.cause.as_str(),
                                0,
                            );
                        }
                        if before != SupervisorState::Engaged
                            && srep.state == SupervisorState::Engaged
                        {
                            sup_engaged_once = true;
                        }
                        if matches!(
                            srep.state,
                            SupervisorState::Engaging | SupervisorState::Engaged
                        ) {
                            rungs[rung.index()] += 1;
                            if rung != Rung::Primary {
                                fallbacks += 1;
                            }
                            if !matches!(rep.status, StepStatus::Ok | StepStatus::Converged) {
                                bad_status += 1;
                            }
                        }
                        x_next = model.step(&x, &u);
                    } else {
                        u = Input::zeros();
                        x_next = x;
                    }
                    let solve_us = clock.elapsed().as_secs_f64() * 1e6;
                    t_tick = now;
                    let row = TickRow {
                        t: since(next_tick),
                        lateness_us: (now - next_tick).as_secs_f64() * 1e6,
                        solve_us,
                        sample_t,
                        new,
                        fresh,
                        f_ref: guarded,
                        f: model.output(&x),
                        x,
                        u,
                        supervisor: sup_active.then(|| sup.state()),
                        rung,
                        status: report_status,
                        link: output.link,
                        platform: output.platform,
                        faults: output.faults,
                        gaps: input.stats.gaps,
                        misses,
                        fallbacks,
                        invalid: input.stats.bad_size
                            + input.stats.bad_magic
                            + input.stats.bad_version
                            + output.stats.invalid,
                    };
                    log.push(Record::Tick(row));
                    k_tick += 1;
                    next_tick = at(k_tick + 1, tick);
                    let after = Instant::now();
                    if after > next_tick {
                        misses += 1;
                        while next_tick <= after {
                            overruns += 1;
                            k_tick += 1;
                            next_tick = at(k_tick + 1, tick);
                        }
                    }
                    if output.link == Link::Done {
                        return true;
                    }
                }
                let now = Instant::now();
                if now >= next_send {
                    // the send tick: the pose between the last tick's state and the next one
                    let frac = ((now - t_tick).as_secs_f64() / ts).clamp(0.0, 1.0);
                    let engaged = output.link == Link::Engaged && sup_active;
                    let word = match output.link {
                        Link::Connecting => Word::DofMode,
                        Link::Resetting => Word::Reset,
                        Link::Engaging => Word::Engage,
                        Link::Engaged => Word::NewPosition,
                        Link::Parking | Link::Fault | Link::Done => Word::Park,
                    };
                    let wanted = if engaged {
                        let a = dofs_of_state(&x);
                        let b = dofs_of_state(&x_next);
                        Dofs {
                            q: std::array::from_fn(|i| a.q[i] + (b.q[i] - a.q[i]) * frac),
                        }
                    } else {
                        Dofs::default()
                    };
                    let (dofs, clamped) = envelope.pull_inside(&wanted);
                    let legs = hex.legs(&pose_of(&hex, &dofs));
                    if clamped {
                        output.stats.clamped += 1;
                    }
                    output.seq = output.seq.wrapping_add(1);
                    let sent = match output.kind {
                        OutputKind::Moog => output
                            .socket
                            .send_to(&moog::encode_command(&moog::Command { word, dofs }), to),
                        OutputKind::Generic => output.socket.send_to(
                            &generic_output::encode_pose(&generic_output::PosePacket {
                                word,
                                seq: output.seq,
                                supervisor: supervisor_code(sup_active.then(|| sup.state())),
                                time_s: since(now),
                                dofs,
                                legs,
                            }),
                            to,
                        ),
                    };
                    match sent {
                        Ok(_) => output.stats.sent += 1,
                        Err(_) => output.stats.send_errors += 1,
                    }
                    // the first send after a tick that took a new sample answers that sample
                    let latency_us = match sample_arrival.take() {
                        Some(a) if engaged => (now - a).as_secs_f64() * 1e6,
                        _ => f64::NAN,
                    };
                    log.push(Record::Send(SendRow {
                        t: since(next_send),
                        lateness_us: (now - next_send).as_secs_f64() * 1e6,
                        word,
                        dofs,
                        legs,
                        clamped,
                        latency_us,
                    }));
                    k_send += 1;
                    next_send = at(k_send, send_period);
                    let after = Instant::now();
                    while next_send <= after {
                        k_send += 1;
                        next_send = at(k_send, send_period);
                    }
                }
                false
            }));
            match pass {
                Ok(false) => {}
                Ok(true) => break,
                Err(p) => {
                    let msg = panic_message(p.as_ref());
                    log.event(Instant::now(), "serve", "running", "panicked", "panic", 0);
                    park_after_panic(&mut output, send_period);
                    output.link = Link::Done;
                    panicked = Some(msg);
                    break;
                }
            }
        }
        let wall = t0.elapsed().as_secs_f64();
        done.store(true, Ordering::Release);
        (
            log_thread.join(),
            panicked,
            realtime,
            wall,
            k_tick,
            misses,
            overruns,
            rungs,
            bad_status,
            log.dropped,
        )
    });
    std::panic::set_hook(default_hook);
    let (log, panicked, realtime, wall, ticks, misses, overruns, rungs, bad_status, dropped) =
        result;
    let mut log = match log {
        Ok(l) => l,
        Err(_) => {
            return Err(ServeError::Output {
                path: setup.out.to_path_buf(),
                err: std::io::Error::other("the logging thread panicked"),
            })
        }
    };
    if let Some(e) = log.error.take() {
        return Err(e);
    }
    let summary = ServeSummary {
        ts_s: ts,
        ticks,
        wall_s: wall,
        engaged_ticks: log.engaged,
        lateness_us: Spread::of(&mut log.lateness),
        send_lateness_us: Spread::of(&mut log.send_lateness),
        solve_us: Spread::of(&mut log.solve),
        latency_ms: Spread::of(&mut log.latency),
        deadline_misses: misses,
        overruns,
        rungs,
        solver_fallback_status: bad_status,
        // NaN where no engaged tick had a finite error
        rmse: log
            .err
            .each_ref()
            .map(|e| mca_model::json::rms(e).unwrap_or(f64::NAN)),
        rmse_samples: [log.err[0].len() as u64, log.err[1].len() as u64],
        max_violation: log.max_violation,
        max_leg_excess: log.max_leg,
        max_stroke_use: log.max_stroke,
        input: input.stats,
        output: output.stats,
        link: output.link.as_str().into(),
        link_fault: output.link_fault.map(Into::into),
        link_faults: output.link_faults,
        link_resets: output.link_resets,
        panic: panicked.clone(),
        platform_state: state::name(output.platform).into(),
        platform_faults: fault::names(output.faults_seen),
        transitions: log.transitions,
        log_dropped: dropped,
        cpu_share: clock::cpu_time_s().map_or(f64::NAN, |c| c / wall.max(1e-9)),
        realtime,
    };
    let path = setup.out.join("summary.json");
    let json = serde_json::to_string_pretty(&summary).unwrap_or_default();
    std::fs::write(&path, json + "\n").map_err(|err| ServeError::Output { path, err })?;
    match panicked {
        Some(msg) => Err(ServeError::Panicked(msg)),
        None => Ok(summary),
    }
}

/// After a panic: park sent to the platform at the send rate until it answers parking, idle or a
/// fault, for at most a second (the motion computer's own park then brings it down smoothly).
fn park_after_panic(output: &mut OutputSide, send_period: Duration) {
    let t0 = Instant::now();
    let mut sent = 0u32;
    while t0.elapsed() < Duration::from_secs(1) {
        output.seq = output.seq.wrapping_add(1);
        let sent_ok = match output.kind {
            OutputKind::Moog => output.socket.send_to(
                &moog::encode_command(&moog::Command {
                    word: Word::Park,
                    dofs: Dofs::default(),
                }),
                output.to,
            ),
            OutputKind::Generic => output.socket.send_to(
                &generic_output::encode_pose(&generic_output::PosePacket {
                    word: Word::Park,
                    seq: output.seq,
                    supervisor: supervisor_code(Some(SupervisorState::Fault)),
                    time_s: 0.0,
                    dofs: Dofs::default(),
                    legs: [0.0; 6],
                }),
                output.to,
            ),
        };
        if sent_ok.is_ok() {
            output.stats.sent += 1;
        }
        sent += 1;
        std::thread::sleep(send_period);
        let mut buf = [0u8; 2048];
        while let Ok((n, from)) = output.socket.recv_from(&mut buf) {
            if from != output.to {
                continue;
            }
            let st = match output.kind {
                OutputKind::Moog => moog::decode_response(&buf[..n]).map(|r| r.state),
                OutputKind::Generic => generic_output::decode_feedback(&buf[..n]).map(|f| f.state),
            };
            if let Ok(st) = st {
                output.platform = st;
            }
        }
        let p = output.platform;
        if sent >= 3 && (p == state::PARKING || p == state::IDLE || state::is_fault(p)) {
            return;
        }
    }
}
