//! Benchmarks of the hexapod's hot paths: inverse kinematics, the legs and their state gradient
//! (the NMPC's leg rows, once a stage and iteration), forward kinematics from the last pose, and
//! one control step of the emulator (10 substeps).

use criterion::{criterion_group, criterion_main, Criterion};
use mca_hexapod::{Emulator, EmulatorConfig, Hexapod, HexapodConfig};
use mca_model::{ix, State};

fn bench(c: &mut Criterion) {
    let hex = Hexapod::new(&HexapodConfig::default()).unwrap();
    let mut x = State::zeros();
    x[ix::S_LONG] = 0.1;
    x[ix::S_LAT] = -0.05;
    x[ix::THETA_LONG] = 0.08;
    x[ix::THETA_LAT] = -0.06;
    let pose = hex.mca_pose(&x);
    c.bench_function("inverse kinematics", |b| {
        b.iter(|| hex.legs(std::hint::black_box(&pose)))
    });
    c.bench_function("legs with state gradient", |b| {
        b.iter(|| hex.legs_with_gradient(std::hint::black_box(&x)))
    });
    let legs = hex.legs(&pose);
    let mut guess = pose;
    guess.position.x += 1e-3;
    guess.pitch += 1e-3;
    c.bench_function("forward kinematics from a near pose", |b| {
        b.iter(|| hex.forward(std::hint::black_box(&legs), &guess))
    });
    let mut e = Emulator::new(&hex, &EmulatorConfig::default(), 0.01, 0.01, 9.81, &x).unwrap();
    let u = mca_model::planar_input(0.1, 0.0, -0.1, 0.0);
    c.bench_function("emulator step (advance and sample)", |b| {
        b.iter(|| {
            e.advance(std::hint::black_box(&x), &u);
            e.sample()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
