//! The geometry of a 6-6 Stewart-Gough platform and its kinematics.
//!
//! Frames are ISO 8855: x forward, y left, z up. The base frame's origin is the centre of the
//! lower joint plane; the platform frame's origin the centre of the upper joint plane, at height
//! `neutral_height` above the base at the neutral pose. A pose is the platform frame's origin
//! `p` in the base frame and its orientation `R = Rz(yaw) Ry(pitch) Rx(roll)` (intrinsic
//! z-y'-x'', the vehicle-dynamics order: roll is right side down, pitch nose down, yaw to the
//! left). Leg `i` runs from base joint `b_i` to platform joint `a_i`: `l_i = p + R a_i - b_i`,
//! length `L_i = |l_i|`.
//!
//! The motion cueing algorithm's four degrees of freedom map to a pose ([`Hexapod::mca_pose`]):
//! surge and sway move the motion reference point (the driver's head, `head_height` above the
//! upper joint plane), pitch and roll turn the platform about that point (so a tilt does not move
//! the head), heave and yaw stay zero. The model's tilts are signed so that a positive tilt adds
//! gravity to a positive specific force: `pitch = -theta_long` (nose up) and
//! `roll = -theta_lat`.

use mca_model::config::Invalid;
use mca_model::{ix, State};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use crate::config::HexapodConfig;

/// The states a leg's length depends on, in the order of
/// [`Hexapod::legs_with_gradient`]'s gradients (the 4-DoF ones first).
pub const LEG_STATES: [usize; 6] = [
    ix::S_LONG,
    ix::S_LAT,
    ix::THETA_LONG,
    ix::THETA_LAT,
    ix::S_VERT,
    ix::PSI,
];

/// A platform pose: position of the upper joint plane's centre in the base frame, m, and the
/// z-y'-x'' Euler angles, rad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position of the platform frame's origin in the base frame, m.
    pub position: Vector3<f64>,
    /// Roll about x (right side down), rad.
    pub roll: f64,
    /// Pitch about y (nose down), rad.
    pub pitch: f64,
    /// Yaw about z (to the left), rad.
    pub yaw: f64,
}

impl Pose {
    /// The rotation `Rz(yaw) Ry(pitch) Rx(roll)` from the platform frame to the base frame.
    pub fn rotation(&self) -> Matrix3<f64> {
        let (sr, cr) = self.roll.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let (sy, cy) = self.yaw.sin_cos();
        Matrix3::new(
            cy * cp,
            cy * sp * sr - sy * cr,
            cy * sp * cr + sy * sr,
            sy * cp,
            sy * sp * sr + cy * cr,
            sy * sp * cr - cy * sr,
            -sp,
            cp * sr,
            cp * cr,
        )
    }

    /// The pose as `[x, y, z, roll, pitch, yaw]`.
    pub fn coordinates(&self) -> Vector6<f64> {
        let p = self.position;
        Vector6::new(p.x, p.y, p.z, self.roll, self.pitch, self.yaw)
    }

    /// The pose of `[x, y, z, roll, pitch, yaw]`.
    pub fn from_coordinates(q: &Vector6<f64>) -> Self {
        Self {
            position: Vector3::new(q[0], q[1], q[2]),
            roll: q[3],
            pitch: q[4],
            yaw: q[5],
        }
    }

    /// `E` of `omega = E [roll', pitch', yaw']`: the angular velocity in the base frame of the
    /// Euler angles' rates (columns `Rz Ry e_x`, `Rz e_y`, `e_z`).
    pub fn rate_matrix(&self) -> Matrix3<f64> {
        let (sp, cp) = self.pitch.sin_cos();
        let (sy, cy) = self.yaw.sin_cos();
        Matrix3::new(cp * cy, -sy, 0.0, cp * sy, cy, 0.0, -sp, 0.0, 1.0)
    }

    /// `E' q'` for the Euler rates `q' = [roll', pitch', yaw']`: the part of the angular
    /// acceleration that the rates alone make (`alpha = E q'' + E' q'`).
    pub fn rate_matrix_derivative_times(&self, rates: &Vector3<f64>) -> Vector3<f64> {
        let (sp, cp) = self.pitch.sin_cos();
        let (sy, cy) = self.yaw.sin_cos();
        let (dr, dp, dy) = (rates.x, rates.y, rates.z);
        let dc1 = Vector3::new(
            -sp * dp * cy - cp * sy * dy,
            -sp * dp * sy + cp * cy * dy,
            -cp * dp,
        );
        let dc2 = Vector3::new(-cy * dy, -sy * dy, 0.0);
        dc1 * dr + dc2 * dp
    }
}

