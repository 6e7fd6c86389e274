//! The real-time chain as processes on loopback: `mca replay` (or a sender of the test's own)
//! -> `mca serve` -> `mca emulator`, each a child process of the test on ephemeral ports of
//! 127.0.0.1. Every loop here is bounded in count and time, every child is killed when a test
//! ends however it ends, and the tests run one at a time (they share the machine's cores with
//! the loops they measure).
//!
//! No assertion is on a duration: the checks are on what the processes did (states, faults,
//! counters, the platform's limits, the tracking error).

#![cfg(unix)]

use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn mca() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mca"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mca-rt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A free UDP port of 127.0.0.1 (bound, then released for the child to bind).
fn port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A child process, killed when dropped.
struct Proc {
    child: Option<Child>,
    name: &'static str,
    log: PathBuf,
}

impl Proc {
    fn spawn(name: &'static str, dir: &Path, cmd: &mut Command) -> Self {
        let log = dir.join(format!("{name}.log"));
        let f = std::fs::File::create(&log).unwrap();
        let child = cmd
            .stdin(Stdio::null())
            .stdout(f.try_clone().unwrap())
            .stderr(f)
            .spawn()
            .unwrap();
        Self {
            child: Some(child),
            name,
            log,
        }
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    fn signal(&self, sig: i32) {
        if let Some(c) = &self.child {
            // SAFETY: a signal to our own child's pid.
            unsafe {
                libc::kill(c.id() as i32, sig);
            }
        }
    }

    /// SIGTERM, then the exit status (within `limit`, else killed and a failure).
    fn stop(&mut self, limit: Duration) -> std::process::ExitStatus {
        self.signal(libc::SIGTERM);
        self.wait(limit)
    }

    fn wait(&mut self, limit: Duration) -> std::process::ExitStatus {
        let mut c = self.child.take().unwrap();
        let t0 = Instant::now();
        loop {
            if let Some(s) = c.try_wait().unwrap() {
                return s;
            }
            if t0.elapsed() > limit {
                let _ = c.kill();
                let _ = c.wait();
                panic!(
                    "{} did not end within {limit:?}:\n{}",
                    self.name,
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Waits (at most `limit`) until `file` contains `what`.
fn wait_for(file: &Path, what: &str, limit: Duration, who: &Proc) {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if std::fs::read_to_string(file).is_ok_and(|s| s.contains(what)) {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!(
        "{} never showed {what:?} in {}:\n{}\n{}",
        who.name,
        file.display(),
        std::fs::read_to_string(file).unwrap_or_default(),
        who.log()
    );
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// The chain's ports and folders.
struct Chain {
    dir: PathBuf,
    input: u16,
    feedback: u16,
    platform: u16,
    config: PathBuf,
}

impl Chain {
    fn new(name: &str) -> Self {
        Self::with(name, "")
    }

    /// The chain with `extra` sections in serve's configuration.
    fn with(name: &str, extra: &str) -> Self {
        let dir = tmp(name);
        let (input, feedback, platform) = (port(), port(), port());
        let config = dir.join("serve.toml");
        std::fs::write(
            &config,
            format!(
                "[input]\nlisten = \"127.0.0.1:{input}\"\n\
                 [output]\nto = \"127.0.0.1:{platform}\"\nbind = \"127.0.0.1:{feedback}\"\n\
                 [nmpc]\nleg_limits = true\n{extra}"
            ),
        )
        .unwrap();
        Self {
            dir,
            input,
            feedback,
            platform,
            config,
        }
    }

    fn emulator(&self) -> Proc {
        self.emulator_speaking("moog", false)
    }

    /// The emulator; `strict`: with the default 100 ms watchdog, else 400 ms (a test whose
    /// subject is not the watchdog should not fail because this shared machine descheduled
    /// serve for 100 ms: seen once, with CI's numerical tests running beside the chain).
    fn emulator_speaking(&self, protocol: &str, strict: bool) -> Proc {
        let listen = format!("127.0.0.1:{}", self.platform);
        let config = self.dir.join("emulator.toml");
        let watchdog = if strict { 100 } else { 400 };
        std::fs::write(
            &config,
            format!("[motion_computer]\nwatchdog_ms = {watchdog}.0\n"),
        )
        .unwrap();
        Proc::spawn(
            "emulator",
            &self.dir,
            mca()
                .args(["emulator", "--listen", &listen, "--protocol", protocol])
                .args(["--host", &format!("127.0.0.1:{}", self.feedback)])
                .args(["--duration", "120", "--config"])
                .arg(&config)
                .arg("--out")
                .arg(self.dir.join("emulator")),
        )
    }

    fn serve(&self) -> Proc {
        self.serve_with(&[])
    }

    fn serve_with(&self, extra: &[&str]) -> Proc {
        let p = Proc::spawn(
            "serve",
            &self.dir,
            mca()
                .args(["serve", "--config"])
                .arg(&self.config)
                .args(["--duration", "120", "--out"])
                .arg(self.dir.join("serve"))
                .args(extra),
        );
        // the platform engaged (the supervisor then waits for valid input)
        wait_for(
            &self.dir.join("serve/events.csv"),
            ",link,engaging,engaged,",
            Duration::from_secs(30),
            &p,
        );
        p
    }

    /// The emulator and serve, with the supervisor engaged on a sender of 30 s (and the flag
    /// that stops it).
    fn engaged_on_a_sender(
        &self,
        strict: bool,
        hz: f64,
    ) -> (Proc, Proc, Arc<AtomicBool>, std::thread::JoinHandle<u64>) {
        let emu = self.emulator_speaking("moog", strict);
        let serve = self.serve();
        let stop = Arc::new(AtomicBool::new(false));
        let input = sender(self.input_addr(), 30.0, hz, None, Arc::clone(&stop));
        wait_for(
            &self.dir.join("serve/events.csv"),
            ",supervisor,engaging,engaged,",
            Duration::from_secs(30),
            &serve,
        );
        (emu, serve, stop, input)
    }

    fn input_addr(&self) -> SocketAddr {
        format!("127.0.0.1:{}", self.input).parse().unwrap()
    }
}

/// Sends the generic input packet of a slow sine to `to` at `hz` for `seconds`, silent over
/// `stall` (start, length in s); stops early when `stop` is set.
fn sender(
    to: SocketAddr,
    seconds: f64,
    hz: f64,
    stall: Option<(f64, f64)>,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<u64> {
    sender_with_nan(to, seconds, hz, stall, None, stop)
}

/// [`sender`], with the forces NaN over `nan` (start, length in s).
fn sender_with_nan(
    to: SocketAddr,
    seconds: f64,
    hz: f64,
    stall: Option<(f64, f64)>,
    nan: Option<(f64, f64)>,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        let t0 = Instant::now();
        let mut sent = 0;
        for j in 0..(seconds * hz) as u32 {
            if stop.load(Ordering::Relaxed) {
                break;
            }
            let t = f64::from(j) / hz;
            let due = t0 + Duration::from_secs_f64(t);
            if let Some(d) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
            if stall.is_some_and(|(a, l)| t >= a && t < a + l) {
                continue;
            }
            let f = if nan.is_some_and(|(a, l)| t >= a && t < a + l) {
                [f64::NAN; 2]
            } else {
                [0.8 * (0.5 * t).sin(), 0.6 * (0.3 * t).sin()]
            };
            let mut b = [0u8; 32];
            b[0..4].copy_from_slice(b"MCAI");
            b[4..6].copy_from_slice(&1u16.to_le_bytes());
            b[8..12].copy_from_slice(&j.to_le_bytes());
            b[12..20].copy_from_slice(&t.to_le_bytes());
            b[20..24].copy_from_slice(&(f[0] as f32).to_le_bytes());
            b[24..28].copy_from_slice(&(f[1] as f32).to_le_bytes());
            if s.send_to(&b, to).is_ok() {
                sent += 1;
            }
        }
        sent
    })
}

/// serve's `trace.csv`: its rows, each field by column name.
fn serve_trace(dir: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(dir.join("serve/trace.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    lines
        .map(|l| {
            head.iter()
                .cloned()
                .zip(l.split(',').map(str::to_owned))
                .collect()
        })
        .collect()
}

/// A number of a trace row (0 where empty).
fn num(row: &std::collections::HashMap<String, String>, col: &str) -> f64 {
    row[col].parse().unwrap_or(0.0)
}

fn events(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

/// The common checks on a finished serve: exit 0, no command beyond a limit, every pose sent
/// inside the legs' stroke.
fn check_serve_safe(summary: &serde_json::Value) {
    let v = summary["max_violation"].as_f64().unwrap();
    assert!(v <= 1e-3, "a hard limit broken by {v}");
    let stroke = summary["max_stroke_use"].as_f64().unwrap();
    assert!(stroke < 1.0, "a pose sent at {stroke} of the stroke");
}

#[test]
fn replay_serve_emulator_track_multi_event_as_mca_run_does() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("chain");
    let mut emu = c.emulator();
    let mut serve = c.serve();
    // 4 s of lead-in: the supervisor engages (2 s of valid input) and ramps in (1 s) before
    // the drive's t = 0
    let replay = mca()
        .args([
            "replay",
            "multi-event",
            "--duration",
            "10",
            "--lead-in",
            "4",
            "--to",
        ])
        .arg(format!("127.0.0.1:{}", c.input))
        .output()
        .unwrap();
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    assert!(String::from_utf8_lossy(&replay.stdout).contains("sent 1400 packets (0 failed)"));
    // the input ends: serve washes out on its staleness before it is stopped
    wait_for(
        &c.dir.join("serve/events.csv"),
        "engaged,washing-out,stale input",
        Duration::from_secs(10),
        &serve,
    );
    assert!(
        serve.stop(Duration::from_secs(30)).success(),
        "{}",
        serve.log()
    );
    assert!(emu.stop(Duration::from_secs(10)).success(), "{}", emu.log());

    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    assert!(s["link_fault"].is_null(), "{s}");
    assert_eq!(s["link"], "done", "{s}");
    assert_eq!(s["platform_faults"], "none", "{s}");
    assert_eq!(s["input"]["used"], 1400, "{s}");
    let e = json(&c.dir.join("emulator/summary.json"));
    assert_eq!(e["faults"], "none", "{e}");
    let machine: Vec<String> = events(&c.dir.join("emulator/events.csv"))
        .iter()
        .map(|r| format!("{}->{}", r[1], r[2]))
        .collect();
    assert_eq!(
        machine,
        [
            "idle->engaging",
            "engaging->engaged",
            "engaged->parking",
            "parking->idle"
        ],
        "the emulator left engaged only when parked at the end"
    );

    // every tick of the drive engaged, and the RMSE within 5% of `mca run`'s
    let trace = std::fs::read_to_string(c.dir.join("serve/trace.csv")).unwrap();
    let mut lines = trace.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (ct, cs) = (col("sample_t"), col("supervisor"));
    let (fl, fa, rl, ra) = (
        col("f_long"),
        col("f_lat"),
        col("f_ref_long"),
        col("f_ref_lat"),
    );
    let mut sq = [0.0; 2];
    let mut n = 0;
    let mut seen = std::collections::BTreeSet::new();
    for l in lines {
        let v: Vec<&str> = l.split(',').collect();
        // empty before the first sample
        let Ok(t) = v[ct].parse::<f64>() else {
            continue;
        };
        if !(0.0..9.995).contains(&t) || !seen.insert((t * 100.0).round() as i64) {
            continue; // outside the drive, or a sample held over a tick with none new
        }
        assert_eq!(v[cs], "engaged", "at t = {t}");
        let p = |i: usize| v[i].parse::<f64>().unwrap();
        sq[0] += (p(fl) - p(rl)).powi(2);
        sq[1] += (p(fa) - p(ra)).powi(2);
        n += 1;
    }
    // a tick takes the newest sample: where two packets landed within one tick (the sender and
    // the loop share two loaded cores) the older never drove a tick, and serve counts it
    let superseded = s["input"]["superseded"].as_u64().unwrap();
    assert!(
        n + superseded as usize >= 1000,
        "{n} of the drive's 1000 samples drove a tick, {superseded} superseded: {s}"
    );
    assert!(
        n >= 800,
        "{n} of the drive's 1000 samples drove a tick ({superseded} superseded)"
    );
    // a starved loop tracks a little differently: samples superseded, steps that fell back on
    // their deadline (32 superseded on two cores beside two busy loops: within 5%; 141
    // superseded and 21 fallbacks beside four: 5.2%; 1 superseded and 5 fallbacks in a clean
    // clone's CI run, the best iterates early in the drive: 10.9%). How many steps reach the
    // budget is this machine's speed, not serve's; a fallback's difference stays in the
    // trajectory for a while, so any number of them earns the wider tolerance
    let fallbacks: u64 = s["rungs"].as_array().unwrap()[1..]
        .iter()
        .map(|r| r.as_u64().unwrap())
        .sum();
    let tolerance = if fallbacks > 0 {
        0.15
    } else if superseded > 50 {
        0.10
    } else {
        0.05
    };
    let serve_rmse = sq.map(|s| (s / n as f64).sqrt());

    let run = c.dir.join("run");
    let o = mca()
        .args([
            "run",
            "--scenario",
            "multi-event",
            "--duration",
            "10",
            "--config",
        ])
        .arg(&c.config)
        .arg("--out")
        .arg(&run)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = json(&run.join("summary.json"));
    let run_rmse = [
        r["rmse_long"].as_f64().unwrap(),
        r["rmse_lat"].as_f64().unwrap(),
    ];
    for i in 0..2 {
        let rel = (serve_rmse[i] - run_rmse[i]).abs() / run_rmse[i];
        assert!(
            rel < tolerance,
            "channel {i}: serve {} against run {} ({:.1}%; {superseded} superseded, {fallbacks} \
             fallbacks)",
            serve_rmse[i],
            run_rmse[i],
            100.0 * rel
        );
    }
}

/// All six degrees of freedom through the chain: `mca replay` sends multi-event's heave and yaw
/// events in version 3 of the generic packet, serve in 6-DoF cues them, the emulator executes
/// all six; every limit held, the platform yawed and heaved.
#[test]
fn replay_serve_emulator_in_six_dof_yaws_and_heaves_the_platform() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::with("chain6", "[platform]\ndof = 6\n");
    let mut emu = c.emulator();
    let mut serve = c.serve();
    let replay = mca()
        .args(["replay", "multi-event-6dof", "--lead-in", "4", "--to"])
        .arg(format!("127.0.0.1:{}", c.input))
        .output()
        .unwrap();
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    wait_for(
        &c.dir.join("serve/events.csv"),
        "engaged,washing-out,stale input",
        Duration::from_secs(10),
        &serve,
    );
    assert!(
        serve.stop(Duration::from_secs(30)).success(),
        "{}",
        serve.log()
    );
    assert!(emu.stop(Duration::from_secs(10)).success(), "{}", emu.log());
    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    assert_eq!(s["platform_faults"], "none", "{s}");
    let e = json(&c.dir.join("emulator/summary.json"));
    assert_eq!(e["faults"], "none", "{e}");
    let rows = serve_trace(&c.dir);
    let peak = |col: &str| {
        rows.iter()
            .map(|r| num(r, col).abs())
            .fold(0.0f64, f64::max)
    };
    // the yaw rate reached the platform (pulses of 0.2 and 0.3 rad/s through the canals) and
    // so did the vertical force (1 m/s^2)
    assert!(peak("yaw_rate_ref") > 0.15, "{}", peak("yaw_rate_ref"));
    assert!(peak("psi") > 2f64.to_radians(), "psi {}", peak("psi"));
    assert!(peak("f_ref_vert") > 0.8, "{}", peak("f_ref_vert"));
    assert!(peak("s_vert") > 0.005, "s_vert {}", peak("s_vert"));
    assert!(peak("psi") <= 25f64.to_radians() + 1e-3);
    assert!(peak("s_vert") <= 0.3 + 1e-3);
    // and the motion computer was sent them, and executed them
    let text = std::fs::read_to_string(c.dir.join("emulator/executed.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (cz, cy, ey) = (at("cmd_z"), at("cmd_yaw"), at("yaw"));
    let (mut z, mut yaw, mut executed) = (0.0f64, 0.0f64, 0.0f64);
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|f| f.parse().unwrap_or(0.0)).collect();
        z = z.max(v[cz].abs());
        yaw = yaw.max(v[cy].abs());
        executed = executed.max(v[ey].abs());
    }
    assert!(
        z > 0.005 && yaw > 2f64.to_radians(),
        "sent heave {z} m, yaw {yaw} rad"
    );
    assert!(executed > 2f64.to_radians(), "executed yaw {executed} rad");
}

/// A relay that loses 10% of the packets, duplicates 10% and delays 10% behind the next one.
fn lossy_relay(
    listen: UdpSocket,
    to: SocketAddr,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<[u64; 3]> {
    std::thread::spawn(move || {
        listen
            .set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let out = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut rng: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng % 1000) as f64 / 1000.0
        };
        let mut held: VecDeque<Vec<u8>> = VecDeque::new();
        let mut counts = [0u64; 3]; // lost, duplicated, reordered
        let mut buf = [0u8; 2048];
        let t0 = Instant::now();
        while !stop.load(Ordering::Relaxed) && t0.elapsed() < Duration::from_secs(60) {
            let Ok((n, _)) = listen.recv_from(&mut buf) else {
                continue;
            };
            let p = buf[..n].to_vec();
            let r = next();
            if r < 0.1 {
                counts[0] += 1;
                continue;
            } else if r < 0.2 {
                counts[1] += 1;
                let _ = out.send_to(&p, to);
                let _ = out.send_to(&p, to);
            } else if r < 0.3 {
                counts[2] += 1;
                held.push_back(p);
                continue;
            } else {
                let _ = out.send_to(&p, to);
            }
            while let Some(h) = held.pop_front() {
                let _ = out.send_to(&h, to);
            }
        }
        counts
    })
}

#[test]
fn a_lossy_reordering_duplicating_link_keeps_the_platform_engaged_and_is_counted() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("lossy");
    let mut emu = c.emulator();
    let mut serve = c.serve();
    let relay_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let relay_addr = relay_socket.local_addr().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let relay = lossy_relay(relay_socket, c.input_addr(), Arc::clone(&stop));
    let replay = mca()
        .args([
            "replay",
            "multi-event",
            "--duration",
            "8",
            "--lead-in",
            "4",
            "--to",
        ])
        .arg(relay_addr.to_string())
        .output()
        .unwrap();
    assert!(replay.status.success());
    stop.store(true, Ordering::Relaxed);
    let [lost, duplicated, reordered] = relay.join().unwrap();
    assert!(lost > 50 && duplicated > 50 && reordered > 50);
    assert!(
        serve.stop(Duration::from_secs(30)).success(),
        "{}",
        serve.log()
    );
    assert!(emu.stop(Duration::from_secs(10)).success());

    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    assert!(s["link_fault"].is_null(), "{s}");
    let input = &s["input"];
    let n = |k: &str| input[k].as_u64().unwrap();
    // the relay's losses are gaps, its duplicates are dropped, and a packet held behind the
    // next one arrives old and is dropped (its number was counted in a gap first); a loss or a
    // hold among the first or last packets is no gap (nothing before or after it), hence the
    // slack of a few
    assert_eq!(n("duplicates"), duplicated, "{input}");
    assert!(
        n("old") <= reordered && n("old") + 3 >= reordered,
        "{input}"
    );
    let unusable = lost + reordered;
    assert!(
        n("gaps") <= unusable && n("gaps") + 6 >= unusable,
        "{input}"
    );
    assert_eq!(
        n("used") + n("old") + n("duplicates"),
        n("received"),
        "{input}"
    );
    let e = json(&c.dir.join("emulator/summary.json"));
    assert_eq!(e["faults"], "none", "{e}");
    // the supervisor never lost the input: engaged from its ramp to the drive's end
    for ev in events(&c.dir.join("serve/events.csv")) {
        assert_ne!(ev[4], "stale input", "{ev:?}");
    }
    let e = engagement(&c.dir);
    assert!(e.to_engage_s <= 3.0, "{e:?}");
    assert!(e.engaged_share >= 0.95, "{e:?}");
    assert_eq!((e.washouts, e.parked), (0, 0), "{e:?}");
}

#[test]
fn an_input_stall_washes_out_and_the_returning_input_engages_again() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("stall");
    let mut emu = c.emulator();
    let mut serve = c.serve();
    let stop = Arc::new(AtomicBool::new(false));
    // engaged from about 3 s; silent over 6.0..7.5 s, longer than resume_s; back for 7 s (at
    // rest, 2 s of valid input, the 1 s ramp)
    let sent = sender(c.input_addr(), 14.5, 100.0, Some((6.0, 1.5)), stop)
        .join()
        .unwrap();
    assert_eq!(sent, 1300);
    assert!(
        serve.stop(Duration::from_secs(30)).success(),
        "{}",
        serve.log()
    );
    assert!(emu.stop(Duration::from_secs(10)).success());
    let sup: Vec<String> = events(&c.dir.join("serve/events.csv"))
        .iter()
        .filter(|e| e[1] == "supervisor")
        .map(|e| format!("{}->{} ({})", e[2], e[3], e[4]))
        .collect();
    // the first of `what` at or after `from`
    let at = |what: &str, from: usize| {
        from + sup[from..]
            .iter()
            .position(|s| s == what)
            .unwrap_or_else(|| panic!("{what} after {from}: {sup:?}"))
    };
    let first = at("engaging->engaged (ramp done)", 0);
    let stale = at("engaged->washing-out (stale input)", first);
    let rest = at("washing-out->parked (at rest)", stale);
    let again = at("parked->engaging (input valid again)", rest);
    assert!(
        sup[again + 1..].contains(&"engaging->engaged (ramp done)".to_owned()),
        "{sup:?}"
    );
    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    assert!(s["link_fault"].is_null(), "{s}");
    let e = json(&c.dir.join("emulator/summary.json"));
    assert_eq!(e["faults"], "none", "the platform stayed engaged: {e}");
}

#[test]
fn garbage_to_every_socket_is_counted_and_crashes_nothing() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("garbage");
    let mut emu = c.emulator();
    // and a solver that runs out of time at every step: the fallback chain at work meanwhile
    let mut serve = c.serve_with(&["--time-budget-ms", "0.01"]);
    let stop = Arc::new(AtomicBool::new(false));
    let input = sender(c.input_addr(), 7.0, 100.0, None, Arc::clone(&stop));
    // from another port of this host: an accepted sender for serve's input (so its decoders see
    // the garbage), not the emulator's host, not serve's platform
    let g = UdpSocket::bind("127.0.0.1:0").unwrap();
    let to = |p: u16| -> SocketAddr { format!("127.0.0.1:{p}").parse().unwrap() };
    let mut rng: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = |m: u64| {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng % m
    };
    let mut sent = [0u64; 3];
    for k in 0..1500u64 {
        let kind = k % 3;
        let mut p: Vec<u8> = (0..next(120)).map(|_| next(256) as u8).collect();
        if k % 15 == 0 {
            // the right size and magic, a wrong version
            p = vec![0; 32];
            p[0..4].copy_from_slice(b"MCAI");
            p[4] = 7;
        } else if p.len() == 32 || p.len() == 40 {
            p.push(0);
        }
        let port = [c.input, c.feedback, c.platform][kind as usize];
        if g.send_to(&p, to(port)).is_ok() {
            sent[kind as usize] += 1;
        }
        std::thread::sleep(Duration::from_millis(3));
    }
    assert_eq!(input.join().unwrap(), 700);
    // a solver out of time at every step may never be primary: serve then says so and fails
    let status = serve.stop(Duration::from_secs(30));
    assert!(emu.stop(Duration::from_secs(10)).success(), "{}", emu.log());
    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    if s["rungs"][0] == 0 {
        assert!(!status.success(), "{s}");
        assert!(
            serve.log().contains("never the primary command"),
            "{}",
            serve.log()
        );
    } else {
        assert!(status.success(), "{}", serve.log());
    }
    let i = &s["input"];
    let invalid = ["bad_size", "bad_magic", "bad_version"]
        .map(|k| i[k].as_u64().unwrap())
        .iter()
        .sum::<u64>();
    assert_eq!(invalid, sent[0], "{i}");
    assert!(i["bad_version"].as_u64().unwrap() > 0, "{i}");
    assert_eq!(s["output"]["foreign"].as_u64().unwrap(), sent[1], "{s}");
    assert!(s["link_fault"].is_null(), "{s}");
    let rungs = s["rungs"].as_array().unwrap();
    assert!(
        rungs[1..].iter().any(|r| r.as_u64().unwrap() > 0)
            && s["solver_fallback_status"].as_u64().unwrap() > 0,
        "the solver's deadline was never reached: {s}"
    );
    let e = json(&c.dir.join("emulator/summary.json"));
    assert_eq!(e["foreign"].as_u64().unwrap(), sent[2], "{e}");
    assert_eq!(e["faults"], "none", "{e}");
}

#[test]
fn a_killed_emulator_is_seen_as_silence_and_serve_washes_out_parks_and_reports_it() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("emulator-killed");
    // a sender at 60 Hz beside the loop's 100 Hz: ticks without a new sample are no staleness
    let (mut emu, mut serve, stop, input) = c.engaged_on_a_sender(false, 60.0);
    emu.kill();
    wait_for(
        &c.dir.join("serve/events.csv"),
        ",supervisor,washing-out,parked,",
        Duration::from_secs(30),
        &serve,
    );
    assert!(
        serve.stop(Duration::from_secs(30)).success(),
        "{}",
        serve.log()
    );
    stop.store(true, Ordering::Relaxed);
    input.join().unwrap();
    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    assert_eq!(s["link_fault"], "platform silent", "{s}");
    let ev: Vec<String> = events(&c.dir.join("serve/events.csv"))
        .iter()
        .map(|e| format!("{} {}->{} ({})", e[1], e[2], e[3], e[4]))
        .collect();
    let at = |what: &str| {
        ev.iter()
            .position(|s| s == what)
            .unwrap_or_else(|| panic!("{what}: {ev:?}"))
    };
    assert!(
        at("link engaged->fault (platform silent)")
            < at("supervisor engaged->washing-out (washout request)")
    );
    // after the fault only park was sent
    let sends = std::fs::read_to_string(c.dir.join("serve/sends.csv")).unwrap();
    let fault_t: f64 = events(&c.dir.join("serve/events.csv"))
        .iter()
        .find(|e| e[1] == "link" && e[3] == "fault")
        .map(|e| e[0].parse().unwrap())
        .unwrap();
    for l in sends.lines().skip(1) {
        let v: Vec<&str> = l.split(',').collect();
        if v[0].parse::<f64>().unwrap() > fault_t + 0.02 {
            assert_eq!(v[2], "park", "{l}");
        }
    }
}

#[test]
fn a_killed_serve_trips_the_emulators_watchdog_and_the_platform_parks() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("serve-killed");
    let (mut emu, mut serve, stop, input) = c.engaged_on_a_sender(true, 100.0);
    std::thread::sleep(Duration::from_millis(500));
    serve.kill();
    stop.store(true, Ordering::Relaxed);
    input.join().unwrap();
    // the watchdog, then the descent to settled (park_s = 3 s)
    wait_for(
        &c.dir.join("emulator/events.csv"),
        ",engaged,fault,watchdog",
        Duration::from_secs(10),
        &emu,
    );
    std::thread::sleep(Duration::from_millis(3500));
    assert!(emu.stop(Duration::from_secs(10)).success(), "{}", emu.log());
    let e = json(&c.dir.join("emulator/summary.json"));
    assert_eq!(e["faults"], "watchdog", "{e}");
    assert_eq!(e["state"], "fault", "{e}");
    let exec = std::fs::read_to_string(c.dir.join("emulator/executed.csv")).unwrap();
    let last: Vec<f64> = exec
        .lines()
        .last()
        .unwrap()
        .split(',')
        .skip(3)
        .map(|v| v.parse().unwrap())
        .collect();
    // settled 0.25 m below neutral, level
    assert!((last[8] + 0.25).abs() < 2e-3, "{last:?}");
    for i in [6, 7, 9, 10, 11] {
        assert!(last[i].abs() < 2e-3, "{last:?}");
    }
}

#[test]
fn beamng_packets_in_and_generic_packets_out_drive_the_chain() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("beamng");
    let mut emu = c.emulator_speaking("generic", false);
    let mut serve = c.serve_with(&["--input", "beamng", "--output", "generic"]);
    let replay = mca()
        .args([
            "replay",
            "multi-event",
            "--protocol",
            "beamng",
            "--duration",
            "6",
        ])
        .args(["--lead-in", "4", "--to"])
        .arg(format!("127.0.0.1:{}", c.input))
        .output()
        .unwrap();
    assert!(replay.status.success());
    wait_for(
        &c.dir.join("serve/events.csv"),
        "engaged,washing-out,stale input",
        Duration::from_secs(10),
        &serve,
    );
    assert!(
        serve.stop(Duration::from_secs(30)).success(),
        "{}",
        serve.log()
    );
    assert!(emu.stop(Duration::from_secs(10)).success());
    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    assert!(s["link_fault"].is_null(), "{s}");
    // BeamNG's packets have no counter: every one is used (the lead-in's zeros, which repeat
    // byte for byte, too: a car standing still sends the same)
    let i = &s["input"];
    assert_eq!(i["received"], 1000, "{i}");
    assert_eq!(i["used"], 1000, "{i}");
    // the drive reached the platform: multi-event's steps of 0.5 m/s^2
    let peak = serve_trace(&c.dir)
        .iter()
        .map(|r| num(r, "f_ref_long"))
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(peak > 0.45, "largest longitudinal reference {peak}");
    let e = json(&c.dir.join("emulator/summary.json"));
    assert_eq!(e["faults"], "none", "{e}");
    assert!(e["engaged_s"].as_f64().unwrap() > 8.0, "{e}");
    // every command answered (but the last one or two, in flight when serve stopped)
    let (sent, answered) = (
        s["output"]["sent"].as_u64().unwrap(),
        s["output"]["feedback"].as_u64().unwrap(),
    );
    assert!(answered <= sent && answered + 2 >= sent, "{s}");
}

#[test]
fn non_finite_input_washes_out_and_valid_input_engages_again() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("nan");
    let mut emu = c.emulator();
    let mut serve = c.serve();
    let stop = Arc::new(AtomicBool::new(false));
    // engaged from about 3 s; NaN forces over 6.0..6.5 s (the packets keep coming)
    let sent = sender_with_nan(c.input_addr(), 13.5, 100.0, None, Some((6.0, 0.5)), stop)
        .join()
        .unwrap();
    assert_eq!(sent, 1350);
    assert!(
        serve.stop(Duration::from_secs(30)).success(),
        "{}",
        serve.log()
    );
    assert!(emu.stop(Duration::from_secs(10)).success());
    let sup: Vec<String> = events(&c.dir.join("serve/events.csv"))
        .iter()
        .filter(|e| e[1] == "supervisor")
        .map(|e| format!("{}->{} ({})", e[2], e[3], e[4]))
        .collect();
    let i = sup
        .iter()
        .position(|s| s == "engaged->washing-out (invalid input)")
        .unwrap_or_else(|| panic!("{sup:?}"));
    assert!(
        sup[i..].contains(&"parked->engaging (input valid again)".to_owned()),
        "{sup:?}"
    );
    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    assert!(s["link_fault"].is_null(), "{s}");
    assert_eq!(json(&c.dir.join("emulator/summary.json"))["faults"], "none");
}

