//! The FMU's functions called as an importer calls them: a closed loop through them is
//! `mca run`'s closed loop step for step (the importer FMPy checks the packed FMU in
//! `tests/fmu`); the model description's references are unique and its starts the
//! configuration's; refusals are statuses with messages.

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::path::Path;
use std::ptr::null_mut;
use std::sync::Mutex;

use mca_config::Config;
use mca_fmu::fmi2::*;
use mca_fmu::{vr, Build};
use mca_scenarios::{Scenario, ScenarioParams};
use mca_sim::faults::Faults;
use mca_sim::{simulate, Setup};

static MESSAGES: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// The importer's logger. Rust cannot define a C-variadic function; the FMU calls its logger
/// with a format that reads no argument, and on the C calling conventions a function of the
/// fixed arguments receives such a call as a variadic one does (as FMPy's ctypes logger does).
unsafe extern "C" fn logger(
    _env: *mut c_void,
    _name: *const c_char,
    _status: c_int,
    _category: *const c_char,
    message: *const c_char,
) {
    let m = CStr::from_ptr(message).to_string_lossy().into_owned();
    MESSAGES.lock().unwrap().push(m);
}

fn last_message() -> String {
    MESSAGES.lock().unwrap().last().cloned().unwrap_or_default()
}

/// An unpacked FMU of `cfg` in a fresh folder: its GUID and its resources' URI.
fn unpacked(cfg: &Config, measured: bool) -> (CString, CString, tempdir::Dir) {
    let dir = tempdir::Dir::new();
    let res = dir.0.join("resources with space");
    std::fs::create_dir_all(&res).unwrap();
    let text = cfg.to_toml();
    let options = mca_fmu::options_toml(measured);
    std::fs::write(res.join(mca_fmu::CONFIG_RESOURCE), &text).unwrap();
    std::fs::write(res.join(mca_fmu::OPTIONS_RESOURCE), &options).unwrap();
    let uri = format!("file://{}", res.display()).replace(' ', "%20");
    (
        CString::new(mca_fmu::guid(&text, &options)).unwrap(),
        CString::new(uri).unwrap(),
        dir,
    )
}

