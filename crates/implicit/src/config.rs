//! The `[nmpc]` section: the implicit NMPC's horizon, mode, solver and tolerances, with its
//! defaults and checks, and the enums it is written with (the CLI takes them as they are).

use mca_model::config::{in_range, Invalid};
use mca_model::{check_key, section};
use serde::{Deserialize, Serialize};

/// How the reference is extended over the horizon.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceMode {
    /// `r_k = y_ref(t)` for every k (a simulator does not know the future).
    Hold,
    /// `r_k = y_ref(t + k Ts)` (offline studies).
    Preview,
}

section! {
    /// Settings of the implicit MPC that belong to the problem (the solver's own settings live in
    /// its crate).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct NmpcConfig {
        /// Horizon `N`, steps.
        pub horizon: i64,
        /// How the reference is extended over the horizon.
        pub reference: ReferenceMode,
        /// `rti` (one SQP iteration per step) or `sqp` (iterate to the tolerance).
        pub mode: Mode,
        /// SQP iteration cap (`sqp` mode).
        pub max_iterations: i64,
        /// Tolerance of the scaled KKT residuals (`sqp` mode).
        pub tol: f64,
        /// L1 penalty of a (normalised) soft state-constraint violation.
        pub soft_l1: f64,
        /// L2 penalty of a soft state-constraint violation.
        pub soft_l2: f64,
        /// Time budget of one solve (0 for none), ms.
        pub time_budget_ms: f64,
        /// Interior-point iteration cap of one QP.
        pub qp_max_iterations: i64,
        /// Active-set iteration cap of one QP (where the active set solves: `qp = "active-set"`,
        /// or `auto` in `sqp` mode): a QP that reaches it is solved again by the interior point,
        /// which bounds the step where the working set changes most (a reference's onset).
        pub active_set_max_iterations: i64,
        /// In `rti` mode, the interior-point QP's tolerance on the mean complementarity: the QP
        /// solution's distance from optimality (its rows hold to 100 times `rti_qp_tol_residual`
        /// either way). `sqp` mode solves its QPs to 1e-10: inexact steps stall its convergence.
        pub rti_qp_tol_mu: f64,
        /// In `rti` mode, the interior-point QP's tolerance on its residuals (stationarity
        /// relative to the gradient; the dynamics; the rows, normalised by their bounds), each
        /// accepted at 100 times it: the QP's plan keeps its rows to that. `sqp` mode solves
        /// its QPs to 1e-9: its steps must be exact to converge.
        pub rti_qp_tol_residual: f64,
        /// In `rti` mode, a step's first QP starts the interior point from the shifted
        /// solution's multipliers at the sides on their bounds (each with the slack that keeps
        /// the cold start's complementarity), the other sides from the cold start: fewer
        /// iterations where the active sides' multipliers are far from the cold start's 1
        /// (docs/decisions.md D80). Off: every side from the cold start.
        pub rti_qp_duals_on_bounds: bool,
        /// In `rti` mode, the most QPs of one step: a further SQP iteration is taken while the
        /// next state leaves a circle by more than `rti_circle_tol_m` (1: plain real-time
        /// iteration).
        pub rti_max_iterations: i64,
        /// In `rti` mode, the largest excess of the next state over a circle that ends the step, m.
        pub rti_circle_tol_m: f64,
        /// The inner QP solver: `auto` (the active set from a shifted solution, in `rti` mode
        /// only while its working set holds at most `rti_active_set_rows` rows, by default
        /// never; the interior point otherwise), `ipm` (interior point) or `active-set` (dual
        /// active set).
        pub qp: QpSolverKind,
        /// Experimental, off by default (0: `rti` runs the interior point on every step, which
        /// since its central cold start is the faster; docs/decisions.md D52). With `qp =
        /// "auto"` in `rti` mode, the most rows the active set may start a step from (the last
        /// step's active rows, shifted): a step with more goes to the interior point, whose
        /// cost does not grow with the active rows.
        pub rti_active_set_rows: i64,
        /// Experimental, read only where `rti_active_set_rows` is above 0: the active set's
        /// iterations over all the QPs of such a step (then the interior point solves the
        /// step's QPs), which bounds the step where the working set changes most.
        pub rti_active_set_max_iterations: i64,
        /// With `qp = "auto"` in `sqp` mode from a guess other than the shifted solution
        /// (`cold`, a held input, the table's), the QPs of a solve the interior point solves
        /// before the active set takes over, from the rows the interior point found active (0:
        /// the interior point solves them all).
        pub sqp_ipm_qps: i64,
        /// Hold the hexapod's leg lengths (`[hexapod]`) as soft rows of every predicted state,
        /// linearised at each SQP iterate (and in the supervisor's rule).
        pub leg_limits: bool,
        /// With `leg_limits`, how far inside each end of its stroke the NMPC keeps a leg (room
        /// for the servos' overshoot and delay), m.
        pub leg_margin_m: f64,
    }
}

/// The NMPC's inner QP solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum QpSolverKind {
    /// Chosen per solve: the active set from a shifted solution (its working set carries
    /// over; in `rti` mode only while that working set holds at most `rti_active_set_rows`
    /// rows, by default none), the interior point otherwise and from any other guess, in `sqp`
    /// mode for the solve's first `sqp_ipm_qps` QPs, then the active set from the rows it found
    /// active (the rules: `qp::dispatch`).
    Auto,
    /// The Riccati interior-point method.
    Ipm,
    /// The dual active-set method, warm-started with a working set.
    ActiveSet,
}

impl QpSolverKind {
    /// The name used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Ipm => "ipm",
            Self::ActiveSet => "active-set",
        }
    }
}

