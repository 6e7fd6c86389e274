//! # mca-config: the whole configuration file
//!
//! Every crate's sections assembled, loaded and checked as one. Each section is defined,
//! defaulted and checked by the crate that uses it (the platform's in `mca-model`, `[nmpc]` in
//! `mca-implicit`, `[explicit]` in `mca-table`, `[washout]`, `[supervisor]`, `[guard]` in
//! `mca-cueing`, `[track]`, `[perception]`, `[drive]` in `mca-scenarios`, `[hexapod]`,
//! `[emulator]` in `mca-hexapod`); the real-time link's (`[serve]`, `[input]`, `[output]`,
//! `[motion_computer]`) are defined here, in [`link`], so that a host that reads the whole file
//! (the simulator, the C library, Python) does not link the network crate that uses them.
//! This crate reads a TOML file into them, refuses an unknown key, a wrong type
//! or a value a section's checks refuse with an error that names the key (and the line for a
//! parse error), and generates the configuration reference from the sections' documentation.
//!
//! A controller in a host's own loop, as the README shows it (the command always inside the
//! hard limits):
//!
//! ```
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use mca_config::Config;
//! use mca_cueing::{supervisor::Request, ControllerSpec, SupervisedController};
//! use mca_model::{Constraints, PlatformModel, State};
//!
//! let cfg = Config::default();
//! let controller = ControllerSpec::default().build(&cfg.cueing(), None)?;
//! let mut sc = SupervisedController::new(controller, &cfg.cueing())?;
//! let model = PlatformModel::new(&cfg.model());
//! let mut x = State::zeros();
//! for _ in 0..100 {
//!     sc.window_mut()[0] = mca_model::planar(0.5, 0.0); // the reference now, m/s^2
//!     let step = sc.step(&x, 1, true, Request::None); // always inside the hard limits
//!     x = model.step(&x, &step.u);
//! }
//! let cons = Constraints::new(&cfg.model());
//! assert!(cons.max_state_violation(&x).0 <= cfg.supervisor.tolerance);
//! # Ok(())
//! # }
//! ```

use std::path::Path;

use mca_cueing::config::{CueingConfig, GuardConfig, SupervisorConfig, WashoutConfig};
use mca_hexapod::{EmulatorConfig, HexapodConfig};
use mca_implicit::NmpcConfig;
use mca_model::config::{
    inline, line_of, unit_of_doc, BrakingConfig, ConfigError, CostConfig, Described, Invalid,
    KeyInfo, LimitsConfig, ModelConfig, PlatformConfig, SectionInfo,
};
use mca_model::{section, Limits};
use mca_scenarios::config::{DriveConfig, PerceptionConfig, ScenarioConfig, TrackConfig};
use mca_table::ExplicitConfig;
use serde::{Deserialize, Serialize};

pub mod link;

use link::{InputConfig, MotionComputerConfig, OutputConfig, ServeConfig, UiConfig};

section! {
    /// The whole configuration; each field's documentation is its section's in the reference.
    #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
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
        /// The hexapod under the cockpit: geometry and leg limits.
        pub hexapod: HexapodConfig,
        /// The emulator plant's leg servos (`--plant emulator`).
        pub emulator: EmulatorConfig,
        /// The real-time loop of `mca serve`.
        pub serve: ServeConfig,
        /// The operator's console of `mca serve` (`--ui`).
        pub ui: UiConfig,
        /// The vehicle simulation's stream into `mca serve`.
        pub input: InputConfig,
        /// The motion system's stream out of `mca serve`.
        pub output: OutputConfig,
        /// `mca emulator` as a motion computer.
        pub motion_computer: MotionComputerConfig,
    }
}