/// A rigid motion's velocity or acceleration in the base frame: of the platform frame's origin
/// (`linear`) and the angular one (`angular`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Linear, m/s or m/s^2.
    pub linear: Vector3<f64>,
    /// Angular, rad/s or rad/s^2.
    pub angular: Vector3<f64>,
}

/// A pose with its velocity and acceleration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// The pose.
    pub pose: Pose,
    /// Its velocity.
    pub velocity: Twist,
    /// Its acceleration.
    pub acceleration: Twist,
}

/// Why the forward kinematics found no pose.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// The Jacobian was singular at an iterate.
    #[error("the leg Jacobian is singular at the pose")]
    Singular,
    /// Newton's method did not converge in its iterations.
    #[error("forward kinematics did not converge (leg residual {residual:e} m)")]
    NoConvergence {
        /// The largest leg-length residual at the last iterate, m.
        residual: f64,
    },
    /// A leg length was not a finite number.
    #[error("a leg length is not finite")]
    NonFinite,
}

/// Forward kinematics: Newton's iterations at most.
pub const FK_MAX_ITERATIONS: usize = 30;
/// Forward kinematics: the leg-length residual that stops Newton's method, m.
pub const FK_TOLERANCE: f64 = 1e-12;

/// Leg velocities and accelerations, m/s and m/s^2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegRates {
    /// `dL/dt`.
    pub velocity: [f64; 6],
    /// `d^2L/dt^2`.
    pub acceleration: [f64; 6],
}

/// A hexapod: its joints, its leg limits and its motion reference point.
#[derive(Clone, Debug, PartialEq)]
pub struct Hexapod {
    /// Base joints `b_i` in the base frame, m.
    pub base: [Vector3<f64>; 6],
    /// Platform joints `a_i` in the platform frame, m.
    pub platform: [Vector3<f64>; 6],
    /// The neutral pose's height, m.
    pub neutral_height: f64,
    /// The motion reference point (the head) in the platform frame, m.
    pub head: Vector3<f64>,
    /// The neutral leg length (equal for every leg of this symmetric geometry), m.
    pub neutral_leg: f64,
    /// Shortest leg, m.
    pub leg_min: f64,
    /// Longest leg, m.
    pub leg_max: f64,
    /// Largest leg speed, m/s.
    pub leg_velocity_max: f64,
    /// Largest leg acceleration, m/s^2.
    pub leg_acceleration_max: f64,
    /// The farthest a platform joint lies from the head, `max_i |a_i - head|`, m: how far a leg
    /// can move per radian the platform turns about the head ([`Self::state_leg_motion_bound`]).
    pub joint_reach: f64,
}

/// The joints' angles, deg: base joints in pairs about 0/120/240, platform joints in pairs about
/// 60/180/300; leg `i` joins the base joint `i` to the platform joint of the neighbouring pair
/// nearest to it (the usual 6-6 layout: legs in crossing V's).
fn joint_angles(base_half: f64, platform_half: f64) -> ([f64; 6], [f64; 6]) {
    let mut base = [0.0; 6];
    let mut platform = [0.0; 6];
    for k in 0..3 {
        let c = 120.0 * k as f64;
        base[2 * k] = c - base_half;
        base[2 * k + 1] = c + base_half;
        // base joint c - half joins the pair about c - 60 at its upper end; c + half the pair
        // about c + 60 at its lower end
        platform[2 * k] = c - 60.0 + platform_half;
        platform[2 * k + 1] = c + 60.0 - platform_half;
    }
    (base, platform)
}

