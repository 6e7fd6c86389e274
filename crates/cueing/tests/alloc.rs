//! The control step allocates nothing after the first: a counting global allocator that counts
//! only the allocations of the thread that asked for it (the test harness's own threads allocate
//! at times of their choosing).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use mca_cueing::nmpc::{NmpcController, WarmStart};
use mca_cueing::washout::ClassicalWashout;
use mca_cueing::Controller;
use mca_implicit::{Mode, NmpcSettings};
use mca_model::{Config, Input, PlatformModel, QpSolverKind, State};
use mca_scenarios::{Scenario, ScenarioParams};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // const-initialised, no destructor: reading it never allocates
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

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

fn allocations_per_run(c: &mut dyn Controller, steps: usize) -> usize {
    let cfg = Config::default();
    let model = PlatformModel::new(&cfg);
    let reference = Scenario::parse("multi-event", &ScenarioParams::default())
        .unwrap()
        .reference(cfg.platform.ts_s)
        .unwrap();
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
    let cfg = Config::default();
    for qp_solver in [QpSolverKind::Ipm, QpSolverKind::ActiveSet] {
        for mode in [Mode::Rti, Mode::Sqp] {
            for strategy in [WarmStart::Cold, WarmStart::HoldFirst, WarmStart::Shift] {
                let settings = NmpcSettings {
                    mode,
                    qp_solver,
                    ..NmpcSettings::from_config(&cfg)
                };
                let mut c = NmpcController::new(&cfg, settings, strategy).unwrap();
                let n = allocations_per_run(&mut c, 60);
                assert_eq!(n, 0, "{qp_solver:?} {mode:?} {strategy:?}: {n} allocations");
            }
        }
    }
    let mut w = ClassicalWashout::new(&cfg);
    assert_eq!(allocations_per_run(&mut w, 200), 0);
}
