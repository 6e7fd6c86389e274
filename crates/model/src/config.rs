//! The project's single configuration: every number of `shared/spec/problem.md` is a default here.
//!
//! The file format is TOML (`config/paper.toml` holds the defaults). Angles in the file are in
//! degrees where the key says `_deg`; everything else is SI. [`Config::limits`] converts the file's
//! values to the SI [`Limits`] the numerical code uses.
//!
//! Loading refuses an unknown key, a wrong type, a non-finite number, a non-positive horizon or time
//! step and a bound with `min > max`, with an error that names the key and the value.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// One key of a configuration section: what `mca config show --keys` and `docs/config.md` list.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyInfo {
    /// `section.key`.
    pub key: String,
    /// The unit its documentation ends with (`..., deg/s.`), `-` for none.
    pub unit: String,
    /// The default, as TOML.
    pub default: String,
    /// What it means (its documentation).
    pub meaning: String,
}

/// `(section name, its documentation, its fields' `(key, doc lines)`)`.
pub type SectionInfo = (
    &'static str,
    &'static str,
    &'static [(&'static str, &'static [&'static str])],
);

/// A configuration section whose keys know their documentation (written by [`section!`]).
pub trait Described {
    /// `(key, doc lines)` of every field, in order.
    const FIELDS: &'static [(&'static str, &'static [&'static str])];
}

/// The doc line of an attribute's tokens, or nothing (a `serde` attribute).
#[doc(hidden)]
#[macro_export]
macro_rules! __doc_line {
    (doc = $d:literal) => {
        Some($d)
    };
    ($($other:tt)*) => {
        None
    };
}

/// Defines a configuration section struct as written and records its fields' names and doc
/// comments ([`Described`]), so that the configuration reference is generated from the types.
#[macro_export]
macro_rules! section {
    (
        $(#[$($meta:tt)*])*
        pub struct $name:ident {
            $(
                $(#[$($fmeta:tt)*])*
                pub $field:ident : $ty:ty
            ),* $(,)?
        }
    ) => {
        $(#[$($meta)*])*
        pub struct $name {
            $(
                $(#[$($fmeta)*])*
                pub $field: $ty,
            )*
        }

        impl $crate::config::Described for $name {
            const FIELDS: &'static [(&'static str, &'static [&'static str])] = &[
                $((stringify!($field), {
                    const LINES: &[Option<&str>] = &[$($crate::__doc_line!($($fmeta)*)),*];
                    const N: usize = $crate::config::count_some(LINES);
                    const DOCS: [&str; N] = $crate::config::somes(LINES);
                    &DOCS
                })),*
            ];
        }
    };
}

/// How many entries are `Some` (for [`section!`]).
#[doc(hidden)]
pub const fn count_some(v: &[Option<&str>]) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < v.len() {
        if v[i].is_some() {
            n += 1;
        }
        i += 1;
    }
    n
}

/// The `Some` entries (for [`section!`]).
#[doc(hidden)]
pub const fn somes<const N: usize>(v: &[Option<&'static str>]) -> [&'static str; N] {
    let mut out = [""; N];
    let (mut i, mut j) = (0, 0);
    while i < v.len() {
        if let Some(s) = v[i] {
            out[j] = s;
            j += 1;
        }
        i += 1;
    }
    out
}

/// A closed interval `[min, max]` in the unit named by its key.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bound {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
}

impl Bound {
    /// The symmetric interval `[-a, a]`.
    pub const fn sym(a: f64) -> Self {
        Self { min: -a, max: a }
    }

    /// The interval scaled by `k > 0` (a unit conversion).
    pub fn scaled(self, k: f64) -> Self {
        Self {
            min: self.min * k,
            max: self.max * k,
        }
    }

    /// How far `v` lies outside the interval (0 inside), in the interval's unit.
    pub fn violation(self, v: f64) -> f64 {
        (self.min - v).max(v - self.max).max(0.0)
    }

    /// `v` clamped into the interval.
    pub fn clamp(self, v: f64) -> f64 {
        v.clamp(self.min, self.max)
    }
}

section! {
    /// Time base and physics of the platform (spec section 1).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct PlatformConfig {
        /// Control and simulation step `Ts`, s.
        pub ts_s: f64,
        /// Time constant `tau` of the first-order lag from commanded to actual acceleration, s.
        pub lag_tau_s: f64,
        /// Gravitational acceleration `g`, m/s^2.
        pub gravity_mps2: f64,
    }
}

section! {
    /// Hard limits of the platform (spec section 2, constraint table), as written in the file.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct LimitsConfig {
        /// Pitch tilt rate, deg/s.
        pub omega_long_deg_s: Bound,
        /// Roll tilt rate, deg/s.
        pub omega_lat_deg_s: Bound,
        /// Pitch tilt angle, deg.
        pub theta_long_deg: Bound,
        /// Roll tilt angle, deg.
        pub theta_lat_deg: Bound,
        /// Surge velocity, m/s.
        pub v_long_mps: Bound,
        /// Sway velocity, m/s.
        pub v_lat_mps: Bound,
        /// Surge acceleration (state), m/s^2.
        pub a_long_tran_mps2: Bound,
        /// Sway acceleration (state), m/s^2.
        pub a_lat_tran_mps2: Bound,
        /// Commanded surge acceleration (input), m/s^2.
        pub a_cmd_long_tran_mps2: Bound,
        /// Commanded pitch angular acceleration (input), deg/s^2.
        pub a_cmd_long_rot_deg_s2: Bound,
        /// Commanded sway acceleration (input), m/s^2.
        pub a_cmd_lat_tran_mps2: Bound,
        /// Commanded roll angular acceleration (input), deg/s^2.
        pub a_cmd_lat_rot_deg_s2: Bound,
        /// Radius of the workspace circle `sqrt(s_long^2 + s_lat^2) <= r`, m.
        pub displacement_radius_m: f64,
        /// Radius of the braking-displacement circle, m.
        pub braking_displacement_radius_m: f64,
        /// Braking pitch tilt, deg.
        pub braking_theta_long_deg: Bound,
        /// Braking roll tilt, deg.
        pub braking_theta_lat_deg: Bound,
    }
}

