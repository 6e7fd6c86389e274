//! The configuration reference is generated from the types and kept current; every key's unit
//! agrees with its name; every number is validated under its own key.

use mca_config::Config;
use mca_model::config::{unit_of_name, ConfigError};

const REFERENCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/config.md");

#[test]
fn docs_config_md_is_current() {
    let generated = Config::reference_markdown();
    let committed = std::fs::read_to_string(REFERENCE).unwrap_or_default();
    assert!(
        committed == generated,
        "docs/config.md is not current: run `cargo run --release -- config show --reference > docs/config.md`"
    );
}

#[test]
fn every_key_is_documented_with_the_unit_its_name_carries() {
    let keys = Config::keys();
    assert!(keys.len() > 90, "{} keys", keys.len());
    for k in &keys {
        assert!(!k.meaning.is_empty(), "{} has no documentation", k.key);
        assert_ne!(k.default, "-", "{} has no default", k.key);
        let field = k.key.split_once('.').unwrap().1;
        let by_name = unit_of_name(field);
        // the one key whose suffix is not a unit: the weight of the displacement `s`
        if by_name != "-" && k.key != "cost.washout_s" {
            assert_eq!(
                k.unit, by_name,
                "{}: documented in {}, named in {}",
                k.key, k.unit, by_name
            );
        }
    }
    // and the keys are the file's: the default configuration written out has exactly them
    let written: toml::Value = toml::from_str(&Config::default().to_toml()).unwrap();
    let mut n = 0;
    for (section, table) in written.as_table().unwrap() {
        for key in table.as_table().unwrap().keys() {
            let full = format!("{section}.{key}");
            assert!(
                keys.iter().any(|k| k.key == full),
                "{full} is not in the reference"
            );
            n += 1;
        }
    }
    assert_eq!(n, keys.len());
}

/// Each floating-point number of the configuration set to NaN (TOML's `nan`) is refused, and
/// the error names that very key (a bound's end, an array's entry): the validation's key names
/// are the file's, and no number goes unchecked.
#[test]
fn every_number_is_refused_when_not_finite_under_its_own_name() {
    let mut checked = 0;
    for k in Config::keys() {
        let (section, field) = k.key.split_once('.').unwrap();
        let d = &k.default;
        let (value, expect) = if d.starts_with("{ min =") {
            (
                "{ min = nan, max = 1.0 }".to_owned(),
                format!("{}.min", k.key),
            )
        } else if d.starts_with('[') && d != "[]" {
            let n = d.matches(',').count() + 1;
            let rest = vec!["1.0"; n - 1].join(", ");
            let v = if n > 1 {
                format!("[nan, {rest}]")
            } else {
                "[nan]".to_owned()
            };
            (v, format!("{}[0]", k.key))
        } else if d.contains('.') && d.parse::<f64>().is_ok() {
            ("nan".to_owned(), k.key.clone())
        } else {
            continue; // an integer, a flag or a name
        };
        let text = format!("[{section}]\n{field} = {value}\n");
        match Config::from_toml_str(&text, "<test>") {
            Err(ConfigError::Invalid { key, .. }) => {
                assert_eq!(key, expect, "{text}");
            }
            Err(e) => panic!("{text}: refused, but not as invalid: {e}"),
            Ok(_) => panic!("{text}: accepted"),
        }
        checked += 1;
    }
    assert!(checked >= 60, "{checked} numbers checked");
}
