//! The `[explicit]` section: the explicit MPC's linear problem (what a table is built for and
//! checked against when it is loaded), with its defaults and checks. It lives in the online crate,
//! which every user of a table (the hybrid controller, the builder) depends on.

use mca_model::config::{exact_array, non_negative, positive, Invalid};
use mca_model::{check_key, section};
use serde::{Deserialize, Serialize};

section! {
    /// The explicit MPC's linear problem (docs/problem.md section 3): the 8-state model without the lag, its
    /// horizon and its bounds; the tilt-rate, tilt and velocity bounds are those of `[limits]`.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct ExplicitConfig {
        /// Step `Ts_e`, s.
        pub ts_s: f64,
        /// Horizon `Np_e`, steps.
        pub horizon: i64,
        /// Weights of the specific-force error `[long, lat]`.
        #[serde(deserialize_with = "exact_array")]
        pub w_y: [f64; 2],
        /// Weight of every input.
        pub w_u: f64,
        /// Displacement bound per channel, m.
        pub s_bound_m: f64,
        /// Translational input bound, m/s^2.
        pub a_tran_bound_mps2: f64,
        /// Rotational input bound, deg/s^2.
        pub a_rot_bound_deg_s2: f64,
        /// Range of the reference parameters `r_long, r_lat` (and in 6-DoF `r_vert`) the table
        /// covers, m/s^2.
        pub reference_bound_mps2: f64,
        /// Weight of the vertical specific-force error (6-DoF: the heave block).
        pub w_y_vert: f64,
        /// Weight of the yaw-rate error, (rad/s)^-2 (6-DoF: the yaw block).
        pub w_y_yaw: f64,
        /// Range of the yaw-rate reference the table covers (6-DoF), deg/s.
        pub yaw_rate_reference_bound_deg_s: f64,
        /// `hybrid-shift`: a change of the reference since the last step above this (on any
        /// channel; the yaw rate's in rad/s) takes the explicit law's guess instead of the
        /// shifted plan, m/s^2.
        pub shift_jump_mps2: f64,
    }
}

impl Default for ExplicitConfig {
    fn default() -> Self {
        Self {
            ts_s: 0.25,
            horizon: 2,
            w_y: [1.0, 1.0],
            w_u: 1e-3,
            s_bound_m: 0.35,
            a_tran_bound_mps2: 9.81,
            a_rot_bound_deg_s2: 300.0,
            reference_bound_mps2: 6.0,
            w_y_vert: 1.0,
            w_y_yaw: 30.0,
            yaw_rate_reference_bound_deg_s: 60.0,
            shift_jump_mps2: 0.1,
        }
    }
}

/// The longest explicit horizon a configuration may ask for, steps.
pub const MAX_HORIZON: i64 = 6;

/// The bytes of the condensed problem of a horizon of `np` steps (4 inputs a step; the Hessian,
/// the parameter map and the constraint rows of every bound at every step), before any region.
pub fn condensed_bytes(np: i64) -> f64 {
    let nz = 4.0 * np as f64;
    let rows = 2.0 * (nz + 6.0 * np as f64);
    8.0 * (nz * nz + nz * 12.0 + rows * (nz + 12.0))
}

impl ExplicitConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check_key!(positive, "explicit": self.ts_s)?;
        if !(1..=MAX_HORIZON).contains(&self.horizon) {
            let bytes = condensed_bytes(self.horizon);
            let memory = if bytes > 1e9 {
                format!(
                    ", and its condensed problem alone would take {}",
                    mca_model::config::bytes(bytes)
                )
            } else {
                String::new()
            };
            return Err(Invalid::new(
                "explicit.horizon",
                self.horizon,
                &format!(
                    "must be between 1 and {MAX_HORIZON} steps: the offline build's regions and \
                     time grow about fivefold per step (seconds at 4, minutes at 6){memory}"
                ),
            ));
        }
        non_negative("explicit.w_y[0]", self.w_y[0])?;
        non_negative("explicit.w_y[1]", self.w_y[1])?;
        check_key!(positive, "explicit": self.w_u)?;
        check_key!(positive, "explicit": self.s_bound_m)?;
        check_key!(positive, "explicit": self.a_tran_bound_mps2)?;
        check_key!(positive, "explicit": self.a_rot_bound_deg_s2)?;
        check_key!(positive, "explicit": self.reference_bound_mps2)?;
        check_key!(non_negative, "explicit": self.w_y_vert)?;
        check_key!(non_negative, "explicit": self.w_y_yaw)?;
        check_key!(positive, "explicit": self.yaw_rate_reference_bound_deg_s)?;
        check_key!(non_negative, "explicit": self.shift_jump_mps2)?;
        Ok(())
    }
}
