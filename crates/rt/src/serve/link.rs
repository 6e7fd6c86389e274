//! The platform link: what serve asks of the motion system, from the platform's answers, the
//! clock, the shutdown and the operator. A state machine without sockets, so that it is
//! tested as the supervisor is: by the sequence of what it is told.
//!
//! `connecting` (DOF mode at neutral until the platform answers) `-> resetting` (where it
//! answers with a latched fault: reset until idle) `-> engaging` (engage at neutral until it
//! reports engaged, within the engage timeout) `-> engaged` (new positions) `-> parking` (on
//! shutdown, after the supervisor washed out: park until the platform reports idle) `-> done`.
//! The operator's park parks the same way but ends `parked`, where the loop goes on and the
//! operator's engage engages again (`parked -> engaging`). No answer for the feedback timeout, a latched fault, or the platform leaving `engaged` is a
//! link `fault` (park sent); the operator's reset of a fault at rest connects again.

use std::time::{Duration, Instant};

use crate::packet::moog::{state, Word};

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
    /// Parking, on shutdown or on the operator's request.
    Parking,
    /// Parked on the operator's request: the loop goes on, the operator's engage engages.
    Parked,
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
            Self::Parked => "parked",
            Self::Fault => "fault",
            Self::Done => "done",
        }
    }

    /// The command word sent to the platform in this state.
    pub fn word(self) -> Word {
        match self {
            Self::Connecting => Word::DofMode,
            Self::Resetting => Word::Reset,
            Self::Engaging => Word::Engage,
            Self::Engaged => Word::NewPosition,
            Self::Parking | Self::Parked | Self::Fault | Self::Done => Word::Park,
        }
    }
}

/// What the platform last said.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Platform {
    /// Its machine state (`moog::state`).
    pub state: u32,
    /// Its latched faults.
    pub faults: u32,
    /// When its last answer arrived (`None`: never).
    pub heard: Option<Instant>,
}

/// The link's timeouts (`[output]` and `[serve]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timeouts {
    /// No answer for this long is a fault (`output.feedback_timeout_ms`).
    pub feedback: Duration,
    /// Engaging for longer is a fault (`output.engage_timeout_s`).
    pub engage: Duration,
    /// Parking or washing out for longer ends it anyway (`serve.shutdown_timeout_s`).
    pub shutdown: Duration,
}

/// A change of the link's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Change {
    /// From.
    pub from: Link,
    /// To.
    pub to: Link,
    /// Why.
    pub cause: &'static str,
}

/// How often a platform that does not answer while serve connects is reported (the first time
/// after a second).
pub const SILENT_EVERY: Duration = Duration::from_secs(5);

/// The link's state machine (see the module docs).
#[derive(Clone, Debug)]
pub struct LinkMachine {
    link: Link,
    since: Instant,
    timeouts: Timeouts,
    fault: Option<&'static str>,
    faults: u64,
    resets: u64,
    silent_told: Instant,
    /// Where a park ends: `parked` on the operator's request, `done` on shutdown.
    park_to: Link,
}

impl LinkMachine {
    /// Connecting, from `now`.
    pub fn new(timeouts: Timeouts, now: Instant) -> Self {
        Self {
            link: Link::Connecting,
            since: now,
            timeouts,
            fault: None,
            faults: 0,
            resets: 0,
            silent_told: now,
            park_to: Link::Done,
        }
    }

    /// The state.
    pub fn link(&self) -> Link {
        self.link
    }