impl Hexapod {
    /// The hexapod of a (validated) `[hexapod]` section.
    pub fn new(cfg: &HexapodConfig) -> Result<Self, Invalid> {
        cfg.validate()?;
        let (ba, pa) = joint_angles(cfg.base_half_angle_deg, cfg.platform_half_angle_deg);
        let on_circle = |r: f64, deg: f64| {
            let (s, c) = deg.to_radians().sin_cos();
            Vector3::new(r * c, r * s, 0.0)
        };
        let base = ba.map(|a| on_circle(cfg.base_radius_m, a));
        let platform = pa.map(|a| on_circle(cfg.platform_radius_m, a));
        let neutral_leg =
            (Vector3::new(0.0, 0.0, cfg.neutral_height_m) + platform[0] - base[0]).norm();
        let half = 0.5 * cfg.stroke_m;
        if half >= neutral_leg {
            return Err(Invalid::new(
                "hexapod.stroke_m",
                cfg.stroke_m,
                &format!("must be shorter than twice the neutral leg length ({neutral_leg:.4} m)"),
            ));
        }
        let head = Vector3::new(0.0, 0.0, cfg.head_height_m);
        let joint_reach = platform
            .iter()
            .map(|a| (a - head).norm())
            .fold(0.0, f64::max);
        let hex = Self {
            base,
            platform,
            neutral_height: cfg.neutral_height_m,
            head,
            neutral_leg,
            leg_min: neutral_leg - half,
            leg_max: neutral_leg + half,
            leg_velocity_max: cfg.leg_velocity_max_mps,
            leg_acceleration_max: cfg.leg_acceleration_max_mps2,
            joint_reach,
        };
        let j = hex.jacobian(&hex.neutral_pose());
        if j.determinant().abs() < 1e-9 {
            return Err(Invalid::new(
                "hexapod",
                "the configured geometry",
                "is singular at its neutral pose (the legs cannot hold it)",
            ));
        }
        Ok(hex)
    }

    /// The neutral pose: level, centred, `neutral_height` up.
    pub fn neutral_pose(&self) -> Pose {
        Pose {
            position: Vector3::new(0.0, 0.0, self.neutral_height),
            roll: 0.0,
            pitch: 0.0,
            yaw: 0.0,
        }
    }

    /// The leg vectors `l_i = p + R a_i - b_i`.
    pub fn leg_vectors(&self, pose: &Pose) -> [Vector3<f64>; 6] {
        self.leg_vectors_turned(pose, &pose.rotation())
    }

    /// [`Self::leg_vectors`] of a pose whose rotation `r` is at hand.
    fn leg_vectors_turned(&self, pose: &Pose, r: &Matrix3<f64>) -> [Vector3<f64>; 6] {
        std::array::from_fn(|i| pose.position + r * self.platform[i] - self.base[i])
    }

    /// Inverse kinematics: the leg lengths of a pose, m.
    pub fn legs(&self, pose: &Pose) -> [f64; 6] {
        self.leg_vectors(pose).map(|l| l.norm())
    }

    /// The leg Jacobian with respect to the platform's twist: `L' = J [v; omega]`, row `i`
    /// `[n_i', ((R a_i) x n_i)']` with `n_i = l_i / L_i`.
    pub fn jacobian(&self, pose: &Pose) -> Matrix6<f64> {
        let r = pose.rotation();
        let mut j = Matrix6::zeros();
        for i in 0..6 {
            let ra = r * self.platform[i];
            let l = pose.position + ra - self.base[i];
            let n = l / l.norm();
            let m = ra.cross(&n);
            for c in 0..3 {
                j[(i, c)] = n[c];
                j[(i, 3 + c)] = m[c];
            }
        }
        j
    }

    /// The Jacobian of the leg lengths with respect to the pose's coordinates
    /// `[x, y, z, roll, pitch, yaw]`: the twist Jacobian times `diag(I, E)`.
    pub fn coordinate_jacobian(&self, pose: &Pose) -> Matrix6<f64> {
        let j = self.jacobian(pose);
        let e = pose.rate_matrix();
        let mut out = j;
        let rot = j.fixed_view::<6, 3>(0, 3) * e;
        out.fixed_view_mut::<6, 3>(0, 3).copy_from(&rot);
        out
    }

