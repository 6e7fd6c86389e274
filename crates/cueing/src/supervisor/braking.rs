//! The braking law and its rest set (see the supervisor's module docs).

// `!(v <= tol)` is meant: a NaN must fail every check
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::config::CueingConfig;
use mca_model::{Bound, ChainCoefficients, Channel, Dof, Input, State, CHANNELS, HEAVE, NU, YAW};

use super::SupervisorError;

/// One 3-state chain `q' = r, r' = a, a' = (u - a) / tau` of the model, by its indices.
#[derive(Clone, Copy, Debug)]
pub(super) struct Chain {
    pub(super) q: usize,
    pub(super) r: usize,
    pub(super) a: usize,
    pub(super) u: usize,
}

/// The six chains: surge, pitch, sway, roll, then heave and yaw (held at 0 in 4-DoF).
pub(super) fn chains() -> [Chain; 6] {
    let t = |c: Channel| Chain {
        q: c.s,
        r: c.v,
        a: c.a_tran,
        u: c.u_tran,
    };
    let rot = |c: Channel| Chain {
        q: c.theta,
        r: c.omega,
        a: c.a_rot,
        u: c.u_rot,
    };
    let of = |c: mca_model::Chain| Chain {
        q: c.q,
        r: c.r,
        a: c.a,
        u: c.u,
    };
    [
        t(CHANNELS[0]),
        rot(CHANNELS[0]),
        t(CHANNELS[1]),
        rot(CHANNELS[1]),
        of(HEAVE),
        of(YAW),
    ]
}

/// The heave chain's index in [`chains`].
pub(super) const HEAVE_CHAIN: usize = 4;
/// The yaw chain's index in [`chains`].
pub(super) const YAW_CHAIN: usize = 5;

/// The rest box `|z_j| <= w_j` of one chain under the linear closed loop `u = k' z`: each
/// state gets a third of every limit of `rows` (`g' z <= limit`), with a 10% margin, so that
/// the largest `sum_j |g' M^k e_j| w_j` over the steps `k` is at most 0.9 of the limit. An
/// error where the loop does not decay.
fn rest_box(
    c: &ChainCoefficients,
    h: f64,
    k: [f64; 3],
    rows: &[([f64; 3], f64)],
) -> Result<[f64; 3], SupervisorError> {
    // closed loop per chain (the law unclamped)
    let step = |z: [f64; 3]| c.advance(z, k[0] * z[0] + k[1] * z[1] + k[2] * z[2]);
    // m[row][j]: the largest |g_row' M^k e_j| over k
    let mut m = vec![[0.0f64; 3]; rows.len()];
    let mut decayed = [false; 3];
    for (j, dec) in decayed.iter_mut().enumerate() {
        let mut z = [0.0; 3];
        z[j] = 1.0;
        let mut steps = 0usize;
        let max_steps = ((600.0 / h) as usize).max(1000);
        loop {
            for (r, (g, _)) in rows.iter().enumerate() {
                let y = g[0] * z[0] + g[1] * z[1] + g[2] * z[2];
                m[r][j] = m[r][j].max(y.abs());
            }
            let norm = z[0].abs() + z[1].abs() + z[2].abs();
            if steps > 10 && norm < 1e-12 {
                *dec = true;
                break;
            }
            if steps >= max_steps || !norm.is_finite() {
                break;
            }
            z = step(z);
            steps += 1;
        }
    }
    if !decayed.iter().all(|d| *d) {
        return Err(SupervisorError::NoRestSet);
    }
    let mut w = [f64::INFINITY; 3];
    for (r, (_, lim)) in rows.iter().enumerate() {
        if !lim.is_finite() {
            continue;
        }
        for (j, wj) in w.iter_mut().enumerate() {
            if m[r][j] > 0.0 {
                *wj = wj.min(0.3 * lim / m[r][j]);
            }
        }
    }
    if !w.iter().all(|v| v.is_finite() && *v > 0.0) {
        return Err(SupervisorError::NoRestSet);
    }
    Ok(w)
}

/// A translational chain's braking quantity `s_br = q + s_v r + s_a a` and the law that drives
/// it down, `s_br(x+) = rho s_br(x)`: `s_br(x+) = free . (q, r, a) + gain u`.
#[derive(Clone, Copy, Debug)]
pub(super) struct TranLaw {
    pub(super) s_v: f64,
    pub(super) s_a: f64,
    pub(super) free: [f64; 3],
    pub(super) gain: f64,
}

impl TranLaw {
    fn new(c: &ChainCoefficients, s_v: f64, s_a: f64) -> Result<Self, SupervisorError> {
        let free = [1.0, c.q_r + s_v, c.q_a + s_v * c.r_a + s_a * c.a_a];
        let gain = c.q_u + s_v * c.r_u + s_a * c.a_u;
        if !(gain.abs() > 1e-12) {
            return Err(SupervisorError::NoBrakingGain);
        }
        Ok(Self {
            s_v,
            s_a,
            free,
            gain,
        })
    }

