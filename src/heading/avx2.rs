//! [`Tilt::new`] with AVX2 and FMA: the four sines and cosines of a
//! reading's roll and pitch in one vector polynomial.
//!
//! Every `correct_mag` and every field-fit residual starts with the tilt's
//! sines and cosines; two scalar [`crate::angle::sin_cos_deg`] calls were
//! a third of a `correct_mag`. Here the lanes hold `[roll, pitch, roll,
//! pitch]`: the same exact reduction to `[-45, 45]` degrees about a
//! multiple of 90, then the sine's series in the first two lanes and the
//! cosine's in the last two, as one Estrin evaluation with fused
//! multiply-adds (the same Taylor coefficients; within an ulp or two of
//! the scalar result), and the quadrant's swaps and signs as lane masks.

use std::arch::x86_64::*;

use super::Tilt;

/// Taylor coefficients in `y = x^2`: the sine's (times `x`) and the
/// cosine's, term `j` of each.
const SIN: [f64; 9] = [
    1.0,
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
    0.0,
];
const COS: [f64; 9] = [
    1.0,
    -0.5,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
];

/// Term `j`: the sine's in lanes 0 and 1, the cosine's in 2 and 3.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn term(j: usize) -> __m256d {
    _mm256_setr_pd(SIN[j], SIN[j], COS[j], COS[j])
}

/// The tilt of `roll_deg` and `pitch_deg`, both with magnitude below
/// 1e15 degrees (the exact reduction needs it; [`Tilt::new`] sends the
/// rest to the library).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn tilt(roll_deg: f64, pitch_deg: f64) -> Tilt {
    let deg = _mm256_setr_pd(roll_deg, pitch_deg, roll_deg, pitch_deg);
    // The nearest multiple of 90, as in sin_cos_deg: adding 1.5 * 2^52
    // rounds to an integer, which then sits in the mantissa's low bits.
    let round = _mm256_set1_pd(6_755_399_441_055_744.0);
    let shifted = _mm256_add_pd(_mm256_mul_pd(deg, _mm256_set1_pd(1.0 / 90.0)), round);
    let q = _mm256_sub_pd(shifted, round);
    // deg - 90 q is exact (Sterbenz), fused or not.
    let x = _mm256_mul_pd(
        _mm256_fnmadd_pd(q, _mm256_set1_pd(90.0), deg),
        _mm256_set1_pd(std::f64::consts::PI / 180.0),
    );
    let y = _mm256_mul_pd(x, x);
    let y2 = _mm256_mul_pd(y, y);
    let y4 = _mm256_mul_pd(y2, y2);
    let y8 = _mm256_mul_pd(y4, y4);
    let pair = |j: usize| _mm256_fmadd_pd(term(j + 1), y, term(j));
    let (p0, p2, p4, p6) = (pair(0), pair(2), pair(4), pair(6));
    let low = _mm256_fmadd_pd(p2, y2, p0);
    let high = _mm256_fmadd_pd(p6, y2, p4);
    let series = _mm256_fmadd_pd(term(8), y8, _mm256_fmadd_pd(high, y4, low));
    // The sine lanes times x.
    let factor = _mm256_blend_pd::<0b1100>(x, _mm256_set1_pd(1.0));
    let v = _mm256_mul_pd(series, factor);
    // Quadrant k = q mod 4: (sin, cos) is (s, c), (c, -s), (-s, -c),
    // (-c, s) for k = 0, 1, 2, 3. Odd k swaps sine and cosine; the sine
    // is negative for k in {2, 3}, the cosine for k in {1, 2}: bit 1 of k,
    // and of k + 1.
    let k = _mm256_castpd_si256(shifted);
    let swapped = _mm256_permute4x64_pd::<0b01_00_11_10>(v);
    let odd = _mm256_cmpeq_epi64(
        _mm256_and_si256(k, _mm256_set1_epi64x(1)),
        _mm256_set1_epi64x(1),
    );
    let v = _mm256_blendv_pd(v, swapped, _mm256_castsi256_pd(odd));
    let lane_k = _mm256_add_epi64(k, _mm256_setr_epi64x(0, 0, 1, 1));
    let sign = _mm256_slli_epi64::<62>(_mm256_and_si256(lane_k, _mm256_set1_epi64x(2)));
    let v = _mm256_xor_pd(v, _mm256_castsi256_pd(sign));
    let mut out = [0.0; 4];
    // SAFETY: `out` holds four doubles.
    unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
    Tilt {
        sin_roll: out[0],
        sin_pitch: out[1],
        cos_roll: out[2],
        cos_pitch: out[3],
    }
}

