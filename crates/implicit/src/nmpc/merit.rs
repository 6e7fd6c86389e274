//! The SQP's merit function: the exact-penalty merit of the slack form that the line search
//! measures progress by, its terms at a point, their recombination under raised weights, and
//! the QP model's prediction of its decrease. It reads the problem and a point; the solver
//! owns it (imports run one way: `solver -> merit -> problem`).

use mca_model::{Input, Output, State};
use nalgebra::{SMatrix, SVector};

use crate::nmpc::problem::NmpcProblem;
use crate::qp::riccati;
use crate::qp::{OcpQp, MAX_SIDES};

/// A soft side's term in the SQP's merit function at its violation `v >= 0`: the exact `l1`
/// merit of the slack form (`g <= s`, `s >= 0`, `psi(s) = a s + b/2 s^2` in the objective) with
/// the weight `nu` on `g - s`, the slack at its best: `min_s psi(s) + nu max(v - s, 0)`. It is
/// `nu v` while `nu <= a` (a side whose multiplier is below the penalty's: the slack is zero),
/// and `psi(v)` once `nu >= a + b v` (a side violated at the solution, whose multiplier is the
/// penalty's slope). So the merit weighs a side's violation by what its multiplier says it
/// costs, not by the penalty's 1000: a step along a disc that the linearisation keeps inside
/// and the curvature takes out by `|dp|^2 / R^2` is not refused for it where the disc's
/// multiplier is small (docs/decisions.md D26).
pub(crate) fn soft_merit(v: f64, a: f64, b: f64, nu: f64) -> f64 {
    if nu <= a {
        return nu * v;
    }
    let s = if b > 0.0 { ((nu - a) / b).min(v) } else { v };
    a * s + 0.5 * b * s * s + nu * (v - s)
}

/// Stage `k`'s point `z = [x_k; u_k]` of a trajectory (`u_N` zero).
#[inline(always)]
pub(super) fn stage_point<const NX: usize, const NU: usize, const NZ: usize>(
    x: &[SVector<f64, NX>],
    u: &[SVector<f64, NU>],
    k: usize,
) -> SVector<f64, NZ> {
    let mut z = SVector::<f64, NZ>::zeros();
    z.fixed_rows_mut::<NX>(0).copy_from(&x[k]);
    if let Some(u) = u.get(k) {
        z.fixed_rows_mut::<NU>(NX).copy_from(u);
    }
    z
}

/// The platform state of a plan's state (the states it does not plan are 0).
#[inline]
pub(crate) fn platform_state<const NX: usize>(x: &SVector<f64, NX>) -> State {
    let mut p = State::zeros();
    p.fixed_rows_mut::<NX>(0).copy_from(x);
    p
}

/// The platform input of a plan's input (the inputs it does not command are 0).
#[inline]
pub(crate) fn platform_input<const NU: usize>(u: &SVector<f64, NU>) -> Input {
    let mut p = Input::zeros();
    p.fixed_rows_mut::<NU>(0).copy_from(u);
    p
}

/// A point the merit is taken at, with what it is measured against.
pub(super) struct At<'a, const NX: usize, const NU: usize> {
    /// The problem (costs, model, soft sides).
    pub problem: &'a NmpcProblem,
    /// The model's transition matrices over the planned states.
    pub a: &'a SMatrix<f64, NX, NX>,
    pub b: &'a SMatrix<f64, NX, NU>,
    /// The stage references.
    pub refs: &'a [Output],
    /// The states and inputs of the point.
    pub x: &'a [SVector<f64, NX>],
    pub u: &'a [SVector<f64, NU>],
}

/// The merit function's state over one solve.
#[derive(Clone, Debug)]
pub(super) struct Merit {
    /// Each soft side's weight ([`soft_merit`]), per stage and side.
    pub(super) nu_soft: Vec<[f64; MAX_SIDES]>,
    /// Full steps taken in this solve because the line search's comparison was at the merit's
    /// rounding ([`NmpcSolver::merit_rounding`]; at most two a solve).
    pub(super) rounding_steps: u32,
    /// The terms at the iterate and at the trial point (see [`MeritTerms`]), and whether each
    /// is that of the point as it is now.
    pub(super) terms: [MeritTerms; 2],
    pub(super) terms_valid: [bool; 2],
}

