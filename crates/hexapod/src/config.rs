//! `[hexapod]` (the platform's geometry and leg limits) and `[emulator]` (the leg servos of the
//! emulator plant), defaulted and checked here.

use mca_model::config::{in_range, positive, Invalid};
use mca_model::{check_key, section};
use serde::{Deserialize, Serialize};

section! {
    /// The 6-6 Stewart-Gough platform under the cockpit. The default is a mid-size
    /// driving-simulator hexapod (DAVSi's geometry is not public: a choice, docs/hexapod.md).
    /// Frames are ISO 8855 (x forward, y left, z up); the base frame's origin is the centre of the
    /// lower joint plane, the platform frame's the centre of the upper joint plane.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct HexapodConfig {
        /// Radius of the base joints' circle, m.
        pub base_radius_m: f64,
        /// Half-angle of each base joint pair about its centre (pairs about 0, 120, 240 deg), deg.
        pub base_half_angle_deg: f64,
        /// Radius of the platform joints' circle, m.
        pub platform_radius_m: f64,
        /// Half-angle of each platform joint pair about its centre (pairs about 60, 180, 300
        /// deg), deg.
        pub platform_half_angle_deg: f64,
        /// Height of the upper joint plane above the lower one at the neutral pose, m.
        pub neutral_height_m: f64,
        /// Stroke of each leg, centred on the neutral leg length, m.
        pub stroke_m: f64,
        /// Largest leg speed, m/s.
        pub leg_velocity_max_mps: f64,
        /// Largest leg acceleration, m/s^2.
        pub leg_acceleration_max_mps2: f64,
        /// Height of the motion reference point (the driver's head) above the upper joint plane, m.
        pub head_height_m: f64,
    }
}

impl Default for HexapodConfig {
    fn default() -> Self {
        Self {
            base_radius_m: 1.2,
            base_half_angle_deg: 12.0,
            platform_radius_m: 0.8,
            platform_half_angle_deg: 8.0,
            neutral_height_m: 1.0,
            stroke_m: 0.65,
            leg_velocity_max_mps: 0.7,
            leg_acceleration_max_mps2: 10.0,
            head_height_m: 1.0,
        }
    }
}

impl HexapodConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check_key!(positive, "hexapod": self.base_radius_m)?;
        check_key!(in_range, "hexapod": self.base_half_angle_deg, 0.0, 59.0, "deg")?;
        check_key!(positive, "hexapod": self.platform_radius_m)?;
        check_key!(in_range, "hexapod": self.platform_half_angle_deg, 0.0, 59.0, "deg")?;
        check_key!(positive, "hexapod": self.neutral_height_m)?;
        check_key!(positive, "hexapod": self.stroke_m)?;
        check_key!(positive, "hexapod": self.leg_velocity_max_mps)?;
        check_key!(positive, "hexapod": self.leg_acceleration_max_mps2)?;
        check_key!(in_range, "hexapod": self.head_height_m, -10.0, 10.0, "m")?;
        Ok(())
    }
}

section! {
    /// The emulator plant (`--plant emulator`): each leg a second-order servo with a transport
    /// delay, velocity and acceleration saturation and end-stops, driven by the inverse
    /// kinematics of the pose the 12-state model commands.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct EmulatorConfig {
        /// Natural frequency of each leg's servo, Hz.
        pub servo_hz: f64,
        /// Damping ratio of each leg's servo.
        pub servo_damping: f64,
        /// Transport delay from command to servo (rounded to whole substeps), ms.
        pub delay_ms: f64,
        /// Servo integration substeps per control step (the command is interpolated linearly
        /// between them; `2 pi servo_hz Ts / substeps` must stay at most 0.2).
        pub substeps: u32,
        /// Saturate each leg's velocity and acceleration at `[hexapod]`'s limits (false: an ideal
        /// servo; the end-stops always hold).
        pub saturate: bool,
    }
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self {
            servo_hz: 12.0,
            servo_damping: 0.7,
            delay_ms: 10.0,
            substeps: 10,
            saturate: true,
        }
    }
}

impl EmulatorConfig {
    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check_key!(in_range, "emulator": self.servo_hz, 1e-3, 1e4, "Hz")?;
        check_key!(in_range, "emulator": self.servo_damping, 1e-3, 10.0, "")?;
        check_key!(in_range, "emulator": self.delay_ms, 0.0, 1000.0, "ms")?;
        if !(1..=10_000).contains(&self.substeps) {
            return Err(Invalid::new(
                "emulator.substeps",
                self.substeps,
                "must be between 1 and 10000",
            ));
        }
        Ok(())
    }
}
