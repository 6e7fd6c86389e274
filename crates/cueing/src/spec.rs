//! Which controller to make, and the one factory that makes it: what the command line, the C
//! library and the Python package all build their controller with.

use std::time::Duration;

use mca_implicit::{Mode, NmpcConfig, NmpcSettings, QpSolverKind};
use mca_table::Table;

use crate::config::CueingConfig;
use crate::hybrid::{HybridController, HybridController6};
use crate::nmpc::{ControllerError, NmpcController, NmpcController6, WarmStart};
use crate::washout::ClassicalWashout;
use crate::Controller;
use mca_model::Dof;

/// The kinds of controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum ControllerKind {
    /// Classical washout filter with tilt coordination (the baseline).
    Washout,
    /// The implicit nonlinear MPC.
    Nmpc,
    /// The implicit NMPC warm-started by the explicit MPC's table (the paper's scheme).
    Hybrid,
}

/// A controller to make: its kind and what it changes of the configuration's `[nmpc]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerSpec {
    /// The kind.
    pub kind: ControllerKind,
    /// The NMPC's mode (`None`: the configuration's `nmpc.mode`).
    pub mode: Option<Mode>,
    /// The NMPC's QP solver (`None`: the configuration's `nmpc.qp`).
    pub qp: Option<QpSolverKind>,
    /// The NMPC's warm start.
    pub strategy: WarmStart,
    /// One solve's time budget, ms, 0 for none (`None`: the configuration's
    /// `nmpc.time_budget_ms`).
    pub time_budget_ms: Option<f64>,
    /// Time the solver's phases in every step's report (off: nothing is timed).
    pub time_phases: bool,
}

impl Default for ControllerSpec {
    /// The NMPC with the configuration's settings and the shifted warm start.
    fn default() -> Self {
        Self::of(ControllerKind::Nmpc)
    }
}

/// Why a controller could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// A name that is not one of the allowed ones (`what` `value`: not one of `allowed`).
    #[error("{what} `{value}`: not one of {allowed}")]
    Name {
        /// What was named (`controller`, `mode`, ...).
        what: &'static str,
        /// The name given.
        value: String,
        /// The names allowed.
        allowed: &'static str,
    },
    /// A time budget that is not a number of ms between 0 and the maximum.
    #[error("time budget {0} ms: must be a number of ms between 0 and {max}", max = mca_implicit::config::MAX_TIME_BUDGET_MS)]
    TimeBudget(f64),
    /// A warm start that reads the explicit table, for a controller without one.
    #[error("the warm start {0} needs the explicit table: use the hybrid controller")]
    NeedsTable(WarmStart),
    /// The hybrid controller without its table.
    #[error("the hybrid controller needs its explicit table (mca table build)")]
    NoTable,
    /// The NMPC could not be set up.
    #[error(transparent)]
    Controller(#[from] ControllerError),
}

fn named<T: serde::de::DeserializeOwned>(
    value: &str,
    what: &'static str,
    allowed: &'static str,
) -> Result<T, SpecError> {
    use serde::de::IntoDeserializer;
    T::deserialize(value.into_deserializer()).map_err(|_: serde::de::value::Error| {
        SpecError::Name {
            what,
            value: value.to_owned(),
            allowed,
        }
    })
}

impl ControllerSpec {
    /// A controller of `kind` with the configuration's settings and the shifted warm start.
    pub fn of(kind: ControllerKind) -> Self {
        Self {
            kind,
            mode: None,
            qp: None,
            strategy: WarmStart::Shift,
            time_budget_ms: None,
            time_phases: false,
        }
    }

    /// The spec named as the C and Python interfaces name it: `kind` one of `washout`, `nmpc`,
    /// `hybrid`; mode, strategy and QP solver by their command-line names, `None` for the
    /// configuration's (and `shift`).
    pub fn from_names(
        kind: &str,
        mode: Option<&str>,
        strategy: Option<&str>,
        qp: Option<&str>,
    ) -> Result<Self, SpecError> {
        let mut spec = Self::of(named(kind, "controller", "washout, nmpc, hybrid")?);
        if let Some(m) = mode {
            spec.mode = Some(named(m, "mode", "rti, sqp")?);
        }
        if let Some(q) = qp {
            spec.qp = Some(named(q, "qp", "auto, ipm, active-set")?);
        }
        if let Some(s) = strategy {
            spec.strategy = named(
                s,
                "strategy",
                "cold, hold-first, hybrid-first, hybrid-all, hybrid-shift, shift",
            )?;
        }
        Ok(spec)
    }

    /// Whether [`Self::build`] needs the explicit table.
    pub fn needs_table(&self) -> bool {
        self.kind == ControllerKind::Hybrid
    }

    /// The NMPC settings of `nmpc` with what this spec changes.
    pub fn settings(&self, nmpc: &NmpcConfig) -> Result<NmpcSettings, SpecError> {
        let mut settings = NmpcSettings::from_config(nmpc);
        if let Some(m) = self.mode {
            settings.mode = m;
        }
        if let Some(q) = self.qp {
            settings.qp_solver = q;
        }
        if let Some(ms) = self.time_budget_ms {
            let max = mca_implicit::config::MAX_TIME_BUDGET_MS;
            if !(ms.is_finite() && (0.0..=max).contains(&ms)) {
                return Err(SpecError::TimeBudget(ms));
            }
            settings.time_budget = (ms > 0.0).then(|| Duration::from_secs_f64(ms * 1e-3));
        }
        settings.time_phases = self.time_phases;
        Ok(settings)
    }

    /// The controller of a configuration, with the explicit table where [`Self::needs_table`]
    /// (it is dropped otherwise).
    pub fn build(
        &self,
        cueing: &CueingConfig,
        table: Option<Table>,
    ) -> Result<Box<dyn Controller + Send>, SpecError> {
        let nmpc = &cueing.nmpc;
        Ok(match self.kind {
            ControllerKind::Washout => Box::new(ClassicalWashout::new(cueing)),
            ControllerKind::Nmpc => {
                if self.strategy.uses_table() {
                    return Err(SpecError::NeedsTable(self.strategy));
                }
                let settings = self.settings(nmpc)?;
                match cueing.model.dof() {
                    Dof::Four => Box::new(<NmpcController>::new(cueing, settings, self.strategy)?),
                    Dof::Six => Box::new(NmpcController6::new(cueing, settings, self.strategy)?),
                }
            }
            ControllerKind::Hybrid => {
                let table = table.ok_or(SpecError::NoTable)?;
                let (settings, strategy) = (self.settings(nmpc)?, self.strategy);
                match cueing.model.dof() {
                    Dof::Four => {
                        Box::new(<HybridController>::new(cueing, settings, strategy, table)?)
                    }
                    Dof::Six => {
                        Box::new(HybridController6::new(cueing, settings, strategy, table)?)
                    }
                }
            }
        })
    }
}
