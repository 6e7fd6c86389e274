//! The classical washout baseline.
//!
//! Per channel (`c` = long or lat, reference `f_c` in m/s^2):
//!
//! - translation: `a_cmd = k_tran HP(f_c) - k_s s - k_v v` (`k_tran`: `tran_scale`), where `HP(s) = s^2 / (s^2 + 2 zeta w s + w^2)`
//!   keeps the onset of an acceleration and the feedback returns the platform to the centre;
//! - tilt coordination: the sustained part `LP(f_c)` (`LP(s) = w^2 / (s^2 + 2 zeta w s + w^2)`) is
//!   rendered by tilting, `theta_long = asin(k_tilt LP(f_long) / g)`,
//!   `theta_lat = -asin(k_tilt LP(f_lat) / (g cos theta_long))` (`k_tilt`: `tilt_scale`), followed at a tilt rate limited to a share
//!   of the thresholds (3 and 2.6 deg/s): `omega_d = clamp(k_theta (theta_d - theta), +-m omega_max)`,
//!   `a_rot_cmd = k_omega (omega_d - omega)`. With `k_omega < 1 / (4 tau)` the inner loop is
//!   overdamped, so the tilt rate does not overshoot its demand.
//!
//! Each command is then clamped into the input bounds, and the clamping is reported. The filters
//! are discretised exactly (zero-order hold) at `Ts`.

use crate::config::{CueingConfig, WashoutConfig};
use mca_model::{Constraints, Input, Output, State, LAT, LONG};
use nalgebra::{Matrix2, Matrix3, Vector2};

use crate::{Controller, StepReport, StepStatus};

/// A second-order low-pass `w^2 / (s^2 + 2 zeta w s + w^2)` in state space, discretised exactly;
/// its high-pass complement is read from the same state.
#[derive(Clone, Debug, PartialEq)]
pub struct SecondOrderFilter {
    ad: Matrix2<f64>,
    bd: Vector2<f64>,
    z: Vector2<f64>,
    omega: f64,
    zeta: f64,
}

impl SecondOrderFilter {
    /// A filter with break frequency `cutoff_hz` and damping `zeta`, stepped every `ts`.
    pub fn new(cutoff_hz: f64, zeta: f64, ts: f64) -> Self {
        let w = 2.0 * std::f64::consts::PI * cutoff_hz;
        // z = [y, y'], z' = [y', w^2 (r - y) - 2 zeta w y']; Van Loan's augmented exponential.
        let m = Matrix3::new(0.0, 1.0, 0.0, -w * w, -2.0 * zeta * w, w * w, 0.0, 0.0, 0.0) * ts;
        let e = m.exp();
        Self {
            ad: e.fixed_view::<2, 2>(0, 0).into_owned(),
            bd: e.fixed_view::<2, 1>(0, 2).into_owned(),
            z: Vector2::zeros(),
            omega: w,
            zeta,
        }
    }

    /// The low-pass output at the current state.
    pub fn low(&self) -> f64 {
        self.z[0]
    }

    /// The high-pass output `r - y - (2 zeta / w) y'` for the current input `r`.
    pub fn high(&self, r: f64) -> f64 {
        r - self.z[0] - 2.0 * self.zeta / self.omega * self.z[1]
    }

    /// Advances the state by one step with input `r` held.
    pub fn advance(&mut self, r: f64) {
        self.z = self.ad * self.z + self.bd * r;
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.z = Vector2::zeros();
    }
}

/// The classical washout controller (see the module docs).
#[derive(Clone, Debug)]
pub struct ClassicalWashout {
    params: WashoutConfig,
    constraints: Constraints,
    g: f64,
    hp: [SecondOrderFilter; 2],
    lp: [SecondOrderFilter; 2],
}

impl ClassicalWashout {
    /// The controller of a (validated) configuration.
    pub fn new(cfg: &CueingConfig) -> Self {
        let w = cfg.washout.clone();
        let ts = cfg.model.platform.ts_s;
        let hp = SecondOrderFilter::new(w.hp_cutoff_hz, w.hp_damping, ts);
        let lp = SecondOrderFilter::new(w.lp_cutoff_hz, w.lp_damping, ts);
        Self {
            params: w,
            constraints: Constraints::new(&cfg.model),
            g: cfg.model.platform.gravity_mps2,
            hp: [hp.clone(), hp],
            lp: [lp.clone(), lp],
        }
    }
}

