//! The configuration's machinery and the platform's own sections.
//!
//! Each crate owns the sections of what it builds (`[nmpc]` in `mca-implicit`, `[explicit]` in
//! `mca-table`, `[washout]`, `[supervisor]`, `[guard]` in `mca-cueing`, `[track]`, `[perception]`,
//! `[drive]` in `mca-scenarios`) with their defaults and checks; this crate holds the platform's
//! (`[platform]`, `[limits]`, `[braking]`, `[cost]`, together [`ModelConfig`]) and what every
//! section is written with: [`crate::section!`] (the fields' documentation recorded for the generated
//! reference), the checks that name their key ([`crate::check_key!`], [`positive`], ...), [`Bound`] and
//! the errors. The whole file, `mca_config::Config`, assembles the sections.
//!
//! The file format is TOML (`config/paper.toml` holds the defaults). Angles in the file are in
//! degrees where the key says `_deg`; everything else is SI. [`ModelConfig::limits`] converts the
//! file's values to the SI [`Limits`] the numerical code uses.

use serde::{Deserialize, Serialize};

use crate::platform::Dof;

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

/// A configuration section whose keys know their documentation (written by [`crate::section!`]).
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
    /// Time base and physics of the platform (docs/problem.md section 1).
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct PlatformConfig {
        /// Control and simulation step `Ts`, s.
        pub ts_s: f64,
        /// Time constant `tau` of the first-order lag from commanded to actual acceleration, s.
        pub lag_tau_s: f64,
        /// Gravitational acceleration `g`, m/s^2.
        pub gravity_mps2: f64,
        /// Degrees of freedom cued: 4 (the paper's: surge, sway, pitch, roll; heave and yaw at
        /// neutral) or 6 (heave and yaw as well).
        pub dof: u8,
    }
}

section! {
    /// Hard limits of the platform (docs/problem.md section 2, constraint table), as written in the file.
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
        /// Heave displacement (6-DoF), m.
        pub s_vert_m: Bound,
        /// Heave velocity (6-DoF), m/s.
        pub v_vert_mps: Bound,
        /// Yaw angle (6-DoF), deg.
        pub psi_deg: Bound,
        /// Yaw rate (6-DoF), deg/s.
        pub omega_yaw_deg_s: Bound,
        /// Commanded heave acceleration (6-DoF input), m/s^2.
        pub a_cmd_vert_tran_mps2: Bound,
        /// Commanded yaw angular acceleration (6-DoF input), deg/s^2.
        pub a_cmd_yaw_rot_deg_s2: Bound,
        /// Braking heave displacement (6-DoF), m.
        pub braking_s_vert_m: Bound,
        /// Braking yaw angle (6-DoF), deg.
        pub braking_psi_deg: Bound,
    }
}

section! {
    /// Fang's braking constraint parameters (docs/problem.md section 2).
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
        /// Braking time of the heave `T_brk_vert` (6-DoF), s.
        pub t_brk_vert_s: f64,
        /// Braking time of the yaw `T_brk_yaw` (6-DoF), s.
        pub t_brk_yaw_s: f64,
    }
}

section! {
    /// The implicit MPC's cost weights (docs/problem.md section 2).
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
        /// Weight of the vertical specific-force error (6-DoF), (m/s^2)^-2.
        pub w_f_vert: f64,
        /// Weight of the yaw-rate error (6-DoF), (rad/s)^-2.
        pub w_omega_yaw: f64,
        /// Weights of the heave and yaw inputs (6-DoF) `[vert, yaw]`.
        #[serde(deserialize_with = "exact_array")]
        pub w_u_heave_yaw: [f64; 2],
        /// Adaptive heave displacement weight (6-DoF), as `washout_s` (`w5` in m).
        #[serde(deserialize_with = "exact_array")]
        pub washout_s_vert: [f64; 5],
        /// Adaptive yaw angle weight (6-DoF), as `washout_s` (`w5` in deg).
        #[serde(deserialize_with = "exact_array")]
        pub washout_psi: [f64; 5],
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

/// A refusal found by a section's `validate`, before the origin is known.
#[derive(Debug, Clone, PartialEq)]
pub struct Invalid {
    /// Dotted key.
    pub key: String,
    /// The value, formatted.
    pub value: String,
    /// Why.
    pub reason: String,
}

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {}: {}", self.key, self.value, self.reason)
    }
}

impl std::error::Error for Invalid {}

