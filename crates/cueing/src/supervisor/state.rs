//! What the supervisor is in and what it tells of a step: its states, the rungs of the
//! fallback chain, the causes of a transition, and the step's report.

use mca_model::Output;

use super::GuardFlags;

/// Which command of the fallback chain was sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rung {
    /// The controller's own command (a converged solve, or a controller without a solver).
    Primary,
    /// The best iterate of a solve that ended `Deadline`, `MaxIterations` or `Stalled`.
    BestIterate,
    /// The explicit table's law at the current parameter.
    Table,
    /// The previous plan's input for this step.
    PreviousPlan,
    /// The braking law.
    Brake,
    /// The supervisor's safe table: its law's first move projected into the braking law's
    /// polyhedral viable set (admissible by construction where the table has it). Tried right
    /// after the best iterate ([`Rung::CHAIN`]); last in the index order, so that the C and FMU
    /// interfaces' numbers of the others stay.
    SafeTable,
}

impl Rung {
    /// Every rung, in the order of [`Self::index`].
    pub const ALL: [Rung; 6] = [
        Self::Primary,
        Self::BestIterate,
        Self::Table,
        Self::PreviousPlan,
        Self::Brake,
        Self::SafeTable,
    ];

    /// Every rung, in the order the chain tries them.
    pub const CHAIN: [Rung; 6] = [
        Self::Primary,
        Self::BestIterate,
        Self::SafeTable,
        Self::Table,
        Self::PreviousPlan,
        Self::Brake,
    ];

    /// The name written in traces and summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Primary => "primary",
            Self::BestIterate => "best-iterate",
            Self::SafeTable => "safe-table",
            Self::Table => "table",
            Self::PreviousPlan => "previous-plan",
            Self::Brake => "brake",
        }
    }

    /// Index in [`Self::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The supervisor's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SupervisorState {
    /// At neutral, not driven by a controller.
    Idle,
    /// The reference fades in.
    Engaging,
    /// The controller drives the platform.
    Engaged,
    /// The braking law brings the platform back to neutral.
    WashingOut,
    /// At rest after a washout.
    Parked,
    /// Latched until reset.
    Fault,
}

impl SupervisorState {
    /// The name written in traces and events.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Engaging => "engaging",
            Self::Engaged => "engaged",
            Self::WashingOut => "washing-out",
            Self::Parked => "parked",
            Self::Fault => "fault",
        }
    }
}

/// Why the supervisor changed state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Cause {
    /// An engage request.
    EngageRequest,
    /// The engaging ramp ended.
    Ramped,
    /// A washout request.
    WashoutRequest,
    /// The reference stopped updating.
    StaleInput,
    /// The reference was not finite for too long.
    InvalidInput,
    /// Too many consecutive fallbacks.
    Fallbacks,
    /// The measured state lies outside the hard limits (a disturbance).
    StateOutside,
    /// The measured state is not finite.
    NonFiniteState,
    /// The platform came to rest.
    AtRest,
    /// Valid input for long enough after parking.
    Reengage,
    /// Too few fresh samples over the freshness window while engaged.
    SparseInput,
    /// The input came back soon after a drop-out, continuous with what it was.
    Resumed,
    /// A reset.
    Reset,
}

impl Cause {
    /// The name written in events.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::EngageRequest => "engage request",
            Self::Ramped => "ramp done",
            Self::WashoutRequest => "washout request",
            Self::StaleInput => "stale input",
            Self::InvalidInput => "invalid input",
            Self::Fallbacks => "too many fallbacks",
            Self::StateOutside => "state outside the limits",
            Self::NonFiniteState => "non-finite state",
            Self::AtRest => "at rest",
            Self::Reengage => "input valid again",
            Self::SparseInput => "too few fresh samples",
            Self::Resumed => "input resumed",
            Self::Reset => "reset",
        }
    }
}

/// One state change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// The supervisor's time, s.
    pub t: f64,
    /// The state left.
    pub from: SupervisorState,
    /// The state entered.
    pub to: SupervisorState,
    /// Why.
    pub cause: Cause,
}

/// What one supervised step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupervisorReport {
    /// The state after this step's transition.
    pub state: SupervisorState,
    /// The rung of the command sent.
    pub rung: Rung,
    /// Whether the command sent is admissible (false only where nothing is: a state already
    /// outside the limits, or a fault).
    pub admissible: bool,
    /// This step's transition, if any (the last, where there were several).
    pub transition: Option<Transition>,
    /// The transitions of this step before `transition`, in order (a step can wash out on a
    /// request and find its state outside, say).
    pub earlier: [Option<Transition>; 2],
    /// This step's reference sample after the guard (what the controller was asked to track,
    /// before the engaging ramp).
    pub reference: Output,
    /// The guard's work on this step's reference.
    pub guard: GuardFlags,
    /// The wall time of the controller's step within this one, us, where the supervisor
    /// times it ([`super::Supervisor::set_time_controller`]) and the controller stepped.
    pub controller_us: Option<f64>,
}
