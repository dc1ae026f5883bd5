//! `J^T J` of a column-major Jacobian, the upper triangle only and then
//! mirrored, straight from J's columns: each entry the dot product of two
//! contiguous columns, two columns against four at a time in AVX2
//! registers with fused multiply-adds. Half the products of the full
//! matrix and no packed copies of J, where the blocked matrix product
//! computed three quarters of it and packed J twice; it was half of a
//! network's training. Each entry is summed in a fixed order (four lanes
//! over the rows, the lanes added pairwise, then the remainder rows), so
//! the same Jacobian gives the same bits on every CPU that runs this path.
//! Where the CPU has AVX-512, each register holds two entries' four lanes
//! and a block covers four columns against eight: the same sums, twice
//! the entries a fused multiply-add (a quarter less time on the
//! development machine, whose AVX-512 multiply-adds are the limit).

/// `J^T J` (`np x np`, column-major) into `out`, for `columns` holding `J`
/// column-major (`n` rows, `np` columns), if the CPU has AVX2 and FMA;
/// `false` (nothing written) otherwise. What the tests compare with:
/// training adds blocks of rows with [`add_upper`].
#[cfg(test)]
pub(crate) fn gram(columns: &[f64], n: usize, np: usize, out: &mut [f64]) -> bool {
    assert_eq!(out.len(), np * np);
    out.fill(0.0);
    if !add_upper(columns, n, np, out) {
        return false;
    }
    mirror(out, np);
    true
}

/// Adds the upper triangle of `J^T J` for the rows of `J` in `columns`
/// (column-major, `n` rows, `np` columns) to `out` (`np x np`,
/// column-major; entry `(a, b)`, `a <= b`, at `a + b * np`; entries below
/// the diagonal are left with anything, for [`mirror`] to overwrite), if
/// the CPU has AVX2 and FMA; `false` (nothing added) otherwise. Blocks of
/// rows added in turn give the bits of one call over all of them when
/// every block but the last has a multiple of [`CHUNK`] rows and the last
/// at least `CHUNK` (or is the only one): each entry is summed chunk by
/// chunk alike.
pub(crate) fn add_upper(columns: &[f64], n: usize, np: usize, out: &mut [f64]) -> bool {
    assert_eq!(columns.len(), n * np);
    assert_eq!(out.len(), np * np);
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx2") && has!("fma") {
            if has!("avx512f") {
                // SAFETY: the CPU has AVX-512F, AVX2 and FMA; the lengths
                // are checked above.
                unsafe { add_upper_avx512(columns, n, np, out) };
            } else {
                // SAFETY: the CPU has AVX2 and FMA; the lengths are
                // checked above.
                unsafe { add_upper_avx2(columns, n, np, out) };
            }
            return true;
        }
    }
    false
}

/// The lower triangle of `out` (`np x np`, column-major) from its upper.
pub(crate) fn mirror(out: &mut [f64], np: usize) {
    assert_eq!(out.len(), np * np);
    for b in 0..np {
        for a in b + 1..np {
            out[a + b * np] = out[b + a * np];
        }
    }
}

/// Columns of the left block, of the right block.
const LEFT: usize = 2;
const RIGHT: usize = 4;

/// # Safety
/// The CPU has AVX2 and FMA; `columns.len() == n * np`,
/// `out.len() == np * np`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_upper_avx2(columns: &[f64], n: usize, np: usize, out: &mut [f64]) {
    walk(n, np, LEFT, RIGHT, |at, na, nb| {
        // SAFETY: the walk's blocks lie within J and `out`; the CPU has
        // AVX2 and FMA.
        unsafe { narrow_block(columns, at, na, nb, out) }
    });
}

