//! `mca emulator`: the [`MotionComputer`] behind a UDP socket, on the wall clock.
//!
//! It serves one host, by address and port: the one given (`--host IP:PORT`), or the first
//! port of the given address (`--host IP`, 127.0.0.1 by default) to send it a valid command.
//! Packets from any other sender, the same address on another port included, are refused,
//! counted as foreign and reported in `events.csv` (at most once a second), and never latch a
//! fault; a packet from the host that is not a valid command latches the invalid-frame fault. Every packet from the host is
//! answered at once with the feedback (Moog response or generic feedback). The servos run at
//! `[motion_computer] servo_rate_hz` on the wall clock; what the machine executed is written
//! every 10 ms to `executed.csv`, its state changes to `events.csv`, and its counters to
//! `summary.json` at exit.

use std::io::Write;
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::clock::{self, Woke};
use crate::motion::{MotionComputer, Phase};
use crate::packet::moog::{self, fault};
use crate::packet::{generic_output, Dofs, PacketError};

/// The protocol the machine speaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Protocol {
    /// The Moog 6DOF2000E's DOF mode.
    Moog,
    /// The generic pose packets.
    Generic,
}

/// Why the machine could not run.
#[derive(Debug, thiserror::Error)]
pub enum MachineError {
    /// The socket could not be opened.
    #[error("cannot listen on {addr}: {err}")]
    Socket {
        /// The address.
        addr: SocketAddr,
        /// Why.
        err: std::io::Error,
    },
    /// An output file could not be written.
    #[error("cannot write {path}: {err}")]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        err: std::io::Error,
    },
}

/// The machine's counters, written to `summary.json`.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MachineSummary {
    /// Wall time run, s.
    pub wall_s: f64,
    /// The host served (`IP:PORT`; `IP:*` where its port was never learnt).
    pub host: Option<String>,
    /// Valid commands from the host.
    pub commands: u64,
    /// Invalid packets from the host (each latches the invalid-frame fault).
    pub invalid: u64,
    /// Packets from other senders, refused.
    pub foreign: u64,
    /// The first sender refused, where one was.
    pub first_foreign: Option<String>,
    /// The largest excess of an executed leg over its stroke, m (0: every leg inside).
    pub max_leg_excess_m: f64,
    /// Feedback packets sent.
    pub answered: u64,
    /// Commands refused (range or envelope).
    pub refused: u64,
    /// Time engaged, s.
    pub engaged_s: f64,
    /// Every fault latched during the run.
    pub faults: String,
    /// The state at the end.
    pub state: String,
    /// End-stop strikes of the legs.
    pub end_stop_hits: u64,
    /// The largest stroke use of a leg (1: an end-stop).
    pub max_stroke_use: f64,
}

fn out_err(path: &Path) -> impl FnOnce(std::io::Error) -> MachineError + '_ {
    move |err| MachineError::Output {
        path: path.to_path_buf(),
        err,
    }
}

/// The one host a machine obeys.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Host {
    /// This address and port.
    Addr(SocketAddr),
    /// The first port of this address to send a valid command.
    Ip(IpAddr),
}

impl Host {
    /// `IP:PORT` or `IP`.
    pub fn parse(v: &str) -> Option<Self> {
        v.parse()
            .map(Self::Addr)
            .ok()
            .or_else(|| v.parse().map(Self::Ip).ok())
    }

    fn name(&self) -> String {
        match self {
            Self::Addr(a) => a.to_string(),
            Self::Ip(ip) => format!("{ip}:*"),
        }
    }
}

/// Where and how the machine runs.
#[derive(Clone, Debug)]
pub struct MachineSetup<'a> {
    /// The address it listens on.
    pub listen: SocketAddr,
    /// The protocol it speaks.
    pub protocol: Protocol,
    /// The host it serves.
    pub host: Host,
    /// The output folder.
    pub out: &'a Path,
    /// Stop after this long (`None`: until `stop`).
    pub duration: Option<Duration>,
    /// Print its state changes to stderr.
    pub verbose: bool,
}

