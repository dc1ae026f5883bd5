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
    let turn = _mm256_set1_pd(360.0);
    let above = _mm256_cmp_pd::<_CMP_GE_OQ>(x, turn);
    // +360 where the sign bit is set (the blend reads it, no comparison
    // needed): below zero, and -0, which becomes 360 and then 0 below, as
    // -0 + 0 is.
    let shift = _mm256_blendv_pd(_mm256_and_pd(above, _mm256_set1_pd(-360.0)), turn, x);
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

/// Batches from this many headings on write their results past the
/// caches (streaming stores): 8 MiB of output, beyond a core's L2 here,
/// would otherwise be read in before being written over, and would push
/// the table out of the caches.
const STREAM_FROM: usize = 1 << 17;

/// [`Table::eval_batch`] with AVX2: `true_deg[i] = table.eval(x_deg[i])`,
/// bit for bit. Both slices have the same length.
///
/// One pass keeps the smallest and largest input and sum it saw instead
/// of testing every group of four (a comparison and a branch per group);
/// where one fell outside `[-360, 720)` (rare: a heading given in several
/// turns, an extreme loaded table), a second pass does what the first
/// could not, group by group ([`eval_batch_avx2_checked`]).
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn eval_batch_avx2(table: &Table, x_deg: &[f64], true_deg: &mut [f64]) {
    assert_eq!(x_deg.len(), true_deg.len());
    assert_eq!(table.cubics.len(), TABLE_NODES);
    let inside = if x_deg.len() >= STREAM_FROM {
        // Streaming stores need 32-byte aligned addresses: the first few
        // headings one by one.
        let head = true_deg.as_ptr().align_offset(32).min(true_deg.len());
        for (o, &x) in true_deg[..head].iter_mut().zip(&x_deg[..head]) {
            *o = table.eval(x);
        }
        let inside = pass::<true>(table, &x_deg[head..], &mut true_deg[head..]);
        _mm_sfence();
        inside
    } else {
        pass::<false>(table, x_deg, true_deg)
    };
    if !inside {
        // SAFETY: the CPU has AVX2 (this function's precondition).
        unsafe { eval_batch_avx2_checked(table, x_deg, true_deg) };
    }
}

/// One pass of [`eval_batch_avx2`], its stores streaming where `STREAM`
/// (`true_deg` then starts 32-byte aligned); whether every input and sum
/// was within `[-360, 720)`.
#[inline]
#[target_feature(enable = "avx2")]
fn pass<const STREAM: bool>(table: &Table, x_deg: &[f64], true_deg: &mut [f64]) -> bool {
    let mut low = _mm256_set1_pd(0.0);
    let mut high = _mm256_set1_pd(0.0);
    let mut inputs = x_deg.chunks_exact(4);
    let mut outputs = true_deg.chunks_exact_mut(4);
    for (xs, out) in (&mut inputs).zip(&mut outputs) {
        // SAFETY: `xs` holds four doubles (an exact chunk).
        let x_in = unsafe { _mm256_loadu_pd(xs.as_ptr()) };
        let sum = group(table, x_in);
        low = _mm256_min_pd(low, _mm256_min_pd(x_in, sum));
        high = _mm256_max_pd(high, _mm256_max_pd(x_in, sum));
        let result = wrap_near(sum);
        if STREAM {
            // SAFETY: `out` holds four doubles (an exact chunk) and is
            // 32-byte aligned (the slice starts aligned, chunks are 32
            // bytes).
            unsafe { _mm256_stream_pd(out.as_mut_ptr(), result) };
        } else {
            // SAFETY: `out` holds four doubles (an exact chunk).
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), result) };
        }
    }
    for (o, &x) in outputs.into_remainder().iter_mut().zip(inputs.remainder()) {
        *o = table.eval(x);
    }
    let inside = _mm256_and_pd(
        _mm256_cmp_pd::<_CMP_GE_OQ>(low, _mm256_set1_pd(-360.0)),
        _mm256_cmp_pd::<_CMP_LT_OQ>(high, _mm256_set1_pd(720.0)),
    );
    _mm256_movemask_pd(inside) == 0b1111
}

