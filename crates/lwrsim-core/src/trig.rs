//! Sines and cosines of all of an arm's joint angles at once.
//!
//! Every link transform needs sin θ and cos θ of its joint, and a closed-loop
//! sample evaluates two sets of transforms (the controller's and the plant's):
//! the C library's `sincos`, one angle a call, was 13 % of a run's time.
//! [`sin_cos_into`] evaluates the algorithm of the C libraries of the fdlibm
//! family (musl, FreeBSD, Rust's own `libm`): reduction by π/2 in three
//! Cody–Waite parts carried as a head and a tail, then the degree-13 and
//! degree-14 kernel polynomials on [-π/4, π/4], with the same instructions on
//! every angle and no branch. On x86-64-v3 CPUs (crate::isa) four angles go
//! through AVX2 at once ([`avx2`], about twice as fast as the C library on an
//! arm's seven); elsewhere one at a time. Both do the same IEEE operations in
//! the same order, so every CPU (and the lab's WebAssembly) gets the same bits,
//! within 1 ulp of the exact result (the tests measure it against the platform's
//! `sin_cos`). Angles beyond ±[`FAST_LIMIT`], ±∞ and NaN are left to the
//! platform's `sin_cos`.

/// |x| up to which the three-part reduction is exact (its products need
/// |x · 2/π| < 2^20; a joint angle in radians is far inside).
pub const FAST_LIMIT: f64 = 1.0e5;

/// Angles evaluated side by side (a multiple of every SIMD width in use).
const LANES: usize = 4;

// The reduction by π/2 (fdlibm's __rem_pio2, its medium-size branch taken always):
// π/2 = PIO2_1 + PIO2_2 + PIO2_3 + PIO2_3T, each of the first three with 33
// significant bits, so that k · PIO2_i is exact for |k| < 2^20 (the constants
// are fdlibm's, bit for bit, written as their shortest decimals).
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
const PIO2_1: f64 = 1.5707963267341256;
const PIO2_2: f64 = 6.077100506303966e-11;
const PIO2_3: f64 = 2.0222662487111665e-21;
const PIO2_3T: f64 = 8.4784276603689e-32;
/// 1.5 · 2^52: x + TO_INT - TO_INT rounds x to an integer, and the low bits of
/// x + TO_INT are that integer (two's complement).
const TO_INT: f64 = 1.5 / f64::EPSILON;

// fdlibm's __kernel_sin and __kernel_cos polynomials.
const S1: f64 = -0.16666666666666632;
const S2: f64 = 0.00833333333332249;
const S3: f64 = -0.0001984126982985795;
const S4: f64 = 2.7557313707070068e-06;
const S5: f64 = -2.5050760253406863e-08;
const S6: f64 = 1.58969099521155e-10;
const C1: f64 = 0.0416666666666666;
const C2: f64 = -0.001388888888887411;
const C3: f64 = 2.480158728947673e-05;
const C4: f64 = -2.7557314351390663e-07;
const C5: f64 = 2.087572321298175e-09;
const C6: f64 = -1.1359647557788195e-11;

const SIGN: u64 = 1 << 63;