impl Invalid {
    /// A refusal of `key`'s `value`.
    pub fn new(key: &str, value: impl std::fmt::Display, reason: &str) -> Self {
        Self {
            key: key.to_owned(),
            value: value.to_string(),
            reason: reason.to_owned(),
        }
    }
}

/// The largest tilt (exclusive) a limit may name, deg.
pub const MAX_TILT_DEG: f64 = 90.0;

/// A number as a person would write it: plainly, or in exponent form where it is very small or
/// very large (`1e-300`, not three hundred zeros).
pub fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// A size in bytes as a person reads it (`1.3 TB`).
pub fn bytes(b: f64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB"];
    let mut v = b;
    let mut i = 0;
    while v >= 1000.0 && i + 1 < units.len() {
        v /= 1000.0;
        i += 1;
    }
    if !v.is_finite() {
        return "more than any machine has".into();
    }
    format!("{v:.1} {}", units[i])
}

/// `v` is finite.
pub fn finite(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Invalid::new(key, num(v), "must be a finite number"))
    }
}

/// `v` is finite and positive.
pub fn positive(key: &str, v: f64) -> Result<(), Invalid> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(Invalid::new(key, num(v), "must be positive"))
    }
}

/// `v` is finite and not negative.
pub fn non_negative(key: &str, v: f64) -> Result<(), Invalid> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(Invalid::new(key, num(v), "must not be negative"))
    }
}

/// `b` is finite, ordered and contains 0.
pub fn bound(key: &str, b: Bound) -> Result<(), Invalid> {
    finite(&format!("{key}.min"), b.min)?;
    finite(&format!("{key}.max"), b.max)?;
    if b.min > b.max {
        return Err(Invalid::new(
            key,
            format!("{{ min = {}, max = {} }}", num(b.min), num(b.max)),
            "min is greater than max",
        ));
    }
    if b.min > 0.0 || b.max < 0.0 {
        return Err(Invalid::new(
            key,
            format!("{{ min = {}, max = {} }}", num(b.min), num(b.max)),
            "must contain 0, the platform's neutral point (it must be able to rest there)",
        ));
    }
    Ok(())
}

/// A fixed-length array read from a TOML array of exactly that length (serde's own reading of
/// `[f64; N]` from TOML drops the extra entries without a word).
pub fn exact_array<'de, D, const N: usize>(d: D) -> Result<[f64; N], D::Error>
where
    D: serde::Deserializer<'de>,
{
    let v: Vec<f64> = Vec::deserialize(d)?;
    let len = v.len();
    v.try_into().map_err(|_| {
        serde::de::Error::invalid_length(len, &format!("an array of exactly {N} numbers").as_str())
    })
}

/// `v` is finite and in `[lo, hi]` (`unit` names their unit in the refusal).
pub fn in_range(key: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<(), Invalid> {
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
/// (`check_key!(positive, self.platform.ts_s)` checks `platform.ts_s` and names it so; in a
/// section's own checks `check_key!(positive, "nmpc": self.tol)` names `nmpc.tol`): the key
/// cannot drift from the field.
#[macro_export]
macro_rules! check_key {
    ($f:path, $sec:literal : $s:ident.$key:ident $(, $arg:expr)* $(,)?) => {
        $f(concat!($sec, ".", stringify!($key)), $s.$key $(, $arg)*)
    };
    ($f:path, $s:ident.$sec:ident.$key:ident $(, $arg:expr)* $(,)?) => {
        $f(concat!(stringify!($sec), ".", stringify!($key)), $s.$sec.$key $(, $arg)*)
    };
}

section! {
    /// The platform's sections: what the model, its constraints and the NMPC's cost are made of.
    #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct ModelConfig {
        /// Time base and physics.
        pub platform: PlatformConfig,
        /// Hard limits of the platform, as written in the file (angles in degrees).
        pub limits: LimitsConfig,
        /// Fang's braking constraint parameters.
        pub braking: BrakingConfig,
        /// The implicit MPC's cost weights.
        pub cost: CostConfig,
    }
}

impl Default for PlatformConfig {
    fn default() -> Self {
        Self {
            ts_s: 0.01,
            lag_tau_s: 0.01,
            gravity_mps2: 9.81,
            dof: 4,
        }
    }
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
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
            s_vert_m: Bound::sym(0.3),
            v_vert_mps: Bound::sym(0.5),
            psi_deg: Bound::sym(25.0),
            omega_yaw_deg_s: Bound::sym(30.0),
            a_cmd_vert_tran_mps2: Bound::sym(5.0),
            a_cmd_yaw_rot_deg_s2: Bound::sym(300.0),
            braking_s_vert_m: Bound::sym(0.3),
            braking_psi_deg: Bound::sym(25.0),
        }
    }
}

