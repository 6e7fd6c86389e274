//! Defence in depth: a panic inside `mca serve`'s loop (here the controller's, the one piece the
//! loop does not write) parks the platform, writes the summary and returns an error, instead of
//! leaving the process hung with the motion computer's watchdog to catch it.

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mca_cueing::config::CueingConfig;
use mca_cueing::supervisor::Rung;
use mca_cueing::{Controller, StepReport, StepStatus};
use mca_hexapod::{EmulatorConfig, Hexapod, HexapodConfig};
use mca_model::{Input, Output, State};
use mca_rt::config::{InputConfig, MotionComputerConfig, OutputConfig, ServeConfig};
use mca_rt::machine::{run_machine, Host, MachineSetup, Protocol};
use mca_rt::motion::MotionComputer;
use mca_rt::packet::{generic_input, VehicleSample};
use mca_rt::serve::{serve, Controls, ServeError, ServeSetup};

/// Tracks nothing and panics at its `after`-th step.
struct Panicking {
    steps: usize,
    after: usize,
}

impl Controller for Panicking {
    fn name(&self) -> &'static str {
        "panicking"
    }
    fn step(&mut self, _x: &State, _r: &[Output], u: &mut Input) -> StepReport {
        self.steps += 1;
        assert!(self.steps < self.after, "a defect in the controller");
        *u = Input::zeros();
        StepReport::simple(StepStatus::Ok, false)
    }
    fn reset(&mut self) {}
    fn fallback(&mut self, _rung: Rung, _x: &State, _u: &mut Input) -> bool {
        false
    }
}

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn a_panic_in_the_loop_parks_the_platform_and_writes_the_summary() {
    let dir = std::env::temp_dir().join(format!("mca-rt-panic-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (input, feedback, platform) = (free_port(), free_port(), free_port());
    let hex = Hexapod::new(&HexapodConfig::default()).unwrap();
    let machine = MotionComputer::new(
        &hex,
        &EmulatorConfig::default(),
        &MotionComputerConfig::default(),
    )
    .unwrap();
    let machine_stop = Arc::new(AtomicBool::new(false));
    let machine_dir = dir.join("emulator");
    let m = {
        let stop = Arc::clone(&machine_stop);
        let dir = machine_dir.clone();
        std::thread::spawn(move || {
            let setup = MachineSetup {
                listen: format!("127.0.0.1:{platform}").parse().unwrap(),
                protocol: Protocol::Moog,
                host: Host::Addr(format!("127.0.0.1:{feedback}").parse().unwrap()),
                out: &dir,
                duration: Some(Duration::from_secs(60)),
                verbose: false,
            };
            run_machine(machine, &setup, &stop).unwrap()
        })
    };
    // the vehicle: zeros at 100 Hz until the test ends
    let sender_stop = Arc::new(AtomicBool::new(false));
    let s = {
        let stop = Arc::clone(&sender_stop);
        std::thread::spawn(move || {
            let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
            let t0 = Instant::now();
            let mut j = 0u32;
            while !stop.load(Ordering::Relaxed) && t0.elapsed() < Duration::from_secs(60) {
                let b = generic_input::encode(&VehicleSample {
                    seq: Some(j),
                    time_s: Some(f64::from(j) * 0.01),
                    f: [0.0, 0.0],
                    speed: None,
                    vert: None,
                    rates: None,
                });
                let _ = sock.send_to(&b, ("127.0.0.1", input));
                j += 1;
                std::thread::sleep(Duration::from_millis(10));
            }
        })
    };
    let cueing = CueingConfig::default();
    let serve_cfg = ServeConfig {
        duration_s: 60.0,
        ..ServeConfig::default()
    };
    let input_cfg = InputConfig {
        listen: format!("127.0.0.1:{input}"),
        ..InputConfig::default()
    };
    let output_cfg = OutputConfig {
        to: format!("127.0.0.1:{platform}"),
        bind: format!("127.0.0.1:{feedback}"),
        ..OutputConfig::default()
    };
    let setup = ServeSetup {
        cueing: &cueing,
        serve: &serve_cfg,
        input: &input_cfg,
        output: &output_cfg,
        hexapod: &hex,
        perception: &mca_scenarios::PerceptionConfig::default(),
        ui: &mca_rt::config::UiConfig::default(),
        out: &dir.join("serve"),
        verbose: false,
    };
    // the supervisor engages after 2 s of input, ramps for 1 s: the 150th step is engaged
    let mut c = Panicking {
        steps: 0,
        after: 150,
    };
    let t0 = Instant::now();
    let r = serve(&setup, &mut c, &Controls::default());
    let took = t0.elapsed();
    sender_stop.store(true, Ordering::Relaxed);
    s.join().unwrap();
    // the machine's state once the park had time to begin
    std::thread::sleep(Duration::from_millis(300));
    machine_stop.store(true, Ordering::Relaxed);
    let ms = m.join().unwrap();
    match r {
        Err(ServeError::Panicked(msg)) => assert!(msg.contains("a defect"), "{msg}"),
        other => panic!("not a panic's error: {other:?}"),
    }
    // it ended (not the 60 s of its duration): the panic came within about 5 s of the start
    assert!(took < Duration::from_secs(30), "{took:?}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("serve/summary.json")).unwrap())
            .unwrap();
    assert!(
        summary["panic"].as_str().unwrap().contains("a defect"),
        "{summary}"
    );
    assert_eq!(summary["link"], "done", "{summary}");
    // the platform was told to park: parking, or already down
    assert!(
        ms.state == "parking" || ms.state == "idle",
        "the machine is {}",
        ms.state
    );
    assert!(!ms.faults.contains("watchdog"), "{}", ms.faults);
}
