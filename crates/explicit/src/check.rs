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
                    r.max_u_diff = r.max_u_diff.max(d);
                    if j < nu0 {
                        r.max_u0_diff = r.max_u0_diff.max(d);
                    }
                }
                let obj = qp.objective(&p, &u);
                r.max_objective_rel = r
                    .max_objective_rel
                    .max((obj - obj_ref).abs() / obj_ref.abs().max(1.0));
            }
            (Some(_), Lookup::Outside) => r.feasible += 1,
            (None, Lookup::Outside) => r.infeasible_outside += 1,
            (None, Lookup::Inside(_)) => {}
        }
    }
    r
}
