//! What `mca serve` sends stays inside the platform's limits: a pose beyond the envelope (a
//! degree of freedom beyond its reach, a leg beyond its stroke) is pulled inside before it goes
//! out; the motion computer refuses what is outside.

use mca_hexapod::{EmulatorConfig, Hexapod, HexapodConfig};
use mca_rt::motion::{pose_of, MotionComputer};
use mca_rt::packet::Dofs;
use mca_rt::serve::dofs_of_state;
use mca_rt::MotionComputerConfig;
use proptest::prelude::*;

fn hex() -> Hexapod {
    Hexapod::new(&HexapodConfig::default()).unwrap()
}

#[test]
fn the_state_commands_the_pose_the_hexapod_crate_computes() {
    let h = hex();
    let mut x = mca_model::State::zeros();
    x[mca_model::ix::S_LONG] = 0.2;
    x[mca_model::ix::S_LAT] = -0.1;
    x[mca_model::ix::THETA_LONG] = 0.05;
    x[mca_model::ix::THETA_LAT] = -0.03;
    let a = h.legs(&h.mca_pose(&x));
    let b = h.legs(&pose_of(&h, &dofs_of_state(&x)));
    for i in 0..6 {
        assert!((a[i] - b[i]).abs() < 1e-12, "leg {i}: {} {}", a[i], b[i]);
    }
    // all six: heave and yaw go out too
    x[mca_model::ix::S_VERT] = 0.12;
    x[mca_model::ix::PSI] = -0.3;
    let d = dofs_of_state(&x);
    assert_eq!((d.q[2], d.q[5]), (0.12, -0.3));
    let a = h.legs(&h.mca_pose(&x));
    let b = h.legs(&pose_of(&h, &d));
    for i in 0..6 {
        assert!(
            (a[i] - b[i]).abs() < 1e-12,
            "6-DoF leg {i}: {} {}",
            a[i],
            b[i]
        );
    }
}

proptest! {
    /// Any pose, however far or not finite, leaves `inside_stroke` with every leg inside.
    #[test]
    fn every_pose_sent_is_inside_the_envelope(
        q in proptest::array::uniform6(-3.0f64..3.0),
        nan in 0usize..8,
    ) {
        let h = hex();
        let mut d = Dofs { q };
        if nan < 6 && q[0] > 2.5 {
            d.q[nan] = f64::NAN;
        }
        let m = MotionComputer::new(&h, &EmulatorConfig::default(), &MotionComputerConfig::default()).unwrap();
        let (out, clamped) = m.envelope().pull_inside(&d);
        // the motion computer accepts it: every leg inside its stroke, every value in reach
        prop_assert!(h.in_stroke(&h.legs(&pose_of(&h, &out))));
        prop_assert_eq!(m.envelope().check(&out), Ok(()));
        if !clamped {
            prop_assert_eq!(out, d);
        } else if out != Dofs::default() {
            // pulled along the way to neutral: the same pose scaled by one factor in (0, 1)
            let (i, _) = d.q.iter().enumerate().fold((0, 0.0), |m, (i, v)| if v.abs() > m.1 { (i, v.abs()) } else { m });
            let k = out.q[i] / d.q[i];
            prop_assert!(k > 0.0 && k < 1.0);
            for j in 0..6 {
                prop_assert!((out.q[j] - k * d.q[j]).abs() < 1e-12);
            }
        }
    }
}