#[test]
fn bad_addresses_and_options_are_refused_by_name() {
    let dir = tmp("refusals");
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let cases: Vec<(Vec<&str>, String)> = vec![
        (
            vec!["serve", "--listen", "nowhere"],
            "input.listen = nowhere".into(),
        ),
        (
            vec!["serve", "--to", "127.0.0.1"],
            "output.to = 127.0.0.1".into(),
        ),
        (
            vec!["serve", "--listen", &addr, "--duration", "1"],
            format!("cannot open the input socket on {addr}"),
        ),
        (
            vec!["emulator", "--listen", &addr, "--duration", "1"],
            format!("cannot listen on {addr}"),
        ),
        (vec!["emulator", "--listen", "x:y"], "--listen x:y".into()),
        (vec!["replay", "multi-event", "--to", "x"], "--to x".into()),
        (
            vec!["replay", "multi-event", "--rate", "0"],
            "--rate 0".into(),
        ),
        (
            vec!["replay", "no-such-scenario"],
            "no-such-scenario".into(),
        ),
        // a console anyone on the network could move the platform from
        (
            vec!["serve", "--ui", "0.0.0.0:8080", "--duration", "1"],
            "ui.addr = 0.0.0.0:8080: is not a loopback address".into(),
        ),
        (
            vec!["serve", "--ui", "localhost", "--duration", "1"],
            "ui.addr = localhost".into(),
        ),
        (
            vec!["view", "/nonexistent-run", "--duration", "1"],
            "/nonexistent-run: no trace.csv or executed.csv".into(),
        ),
        (
            vec!["report", "/nonexistent-run"],
            "/nonexistent-run: no summary.json or compare.md".into(),
        ),
    ];
    for (args, want) in cases {
        let o = mca()
            .args(&args)
            .arg("--out")
            .arg(dir.join("o"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        // replay has no --out: clap refuses that first, so it is run without
        let err = if err.contains("unexpected argument '--out'") {
            let o = mca().args(&args).output().unwrap();
            assert!(!o.status.success(), "{args:?}");
            String::from_utf8_lossy(&o.stderr).into_owned()
        } else {
            assert!(!o.status.success(), "{args:?}");
            err.into_owned()
        };
        assert!(err.contains(&want), "{args:?}: {err}");
    }
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[serve]\nspin_ms = 9.0\n").unwrap();
    let o = mca()
        .arg("serve")
        .arg("--config")
        .arg(&bad)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("serve.spin_ms"));
    // a token too short to guess-proof is refused by key, without showing it
    std::fs::write(&bad, "[ui]\naddr = \"192.168.1.2:8080\"\ntoken = \"abc\"\n").unwrap();
    let o = mca()
        .arg("serve")
        .arg("--config")
        .arg(&bad)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("ui.token") && !err.contains("abc"), "{err}");
    drop(taken);
}

