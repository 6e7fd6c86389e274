//! The SQP solver of the NMPC: Gauss-Newton Hessian, constraints linearised at each iterate,
//! Riccati interior-point QPs, and a backtracking line search on an exact-penalty merit function.
//!
//! The problem it solves is the OCP of [`crate::nmpc::problem`] with its state constraints softened:
//! `minimise f(w) + sum_i psi(max(g_i(w), 0))`, `psi(v) = rho1 v + rho2/2 v^2`, under the
//! dynamics and the hard input bounds. With `rho1` above the largest multiplier of the hard
//! problem, its solutions equal the hard problem's wherever that is feasible (exact penalty).
//!
//! KKT residuals (the convergence test of `sqp` mode), at an iterate `w` with the multipliers
//! `(lambda, pi)` of the last QP:
//! - stationarity: `|grad f + sum lambda_i grad g_i + (dynamics)' pi|_inf / (1 + |grad f|_inf)`;
//! - primal feasibility: the largest dynamics defect and hard-row violation (normalised rows);
//! - complementarity: `max |lambda_i g_i|` over rows with `g_i <= tol`, and for a soft row with
//!   `g_i > tol` the distance `|lambda_i - w_i (rho1 + rho2 g_i)|`, divided by `1 + w_i rho1`
//!   (`w_i` its constraint's penalty weight, 1 for all of the NMPC's; a soft row violated by less
//!   than `tol`, normalised, counts as on its bound: the penalty's kink, where the test is the
//!   slack form's `g_i (w_i (rho1 + rho2 g_i) - lambda_i)`, and one violated by at most the
//!   active set's primal tolerance as a satisfied row, `|lambda_i g_i|`).
//!
//! The `g_i` are the sides of the QP's constraints (each finite end of a bound or a row).
//!
//! All three below `tol` (default 1e-6) is `Converged`.

use std::time::{Duration, Instant};

use mca_model::{Input, Output, State, NU4, NX4};
use nalgebra::{SMatrix, SVector};

use crate::config::Mode;
use crate::error::SetupError;
use crate::nmpc::merit::{platform_input, platform_state, stage_point, At, Merit, MeritTerms};
use crate::nmpc::problem::NmpcProblem;
use crate::nmpc::report::{KktResiduals, PhaseTimes, SolveReport, SolveStatus};
use crate::nmpc::settings::NmpcSettings;
use crate::qp::active::WarmSet;
use crate::qp::dispatch::{QpCall, QpDispatch, QpStart};
use crate::qp::riccati::{self, Transitions};
use crate::qp::{stage_stationarity, OcpQp, QpSolution, QpStatus, MAX_ROWS, MAX_SIDES};

/// A planned state.
type X<const NX: usize> = SVector<f64, NX>;
/// A planned input.
type U<const NU: usize> = SVector<f64, NU>;

/// The solver of the 6-DoF problem: 18 states, 6 inputs ([`NmpcSolver`] is the 4-DoF one).
pub type NmpcSolver6 = NmpcSolver<{ mca_model::NX }, { mca_model::NU }, 24>;

/// A solver of either degrees of freedom, by mutable reference (for what needs the solver
/// itself, such as the check against Clarabel).
#[derive(Debug)]
pub enum AnySolverMut<'a> {
    /// The 4-DoF solver.
    Four(&'a mut NmpcSolver),
    /// The 6-DoF solver.
    Six(&'a mut NmpcSolver6),
}

impl AnySolverMut<'_> {
    /// The solver's settings.
    pub fn settings(&self) -> &NmpcSettings {
        match self {
            Self::Four(s) => s.settings(),
            Self::Six(s) => s.settings(),
        }
    }

    /// Changes the solver's settings (validated).
    pub fn set_settings(&mut self, settings: NmpcSettings) -> Result<(), SetupError> {
        match self {
            Self::Four(s) => s.set_settings(settings),
            Self::Six(s) => s.set_settings(settings),
        }
    }
}

/// The solvers of the degrees of freedom there are, each as [`AnySolverMut`].
pub trait AsAnySolver {
    /// This solver, by its dimensions.
    fn as_any_solver(&mut self) -> AnySolverMut<'_>;
}

impl AsAnySolver for NmpcSolver {
    fn as_any_solver(&mut self) -> AnySolverMut<'_> {
        AnySolverMut::Four(self)
    }
}

impl AsAnySolver for NmpcSolver6 {
    fn as_any_solver(&mut self) -> AnySolverMut<'_> {
        AnySolverMut::Six(self)
    }
}

/// The guess a solve starts from ([`NmpcSolver::warm_start`]).
#[derive(Clone, Copy)]
pub enum Guess<'a> {
    /// All inputs zero, states rolled out; no working set.
    Cold,
    /// One input held over the horizon, states rolled out.
    Hold(Input),
    /// Input `k` of the horizon from a function of `k`, states rolled out.
    Inputs(&'a dyn Fn(usize) -> Input),
    /// The last solution shifted by one step (primal, dual and working set), the last stage
    /// repeated.
    Shift,
}

impl std::fmt::Debug for Guess<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Cold => f.write_str("Cold"),
            Self::Hold(u) => f.debug_tuple("Hold").field(u).finish(),
            Self::Inputs(_) => f.write_str("Inputs(..)"),
            Self::Shift => f.write_str("Shift"),
        }
    }
}

