//! One supervised step, as every host takes it: the simulator, `mca serve`, the C library and
//! the Python package. The controller proposes, the supervisor disposes, the step is timed.

use std::time::Instant;

use mca_model::{Input, Output, State};

use crate::config::CueingConfig;
use crate::supervisor::{Request, Supervisor, SupervisorError, SupervisorReport};
use crate::{Controller, StepReport};

/// The controller behind a [`SupervisedController`]: its own, or one it borrows for a run (the
/// simulator's, whose caller keeps the controller to read it after).
pub enum ControllerRef<'c> {
    /// Owned (the C library's, Python's, `mca serve`'s).
    Owned(Box<dyn Controller + Send>),
    /// Borrowed.
    Borrowed(&'c mut (dyn Controller + Send)),
}

impl ControllerRef<'_> {
    fn get(&mut self) -> &mut dyn Controller {
        match self {
            Self::Owned(c) => c.as_mut(),
            Self::Borrowed(c) => &mut **c,
        }
    }

    fn get_ref(&self) -> &dyn Controller {
        match self {
            Self::Owned(c) => c.as_ref(),
            Self::Borrowed(c) => &**c,
        }
    }
}

/// What a supervised step gives.
#[derive(Clone, Copy, Debug)]
pub struct Stepped {
    /// The command sent: finite and inside the input bounds.
    pub u: Input,
    /// The controller's report.
    pub report: StepReport,
    /// The supervisor's report.
    pub supervisor: SupervisorReport,
    /// The wall time of the step (the controller, the rule and the fallback chain), us.
    pub solve_us: f64,
}

impl Stepped {
    /// The supervisor's share of the step (its guard, rule and fallback chain), us: where the
    /// phases are timed and the controller stepped.
    pub fn supervisor_us(&self) -> Option<f64> {
        self.supervisor
            .controller_us
            .map(|c| (self.solve_us - c).max(0.0))
    }
}

/// A controller behind its supervisor, with the reference window and the command kept
/// between steps. The step allocates nothing; the whole is `Send` (a host's loop may run on
/// a thread of its own).
pub struct SupervisedController<'c> {
    controller: ControllerRef<'c>,
    supervisor: Supervisor,
    window: Vec<Output>,
    u: Input,
}

impl SupervisedController<'static> {
    /// `controller` behind the supervisor of a (validated) configuration.
    pub fn new(
        controller: Box<dyn Controller + Send>,
        cfg: &CueingConfig,
    ) -> Result<Self, SupervisorError> {
        let supervisor = Supervisor::new(cfg, cfg.horizon())?;
        Ok(Self::with(ControllerRef::Owned(controller), supervisor))
    }
}

impl<'c> SupervisedController<'c> {
    /// `controller` behind `supervisor`, for a window of the supervisor's horizon + 1 samples.
    /// Where the controller's solver times its phases (`NmpcSettings::time_phases`, read here),
    /// the supervisor times the controller's share of each step too.
    pub fn with(mut controller: ControllerRef<'c>, mut supervisor: Supervisor) -> Self {
        let n = supervisor.horizon() + 1;
        // one switch for every phase: the solver's `time_phases`
        let timed = controller
            .get()
            .nmpc_solver_mut()
            .is_some_and(|s| s.settings().time_phases);
        supervisor.set_time_controller(timed);
        Self {
            controller,
            supervisor,
            window: vec![Output::zeros(); n],
            u: Input::zeros(),
        }
    }

    /// A borrowed `controller` behind `supervisor`.
    pub fn borrowing(controller: &'c mut (dyn Controller + Send), supervisor: Supervisor) -> Self {
        Self::with(ControllerRef::Borrowed(controller), supervisor)
    }

    /// The most reference samples a step takes (the horizon + 1).
    pub fn window_len(&self) -> usize {
        self.window.len()
    }

    /// The reference window the next step reads: sample `k` is the reference `k` steps from
    /// now, `[long, lat]` in m/s^2.
    pub fn window_mut(&mut self) -> &mut [Output] {
        &mut self.window
    }

    /// One supervised step from the measured state `x` on the first `n` samples of the window
    /// (`1 <= n <=` [`Self::window_len`]; a controller holds the last where `n` is shorter, and
    /// `n` is taken into that range). `fresh`: whether the reference updated since the last
    /// step; `request`: what the operator or host asks. Allocates nothing.
    pub fn step(&mut self, x: &State, n: usize, fresh: bool, request: Request) -> Stepped {
        let n = n.clamp(1, self.window.len());
        let clock = Instant::now();
        let (report, supervisor) = self.supervisor.step(
            self.controller.get(),
            x,
            &self.window[..n],
            fresh,
            request,
            &mut self.u,
        );
        Stepped {
            u: self.u,
            report,
            supervisor,
            solve_us: clock.elapsed().as_secs_f64() * 1e6,
        }
    }

    /// The controller.
    pub fn controller(&self) -> &dyn Controller {
        self.controller.get_ref()
    }

    /// The controller, to change it between steps (a fault, a check off the real-time path).
    pub fn controller_mut(&mut self) -> &mut dyn Controller {
        self.controller.get()
    }

    /// The supervisor.
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// The supervisor, to reset or park it.
    pub fn supervisor_mut(&mut self) -> &mut Supervisor {
        &mut self.supervisor
    }

    /// Back to the start: the controller's warm starts and filters forgotten, the supervisor as
    /// configured, the command zero.
    pub fn reset(&mut self) {
        self.controller.get().reset();
        self.supervisor.reset();
        self.u = Input::zeros();
    }
}
