//! The cueing crate's sections: `[washout]` (the classical baseline), `[supervisor]` and
//! `[guard]` (the safety layer between every controller and the platform), with their defaults and
//! checks.

use mca_model::config::{in_range, non_negative, positive, Invalid};
use mca_model::{check_key, section};
use serde::{Deserialize, Serialize};

section! {
    /// The classical washout baseline: a second-order high-pass on the translational channel with a
    /// return-to-centre feedback, and low-pass tilt coordination limited to the tilt-rate thresholds.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct WashoutConfig {
        /// Break frequency of the translational high-pass, Hz.
        pub hp_cutoff_hz: f64,
        /// Damping ratio of the translational high-pass.
        pub hp_damping: f64,
        /// Return-to-centre stiffness `k_s` in `a_cmd = a_hp - k_s s - k_v v`, 1/s^2.
        pub return_stiffness_1_s2: f64,
        /// Return-to-centre damping `k_v`, 1/s.
        pub return_damping_1_s: f64,
        /// Break frequency of the tilt-coordination low-pass, Hz.
        pub lp_cutoff_hz: f64,
        /// Damping ratio of the tilt-coordination low-pass.
        pub lp_damping: f64,
        /// Gain from tilt error to tilt-rate demand, 1/s.
        pub tilt_gain_1_s: f64,
        /// Gain from tilt-rate error to commanded angular acceleration, 1/s.
        pub tilt_rate_gain_1_s: f64,
        /// Share (0..1] of the tilt-rate threshold the tilt-rate demand is limited to.
        pub tilt_rate_margin: f64,
        /// Gain [0, 1] on the high-passed reference the translation renders (1: all of it).
        pub tran_scale: f64,
        /// Gain [0, 1] on the low-passed reference the tilt renders (1: all of it).
        pub tilt_scale: f64,
    }
}

section! {
    /// The safety supervisor between every controller and the platform (`mca_cueing::supervisor`).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct SupervisorConfig {
        /// How far a state may lie outside a hard limit and still count as inside, in the limit's
        /// own SI unit (m, rad, rad/s, m/s, m/s^2).
        pub tolerance: f64,
        /// Whether a run starts engaged (`true`, the paper's figures) or idle, engaging at once
        /// through the ramp.
        pub start_engaged: bool,
        /// The engaging ramp: the reference fades in from 0 over this time, s.
        pub engage_s: f64,
        /// A reference that has not updated for longer than this washes out, s.
        pub stale_s: f64,
        /// A reference that has been invalid (non-finite) for longer than this washes out, s.
        pub invalid_s: f64,
        /// Consecutive steps on the `previous-plan` or `brake` rung that wash out.
        pub max_fallbacks: i64,
        /// A parked platform engages again after this long of valid, live input (valid
        /// throughout, fresh on at least `engage_fresh_share` of its steps and on the step that
        /// engages; 0: stays parked), s.
        pub reengage_s: f64,
        /// The share of fresh steps over the last `reengage_s` that engages a parked platform
        /// (a lossy, jittery but live stream leaves some steps without a fresh sample).
        pub engage_fresh_share: f64,
        /// Engaged, a share of fresh steps over the last `reengage_s` below this washes out (a
        /// stream too thin to follow); below `engage_fresh_share`, for the hysteresis.
        pub hold_fresh_share: f64,
        /// A washout for stale input that the input ends within this long, with a reference
        /// continuous across the drop-out, goes back to engaged without parking (0: never), s.
        pub resume_s: f64,
        /// The largest change of the reference across a drop-out that still counts as
        /// continuous for `resume_s`, m/s^2.
        pub resume_jump_mps2: f64,
        /// Whether a command must also leave the braking law a way to rest inside the limits
        /// (checked by rolling the law out from the next state); `false`: the next state only.
        pub stop_check: bool,
        /// The longest rollout of the braking law that the check allows, s.
        pub stop_horizon_s: f64,
        /// Braking law: decay rate of the braking displacement, 1/s.
        pub brake_rate_1_s: f64,
        /// Braking law: tilt to tilt-rate demand time constant, s.
        pub brake_tilt_time_s: f64,
        /// Braking law: tilt-rate error to angular acceleration time constant, s.
        pub brake_tilt_rate_time_s: f64,
        /// Braking law: share of the tilt-rate limits the tilt-rate demand stays within.
        pub brake_tilt_rate_share: f64,
        /// Where the explicit table's law is refused, the table rung sends it blended toward
        /// the braking law, `u_brake + a (u_table - u_brake)` with the largest `a` down to 1/16
        /// that the rule accepts, before the previous plan (`false`: the table's law as it is
        /// or not at all).
        pub table_blend: bool,
        /// Where the previous plan's input is refused, the previous-plan rung sends it
        /// blended toward the braking law the same way, before the braking law alone (`false`:
        /// the plan's input as it is or not at all).
        pub plan_blend: bool,
        /// Before the explicit table's rung, the safe table's: an explicit MPC on the model's
        /// own chains whose first move is projected into the braking law's polyhedral viable
        /// set, admissible by construction where it has a region (built by the host that
        /// links the mpQP solver, the `mca` command; none elsewhere).
        pub safe_table: bool,
    }
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            tolerance: 1e-3,
            start_engaged: true,
            engage_s: 1.0,
            stale_s: 0.1,
            invalid_s: 0.1,
            max_fallbacks: 50,
            reengage_s: 2.0,
            engage_fresh_share: 0.5,
            hold_fresh_share: 0.2,
            resume_s: 1.0,
            resume_jump_mps2: 1.0,
            stop_check: true,
            stop_horizon_s: 30.0,
            table_blend: true,
            plan_blend: true,
            safe_table: true,
            brake_rate_1_s: 1.0,
            brake_tilt_time_s: 1.0,
            brake_tilt_rate_time_s: 0.01,
            brake_tilt_rate_share: 0.8,
        }
    }
}