/// SIGTERM to serve, then to the emulator: both must end cleanly (exit 0).
fn stop_both(serve: &mut Proc, emu: &mut Proc) {
    assert!(
        serve.stop(Duration::from_secs(30)).success(),
        "{}",
        serve.log()
    );
    assert!(emu.stop(Duration::from_secs(10)).success(), "{}", emu.log());
}

/// What a network does to a stream: loss at random, loss in bursts, a random delay (which also
/// reorders), duplicates.
#[derive(Clone, Copy, Debug)]
struct Network {
    /// Chance that a packet is lost.
    loss: f64,
    /// Chance per packet that a burst of loss begins, and its length.
    burst: (f64, Duration),
    /// Each packet delayed by a uniform draw from 0 to this.
    jitter: Duration,
    /// Chance that a packet is sent twice.
    duplicate: f64,
}

impl Network {
    const CLEAN: Network = Network {
        loss: 0.0,
        burst: (0.0, Duration::ZERO),
        jitter: Duration::ZERO,
        duplicate: 0.0,
    };
}

/// A relay on `listen` that forwards to `to` through `net`; returns (received, lost).
fn network_relay(
    listen: UdpSocket,
    to: SocketAddr,
    net: Network,
    seed: u64,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<(u64, u64)> {
    std::thread::spawn(move || {
        listen
            .set_read_timeout(Some(Duration::from_millis(1)))
            .unwrap();
        let out = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut rng = seed | 1;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut queue: Vec<(Instant, Vec<u8>)> = Vec::new();
        let (mut received, mut lost) = (0u64, 0u64);
        let mut burst_until: Option<Instant> = None;
        let mut buf = [0u8; 2048];
        let t0 = Instant::now();
        while !stop.load(Ordering::Relaxed) && t0.elapsed() < Duration::from_secs(90) {
            if let Ok((n, _)) = listen.recv_from(&mut buf) {
                received += 1;
                let now = Instant::now();
                if burst_until.is_none_or(|b| now >= b) && next() < net.burst.0 {
                    burst_until = Some(now + net.burst.1);
                }
                if burst_until.is_some_and(|b| now < b) || next() < net.loss {
                    lost += 1;
                } else {
                    let due = now + net.jitter.mul_f64(next());
                    queue.push((due, buf[..n].to_vec()));
                    if next() < net.duplicate {
                        queue.push((due, buf[..n].to_vec()));
                    }
                }
            }
            let now = Instant::now();
            queue.retain(|(due, p)| {
                if *due <= now {
                    let _ = out.send_to(p, to);
                    false
                } else {
                    true
                }
            });
        }
        (received, lost)
    })
}

/// What a run through a network made of the supervisor: seconds from the first packet to
/// engaging, the share of the ticks engaged from then to the input's end, and the washouts
/// and resumes.
#[derive(Debug, Default)]
struct Engagement {
    /// Packets the relay received, and lost.
    relayed: (u64, u64),
    to_engage_s: f64,
    engaged_share: f64,
    washouts: usize,
    resumed: usize,
    parked: usize,
}

fn engagement(dir: &Path) -> Engagement {
    let ev = events(&dir.join("serve/events.csv"));
    let t = |r: &Vec<String>| r[0].parse::<f64>().unwrap();
    let first_packet = ev
        .iter()
        .find(|e| e[1] == "input" && e[3] == "sender")
        .map(t)
        .expect("a first sender");
    let engaging = ev
        .iter()
        .find(|e| e[1] == "supervisor" && e[3] == "engaging")
        .map(t)
        .unwrap_or(f64::INFINITY);
    // what happened before the shutdown's own washout
    let stopping = ev
        .iter()
        .find(|e| e[1] == "serve" && e[3] == "stopping")
        .map(t)
        .unwrap_or(f64::INFINITY);
    let sup = |to: &str, cause: &str| {
        ev.iter()
            .filter(|e| {
                e[1] == "supervisor"
                    && (to.is_empty() || e[3] == to)
                    && (cause.is_empty() || e[4] == cause)
                    && t(e) < stopping
            })
            .count()
    };
    let rows = serve_trace(dir);
    let last_new = rows.iter().rposition(|r| r["new"] == "1").unwrap_or(0);
    let first_engaged = rows.iter().position(|r| r["supervisor"] == "engaged");
    let engaged_share = match first_engaged {
        Some(a) if a < last_new => {
            rows[a..=last_new]
                .iter()
                .filter(|r| r["supervisor"] == "engaged")
                .count() as f64
                / (last_new + 1 - a) as f64
        }
        _ => 0.0,
    };
    Engagement {
        relayed: (0, 0),
        to_engage_s: engaging - first_packet,
        engaged_share,
        washouts: sup("washing-out", ""),
        resumed: sup("", "input resumed"),
        parked: sup("parked", "at rest"),
    }
}

/// The chain with a sender of `seconds` behind `net`; what became of the engagement.
fn through(name: &str, net: Network, seed: u64, seconds: f64) -> (Chain, Engagement) {
    let c = Chain::new(name);
    let mut emu = c.emulator();
    let mut serve = c.serve();
    let relay_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let relay_addr = relay_socket.local_addr().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let relay = network_relay(relay_socket, c.input_addr(), net, seed, Arc::clone(&stop));
    let sent = sender(
        relay_addr,
        seconds,
        100.0,
        None,
        Arc::new(AtomicBool::new(false)),
    )
    .join()
    .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    let (received, lost) = relay.join().unwrap();
    assert_eq!(received, sent);
    stop_both(&mut serve, &mut emu);
    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    assert!(s["link_fault"].is_null(), "{s}");
    let e = Engagement {
        relayed: (received, lost),
        ..engagement(&c.dir)
    };
    eprintln!("{name}: {net:?}: {e:?}");
    (c, e)
}

#[test]
fn a_lossy_jittery_link_engages_in_time_and_stays_engaged() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // a Wi-Fi or busy link: 20% lost, up to 30 ms late (so reordered), 5% twice
    let net = Network {
        loss: 0.2,
        jitter: Duration::from_millis(30),
        duplicate: 0.05,
        ..Network::CLEAN
    };
    let (_, e) = through("wifi", net, 3, 14.0);
    // reengage_s = 2 s of live input, with a second's slack for this shared machine
    assert!(e.to_engage_s <= 3.0, "{e:?}");
    assert!(e.engaged_share >= 0.85, "{e:?}");
    assert_eq!(e.parked, 0, "{e:?}");
}

