//! Which instructions the solvers' loops run on, chosen once at run time.
//!
//! The default build targets the x86-64 baseline (SSE2), so that a binary, `libmca` or a wheel
//! built on one PC runs on any motion PC (docs/decisions.md D65). The solvers' loops are short
//! runs over independent lanes (a stage's columns, its sides), which AVX2 does four doubles at
//! a time where SSE2 does two. So each solver's iteration is compiled twice, for the baseline
//! and for AVX2 with FMA, and the CPU picks one: `RiccatiIpm` and `ActiveSetQp` call
//! [`wide`] once per solve.
//!
//! The two copies give the same bits: Rust contracts no multiply and add into an FMA unless
//! asked (`mul_add`, which the QP layer never calls) and vectorises only independent lanes, so
//! the sums keep their order. `crates/implicit/tests/cpu.rs` checks that on every solver.

use std::sync::atomic::{AtomicU8, Ordering};

/// 0: not decided yet; 1: the baseline; 2: AVX2 and FMA.
static CHOICE: AtomicU8 = AtomicU8::new(0);

/// Whether the solvers run their AVX2 copy: the CPU has AVX2 and FMA, and neither
/// [`use_baseline`] nor the environment variable `MCA_CPU=baseline` asked for the baseline.
#[inline]
pub fn wide() -> bool {
    match CHOICE.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => {
            let wide = detect() && std::env::var_os("MCA_CPU").is_none_or(|v| v != "baseline");
            CHOICE.store(if wide { 2 } else { 1 }, Ordering::Relaxed);
            wide
        }
    }
}

/// Makes every later solve in this process run the baseline copy (`true`) or the copy the CPU
/// allows (`false`): for comparing the two (the results are the same bits).
pub fn use_baseline(baseline: bool) {
    let wide = !baseline && detect();
    CHOICE.store(if wide { 2 } else { 1 }, Ordering::Relaxed);
}

#[cfg(target_arch = "x86_64")]
fn detect() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[cfg(not(target_arch = "x86_64"))]
fn detect() -> bool {
    false
}

/// Defines `$wide` as `$body`'s AVX2 and FMA copy (on x86-64) and makes `$name` call it
/// where [`wide`] says so, else `$body` itself: a method of the solver, its signature written
/// once. `$body` must be `#[inline(always)]`, and so must everything on its path that the
/// copy should cover (a function not inlined runs its baseline code).
macro_rules! dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident / $wide:ident / $body:ident
        (&mut self $(, $arg:ident : $ty:ty)* $(,)?) -> $ret:ty) => {
        $(#[$m])*
        $vis fn $name(&mut self $(, $arg: $ty)*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            if $crate::qp::cpu::wide() {
                // SAFETY: `wide` checked at run time that this CPU has AVX2 and FMA
                return unsafe { self.$wide($($arg),*) };
            }
            self.$body($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn $wide(&mut self $(, $arg: $ty)*) -> $ret {
            self.$body($($arg),*)
        }
    };
    ($(#[$m:meta])* $vis:vis fn $name:ident / $wide:ident / $body:ident
        (&self $(, $arg:ident : $ty:ty)* $(,)?) -> $ret:ty) => {
        $(#[$m])*
        $vis fn $name(&self $(, $arg: $ty)*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            if $crate::qp::cpu::wide() {
                // SAFETY: `wide` checked at run time that this CPU has AVX2 and FMA
                return unsafe { self.$wide($($arg),*) };
            }
            self.$body($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn $wide(&self $(, $arg: $ty)*) -> $ret {
            self.$body($($arg),*)
        }
    };
}
pub(crate) use dispatch;
