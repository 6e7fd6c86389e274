//! The FMI 2.0 co-simulation functions (the cdylib's exports), over libmca's supervised
//! controller.
//!
//! The types are those of the standard's `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h`
//! (`fmi2Real` = `double`, `fmi2Integer` and `fmi2Boolean` = `int`, `fmi2Component` = `void *`,
//! `fmi2Status` an `int` from `fmi2OK` = 0 to `fmi2Pending` = 5). No panic crosses the boundary:
//! each function catches one and reports `fmi2Fatal`.

#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use mca::McaController;
use mca_config::Config;
use mca_hexapod::Hexapod;
use mca_model::{iy, Dof, Input, Output, PlatformModel, State, NX};

use crate::{vr, Kind, PARAMETERS};

/// `fmi2OK`.
pub const FMI2_OK: c_int = 0;
/// `fmi2Warning`.
pub const FMI2_WARNING: c_int = 1;
/// `fmi2Discard`.
pub const FMI2_DISCARD: c_int = 2;
/// `fmi2Error`.
pub const FMI2_ERROR: c_int = 3;
/// `fmi2Fatal`.
pub const FMI2_FATAL: c_int = 4;

/// `fmi2CoSimulation`, the only type this FMU is.
pub const FMI2_CO_SIMULATION: c_int = 1;

/// `fmi2CallbackLogger`: `(environment, instance name, status, category, format, ...)`.
pub type Fmi2Logger = Option<
    unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, ...),
>;

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    /// Messages to the importer.
    pub logger: Fmi2Logger,
    /// Not used (`canNotUseMemoryManagementFunctions`).
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// Not used.
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// Not used (no asynchronous steps).
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, c_int)>,
    /// The importer's environment, handed back to the logger.
    pub component_environment: *mut c_void,
}

#[derive(Clone, Debug)]
enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(CString),
}

impl Value {
    fn parse(kind: Kind, text: &str) -> Option<Self> {
        Some(match kind {
            Kind::Real => Self::Real(text.parse().ok()?),
            Kind::Integer => Self::Integer(text.parse().ok()?),
            Kind::Boolean => Self::Boolean(text.parse().ok()?),
            Kind::String => Self::String(CString::new(text).ok()?),
        })
    }

