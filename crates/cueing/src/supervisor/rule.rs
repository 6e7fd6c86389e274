//! The rule every command is checked against (see the supervisor's module docs).

// `!(v <= tol)` is meant: a NaN must fail every check
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::config::CueingConfig;
use mca_model::{Constraints, Input, PlatformModel, State, StateConstraint};

use super::braking::{chains, BrakingLaw, HEAVE_CHAIN, YAW_CHAIN};
use super::SupervisorError;

/// What a computed leg length may be off by, m, far above its rounding (a few 1e-16 m of legs
/// of a metre or two): the room [`SafetyRule::legs_on_the_way_to_stop`] keeps so that a skipped
/// leg check would have passed as computed.
const LEG_ROUNDING_M: f64 = 1e-9;

/// The rule of the module docs.
#[derive(Clone, Debug)]
pub struct SafetyRule {
    pub(super) constraints: Constraints,
    pub(super) model: PlatformModel,
    pub(super) law: BrakingLaw,
    tolerance: f64,
    stop_check: bool,
    pub(super) max_stop_steps: usize,
    /// The hexapod whose legs the rule holds too (with `nmpc.leg_limits`).
    legs: Option<mca_hexapod::Hexapod>,
}

/// Why a command is not admissible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Refusal {
    /// Not finite, or outside the input bounds.
    Input,
    /// The next state breaks a limit by this much.
    NextState(StateConstraint, f64),
    /// The braking law's rollout breaks a limit (after this many steps) or does not reach rest.
    NoWayToStop(usize),
    /// The next state's pose takes a leg out of its stroke by this much, m (with
    /// `nmpc.leg_limits`).
    Leg(f64),
}

impl SafetyRule {
    /// The rule of a (validated) configuration; an error where the braking law or the legs cannot be made.
    pub fn new(cfg: &CueingConfig) -> Result<Self, SupervisorError> {
        let law = BrakingLaw::new(cfg)?;
        Ok(Self {
            constraints: Constraints::new(&cfg.model),
            model: PlatformModel::new(&cfg.model),
            law,
            tolerance: cfg.supervisor.tolerance,
            stop_check: cfg.supervisor.stop_check,
            max_stop_steps: (cfg.supervisor.stop_horizon_s / cfg.model.platform.ts_s).ceil()
                as usize,
            legs: if cfg.nmpc.leg_limits {
                Some(
                    mca_hexapod::Hexapod::new(&cfg.hexapod)
                        .map_err(|e| SupervisorError::Hexapod(e.to_string()))?,
                )
            } else {
                None
            },
        })
    }

    /// The largest excess of a leg of `x`'s pose over its stroke, m (0 inside, or without leg
    /// limits; NaN where the pose is not finite).
    pub fn leg_excess(&self, x: &State) -> f64 {
        match &self.legs {
            Some(hex) => hex.state_leg_excess(x),
            None => 0.0,
        }
    }

    /// The braking law's rollout from `x`, all four chains together, keeps every leg in its
    /// stroke until it reaches rest (the legs couple the chains that [`Self::way_to_stop`]
    /// rolls out apart).
    ///
    /// The legs are computed at a state only where the rollout may have left the stroke since
    /// the last state they were computed at: while the [`mca_hexapod::Hexapod::state_leg_motion_bound`]
    /// from that state stays below its room to the tolerance (less 1e-9 m for rounding), every leg
    /// is inside, and the answer is the one the legs would give at every step.
    pub fn legs_on_the_way_to_stop(&self, x: &State) -> Result<(), Refusal> {
        let Some(hex) = &self.legs else {
            return Ok(());
        };
        let mut x = *x;
        let mut u = Input::zeros();
        let mut k = 0;
        // the last state whose legs were computed, and how far its legs may move before one
        // can leave its stroke by more than the tolerance, less the rounding (none yet)
        let mut anchor = x;
        let mut room = f64::NEG_INFINITY;
        while !self.law.at_rest(&x) {
            if k >= self.max_stop_steps {
                return Err(Refusal::NoWayToStop(k));
            }
            self.law.command(&x, &mut u);
            x = self.model.step(&x, &u);
            k += 1;
            if !(hex.state_leg_motion_bound(&anchor, &x) < room) {
                let legs = hex.state_legs(&x);
                if !(hex.leg_excess(&legs) <= self.tolerance) {
                    return Err(Refusal::NoWayToStop(k));
                }
                anchor = x;
                room = self.tolerance + hex.leg_room(&legs) - LEG_ROUNDING_M;
            }
        }
        Ok(())
    }

