//! The real-time path's own hot spots besides the controller: decoding an input packet,
//! encoding a command, pulling a pose inside the envelope, and the motion computer's 10 ms of
//! servo steps. (The loop's lateness and latency are measured by `scripts/realtime-bench.sh`.)

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use mca_hexapod::{EmulatorConfig, Hexapod, HexapodConfig};
use mca_rt::motion::{Envelope, MotionComputer};
use mca_rt::packet::moog::{self, Word};
use mca_rt::packet::{generic_input, Dofs, VehicleSample};
use mca_rt::MotionComputerConfig;

fn bench(c: &mut Criterion) {
    let b = generic_input::encode(&VehicleSample {
        seq: Some(7),
        time_s: Some(1.0),
        f: [0.5, -0.2],
        speed: Some(20.0),
        vert: None,
        rates: None,
    });
    c.bench_function("decode generic input", |x| {
        x.iter(|| generic_input::decode(black_box(&b)))
    });
    let d = Dofs {
        q: [0.1, -0.05, 0.0, 0.03, -0.02, 0.0],
    };
    c.bench_function("encode moog command", |x| {
        x.iter(|| {
            moog::encode_command(black_box(&moog::Command {
                word: Word::NewPosition,
                dofs: d,
            }))
        })
    });
    let hex = Hexapod::new(&HexapodConfig::default()).unwrap();
    let env = Envelope::new(&hex);
    c.bench_function("envelope check, inside", |x| {
        x.iter(|| env.pull_inside(black_box(&d)))
    });
    let far = Dofs {
        q: [0.45, 0.4, 0.0, 0.2, -0.2, 0.0],
    };
    c.bench_function("envelope pull inside, outside", |x| {
        x.iter(|| env.pull_inside(black_box(&far)))
    });
    let mut m = MotionComputer::new(
        &hex,
        &EmulatorConfig::default(),
        &MotionComputerConfig::default(),
    )
    .unwrap();
    let mut t = 0.0;
    while t < 3.0 {
        m.command(Word::Engage, &Dofs::default());
        t += 0.01;
        m.advance_to(t);
    }
    c.bench_function("motion computer, 10 ms of servo steps", |x| {
        x.iter(|| {
            m.command(Word::NewPosition, &d);
            t += 0.01;
            m.advance_to(t);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
