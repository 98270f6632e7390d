//! The loop's hot paths (the loop over a run's samples, the analytic plant's step,
//! the computed-torque command) compiled twice on x86-64: for the baseline the
//! binary targets, and for x86-64-v3 (AVX2, FMA, BMI1/2, LZCNT, MOVBE: Haswell,
//! Zen and later), chosen at run time by the CPU's features ([`has_v3`]; the
//! joints' sines and cosines take the same answer, `trig.rs`). The v3 copy runs
//! the joint scenario's loop about 10 % faster (three-operand VEX forms, fewer
//! register moves).
//!
//! Both copies give the same bits: Rust never fuses a multiply and an add unless
//! asked (`mul_add`, exactly rounded either way), and the compiler reorders only
//! what leaves IEEE results unchanged, so the copies round the same operations in
//! the same order (`control::tests::the_v3_clones_give_the_baseline_bits` checks it).
//! `LWRSIM_CPU=baseline` in the environment keeps a process on the baseline copy.
//!
//! A clone compiles only what is inlined into it, so the functions the clones call
//! are `inline(always)` on x86-64 (`cfg_attr`), and none of them is a closure (a
//! closure is a function of its own). Elsewhere (the lab's WebAssembly) they keep
//! the compiler's choice.

#[cfg(target_arch = "x86_64")]
use std::sync::atomic::{AtomicU8, Ordering};

/// A function as the x86-64-v3 copy of a hot path: the one list of features the
/// copies are compiled for, the list [`has_v3`] asks the CPU for. Its callers must
/// have asked `has_v3()` first (hence `unsafe`).
macro_rules! v3_copy {
    ($(#[$attr:meta])* $vis:vis unsafe fn $($rest:tt)*) => {
        $(#[$attr])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
        $vis unsafe fn $($rest)*
    };
}
pub(crate) use v3_copy;

/// 0: not yet asked; 1: the baseline copy; 2: the v3 copy.
#[cfg(target_arch = "x86_64")]
static CHOICE: AtomicU8 = AtomicU8::new(0);

/// Whether the v3 copies run: the CPU has the features they are compiled for
/// ([`v3_copy`]'s list) and `LWRSIM_CPU` is not `baseline`.
/// Decided on the first call, then one load (inlined: it is asked once or twice a
/// stage of every sample).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn has_v3() -> bool {
    match CHOICE.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => decide(),
    }
}

/// The first call's answer, remembered.
#[cfg(target_arch = "x86_64")]
#[cold]
fn decide() -> bool {
    let v3 = std::env::var_os("LWRSIM_CPU").is_none_or(|v| v != "baseline")
        && std::is_x86_feature_detected!("avx")
        && std::is_x86_feature_detected!("avx2")
        && std::is_x86_feature_detected!("fma")
        && std::is_x86_feature_detected!("bmi1")
        && std::is_x86_feature_detected!("bmi2")
        && std::is_x86_feature_detected!("lzcnt")
        && std::is_x86_feature_detected!("movbe")
        && std::is_x86_feature_detected!("popcnt");
    CHOICE.store(if v3 { 2 } else { 1 }, Ordering::Relaxed);
    v3
}
