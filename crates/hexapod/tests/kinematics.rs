//! The hexapod's kinematics against closed forms and finite differences.

use mca_hexapod::kinematics::{Hexapod, Motion, Pose, Twist};
use mca_hexapod::workspace::{self, Dof};
use mca_hexapod::HexapodConfig;
use mca_model::{ix, State};
use nalgebra::{Vector3, Vector6};
use proptest::prelude::*;

fn hex() -> Hexapod {
    Hexapod::new(&HexapodConfig::default()).unwrap()
}

fn pose(q: [f64; 6]) -> Pose {
    Pose::from_coordinates(&Vector6::from_row_slice(&q))
}

/// A random pose near neutral: translations up to 0.25 m, angles up to 15 deg.
fn near_neutral() -> impl Strategy<Value = [f64; 6]> {
    let t = 0.25;
    let a = 15f64.to_radians();
    (-t..t, -t..t, -t..t, -a..a, -a..a, -a..a)
        .prop_map(|(x, y, z, r, p, w)| [x, y, 1.0 + z, r, p, w])
}

#[test]
fn the_symmetric_geometry_has_equal_legs_at_neutral() {
    let h = hex();
    let legs = h.legs(&h.neutral_pose());
    for l in legs {
        assert!((l - h.neutral_leg).abs() < 1e-12, "{legs:?}");
    }
    // the default: base 1.2 m, platform 0.8 m, 40 deg between a leg's joints, 1 m up
    let d = (1.2f64.powi(2) + 0.8f64.powi(2) - 2.0 * 1.2 * 0.8 * 40f64.to_radians().cos()).sqrt();
    assert!((h.neutral_leg - (d * d + 1.0).sqrt()).abs() < 1e-12);
    assert!((h.leg_max - h.leg_min - 0.65).abs() < 1e-12);
}

#[test]
fn the_rotation_is_z_y_x() {
    let p = pose([0.0, 0.0, 1.0, 0.1, 0.2, 0.3]);
    let r = p.rotation();
    let rz = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3);
    let ry = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), 0.2);
    let rx = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 0.1);
    let want = (rz * ry * rx).into_inner();
    assert!((r - want).amax() < 1e-15);
}

/// A model state of the given pose coordinates `[s_long, s_lat, s_vert, theta_long,
/// theta_lat, psi]`.
fn state_of(q: &[f64; 6]) -> State {
    let mut x = State::zeros();
    for (i, v) in [
        ix::S_LONG,
        ix::S_LAT,
        ix::S_VERT,
        ix::THETA_LONG,
        ix::THETA_LAT,
        ix::PSI,
    ]
    .into_iter()
    .zip(q)
    {
        x[i] = *v;
    }
    x
}