section! {
    /// Fang's braking constraint parameters (spec section 2).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct BrakingConfig {
        /// Velocity factor `c_v`.
        pub c_v: f64,
        /// Tilt-rate factor `c_w`.
        pub c_w: f64,
        /// Acceleration factor `c_u`.
        pub c_u: f64,
        /// Braking time of the translation `T_brk_p`, s.
        pub t_brk_p_s: f64,
        /// Braking time of the tilt `T_brk_theta`, s.
        pub t_brk_theta_s: f64,
    }
}

section! {
    /// The implicit MPC's cost weights (spec section 2).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct CostConfig {
        /// Diagonal of `W_f`, weights of the specific-force error `[long, lat]`.
        #[serde(deserialize_with = "exact_array")]
        pub w_f: [f64; 2],
        /// Diagonal of `W_u`, weights of the four inputs.
        #[serde(deserialize_with = "exact_array")]
        pub w_u: [f64; 4],
        /// Adaptive displacement weight `w_s1..w_s5` (`w_s5` in m).
        #[serde(deserialize_with = "exact_array")]
        pub washout_s: [f64; 5],
        /// Adaptive tilt-rate weight `w_w1..w_w5` (`w_w5` in deg/s).
        #[serde(deserialize_with = "exact_array")]
        pub washout_omega: [f64; 5],
    }
}

/// How the reference is extended over the horizon.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceMode {
    /// `r_k = y_ref(t)` for every k (a simulator does not know the future).
    Hold,
    /// `r_k = y_ref(t + k Ts)` (offline studies).
    Preview,
}

section! {
    /// Settings of the implicit MPC that belong to the problem (the solver's own settings live in
    /// its crate).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct NmpcConfig {
        /// Horizon `N`, steps.
        pub horizon: i64,
        /// How the reference is extended over the horizon.
        pub reference: ReferenceMode,
        /// `rti` (one SQP iteration per step) or `sqp` (iterate to the tolerance).
        pub mode: Mode,
        /// SQP iteration cap (`sqp` mode).
        pub max_iterations: i64,
        /// Tolerance of the scaled KKT residuals (`sqp` mode).
        pub tol: f64,
        /// L1 penalty of a (normalised) soft state-constraint violation.
        pub soft_l1: f64,
        /// L2 penalty of a soft state-constraint violation.
        pub soft_l2: f64,
        /// Time budget of one solve (0 for none), ms.
        pub time_budget_ms: f64,
        /// Interior-point iteration cap of one QP.
        pub qp_max_iterations: i64,
        /// In `rti` mode, the interior-point QP's tolerance on the mean complementarity: the QP
        /// solution's distance from optimality (its constraints hold to the residual tolerance 1e-9
        /// either way). `sqp` mode solves its QPs to 1e-10: inexact steps stall its convergence.
        pub rti_qp_tol_mu: f64,
        /// In `rti` mode, the most QPs of one step: a further SQP iteration is taken while the
        /// next state leaves a circle by more than `rti_circle_tol_m` (1: plain real-time
        /// iteration).
        pub rti_max_iterations: i64,
        /// In `rti` mode, the largest excess of the next state over a circle that ends the step, m.
        pub rti_circle_tol_m: f64,
        /// The inner QP solver: `ipm` (interior point) or `active-set` (dual active set).
        pub qp: QpSolverKind,
    }
}

/// The NMPC's inner QP solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum QpSolverKind {
    /// The Riccati interior-point method.
    Ipm,
    /// The dual active-set method, warm-started with a working set.
    ActiveSet,
}

impl QpSolverKind {
    /// The name used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ipm => "ipm",
            Self::ActiveSet => "active-set",
        }
    }
}

/// The implicit MPC's solver mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Mode {
    /// Real-time iteration: one QP per control step.
    Rti,
    /// Sequential quadratic programming to convergence.
    Sqp,
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Mode {
    /// The name used in files, on the command line and in summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Rti => "rti",
            Self::Sqp => "sqp",
        }
    }
}

section! {
    /// The classical washout baseline: a second-order high-pass on the translational channel with a
    /// return-to-centre feedback, and low-pass tilt coordination limited to the tilt-rate thresholds.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct WashoutConfig {
        /// Break frequency of the translational high-pass, Hz.
        pub hp_cutoff_hz: f64,
        /// Damping ratio of the translational high-pass.
        pub hp_damping: f64,
        /// Return-to-centre stiffness `k_s` in `a_cmd = a_hp - k_s s - k_v v`, 1/s^2.
        pub return_stiffness_1_s2: f64,
        /// Return-to-centre damping `k_v`, 1/s.
        pub return_damping_1_s: f64,
        /// Break frequency of the tilt-coordination low-pass, Hz.
        pub lp_cutoff_hz: f64,
        /// Damping ratio of the tilt-coordination low-pass.
        pub lp_damping: f64,
        /// Gain from tilt error to tilt-rate demand, 1/s.
        pub tilt_gain_1_s: f64,
        /// Gain from tilt-rate error to commanded angular acceleration, 1/s.
        pub tilt_rate_gain_1_s: f64,
        /// Share (0..1] of the tilt-rate threshold the tilt-rate demand is limited to.
        pub tilt_rate_margin: f64,
    }
}

section! {
    /// The explicit MPC's linear problem (spec section 3): the 8-state model without the lag, its
    /// horizon and its bounds; the tilt-rate, tilt and velocity bounds are those of `[limits]`.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct ExplicitConfig {
        /// Step `Ts_e`, s.
        pub ts_s: f64,
        /// Horizon `Np_e`, steps.
        pub horizon: i64,
        /// Weights of the specific-force error `[long, lat]`.
        #[serde(deserialize_with = "exact_array")]
        pub w_y: [f64; 2],
        /// Weight of every input.
        pub w_u: f64,
        /// Displacement bound per channel, m.
        pub s_bound_m: f64,
        /// Translational input bound, m/s^2.
        pub a_tran_bound_mps2: f64,
        /// Rotational input bound, deg/s^2.
        pub a_rot_bound_deg_s2: f64,
        /// Range of the reference parameters `r_long, r_lat` the table covers, m/s^2.
        pub reference_bound_mps2: f64,
    }
}