impl Controller for ClassicalWashout {
    fn name(&self) -> &'static str {
        "washout"
    }

    fn step(&mut self, x: &State, reference: &[Output], u: &mut Input) -> StepReport {
        let r = match reference.first() {
            Some(r) if r.iter().all(|v| v.is_finite()) && x.iter().all(|v| v.is_finite()) => *r,
            _ => {
                let clamped = self.constraints.clamp_input(u);
                return StepReport::simple(StepStatus::NonFinite, clamped);
            }
        };
        let p = &self.params;
        let l = &self.constraints.limits;

        // tilt targets from the sustained part
        let sin_max_long = l.theta_long.max.abs().min(l.theta_long.min.abs()).sin();
        let theta_long_d = l.theta_long.clamp(
            (p.tilt_scale * self.lp[0].low() / self.g)
                .clamp(-sin_max_long, sin_max_long)
                .asin(),
        );
        let cos_long = x[LONG.theta].cos().max(0.5);
        let sin_max_lat = l.theta_lat.max.abs().min(l.theta_lat.min.abs()).sin();
        let theta_lat_d = l.theta_lat.clamp(
            -(p.tilt_scale * self.lp[1].low() / (self.g * cos_long))
                .clamp(-sin_max_lat, sin_max_lat)
                .asin(),
        );

        for (k, (ch, theta_d, omega_bound)) in [
            (LONG, theta_long_d, l.omega_long),
            (LAT, theta_lat_d, l.omega_lat),
        ]
        .into_iter()
        .enumerate()
        {
            u[ch.u_tran] = p.tran_scale * self.hp[k].high(r[k])
                - p.return_stiffness_1_s2 * x[ch.s]
                - p.return_damping_1_s * x[ch.v];
            let omega_d = (p.tilt_gain_1_s * (theta_d - x[ch.theta])).clamp(
                omega_bound.min * p.tilt_rate_margin,
                omega_bound.max * p.tilt_rate_margin,
            );
            u[ch.u_rot] = p.tilt_rate_gain_1_s * (omega_d - x[ch.omega]);
            self.hp[k].advance(r[k]);
            self.lp[k].advance(r[k]);
        }
        // the classical baseline cues the paper's four degrees of freedom: heave and yaw stay
        // at neutral in 6-DoF too (docs/problem.md section 7)
        u[mca_model::iu::VERT_TRAN] = 0.0;
        u[mca_model::iu::YAW_ROT] = 0.0;
        let clamped = self.constraints.clamp_input(u);
        StepReport::simple(StepStatus::Ok, clamped)
    }

    fn reset(&mut self) {
        for f in self.hp.iter_mut().chain(self.lp.iter_mut()) {
            f.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use mca_model::PlatformModel;
    use mca_scenarios::{Reference, Scenario};
    use proptest::prelude::*;

    #[test]
    fn filters_have_unit_static_gain_and_complement() {
        let mut f = SecondOrderFilter::new(0.5, 1.0, 0.01);
        for _ in 0..3000 {
            f.advance(2.0);
        }
        assert_relative_eq!(f.low(), 2.0, max_relative = 1e-9);
        assert!(f.high(2.0).abs() < 1e-8);
    }

    /// Runs the washout in closed loop and returns how many commands had to be clamped into the
    /// input bounds and the largest tilt rate relative to its threshold.
    fn closed_loop(reference: &Reference) -> (usize, f64) {
        let cfg = CueingConfig::default();
        let model = PlatformModel::new(&cfg.model);
        let cons = Constraints::new(&cfg.model);
        let mut c = ClassicalWashout::new(&cfg);
        let mut x = State::zeros();
        let mut u = Input::zeros();
        let (mut clamped, mut worst_rate) = (0usize, 0.0f64);
        for k in 0..reference.len() {
            let rep = c.step(&x, &reference.samples[k..], &mut u);
            assert_eq!(rep.status, StepStatus::Ok);
            assert!(u.iter().all(|v| v.is_finite()));
            clamped += usize::from(rep.clamped);
            worst_rate = worst_rate
                .max(x[LONG.omega].abs() / cons.limits.omega_long.max)
                .max(x[LAT.omega].abs() / cons.limits.omega_lat.max);
            x = model.step(&x, &u);
        }
        (clamped, worst_rate)
    }

    #[test]
    fn respects_command_limits_on_the_paper_test_set() {
        for s in Scenario::paper_test_set() {
            let r = s.reference(0.01).unwrap();
            let (clamped, rate) = closed_loop(&r);
            // the filters' own commands stay inside the input bounds on the paper's references
            // (the final clamp is only a guard: it never acts here)
            assert_eq!(clamped, 0, "{}: {clamped} commands clamped", s.label());
            // the tilt rate stays within its threshold (overdamped inner loop, 5% margin)
            assert!(rate <= 1.0, "{}: tilt rate {rate} of threshold", s.label());
        }
    }

    #[test]
    fn non_finite_reference_keeps_a_bounded_command() {
        let cfg = CueingConfig::default();
        let mut c = ClassicalWashout::new(&cfg);
        let mut u = mca_model::planar_input(9.0, 0.0, 0.0, 0.0);
        let rep = c.step(&State::zeros(), &[mca_model::planar(f64::NAN, 0.0)], &mut u);
        assert_eq!(rep.status, StepStatus::NonFinite);
        assert!(rep.clamped);
        assert_eq!(u[0], 5.0);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn respects_command_limits_on_random_sines(a in -12.0f64..12.0, f in 0.01f64..5.0) {
            let r = Scenario::Sine { amplitude: a, frequency_hz: f, duration_s: 8.0 }
                .reference(0.01).unwrap();
            // up to 12 m/s^2 the clamp may act; the tilt rate must stay within its threshold
            let (_, rate) = closed_loop(&r);
            prop_assert!(rate <= 1.0, "tilt rate {} of threshold", rate);
        }

        #[test]
        fn respects_command_limits_on_random_steps(a in -12.0f64..12.0) {
            let r = Scenario::Step { amplitude: a, duration_s: 8.0 }.reference(0.01).unwrap();
            // up to 12 m/s^2 the clamp may act; the tilt rate must stay within its threshold
            let (_, rate) = closed_loop(&r);
            prop_assert!(rate <= 1.0, "tilt rate {} of threshold", rate);
        }
    }
}
