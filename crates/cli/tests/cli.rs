//! End-to-end checks of the `mca` binary.

use std::path::PathBuf;
use std::process::Command;

fn mca() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mca"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mca-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn run_writes_trace_summary_and_plot() {
    let out = tmp("run");
    let o = mca()
        .args([
            "run",
            "--scenario",
            "multi-event",
            "--controller",
            "washout",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let header = trace.lines().next().unwrap();
    assert!(header.starts_with("t,f_ref_long,f_ref_lat,f_long,f_lat,omega_long,theta_long"));
    assert!(header.ends_with(
        "a_cmd_lat_rot,iterations,qp_iterations,solve_us,status,fallback,supervisor,fault"
    ));
    // every column's unit in the sidecar, in the header's order
    let columns = std::fs::read_to_string(out.join("trace.columns.csv")).unwrap();
    let names: Vec<&str> = columns
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(names, header.split(',').collect::<Vec<_>>());
    assert!(columns.contains("\nomega_long,rad/s,") && columns.contains("\nsolve_us,us,"));
    let events = std::fs::read_to_string(out.join("events.csv")).unwrap();
    assert!(events.starts_with("t,from,to,cause"), "{events}");
    assert_eq!(trace.lines().count(), 2001); // header + the 2000 steps of 10 ms that cover 20 s
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["controller"], "washout");
    assert_eq!(s["steps"], 2000);
    assert!(s["rmse_long"].as_f64().unwrap() < 0.5);
    let svg = std::fs::read_to_string(out.join("tracking.svg")).unwrap();
    assert!(
        svg.contains("<svg")
            && svg.contains("f_long (m/s^2)")
            && svg.contains("theta_lat (deg)")
            && svg.contains("a_cmd_long_tran (m/s^2)")
            && svg.contains("|s_br|")
    );
}

#[test]
fn bad_config_names_key_and_value() {
    let d = tmp("cfg");
    let p = d.join("bad.toml");
    std::fs::write(&p, "[platform]\nts_s = -0.01\n").unwrap();
    let o = mca()
        .args(["config", "show", "--config"])
        .arg(&p)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("platform.ts_s") && e.contains("-0.01") && e.contains("bad.toml"),
        "{e}"
    );
}

#[test]
fn config_show_prints_a_loadable_configuration() {
    let o = mca().args(["config", "show"]).output().unwrap();
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let cfg = mca_config::Config::from_toml_str(&text, "<stdout>").unwrap();
    assert_eq!(cfg, mca_config::Config::default());
}

#[test]
fn bad_reference_file_names_file_line_and_column() {
    let d = tmp("csv");
    let p = d.join("ref.csv");
    std::fs::write(&p, "t,f_long,f_lat\n0,0,0\n0.5,x1,0\n").unwrap();
    let o = mca()
        .args(["run", "--out"])
        .arg(d.join("o"))
        .arg("--scenario")
        .arg(format!("csv:{}", p.display()))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("ref.csv") && e.contains("line 3") && e.contains("f_long"),
        "{e}"
    );
}

#[test]
fn scenarios_are_listed() {
    let o = mca().arg("scenarios").output().unwrap();
    let text = String::from_utf8(o.stdout).unwrap();
    for name in ["sine", "step", "multi-event", "csv:PATH"] {
        assert!(text.contains(name), "{text}");
    }
}

#[test]
fn nmpc_run_fills_the_solver_figures() {
    let out = tmp("nmpc");
    let o = mca()
        .args([
            "run",
            "--scenario",
            "step",
            "--duration",
            "2",
            "--controller",
            "nmpc",
        ])
        .args(["--mode", "rti", "--strategy", "cold", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["controller"], "nmpc");
    assert_eq!(s["strategy"], "cold");
    assert_eq!(s["mode"], "rti");
    // rti: one QP a step, a second one where the next state would leave a circle
    let it = s["iterations"]["mean"].as_f64().unwrap();
    assert!((1.0..1.5).contains(&it), "{it}");
    assert!(s["qp_iterations"]["mean"].as_f64().unwrap() >= 1.0);
    assert!(s["solve_us"]["p50"].as_f64().unwrap() > 0.0);
    assert_eq!(s["fallbacks"]["brake"], 0);
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert!(
        trace
            .lines()
            .nth(1)
            .unwrap()
            .ends_with(",converged,primary,engaged,"),
        "{}",
        trace.lines().nth(1).unwrap()
    );
}

#[test]
fn table_build_info_check_and_a_corrupted_file() {
    let d = tmp("table");
    let file = d.join("paper.mcat");
    let o = mca()
        .args(["table", "build", "--out"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mca().args(["table", "info"]).arg(&file).output().unwrap();
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.contains("block 1") && text.contains("regions") && text.contains("bytes"),
        "{text}"
    );
    let o = mca()
        .args(["table", "check", "--samples", "300"])
        .arg(&file)
        .output()
        .unwrap();
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(o.status.success(), "{text}");
    assert!(
        text.contains("inside a region") && text.contains("(100.00%)"),
        "{text}"
    );
    // another configuration is refused with the difference named
    let cfg = d.join("np3.toml");
    std::fs::write(&cfg, "[explicit]\nhorizon = 3\n").unwrap();
    let o = mca()
        .args(["table", "check", "--samples", "10", "--config"])
        .arg(&cfg)
        .arg(&file)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("another configuration") && e.contains("horizon"),
        "{e}"
    );
    // a flipped byte is refused as corrupted
    let mut bytes = std::fs::read(&file).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 1;
    std::fs::write(&file, bytes).unwrap();
    let o = mca().args(["table", "info"]).arg(&file).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("corrupted"));
}

