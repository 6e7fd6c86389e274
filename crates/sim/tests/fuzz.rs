//! The loaders under mutated and random input, as a property-test fuzzer that CI runs for a
//! bounded number of cases (its seed fixed there): the configuration (every shipped file, lines
//! dropped, values replaced by hostile ones, bytes garbled), reference CSV files and drive logs,
//! track files and explicit tables. None may panic; a file that loads must make a supervisor
//! whose first steps keep the limits, and a refusal must say what it refused.

use mca_config::Config;
use mca_cueing::supervisor::{Request, Supervisor};
use mca_cueing::washout::ClassicalWashout;
use mca_model::{Constraints, Input, PlatformModel, State};
use proptest::prelude::*;

const CONFIGS: [&str; 3] = [
    include_str!("../../../config/paper.toml"),
    include_str!("../../../config/serve.toml"),
    include_str!("../../../config/emulator-track.toml"),
];

/// Values that have hurt, or could: extremes, non-numbers, wrong types, wrong shapes.
const HOSTILE: [&str; 22] = [
    "0",
    "-1",
    "1e308",
    "-1e308",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "1e5",
    "100000",
    "true",
    "\"x\"",
    "\"0.0.0.0:4444\"",
    "[1, 2, 3]",
    "[]",
    "{ min = 1, max = 2 }",
    "{ min = -200, max = 200 }",
    "{ min = -90, max = 90 }",
    "4294967296",
    "-0",
    "0.5",
    "\"\"",
];

/// Every `key = value` line of a file: (line index, position of the value).
fn value_lines(text: &str) -> Vec<(usize, usize)> {
    text.lines()
        .enumerate()
        .filter_map(|(i, l)| {
            let t = l.trim_start();
            (!t.starts_with('#') && !t.starts_with('[')).then_some(())?;
            l.find('=').map(|e| (i, e + 1))
        })
        .collect()
}

/// A file with line `pick` (of its value lines) given `value`, or dropped.
fn mutate(text: &str, pick: usize, value: &str, drop: bool) -> String {
    let lines = value_lines(text);
    if lines.is_empty() {
        return text.to_owned();
    }
    let (li, at) = lines[pick % lines.len()];
    text.lines()
        .enumerate()
        .filter_map(|(i, l)| {
            if i != li {
                Some(l.to_owned())
            } else if drop {
                None
            } else {
                Some(format!("{} {value}", &l[..at]))
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A configuration that loaded: its supervisor (where its braking law exists) keeps the limits
/// over a second of a washout filter on a step reference.
fn runs_inside(cfg: &Config) {
    let cueing = cfg.cueing();
    let Ok(mut sup) = Supervisor::new(&cueing, cfg.horizon()) else {
        return;
    };
    let mut w = ClassicalWashout::new(&cueing);
    let model = PlatformModel::new(&cueing.model);
    let cons = Constraints::new(&cueing.model);
    let mut x = State::zeros();
    let mut u = Input::zeros();
    let steps = (1.0 / cfg.platform.ts_s).ceil().min(2000.0) as usize;
    for _ in 0..steps {
        sup.step(
            &mut w,
            &x,
            &[mca_model::planar(2.0, -2.0)],
            true,
            Request::None,
            &mut u,
        );
        assert!(u.iter().all(|v| v.is_finite()));
        assert_eq!(cons.max_input_violation(&u), 0.0);
        x = model.step(&x, &u);
        let (v, c) = cons.max_state_violation(&x);
        assert!(v <= cueing.supervisor.tolerance, "{} by {v}", c.name());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 192, ..ProptestConfig::default() })]

    #[test]
    fn mutated_configurations_load_or_name_what_they_refuse(
        file in 0usize..CONFIGS.len(),
        edits in proptest::collection::vec((any::<usize>(), 0usize..HOSTILE.len(), any::<bool>()), 1..4),
    ) {
        let mut text = CONFIGS[file].to_owned();
        for (pick, v, drop) in edits {
            text = mutate(&text, pick, HOSTILE[v], drop && pick % 4 == 0);
        }
        match Config::from_toml_str(&text, "fuzz.toml") {
            Ok(cfg) => runs_inside(&cfg),
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains("fuzz.toml") || msg.contains('='), "{msg}");
            }
        }
    }

    #[test]
    fn garbled_configuration_bytes_never_panic(
        file in 0usize..CONFIGS.len(),
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8),
    ) {
        let mut b = CONFIGS[file].as_bytes().to_vec();
        for (at, v) in flips {
            let n = b.len();
            b[at % n] = v;
        }
        let text = String::from_utf8_lossy(&b);
        if let Ok(cfg) = Config::from_toml_str(&text, "fuzz.toml") {
            runs_inside(&cfg);
        }
    }

    #[test]
    fn reference_files_and_drive_logs_never_panic(
        rows in proptest::collection::vec(
            proptest::collection::vec(
                prop_oneof![
                    Just("0".to_owned()), Just("nan".to_owned()), Just("1e308".to_owned()),
                    Just("-inf".to_owned()), Just("".to_owned()), Just("x".to_owned()),
                    (-1e3f64..1e3).prop_map(|v| v.to_string()),
                ],
                0..5,
            ),
            0..40,
        ),
        header in prop_oneof![
            Just("t,f_long,f_lat"), Just("t,a_long,a_lat,speed"), Just("t,a_long"), Just(""),
        ],
    ) {
        let dir = std::env::temp_dir().join(format!("mca-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f.csv");
        let mut text = format!("{header}\n");
        for r in &rows {
            text += &r.join(",");
            text += "\n";
        }
        std::fs::write(&p, &text).unwrap();
        if let Err(e) = mca_scenarios::read_reference_csv(&p, &mca_scenarios::DriveConfig::default()) {
            prop_assert!(e.to_string().contains("f.csv"), "{e}");
        }
        if let Err(e) = mca_scenarios::read_drive_log(&p, &mca_scenarios::DriveConfig::default()) {
            prop_assert!(e.to_string().contains("f.csv"), "{e}");
        }
    }

    #[test]
    fn track_files_never_panic(text in "[0-9eE.,+\\-naif \n]{0,400}") {
        let _ = mca_scenarios::Track::parse(&format!("x_m,y_m\n{text}"), "fuzz");
    }
}

#[test]
fn mutated_tables_never_panic_and_the_checksum_catches_them() {
    let mpc =
        mca_explicit::LinearMpc::paper(&Config::default().model(), &Config::default().explicit);
    let bytes = mca_explicit::build(&mpc, &mut |_| {}).to_bytes();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    for _ in 0..2000 {
        let mut b = bytes.clone();
        let n = b.len();
        for _ in 0..1 + next() % 4 {
            let at = (next() % n as u64) as usize;
            b[at] ^= 1 + (next() % 255) as u8;
        }
        if (next() % 8) == 0 {
            b.truncate((next() % n as u64) as usize);
        }
        // a garbled file is refused (its checksum, its sizes), never loaded as another table
        assert!(mca_explicit::Table::from_bytes(&b, "fuzz").is_err());
    }
}
