//! The supervisor's safe table: an explicit MPC on the controller's own model (each chain's
//! actuator lag at the control step) whose first move puts the next state inside the braking
//! law's polyhedral viable set, one [`ChainPolytope`] per chain. Wherever the table has a region
//! its law's first move is admissible by construction: the next state lies in the product of the
//! polytopes, from which the braking law's rollout keeps every limit and comes to rest (the
//! supervisor's module docs, `viable`); the rule still checks it.
//!
//! The problem, over the parameter `p = [x (the model's states), r (one reference per output)]`:
//!
//! ```text
//! min  sum_{k=1}^{N} (C x_k - r)' W_y (C x_k - r) + x_k' W_x x_k  +  w_u (|u_0|^2 + |u_1|^2)
//! s.t. x_1 = A x_0 + B u_0,   x_k = A x_{k-1} + B u_1  (k >= 2)     (u_1 held: two moves)
//!      x_1 in the polytopes,  u_0, u_1 in the input bounds
//! ```
//!
//! with `C` the outputs linearised at neutral and `W_x` a washout of the translations' position
//! and rate. Only `x_1` is constrained: the law is used one step at a time, and `x_1` inside the
//! polytopes makes the next step's problem feasible again (the braking law's linear command keeps
//! each polytope), so the table, once entered, stays usable while the plant follows the model.

use mca_table::{ChainPolytope, LinearMpc, SafeTable};
use nalgebra::{DMatrix, DVector};

use crate::formulation::MpQp;
use crate::lp::{maximize, LpResult};

/// The safe table's cost and horizon.
#[derive(Clone, Debug, PartialEq)]
struct SafeSettings {
    /// The prediction's steps `N` (of the model's step).
    horizon_steps: usize,
    /// Output-error weights, one per output.
    w_y: Vec<f64>,
    /// Input weight.
    w_u: f64,
    /// The references' bound per output (the table's parameter box).
    reference_bound: Vec<f64>,
}

/// `p` without the rows that the others imply (LPs over the chain's three states). A first pass
/// keeps a row only where the rows kept so far do not imply it (a row implied by some of the
/// rows is implied by all: the LPs are against the few kept, not the thousands given); a second
/// drops the kept rows that the other kept rows imply.
pub fn prune(p: &ChainPolytope) -> ChainPolytope {
    let implied = |g: &[f64; 3], h: f64, others: &mut dyn Iterator<Item = &([f64; 3], f64)>| {
        let mut a = Vec::new();
        let mut b = Vec::new();
        for (gj, hj) in others {
            a.extend_from_slice(gj);
            b.push(*hj);
        }
        // the row itself relaxed a little, so that the LP is bounded where the others are not
        a.extend_from_slice(g);
        b.push(h + 1e-6 * h.abs().max(1.0));
        match maximize(g, &a, &b) {
            LpResult::Optimal { value, .. } => value <= h + 1e-9 * h.abs().max(1.0),
            _ => false,
        }
    };
    let mut keep: Vec<([f64; 3], f64)> = Vec::new();
    for (g, h) in &p.rows {
        if keep.len() < 3 || !implied(g, *h, &mut keep.iter()) {
            keep.push((*g, *h));
        }
    }
    let mut i = 0;
    while i < keep.len() {
        let (g, h) = keep[i];
        let redundant = implied(
            &g,
            h,
            &mut keep
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, r)| r),
        );
        if redundant {
            keep.remove(i);
        } else {
            i += 1;
        }
    }
    ChainPolytope {
        rows: keep,
        ..p.clone()
    }
}

