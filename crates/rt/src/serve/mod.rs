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
//! [`link::LinkMachine`] holds what serve asks of the platform (`connecting`, `resetting`,
//! `engaging`, `engaged`, `parking`, `fault`, `done`). Once the link is engaged the supervisor
//! starts parked and engages through its ramp once the input has been valid and fresh for
//! `supervisor.reengage_s` (the blend from neutral); a link fault makes the supervisor wash
//! out while the loop sends park.
//!
//! # Lifecycle
//!
//! [`Serve::new`] checks the configuration, binds the sockets and creates the output files;
//! [`Serve::run`] runs the loop until the stop (or the duration), washes out and parks;
//! [`Serve::finish`] writes `summary.json` and returns the summary. The modules: [`link`]
//! (the platform link), `input` and `output` (the sockets), `log` (the logging thread),
//! [`records`] (what goes through the ring) and [`stats`] (the counters).
//!
//! # Logging
//!
//! Every tick, send and event goes as a fixed-size record through a lock-free ring
//! ([`rtrb`]) to a logging thread, which writes `trace.csv`, `sends.csv` and `events.csv`,
//! prints the events and, on a terminal, the live status line; a full ring drops records

mod input;
pub mod link;
mod log;
pub mod operator;
mod output;
pub mod records;
pub mod stats;

use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mca_cueing::config::CueingConfig;
use mca_cueing::supervisor::{Request, Rung, Supervisor, SupervisorState};
use mca_cueing::{Controller, StepStatus, SupervisedController};
use mca_hexapod::Hexapod;
use mca_model::{Constraints, Input, Output, PlatformModel, State};
use serde::Serialize;

use crate::clock::{self, Woke};
use crate::config::{InputConfig, OutputConfig, ServeConfig};
use crate::motion::{pose_of, Envelope};
use crate::packet::moog::{fault, state};
use crate::packet::Dofs;

use input::InputSide;
use link::{Change, LinkMachine, Timeouts};
use log::{create, logger, Files, Log, LogResult};
use output::{park_after_panic, OutputSide};
use records::{Record, SendRow, TickRow};
use stats::{InputStats, OutputStats, Spread};

