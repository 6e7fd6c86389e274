//! `mca replay`: a scenario's reference streamed in real time, as a vehicle simulation would
//! send it, so that the whole chain runs without one.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mca_scenarios::Reference;

use crate::clock::sleep_until;
use crate::packet::{beamng, generic_input, VehicleSample};

/// The format `mca replay` sends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum ReplayProtocol {
    /// The generic input packet.
    Generic,
    /// BeamNG's MotionSim packet (level road).
    Beamng,
}

/// What a replay sent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReplayStats {
    /// Packets sent.
    pub sent: u64,
    /// Sends that failed.
    pub errors: u64,
    /// The largest lateness of a send, us.
    pub max_lateness_us: f64,
}

/// The reference at time `t` (s), linear between its samples, 0 outside.
pub fn sample_at(r: &Reference, t: f64) -> [f64; 2] {
    let s = sample6_at(r, t);
    [s[0], s[1]]
}

/// The reference `[long, lat, vert, yaw rate]` at `t`, as [`sample_at`].
pub fn sample6_at(r: &Reference, t: f64) -> mca_model::Output {
    if t < 0.0 || r.is_empty() {
        return mca_model::Output::zeros();
    }
    let k = t / r.ts;
    let i = k.floor() as usize;
    if i + 1 >= r.len() {
        return if i < r.len() {
            r.samples[i]
        } else {
            mca_model::Output::zeros()
        };
    }
    let w = k - i as f64;
    let (a, b) = (r.samples[i], r.samples[i + 1]);
    a + (b - a) * w
}

/// Streams `r` to `to` at `rate_hz` on absolute deadlines, after `lead_in_s` of zeros (time
/// negative, so the platform can engage before the drive); stops early when `stop` is set.
/// With a `key`, the generic packets are the authenticated version 2.
pub fn replay(
    r: &Reference,
    to: SocketAddr,
    protocol: ReplayProtocol,
    rate_hz: f64,
    lead_in_s: f64,
    key: Option<&[u8]>,
    stop: &AtomicBool,
) -> std::io::Result<ReplayStats> {
    let mac = key.map(generic_input::keyed);
    let bind: SocketAddr = if to.is_ipv4() {
        "0.0.0.0:0".parse().expect("a literal address")
    } else {
        "[::]:0".parse().expect("a literal address")
    };
    let socket = UdpSocket::bind(bind)?;
    let period = 1.0 / rate_hz;
    let total = lead_in_s + r.len() as f64 * r.ts;
    let n = (total / period).ceil() as u64;
    let mut stats = ReplayStats::default();
    // whether the reference has heave or yaw to send
    let six = r.samples.iter().any(|s| s[2] != 0.0 || s[3] != 0.0);
    let t0 = Instant::now();
    for j in 0..n {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let deadline = t0 + Duration::from_secs_f64(j as f64 * period);
        sleep_until(deadline, Duration::from_micros(200));
        stats.max_lateness_us = stats
            .max_lateness_us
            .max((Instant::now() - deadline).as_secs_f64() * 1e6);
        let t = j as f64 * period - lead_in_s;
        let f6 = sample6_at(r, t);
        let f = [f6[0], f6[1]];
        let sent = match protocol {
            ReplayProtocol::Generic => {
                let sample = VehicleSample {
                    seq: Some(j as u32),
                    time_s: Some(t),
                    f,
                    speed: None,
                    // a reference of heave and yaw goes out in version 3
                    vert: six.then_some(f6[2]),
                    rates: six.then_some([0.0, 0.0, f6[3]]),
                };
                match &mac {
                    Some(mac) => socket.send_to(&generic_input::encode_keyed(&sample, mac), to),
                    None => socket.send_to(&generic_input::encode(&sample), to),
                }
            }
            ReplayProtocol::Beamng => {
                socket.send_to(&beamng::encode(&beamng::level_six(&f6, 0.0)), to)
            }
        };
        match sent {
            Ok(_) => stats.sent += 1,
            Err(_) => stats.errors += 1,
        }
    }
    Ok(stats)
}