    fn toml(&self) -> toml::Value {
        match self {
            Self::Real(x) => toml::Value::Float(*x),
            Self::Integer(x) => toml::Value::Integer(i64::from(*x)),
            Self::Boolean(x) => toml::Value::Boolean(*x),
            Self::String(x) => toml::Value::String(x.to_string_lossy().into_owned()),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Instantiated,
    Initialising,
    Running,
    Terminated,
}

/// The controller, its platform model and the state: what runs between initialisation and
/// termination.
struct Run {
    model: PlatformModel,
    hex: Hexapod,
    ctl: McaController,
    /// The canal model the yaw rate passes through (6-DoF with `perception.enabled`).
    canal: Option<mca_scenarios::Canal>,
    six: bool,
    ts: f64,
    x: State,
    u: Input,
    /// The pose, the legs and the felt force of `x`, made once a step (an importer reads
    /// every output after each).
    pose: [f64; 6],
    legs: [f64; 6],
    felt: Output,
    status: i32,
    rung: i32,
    supervisor: i32,
    admissible: bool,
}

impl Run {
    fn new(text: &str) -> Result<Self, String> {
        let cfg =
            Config::from_toml_str(text, "the FMU's configuration").map_err(|e| e.to_string())?;
        Self::of(&cfg, "nmpc")
    }

    fn of(cfg: &Config, kind: &str) -> Result<Self, String> {
        let sc = mca::supervised(cfg, kind, None, None, None, None).map_err(|(_, m)| m)?;
        let hex = Hexapod::new(&cfg.hexapod).map_err(|e| e.to_string())?;
        let model = PlatformModel::new(&cfg.model());
        let six = cfg.model().dof() == Dof::Six;
        let p = &cfg.perception;
        let canal = if six && p.enabled {
            mca_scenarios::Canal::new(p.canal_tau_a_s, p.canal_tau_l_s, cfg.platform.ts_s)
        } else {
            None
        };
        let ctl = McaController::of(sc);
        let supervisor = ctl.supervised().supervisor().state() as i32;
        let mut run = Self {
            model,
            hex,
            ctl,
            canal,
            six,
            ts: cfg.platform.ts_s,
            x: State::zeros(),
            u: Input::zeros(),
            pose: [0.0; 6],
            legs: [0.0; 6],
            felt: Output::zeros(),
            status: 0,
            rung: 0,
            supervisor,
            admissible: true,
        };
        run.publish();
        Ok(run)
    }

    /// The outputs of the state reached.
    fn publish(&mut self) {
        self.pose = Hexapod::mca_dofs(&self.x);
        self.legs = self.hex.legs(&self.hex.mca_pose(&self.x));
        self.felt = self.model.output(&self.x);
    }

    /// One controller step from `x` with the reference `r` (as received), the plant the model.
    fn step(&mut self, x: &State, r: &[f64; 4]) -> Result<(), String> {
        let mut s = Output::new(r[0], r[1], 0.0, 0.0);
        if self.six {
            s[iy::F_VERT] = r[2];
            s[iy::OMEGA_YAW] = r[3];
            if let Some(c) = self.canal.as_mut() {
                // a non-finite rate is the guard's to replace; the filter's state stays finite
                let w = r[3];
                let perceived = c.step(if w.is_finite() { w } else { 0.0 });
                if w.is_finite() {
                    s[iy::OMEGA_YAW] = perceived;
                }
            }
        }
        let st = self.ctl.step(x, 1, |_| s).map_err(|(_, m)| m)?;
        self.u = st.u;
        self.status = st.report.status as i32;
        self.rung = st.supervisor.rung.index() as i32;
        self.supervisor = st.supervisor.state as i32;
        self.admissible = st.supervisor.admissible;
        self.x = self.model.step(x, &st.u);
        Ok(())
    }

    fn real(&self, v: u32) -> Option<f64> {
        let x = &self.x;
        Some(match v {
            _ if (vr::POSE..vr::POSE + 6).contains(&v) => self.pose[(v - vr::POSE) as usize],
            _ if (vr::LEGS..vr::LEGS + 6).contains(&v) => self.legs[(v - vr::LEGS) as usize],
            _ if (vr::FELT..vr::FELT + 4).contains(&v) => self.felt[(v - vr::FELT) as usize],
            _ if (vr::COMMAND..vr::COMMAND + 6).contains(&v) => self.u[(v - vr::COMMAND) as usize],
            _ if (vr::STATE..vr::STATE + NX as u32).contains(&v) => x[(v - vr::STATE) as usize],
            _ => return None,
        })
    }
}

/// One FMU instance (`fmi2Component`).
pub struct Instance {
    name: CString,
    logger: Fmi2Logger,
    env: *mut c_void,
    config: String,
    measured: bool,
    starts: Vec<Value>,
    params: Vec<Value>,
    reference: [f64; 4],
    request: i32,
    request_taken: i32,
    measured_x: [f64; NX],
    run: Option<Run>,
    /// The parameters changed since `run` was made.
    dirty: bool,
    phase: Phase,
    time: f64,
}

impl Instance {
    fn log(&self, status: c_int, category: &str, msg: &str) {
        log_to(self.logger, self.env, &self.name, status, category, msg);
    }

    fn error(&self, msg: &str) -> c_int {
        self.log(FMI2_ERROR, "logStatusError", msg);
        FMI2_ERROR
    }

    /// The configuration with the parameters' values.
    fn config(&self) -> Result<(Config, String), String> {
        let mut table: toml::Table = self
            .config
            .parse()
            .map_err(|e| format!("resources/config.toml: {e}"))?;
        let mut kind = "nmpc".to_owned();
        for (p, v) in PARAMETERS.iter().zip(&self.params) {
            if p.key.is_empty() {
                if let Value::String(s) = v {
                    kind = s.to_string_lossy().into_owned();
                }
                continue;
            }
            crate::set_parameter(p, &mut table, v.toml());
        }
        let text = toml::to_string(&table).map_err(|e| e.to_string())?;
        let cfg = Config::from_toml_str(&text, "the FMU's configuration with its parameters")
            .map_err(|e| e.to_string())?;
        Ok((cfg, kind))
    }

    fn ensure_run(&mut self) -> Result<(), String> {
        if self.run.is_some() && !self.dirty {
            return Ok(());
        }
        let (cfg, kind) = self.config()?;
        if !matches!(kind.as_str(), "nmpc" | "washout") {
            return Err(format!(
                "parameter controller: {kind:?} is neither nmpc nor washout"
            ));
        }
        self.run = Some(Run::of(&cfg, &kind)?);
        self.dirty = false;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        if self.phase != Phase::Running {
            return Err(
                "fmi2DoStep before fmi2ExitInitializationMode or after fmi2Terminate".into(),
            );
        }
        let Some(run) = self.run.as_mut() else {
            return Err("no controller (initialisation failed)".into());
        };
        let ts = run.ts;
        let n = (h / ts).round();
        if !(h.is_finite() && n >= 1.0 && (n * ts - h).abs() <= 1e-9 * ts.max(h)) {
            return Err(format!(
                "communication step {h} s: a whole number of the controller's steps of {ts} s"
            ));
        }
        if self.request != self.request_taken {
            self.request_taken = self.request;
            run.ctl.request(self.request)?;
        }
        for k in 0..n as usize {
            let x = if self.measured && k == 0 {
                State::from_column_slice(&self.measured_x)
            } else {
                run.x
            };
            run.step(&x, &self.reference)?;
        }
        run.publish();
        self.time = t + h;
        Ok(())
    }
}

fn log_to(logger: Fmi2Logger, env: *mut c_void, name: &CStr, status: c_int, cat: &str, msg: &str) {
    if let Some(f) = logger {
        let cat = CString::new(cat).unwrap_or_default();
        // the message is the format, its percent signs doubled: it reads no argument, so that
        // a logger that prints the format as it is shows the message too
        let msg = CString::new(msg.replace('\0', " ").replace('%', "%%")).unwrap_or_default();
        // SAFETY: the importer's logger, with a format that reads no argument
        unsafe { f(env, name.as_ptr(), status, cat.as_ptr(), msg.as_ptr()) };
    }
}

/// Runs `f` on the instance, turning a panic into `fmi2Fatal`.
unsafe fn with(c: *mut c_void, f: impl FnOnce(&mut Instance) -> c_int) -> c_int {
    let Some(inst) = c.cast::<Instance>().as_mut() else {
        return FMI2_ERROR;
    };
    match catch_unwind(AssertUnwindSafe(|| f(inst))) {
        Ok(s) => s,
        Err(_) => {
            inst.log(
                FMI2_FATAL,
                "logStatusFatal",
                "a panic inside the FMU (a bug: please report it)",
            );
            FMI2_FATAL
        }
    }
}

/// The path of a `file:` URI (percent-decoded), as FMI 2.0 gives the resources' location.
pub fn path_of_uri(uri: &str) -> Option<PathBuf> {
    let rest = uri.strip_prefix("file:")?;
    let rest = rest
        .strip_prefix("//localhost")
        .or_else(|| rest.strip_prefix("//"))
        .unwrap_or(rest);
    let mut bytes = Vec::with_capacity(rest.len());
    let b = rest.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            let hex = std::str::from_utf8(&b[i + 1..i + 3]).ok()?;
            bytes.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            bytes.push(b[i]);
            i += 1;
        }
    }
    let mut s = String::from_utf8(bytes).ok()?;
    // file:///C:/dir on Windows
    if s.len() > 2 && s.as_bytes()[0] == b'/' && s.as_bytes()[2] == b':' {
        s.remove(0);
    }
    Some(PathBuf::from(s))
}