section! {
    /// The guard on the reference samples, before any controller sees them.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct GuardConfig {
        /// Plausible bound of a reference sample (2 g; beyond it a sample is clipped), m/s^2.
        pub max_mps2: f64,
        /// Largest change of a sample per second (a larger jump is limited), m/s^3.
        pub max_rate_mps3: f64,
        /// A non-finite sample is replaced by the last valid one for this long, then decays, s.
        pub hold_s: f64,
        /// Time constant of the decay to zero after the hold, s.
        pub decay_s: f64,
        /// Anti-alias first-order low-pass of the reference (0: off), Hz.
        pub lowpass_hz: f64,
        /// Plausible bound of a yaw-rate reference sample (6-DoF; beyond it clipped), deg/s.
        pub max_yaw_rate_deg_s: f64,
        /// Largest change of a yaw-rate sample per second (6-DoF; a larger jump is limited),
        /// deg/s^2.
        pub max_yaw_accel_deg_s2: f64,
    }
}

impl Default for GuardConfig {
    fn default() -> Self {
        Self {
            max_mps2: 2.0 * 9.81,
            max_rate_mps3: 500.0,
            hold_s: 0.05,
            decay_s: 0.2,
            lowpass_hz: 0.0,
            max_yaw_rate_deg_s: 180.0,
            max_yaw_accel_deg_s2: 3600.0,
        }
    }
}

impl Default for WashoutConfig {
    fn default() -> Self {
        Self {
            // `mca washout tune --samples 300 --seed 1` (config/paper.toml's section says so;
            // the values tuned on multi-event alone are config/washout-classic.toml)
            hp_cutoff_hz: 0.08651,
            hp_damping: 1.139,
            return_stiffness_1_s2: 11.07,
            return_damping_1_s: 7.38,
            lp_cutoff_hz: 3.0,
            lp_damping: 1.0,
            tilt_gain_1_s: 3.403,
            tilt_rate_gain_1_s: 20.0,
            tilt_rate_margin: 0.95,
            tran_scale: 0.04156,
            tilt_scale: 0.4788,
        }
    }
}

impl WashoutConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check_key!(positive, "washout": self.hp_cutoff_hz)?;
        check_key!(positive, "washout": self.hp_damping)?;
        check_key!(non_negative, "washout": self.return_stiffness_1_s2)?;
        check_key!(non_negative, "washout": self.return_damping_1_s)?;
        check_key!(positive, "washout": self.lp_cutoff_hz)?;
        check_key!(positive, "washout": self.lp_damping)?;
        check_key!(positive, "washout": self.tilt_gain_1_s)?;
        check_key!(positive, "washout": self.tilt_rate_gain_1_s)?;
        check_key!(positive, "washout": self.tilt_rate_margin)?;
        check_key!(in_range, "washout": self.tran_scale, 0.0, 1.0, "")?;
        check_key!(in_range, "washout": self.tilt_scale, 0.0, 1.0, "")?;
        if self.tilt_rate_margin > 1.0 {
            return Err(Invalid::new(
                "washout.tilt_rate_margin",
                self.tilt_rate_margin,
                "must be at most 1",
            ));
        }
        Ok(())
    }
}

/// The largest `supervisor.tolerance` accepted (1 cm, 0.57 deg): beyond it "inside the limits"
/// means little.
pub const MAX_TOLERANCE: f64 = 1e-2;

/// A `supervisor.tolerance` above this is accepted with a warning
/// ([`SupervisorConfig::warnings`]).
pub const WARN_TOLERANCE: f64 = 1e-3;