/// sin and cos of one angle with |x| ≤ FAST_LIMIT, by the steps of fdlibm, with
/// the quadrant applied by bit operations (no branch, so a loop over lanes of
/// this vectorises).
#[inline(always)]
fn sin_cos_reduced(x: f64) -> (f64, f64) {
    // k = round(x · 2/π); n = k mod 4 from the low bits of the shifted sum.
    let shifted = x * INV_PIO2 + TO_INT;
    let n = shifted.to_bits();
    let k = shifted - TO_INT;
    // x - k π/2 as head y0 and tail y1, three parts deep: each subtraction's
    // rounding error kept (fdlibm stops after one or two parts when few bits
    // cancel, where those errors are zero; going on always keeps the code
    // branch-free and costs a few additions).
    let t = x - k * PIO2_1; // exact
    let w = k * PIO2_2;
    let r = t - w;
    let e2 = (t - r) - w; // r + e2 = t - w
    let w = k * PIO2_3;
    let r3 = r - w;
    let e3 = (r - r3) - w; // r3 + e3 = r - w
    let tail = (e2 + e3) - k * PIO2_3T;
    let y0 = r3 + tail;
    let y1 = (r3 - y0) + tail;
    // Kernels on [-π/4, π/4] (musl's forms).
    let z = y0 * y0;
    let zz = z * z;
    let rs = S2 + z * (S3 + z * S4) + z * zz * (S5 + z * S6);
    let v = z * y0;
    let ks = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * S1);
    let rc = z * (C1 + z * (C2 + z * C3)) + zz * zz * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let wc = 1.0 - hz;
    let kc = wc + (((1.0 - wc) - hz) + (z * rc - y0 * y1));
    // Quadrant n: (sin, cos) = (ks, kc), (kc, -ks), (-ks, -kc), (-kc, ks).
    let swap = (n & 1).wrapping_neg(); // all ones for odd n
    let (ks, kc) = (ks.to_bits(), kc.to_bits());
    let s = (kc & swap) | (ks & !swap);
    let c = (ks & swap) | (kc & !swap);
    let s_sign = (n & 2) << 62;
    let c_sign = (n.wrapping_add(1) & 2) << 62;
    let s = f64::from_bits(s ^ (s_sign & SIGN));
    // sin(±0) = ±0 (the tail's +0 turned -0 into +0); a select, not a branch.
    (if x == 0.0 { x } else { s }, f64::from_bits(c ^ (c_sign & SIGN)))
}

/// Whether x is an angle of the fast range (false for ±∞ and NaN).
#[inline(always)]
fn is_fast(x: f64) -> bool {
    x.abs() <= FAST_LIMIT
}

/// sin and cos of the angles of one chunk of lanes, the far ones by the platform.
#[inline(always)]
fn lanes(xs: [f64; LANES]) -> ([f64; LANES], [f64; LANES]) {
    let (mut ss, mut cs) = ([0.0; LANES], [0.0; LANES]);
    let mut all_fast = true;
    for l in 0..LANES {
        (ss[l], cs[l]) = sin_cos_reduced(xs[l]);
        all_fast &= is_fast(xs[l]);
    }
    if !all_fast {
        // Far angles, ±∞ and NaN (which fails the comparison): the platform's.
        for l in 0..LANES {
            if !is_fast(xs[l]) {
                (ss[l], cs[l]) = xs[l].sin_cos();
            }
        }
    }
    (ss, cs)
}

/// sin and cos of every angle of `x` into `s` and `c` (of `x`'s length).
// The lanes are read and written one by one, not copied as slices: a copy of a
// length known only at run time is a call, and a vector load of entries stored one
// at a time just before stalls (store-to-load forwarding fails across two stores).
#[inline(always)]
pub fn sin_cos_into(x: &[f64], s: &mut [f64], c: &mut [f64]) {
    let n = x.len();
    let (s, c) = (&mut s[..n], &mut c[..n]);
    let mut start = 0;
    while start < n {
        let xs: [f64; LANES] = std::array::from_fn(|l| if start + l < n { x[start + l] } else { 0.0 });
        #[cfg(target_arch = "x86_64")]
        // SAFETY: has_v3() says this CPU has AVX2.
        let (ss, cs) = if crate::isa::has_v3() { unsafe { avx2::lanes(xs) } } else { lanes(xs) };
        #[cfg(not(target_arch = "x86_64"))]
        let (ss, cs) = lanes(xs);
        #[allow(clippy::manual_memcpy)] // a memcpy of a run-time length is a call
        for l in 0..LANES.min(n - start) {
            s[start + l] = ss[l];
            c[start + l] = cs[l];
        }
        start += LANES;
    }
}