/// The one walk both paths make: the chunks of `n` rows (the last takes
/// what is left below two chunks), and in each the upper triangle's
/// blocks of `left` x `right` of the `np` columns (left from `a0`, right
/// from `b0 >= a0`), `block(at, na, nb)` for each with its numbers of left
/// and right columns.
#[inline(always)]
fn walk(
    n: usize,
    np: usize,
    left: usize,
    right: usize,
    mut block: impl FnMut(Block, usize, usize),
) {
    let mut k0 = 0;
    while k0 < n {
        let rows = if n - k0 < 2 * CHUNK { n - k0 } else { CHUNK };
        let mut a0 = 0;
        while a0 < np {
            let na = (np - a0).min(left);
            let mut b0 = a0;
            while b0 < np {
                let nb = (np - b0).min(right);
                let at = Block {
                    n,
                    np,
                    a0,
                    b0,
                    k0,
                    rows,
                };
                block(at, na, nb);
                b0 += right;
            }
            a0 += left;
        }
        k0 += rows;
    }
}

/// [`add_upper_avx2`] with AVX-512 registers, each holding two entries' four
/// lanes (two left columns against one right column in one fused
/// multiply-add): twice the entries an instruction, every entry summed
/// exactly as [`add_upper_avx2`] sums it, so the same bits (tested).
///
/// # Safety
/// The CPU has AVX-512F, AVX2 and FMA; `columns.len() == n * np`,
/// `out.len() == np * np`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn add_upper_avx512(columns: &[f64], n: usize, np: usize, out: &mut [f64]) {
    walk(n, np, WIDE_LEFT, WIDE_RIGHT, |at, na, nb| {
        // SAFETY: the walk's blocks lie within J and `out`; the CPU has
        // AVX-512F, AVX2 and FMA.
        unsafe {
            match (na, nb) {
                (4, 8) => wide_block::<8>(columns, at, out),
                (4, 7) => wide_block::<7>(columns, at, out),
                (4, 6) => wide_block::<6>(columns, at, out),
                (4, 5) => wide_block::<5>(columns, at, out),
                (4, 4) => wide_block::<4>(columns, at, out),
                (4, 3) => wide_block::<3>(columns, at, out),
                (4, 2) => wide_block::<2>(columns, at, out),
                (4, _) => wide_block::<1>(columns, at, out),
                _ => narrow_rest(columns, at, na, nb, out),
            }
        }
    });
}

/// Left columns of [`add_upper_avx512`]'s blocks (two registers of two), and
/// right ones: sixteen accumulators, so that a block's loads feed twice
/// [`add_upper_avx2`]'s entries per load (loads bound both).
const WIDE_LEFT: usize = 4;
const WIDE_RIGHT: usize = 8;

/// The last left columns (fewer than [`WIDE_LEFT`]) through
/// [`add_upper_avx2`]'s blocks.
///
/// # Safety
/// As [`block`]'s, for `na <= 3` left and `nb <= WIDE_RIGHT` right
/// columns.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn narrow_rest(columns: &[f64], at: Block, na: usize, nb: usize, out: &mut [f64]) {
    let (end, b_end) = (at.a0 + na, at.b0 + nb);
    let mut a0 = at.a0;
    while a0 < end {
        let mut b0 = at.b0;
        while b0 < b_end {
            let at = Block { a0, b0, ..at };
            // SAFETY: as this function's.
            unsafe {
                narrow_block(
                    columns,
                    at,
                    (end - a0).min(LEFT),
                    (b_end - b0).min(RIGHT),
                    out,
                )
            }
            b0 += RIGHT;
        }
        a0 += 2;
    }
}