/// The sum `x + correction` of four inputs in `[-360, 720)` (the others'
/// lanes are finite and wrong), as [`Table::eval`] computes it before its
/// last wrap.
#[inline]
#[target_feature(enable = "avx2")]
fn group(table: &Table, x_in: __m256d) -> __m256d {
    let cubics = table.cubics.as_ptr().cast::<f64>();
    let x = wrap_near(x_in);
    let t = _mm256_mul_pd(x, _mm256_set1_pd(TABLE_NODES as f64 / 360.0));
    // t is in [0, N] where x is near; the clamp keeps every index in 0..N
    // even in lanes that are not (their result is replaced).
    let i = _mm_min_epi32(
        _mm_max_epi32(_mm256_cvttpd_epi32(t), _mm_setzero_si128()),
        _mm_set1_epi32(TABLE_NODES as i32 - 1),
    );
    let u = _mm256_sub_pd(t, _mm256_cvtepi32_pd(i));
    // The indices through memory: four loads, where extracting them from
    // the register takes two instructions each on the ports the
    // arithmetic needs.
    // Volatile, or the compiler turns them back into extractions.
    let mut index = std::mem::MaybeUninit::<__m128i>::uninit();
    let at = index.as_mut_ptr();
    // In doubles from the table's start (four a cubic): shifted here, once
    // for four, not in each address.
    // SAFETY: `at` is valid for a 16-byte write and aligned for __m128i.
    unsafe { std::ptr::write_volatile(at, _mm_slli_epi32::<2>(i)) };
    // SAFETY: the four i32 of `index` are initialised just above.
    let index =
        [0, 1, 2, 3].map(|k| unsafe { std::ptr::read_volatile(at.cast::<i32>().add(k)) } as usize);
    // Each cubic [a b c d] in two halves, [a b] and [c d]: lanes k and k +
    // 2 side by side in one register (the insertion from memory is a blend,
    // not a shuffle), then the lanes' a, b, c, d out of the pairs.
    // SAFETY: every index is in 0..TABLE_NODES (clamped above), and
    // `cubics` points to TABLE_NODES cubics of four doubles each, 32-byte
    // aligned (`Cubic` is `align(32)`): both halves are aligned and in
    // bounds.
    let half = |k: usize, at: usize| unsafe { _mm_load_pd(cubics.add(index[k] + at)) };
    let pair = |k: usize, at: usize| {
        _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(half(k, at)), half(k + 2, at))
    };
    let (ab02, ab13, cd02, cd13) = (pair(0, 0), pair(1, 0), pair(0, 2), pair(1, 2));
    let a = _mm256_unpacklo_pd(ab02, ab13);
    let b = _mm256_unpackhi_pd(ab02, ab13);
    let c = _mm256_unpacklo_pd(cd02, cd13);
    let d = _mm256_unpackhi_pd(cd02, cd13);
    // ((a u + b) u + c) u + d, as in Table::eval.
    let correction = _mm256_add_pd(
        _mm256_mul_pd(
            _mm256_add_pd(_mm256_mul_pd(_mm256_add_pd(_mm256_mul_pd(a, u), b), u), c),
            u,
        ),
        d,
    );
    _mm256_add_pd(x, correction)
}

/// [`eval_batch_avx2`] testing each group of four, and evaluating a group
/// with an input or sum outside `[-360, 720)` by the scalar code.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
unsafe fn eval_batch_avx2_checked(table: &Table, x_deg: &[f64], true_deg: &mut [f64]) {
    let mut inputs = x_deg.chunks_exact(4);
    let mut outputs = true_deg.chunks_exact_mut(4);
    for (xs, out) in (&mut inputs).zip(&mut outputs) {
        // SAFETY: `xs` holds four doubles (an exact chunk).
        let x_in = unsafe { _mm256_loadu_pd(xs.as_ptr()) };
        let sum = group(table, x_in);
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

/// [`super::all_finite`] with AVX2: `x - x` is 0 for a finite `x` and NaN
/// for the rest, and a NaN stays in a sum; two sums, eight values a step.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn all_finite_avx2(xs: &[f64]) -> bool {
    let (mut even, mut odd) = (_mm256_setzero_pd(), _mm256_setzero_pd());
    let mut blocks = xs.chunks_exact(8);
    for block in &mut blocks {
        // SAFETY: `block` holds eight doubles (an exact chunk).
        let (a, b) = unsafe {
            (
                _mm256_loadu_pd(block.as_ptr()),
                _mm256_loadu_pd(block.as_ptr().add(4)),
            )
        };
        even = _mm256_add_pd(even, _mm256_sub_pd(a, a));
        odd = _mm256_add_pd(odd, _mm256_sub_pd(b, b));
    }
    let sum = _mm256_add_pd(even, odd);
    _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_ORD_Q>(sum, sum)) == 0b1111
        && blocks.remainder().iter().all(|x| x.is_finite())
}