unsafe fn str_arg<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        CStr::from_ptr(p).to_str().ok()
    }
}

fn instantiate(
    name: &CStr,
    fmu_type: c_int,
    guid: Option<&str>,
    resources: Option<&str>,
    logger: Fmi2Logger,
    env: *mut c_void,
) -> Result<Instance, String> {
    if fmu_type != FMI2_CO_SIMULATION {
        return Err("this FMU is for co-simulation only (fmi2CoSimulation)".into());
    }
    let uri = resources.ok_or("no resource location")?;
    let dir =
        path_of_uri(uri).ok_or_else(|| format!("resource location {uri:?}: not a file URI"))?;
    let read = |f: &str| {
        std::fs::read_to_string(dir.join(f)).map_err(|e| format!("{}: {e}", dir.join(f).display()))
    };
    let config = read(crate::CONFIG_RESOURCE)?;
    let options = read(crate::OPTIONS_RESOURCE)?;
    let expected = crate::guid(&config, &options);
    if let Some(g) = guid {
        if g != expected {
            return Err(format!(
                "GUID {g}: this library and its resources make {expected} (a model description \
                 of another build)"
            ));
        }
    }
    let measured = options
        .parse::<toml::Table>()
        .map_err(|e| format!("resources/{}: {e}", crate::OPTIONS_RESOURCE))?
        .get("measured_state")
        .and_then(toml::Value::as_bool)
        .unwrap_or(false);
    let table: toml::Table = config
        .parse()
        .map_err(|e| format!("resources/{}: {e}", crate::CONFIG_RESOURCE))?;
    let mut starts = Vec::with_capacity(PARAMETERS.len());
    for p in &PARAMETERS {
        let t = crate::parameter_start(p, &table)?;
        starts.push(Value::parse(p.kind, &t).ok_or_else(|| format!("{}: {t:?}", p.name))?);
    }
    // the configuration must make a controller now, so that a bad file fails at instantiation
    Run::new(&config)?;
    Ok(Instance {
        name: name.to_owned(),
        logger,
        env,
        config,
        measured,
        params: starts.clone(),
        starts,
        reference: [0.0; 4],
        request: 0,
        request_taken: 0,
        measured_x: [0.0; NX],
        run: None,
        dirty: true,
        phase: Phase::Instantiated,
        time: 0.0,
    })
}