#[test]
fn a_states_legs_are_its_poses_legs_bit_for_bit_and_their_room_is_signed() {
    let h = hex();
    let x = state_of(&[0.1, -0.2, 0.05, 0.2, -0.1, 0.3]);
    let legs = h.state_legs(&x);
    assert_eq!(legs, h.legs(&h.mca_pose(&x)));
    assert_eq!(h.state_leg_excess(&x), h.leg_excess(&legs));
    // the room is the nearest end's distance, negative outside
    let mut legs = [h.neutral_leg; 6];
    assert!((h.leg_room(&legs) - 0.5 * (h.leg_max - h.leg_min)).abs() < 1e-12);
    legs[3] = h.leg_max + 0.01;
    assert!((h.leg_room(&legs) + 0.01).abs() < 1e-12);
    legs[1] = h.leg_min + 0.001;
    assert!((h.leg_room(&legs) + 0.01).abs() < 1e-12);
    legs[5] = f64::NAN;
    assert!(h.leg_room(&legs).is_nan());
    // a shift along a leg moves that leg by the whole shift: the bound's translation term is
    // as small as it can be
    let l0 = h.leg_vectors(&h.mca_pose(&State::zeros()))[0];
    let n = l0 / l0.norm();
    let t = 1e-3;
    let moved = state_of(&[t * n.x, t * n.y, t * n.z, 0.0, 0.0, 0.0]);
    let bound = h.state_leg_motion_bound(&State::zeros(), &moved);
    assert!((bound - t).abs() < 1e-15, "{bound}");
    let dl = h.state_legs(&moved)[0] - h.neutral_leg;
    assert!((dl - t).abs() < 1e-6 * t, "{dl}");
    // a state that is not finite has no bound
    let mut y = x;
    y[ix::PSI] = f64::NAN;
    assert!(h.state_leg_motion_bound(&x, &y).is_nan());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn the_leg_motion_bound_bounds_every_legs_change(
        a in prop::array::uniform6(-1.0f64..1.0),
        d in prop::array::uniform6(-1.0f64..1.0),
        scale in prop::sample::select(vec![1e-4, 1e-2, 0.1, 1.0]),
    ) {
        // two states of poses up to 0.5 m and 0.6 rad from neutral, apart by up to `scale` of
        // that (the supervisor's rollout moves by small steps; the bound holds for any)
        let h = hex();
        let reach = [0.5, 0.5, 0.3, 0.6, 0.6, 0.6];
        let qa: [f64; 6] = std::array::from_fn(|i| reach[i] * a[i]);
        let qb: [f64; 6] = std::array::from_fn(|i| qa[i] + scale * reach[i] * d[i]);
        let (xa, xb) = (state_of(&qa), state_of(&qb));
        let bound = h.state_leg_motion_bound(&xa, &xb);
        let (la, lb) = (h.state_legs(&xa), h.state_legs(&xb));
        for i in 0..6 {
            let moved = (lb[i] - la[i]).abs();
            prop_assert!(moved <= bound * (1.0 + 1e-12) + 1e-15, "leg {i}: {moved} > {bound}");
        }
    }

    #[test]
    fn inverse_then_forward_returns_the_pose(q in near_neutral()) {
        let h = hex();
        let p = pose(q);
        let legs = h.legs(&p);
        prop_assume!(h.in_stroke(&legs));
        let back = h.forward(&legs, &h.neutral_pose()).unwrap();
        let err = (back.coordinates() - p.coordinates()).amax();
        prop_assert!(err < 1e-10, "pose error {err:e}");
    }

    #[test]
    fn the_jacobian_matches_finite_differences(q in near_neutral()) {
        let h = hex();
        let p = pose(q);
        let j = h.coordinate_jacobian(&p);
        let eps = 1e-6;
        for c in 0..6 {
            let mut qp = p.coordinates();
            let mut qm = qp;
            qp[c] += eps;
            qm[c] -= eps;
            let (lp, lm) = (h.legs(&Pose::from_coordinates(&qp)), h.legs(&Pose::from_coordinates(&qm)));
            for i in 0..6 {
                let fd = (lp[i] - lm[i]) / (2.0 * eps);
                prop_assert!((j[(i, c)] - fd).abs() < 1e-8, "J[{i},{c}] = {} fd {fd}", j[(i, c)]);
            }
        }
    }

    #[test]
    fn leg_rates_match_finite_differences_and_invert(
        q in near_neutral(),
        rates in prop::array::uniform6(-0.5f64..0.5),
        accs in prop::array::uniform6(-2.0f64..2.0),
    ) {
        // a trajectory q(t) = q + t q' + t^2/2 q'' in coordinates; its twist by E and E'
        let h = hex();
        let q0 = Vector6::from_row_slice(&q);
        let dq = Vector6::from_row_slice(&rates);
        let ddq = Vector6::from_row_slice(&accs);
        let at = |t: f64| Pose::from_coordinates(&(q0 + dq * t + ddq * (0.5 * t * t)));
        let p = at(0.0);
        let e = p.rate_matrix();
        let ang_rates = Vector3::new(dq[3], dq[4], dq[5]);
        let ang_accs = Vector3::new(ddq[3], ddq[4], ddq[5]);
        let m = Motion {
            pose: p,
            velocity: Twist { linear: Vector3::new(dq[0], dq[1], dq[2]), angular: e * ang_rates },
            acceleration: Twist {
                linear: Vector3::new(ddq[0], ddq[1], ddq[2]),
                angular: e * ang_accs + p.rate_matrix_derivative_times(&ang_rates),
            },
        };
        let lr = h.leg_rates(&m);
        let eps = 1e-4;
        let (lp, l0, lm) = (h.legs(&at(eps)), h.legs(&p), h.legs(&at(-eps)));
        for i in 0..6 {
            let v = (lp[i] - lm[i]) / (2.0 * eps);
            let a = (lp[i] - 2.0 * l0[i] + lm[i]) / (eps * eps);
            prop_assert!((lr.velocity[i] - v).abs() < 1e-7, "velocity {} fd {v}", lr.velocity[i]);
            prop_assert!((lr.acceleration[i] - a).abs() < 1e-5, "acceleration {} fd {a}", lr.acceleration[i]);
        }
        // and the motion of those legs is the motion
        prop_assume!(h.in_stroke(&l0));
        let back = h.motion_of_legs(&l0, &lr, &h.neutral_pose()).unwrap();
        prop_assert!((back.velocity.linear - m.velocity.linear).amax() < 1e-9);
        prop_assert!((back.velocity.angular - m.velocity.angular).amax() < 1e-9);
        prop_assert!((back.acceleration.linear - m.acceleration.linear).amax() < 1e-8);
        prop_assert!((back.acceleration.angular - m.acceleration.angular).amax() < 1e-8);
    }

    #[test]
    fn the_state_gradient_of_the_legs_matches_finite_differences(
        s in prop::array::uniform2(-0.4f64..0.4),
        t in prop::array::uniform2(-0.4f64..0.4),
    ) {
        let h = hex();
        let mut x = State::zeros();
        x[ix::S_LONG] = s[0];
        x[ix::S_LAT] = s[1];
        x[ix::THETA_LONG] = t[0];
        x[ix::THETA_LAT] = t[1];
        let (legs, grad) = h.legs_with_gradient(&x);
        prop_assert_eq!(legs, h.legs(&h.mca_pose(&x)));
        let eps = 1e-6;
        for (c, idx) in [ix::S_LONG, ix::S_LAT, ix::THETA_LONG, ix::THETA_LAT].into_iter().enumerate() {
            let (mut xp, mut xm) = (x, x);
            xp[idx] += eps;
            xm[idx] -= eps;
            let (lp, lm) = (h.legs(&h.mca_pose(&xp)), h.legs(&h.mca_pose(&xm)));
            for i in 0..6 {
                let fd = (lp[i] - lm[i]) / (2.0 * eps);
                prop_assert!((grad[i][c] - fd).abs() < 1e-8, "dL{i}/dx{idx} {} fd {fd}", grad[i][c]);
            }
        }
    }
}

