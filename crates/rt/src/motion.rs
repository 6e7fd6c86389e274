//! The motion computer that `mca emulator` runs: the hexapod's legs as servos behind the state
//! machine of a Moog-like motion base, on a clock of its own.
//!
//! # States
//!
//! `idle` (settled `settle_m` below neutral) `-> engaging` (an engage command: a smooth rise to
//! neutral over `engage_s`, reported as the Moog's `standby`) `-> engaged` (new-position and
//! DOF-mode commands move the head to the commanded pose) `-> parking` (a park command: a smooth
//! descent from the last commanded pose to settled over `park_s`) `-> idle`.
//!
//! A fault latches its bit in the latched-fault word and parks the platform the same way
//! (state `fault-1`); a reset command at rest clears it back to idle. The faults:
//! - watchdog: no command for longer than `watchdog_ms` while engaging or engaged;
//! - command range: a pose with a value not finite or outside the single-axis envelope;
//! - envelope: a pose inside it with a leg beyond its stroke;
//! - invalid frame: a packet from the host that is not a command.
//!
//! The commanded pose is the head's (the motion reference point, `[hexapod] head_height_m`
//! above the upper joint plane) relative to neutral, the MCA's own degrees of freedom; each
//! servo step's commanded legs are its inverse kinematics, the servos are `[emulator]`'s, and the
//! feedback pose is the forward kinematics of the servos' lengths.

use mca_hexapod::servo::{LegLimits, LegState, Servo};
use mca_hexapod::workspace::{head_pose, single_axis_reach, Dof};
use mca_hexapod::{EmulatorConfig, Hexapod, Pose};
use mca_model::config::Invalid;
use nalgebra::Vector3;

use crate::config::MotionComputerConfig;
use crate::packet::moog::{fault, state, Word};
use crate::packet::Dofs;

/// The machine's phase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// Settled, waiting for an engage command.
    Idle,
    /// Rising from the pose `from` since `since` (s of the machine's clock).
    Engaging {
        /// Where the rise began.
        from: Dofs,
        /// When.
        since: f64,
    },
    /// Following the commands.
    Engaged,
    /// Descending to settled.
    Parking {
        /// Where the descent began.
        from: Dofs,
        /// When.
        since: f64,
    },
    /// A latched fault: descending to settled, then resting until a reset.
    Fault {
        /// Where the descent began.
        from: Dofs,
        /// When.
        since: f64,
    },
}

impl Phase {
    /// The Moog machine-state value reported.
    pub fn state_word(&self) -> u32 {
        match self {
            Self::Idle => state::IDLE,
            Self::Engaging { .. } => state::STANDBY,
            Self::Engaged => state::ENGAGED,
            Self::Parking { .. } => state::PARKING,
            Self::Fault { .. } => state::FAULT1,
        }
    }

    /// The name written in logs.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Engaging { .. } => "engaging",
            Self::Engaged => "engaged",
            Self::Parking { .. } => "parking",
            Self::Fault { .. } => "fault",
        }
    }
}

/// What the machine answers with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MachineFeedback {
    /// The Moog machine state.
    pub state: u32,
    /// The latched faults.
    pub faults: u32,
    /// The head's pose relative to neutral, from the forward kinematics of the legs.
    pub dofs: Dofs,
    /// The legs, m.
    pub legs: [f64; 6],
}

/// What a motion computer accepts: every degree of freedom finite and inside its single-axis
/// reach, and every leg inside its stroke.
#[derive(Clone, Debug)]
pub struct Envelope {
    hex: Hexapod,
    /// `(negative, positive)` reach of each of `[x, y, z, roll, pitch, yaw]` alone.
    pub reach: [(f64, f64); 6],
}

impl Envelope {
    /// The envelope of a hexapod.
    pub fn new(hex: &Hexapod) -> Self {
        // `Dof::ALL` is in the order of `Dofs`: x, y, z, roll, pitch, yaw
        let reach = Dof::ALL.map(|d| single_axis_reach(hex, d));
        Self {
            hex: hex.clone(),
            reach,
        }
    }

    /// Why a pose is refused: `COMMAND_RANGE` (not finite, or outside the single-axis reach)
    /// or `ENVELOPE` (a leg beyond its stroke).
    pub fn check(&self, d: &Dofs) -> Result<(), u32> {
        for (v, (lo, hi)) in d.q.iter().zip(&self.reach) {
            if !(v.is_finite() && *v >= -lo && *v <= *hi) {
                return Err(fault::COMMAND_RANGE);
            }
        }
        if !self.hex.in_stroke(&self.hex.legs(&pose_of(&self.hex, d))) {
            return Err(fault::ENVELOPE);
        }
        Ok(())
    }