/// fdlibm's minimax polynomials for `|x| <= pi / 4` (`k_sin.c`, `k_cos.c`:
/// error below 2^-58): the sine's `1, S1..S6` (times `x`, in `x^2`) and
/// the cosine's `1, -1/2, C1..C6`, each term `j` scaled by `(pi /
/// 180)^(2 j + 1)` (sine) or `(pi / 180)^(2 j)` (cosine) so that they take
/// the angle in degrees. The coefficients are fdlibm's: Copyright (C) 1993
/// by Sun Microsystems, Inc. All rights reserved. Developed at SunSoft, a
/// Sun Microsystems, Inc. business. Permission to use, copy, modify, and
/// distribute this software is freely granted, provided that this notice
/// is preserved.
const SIN_DEG: [f64; 8] = scaled(
    [
        1.0,
        -0.16666666666666632,
        0.00833333333332249,
        -0.0001984126982985795,
        2.7557313707070068e-06,
        -2.5050760253406863e-08,
        1.58969099521155e-10,
        0.0,
    ],
    true,
);
const COS_DEG: [f64; 8] = scaled(
    [
        1.0,
        -0.5,
        0.0416666666666666,
        -0.001388888888887411,
        2.480158728947673e-05,
        -2.7557314351390663e-07,
        2.087572321298175e-09,
        -1.1359647557788195e-11,
    ],
    false,
);

/// `terms[j] k^(2 j + 1)` (`odd`) or `terms[j] k^(2 j)`, `k = pi / 180`.
const fn scaled(mut terms: [f64; 8], odd: bool) -> [f64; 8] {
    let k = std::f64::consts::PI / 180.0;
    let mut power = if odd { k } else { 1.0 };
    let mut j = 0;
    while j < 8 {
        terms[j] *= power;
        power *= k * k;
        j += 1;
    }
    terms
}

/// Term `j` of the degree polynomials: the sine's in lanes 0 and 2, the
/// cosine's in 1 and 3.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn term_deg(j: usize) -> __m256d {
    _mm256_setr_pd(SIN_DEG[j], COS_DEG[j], SIN_DEG[j], COS_DEG[j])
}

/// [`tilt`] with a shorter chain, for `correct_mag`, whose every step
/// waits for the one before: fdlibm's minimax polynomials, one term fewer
/// than the Taylor series, taking the angle in degrees, and each angle's
/// sine beside its cosine so that the quadrant's swap stays within 128-bit
/// lanes. Where both angles are within 45 degrees (a vehicle's tilt, so
/// the branch is predicted) there is nothing to reduce; otherwise the
/// reduction's multiple of 90 comes from one fused multiply-add. Within
/// an ulp or two of [`tilt`] (tested); training keeps [`tilt`], whose bits
/// its figures were made with.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn tilt_short(roll_deg: f64, pitch_deg: f64) -> Tilt {
    let deg = _mm256_setr_pd(roll_deg, roll_deg, pitch_deg, pitch_deg);
    let v = if roll_deg.abs() <= 45.0 && pitch_deg.abs() <= 45.0 {
        sin_cos_deg(deg)
    } else {
        // The nearest multiple of 90 (within rounding: a reduced angle a
        // hair beyond 45 degrees is as accurate), in the low bits of
        // `shifted`.
        let round = _mm256_set1_pd(6_755_399_441_055_744.0);
        let shifted = _mm256_fmadd_pd(deg, _mm256_set1_pd(1.0 / 90.0), round);
        let q = _mm256_sub_pd(shifted, round);
        // deg - 90 q, exact: the fused product and difference round once,
        // and the difference is representable.
        let v = sin_cos_deg(_mm256_fnmadd_pd(q, _mm256_set1_pd(90.0), deg));
        // Quadrant k = q mod 4, as in `tilt`: odd k swaps each sine with
        // its cosine (within a 128-bit lane), the sine is negative for k
        // in {2, 3}, the cosine for k in {1, 2}.
        let k = _mm256_castpd_si256(shifted);
        let swapped = _mm256_permute_pd::<0b0101>(v);
        let odd = _mm256_slli_epi64::<63>(k);
        let v = _mm256_blendv_pd(v, swapped, _mm256_castsi256_pd(odd));
        let lane_k = _mm256_add_epi64(k, _mm256_setr_epi64x(0, 1, 0, 1));
        let sign = _mm256_slli_epi64::<62>(_mm256_and_si256(lane_k, _mm256_set1_epi64x(2)));
        _mm256_xor_pd(v, _mm256_castsi256_pd(sign))
    };
    let mut out = [0.0; 4];
    // SAFETY: `out` holds four doubles.
    unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
    Tilt {
        sin_roll: out[0],
        cos_roll: out[1],
        sin_pitch: out[2],
        cos_pitch: out[3],
    }
}

/// `[sin x0, cos x1, sin x2, cos x3]` of `x` in degrees, `|x| <= 45`
/// (a hair beyond is as accurate): the minimax polynomials by Estrin's
/// scheme.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn sin_cos_deg(x: __m256d) -> __m256d {
    let y = _mm256_mul_pd(x, x);
    let y2 = _mm256_mul_pd(y, y);
    let y4 = _mm256_mul_pd(y2, y2);
    let pair = |j: usize| _mm256_fmadd_pd(term_deg(j + 1), y, term_deg(j));
    let (p0, p2, p4, p6) = (pair(0), pair(2), pair(4), pair(6));
    let low = _mm256_fmadd_pd(p2, y2, p0);
    let high = _mm256_fmadd_pd(p6, y2, p4);
    let series = _mm256_fmadd_pd(high, y4, low);
    // The sine lanes times x.
    _mm256_mul_pd(series, _mm256_blend_pd::<0b1010>(x, _mm256_set1_pd(1.0)))
}
