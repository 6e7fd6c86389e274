//! State constraints that no admissible input can bring into play, left out of a QP
//! (docs/decisions.md D32).
//!
//! Every QP of the NMPC has the platform's exact linear dynamics and the hard input box, and
//! its initial state is fixed. So the states of stage `k` that any point feasible for the QP can
//! have are those of
//!
//! ```text
//! x_k = A^k x0 + sum_{m<k} A^m B u_{k-1-m},    u_j in the input box,
//! ```
//!
//! and a linear form `f' x_k` lies in `f' c_k +- sum_{m<k} |f' A^m B| u_rad` (`c_k` the state
//! reached with every input at the middle of its box `u_mid`, `u_rad` the box's half-widths):
//! the exact extremes of a linear function over a box, so not a bound that could be loose on
//! the wrong side. A state interval whose reach lies inside it (with a margin of 1e-6 of its
//! width), or a disc whose coordinates' box of reach lies inside it (1e-6 of its radius), is
//! inactive at every feasible point of the QP and changes no solution; its sides (a disc's with
//! its octagon's) are left out of the QP (both ends made infinite), so the solvers do not carry
//! them. A constraint the iterate itself violates stays, so that the merit function and the
//! QP's model of it see the same soft sides.
//!
//! The half-widths depend only on the model and the limits and are computed once
//! ([`Reach::new`]); a QP costs one pass over the horizon (`c_{k+1} = A c_k + B u_mid`) and a
//! few products per constraint. The constraints that stay are the ones a solver must see:
//! the tilt rates, which the lagged angular input reaches within a few steps; the displacement
//! and the braking displacement near their circles.

use mca_model::{ConstraintShape, Constraints, Input, LinearForm, State, NU, NX};
use nalgebra::SMatrix;

use crate::nmpc::layout::{RowKind, RowLayout};
use crate::qp::QpStage;

/// One constraint of a stage that the screen can leave out.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Item {
    /// `lo <= f' x <= hi`: constraint `con` of the stage, form `form` of [`Reach::forms`].
    Interval {
        con: usize,
        form: usize,
        lo: f64,
        hi: f64,
    },
    /// `|(long' x, lat' x)| <= radius`: the disc row `con` and its octagon's rows.
    Disc {
        con: usize,
        octagon: [Option<usize>; 4],
        long: usize,
        lat: usize,
        radius: f64,
    },
}

/// The reach of the QP's states from its initial state under the hard input box, and the
/// constraints it can leave out.
#[derive(Clone, Debug, PartialEq)]
pub struct Reach {
    horizon: usize,
    a: SMatrix<f64, NX, NX>,
    /// `B u_mid`.
    b_mid: State,
    /// The linear forms the constraints bound.
    forms: Vec<LinearForm>,
    /// `radius[k][f]`: the half-width of form `f`'s reach at stage `k`.
    radius: Vec<Vec<f64>>,
    /// The screened constraints of stages `1..N-1` and of stage `N` (their indices differ: the
    /// last stage has no inputs).
    items: [Vec<Item>; 2],
}

impl Reach {
    /// The reach of `layout`'s QPs for the model `(a, b)` and the limits of `cons`.
    pub fn new(
        a: &SMatrix<f64, NX, NX>,
        b: &SMatrix<f64, NX, NU>,
        cons: &Constraints,
        layout: &RowLayout,
        horizon: usize,
    ) -> Self {
        let lim = cons.limits.u;
        let u_mid = Input::from_fn(|j, _| 0.5 * (lim[j].min + lim[j].max));
        let u_rad = Input::from_fn(|j, _| 0.5 * (lim[j].max - lim[j].min));
        let mut forms = Vec::new();
        let mut form_of = |f: LinearForm| match forms.iter().position(|g| *g == f) {
            Some(i) => i,
            None => {
                forms.push(f);
                forms.len() - 1
            }
        };
        let mut items: [Vec<Item>; 2] = Default::default();
        for (class, k) in [(0, 1), (1, horizon)] {
            // a horizon of 1 has only the last stage's class
            if class == 0 && horizon < 2 {
                continue;
            }
            for (con, kind) in layout.rows(k).iter().enumerate() {
                match *kind {
                    RowKind::Interval(c) => {
                        if let ConstraintShape::Interval { form, bound } = cons.shape(c) {
                            items[class].push(Item::Interval {
                                con,
                                form: form_of(form),
                                lo: bound.min,
                                hi: bound.max,
                            });
                        }
                    }
                    RowKind::Disc(c) => {
                        if let ConstraintShape::Disc { long, lat, radius } = cons.shape(c) {
                            let mut octagon = [None; 4];
                            for (pair, o) in octagon.iter_mut().enumerate() {
                                let kind = RowKind::Octagon {
                                    constraint: c,
                                    pair: pair as u8,
                                };
                                *o = layout.find(k, kind);
                            }
                            items[class].push(Item::Disc {
                                con,
                                octagon,
                                long: form_of(long),
                                lat: form_of(lat),
                                radius,
                            });
                        }
                    }
                    _ => {}
                }
            }
        }
        // radius[k][f] = sum_{m<k} |f' A^m B| u_rad, with G = A^m B carried along
        let mut radius = vec![vec![0.0; forms.len()]; horizon + 1];
        let mut g = *b;
        for k in 1..=horizon {
            for (f, form) in forms.iter().enumerate() {
                let mut r = 0.0;
                for j in 0..NU {
                    let fg: f64 = form.terms().iter().map(|&(i, c)| c * g[(i, j)]).sum();
                    r += fg.abs() * u_rad[j];
                }
                radius[k][f] = radius[k - 1][f] + r;
            }
            g = a * g;
        }
        Self {
            horizon,
            a: *a,
            b_mid: b * u_mid,
            forms,
            radius,
            items,
        }
    }