/// The terms of the merit function at one point that do not depend on its weights
/// ([`Merit::walk`]: each stage's cost and each soft side's excess, in the merit's
/// order) and the defects' 1-norm. The line search's trial point, once accepted, is the next
/// iterate, whose merit the next line search needs under raised weights: summed again from
/// these (bit for bit), without the model, the costs and the rows again (docs/decisions.md
/// D50).
#[derive(Clone, Debug, Default)]
pub(super) struct MeritTerms {
    pub(super) cost: Vec<f64>,
    /// `(slot, excess)` of every soft side, stage after stage.
    pub(super) excess: Vec<(usize, f64)>,
    /// Where each stage's sides end in `excess`.
    pub(super) ends: Vec<usize>,
    pub(super) defect: f64,
}

impl MeritTerms {
    pub(super) fn new(n: usize) -> Self {
        Self {
            cost: Vec::with_capacity(n + 1),
            excess: Vec::with_capacity((n + 1) * MAX_SIDES),
            ends: Vec::with_capacity(n + 1),
            defect: 0.0,
        }
    }
}

impl Merit {
    /// The merit function at `(x, u)` (or the trial point): `f + sum_i Psi_i(max(g_i, 0)) +
    /// nu_dyn |defects|_1` over the soft sides `g_i <= 0`, with `Psi_i` [`soft_merit`] at the
    /// side's weight `nu_i` ([`Merit::nu_soft`]); with `objective`, the penalised objective
    /// `f + sum psi(max(g_i, 0))` itself.
    pub(super) fn value<const NX: usize, const NU: usize, const NZ: usize>(
        &self,
        at: &At<NX, NU>,
        rho: (f64, f64),
        nu_dyn: f64,
        objective: bool,
    ) -> f64 {
        let mut f = 0.0;
        let defect = Self::walk::<NX, NU, NZ>(at, |side, v| {
            f += self.term(rho, side, v, objective);
        });
        f + nu_dyn * defect
    }

    /// One term of [`Self::value`]: a stage's cost (`side` `None`) as it is, the excess `v` of
    /// soft side `(stage, slot)` priced by the merit's weight (or, with `objective`, by the
    /// penalty itself).
    #[inline(always)]
    fn term(
        &self,
        (rho1, rho2): (f64, f64),
        side: Option<(usize, usize)>,
        v: f64,
        objective: bool,
    ) -> f64 {
        match side {
            None => v,
            // the problem's constraints weigh their slacks by 1
            Some(_) if objective => rho1 * v + 0.5 * rho2 * v * v,
            Some((k, i)) => soft_merit(v, rho1, rho2, self.nu_soft[k][i]),
        }
    }

    /// The terms of the merit function at `(x, u)` (or the trial point) that do not depend
    /// on its weights, in the order the merit sums them: per stage its cost
    /// (`term(None, cost)`), then each present soft side's excess (`term(Some((stage,
    /// slot)), excess)`, [`NmpcProblem::soft_excess`]); returns the defects' 1-norm.
    #[inline(always)]
    fn walk<const NX: usize, const NU: usize, const NZ: usize>(
        at: &At<NX, NU>,
        mut term: impl FnMut(Option<(usize, usize)>, f64),
    ) -> f64 {
        let p = at.problem;
        let n = p.horizon();
        let (x, u) = (at.x, at.u);
        let mut defect = 0.0;
        for k in 0..=n {
            let z = stage_point::<NX, NU, NZ>(x, u, k);
            let xk = platform_state(&x[k]);
            if k < n {
                let uk = platform_input(&u[k]);
                term(None, p.stage_cost(&xk, Some(&uk), &at.refs[k]));
                defect += riccati::defect(at.a, at.b, &x[k], &u[k], &x[k + 1]).lp_norm(1);
            } else {
                term(None, p.stage_cost(&xk, None, &at.refs[k]));
            }
            p.soft_excess(k, &z, |i, v| term(Some((k, i)), v));
        }
        defect
    }