/// `fmi2Instantiate`: null where the FMU cannot be made (the reason logged).
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    fmu_guid: *const c_char,
    fmu_resource_location: *const c_char,
    functions: *const Fmi2CallbackFunctions,
    _visible: c_int,
    _logging_on: c_int,
) -> *mut c_void {
    let (logger, env) = functions
        .as_ref()
        .map_or((None, std::ptr::null_mut()), |f| {
            (f.logger, f.component_environment)
        });
    let name = if instance_name.is_null() {
        c"mca".to_owned()
    } else {
        CStr::from_ptr(instance_name).to_owned()
    };
    let guid = str_arg(fmu_guid);
    let res = str_arg(fmu_resource_location);
    match catch_unwind(AssertUnwindSafe(|| {
        instantiate(&name, fmu_type, guid, res, logger, env)
    })) {
        Ok(Ok(inst)) => Box::into_raw(Box::new(inst)).cast(),
        Ok(Err(msg)) => {
            log_to(logger, env, &name, FMI2_ERROR, "logStatusError", &msg);
            std::ptr::null_mut()
        }
        Err(_) => {
            log_to(
                logger,
                env,
                &name,
                FMI2_FATAL,
                "logStatusFatal",
                "a panic inside the FMU",
            );
            std::ptr::null_mut()
        }
    }
}

/// `fmi2FreeInstance`.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        drop(Box::from_raw(c.cast::<Instance>()));
    }
}

/// `fmi2GetTypesPlatform`.
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`.
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2SetDebugLogging`: errors are always logged; nothing else is.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: *mut c_void,
    _logging_on: c_int,
    _n: usize,
    _categories: *const *const c_char,
) -> c_int {
    with(c, |_| FMI2_OK)
}