/// [`block`] for four left columns and `NB` right ones: left columns
/// `a0, a0 + 1` in one register's halves, `a0 + 2, a0 + 3` in another's,
/// each right column's four rows in both halves of a third.
///
/// # Safety
/// The CPU has AVX-512F, AVX2 and FMA; `a0 + 4 <= np`, `b0 + NB <= np`,
/// `k0 + rows <= n`, `columns.len() == n * np`, `out.len() == np * np`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn wide_block<const NB: usize>(columns: &[f64], at: Block, out: &mut [f64]) {
    use std::arch::x86_64::*;
    let Block {
        np, a0, b0, rows, ..
    } = at;
    let (left, right) = at.columns::<4, NB>(columns);
    let n = rows;
    let quads = n / 4 * 4;
    // SAFETY: every load reads rows k..k + 4 <= quads <= rows of a slice
    // of `rows` values; the CPU has AVX-512F, AVX2 and FMA.
    unsafe {
        let mut acc = [[_mm512_setzero_pd(); NB]; 2];
        let mut k = 0;
        while k < quads {
            let x: [__m512d; 2] = std::array::from_fn(|p| {
                let lo = _mm256_loadu_pd(left[2 * p].as_ptr().add(k));
                let hi = _mm256_loadu_pd(left[2 * p + 1].as_ptr().add(k));
                _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(lo), hi)
            });
            for j in 0..NB {
                let y = _mm256_loadu_pd(right[j].as_ptr().add(k));
                let y = _mm512_broadcast_f64x4(y);
                for p in 0..2 {
                    acc[p][j] = _mm512_fmadd_pd(x[p], y, acc[p][j]);
                }
            }
            k += 4;
        }
        for p in 0..2 {
            for j in 0..NB {
                let halves = [
                    _mm512_castpd512_pd256(acc[p][j]),
                    _mm512_extractf64x4_pd::<1>(acc[p][j]),
                ];
                for (h, half) in halves.into_iter().enumerate() {
                    let i = 2 * p + h;
                    let mut lanes = [0.0; 4];
                    _mm256_storeu_pd(lanes.as_mut_ptr(), half);
                    let mut sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
                    for r in quads..n {
                        sum = left[i][r].mul_add(right[j][r], sum);
                    }
                    out[(a0 + i) + (b0 + j) * np] += sum;
                }
            }
        }
    }
}

/// Rows taken together: a chunk of every column stays in the core's
/// caches while each block of columns reads it (J of a large window is
/// tens of megabytes).
pub(crate) const CHUNK: usize = 512;

/// One block of [`add_upper_avx2`]'s walk: `na` (1 or 2) left columns
/// against `nb` (1 to 4) right ones.
///
/// # Safety
/// As [`block`]'s.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn narrow_block(columns: &[f64], at: Block, na: usize, nb: usize, out: &mut [f64]) {
    // SAFETY: as this function's.
    unsafe {
        match (na, nb) {
            (2, 4) => block::<2, 4>(columns, at, out),
            (2, 3) => block::<2, 3>(columns, at, out),
            (2, 2) => block::<2, 2>(columns, at, out),
            (2, _) => block::<2, 1>(columns, at, out),
            (_, 4) => block::<1, 4>(columns, at, out),
            (_, 3) => block::<1, 3>(columns, at, out),
            (_, 2) => block::<1, 2>(columns, at, out),
            _ => block::<1, 1>(columns, at, out),
        }
    }
}

/// Where a block lies: `n x np` Jacobian, left columns from `a0`, right
/// from `b0`, rows `k0..k0 + rows`.
#[derive(Clone, Copy)]
struct Block {
    n: usize,
    np: usize,
    a0: usize,
    b0: usize,
    k0: usize,
    rows: usize,
}

impl Block {
    /// The block's rows of its `NA` left and `NB` right columns of J
    /// (`columns`, column-major).
    fn columns<'a, const NA: usize, const NB: usize>(
        &self,
        columns: &'a [f64],
    ) -> ([&'a [f64]; NA], [&'a [f64]; NB]) {
        let Block {
            n,
            np,
            a0,
            b0,
            k0,
            rows,
        } = *self;
        debug_assert!(a0 + NA <= np && b0 + NB <= np && k0 + rows <= n && columns.len() == n * np);
        let rows_of = |c: usize| &columns[c * n + k0..c * n + k0 + rows];
        (
            std::array::from_fn(|i| rows_of(a0 + i)),
            std::array::from_fn(|j| rows_of(b0 + j)),
        )
    }
}