    /// Forward kinematics: the pose of the leg lengths `legs`, by Newton's method from `guess`
    /// (the last pose, in a loop).
    pub fn forward(&self, legs: &[f64; 6], guess: &Pose) -> Result<Pose, KinematicsError> {
        if legs.iter().any(|l| !l.is_finite()) {
            return Err(KinematicsError::NonFinite);
        }
        let mut q = guess.coordinates();
        let mut residual = f64::INFINITY;
        for _ in 0..FK_MAX_ITERATIONS {
            let pose = Pose::from_coordinates(&q);
            let now = self.legs(&pose);
            let r = Vector6::from_fn(|i, _| legs[i] - now[i]);
            residual = r.amax();
            if residual <= FK_TOLERANCE {
                return Ok(pose);
            }
            let dq = self
                .coordinate_jacobian(&pose)
                .lu()
                .solve(&r)
                .ok_or(KinematicsError::Singular)?;
            q += dq;
            if !q.iter().all(|v| v.is_finite()) {
                return Err(KinematicsError::NonFinite);
            }
        }
        let pose = Pose::from_coordinates(&q);
        let now = self.legs(&pose);
        let last = (0..6).map(|i| (legs[i] - now[i]).abs()).fold(0.0, f64::max);
        if last <= FK_TOLERANCE {
            Ok(pose)
        } else {
            Err(KinematicsError::NoConvergence {
                residual: last.min(residual),
            })
        }
    }

    /// The legs' velocities and accelerations of a motion:
    /// `L' = n . l'`, `L'' = n . l'' + (|l'|^2 - L'^2) / L` with `l' = v + omega x r_i`,
    /// `l'' = a + alpha x r_i + omega x (omega x r_i)`, `r_i = R a_i`.
    pub fn leg_rates(&self, m: &Motion) -> LegRates {
        let r = m.pose.rotation();
        let (v, w) = (m.velocity.linear, m.velocity.angular);
        let (a, al) = (m.acceleration.linear, m.acceleration.angular);
        let mut out = LegRates {
            velocity: [0.0; 6],
            acceleration: [0.0; 6],
        };
        for i in 0..6 {
            let ri = r * self.platform[i];
            let l = m.pose.position + ri - self.base[i];
            let len = l.norm();
            let n = l / len;
            let dl = v + w.cross(&ri);
            let ddl = a + al.cross(&ri) + w.cross(&w.cross(&ri));
            let dlen = n.dot(&dl);
            out.velocity[i] = dlen;
            out.acceleration[i] = n.dot(&ddl) + (dl.norm_squared() - dlen * dlen) / len;
        }
        out
    }

    /// The motion of leg lengths, velocities and accelerations (forward kinematics from `guess`,
    /// then the twist from `J [v; omega] = L'` and the acceleration from
    /// `J [a; alpha] = L'' - n . (omega x (omega x r)) - (|l'|^2 - L'^2) / L`).
    pub fn motion_of_legs(
        &self,
        legs: &[f64; 6],
        rates: &LegRates,
        guess: &Pose,
    ) -> Result<Motion, KinematicsError> {
        let pose = self.forward(legs, guess)?;
        let lu = self.jacobian(&pose).lu();
        let dl = Vector6::from_fn(|i, _| rates.velocity[i]);
        let tw = lu.solve(&dl).ok_or(KinematicsError::Singular)?;
        let v = Vector3::new(tw[0], tw[1], tw[2]);
        let w = Vector3::new(tw[3], tw[4], tw[5]);
        let r = pose.rotation();
        let rhs = Vector6::from_fn(|i, _| {
            let ri = r * self.platform[i];
            let l = pose.position + ri - self.base[i];
            let len = l.norm();
            let n = l / len;
            let dli = v + w.cross(&ri);
            let dlen = n.dot(&dli);
            rates.acceleration[i]
                - n.dot(&w.cross(&w.cross(&ri)))
                - (dli.norm_squared() - dlen * dlen) / len
        });
        let acc = lu.solve(&rhs).ok_or(KinematicsError::Singular)?;
        Ok(Motion {
            pose,
            velocity: Twist {
                linear: v,
                angular: w,
            },
            acceleration: Twist {
                linear: Vector3::new(acc[0], acc[1], acc[2]),
                angular: Vector3::new(acc[3], acc[4], acc[5]),
            },
        })
    }

    /// The head point in the base frame, m.
    pub fn head_position(&self, pose: &Pose) -> Vector3<f64> {
        pose.position + pose.rotation() * self.head
    }