#[test]
fn table_safe_prints_the_safe_tables_size_and_checks_it() {
    for args in [
        &["table", "safe", "--samples", "200"][..],
        &[
            "table",
            "safe",
            "--samples",
            "200",
            "--config",
            concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/six-dof.toml"),
        ][..],
    ] {
        let o = mca().args(args).output().unwrap();
        let text = String::from_utf8(o.stdout).unwrap();
        assert!(
            o.status.success(),
            "{text}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(
            text.contains("surge  viable set")
                && text.contains("after pruning")
                && text.contains("regions"),
            "{text}"
        );
        assert!(text.contains("200 inside a region"), "{text}");
        assert_eq!(text.contains("heave  viable set"), args.len() > 4, "{text}");
    }
}

#[test]
fn the_safe_table_is_cached_and_a_bad_cache_file_is_rebuilt() {
    let d = tmp("safe-cache");
    let run = |out: &str| {
        let o = mca()
            .current_dir(&d)
            .args(["run", "--scenario", "step", "--duration", "2", "--out", out])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(d.join(out).join("summary.json")).unwrap()
    };
    let first = run("a");
    let cached: Vec<_> = std::fs::read_dir(d.join(".mca-cache"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("safe-")
        })
        .collect();
    assert_eq!(cached.len(), 1, "{cached:?}");
    // a file of another configuration's polytopes, then a corrupted one: rebuilt, same run
    let mut bytes = std::fs::read(&cached[0]).unwrap();
    let n = bytes.len();
    bytes[n - 9] ^= 0x10;
    std::fs::write(&cached[0], &bytes).unwrap();
    let second = run("b");
    std::fs::write(&cached[0], b"garbage").unwrap();
    let third = run("c");
    let rmse = |s: &str| {
        let v: serde_json::Value = serde_json::from_str(s).unwrap();
        (v["rmse_long"].as_f64().unwrap(), v["fallbacks"].clone())
    };
    assert_eq!(rmse(&first), rmse(&second));
    assert_eq!(rmse(&first), rmse(&third));
    assert_ne!(std::fs::read(&cached[0]).unwrap(), b"garbage");
}

#[test]
fn compare_writes_its_table_csv_and_figures() {
    let out = tmp("compare");
    let o = mca()
        .args([
            "compare",
            "--grid",
            "quick",
            "--mode",
            "rti",
            "--duration",
            "0.5",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    // header + 5 scenarios x 5 strategies
    assert_eq!(csv.lines().count(), 26);
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .starts_with("scenario,strategy,qp,mode,steps,rmse_long"));
    // every row has the header's fields, the iterations' percentiles and the stalls among them
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for f in ["iterations_p50", "iterations_p99", "stalls"] {
        assert!(header.contains(&f), "{f}");
    }
    for l in csv.lines() {
        assert_eq!(l.split(',').count(), header.len(), "{l}");
    }
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(
        md.contains("| p50 / p99 |") && md.contains("| stalls |"),
        "{md}"
    );
    for s in ["cold", "hold-first", "hybrid-first", "hybrid-all", "shift"] {
        assert!(md.contains(&format!("| {s} |")), "{md}");
    }
    for f in [
        "iterations.svg",
        "multi-event-long.svg",
        "multi-event-lat.svg",
    ] {
        assert!(std::fs::read_to_string(out.join(f))
            .unwrap()
            .contains("<svg"));
    }
    // both QP solvers: a row per solver, a table per solver
    let both = tmp("compare-both");
    let o = mca()
        .args([
            "compare",
            "--grid",
            "quick",
            "--mode",
            "sqp",
            "--qp",
            "both",
            "--duration",
            "0.3",
            "--check",
            "--check-every",
            "3",
            "--out",
        ])
        .arg(&both)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(both.join("compare.csv")).unwrap();
    assert_eq!(csv.lines().count(), 51);
    assert_eq!(
        csv.lines()
            .filter(|l| l.contains(",active-set,sqp,"))
            .count(),
        25
    );
    let md = std::fs::read_to_string(both.join("compare.md")).unwrap();
    assert!(
        md.contains("QP `ipm`") && md.contains("QP `active-set`"),
        "{md}"
    );
    // each table counts its own runs
    assert_eq!(md.matches("25 runs in all").count(), 2, "{md}");
    assert!(!md.contains("50 runs in all"), "{md}");
    // the checks against Clarabel: a row per run, every third step (10 of 30) checked, all passed
    let check = std::fs::read_to_string(both.join("check.csv")).unwrap();
    assert_eq!(check.lines().count(), 51);
    let header: Vec<&str> = check.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (checked, failed) = (col("checked"), col("failed"));
    for l in check.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f.len(), header.len(), "{l}");
        assert_eq!(f[checked], "10", "{l}");
        assert_eq!(f[failed], "0", "{l}");
    }
    assert!(md.contains("largest suboptimality"), "{md}");
}

