//! The SQP's settings: the `[nmpc]` section turned into the solver's values, and their checks.

use std::time::Duration;

use crate::config::{check_values, Mode, QpSolverKind, SolverValues};
use crate::error::SetupError;
use crate::qp::active::ActiveSetSettings;
use crate::qp::dispatch::DispatchSettings;
use crate::qp::ipm::IpmSettings;

/// The Armijo constant of the line search: the usual small one (a step is accepted where the
/// merit falls by this share of its predicted decrease).
pub const ARMIJO: f64 = 1e-4;

/// The most halvings of a step: 30 halvings are a step of 1e-9 of the full one, below which the
/// merit's rounding decides.
pub const MAX_BACKTRACKS: u32 = 30;

/// The most second-order corrections of the discs a line search tries.
pub const MAX_CORRECTIONS: u32 = 4;

/// The smallest correction (normalised) the experimental polish of an accepted step applies.
pub const POLISH_MIN_CORRECTION: f64 = 1e-9;

/// The least multiplier and slack of the interior point's start from the last QP's multipliers
/// (a multiplier at zero would stall it on the boundary).
pub const QP_DUAL_WARM_FLOOR: f64 = 1e-6;

/// The largest scaled KKT residual of the iterate at which a later QP starts from the last
/// multipliers: far from a solution they mislead the interior point more than a cold start does
/// (docs/decisions.md D31).
pub const QP_DUAL_WARM_KKT: f64 = 1e-2;

/// Settings of the NMPC solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NmpcSettings {
    /// `rti` or `sqp`.
    pub mode: Mode,
    /// SQP iteration cap (the paper's 200).
    pub max_iterations: u32,
    /// Tolerance of the scaled KKT residuals.
    pub tol: f64,
    /// L1 penalty of a soft state constraint's (normalised) violation.
    pub soft_l1: f64,
    /// L2 penalty of a soft state constraint's violation.
    pub soft_l2: f64,
    /// Armijo constant of the line search.
    pub armijo: f64,
    /// Most halvings of the step.
    pub max_backtracks: u32,
    /// The most second-order corrections of the discs the line search tries where the full
    /// step is refused (`sqp`; 0: none).
    pub max_corrections: u32,
    /// In `sqp` mode, where the full step is accepted at an iterate whose scaled stationarity
    /// and feasibility are at most this, one second-order correction of the discs is tried
    /// on it as well (0: none), and kept where the merit is no higher: near a solution the
    /// discs' curvature leaves the full step outside them by the step's square, which the KKT
    /// test at a soft side's kink does not pass above about 1e-9, so that another SQP
    /// iteration was needed. Off by default, and not a key of the file: it saved SQP
    /// iterations but stalled a step of the active set's paper grid (docs/decisions.md D54).
    pub polish_kkt: f64,
    /// ... where a disc's correction is larger than this (normalised).
    pub polish_min_correction: f64,
    /// Time budget of one solve; `None` for none.
    pub time_budget: Option<Duration>,
    /// The inner QP solver.
    pub qp_solver: QpSolverKind,
    /// With [`QpSolverKind::Auto`] in `rti` mode, the most rows of the shifted working set for
    /// which the active set solves a step's QPs (more: the interior point; 0: never the active
    /// set). docs/decisions.md D46.
    pub rti_active_set_rows: usize,
    /// ... and the active set's iterations over all the QPs of such a step (then the interior
    /// point solves the step's QPs), which bounds the step where the working set changes most
    /// (docs/decisions.md D48).
    pub rti_active_set_max_iterations: u32,
    /// With [`QpSolverKind::Auto`] in `sqp` mode from a guess other than the shifted solution,
    /// the QPs of a solve the interior point solves before the active set takes over from the
    /// rows it found active (0: the interior point solves them all). docs/decisions.md D49.
    pub sqp_ipm_qps: u32,
    /// The interior-point QP solver's settings (`sqp` mode).
    pub qp: IpmSettings,
    /// In `rti` mode, the interior-point QP's complementarity tolerance (instead of
    /// `qp.tol_mu`): one QP per step is an inexact step anyway, and a looser QP costs fewer
    /// iterations at the same tracking; `sqp` needs exact QP steps to converge (docs/decisions.md
    /// D7).
    pub rti_qp_tol_mu: f64,
    /// In `rti` mode, the interior-point QP's residual tolerance (instead of
    /// `qp.tol_residual`; docs/decisions.md D42).
    pub rti_qp_tol_residual: f64,
    /// In `rti` mode, a step's first QP starts the interior point's sides that are on their
    /// bounds at the shifted solution from its multipliers, the rest from the cold start
    /// (docs/decisions.md D80; off: every side from the cold start, D52).
    pub rti_qp_duals_on_bounds: bool,
    /// In `rti` mode, the most QPs of one step: after the first, another SQP iteration
    /// (re-linearised at the new iterate) is taken while the next state `x_1` leaves one of the
    /// two circles by more than [`Self::rti_circle_tol_m`]. One QP linearises each circle at the
    /// guess (and keeps the outer octagon), so a step along the circle can leave it by up to the
    /// octagon's vertex (4.1 cm at r = 0.5 m); the second linearisation at the new point cuts
    /// that off. 1 gives plain real-time iteration.
    pub rti_max_iterations: u32,
    /// In `rti` mode, the largest excess of `x_1` over a circle (m) that ends the step.
    pub rti_circle_tol_m: f64,
    /// The active-set QP solver's settings.
    pub active: ActiveSetSettings,
    /// The interior-point QP of a later SQP iteration of one solve starts from the last QP's
    /// multipliers, each multiplier and slack kept at least this (0: every QP starts cold).
    /// docs/decisions.md D31.
    pub qp_dual_warm_floor: f64,
    /// ... where the iterate's scaled KKT residual is at most this (far from a solution the
    /// last multipliers mislead the interior point more than a cold start does).
    pub qp_dual_warm_kkt: f64,
    /// Whether each QP leaves out the state constraints that no input within the hard box can
    /// reach from the initial state ([`crate::nmpc::reach`]; they change no QP solution).
    /// docs/decisions.md D32.
    pub leave_out_unreachable: bool,
    /// Measure each solve's time by phase ([`crate::PhaseTimes`] in the report): a clock read
    /// per phase when on, a test of this flag when off.
    pub time_phases: bool,
}

