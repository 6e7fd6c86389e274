//! The operator's requests to a running loop: the console (or any other front end) pushes
//! them, the loop takes one a pass without waiting (a lock it only tries), applies it and logs
//! it to `events.csv` with its source, refused ones too.

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::Mutex;

/// The most requests waiting for the loop; a further one is refused (the console says so).
pub const QUEUE: usize = 32;

/// What the operator asks of the platform.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Operator {
    /// Engage (from a parked supervisor, or a link parked on the operator's request).
    Engage,
    /// Wash out to neutral and hold there (the platform stays engaged) until engage.
    Washout,
    /// Wash out, then park the platform on its base; the loop goes on until engage or stop.
    Park,
    /// Wash out at once, park and end the run (as SIGTERM does).
    Stop,
    /// Reset a platform-link fault, once at rest (as SIGUSR1 does).
    Reset,
}

impl Operator {
    /// Every request, in the console's order.
    pub const ALL: [Self; 5] = [
        Self::Engage,
        Self::Washout,
        Self::Park,
        Self::Stop,
        Self::Reset,
    ];

    /// The name, as in the console's requests and `events.csv`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Engage => "engage",
            Self::Washout => "washout",
            Self::Park => "park",
            Self::Stop => "stop",
            Self::Reset => "reset",
        }
    }

    /// The request of a name.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.as_str() == s)
    }
}

/// One request, as the loop takes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Control {
    /// What is asked.
    pub request: Operator,
    /// Who asked (the console's client), where known.
    pub source: Option<SocketAddr>,
    /// Why it was refused before it reached the loop (no or a wrong token): the loop only
    /// logs it.
    pub refused: Option<&'static str>,
}

/// The requests on their way to the loop.
#[derive(Debug, Default)]
pub struct Requests {
    q: Mutex<VecDeque<Control>>,
}

impl Requests {
    /// Queues `c` for the loop; false where the queue is full (or its lock was poisoned).
    pub fn push(&self, c: Control) -> bool {
        let Ok(mut q) = self.q.lock() else {
            return false;
        };
        if q.len() >= QUEUE {
            return false;
        }
        if q.capacity() < QUEUE {
            // reserved once, off the loop, so that the loop's pop never frees or grows it
            q.reserve_exact(QUEUE);
        }
        q.push_back(c);
        true
    }

    /// The oldest request, where one waits and the lock is free: the loop never waits for
    /// the console (a request the lock holds back is taken on a later pass).
    pub fn take(&self) -> Option<Control> {
        self.q.try_lock().ok()?.pop_front()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_come_out_in_order_and_a_full_queue_refuses() {
        let r = Requests::default();
        for (i, o) in Operator::ALL.into_iter().cycle().take(QUEUE).enumerate() {
            assert!(r.push(Control {
                request: o,
                source: None,
                refused: (i % 2 == 1).then_some("no token"),
            }));
        }
        assert!(!r.push(Control {
            request: Operator::Stop,
            source: None,
            refused: None,
        }));
        let first = r.take().unwrap();
        assert_eq!((first.request, first.refused), (Operator::Engage, None));
        assert_eq!(r.take().unwrap().refused, Some("no token"));
        for o in Operator::ALL {
            assert_eq!(Operator::parse(o.as_str()), Some(o));
        }
        assert_eq!(Operator::parse("launch"), None);
    }
}
