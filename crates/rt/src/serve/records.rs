//! What the loop hands the logging thread: one fixed-size record per tick, send and event, and
//! the numbers the packets carry for a state.

use std::net::SocketAddr;

use mca_cueing::supervisor::{Rung, SupervisorState};
use mca_cueing::StepStatus;
use mca_model::{Input, Output, State};

use super::link::Link;
use crate::packet::moog::Word;
use crate::packet::Dofs;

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
/// [`mca_hexapod::Hexapod::mca_pose`]: `roll = -theta_lat`, `pitch = -theta_long`, heave
/// `s_vert`, yaw `psi`; the last two 0 in 4-DoF).
pub fn dofs_of_state(x: &State) -> Dofs {
    Dofs {
        q: mca_hexapod::Hexapod::mca_dofs(x),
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
    /// The reference as the input gave it, m/s^2.
    pub f_given: Output,
    /// The reference after the supervisor's input guard, m/s^2.
    pub f_ref: Output,
    /// The model's specific force, m/s^2.
    pub f: Output,
    /// The model's state.
    pub x: State,
    /// The command.
    pub u: Input,
    /// The controller's SQP iterations, where it has a solver and stepped.
    pub iterations: Option<u32>,
    /// Its QP iterations.
    pub qp_iterations: Option<u32>,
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
// the ring is preallocated and a record copied into it: boxing the tick would allocate on
// every tick of the real-time loop
#[allow(clippy::large_enum_variant)]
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
