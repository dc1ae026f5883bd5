//! [`Table::eval`] four headings at a time with AVX2, for `correct_batch`.
//!
//! The same operations in the same order as the scalar evaluation, lane by
//! lane (no fused multiply-add: AVX2 alone does not enable it), so a batch
//! gives the bits `correct` gives. Branch-free where the scalar code
//! branches: [`fast_wrap_360`] becomes masks for angles in `[-360, 720)`,
//! where its fast cases hold; a group of four with an angle outside that
//! range (a heading given in several turns, an extreme loaded table) is
//! evaluated by the scalar code instead.

use std::arch::x86_64::*;

use super::{Table, TABLE_NODES};

/// [`super::fast_wrap_360`] for angles in `[-360, 720)`: `x + 360` below
/// zero (and 0 where that rounds to 360), `x - 360` from 360, `x + 0`
/// between (`-0` becomes `0`).
#[inline]
#[target_feature(enable = "avx2")]
fn wrap_near(x: __m256d) -> __m256d {
    let zero = _mm256_setzero_pd();
    let turn = _mm256_set1_pd(360.0);
    let below = _mm256_cmp_pd::<_CMP_LT_OQ>(x, zero);
    let above = _mm256_cmp_pd::<_CMP_GE_OQ>(x, turn);
    let shift = _mm256_or_pd(
        _mm256_and_pd(below, turn),
        _mm256_and_pd(above, _mm256_set1_pd(-360.0)),
    );
    let r = _mm256_add_pd(x, shift);
    // 0 where the sum rounded up to a full turn.
    _mm256_andnot_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(r, turn), r)
}

/// All-ones in the lanes where `x` is in `[-360, 720)`.
#[inline]
#[target_feature(enable = "avx2")]
fn near(x: __m256d) -> __m256d {
    _mm256_and_pd(
        _mm256_cmp_pd::<_CMP_GE_OQ>(x, _mm256_set1_pd(-360.0)),
        _mm256_cmp_pd::<_CMP_LT_OQ>(x, _mm256_set1_pd(720.0)),
    )
}

/// [`Table::eval_batch`] with AVX2: `true_deg[i] = table.eval(x_deg[i])`,
/// bit for bit. Both slices have the same length.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn eval_batch_avx2(table: &Table, x_deg: &[f64], true_deg: &mut [f64]) {
    assert_eq!(x_deg.len(), true_deg.len());
    assert_eq!(table.cubics.len(), TABLE_NODES);
    let cubics = table.cubics.as_ptr().cast::<f64>();
    let scale = _mm256_set1_pd(TABLE_NODES as f64 / 360.0);
    let last = _mm_set1_epi32(TABLE_NODES as i32 - 1);
    let mut inputs = x_deg.chunks_exact(4);
    let mut outputs = true_deg.chunks_exact_mut(4);
    for (xs, out) in (&mut inputs).zip(&mut outputs) {
        // SAFETY: `xs` holds four doubles (an exact chunk).
        let x_in = unsafe { _mm256_loadu_pd(xs.as_ptr()) };
        let x = wrap_near(x_in);
        let t = _mm256_mul_pd(x, scale);
        // t is in [0, N] where x is near; the clamp keeps every index in
        // 0..N even in lanes that are not (their result is replaced).
        let i = _mm_min_epi32(
            _mm_max_epi32(_mm256_cvttpd_epi32(t), _mm_setzero_si128()),
            last,
        );
        let u = _mm256_sub_pd(t, _mm256_cvtepi32_pd(i));
        let mut index = [0i32; 4];
        // SAFETY: `index` has room for four i32 (16 bytes, unaligned store).
        unsafe { _mm_storeu_si128(index.as_mut_ptr().cast(), i) };
        // SAFETY: every index is in 0..TABLE_NODES (clamped above), and
        // `cubics` points to TABLE_NODES cubics of four doubles each, 32-byte
        // aligned (`Cubic` is `align(32)`).
        let [r0, r1, r2, r3] = index.map(|j| unsafe { _mm256_load_pd(cubics.add(4 * j as usize)) });
        // Transpose: row k is [a b c d] of lane k; make a vector of each.
        let ab01 = _mm256_unpacklo_pd(r0, r1); // a0 a1 c0 c1
        let ba01 = _mm256_unpackhi_pd(r0, r1); // b0 b1 d0 d1
        let ab23 = _mm256_unpacklo_pd(r2, r3); // a2 a3 c2 c3
        let ba23 = _mm256_unpackhi_pd(r2, r3); // b2 b3 d2 d3
        let a = _mm256_permute2f128_pd::<0x20>(ab01, ab23);
        let c = _mm256_permute2f128_pd::<0x31>(ab01, ab23);
        let b = _mm256_permute2f128_pd::<0x20>(ba01, ba23);
        let d = _mm256_permute2f128_pd::<0x31>(ba01, ba23);
        // ((a u + b) u + c) u + d, as in Table::eval.
        let correction = _mm256_add_pd(
            _mm256_mul_pd(
                _mm256_add_pd(_mm256_mul_pd(_mm256_add_pd(_mm256_mul_pd(a, u), b), u), c),
                u,
            ),
            d,
        );
        let sum = _mm256_add_pd(x, correction);
        if _mm256_movemask_pd(_mm256_and_pd(near(x_in), near(sum))) == 0b1111 {
            // SAFETY: `out` holds four doubles (an exact chunk).
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), wrap_near(sum)) };
        } else {
            for (o, &x) in out.iter_mut().zip(xs) {
                *o = table.eval(x);
            }
        }
    }
    for (o, &x) in outputs.into_remainder().iter_mut().zip(inputs.remainder()) {
        *o = table.eval(x);
    }
}