mod tempdir {
    /// A folder removed when dropped.
    pub struct Dir(pub std::path::PathBuf);
    impl Dir {
        pub fn new() -> Self {
            use std::sync::atomic::{AtomicU32, Ordering};
            static N: AtomicU32 = AtomicU32::new(0);
            let p = std::env::temp_dir().join(format!(
                "mca-fmu-{}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&p).unwrap();
            Self(p)
        }
    }
    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn callbacks() -> Fmi2CallbackFunctions {
    Fmi2CallbackFunctions {
        // SAFETY: see `logger`
        logger: Some(unsafe {
            std::mem::transmute::<
                unsafe extern "C" fn(
                    *mut c_void,
                    *const c_char,
                    c_int,
                    *const c_char,
                    *const c_char,
                ),
                unsafe extern "C" fn(
                    *mut c_void,
                    *const c_char,
                    c_int,
                    *const c_char,
                    *const c_char,
                    ...
                ),
            >(logger)
        }),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: null_mut(),
    }
}

unsafe fn instantiate(guid: &CStr, uri: &CStr, cb: &Fmi2CallbackFunctions) -> *mut c_void {
    fmi2Instantiate(
        c"test".as_ptr(),
        FMI2_CO_SIMULATION,
        guid.as_ptr(),
        uri.as_ptr(),
        cb,
        0,
        0,
    )
}

unsafe fn get(c: *mut c_void, r: u32) -> f64 {
    let mut v = f64::NAN;
    assert_eq!(fmi2GetReal(c, &r, 1, &mut v), FMI2_OK, "{}", last_message());
    v
}

unsafe fn set(c: *mut c_void, r: u32, v: f64) {
    assert_eq!(fmi2SetReal(c, &r, 1, &v), FMI2_OK, "{}", last_message());
}

fn config(name: &str) -> Config {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Config::load(&root.join("config").join(name)).unwrap()
}

/// The closed loop through the FMU against `mca run`'s over `seconds` of a scenario: every
/// state and felt output equal.
fn same_as_mca_run(name: &str, scenario: &str, seconds: f64) {
    let mut cfg = config(name);
    // mca run's synthetic scenarios are the vehicle's signals as given (no canal model)
    cfg.perception.enabled = false;
    let r = Scenario::parse(scenario, &ScenarioParams::default())
        .unwrap()
        .reference_for(&cfg.scenario())
        .unwrap();
    let n = ((seconds / r.ts).round() as usize).min(r.len());
    let reference = mca_scenarios::Reference {
        ts: r.ts,
        samples: r.samples[..n].to_vec(),
    };
    let model = mca_model::PlatformModel::new(&cfg.model());
    let mut sc = mca::supervised(&cfg, "nmpc", None, None, None, None).unwrap();
    let setup = Setup {
        model: &model,
        reference: &reference,
        x0: mca_model::State::zeros(),
        preview: cfg.horizon(),
        faults: &Faults::none(),
        emulator: None,
    };
    let trace = simulate(&mut sc, &setup, |_, _, _| {});
    let (guid, uri, _dir) = unpacked(&cfg, false);
    let cb = callbacks();
    unsafe {
        let c = instantiate(&guid, &uri, &cb);
        assert!(!c.is_null(), "{}", last_message());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), FMI2_OK);
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK, "{}", last_message());
        let six = cfg.model().dof() == mca_model::Dof::Six;
        for (k, row) in trace.rows.iter().enumerate() {
            for ch in 0..if six { 4 } else { 2 } {
                assert_eq!(
                    get(c, vr::FELT + ch),
                    row.f[ch as usize],
                    "step {k} felt {ch}"
                );
                set(c, vr::REFERENCE + ch, row.f_ref[ch as usize]);
            }
            for i in 0..18 {
                assert_eq!(get(c, vr::STATE + i), row.x[i as usize], "step {k} x[{i}]");
            }
            assert_eq!(fmi2DoStep(c, k as f64 * r.ts, r.ts, 1), FMI2_OK);
            for i in 0..6 {
                assert_eq!(
                    get(c, vr::COMMAND + i),
                    row.u[i as usize],
                    "step {k} u[{i}]"
                );
            }
        }
        assert_eq!(fmi2Terminate(c), FMI2_OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn a_closed_loop_through_the_fmu_is_mca_runs_step_for_step() {
    same_as_mca_run("paper.toml", "multi-event", 20.0);
}

#[test]
fn a_6dof_closed_loop_through_the_fmu_is_mca_runs_step_for_step() {
    same_as_mca_run("six-dof.toml", "multi-event-6dof", 6.0);
}

#[test]
fn the_description_names_each_reference_once_and_starts_at_the_configuration() {
    for (name, six) in [("paper.toml", false), ("six-dof.toml", true)] {
        let cfg = config(name);
        for measured in [false, true] {
            let text = cfg.to_toml();
            let xml = mca_fmu::description(&Build {
                config_toml: &text,
                six_dof: six,
                ts: cfg.platform.ts_s,
                measured_state: measured,
                model_name: "mca",
                stop_time: 60.0,
            })
            .unwrap();
            let refs: Vec<&str> = xml
                .split("valueReference=\"")
                .skip(1)
                .map(|s| &s[..s.find('"').unwrap()])
                .collect();
            let mut unique = refs.clone();
            unique.sort();
            unique.dedup();
            assert_eq!(unique.len(), refs.len(), "{name}: a value reference twice");
            let count = |s: &str| xml.matches(s).count();
            assert_eq!(count("name=\"x_measured["), if measured { 18 } else { 0 });
            assert_eq!(count("name=\"f_vert\""), usize::from(six));
            assert_eq!(count("name=\"omega_yaw\""), usize::from(six));
            assert!(xml.contains(&format!(
                "name=\"nmpc.horizon\" valueReference=\"{}\"",
                mca_fmu::parameter_vr(3)
            )));
            assert!(xml.contains(&format!("<Integer start=\"{}\"", cfg.nmpc.horizon)));
            assert!(xml.contains(&format!(
                "guid=\"{}\"",
                mca_fmu::guid(&text, &mca_fmu::options_toml(measured))
            )));
            // every output is listed in the model structure
            let outputs = count("causality=\"output\"");
            assert_eq!(count("<Unknown index="), 2 * outputs);
        }
    }
}

#[test]
fn refusals_are_statuses_with_messages() {
    let cfg = config("paper.toml");
    let (guid, uri, _dir) = unpacked(&cfg, false);
    let cb = callbacks();
    unsafe {
        // another GUID, another kind of FMU, no resources
        let c = instantiate(c"{00000000-0000-0000-0000-000000000000}", &uri, &cb);
        assert!(c.is_null());
        assert!(
            last_message().contains("another build"),
            "{}",
            last_message()
        );
        let c = fmi2Instantiate(c"t".as_ptr(), 0, guid.as_ptr(), uri.as_ptr(), &cb, 0, 0);
        assert!(c.is_null());
        assert!(
            last_message().contains("co-simulation"),
            "{}",
            last_message()
        );
        let c = instantiate(&guid, c"file:///no/such/folder", &cb);
        assert!(c.is_null());
        assert!(
            last_message().contains("/no/such/folder"),
            "{}",
            last_message()
        );

        let c = instantiate(&guid, &uri, &cb);
        assert!(!c.is_null());
        // a parameter of the wrong value, named at initialisation
        let h = mca_fmu::parameter_vr(3);
        let bad: c_int = 0;
        assert_eq!(fmi2SetInteger(c, &h, 1, &bad), FMI2_OK);
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_ERROR);
        assert!(
            last_message().contains("nmpc.horizon"),
            "{}",
            last_message()
        );
        assert_eq!(fmi2Reset(c), FMI2_OK);
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK, "{}", last_message());
        // fixed after initialisation
        let v: c_int = 30;
        assert_eq!(fmi2SetInteger(c, &h, 1, &v), FMI2_ERROR);
        assert!(last_message().contains("fixed"), "{}", last_message());
        // an unknown reference, a step that is no multiple of Ts, a request out of range
        let unknown: c_uint = 99_999;
        let mut x = 0.0;
        assert_eq!(fmi2GetReal(c, &unknown, 1, &mut x), FMI2_ERROR);
        assert!(last_message().contains("99999"), "{}", last_message());
        assert_eq!(fmi2DoStep(c, 0.0, 0.015, 1), FMI2_ERROR);
        assert!(last_message().contains("0.015"), "{}", last_message());
        let req = vr::REQUEST;
        let seven: c_int = 7;
        assert_eq!(fmi2SetInteger(c, &req, 1, &seven), FMI2_ERROR);
        assert!(last_message().contains("request 7"), "{}", last_message());
        // a 4-DoF FMU has no vertical input
        let fv = vr::REFERENCE + 2;
        assert_eq!(fmi2SetReal(c, &fv, 1, &1.0), FMI2_ERROR);
        // several controller steps in one communication step
        assert_eq!(fmi2DoStep(c, 0.0, 0.05, 1), FMI2_OK);
        let mut t = 0.0;
        assert_eq!(fmi2GetRealStatus(c, 1, &mut t), FMI2_OK);
        assert!((t - 0.05).abs() < 1e-12);
        fmi2FreeInstance(c);
    }
}

#[test]
fn resource_uris_are_decoded() {
    assert_eq!(
        path_of_uri("file:///tmp/a%20b/resources").unwrap(),
        Path::new("/tmp/a b/resources")
    );
    assert_eq!(
        path_of_uri("file://localhost/tmp/x").unwrap(),
        Path::new("/tmp/x")
    );
    assert_eq!(path_of_uri("file:/tmp/x").unwrap(), Path::new("/tmp/x"));
    assert_eq!(
        path_of_uri("file:///C:/fmu/resources").unwrap(),
        Path::new("C:/fmu/resources")
    );
    assert!(path_of_uri("http://example.org/x").is_none());
    assert!(path_of_uri("file:///bad%zz").is_none());
}

#[test]
fn an_fmu_asked_beyond_the_platforms_reach_keeps_every_limit() {
    // the reference far past what the platform renders, in both degrees of freedom: every
    // state the FMU reaches (its output x) keeps every hard limit, and every leg its stroke
    // where the configuration holds the legs (nmpc.leg_limits)
    for name in ["paper.toml", "six-dof.toml"] {
        let cfg = config(name);
        let cons = mca_model::Constraints::new(&cfg.model());
        let hex = mca_hexapod::Hexapod::new(&cfg.hexapod).unwrap();
        let tol = cfg.supervisor.tolerance;
        let six = cfg.model().dof() == mca_model::Dof::Six;
        let (guid, uri, _dir) = unpacked(&cfg, false);
        let cb = callbacks();
        unsafe {
            let c = instantiate(&guid, &uri, &cb);
            assert!(!c.is_null(), "{}", last_message());
            assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
            assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK, "{}", last_message());
            for k in 0..1500 {
                let t = k as f64 * 0.01;
                let s = if (t * 0.5).sin() > 0.0 { 1.0 } else { -1.0 };
                set(c, vr::REFERENCE, 12.0 * s);
                set(c, vr::REFERENCE + 1, -9.0 * s);
                if six {
                    set(c, vr::REFERENCE + 2, 8.0 * s);
                    set(c, vr::REFERENCE + 3, 1.5 * s);
                }
                assert_eq!(fmi2DoStep(c, t, 0.01, 1), FMI2_OK, "{}", last_message());
                let mut x = mca_model::State::zeros();
                for i in 0..18 {
                    x[i] = get(c, vr::STATE + i as u32);
                }
                let (v, which) = cons.max_state_violation(&x);
                assert!(v <= tol, "{name} step {k}: {} by {v}", which.name());
                let legs: Vec<f64> = (0..6).map(|i| get(c, vr::LEGS + i)).collect();
                assert_eq!(
                    legs,
                    hex.legs(&hex.mca_pose(&x)).to_vec(),
                    "{name} step {k}"
                );
                if cfg.nmpc.leg_limits {
                    assert!(hex.state_leg_excess(&x) <= tol, "{name} step {k}");
                }
            }
            fmi2FreeInstance(c);
        }
    }
}
