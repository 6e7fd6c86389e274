//! One supervised closed-loop run of a configuration, recorded and summarised: the runner that
//! `mca run`, `mca compare` and the pinned-figure tests share.

use mca_config::Config;
use mca_cueing::supervisor::Supervisor;
use mca_cueing::{Controller, SupervisedController};
use mca_hexapod::{Emulator, Hexapod};
use mca_model::{Constraints, PlatformModel, State};
use mca_scenarios::Reference;

use crate::faults::Faults;
use crate::metrics::{summarize, Summary, SummaryContext};
use crate::{Setup, Trace};

/// Why a run could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    /// The reference is longer than a recorded run may be.
    #[error(
        "{label}: {steps} steps exceed the {MAX_RUN_STEPS} a recorded run may take \
         (shorten it with --duration, or use `mca soak`)"
    )]
    TooLong {
        /// The run's label.
        label: String,
        /// Its steps.
        steps: usize,
    },
    /// The configuration's braking law does not bring the platform to rest.
    #[error("{0}")]
    NoSupervisor(#[from] mca_cueing::supervisor::SupervisorError),
    /// The emulator plant could not be made of the configuration.
    #[error("the emulator plant: {0}")]
    Plant(String),
}

/// What the controller's commands move.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Plant {
    /// The 12-state model itself.
    #[default]
    Model,
    /// The hexapod's legs, each a servo, following the pose the model commands (the hexapod's
    /// emulator plant).
    Emulator,
}

impl Plant {
    /// The name, as on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Plant::Model => "model",
            Plant::Emulator => "emulator",
        }
    }
}

/// The hexapod and the emulator of a configuration, at rest at the pose of `x0`.
pub fn emulator(cfg: &Config, x0: &State) -> Result<(Hexapod, Emulator), RunError> {
    let err = |e: mca_model::config::Invalid| RunError::Plant(e.to_string());
    let hex = Hexapod::new(&cfg.hexapod).map_err(err)?;
    let p = &cfg.platform;
    let emu =
        Emulator::new(&hex, &cfg.emulator, p.ts_s, p.lag_tau_s, p.gravity_mps2, x0).map_err(err)?;
    Ok((hex, emu))
}

/// The most steps one recorded run may take (the trace is held in memory, about 250 bytes a
/// step: 1 GB at this cap, 27.8 hours at 100 Hz); `mca soak` streams and has no such cap.
pub const MAX_RUN_STEPS: usize = 4_000_000;

/// The supervisor of a configuration, or an error that says why there is none.
pub fn supervisor(cfg: &Config) -> Result<Supervisor, RunError> {
    Ok(Supervisor::new(&cfg.cueing(), cfg.horizon())?)
}

/// Runs `controller` under the configuration's supervisor on `reference` with `faults`, on the
/// model plant; `on_step` as in [`crate::simulate`].
pub fn run(
    cfg: &Config,
    controller: &mut (dyn Controller + Send),
    label: &str,
    reference: &Reference,
    faults: &Faults,
    on_step: impl FnMut(usize, &crate::Row, &mut dyn Controller),
) -> Result<(Trace, Summary), RunError> {
    run_on(
        cfg,
        Plant::Model,
        controller,
        label,
        reference,
        faults,
        on_step,
    )
}

/// [`run`] on a plant.
pub fn run_on(
    cfg: &Config,
    plant: Plant,
    controller: &mut (dyn Controller + Send),
    label: &str,
    reference: &Reference,
    faults: &Faults,
    on_step: impl FnMut(usize, &crate::Row, &mut dyn Controller),
) -> Result<(Trace, Summary), RunError> {
    if reference.len() > MAX_RUN_STEPS {
        return Err(RunError::TooLong {
            label: label.to_string(),
            steps: reference.len(),
        });
    }
    let model = PlatformModel::new(&cfg.model());
    let cons = Constraints::new(&cfg.model());
    let sup = supervisor(cfg)?;
    let x0 = State::zeros();
    let plant = match plant {
        Plant::Model => None,
        Plant::Emulator => Some(emulator(cfg, &x0)?),
    };
    let setup = Setup {
        model: &model,
        reference,
        x0,
        preview: cfg.horizon(),
        faults,
        emulator: plant.as_ref().map(|p| &p.1),
    };
    let trace = crate::simulate(
        &mut SupervisedController::borrowing(controller, sup),
        &setup,
        on_step,
    );
    let cueing = cfg.cueing();
    let hex = mca_hexapod::Hexapod::new(&cfg.hexapod).ok();
    let summary = summarize(
        &trace,
        &cons,
        &SummaryContext {
            scenario: label,
            controller: controller.name(),
            strategy: controller.strategy(),
            mode: controller.mode(),
            uses_table: controller.name() == "hybrid",
            deadline_us: cfg.platform.ts_s * 1e6,
            model: &model,
            tolerance: cfg.supervisor.tolerance,
            hexapod: plant.as_ref().map(|p| &p.0),
            cueing: Some(&cueing),
            six_dof: Some((&cfg.perception, hex.as_ref())),
        },
    );
    Ok((trace, summary))
}
