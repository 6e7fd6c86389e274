//! One supervised closed-loop run of a configuration, recorded and summarised: the runner that
//! `mca run`, `mca compare` and the pinned-figure tests share.

use crate::Config;
use mca_cueing::supervisor::Supervisor;
use mca_cueing::Controller;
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
    #[error(
        "the supervisor's braking law does not bring this configuration's platform to rest \
         (check [braking] and [supervisor])"
    )]
    NoSupervisor,
}

/// The most steps one recorded run may take (the trace is held in memory, about 250 bytes a
/// step: 1 GB at this cap, 27.8 hours at 100 Hz); `mca soak` streams and has no such cap.
pub const MAX_RUN_STEPS: usize = 4_000_000;

/// The supervisor of a configuration, or an error that says why there is none.
pub fn supervisor(cfg: &Config) -> Result<Supervisor, RunError> {
    Supervisor::new(&cfg.cueing(), cfg.horizon()).ok_or(RunError::NoSupervisor)
}

/// Runs `controller` under the configuration's supervisor on `reference` with `faults`;
/// `on_step` as in [`crate::simulate`].
pub fn run(
    cfg: &Config,
    controller: &mut dyn Controller,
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
    let mut sup = supervisor(cfg)?;
    let setup = Setup {
        model: &model,
        reference,
        x0: State::zeros(),
        preview: cfg.horizon(),
        faults,
    };
    let trace = crate::simulate(controller, &mut sup, &setup, on_step);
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
        },
    );
    Ok((trace, summary))
}
