//! The input side of the loop: the vehicle simulation's socket, who may send, the newest
//! sample and its counters.

use std::net::{SocketAddr, UdpSocket};
use std::time::Instant;

use super::log::Log;
use super::stats::{InputStats, NOTE_EVERY, SENDER_SILENCE};
use super::{open, ServeError};
use crate::config::{InputConfig, InputKind, Sender};
use crate::packet::{beamng, generic_input, PacketError, VehicleSample};
use crate::sequence::{SequenceTracker, Verdict};

/// The input side: the socket, the newest sample and its counters.
pub(super) struct InputSide {
    pub(super) socket: UdpSocket,
    pub(super) kind: InputKind,
    pub(super) senders: Vec<Sender>,
    pub(super) mac: Option<generic_input::Tag>,
    /// The sender the stream is taken from, and its last accepted packet.
    pub(super) owner: Option<(SocketAddr, Instant)>,
    /// When each kind of refusal was last told (refused sender, unauthenticated, other sender).
    pub(super) noted: [Option<Instant>; 3],
    /// Gains on `[long, lat, vert, yaw rate]`.
    pub(super) scale: [f64; 4],
    pub(super) tilt_gravity: bool,
    pub(super) g: f64,
    pub(super) period: f64,
    pub(super) seq: SequenceTracker,
    pub(super) stats: InputStats,
    pub(super) last_arrival: Option<Instant>,
    /// The newest sample and its arrival.
    pub(super) sample: Option<(VehicleSample, Instant)>,
    pub(super) fresh: bool,
}

impl InputSide {
    /// The input side of `[input]`, its socket bound.
    pub(super) fn new(c: &InputConfig, gravity: f64) -> Result<Self, ServeError> {
        Ok(Self {
            socket: open("input", c.listen_addr()?)?,
            kind: c.kind,
            senders: c.senders()?,
            mac: c.key()?.map(|k| generic_input::keyed(&k)),
            owner: None,
            noted: [None; 3],
            scale: [c.scale_long, c.scale_lat, c.scale_vert, c.scale_yaw],
            tilt_gravity: c.tilt_gravity,
            g: gravity,
            period: 1.0 / c.rate_hz,
            seq: SequenceTracker::new(c.restart_after as u32),
            stats: InputStats::default(),
            last_arrival: None,
            sample: None,
            fresh: false,
        })
    }

    pub(super) fn drain(&mut self, log: &mut Log) {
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
                        vert: Some(beamng::vertical_force(&p, self.g, self.tilt_gravity)),
                        rates: Some(beamng::rates(&p)),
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
        s.vert = s.vert.map(|v| v * self.scale[2]);
        s.rates = s.rates.map(|[p, q, r]| [p, q, r * self.scale[3]]);
        self.sample = Some((s, now));
        self.fresh = true;
    }
}