/// The implicit MPC's solver mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Mode {
    /// Real-time iteration: one QP per control step.
    Rti,
    /// Sequential quadratic programming to convergence.
    Sqp,
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Mode {
    /// The name used in files, on the command line and in summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Rti => "rti",
            Self::Sqp => "sqp",
        }
    }
}

impl Default for NmpcConfig {
    fn default() -> Self {
        Self {
            horizon: 50,
            reference: ReferenceMode::Hold,
            mode: Mode::Rti,
            max_iterations: 200,
            tol: 1e-6,
            soft_l1: 1e3,
            soft_l2: 1.0,
            time_budget_ms: 0.0,
            qp_max_iterations: 60,
            active_set_max_iterations: 1000,
            rti_qp_tol_mu: 1e-3,
            rti_qp_tol_residual: 1e-6,
            rti_qp_duals_on_bounds: false,
            rti_max_iterations: 4,
            rti_circle_tol_m: 5e-4,
            qp: QpSolverKind::Auto,
            rti_active_set_rows: 0,
            rti_active_set_max_iterations: 80,
            sqp_ipm_qps: 2,
            leg_limits: false,
            leg_margin_m: 0.02,
        }
    }
}

/// The longest NMPC horizon a configuration may ask for, steps (10 s at the default step; the
/// solver's memory grows linearly with it).
pub const MAX_HORIZON: i64 = 1000;

/// The largest time budget of one solve, ms (an hour: a budget is meant for a step of
/// milliseconds; beyond this a duration of it no longer fits a clock's arithmetic).
pub const MAX_TIME_BUDGET_MS: f64 = 3.6e6;

impl NmpcConfig {
    /// The horizon as a count (validated positive).
    pub fn horizon(&self) -> usize {
        self.horizon.max(1) as usize
    }

    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        if self.horizon <= 0 {
            return Err(Invalid::new(
                "nmpc.horizon",
                self.horizon,
                "must be a positive number of steps",
            ));
        }
        if self.horizon > MAX_HORIZON {
            return Err(Invalid::new(
                "nmpc.horizon",
                self.horizon,
                &format!("must be at most {MAX_HORIZON} steps"),
            ));
        }
        if self.max_iterations <= 0 {
            return Err(Invalid::new(
                "nmpc.max_iterations",
                self.max_iterations,
                "must be a positive number",
            ));
        }
        if self.qp_max_iterations <= 0 {
            return Err(Invalid::new(
                "nmpc.qp_max_iterations",
                self.qp_max_iterations,
                "must be a positive number",
            ));
        }
        if self.active_set_max_iterations <= 0 {
            return Err(Invalid::new(
                "nmpc.active_set_max_iterations",
                self.active_set_max_iterations,
                "must be a positive number",
            ));
        }
        check_key!(in_range, "nmpc": self.leg_margin_m, 0.0, 0.1, "m")?;
        if !(1..=50).contains(&self.rti_max_iterations) {
            return Err(Invalid::new(
                "nmpc.rti_max_iterations",
                self.rti_max_iterations,
                "must be between 1 and 50",
            ));
        }
        if self.rti_active_set_max_iterations <= 0 {
            return Err(Invalid::new(
                "nmpc.rti_active_set_max_iterations",
                self.rti_active_set_max_iterations,
                "must be a positive number",
            ));
        }
        if self.sqp_ipm_qps < 0 {
            return Err(Invalid::new(
                "nmpc.sqp_ipm_qps",
                self.sqp_ipm_qps,
                "must be 0 or more",
            ));
        }
        if self.rti_active_set_rows < 0 {
            return Err(Invalid::new(
                "nmpc.rti_active_set_rows",
                self.rti_active_set_rows,
                "must not be negative",
            ));
        }
        check_key!(
            in_range,
            "nmpc": self.time_budget_ms,
            0.0,
            MAX_TIME_BUDGET_MS,
            "ms"
        )?;
        check_values(&SolverValues::of(self)).map_err(|(name, value, reason)| {
            Invalid::new(
                &format!("nmpc.{name}"),
                mca_model::config::num(value),
                reason,
            )
        })
    }
}

/// The `[nmpc]` values the file and the solver's settings share, by the file's names: one
/// check for both ([`NmpcConfig::validate`] and `NmpcSettings::validate`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct SolverValues {
    pub tol: f64,
    pub soft_l1: f64,
    pub soft_l2: f64,
    pub rti_qp_tol_mu: f64,
    pub rti_qp_tol_residual: f64,
    pub rti_circle_tol_m: f64,
}

impl SolverValues {
    fn of(n: &NmpcConfig) -> Self {
        Self {
            tol: n.tol,
            soft_l1: n.soft_l1,
            soft_l2: n.soft_l2,
            rti_qp_tol_mu: n.rti_qp_tol_mu,
            rti_qp_tol_residual: n.rti_qp_tol_residual,
            rti_circle_tol_m: n.rti_circle_tol_m,
        }
    }
}

/// The check of [`SolverValues`]: the first refusal as (the file's key in `[nmpc]`, its value,
/// why).
pub(crate) fn check_values(v: &SolverValues) -> Result<(), (&'static str, f64, &'static str)> {
    let positive = [
        ("tol", v.tol),
        ("soft_l1", v.soft_l1),
        ("rti_qp_tol_mu", v.rti_qp_tol_mu),
        ("rti_qp_tol_residual", v.rti_qp_tol_residual),
    ];
    for (name, x) in positive {
        if !(x > 0.0 && x.is_finite()) {
            return Err((name, x, "must be positive"));
        }
    }
    for (name, x) in [
        ("soft_l2", v.soft_l2),
        ("rti_circle_tol_m", v.rti_circle_tol_m),
    ] {
        if !(x >= 0.0 && x.is_finite()) {
            return Err((name, x, "must not be negative"));
        }
    }
    Ok(())
}