    /// The specific force at the head in the platform (head) frame, m/s^2:
    /// `R' (a_head + g e_z)` with `a_head = a + alpha x r_h + omega x (omega x r_h)`,
    /// `r_h = R head` (full 3-D: translation, gravity and the rotational terms).
    pub fn head_specific_force(&self, m: &Motion, g: f64) -> Vector3<f64> {
        let r = m.pose.rotation();
        let rh = r * self.head;
        let w = m.velocity.angular;
        let a_head =
            m.acceleration.linear + m.acceleration.angular.cross(&rh) + w.cross(&w.cross(&rh));
        r.transpose() * (a_head + Vector3::new(0.0, 0.0, g))
    }

    /// The degrees of freedom relative to neutral a state commands, `[x, y, z, roll, pitch,
    /// yaw]`: the head's displacement `(s_long, s_lat, s_vert)` and the angles of
    /// [`Self::mca_pose`] (`roll = -theta_lat`, `pitch = -theta_long`, `yaw = psi`): what `mca
    /// serve` sends a motion system and the C interface's pose.
    pub fn mca_dofs(x: &State) -> [f64; 6] {
        [
            x[ix::S_LONG],
            x[ix::S_LAT],
            x[ix::S_VERT],
            -x[ix::THETA_LAT],
            -x[ix::THETA_LONG],
            x[ix::PSI],
        ]
    }

    /// The pose the motion cueing algorithm's state commands: the head at
    /// `(s_long, s_lat, neutral + s_vert)`, `roll = -theta_lat`, `pitch = -theta_long`,
    /// `yaw = psi` (a 4-DoF state's heave and yaw are 0).
    pub fn mca_pose(&self, x: &State) -> Pose {
        self.mca_pose_and_rotation(x).0
    }

    /// [`Self::mca_pose`] and its rotation, formed once for both.
    fn mca_pose_and_rotation(&self, x: &State) -> (Pose, Matrix3<f64>) {
        let mut pose = Pose {
            position: Vector3::zeros(),
            roll: -x[ix::THETA_LAT],
            pitch: -x[ix::THETA_LONG],
            yaw: x[ix::PSI],
        };
        let r = pose.rotation();
        let head = Vector3::new(
            x[ix::S_LONG],
            x[ix::S_LAT],
            self.neutral_height + self.head.z + x[ix::S_VERT],
        );
        pose.position = head - r * self.head;
        (pose, r)
    }

    /// The motion the state commands: [`Self::mca_pose`] with the head's velocity
    /// `(v_long, v_lat, v_vert)` and acceleration `(a_long_tran, a_lat_tran, a_vert_tran)` and
    /// the angles' rates and accelerations, carried to the platform frame's origin.
    pub fn mca_motion(&self, x: &State) -> Motion {
        let pose = self.mca_pose(x);
        let rates = Vector3::new(-x[ix::OMEGA_LAT], -x[ix::OMEGA_LONG], x[ix::OMEGA_YAW]);
        let accs = Vector3::new(-x[ix::A_LAT_ROT], -x[ix::A_LONG_ROT], x[ix::A_YAW_ROT]);
        let e = pose.rate_matrix();
        let w = e * rates;
        let al = e * accs + pose.rate_matrix_derivative_times(&rates);
        let rh = pose.rotation() * self.head;
        let v_head = Vector3::new(x[ix::V_LONG], x[ix::V_LAT], x[ix::V_VERT]);
        let a_head = Vector3::new(x[ix::A_LONG_TRAN], x[ix::A_LAT_TRAN], x[ix::A_VERT_TRAN]);
        Motion {
            pose,
            velocity: Twist {
                linear: v_head - w.cross(&rh),
                angular: w,
            },
            acceleration: Twist {
                linear: a_head - al.cross(&rh) - w.cross(&w.cross(&rh)),
                angular: al,
            },
        }
    }

