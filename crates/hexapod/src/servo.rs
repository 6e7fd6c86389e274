//! A leg's servo: `L'' = w^2 (c - L) - 2 zeta w L'` driven by a command `c` that ramps linearly
//! over each substep, integrated exactly (the 4-state system `[L, L', c, c']` through its matrix
//! exponential), with velocity and acceleration saturation and end-stops.

use nalgebra::{Matrix4, Vector4};

/// One leg's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LegState {
    /// Length, m.
    pub length: f64,
    /// Velocity, m/s.
    pub velocity: f64,
    /// Acceleration, m/s^2.
    pub acceleration: f64,
    /// Resting on an end-stop.
    pub at_stop: bool,
}

/// The limits a leg's servo runs under.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegLimits {
    /// Shortest length (end-stop), m.
    pub min: f64,
    /// Longest length (end-stop), m.
    pub max: f64,
    /// Largest speed (saturation), m/s; infinite for none.
    pub velocity: f64,
    /// Largest acceleration (saturation), m/s^2; infinite for none.
    pub acceleration: f64,
}

/// A second-order servo discretised over one substep.
#[derive(Clone, Debug, PartialEq)]
pub struct Servo {
    /// `exp(M dt)` of `[L, L', c, c']' = M [L, L', c, c']`.
    phi: Matrix4<f64>,
    w2: f64,
    two_zeta_w: f64,
    dt: f64,
}

impl Servo {
    /// A servo of natural frequency `hz`, damping `zeta`, over substeps of `dt` seconds.
    pub fn new(hz: f64, zeta: f64, dt: f64) -> Self {
        let w = 2.0 * std::f64::consts::PI * hz;
        let (w2, two_zeta_w) = (w * w, 2.0 * zeta * w);
        #[rustfmt::skip]
        let m = Matrix4::new(
            0.0, 1.0, 0.0, 0.0,
            -w2, -two_zeta_w, w2, 0.0,
            0.0, 0.0, 0.0, 1.0,
            0.0, 0.0, 0.0, 0.0,
        );
        Self {
            phi: (m * dt).exp(),
            w2,
            two_zeta_w,
            dt,
        }
    }

    /// The substep, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The servo's acceleration at a length, velocity and command.
    pub fn acceleration(&self, length: f64, velocity: f64, command: f64) -> f64 {
        self.w2 * (command - length) - self.two_zeta_w * velocity
    }

    /// One substep with the command ramping from `c0` to `c1`; returns whether the leg struck an
    /// end-stop (it was not resting on one before). Where the exact step would exceed the
    /// velocity or acceleration limit, the step integrates the saturated acceleration instead
    /// (trapezoidal in the velocity).
    pub fn step(&self, s: &mut LegState, c0: f64, c1: f64, lim: &LegLimits) -> bool {
        let z = Vector4::new(s.length, s.velocity, c0, (c1 - c0) / self.dt);
        let n = self.phi * z;
        let (mut x, mut v) = (n[0], n[1]);
        let mut a = self.acceleration(x, v, c1);
        let a0 = self.acceleration(s.length, s.velocity, c0);
        if v.abs() > lim.velocity || a.abs() > lim.acceleration || a0.abs() > lim.acceleration {
            let used = a0.clamp(-lim.acceleration, lim.acceleration);
            v = (s.velocity + used * self.dt).clamp(-lim.velocity, lim.velocity);
            x = s.length + 0.5 * (s.velocity + v) * self.dt;
            a = (v - s.velocity) / self.dt;
        }
        let mut hit = false;
        if x >= lim.max || x <= lim.min {
            let stop = if x >= lim.max { lim.max } else { lim.min };
            hit = !s.at_stop;
            x = stop;
            if (v > 0.0) == (stop == lim.max) {
                v = 0.0;
            }
            a = 0.0;
            s.at_stop = true;
        } else {
            s.at_stop = false;
        }
        s.length = x;
        s.velocity = v;
        s.acceleration = a;
        hit
    }
}