section! {
    /// Track drives: the quasi-steady-state speed profile along a track's centre line.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct TrackConfig {
        /// Top speed, km/h.
        pub v_max_kmh: f64,
        /// Largest lateral acceleration, m/s^2.
        pub a_lat_max_mps2: f64,
        /// Largest longitudinal acceleration (driving), m/s^2.
        pub a_long_max_mps2: f64,
        /// Largest deceleration (braking, positive), m/s^2.
        pub a_brake_max_mps2: f64,
        /// Combine the lateral and longitudinal limits in a friction ellipse
        /// `(a_long / a_long_limit)^2 + (a_lat / a_lat_max)^2 <= 1` instead of applying each alone.
        pub friction_ellipse: bool,
        /// Arc-length step of the resampled centre line, m.
        pub step_m: f64,
        /// Length of the periodic Gaussian (its standard deviation) smoothing the centre line, m.
        pub smoothing_m: f64,
    }
}

section! {
    /// The otolith perception model `K (1 + tau_a s) / ((1 + tau_L s)(1 + tau_s s))` applied to a
    /// drive's specific force to form the reference.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct PerceptionConfig {
        /// Apply the model (false: the vehicle's specific force, times `scale`, is the reference).
        pub enabled: bool,
        /// Static gain `K`.
        pub k: f64,
        /// Lead time constant `tau_a`, s.
        pub tau_a_s: f64,
        /// Lag time constant `tau_L`, s.
        pub tau_l_s: f64,
        /// Short lag time constant `tau_s`, s.
        pub tau_s_s: f64,
        /// `exact` (zero-order hold) or `tustin` (bilinear).
        pub discretisation: Discretisation,
        /// An extra factor on the reference.
        pub scale: f64,
    }
}

/// How a continuous filter is discretised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Discretisation {
    /// Exact for inputs held over each step (zero-order hold).
    Exact,
    /// The bilinear (Tustin) transform.
    Tustin,
}

section! {
    /// Drive logs (`drive:PATH`).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct DriveConfig {
        /// Cut-off of the zero-phase low-pass applied to the logged accelerations (0 for none), Hz.
        pub lowpass_hz: f64,
    }
}

section! {
    /// The safety supervisor between every controller and the platform (`mca_cueing::supervisor`).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct SupervisorConfig {
        /// How far a state may lie outside a hard limit and still count as inside, in the limit's
        /// own SI unit (m, rad, rad/s, m/s, m/s^2).
        pub tolerance: f64,
        /// Whether a run starts engaged (`true`, the paper's figures) or idle, engaging at once
        /// through the ramp.
        pub start_engaged: bool,
        /// The engaging ramp: the reference fades in from 0 over this time, s.
        pub engage_s: f64,
        /// A reference that has not updated for longer than this washes out, s.
        pub stale_s: f64,
        /// A reference that has been invalid (non-finite) for longer than this washes out, s.
        pub invalid_s: f64,
        /// Consecutive steps on the `previous-plan` or `brake` rung that wash out.
        pub max_fallbacks: i64,
        /// A parked platform engages again after this long of valid, fresh input (0: stays
        /// parked), s.
        pub reengage_s: f64,
        /// Whether a command must also leave the braking law a way to rest inside the limits
        /// (checked by rolling the law out from the next state); `false`: the next state only.
        pub stop_check: bool,
        /// The longest rollout of the braking law that the check allows, s.
        pub stop_horizon_s: f64,
        /// Braking law: decay rate of the braking displacement, 1/s.
        pub brake_rate_1_s: f64,
        /// Braking law: tilt to tilt-rate demand time constant, s.
        pub brake_tilt_time_s: f64,
        /// Braking law: tilt-rate error to angular acceleration time constant, s.
        pub brake_tilt_rate_time_s: f64,
        /// Braking law: share of the tilt-rate limits the tilt-rate demand stays within.
        pub brake_tilt_rate_share: f64,
    }
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            tolerance: 1e-3,
            start_engaged: true,
            engage_s: 1.0,
            stale_s: 0.1,
            invalid_s: 0.1,
            max_fallbacks: 50,
            reengage_s: 2.0,
            stop_check: true,
            stop_horizon_s: 30.0,
            brake_rate_1_s: 1.0,
            brake_tilt_time_s: 1.0,
            brake_tilt_rate_time_s: 0.01,
            brake_tilt_rate_share: 0.8,
        }
    }
}

section! {
    /// The guard on the reference samples, before any controller sees them.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct GuardConfig {
        /// Plausible bound of a reference sample (2 g; beyond it a sample is clipped), m/s^2.
        pub max_mps2: f64,
        /// Largest change of a sample per second (a larger jump is limited), m/s^3.
        pub max_rate_mps3: f64,
        /// A non-finite sample is replaced by the last valid one for this long, then decays, s.
        pub hold_s: f64,
        /// Time constant of the decay to zero after the hold, s.
        pub decay_s: f64,
        /// Anti-alias first-order low-pass of the reference (0: off), Hz.
        pub lowpass_hz: f64,
    }
}

impl Default for GuardConfig {
    fn default() -> Self {
        Self {
            max_mps2: 2.0 * 9.81,
            max_rate_mps3: 500.0,
            hold_s: 0.05,
            decay_s: 0.2,
            lowpass_hz: 0.0,
        }
    }
}

section! {
    /// The whole configuration; each field's documentation is its section's in the reference.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct Config {
        /// Time base and physics.
        pub platform: PlatformConfig,
        /// Hard limits of the platform, as written in the file (angles in degrees).
        pub limits: LimitsConfig,
        /// Fang's braking constraint parameters.
        pub braking: BrakingConfig,
        /// The implicit MPC's cost weights.
        pub cost: CostConfig,
        /// The implicit NMPC: horizon, solver and its settings.
        pub nmpc: NmpcConfig,
        /// The explicit MPC (the look-up table's problem).
        pub explicit: ExplicitConfig,
        /// The classical washout baseline.
        pub washout: WashoutConfig,
        /// Track drives: the lap's speed profile.
        pub track: TrackConfig,
        /// The otolith perception model of track drives and drive logs.
        pub perception: PerceptionConfig,
        /// Drive logs.
        pub drive: DriveConfig,
        /// The safety supervisor between every controller and the platform.
        pub supervisor: SupervisorConfig,
        /// The input guard on the reference.
        pub guard: GuardConfig,
    }
}

