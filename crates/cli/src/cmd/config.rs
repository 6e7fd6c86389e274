//! `mca config show`: the effective configuration, its keys, or the reference.

use std::path::Path;

use mca_config::Config;

use crate::common::{load_config, CliResult};

/// Prints the configuration (TOML), its keys (`--keys`: key, unit, value, meaning; the value is
/// the file's where one is given), the Markdown reference (`--reference`) or only what differs
/// from the built-in values (`--diff`, as `section.key = value  # default: ...`).
pub fn show(config: Option<&Path>, keys: bool, reference: bool, diff: bool) -> CliResult<()> {
    let cfg = load_config(config)?;
    if diff {
        let values = toml::Value::try_from(&cfg)?;
        let defaults = toml::Value::try_from(Config::default())?;
        let mut changed = 0;
        if let (Some(v), Some(d)) = (values.as_table(), defaults.as_table()) {
            for (section, table) in v {
                let Some(t) = table.as_table() else { continue };
                for (key, value) in t {
                    let default = d.get(section).and_then(|s| s.get(key));
                    if default != Some(value) {
                        changed += 1;
                        println!(
                            "{section}.{key} = {}  # default: {}",
                            mca_model::config::inline(value),
                            default.map_or_else(|| "none".into(), mca_model::config::inline)
                        );
                    }
                }
            }
        }
        if changed == 0 {
            eprintln!("the built-in values: nothing differs");
        }
    } else if reference {
        print!("{}", Config::reference_markdown());
    } else if keys {
        let values = toml::Value::try_from(&cfg)?;
        let keys = Config::keys();
        let width = keys.iter().map(|k| k.key.len()).max().unwrap_or(0);
        for k in keys {
            let value = k
                .key
                .split_once('.')
                .and_then(|(s, f)| values.get(s).and_then(|t| t.get(f)))
                .map_or_else(|| k.default.clone(), mca_model::config::inline);
            let note = if value == k.default {
                String::new()
            } else {
                format!(" (default {})", k.default)
            };
            println!(
                "{:<width$}  {:<8} {}{note}  {}",
                k.key, k.unit, value, k.meaning
            );
        }
    } else {
        print!("{}", cfg.to_toml());
    }
    Ok(())
}