/// `fmi2SetupExperiment`: the start time.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: *mut c_void,
    _tolerance_defined: c_int,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: c_int,
    _stop_time: f64,
) -> c_int {
    with(c, |i| {
        i.time = start_time;
        FMI2_OK
    })
}

/// `fmi2EnterInitializationMode`.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> c_int {
    with(c, |i| {
        i.phase = Phase::Initialising;
        FMI2_OK
    })
}

/// `fmi2ExitInitializationMode`: the controller made with the parameters.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> c_int {
    with(c, |i| match i.ensure_run() {
        Ok(()) => {
            i.phase = Phase::Running;
            FMI2_OK
        }
        Err(m) => i.error(&m),
    })
}

/// `fmi2Terminate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: *mut c_void) -> c_int {
    with(c, |i| {
        i.phase = Phase::Terminated;
        FMI2_OK
    })
}

/// `fmi2Reset`: back to the state after instantiation (the parameters' start values).
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: *mut c_void) -> c_int {
    with(c, |i| {
        i.params = i.starts.clone();
        i.reference = [0.0; 4];
        i.request = 0;
        i.request_taken = 0;
        i.measured_x = [0.0; NX];
        i.run = None;
        i.dirty = true;
        i.phase = Phase::Instantiated;
        i.time = 0.0;
        FMI2_OK
    })
}

unsafe fn refs<'a>(vr: *const c_uint, n: usize) -> &'a [c_uint] {
    if n == 0 || vr.is_null() {
        &[]
    } else {
        std::slice::from_raw_parts(vr, n)
    }
}

/// Reads values of one type: `get(instance, vr)` for each, or an error naming the first
/// unknown reference.
unsafe fn get_values<T: Copy>(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    out: *mut T,
    what: &str,
    get: impl Fn(&mut Instance, c_uint) -> Result<Option<T>, String>,
) -> c_int {
    with(c, |i| {
        if n > 0 && out.is_null() {
            return i.error(&format!("fmi2Get{what}: a null value array"));
        }
        for (k, &r) in refs(vr, n).iter().enumerate() {
            match get(i, r) {
                Ok(Some(v)) => *out.add(k) = v,
                Ok(None) => {
                    return i.error(&format!(
                        "fmi2Get{what}: no {what} variable of value reference {r}"
                    ))
                }
                Err(m) => return i.error(&m),
            }
        }
        FMI2_OK
    })
}

fn run_of(i: &mut Instance) -> Result<&Run, String> {
    i.ensure_run()?;
    Ok(i.run.as_ref().expect("made by ensure_run"))
}

fn param_value(i: &Instance, kind: Kind, r: c_uint) -> Option<&Value> {
    crate::parameter_of(kind, r).map(|p| &i.params[p])
}

/// `fmi2GetReal`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut f64,
) -> c_int {
    get_values(c, vr, n, value, "Real", |i, r| {
        if (vr::REFERENCE..vr::REFERENCE + 4).contains(&r) {
            return Ok(Some(i.reference[(r - vr::REFERENCE) as usize]));
        }
        if (vr::MEASURED..vr::MEASURED + NX as u32).contains(&r) {
            return Ok(Some(i.measured_x[(r - vr::MEASURED) as usize]));
        }
        if let Some(Value::Real(x)) = param_value(i, Kind::Real, r) {
            return Ok(Some(*x));
        }
        Ok(run_of(i)?.real(r))
    })
}

/// `fmi2GetInteger`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut c_int,
) -> c_int {
    get_values(c, vr, n, value, "Integer", |i, r| {
        if r == vr::REQUEST {
            return Ok(Some(i.request));
        }
        if let Some(Value::Integer(x)) = param_value(i, Kind::Integer, r) {
            return Ok(Some(*x));
        }
        let run = run_of(i)?;
        Ok(match r {
            vr::SUPERVISOR => Some(run.supervisor),
            vr::RUNG => Some(run.rung),
            vr::STATUS => Some(run.status),
            _ => None,
        })
    })
}