/// The unit a key's name carries by the project's convention (the suffix), `-` for none.
pub fn unit_of_name(key: &str) -> &'static str {
    const SUFFIXES: [(&str, &str); 13] = [
        ("_deg_s2", "deg/s^2"),
        ("_mps3", "m/s^3"),
        ("_deg_s", "deg/s"),
        ("_1_s2", "1/s^2"),
        ("_1_s", "1/s"),
        ("_mps2", "m/s^2"),
        ("_mps", "m/s"),
        ("_kmh", "km/h"),
        ("_deg", "deg"),
        ("_hz", "Hz"),
        ("_ms", "ms"),
        ("_m", "m"),
        ("_s", "s"),
    ];
    SUFFIXES
        .iter()
        .find(|(s, _)| key.ends_with(s))
        .map_or("-", |(_, u)| u)
}

/// The unit a key's documentation ends with (`..., deg/s.`), `-` for none.
pub fn unit_of_doc(doc: &str) -> &str {
    let d = doc.trim();
    let Some(body) = d.strip_suffix('.') else {
        return "-";
    };
    match body.rsplit_once(", ") {
        Some((_, u)) if !u.is_empty() && u.len() <= 8 && !u.contains([' ', '`', '(', ')']) => u,
        _ => "-",
    }
}

/// A TOML value on one line (tables inline).
pub fn inline(v: &toml::Value) -> String {
    match v {
        toml::Value::Table(t) => {
            // a bound reads min first
            let mut kv: Vec<_> = t.iter().collect();
            kv.sort_by_key(|(k, _)| (k.as_str() != "min", k.as_str().to_owned()));
            let items: Vec<String> = kv
                .iter()
                .map(|(k, v)| format!("{k} = {}", inline(v)))
                .collect();
            format!("{{ {} }}", items.join(", "))
        }
        toml::Value::Array(a) => {
            let items: Vec<String> = a.iter().map(inline).collect();
            format!("[{}]", items.join(", "))
        }
        other => other.to_string(),
    }
}

impl Config {
    /// Every section: its name, its documentation and its fields' documentation.
    pub fn sections() -> [SectionInfo; 12] {
        let fields = [
            PlatformConfig::FIELDS,
            LimitsConfig::FIELDS,
            BrakingConfig::FIELDS,
            CostConfig::FIELDS,
            NmpcConfig::FIELDS,
            ExplicitConfig::FIELDS,
            WashoutConfig::FIELDS,
            TrackConfig::FIELDS,
            PerceptionConfig::FIELDS,
            DriveConfig::FIELDS,
            SupervisorConfig::FIELDS,
            GuardConfig::FIELDS,
        ];
        // the sections' names and documentation are `Config`'s fields', in the same order
        std::array::from_fn(|i| {
            let (name, docs) = Config::FIELDS[i];
            (name, docs.first().map_or("", |d| d.trim()), fields[i])
        })
    }

    /// Every key with its unit, its default and its meaning, generated from the section types.
    pub fn keys() -> Vec<KeyInfo> {
        let defaults =
            toml::Value::try_from(Config::default()).unwrap_or(toml::Value::Boolean(false));
        let mut out = Vec::new();
        for (section, _, fields) in Self::sections() {
            for (key, docs) in fields {
                let default = defaults
                    .get(section)
                    .and_then(|t| t.get(key))
                    .map_or_else(|| "-".to_owned(), inline);
                let meaning: Vec<&str> = docs.iter().map(|d| d.trim()).collect();
                let meaning = meaning.join(" ");
                out.push(KeyInfo {
                    key: format!("{section}.{key}"),
                    unit: unit_of_doc(&meaning).to_owned(),
                    default,
                    meaning,
                });
            }
        }
        out
    }

    /// The configuration reference (`docs/config.md`), generated from the section types.
    pub fn reference_markdown() -> String {
        let mut s = String::from(
            "# Configuration reference\n\n\
             Generated by `mca config show --reference` from the configuration's types (their \
             field names and documentation); a test fails when this file is not current. A \
             configuration file holds only the keys it changes; the rest take these defaults \
             (the values of `config/paper.toml`). A key's name carries its unit (`_s` seconds, \
             `_deg` degrees, `_deg_s` deg/s, `_mps2` m/s^2, `_hz` Hz, `_m` metres, `_ms` \
             milliseconds, `_kmh` km/h, `_1_s` 1/s; the exception is `cost.washout_s`, the \
             weight of the displacement `s`); `-` for a number without a unit, a count, a flag \
             or a name.\n",
        );
        let keys = Self::keys();
        for (section, about, _) in Self::sections() {
            s += &format!("\n## `[{section}]`\n\n{about}\n\n| key | unit | default | meaning |\n|---|---|---|---|\n");
            let prefix = format!("{section}.");
            for k in keys.iter().filter(|k| k.key.starts_with(&prefix)) {
                s += &format!(
                    "| `{}` | {} | `{}` | {} |\n",
                    &k.key[prefix.len()..],
                    k.unit,
                    k.default,
                    k.meaning.replace('|', "\\|")
                );
            }
        }
        s
    }
}

