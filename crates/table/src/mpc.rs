//! The linear MPC a table solves: `x+ = A x + B u`, `y = C x + D u`, cost
//! `sum_{k<N} (y_k - r)' W_y (y_k - r) + u_k' W_u u_k`, bounds on `x_1..x_N` and on the inputs,
//! parameter `p = [x_0, r]` in a box. A table file carries the problem it was built from, so that
//! a file built for another configuration is refused. (Condensing and solving it is the offline
//! crate's, `mca-explicit`.)

use mca_model::ModelConfig;

use crate::config::ExplicitConfig;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// A linear MPC (see the module docs). Bounds are `(min, max)`; `None` for an unbounded state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearMpc {
    /// State matrix (nx x nx).
    pub a: DMatrix<f64>,
    /// Input matrix (nx x nu).
    pub b: DMatrix<f64>,
    /// Output matrix (ny x nx).
    pub c: DMatrix<f64>,
    /// Feedthrough (ny x nu).
    pub d: DMatrix<f64>,
    /// Horizon `N`.
    pub horizon: usize,
    /// Output-error weights (diagonal of `W_y`).
    pub w_y: Vec<f64>,
    /// Input weights (diagonal of `W_u`).
    pub w_u: Vec<f64>,
    /// Bounds of each state on `x_1..x_N`.
    pub x_bounds: Vec<Option<(f64, f64)>>,
    /// Bounds of each input.
    pub u_bounds: Vec<(f64, f64)>,
    /// The parameter box the table covers: states, then references.
    pub param_box: Vec<(f64, f64)>,
}

impl LinearMpc {
    /// A key of the whole problem (its postcard encoding's checksum): equal problems have
    /// equal keys, so a table built for one is found again by it (the CLI's cache).
    pub fn key(&self) -> u64 {
        mca_model::checksum::fnv1a(&postcard::to_allocvec(self).unwrap_or_default())
    }

    /// The paper's 8-state problem (docs/problem.md section 3) from the platform's sections and
    /// `[explicit]`.
    pub fn paper(cfg: &ModelConfig, e: &ExplicitConfig) -> Self {
        let h = e.ts_s;
        let g = cfg.platform.gravity_mps2;
        let mut a = DMatrix::identity(8, 8);
        let mut b = DMatrix::zeros(8, 4);
        // per channel: [omega, theta, v, s], inputs [a_tran, a_rot]
        for ch in 0..2 {
            let (o, t, v, s) = (4 * ch, 4 * ch + 1, 4 * ch + 2, 4 * ch + 3);
            let (ut, ur) = (2 * ch, 2 * ch + 1);
            a[(t, o)] = h;
            a[(s, v)] = h;
            b[(o, ur)] = h;
            b[(t, ur)] = h * h / 2.0;
            b[(v, ut)] = h;
            b[(s, ut)] = h * h / 2.0;
        }
        let mut c = DMatrix::zeros(2, 8);
        let mut d = DMatrix::zeros(2, 4);
        c[(0, 1)] = g;
        c[(1, 5)] = -g;
        d[(0, 0)] = 1.0;
        d[(1, 2)] = 1.0;
        let l = cfg.limits();
        let sb = (-e.s_bound_m, e.s_bound_m);
        let x_bounds = vec![
            Some((l.omega_long.min, l.omega_long.max)),
            Some((l.theta_long.min, l.theta_long.max)),
            Some((l.v_long.min, l.v_long.max)),
            Some(sb),
            Some((l.omega_lat.min, l.omega_lat.max)),
            Some((l.theta_lat.min, l.theta_lat.max)),
            Some((l.v_lat.min, l.v_lat.max)),
            Some(sb),
        ];
        let at = e.a_tran_bound_mps2;
        let ar = e.a_rot_bound_deg_s2.to_radians();
        let u_bounds = vec![(-at, at), (-ar, ar), (-at, at), (-ar, ar)];
        let rb = e.reference_bound_mps2;
        let mut param_box: Vec<(f64, f64)> =
            x_bounds.iter().map(|b| b.unwrap_or((-1.0, 1.0))).collect();
        param_box.push((-rb, rb));
        param_box.push((-rb, rb));
        Self {
            a,
            b,
            c,
            d,
            horizon: e.horizon.max(1) as usize,
            w_y: e.w_y.to_vec(),
            w_u: vec![e.w_u; 4],
            x_bounds,
            u_bounds,
            param_box,
        }
    }

    /// Number of states.
    pub fn nx(&self) -> usize {
        self.a.nrows()
    }

    /// Number of inputs.
    pub fn nu(&self) -> usize {
        self.b.ncols()
    }

    /// Number of outputs (and references).
    pub fn ny(&self) -> usize {
        self.c.nrows()
    }
}
