//! The table against the online QP at random parameters (`mca table check`).

use crate::formulation::MpQp;
use mca_table::{Lookup, Table};

/// What a comparison found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CheckReport {
    /// Parameters drawn.
    pub samples: usize,
    /// Of which the QP was feasible.
    pub feasible: usize,
    /// Feasible ones the table located in a region.
    pub feasible_inside: usize,
    /// Infeasible ones the table reported outside.
    pub infeasible_outside: usize,
    /// Largest difference of the first input.
    pub max_u0_diff: f64,
    /// Largest difference of any input.
    pub max_u_diff: f64,
    /// Largest relative difference of the objective.
    pub max_objective_rel: f64,
}

/// The largest difference of an input (m/s^2, rad/s^2) or of the relative objective that a
/// table may show against the oracle and pass (the oracle solves to about 1e-9).
pub const CHECK_TOLERANCE: f64 = 1e-6;

impl CheckReport {
    /// What failed, if anything: every feasible parameter inside a region, every infeasible one
    /// outside, and every difference within [`CHECK_TOLERANCE`] (a NaN fails).
    pub fn failures(&self) -> Vec<String> {
        let mut f = Vec::new();
        if self.feasible_inside != self.feasible {
            f.push(format!(
                "{} feasible parameters found no region",
                self.feasible - self.feasible_inside
            ));
        }
        let infeasible = self.samples - self.feasible;
        if self.infeasible_outside != infeasible {
            f.push(format!(
                "{} infeasible parameters were given a law",
                infeasible - self.infeasible_outside
            ));
        }
        for (what, v) in [
            ("first input", self.max_u0_diff),
            ("whole sequence", self.max_u_diff),
            ("objective (relative)", self.max_objective_rel),
        ] {
            if v.is_nan() || v > CHECK_TOLERANCE {
                f.push(format!(
                    "the {what} differs by {v:.3e}, beyond {CHECK_TOLERANCE:e}"
                ));
            }
        }
        f
    }
}

/// `a.max(b)` where a NaN wins (f64::max drops it, which would hide a broken law).
fn max_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Draws `samples` parameters uniformly from the box (seeded), and compares.
pub fn compare(table: &Table, qp: &MpQp, samples: usize, seed: u64) -> CheckReport {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let nu0 = table.mpc.nu();
    let mut r = CheckReport {
        samples,
        ..CheckReport::default()
    };
    let mut u = vec![0.0; table.n_u];
    for _ in 0..samples {
        let p: Vec<f64> = qp
            .param_box
            .iter()
            .map(|&(lo, hi)| lo + (hi - lo) * rnd())
            .collect();
        let look = table.evaluate(&p, &mut u);
        match (qp.solve_oracle(&p), look) {
            (Some((u_ref, obj_ref)), Lookup::Inside(_)) => {
                r.feasible += 1;
                r.feasible_inside += 1;
                for (j, (a, b)) in u.iter().zip(&u_ref).enumerate() {
                    let d = (a - b).abs();
                    r.max_u_diff = max_nan(r.max_u_diff, d);
                    if j < nu0 {
                        r.max_u0_diff = max_nan(r.max_u0_diff, d);
                    }
                }
                let obj = qp.objective(&p, &u);
                r.max_objective_rel = max_nan(
                    r.max_objective_rel,
                    (obj - obj_ref).abs() / obj_ref.abs().max(1.0),
                );
            }
            (Some(_), Lookup::Outside) => r.feasible += 1,
            (None, Lookup::Outside) => r.infeasible_outside += 1,
            // the table gives a law where no input is feasible: counted as a failure
            (None, Lookup::Inside(_)) => {}
        }
    }
    r
}