/// The NMPC solver: problem, settings, and all memory, allocated in [`NmpcSolver::new`].
///
/// Its dimensions are those of the states and inputs the problem plans (`NX`, `NU`,
/// `NZ = NX + NU`): 12 and 4 for the paper's 4-DoF problem (the defaults), 18 and 6 for 6-DoF
/// ([`NmpcSolver6`]); fixed-size blocks, so each is compiled for. Its interface speaks the
/// platform's full state and input ([`State`], [`Input`]); the plan's own are
/// [`Self::states`] and [`Self::inputs`].
#[derive(Clone, Debug)]
pub struct NmpcSolver<const NX: usize = NX4, const NU: usize = NU4, const NZ: usize = { NX4 + NU4 }>
{
    problem: NmpcProblem,
    settings: NmpcSettings,
    qp: OcpQp<NX, NU, NZ>,
    /// Both QP solvers and the choice between them.
    dispatch: QpDispatch<NX, NU, NZ>,
    /// The model's transition matrices over the planned states.
    a: SMatrix<f64, NX, NX>,
    b: SMatrix<f64, NX, NU>,
    /// The model's transition matrices by their nonzeros (for the KKT test).
    tr: Transitions<NX, NU>,
    /// The constraints the last QP left out ([`crate::nmpc::reach`]).
    left_out: usize,
    /// Current iterate / solution.
    x: Vec<X<NX>>,
    u: Vec<U<NU>>,
    lam: Vec<[f64; MAX_SIDES]>,
    pi: Vec<X<NX>>,
    duals_valid: bool,
    refs: Vec<Output>,
    /// The step of the last QP accepted as the search direction, with its multipliers (copied
    /// from the solver that solved it, so that a second-order correction's QP can be tried and
    /// dropped).
    step: Step<NX, NZ>,
    /// The step a second-order correction's QP replaced, kept to fall back to.
    kept: Step<NX, NZ>,
    /// The rows' upper ends before a second-order correction moved them.
    saved_upper: Vec<[f64; MAX_ROWS]>,
    // trial point of the line search
    xt: Vec<X<NX>>,
    ut: Vec<U<NU>>,
    /// The merit function's weights and cached terms.
    merit: Merit,
}

/// A QP's step and its multipliers.
#[derive(Clone, Debug)]
struct Step<const NX: usize, const NZ: usize> {
    z: Vec<SVector<f64, NZ>>,
    lam: Vec<[f64; MAX_SIDES]>,
    pi: Vec<X<NX>>,
}

impl<const NX: usize, const NZ: usize> Step<NX, NZ> {
    fn new(n: usize) -> Self {
        Self {
            z: vec![SVector::zeros(); n + 1],
            lam: vec![[0.0; MAX_SIDES]; n + 1],
            pi: vec![X::zeros(); n + 1],
        }
    }