impl Default for BrakingConfig {
    fn default() -> Self {
        Self {
            c_v: 1.0,
            c_w: 1.0,
            c_u: 0.45,
            t_brk_p_s: 2.5,
            t_brk_theta_s: 0.5,
            t_brk_vert_s: 0.25,
            t_brk_yaw_s: 0.5,
        }
    }
}

impl Default for CostConfig {
    fn default() -> Self {
        Self {
            w_f: [1.0, 1.0],
            w_u: [1e-3; 4],
            washout_s: [0.01, 20.0, 20.0, 20.0, 0.5],
            washout_omega: [0.0001, 0.7, 0.7, 0.7, 3.0],
            w_f_vert: 1.0,
            w_omega_yaw: 30.0,
            w_u_heave_yaw: [1e-3; 2],
            washout_s_vert: [0.01, 20.0, 20.0, 20.0, 0.3],
            washout_psi: [0.01, 2.0, 2.0, 2.0, 25.0],
        }
    }
}

impl ModelConfig {
    /// Checks every value of the platform's sections; the first refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check_key!(positive, self.platform.ts_s)?;
        check_key!(in_range, self.platform.ts_s, 1e-4, 1.0, "s")?;
        check_key!(positive, self.platform.lag_tau_s)?;
        check_key!(in_range, self.platform.lag_tau_s, 1e-5, 10.0, "s")?;
        check_key!(positive, self.platform.gravity_mps2)?;
        if Dof::from_number(self.platform.dof).is_none() {
            return Err(Invalid::new(
                "platform.dof",
                self.platform.dof,
                "must be 4 (surge, sway, pitch, roll) or 6 (with heave and yaw)",
            ));
        }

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
            ("limits.s_vert_m", l.s_vert_m),
            ("limits.v_vert_mps", l.v_vert_mps),
            ("limits.psi_deg", l.psi_deg),
            ("limits.omega_yaw_deg_s", l.omega_yaw_deg_s),
            ("limits.a_cmd_vert_tran_mps2", l.a_cmd_vert_tran_mps2),
            ("limits.a_cmd_yaw_rot_deg_s2", l.a_cmd_yaw_rot_deg_s2),
            ("limits.braking_s_vert_m", l.braking_s_vert_m),
            ("limits.braking_psi_deg", l.braking_psi_deg),
        ] {
            bound(key, b)?;
        }
        // a yaw of half a turn is no platform's, and the head frame's yaw rotation would fold
        for (key, b) in [
            ("limits.psi_deg", l.psi_deg),
            ("limits.braking_psi_deg", l.braking_psi_deg),
        ] {
            if !(b.min > -MAX_TILT_DEG && b.max < MAX_TILT_DEG) {
                return Err(Invalid::new(
                    key,
                    format!("{{ min = {}, max = {} }}", num(b.min), num(b.max)),
                    "must lie inside (-90, 90) deg",
                ));
            }
        }
        // the model's tilts are small angles of a platform whose gravity share is `g sin theta`:
        // at 90 deg and beyond it is no model of a tilt at all, and the washout filter's clamps
        // to these bounds would be handed an empty interval
        for (key, b) in [
            ("limits.theta_long_deg", l.theta_long_deg),
            ("limits.theta_lat_deg", l.theta_lat_deg),
            ("limits.braking_theta_long_deg", l.braking_theta_long_deg),
            ("limits.braking_theta_lat_deg", l.braking_theta_lat_deg),
        ] {
            if !(b.min > -MAX_TILT_DEG && b.max < MAX_TILT_DEG) {
                return Err(Invalid::new(
                    key,
                    format!("{{ min = {}, max = {} }}", num(b.min), num(b.max)),
                    "must lie inside (-90, 90) deg",
                ));
            }
        }
        check_key!(positive, self.limits.displacement_radius_m)?;
        check_key!(positive, self.limits.braking_displacement_radius_m)?;

        check_key!(non_negative, self.braking.c_v)?;
        check_key!(non_negative, self.braking.c_w)?;
        check_key!(non_negative, self.braking.c_u)?;
        check_key!(non_negative, self.braking.t_brk_p_s)?;
        check_key!(non_negative, self.braking.t_brk_theta_s)?;
        check_key!(non_negative, self.braking.t_brk_vert_s)?;
        check_key!(non_negative, self.braking.t_brk_yaw_s)?;

        let c = &self.cost;
        for (i, w) in c.w_f.iter().enumerate() {
            non_negative(&format!("cost.w_f[{i}]"), *w)?;
        }
        for (i, w) in c.w_u.iter().enumerate() {
            positive(&format!("cost.w_u[{i}]"), *w)?;
        }
        check_key!(non_negative, self.cost.w_f_vert)?;
        check_key!(non_negative, self.cost.w_omega_yaw)?;
        for (i, w) in c.w_u_heave_yaw.iter().enumerate() {
            positive(&format!("cost.w_u_heave_yaw[{i}]"), *w)?;
        }
        for (name, ws) in [
            ("cost.washout_s", c.washout_s),
            ("cost.washout_omega", c.washout_omega),
            ("cost.washout_s_vert", c.washout_s_vert),
            ("cost.washout_psi", c.washout_psi),
        ] {
            for (i, w) in ws[..4].iter().enumerate() {
                non_negative(&format!("{name}[{i}]"), *w)?;
            }
            positive(&format!("{name}[4]"), ws[4])?;
        }
        Ok(())
    }

    /// The degrees of freedom cued (a validated configuration's `platform.dof`; anything but
    /// 6 is the paper's 4).
    pub fn dof(&self) -> Dof {
        Dof::from_number(self.platform.dof).unwrap_or_default()
    }

    /// The limits in SI units. In 4-DoF heave and yaw are held at neutral: their inputs'
    /// bounds are `[0, 0]`.
    pub fn limits(&self) -> Limits {
        let l = &self.limits;
        let d = std::f64::consts::PI / 180.0;
        let (vert, yaw) = match self.dof() {
            Dof::Four => (Bound::sym(0.0), Bound::sym(0.0)),
            Dof::Six => (l.a_cmd_vert_tran_mps2, l.a_cmd_yaw_rot_deg_s2.scaled(d)),
        };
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
                vert,
                yaw,
            ],
            displacement_radius: l.displacement_radius_m,
            braking_displacement_radius: l.braking_displacement_radius_m,
            braking_theta_long: l.braking_theta_long_deg.scaled(d),
            braking_theta_lat: l.braking_theta_lat_deg.scaled(d),
            s_vert: l.s_vert_m,
            v_vert: l.v_vert_mps,
            psi: l.psi_deg.scaled(d),
            omega_yaw: l.omega_yaw_deg_s.scaled(d),
            braking_s_vert: l.braking_s_vert_m,
            braking_psi: l.braking_psi_deg.scaled(d),
        }
    }
}

