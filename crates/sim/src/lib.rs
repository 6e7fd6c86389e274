//! # mca-sim: closed-loop simulation
//!
//! The plant is the 12-state model itself, discretised exactly, starting at rest (docs/problem.md section 5).
//! Each step `k` at `t_k = k Ts`: the faults due at `t_k` are applied ([`faults`]); the
//! supervisor ([`mca_cueing::supervisor`]) sees `x_k` and the reference from `t_k` on, steps the
//! controller where its state lets it, and sends `u_k`; the recorder stores `t_k`, the
//! reference, the achieved specific force `y(x_k)`, `x_k`, `u_k`, the step's reports and the
//! wall-clock time of the supervised step; the plant moves to `x_{k+1} = Ad x_k + Bd u_k`.
//!
//! On the emulator plant ([`Setup::emulator`], `mca run --plant emulator`) the hexapod's legs
//! follow the pose that motion commands ([`mca_hexapod::emulator`]): each row also records the
//! legs, the specific force achieved at the head and the end-stop strikes, and the summary the
//! figures against that force ([`metrics::EmulatorSummary`]).
//!
//! [`metrics::Summary`] holds the figures of docs/problem.md section 6 and the supervisor's;
//! [`metrics::SafetyStats`] the limits' violations and margins, as they stream.
//!
//! ```
//! use mca_cueing::{supervisor::Supervisor, washout::ClassicalWashout, SupervisedController};
//! use mca_model::{PlatformModel, State};
//! use mca_scenarios::Scenario;
//! use mca_config::Config;
//! use mca_sim::{faults::Faults, Setup};
//! let cfg = Config::default();
//! let r = Scenario::Step { amplitude: 1.0, duration_s: 2.0 }.reference(0.01).unwrap();
//! let mut c = ClassicalWashout::new(&cfg.cueing());
//! let sup = Supervisor::new(&cfg.cueing(), 50).unwrap();
//! let mut supervised = SupervisedController::borrowing(&mut c, sup);
//! let model = PlatformModel::new(&cfg.model());
//! let faults = Faults::none();
//! let setup = Setup { model: &model, reference: &r, x0: State::zeros(), preview: 50, faults: &faults, emulator: None };
//! let trace = mca_sim::simulate(&mut supervised, &setup, |_, _, _| {});
//! assert_eq!(trace.rows.len(), 200);
//! ```
#![warn(missing_docs)]

#[cfg(feature = "oracle")]
pub mod check;
pub mod faults;
pub mod golden;
pub mod metrics;
pub mod runner;
pub mod soak;
pub mod trace;

use std::time::Duration;

use mca_cueing::supervisor::{GuardFlags, Request, Rung, SupervisorState, Transition};
use mca_cueing::{set_time_budget, Controller, StepReport, Stepped, SupervisedController};
use mca_hexapod::Emulator;
use mca_model::{ix, Input, Output, PlatformModel, State};
use mca_scenarios::Reference;

use faults::{FaultKind, Faults};
pub use metrics::Summary;
pub use trace::Trace;

/// One recorded step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// Time, s.
    pub t: f64,
    /// Reference specific force (as given, before the guard), m/s^2.
    pub f_ref: Output,
    /// Achieved specific force `y(x_k)`, m/s^2.
    pub f: Output,
    /// Measured state.
    pub x: State,
    /// Command sent.
    pub u: Input,
    /// The controller's report (a plain `ok` where the supervisor did not step it).
    pub report: StepReport,
    /// The rung of the fallback chain that was sent.
    pub rung: Rung,
    /// The supervisor's state after the step.
    pub state: SupervisorState,
    /// Whether the command sent was admissible.
    pub admissible: bool,
    /// The guard's work on the reference.
    pub guard: GuardFlags,
    /// The supervisor's state change at this step, if any (the last, where there were several).
    pub transition: Option<Transition>,
    /// The state changes of this step before `transition`, in order.
    pub earlier: [Option<Transition>; 2],
    /// The fault injected at this step (its index in [`faults::FAULT_KINDS`]), if any.
    pub fault: Option<usize>,
    /// Wall-clock time of the controller's step within it, us, where its phases are timed.
    pub controller_us: Option<f64>,
    /// Wall-clock time of the supervised step, us.
    pub solve_us: f64,
    /// What the emulator achieved at the step's start (`None` on the model plant).
    pub plant: Option<PlantSample>,
}

/// What the emulator plant achieved at a step's start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantSample {
    /// The six leg lengths, m.
    pub legs: [f64; 6],
    /// What the driver feels on the emulator, in [`Output`]'s layout: the specific force at the
    /// head in the head frame `[x, y, z - g]` and the head frame's yaw rate (its angular
    /// velocity's `z`), m/s^2 and rad/s (NaN where the forward kinematics failed).
    pub f: Output,
    /// End-stop strikes during the step that led here.
    pub hits: u32,
}

/// What a closed-loop run needs besides the controller and the supervisor.
#[derive(Clone, Copy, Debug)]
pub struct Setup<'a> {
    /// The plant.
    pub model: &'a PlatformModel,
    /// The reference.
    pub reference: &'a Reference,
    /// The initial state.
    pub x0: State,
    /// How many future samples the controller is shown besides the current one (the horizon).
    pub preview: usize,
    /// The faults to inject.
    pub faults: &'a Faults,
    /// The emulator plant, at rest at `x0`'s pose (`None`: the model is the plant). Each run
    /// starts from a copy of it.
    pub emulator: Option<&'a Emulator>,
}

