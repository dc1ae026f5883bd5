//! The consensus's scoring of a levelled candidate, four samples at a time
//! with AVX2: `wrap_pi(psi - heading)` for every sample, the bits the
//! scalar code gives.
//!
//! Each of the consensus's candidates is scored on every sample (up to
//! 2000), so on a window of 960 this was a tenth of a field training. The
//! same operations in the same order as [`LevelledFieldModel::heading_rad`],
//! [`crate::angle::atan2`] and [`crate::angle::wrap_pi`], lane by lane
//! (no fused multiply-add), the branches as masks; a group of four with a
//! residual that one turn does not bring into `[-pi, pi)` (NaN, or far
//! out) is scored by the scalar code instead.

use std::arch::x86_64::*;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use super::LevelledFieldModel;
use crate::angle::wrap_pi;

/// `wrap_pi(psi[i] - model.heading_rad(m[i], t[i]))` for every `i` into
/// `out` (all four slices of one length), bit for bit.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn residuals_avx2(
    model: &LevelledFieldModel,
    m: &[[f64; 2]],
    t: &[[f64; 2]],
    psi: &[f64],
    out: &mut [f64],
) {
    let n = out.len();
    assert!(m.len() == n && t.len() == n && psi.len() == n);
    let scalar = |i: usize| wrap_pi(psi[i] - model.heading_rad(m[i], t[i]));
    let set = |x: f64| _mm256_set1_pd(x);
    let [p0, p1, p2, p3] = model.p;
    let sign = set((p0 * p3 - p1 * p2).signum());
    let (q0, q1) = (set(model.q[0]), set(model.q[1]));
    let k = model.k.map(set);
    let (a, b, d) = (set(p0), set(p1), set(p3));
    let neg_c = set(-p2);
    let abs_mask = set(f64::from_bits(!(1u64 << 63)));
    let sign_mask = set(f64::from_bits(1u64 << 63));
    let zero = _mm256_setzero_pd();
    let at = crate::angle::ATAN_COEFFICIENTS.map(set);
    let mut i = 0;
    while i + 4 <= n {
        let lane = |f: &dyn Fn(usize) -> f64| _mm256_setr_pd(f(i), f(i + 1), f(i + 2), f(i + 3));
        let (m0, m1) = (lane(&|j| m[j][0]), lane(&|j| m[j][1]));
        let (t0, t1) = (lane(&|j| t[j][0]), lane(&|j| t[j][1]));
        // dx = m0 - q0 - k0 t0 - k1 t1, dy likewise, left to right.
        let mul = _mm256_mul_pd;
        let sub = _mm256_sub_pd;
        let add = _mm256_add_pd;
        let dx = sub(sub(sub(m0, q0), mul(k[0], t0)), mul(k[1], t1));
        let dy = sub(sub(sub(m1, q1), mul(k[2], t0)), mul(k[3], t1));
        let u = sub(mul(d, dx), mul(b, dy));
        let v = add(mul(neg_c, dx), mul(a, dy));
        // atan2(y, x) with y = sign v, x = sign u.
        let (y, x) = (mul(sign, v), mul(sign, u));
        let (ax, ay) = (_mm256_and_pd(x, abs_mask), _mm256_and_pd(y, abs_mask));
        let swap = _mm256_cmp_pd::<_CMP_GT_OQ>(ay, ax);
        let small = _mm256_blendv_pd(ay, ax, swap);
        let large = _mm256_blendv_pd(ax, ay, swap);
        let upper = _mm256_cmp_pd::<_CMP_GT_OQ>(small, mul(set(0.414_213_562_373_095_03), large));
        let num = _mm256_blendv_pd(small, sub(small, large), upper);
        let den = _mm256_blendv_pd(large, add(small, large), upper);
        let base = _mm256_and_pd(upper, set(FRAC_PI_4));
        let ratio = _mm256_div_pd(num, den);
        let tt = _mm256_andnot_pd(_mm256_cmp_pd::<_CMP_EQ_OQ>(den, zero), ratio);
        let z = mul(tt, tt);
        let w = mul(z, z);
        let poly = |hi: usize| {
            // at[hi - 2] + w (at[hi]) ..., from the highest term down.
            let mut acc = at[hi];
            let mut j = hi;
            while j >= 2 {
                j -= 2;
                acc = add(at[j], mul(w, acc));
            }
            acc
        };
        let s1 = mul(z, poly(10));
        let s2 = mul(w, poly(9));
        let mut angle = add(base, sub(tt, mul(tt, add(s1, s2))));
        angle = _mm256_blendv_pd(angle, sub(set(FRAC_PI_2), angle), swap);
        angle = _mm256_blendv_pd(angle, sub(set(PI), angle), x);
        angle = _mm256_xor_pd(angle, _mm256_and_pd(y, sign_mask));
        // wrap_pi of the residual: in range, or one turn away.
        let rad = sub(lane(&|j| psi[j]), angle);
        let in_range = |r: __m256d| {
            _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GE_OQ>(r, set(-PI)),
                _mm256_cmp_pd::<_CMP_LT_OQ>(r, set(PI)),
            )
        };
        let once = _mm256_blendv_pd(
            sub(rad, set(2.0 * PI)),
            add(rad, set(2.0 * PI)),
            _mm256_cmp_pd::<_CMP_LT_OQ>(rad, zero),
        );
        let (first, second) = (in_range(rad), in_range(once));
        if _mm256_movemask_pd(_mm256_or_pd(first, second)) == 0b1111 {
            let r = _mm256_blendv_pd(once, rad, first);
            // SAFETY: `out[i..i + 4]` is in bounds (i + 4 <= n).
            unsafe { _mm256_storeu_pd(out.as_mut_ptr().add(i), r) };
        } else {
            for j in i..i + 4 {
                out[j] = scalar(j);
            }
        }
        i += 4;
    }
    for j in i..n {
        out[j] = scalar(j);
    }
}