#[test]
fn burst_loss_rides_through_without_parking() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // 1% chance per packet of a 150 ms burst (about 6% lost, in bursts the stale rule sees)
    let net = Network {
        burst: (0.01, Duration::from_millis(150)),
        ..Network::CLEAN
    };
    let (_, e) = through("bursts", net, 5, 16.0);
    assert!(e.to_engage_s <= 3.0, "{e:?}");
    assert!(e.washouts >= 1, "no burst washed out: {e:?}");
    assert_eq!(e.resumed, e.washouts, "every drop-out resumed: {e:?}");
    assert_eq!(e.parked, 0, "{e:?}");
    assert!(e.engaged_share >= 0.85, "{e:?}");
}

/// The figures of `docs/realtime.md`: time to engage and engaged share through loss with 30 ms
/// of jitter, and burst loss (`cargo test --release -p mca-cli --test realtime -- --ignored
/// network_figures --nocapture`).
#[test]
#[ignore]
fn network_figures() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    println!("| network | lost | to engage, s | engaged share | washouts | resumed | parked |");
    println!("|---|---|---|---|---|---|---|");
    let mut cases: Vec<(String, Network)> = [0.05, 0.1, 0.2, 0.5]
        .iter()
        .map(|&loss| {
            (
                format!("{:.0}% loss, 30 ms jitter", 100.0 * loss),
                Network {
                    loss,
                    jitter: Duration::from_millis(30),
                    ..Network::CLEAN
                },
            )
        })
        .collect();
    cases.push((
        "1% chance of a 150 ms burst".into(),
        Network {
            burst: (0.01, Duration::from_millis(150)),
            ..Network::CLEAN
        },
    ));
    for (i, (label, net)) in cases.into_iter().enumerate() {
        let (_, e) = through(&format!("figures-{i}"), net, 17 + i as u64, 30.0);
        println!(
            "| {label} | {} of {} | {:.2} | {:.3} | {} | {} | {} |",
            e.relayed.1,
            e.relayed.0,
            e.to_engage_s,
            e.engaged_share,
            e.washouts,
            e.resumed,
            e.parked
        );
    }
}