    /// The leg lengths of the state's pose and their gradients with respect to
    /// [`LEG_STATES`] `[s_long, s_lat, theta_long, theta_lat, s_vert, psi]` (the NMPC's leg
    /// rows): with `l_i = h + R (a_i - head) - b_i`, `dl/ds = e_x, e_y, e_z`,
    /// `dl/dtheta_long = -c_2 x R (a_i - head)`, `dl/dtheta_lat = -c_1 x R (a_i - head)`,
    /// `dl/dpsi = c_3 x R (a_i - head)` (`c_1, c_2, c_3` the columns of `E`), and `dL = n . dl`.
    pub fn legs_with_gradient(&self, x: &State) -> ([f64; 6], [[f64; 6]; 6]) {
        let pose = self.mca_pose(x);
        let r = pose.rotation();
        let e = pose.rate_matrix();
        let (c1, c2, c3) = (
            e.column(0).into_owned(),
            e.column(1).into_owned(),
            e.column(2).into_owned(),
        );
        let mut legs = [0.0; 6];
        let mut grad = [[0.0; 6]; 6];
        for i in 0..6 {
            let ra = r * (self.platform[i] - self.head);
            let l = pose.position + r * self.platform[i] - self.base[i];
            let len = l.norm();
            let n = l / len;
            legs[i] = len;
            grad[i] = [
                n.x,
                n.y,
                -n.dot(&c2.cross(&ra)),
                -n.dot(&c1.cross(&ra)),
                n.z,
                n.dot(&c3.cross(&ra)),
            ];
        }
        (legs, grad)
    }

    /// Whether every leg of `legs` is inside its stroke.
    pub fn in_stroke(&self, legs: &[f64; 6]) -> bool {
        legs.iter()
            .all(|l| (self.leg_min..=self.leg_max).contains(l))
    }

    /// The largest excess of any of `legs` over the stroke `[leg_min, leg_max]`, m (0 inside;
    /// NaN where a leg is NaN).
    pub fn leg_excess(&self, legs: &[f64; 6]) -> f64 {
        let mut worst = 0.0f64;
        for &l in legs {
            if l.is_nan() {
                return f64::NAN;
            }
            worst = worst.max(self.leg_min - l).max(l - self.leg_max);
        }
        worst
    }

    /// The largest excess of a leg of the pose a model state `x` commands over its stroke, m
    /// (0 inside; NaN where the pose is not finite).
    pub fn state_leg_excess(&self, x: &State) -> f64 {
        self.leg_excess(&self.state_legs(x))
    }

    /// The leg lengths of the pose a model state commands, m: `legs(&mca_pose(x))` with the
    /// rotation formed once (the same operations, so the same bits; the supervisor asks this
    /// along its braking rollouts).
    pub fn state_legs(&self, x: &State) -> [f64; 6] {
        let (pose, r) = self.mca_pose_and_rotation(x);
        self.leg_vectors_turned(&pose, &r).map(|l| l.norm())
    }

    /// The room of the leg nearest an end of its stroke, m: the least of `L_i - leg_min` and
    /// `leg_max - L_i` (negative where a leg is out by that much; NaN where a leg is NaN).
    pub fn leg_room(&self, legs: &[f64; 6]) -> f64 {
        let mut room = f64::INFINITY;
        for &l in legs {
            if l.is_nan() {
                return f64::NAN;
            }
            room = room.min(l - self.leg_min).min(self.leg_max - l);
        }
        room
    }

    /// A bound, m, on how much any leg's length differs between the poses of two model states:
    /// `|d(s_long, s_lat, s_vert)| + joint_reach (|d theta_long| + |d theta_lat| + |d psi|)`.
    /// Leg `i` is `l_i = c + R (a_i - head) - b_i` with `c` the head's position, so
    /// `|dL_i| <= |dl_i| <= |dc| + |R_2 - R_1| |a_i - head|`; `|R_2 - R_1|` (the spectral norm)
    /// is `2 sin(phi / 2) <= phi`, the angle of `R_1' R_2`, and that angle (a distance on the
    /// rotations, the same from either side) is at most the sum of the three Euler angles'
    /// changes. NaN where either state is not finite.
    pub fn state_leg_motion_bound(&self, x: &State, y: &State) -> f64 {
        let d = |i: usize| y[i] - x[i];
        let shift = (d(ix::S_LONG).powi(2) + d(ix::S_LAT).powi(2) + d(ix::S_VERT).powi(2)).sqrt();
        let turn = d(ix::THETA_LONG).abs() + d(ix::THETA_LAT).abs() + d(ix::PSI).abs();
        shift + self.joint_reach * turn
    }

    /// How much of its half-stroke a leg uses (1: an end-stop).
    pub fn stroke_use(&self, leg: f64) -> f64 {
        (leg - self.neutral_leg).abs() / (0.5 * (self.leg_max - self.leg_min))
    }
}