/// `fmi2GetBoolean`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut c_int,
) -> c_int {
    get_values(c, vr, n, value, "Boolean", |i, r| {
        if let Some(Value::Boolean(x)) = param_value(i, Kind::Boolean, r) {
            return Ok(Some(c_int::from(*x)));
        }
        if r == vr::ADMISSIBLE {
            return Ok(Some(c_int::from(run_of(i)?.admissible)));
        }
        Ok(None)
    })
}

/// `fmi2GetString`: the pointers live until the parameter is set again or the instance freed.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut *const c_char,
) -> c_int {
    get_values(c, vr, n, value, "String", |i, r| {
        Ok(match param_value(i, Kind::String, r) {
            Some(Value::String(s)) => Some(s.as_ptr()),
            _ => None,
        })
    })
}

/// Writes values of one type: `set(instance, vr, value)` for each.
unsafe fn set_values<T: Copy>(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const T,
    what: &str,
    set: impl Fn(&mut Instance, c_uint, T) -> Result<(), String>,
) -> c_int {
    with(c, |i| {
        if n > 0 && value.is_null() {
            return i.error(&format!("fmi2Set{what}: a null value array"));
        }
        for (k, &r) in refs(vr, n).iter().enumerate() {
            if let Err(m) = set(i, r, *value.add(k)) {
                return i.error(&format!("fmi2Set{what}: {m}"));
            }
        }
        FMI2_OK
    })
}

/// Sets parameter `r` of type `kind`, where the phase allows it.
fn set_param(i: &mut Instance, kind: Kind, r: c_uint, v: Value) -> Result<(), String> {
    let Some(p) = crate::parameter_of(kind, r) else {
        return Err(format!("no settable variable of value reference {r}"));
    };
    if matches!(i.phase, Phase::Running | Phase::Terminated) {
        return Err(format!(
            "parameter {} is fixed: set it before fmi2ExitInitializationMode",
            PARAMETERS[p].name
        ));
    }
    i.params[p] = v;
    i.dirty = true;
    Ok(())
}

/// `fmi2SetReal`: the inputs, and the real parameters before initialisation ends.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const f64,
) -> c_int {
    set_values(c, vr, n, value, "Real", |i, r, v| {
        if (vr::REFERENCE..vr::REFERENCE + 4).contains(&r) {
            let k = (r - vr::REFERENCE) as usize;
            let six = i.run.as_ref().map(|run| run.six);
            if k >= 2 && six == Some(false) {
                return Err(format!("no input of value reference {r} in a 4-DoF FMU"));
            }
            i.reference[k] = v;
            return Ok(());
        }
        if i.measured && (vr::MEASURED..vr::MEASURED + NX as u32).contains(&r) {
            i.measured_x[(r - vr::MEASURED) as usize] = v;
            return Ok(());
        }
        set_param(i, Kind::Real, r, Value::Real(v))
    })
}

/// `fmi2SetInteger`: `request`, and the integer parameters.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const c_int,
) -> c_int {
    set_values(c, vr, n, value, "Integer", |i, r, v| {
        if r == vr::REQUEST {
            if !(0..=3).contains(&v) {
                return Err(format!("request {v}: 0 none, 1 engage, 2 wash out, 3 park"));
            }
            i.request = v;
            return Ok(());
        }
        set_param(i, Kind::Integer, r, Value::Integer(v))
    })
}

/// `fmi2SetBoolean`: the boolean parameters.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const c_int,
) -> c_int {
    set_values(c, vr, n, value, "Boolean", |i, r, v| {
        set_param(i, Kind::Boolean, r, Value::Boolean(v != 0))
    })
}

/// `fmi2SetString`: the string parameters.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const *const c_char,
) -> c_int {
    set_values(c, vr, n, value, "String", |i, r, v| {
        if v.is_null() {
            return Err(format!("a null string for value reference {r}"));
        }
        // SAFETY: the importer's NUL-terminated string
        let s = unsafe { CStr::from_ptr(v) }.to_owned();
        set_param(i, Kind::String, r, Value::String(s))
    })
}