#[test]
fn a_tilt_turns_about_the_head_and_the_state_motion_is_the_poses() {
    let h = hex();
    let mut x = State::zeros();
    x[ix::S_LONG] = 0.1;
    x[ix::S_LAT] = -0.2;
    x[ix::THETA_LONG] = 0.2;
    x[ix::THETA_LAT] = -0.1;
    let p = h.mca_pose(&x);
    let head = h.head_position(&p);
    let neutral_head = h.head_position(&h.neutral_pose());
    assert!((head - neutral_head - Vector3::new(0.1, -0.2, 0.0)).amax() < 1e-15);
    assert!((p.pitch + 0.2).abs() < 1e-15 && (p.roll - 0.1).abs() < 1e-15 && p.yaw == 0.0);
    // the motion of the state: velocity and acceleration of the pose along the state's path
    x[ix::V_LONG] = 0.3;
    x[ix::V_LAT] = -0.1;
    x[ix::OMEGA_LONG] = 0.4;
    x[ix::OMEGA_LAT] = -0.3;
    x[ix::A_LONG_TRAN] = 1.0;
    x[ix::A_LAT_TRAN] = 0.5;
    x[ix::A_LONG_ROT] = -0.7;
    x[ix::A_LAT_ROT] = 0.6;
    let path = |t: f64| {
        let mut y = x;
        for (q, r, a) in [
            (ix::S_LONG, ix::V_LONG, ix::A_LONG_TRAN),
            (ix::S_LAT, ix::V_LAT, ix::A_LAT_TRAN),
            (ix::THETA_LONG, ix::OMEGA_LONG, ix::A_LONG_ROT),
            (ix::THETA_LAT, ix::OMEGA_LAT, ix::A_LAT_ROT),
        ] {
            y[q] = x[q] + t * x[r] + 0.5 * t * t * x[a];
        }
        h.mca_pose(&y).position
    };
    let m = h.mca_motion(&x);
    let eps = 1e-4;
    let v = (path(eps) - path(-eps)) / (2.0 * eps);
    let a = (path(eps) - 2.0 * path(0.0) + path(-eps)) / (eps * eps);
    assert!(
        (m.velocity.linear - v).amax() < 1e-7,
        "{} {}",
        m.velocity.linear,
        v
    );
    assert!(
        (m.acceleration.linear - a).amax() < 1e-5,
        "{} {}",
        m.acceleration.linear,
        a
    );
}