impl SupervisorConfig {
    /// What a valid but doubtful configuration is told.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.tolerance > WARN_TOLERANCE {
            w.push(format!(
                "supervisor.tolerance = {}: the limits hold only to {} in their own units (1 mm, \
                 1e-3 rad at the default {WARN_TOLERANCE:e}); every figure is checked against it",
                mca_model::config::num(self.tolerance),
                mca_model::config::num(self.tolerance)
            ));
        }
        w
    }

    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check_key!(
            in_range,
            "supervisor": self.tolerance,
            0.0,
            MAX_TOLERANCE,
            "(SI units)"
        )?;
        check_key!(in_range, "supervisor": self.engage_s, 0.0, 600.0, "s")?;
        check_key!(in_range, "supervisor": self.stale_s, 0.0, 60.0, "s")?;
        check_key!(in_range, "supervisor": self.invalid_s, 0.0, 60.0, "s")?;
        if !(1..=1_000_000).contains(&self.max_fallbacks) {
            return Err(Invalid::new(
                "supervisor.max_fallbacks",
                self.max_fallbacks,
                "must be between 1 and 1000000 steps",
            ));
        }
        check_key!(in_range, "supervisor": self.reengage_s, 0.0, 3600.0, "s")?;
        check_key!(in_range, "supervisor": self.engage_fresh_share, 0.01, 1.0, "")?;
        check_key!(in_range, "supervisor": self.hold_fresh_share, 0.0, 1.0, "")?;
        if self.hold_fresh_share >= self.engage_fresh_share {
            return Err(Invalid::new(
                "supervisor.hold_fresh_share",
                self.hold_fresh_share,
                "must be below supervisor.engage_fresh_share (the hysteresis between engaging and \
                 washing out)",
            ));
        }
        check_key!(in_range, "supervisor": self.resume_s, 0.0, 60.0, "s")?;
        check_key!(in_range, "supervisor": self.resume_jump_mps2, 0.0, 100.0, "m/s^2")?;
        check_key!(in_range, "supervisor": self.stop_horizon_s, 0.1, 600.0, "s")?;
        check_key!(in_range, "supervisor": self.brake_rate_1_s, 0.01, 100.0, "1/s")?;
        check_key!(in_range, "supervisor": self.brake_tilt_time_s, 0.01, 100.0, "s")?;
        check_key!(in_range, "supervisor": self.brake_tilt_rate_time_s, 0.01, 100.0, "s")?;
        check_key!(in_range, "supervisor": self.brake_tilt_rate_share, 0.01, 1.0, "")?;
        Ok(())
    }
}

impl GuardConfig {
    /// Checks every value for a platform step of `ts_s` (the low-pass must lie below its Nyquist
    /// frequency); the first refusal names its key.
    pub fn validate(&self, ts_s: f64) -> Result<(), Invalid> {
        check_key!(positive, "guard": self.max_mps2)?;
        check_key!(positive, "guard": self.max_rate_mps3)?;
        check_key!(positive, "guard": self.max_yaw_rate_deg_s)?;
        check_key!(positive, "guard": self.max_yaw_accel_deg_s2)?;
        check_key!(in_range, "guard": self.hold_s, 0.0, 60.0, "s")?;
        check_key!(in_range, "guard": self.decay_s, 1e-3, 60.0, "s")?;
        check_key!(non_negative, "guard": self.lowpass_hz)?;
        if self.lowpass_hz > 0.0 && self.lowpass_hz >= 0.5 / ts_s {
            return Err(Invalid::new(
                "guard.lowpass_hz",
                self.lowpass_hz,
                "must lie below the Nyquist frequency 1 / (2 platform.ts_s)",
            ));
        }
        Ok(())
    }
}

/// What the controllers and the supervisor are built from: the platform's sections, those of the
/// solvers they wrap (owned by their crates) and this crate's own. The whole file hands them
/// over (`mca_config::Config::cueing`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CueingConfig {
    /// `[platform]`, `[limits]`, `[braking]`, `[cost]`.
    pub model: mca_model::ModelConfig,
    /// `[nmpc]`.
    pub nmpc: mca_implicit::NmpcConfig,
    /// `[explicit]`.
    pub explicit: mca_table::ExplicitConfig,
    /// `[washout]`.
    pub washout: WashoutConfig,
    /// `[supervisor]`.
    pub supervisor: SupervisorConfig,
    /// `[guard]`.
    pub guard: GuardConfig,
    /// `[hexapod]` (the NMPC's leg rows, with `nmpc.leg_limits`).
    pub hexapod: mca_hexapod::HexapodConfig,
}

impl CueingConfig {
    /// The NMPC's horizon as a count.
    pub fn horizon(&self) -> usize {
        self.nmpc.horizon()
    }
}
