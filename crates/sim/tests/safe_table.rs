//! The supervisor's safe table in supervised closed loops: random references, random faults and
//! a controller with no time (every solve fails, so the safe table drives), in 4-DoF and 6-DoF,
//! with and without the legs; and a short soak. Every command sent must be finite, inside the
//! input bounds, and lead from a state inside the limits to a state inside them.

use std::time::Duration;

use mca_config::Config;
use mca_cueing::config::CueingConfig;
use mca_cueing::nmpc::{NmpcController, NmpcController6, WarmStart};
use mca_cueing::supervisor::{Rung, SafeTable, SafetyRule, Supervisor};
use mca_cueing::Controller;
use mca_implicit::{Mode, NmpcSettings};
use mca_model::{PlatformModel, State};
use mca_sim::faults::Faults;
use mca_sim::metrics::SafetyStats;
use mca_sim::soak::{soak, SoakSettings};
use mca_sim::{simulate, Setup};
use proptest::prelude::*;

/// The builder this test binary installs, as the `mca` command does.
fn build(cfg: &CueingConfig, rule: &SafetyRule) -> Option<SafeTable> {
    Some(mca_explicit::safe::for_model(
        &cfg.model,
        &rule.viable_polytopes()?,
        cfg.guard.max_mps2,
    ))
}

fn install() {
    mca_cueing::supervisor::install_safe_table_builder(build);
}

fn settings(cfg: &Config, mode: Mode, budget: Option<Duration>) -> NmpcSettings {
    NmpcSettings {
        mode,
        time_budget: budget,
        ..NmpcSettings::from_config(&cfg.nmpc)
    }
}

/// The safety figures of `c` on `r` with `faults`, and the steps its safe table sent.
fn run(
    cfg: &Config,
    c: &mut (dyn Controller + Send),
    r: &mca_scenarios::Reference,
    faults: &Faults,
) -> (SafetyStats, usize) {
    let model = PlatformModel::new(&cfg.model());
    let sup = Supervisor::new(&cfg.cueing(), cfg.horizon()).unwrap();
    assert!(sup.safe_table().is_some());
    let setup = Setup {
        model: &model,
        reference: r,
        x0: State::zeros(),
        preview: cfg.horizon(),
        faults,
        emulator: None,
    };
    let trace = simulate(
        &mut mca_cueing::SupervisedController::borrowing(c, sup),
        &setup,
        |_, _, _| {},
    );
    let mut s = SafetyStats::of(&cfg.cueing());
    let mut safe = 0;
    for row in &trace.rows {
        s.push(&model, &row.x, &row.u, row.rung, row.admissible);
        safe += usize::from(row.rung == Rung::SafeTable);
    }
    (s, safe)
}

/// Sines of their own amplitude and frequency on every output of `dof`.
fn sines(amp: &[f64], freq: &[f64], dof: mca_model::Dof, ts: f64) -> mca_scenarios::Reference {
    let n = (6.0 / ts) as usize;
    let samples = (0..n)
        .map(|k| {
            let t = k as f64 * ts;
            let mut y = mca_model::Output::zeros();
            for i in 0..dof.ny() {
                y[i] = amp[i] * (std::f64::consts::TAU * freq[i] * t).sin();
            }
            y
        })
        .collect();
    mca_scenarios::Reference { ts, samples }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Random sines on every channel, random faults, the NMPC with its default budget or with
    /// no time, or a controller that never solves (the safe table drives it), 4-DoF or 6-DoF, with or without the legs: every limit
    /// held, every leg in its stroke where the legs are held.
    #[test]
    fn the_safe_table_keeps_every_limit_under_faults(
        amp in proptest::array::uniform4(-1.0..1.0f64),
        freq in proptest::array::uniform4(0.05..2.0f64),
        faults in proptest::collection::vec((0.0..6.0f64, 0u8..5, 0.0..1.0f64), 0..6),
        six in any::<bool>(),
        legs in any::<bool>(),
        which in 0u8..3,
    ) {
        install();
        let mut cfg = Config::default();
        if six {
            cfg.platform.dof = 6;
        }
        cfg.nmpc.leg_limits = legs;
        let scale = [3.0, 3.0, 4.0, 0.6];
        let amp = [0, 1, 2, 3].map(|i| amp[i] * scale[i]);
        let dof = cfg.model().dof();
        let r = sines(&amp, &freq, dof, cfg.platform.ts_s);
        let s = settings(&cfg, Mode::Rti, (which == 1).then_some(Duration::ZERO));
        let mut c: Box<dyn Controller + Send> = if which == 2 {
            Box::new(mca_cueing::testing::NeverSolves)
        } else if six {
            Box::new(NmpcController6::new(&cfg.cueing(), s, WarmStart::Shift).unwrap())
        } else {
            Box::new(<NmpcController>::new(&cfg.cueing(), s, WarmStart::Shift).unwrap())
        };
        let (s, safe) = run(&cfg, c.as_mut(), &r, &Faults::from_draws(&faults));
        prop_assert!(
            s.held(),
            "legs by {:.3e} m, {:?} by {:.3e}: {:?}",
            s.max_leg_violation,
            s.worst().1.name(),
            s.worst().0,
            s
        );
        if which == 2 && faults.is_empty() {
            // a controller that never solves is driven by the safe table (a fault may wash
            // the platform out for the rest of the run)
            prop_assert!(safe > 500, "{:?}", s.rungs);
        }
    }
}

/// Two simulated minutes of random faults on random references, the NMPC with no time: the safe
/// table carries it, inside every limit.
#[test]
fn short_soak_of_a_controller_with_no_time() {
    install();
    let cfg = Config::default();
    let mut c = <NmpcController>::new(
        &cfg.cueing(),
        settings(&cfg, Mode::Rti, Some(Duration::ZERO)),
        WarmStart::Shift,
    )
    .unwrap();
    let r = soak(
        &cfg,
        &mut c,
        &SoakSettings {
            duration_s: 120.0,
            seed: 7,
            fault_every_s: 5.0,
        },
        |_| {},
    )
    .unwrap();
    let (v, con) = r.safety.worst();
    assert!(r.safety.held(), "{} by {v:.3e}", con.name());
    let safe = r.safety.rungs[Rung::SafeTable.index()];
    let brake = r.driving_rungs[Rung::Brake.index()];
    // the safe table sends most of the steps the controller drives
    assert!(
        safe > 5 * brake,
        "safe-table {safe}, braked while driving {brake}"
    );
}
