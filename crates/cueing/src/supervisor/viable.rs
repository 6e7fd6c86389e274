//! Polyhedral inner approximations of the braking law's viable set, one per chain: the states
//! from which the rule's rollout (item 3 of the module docs) is certain to keep every limit and
//! reach rest, written as rows `g' z <= h` on the chain's `z = (q, r, a)`.
//!
//! The braking law is linear where neither its command nor its tilt-rate demand saturates:
//! `z+ = M z` with `M` the chain's closed loop. The set
//!
//! ```text
//! O = { z : G M^k z <= h  for every k = 0, 1, ..,   and  M^K z in the rest box }
//! ```
//!
//! with `G, h` the chain's limits, its braking quantity, its command's bounds and (tilt and yaw)
//! its demand's bounds, and `K` the stop horizon in steps, is the maximal output-admissible set
//! of that loop (Gilbert and Tan 1991): from a state of `O` the law's rollout is the linear one
//! (nothing saturates along it), keeps every limit at every step and is in the rest set within
//! the stop horizon, so every state of `O` passes the rule's rollout. `O` is a polytope because
//! `M` decays: past some `k` a row is implied by the bounds every state of `O` has (its `k = 0`
//! rows), and is dropped. The two circles couple the translational chains; each is kept by its
//! inscribed square, so that the chains' sets are independent and their product is inside the
//! viable set. The legs (`nmpc.leg_limits`) are not in these sets: the rule checks them.

use mca_model::{Bound, ChainCoefficients, Dof};
pub use mca_table::ChainPolytope;

use super::braking::{chains, TranLaw, HEAVE_CHAIN, YAW_CHAIN};
use super::SafetyRule;

/// The chain's one-step matrices from its coefficients.
fn chain_step(c: &ChainCoefficients) -> ([[f64; 3]; 3], [f64; 3]) {
    (
        [[1.0, c.q_r, c.q_a], [0.0, 1.0, c.r_a], [0.0, 0.0, c.a_a]],
        [c.q_u, c.r_u, c.a_u],
    )
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|l| a[i][l] * b[l][j]).sum();
        }
    }
    m
}

fn row_times(g: &[f64; 3], m: &[[f64; 3]; 3]) -> [f64; 3] {
    [0, 1, 2].map(|j| (0..3).map(|l| g[l] * m[l][j]).sum())
}

/// Both sides of `lo <= g' z <= hi` as rows (an infinite side is no row).
fn two_sided(rows: &mut Vec<([f64; 3], f64)>, g: [f64; 3], b: Bound) {
    if b.max.is_finite() {
        rows.push((g, b.max));
    }
    if b.min.is_finite() {
        rows.push((g.map(|v| -v), -b.min));
    }
}

fn sym(h: f64) -> Bound {
    Bound { min: -h, max: h }
}

impl SafetyRule {
    /// Whether `t`'s polytopes are (pruned from) this rule's own and its dimensions this
    /// configuration's; the reason where not.
    pub fn owns(&self, t: &mca_table::SafeTable) -> Result<(), String> {
        let own = self
            .viable_polytopes()
            .ok_or("the braking law has no polyhedral viable set")?;
        let nu = own.len();
        if t.sets.len() != nu || t.table.mpc.nu() != nu || t.nx() > mca_model::NX {
            return Err(format!(
                "built for {} chains, this configuration has {nu}",
                t.sets.len()
            ));
        }
        // the projection clamps into the table's input bounds: they must be the limits' own
        let bounds = &self.constraints.limits.u[..nu];
        if t.table.mpc.u_bounds.len() != nu
            || t.table
                .mpc
                .u_bounds
                .iter()
                .zip(bounds)
                .any(|(&(lo, hi), b)| (lo, hi) != (b.min, b.max))
        {
            return Err("its input bounds are not this configuration's".into());
        }
        for (s, o) in t.sets.iter().zip(&own) {
            let same = (s.q, s.r, s.a, s.u, s.group, s.a_mat, s.b)
                == (o.q, o.r, o.a, o.u, o.group, o.a_mat, o.b)
                && s.rows.iter().all(|r| o.rows.contains(r));
            if !same {
                return Err(format!(
                    "the polytope of the chain of state {} is not this rule's",
                    s.q
                ));
            }
        }
        Ok(())
    }