/// The dot products of columns `a0..a0 + NA` with `b0..b0 + NB` over
/// the block's rows, added to `out[a + b * np]`.
///
/// # Safety
/// The CPU has AVX2 and FMA; `a0 + NA <= np`, `b0 + NB <= np`,
/// `k0 + rows <= n`, `columns.len() == n * np`, `out.len() == np * np`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn block<const NA: usize, const NB: usize>(columns: &[f64], at: Block, out: &mut [f64]) {
    use std::arch::x86_64::*;
    let Block {
        np, a0, b0, rows, ..
    } = at;
    let (left, right) = at.columns::<NA, NB>(columns);
    let n = rows;
    let quads = n / 4 * 4;
    // SAFETY: every load reads rows k..k + 4 <= quads <= rows of a slice
    // of `rows` values; the CPU has AVX2 and FMA.
    unsafe {
        let mut acc = [[_mm256_setzero_pd(); NB]; NA];
        let mut k = 0;
        while k < quads {
            let x: [__m256d; NA] =
                std::array::from_fn(|i| _mm256_loadu_pd(left[i].as_ptr().add(k)));
            for j in 0..NB {
                let y = _mm256_loadu_pd(right[j].as_ptr().add(k));
                for i in 0..NA {
                    acc[i][j] = _mm256_fmadd_pd(x[i], y, acc[i][j]);
                }
            }
            k += 4;
        }
        for i in 0..NA {
            for j in 0..NB {
                let mut lanes = [0.0; 4];
                _mm256_storeu_pd(lanes.as_mut_ptr(), acc[i][j]);
                let mut sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
                for r in quads..n {
                    sum = left[i][r].mul_add(right[j][r], sum);
                }
                out[(a0 + i) + (b0 + j) * np] += sum;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Within rounding of the plain product, symmetric, and the same bits
    /// each time, for the shapes training uses and remainders of every
    /// size.
    #[test]
    fn is_the_product_within_rounding() {
        let mut rng = crate::rng::Rng::new(12);
        for (n, np) in [
            (1, 1),
            (3, 2),
            (7, 5),
            (64, 6),
            (961, 49),
            (2003, 37),
            (4000, 13),
            (5000, 9),
            (6100, 3),
        ] {
            let jac: Vec<f64> = (0..n * np)
                .map(|_| rng.normal() * 10f64.powf(rng.range(-3.0, 3.0)))
                .collect();
            let mut out = vec![f64::NAN; np * np];
            if !gram(&jac, n, np, &mut out) {
                return;
            }
            let mut again = vec![0.0; np * np];
            gram(&jac, n, np, &mut again);
            // Where the CPU has both, the AVX-512 path gives the AVX2
            // path's bits.
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx512f") {
                let mut narrow = vec![0.0; np * np];
                // SAFETY: the CPU has AVX-512F, so AVX2 and FMA (checked
                // by `gram` above, which returned true); lengths as asked.
                unsafe { add_upper_avx2(&jac, n, np, &mut narrow) };
                mirror(&mut narrow, np);
                for (a, b) in out.iter().zip(&narrow) {
                    assert_eq!(a.to_bits(), b.to_bits(), "{n} x {np}");
                }
            }
            // Blocks of rows added in turn, all but the last a multiple
            // of CHUNK rows, give one call's bits.
            for block in [CHUNK, 3 * CHUNK] {
                let mut blocked = vec![0.0; np * np];
                let mut k0 = 0;
                while k0 < n {
                    let rows = if n - k0 < block + CHUNK {
                        n - k0
                    } else {
                        block
                    };
                    let part: Vec<f64> = (0..np)
                        .flat_map(|c| jac[c * n + k0..c * n + k0 + rows].iter().copied())
                        .collect();
                    assert!(add_upper(&part, rows, np, &mut blocked));
                    k0 += rows;
                }
                mirror(&mut blocked, np);
                for (a, b) in out.iter().zip(&blocked) {
                    assert_eq!(a.to_bits(), b.to_bits(), "{n} x {np} by {block}");
                }
            }
            for a in 0..np {
                for b in 0..np {
                    let (x, y) = (&jac[a * n..(a + 1) * n], &jac[b * n..(b + 1) * n]);
                    let want: f64 = x.iter().zip(y).map(|(p, q)| p * q).sum();
                    let scale: f64 = x.iter().zip(y).map(|(p, q)| (p * q).abs()).sum();
                    let got = out[a + b * np];
                    assert!(
                        (got - want).abs() <= 1e-13 * scale,
                        "{n} x {np}, ({a}, {b})"
                    );
                    assert_eq!(got.to_bits(), out[b + a * np].to_bits());
                    assert_eq!(got.to_bits(), again[a + b * np].to_bits());
                }
            }
        }
    }
}
