//! Sequence numbers of a packet stream: what is new, what is old or a duplicate, what was lost.

/// What [`SequenceTracker::accept`] made of a packet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Newer than every packet before it: use it. `lost` packets were skipped over.
    New {
        /// Sequence numbers skipped since the last new packet.
        lost: u32,
    },
    /// Not newer than the last new packet (reordered late, or sent twice): dropped.
    Old,
    /// The same number as the last new packet: dropped.
    Duplicate,
}

/// Old packets in a row that make a restart.
pub const OLD_RUN_RESTART: u32 = 8;

/// Tracks a wrapping 32-bit sequence number (serial-number arithmetic: `b` is newer than `a`
/// when `b - a`, wrapped, lies in `1..2^31`).
///
/// A jump of more than `restart_after` ahead or behind is taken as the sender's restart (a new
/// session): the packet is used and the jump is not counted as lost. So are
/// [`OLD_RUN_RESTART`] old packets in a row (a sender restarted soon after its start, numbering
/// from 0 again: reordering never makes a run of old packets that long).
#[derive(Clone, Copy, Debug)]
pub struct SequenceTracker {
    last: Option<u32>,
    old_in_row: u32,
    restart_after: u32,
    /// Packets used.
    pub new: u64,
    /// Packets dropped as older than the last used.
    pub old: u64,
    /// Packets dropped as a repeat of the last used.
    pub duplicates: u64,
    /// Sequence numbers skipped (packets presumed lost; one that arrives late is `old`).
    pub lost: u64,
    /// Restarts of the sender seen.
    pub restarts: u64,
}

impl SequenceTracker {
    /// A tracker that takes a jump beyond `restart_after` as a restart.
    pub fn new(restart_after: u32) -> Self {
        Self {
            last: None,
            old_in_row: 0,
            restart_after,
            new: 0,
            old: 0,
            duplicates: 0,
            lost: 0,
            restarts: 0,
        }
    }

    /// The jump beyond which a packet is the sender's restart.
    pub fn restart_after(&self) -> u32 {
        self.restart_after
    }

    /// The verdict on a packet numbered `seq`, counted.
    pub fn accept(&mut self, seq: u32) -> Verdict {
        let Some(last) = self.last else {
            self.last = Some(seq);
            self.new += 1;
            return Verdict::New { lost: 0 };
        };
        let ahead = seq.wrapping_sub(last);
        let behind = last.wrapping_sub(seq);
        let old = ahead != 0 && !(ahead < (1 << 31) && ahead <= self.restart_after);
        if old && behind <= self.restart_after {
            self.old_in_row += 1;
        } else {
            self.old_in_row = 0;
        }
        if old && self.old_in_row >= OLD_RUN_RESTART {
            self.old_in_row = 0;
            self.restarts += 1;
            self.new += 1;
            self.last = Some(seq);
            return Verdict::New { lost: 0 };
        }
        if ahead == 0 {
            self.duplicates += 1;
            Verdict::Duplicate
        } else if ahead < (1 << 31) && ahead <= self.restart_after {
            let lost = ahead - 1;
            self.lost += u64::from(lost);
            self.new += 1;
            self.last = Some(seq);
            Verdict::New { lost }
        } else if behind <= self.restart_after {
            self.old += 1;
            Verdict::Old
        } else {
            self.restarts += 1;
            self.new += 1;
            self.last = Some(seq);
            Verdict::New { lost: 0 }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_new_old_duplicate_and_lost() {
        let mut t = SequenceTracker::new(1000);
        assert_eq!(t.accept(5), Verdict::New { lost: 0 });
        assert_eq!(t.accept(6), Verdict::New { lost: 0 });
        assert_eq!(t.accept(6), Verdict::Duplicate);
        assert_eq!(t.accept(9), Verdict::New { lost: 2 });
        assert_eq!(t.accept(8), Verdict::Old);
        assert_eq!(t.accept(10), Verdict::New { lost: 0 });
        assert_eq!((t.new, t.old, t.duplicates, t.lost), (4, 1, 1, 2));
    }

    #[test]
    fn wraps_and_restarts() {
        let mut t = SequenceTracker::new(1000);
        t.accept(u32::MAX - 1);
        assert_eq!(t.accept(1), Verdict::New { lost: 2 });
        // a sender that starts again from 0 far behind is a restart, not a flood of old packets
        let mut t = SequenceTracker::new(1000);
        t.accept(1_000_000);
        assert_eq!(t.accept(0), Verdict::New { lost: 0 });
        assert_eq!(t.restarts, 1);
        assert_eq!(t.accept(1), Verdict::New { lost: 0 });
        // restarted soon after its start: a run of old packets is the new session
        let mut t = SequenceTracker::new(1000);
        t.accept(500);
        for s in 0..OLD_RUN_RESTART - 1 {
            assert_eq!(t.accept(s), Verdict::Old);
        }
        assert_eq!(t.accept(OLD_RUN_RESTART - 1), Verdict::New { lost: 0 });
        assert_eq!(t.accept(OLD_RUN_RESTART), Verdict::New { lost: 0 });
        assert_eq!((t.restarts, t.old), (1, u64::from(OLD_RUN_RESTART - 1)));
    }
}