    /// The hexapod whose legs the rule holds (with `nmpc.leg_limits`).
    pub fn legs(&self) -> Option<&mca_hexapod::Hexapod> {
        self.legs.as_ref()
    }

    /// The degrees of freedom the rule holds (in 4-DoF heave and yaw are held at 0).
    pub fn dof(&self) -> mca_model::Dof {
        self.constraints.dof
    }

    /// The braking law.
    pub fn law(&self) -> &BrakingLaw {
        &self.law
    }

    /// The tolerance, in each limit's own SI unit.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Whether `x` keeps every hard state limit to the tolerance.
    pub fn inside(&self, x: &State) -> bool {
        let (v, _) = self.constraints.max_state_violation(x);
        v <= self.tolerance && self.leg_excess(x) <= self.tolerance
    }

    /// Checks `u` at `x`.
    pub fn check(&self, x: &State, u: &Input) -> Result<(), Refusal> {
        if !u.iter().all(|v| v.is_finite()) || self.constraints.max_input_violation(u) > 0.0 {
            return Err(Refusal::Input);
        }
        let x1 = self.model.step(x, u);
        let (v, c) = self.constraints.max_state_violation(&x1);
        if !(v <= self.tolerance) {
            return Err(Refusal::NextState(c, v));
        }
        let legs = self.leg_excess(&x1);
        if !(legs <= self.tolerance) {
            return Err(Refusal::Leg(legs));
        }
        if self.stop_check {
            self.way_to_stop(&x1)?;
            self.legs_on_the_way_to_stop(&x1)?;
        }
        Ok(())
    }

    /// The braking law's rollout from `x` keeps the limits until it reaches rest. The four
    /// chains evolve independently under the law; the two tilt chains are rolled out alone
    /// (their limits are their own), the two translational chains together (the circles couple
    /// them), each until it is in its part of the rest set.
    pub fn way_to_stop(&self, x: &State) -> Result<(), Refusal> {
        let tol = self.tolerance;
        let l = &self.constraints.limits;
        let b = &self.constraints.braking;
        let law = &self.law;
        let c = &law.c;
        let ch = chains();
        let max = self.max_stop_steps;
        // tilt chains
        for (i, (th, om, thb)) in [
            (1usize, (l.theta_long, l.omega_long, l.braking_theta_long)),
            (3usize, (l.theta_lat, l.omega_lat, l.braking_theta_lat)),
        ] {
            let chain = ch[i];
            let (mut q, mut r, mut a) = (x[chain.q], x[chain.r], x[chain.a]);
            let w = law.rest[i];
            let ub = law.u_bounds[chain.u];
            let od = law.omega_d[i / 2];
            let mut k = 0;
            while !(q.abs() <= w[0] && r.abs() <= w[1] && a.abs() <= w[2]) {
                if k >= max {
                    return Err(Refusal::NoWayToStop(k));
                }
                let u = law.rot_command(i / 2, [q, r, a], ub);
                [q, r, a] = c.advance([q, r, a], u);
                k += 1;
                let tb = q + b.theta_omega * r + b.theta_a * a;
                if !(th.violation(q) <= tol && om.violation(r) <= tol && thb.violation(tb) <= tol) {
                    return Err(Refusal::NoWayToStop(k));
                }
                // cruise: with the demand saturated, the tilt rate on it and the angular
                // acceleration gone (to 1e-12), every further step only moves the tilt by
                // `Ts omega` towards 0 (the command is 0 to rounding) until the demand leaves
                // saturation. The tilt, the rate and the braking tilt are linear in the tilt
                // along that stretch, so their extremes are at its two ends: the stretch is
                // skipped and its end checked (the lap's tilted states: 35 us -> a few us)
                let d = -q / law.t_theta;
                let od_q = od.clamp(d);
                if od_q != d && a.abs() <= 1e-12 && (r - od_q).abs() <= 1e-12 && r * q < 0.0 {
                    let q_b = od_q.abs() * law.t_theta;
                    let n = ((q.abs() - q_b) / (r.abs() * c.q_r)).floor() - 1.0;
                    if n >= 1.0 && n < max as f64 {
                        q += n * c.q_r * r;
                        k += n as usize;
                        let tb = q + b.theta_omega * r;
                        if !(th.violation(q) <= tol && thb.violation(tb) <= tol) {
                            return Err(Refusal::NoWayToStop(k));
                        }
                    }
                }
            }
        }
        if law.dof == mca_model::Dof::Six {
            self.heave_and_yaw_way_to_stop(x)?;
        }
        // translational chains, together
        let (lo, la) = (ch[0], ch[2]);
        let mut z = [[x[lo.q], x[lo.r], x[lo.a]], [x[la.q], x[la.r], x[la.a]]];
        let bounds = [
            (l.v_long, l.a_long_tran, law.u_bounds[lo.u]),
            (l.v_lat, l.a_lat_tran, law.u_bounds[la.u]),
        ];
        let w = law.rest[0];
        let r_disp = (l.displacement_radius + tol).powi(2);
        let r_brk = (l.braking_displacement_radius + tol).powi(2);
        let rest = |z: &[f64; 3]| z[0].abs() <= w[0] && z[1].abs() <= w[1] && z[2].abs() <= w[2];
        let mut k = 0;
        while !(rest(&z[0]) && rest(&z[1])) {
            if k >= max {
                return Err(Refusal::NoWayToStop(k));
            }
            let mut sbr = [0.0; 2];
            for (zc, (vb, ab, ub)) in z.iter_mut().zip(bounds) {
                *zc = c.advance(*zc, law.tran_command(*zc, ub));
                if !(vb.violation(zc[1]) <= tol && ab.violation(zc[2]) <= tol) {
                    return Err(Refusal::NoWayToStop(k + 1));
                }
            }
            for (sb, zc) in sbr.iter_mut().zip(&z) {
                *sb = zc[0] + law.tran.s_v * zc[1] + law.tran.s_a * zc[2];
            }
            k += 1;
            if !(z[0][0] * z[0][0] + z[1][0] * z[1][0] <= r_disp
                && sbr[0] * sbr[0] + sbr[1] * sbr[1] <= r_brk)
            {
                return Err(Refusal::NoWayToStop(k));
            }
        }
        Ok(())
    }

