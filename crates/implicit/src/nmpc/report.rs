//! What one solve did: how it ended, its iterations, cost, KKT residuals and time.

use std::time::Duration;

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveStatus {
    /// `sqp`: the KKT residuals are below the tolerance; `rti`: the one QP was solved.
    Converged,
    /// The SQP (or, in `rti`, the QP) hit its iteration cap; the last iterate is used.
    MaxIterations,
    /// The time budget ran out; the best iterate so far is used.
    Deadline,
    /// `sqp`: no point along the QP's step (nor its second-order correction) decreased the
    /// merit function, and the KKT residuals are above the tolerance; the iterate is used. (A
    /// step whose predicted decrease and rise are within the merit's rounding is taken instead,
    /// at most twice a solve: docs/decisions.md D55.)
    Stalled,
    /// The QP was found infeasible; the solution was left as the guess.
    Infeasible,
    /// A non-finite state, reference or number; the solution was left as it was.
    NonFinite,
}

/// The KKT residuals of the section docs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KktResiduals {
    /// Scaled stationarity.
    pub stationarity: f64,
    /// Primal feasibility.
    pub feasibility: f64,
    /// Scaled complementarity.
    pub complementarity: f64,
}

impl KktResiduals {
    /// The residuals of a solve that did not test them (`rti`): NaN, which no tolerance meets.
    pub fn not_tested() -> Self {
        Self {
            stationarity: f64::NAN,
            feasibility: f64::NAN,
            complementarity: f64::NAN,
        }
    }

    /// The largest of the three (NaN where they were not tested).
    pub fn max(&self) -> f64 {
        if self.stationarity.is_nan() || self.feasibility.is_nan() || self.complementarity.is_nan()
        {
            return f64::NAN;
        }
        self.stationarity
            .max(self.feasibility)
            .max(self.complementarity)
    }
}

/// A solve's time by phase: what a step's time is made of.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    /// Linearising the problem at the iterates (the dynamics, the outputs, the rows) into QPs.
    pub linearise: Duration,
    /// Solving the QPs.
    pub qp: Duration,
    /// The line search (`sqp`) or the trial point (`rti`): the merit and the step's update.
    pub line_search: Duration,
}

/// What one solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// Outcome.
    pub status: SolveStatus,
    /// SQP iterations (QPs solved).
    pub iterations: u32,
    /// Interior-point iterations of all QPs.
    pub qp_iterations: u32,
    /// Second-order corrections accepted by the line search (`sqp`).
    pub corrections: u32,
    /// Objective (with the soft-constraint penalties) at the solution, in `sqp` mode. In `rti`
    /// mode NaN: nothing in a step reads it, and its evaluation over the horizon is a cost an
    /// rti step need not pay ([`crate::NmpcSolver::penalised_objective`] computes it; docs/decisions.md
    /// D37).
    pub cost: f64,
    /// KKT residuals of the last test, at the returned solution, in `sqp` mode. In `rti` mode
    /// the iterate is not tested (one QP is the step whatever its residuals): NaN
    /// ([`KktResiduals::not_tested`]).
    pub kkt: KktResiduals,
    /// Wall-clock time of the solve.
    pub solve_time: Duration,
    /// The solve's time by phase, where [`crate::NmpcSettings::time_phases`] asks for it
    /// (zero otherwise).
    pub phases: PhaseTimes,
    /// How far the final clamp moved an input onto its box, in the input's unit (the QP meets
    /// the bounds to its tolerance, so this is at most that tolerance times the bound; a larger
    /// move is a defect of the QP's step). NaN where a solve ended before its first QP.
    pub clamped: f64,
}
