//! One supervised closed-loop run, shared by `mca run` and `mca compare`.

use mca_cueing::supervisor::Supervisor;
use mca_cueing::Controller;
use mca_model::{Config, Constraints, PlatformModel, State};
use mca_scenarios::Reference;
use mca_sim::faults::Faults;
use mca_sim::metrics::{summarize, Summary, SummaryContext};
use mca_sim::{Setup, Trace};

/// The most steps one recorded run may take (the trace is held in memory, about 250 bytes a
/// step: 1 GB at this cap, 27.8 hours at 100 Hz); `mca soak` streams and has no such cap.
pub const MAX_RUN_STEPS: usize = 4_000_000;

/// The supervisor of a configuration, or an error that says why there is none.
pub fn supervisor(cfg: &Config) -> Result<Supervisor, Box<dyn std::error::Error>> {
    Supervisor::new(cfg, cfg.horizon()).ok_or_else(|| {
        "the supervisor's braking law does not bring this configuration's platform to rest \
         (check [braking] and [supervisor])"
            .into()
    })
}

/// Runs `controller` under the configuration's supervisor on `reference` with `faults`.
pub fn run(
    cfg: &Config,
    controller: &mut dyn Controller,
    label: &str,
    reference: &Reference,
    faults: &Faults,
    on_step: impl FnMut(usize),
) -> Result<(Trace, Summary), Box<dyn std::error::Error>> {
    if reference.len() > MAX_RUN_STEPS {
        return Err(format!(
            "{label}: {} steps exceed the {MAX_RUN_STEPS} a recorded run may take \
             (shorten it with --duration, or use `mca soak`)",
            reference.len()
        )
        .into());
    }
    let model = PlatformModel::new(cfg);
    let cons = Constraints::new(cfg);
    let mut sup = supervisor(cfg)?;
    let setup = Setup {
        model: &model,
        reference,
        x0: State::zeros(),
        preview: cfg.horizon(),
        faults,
    };
    let trace = mca_sim::simulate(controller, &mut sup, &setup, on_step);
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