    /// Its command as a linear function of `(q, r, a)` for the decay `rho`.
    pub(super) fn gains(&self, rho: f64) -> [f64; 3] {
        let sb = [1.0, self.s_v, self.s_a];
        [
            (rho * sb[0] - self.free[0]) / self.gain,
            (rho * sb[1] - self.free[1]) / self.gain,
            (rho * sb[2] - self.free[2]) / self.gain,
        ]
    }
}

/// `v` clamped into `b`, a non-finite `v` taken as 0.
fn finite_clamp(v: f64, b: Bound) -> f64 {
    b.clamp(if v.is_finite() { v } else { 0.0 })
}

/// The smaller distance from 0 to an end of a bound (bounds contain 0, validated).
fn reach(b: Bound) -> f64 {
    (-b.min).min(b.max).max(0.0)
}

/// The braking law and its rest set (see the module docs).
#[derive(Clone, Debug)]
pub struct BrakingLaw {
    pub(super) c: ChainCoefficients,
    /// The translations' braking quantity and law.
    pub(super) tran: TranLaw,
    /// One-step decay factor of `s_br`.
    pub(super) rho: f64,
    pub(super) t_theta: f64,
    pub(super) t_omega: f64,
    /// The lag `tau`: `omega + tau a_rot` is the tilt rate the chain settles at with no command.
    pub(super) tau: f64,
    /// Tilt-rate demand bounds per channel (long, lat).
    pub(super) omega_d: [Bound; 2],
    pub(super) u_bounds: [Bound; NU],
    /// Rest-set half-widths per chain (order of [`chains`]) and state (q, r, a); heave's and
    /// yaw's zero in 4-DoF (held at 0).
    pub(super) rest: [[f64; 3]; 6],
    /// The degrees of freedom cued: in 4-DoF the law holds heave and yaw at 0.
    pub(super) dof: Dof,
    /// Heave's braking quantity and law (6-DoF).
    pub(super) vert: TranLaw,
    /// Yaw's rate demand bounds (6-DoF).
    pub(super) yaw_d: Bound,
}

impl BrakingLaw {
    /// The law of a (validated) configuration; an error where it has no gain or its linear
    /// closed loop does not decay (a configuration the supervisor cannot protect).
    pub fn new(cfg: &CueingConfig) -> Result<Self, SupervisorError> {
        let sv = &cfg.supervisor;
        let h = cfg.model.platform.ts_s;
        let c = ChainCoefficients::new(h, cfg.model.platform.lag_tau_s);
        let bc = mca_model::BrakingCoefficients::new(&cfg.model.braking);
        let limits = cfg.model.limits();
        let tran = TranLaw::new(&c, bc.s_v, bc.s_a)?;
        let dof = cfg.model.dof();
        let vert = match dof {
            Dof::Four => tran,
            Dof::Six => TranLaw::new(&c, bc.vert_v, bc.vert_a)?,
        };
        let share = sv.brake_tilt_rate_share;
        let mut law = Self {
            c,
            tran,
            rho: (-sv.brake_rate_1_s * h).exp(),
            t_theta: sv.brake_tilt_time_s,
            t_omega: sv.brake_tilt_rate_time_s,
            tau: cfg.model.platform.lag_tau_s,
            omega_d: [
                limits.omega_long.scaled(share),
                limits.omega_lat.scaled(share),
            ],
            u_bounds: limits.u,
            rest: [[0.0; 3]; 6],
            dof,
            vert,
            yaw_d: limits.omega_yaw.scaled(share),
        };
        // the rest set, per chain: the linear closed loop z+ = M z and the quantities it must
        // keep, y = g' z, with their limits
        let ch = chains();
        let circle = limits
            .displacement_radius
            .min(limits.braking_displacement_radius)
            / std::f64::consts::SQRT_2;
        for (i, chain) in ch.iter().take(4).enumerate() {
            let tran = i % 2 == 0;
            let lat = i >= 2;
            let ub = limits.u[chain.u];
            // the law's command as a linear function of (q, r, a)
            let k = if tran {
                law.tran.gains(law.rho)
            } else {
                law.rate_gains()
            };
            // rows: q, r, a, braking quantity, command, tilt-rate demand (rotational)
            let (bq, br, ba, bb, bd) = if tran {
                let v = if lat { limits.v_lat } else { limits.v_long };
                let a = if lat {
                    limits.a_lat_tran
                } else {
                    limits.a_long_tran
                };
                (circle, reach(v), reach(a), circle, f64::INFINITY)
            } else {
                let (th, om, thb, od) = if lat {
                    (
                        limits.theta_lat,
                        limits.omega_lat,
                        limits.braking_theta_lat,
                        law.omega_d[1],
                    )
                } else {
                    (
                        limits.theta_long,
                        limits.omega_long,
                        limits.braking_theta_long,
                        law.omega_d[0],
                    )
                };
                (reach(th), reach(om), f64::INFINITY, reach(thb), reach(od))
            };
            let braking_row = if tran {
                [1.0, law.tran.s_v, law.tran.s_a]
            } else {
                [1.0, bc.theta_omega, bc.theta_a]
            };
            let rows: [([f64; 3], f64); 6] = [
                ([1.0, 0.0, 0.0], bq),
                ([0.0, 1.0, 0.0], br),
                ([0.0, 0.0, 1.0], ba),
                (braking_row, bb),
                (k, reach(ub)),
                ([-1.0 / law.t_theta, 0.0, 0.0], bd),
            ];
            law.rest[i] = rest_box(&c, h, k, &rows)?;
        }
        if dof == Dof::Six {
            // heave: a translation of its own braking quantity and limits (no circle, no state
            // bound on its acceleration: its command's bound keeps it)
            let k = vert.gains(law.rho);
            let ub = limits.u[HEAVE.u];
            let rows = [
                ([1.0, 0.0, 0.0], reach(limits.s_vert)),
                ([0.0, 1.0, 0.0], reach(limits.v_vert)),
                ([1.0, vert.s_v, vert.s_a], reach(limits.braking_s_vert)),
                (k, reach(ub)),
            ];
            law.rest[HEAVE_CHAIN] = rest_box(&c, h, k, &rows)?;
            // yaw: a rotation that follows its rate demand, as the tilts
            let k = law.rate_gains();
            let ub = limits.u[YAW.u];
            let rows = [
                ([1.0, 0.0, 0.0], reach(limits.psi)),
                ([0.0, 1.0, 0.0], reach(limits.omega_yaw)),
                ([1.0, bc.yaw_omega, bc.yaw_a], reach(limits.braking_psi)),
                (k, reach(ub)),
                ([-1.0 / law.t_theta, 0.0, 0.0], reach(law.yaw_d)),
            ];
            law.rest[YAW_CHAIN] = rest_box(&c, h, k, &rows)?;
        }
        Ok(law)
    }

