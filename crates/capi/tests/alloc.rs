//! `mca_controller_step` allocates nothing after the first step: a counting global allocator
//! that counts only this thread's allocations while asked to.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::CString;
use std::ptr::{null, null_mut};

use mca::*;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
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

#[test]
fn a_step_through_the_c_interface_allocates_nothing() {
    unsafe {
        let mut cfg = null_mut();
        let t = CString::new("").unwrap();
        assert_eq!(mca_config_from_toml(t.as_ptr(), &mut cfg), MCA_OK);
        for kind in ["washout", "nmpc"] {
            let k = CString::new(kind).unwrap();
            let mut ctl = null_mut();
            assert_eq!(
                mca_controller_new(cfg, k.as_ptr(), null(), null(), null(), null(), &mut ctl),
                MCA_OK
            );
            let mut x = [0.0; MCA_NX];
            let mut next = [0.0; MCA_NX];
            let mut u = [0.0; MCA_NU];
            let r: Vec<f64> = (0..(51 * MCA_NY) as u32)
                .map(|i| 0.8 * (0.05 * f64::from(i)).sin())
                .collect();
            let mut rep = McaReport::default();
            for k in 0..200 {
                if k == 1 {
                    COUNTING.with(|c| c.set(true));
                }
                let code =
                    mca_controller_step(ctl, x.as_ptr(), r.as_ptr(), 51, u.as_mut_ptr(), &mut rep);
                COUNTING.with(|c| c.set(false));
                assert_eq!(code, MCA_OK);
                // the host's plant, outside the count
                assert_eq!(
                    mca_model_step(cfg, x.as_ptr(), u.as_ptr(), next.as_mut_ptr(), null_mut()),
                    MCA_OK
                );
                x = next;
                if k >= 1 {
                    COUNTING.with(|c| c.set(true));
                }
            }
            COUNTING.with(|c| c.set(false));
            assert_eq!(
                COUNT.with(Cell::get),
                0,
                "{kind}: allocations in steps 1..200"
            );
            mca_controller_free(ctl);
        }
        mca_config_free(cfg);
    }
}