    /// `d`, pulled toward neutral until [`Self::check`] accepts it (bisection on the scale, to
    /// 1e-4 of it; a pose not finite becomes neutral); the flag says whether it had to be.
    pub fn pull_inside(&self, d: &Dofs) -> (Dofs, bool) {
        if self.check(d).is_ok() {
            return (*d, false);
        }
        if !d.q.iter().all(|v| v.is_finite()) {
            return (Dofs::default(), true);
        }
        let scaled = |s: f64| Dofs {
            q: d.q.map(|v| v * s),
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        while hi - lo > 1e-4 {
            let m = 0.5 * (lo + hi);
            if self.check(&scaled(m)).is_ok() {
                lo = m;
            } else {
                hi = m;
            }
        }
        (scaled(lo), true)
    }
}

/// The motion computer (see the module docs).
#[derive(Clone, Debug)]
pub struct MotionComputer {
    hex: Hexapod,
    cfg: MotionComputerConfig,
    servo: Servo,
    limits: LegLimits,
    dt: f64,
    time: f64,
    legs: [LegState; 6],
    fk_guess: Pose,
    phase: Phase,
    faults: u32,
    target: Dofs,
    settled: Dofs,
    envelope: Envelope,
    last_command: f64,
    /// End-stop strikes.
    pub end_stop_hits: u64,
    /// Commands refused (range or envelope).
    pub refused: u64,
}

/// A smooth blend from 0 to 1 over `[0, 1]`.
fn blend(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    0.5 - 0.5 * (std::f64::consts::PI * s).cos()
}

fn lerp(a: &Dofs, b: &Dofs, s: f64) -> Dofs {
    Dofs {
        q: std::array::from_fn(|i| a.q[i] + (b.q[i] - a.q[i]) * s),
    }
}

/// The head's pose of degrees of freedom relative to neutral.
pub fn pose_of(hex: &Hexapod, d: &Dofs) -> Pose {
    let [x, y, z, roll, pitch, yaw] = d.q;
    head_pose(hex, Vector3::new(x, y, z), [roll, pitch, yaw])
}

/// The degrees of freedom relative to neutral of a pose (the inverse of [`pose_of`]).
pub fn dofs_of(hex: &Hexapod, p: &Pose) -> Dofs {
    let head = p.position + p.rotation() * hex.head - hex.head_position(&hex.neutral_pose());
    Dofs {
        q: [head.x, head.y, head.z, p.roll, p.pitch, p.yaw],
    }
}

impl MotionComputer {
    /// A machine at rest, settled, idle.
    pub fn new(
        hex: &Hexapod,
        emu: &EmulatorConfig,
        cfg: &MotionComputerConfig,
    ) -> Result<Self, Invalid> {
        emu.validate()?;
        cfg.validate()?;
        let dt = 1.0 / cfg.servo_rate_hz;
        let w_dt = 2.0 * std::f64::consts::PI * emu.servo_hz * dt;
        if w_dt > mca_hexapod::emulator::MAX_W_DT {
            return Err(Invalid::new(
                "motion_computer.servo_rate_hz",
                cfg.servo_rate_hz,
                &format!("is too low for emulator.servo_hz = {}", emu.servo_hz),
            ));
        }
        let settled = Dofs {
            q: [0.0, 0.0, -cfg.settle_m, 0.0, 0.0, 0.0],
        };
        let pose = pose_of(hex, &settled);
        let legs0 = hex.legs(&pose);
        if !hex.in_stroke(&legs0) {
            return Err(Invalid::new(
                "motion_computer.settle_m",
                cfg.settle_m,
                "puts a leg beyond its stroke",
            ));
        }
        let envelope = Envelope::new(hex);
        let saturate = |v: f64| if emu.saturate { v } else { f64::INFINITY };
        Ok(Self {
            hex: hex.clone(),
            cfg: cfg.clone(),
            servo: Servo::new(emu.servo_hz, emu.servo_damping, dt),
            limits: LegLimits {
                min: hex.leg_min,
                max: hex.leg_max,
                velocity: saturate(hex.leg_velocity_max),
                acceleration: saturate(hex.leg_acceleration_max),
            },
            dt,
            time: 0.0,
            legs: legs0.map(|l| LegState {
                length: l,
                ..LegState::default()
            }),
            fk_guess: pose,
            phase: Phase::Idle,
            faults: 0,
            target: settled,
            settled,
            envelope,
            last_command: 0.0,
            end_stop_hits: 0,
            refused: 0,
        })
    }