    /// The rate-demand law's command as a linear function of `(q, r, a)` where its demand is
    /// not saturated: `u = (-q / T_theta - r - tau a) / T_omega`.
    pub(super) fn rate_gains(&self) -> [f64; 3] {
        [
            -1.0 / (self.t_theta * self.t_omega),
            -1.0 / self.t_omega,
            -self.tau / self.t_omega,
        ]
    }

    /// The translational command at `[s, v, a_tran]`: `s_br(x+) = rho s_br(x)`, clamped into `ub`.
    pub(super) fn tran_command(&self, z: [f64; 3], ub: Bound) -> f64 {
        self.tran_command_of(&self.tran, z, ub)
    }

    /// The command of the translational law `t` at `[q, r, a]`, clamped into `ub`.
    pub(super) fn tran_command_of(&self, t: &TranLaw, [q, r, a]: [f64; 3], ub: Bound) -> f64 {
        let sb = q + t.s_v * r + t.s_a * a;
        let free = t.free[0] * q + t.free[1] * r + t.free[2] * a;
        finite_clamp((self.rho * sb - free) / t.gain, ub)
    }

    /// The rate-demand command at `[q, r, a]` for the demand bounds `od`, clamped into `ub`.
    pub(super) fn rate_command(&self, od: Bound, [q, r, a]: [f64; 3], ub: Bound) -> f64 {
        let d = od.clamp(-q / self.t_theta);
        finite_clamp((d - (r + self.tau * a)) / self.t_omega, ub)
    }

    /// The tilt command of channel `ch` (0 long, 1 lat) at `[theta, omega, a_rot]`, clamped into
    /// `ub`.
    pub(super) fn rot_command(&self, ch: usize, z: [f64; 3], ub: Bound) -> f64 {
        self.rate_command(self.omega_d[ch], z, ub)
    }

    /// The braking command at `x` (heave and yaw 0 in 4-DoF).
    pub fn command(&self, x: &State, u: &mut Input) {
        for (i, ch) in chains().iter().enumerate() {
            let z = [x[ch.q], x[ch.r], x[ch.a]];
            let ub = self.u_bounds[ch.u];
            u[ch.u] = match (i, self.dof) {
                (HEAVE_CHAIN | YAW_CHAIN, Dof::Four) => 0.0,
                (HEAVE_CHAIN, Dof::Six) => self.tran_command_of(&self.vert, z, ub),
                (YAW_CHAIN, Dof::Six) => self.rate_command(self.yaw_d, z, ub),
                _ if i % 2 == 0 => self.tran_command(z, ub),
                _ => self.rot_command(i / 2, z, ub),
            };
        }
    }

    /// Whether `x` lies in the rest set.
    pub fn at_rest(&self, x: &State) -> bool {
        chains()
            .iter()
            .zip(&self.rest)
            .all(|(ch, w)| x[ch.q].abs() <= w[0] && x[ch.r].abs() <= w[1] && x[ch.a].abs() <= w[2])
    }

    /// The rest set's half-widths per chain (`s, v, a_tran` long, `theta, omega, a_rot` long,
    /// then lat, then heave's and yaw's: zero in 4-DoF, where they are held at 0), for
    /// inspection.
    pub fn rest_set(&self) -> [[f64; 3]; 6] {
        self.rest
    }
}