/// The four lanes in one AVX2 register each step: [`sin_cos_reduced`]'s operations,
/// one for one (the compiler does not find this vectorisation itself).
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use super::*;
    use std::arch::x86_64::*;

    /// [`super::lanes`], four at a time.
    #[target_feature(enable = "avx,avx2")]
    #[inline]
    pub(crate) fn lanes(xs: [f64; LANES]) -> ([f64; LANES], [f64; LANES]) {
        let x = _mm256_set_pd(xs[3], xs[2], xs[1], xs[0]);
        let (s, c) = sin_cos_reduced(x);
        let (mut ss, mut cs) = ([0.0; LANES], [0.0; LANES]);
        // SAFETY: each array holds the four f64 an unaligned store writes.
        unsafe {
            _mm256_storeu_pd(ss.as_mut_ptr(), s);
            _mm256_storeu_pd(cs.as_mut_ptr(), c);
        }
        let fast = _mm256_cmp_pd(_mm256_andnot_pd(_mm256_set1_pd(-0.0), x), _mm256_set1_pd(FAST_LIMIT), _CMP_LE_OQ);
        if _mm256_movemask_pd(fast) != 0b1111 {
            // Far angles, ±∞ and NaN (which fails the comparison): the platform's.
            for l in 0..LANES {
                if !is_fast(xs[l]) {
                    (ss[l], cs[l]) = xs[l].sin_cos();
                }
            }
        }
        (ss, cs)
    }

    /// [`super::sin_cos_reduced`] on four lanes.
    #[target_feature(enable = "avx,avx2")]
    #[inline]
    fn sin_cos_reduced(x: __m256d) -> (__m256d, __m256d) {
        let k_ = _mm256_set1_pd;
        let (add, sub, mul) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd);
        let shifted = add(mul(x, k_(INV_PIO2)), k_(TO_INT));
        let n = _mm256_castpd_si256(shifted);
        let k = sub(shifted, k_(TO_INT));
        let t = sub(x, mul(k, k_(PIO2_1)));
        let w = mul(k, k_(PIO2_2));
        let r = sub(t, w);
        let e2 = sub(sub(t, r), w);
        let w = mul(k, k_(PIO2_3));
        let r3 = sub(r, w);
        let e3 = sub(sub(r, r3), w);
        let tail = sub(add(e2, e3), mul(k, k_(PIO2_3T)));
        let y0 = add(r3, tail);
        let y1 = add(sub(r3, y0), tail);
        let z = mul(y0, y0);
        let zz = mul(z, z);
        let rs = add(add(k_(S2), mul(z, add(k_(S3), mul(z, k_(S4))))), mul(mul(z, zz), add(k_(S5), mul(z, k_(S6)))));
        let v = mul(z, y0);
        let ks = sub(y0, sub(sub(mul(z, sub(mul(k_(0.5), y1), mul(v, rs))), y1), mul(v, k_(S1))));
        let rc = add(
            mul(z, add(k_(C1), mul(z, add(k_(C2), mul(z, k_(C3)))))),
            mul(mul(zz, zz), add(k_(C4), mul(z, add(k_(C5), mul(z, k_(C6)))))),
        );
        let hz = mul(k_(0.5), z);
        let wc = sub(k_(1.0), hz);
        let kc = add(wc, add(sub(sub(k_(1.0), wc), hz), sub(mul(z, rc), mul(y0, y1))));
        // The quadrant, as the scalar code's bit operations.
        let (one, two) = (_mm256_set1_epi64x(1), _mm256_set1_epi64x(2));
        let swap = _mm256_castsi256_pd(_mm256_sub_epi64(_mm256_setzero_si256(), _mm256_and_si256(n, one)));
        let s = _mm256_or_pd(_mm256_and_pd(kc, swap), _mm256_andnot_pd(swap, ks));
        let c = _mm256_or_pd(_mm256_and_pd(ks, swap), _mm256_andnot_pd(swap, kc));
        let s_sign = _mm256_castsi256_pd(_mm256_slli_epi64::<62>(_mm256_and_si256(n, two)));
        let c_sign = _mm256_castsi256_pd(_mm256_slli_epi64::<62>(_mm256_and_si256(_mm256_add_epi64(n, one), two)));
        let s = _mm256_xor_pd(s, s_sign);
        let c = _mm256_xor_pd(c, c_sign);
        let at_zero = _mm256_cmp_pd(x, _mm256_setzero_pd(), _CMP_EQ_OQ);
        (_mm256_blendv_pd(s, x, at_zero), c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            0
        } else {
            (a.to_bits() as i64).wrapping_sub(b.to_bits() as i64).unsigned_abs()
        }
    }

    /// Within 1 ulp of the platform's sin_cos (itself within 1 ulp of exact) on
    /// 2 million angles: the range of joint angles, of many turns, and near the
    /// multiples of π/2 where the reduction cancels.
    #[test]
    fn within_one_ulp_of_the_platform() {
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut worst, mut differing, total) = (0, 0, 2_000_000);
        let mut xs = Vec::with_capacity(7);
        for i in 0..total {
            let u = 2.0 * next() - 1.0;
            let x = match i % 4 {
                0 => u * 7.0,
                1 => u * 1000.0,
                2 => u * FAST_LIMIT,
                _ => (i % 64) as f64 * std::f64::consts::FRAC_PI_2 + u * 1e-6,
            };
            xs.push(x);
            if xs.len() == 7 || i + 1 == total {
                let (mut s, mut c) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
                sin_cos_into(&xs, &mut s, &mut c);
                for (k, &x) in xs.iter().enumerate() {
                    let (s0, c0) = x.sin_cos();
                    let e = ulps(s[k], s0).max(ulps(c[k], c0));
                    worst = worst.max(e);
                    differing += (e > 0) as usize;
                }
                xs.clear();
            }
        }
        // (About one in twenty differ by that 1 ulp: the platform's is nearly
        // always the correctly rounded one, fdlibm's kernels are not.)
        assert!(worst <= 1, "worst {worst} ulp ({differing} of {total} differ)");
    }

    #[test]
    fn exact_cases_and_the_platform_beyond_the_fast_range() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let xs = [0.0, -0.0, FRAC_PI_2, -FRAC_PI_2, PI, -PI, 1e-300, -1e-8, 2e5, -1e300, f64::INFINITY, f64::NAN];
        let (mut s, mut c) = ([0.0; 12], [0.0; 12]);
        sin_cos_into(&xs, &mut s, &mut c);
        for (k, &x) in xs.iter().enumerate() {
            let (s0, c0) = x.sin_cos();
            if x.is_nan() || x.is_infinite() {
                assert!(s[k].is_nan() && c[k].is_nan(), "{x}");
            } else {
                assert_eq!((s[k].to_bits(), c[k].to_bits()), (s0.to_bits(), c0.to_bits()), "{x}");
            }
        }
    }

    /// The AVX2 lanes give the scalar lanes' bits, on the angles of the test above
    /// and the special ones.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_lanes_give_the_scalar_bits() {
        if !crate::isa::has_v3() {
            eprintln!("this CPU has no AVX2: nothing to compare");
            return;
        }
        let mut state: u64 = 0x2545_F491_4F6C_DD1D;
        let mut next = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let specials = [0.0, -0.0, 1e-300, -1e-8, 2e5, -1e300, f64::INFINITY, f64::NAN];
        for i in 0..500_000 {
            let xs: [f64; LANES] = std::array::from_fn(|l| {
                let u = 2.0 * next() - 1.0;
                match (i + l) % 5 {
                    0 => u * 7.0,
                    1 => u * 1000.0,
                    2 => u * FAST_LIMIT,
                    3 => ((i + l) % 64) as f64 * std::f64::consts::FRAC_PI_2 + u * 1e-6,
                    _ => specials[(i + l) % specials.len()],
                }
            });
            let (s0, c0) = lanes(xs);
            // SAFETY: has_v3() says this CPU has AVX2.
            let (s1, c1) = unsafe { avx2::lanes(xs) };
            assert_eq!(s0.map(f64::to_bits), s1.map(f64::to_bits), "sin of {xs:?}");
            assert_eq!(c0.map(f64::to_bits), c1.map(f64::to_bits), "cos of {xs:?}");
        }
    }
}
