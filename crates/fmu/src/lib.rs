//! # The supervised controller as an FMI 2.0 co-simulation FMU
//!
//! An FMU is a zip of a model description (`modelDescription.xml`), a shared library that
//! exports the FMI functions (`binaries/<platform>/mca.so`) and resources (here the
//! configuration). This crate is both halves: [`description`] writes the model description of a
//! configuration, and the cdylib's `fmi2*` functions ([`fmi2`]) run the configuration's
//! supervised controller, exactly as `mca run` steps it, behind them. `mca fmu build` packs the
//! two (`docs/fmu.md`).
//!
//! Hand-written: the FMI 2.0 interface is a set of C functions and one XML file, and no
//! well-kept crate exports them from Rust.
//!
//! What the FMU is:
//! - **inputs**: the vehicle's specific force at the driver `f_long`, `f_lat` (m/s^2) and, in
//!   6-DoF, `f_vert` (the vertical specific force less gravity, 0 at rest) and the yaw rate
//!   `omega_yaw` (rad/s, through the semicircular-canal model where `perception.enabled`, as
//!   `mca serve` takes it); `request` (0 none, 1 engage, 2 wash out, 3 park: taken when it
//!   changes); in an FMU built with `--measured-state`, the measured state `x_measured[1..18]`;
//! - **outputs**: the platform's pose `pose.*` and leg lengths `leg[1..6]` (what `mca serve`
//!   sends), what the driver feels `felt.*` (the model's output at the state), the command sent
//!   `command[1..6]`, the state `x[1..18]`, the supervisor's state, the rung and the solver's
//!   status;
//! - **parameters**: the main keys of the configuration ([`PARAMETERS`]), their start values
//!   the configuration's.
//!
//! Each communication step of `h = n Ts` takes `n` controller steps with the inputs held; the
//! outputs after it are those of the state reached.

use sha2::{Digest, Sha256};

pub mod fmi2;

/// The FMU's model identifier: the shared library's name in `binaries/<platform>/`.
pub const MODEL_IDENTIFIER: &str = "mca";

/// The configuration file inside the FMU's `resources`.
pub const CONFIG_RESOURCE: &str = "config.toml";

/// The FMU's build options inside its `resources` (`measured_state = true|false`).
pub const OPTIONS_RESOURCE: &str = "fmu.toml";

/// A variable's FMI type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `fmi2Real`.
    Real,
    /// `fmi2Integer`.
    Integer,
    /// `fmi2Boolean`.
    Boolean,
    /// `fmi2String`.
    String,
}

impl Kind {
    fn xml(self) -> &'static str {
        match self {
            Self::Real => "Real",
            Self::Integer => "Integer",
            Self::Boolean => "Boolean",
            Self::String => "String",
        }
    }

    /// The first value reference of this type's parameters (value references are unique over
    /// all types).
    pub const fn parameter_base(self) -> u32 {
        match self {
            Self::Real => 200,
            Self::Integer => 1200,
            Self::Boolean => 2200,
            Self::String => 3200,
        }
    }
}

/// A parameter: its FMI name, type, the configuration key it sets (a path of TOML keys, with
/// an array index where the key is an array) and what it means.
#[derive(Clone, Copy, Debug)]
pub struct Parameter {
    /// The variable's name.
    pub name: &'static str,
    /// Its type.
    pub kind: Kind,
    /// The configuration key (empty: the controller's kind, no key of the file).
    pub key: &'static [&'static str],
    /// The index into the key's array, where it is one.
    pub index: Option<usize>,
    /// Its unit, where it has one.
    pub unit: Option<&'static str>,
    /// What it sets.
    pub description: &'static str,
}

const fn param(
    name: &'static str,
    kind: Kind,
    key: &'static [&'static str],
    unit: Option<&'static str>,
    description: &'static str,
) -> Parameter {
    Parameter {
        name,
        kind,
        key,
        index: None,
        unit,
        description,
    }
}

