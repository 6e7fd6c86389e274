//! The hexapod's workspace as the motion cueing algorithm sees it: each degree of freedom's
//! reach alone, and the tilt reachable at each surge/sway offset of the head.

use nalgebra::Vector3;

use crate::kinematics::{Hexapod, Pose};

/// A degree of freedom of the head point (translations of the head, rotations about it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dof {
    /// Along x.
    Surge,
    /// Along y.
    Sway,
    /// Along z.
    Heave,
    /// About x.
    Roll,
    /// About y.
    Pitch,
    /// About z.
    Yaw,
}

impl Dof {
    /// All six.
    pub const ALL: [Dof; 6] = [
        Dof::Surge,
        Dof::Sway,
        Dof::Heave,
        Dof::Roll,
        Dof::Pitch,
        Dof::Yaw,
    ];

    /// The name.
    pub fn name(self) -> &'static str {
        match self {
            Dof::Surge => "surge",
            Dof::Sway => "sway",
            Dof::Heave => "heave",
            Dof::Roll => "roll",
            Dof::Pitch => "pitch",
            Dof::Yaw => "yaw",
        }
    }

    /// Whether it is a rotation (its reach is in rad).
    pub fn is_rotation(self) -> bool {
        matches!(self, Dof::Roll | Dof::Pitch | Dof::Yaw)
    }
}

/// The pose of the head moved by `offset` (m, head frame at neutral) and turned by
/// `[roll, pitch, yaw]` (rad) about itself.
pub fn head_pose(hex: &Hexapod, offset: Vector3<f64>, angles: [f64; 3]) -> Pose {
    let mut pose = Pose {
        position: Vector3::zeros(),
        roll: angles[0],
        pitch: angles[1],
        yaw: angles[2],
    };
    let head = hex.head_position(&hex.neutral_pose()) + offset;
    pose.position = head - pose.rotation() * hex.head;
    pose
}

/// Whether a pose holds every leg inside its stroke.
pub fn reachable(hex: &Hexapod, pose: &Pose) -> bool {
    hex.in_stroke(&hex.legs(pose))
}

/// The pose of one degree of freedom at `value` (m or rad), the others neutral.
pub fn dof_pose(hex: &Hexapod, dof: Dof, value: f64) -> Pose {
    let mut offset = Vector3::zeros();
    let mut angles = [0.0; 3];
    match dof {
        Dof::Surge => offset.x = value,
        Dof::Sway => offset.y = value,
        Dof::Heave => offset.z = value,
        Dof::Roll => angles[0] = value,
        Dof::Pitch => angles[1] = value,
        Dof::Yaw => angles[2] = value,
    }
    head_pose(hex, offset, angles)
}

/// Largest `t` in `[0, hi]` with `ok(s)` for every `s` up to it (`ok(0)` assumed), to `tol`:
/// marched out in `hi / march` steps to the first failure (a set that comes back further out,
/// as the legs' stroke does past a mirrored pose, is not counted), then bisected.
fn bisect(hi: f64, tol: f64, march: usize, ok: impl Fn(f64) -> bool) -> f64 {
    let step = hi / march as f64;
    let mut a = 0.0;
    for k in 1..=march {
        let t = k as f64 * step;
        if !ok(t) {
            let mut b = t;
            while b - a > tol {
                let m = 0.5 * (a + b);
                if ok(m) {
                    a = m;
                } else {
                    b = m;
                }
            }
            return a;
        }
        a = t;
    }
    hi
}

/// The reach of one degree of freedom alone, `(negative, positive)` (m or rad, both ends'
/// magnitudes), to 1e-6.
pub fn single_axis_reach(hex: &Hexapod, dof: Dof) -> (f64, f64) {
    let hi = if dof.is_rotation() {
        std::f64::consts::FRAC_PI_2
    } else {
        2.0 * (hex.leg_max - hex.leg_min).max(1.0)
    };
    let one = |sign: f64| {
        bisect(hi, 1e-6, 256, |v| {
            reachable(hex, &dof_pose(hex, dof, sign * v))
        })
    };
    (one(-1.0), one(1.0))
}

/// Samples of the square `|pitch|, |roll| <= alpha`'s boundary per side, and of its interior per
/// axis, in [`tilt_reach`].
const TILT_SIDE_SAMPLES: usize = 16;
const TILT_INTERIOR_SAMPLES: usize = 5;

/// The largest `alpha` (rad, at most `cap`) such that every tilt with `|pitch| <= alpha` and
/// `|roll| <= alpha` about the head at the surge/sway offset `(s_long, s_lat)` (m) holds every leg
/// inside its stroke (checked on the square's boundary and an interior grid), to 1e-4 rad;
/// `None` where the offset itself is out of reach.
pub fn tilt_reach(hex: &Hexapod, s_long: f64, s_lat: f64, cap: f64) -> Option<f64> {
    let offset = Vector3::new(s_long, s_lat, 0.0);
    let at = |p: f64, r: f64| reachable(hex, &head_pose(hex, offset, [r, p, 0.0]));
    if !at(0.0, 0.0) {
        return None;
    }
    let square = |alpha: f64| {
        let n = TILT_SIDE_SAMPLES;
        for k in 0..=n {
            let t = -alpha + 2.0 * alpha * k as f64 / n as f64;
            if !(at(t, alpha) && at(t, -alpha) && at(alpha, t) && at(-alpha, t)) {
                return false;
            }
        }
        let m = TILT_INTERIOR_SAMPLES;
        for i in 0..m {
            for j in 0..m {
                let p = -alpha + 2.0 * alpha * i as f64 / (m - 1) as f64;
                let r = -alpha + 2.0 * alpha * j as f64 / (m - 1) as f64;
                if !at(p, r) {
                    return false;
                }
            }
        }
        true
    };
    Some(bisect(cap, 1e-4, 64, square))
}