impl Config {
    /// Every section: its name, its documentation and its fields' documentation.
    pub fn sections() -> [SectionInfo; 19] {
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
            HexapodConfig::FIELDS,
            EmulatorConfig::FIELDS,
            ServeConfig::FIELDS,
            UiConfig::FIELDS,
            InputConfig::FIELDS,
            OutputConfig::FIELDS,
            MotionComputerConfig::FIELDS,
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

/// A parser's message in a user's words: `f64` is "a number", `i64` "a whole number", and an
/// unknown key names the nearest known one instead of listing them all.
fn plain(message: &str) -> String {
    if let Some(rest) = message.strip_prefix("unknown field `") {
        let (key, tail) = rest.split_once('`').unwrap_or((rest, ""));
        let known: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
        let nearest = known
            .iter()
            .map(|k| (strsim::damerau_levenshtein(key, k), *k))
            .min();
        return match nearest {
            Some((d, k)) if d <= 2.max(key.len() / 3) => {
                format!(
                    "unknown key `{key}`: did you mean `{k}`? (mca config show --keys lists them)"
                )
            }
            _ => format!("unknown key `{key}` (mca config show --keys lists them)"),
        };
    }
    message
        .replace("expected f64", "expected a number")
        .replace("expected i64", "expected a whole number")
        .replace("expected u64", "expected a whole number")
        .replace("expected u32", "expected a whole number")
}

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
                message: plain(inner.message())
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

    /// Checks every section (each by its own crate's checks) in the file's order; the first
    /// refusal names its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        self.model().validate()?;
        self.nmpc.validate()?;
        self.explicit.validate()?;
        self.washout.validate()?;
        self.track.validate()?;
        self.perception.validate()?;
        self.drive.validate(self.platform.ts_s)?;
        self.supervisor.validate()?;
        self.guard.validate(self.platform.ts_s)?;
        // the geometry's values, and that it makes a hexapod (not singular at neutral)
        mca_hexapod::Hexapod::new(&self.hexapod)?;
        self.emulator.validate()?;
        self.serve.validate()?;
        self.ui.validate()?;
        self.input.validate()?;
        self.output.validate()?;
        self.motion_computer.validate()
    }

    /// The platform's sections (what the model, its constraints and the cost are made of).
    pub fn model(&self) -> ModelConfig {
        ModelConfig {
            platform: self.platform.clone(),
            limits: self.limits.clone(),
            braking: self.braking.clone(),
            cost: self.cost.clone(),
        }
    }

    /// What the scenarios are built with: the step and `[track]`, `[perception]`, `[drive]`.
    pub fn scenario(&self) -> ScenarioConfig {
        ScenarioConfig {
            ts_s: self.platform.ts_s,
            track: self.track.clone(),
            perception: self.perception.clone(),
            drive: self.drive.clone(),
        }
    }

    /// What the controllers and the supervisor are built with.
    pub fn cueing(&self) -> CueingConfig {
        CueingConfig {
            model: self.model(),
            nmpc: self.nmpc.clone(),
            explicit: self.explicit.clone(),
            washout: self.washout.clone(),
            supervisor: self.supervisor.clone(),
            guard: self.guard.clone(),
            hexapod: self.hexapod.clone(),
        }
    }

    /// The NMPC's horizon as a count (validated positive).
    pub fn horizon(&self) -> usize {
        self.nmpc.horizon()
    }

    /// The limits in SI units.
    pub fn limits(&self) -> Limits {
        self.model().limits()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mca_implicit::QpSolverKind;
    use mca_scenarios::config::Discretisation;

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
    fn rti_tolerances_that_are_not_positive_are_refused() {
        for (key, from, to) in [
            (
                "nmpc.rti_qp_tol_residual",
                "rti_qp_tol_residual = 1e-6",
                "rti_qp_tol_residual = 0.0",
            ),
            (
                "nmpc.rti_qp_tol_mu",
                "rti_qp_tol_mu = 1e-3",
                "rti_qp_tol_mu = -1e-3",
            ),
        ] {
            let text = paper().replace(from, to);
            assert_ne!(text, paper(), "{from}");
            let e = err(&text);
            assert!(e.contains(key), "{e}");
        }
    }

    #[test]
    fn the_active_sets_rti_limits_are_checked() {
        let text = paper().replace("rti_active_set_rows = 0", "rti_active_set_rows = -1");
        assert_ne!(text, paper());
        let e = err(&text);
        assert!(e.contains("nmpc.rti_active_set_rows"), "{e}");
        assert!(e.contains("-1"), "{e}");
        let text = paper().replace(
            "rti_active_set_max_iterations = 80",
            "rti_active_set_max_iterations = 0",
        );
        assert_ne!(text, paper());
        let e = err(&text);
        assert!(e.contains("nmpc.rti_active_set_max_iterations"), "{e}");
        // 0 rows (the interior point always, the default) and a positive limit are valid
        let text = paper().replace("rti_active_set_rows = 0", "rti_active_set_rows = 100");
        assert_ne!(text, paper());
        assert!(Config::from_toml_str(&text, "test.toml").is_ok());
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
