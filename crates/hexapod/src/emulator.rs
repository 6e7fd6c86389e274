//! The emulator plant: what the paper's E2M emulator stands for.
//!
//! The controller's commands drive the 12-state model, as on the model plant; between two
//! control steps the model's state is followed at `substeps` nodes (its exact solution under the
//! held command), the inverse kinematics of the pose it commands ([`Hexapod::mca_pose`]) gives
//! each node's commanded leg lengths, and each leg's servo ([`Servo`]) follows them after the
//! transport delay, between its end-stops and under its velocity and acceleration limits. The
//! achieved pose is the forward kinematics of the servos' lengths (from the last pose), its
//! velocity and acceleration those of the servos' rates ([`Hexapod::motion_of_legs`]), and the
//! specific force felt is that of the achieved motion at the head, in full 3-D
//! ([`Hexapod::head_specific_force`]).
//!
//! The controller sees the model's state (the motion it commanded), not the achieved one: the
//! MCA plans on its own model, as an MCA in front of a motion system does; the achieved force
//! measures what the actuators cost.

use mca_model::config::Invalid;
use mca_model::{Input, PlatformModel, State};
use nalgebra::Vector3;

use crate::config::EmulatorConfig;
use crate::kinematics::{Hexapod, LegRates, Motion, Pose};
use crate::servo::{LegLimits, LegState, Servo};

/// The largest `2 pi servo_hz Ts / substeps` an emulator accepts.
pub const MAX_W_DT: f64 = 0.2;

/// What the emulator achieved at a sample time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmulatorSample {
    /// The six leg lengths, m.
    pub legs: [f64; 6],
    /// The achieved motion (`None` where the forward kinematics failed).
    pub motion: Option<Motion>,
    /// The specific force at the head in the head frame `[x, y, z]`, m/s^2 (NaN where the
    /// forward kinematics failed).
    pub force: Vector3<f64>,
    /// End-stop strikes during the step that led here, all legs.
    pub hits: u32,
}

/// The emulator's running state.
#[derive(Clone, Debug)]
pub struct Emulator {
    hex: Hexapod,
    servo: Servo,
    limits: LegLimits,
    g: f64,
    /// The model over the time from a step's start to each node `1..=substeps` (its exact
    /// solution there under the held command).
    nodes: Vec<PlatformModel>,
    /// Commanded legs at the last `delay + 1` nodes (a ring; `head` is the oldest).
    ring: Vec<[f64; 6]>,
    head: usize,
    /// The delayed command at the last node.
    delayed: [f64; 6],
    legs: [LegState; 6],
    pose: Pose,
    hits_step: u32,
    hits_per_leg: [u64; 6],
    fk_failures: u64,
}

impl Emulator {
    /// An emulator at rest at the pose of `x0`, for control steps of `ts` s, the model's lag
    /// `tau` s and gravity `g`.
    pub fn new(
        hex: &Hexapod,
        cfg: &EmulatorConfig,
        ts: f64,
        tau: f64,
        g: f64,
        x0: &State,
    ) -> Result<Self, Invalid> {
        cfg.validate()?;
        let n = cfg.substeps as usize;
        let dt = ts / n as f64;
        let delay = (cfg.delay_ms * 1e-3 / dt).round() as usize;
        // the command is linear between nodes: its kinks excite the servo's acceleration by
        // about `(w dt)^2` of the command's (measured: 2.7e-4 m/s^2 of leg acceleration at
        // w dt = 0.063, 1.2e-2 at 0.63), which the specific force at the head carries
        let w_dt = 2.0 * std::f64::consts::PI * cfg.servo_hz * dt;
        if w_dt > MAX_W_DT {
            return Err(Invalid::new(
                "emulator.substeps",
                cfg.substeps,
                &format!(
                    "is too few for emulator.servo_hz = {}: 2 pi servo_hz Ts / substeps is {w_dt:.3}, at most {MAX_W_DT}",
                    cfg.servo_hz
                ),
            ));
        }
        let pose = hex.mca_pose(x0);
        let legs0 = hex.legs(&pose);
        let limits = LegLimits {
            min: hex.leg_min,
            max: hex.leg_max,
            velocity: if cfg.saturate {
                hex.leg_velocity_max
            } else {
                f64::INFINITY
            },
            acceleration: if cfg.saturate {
                hex.leg_acceleration_max
            } else {
                f64::INFINITY
            },
        };
        Ok(Self {
            hex: hex.clone(),
            servo: Servo::new(cfg.servo_hz, cfg.servo_damping, dt),
            limits,
            g,
            nodes: (1..=n)
                .map(|j| PlatformModel::with_step(j as f64 * dt, tau, g))
                .collect(),
            ring: vec![legs0; delay + 1],
            head: 0,
            delayed: legs0,
            legs: legs0.map(|l| LegState {
                length: l,
                ..LegState::default()
            }),
            pose,
            hits_step: 0,
            hits_per_leg: [0; 6],
            fk_failures: 0,
        })
    }

    /// The hexapod.
    pub fn hexapod(&self) -> &Hexapod {
        &self.hex
    }

    /// The legs' servo states.
    pub fn leg_states(&self) -> &[LegState; 6] {
        &self.legs
    }

    /// End-stop strikes so far, per leg.
    pub fn hits_per_leg(&self) -> [u64; 6] {
        self.hits_per_leg
    }

    /// Samples whose forward kinematics failed so far.
    pub fn fk_failures(&self) -> u64 {
        self.fk_failures
    }

    /// What is achieved now: the legs, the achieved motion and the specific force at the head.
    pub fn sample(&mut self) -> EmulatorSample {
        let legs = self.legs.map(|s| s.length);
        let rates = LegRates {
            velocity: self.legs.map(|s| s.velocity),
            acceleration: self.legs.map(|s| s.acceleration),
        };
        let motion = match self.hex.motion_of_legs(&legs, &rates, &self.pose) {
            Ok(m) => {
                self.pose = m.pose;
                Some(m)
            }
            Err(_) => {
                // the pose stays the last one found, the next sample starts from it
                self.fk_failures += 1;
                None
            }
        };
        EmulatorSample {
            legs,
            force: motion.map_or(Vector3::repeat(f64::NAN), |m| {
                self.hex.head_specific_force(&m, self.g)
            }),
            motion,
            hits: self.hits_step,
        }
    }

    /// Follows the model from `x` under the held command `u` over one control step.
    pub fn advance(&mut self, x: &State, u: &Input) {
        self.hits_step = 0;
        for node in &self.nodes {
            let c = self.hex.legs(&self.hex.mca_pose(&node.step(x, u)));
            // the ring holds the last delay + 1 nodes: the oldest is the delayed command
            self.ring[self.head] = c;
            self.head = (self.head + 1) % self.ring.len();
            let out = self.ring[self.head];
            for (i, leg) in self.legs.iter_mut().enumerate() {
                if self.servo.step(leg, self.delayed[i], out[i], &self.limits) {
                    self.hits_step += 1;
                    self.hits_per_leg[i] += 1;
                }
            }
            self.delayed = out;
        }
    }
}