/// Sends the generic input packet of constant forces `f` from `from` to `to` at `hz` for
/// `seconds`, numbered from `seq0`, with the forces NaN where `nan`.
fn spoofer(
    from: &str,
    to: SocketAddr,
    f: [f32; 2],
    seq0: u32,
    seconds: f64,
    hz: f64,
) -> std::thread::JoinHandle<u64> {
    let s = UdpSocket::bind(from).unwrap();
    std::thread::spawn(move || {
        let t0 = Instant::now();
        let mut sent = 0;
        for j in 0..(seconds * hz) as u32 {
            let due = t0 + Duration::from_secs_f64(f64::from(j) / hz);
            if let Some(d) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
            let mut b = [0u8; 32];
            b[0..4].copy_from_slice(b"MCAI");
            b[4..6].copy_from_slice(&1u16.to_le_bytes());
            b[8..12].copy_from_slice(&seq0.wrapping_add(j).to_le_bytes());
            b[20..24].copy_from_slice(&f[0].to_le_bytes());
            b[24..28].copy_from_slice(&f[1].to_le_bytes());
            if s.send_to(&b, to).is_ok() {
                sent += 1;
            }
        }
        sent
    })
}

/// The largest |roll| and |pitch| the model commanded over the trace, deg.
fn largest_tilt_deg(dir: &Path) -> f64 {
    serve_trace(dir)
        .iter()
        .map(|r| {
            num(r, "theta_long")
                .abs()
                .max(num(r, "theta_lat").abs())
                .to_degrees()
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_second_sender_cannot_drive_the_platform() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("spoof");
    let mut emu = c.emulator();
    let mut serve = c.serve();
    let to = c.input_addr();
    // the real sender: zeros at 100 Hz; engaged from about 3 s
    let real = spoofer("127.0.0.1:0", to, [0.0, 0.0], 0, 9.0, 100.0);
    std::thread::sleep(Duration::from_secs(4));
    // another host (another loopback address, not in input.from) far ahead, then NaN; and
    // another port of the real sender's own address numbered just ahead
    let stranger = spoofer("127.0.0.2:0", to, [0.0, 6.0], 1 << 20, 2.0, 100.0);
    let same_host = spoofer("127.0.0.1:0", to, [6.0, 0.0], 401, 2.0, 100.0);
    let nan = spoofer("127.0.0.2:0", to, [f32::NAN, f32::NAN], 900, 1.0, 100.0);
    for h in [stranger, same_host, nan, real] {
        assert!(h.join().unwrap() > 0);
    }
    stop_both(&mut serve, &mut emu);
    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    let input = &s["input"];
    assert!(input["refused_sender"].as_u64().unwrap() >= 250, "{input}");
    assert!(input["other_sender"].as_u64().unwrap() >= 150, "{input}");
    assert_eq!(input["sender_changes"], 1, "{input}");
    // the platform never moved: zeros in, no washout from the NaN
    let tilt = largest_tilt_deg(&c.dir);
    let taken = serve_trace(&c.dir)
        .iter()
        .filter(|r| num(r, "f_ref_long") != 0.0 || num(r, "f_ref_lat") != 0.0)
        .count();
    eprintln!(
        "spoofing: {input}; ticks with a non-zero reference {taken}; largest tilt {tilt} deg"
    );
    assert_eq!(taken, 0, "ticks the attackers took");
    assert!(tilt < 0.01, "tilted {tilt} deg");
    let ev = events(&c.dir.join("serve/events.csv"));
    assert!(!ev.iter().any(|e| e[4] == "invalid input"), "{ev:?}");
    assert!(
        ev.iter()
            .any(|e| e[1] == "input" && e[4].starts_with("sender not in input.from (127.0.0.2:")),
        "{ev:?}"
    );
    assert!(
        ev.iter()
            .any(|e| e[1] == "input" && e[4].starts_with("another sender is live")),
        "{ev:?}"
    );
}

#[test]
fn a_keyed_stream_drives_the_platform_and_nothing_else_does() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("keyed");
    let key = c.dir.join("input.key");
    std::fs::write(
        &key,
        "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff\n",
    )
    .unwrap();
    let wrong = c.dir.join("wrong.key");
    std::fs::write(
        &wrong,
        "ffeeddccbbaa99887766554433221100ffeeddccbbaa99887766554433221100\n",
    )
    .unwrap();
    let text = std::fs::read_to_string(&c.config).unwrap();
    std::fs::write(
        &c.config,
        text.replace(
            "[input]\n",
            &format!("[input]\nkey_file = \"{}\"\n", key.display()),
        ),
    )
    .unwrap();
    let mut emu = c.emulator();
    let mut serve = c.serve();
    let to = c.input_addr().to_string();
    let replay = |name: &'static str, k: &Path| {
        Proc::spawn(
            name,
            &c.dir,
            mca()
                .args(["replay", "multi-event", "--duration", "6", "--lead-in", "3"])
                .args(["--to", &to, "--key-file"])
                .arg(k),
        )
    };
    let mut good = replay("replay", &key);
    let mut bad = replay("replay-wrong-key", &wrong);
    let plain = spoofer("127.0.0.1:0", c.input_addr(), [3.0, 3.0], 0, 3.0, 100.0);
    assert!(plain.join().unwrap() > 0);
    assert!(
        good.wait(Duration::from_secs(30)).success(),
        "{}",
        good.log()
    );
    assert!(bad.wait(Duration::from_secs(30)).success(), "{}", bad.log());
    stop_both(&mut serve, &mut emu);
    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    let input = &s["input"];
    // the keyed replay's 900 packets used; the wrong key's and the plain sender's refused
    assert_eq!(input["used"], 900, "{input}");
    assert!(
        input["unauthenticated"].as_u64().unwrap() >= 900 + 250,
        "{input}"
    );
    assert!(s["engaged_ticks"].as_u64().unwrap() > 200, "{s}");
    let rmse = s["rmse"][0].as_f64().unwrap();
    assert!(rmse.is_finite() && rmse < 1.0, "{s}");
}