impl Default for NmpcSettings {
    /// The settings of the default configuration (one set of defaults: `[nmpc]`'s).
    fn default() -> Self {
        Self::from_config(&crate::NmpcConfig::default())
    }
}

impl NmpcSettings {
    /// The settings of a (validated) `[nmpc]` section.
    pub fn from_config(n: &crate::NmpcConfig) -> Self {
        Self {
            mode: n.mode,
            max_iterations: n.max_iterations.clamp(1, u32::MAX as i64) as u32,
            tol: n.tol,
            soft_l1: n.soft_l1,
            soft_l2: n.soft_l2,
            armijo: ARMIJO,
            max_backtracks: MAX_BACKTRACKS,
            max_corrections: MAX_CORRECTIONS,
            polish_kkt: 0.0,
            polish_min_correction: POLISH_MIN_CORRECTION,
            // validated to at most MAX_TIME_BUDGET_MS; beyond a Duration's range: no budget
            time_budget: (n.time_budget_ms > 0.0)
                .then(|| Duration::try_from_secs_f64(n.time_budget_ms * 1e-3).ok())
                .flatten(),
            qp: IpmSettings {
                max_iterations: n.qp_max_iterations.clamp(1, u32::MAX as i64) as u32,
                objective: false,
                ..IpmSettings::default()
            },
            qp_solver: n.qp,
            rti_active_set_rows: n.rti_active_set_rows.clamp(0, i64::from(u32::MAX)) as usize,
            rti_active_set_max_iterations: n.rti_active_set_max_iterations.clamp(1, u32::MAX as i64)
                as u32,
            sqp_ipm_qps: n.sqp_ipm_qps.clamp(0, u32::MAX as i64) as u32,
            rti_qp_tol_mu: n.rti_qp_tol_mu,
            rti_qp_tol_residual: n.rti_qp_tol_residual,
            rti_qp_duals_on_bounds: n.rti_qp_duals_on_bounds,
            rti_max_iterations: n.rti_max_iterations.clamp(1, 50) as u32,
            rti_circle_tol_m: n.rti_circle_tol_m,
            active: ActiveSetSettings {
                max_iterations: n.active_set_max_iterations.clamp(1, u32::MAX as i64) as u32,
                ..ActiveSetSettings::default()
            },
            qp_dual_warm_floor: QP_DUAL_WARM_FLOOR,
            qp_dual_warm_kkt: QP_DUAL_WARM_KKT,
            leave_out_unreachable: true,
            time_phases: false,
        }
    }

