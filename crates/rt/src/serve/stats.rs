//! The counters and spreads `mca serve` reports in its summary.

use std::time::Duration;

use serde::Serialize;

use crate::clock::percentile;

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
    pub(super) fn of(v: &mut [f64]) -> Self {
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

/// The least time between two events of one kind about refused packets.
pub(super) const NOTE_EVERY: Duration = Duration::from_secs(1);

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
