//! The output side of the loop: the motion system's socket, what it last said, the sends.

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use mca_cueing::supervisor::SupervisorState;

use super::link::Platform;
use super::log::Log;
use super::records::supervisor_code;
use super::stats::{OutputStats, NOTE_EVERY};
use super::{open, ServeError};
use crate::config::{OutputConfig, OutputKind};
use crate::packet::moog::{self, state, Word};
use crate::packet::{generic_output, Dofs};

/// The output side: the socket, the link and the platform's last answer.
pub(super) struct OutputSide {
    pub(super) socket: UdpSocket,
    pub(super) kind: OutputKind,
    pub(super) to: SocketAddr,
    /// What the platform last said.
    pub(super) platform: Platform,
    /// Every latched fault it reported.
    pub(super) faults_seen: u32,
    pub(super) seq: u32,
    pub(super) stats: OutputStats,
    /// When a stranger's packet was last told.
    pub(super) noted: Option<Instant>,
}

impl OutputSide {
    /// The output side of `[output]`, its socket bound.
    pub(super) fn new(c: &OutputConfig) -> Result<Self, ServeError> {
        let (to, bind) = c.addrs()?;
        Ok(Self {
            socket: open("output", bind)?,
            kind: c.kind,
            to,
            platform: Platform {
                state: state::POWER_UP,
                faults: 0,
                heard: None,
            },
            faults_seen: 0,
            seq: 0,
            stats: OutputStats::default(),
            noted: None,
        })
    }

    /// Sends `word` with the pose `dofs` (its `legs`, the supervisor's packet code and the
    /// time for the generic packet); counts the send or its failure.
    pub(super) fn send(
        &mut self,
        word: Word,
        dofs: Dofs,
        legs: [f64; 6],
        supervisor: u16,
        time_s: f64,
    ) {
        self.seq = self.seq.wrapping_add(1);
        let sent = match self.kind {
            OutputKind::Moog => self.socket.send_to(
                &moog::encode_command(&moog::Command { word, dofs }),
                self.to,
            ),
            OutputKind::Generic => self.socket.send_to(
                &generic_output::encode_pose(&generic_output::PosePacket {
                    word,
                    seq: self.seq,
                    supervisor,
                    time_s,
                    dofs,
                    legs,
                }),
                self.to,
            ),
        };
        match sent {
            Ok(_) => self.stats.sent += 1,
            Err(_) => self.stats.send_errors += 1,
        }
    }

    pub(super) fn drain(&mut self, log: &mut Log) -> Option<(u32, u32)> {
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
                    self.platform = Platform {
                        state: v.0,
                        faults: v.1,
                        heard: Some(Instant::now()),
                    };
                    self.faults_seen |= v.1;
                    last = Some(v);
                }
                Err(_) => self.stats.invalid += 1,
            }
        }
    }
}

/// After a panic: park sent to the platform at the send rate until it answers parking, idle or a
/// fault, for at most a second (the motion computer's own park then brings it down smoothly).
pub(super) fn park_after_panic(output: &mut OutputSide, send_period: Duration) {
    let t0 = Instant::now();
    let mut sent = 0u32;
    while t0.elapsed() < Duration::from_secs(1) {
        let code = supervisor_code(Some(SupervisorState::Fault));
        output.send(Word::Park, Dofs::default(), [0.0; 6], code, 0.0);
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
                output.platform.state = st;
            }
        }
        let p = output.platform.state;
        if sent >= 3 && (p == state::PARKING || p == state::IDLE || state::is_fault(p)) {
            return;
        }
    }
}