    /// The interior-point QP solver's settings for this mode: in `rti` its complementarity
    /// tolerance is [`Self::rti_qp_tol_mu`].
    pub fn dispatch_settings(&self) -> DispatchSettings {
        DispatchSettings {
            qp_solver: self.qp_solver,
            mode: self.mode,
            ipm: self.ipm_settings(),
            active: self.active,
            rti_active_set_rows: self.rti_active_set_rows,
            rti_active_set_max_iterations: self.rti_active_set_max_iterations,
            sqp_ipm_qps: self.sqp_ipm_qps,
            qp_dual_warm_floor: self.qp_dual_warm_floor,
            qp_dual_warm_kkt: self.qp_dual_warm_kkt,
            rti_duals_on_bounds: self.rti_qp_duals_on_bounds,
        }
    }

    /// The interior point's settings in this mode (rti's own tolerances).
    pub fn ipm_settings(&self) -> IpmSettings {
        match self.mode {
            Mode::Rti => IpmSettings {
                tol_mu: self.rti_qp_tol_mu,
                tol_residual: self.rti_qp_tol_residual,
                ..self.qp
            },
            Mode::Sqp => self.qp,
        }
    }

    /// Checks the settings: the values the file shares by the file's check, then the solver's
    /// own.
    pub fn validate(&self) -> Result<(), SetupError> {
        let bad = |name, value, reason| {
            Err(SetupError::Setting {
                name,
                value,
                reason,
            })
        };
        check_values(&SolverValues {
            tol: self.tol,
            soft_l1: self.soft_l1,
            soft_l2: self.soft_l2,
            rti_qp_tol_mu: self.rti_qp_tol_mu,
            rti_qp_tol_residual: self.rti_qp_tol_residual,
            rti_circle_tol_m: self.rti_circle_tol_m,
        })
        .or_else(|(name, value, reason)| bad(name, value, reason))?;
        if self.max_iterations == 0 {
            return bad("max_iterations", 0.0, "must be at least 1");
        }
        if !(self.armijo > 0.0 && self.armijo < 0.5) {
            return bad("armijo", self.armijo, "must be in (0, 0.5)");
        }
        if self.qp.max_iterations == 0 {
            return bad("qp.max_iterations", 0.0, "must be at least 1");
        }
        if self.rti_max_iterations == 0 {
            return bad("rti_max_iterations", 0.0, "must be at least 1");
        }
        if !(self.qp_dual_warm_floor >= 0.0 && self.qp_dual_warm_floor.is_finite()) {
            return bad(
                "qp_dual_warm_floor",
                self.qp_dual_warm_floor,
                "must not be negative",
            );
        }
        if self.qp_dual_warm_kkt.is_nan() || self.qp_dual_warm_kkt < 0.0 {
            return bad(
                "qp_dual_warm_kkt",
                self.qp_dual_warm_kkt,
                "must not be negative",
            );
        }
        if self.polish_kkt.is_nan() || self.polish_kkt < 0.0 {
            return bad("polish_kkt", self.polish_kkt, "must not be negative");
        }
        if self.polish_min_correction.is_nan() || self.polish_min_correction < 0.0 {
            return bad(
                "polish_min_correction",
                self.polish_min_correction,
                "must not be negative",
            );
        }
        Ok(())
    }
}