/// The parameters, in value-reference order within each type (`Kind::parameter_base` plus the
/// position in this list).
pub const PARAMETERS: [Parameter; 16] = [
    param(
        "controller",
        Kind::String,
        &[],
        None,
        "the controller: nmpc or washout (the classical filter)",
    ),
    param(
        "nmpc.mode",
        Kind::String,
        &["nmpc", "mode"],
        None,
        "rti (one SQP iteration per step) or sqp (iterated to tolerance)",
    ),
    param(
        "nmpc.qp",
        Kind::String,
        &["nmpc", "qp"],
        None,
        "the inner QP solver: auto, ipm or active-set",
    ),
    param(
        "nmpc.horizon",
        Kind::Integer,
        &["nmpc", "horizon"],
        None,
        "the NMPC's horizon, steps",
    ),
    param(
        "nmpc.max_iterations",
        Kind::Integer,
        &["nmpc", "max_iterations"],
        None,
        "the SQP iteration cap (sqp)",
    ),
    param(
        "nmpc.time_budget_ms",
        Kind::Real,
        &["nmpc", "time_budget_ms"],
        Some("ms"),
        "the time budget of one solve (0: none; a budget makes the result depend on the machine)",
    ),
    param(
        "nmpc.leg_limits",
        Kind::Boolean,
        &["nmpc", "leg_limits"],
        None,
        "plan inside the hexapod's leg strokes",
    ),
    Parameter {
        index: Some(0),
        ..param(
            "cost.w_f[1]",
            Kind::Real,
            &["cost", "w_f"],
            None,
            "the weight of the longitudinal specific-force error",
        )
    },
    Parameter {
        index: Some(1),
        ..param(
            "cost.w_f[2]",
            Kind::Real,
            &["cost", "w_f"],
            None,
            "the weight of the lateral specific-force error",
        )
    },
    param(
        "cost.w_f_vert",
        Kind::Real,
        &["cost", "w_f_vert"],
        None,
        "the weight of the vertical specific-force error (6-DoF)",
    ),
    param(
        "cost.w_omega_yaw",
        Kind::Real,
        &["cost", "w_omega_yaw"],
        None,
        "the weight of the yaw-rate error (6-DoF)",
    ),
    param(
        "limits.displacement_radius_m",
        Kind::Real,
        &["limits", "displacement_radius_m"],
        Some("m"),
        "the radius of the surge-sway displacement circle",
    ),
    param(
        "perception.enabled",
        Kind::Boolean,
        &["perception", "enabled"],
        None,
        "6-DoF: the yaw rate received passes through the semicircular-canal model",
    ),
    param(
        "washout.hp_cutoff_hz",
        Kind::Real,
        &["washout", "hp_cutoff_hz"],
        Some("Hz"),
        "the classical filter's translational high-pass break frequency",
    ),
    param(
        "supervisor.start_engaged",
        Kind::Boolean,
        &["supervisor", "start_engaged"],
        None,
        "engaged from the first step (false: idle, engaging through its ramp on the first input)",
    ),
    param(
        "supervisor.engage_s",
        Kind::Real,
        &["supervisor", "engage_s"],
        Some("s"),
        "the engage ramp's duration",
    ),
];

/// The value reference of parameter `i` of [`PARAMETERS`].
pub fn parameter_vr(i: usize) -> u32 {
    let p = &PARAMETERS[i];
    let rank = PARAMETERS[..i].iter().filter(|q| q.kind == p.kind).count();
    p.kind.parameter_base() + rank as u32
}

/// The parameter of value reference `vr` of type `kind`, as its index in [`PARAMETERS`].
pub fn parameter_of(kind: Kind, vr: u32) -> Option<usize> {
    (0..PARAMETERS.len()).find(|&i| PARAMETERS[i].kind == kind && parameter_vr(i) == vr)
}

/// Value references of the real outputs and inputs.
pub mod vr {
    /// `pose.x, y, z, roll, pitch, yaw`.
    pub const POSE: u32 = 0;
    /// `leg[1..6]`.
    pub const LEGS: u32 = 6;
    /// `felt.f_long, f_lat, f_vert, omega_yaw`.
    pub const FELT: u32 = 12;
    /// `command[1..6]`.
    pub const COMMAND: u32 = 16;
    /// `x[1..18]`.
    pub const STATE: u32 = 22;
    /// `f_long, f_lat, f_vert, omega_yaw` (inputs).
    pub const REFERENCE: u32 = 100;
    /// `x_measured[1..18]` (inputs of an FMU built with the measured state).
    pub const MEASURED: u32 = 110;
    /// `supervisor` (Integer output).
    pub const SUPERVISOR: u32 = 1000;
    /// `rung` (Integer output).
    pub const RUNG: u32 = 1001;
    /// `status` (Integer output).
    pub const STATUS: u32 = 1002;
    /// `request` (Integer input).
    pub const REQUEST: u32 = 1100;
    /// `admissible` (Boolean output).
    pub const ADMISSIBLE: u32 = 2000;
}