#[test]
fn the_emulator_obeys_its_host_only_and_reports_strangers_without_a_fault() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("stranger");
    let (mut emu, mut serve, stop, input) = c.engaged_on_a_sender(false, 100.0);
    // another process on the host's address: valid commands (a surge of 0.2 m) and garbage
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    let platform: SocketAddr = format!("127.0.0.1:{}", c.platform).parse().unwrap();
    let mut cmd = [0u8; 32];
    cmd[0..4].copy_from_slice(&3u32.to_be_bytes()); // new position
    cmd[4..8].copy_from_slice(&0.2f32.to_be_bytes());
    for k in 0..200 {
        let _ = s.send_to(if k % 2 == 0 { &cmd[..] } else { &[0xff][..] }, platform);
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(500));
    stop.store(true, Ordering::Relaxed);
    input.join().unwrap();
    stop_both(&mut serve, &mut emu);
    let e = json(&c.dir.join("emulator/summary.json"));
    assert_eq!(
        e["faults"], "none",
        "a stranger's garbage latched a fault: {e}"
    );
    assert_eq!(e["foreign"], 200, "{e}");
    assert_eq!(e["host"], format!("127.0.0.1:{}", c.feedback), "{e}");
    assert_eq!(e["max_leg_excess_m"], 0.0, "{e}");
    // every command it obeyed was serve's
    let s = json(&c.dir.join("serve/summary.json"));
    assert!(
        e["commands"].as_u64().unwrap() <= s["output"]["sent"].as_u64().unwrap(),
        "{e} {s}"
    );
    let exec = std::fs::read_to_string(c.dir.join("emulator/executed.csv")).unwrap();
    let mut last_t = f64::NEG_INFINITY;
    for l in exec.lines().skip(1) {
        let t: f64 = l.split(',').next().unwrap().parse().unwrap();
        assert!(t > last_t, "time {t} after {last_t}");
        last_t = t;
    }
    let ev = events(&c.dir.join("emulator/events.csv"));
    assert!(
        ev.iter()
            .any(|e| e[4].starts_with("refused a packet from 127.0.0.1:")),
        "{ev:?}"
    );
}

