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

    /// The problem a configuration's table solves: [`Self::paper`] in 4-DoF, [`Self::six_dof`]
    /// in 6-DoF.
    pub fn of(cfg: &ModelConfig, e: &ExplicitConfig) -> Self {
        match cfg.dof() {
            mca_model::Dof::Four => Self::paper(cfg, e),
            mca_model::Dof::Six => Self::six_dof(cfg, e),
        }
    }

    /// The 6-DoF problem: the paper's 8 states and 4 inputs, then heave `[v_vert, s_vert]` and
    /// yaw `[omega_yaw, psi]` (double integrators at `Ts_e`, no lag, as the paper's channels),
    /// inputs `a_vert`, `a_yaw`, outputs `f_vert - g = a_vert` and the yaw rate `omega_yaw`.
    /// The four chains are coupled by nothing: the table's blocks are surge-pitch,
    /// sway-roll, heave and yaw. Parameters: the 12 states, then `r_long, r_lat, r_vert,
    /// r_yaw`.
    pub fn six_dof(cfg: &ModelConfig, e: &ExplicitConfig) -> Self {
        let p = Self::paper(cfg, e);
        let h = e.ts_s;
        let mut a = DMatrix::identity(12, 12);
        a.view_mut((0, 0), (8, 8)).copy_from(&p.a);
        let mut b = DMatrix::zeros(12, 6);
        b.view_mut((0, 0), (8, 4)).copy_from(&p.b);
        // heave: states 8 (v), 9 (s), input 4; yaw: states 10 (omega), 11 (psi), input 5
        for (r, q, u) in [(8, 9, 4), (10, 11, 5)] {
            a[(q, r)] = h;
            b[(r, u)] = h;
            b[(q, u)] = h * h / 2.0;
        }
        let mut c = DMatrix::zeros(4, 12);
        c.view_mut((0, 0), (2, 8)).copy_from(&p.c);
        c[(3, 10)] = 1.0;
        let mut d = DMatrix::zeros(4, 6);
        d.view_mut((0, 0), (2, 4)).copy_from(&p.d);
        d[(2, 4)] = 1.0;
        let l = cfg.limits();
        let mut x_bounds = p.x_bounds.clone();
        x_bounds.extend([
            Some((l.v_vert.min, l.v_vert.max)),
            Some((l.s_vert.min, l.s_vert.max)),
            Some((l.omega_yaw.min, l.omega_yaw.max)),
            Some((l.psi.min, l.psi.max)),
        ]);
        let mut u_bounds = p.u_bounds.clone();
        u_bounds.extend([(l.u[4].min, l.u[4].max), (l.u[5].min, l.u[5].max)]);
        let mut param_box: Vec<(f64, f64)> =
            x_bounds.iter().map(|b| b.unwrap_or((-1.0, 1.0))).collect();
        let rb = e.reference_bound_mps2;
        let yb = e.yaw_rate_reference_bound_deg_s.to_radians();
        param_box.extend([(-rb, rb), (-rb, rb), (-rb, rb), (-yb, yb)]);
        let mut w_y = p.w_y.clone();
        w_y.extend([e.w_y_vert, e.w_y_yaw]);
        Self {
            a,
            b,
            c,
            d,
            horizon: p.horizon,
            w_y,
            w_u: vec![e.w_u; 6],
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