impl Default for Config {
    fn default() -> Self {
        Self {
            platform: PlatformConfig {
                ts_s: 0.01,
                lag_tau_s: 0.01,
                gravity_mps2: 9.81,
            },
            limits: LimitsConfig {
                omega_long_deg_s: Bound::sym(3.0),
                omega_lat_deg_s: Bound::sym(2.6),
                theta_long_deg: Bound::sym(30.0),
                theta_lat_deg: Bound::sym(30.0),
                v_long_mps: Bound::sym(7.2),
                v_lat_mps: Bound::sym(7.2),
                a_long_tran_mps2: Bound::sym(9.81),
                a_lat_tran_mps2: Bound::sym(9.81),
                a_cmd_long_tran_mps2: Bound::sym(5.0),
                a_cmd_long_rot_deg_s2: Bound::sym(300.0),
                a_cmd_lat_tran_mps2: Bound::sym(5.0),
                a_cmd_lat_rot_deg_s2: Bound::sym(300.0),
                displacement_radius_m: 0.5,
                braking_displacement_radius_m: 0.5,
                braking_theta_long_deg: Bound::sym(30.0),
                braking_theta_lat_deg: Bound::sym(30.0),
            },
            braking: BrakingConfig {
                c_v: 1.0,
                c_w: 1.0,
                c_u: 0.45,
                t_brk_p_s: 2.5,
                t_brk_theta_s: 0.5,
            },
            cost: CostConfig {
                w_f: [1.0, 1.0],
                w_u: [1e-3; 4],
                washout_s: [0.01, 20.0, 20.0, 20.0, 0.5],
                washout_omega: [0.0001, 0.7, 0.7, 0.7, 3.0],
            },
            nmpc: NmpcConfig {
                horizon: 50,
                reference: ReferenceMode::Hold,
                mode: Mode::Rti,
                max_iterations: 200,
                tol: 1e-6,
                soft_l1: 1e3,
                soft_l2: 1.0,
                time_budget_ms: 0.0,
                qp_max_iterations: 60,
                rti_qp_tol_mu: 1e-4,
                rti_max_iterations: 4,
                rti_circle_tol_m: 5e-4,
                qp: QpSolverKind::Ipm,
            },
            explicit: ExplicitConfig {
                ts_s: 0.25,
                horizon: 2,
                w_y: [1.0, 1.0],
                w_u: 1e-3,
                s_bound_m: 0.35,
                a_tran_bound_mps2: 9.81,
                a_rot_bound_deg_s2: 300.0,
                reference_bound_mps2: 6.0,
            },
            washout: WashoutConfig {
                hp_cutoff_hz: 0.2,
                hp_damping: 1.0,
                return_stiffness_1_s2: 1.0,
                return_damping_1_s: 2.0,
                lp_cutoff_hz: 1.0,
                lp_damping: 1.0,
                tilt_gain_1_s: 10.0,
                tilt_rate_gain_1_s: 20.0,
                tilt_rate_margin: 0.95,
            },
            track: TrackConfig {
                v_max_kmh: 120.0,
                a_lat_max_mps2: 8.0,
                a_long_max_mps2: 4.0,
                a_brake_max_mps2: 8.0,
                friction_ellipse: false,
                step_m: 1.0,
                smoothing_m: 10.0,
            },
            perception: PerceptionConfig {
                enabled: true,
                k: 0.4,
                tau_a_s: 10.0,
                tau_l_s: 5.0,
                tau_s_s: 0.016,
                discretisation: Discretisation::Exact,
                scale: 1.0,
            },
            drive: DriveConfig { lowpass_hz: 0.0 },
            supervisor: SupervisorConfig::default(),
            guard: GuardConfig::default(),
        }
    }
}

impl Default for TrackConfig {
    fn default() -> Self {
        Config::default().track
    }
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        Config::default().perception
    }
}

impl Default for DriveConfig {
    fn default() -> Self {
        Config::default().drive
    }
}

impl Default for PlatformConfig {
    fn default() -> Self {
        Config::default().platform
    }
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Config::default().limits
    }
}

impl Default for BrakingConfig {
    fn default() -> Self {
        Config::default().braking
    }
}

impl Default for CostConfig {
    fn default() -> Self {
        Config::default().cost
    }
}

impl Default for NmpcConfig {
    fn default() -> Self {
        Config::default().nmpc
    }
}

impl Default for WashoutConfig {
    fn default() -> Self {
        Config::default().washout
    }
}

impl Default for ExplicitConfig {
    fn default() -> Self {
        Config::default().explicit
    }
}

/// A configuration that could not be loaded or is not valid.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not valid TOML for this configuration (unknown key, wrong type, ...).
    #[error("config {origin}: key `{key}`: {message}")]
    Parse {
        /// The file or `<string>`.
        origin: String,
        /// Dotted path of the offending key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A value parsed but is not acceptable.
    #[error("config {origin}: key `{key}` = {value}: {reason}")]
    Invalid {
        /// The file or `<string>`.
        origin: String,
        /// Dotted path of the offending key.
        key: String,
        /// The value as written.
        value: String,
        /// Why it is refused.
        reason: String,
    },
}

/// A refusal found by [`Config::validate`], before the origin is known.
#[derive(Debug, Clone, PartialEq)]
pub struct Invalid {
    /// Dotted key.
    pub key: String,
    /// The value, formatted.
    pub value: String,
    /// Why.
    pub reason: String,
}

impl Invalid {
    fn new(key: &str, value: impl std::fmt::Display, reason: &str) -> Self {
        Self {
            key: key.to_owned(),
            value: value.to_string(),
            reason: reason.to_owned(),
        }
    }
}

/// A number as a person would write it: plainly, or in exponent form where it is very small or
/// very large (`1e-300`, not three hundred zeros).
fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

fn finite(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Invalid::new(key, num(v), "must be a finite number"))
    }
}

fn positive(key: &str, v: f64) -> Result<(), Invalid> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(Invalid::new(key, num(v), "must be positive"))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), Invalid> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(Invalid::new(key, num(v), "must not be negative"))
    }
}

fn bound(key: &str, b: Bound) -> Result<(), Invalid> {
    finite(&format!("{key}.min"), b.min)?;
    finite(&format!("{key}.max"), b.max)?;
    if b.min > b.max {
        return Err(Invalid::new(
            key,
            format!("{{ min = {}, max = {} }}", b.min, b.max),
            "min is greater than max",
        ));
    }
    if b.min > 0.0 || b.max < 0.0 {
        return Err(Invalid::new(
            key,
            format!("{{ min = {}, max = {} }}", b.min, b.max),
            "must contain 0, the platform's neutral point (it must be able to rest there)",
        ));
    }
    Ok(())
}

/// A fixed-length array read from a TOML array of exactly that length (serde's own reading of
/// `[f64; N]` from TOML drops the extra entries without a word).
fn exact_array<'de, D, const N: usize>(d: D) -> Result<[f64; N], D::Error>
where
    D: serde::Deserializer<'de>,
{
    let v: Vec<f64> = Vec::deserialize(d)?;
    let len = v.len();
    v.try_into().map_err(|_| {
        serde::de::Error::invalid_length(len, &format!("an array of exactly {N} numbers").as_str())
    })
}

fn in_range(key: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<(), Invalid> {
    finite(key, v)?;
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(Invalid::new(
            key,
            num(v),
            &format!("must be between {lo} and {hi} {unit}"),
        ))
    }
}

/// Runs a check on a configuration value under the key spelled by the very path that reads it
/// (`check!(positive, self.platform.ts_s)` checks `platform.ts_s` and names it so): the key
/// cannot drift from the field.
macro_rules! check {
    ($f:ident, $s:ident.$sec:ident.$key:ident $(, $arg:expr)* $(,)?) => {
        $f(concat!(stringify!($sec), ".", stringify!($key)), $s.$sec.$key $(, $arg)*)
    };
}

