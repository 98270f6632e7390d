//! The loop's hot paths (the analytic plant's step, the computed-torque command)
//! compiled twice on x86-64: for the baseline the binary targets, and for
//! x86-64-v3 (AVX2, FMA, BMI1/2, LZCNT, MOVBE: Haswell, Zen and later), chosen
//! at run time by the CPU's features. The v3 copy runs the joint scenario's loop
//! about 11 % faster (three-operand VEX forms, fewer register moves).
//!
//! Both copies give the same bits: Rust never fuses a multiply and an add unless
//! asked (`mul_add`, exactly rounded either way), and the compiler reorders only
//! what leaves IEEE results unchanged, so the copies round the same operations in
//! the same order (`plant::tests::the_v3_clones_give_the_baseline_bits` checks it).
//! `LWRSIM_CPU=baseline` in the environment keeps a process on the baseline copy.
//!
//! A clone compiles only what is inlined into it, so the functions the clones call
//! are `inline(always)` on x86-64 (`cfg_attr`), and none of them is a closure (a
//! closure is a function of its own). Elsewhere (the lab's WebAssembly) they keep
//! the compiler's choice.

#[cfg(target_arch = "x86_64")]
use std::sync::atomic::{AtomicU8, Ordering};

/// 0: not yet asked; 1: the baseline copy; 2: the v3 copy.
#[cfg(target_arch = "x86_64")]
static CHOICE: AtomicU8 = AtomicU8::new(0);

/// Whether the v3 copies run: the CPU has the features they are compiled for (the
/// `target_feature` lists at their definitions) and `LWRSIM_CPU` is not `baseline`.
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
        && std::is_x86_feature_detected!("avx2")
        && std::is_x86_feature_detected!("fma")
        && std::is_x86_feature_detected!("bmi1")
        && std::is_x86_feature_detected!("bmi2")
        && std::is_x86_feature_detected!("lzcnt")
        && std::is_x86_feature_detected!("movbe");
    CHOICE.store(if v3 { 2 } else { 1 }, Ordering::Relaxed);
    v3
}