pub use link::Link;
pub use records::{dofs_of_state, supervisor_code};
pub use stats::SENDER_SILENCE;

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
    /// The operator's console could not start.
    #[error("{0}")]
    Console(#[from] crate::ui::ConsoleError),
    /// The supervisor cannot be made of the configuration.
    #[error("{0}")]
    NoSupervisor(#[from] mca_cueing::supervisor::SupervisorError),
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
    /// The operator's requests (the console's): engage, wash out, park, stop, reset.
    pub operator: std::sync::Arc<operator::Requests>,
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
    pub rungs: [u64; mca_cueing::supervisor::Rung::ALL.len()],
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
    /// The operator's console's pages dropped for falling behind or gone (`None`: no console).
    pub console_clients_dropped: Option<usize>,
}

/// What `mca serve` is built of.
#[derive(Clone, Copy)]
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
    /// `[perception]`: in 6-DoF the yaw rate received passes through its semicircular-canal
    /// model (where `enabled`), as a drive's yaw rate does.
    pub perception: &'a mca_scenarios::PerceptionConfig,
    /// `[ui]`: the operator's console, where it has an address.
    pub ui: &'a crate::config::UiConfig,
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

pub(super) fn open(what: &'static str, addr: SocketAddr) -> Result<UdpSocket, ServeError> {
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

/// The loop's periods and limits, of the configuration.
#[derive(Clone, Copy, Debug)]
struct Timing {
    ts: f64,
    tick: Duration,
    send_period: Duration,
    spin: Duration,
    /// The newest sample counts as fresh while younger than this.
    live: Duration,
    duration: Option<Duration>,
    status_every: Duration,
}

/// What the loop keeps from one pass to the next.
struct LoopState {
    t0: Instant,
    /// The model's state at the last tick, and the one its command leads to.
    x: State,
    x_next: State,
    t_tick: Instant,
    sample_arrival: Option<Instant>,
    /// Whether the supervisor drives (from the link's first engage on).
    sup_active: bool,
    sup_engaged_once: bool,
    next_tick: Instant,
    next_send: Instant,
    k_tick: u64,
    k_send: u64,
    misses: u64,
    overruns: u64,
    rungs: [u64; mca_cueing::supervisor::Rung::ALL.len()],
    fallbacks: u64,
    bad_status: u64,
    shutting: Option<Instant>,
    /// The operator's washout (or park) holds: the supervisor washes out and stays parked
    /// until the operator's engage.
    hold: bool,
    /// The operator asked to park: the link parks once the supervisor washed out.
    park_asked: bool,
    /// The operator asked to engage: the parked supervisor engages on fresh input.
    engage_asked: bool,
}

impl LoopState {
    fn new(t0: Instant, tick: Duration) -> Self {
        Self {
            t0,
            x: State::zeros(),
            x_next: State::zeros(),
            t_tick: t0,
            sample_arrival: None,
            sup_active: false,
            sup_engaged_once: false,
            next_tick: t0 + tick,
            next_send: t0,
            k_tick: 0,
            k_send: 0,
            misses: 0,
            overruns: 0,
            rungs: [0; mca_cueing::supervisor::Rung::ALL.len()],
            fallbacks: 0,
            bad_status: 0,
            shutting: None,
            hold: false,
            park_asked: false,
            engage_asked: false,
        }
    }

    /// The `k`-th deadline of a clock of `period`.
    fn at(&self, k: u64, period: Duration) -> Instant {
        self.t0 + period.saturating_mul(u32::try_from(k).unwrap_or(u32::MAX))
    }

    fn since(&self, t: Instant) -> f64 {
        t.saturating_duration_since(self.t0).as_secs_f64()
    }
}

/// What a run left for the summary.
struct Outcome {
    log: LogResult,
    panicked: Option<String>,
    realtime: String,
    wall: f64,
    state: LoopState,
    dropped: u64,
}

/// `mca serve`'s loop: made, run, finished (see the module docs).
pub struct Serve<'a> {
    setup: ServeSetup<'a>,
    supervised: SupervisedController<'a>,
    model: PlatformModel,
    cons: Constraints,
    envelope: Envelope,
    input: InputSide,
    output: OutputSide,
    link: LinkMachine,
    files: Option<Files>,
    timing: Timing,
    /// The supervisor engages on the first fresh input where it does not engage by itself.
    reengage_on_request: bool,
    outcome: Option<Outcome>,
    /// The canal model the yaw rate received passes through (6-DoF with `[perception]
    /// enabled`), stepped once a tick.
    canal: Option<mca_scenarios::Canal>,
    /// The operator's console, its hub and its token, where `[ui]` has an address.
    console: Option<(crate::ui::Console, Arc<crate::ui::Hub>, String)>,
}

impl<'a> Serve<'a> {
    /// Checks the configuration, makes the supervisor over `controller`, binds both sockets and
    /// creates the output files.
    pub fn new(
        setup: ServeSetup<'a>,
        controller: &'a mut (dyn Controller + Send),
        controls: &Controls,
    ) -> Result<Self, ServeError> {
        let cfg = setup.cueing;
        let sc = setup.serve;
        sc.validate()?;
        setup.ui.validate()?;
        setup.input.validate()?;
        setup.output.validate()?;
        let ts = cfg.model.platform.ts_s;
        let supervisor = Supervisor::new(cfg, cfg.horizon())?;
        let input = InputSide::new(setup.input, cfg.model.platform.gravity_mps2)?;
        let output = OutputSide::new(setup.output)?;
        std::fs::create_dir_all(setup.out).map_err(|err| ServeError::Output {
            path: setup.out.to_path_buf(),
            err,
        })?;
        let files = Files {
            trace: create(setup.out.join("trace.csv"))?,
            sends: create(setup.out.join("sends.csv"))?,
            events: create(setup.out.join("events.csv"))?,
        };
        let timeouts = Timeouts {
            feedback: Duration::from_secs_f64(setup.output.feedback_timeout_ms * 1e-3),
            engage: Duration::from_secs_f64(setup.output.engage_timeout_s),
            shutdown: Duration::from_secs_f64(sc.shutdown_timeout_s),
        };
        let p = setup.perception;
        let canal = (cfg.model.dof() == mca_model::Dof::Six && p.enabled)
            .then(|| mca_scenarios::Canal::new(p.canal_tau_a_s, p.canal_tau_l_s, ts))
            .flatten();
        let console = match setup.ui.socket_addr()? {
            None => None,
            Some(addr) => {
                let ui = setup.ui;
                let token = if ui.token.is_empty() {
                    crate::ui::random_token()
                } else {
                    ui.token.clone()
                };
                let hub = Arc::new(crate::ui::Hub::new(
                    (ui.history_s * ui.rate_hz).ceil() as usize
                ));
                let info = crate::ui::frame::Info {
                    mode: "live",
                    runs: vec![crate::ui::frame::RunInfo::new(
                        "live",
                        cfg.model.dof(),
                        ts,
                        setup.hexapod,
                        &cfg.model.limits(),
                    )],
                    channels: crate::ui::frame::CHANNELS.to_vec(),
                    controls: operator::Operator::ALL.map(|o| o.as_str()).to_vec(),
                    token_header: crate::ui::TOKEN_HEADER,
                };
                let source = crate::ui::Source::Live {
                    hub: Arc::clone(&hub),
                    requests: Arc::clone(&controls.operator),
                    token: token.clone(),
                };
                let c = crate::ui::Console::start(addr, &info, source, ui.max_clients as usize)?;
                Some((c, hub, token))
            }
        };
        Ok(Self {
            canal,
            console,
            supervised: SupervisedController::borrowing(controller, supervisor),
            model: PlatformModel::new(&cfg.model),
            cons: Constraints::new(&cfg.model),
            envelope: Envelope::new(setup.hexapod),
            input,
            output,
            link: LinkMachine::new(timeouts, Instant::now()),
            files: Some(files),
            timing: Timing {
                ts,
                tick: Duration::from_secs_f64(ts),
                send_period: Duration::from_secs_f64(1.0 / setup.output.send_hz),
                spin: Duration::from_secs_f64(sc.spin_ms * 1e-3),
                live: Duration::from_secs_f64(2.0 / setup.input.rate_hz + ts),
                duration: (sc.duration_s > 0.0).then(|| Duration::from_secs_f64(sc.duration_s)),
                status_every: Duration::from_secs_f64(1.0 / sc.status_hz),
            },
            reengage_on_request: cfg.supervisor.reengage_s <= 0.0,
            setup,
            outcome: None,
        })
    }

    /// The operator's console's address and token, where it runs.
    pub fn console(&self) -> Option<(SocketAddr, &str)> {
        self.console
            .as_ref()
            .map(|(c, _, token)| (c.addr(), token.as_str()))
    }

    /// Runs the loop until `controls.stop` is set (or `[serve] duration_s` passes), then washes
    /// out and parks. A panic of the loop (a defect) sends the platform park within a second;
    /// [`Self::finish`] then reports it. Runs once: a second call does nothing.
    pub fn run(&mut self, controls: &Controls) {
        let Some(files) = self.files.take() else {
            return;
        };
        let sc = self.setup.serve;
        let (tx, rx) = rtrb::RingBuffer::<Record>::new(sc.log_capacity as usize);
        let done = AtomicBool::new(false);
        let cons = self.cons;
        let hex = self.setup.hexapod.clone();
        let leg_limits = self.setup.cueing.nmpc.leg_limits;
        let (status_every, verbose) = (self.timing.status_every, self.setup.verbose);
        let ui = self.console.as_ref().map(|(_, hub, _)| log::UiFeed {
            hub: Arc::clone(hub),
            framer: crate::ui::frame::Framer::new(
                &hex,
                cons.dof,
                self.setup.perception,
                self.timing.ts,
            ),
            every: 1.0 / self.setup.ui.rate_hz,
        });
        // a panic's report without the default hook's backtrace, which can take longer to write
        // than the motion computer's watchdog waits for the park that follows it
        let default_hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|info| {
            eprintln!("error: the real-time loop panicked: {info}");
        }));
        let outcome = std::thread::scope(|scope| {
            let log_thread = scope.spawn(|| {
                logger(
                    rx,
                    files,
                    &done,
                    cons,
                    hex,
                    leg_limits,
                    status_every,
                    verbose,
                    ui,
                )
            });
            // after the logging thread is made: it must not inherit the real-time policy
            let realtime = go_realtime(sc);
            if verbose && sc.realtime && !realtime.starts_with("on") {
                eprintln!("warning: [serve] realtime: {realtime}");
            }
            let t0 = Instant::now();
            let mut st = LoopState::new(t0, self.timing.tick);
            let mut log = Log { tx, dropped: 0, t0 };
            let mut panicked = None;
            loop {
                // every pass under catch_unwind: a defect that panics must still leave the
                // platform parked and the summary written (the logging thread ends with it)
                let pass = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    self.pass(&mut st, &mut log, controls)
                }));
                match pass {
                    Ok(false) => {}
                    Ok(true) => break,
                    Err(p) => {
                        let msg = panic_message(p.as_ref());
                        log.event(Instant::now(), "serve", "running", "panicked", "panic", 0);
                        park_after_panic(&mut self.output, self.timing.send_period);
                        panicked = Some(msg);
                        break;
                    }
                }
            }
            let wall = t0.elapsed().as_secs_f64();
            done.store(true, Ordering::Release);
            (log_thread.join(), panicked, realtime, wall, st, log.dropped)
        });
        std::panic::set_hook(default_hook);
        let (log, panicked, realtime, wall, state, dropped) = outcome;
        let log = log.unwrap_or_else(|_| LogResult::failed("the logging thread panicked"));
        self.outcome = Some(Outcome {
            log,
            panicked,
            realtime,
            wall,
            state,
            dropped,
        });
    }

    /// Writes `summary.json` and returns the summary: an error where the loop panicked (the
    /// summary written all the same), a log file could not be written, or the loop never ran.
    pub fn finish(self) -> Result<ServeSummary, ServeError> {
        let out = self.setup.out;
        let Some(mut o) = self.outcome else {
            return Err(ServeError::Output {
                path: out.to_path_buf(),
                err: std::io::Error::other("the loop did not run"),
            });
        };
        if let Some(e) = o.log.error.take() {
            return Err(e);
        }
        let log = &mut o.log;
        let st = &o.state;
        let summary = ServeSummary {
            ts_s: self.timing.ts,
            ticks: st.k_tick,
            wall_s: o.wall,
            engaged_ticks: log.engaged,
            lateness_us: Spread::of(&mut log.lateness),
            send_lateness_us: Spread::of(&mut log.send_lateness),
            solve_us: Spread::of(&mut log.solve),
            latency_ms: Spread::of(&mut log.latency),
            deadline_misses: st.misses,
            overruns: st.overruns,
            rungs: st.rungs,
            solver_fallback_status: st.bad_status,
            // NaN where no engaged tick had a finite error
            rmse: log
                .err
                .each_ref()
                .map(|e| mca_model::json::rms(e).unwrap_or(f64::NAN)),
            rmse_samples: [log.err[0].len() as u64, log.err[1].len() as u64],
            max_violation: log.max_violation,
            max_leg_excess: log.max_leg,
            max_stroke_use: log.max_stroke,
            input: self.input.stats,
            output: self.output.stats,
            link: if o.panicked.is_some() {
                Link::Done
            } else {
                self.link.link()
            }
            .as_str()
            .into(),
            link_fault: self.link.fault().map(Into::into),
            link_faults: self.link.faults(),
            link_resets: self.link.resets(),
            panic: o.panicked.clone(),
            platform_state: state::name(self.output.platform.state).into(),
            platform_faults: fault::names(self.output.faults_seen),
            transitions: log.transitions,
            log_dropped: o.dropped,
            cpu_share: clock::cpu_time_s().map_or(f64::NAN, |c| c / o.wall.max(1e-9)),
            realtime: o.realtime,
            console_clients_dropped: self.console.as_ref().map(|(_, hub, _)| hub.dropped()),
        };
        let path = out.join("summary.json");
        let json = serde_json::to_string_pretty(&summary).unwrap_or_default();
        std::fs::write(&path, json + "\n").map_err(|err| ServeError::Output { path, err })?;
        match o.panicked {
            Some(msg) => Err(ServeError::Panicked(msg)),
            None => Ok(summary),
        }
    }

    /// Logs a change of the link.
    fn log_link(&self, log: &mut Log, c: Option<Change>, now: Instant) {
        if let Some(c) = c {
            log.event(
                now,
                "link",
                c.from.as_str(),
                c.to.as_str(),
                c.cause,
                self.output.platform.faults,
            );
        }
    }

    /// Whether the supervisor is at rest (parked or idle), or not driving.
    fn supervisor_at_rest(&self, st: &LoopState) -> bool {
        !st.sup_active
            || matches!(
                self.supervised.supervisor().state(),
                SupervisorState::Parked | SupervisorState::Idle
            )
    }

    /// One pass: wait for the next deadline reading packets, the link, the tick or the send
    /// that is due; `true` once the loop is done.
    fn pass(&mut self, st: &mut LoopState, log: &mut Log, controls: &Controls) -> bool {
        self.wait(st, log);
        let now = Instant::now();
        self.update_link(st, log, controls, now);
        if now >= st.next_tick {
            self.tick(st, log, now);
            if self.link.link() == Link::Done {
                return true;
            }
        }
        let now = Instant::now();
        if now >= st.next_send {
            self.send(st, log, now);
        }
        false
    }

    /// Waits for the next deadline, reading every packet as it arrives.
    fn wait(&mut self, st: &LoopState, log: &mut Log) {
        let deadline = st.next_tick.min(st.next_send);
        let fds = [fd(&self.input.socket), fd(&self.output.socket)];
        while let Woke::Readable = clock::wait(deadline, self.timing.spin, &fds) {
            self.input.drain(log);
            self.output.drain(log);
        }
        self.input.drain(log);
        let before = self.output.platform.state;
        if self.output.drain(log).is_some() && self.output.platform.state != before {
            log.event(
                Instant::now(),
                "platform",
                state::name(before),
                state::name(self.output.platform.state),
                "feedback",
                self.output.platform.faults,
            );
        }
    }

    /// The link's state machine on the platform's last answer, the operator's reset and the
    /// shutdown.
    fn update_link(
        &mut self,
        st: &mut LoopState,
        log: &mut Log,
        controls: &Controls,
        now: Instant,
    ) {
        if let Some(c) = controls.operator.take() {
            self.operate(st, log, controls, c, now);
        }
        let platform = self.output.platform;
        // the operator's reset of a link fault, once the supervisor is at rest: connect again
        // as at start (the platform resets its faults and engages; the supervisor waits parked
        // for live input)
        if controls.reset_link.swap(false, Ordering::Relaxed) {
            let allowed = self.supervisor_at_rest(st) && st.shutting.is_none();
            match self.link.operator_reset(allowed, now) {
                Some(c) => {
                    st.sup_active = false;
                    st.x = State::zeros();
                    st.x_next = State::zeros();
                    self.log_link(log, Some(c), now);
                }
                None => {
                    let l = self.link.link().as_str();
                    log.event(now, "link", l, l, "reset refused: no link fault at rest", 0);
                }
            }
        }
        if self.link.tell_silent(&platform, now) {
            log.event(
                now,
                "platform",
                "-",
                "silent",
                "no answer from output.to: is it on, and does it accept this host's address and port?",
                0,
            );
        }
        let change = self.link.update(&platform, now);
        self.log_link(log, change, now);
        if change.is_some_and(|c| c.to == Link::Parked) {
            // parked on its base: the supervisor waits, at neutral, for the link's next engage
            st.sup_active = false;
            st.x = State::zeros();
            st.x_next = State::zeros();
        }
        if st.park_asked && st.shutting.is_none() {
            match self.link.link() {
                Link::Engaged => {
                    let c = self.link.operator_park(self.supervisor_at_rest(st), now);
                    if c.is_some() {
                        st.park_asked = false;
                    }
                    self.log_link(log, c, now);
                }
                // parking or parked already, or not engaged: nothing to park
                _ => st.park_asked = false,
            }
        }
        if change.is_some_and(|c| c.to == Link::Engaged) && !st.sup_active {
            self.supervised.supervisor_mut().park();
            st.sup_active = true;
            st.sup_engaged_once = false;
            log.event(now, "supervisor", "idle", "parked", "platform engaged", 0);
        }
        // shutdown
        let stop = controls.stop.load(Ordering::Relaxed)
            || self.timing.duration.is_some_and(|d| now - st.t0 >= d);
        if st.shutting.is_none() && stop {
            st.shutting = Some(now);
            log.event(now, "serve", "running", "stopping", "shutdown", 0);
        }
        if let Some(since) = st.shutting {
            let at_rest = self.supervisor_at_rest(st);
            let change = self.link.shutdown(since, at_rest, now);
            self.log_link(log, change, now);
        }
    }

    /// Applies the operator's request `c` (or logs its refusal) and logs it with its source.
    fn operate(
        &mut self,
        st: &mut LoopState,
        log: &mut Log,
        controls: &Controls,
        c: operator::Control,
        now: Instant,
    ) {
        use operator::Operator;
        let name = c.request.as_str();
        if let Some(why) = c.refused {
            log.event_at(now, "operator", "-", name, why, 0, c.source);
            return;
        }
        let link = self.link.link();
        let verdict = match c.request {
            _ if st.shutting.is_some() && c.request != Operator::Stop => {
                Err("refused: serve is stopping")
            }
            Operator::Washout => {
                st.hold = true;
                st.engage_asked = false;
                Ok("console")
            }
            Operator::Park => {
                st.hold = true;
                st.engage_asked = false;
                st.park_asked = true;
                Ok("console")
            }
            Operator::Stop => {
                controls.stop.store(true, Ordering::Relaxed);
                Ok("console")
            }
            Operator::Reset => {
                // the reset's own event says whether it was done
                controls.reset_link.store(true, Ordering::Relaxed);
                Ok("console")
            }
            Operator::Engage if link == Link::Fault => {
                Err("refused: a platform-link fault (reset it first)")
            }
            Operator::Engage => {
                st.hold = false;
                st.park_asked = false;
                st.engage_asked = true;
                Ok("console")
            }
        };
        let cause = verdict.unwrap_or_else(|e| e);
        log.event_at(now, "operator", "-", name, cause, 0, c.source);
        if c.request == Operator::Engage && verdict.is_ok() {
            let change = self.link.operator_engage(now);
            self.log_link(log, change, now);
        }
    }

    /// The cueing tick: the newest sample through the supervised step to the loop's model.
    fn tick(&mut self, st: &mut LoopState, log: &mut Log, now: Instant) {
        let new = std::mem::take(&mut self.input.fresh);
        let fresh = self
            .input
            .sample
            .is_some_and(|(_, arrival)| now.saturating_duration_since(arrival) <= self.timing.live);
        let (r, sample_t) = match self.input.sample {
            Some((s, arrival)) => {
                if new {
                    st.sample_arrival = Some(arrival);
                }
                (s.reference(), s.time_s.unwrap_or(f64::NAN))
            }
            None => (Output::zeros(), f64::NAN),
        };
        let mut r = r;
        if let Some(c) = self.canal.as_mut() {
            // a non-finite rate is the guard's to replace; the filter's state stays finite
            let w = r[mca_model::iy::OMEGA_YAW];
            let perceived = c.step(if w.is_finite() { w } else { 0.0 });
            if w.is_finite() {
                r[mca_model::iy::OMEGA_YAW] = perceived;
            }
        }
        st.x = st.x_next;
        let x = st.x;
        let mut report = mca_cueing::StepReport::simple(StepStatus::Ok, false);
        let mut guarded = r;
        let mut rung = Rung::Brake;
        let mut u = Input::zeros();
        let mut solve_us = 0.0;
        if st.sup_active {
            let sup_state = self.supervised.supervisor().state();
            if matches!(
                sup_state,
                SupervisorState::Engaging | SupervisorState::Engaged
            ) {
                st.engage_asked = false;
            }
            let wash = st.shutting.is_some() || self.link.link() == Link::Fault || st.hold;
            let request = if wash {
                Request::Washout
            } else if st.engage_asked
                && fresh
                && matches!(sup_state, SupervisorState::Parked | SupervisorState::Idle)
            {
                st.engage_asked = false;
                Request::Engage
            } else if self.reengage_on_request
                && !st.sup_engaged_once
                && fresh
                && sup_state == SupervisorState::Parked
            {
                Request::Engage
            } else {
                Request::None
            };
            // while it must wash out, the input counts as stale: a parked supervisor must not
            // engage again on it
            self.supervised.window_mut()[0] = r;
            let s = self.supervised.step(&x, 1, fresh && !wash, request);
            report = s.report;
            rung = s.supervisor.rung;
            guarded = s.supervisor.reference;
            u = s.u;
            solve_us = s.solve_us;
            let srep = s.supervisor;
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
            if sup_state != SupervisorState::Engaged && srep.state == SupervisorState::Engaged {
                st.sup_engaged_once = true;
            }
            if matches!(
                srep.state,
                SupervisorState::Engaging | SupervisorState::Engaged
            ) {
                st.rungs[rung.index()] += 1;
                if rung != Rung::Primary {
                    st.fallbacks += 1;
                }
                if !matches!(report.status, StepStatus::Ok | StepStatus::Converged) {
                    st.bad_status += 1;
                }
            }
            st.x_next = self.model.step(&x, &u);
        } else {
            st.x_next = x;
        }
        st.t_tick = now;
        let input = &self.input.stats;
        let row = TickRow {
            t: st.since(st.next_tick),
            lateness_us: (now - st.next_tick).as_secs_f64() * 1e6,
            solve_us,
            sample_t,
            new,
            fresh,
            f_given: r,
            f_ref: guarded,
            f: self.model.output(&x),
            x,
            u,
            iterations: report.iterations,
            qp_iterations: report.qp_iterations,
            supervisor: st.sup_active.then(|| self.supervised.supervisor().state()),
            rung,
            status: report.status,
            link: self.link.link(),
            platform: self.output.platform.state,
            faults: self.output.platform.faults,
            gaps: input.gaps,
            misses: st.misses,
            fallbacks: st.fallbacks,
            invalid: input.bad_size
                + input.bad_magic
                + input.bad_version
                + self.output.stats.invalid,
        };
        log.push(Record::Tick(row));
        st.k_tick += 1;
        st.next_tick = st.at(st.k_tick + 1, self.timing.tick);
        let after = Instant::now();
        if after > st.next_tick {
            st.misses += 1;
            while st.next_tick <= after {
                st.overruns += 1;
                st.k_tick += 1;
                st.next_tick = st.at(st.k_tick + 1, self.timing.tick);
            }
        }
    }

    /// The send tick: the pose between the last tick's state and the next one, pulled inside
    /// the legs' stroke.
    fn send(&mut self, st: &mut LoopState, log: &mut Log, now: Instant) {
        let frac = ((now - st.t_tick).as_secs_f64() / self.timing.ts).clamp(0.0, 1.0);
        let link = self.link.link();
        let engaged = link == Link::Engaged && st.sup_active;
        let word = link.word();
        let wanted = if engaged {
            let a = dofs_of_state(&st.x);
            let b = dofs_of_state(&st.x_next);
            Dofs {
                q: std::array::from_fn(|i| a.q[i] + (b.q[i] - a.q[i]) * frac),
            }
        } else {
            Dofs::default()
        };
        let (dofs, clamped) = self.envelope.pull_inside(&wanted);
        let hex = self.setup.hexapod;
        let legs = hex.legs(&pose_of(hex, &dofs));
        if clamped {
            self.output.stats.clamped += 1;
        }
        let code = supervisor_code(st.sup_active.then(|| self.supervised.supervisor().state()));
        self.output.send(word, dofs, legs, code, st.since(now));
        // the first send after a tick that took a new sample answers that sample
        let latency_us = match st.sample_arrival.take() {
            Some(a) if engaged => (now - a).as_secs_f64() * 1e6,
            _ => f64::NAN,
        };
        log.push(Record::Send(SendRow {
            t: st.since(st.next_send),
            lateness_us: (now - st.next_send).as_secs_f64() * 1e6,
            word,
            dofs,
            legs,
            clamped,
            latency_us,
        }));
        st.k_send += 1;
        st.next_send = st.at(st.k_send, self.timing.send_period);
        let after = Instant::now();
        while st.next_send <= after {
            st.k_send += 1;
            st.next_send = st.at(st.k_send, self.timing.send_period);
        }
    }
}

/// Runs `mca serve` ([`Serve::new`], [`Serve::run`], [`Serve::finish`]): the loop until
/// `controls.stop` is set (or `[serve] duration_s` passes), then washout, park and the summary.
/// A panic of the loop (a defect) sends the platform park, writes the summary and returns
/// [`ServeError::Panicked`] within a second.
pub fn serve(
    setup: &ServeSetup,
    controller: &mut (dyn Controller + Send),
    controls: &Controls,
) -> Result<ServeSummary, ServeError> {
    let mut s = Serve::new(*setup, controller, controls)?;
    s.run(controls);
    s.finish()
}