/// The 1-based line of byte `offset` of `text`.
pub fn line_of(text: &str, offset: usize) -> usize {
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
    /// Input bounds in the input layout (m/s^2 and rad/s^2; heave's and yaw's `[0, 0]` in 4-DoF).
    pub u: [Bound; 6],
    /// Workspace circle radius, m.
    pub displacement_radius: f64,
    /// Braking-displacement circle radius, m.
    pub braking_displacement_radius: f64,
    /// Braking pitch tilt, rad.
    pub braking_theta_long: Bound,
    /// Braking roll tilt, rad.
    pub braking_theta_lat: Bound,
    /// Heave displacement, m.
    pub s_vert: Bound,
    /// Heave velocity, m/s.
    pub v_vert: Bound,
    /// Yaw angle, rad.
    pub psi: Bound,
    /// Yaw rate, rad/s.
    pub omega_yaw: Bound,
    /// Braking heave displacement, m.
    pub braking_s_vert: Bound,
    /// Braking yaw angle, rad.
    pub braking_psi: Bound,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_platform_defaults_are_valid_and_a_bad_value_is_named() {
        assert_eq!(ModelConfig::default().validate(), Ok(()));
        let mut m = ModelConfig::default();
        m.limits.v_lat_mps.max = f64::NAN;
        let e = m.validate().unwrap_err();
        assert_eq!(e.key, "limits.v_lat_mps.max");
        let mut m = ModelConfig::default();
        m.cost.w_u[2] = 0.0;
        assert_eq!(m.validate().unwrap_err().key, "cost.w_u[2]");
    }
}