    /// [`Self::value`] (not the objective) at the iterate or the trial point, through its
    /// [`MeritTerms`]: walked where they are not current, else summed again under the weights
    /// `nu_dyn` and [`Merit::nu_soft`] as they are now, in the walk's order (bit for bit; the
    /// costs and the excesses apart, so that the sum runs over plain arrays).
    /// Allocates nothing.
    #[inline(always)]
    pub(super) fn cached<const NX: usize, const NU: usize, const NZ: usize>(
        &mut self,
        w: usize,
        at: &At<NX, NU>,
        rho: (f64, f64),
        nu_dyn: f64,
    ) -> f64 {
        if !self.terms_valid[w] {
            let mut t = std::mem::take(&mut self.terms[w]);
            t.cost.clear();
            t.excess.clear();
            t.ends.clear();
            t.defect = Self::walk::<NX, NU, NZ>(at, |side, v| match side {
                None => {
                    // a stage's cost opens it: the sides so far are the last stage's
                    if !t.cost.is_empty() {
                        t.ends.push(t.excess.len());
                    }
                    t.cost.push(v);
                }
                Some((_, i)) => t.excess.push((i, v)),
            });
            t.ends.push(t.excess.len());
            self.terms[w] = t;
            self.terms_valid[w] = true;
        }
        self.sum_terms(w, rho, nu_dyn, false)
    }

    /// [`Self::value`] summed from the current [`MeritTerms`] `w` (0 the iterate's, 1 the
    /// trial's), each term priced by [`Self::term`], in the walk's order (bit for bit).
    #[inline(always)]
    pub(super) fn sum_terms(&self, w: usize, rho: (f64, f64), nu_dyn: f64, objective: bool) -> f64 {
        let t = &self.terms[w];
        let mut f = 0.0;
        let mut from = 0;
        for (k, (&c, &end)) in t.cost.iter().zip(&t.ends).enumerate() {
            f += c;
            for &(i, v) in &t.excess[from..end] {
                f += self.term(rho, Some((k, i)), v, objective);
            }
            from = end;
        }
        f + nu_dyn * t.defect
    }

    /// The QP model's change of the merit function along the step: the QP's objective change,
    /// each soft side's merit term at its linearisation, and the defects removed.
    #[inline(always)]
    pub(super) fn predicted_decrease<const NX: usize, const NU: usize, const NZ: usize>(
        &self,
        qp: &OcpQp<NX, NU, NZ>,
        step: &[SVector<f64, NZ>],
        (rho1, rho2): (f64, f64),
        nu_dyn: f64,
    ) -> f64 {
        let n = qp.stages.len() - 1;
        let mut d = 0.0;
        for (k, (st, dz)) in qp.stages.iter().zip(step).enumerate() {
            d += 0.5 * dz.dot(&riccati::mat_vec(&st.h, dz)) + st.g.dot(dz);
            for (i, side) in st.sides() {
                if side.soft {
                    let (a, b) = (side.weight * rho1, side.weight * rho2);
                    let nu = self.nu_soft[k][i];
                    let v0 = (-side.ub).max(0.0);
                    let v1 = st.side_value(&side, dz).max(0.0);
                    d += soft_merit(v1, a, b, nu) - soft_merit(v0, a, b, nu);
                }
            }
            if k < n {
                d -= nu_dyn * st.b.lp_norm(1);
            }
        }
        d
    }

    /// Raises each soft side's merit weight to twice its new multiplier (never lowered within
    /// a solve).
    pub(super) fn raise_soft_weights(&mut self, lam: &[[f64; MAX_SIDES]]) {
        for (nu, lam) in self.nu_soft.iter_mut().zip(lam) {
            for (v, l) in nu.iter_mut().zip(lam) {
                *v = v.max(2.0 * l.max(0.0));
            }
        }
    }
}