    fn copy_from(&mut self, sol: &QpSolution<NX, NZ>) {
        self.z.copy_from_slice(&sol.z);
        self.lam.copy_from_slice(&sol.lambda);
        self.pi.copy_from_slice(&sol.pi);
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize> NmpcSolver<NX, NU, NZ> {
    /// Allocates the solver for `problem`; fails where the problem's degrees of freedom plan
    /// other dimensions than the solver's.
    pub fn new(problem: NmpcProblem, settings: NmpcSettings) -> Result<Self, SetupError> {
        settings.validate()?;
        let dof = problem.dof();
        if dof.nx() != NX || dof.nu() != NU || NX + NU != NZ {
            return Err(SetupError::Dimensions {
                dof: dof.number(),
                want: dof.nx(),
                got: NX,
            });
        }
        // at least 1: the problem refuses an empty horizon
        let n = problem.horizon();
        let (a, b) = problem.matrices::<NX, NU>();
        let mut qp =
            OcpQp::<NX, NU, NZ>::new(n, a, b).map_err(|e| SetupError::Qp(e.to_string()))?;
        qp.rho_l1 = settings.soft_l1;
        qp.rho_l2 = settings.soft_l2;
        let dispatch = QpDispatch::new(n, &a, &b, settings.dispatch_settings())
            .map_err(|e| SetupError::Qp(e.to_string()))?;
        Ok(Self {
            qp,
            dispatch,
            tr: Transitions::new(&a, &b),
            a,
            b,
            left_out: 0,
            x: vec![X::zeros(); n + 1],
            u: vec![U::zeros(); n],
            lam: vec![[0.0; MAX_SIDES]; n + 1],
            pi: vec![X::zeros(); n + 1],
            duals_valid: false,
            refs: vec![Output::zeros(); n + 1],
            step: Step::new(n),
            kept: Step::new(n),
            saved_upper: vec![[0.0; MAX_ROWS]; n + 1],
            merit: Merit {
                nu_soft: vec![[0.0; MAX_SIDES]; n + 1],
                rounding_steps: 0,
                terms: [MeritTerms::new(n), MeritTerms::new(n)],
                terms_valid: [false; 2],
            },
            xt: vec![X::zeros(); n + 1],
            ut: vec![U::zeros(); n],
            problem,
            settings,
        })
    }

    /// The problem.
    pub fn problem(&self) -> &NmpcProblem {
        &self.problem
    }

    /// The settings.
    pub fn settings(&self) -> &NmpcSettings {
        &self.settings
    }

    /// Changes the settings (validated).
    pub fn set_settings(&mut self, s: NmpcSettings) -> Result<(), SetupError> {
        s.validate()?;
        self.settings = s;
        self.qp.rho_l1 = s.soft_l1;
        self.qp.rho_l2 = s.soft_l2;
        self.dispatch.set_settings(s.dispatch_settings());
        Ok(())
    }

    /// How many QPs the active-set solver could not solve (its hard version infeasible, its cap
    /// or a numerical failure) and the IPM solved instead, since set-up.
    pub fn qp_fallbacks(&self) -> u64 {
        self.dispatch.fallbacks()
    }

    /// How many QPs the interior point and the active set each solved (their solution taken
    /// as the step), since set-up.
    pub fn qp_solves(&self) -> (u64, u64) {
        self.dispatch.solves()
    }

    /// How many constraints the last QP left out, as no input within the box could reach them
    /// ([`NmpcSettings::leave_out_unreachable`]).
    pub fn left_out(&self) -> usize {
        self.left_out
    }

    /// Horizon `N`.
    pub fn horizon(&self) -> usize {
        self.problem.horizon()
    }

    /// The QP of the last SQP iteration (its linearisation), e.g. for benchmarks.
    pub fn last_qp(&self) -> &OcpQp<NX, NU, NZ> {
        &self.qp
    }

    /// Rebuilds the QP at the current point (the last solution) with its multipliers and returns
    /// it: the OCP's local model there, whose zero step is its solution exactly where the point
    /// is a KKT point (for checks: [`crate::oracle`]). The next solve builds its own.
    pub fn qp_at_solution(&mut self) -> &OcpQp<NX, NU, NZ> {
        self.build_qp();
        &self.qp
    }

    /// The objective with the soft sides' penalties at the current point (the last solution's
    /// [`SolveReport::cost`]).
    pub fn penalised_objective(&self) -> f64 {
        self.merit(false, 0.0, true)
    }

    /// The solution (or guess): states `x_0..x_N`, as planned.
    pub fn states(&self) -> &[X<NX>] {
        &self.x
    }

    /// The solution (or guess): inputs `u_0..u_{N-1}`, as planned.
    pub fn inputs(&self) -> &[U<NU>] {
        &self.u
    }

    /// State `k` of the solution as a platform state (the states not planned 0).
    pub fn state(&self, k: usize) -> State {
        platform_state(&self.x[k])
    }

    /// Input `k` of the solution as a platform command (the inputs not planned 0).
    pub fn input(&self, k: usize) -> Input {
        platform_input(&self.u[k])
    }

    /// Sets a full primal guess.
    pub fn set_guess(&mut self, x: &[X<NX>], u: &[U<NU>]) -> Result<(), SetupError> {
        let n = self.horizon();
        if x.len() != n + 1 {
            return Err(SetupError::GuessLength {
                what: "states",
                got: x.len(),
                want: n + 1,
            });
        }
        if u.len() != n {
            return Err(SetupError::GuessLength {
                what: "inputs",
                got: u.len(),
                want: n,
            });
        }
        self.x.copy_from_slice(x);
        self.u.copy_from_slice(u);
        self.duals_valid = false;
        Ok(())
    }

    /// Sets the duals of the guess: per stage the row multipliers (in the order of
    /// [`NmpcProblem::linearise_rows`]) and the transition multipliers.
    pub fn set_duals(&mut self, lam: &[[f64; MAX_SIDES]], pi: &[X<NX>]) -> Result<(), SetupError> {
        let n = self.horizon();
        if lam.len() != n + 1 || pi.len() != n + 1 {
            return Err(SetupError::GuessLength {
                what: "dual stages",
                got: lam.len().min(pi.len()),
                want: n + 1,
            });
        }
        self.lam.copy_from_slice(lam);
        self.pi.copy_from_slice(pi);
        self.duals_valid = true;
        Ok(())
    }

    /// The row multipliers of the solution.
    pub fn row_multipliers(&self) -> &[[f64; MAX_SIDES]] {
        &self.lam
    }

    /// The transition multipliers of the solution.
    pub fn transition_multipliers(&self) -> &[X<NX>] {
        &self.pi
    }

    /// Shifts the solution by one step (primal and dual), repeating the last stage: the usual
    /// NMPC warm start.
    pub fn shift(&mut self) {
        let n = self.horizon();
        self.x.copy_within(1..=n, 0);
        self.u.copy_within(1..n, 0);
        self.lam.copy_within(1..=n, 0);
        self.pi.copy_within(1..=n, 0);
        if n >= 2 {
            self.u[n - 1] = self.u[n - 2];
        }
        // stage 0 has only input rows, the later stages have input rows first: stage 1's
        // input-row multipliers moved to stage 0 stay meaningful; the rest is ignored there.
    }

    /// Sets the guess of the next solve from `x0` and the working set the active-set QP solver
    /// starts from, derived together: a shifted solution keeps its working set shifted, a cold
    /// start has none, and a guess of inputs (states rolled out from `x0`) starts from the rows
    /// that guess makes active (for an explicit law's guess: its saturated inputs and the
    /// states its rollout puts on their limits).
    pub fn warm_start(&mut self, x0: &State, guess: Guess) {
        match guess {
            Guess::Shift => {
                self.shift();
                self.dispatch.set_first_warm(WarmSet::Shift);
                return;
            }
            Guess::Cold => {
                self.u.iter_mut().for_each(|u| u.fill(0.0));
                self.dispatch.set_first_warm(WarmSet::Empty);
            }
            Guess::Hold(u0) => {
                let u0 = u0.fixed_rows::<NU>(0).into_owned();
                self.u.iter_mut().for_each(|u| *u = u0);
                self.dispatch.set_first_warm(WarmSet::FromData);
            }
            Guess::Inputs(f) => {
                for (k, u) in self.u.iter_mut().enumerate() {
                    *u = f(k).fixed_rows::<NU>(0).into_owned();
                }
                self.dispatch.set_first_warm(WarmSet::FromData);
            }
        }
        self.duals_valid = false;
        self.rollout(x0);
    }

    /// Replaces the states of the guess by the rollout of the model from `x0` (its planned
    /// states) under its inputs.
    pub fn rollout(&mut self, x0: &State) {
        self.x[0] = x0.fixed_rows::<NX>(0).into_owned();
        for k in 0..self.horizon() {
            self.x[k + 1] = self.a * self.x[k] + self.b * self.u[k];
        }
    }

    crate::qp::cpu::dispatch! {
        /// Builds the QP at the current iterate; returns the largest `|grad f|` (in the copy
        /// the CPU runs, [`crate::qp::cpu`]).
        fn build_qp / build_qp_wide / build_qp_body (&mut self) -> f64
    }

    #[inline(always)]
    fn build_qp_body(&mut self) -> f64 {
        self.dispatch.matrices_changed();
        let n = self.horizon();
        let p = &self.problem;
        let mut gmax: f64 = 0.0;
        for k in 0..=n {
            let z = stage_point::<NX, NU, NZ>(&self.x, &self.u, k);
            let st = &mut self.qp.stages[k];
            p.cost_derivatives(&z, &self.refs[k], k == n, &mut st.h, &mut st.g);
            if k == 0 {
                st.g.fixed_rows_mut::<NX>(0).fill(0.0);
            }
            for (i, v) in st.g.iter().enumerate() {
                if k > 0 || i >= NX {
                    gmax = gmax.max(v.abs());
                }
            }
            p.linearise_rows(k, &z, st);
            if self.duals_valid {
                p.add_circle_curvature(k, &self.lam[k], &mut st.h);
            }
            if k < n {
                st.b = riccati::defect(&self.a, &self.b, &self.x[k], &self.u[k], &self.x[k + 1]);
            }
        }
        self.left_out = if self.settings.leave_out_unreachable {
            p.reach()
                .screen(&platform_state(&self.x[0]), &mut self.qp.stages)
        } else {
            0
        };
        self.qp.x0.fill(0.0);
        gmax
    }

    crate::qp::cpu::dispatch! {
        /// KKT residuals at the current iterate with the stored multipliers (QP built there): the
        /// OCP's stationarity is the QP's at a zero step.
        fn kkt / kkt_wide / kkt_body (&self, gmax: f64) -> KktResiduals
    }

    #[inline(always)]
    fn kkt_body(&self, gmax: f64) -> KktResiduals {
        let n = self.horizon();
        let (rho1, rho2) = (self.settings.soft_l1, self.settings.soft_l2);
        let zero = X::<NX>::zeros();
        let mut r = KktResiduals::default();
        for k in 0..=n {
            let st = &self.qp.stages[k];
            for (i, d) in st.sides() {
                // the side's value at the iterate (the QP's step is zero there)
                let gi = -d.ub;
                let li = self.lam[k][i];
                // A soft side violated by more than the tolerance: its multiplier is the
                // penalty's slope. Violated by less: near the penalty's kink, where any
                // multiplier in [0, rho1] is stationary at the bound itself, so the test is the
                // slack form's complementarity, the violation (the slack) times the slack's
                // multiplier `r1 + r2 g - lambda`: a point 1e-8 outside a disc with a small
                // multiplier, whose violation the penalty prices at 1000 per unit, is not a
                // solution (it cost 3e-6 of the objective in a test). A violation the QPs
                // cannot see (at most the active set's primal tolerance, 1e-9: its QP's step
                // is zero there) counts as on the bound: at a KKT tolerance of 1e-8 a disc
                // violated by 1.4e-11 (its complementarity 1.4e-8) held a solve at the
                // 200-iteration cap (docs/decisions.md D53); at the default 1e-6 nothing
                // changes, since `g (r1 - lambda)` is below 1e-6 there anyway.
                let c = if d.soft && gi > self.settings.tol {
                    let (r1, r2) = (d.weight * rho1, d.weight * rho2);
                    (li - (r1 + r2 * gi)).abs() / (1.0 + r1)
                } else if d.soft && gi > self.settings.active.tol_primal {
                    let (r1, r2) = (d.weight * rho1, d.weight * rho2);
                    (gi * (r1 + r2 * gi - li)).abs()
                } else {
                    (li * gi).abs()
                };
                r.complementarity = r.complementarity.max(c);
                if !d.soft {
                    r.feasibility = r.feasibility.max(gi.max(0.0));
                }
            }
            if k < n {
                r.feasibility = r.feasibility.max(st.b.amax());
            }
            let pi_next = self.pi.get(k + 1).unwrap_or(&zero);
            // at a zero step (the iterate itself)
            let s = stage_stationarity(
                &self.qp,
                &self.tr,
                k,
                None,
                &self.lam[k],
                &self.pi[k],
                pi_next,
            );
            r.stationarity = r.stationarity.max(s.amax());
        }
        r.stationarity /= 1.0 + gmax;
        r
    }

    /// The point the merit is taken at: the iterate, or the trial point.
    fn merit_at(&self, trial: bool) -> At<'_, NX, NU> {
        let (x, u) = if trial {
            (&self.xt, &self.ut)
        } else {
            (&self.x, &self.u)
        };
        At {
            problem: &self.problem,
            a: &self.a,
            b: &self.b,
            refs: &self.refs,
            x,
            u,
        }
    }

    /// The soft sides' penalties `(rho1, rho2)`.
    fn rho(&self) -> (f64, f64) {
        (self.settings.soft_l1, self.settings.soft_l2)
    }

    /// [`Merit::value`] at the iterate or the trial point.
    fn merit(&self, trial: bool, nu_dyn: f64, objective: bool) -> f64 {
        self.merit
            .value::<NX, NU, NZ>(&self.merit_at(trial), self.rho(), nu_dyn, objective)
    }

    crate::qp::cpu::dispatch! {
        /// [`Merit::cached`] at the iterate or the trial point. Allocates nothing.
        fn merit_cached / merit_cached_wide / merit_cached_body (&mut self, trial: bool, nu_dyn: f64) -> f64
    }

    #[inline(always)]
    fn merit_cached_body(&mut self, trial: bool, nu_dyn: f64) -> f64 {
        let rho = self.rho();
        let (x, u) = if trial {
            (&self.xt, &self.ut)
        } else {
            (&self.x, &self.u)
        };
        let at = At {
            problem: &self.problem,
            a: &self.a,
            b: &self.b,
            refs: &self.refs,
            x,
            u,
        };
        self.merit
            .cached::<NX, NU, NZ>(usize::from(trial), &at, rho, nu_dyn)
    }

    /// [`Merit::sum_terms`] under the current weights.
    fn sum_terms(&self, w: usize, nu_dyn: f64, objective: bool) -> f64 {
        self.merit.sum_terms(w, self.rho(), nu_dyn, objective)
    }

    crate::qp::cpu::dispatch! {
        /// [`Merit::predicted_decrease`] along the step.
        fn predicted_decrease / predicted_decrease_wide / predicted_decrease_body (&self, nu_dyn: f64) -> f64
    }

    #[inline(always)]
    fn predicted_decrease_body(&self, nu_dyn: f64) -> f64 {
        self.merit
            .predicted_decrease(&self.qp, &self.step.z, self.rho(), nu_dyn)
    }

    /// [`Merit::raise_soft_weights`] to the step's multipliers.
    fn raise_soft_weights(&mut self) {
        self.merit.raise_soft_weights(&self.step.lam);
    }

    /// Solves the OCP for the measured state `x0` and the reference window (`window[0]` is now),
    /// from the current guess. Allocates nothing.
    pub fn solve(&mut self, x0: &State, window: &[Output]) -> SolveReport {
        let start = Instant::now();
        let deadline = self.settings.time_budget.map(|b| start + b);
        self.merit.rounding_steps = 0;
        let mut report = SolveReport {
            status: SolveStatus::NonFinite,
            iterations: 0,
            qp_iterations: 0,
            corrections: 0,
            cost: f64::NAN,
            kkt: KktResiduals::not_tested(),
            solve_time: Duration::ZERO,
            clamped: f64::NAN,
            phases: PhaseTimes::default(),
        };
        if window.is_empty()
            || !x0.iter().all(|v| v.is_finite())
            || !window.iter().all(|r| r.iter().all(|v| v.is_finite()))
        {
            report.solve_time = start.elapsed();
            return report;
        }
        let n = self.horizon();
        for k in 0..=n {
            self.refs[k] = self.problem.stage_reference(window, k);
        }
        // a non-finite guess is replaced by a cold start
        let finite = self.x.iter().all(|x| x.iter().all(|v| v.is_finite()))
            && self.u.iter().all(|u| u.iter().all(|v| v.is_finite()));
        if !finite {
            self.u.iter_mut().for_each(|u| u.fill(0.0));
            self.rollout(x0);
            self.duals_valid = false;
        }
        self.x[0] = x0.fixed_rows::<NX>(0).into_owned();
        // keep the input guess within its bounds
        let lim = self.problem.limits().u;
        for u in &mut self.u {
            for j in 0..NU {
                u[j] = lim[j].clamp(u[j]);
            }
        }

        self.dispatch.begin_solve();
        let max_it = match self.settings.mode {
            Mode::Rti => self.settings.rti_max_iterations,
            Mode::Sqp => self.settings.max_iterations,
        };
        report.status = SolveStatus::MaxIterations;
        // the merit's weights of the dynamics defects and of the soft sides: nondecreasing over
        // the solve, so that successive line searches measure progress with one function
        let mut nu_dyn = 0.0f64;
        for nu in &mut self.merit.nu_soft {
            nu.fill(0.0);
        }
        // the iterate and the references are new: no merit terms carry over
        self.merit.terms_valid = [false; 2];
        let timed = self.settings.time_phases;
        let tick = || timed.then(Instant::now);
        let lap = |from: Option<Instant>, into: &mut Duration| {
            if let Some(t) = from {
                *into += t.elapsed();
            }
        };
        loop {
            let t = tick();
            let gmax = self.build_qp();
            lap(t, &mut report.phases.linearise);
            // rti tests only the iterate of a further QP (the interior point's warm start of
            // that QP reads it, D31); its first QP is the step whatever the guess's residuals
            let tested = self.settings.mode == Mode::Sqp || report.iterations > 0;
            if self.duals_valid && tested {
                report.kkt = self.kkt(gmax);
                if self.settings.mode == Mode::Sqp && report.kkt.max() <= self.settings.tol {
                    report.status = SolveStatus::Converged;
                    break;
                }
            }
            if report.iterations >= max_it {
                break;
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                report.status = SolveStatus::Deadline;
                break;
            }
            let start = if report.iterations == 0 {
                QpStart::First
            } else {
                QpStart::Next
            };
            let t = tick();
            let status = self.solve_qp(start, deadline, &mut report);
            lap(t, &mut report.phases.qp);
            match status {
                QpStatus::Solved | QpStatus::AlmostSolved | QpStatus::MaxIterations => {}
                QpStatus::Deadline => {
                    report.status = SolveStatus::Deadline;
                    break;
                }
                QpStatus::Infeasible => {
                    report.status = SolveStatus::Infeasible;
                    break;
                }
                QpStatus::NonFinite => {
                    report.status = SolveStatus::NonFinite;
                    break;
                }
            }
            report.iterations += 1;
            let t = tick();
            let stalled = match self.settings.mode {
                Mode::Sqp => !self.line_search(&mut nu_dyn, deadline, &mut report),
                Mode::Rti => {
                    self.trial(1.0);
                    false
                }
            };
            lap(t, &mut report.phases.line_search);
            std::mem::swap(&mut self.x, &mut self.xt);
            std::mem::swap(&mut self.u, &mut self.ut);
            // the trial's merit terms (where its point was evaluated) are the iterate's now
            self.merit.terms.swap(0, 1);
            self.merit.terms_valid.swap(0, 1);
            // the step's multipliers are the iterate's now; the step's are not read again
            // before the next QP's solution overwrites them (so exchanged, not copied)
            std::mem::swap(&mut self.lam, &mut self.step.lam);
            std::mem::swap(&mut self.pi, &mut self.step.pi);
            self.pi[0] = X::zeros();
            self.duals_valid = true;
            if self.settings.mode == Mode::Rti {
                report.status = if status.is_solved() {
                    SolveStatus::Converged
                } else {
                    SolveStatus::MaxIterations
                };
                if self.circle_excess_at_next_state() <= self.settings.rti_circle_tol_m {
                    break;
                }
                if report.iterations >= max_it {
                    // the circles still left after the last QP allowed: not a solution
                    report.status = SolveStatus::MaxIterations;
                    break;
                }
                // another QP, linearised at the new iterate
                continue;
            }
            if stalled {
                // no decrease along the step nor its correction: the iterate stays (with the
                // new multipliers, whose KKT test is reported), and the solve says so
                let gmax = self.build_qp();
                report.kkt = self.kkt(gmax);
                report.status = if report.kkt.max() <= self.settings.tol {
                    SolveStatus::Converged
                } else {
                    SolveStatus::Stalled
                };
                break;
            }
        }
        // A trial point lies on the QP's step, which meets the hard input bounds to the QP's
        // tolerance (the interior point's residual, 1e-8 of a normalised bound): the inputs
        // returned are put on their box, a move of at most that tolerance.
        let lim = self.problem.limits().u;
        let mut moved = false;
        report.clamped = 0.0;
        for u in &mut self.u {
            for j in 0..NU {
                let c = lim[j].clamp(u[j]);
                moved |= c.to_bits() != u[j].to_bits();
                report.clamped = report.clamped.max((c - u[j]).abs());
                u[j] = c;
            }
        }
        match self.settings.mode {
            Mode::Sqp => {
                // from the last trial's terms where they are the iterate's (no walk again)
                report.cost = if self.merit.terms_valid[0] && !moved {
                    self.sum_terms(0, 0.0, true)
                } else {
                    self.merit(false, 0.0, true)
                }
            }
            // a further QP's test was of the iterate before it, not of the one returned
            Mode::Rti => report.kkt = KktResiduals::not_tested(),
        }
        report.solve_time = start.elapsed();
        report
    }

    /// How far the iterate's next state `x_1` lies outside the braking-displacement and the
    /// displacement circle, m (0 inside both).
    fn circle_excess_at_next_state(&self) -> f64 {
        let Some(x1) = self.x.get(1) else {
            return 0.0;
        };
        let cons = self.problem.constraints();
        let x1 = platform_state(x1);
        let (_, braking) = cons.eval(mca_model::StateConstraint::BrakingDisplacement, &x1);
        let (_, workspace) = cons.eval(mca_model::StateConstraint::Displacement, &x1);
        braking.max(workspace)
    }

    /// `(xt, ut) = (x, u) + alpha (dx, du)` for the step of [`Self::step`]: on the step the QP
    /// computed (no input is clamped here: the QP's step meets the input bounds, and a trial
    /// off the step would add dynamics defects the model did not predict).
    fn trial(&mut self, alpha: f64) {
        self.merit.terms_valid[1] = false;
        let n = self.horizon();
        for k in 0..=n {
            let dz = &self.step.z[k];
            self.xt[k] = self.x[k] + dz.fixed_rows::<NX>(0) * alpha;
            if k < n {
                self.ut[k] = self.u[k] + dz.fixed_rows::<NU>(NX) * alpha;
            }
        }
        self.xt[0] = self.x[0];
    }

    /// Solves the QP built in `self.qp` ([`QpDispatch`]) and, where it returned an iterate,
    /// copies its step and multipliers to [`Self::step`].
    fn solve_qp(
        &mut self,
        start: QpStart,
        deadline: Option<Instant>,
        report: &mut SolveReport,
    ) -> QpStatus {
        let call = QpCall {
            start,
            iteration: report.iterations,
            kkt: report.kkt.max(),
            duals: self
                .duals_valid
                .then_some((self.lam.as_slice(), self.pi.as_slice())),
        };
        let info = self.dispatch.solve_with(&self.qp, deadline, call);
        report.qp_iterations += info.iterations;
        if matches!(
            info.status,
            QpStatus::Solved | QpStatus::AlmostSolved | QpStatus::MaxIterations
        ) {
            self.step.copy_from(self.dispatch.solution());
        }
        info.status
    }

    /// The line search of `sqp` mode along [`Self::step`]: the full step, then (where the
    /// full step is refused) the full step of a second-order correction, then halvings of the
    /// step, each tested by the Armijo condition on the merit function with the weight
    /// `nu_dyn` (raised here where the new multipliers need it, never lowered within a solve).
    /// Leaves the accepted trial point in `(xt, ut)` and its multipliers in the step's; false
    /// when no trial decreased the merit (the trial point is then the iterate itself).
    fn line_search(
        &mut self,
        nu_dyn: &mut f64,
        deadline: Option<Instant>,
        report: &mut SolveReport,
    ) -> bool {
        let pimax = self.step.pi[1..]
            .iter()
            .fold(0.0f64, |m, p| m.max(p.amax()));
        *nu_dyn = nu_dyn.max(2.0 * pimax + 1.0);
        let nu = *nu_dyn;
        self.raise_soft_weights();
        let m0 = self.merit_cached(false, nu);
        let d = self.predicted_decrease(nu).min(0.0);
        // a step whose predicted decrease is at rounding level is taken whole: the iterate is
        // stationary for the model
        let negligible = d > -1e-14 * (1.0 + m0.abs());
        let armijo = self.settings.armijo;
        self.trial(1.0);
        let m_full = self.merit_cached(true, nu);
        if m_full <= m0 + armijo * d || negligible {
            // near a solution, the discs' curvature taken off the full step as well, where
            // the active set's factors make the correction's QP cheap
            let near = self.settings.polish_kkt > 0.0
                && report.kkt.stationarity.max(report.kkt.feasibility) <= self.settings.polish_kkt;
            if near
                && self.dispatch.factors_current()
                && deadline.is_none_or(|t| Instant::now() < t)
            {
                if self.second_order_corrections(true, m_full, nu, deadline, report) {
                    report.corrections += 1;
                } else {
                    // the uncorrected full step is the trial point again
                    self.trial(1.0);
                }
            }
            return true;
        }
        if self.settings.max_corrections > 0
            && deadline.is_none_or(|t| Instant::now() < t)
            && self.second_order_corrections(false, m0 + armijo * d, nu, deadline, report)
        {
            report.corrections += 1;
            return true;
        }
        let mut alpha = 0.5;
        for _ in 0..self.settings.max_backtracks {
            self.trial(alpha);
            let m1 = self.merit_cached(true, nu);
            if m1 <= m0 + armijo * alpha * d {
                return true;
            }
            alpha *= 0.5;
        }
        // No trial met the bound. Where both the predicted decrease and the full step's rise
        // lie within the merit's own rounding, the comparison cannot tell the points apart: far
        // outside the limits the defects' weight `nu` is 5e5 (twice the dynamics' multipliers)
        // and the defects, rounding of a linear rollout at 1e-14, move the merit by 2e-9 at
        // random along the step, where the step predicted 2.3e-9 (the reach test's regression
        // case: 30 halvings, every one 2e-10 to 3e-9 above). The full step is then
        // taken, as a negligible one is, at most twice a solve (the KKT test decides after it).
        if self.merit.rounding_steps < 2 {
            let noise = self.merit_rounding(m0, nu);
            if -d <= noise && m_full <= m0 + noise {
                self.merit.rounding_steps += 1;
                self.trial(1.0);
                return true;
            }
        }
        self.trial(0.0);
        false
    }

    /// A bound on the rounding of [`Self::merit`]'s difference between the iterate and a
    /// trial near it: the sum's (ten ulps of `m0`, IPOPT's allowance) and the defects' under
    /// the weight `nu` (each stage's `Ad x_k + Bd u_k - x_{k+1}` formed from its terms, at most
    /// a few ulps of the sum of their magnitudes per entry, at both points).
    fn merit_rounding(&self, m0: f64, nu: f64) -> f64 {
        let mut terms = 0.0;
        for k in 0..self.horizon() {
            let (x, u, next) = (&self.x[k], &self.u[k], &self.x[k + 1]);
            for i in 0..NX {
                let mut t = next[i].abs();
                for j in 0..NX {
                    t += (self.a[(i, j)] * x[j]).abs();
                }
                for j in 0..NU {
                    t += (self.b[(i, j)] * u[j]).abs();
                }
                terms += t;
            }
        }
        10.0 * f64::EPSILON * m0.abs() + 2.0 * nu * 4.0 * f64::EPSILON * terms
    }

    /// Second-order corrections (IPOPT's, Nocedal and Wright section 18.3): the disc rows
    /// moved by the curvature the full step met ([`NmpcProblem::correct_discs`]), the QP
    /// solved again from the same iterate with the same Hessian and gradient (its working set
    /// kept), and the corrected step's full length tried against `target` (the Armijo bound of
    /// the uncorrected step); repeated from the corrected step, up to
    /// [`NmpcSettings::max_corrections`] times while the merit keeps falling. The rows are put
    /// back after. True when a corrected step met `target` (its step and multipliers are then
    /// the step's, the trial point the corrected one); false leaves the uncorrected step (the
    /// trial point the last corrected one). With `polish` (an accepted full step corrected,
    /// `target` its merit) one correction, and only where a disc's is above
    /// [`NmpcSettings::polish_min_correction`].
    fn second_order_corrections(
        &mut self,
        polish: bool,
        target: f64,
        nu: f64,
        deadline: Option<Instant>,
        report: &mut SolveReport,
    ) -> bool {
        let n = self.horizon();
        for k in 1..=n {
            let st = &self.qp.stages[k];
            for (saved, row) in self.saved_upper[k].iter_mut().zip(&st.rows[..st.n_rows]) {
                *saved = row.upper;
            }
        }
        // the uncorrected step aside; `step` holds the latest corrected one
        self.swap_kept_step();
        let mut accepted = false;
        let mut last = f64::INFINITY;
        let (rounds, least) = if polish {
            (1, self.settings.polish_min_correction)
        } else {
            (self.settings.max_corrections, 0.0)
        };
        for c in 0..rounds {
            let mut largest = 0.0f64;
            for k in 1..=n {
                let z = stage_point::<NX, NU, NZ>(&self.x, &self.u, k);
                let st = &mut self.qp.stages[k];
                let m = st.n_rows;
                for (row, saved) in st.rows[..m].iter_mut().zip(&self.saved_upper[k]) {
                    row.upper = *saved;
                }
                let dz = if c == 0 {
                    &self.kept.z[k]
                } else {
                    &self.step.z[k]
                };
                largest = largest.max(self.problem.correct_discs(k, &z, dz, st));
            }
            if largest <= least || deadline.is_some_and(|t| Instant::now() >= t) {
                break;
            }
            // the same matrices: the active set starts from its factors where they are this
            // QP's
            let status = self.solve_qp(QpStart::Correction, deadline, report);
            if !matches!(status, QpStatus::Solved | QpStatus::AlmostSolved) {
                break;
            }
            self.trial(1.0);
            let m1 = self.merit_cached(true, nu);
            if m1 <= target {
                accepted = true;
                break;
            }
            if m1 >= last {
                break;
            }
            last = m1;
        }
        for k in 1..=n {
            let st = &mut self.qp.stages[k];
            let m = st.n_rows;
            for (row, saved) in st.rows[..m].iter_mut().zip(&self.saved_upper[k]) {
                row.upper = *saved;
            }
        }
        if !accepted {
            self.swap_kept_step();
        }
        accepted
    }

    /// Exchanges the step with the one kept aside (a second-order correction's QP writes the
    /// step; exchanging again puts the uncorrected one back).
    fn swap_kept_step(&mut self) {
        std::mem::swap(&mut self.step, &mut self.kept);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::NmpcConfig;
    use mca_model::{ix, ModelConfig};

    /// The line search's merit recombined from its terms equals the merit evaluated afresh,
    /// bit for bit, at the iterate and at a trial point, under weights changed after the terms
    /// were taken; a new trial point is evaluated again.
    #[test]
    fn the_recombined_merit_is_the_evaluated_one() {
        let (cfg, nmpc) = (ModelConfig::default(), NmpcConfig::default());
        let settings = NmpcSettings {
            mode: Mode::Sqp,
            ..NmpcSettings::from_config(&nmpc)
        };
        let mut s = <NmpcSolver>::new(NmpcProblem::new(&cfg, &nmpc).unwrap(), settings).unwrap();
        let mut x0 = State::zeros();
        // far out in both channels: the discs' soft sides are violated along the horizon
        x0[ix::S_LONG] = 0.4;
        x0[ix::S_LAT] = 0.4;
        x0[ix::V_LONG] = 0.3;
        let r = [mca_model::planar(2.0, -1.0)];
        s.warm_start(&x0, Guess::Cold);
        let rep = s.solve(&x0, &r);
        // the report's objective, summed from the last trial's terms, is the one evaluated
        assert_eq!(rep.cost.to_bits(), s.penalised_objective().to_bits());
        assert!(rep.cost.is_finite());
        s.x[0] = x0.fixed_rows::<12>(0).into_owned();
        for k in 0..s.horizon() {
            s.x[k + 1] = (s.a * s.x[k] + s.b * s.u[k]) * 1.01;
        }
        s.step.z.iter_mut().for_each(|z| z.fill(0.01));
        s.merit.terms_valid = [false; 2];
        let mut excess = 0.0;
        for (nu, trial) in [(3.0, false), (7.0, false), (7.0, true), (11.0, true)] {
            for (k, w) in s.merit.nu_soft.iter_mut().enumerate() {
                w.iter_mut().for_each(|v| *v = nu * (k as f64 + 1.0));
            }
            let cached = s.merit_cached(trial, nu);
            assert_eq!(cached, s.merit(trial, nu, false), "nu {nu}, trial {trial}");
            excess = s.merit.terms[usize::from(trial)]
                .excess
                .iter()
                .fold(excess, |m: f64, e| m.max(e.1));
        }
        assert!(
            excess > 0.0,
            "no soft side violated: the test tests nothing"
        );
        s.trial(0.5);
        assert!(!s.merit.terms_valid[1]);
        assert_eq!(s.merit_cached(true, 5.0), s.merit(true, 5.0, false));
    }
}