    /// Leaves out of `stages` (a QP linearised at an iterate whose initial state is `x0`) the
    /// constraints no feasible point of the QP can reach; returns how many it left out.
    #[inline(always)]
    pub fn screen<const NX: usize, const NU: usize, const NZ: usize>(
        &self,
        x0: &State,
        stages: &mut [QpStage<NX, NU, NZ>],
    ) -> usize {
        if stages.len() != self.horizon + 1 || !x0.iter().all(|v| v.is_finite()) {
            return 0;
        }
        let mut dropped = 0;
        let mut c = *x0;
        for (k, st) in stages.iter_mut().enumerate().skip(1) {
            c = self.a * c + self.b_mid;
            let items = &self.items[usize::from(k == self.horizon)];
            let radius = &self.radius[k];
            let reach = |f: usize| (self.forms[f].eval(&c), radius[f]);
            for item in items {
                match *item {
                    Item::Interval { con, form, lo, hi } => {
                        let (v, r) = reach(form);
                        let m = 1e-6 * (hi - lo);
                        if lo + m <= v - r && v + r <= hi - m && satisfied(st, con) {
                            st.leave_out(con);
                            dropped += 1;
                        }
                    }
                    Item::Disc {
                        con,
                        octagon,
                        long,
                        lat,
                        radius,
                    } => {
                        let ((vl, rl), (vt, rt)) = (reach(long), reach(lat));
                        let (pl, pt) = (vl.abs() + rl, vt.abs() + rt);
                        let inside = pl * pl + pt * pt <= (radius * (1.0 - 1e-6)).powi(2);
                        let rows = octagon.iter().flatten();
                        if inside && satisfied(st, con) && rows.clone().all(|&j| satisfied(st, j)) {
                            st.leave_out(con);
                            dropped += 1;
                            for &j in rows {
                                st.leave_out(j);
                                dropped += 1;
                            }
                        }
                    }
                }
            }
        }
        dropped
    }
}

/// Whether the iterate the stage was linearised at satisfies constraint `j` (its ends are
/// measured from the value there).
fn satisfied<const NX: usize, const NU: usize, const NZ: usize>(
    st: &QpStage<NX, NU, NZ>,
    j: usize,
) -> bool {
    let (lo, hi, ..) = st.con_ends(j);
    lo <= 0.0 && hi >= 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use mca_model::{ix, ModelConfig};

    #[test]
    fn the_reach_is_the_extremes_of_the_inputs() {
        // against the brute force: every vertex sequence of the input box over a short horizon
        // is a corner of the reach set, whose form values the half-widths must bound exactly
        let cfg = ModelConfig::default();
        let cons = Constraints::new(&cfg);
        let model = mca_model::PlatformModel::new(&cfg);
        let n = 3;
        let layout = RowLayout::new(&cons, n).unwrap();
        let reach = Reach::new(&model.ad, &model.bd, &cons, &layout, n);
        let lim = cons.limits.u;
        let x0 = State::from_fn(|i, _| 0.01 * (i as f64 + 1.0));
        // the vertices of the box of (u_0, u_1, u_2) per input: 2^(4 n) sequences
        let mut lo = vec![vec![f64::INFINITY; reach.forms.len()]; n + 1];
        let mut hi = vec![vec![f64::NEG_INFINITY; reach.forms.len()]; n + 1];
        for code in 0..(1u32 << (4 * n)) {
            let mut x = x0;
            for k in 1..=n {
                let u = Input::from_fn(|j, _| {
                    if code >> (4 * (k - 1) + j) & 1 == 1 {
                        lim[j].max
                    } else {
                        lim[j].min
                    }
                });
                x = model.step(&x, &u);
                for (f, form) in reach.forms.iter().enumerate() {
                    let v = form.eval(&x);
                    lo[k][f] = lo[k][f].min(v);
                    hi[k][f] = hi[k][f].max(v);
                }
            }
        }
        let mut c = x0;
        for k in 1..=n {
            c = reach.a * c + reach.b_mid;
            for (f, form) in reach.forms.iter().enumerate() {
                let (v, r) = (form.eval(&c), reach.radius[k][f]);
                let scale = 1.0 + v.abs() + r;
                assert!(
                    (v - r - lo[k][f]).abs() < 1e-12 * scale,
                    "stage {k} form {f}"
                );
                assert!(
                    (v + r - hi[k][f]).abs() < 1e-12 * scale,
                    "stage {k} form {f}"
                );
            }
        }
        // the forms: the eight interval states' and the braking tilts', the discs' coordinates
        assert!(reach.forms.contains(&LinearForm::of(&[(ix::V_LONG, 1.0)])));
    }
}