/// Runs the machine until `stop` is set or the setup's duration passes.
pub fn run_machine(
    mut m: MotionComputer,
    setup: &MachineSetup,
    stop: &AtomicBool,
) -> Result<MachineSummary, MachineError> {
    let MachineSetup {
        listen,
        protocol,
        host,
        out,
        duration,
        verbose,
    } = *setup;
    let sock_err = |err| MachineError::Socket { addr: listen, err };
    let socket = UdpSocket::bind(listen).map_err(sock_err)?;
    socket.set_nonblocking(true).map_err(sock_err)?;
    std::fs::create_dir_all(out).map_err(out_err(out))?;
    let exec_path = out.join("executed.csv");
    let events_path = out.join("events.csv");
    let mut exec =
        std::io::BufWriter::new(std::fs::File::create(&exec_path).map_err(out_err(&exec_path))?);
    let mut events = std::io::BufWriter::new(
        std::fs::File::create(&events_path).map_err(out_err(&events_path))?,
    );
    writeln!(
        exec,
        "t,state,faults,cmd_x,cmd_y,cmd_z,cmd_roll,cmd_pitch,cmd_yaw,x,y,z,roll,pitch,yaw,leg1,leg2,leg3,leg4,leg5,leg6"
    )
    .map_err(out_err(&exec_path))?;
    writeln!(events, "t,from,to,faults,cause").map_err(out_err(&events_path))?;
    #[cfg(unix)]
    let fds = {
        use std::os::fd::AsRawFd;
        [socket.as_raw_fd()]
    };
    #[cfg(not(unix))]
    let fds = [-1];
    let mut s = MachineSummary {
        host: Some(host.name()),
        ..MachineSummary::default()
    };
    let mut host = host;
    let mut foreign_told: Option<Instant> = None;
    let mut last_record_t = f64::NEG_INFINITY;
    let mut faults_seen = 0u32;
    let t0 = Instant::now();
    let mut next_record = t0;
    let mut phase = m.phase().as_str();
    let mut buf = [0u8; 2048];
    let hex = m.hexapod().clone();
    let mut io_err: Option<(PathBuf, std::io::Error)> = None;
    loop {
        let now = Instant::now();
        if stop.load(Ordering::Relaxed) || duration.is_some_and(|d| now - t0 >= d) {
            break;
        }
        let _ = clock::wait(
            (now + Duration::from_millis(1)).min(next_record),
            Duration::from_micros(100),
            &fds,
        ) == Woke::Readable;
        // the commands waiting first, then the servos to now: a wake-up this process itself
        // was late for (descheduled) must not look like the host's silence to the watchdog
        while let Ok((n, from)) = socket.recv_from(&mut buf) {
            let cmd = decode(protocol, &buf[..n]);
            // the host's port is learnt from its first valid command
            if host == Host::Ip(from.ip()) && cmd.is_ok() {
                host = Host::Addr(from);
                s.host = Some(from.to_string());
            }
            if host != Host::Addr(from) {
                s.foreign += 1;
                s.first_foreign.get_or_insert_with(|| from.to_string());
                let now = Instant::now();
                if foreign_told.is_none_or(|t| now - t >= Duration::from_secs(1)) {
                    foreign_told = Some(now);
                    let t = t0.elapsed().as_secs_f64();
                    let p = m.phase().as_str();
                    let why = format!(
                        "refused a packet from {from}, not the host ({} so far)",
                        s.foreign
                    );
                    if let Err(e) =
                        writeln!(events, "{t:.4},{p},{p},{},{why}", fault::names(m.faults()))
                            .and_then(|_| events.flush())
                    {
                        io_err.get_or_insert((events_path.clone(), e));
                    }
                    if verbose {
                        eprintln!("{t:9.3} s  machine    {why}");
                    }
                }
                continue;
            }
            let seq = match cmd {
                Ok((word, dofs, seq)) => {
                    s.commands += 1;
                    m.command(word, &dofs);
                    m.heard(t0.elapsed().as_secs_f64());
                    seq
                }
                Err(_) => {
                    s.invalid += 1;
                    m.invalid_frame();
                    0
                }
            };
            let fb = m.feedback();
            let reply: &[u8] = match protocol {
                Protocol::Moog => &moog::encode_response(&moog::Response {
                    faults: fb.faults,
                    io: 0,
                    state: fb.state,
                    dofs: fb.dofs,
                }),
                Protocol::Generic => &generic_output::encode_feedback(&generic_output::Feedback {
                    seq,
                    state: fb.state,
                    faults: fb.faults,
                    dofs: fb.dofs,
                    legs: fb.legs,
                }),
            };
            if socket.send_to(reply, from).is_ok() {
                s.answered += 1;
            }
        }
        m.advance_to(t0.elapsed().as_secs_f64());
        faults_seen |= m.faults();
        let p = m.phase().as_str();
        if p != phase {
            let t = t0.elapsed().as_secs_f64();
            if let Err(e) = writeln!(events, "{t:.4},{phase},{p},{},", fault::names(m.faults()))
                .and_then(|_| events.flush())
            {
                io_err.get_or_insert((events_path.clone(), e));
            }
            if verbose {
                eprintln!(
                    "{t:9.3} s  machine    {phase} -> {p} (faults {})",
                    fault::names(m.faults())
                );
            }
            phase = p;
        }
        let now = Instant::now();
        if now >= next_record {
            // one row per 10 ms of the machine's clock: a late wake-up skips the rows it missed
            // (counted engaged time still adds up) rather than repeating one time stamp
            let mut slots = 0u32;
            while next_record <= now {
                next_record += Duration::from_millis(10);
                slots += 1;
            }
            if m.phase() == Phase::Engaged {
                s.engaged_s += 0.01 * f64::from(slots);
            }
            let fb = m.feedback();
            let c = m.commanded().q;
            let q = fb.dofs.q;
            let l = fb.legs;
            for leg in l {
                s.max_stroke_use = s.max_stroke_use.max(hex.stroke_use(leg));
            }
            let excess = hex.leg_excess(&l);
            s.max_leg_excess_m = if excess.is_nan() {
                f64::NAN
            } else {
                s.max_leg_excess_m.max(excess)
            };
            if m.time() <= last_record_t {
                continue;
            }
            last_record_t = m.time();
            if let Err(e) = writeln!(
                exec,
                "{:.3},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
                m.time(), p, fb.faults, c[0], c[1], c[2], c[3], c[4], c[5],
                q[0], q[1], q[2], q[3], q[4], q[5], l[0], l[1], l[2], l[3], l[4], l[5]
            ) {
                io_err.get_or_insert((exec_path.clone(), e));
            }
        }
    }
    if let Err(e) = exec.flush().and_then(|_| events.flush()) {
        io_err.get_or_insert((exec_path.clone(), e));
    }
    if let Some((path, err)) = io_err {
        return Err(MachineError::Output { path, err });
    }
    s.wall_s = t0.elapsed().as_secs_f64();
    s.refused = m.refused;
    s.end_stop_hits = m.end_stop_hits;
    s.faults = fault::names(faults_seen);
    s.state = m.phase().as_str().into();
    let path = out.join("summary.json");
    let json = serde_json::to_string_pretty(&s).unwrap_or_default();
    std::fs::write(&path, json + "\n").map_err(out_err(&path))?;
    Ok(s)
}

fn decode(p: Protocol, b: &[u8]) -> Result<(moog::Word, Dofs, u32), PacketError> {
    match p {
        Protocol::Moog => moog::decode_command(b).map(|c| (c.word, c.dofs, 0)),
        Protocol::Generic => generic_output::decode_pose(b).map(|c| (c.word, c.dofs, c.seq)),
    }
}