/// The longest NMPC horizon a configuration may ask for, steps (10 s at the default step; the
/// solver's memory grows linearly with it).
pub const MAX_HORIZON: i64 = 1000;

impl Config {
    /// Parses and validates a TOML text; `origin` names it in errors (a path or `<string>`).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let de = toml::Deserializer::new(text);
        let cfg: Config = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            let inner = e.into_inner();
            ConfigError::Parse {
                origin: origin.to_owned(),
                key,
                message: inner.message().to_owned()
                    + &inner
                        .span()
                        .map(|s| format!(" (line {})", line_of(text, s.start)))
                        .unwrap_or_default(),
            }
        })?;
        cfg.validate().map_err(|i| ConfigError::Invalid {
            origin: origin.to_owned(),
            key: i.key,
            value: i.value,
            reason: i.reason,
        })?;
        Ok(cfg)
    }

    /// Reads, parses and validates a TOML file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The configuration as TOML, in the layout of `config/paper.toml`.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }

    /// Checks every value; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let p = &self.platform;
        check!(positive, self.platform.ts_s)?;
        check!(in_range, self.platform.ts_s, 1e-4, 1.0, "s")?;
        check!(positive, self.platform.lag_tau_s)?;
        check!(in_range, self.platform.lag_tau_s, 1e-5, 10.0, "s")?;
        check!(positive, self.platform.gravity_mps2)?;

        let l = &self.limits;
        for (key, b) in [
            ("limits.omega_long_deg_s", l.omega_long_deg_s),
            ("limits.omega_lat_deg_s", l.omega_lat_deg_s),
            ("limits.theta_long_deg", l.theta_long_deg),
            ("limits.theta_lat_deg", l.theta_lat_deg),
            ("limits.v_long_mps", l.v_long_mps),
            ("limits.v_lat_mps", l.v_lat_mps),
            ("limits.a_long_tran_mps2", l.a_long_tran_mps2),
            ("limits.a_lat_tran_mps2", l.a_lat_tran_mps2),
            ("limits.a_cmd_long_tran_mps2", l.a_cmd_long_tran_mps2),
            ("limits.a_cmd_long_rot_deg_s2", l.a_cmd_long_rot_deg_s2),
            ("limits.a_cmd_lat_tran_mps2", l.a_cmd_lat_tran_mps2),
            ("limits.a_cmd_lat_rot_deg_s2", l.a_cmd_lat_rot_deg_s2),
            ("limits.braking_theta_long_deg", l.braking_theta_long_deg),
            ("limits.braking_theta_lat_deg", l.braking_theta_lat_deg),
        ] {
            bound(key, b)?;
        }
        check!(positive, self.limits.displacement_radius_m)?;
        check!(positive, self.limits.braking_displacement_radius_m,)?;

        check!(non_negative, self.braking.c_v)?;
        check!(non_negative, self.braking.c_w)?;
        check!(non_negative, self.braking.c_u)?;
        check!(non_negative, self.braking.t_brk_p_s)?;
        check!(non_negative, self.braking.t_brk_theta_s)?;

        let c = &self.cost;
        for (i, w) in c.w_f.iter().enumerate() {
            non_negative(&format!("cost.w_f[{i}]"), *w)?;
        }
        for (i, w) in c.w_u.iter().enumerate() {
            positive(&format!("cost.w_u[{i}]"), *w)?;
        }
        for (name, ws) in [
            ("cost.washout_s", c.washout_s),
            ("cost.washout_omega", c.washout_omega),
        ] {
            for (i, w) in ws[..4].iter().enumerate() {
                non_negative(&format!("{name}[{i}]"), *w)?;
            }
            positive(&format!("{name}[4]"), ws[4])?;
        }

        if self.nmpc.horizon <= 0 {
            return Err(Invalid::new(
                "nmpc.horizon",
                self.nmpc.horizon,
                "must be a positive number of steps",
            ));
        }
        if self.nmpc.horizon > MAX_HORIZON {
            return Err(Invalid::new(
                "nmpc.horizon",
                self.nmpc.horizon,
                &format!("must be at most {MAX_HORIZON} steps"),
            ));
        }

        let nm = &self.nmpc;
        if nm.max_iterations <= 0 {
            return Err(Invalid::new(
                "nmpc.max_iterations",
                nm.max_iterations,
                "must be a positive number",
            ));
        }
        if nm.qp_max_iterations <= 0 {
            return Err(Invalid::new(
                "nmpc.qp_max_iterations",
                nm.qp_max_iterations,
                "must be a positive number",
            ));
        }
        check!(positive, self.nmpc.tol)?;
        check!(positive, self.nmpc.rti_qp_tol_mu)?;
        if !(1..=50).contains(&nm.rti_max_iterations) {
            return Err(Invalid::new(
                "nmpc.rti_max_iterations",
                nm.rti_max_iterations,
                "must be between 1 and 50",
            ));
        }
        check!(non_negative, self.nmpc.rti_circle_tol_m)?;
        check!(positive, self.nmpc.soft_l1)?;
        check!(non_negative, self.nmpc.soft_l2)?;
        check!(non_negative, self.nmpc.time_budget_ms)?;

        let e = &self.explicit;
        check!(positive, self.explicit.ts_s)?;
        if e.horizon <= 0 {
            return Err(Invalid::new(
                "explicit.horizon",
                e.horizon,
                "must be a positive number of steps",
            ));
        }
        non_negative("explicit.w_y[0]", e.w_y[0])?;
        non_negative("explicit.w_y[1]", e.w_y[1])?;
        check!(positive, self.explicit.w_u)?;
        check!(positive, self.explicit.s_bound_m)?;
        check!(positive, self.explicit.a_tran_bound_mps2)?;
        check!(positive, self.explicit.a_rot_bound_deg_s2)?;
        check!(positive, self.explicit.reference_bound_mps2)?;

        let w = &self.washout;
        check!(positive, self.washout.hp_cutoff_hz)?;
        check!(positive, self.washout.hp_damping)?;
        check!(non_negative, self.washout.return_stiffness_1_s2)?;
        check!(non_negative, self.washout.return_damping_1_s)?;
        check!(positive, self.washout.lp_cutoff_hz)?;
        check!(positive, self.washout.lp_damping)?;
        check!(positive, self.washout.tilt_gain_1_s)?;
        check!(positive, self.washout.tilt_rate_gain_1_s)?;
        check!(positive, self.washout.tilt_rate_margin)?;
        if w.tilt_rate_margin > 1.0 {
            return Err(Invalid::new(
                "washout.tilt_rate_margin",
                w.tilt_rate_margin,
                "must be at most 1",
            ));
        }

        check!(positive, self.track.v_max_kmh)?;
        check!(positive, self.track.a_lat_max_mps2)?;
        check!(positive, self.track.a_long_max_mps2)?;
        check!(positive, self.track.a_brake_max_mps2)?;
        check!(positive, self.track.step_m)?;
        check!(non_negative, self.track.smoothing_m)?;

        let q = &self.perception;
        check!(positive, self.perception.k)?;
        check!(non_negative, self.perception.tau_a_s)?;
        check!(positive, self.perception.tau_l_s)?;
        check!(positive, self.perception.tau_s_s)?;
        if (q.tau_l_s - q.tau_s_s).abs() <= 1e-9 * q.tau_l_s {
            return Err(Invalid::new(
                "perception.tau_s_s",
                q.tau_s_s,
                "must differ from perception.tau_l_s",
            ));
        }
        check!(finite, self.perception.scale)?;
        check!(non_negative, self.drive.lowpass_hz)?;

        let sv = &self.supervisor;
        check!(in_range, self.supervisor.tolerance, 0.0, 0.1, "(SI units)")?;
        check!(in_range, self.supervisor.engage_s, 0.0, 600.0, "s")?;
        check!(in_range, self.supervisor.stale_s, 0.0, 60.0, "s")?;
        check!(in_range, self.supervisor.invalid_s, 0.0, 60.0, "s")?;
        if !(1..=1_000_000).contains(&sv.max_fallbacks) {
            return Err(Invalid::new(
                "supervisor.max_fallbacks",
                sv.max_fallbacks,
                "must be between 1 and 1000000 steps",
            ));
        }
        check!(in_range, self.supervisor.reengage_s, 0.0, 3600.0, "s")?;
        check!(in_range, self.supervisor.stop_horizon_s, 0.1, 600.0, "s",)?;
        check!(in_range, self.supervisor.brake_rate_1_s, 0.01, 100.0, "1/s",)?;
        check!(
            in_range,
            self.supervisor.brake_tilt_time_s,
            0.01,
            100.0,
            "s",
        )?;
        check!(
            in_range,
            self.supervisor.brake_tilt_rate_time_s,
            0.01,
            100.0,
            "s",
        )?;
        check!(
            in_range,
            self.supervisor.brake_tilt_rate_share,
            0.01,
            1.0,
            "",
        )?;
        let g = &self.guard;
        check!(positive, self.guard.max_mps2)?;
        check!(positive, self.guard.max_rate_mps3)?;
        check!(in_range, self.guard.hold_s, 0.0, 60.0, "s")?;
        check!(in_range, self.guard.decay_s, 1e-3, 60.0, "s")?;
        check!(non_negative, self.guard.lowpass_hz)?;
        if g.lowpass_hz > 0.0 && g.lowpass_hz >= 0.5 / p.ts_s {
            return Err(Invalid::new(
                "guard.lowpass_hz",
                g.lowpass_hz,
                "must lie below the Nyquist frequency 1 / (2 platform.ts_s)",
            ));
        }
        Ok(())
    }

    /// The horizon as a count (validated positive).
    pub fn horizon(&self) -> usize {
        self.nmpc.horizon.max(1) as usize
    }

    /// The limits in SI units.
    pub fn limits(&self) -> Limits {
        let l = &self.limits;
        let d = std::f64::consts::PI / 180.0;
        Limits {
            omega_long: l.omega_long_deg_s.scaled(d),
            omega_lat: l.omega_lat_deg_s.scaled(d),
            theta_long: l.theta_long_deg.scaled(d),
            theta_lat: l.theta_lat_deg.scaled(d),
            v_long: l.v_long_mps,
            v_lat: l.v_lat_mps,
            a_long_tran: l.a_long_tran_mps2,
            a_lat_tran: l.a_lat_tran_mps2,
            u: [
                l.a_cmd_long_tran_mps2,
                l.a_cmd_long_rot_deg_s2.scaled(d),
                l.a_cmd_lat_tran_mps2,
                l.a_cmd_lat_rot_deg_s2.scaled(d),
            ],
            displacement_radius: l.displacement_radius_m,
            braking_displacement_radius: l.braking_displacement_radius_m,
            braking_theta_long: l.braking_theta_long_deg.scaled(d),
            braking_theta_lat: l.braking_theta_lat_deg.scaled(d),
        }
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The platform's hard limits in SI units (rad, rad/s, rad/s^2, m, m/s, m/s^2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Pitch tilt rate, rad/s.
    pub omega_long: Bound,
    /// Roll tilt rate, rad/s.
    pub omega_lat: Bound,
    /// Pitch tilt, rad.
    pub theta_long: Bound,
    /// Roll tilt, rad.
    pub theta_lat: Bound,
    /// Surge velocity, m/s.
    pub v_long: Bound,
    /// Sway velocity, m/s.
    pub v_lat: Bound,
    /// Surge acceleration (state), m/s^2.
    pub a_long_tran: Bound,
    /// Sway acceleration (state), m/s^2.
    pub a_lat_tran: Bound,
    /// Input bounds in the input layout (m/s^2 and rad/s^2).
    pub u: [Bound; 4],
    /// Workspace circle radius, m.
    pub displacement_radius: f64,
    /// Braking-displacement circle radius, m.
    pub braking_displacement_radius: f64,
    /// Braking pitch tilt, rad.
    pub braking_theta_long: Bound,
    /// Braking roll tilt, rad.
    pub braking_theta_lat: Bound,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> String {
        std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/paper.toml"
        ))
        .expect("config/paper.toml")
    }

    #[test]
    fn shipped_file_equals_defaults() {
        let cfg = Config::from_toml_str(&paper(), "paper.toml").expect("valid");
        assert_eq!(cfg, Config::default());
    }

    #[test]
    fn round_trip_through_toml() {
        let text = Config::default().to_toml();
        assert_eq!(
            Config::from_toml_str(&text, "<s>").expect("valid"),
            Config::default()
        );
    }

    fn err(text: &str) -> String {
        Config::from_toml_str(text, "test.toml")
            .expect_err("must be refused")
            .to_string()
    }

    #[test]
    fn unknown_key_is_named() {
        let text = paper().replace("ts_s = 0.01", "ts_s = 0.01\nfoo_bar = 3");
        let e = err(&text);
        assert!(e.contains("foo_bar"), "{e}");
        assert!(e.contains("platform"), "{e}");
    }

    #[test]
    fn wrong_type_is_named() {
        let text = paper().replace("ts_s = 0.01", "ts_s = \"fast\"");
        let e = err(&text);
        assert!(e.contains("platform.ts_s"), "{e}");
        assert!(e.contains("fast"), "{e}");
    }

    #[test]
    fn nan_is_refused() {
        let text = paper().replace("gravity_mps2 = 9.81", "gravity_mps2 = nan");
        let e = err(&text);
        assert!(e.contains("platform.gravity_mps2"), "{e}");
        assert!(e.contains("NaN"), "{e}");
    }

    #[test]
    fn nan_inside_a_bound_is_refused() {
        let text = paper().replace(
            "v_long_mps = { min = -7.2, max = 7.2 }",
            "v_long_mps = { min = nan, max = 7.2 }",
        );
        let e = err(&text);
        assert!(e.contains("limits.v_long_mps.min"), "{e}");
    }

    #[test]
    fn negative_horizon_is_refused() {
        let text = paper().replace("horizon = 50", "horizon = -5");
        let e = err(&text);
        assert!(e.contains("nmpc.horizon"), "{e}");
        assert!(e.contains("-5"), "{e}");
    }

    #[test]
    fn negative_time_step_is_refused() {
        let text = paper().replace("ts_s = 0.01", "ts_s = -0.01");
        let e = err(&text);
        assert!(e.contains("platform.ts_s"), "{e}");
        assert!(e.contains("-0.01"), "{e}");
    }

    #[test]
    fn inverted_bound_is_refused() {
        let text = paper().replace(
            "theta_lat_deg = { min = -30.0, max = 30.0 }",
            "theta_lat_deg = { min = 30.0, max = -30.0 }",
        );
        let e = err(&text);
        assert!(e.contains("limits.theta_lat_deg"), "{e}");
        assert!(e.contains("min is greater than max"), "{e}");
    }

    #[test]
    fn track_perception_and_drive_values_are_checked() {
        let e = err("[track]\nv_max_kmh = -120.0\n");
        assert!(e.contains("track.v_max_kmh") && e.contains("-120"), "{e}");
        let e = err("[perception]\ntau_s_s = 5.0\n");
        assert!(
            e.contains("perception.tau_s_s") && e.contains("tau_l_s"),
            "{e}"
        );
        let e = err("[perception]\ndiscretisation = \"euler\"\n");
        assert!(
            e.contains("perception.discretisation") && e.contains("euler"),
            "{e}"
        );
        let e = err("[drive]\nlowpass_hz = -1.0\n");
        assert!(e.contains("drive.lowpass_hz"), "{e}");
        let e = err("[nmpc]\nqp = \"simplex\"\n");
        assert!(e.contains("nmpc.qp") && e.contains("simplex"), "{e}");
        let cfg = Config::from_toml_str(
            "[nmpc]\nqp = \"active-set\"\n[perception]\ndiscretisation = \"tustin\"\n",
            "<s>",
        )
        .expect("valid");
        assert_eq!(cfg.nmpc.qp, QpSolverKind::ActiveSet);
        assert_eq!(cfg.perception.discretisation, Discretisation::Tustin);
    }

    #[test]
    fn bounds_must_contain_the_neutral_point() {
        let e = err("[limits]\na_cmd_long_tran_mps2 = { min = 1.0, max = 2.0 }\n");
        assert!(
            e.contains("limits.a_cmd_long_tran_mps2") && e.contains("must contain 0"),
            "{e}"
        );
        let e = err("[limits]\ntheta_lat_deg = { min = -30.0, max = -1.0 }\n");
        assert!(e.contains("limits.theta_lat_deg"), "{e}");
        // an end at 0 is allowed
        Config::from_toml_str("[limits]\nv_long_mps = { min = 0.0, max = 7.2 }\n", "<s>")
            .expect("valid");
    }

    #[test]
    fn arrays_of_the_wrong_length_are_refused() {
        for (text, key) in [
            ("[cost]\nw_f = [1.0, 2.0, 3.0]\n", "cost.w_f"),
            ("[cost]\nw_u = [1.0]\n", "cost.w_u"),
            (
                "[cost]\nwashout_s = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]\n",
                "cost.washout_s",
            ),
            ("[explicit]\nw_y = []\n", "explicit.w_y"),
        ] {
            let e = err(text);
            assert!(e.contains(key) && e.contains("exactly"), "{e}");
        }
    }

    #[test]
    fn sizes_outside_their_ranges_are_refused() {
        for (text, key, want) in [
            ("[nmpc]\nhorizon = 100000\n", "nmpc.horizon", "at most 1000"),
            ("[platform]\nts_s = 1e-300\n", "platform.ts_s", "1e-300"),
            ("[platform]\nts_s = 5.0\n", "platform.ts_s", "between"),
            (
                "[nmpc]\nrti_max_iterations = 0\n",
                "nmpc.rti_max_iterations",
                "between",
            ),
            (
                "[supervisor]\ntolerance = 1.0\n",
                "supervisor.tolerance",
                "between",
            ),
            (
                "[supervisor]\nmax_fallbacks = 0\n",
                "supervisor.max_fallbacks",
                "between",
            ),
            ("[guard]\nmax_mps2 = -1.0\n", "guard.max_mps2", "positive"),
            (
                "[guard]\nlowpass_hz = 60.0\n",
                "guard.lowpass_hz",
                "Nyquist",
            ),
        ] {
            let e = err(text);
            assert!(e.contains(key) && e.contains(want), "{e}");
        }
    }

    #[test]
    fn partial_file_takes_defaults_for_the_rest() {
        let cfg = Config::from_toml_str("[nmpc]\nhorizon = 20\n", "<s>").expect("valid");
        assert_eq!(cfg.nmpc.horizon, 20);
        assert_eq!(cfg.platform, Config::default().platform);
        assert_eq!(cfg.limits, Config::default().limits);
    }
}