    /// Heave and yaw under the braking law, each alone (their limits are their own): heave
    /// drives its braking displacement down as the translations do, yaw follows its rate
    /// demand as the tilts do; each must keep its position, rate and braking quantity until it
    /// is in its part of the rest set.
    fn heave_and_yaw_way_to_stop(&self, x: &State) -> Result<(), Refusal> {
        let tol = self.tolerance;
        let l = &self.constraints.limits;
        let b = &self.constraints.braking;
        let law = &self.law;
        let c = &law.c;
        let ch = chains();
        let max = self.max_stop_steps;
        for i in [HEAVE_CHAIN, YAW_CHAIN] {
            let chain = ch[i];
            let mut z = [x[chain.q], x[chain.r], x[chain.a]];
            let w = law.rest[i];
            let ub = law.u_bounds[chain.u];
            let (qb, rb, brk, coef) = if i == HEAVE_CHAIN {
                (l.s_vert, l.v_vert, l.braking_s_vert, (b.vert_v, b.vert_a))
            } else {
                (l.psi, l.omega_yaw, l.braking_psi, (b.yaw_omega, b.yaw_a))
            };
            let mut k = 0;
            while !(z[0].abs() <= w[0] && z[1].abs() <= w[1] && z[2].abs() <= w[2]) {
                if k >= max {
                    return Err(Refusal::NoWayToStop(k));
                }
                let u = if i == HEAVE_CHAIN {
                    law.tran_command_of(&law.vert, z, ub)
                } else {
                    law.rate_command(law.yaw_d, z, ub)
                };
                z = c.advance(z, u);
                k += 1;
                let qbr = z[0] + coef.0 * z[1] + coef.1 * z[2];
                if !(qb.violation(z[0]) <= tol
                    && rb.violation(z[1]) <= tol
                    && brk.violation(qbr) <= tol)
                {
                    return Err(Refusal::NoWayToStop(k));
                }
            }
        }
        Ok(())
    }
}