/// The safe problem of the module docs: its descriptor (dimensions, model, weights, bounds and
/// parameter box; it is never condensed) and its mpQP, for the chains `sets` (pruned or not) and
/// `i`'s weights, outputs, bounds and the states the table covers (wider than the polytopes,
/// whose chains the supervisor then brakes).
fn problem(sets: &[ChainPolytope], i: &Inputs) -> (LinearMpc, MpQp) {
    let (washout, c, u_bounds, state_box, s) = (
        &i.washout,
        &i.c,
        &i.u_bounds[..],
        &i.state_box[..],
        &i.settings,
    );
    let nx = state_box.len();
    let nu = u_bounds.len();
    let ny = c.nrows();
    let np = nx + ny;
    let nuu = 2 * nu;
    let n = s.horizon_steps.max(1);
    let mut a = DMatrix::identity(nx, nx);
    let mut b = DMatrix::zeros(nx, nu);
    let mut wx = DVector::zeros(nx);
    for (p, w) in sets.iter().zip(washout) {
        let idx = [p.q, p.r, p.a];
        for (i, &si) in idx.iter().enumerate() {
            for (j, &sj) in idx.iter().enumerate() {
                a[(si, sj)] = p.a_mat[i][j];
            }
            b[(si, p.u)] = p.b[i];
        }
        wx[p.q] = w[0];
        wx[p.r] = w[1];
    }
    let wy = DMatrix::from_diagonal(&DVector::from_vec(s.w_y.clone()));
    let wxm = DMatrix::from_diagonal(&wx);
    // x_k = E_k x_0 + F_k U
    let mut e = DMatrix::<f64>::identity(nx, nx);
    let mut f = DMatrix::<f64>::zeros(nx, nuu);
    let mut h = DMatrix::zeros(nuu, nuu);
    let mut fp = DMatrix::zeros(nuu, np);
    for k in 1..=n {
        e = &a * &e;
        f = &a * &f;
        let col = if k == 1 { 0 } else { nu };
        let mut fv = f.view_mut((0, col), (nx, nu));
        fv += &b;
        // output residual C x_k - r = [C E_k, -I] p + C F_k U
        let mut ep = DMatrix::zeros(ny, np);
        ep.view_mut((0, 0), (ny, nx)).copy_from(&(c * &e));
        for i in 0..ny {
            ep[(i, nx + i)] = -1.0;
        }
        let cf = c * &f;
        h += cf.transpose() * &wy * &cf * 2.0 + f.transpose() * &wxm * &f * 2.0;
        let mut xp = DMatrix::zeros(nx, np);
        xp.view_mut((0, 0), (nx, nx)).copy_from(&e);
        fp += cf.transpose() * &wy * &ep * 2.0 + f.transpose() * &wxm * &xp * 2.0;
    }
    for i in 0..nuu {
        h[(i, i)] += 2.0 * s.w_u;
    }
    // constraints: the inputs' bounds on both moves (x_1's polytopes are the projection's)
    let mut g_rows: Vec<(Vec<f64>, f64, Vec<f64>)> = Vec::new();
    for mv in 0..2 {
        for (i, &(lo, hi)) in u_bounds.iter().enumerate() {
            let mut gr = vec![0.0; nuu];
            gr[mv * nu + i] = 1.0;
            g_rows.push((gr.clone(), hi, vec![0.0; np]));
            g_rows.push((gr.iter().map(|v| -v).collect(), -lo, vec![0.0; np]));
        }
    }
    let m = g_rows.len();
    // the parameter box: the states', the references' bounds
    let mut param_box = state_box.to_vec();
    param_box.extend(std::iter::repeat_n((-1.0, 1.0), ny));
    for (i, rb) in s.reference_bound.iter().enumerate().take(ny) {
        param_box[nx + i] = (-rb, *rb);
    }
    let qp = MpQp {
        h: (h.clone() + h.transpose()) * 0.5,
        f: fp,
        f0: DVector::zeros(nuu),
        g: DMatrix::from_fn(m, nuu, |r, cc| g_rows[r].0[cc]),
        w: DVector::from_iterator(m, g_rows.iter().map(|r| r.1)),
        s: DMatrix::from_fn(m, np, |r, cc| g_rows[r].2[cc]),
        param_box: param_box.clone(),
    };
    let desc = LinearMpc {
        a,
        b,
        c: c.clone(),
        d: DMatrix::zeros(ny, nu),
        horizon: 2,
        w_y: s.w_y.clone(),
        w_u: vec![s.w_u; nu],
        x_bounds: vec![None; nx],
        u_bounds: u_bounds.to_vec(),
        param_box,
    };
    (desc, qp)
}

/// Builds the safe table: the polytopes pruned, the problem solved for every parameter, the
/// whole build's wall time in its metadata.
fn build(sets: &[ChainPolytope], i: &Inputs) -> SafeTable {
    let start = std::time::Instant::now();
    let pruned: Vec<ChainPolytope> = sets.iter().map(prune).collect();
    let (desc, qp) = problem(&pruned, i);
    let solved = crate::mpqp::solve(&qp, &mut |_| {});
    let mut table = crate::assemble::assemble(&desc, &solved, 0.0);
    table.meta.build_ms = start.elapsed().as_secs_f64() * 1e3;
    SafeTable {
        table,
        sets: pruned,
    }
}