    /// The polytopes of the module docs, one per chain the rule holds (surge, pitch, sway, roll,
    /// then in 6-DoF heave and yaw); `None` where a chain's rows leave no room around the neutral
    /// point or its loop does not decay within the stop horizon.
    pub fn viable_polytopes(&self) -> Option<Vec<ChainPolytope>> {
        let law = &self.law;
        let l = &self.constraints.limits;
        let bc = &self.constraints.braking;
        let c = &law.c;
        let (a_mat, b) = chain_step(c);
        let circle = l.displacement_radius / std::f64::consts::SQRT_2;
        let circle_brk = l.braking_displacement_radius / std::f64::consts::SQRT_2;
        let n = if law.dof == Dof::Six { 6 } else { 4 };
        let mut out = Vec::with_capacity(n);
        for (i, ch) in chains().iter().enumerate().take(n) {
            let ub = law.u_bounds[ch.u];
            let mut g0: Vec<([f64; 3], f64)> = Vec::new();
            // the law's command as a linear function of z where nothing saturates
            let k = match i {
                0 | 2 => law.tran.gains(law.rho),
                HEAVE_CHAIN => law.vert.gains(law.rho),
                _ => law.rate_gains(),
            };
            let tran = |g0: &mut Vec<_>, t: &TranLaw, q: Bound, r: Bound, a: Option<Bound>, br| {
                two_sided(g0, [1.0, 0.0, 0.0], q);
                two_sided(g0, [0.0, 1.0, 0.0], r);
                if let Some(a) = a {
                    two_sided(g0, [0.0, 0.0, 1.0], a);
                }
                two_sided(g0, [1.0, t.s_v, t.s_a], br);
            };
            let rot = |g0: &mut Vec<_>, q: Bound, r: Bound, coef: (f64, f64), br, od: Bound| {
                two_sided(g0, [1.0, 0.0, 0.0], q);
                two_sided(g0, [0.0, 1.0, 0.0], r);
                two_sided(g0, [1.0, coef.0, coef.1], br);
                two_sided(g0, [-1.0 / law.t_theta, 0.0, 0.0], od);
            };
            match i {
                0 => tran(
                    &mut g0,
                    &law.tran,
                    sym(circle),
                    l.v_long,
                    Some(l.a_long_tran),
                    sym(circle_brk),
                ),
                2 => tran(
                    &mut g0,
                    &law.tran,
                    sym(circle),
                    l.v_lat,
                    Some(l.a_lat_tran),
                    sym(circle_brk),
                ),
                1 => rot(
                    &mut g0,
                    l.theta_long,
                    l.omega_long,
                    (bc.theta_omega, bc.theta_a),
                    l.braking_theta_long,
                    law.omega_d[0],
                ),
                3 => rot(
                    &mut g0,
                    l.theta_lat,
                    l.omega_lat,
                    (bc.theta_omega, bc.theta_a),
                    l.braking_theta_lat,
                    law.omega_d[1],
                ),
                HEAVE_CHAIN => tran(
                    &mut g0,
                    &law.vert,
                    l.s_vert,
                    l.v_vert,
                    None,
                    l.braking_s_vert,
                ),
                YAW_CHAIN => rot(
                    &mut g0,
                    l.psi,
                    l.omega_yaw,
                    (bc.yaw_omega, bc.yaw_a),
                    l.braking_psi,
                    law.yaw_d,
                ),
                _ => unreachable!("a chain index below six"),
            }
            two_sided(&mut g0, k, ub);
            if g0.iter().any(|(_, h)| !(*h > 0.0 && h.is_finite())) {
                return None;
            }
            // the box every state of O lies in, from its k = 0 rows: q and r bounded directly,
            // a by its own bound or through the command's (its gain on a is not zero)
            let side = |j: usize| {
                g0.iter()
                    .filter(|(g, _)| g[j] != 0.0 && (0..3).all(|l| l == j || g[l] == 0.0))
                    .map(|(g, h)| h / g[j].abs())
                    .fold(f64::INFINITY, f64::min)
            };
            let (bq, br) = (side(0), side(1));
            let ba = if side(2).is_finite() {
                side(2)
            } else if k[2].abs() > 1e-12 {
                (ub.min.abs().max(ub.max.abs()) + k[0].abs() * bq + k[1].abs() * br) / k[2].abs()
            } else {
                return None;
            };
            let bx = [bq, br, ba];
            // the closed loop
            let m = [0, 1, 2].map(|r| [0, 1, 2].map(|j| a_mat[r][j] + b[r] * k[j]));
            let mut rows = Vec::new();
            let mut pow = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            let bound_of =
                |v: &[f64; 3]| v[0].abs() * bx[0] + v[1].abs() * bx[1] + v[2].abs() * bx[2];
            // every power up to the stop horizon (a few thousand 3x3 products): a row is kept
            // unless the box implies it
            for step in 0..=self.max_stop_steps {
                for (g, h) in &g0 {
                    let v = row_times(g, &pow);
                    if step == 0 || bound_of(&v) > *h {
                        rows.push((v, *h));
                    }
                }
                if step == self.max_stop_steps {
                    // in the rest box by the stop horizon
                    for j in 0..3 {
                        let w = law.rest[i][j];
                        let mut e = [0.0; 3];
                        e[j] = 1.0;
                        let v = row_times(&e, &pow);
                        if bound_of(&v) > w {
                            rows.push((v, w));
                            rows.push((v.map(|x| -x), w));
                        }
                    }
                }
                pow = mat_mul(&m, &pow);
                if !pow.iter().flatten().all(|v| v.is_finite()) {
                    return None;
                }
            }
            out.push(ChainPolytope {
                q: ch.q,
                r: ch.r,
                a: ch.a,
                u: ch.u,
                // the translations share the circles: both from one law
                group: if i == 2 { 0 } else { i },
                rows,
                a_mat,
                b,
            });
        }
        Some(out)
    }
}