    /// The hexapod.
    pub fn hexapod(&self) -> &Hexapod {
        &self.hex
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The latched faults.
    pub fn faults(&self) -> u32 {
        self.faults
    }

    /// The machine's clock, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// What it accepts.
    pub fn envelope(&self) -> &Envelope {
        &self.envelope
    }

    /// The pose commanded now (the target, or the rise's or descent's point).
    pub fn commanded(&self) -> Dofs {
        let neutral = Dofs::default();
        match self.phase {
            Phase::Idle => self.settled,
            Phase::Engaging { from, since } => lerp(
                &from,
                &neutral,
                blend((self.time - since) / self.cfg.engage_s),
            ),
            Phase::Engaged => self.target,
            Phase::Parking { from, since } | Phase::Fault { from, since } => lerp(
                &from,
                &self.settled,
                blend((self.time - since) / self.cfg.park_s),
            ),
        }
    }

    fn at_rest(&self) -> bool {
        match self.phase {
            Phase::Parking { since, .. } | Phase::Fault { since, .. } => {
                self.time - since >= self.cfg.park_s
                    && self.legs.iter().all(|l| l.velocity.abs() < 1e-3)
            }
            _ => true,
        }
    }

    /// Latches `bit` and parks.
    pub fn latch(&mut self, bit: u32) {
        self.faults |= bit;
        if !matches!(self.phase, Phase::Fault { .. }) {
            self.phase = Phase::Fault {
                from: self.commanded(),
                since: self.time,
            };
        }
    }

    /// A command from the host, at the machine's current time.
    pub fn command(&mut self, word: Word, dofs: &Dofs) {
        self.last_command = self.time;
        match word {
            Word::Engage if self.phase == Phase::Idle => {
                self.phase = Phase::Engaging {
                    from: self.settled,
                    since: self.time,
                };
            }
            Word::Park if matches!(self.phase, Phase::Engaging { .. } | Phase::Engaged) => {
                self.phase = Phase::Parking {
                    from: self.commanded(),
                    since: self.time,
                };
            }
            Word::Reset if matches!(self.phase, Phase::Fault { .. }) && self.at_rest() => {
                self.phase = Phase::Idle;
                self.faults = 0;
            }
            Word::NewPosition | Word::DofMode if self.phase == Phase::Engaged => {
                match self.envelope.check(dofs) {
                    Ok(()) => self.target = *dofs,
                    Err(bit) => {
                        self.refused += 1;
                        self.latch(bit);
                    }
                }
            }
            // a word out of its state, or one selecting a mode this machine does not model:
            // accepted, no motion
            _ => {}
        }
    }

    /// The host was heard at time `t` (s of the machine's clock, possibly ahead of its servos:
    /// a command read before [`Self::advance_to`] caught up with the wall clock), for the
    /// watchdog.
    pub fn heard(&mut self, t: f64) {
        self.last_command = self.last_command.max(t);
    }

    /// A packet from the host that is not a command.
    pub fn invalid_frame(&mut self) {
        self.latch(fault::INVALID_FRAME);
    }

    /// Runs the servos (and the watchdog, and the phases' ends) up to time `t`, s.
    pub fn advance_to(&mut self, t: f64) {
        while self.time + self.dt <= t {
            let c0 = self.hex.legs(&pose_of(&self.hex, &self.commanded()));
            self.time += self.dt;
            if matches!(self.phase, Phase::Engaging { .. } | Phase::Engaged)
                && (self.time - self.last_command) * 1e3 > self.cfg.watchdog_ms
            {
                self.latch(fault::WATCHDOG);
            }
            let c1 = self.hex.legs(&pose_of(&self.hex, &self.commanded()));
            for (i, leg) in self.legs.iter_mut().enumerate() {
                if self.servo.step(leg, c0[i], c1[i], &self.limits) {
                    self.end_stop_hits += 1;
                }
            }
            match self.phase {
                Phase::Engaging { since, .. } if self.time - since >= self.cfg.engage_s => {
                    self.phase = Phase::Engaged;
                    self.target = Dofs::default();
                }
                Phase::Parking { .. } if self.at_rest() => self.phase = Phase::Idle,
                _ => {}
            }
        }
    }

    /// The machine's answer: its state, latched faults, and the achieved pose and legs.
    pub fn feedback(&mut self) -> MachineFeedback {
        let legs = self.legs.map(|l| l.length);
        if let Ok(p) = self.hex.forward(&legs, &self.fk_guess) {
            self.fk_guess = p;
        }
        MachineFeedback {
            state: self.phase.state_word(),
            faults: self.faults,
            dofs: dofs_of(&self.hex, &self.fk_guess),
            legs,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mca_hexapod::HexapodConfig;

    fn machine() -> MotionComputer {
        let hex = Hexapod::new(&HexapodConfig::default()).unwrap();
        MotionComputer::new(
            &hex,
            &EmulatorConfig::default(),
            &MotionComputerConfig::default(),
        )
        .unwrap()
    }

    /// Commands `word` with `dofs` every `period` s up to `until`.
    fn drive(m: &mut MotionComputer, word: Word, dofs: &Dofs, period: f64, until: f64) {
        while m.time() < until {
            m.command(word, dofs);
            let t = m.time() + period;
            m.advance_to(t);
        }
    }

    #[test]
    fn dofs_and_poses_invert_each_other() {
        let hex = Hexapod::new(&HexapodConfig::default()).unwrap();
        let d = Dofs {
            q: [0.1, -0.05, 0.02, 0.05, -0.08, 0.1],
        };
        let back = dofs_of(&hex, &pose_of(&hex, &d));
        for i in 0..6 {
            assert!((back.q[i] - d.q[i]).abs() < 1e-12, "{i}: {back:?}");
        }
    }

    #[test]
    fn engages_follows_and_parks() {
        let mut m = machine();
        assert_eq!(m.feedback().state, state::IDLE);
        let neutral = Dofs::default();
        drive(&mut m, Word::Engage, &neutral, 1.0 / 60.0, 0.5);
        assert_eq!(m.feedback().state, state::STANDBY);
        drive(&mut m, Word::NewPosition, &neutral, 1.0 / 60.0, 2.5);
        assert_eq!(m.feedback().state, state::ENGAGED);
        let target = Dofs {
            q: [0.1, 0.05, 0.0, 0.02, -0.03, 0.0],
        };
        drive(&mut m, Word::NewPosition, &target, 1.0 / 60.0, 4.5);
        let fb = m.feedback();
        assert_eq!(fb.faults, 0);
        for i in 0..6 {
            assert!((fb.dofs.q[i] - target.q[i]).abs() < 1e-3, "{i}: {fb:?}");
        }
        drive(&mut m, Word::Park, &neutral, 1.0 / 60.0, 9.0);
        let fb = m.feedback();
        assert_eq!(fb.state, state::IDLE, "{fb:?}");
        assert!((fb.dofs.q[2] + MotionComputerConfig::default().settle_m).abs() < 1e-3);
    }

    #[test]
    fn the_watchdog_latches_and_parks_and_a_reset_clears_it() {
        let mut m = machine();
        let neutral = Dofs::default();
        drive(&mut m, Word::Engage, &neutral, 0.01, 3.0);
        assert_eq!(m.phase(), Phase::Engaged);
        // silence: 100 ms is the limit
        m.advance_to(3.09);
        assert_eq!(m.phase(), Phase::Engaged);
        m.advance_to(3.2);
        assert_eq!(m.feedback().state, state::FAULT1);
        assert_eq!(m.faults(), fault::WATCHDOG);
        // the fault parks the platform: settled after park_s
        m.advance_to(7.0);
        let fb = m.feedback();
        assert!((fb.dofs.q[2] + MotionComputerConfig::default().settle_m).abs() < 1e-3);
        m.command(Word::Reset, &neutral);
        assert_eq!(m.feedback().state, state::IDLE);
        assert_eq!(m.faults(), 0);
    }

    #[test]
    fn commands_read_late_do_not_trip_the_watchdog_but_silence_does() {
        let mut m = machine();
        let neutral = Dofs::default();
        drive(&mut m, Word::Engage, &neutral, 0.01, 3.0);
        // the process was descheduled for 0.3 s: the host's commands of that time wait in the
        // socket and are read (stamped now) before the servos catch up
        for k in 0..30 {
            m.command(Word::NewPosition, &neutral);
            m.heard(3.0 + 0.01 * f64::from(k));
        }
        m.advance_to(3.3);
        assert_eq!(m.phase(), Phase::Engaged);
        m.advance_to(3.5);
        assert_eq!(m.faults(), fault::WATCHDOG);
    }

    #[test]
    fn a_pose_outside_the_envelope_or_the_stroke_latches_its_fault() {
        let neutral = Dofs::default();
        let mut m = machine();
        drive(&mut m, Word::Engage, &neutral, 0.01, 3.0);
        let far = Dofs {
            q: [2.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        };
        m.command(Word::NewPosition, &far);
        assert_eq!(m.faults(), fault::COMMAND_RANGE);
        // each axis inside its own reach, together beyond a leg's stroke
        let mut m = machine();
        drive(&mut m, Word::Engage, &neutral, 0.01, 3.0);
        let e = m.envelope().reach;
        let corner = Dofs {
            q: [0.95 * e[0].1, 0.95 * e[1].1, 0.0, 0.95 * e[3].1, 0.0, 0.0],
        };
        m.command(Word::NewPosition, &corner);
        assert_eq!(m.faults(), fault::ENVELOPE);
        let mut m = machine();
        drive(&mut m, Word::Engage, &neutral, 0.01, 3.0);
        m.command(
            Word::NewPosition,
            &Dofs {
                q: [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0],
            },
        );
        assert_eq!(m.faults(), fault::COMMAND_RANGE);
        m.invalid_frame();
        assert_eq!(m.faults(), fault::COMMAND_RANGE | fault::INVALID_FRAME);
    }
}