#[test]
fn the_head_force_of_a_held_tilt_is_g_sin_theta_and_of_a_translation_its_acceleration() {
    let h = hex();
    let g = 9.81;
    for theta in [-0.3f64, -0.05, 0.1, 0.4] {
        let mut x = State::zeros();
        x[ix::THETA_LONG] = theta;
        let f = h.head_specific_force(&h.mca_motion(&x), g);
        assert!((f.x - g * theta.sin()).abs() < 1e-12, "{f}");
        assert!(f.y.abs() < 1e-12);
        let mut x = State::zeros();
        x[ix::THETA_LAT] = theta;
        let f = h.head_specific_force(&h.mca_motion(&x), g);
        assert!((f.y + g * theta.sin()).abs() < 1e-12, "{f}");
        assert!(f.x.abs() < 1e-12);
    }
    let mut x = State::zeros();
    x[ix::S_LONG] = 0.2;
    x[ix::V_LAT] = 0.3;
    x[ix::A_LONG_TRAN] = 1.5;
    x[ix::A_LAT_TRAN] = -2.5;
    let f = h.head_specific_force(&h.mca_motion(&x), g);
    assert!((f - Vector3::new(1.5, -2.5, g)).amax() < 1e-12, "{f}");
}

#[test]
fn the_single_axis_reach_is_where_a_leg_meets_its_stroke() {
    let h = hex();
    for dof in Dof::ALL {
        let (neg, pos) = workspace::single_axis_reach(&h, dof);
        assert!(neg > 0.0 && pos > 0.0, "{dof:?}");
        for v in [-neg, pos] {
            let inside = h.legs(&workspace::dof_pose(&h, dof, v * (1.0 - 1e-4)));
            let outside = h.legs(&workspace::dof_pose(&h, dof, v * (1.0 + 1e-3)));
            assert!(h.in_stroke(&inside), "{dof:?} {v}");
            assert!(!h.in_stroke(&outside), "{dof:?} {v}");
        }
    }
    // heave: every leg the same, so its reach is where they reach an end of the stroke together
    let (down, up) = workspace::single_axis_reach(&h, Dof::Heave);
    let legs_up = h.legs(&workspace::dof_pose(&h, Dof::Heave, up));
    let legs_down = h.legs(&workspace::dof_pose(&h, Dof::Heave, -down));
    assert!(legs_up.iter().all(|l| (l - h.leg_max).abs() < 1e-5));
    assert!(legs_down.iter().all(|l| (l - h.leg_min).abs() < 1e-5));
}

#[test]
fn the_tilt_reach_shrinks_away_from_the_centre() {
    let h = hex();
    let cap = 60f64.to_radians();
    let centre = workspace::tilt_reach(&h, 0.0, 0.0, cap).unwrap();
    let off = workspace::tilt_reach(&h, 0.3, 0.2, cap).unwrap();
    assert!(centre > off && off > 0.0, "{centre} {off}");
    assert!(workspace::tilt_reach(&h, 5.0, 0.0, cap).is_none());
}

#[test]
fn a_bad_geometry_is_refused_by_key() {
    let cfg = HexapodConfig {
        stroke_m: -1.0,
        ..HexapodConfig::default()
    };
    assert_eq!(Hexapod::new(&cfg).unwrap_err().key, "hexapod.stroke_m");
    let cfg = HexapodConfig {
        stroke_m: 10.0,
        ..HexapodConfig::default()
    };
    assert_eq!(Hexapod::new(&cfg).unwrap_err().key, "hexapod.stroke_m");
    // the platform's joints in one point: the legs cannot hold a moment
    let cfg = HexapodConfig {
        platform_radius_m: 1e-7,
        ..HexapodConfig::default()
    };
    assert!(Hexapod::new(&cfg).is_err());
}

#[test]
fn forward_kinematics_of_non_finite_legs_is_an_error() {
    let h = hex();
    let mut legs = h.legs(&h.neutral_pose());
    legs[2] = f64::NAN;
    assert!(h.forward(&legs, &h.neutral_pose()).is_err());
}