    /// Why the link last faulted, where it did.
    pub fn fault(&self) -> Option<&'static str> {
        self.fault
    }

    /// Faults over the run.
    pub fn faults(&self) -> u64 {
        self.faults
    }

    /// Faults the operator reset.
    pub fn resets(&self) -> u64 {
        self.resets
    }

    fn go(&mut self, to: Link, cause: &'static str, now: Instant) -> Option<Change> {
        if self.link == to {
            return None;
        }
        let from = self.link;
        if to == Link::Fault {
            self.faults += 1;
            self.fault = Some(cause);
        }
        self.link = to;
        self.since = now;
        Some(Change { from, to, cause })
    }

    /// The platform's last answer `p` at `now`: the change it makes, if any.
    pub fn update(&mut self, p: &Platform, now: Instant) -> Option<Change> {
        let heard = p.heard.is_some();
        let silent = p
            .heard
            .is_some_and(|t| now.saturating_duration_since(t) > self.timeouts.feedback);
        let latched = p.faults != 0 || state::is_fault(p.state);
        let in_state = now.saturating_duration_since(self.since);
        match self.link {
            Link::Connecting if heard && !silent => {
                if latched {
                    self.go(Link::Resetting, "latched fault", now)
                } else if p.state == state::ENGAGED || p.state == state::IDLE {
                    self.go(Link::Engaging, "answered", now)
                } else {
                    None
                }
            }
            Link::Resetting | Link::Engaging | Link::Engaged | Link::Parking | Link::Parked
                if silent =>
            {
                self.go(Link::Fault, "platform silent", now)
            }
            Link::Resetting if p.state == state::IDLE && p.faults == 0 => {
                self.go(Link::Engaging, "reset", now)
            }
            Link::Engaging if latched => self.go(Link::Fault, "platform fault", now),
            Link::Engaging if p.state == state::ENGAGED => {
                self.go(Link::Engaged, "platform engaged", now)
            }
            Link::Engaging if in_state > self.timeouts.engage => {
                self.go(Link::Fault, "engage timeout", now)
            }
            Link::Engaged if p.faults != 0 || p.state != state::ENGAGED => {
                self.go(Link::Fault, "platform fault", now)
            }
            Link::Parking if p.state == state::IDLE || state::is_fault(p.state) => {
                self.go(self.park_to, "platform parked", now)
            }
            Link::Parking if in_state > self.timeouts.shutdown => {
                self.go(self.park_to, "park timeout", now)
            }
            Link::Parked if latched => self.go(Link::Fault, "platform fault", now),
            _ => None,
        }
    }

    /// While shutting down since `since`: the change the shutdown makes, if any.
    /// `supervisor_at_rest`: the supervisor is parked or idle (washed out), or not driving.
    pub fn shutdown(
        &mut self,
        since: Instant,
        supervisor_at_rest: bool,
        now: Instant,
    ) -> Option<Change> {
        let late = now.saturating_duration_since(since) > self.timeouts.shutdown;
        self.park_to = Link::Done;
        match self.link {
            Link::Connecting | Link::Resetting | Link::Parked => {
                self.go(Link::Done, "shutdown", now)
            }
            Link::Engaging => self.go(Link::Parking, "shutdown", now),
            Link::Engaged if supervisor_at_rest || late => {
                self.go(Link::Parking, "washed out", now)
            }
            Link::Fault if supervisor_at_rest || late => self.go(Link::Done, "shutdown", now),
            _ => None,
        }
    }

    /// The operator's reset of a link fault: connecting again as at start, where the link is
    /// in `fault`, the supervisor at rest and no shutdown under way (`allowed`); `None` (refused)
    /// otherwise.
    pub fn operator_reset(&mut self, allowed: bool, now: Instant) -> Option<Change> {
        if self.link != Link::Fault || !allowed {
            return None;
        }
        self.resets += 1;
        self.silent_told = now;
        self.go(Link::Connecting, "operator reset", now)
    }

    /// The operator's park, once the supervisor washed out (`supervisor_at_rest`): an engaged
    /// link parks and ends `parked`; `None` while the supervisor still moves, or where the link
    /// is not engaged (the caller tells which).
    pub fn operator_park(&mut self, supervisor_at_rest: bool, now: Instant) -> Option<Change> {
        if self.link != Link::Engaged || !supervisor_at_rest {
            return None;
        }
        self.park_to = Link::Parked;
        self.go(Link::Parking, "operator park", now)
    }

    /// The operator's engage of a link parked on the operator's request: engaging again (the
    /// supervisor then waits parked for live input, as at start); `None` from any other state.
    pub fn operator_engage(&mut self, now: Instant) -> Option<Change> {
        if self.link != Link::Parked {
            return None;
        }
        self.go(Link::Engaging, "operator engage", now)
    }

    /// Whether to report now that the platform does not answer while connecting: after a
    /// second of connecting without an answer, then every [`SILENT_EVERY`].
    pub fn tell_silent(&mut self, p: &Platform, now: Instant) -> bool {
        let every = if self.silent_told == self.since {
            Duration::from_secs(1)
        } else {
            SILENT_EVERY
        };
        let unanswered = p
            .heard
            .is_none_or(|t| now.saturating_duration_since(t) > self.timeouts.feedback);
        if self.link == Link::Connecting
            && unanswered
            && now.saturating_duration_since(self.silent_told) >= every
        {
            self.silent_told = now;
            return true;
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Timeouts = Timeouts {
        feedback: Duration::from_millis(100),
        engage: Duration::from_secs(2),
        shutdown: Duration::from_secs(3),
    };

    fn at(t0: Instant, ms: u64) -> Instant {
        t0 + Duration::from_millis(ms)
    }

    fn says(state: u32, faults: u32, heard: Instant) -> Platform {
        Platform {
            state,
            faults,
            heard: Some(heard),
        }
    }

    #[test]
    fn connects_engages_and_parks_on_shutdown() {
        let t0 = Instant::now();
        let mut m = LinkMachine::new(T, t0);
        let nobody = Platform {
            state: state::POWER_UP,
            faults: 0,
            heard: None,
        };
        assert_eq!(m.update(&nobody, at(t0, 500)), None);
        assert_eq!(m.link().word(), Word::DofMode);
        let c = m.update(&says(state::IDLE, 0, at(t0, 600)), at(t0, 610));
        assert_eq!(
            c.map(|c| (c.to, c.cause)),
            Some((Link::Engaging, "answered"))
        );
        assert_eq!(m.link().word(), Word::Engage);
        let c = m.update(&says(state::ENGAGED, 0, at(t0, 700)), at(t0, 710));
        assert_eq!(c.map(|c| c.to), Some(Link::Engaged));
        assert_eq!(m.link().word(), Word::NewPosition);
        // shutting down: parks only once the supervisor washed out
        assert_eq!(m.shutdown(at(t0, 800), false, at(t0, 900)), None);
        let c = m.shutdown(at(t0, 800), true, at(t0, 1000));
        assert_eq!(
            c.map(|c| (c.to, c.cause)),
            Some((Link::Parking, "washed out"))
        );
        let c = m.update(&says(state::IDLE, 0, at(t0, 1100)), at(t0, 1110));
        assert_eq!(c.map(|c| c.to), Some(Link::Done));
        assert_eq!(m.faults(), 0);
    }

    #[test]
    fn a_latched_fault_is_reset_before_it_engages() {
        let t0 = Instant::now();
        let mut m = LinkMachine::new(T, t0);
        let c = m.update(&says(state::FAULT2, 0x8, at(t0, 10)), at(t0, 20));
        assert_eq!(c.map(|c| c.to), Some(Link::Resetting));
        assert_eq!(m.link().word(), Word::Reset);
        // still latched: stays resetting
        assert_eq!(
            m.update(&says(state::IDLE, 0x8, at(t0, 30)), at(t0, 40)),
            None
        );
        let c = m.update(&says(state::IDLE, 0, at(t0, 50)), at(t0, 60));
        assert_eq!(c.map(|c| (c.to, c.cause)), Some((Link::Engaging, "reset")));
    }

    #[test]
    fn silence_a_fault_and_an_engage_timeout_are_faults() {
        let t0 = Instant::now();
        let mut m = LinkMachine::new(T, t0);
        m.update(&says(state::IDLE, 0, at(t0, 10)), at(t0, 10));
        m.update(&says(state::ENGAGED, 0, at(t0, 20)), at(t0, 20));
        assert_eq!(m.link(), Link::Engaged);
        // an answer 150 ms old with a 100 ms timeout
        let c = m.update(&says(state::ENGAGED, 0, at(t0, 20)), at(t0, 170));
        assert_eq!(
            c.map(|c| (c.to, c.cause)),
            Some((Link::Fault, "platform silent"))
        );
        assert_eq!(m.link().word(), Word::Park);
        assert_eq!(m.fault(), Some("platform silent"));
        // refused while the supervisor still moves, accepted at rest
        assert_eq!(m.operator_reset(false, at(t0, 200)), None);
        let c = m.operator_reset(true, at(t0, 210));
        assert_eq!(c.map(|c| c.to), Some(Link::Connecting));
        assert_eq!((m.faults(), m.resets()), (1, 1));
        // the platform leaves engaged by itself
        m.update(&says(state::IDLE, 0, at(t0, 220)), at(t0, 220));
        m.update(&says(state::ENGAGED, 0, at(t0, 230)), at(t0, 230));
        let c = m.update(&says(state::PARKING, 0, at(t0, 240)), at(t0, 240));
        assert_eq!(
            c.map(|c| (c.to, c.cause)),
            Some((Link::Fault, "platform fault"))
        );
        // never engaging: a timeout
        let mut m = LinkMachine::new(T, t0);
        m.update(&says(state::IDLE, 0, at(t0, 10)), at(t0, 10));
        for ms in (100..2000).step_by(100) {
            assert_eq!(
                m.update(&says(state::IDLE, 0, at(t0, ms)), at(t0, ms)),
                None
            );
        }
        let c = m.update(&says(state::IDLE, 0, at(t0, 2050)), at(t0, 2050));
        assert_eq!(
            c.map(|c| (c.to, c.cause)),
            Some((Link::Fault, "engage timeout"))
        );
    }

    #[test]
    fn shutdown_before_an_answer_ends_at_once_and_a_stuck_park_times_out() {
        let t0 = Instant::now();
        let mut m = LinkMachine::new(T, t0);
        let c = m.shutdown(t0, true, at(t0, 10));
        assert_eq!(c.map(|c| c.to), Some(Link::Done));
        let mut m = LinkMachine::new(T, t0);
        m.update(&says(state::IDLE, 0, at(t0, 10)), at(t0, 10));
        m.update(&says(state::ENGAGED, 0, at(t0, 20)), at(t0, 20));
        // the supervisor never comes to rest: parks after the shutdown timeout anyway
        assert_eq!(m.shutdown(at(t0, 100), false, at(t0, 3000)), None);
        let c = m.shutdown(at(t0, 100), false, at(t0, 3200));
        assert_eq!(c.map(|c| c.to), Some(Link::Parking));
        // a platform that answers but never parks
        for ms in (3300..6200).step_by(100) {
            assert_eq!(
                m.update(&says(state::ENGAGED, 0, at(t0, ms)), at(t0, ms)),
                None
            );
        }
        let c = m.update(&says(state::ENGAGED, 0, at(t0, 6300)), at(t0, 6300));
        assert_eq!(
            c.map(|c| (c.to, c.cause)),
            Some((Link::Done, "park timeout"))
        );
    }

    #[test]
    fn the_operators_park_ends_parked_and_the_operators_engage_engages_again() {
        let t0 = Instant::now();
        let mut m = LinkMachine::new(T, t0);
        m.update(&says(state::IDLE, 0, at(t0, 10)), at(t0, 10));
        m.update(&says(state::ENGAGED, 0, at(t0, 20)), at(t0, 20));
        // not before the supervisor washed out; not engaging from anything but parked
        assert_eq!(m.operator_park(false, at(t0, 30)), None);
        assert_eq!(m.operator_engage(at(t0, 30)), None);
        let c = m.operator_park(true, at(t0, 40));
        assert_eq!(
            c.map(|c| (c.to, c.cause)),
            Some((Link::Parking, "operator park"))
        );
        assert_eq!(m.link().word(), Word::Park);
        let c = m.update(&says(state::IDLE, 0, at(t0, 50)), at(t0, 50));
        assert_eq!(
            c.map(|c| (c.to, c.cause)),
            Some((Link::Parked, "platform parked"))
        );
        // parked: it stays (sending park) until the operator engages
        assert_eq!(
            m.update(&says(state::IDLE, 0, at(t0, 60)), at(t0, 60)),
            None
        );
        assert_eq!(m.link().word(), Word::Park);
        let c = m.operator_engage(at(t0, 70));
        assert_eq!(c.map(|c| c.to), Some(Link::Engaging));
        let c = m.update(&says(state::ENGAGED, 0, at(t0, 80)), at(t0, 80));
        assert_eq!(c.map(|c| c.to), Some(Link::Engaged));
        // a shutdown after an operator's park ends done, not parked
        m.operator_park(true, at(t0, 90));
        m.shutdown(at(t0, 95), true, at(t0, 95));
        let c = m.update(&says(state::IDLE, 0, at(t0, 100)), at(t0, 100));
        assert_eq!(c.map(|c| c.to), Some(Link::Done));
        // a shutdown while parked ends at once
        let mut m = LinkMachine::new(T, t0);
        m.update(&says(state::IDLE, 0, at(t0, 10)), at(t0, 10));
        m.update(&says(state::ENGAGED, 0, at(t0, 20)), at(t0, 20));
        m.operator_park(true, at(t0, 30));
        m.update(&says(state::IDLE, 0, at(t0, 40)), at(t0, 40));
        assert_eq!(m.link(), Link::Parked);
        let c = m.shutdown(at(t0, 50), true, at(t0, 50));
        assert_eq!(c.map(|c| c.to), Some(Link::Done));
        // silence while parked is a fault
        let mut m = LinkMachine::new(T, t0);
        m.update(&says(state::IDLE, 0, at(t0, 10)), at(t0, 10));
        m.update(&says(state::ENGAGED, 0, at(t0, 20)), at(t0, 20));
        m.operator_park(true, at(t0, 30));
        m.update(&says(state::IDLE, 0, at(t0, 40)), at(t0, 40));
        let c = m.update(&says(state::IDLE, 0, at(t0, 40)), at(t0, 300));
        assert_eq!(c.map(|c| c.to), Some(Link::Fault));
    }

    #[test]
    fn silence_while_connecting_is_told_after_a_second_then_every_five() {
        let t0 = Instant::now();
        let mut m = LinkMachine::new(T, t0);
        let nobody = Platform {
            state: state::POWER_UP,
            faults: 0,
            heard: None,
        };
        assert!(!m.tell_silent(&nobody, at(t0, 900)));
        assert!(m.tell_silent(&nobody, at(t0, 1000)));
        assert!(!m.tell_silent(&nobody, at(t0, 5900)));
        assert!(m.tell_silent(&nobody, at(t0, 6000)));
    }
}
