//! `mca fmu build`: the FMI 2.0 co-simulation FMU of a configuration's supervised controller.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::args::FmuAction;
use crate::common::{load_config, CliResult};

/// The FMI library's file name on this platform, and the FMU's folder for it
/// (`binaries/<platform>`, FMI 2.0's names; an FMI 3.0-style name where 2.0 has none).
fn platform() -> (&'static str, &'static str, &'static str) {
    let (lib, ext) = if cfg!(target_os = "windows") {
        ("mca_fmu.dll", "dll")
    } else if cfg!(target_os = "macos") {
        ("libmca_fmu.dylib", "dylib")
    } else {
        ("libmca_fmu.so", "so")
    };
    let dir = match (std::env::consts::OS, std::env::consts::ARCH) {
        ("linux", "x86_64") => "linux64",
        ("linux", "x86") => "linux32",
        ("windows", "x86_64") => "win64",
        ("windows", "x86") => "win32",
        ("macos", "x86_64") => "darwin64",
        ("linux", "aarch64") => "aarch64-linux",
        ("macos", "aarch64") => "aarch64-darwin",
        _ => "unknown",
    };
    (lib, ext, dir)
}

/// The library beside this program (`target/release/` after `cargo build --release`), or
/// `lib`.
fn find_lib(lib: Option<&Path>, name: &str) -> CliResult<PathBuf> {
    if let Some(p) = lib {
        if p.is_file() {
            return Ok(p.to_path_buf());
        }
        return Err(format!("--lib {}: no such file", p.display()).into());
    }
    let exe = std::env::current_exe()?;
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    for d in [dir.clone(), dir.join("../lib")] {
        let p = d.join(name);
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(format!(
        "the FMI library {name} is not beside {} (build it with `cargo build --release -p \
         mca-fmu`, or give it with --lib)",
        exe.display()
    )
    .into())
}

pub fn command(action: &FmuAction) -> CliResult<()> {
    let FmuAction::Build {
        config,
        out,
        lib,
        measured_state,
        name,
    } = action;
    let cfg = load_config(config.as_deref())?;
    let (lib_name, ext, dir) = platform();
    let lib = find_lib(lib.as_deref(), lib_name)?;
    let text = cfg.to_toml();
    let options = mca_fmu::options_toml(*measured_state);
    let xml = mca_fmu::description(&mca_fmu::Build {
        config_toml: &text,
        six_dof: cfg.model().dof() == mca_model::Dof::Six,
        ts: cfg.platform.ts_s,
        measured_state: *measured_state,
        model_name: name,
        stop_time: 60.0,
    })?;
    let binary = std::fs::read(&lib).map_err(|e| format!("{}: {e}", lib.display()))?;
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    let file = std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let entries: [(String, &[u8]); 4] = [
        ("modelDescription.xml".into(), xml.as_bytes()),
        (
            format!("binaries/{dir}/{}.{ext}", mca_fmu::MODEL_IDENTIFIER),
            &binary,
        ),
        (
            format!("resources/{}", mca_fmu::CONFIG_RESOURCE),
            text.as_bytes(),
        ),
        (
            format!("resources/{}", mca_fmu::OPTIONS_RESOURCE),
            options.as_bytes(),
        ),
    ];
    for (path, data) in entries {
        zip.start_file(path, opts)?;
        zip.write_all(data)?;
    }
    zip.finish()?;
    let size = std::fs::metadata(out)?.len();
    println!(
        "{}: FMI 2.0 co-simulation, {} degrees of freedom, {}, binaries/{dir}, {:.1} MB",
        out.display(),
        if cfg.model().dof() == mca_model::Dof::Six {
            6
        } else {
            4
        },
        if *measured_state {
            "the measured state as input"
        } else {
            "its own platform model as the plant"
        },
        size as f64 / 1e6
    );
    Ok(())
}