/// The closed loop, one step at a time (for runs that stream instead of recording).
#[derive(Clone, Debug)]
pub struct ClosedLoop {
    x: State,
    k: usize,
    next_fault: usize,
    stall_until: Option<(usize, usize)>,
    /// Until which step the `solver-slow` fault lasts, and the time budget to restore then.
    slow_until: Option<(usize, Option<Duration>)>,
    emulator: Option<Emulator>,
}

impl ClosedLoop {
    /// A loop from `setup.x0` at step 0.
    pub fn new(setup: &Setup) -> Self {
        Self {
            x: setup.x0,
            k: 0,
            next_fault: 0,
            stall_until: None,
            slow_until: None,
            emulator: setup.emulator.cloned(),
        }
    }

    /// Steps taken.
    pub fn steps(&self) -> usize {
        self.k
    }

    /// The plant's state.
    pub fn state(&self) -> &State {
        &self.x
    }

    /// The emulator plant's state, on that plant.
    pub fn emulator(&self) -> Option<&Emulator> {
        self.emulator.as_ref()
    }

    /// One step; `None` past the reference's end.
    pub fn step(
        &mut self,
        supervised: &mut SupervisedController<'_>,
        setup: &Setup,
        request: Request,
    ) -> Option<Row> {
        let reference = setup.reference;
        let n = reference.len();
        let k = self.k;
        if k >= n {
            return None;
        }
        let ts = reference.ts;
        let steps = |d: f64| ((d / ts).round() as usize).max(1);
        // faults due now
        let mut fault = None;
        let mut sample_override = None;
        while let Some(f) = setup.faults.list.get(self.next_fault) {
            if (f.t / ts).round() as usize > k {
                break;
            }
            self.next_fault += 1;
            fault = Some(f.kind.index());
            match f.kind {
                // every channel of the sample (the guard zeroes those the configuration does
                // not cue)
                FaultKind::Nan => sample_override = Some(Output::repeat(f64::NAN)),
                FaultKind::Spike(v) => sample_override = Some(Output::repeat(v)),
                FaultKind::Stall(d) => self.stall_until = Some((k, k + steps(d))),
                FaultKind::SolverSlow(d) => {
                    let saved = match self.slow_until {
                        Some((_, saved)) => saved,
                        None => set_time_budget(supervised.controller_mut(), Some(Duration::ZERO)),
                    };
                    self.slow_until = Some((k + steps(d), saved));
                }
                FaultKind::StateJump(v) => {
                    self.x[ix::S_LONG] += v;
                    if setup.model.dof == mca_model::Dof::Six {
                        self.x[ix::S_VERT] += v;
                        self.x[ix::PSI] += v;
                    }
                }
            }
        }
        if let Some((end, saved)) = self.slow_until {
            if k >= end {
                self.slow_until = None;
                set_time_budget(supervised.controller_mut(), saved);
            }
        }
        let (start, fresh) = match self.stall_until {
            Some((from, end)) if k < end => (from, false),
            _ => {
                self.stall_until = None;
                (k, true)
            }
        };
        let end = (start + (setup.preview + 1).min(supervised.window_len())).min(n);
        let len = end - start;
        let window = supervised.window_mut();
        window[..len].copy_from_slice(&reference.samples[start..end]);
        if let Some(s) = sample_override {
            window[0] = s;
        }
        let f_ref = window[0];
        let Stepped {
            u,
            report,
            supervisor: sup,
            solve_us,
        } = supervised.step(&self.x, len, fresh, request);
        let plant = self.emulator.as_mut().map(|e| {
            let s = e.sample();
            let yaw_rate = s.motion.map_or(f64::NAN, |m| {
                (m.pose.rotation().transpose() * m.velocity.angular).z
            });
            let g = setup.model.g;
            let sample = PlantSample {
                legs: s.legs,
                f: Output::new(s.force.x, s.force.y, s.force.z - g, yaw_rate),
                hits: s.hits,
            };
            e.advance(&self.x, &u);
            sample
        });
        let row = Row {
            t: k as f64 * ts,
            f_ref,
            f: setup.model.output(&self.x),
            x: self.x,
            u,
            report,
            rung: sup.rung,
            state: sup.state,
            admissible: sup.admissible,
            guard: sup.guard,
            transition: sup.transition,
            earlier: sup.earlier,
            fault,
            controller_us: sup.controller_us,
            solve_us,
            plant,
        };
        self.x = setup.model.step(&self.x, &u);
        self.k += 1;
        Some(row)
    }
}

/// Runs a supervised controller in closed loop over the whole reference; `on_step` is called
/// after every step with its index, its row and the controller (for a progress bar, or a check
/// of the step's solution: `check::Checker`), outside the step's timing.
pub fn simulate(
    supervised: &mut SupervisedController<'_>,
    setup: &Setup,
    mut on_step: impl FnMut(usize, &Row, &mut dyn Controller),
) -> Trace {
    let mut rows = Vec::with_capacity(setup.reference.len());
    let mut lp = ClosedLoop::new(setup);
    while let Some(row) = lp.step(supervised, setup, Request::None) {
        on_step(rows.len(), &row, supervised.controller_mut());
        rows.push(row);
    }
    let events = rows
        .iter()
        .flat_map(|r| r.earlier.into_iter().chain([r.transition]).flatten())
        .collect();
    Trace {
        ts: setup.reference.ts,
        dof: setup.model.dof,
        rows,
        events,
    }
}
