//! The control step allocates nothing after the first: a counting global allocator that counts
//! only the allocations of the thread that asked for it (the test harness's own threads allocate
//! at times of their choosing).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::Ordering;
use std::time::Duration;

use mca_cueing::config::CueingConfig;
use mca_cueing::hybrid::HybridController;
use mca_cueing::nmpc::{NmpcController, WarmStart};
use mca_cueing::washout::ClassicalWashout;
use mca_cueing::Controller;
use mca_implicit::QpSolverKind;
use mca_implicit::{Mode, NmpcSettings};
use mca_model::{Input, PlatformModel, State};
use mca_scenarios::{Scenario, ScenarioParams};

struct Counting;

thread_local! {
    // const-initialised, no destructor: reading it never allocates
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    // per thread, so that two tests running at once do not count each other's allocations
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    }
}

/// This thread's allocations so far.
struct Allocations;

impl Allocations {
    fn load(&self, _: Ordering) -> usize {
        COUNT.with(Cell::get)
    }
}

static ALLOCATIONS: Allocations = Allocations;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn multi_event(cfg: &CueingConfig) -> mca_scenarios::Reference {
    Scenario::parse("multi-event", &ScenarioParams::default())
        .unwrap()
        .reference(cfg.model.platform.ts_s)
        .unwrap()
}

fn allocations_per_run(c: &mut dyn Controller, steps: usize) -> usize {
    let cfg = CueingConfig::default();
    let model = PlatformModel::new(&cfg.model);
    let reference = multi_event(&cfg);
    let mut x = State::zeros();
    let mut u = Input::zeros();
    // first step: allowed to allocate (nothing should, but that is not the claim)
    c.step(&x, &reference.samples[..51], &mut u);
    x = model.step(&x, &u);
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for k in 1..steps {
        // the plateau from 1 s on activates constraints
        let k = k + 90;
        c.step(&x, &reference.samples[k..k + 51], &mut u);
        x = model.step(&x, &u);
    }
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn control_steps_allocate_nothing() {
    COUNTING.with(|c| c.set(true));
    // the counter sees allocations (the test is not vacuous)
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let v = std::hint::black_box(vec![1u8; 64]);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > before);
    drop(v);
    let cfg = CueingConfig::default();
    // `Auto` switches between the two per step in rti (docs/decisions.md D46)
    for qp_solver in [
        QpSolverKind::Ipm,
        QpSolverKind::ActiveSet,
        QpSolverKind::Auto,
    ] {
        for mode in [Mode::Rti, Mode::Sqp] {
            for strategy in [WarmStart::Cold, WarmStart::HoldFirst, WarmStart::Shift] {
                let settings = NmpcSettings {
                    mode,
                    qp_solver,
                    ..NmpcSettings::from_config(&cfg.nmpc)
                };
                let mut c = <NmpcController>::new(&cfg, settings, strategy).unwrap();
                let n = allocations_per_run(&mut c, 60);
                assert_eq!(n, 0, "{qp_solver:?} {mode:?} {strategy:?}: {n} allocations");
            }
        }
    }
    let mut w = ClassicalWashout::new(&cfg);
    assert_eq!(allocations_per_run(&mut w, 200), 0);
}

/// A hybrid step (table lookup, the strategy's guess, the solve) allocates nothing, with every
/// strategy and both QP solvers; nor does a lookup in the table alone, inside or outside it.
#[test]
fn hybrid_steps_and_table_lookups_allocate_nothing() {
    COUNTING.with(|c| c.set(true));
    let cfg = CueingConfig::default();
    let table = mca_explicit::build(
        &mca_explicit::LinearMpc::paper(&cfg.model, &cfg.explicit),
        &mut |_| {},
    );
    for qp_solver in [QpSolverKind::Ipm, QpSolverKind::ActiveSet] {
        for strategy in WarmStart::ALL {
            let settings = NmpcSettings {
                qp_solver,
                ..NmpcSettings::from_config(&cfg.nmpc)
            };
            let mut c = <HybridController>::new(&cfg, settings, strategy, table.clone()).unwrap();
            let n = allocations_per_run(&mut c, 60);
            assert_eq!(n, 0, "hybrid {qp_solver:?} {strategy:?}: {n} allocations");
        }
    }
    let mut q = vec![0.0; table.n_p];
    let mut u = vec![0.0; table.n_u];
    let mut inside = 0;
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for k in 0..500 {
        for (i, v) in q.iter_mut().enumerate() {
            *v = 0.02 * ((k * 7 + i * 13) as f64 * 0.37).sin() * if k % 5 == 0 { 1e4 } else { 1.0 };
        }
        if matches!(table.evaluate(&q, &mut u), mca_explicit::Lookup::Inside(_)) {
            inside += 1;
        }
    }
    assert_eq!(ALLOCATIONS.load(Ordering::SeqCst) - before, 0);
    // both outcomes were exercised
    assert!(inside > 0 && inside < 500, "{inside} of 500 inside");
}