/// What an FMU is built from.
#[derive(Clone, Debug)]
pub struct Build<'a> {
    /// The effective configuration, as TOML (the FMU's `resources/config.toml`).
    pub config_toml: &'a str,
    /// Whether the configuration cues 6 degrees of freedom.
    pub six_dof: bool,
    /// The controller's step, s.
    pub ts: f64,
    /// Whether the state is an input (a real motion system's measurement) instead of the
    /// FMU's own model of the platform.
    pub measured_state: bool,
    /// The model's name.
    pub model_name: &'a str,
    /// The stop time of the default experiment, s.
    pub stop_time: f64,
}

/// The FMU's options file (`resources/fmu.toml`).
pub fn options_toml(measured_state: bool) -> String {
    format!("# how this FMU was built (read by its library)\nmeasured_state = {measured_state}\n")
}

/// The GUID of an FMU: a hash of the library's version, the configuration and the options, so
/// that the library refuses a model description of another build.
pub fn guid(config_toml: &str, options_toml: &str) -> String {
    let mut h = Sha256::new();
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    h.update([0]);
    h.update(config_toml.as_bytes());
    h.update([0]);
    h.update(options_toml.as_bytes());
    let d = h.finalize();
    let x: String = d.iter().take(16).map(|b| format!("{b:02x}")).collect();
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &x[0..8],
        &x[8..12],
        &x[12..16],
        &x[16..20],
        &x[20..32]
    )
}