#[test]
fn track_info_and_a_track_run() {
    let o = mca()
        .args(["track", "info", "hockenheim"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    for key in ["length", "lap time", "top", "lowest", "peak", "rms"] {
        assert!(text.contains(key), "{text}");
    }
    assert!(text.contains("4569.2 m"), "{text}");
    let bad = tmp("track-bad").join("t.csv");
    std::fs::write(&bad, "x_m,y_m\n0,0\n1,zz\n2,2\n").unwrap();
    let o = mca()
        .args(["track", "info"])
        .arg(format!("track:{}", bad.display()))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("t.csv") && e.contains("line 3") && e.contains("`y_m`"),
        "{e}"
    );
    // a short drive on the lap with the active-set QP
    let out = tmp("track-run");
    let o = mca()
        .args([
            "run",
            "--scenario",
            "hockenheim",
            "--duration",
            "2",
            "--qp",
            "active-set",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["scenario"], "hockenheim");
    assert_eq!(s["steps"], 200);
    // one run uses one QP solver
    let o = mca()
        .args(["run", "--qp", "both", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("'both'") && e.contains("ipm, active-set"), "{e}");
}

fn run_ok(args: &[&str], out: &std::path::Path) -> (serde_json::Value, String) {
    let o = mca().args(args).arg("--out").arg(out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (s, String::from_utf8_lossy(&o.stdout).into_owned())
}

/// Runs `args`; its summary and stdout. A run whose controller was never the primary command
/// must fail and say so; any other must succeed.
fn run_judged(args: &[&str], out: &std::path::Path) -> (serde_json::Value, String) {
    let o = mca().args(args).arg("--out").arg(out).output().unwrap();
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    if s["fallbacks"]["primary"] == 0 {
        assert!(!o.status.success(), "{s}");
        assert!(e.contains("never the primary command"), "{e}");
    } else {
        assert!(o.status.success(), "{e}");
    }
    (s, String::from_utf8_lossy(&o.stdout).into_owned())
}

fn refused(args: &[&str]) -> String {
    let o = mca().args(args).output().unwrap();
    assert!(!o.status.success(), "{args:?} must be refused");
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!e.contains("panicked"), "{e}");
    e
}

/// The supervisor's figure: every command led from a state inside the limits to one inside them
/// to 1e-3 (m, rad, rad/s, ...), and no command was out of its bounds.
fn assert_inside(s: &serde_json::Value) {
    let v = s["max_commanded_violation"].as_f64().unwrap();
    assert!(v <= 1e-3, "{v}: {s}");
}

#[test]
fn a_huge_reference_is_guarded_and_plotted() {
    let d = tmp("huge");
    let p = d.join("huge.csv");
    std::fs::write(
        &p,
        "t,f_long,f_lat\n0,0,0\n1,1e30,1.7e308\n2,-1.7e308,0\n3,0,0\n",
    )
    .unwrap();
    let scenario = format!("csv:{}", p.display());
    // refused by default, naming the line and the key that bounds it
    let out = mca()
        .args(["run", "--scenario", &scenario, "--out"])
        .arg(d.join("refused"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("line 3, column `f_long`")
            && err.contains("1e30 m/s^2")
            && err.contains("drive.max_accel_mps2"),
        "{err}"
    );
    // allowed, it reaches the guard, which clips it
    let wide = d.join("wide.toml");
    std::fs::write(&wide, "[drive]\nmax_accel_mps2 = 1.7976931348623157e308\n").unwrap();
    let wide = wide.display().to_string();
    let (s, _) = run_ok(&["run", "--config", &wide, "--scenario", &scenario], &d);
    assert_inside(&s);
    assert!(s["guard"]["clipped"].as_u64().unwrap() > 0);
    assert!(s["max_violation"].as_f64().unwrap() <= 1e-3);
    let svg = std::fs::read_to_string(d.join("tracking.svg")).unwrap();
    assert!(svg.contains("<svg"));
    // as a drive log (through the perception model) too
    let p = d.join("log.csv");
    std::fs::write(&p, "t,a_long,a_lat\n0,0,0\n1,1e30,1e30\n2,0,0\n3,0,0\n").unwrap();
    let (s, _) = run_ok(
        &[
            "run",
            "--config",
            &wide,
            "--scenario",
            &format!("drive:{}", p.display()),
        ],
        &d,
    );
    assert_inside(&s);
}

#[test]
fn a_tight_time_budget_keeps_the_platform_inside_and_says_so() {
    let d = tmp("budget");
    for args in [
        &[
            "run",
            "--time-budget-ms",
            "0.05",
            "--controller",
            "hybrid",
            "--strategy",
            "hybrid-all",
        ][..],
        &["run", "--mode", "sqp", "--time-budget-ms", "0.05"][..],
    ] {
        // where the budget left the controller no step of its own, the run says so and fails
        let (s, out) = run_judged(args, &d);
        assert_inside(&s);
        assert!(s["max_violation"].as_f64().unwrap() <= 1e-3, "{s}");
        // (how many steps hit the budget depends on this machine's speed: the counts are
        // printed, not asserted; the zero-budget library tests are the deterministic ones)
        for k in [
            "primary",
            "best_iterate",
            "safe_table",
            "table",
            "previous_plan",
            "brake",
        ] {
            assert!(s["fallbacks"][k].is_u64(), "{s}");
        }
        assert!(s["budget_hits"].is_u64());
        assert!(out.contains("commands: primary"), "{out}");
    }
}

#[test]
fn faults_on_the_command_line() {
    let d = tmp("faults");
    let (s, out) = run_ok(
        &[
            "run",
            "--faults",
            "nan@2,spike@3:1e30,stall@4:0.5,solver-slow@6:1,state-jump@8:0.05",
        ],
        &d,
    );
    assert_inside(&s);
    assert_eq!(s["faults"], 5);
    assert!(out.contains("stale input"), "{out}");
    let events = std::fs::read_to_string(d.join("events.csv")).unwrap();
    assert!(
        events.contains("engaged,washing-out,stale input"),
        "{events}"
    );
    // a jump out of the workspace: brought back, the run succeeds and says who left the limits
    let o = mca()
        .args(["run", "--faults", "state-jump@2:0.6", "--out"])
        .arg(&d)
        .output()
        .unwrap();
    assert!(o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("by a disturbance and not by a command"), "{e}");
    let e = refused(&["run", "--faults", "boom@1"]);
    assert!(e.contains("boom@1") && e.contains("unknown kind"), "{e}");
}

#[test]
fn the_washout_baseline_stays_inside_on_the_lap() {
    let d = tmp("washout-lap");
    let (s, _) = run_ok(
        &[
            "run",
            "--scenario",
            "hockenheim",
            "--duration",
            "60",
            "--controller",
            "washout",
        ],
        &d,
    );
    assert_inside(&s);
    assert!(s["max_violation"].as_f64().unwrap() <= 1e-3, "{s}");
}

#[test]
fn configurations_and_sizes_that_could_hurt_are_refused() {
    let d = tmp("refuse");
    let cfg = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let cases = [
        (
            cfg(
                "zero.toml",
                "[limits]\na_cmd_long_tran_mps2 = {min = 1, max = 2}\n",
            ),
            "must contain 0",
        ),
        (cfg("ts.toml", "[platform]\nts_s = 1e-300\n"), "1e-300"),
        (cfg("n.toml", "[nmpc]\nhorizon = 100000\n"), "at most 1000"),
        (cfg("wf.toml", "[cost]\nw_f = [1, 2, 3]\n"), "exactly 2"),
        // a budget beyond a clock's range panicked in the conversion to a duration
        (
            cfg("budget.toml", "[nmpc]\ntime_budget_ms = 1e308\n"),
            "nmpc.time_budget_ms",
        ),
        // the washout filter's clamp to these panicked
        (
            cfg(
                "tilt.toml",
                "[limits]\ntheta_long_deg = {min = -200, max = 200}\n",
            ),
            "limits.theta_long_deg",
        ),
        (
            cfg(
                "tilt90.toml",
                "[limits]\ntheta_lat_deg = {min = -90, max = 10}\n",
            ),
            "(-90, 90) deg",
        ),
        // 1e5 aborted allocating 1.28 TB; 8 built for minutes
        (
            cfg("eh.toml", "[explicit]\nhorizon = 100000\n"),
            "would take 7.7 TB",
        ),
        (
            cfg("eh8.toml", "[explicit]\nhorizon = 8\n"),
            "between 1 and 6 steps",
        ),
        // every reference sample became NaN or zero
        (
            cfg("lp.toml", "[drive]\nlowpass_hz = 60\n"),
            "`drive.lowpass_hz` = 60",
        ),
        (cfg("lp2.toml", "[drive]\nlowpass_hz = 1e6\n"), "Nyquist"),
        (
            cfg("tol.toml", "[supervisor]\ntolerance = 0.05\n"),
            "supervisor.tolerance",
        ),
        (
            cfg("ring.toml", "[serve]\nlog_capacity = 16777216\n"),
            "serve.log_capacity",
        ),
    ];
    for (p, want) in &cases {
        let e = refused(&["run", "--config", p]);
        assert!(e.contains(want), "{e}");
    }
    let e = refused(&["run", "--duration", "1e9"]);
    assert!(e.contains("more than") && e.contains("samples"), "{e}");
    let p = d.join("late.csv");
    std::fs::write(&p, "t,f_long,f_lat\n0,0,0\n1e12,1,1\n").unwrap();
    let e = refused(&["run", "--scenario", &format!("csv:{}", p.display())]);
    assert!(e.contains("late.csv") && e.contains("more than"), "{e}");
    // a circle of radius 1e11 m
    let mut text = String::from("x_m,y_m\n");
    for k in 0..64 {
        let a = k as f64 * std::f64::consts::TAU / 64.0;
        text += &format!("{},{}\n", 1e11 * a.cos(), 1e11 * a.sin());
    }
    let p = d.join("huge-track.csv");
    std::fs::write(&p, text).unwrap();
    let e = refused(&["run", "--scenario", &format!("track:{}", p.display())]);
    assert!(e.contains("huge-track.csv") && e.contains("points"), "{e}");
    let e = refused(&["soak", "--hours", "1e9"]);
    assert!(e.contains("--hours"), "{e}");
    let e = refused(&["soak", "--hours", "0.01", "--plant", "emulator"]);
    assert!(e.contains("--plant emulator"), "{e}");
    // a tolerance above 1e-3 is accepted with a warning
    let o = mca()
        .args(["config", "show", "--config"])
        .arg(cfg("tol2.toml", "[supervisor]\ntolerance = 5e-3\n"))
        .output()
        .unwrap();
    assert!(o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("warning: supervisor.tolerance = 0.005"), "{e}");
    let e = refused(&["run", "--time-budget-ms", "1e308", "--duration", "0.1"]);
    assert!(e.contains("--time-budget-ms 1e308"), "{e}");
    let e = refused(&["emulator", "--duration", "1e300"]);
    assert!(e.contains("--duration 1e300"), "{e}");
}

#[test]
fn content_above_nyquist_is_announced() {
    let d = tmp("nyquist");
    let o = mca()
        .args([
            "run",
            "--scenario",
            "sine",
            "--frequency",
            "50",
            "--duration",
            "1",
        ])
        .args(["--controller", "washout", "--out"])
        .arg(&d)
        .output()
        .unwrap();
    assert!(o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("Nyquist") && e.contains("50 Hz"), "{e}");
}

#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_quietly() {
    use std::process::Stdio;
    let mut child = mca()
        .args(["track", "info", "hockenheim"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // close the reading end before the tool writes
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!e.contains("panicked"), "{e}");
    assert_ne!(o.status.code(), Some(101));
}

#[test]
fn a_short_soak_of_the_washout_holds() {
    let o = mca()
        .args(["soak", "--hours", "0.02", "--controller", "washout"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("every limit held"), "{out}");
    assert!(out.contains("faults injected"), "{out}");
    assert!(out.contains("braking_displacement"), "{out}");
}

#[test]
fn a_reference_file_can_be_cut() {
    let d = tmp("csv-cut");
    let p = d.join("ref.csv");
    std::fs::write(&p, "t,f_long,f_lat\n0,0,0\n5,1,-1\n10,0,0\n").unwrap();
    let (s, _) = run_ok(
        &[
            "run",
            "--controller",
            "washout",
            "--scenario",
            &format!("csv:{}", p.display()),
            "--duration",
            "2",
        ],
        &d,
    );
    assert_eq!(s["steps"], 200);
    let trace = std::fs::read_to_string(d.join("trace.csv")).unwrap();
    let last = trace.lines().last().unwrap();
    // the last step starts at 1.99 s, where the reference is 1.99/5 of the way to 1
    let f: f64 = last.split(',').nth(1).unwrap().parse().unwrap();
    assert!((f - 0.398).abs() < 1e-9, "{last}");
}

#[test]
fn hexapod_info_prints_the_geometry_the_reach_and_the_workspace() {
    let out = tmp("hexapod");
    let o = mca()
        .args(["hexapod", "info", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    // the neutral leg of the default geometry: sqrt(d^2 + 1), d the joints' distance in plan
    let d = (1.2f64.powi(2) + 0.8f64.powi(2) - 2.0 * 1.2 * 0.8 * 40f64.to_radians().cos()).sqrt();
    assert!(
        s.contains(&format!("neutral {:.4} m", (d * d + 1.0).sqrt())),
        "{s}"
    );
    for dof in ["surge", "sway", "heave", "roll", "pitch", "yaw"] {
        assert!(
            s.lines().any(|l| l.trim_start().starts_with(dof)),
            "{dof}: {s}"
        );
    }
    assert!(s.contains("is NOT inside the hexapod's"), "{s}");
    assert!(s.contains("(not cued: platform.dof = 4)"), "{s}");
    // in 6-DoF heave's and yaw's limits against their reach, and the legs' rows named
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let o6 = mca()
        .args(["hexapod", "info", "--config"])
        .arg(format!("{root}/config/six-dof.toml"))
        .arg("--out")
        .arg(out.join("six"))
        .output()
        .unwrap();
    assert!(
        o6.status.success(),
        "{}",
        String::from_utf8_lossy(&o6.stderr)
    );
    let s6 = String::from_utf8_lossy(&o6.stdout);
    assert!(s6.contains("(MCA: s_vert -0.30 .. 0.30 m)"), "{s6}");
    assert!(s6.contains("(MCA: psi -25.0 .. 25.0 deg)"), "{s6}");
    assert!(s6.contains("nmpc.leg_limits on"), "{s6}");
    let csv = std::fs::read_to_string(out.join("workspace.csv")).unwrap();
    assert!(csv.starts_with("s_long_m,s_lat_m,tilt_reach_deg\n"));
    // the centre holds a tilt, the corners of the grid are out of reach
    let centre = csv
        .lines()
        .find(|l| l.starts_with("0.0000,0.0000,"))
        .unwrap();
    let t: f64 = centre.rsplit(',').next().unwrap().parse().unwrap();
    assert!(t > 5.0 && t < 30.0, "{t}");
    assert!(csv.lines().any(|l| l.ends_with(',')));
    assert!(std::fs::read_to_string(out.join("workspace.svg"))
        .unwrap()
        .contains("<svg"));
    // a bad geometry is refused by key
    let cfg = out.join("bad.toml");
    std::fs::write(&cfg, "[hexapod]\nstroke_m = 5.0\n").unwrap();
    let e = refused(&["hexapod", "info", "--config", cfg.to_str().unwrap()]);
    assert!(e.contains("hexapod.stroke_m"), "{e}");
}

#[test]
fn an_emulator_run_writes_the_legs_and_the_achieved_force() {
    let out = tmp("emulator");
    let (s, stdout) = run_ok(
        &[
            "run",
            "--scenario",
            "multi-event",
            "--duration",
            "3",
            "--mode",
            "rti",
            "--plant",
            "emulator",
        ],
        &out,
    );
    assert_inside(&s);
    let e = &s["emulator"];
    assert_eq!(e["end_stop_hits"].as_u64(), Some(0), "{s}");
    assert_eq!(e["stroke_use"].as_array().unwrap().len(), 6);
    assert!(e["rmse_long"].as_f64().is_some() && e["rmse_to_model"][1].as_f64().is_some());
    assert!(stdout.contains("end-stop hits 0"), "{stdout}");
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let header = trace.lines().next().unwrap();
    assert!(
        header.ends_with("leg_1,leg_2,leg_3,leg_4,leg_5,leg_6,f_emu_long,f_emu_lat,end_stop_hits"),
        "{header}"
    );
    let cols = std::fs::read_to_string(out.join("trace.columns.csv")).unwrap();
    assert!(cols.contains("f_emu_lat,m/s^2"), "{cols}");
    assert!(std::fs::read_to_string(out.join("legs.svg"))
        .unwrap()
        .contains("<svg"));
    // on the model plant, none of it
    let (s, _) = run_ok(
        &[
            "run",
            "--scenario",
            "multi-event",
            "--duration",
            "1",
            "--mode",
            "rti",
        ],
        &out,
    );
    assert!(s.get("emulator").is_none());
    // leg limits on: the run holds
    let cfg = out.join("legs.toml");
    std::fs::write(&cfg, "[nmpc]\nleg_limits = true\n").unwrap();
    let (s, _) = run_ok(
        &[
            "run",
            "--scenario",
            "multi-event",
            "--duration",
            "3",
            "--mode",
            "rti",
            "--plant",
            "emulator",
            "--config",
            cfg.to_str().unwrap(),
        ],
        &out,
    );
    assert_inside(&s);
    assert_eq!(s["emulator"]["end_stop_hits"].as_u64(), Some(0));
    // legs that strike their end-stops (a stroke of 5 cm) are said on stderr, not only counted
    std::fs::write(&cfg, "[hexapod]\nstroke_m = 0.05\n").unwrap();
    let o = mca()
        .args([
            "run",
            "--scenario",
            "multi-event",
            "--duration",
            "5",
            "--mode",
            "rti",
            "--plant",
            "emulator",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("struck their end-stops") && e.contains("nmpc.leg_limits"),
        "{e}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["emulator"]["end_stop_hits"].as_u64().unwrap() > 0);
    // an emulator its substeps cannot integrate is refused by key
    std::fs::write(&cfg, "[emulator]\nservo_hz = 200.0\nsubsteps = 10\n").unwrap();
    let e = refused(&[
        "run",
        "--scenario",
        "multi-event",
        "--duration",
        "1",
        "--plant",
        "emulator",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert!(e.contains("emulator.substeps"), "{e}");
}

#[test]
fn compare_on_the_emulator_and_a_scale_sweep() {
    let out = tmp("compare-emulator");
    let o = mca()
        .args([
            "compare",
            "--grid",
            "track",
            "--mode",
            "rti",
            "--duration",
            "1",
            "--plant",
            "emulator",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    assert!(csv.lines().next().unwrap().ends_with(",end_stop_hits"));
    assert_eq!(csv.lines().count(), 6);
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(md.contains("RMSE emulator long / lat"), "{md}");
    let o = mca()
        .args([
            "scale-sweep",
            "--scenario",
            "hockenheim",
            "--duration",
            "2",
            "--mode",
            "rti",
            "--scales",
            "0.1,1",
            "--plant",
            "emulator",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("scale.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 2);
    // the reference's RMS scales with the factor
    assert!((rows[1][2] / rows[0][2] - 10.0).abs() < 1e-6, "{csv}");
    assert!(std::fs::read_to_string(out.join("scale.svg"))
        .unwrap()
        .contains("<svg"));
    let e = refused(&[
        "scale-sweep",
        "--scenario",
        "multi-event",
        "--scales",
        "0.5",
    ]);
    assert!(e.contains("track drives and drive logs"), "{e}");
    let e = refused(&[
        "scale-sweep",
        "--scenario",
        "hockenheim",
        "--scales",
        "0.5,x",
    ]);
    assert!(e.contains("`x` is not a number"), "{e}");
}

/// `mca compare --jobs 2` gives `--jobs 1`'s table, but for the step times (measured under the
/// parallel load, and said so).
#[test]
fn compare_in_parallel_equals_compare_in_series() {
    let run = |jobs: &str| {
        let out = tmp(&format!("compare-jobs-{jobs}"));
        let o = mca()
            .args([
                "compare",
                "--grid",
                "quick",
                "--mode",
                "rti",
                "--duration",
                "0.5",
            ])
            .args(["--jobs", jobs, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (
            std::fs::read_to_string(out.join("compare.csv")).unwrap(),
            std::fs::read_to_string(out.join("compare.md")).unwrap(),
        )
    };
    let (one, md1) = run("1");
    let (two, md2) = run("2");
    assert_eq!(one.lines().count(), 26);
    assert_eq!(untimed(&one), untimed(&two));
    assert!(!md1.contains("in parallel"), "{md1}");
    assert!(
        md2.contains("Step times measured with up to 2 runs in parallel"),
        "{md2}"
    );
}

/// `compare.csv` without the columns measured on the clock.
fn untimed(csv: &str) -> Vec<Vec<String>> {
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let timed = [
        "solve_us_p50",
        "solve_us_p99",
        "solve_us_max",
        "deadline_misses",
    ];
    csv.lines()
        .map(|l| {
            l.split(',')
                .zip(&header)
                .filter(|(_, h)| !timed.contains(h))
                .map(|(v, _)| v.to_owned())
                .collect()
        })
        .collect()
}

#[test]
fn merged_shards_equal_the_whole_quick_grid() {
    let base = tmp("shards");
    let grid = [
        "compare",
        "--grid",
        "quick",
        "--mode",
        "sqp",
        "--duration",
        "0.5",
    ];
    let whole = base.join("whole");
    let o = mca().args(grid).arg("--out").arg(&whole).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // three parts, the second with two threads, each written into one folder
    let parts = base.join("parts");
    for (k, jobs) in [("1/3", "1"), ("2/3", "2"), ("3/3", "1")] {
        let o = mca()
            .args(grid)
            .args(["--shard", k, "--jobs", jobs, "--out"])
            .arg(&parts)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).contains("of the grid's 25 runs"));
    }
    assert!(!parts.join("compare.csv").exists());
    let merged = base.join("merged");
    let o = mca()
        .args(["compare", "merge"])
        .arg(&parts)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |d: &std::path::Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    let (a, b) = (read(&whole, "compare.csv"), read(&merged, "compare.csv"));
    assert_eq!(a.lines().count(), 26);
    // iterations, RMSE and every other figure but the step times, to the last digit
    assert_eq!(untimed(&a), untimed(&b));
    // the figures drawn from the same series are the same files
    for f in ["multi-event-long.svg", "multi-event-lat.svg"] {
        assert_eq!(read(&whole, f), read(&merged, f), "{f}");
    }
    let md = read(&merged, "compare.md");
    assert!(md.contains("Merged from 3 parts"), "{md}");
    assert!(md.contains("up to 2 runs in parallel in a part"), "{md}");
    // the pooled table's iteration and RMSE columns are the whole run's
    let cols = |md: &str| -> Vec<String> {
        md.lines()
            .filter(|l| l.starts_with("| cold") || l.starts_with("| shift"))
            .map(|l| l.split('|').take(9).collect::<Vec<_>>().join("|"))
            .collect()
    };
    assert_eq!(cols(&read(&whole, "compare.md")), cols(&md));
}

#[test]
fn merge_refuses_parts_that_do_not_make_one_grid() {
    let base = tmp("merge-refusals");
    let grid = [
        "compare",
        "--grid",
        "quick",
        "--mode",
        "rti",
        "--duration",
        "0.2",
    ];
    let shard = |k: &str, extra: &[&str], dir: &str| {
        let o = mca()
            .args(grid)
            .args(extra)
            .args(["--shard", k, "--out"])
            .arg(base.join(dir))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    shard("1/2", &[], "a");
    shard("2/2", &[], "a");
    shard("2/2", &["--qp", "active-set"], "b");
    let merge = |args: &[PathBuf]| {
        let o = mca()
            .args(["compare", "merge", "--out"])
            .arg(base.join("out"))
            .args(args)
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let (p1, p2) = (
        base.join("a/part-1-of-2.jsonl"),
        base.join("a/part-2-of-2.jsonl"),
    );
    let e = merge(std::slice::from_ref(&p1));
    assert!(e.contains("part 2/2 of the grid missing"), "{e}");
    let e = merge(&[p1.clone(), p1.clone()]);
    assert!(e.contains("are both part 1 of 2"), "{e}");
    let e = merge(&[p1.clone(), base.join("b/part-2-of-2.jsonl")]);
    assert!(
        e.contains("parts of different grids (their qp differs)"),
        "{e}"
    );
    // a mutated field is named with its file and line
    let text = std::fs::read_to_string(&p2).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let bad = base.join("bad.jsonl");
    let mutated = lines[2].replacen("\"steps\":", "\"steps\":-", 1);
    std::fs::write(
        &bad,
        [lines[0], lines[1], &mutated, lines[3]].join("\n") + "\n",
    )
    .unwrap();
    let e = merge(&[p1.clone(), bad.clone()]);
    assert!(
        e.contains("bad.jsonl: line 3: field `result.summary.steps`"),
        "{e}"
    );
    // a part cut short
    std::fs::write(&bad, lines[..3].join("\n")).unwrap();
    let e = merge(&[p1.clone(), bad.clone()]);
    assert!(e.contains("runs missing") && e.contains("cut short"), "{e}");
    // a run moved to another case
    let moved = lines[1].replacen("\"case\":1,", "\"case\":3,", 1);
    assert_ne!(moved, lines[1]);
    std::fs::write(&bad, [lines[0], &moved].join("\n")).unwrap();
    let e = merge(&[p1.clone(), bad.clone()]);
    assert!(
        e.contains("line 2: case 3") && e.contains("the part has"),
        "{e}"
    );
    // not a part at all
    std::fs::write(&bad, "scenario,strategy\n").unwrap();
    let e = merge(&[p1, bad]);
    assert!(e.contains("not a part of `mca compare --shard`"), "{e}");
}

#[test]
fn a_controller_that_is_never_primary_fails_the_run() {
    let d = tmp("never-primary");
    // every solve fails: the supervisor brakes the whole run, inside the limits
    let p = d.join("never.toml");
    std::fs::write(&p, "[nmpc]\nsoft_l1 = 1e300\n").unwrap();
    let (s, _) = run_judged(
        &[
            "run",
            "--duration",
            "3",
            "--config",
            &p.display().to_string(),
        ],
        &d,
    );
    assert_inside(&s);
}

#[test]
fn a_mutated_table_fails_its_check() {
    let d = tmp("table-check");
    let t = d.join("t.mcat");
    let o = mca()
        .args(["table", "build", "--out"])
        .arg(&t)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mca()
        .args(["table", "check", "--samples", "500"])
        .arg(&t)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("passed"));
    // a law's value changed and the file's checksum made to match again
    let mut table = mca_explicit::Table::from_bytes(&std::fs::read(&t).unwrap(), "t").unwrap();
    let b = table
        .blocks
        .iter_mut()
        .find(|b| !b.laws.is_empty())
        .unwrap();
    let n = b.laws.len();
    for v in &mut b.laws[n / 2..] {
        *v += 1e3;
    }
    let bad = d.join("bad.mcat");
    table.save(&bad).unwrap();
    let o = mca()
        .args(["table", "check", "--samples", "2000"])
        .arg(&bad)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "a broken table passed");
    assert!(
        e.contains("failed its check") && e.contains("differs"),
        "{e}"
    );
}

#[test]
fn a_huge_reference_sample_gives_a_finite_rmse_over_its_samples() {
    let d = tmp("huge-sample");
    let p = d.join("huge.csv");
    std::fs::write(&p, "t,f_long,f_lat\n0,0,0\n1,1.7e308,0\n2,0,0\n4,0,0\n").unwrap();
    // a sample the readers refuse by default (drive.max_accel_mps2), allowed here
    let wide = d.join("wide.toml");
    std::fs::write(&wide, "[drive]\nmax_accel_mps2 = 1.7976931348623157e308\n").unwrap();
    let (s, _) = run_ok(
        &[
            "run",
            "--config",
            &wide.display().to_string(),
            "--controller",
            "washout",
            "--scenario",
            &format!("csv:{}", p.display()),
        ],
        &d,
    );
    // it was null: the squares overflowed
    let r = s["rmse_long"].as_f64().expect("a number");
    assert!(r.is_finite() && r > 1e300, "{s}");
    assert_eq!(s["rmse_samples"][0], 400, "{s}");
    assert_inside(&s);
}

#[test]
fn config_show_diff_prints_only_what_a_file_changes() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let out = mca()
        .args(["config", "show", "--diff", "--config"])
        .arg(format!("{root}/config/serve.toml"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("nmpc.leg_limits = true  # default: false"),
        "{text}"
    );
    // every line a change, none of the keys the file keeps at their default
    assert!(text.lines().all(|l| l.contains("# default: ")), "{text}");
    assert!(!text.contains("nmpc.horizon"), "{text}");
    let out = mca().args(["config", "show", "--diff"]).output().unwrap();
    assert!(out.status.success());
    assert!(out.stdout.is_empty());
}

#[test]
fn configuration_errors_speak_plainly_and_suggest_the_nearest_key() {
    let dir = tmp("plain-errors");
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        ("[nmpc]\nhorizn = 30\n", "did you mean `horizon`?"),
        ("[nmpc]\nhorizon = \"x\"\n", "expected a whole number"),
        ("[platform]\nts_s = \"a\"\n", "expected a number"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let f = dir.join(format!("bad{i}.toml"));
        std::fs::write(&f, text).unwrap();
        let out = mca()
            .args(["config", "show", "--config"])
            .arg(&f)
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{text}: {err}");
        assert!(!err.contains("expected one of"), "{err}");
    }
}

#[test]
fn every_output_says_what_made_it_of_what_when_and_where() {
    use sha2::Digest as _;
    let out = tmp("provenance");
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/six-dof.toml");
    let o = mca()
        .args([
            "run",
            "--scenario",
            "bumps",
            "--duration",
            "1",
            "--config",
            cfg,
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("provenance.json")).unwrap())
            .unwrap();
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["provenance"], p);
    assert_eq!(p["version"], env!("CARGO_PKG_VERSION"));
    assert!(p["config_file"].as_str().unwrap().ends_with("six-dof.toml"));
    assert!(p["command"]
        .as_array()
        .unwrap()
        .iter()
        .any(|a| a == "bumps"));
    assert!(p["machine"].as_str().unwrap().contains("cores"));
    // the hash is the configuration's beside the run (its first line a comment)
    let text = std::fs::read_to_string(out.join("config.toml")).unwrap();
    let (first, body) = text.split_once('\n').unwrap();
    assert!(first.starts_with('#'));
    let hash: String = sha2::Sha256::digest(body.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(p["config_sha256"], hash.as_str());
    // the configuration beside the run runs the same run again
    let again = tmp("provenance-again");
    let o = mca()
        .args(["run", "--scenario", "bumps", "--duration", "1", "--config"])
        .arg(out.join("config.toml"))
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success());
    // every column but the step's wall time
    let without_time = |dir: &std::path::Path| {
        let text = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let skip = header.iter().position(|h| *h == "solve_us").unwrap();
        text.lines()
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .filter(|(i, _)| *i != skip)
                    .map(|(_, v)| v)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect::<Vec<_>>()
    };
    let (a, b) = (without_time(&out), without_time(&again));
    assert_eq!(a.len(), 101);
    assert!(a == b, "the configuration beside the run made another run");
}