/// The safe table's prediction: 0.5 s at the control step.
pub const HORIZON_STEPS: usize = 50;
/// Its input weight.
pub const W_U: f64 = 1e-3;
/// Its washout weights of a translation's position and rate.
pub const WASHOUT: [f64; 2] = [1.0, 0.1];

/// The safe problem of a model on its chains' polytopes `sets` (surge, pitch, sway, roll, then
/// in 6-DoF heave and yaw, as the supervisor makes them): the outputs linearised at neutral, the
/// cost's output weights, [`WASHOUT`] on the translations (surge, sway, heave; the tilts and
/// yaw are the cue), [`W_U`], [`HORIZON_STEPS`], references up to `force_bound` (m/s^2) and
/// pi rad/s of yaw rate, every state inside the limits.
pub fn problem_for_model(
    cfg: &mca_model::ModelConfig,
    sets: &[ChainPolytope],
    force_bound: f64,
) -> (LinearMpc, MpQp) {
    problem(sets, &Inputs::of(cfg, sets, force_bound))
}

/// The safe table of [`problem_for_model`], its polytopes pruned.
pub fn for_model(
    cfg: &mca_model::ModelConfig,
    sets: &[ChainPolytope],
    force_bound: f64,
) -> SafeTable {
    build(sets, &Inputs::of(cfg, sets, force_bound))
}

/// What [`problem`] takes, for a model: the washout's weights `(position, rate)` of each chain in
/// `W_x`, the outputs' linearisation `c` (`ny x nx`), every input's bounds, the states the table
/// covers.
struct Inputs {
    washout: Vec<[f64; 2]>,
    c: DMatrix<f64>,
    u_bounds: Vec<(f64, f64)>,
    state_box: Vec<(f64, f64)>,
    settings: SafeSettings,
}

impl Inputs {
    fn of(cfg: &mca_model::ModelConfig, sets: &[ChainPolytope], force_bound: f64) -> Self {
        let dof = cfg.dof();
        let (nx, ny) = (dof.nx(), dof.ny());
        let jac = mca_model::PlatformModel::new(cfg).output_jacobian(&mca_model::State::zeros());
        let c = DMatrix::from_fn(ny, nx, |i, j| jac[(i, j)]);
        let l = cfg.limits();
        let u_bounds: Vec<(f64, f64)> =
            l.u.iter()
                .take(sets.len())
                .map(|b| (b.min, b.max))
                .collect();
        let washout: Vec<[f64; 2]> = (0..sets.len())
            .map(|i| if i % 2 == 0 { WASHOUT } else { [0.0, 0.0] })
            .collect();
        let w = &cfg.cost;
        let mut w_y = w.w_f.to_vec();
        let mut reference_bound = vec![force_bound; 2];
        if ny == 4 {
            w_y.extend([w.w_f_vert, w.w_omega_yaw]);
            reference_bound.extend([force_bound, std::f64::consts::PI]);
        }
        // every state inside the limits: positions and rates by their bounds (the displacement
        // by the circle), accelerations by their bounds or, without one, by three times the
        // command's (the lag keeps an acceleration within the bounds of the command it
        // follows; the polytopes reach further)
        let mut state_box = vec![(-1.0, 1.0); nx];
        let r = l.displacement_radius;
        for p in sets {
            let ub = l.u[p.u];
            let reach = ub.min.abs().max(ub.max.abs());
            let (q, rate, acc) = match p.u {
                mca_model::iu::LONG_TRAN => ((-r, r), l.v_long, Some(l.a_long_tran)),
                mca_model::iu::LAT_TRAN => ((-r, r), l.v_lat, Some(l.a_lat_tran)),
                mca_model::iu::LONG_ROT => {
                    ((l.theta_long.min, l.theta_long.max), l.omega_long, None)
                }
                mca_model::iu::LAT_ROT => ((l.theta_lat.min, l.theta_lat.max), l.omega_lat, None),
                mca_model::iu::VERT_TRAN => ((l.s_vert.min, l.s_vert.max), l.v_vert, None),
                _ => ((l.psi.min, l.psi.max), l.omega_yaw, None),
            };
            state_box[p.q] = q;
            state_box[p.r] = (rate.min, rate.max);
            state_box[p.a] = acc.map_or((-3.0 * reach, 3.0 * reach), |a| (a.min, a.max));
        }
        Self {
            washout,
            c,
            u_bounds,
            state_box,
            settings: SafeSettings {
                horizon_steps: HORIZON_STEPS,
                w_y,
                w_u: W_U,
                reference_bound,
            },
        }
    }
}
