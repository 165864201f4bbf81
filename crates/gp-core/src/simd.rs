//! Run-time selection of AVX2 + FMA code for the hot loops.
//!
//! The kernel loops use fused multiply–adds (`f64::mul_add` in [`crate::fastmath::exp`]) and
//! want 256-bit vectors. A crate that depends on fwpi builds it for baseline x86-64 (SSE2) unless
//! it sets `-C target-cpu` itself; there every `mul_add` becomes a call to a software fma and no
//! loop vectorises: a mountain-car run took 47 s instead of 0.75 s. [`dispatch`] runs a closure
//! inside a function compiled with AVX2 and FMA when the CPU has them (detected once and cached by
//! the standard library), and as compiled otherwise. A fused multiply–add is exactly rounded in
//! hardware and in software, and no other operation changes, so both paths give the same bits.

use std::sync::atomic::{AtomicBool, Ordering};

static ENABLED: AtomicBool = AtomicBool::new(true);

/// Turns the AVX2 + FMA path off (`false`) or back on for the whole process: for tests and
/// measurements that compare the two paths. On by default.
pub fn set_enabled(enabled: bool) {
    ENABLED.store(enabled, Ordering::Relaxed);
}

/// Runs `f` compiled with AVX2 and FMA where the CPU has both, else as it is. `f` should be a
/// closure whose work is inlined into it (`#[inline(always)]` helpers): only code inlined into
/// the dispatched function is compiled with the wider instruction set.
#[inline(always)]
pub fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if avx2_fma() {
            // SAFETY: the CPU supports both features (checked just above).
            return unsafe { with_avx2_fma(f) };
        }
    }
    f()
}

/// Whether the fast paths are on and the CPU has AVX2 and FMA (the standard library caches the
/// detection).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn avx2_fma() -> bool {
    ENABLED.load(Ordering::Relaxed)
        && std::is_x86_feature_detected!("avx2")
        && std::is_x86_feature_detected!("fma")
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn with_avx2_fma<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// As [`dispatch`], preferring AVX-512F (512-bit vectors, 32 registers) where the CPU has it.
/// For loops measured to gain from it (long, vectorised, register-hungry: kernel exponentials,
/// the fleet gradient's sums); short loops can lose. Lane-split sums (`q_times_k`, `weighted_sq_dev`) fix
/// their order of additions themselves and every operation is exactly rounded, so all three
/// paths give the same bits.
#[inline(always)]
pub fn dispatch_wide<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if avx2_fma() && std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports all three (checked just above).
            return unsafe { with_avx512(f) };
        }
    }
    dispatch(f)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
#[inline]
unsafe fn with_avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}