/// The supervised step (guard, controller, rule, fallback chain, braking law, transitions)
/// allocates nothing either, through faults: a NaN reference, a forced deadline, a stale input;
/// and the safe table's rung, for a controller that never solves.
#[test]
fn supervised_steps_allocate_nothing() {
    use mca_cueing::supervisor::{Request, Supervisor};
    COUNTING.with(|c| c.set(true));
    let cfg = CueingConfig::default();
    let model = PlatformModel::new(&cfg.model);
    let reference = multi_event(&cfg);
    let settings = NmpcSettings::from_config(&cfg.nmpc);
    let mut controllers: Vec<Box<dyn Controller>> = vec![
        Box::new(<NmpcController>::new(&cfg, settings, WarmStart::Shift).unwrap()),
        Box::new(ClassicalWashout::new(&cfg)),
        Box::new(mca_cueing::testing::NeverSolves),
    ];
    // with the safe table installed for the controller that never solves: its rung drives
    let sets = mca_cueing::supervisor::SafetyRule::new(&cfg)
        .unwrap()
        .viable_polytopes()
        .unwrap();
    let safe = mca_explicit::safe::for_model(&cfg.model, &sets, cfg.guard.max_mps2);
    for (i, c) in controllers.iter_mut().enumerate() {
        let mut sup = Supervisor::new(&cfg, cfg.horizon()).unwrap();
        if i == 2 {
            sup.set_safe_table(safe.clone()).unwrap();
        }
        let mut x = State::zeros();
        let mut u = Input::zeros();
        let mut window = vec![mca_model::Output::zeros(); 51];
        let mut before = 0;
        let mut saved = None;
        let mut safe_steps = 0;
        for k in 0..400 {
            if k == 1 {
                before = ALLOCATIONS.load(Ordering::SeqCst);
            }
            let j = k + 90;
            window.copy_from_slice(&reference.samples[j..j + 51]);
            if k % 37 == 5 {
                window[0] = mca_model::planar(f64::NAN, 1e30);
            }
            if k == 120 {
                saved = mca_cueing::set_time_budget(c.as_mut(), Some(Duration::ZERO));
            } else if k == 140 {
                mca_cueing::set_time_budget(c.as_mut(), saved);
            }
            let fresh = !(200..230).contains(&k);
            let (_, rep) = sup.step(c.as_mut(), &x, &window, fresh, Request::None, &mut u);
            safe_steps += usize::from(rep.rung == mca_cueing::supervisor::Rung::SafeTable);
            x = model.step(&x, &u);
        }
        let n = ALLOCATIONS.load(Ordering::SeqCst) - before;
        assert_eq!(n, 0, "{}: {n} allocations", c.name());
        assert_eq!(
            safe_steps > 100,
            i == 2,
            "{}: {safe_steps} safe-table steps",
            c.name()
        );
    }
}

/// A 6-DoF step allocates nothing either: the NMPC (both modes, the QP choices, the legs held,
/// rti's QPs started from the duals on their bounds as in `config/six-dof.toml`) and the hybrid
/// (its four-block table), on multi-event's heave and yaw events, and the supervised step
/// around them (its leg rollout included).
#[test]
fn six_dof_steps_allocate_nothing() {
    use mca_cueing::nmpc::NmpcController6;
    use mca_cueing::supervisor::{Request, Supervisor};
    COUNTING.with(|c| c.set(true));
    let mut cfg = CueingConfig::default();
    cfg.model.platform.dof = 6;
    cfg.nmpc.leg_limits = true;
    cfg.nmpc.rti_qp_duals_on_bounds = true;
    let model = PlatformModel::new(&cfg.model);
    let reference = Scenario::parse("multi-event-6dof", &ScenarioParams::default())
        .unwrap()
        .reference(cfg.model.platform.ts_s)
        .unwrap();
    let table = mca_explicit::build(
        &mca_explicit::LinearMpc::of(&cfg.model, &cfg.explicit),
        &mut |_| {},
    );
    let mut controllers: Vec<Box<dyn Controller>> = Vec::new();
    for qp_solver in [QpSolverKind::Ipm, QpSolverKind::Auto] {
        for mode in [Mode::Rti, Mode::Sqp] {
            let settings = NmpcSettings {
                mode,
                qp_solver,
                ..NmpcSettings::from_config(&cfg.nmpc)
            };
            controllers.push(Box::new(
                NmpcController6::new(&cfg, settings, WarmStart::Shift).unwrap(),
            ));
        }
    }
    let settings = NmpcSettings::from_config(&cfg.nmpc);
    controllers.push(Box::new(
        mca_cueing::hybrid::HybridController6::new(&cfg, settings, WarmStart::HybridAll, table)
            .unwrap(),
    ));
    for c in &mut controllers {
        let mut sup = Supervisor::new(&cfg, cfg.horizon()).unwrap();
        let mut x = State::zeros();
        let mut u = Input::zeros();
        let mut window = vec![mca_model::Output::zeros(); 51];
        let mut before = 0;
        // from 1.8 s: the heave sine, the yaw pulse
        for k in 0..300 {
            if k == 1 {
                before = ALLOCATIONS.load(Ordering::SeqCst);
            }
            let j = k + 180;
            window.copy_from_slice(&reference.samples[j..j + 51]);
            sup.step(c.as_mut(), &x, &window, true, Request::None, &mut u);
            x = model.step(&x, &u);
        }
        let n = ALLOCATIONS.load(Ordering::SeqCst) - before;
        assert_eq!(n, 0, "{}: {n} allocations", c.name());
        // the platform heaved and yawed
        assert!(x[mca_model::ix::PSI].abs() > 0.01, "{}", c.name());
    }
}