/// A parameter's start value in the configuration `table` (its XML attribute's text), or why
/// there is none.
pub fn parameter_start(p: &Parameter, table: &toml::Table) -> Result<String, String> {
    if p.key.is_empty() {
        return Ok("nmpc".to_owned());
    }
    let mut v: Option<&toml::Value> = None;
    let mut t = Some(table);
    for k in p.key {
        v = t.and_then(|t| t.get(*k));
        t = v.and_then(|v| v.as_table());
    }
    let mut v = v.ok_or_else(|| format!("the configuration has no {}", p.key.join(".")))?;
    if let Some(i) = p.index {
        v = v
            .as_array()
            .and_then(|a| a.get(i))
            .ok_or_else(|| format!("{} has no entry {}", p.key.join("."), i + 1))?;
    }
    let text = match (p.kind, v) {
        (Kind::Real, toml::Value::Float(x)) => format!("{x:?}"),
        (Kind::Real, toml::Value::Integer(x)) => format!("{x}"),
        (Kind::Integer, toml::Value::Integer(x)) => format!("{x}"),
        (Kind::Boolean, toml::Value::Boolean(x)) => format!("{x}"),
        (Kind::String, toml::Value::String(x)) => x.clone(),
        (k, v) => {
            return Err(format!(
                "{} is {v}, not of the parameter's type {k:?}",
                p.name
            ))
        }
    };
    Ok(text)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Sets parameter `p` to `value` in the configuration `table` (the TOML value of its type).
pub fn set_parameter(p: &Parameter, table: &mut toml::Table, value: toml::Value) {
    let Some((last, path)) = p.key.split_last() else {
        return;
    };
    let mut t = table;
    for k in path {
        let e = t
            .entry((*k).to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !e.is_table() {
            *e = toml::Value::Table(toml::Table::new());
        }
        t = e.as_table_mut().expect("made a table above");
    }
    match p.index {
        None => {
            t.insert((*last).to_owned(), value);
        }
        Some(i) => {
            let e = t
                .entry((*last).to_owned())
                .or_insert_with(|| toml::Value::Array(Vec::new()));
            if let Some(a) = e.as_array_mut() {
                if i < a.len() {
                    a[i] = value;
                }
            }
        }
    }
}

/// The state's names, in the layout of `docs/problem.md` (`x[k]` is state `k - 1`).
pub const STATE_NAMES: [&str; 18] = mca_model::STATE_NAMES;

/// The model description of an FMU (`modelDescription.xml`), or why the configuration makes
/// none (a parameter's key missing from it).
pub fn description(b: &Build) -> Result<String, String> {
    let table: toml::Table = b
        .config_toml
        .parse()
        .map_err(|e| format!("the configuration: {e}"))?;
    let guid = guid(b.config_toml, &options_toml(b.measured_state));
    let mut vars: Vec<String> = Vec::new();
    let mut outputs: Vec<usize> = Vec::new();
    let mut push = |xml: String, output: bool| {
        vars.push(xml);
        if output {
            outputs.push(vars.len());
        }
    };
    let real_out = |name: &str, vr: u32, unit: Option<&str>, desc: &str| {
        format!(
            "    <ScalarVariable name=\"{}\" valueReference=\"{vr}\" causality=\"output\" \
             variability=\"discrete\" description=\"{}\">\n      <Real{} />\n    </ScalarVariable>",
            escape(name),
            escape(desc),
            unit.map(|u| format!(" unit=\"{u}\"")).unwrap_or_default()
        )
    };
    let real_in = |name: &str, vr: u32, unit: Option<&str>, desc: &str| {
        format!(
            "    <ScalarVariable name=\"{}\" valueReference=\"{vr}\" causality=\"input\" \
             variability=\"continuous\" description=\"{}\">\n      <Real start=\"0\"{} />\n    </ScalarVariable>",
            escape(name),
            escape(desc),
            unit.map(|u| format!(" unit=\"{u}\"")).unwrap_or_default()
        )
    };
    // inputs
    let refs: &[(&str, &str, &str)] = &[
        (
            "f_long",
            "m/s2",
            "the vehicle's longitudinal specific force at the driver",
        ),
        (
            "f_lat",
            "m/s2",
            "the vehicle's lateral specific force at the driver",
        ),
        (
            "f_vert",
            "m/s2",
            "the vehicle's vertical specific force at the driver less gravity (0 at rest)",
        ),
        (
            "omega_yaw",
            "rad/s",
            "the vehicle's yaw rate (through the canal model where perception.enabled)",
        ),
    ];
    let n_ref = if b.six_dof { 4 } else { 2 };
    for (i, (name, unit, desc)) in refs.iter().take(n_ref).enumerate() {
        push(
            real_in(name, vr::REFERENCE + i as u32, Some(unit), desc),
            false,
        );
    }
    push(
        format!(
            "    <ScalarVariable name=\"request\" valueReference=\"{}\" causality=\"input\" \
             variability=\"discrete\" description=\"a request to the supervisor, taken when it \
             changes: 0 none, 1 engage, 2 wash out, 3 park\">\n      <Integer start=\"0\" min=\"0\" max=\"3\" />\n    </ScalarVariable>",
            vr::REQUEST
        ),
        false,
    );
    if b.measured_state {
        for (i, n) in STATE_NAMES.iter().enumerate() {
            push(
                real_in(
                    &format!("x_measured[{}]", i + 1),
                    vr::MEASURED + i as u32,
                    None,
                    &format!("the measured state: {n}"),
                ),
                false,
            );
        }
    }
    // outputs
    let pose = [
        ("pose.x", "m", "the head's surge displacement from neutral"),
        ("pose.y", "m", "the head's sway displacement from neutral"),
        ("pose.z", "m", "the head's heave displacement from neutral"),
        ("pose.roll", "rad", "the platform's roll"),
        ("pose.pitch", "rad", "the platform's pitch"),
        ("pose.yaw", "rad", "the platform's yaw"),
    ];
    for (i, (n, u, d)) in pose.iter().enumerate() {
        push(real_out(n, vr::POSE + i as u32, Some(u), d), true);
    }
    for i in 0..6 {
        push(
            real_out(
                &format!("leg[{}]", i + 1),
                vr::LEGS + i as u32,
                Some("m"),
                &format!("leg {}'s length", i + 1),
            ),
            true,
        );
    }
    let felt = [
        (
            "felt.f_long",
            "m/s2",
            "the longitudinal specific force the driver feels",
        ),
        (
            "felt.f_lat",
            "m/s2",
            "the lateral specific force the driver feels",
        ),
        (
            "felt.f_vert",
            "m/s2",
            "the vertical specific force the driver feels, less gravity",
        ),
        ("felt.omega_yaw", "rad/s", "the yaw rate the driver feels"),
    ];
    for (i, (n, u, d)) in felt.iter().enumerate() {
        push(real_out(n, vr::FELT + i as u32, Some(u), d), true);
    }
    for (i, n) in mca_model::INPUT_NAMES.iter().enumerate() {
        push(
            real_out(
                &format!("command[{}]", i + 1),
                vr::COMMAND + i as u32,
                None,
                &format!("the command sent in the last step: {n}"),
            ),
            true,
        );
    }
    for (i, n) in STATE_NAMES.iter().enumerate() {
        push(
            real_out(
                &format!("x[{}]", i + 1),
                vr::STATE + i as u32,
                None,
                &format!("the state reached: {n}"),
            ),
            true,
        );
    }
    let ints = [
        (
            "supervisor",
            vr::SUPERVISOR,
            "the supervisor's state: 0 idle, 1 engaging, 2 engaged, 3 washing out, 4 parked, 5 fault",
        ),
        (
            "rung",
            vr::RUNG,
            "the command's source: 0 the controller, 1 its best iterate, 2 the table, 3 the previous plan, 4 the braking law",
        ),
        (
            "status",
            vr::STATUS,
            "the solver's status (MCA_STATUS_*: 0 ok, 1 converged, 2 iteration cap, 3 deadline, 4 stalled, 5 infeasible, 6 non-finite)",
        ),
    ];
    for (n, v, d) in ints {
        push(
            format!(
                "    <ScalarVariable name=\"{n}\" valueReference=\"{v}\" causality=\"output\" \
                 variability=\"discrete\" description=\"{}\">\n      <Integer />\n    </ScalarVariable>",
                escape(d)
            ),
            true,
        );
    }
    push(
        format!(
            "    <ScalarVariable name=\"admissible\" valueReference=\"{}\" causality=\"output\" \
             variability=\"discrete\" description=\"whether the command sent passed the \
             supervisor's rule\">\n      <Boolean />\n    </ScalarVariable>",
            vr::ADMISSIBLE
        ),
        true,
    );
    for (i, p) in PARAMETERS.iter().enumerate() {
        let start = parameter_start(p, &table)?;
        push(
            format!(
                "    <ScalarVariable name=\"{}\" valueReference=\"{}\" causality=\"parameter\" \
                 variability=\"fixed\" initial=\"exact\" description=\"{}\">\n      <{} start=\"{}\"{} />\n    </ScalarVariable>",
                escape(p.name),
                parameter_vr(i),
                escape(p.description),
                p.kind.xml(),
                escape(&start),
                p.unit.map(|u| format!(" unit=\"{u}\"")).unwrap_or_default()
            ),
            false,
        );
    }
    let unknowns: String = outputs
        .iter()
        .map(|i| format!("      <Unknown index=\"{i}\" />\n"))
        .collect();
    Ok(format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="{name}"
  guid="{guid}"
  description="Motion cueing by model predictive control: the supervised controller of mca {version}, {dof} degrees of freedom"
  generationTool="mca {version}"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="{id}"
    canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false" />
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1" /></Unit>
    <Unit name="rad"><BaseUnit rad="1" /></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2" /></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1" /></Unit>
    <Unit name="s"><BaseUnit s="1" /></Unit>
    <Unit name="ms"><BaseUnit s="1" factor="0.001" /></Unit>
    <Unit name="Hz"><BaseUnit s="-1" /></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="{stop}" stepSize="{ts:?}" />
  <ModelVariables>
{vars}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}    </Outputs>
    <InitialUnknowns>
{unknowns}    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#,
        name = escape(b.model_name),
        version = env!("CARGO_PKG_VERSION"),
        dof = if b.six_dof { 6 } else { 4 },
        id = MODEL_IDENTIFIER,
        stop = b.stop_time,
        ts = b.ts,
        vars = vars.join("\n"),
    ))
}