/// `fmi2DoStep`: `h / Ts` controller steps from the current state with the inputs held.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: *mut c_void,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior: c_int,
) -> c_int {
    with(c, |i| {
        match i.do_step(current_communication_point, communication_step_size) {
            Ok(()) => FMI2_OK,
            Err(m) => i.error(&m),
        }
    })
}

/// `fmi2CancelStep`: steps are never asynchronous.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: *mut c_void) -> c_int {
    with(c, |i| i.error("fmi2CancelStep: steps are synchronous"))
}

/// `fmi2GetStatus`: no asynchronous step to ask about.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: *mut c_void, _s: c_int, _v: *mut c_int) -> c_int {
    with(c, |_| FMI2_DISCARD)
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` (1), the end of the last step.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: *mut c_void, s: c_int, v: *mut f64) -> c_int {
    with(c, |i| {
        if s == 1 && !v.is_null() {
            *v = i.time;
            FMI2_OK
        } else {
            FMI2_DISCARD
        }
    })
}

/// `fmi2GetIntegerStatus`: none.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(c: *mut c_void, _s: c_int, _v: *mut c_int) -> c_int {
    with(c, |_| FMI2_DISCARD)
}

/// `fmi2GetBooleanStatus`: none (`fmi2Terminated` is never set).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: *mut c_void, _s: c_int, _v: *mut c_int) -> c_int {
    with(c, |_| FMI2_DISCARD)
}

/// `fmi2GetStringStatus`: none.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: *mut c_void,
    _s: c_int,
    _v: *mut *const c_char,
) -> c_int {
    with(c, |_| FMI2_DISCARD)
}

/// `fmi2SetRealInputDerivatives`: the inputs are held over a step, not interpolated.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: *mut c_void,
    _vr: *const c_uint,
    _n: usize,
    _order: *const c_int,
    _value: *const f64,
) -> c_int {
    with(c, |i| {
        i.error("fmi2SetRealInputDerivatives: the inputs are held over a step")
    })
}

/// `fmi2GetRealOutputDerivatives`: none.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: *mut c_void,
    _vr: *const c_uint,
    _n: usize,
    _order: *const c_int,
    _value: *mut f64,
) -> c_int {
    with(c, |i| i.error("fmi2GetRealOutputDerivatives: not provided"))
}

/// `fmi2GetFMUstate`: not provided (`canGetAndSetFMUstate = false`).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: *mut c_void, _s: *mut *mut c_void) -> c_int {
    with(c, |i| i.error("fmi2GetFMUstate: not provided"))
}

/// `fmi2SetFMUstate`: not provided.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: *mut c_void, _s: *mut c_void) -> c_int {
    with(c, |i| i.error("fmi2SetFMUstate: not provided"))
}

/// `fmi2FreeFMUstate`: not provided.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: *mut c_void, _s: *mut *mut c_void) -> c_int {
    with(c, |i| i.error("fmi2FreeFMUstate: not provided"))
}

/// `fmi2SerializedFMUstateSize`: not provided.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: *mut c_void,
    _s: *mut c_void,
    _size: *mut usize,
) -> c_int {
    with(c, |i| i.error("fmi2SerializedFMUstateSize: not provided"))
}

/// `fmi2SerializeFMUstate`: not provided.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: *mut c_void,
    _s: *mut c_void,
    _bytes: *mut c_char,
    _size: usize,
) -> c_int {
    with(c, |i| i.error("fmi2SerializeFMUstate: not provided"))
}

/// `fmi2DeSerializeFMUstate`: not provided.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: *mut c_void,
    _bytes: *const c_char,
    _size: usize,
    _s: *mut *mut c_void,
) -> c_int {
    with(c, |i| i.error("fmi2DeSerializeFMUstate: not provided"))
}

/// `fmi2GetDirectionalDerivative`: not provided.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: *mut c_void,
    _unknown: *const c_uint,
    _n_unknown: usize,
    _known: *const c_uint,
    _n_known: usize,
    _dv_known: *const f64,
    _dv_unknown: *mut f64,
) -> c_int {
    with(c, |i| i.error("fmi2GetDirectionalDerivative: not provided"))
}