#[test]
fn a_silent_platform_is_reported_and_a_cleared_link_fault_resets_on_request() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("reset");
    // serve before the emulator: it says the platform does not answer
    let mut serve = Proc::spawn(
        "serve",
        &c.dir,
        mca()
            .args(["serve", "--config"])
            .arg(&c.config)
            .args(["--duration", "120", "--out"])
            .arg(c.dir.join("serve")),
    );
    wait_for(
        &c.dir.join("serve/events.csv"),
        ",platform,-,silent,no answer from output.to",
        Duration::from_secs(20),
        &serve,
    );
    let mut emu = c.emulator();
    wait_for(
        &c.dir.join("serve/events.csv"),
        ",link,engaging,engaged,",
        Duration::from_secs(30),
        &serve,
    );
    let stop = Arc::new(AtomicBool::new(false));
    let input = sender(c.input_addr(), 40.0, 100.0, None, Arc::clone(&stop));
    wait_for(
        &c.dir.join("serve/events.csv"),
        ",supervisor,engaging,engaged,",
        Duration::from_secs(30),
        &serve,
    );
    // the motion computer restarts: the link faults and stays faulted
    emu.kill();
    wait_for(
        &c.dir.join("serve/events.csv"),
        ",link,engaged,fault,platform silent",
        Duration::from_secs(10),
        &serve,
    );
    wait_for(
        &c.dir.join("serve/events.csv"),
        ",supervisor,washing-out,parked,",
        Duration::from_secs(30),
        &serve,
    );
    let mut emu = c.emulator();
    std::thread::sleep(Duration::from_secs(1));
    let events_now = std::fs::read_to_string(c.dir.join("serve/events.csv")).unwrap();
    assert_eq!(
        events_now.matches(",link,engaging,engaged,").count(),
        1,
        "{events_now}"
    );
    // the operator's reset: connecting, engaging, engaged, and the supervisor again on input
    serve.signal(libc::SIGUSR1);
    wait_for(
        &c.dir.join("serve/events.csv"),
        ",link,fault,connecting,operator reset",
        Duration::from_secs(10),
        &serve,
    );
    let t0 = Instant::now();
    loop {
        let ev = std::fs::read_to_string(c.dir.join("serve/events.csv")).unwrap();
        if ev.matches(",supervisor,engaging,engaged,").count() == 2 {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "{ev}\n{}",
            serve.log()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    stop.store(true, Ordering::Relaxed);
    input.join().unwrap();
    stop_both(&mut serve, &mut emu);
    let s = json(&c.dir.join("serve/summary.json"));
    check_serve_safe(&s);
    assert_eq!(s["link_faults"], 1, "{s}");
    assert_eq!(s["link_resets"], 1, "{s}");
    assert_eq!(s["link"], "done", "{s}");
}

#[test]
fn a_second_sigterm_ends_serve_at_once() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Chain::new("sigterm");
    let (mut emu, mut serve, stop, input) = c.engaged_on_a_sender(false, 100.0);
    // the first begins the washout and the park (seconds); the second ends the process
    serve.signal(libc::SIGTERM);
    std::thread::sleep(Duration::from_millis(20));
    serve.signal(libc::SIGTERM);
    let status = serve.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(1), "{}", serve.log());
    stop.store(true, Ordering::Relaxed);
    input.join().unwrap();
    // the motion computer's watchdog parks the platform, as for a killed serve
    wait_for(
        &c.dir.join("emulator/events.csv"),
        ",engaged,fault,watchdog",
        Duration::from_secs(10),
        &emu,
    );
    assert!(emu.stop(Duration::from_secs(10)).success());
}
