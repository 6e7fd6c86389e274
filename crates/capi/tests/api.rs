//! The C interface from Rust: every refusal is a code and a message, never a panic; a step
//! through it is the supervised step of `mca run`.

use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};

use mca::*;

fn last() -> String {
    unsafe { CStr::from_ptr(mca_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn c(s: &str) -> CString {
    CString::new(s).unwrap()
}

#[test]
fn refusals_are_codes_and_messages() {
    unsafe {
        let mut cfg = null_mut();
        assert_eq!(mca_config_from_toml(null(), &mut cfg), MCA_ERR_NULL);
        let t = c("[nmpc]\nhorizon = -3\n");
        assert_eq!(mca_config_from_toml(t.as_ptr(), &mut cfg), MCA_ERR_CONFIG);
        assert!(last().contains("nmpc.horizon"), "{}", last());
        let t = c("[nmpc]\nno_such_key = 1\n");
        assert_eq!(mca_config_from_toml(t.as_ptr(), &mut cfg), MCA_ERR_CONFIG);
        assert!(last().contains("no_such_key"), "{}", last());
        let p = c("/no/such/file.toml");
        assert_eq!(mca_config_load(p.as_ptr(), &mut cfg), MCA_ERR_IO);
        assert!(last().contains("/no/such/file.toml"), "{}", last());

        let t = c("");
        assert_eq!(mca_config_from_toml(t.as_ptr(), &mut cfg), MCA_OK);
        let mut ctl = null_mut();
        let (nmpc, bogus) = (c("nmpc"), c("bogus"));
        assert_eq!(
            mca_controller_new(
                cfg,
                bogus.as_ptr(),
                null(),
                null(),
                null(),
                null(),
                &mut ctl
            ),
            MCA_ERR_ARGUMENT
        );
        assert!(last().contains("bogus"), "{}", last());
        assert_eq!(
            mca_controller_new(
                cfg,
                nmpc.as_ptr(),
                bogus.as_ptr(),
                null(),
                null(),
                null(),
                &mut ctl
            ),
            MCA_ERR_ARGUMENT
        );
        assert!(last().contains("mode `bogus`"), "{}", last());
        let hf = c("hybrid-first");
        assert_eq!(
            mca_controller_new(
                cfg,
                nmpc.as_ptr(),
                null(),
                hf.as_ptr(),
                null(),
                null(),
                &mut ctl
            ),
            MCA_ERR_CONTROLLER
        );
        let hybrid = c("hybrid");
        assert_eq!(
            mca_controller_new(
                cfg,
                hybrid.as_ptr(),
                null(),
                null(),
                null(),
                null(),
                &mut ctl
            ),
            MCA_ERR_ARGUMENT
        );
        assert!(last().contains("table"), "{}", last());
        assert_eq!(
            mca_controller_new(cfg, nmpc.as_ptr(), null(), null(), null(), null(), &mut ctl),
            MCA_OK
        );
        let x = [0.0; MCA_NX];
        let r = [0.5; MCA_NY * 60];
        let mut u = [0.0; MCA_NU];
        let n = mca_config_horizon(cfg) + 1;
        assert_eq!(n, 51);
        assert_eq!(
            mca_controller_step(ctl, x.as_ptr(), r.as_ptr(), 0, u.as_mut_ptr(), null_mut()),
            MCA_ERR_ARGUMENT
        );
        assert_eq!(
            mca_controller_step(
                ctl,
                x.as_ptr(),
                r.as_ptr(),
                n + 1,
                u.as_mut_ptr(),
                null_mut()
            ),
            MCA_ERR_ARGUMENT
        );
        assert_eq!(
            mca_controller_step(
                null_mut(),
                x.as_ptr(),
                r.as_ptr(),
                1,
                u.as_mut_ptr(),
                null_mut()
            ),
            MCA_ERR_NULL
        );
        // a 4-DoF configuration refuses a state with heave or yaw, by name
        let mut heaved = [0.0; MCA_NX];
        heaved[12] = 0.01;
        assert_eq!(
            mca_controller_step(
                ctl,
                heaved.as_ptr(),
                r.as_ptr(),
                n,
                u.as_mut_ptr(),
                null_mut()
            ),
            MCA_ERR_ARGUMENT
        );
        assert!(last().contains("heave and yaw"), "{}", last());
        // a non-finite state is the supervisor's fault, not a crash: a bounded command
        let nan = [f64::NAN; MCA_NX];
        let mut rep = McaReport::default();
        assert_eq!(
            mca_controller_step(ctl, nan.as_ptr(), r.as_ptr(), n, u.as_mut_ptr(), &mut rep),
            MCA_OK
        );
        assert!(u.iter().all(|v| v.is_finite()));
        assert_eq!(rep.supervisor, MCA_SUPERVISOR_FAULT);
        assert_eq!(mca_controller_reset(ctl), MCA_OK);
        mca_controller_free(ctl);
        let bad = c("no-such-scenario");
        let mut re = null_mut();
        assert_eq!(
            mca_reference_new(cfg, bad.as_ptr(), &mut re),
            MCA_ERR_ARGUMENT
        );
        mca_config_free(cfg);
        // freeing null is nothing
        mca_config_free(null_mut());
        mca_controller_free(null_mut());
        mca_reference_free(null_mut());
    }
}

/// Stepping through the interface is the supervised step of `mca run`: the same commands, step
/// for step, as the runner's closed loop on the same configuration.
#[test]
fn a_step_through_the_interface_is_the_runners_step() {
    use mca_config::Config;
    use mca_sim::faults::Faults;
    let cfg_rs = Config::default();
    let reference = mca_scenarios::Scenario::MultiEvent { duration_s: 3.0 }
        .reference_for(&cfg_rs.scenario())
        .unwrap();
    let mut ctrl = <mca_cueing::nmpc::NmpcController>::new(
        &cfg_rs.cueing(),
        mca_implicit::NmpcSettings::from_config(&cfg_rs.nmpc),
        mca_cueing::nmpc::WarmStart::Shift,
    )
    .unwrap();
    let (trace, _) = mca_sim::runner::run(
        &cfg_rs,
        &mut ctrl,
        "multi-event",
        &reference,
        &Faults::none(),
        |_, _, _| {},
    )
    .unwrap();
    unsafe {
        let mut cfg = null_mut();
        let t = c("");
        assert_eq!(mca_config_from_toml(t.as_ptr(), &mut cfg), MCA_OK);
        let mut ctl = null_mut();
        let nmpc = c("nmpc");
        let shift = c("shift");
        assert_eq!(
            mca_controller_new(
                cfg,
                nmpc.as_ptr(),
                null(),
                shift.as_ptr(),
                null(),
                null(),
                &mut ctl
            ),
            MCA_OK
        );
        let r: Vec<f64> = reference
            .samples
            .iter()
            .flat_map(|s| s.iter().copied())
            .collect();
        let n = reference.len();
        let mut x = [0.0; MCA_NX];
        let mut u = [0.0; MCA_NU];
        let mut next = [0.0; MCA_NX];
        for (k, row) in trace.rows.iter().enumerate() {
            let len = (n - k).min(51);
            let mut rep = McaReport::default();
            assert_eq!(
                mca_controller_step(
                    ctl,
                    x.as_ptr(),
                    r[MCA_NY * k..].as_ptr(),
                    len,
                    u.as_mut_ptr(),
                    &mut rep
                ),
                MCA_OK
            );
            for (i, (got, want)) in u.iter().zip(row.u.iter()).enumerate() {
                assert_eq!(got, want, "step {k}, input {i}");
            }
            assert_eq!(rep.rung, row.rung.index() as i32);
            assert_eq!(
                rep.iterations,
                row.report.iterations.map_or(-1, |v| v as i32)
            );
            assert_eq!(
                mca_model_step(cfg, x.as_ptr(), u.as_ptr(), next.as_mut_ptr(), null_mut()),
                MCA_OK
            );
            x = next;
        }
        mca_controller_free(ctl);
        mca_config_free(cfg);
    }
}

#[test]
fn the_version_query_and_macros_agree_with_the_package() {
    let v = unsafe { CStr::from_ptr(mca_version()) }.to_str().unwrap();
    assert_eq!(v, env!("CARGO_PKG_VERSION"));
    assert_eq!(
        v,
        format!("{MCA_VERSION_MAJOR}.{MCA_VERSION_MINOR}.{MCA_VERSION_PATCH}")
    );
}

#[test]
fn the_pose_and_the_legs_are_what_serve_sends() {
    let cfg_text = c("[platform]\ndof = 6\n");
    unsafe {
        let mut cfg = null_mut();
        assert_eq!(mca_config_from_toml(cfg_text.as_ptr(), &mut cfg), MCA_OK);
        let hex = mca_hexapod::Hexapod::new(&mca_config::Config::default().hexapod).unwrap();
        let mut x = [0.0; MCA_NX];
        let (mut pose, mut legs) = ([0.0; 6], [0.0; 6]);
        // neutral: every leg its neutral length
        assert_eq!(
            mca_platform_pose(cfg, x.as_ptr(), pose.as_mut_ptr(), legs.as_mut_ptr()),
            MCA_OK
        );
        assert_eq!(pose, [0.0; 6]);
        for l in legs {
            assert!((l - hex.neutral_leg).abs() < 1e-12, "{l}");
        }
        // a pose of every degree of freedom: serve's mapping (its packets' pose and legs)
        use mca_model::ix;
        for (i, v) in [
            (ix::S_LONG, 0.1),
            (ix::S_LAT, -0.08),
            (ix::S_VERT, 0.05),
            (ix::THETA_LONG, 0.07),
            (ix::THETA_LAT, -0.05),
            (ix::PSI, 0.2),
        ] {
            x[i] = v;
        }
        assert_eq!(
            mca_platform_pose(cfg, x.as_ptr(), pose.as_mut_ptr(), legs.as_mut_ptr()),
            MCA_OK
        );
        let state = mca_model::State::from_column_slice(&x);
        let dofs = mca_rt::serve::dofs_of_state(&state);
        assert_eq!(pose, dofs.q);
        let served = hex.legs(&mca_rt::motion::pose_of(&hex, &dofs));
        for (a, b) in legs.iter().zip(served) {
            assert!((a - b).abs() < 1e-12, "{a} against serve's {b}");
        }
        // either output may be null; a null state is refused
        assert_eq!(
            mca_platform_pose(cfg, x.as_ptr(), null_mut(), legs.as_mut_ptr()),
            MCA_OK
        );
        assert_eq!(
            mca_platform_pose(cfg, null(), pose.as_mut_ptr(), null_mut()),
            MCA_ERR_NULL
        );
        mca_config_free(cfg);
    }
}

#[test]
fn park_washes_out_and_holds_and_engage_engages_again_inside_the_limits() {
    unsafe {
        let mut cfg = null_mut();
        assert_eq!(mca_config_from_toml(c("").as_ptr(), &mut cfg), MCA_OK);
        let mut ctl = null_mut();
        let nmpc = c("nmpc");
        assert_eq!(
            mca_controller_new(cfg, nmpc.as_ptr(), null(), null(), null(), null(), &mut ctl),
            MCA_OK
        );
        let cons = mca_model::Constraints::new(&mca_config::Config::default().model());
        let (mut x, mut next, mut u) = ([0.0; MCA_NX], [0.0; MCA_NX], [0.0; MCA_NU]);
        let r = [1.5, -1.0, 0.0, 0.0];
        let mut rep = McaReport::default();
        let mut run = |ctl: *mut McaController, steps: usize, x: &mut [f64; MCA_NX]| {
            let mut states = Vec::new();
            for _ in 0..steps {
                assert_eq!(
                    mca_controller_step(ctl, x.as_ptr(), r.as_ptr(), 1, u.as_mut_ptr(), &mut rep),
                    MCA_OK
                );
                assert_eq!(
                    mca_model_step(cfg, x.as_ptr(), u.as_ptr(), next.as_mut_ptr(), null_mut()),
                    MCA_OK
                );
                *x = next;
                let (v, _) = cons.max_state_violation(&mca_model::State::from_column_slice(x));
                assert!(v <= 1e-3, "a limit broken by {v}");
                states.push(mca_controller_state(ctl));
            }
            states
        };
        let s = run(ctl, 300, &mut x);
        assert_eq!(*s.last().unwrap(), MCA_SUPERVISOR_ENGAGED);
        assert_eq!(mca_controller_request(ctl, MCA_REQUEST_PARK), MCA_OK);
        let s = run(ctl, 600, &mut x);
        let parked = s
            .iter()
            .position(|&v| v == MCA_SUPERVISOR_PARKED)
            .expect("parks");
        // it holds: still parked on a fresh reference, the platform at rest near neutral
        assert!(
            s[parked..].iter().all(|&v| v == MCA_SUPERVISOR_PARKED),
            "{s:?}"
        );
        // (the supervisor's rest box: near neutral and slow, not exactly at rest)
        assert!(x.iter().all(|v| v.abs() < 0.05), "{x:?}");
        assert_eq!(mca_controller_request(ctl, MCA_REQUEST_ENGAGE), MCA_OK);
        let s = run(ctl, 300, &mut x);
        assert!(s.contains(&MCA_SUPERVISOR_ENGAGING), "{s:?}");
        assert_eq!(*s.last().unwrap(), MCA_SUPERVISOR_ENGAGED);
        // an unknown request is refused by value
        assert_eq!(mca_controller_request(ctl, 7), MCA_ERR_ARGUMENT);
        assert!(last().contains("7 is no MCA_REQUEST_*"), "{}", last());
        assert_eq!(mca_controller_state(null()), -1);
        mca_controller_free(ctl);
        mca_config_free(cfg);
    }
}
