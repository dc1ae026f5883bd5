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
