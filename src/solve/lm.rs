//! Levenberg-Marquardt for weighted, regularised nonlinear least squares.
//!
//! The loss is `sum_i r_i(theta)^2 + sum_j decay_j theta_j^2`, where the
//! residuals `r_i` are already weighted (a row scale of `sqrt(weight) /
//! sigma` makes the data term count squared noise sigmas). The solver asks
//! a problem for two things through [`LeastSquares`], its residuals and
//! the Jacobian of its prediction, as rust-cv's `levenberg-marquardt`
//! crate does; any model that can say those gets the solver. A few dozen
//! parameters and thousands of rows are the textbook case for this method.

use std::ops::Range;

use nalgebra::{DMatrix, DVector};

/// A least-squares problem the solver can minimise.
pub(crate) trait LeastSquares {
    /// What evaluating the residuals leaves behind for the Jacobian at the
    /// same parameters (a network's hidden activations, say), so that an
    /// accepted step costs no second evaluation.
    type Cache;

    /// Number of residual rows.
    fn rows(&self) -> usize;

    /// A cache for [`LeastSquares::residuals`] to fill.
    fn cache(&self) -> Self::Cache;

    /// The weighted residuals `r = scale * (target - prediction)` at
    /// `theta` into `r`; returns `sum r^2`.
    fn residuals(&self, theta: &[f64], cache: &mut Self::Cache, r: &mut DVector<f64>) -> f64;

    /// Rows `rows` of the Jacobian of the weighted prediction, `scale * d
    /// prediction / d theta` (the negative of the residuals'), at the
    /// `theta` whose residuals filled `cache`, into `jac`: column-major,
    /// `rows.len()` rows and a column per parameter, every entry written
    /// (the buffer is reused and holds earlier values).
    fn jacobian(&self, theta: &[f64], cache: &Self::Cache, rows: Range<usize>, jac: &mut [f64]);
}

/// Rows of the Jacobian made and multiplied at a time: a block stays in
/// the core's cache from being written to being read, and the buffer is
/// small whatever the window (the 50 000-row fit of a large window needed
/// 20 MB for all of J). A multiple of the Gram chunk, so the normal
/// equations have the bits of one pass over all rows.
const BLOCK_ROWS: usize = 4 * super::gram::CHUNK;

/// Rows of the block from row `start` of `n`: the last block takes what is
/// left below a block and a chunk (see [`super::gram::add_upper`]).
fn block_rows(n: usize, start: usize) -> usize {
    if n - start < BLOCK_ROWS + super::gram::CHUNK {
        n - start
    } else {
        BLOCK_ROWS
    }
}

/// The solver stops when an accepted step lowers the loss by less than this
/// (units: one row's squared normalised residual).
const LOSS_TOLERANCE: f64 = 1e-2;

/// `sum_j decay_j theta_j^2`.
fn penalty(theta: &[f64], decay: &[f64]) -> f64 {
    theta.iter().zip(decay).map(|(t, d)| d * t * t).sum()
}

/// The normal equations' `J^T J` into `normal` and `J^T r` into `grad`
/// for `problem`'s Jacobian at `theta` (whose residuals `r` filled
/// `cache`), made a block of rows at a time in `scratch`: the block's
/// columns, then its residuals as one more column. Where the CPU has AVX2
/// and FMA both come from the Gram matrix of these `np + 1` columns
/// ([`super::gram`], its upper triangle: `J^T r` is its last column),
/// summed over the blocks into `product` (`(np + 1)^2` values): one pass
/// over the Jacobian. Else `J^T J` from [`blocked_product`] and `J^T r`
/// from [`products_in_order`], summed over the blocks.
#[allow(clippy::too_many_arguments)]
fn normal_equations<P: LeastSquares>(
    problem: &P,
    theta: &[f64],
    cache: &P::Cache,
    r: &[f64],
    scratch: &mut Vec<f64>,
    product: &mut [f64],
    normal: &mut DMatrix<f64>,
    grad: &mut DVector<f64>,
) {
    let (n, np) = (r.len(), theta.len());
    let m = np + 1;
    assert_eq!(product.len(), m * m);
    assert_eq!(normal.shape(), (np, np));
    assert_eq!(grad.len(), np);
    // (As slices: nalgebra's `fill` walks a matrix element by element, a
    // tenth of an iteration's own time outside the Gram kernel.)
    product.fill(0.0);
    normal.as_mut_slice().fill(0.0);
    grad.as_mut_slice().fill(0.0);
    let mut gram = true;
    let mut start = 0;
    while start < n {
        let rows = block_rows(n, start);
        if scratch.len() < rows * m {
            scratch.resize(rows * m, 0.0);
        }
        let columns = &mut scratch[..rows * m];
        let (jac, residuals) = columns.split_at_mut(rows * np);
        problem.jacobian(theta, cache, start..start + rows, jac);
        residuals.copy_from_slice(&r[start..start + rows]);
        gram = gram && super::gram::add_upper(columns, rows, m, product);
        if !gram {
            let (jac, residuals) = columns.split_at(rows * np);
            let mut part = DMatrix::zeros(np, np);
            blocked_product(jac, rows, np, &mut part);
            *normal += part;
            let mut part = DVector::zeros(np);
            products_in_order(jac, residuals, part.as_mut_slice());
            *grad += part;
        }
        start += rows;
    }
    if gram {
        super::gram::mirror(product, m);
        for j in 0..np {
            normal
                .column_mut(j)
                .copy_from_slice(&product[j * m..j * m + np]);
        }
        grad.copy_from_slice(&product[np * m..np * m + np]);
    }
}

/// `J^T J` through matrixmultiply's blocked product, three quarters of it
/// (the rest mirrored): bit for bit what `jac.transpose() * jac` gives
/// (tested). `columns` holds `J` column-major, `n > 0` rows.
fn blocked_product(columns: &[f64], n: usize, np: usize, normal: &mut DMatrix<f64>) {
    assert_eq!(columns.len(), n * np);
    // nalgebra multiplies through matrixmultiply above this size in every
    // dimension, column by column below it.
    const SMALL_DIM: usize = 5;
    if n > SMALL_DIM && np > SMALL_DIM {
        // J^T J is symmetric: the rows above `band` in full, below it only
        // from the diagonal on (three quarters of the products), the rest
        // mirrored. Each entry is the one the whole product gives: the
        // kernel sums every entry over the rows alike, whatever the block.
        let band = (np / 2).max(SMALL_DIM + 1).min(np);
        // SAFETY: the blocks lie within J (n x np) and C (np x np), see
        // `upper_product`.
        unsafe {
            upper_product(columns, n, np, normal.as_mut_slice(), 0, band, 0);
            if band < np {
                upper_product(columns, n, np, normal.as_mut_slice(), band, np - band, band);
            }
        }
        for j in 0..band {
            for i in band..np {
                normal[(i, j)] = normal[(j, i)];
            }
        }
    } else {
        for j in 0..np {
            let column_j = &columns[j * n..(j + 1) * n];
            products_in_order(columns, column_j, normal.column_mut(j).as_mut_slice());
        }
    }
}

/// Rows `row0..row0 + rows` of `J^T J`, from column `col0` on, into `c`
/// (`np x np`, column-major): `J^T` read through strides (row `j` of
/// `J^T` is column `j` of `J`: rows `n` apart, columns adjacent), the
/// product nalgebra asks of matrixmultiply, whose packing reads any layout
/// into the same panels for the same kernel.
///
/// # Safety
/// `columns` holds `J` column-major (`n * np` values, `n > 0`), `c` holds
/// `np * np`, `row0 + rows <= np` and `col0 <= np`.
unsafe fn upper_product(
    columns: &[f64],
    n: usize,
    np: usize,
    c: &mut [f64],
    row0: usize,
    rows: usize,
    col0: usize,
) {
    debug_assert!(columns.len() == n * np && c.len() == np * np);
    debug_assert!(row0 + rows <= np && col0 <= np);
    // SAFETY: A = rows row0.. of J^T, element (i, k) at (row0 + i) * n + k;
    // B = columns col0.. of J, (k, j) at k + (col0 + j) * n: both within
    // `columns`. C starts at (row0, col0) of `c`, (i, j) at row0 + i +
    // (col0 + j) * np, within `c`, its elements distinct; beta = 0, so C is
    // only written.
    unsafe {
        matrixmultiply::dgemm(
            rows,
            n,
            np - col0,
            1.0,
            columns.as_ptr().add(row0 * n),
            n as isize,
            1,
            columns.as_ptr().add(col0 * n),
            1,
            n as isize,
            0.0,
            c.as_mut_ptr().add(row0 + col0 * np),
            1,
            np as isize,
        );
    }
}

/// `out[j] = sum_k J[k, j] v[k]` for the columns of `J` (column-major,
/// `out.len()` columns of `v.len()` rows), each sum from its first product
/// on in the order of `k`, as nalgebra's matrix-vector product sums it;
/// eight columns at a time, so that eight independent sums are in flight.
fn products_in_order(columns: &[f64], v: &[f64], out: &mut [f64]) {
    let n = v.len();
    let done = out.len() / 8 * 8;
    let mut blocks = out.chunks_exact_mut(8);
    for (block, out) in (&mut blocks).enumerate() {
        let start = block * 8 * n;
        let c: [&[f64]; 8] = std::array::from_fn(|w| &columns[start + w * n..start + (w + 1) * n]);
        let mut sums: [f64; 8] = std::array::from_fn(|w| c[w][0] * v[0]);
        for k in 1..n {
            let vk = v[k];
            for w in 0..8 {
                sums[w] += c[w][k] * vk;
            }
        }
        out.copy_from_slice(&sums);
    }
    for (j, out) in blocks.into_remainder().iter_mut().enumerate() {
        let c = &columns[(done + j) * n..(done + j + 1) * n];
        let mut sum = c[0] * v[0];
        for (&ck, &vk) in c.iter().zip(v).skip(1) {
            sum += ck * vk;
        }
        *out = sum;
    }
}

/// Minimises the loss of `problem` from `theta` in at most
/// `max_iterations` accepted or failed outer steps. Returns the final loss
/// and the iterations taken.
pub(crate) fn levenberg_marquardt<P: LeastSquares>(
    problem: &P,
    theta: &mut [f64],
    decay: &[f64],
    max_iterations: usize,
    scratch: &mut Vec<f64>,
) -> (f64, usize) {
    levenberg_marquardt_within(problem, theta, decay, max_iterations, SETTLED, scratch)
}

/// A step gaining less than this fraction of the loss ends a fit (with
/// [`LOSS_TOLERANCE`]).
const SETTLED: f64 = 1e-4;

/// [`levenberg_marquardt`], stopping once a step gains less than
/// `loss_fraction` of the loss: for refits that only estimate an error
/// (a cross-validation fold), which need not settle as far. `scratch`
/// holds a block of the Jacobian and its residuals: a buffer the caller
/// keeps between fits, so that each fit does not allocate and clear it
/// again.
pub(crate) fn levenberg_marquardt_within<P: LeastSquares>(
    problem: &P,
    theta: &mut [f64],
    decay: &[f64],
    max_iterations: usize,
    loss_fraction: f64,
    scratch: &mut Vec<f64>,
) -> (f64, usize) {
    let n = problem.rows();
    let np = theta.len();
    let mut product = vec![0.0; (np + 1) * (np + 1)];
    let mut r = DVector::<f64>::zeros(n);
    let mut cache = problem.cache();
    let mut r_trial = DVector::<f64>::zeros(n);
    let mut cache_trial = problem.cache();
    let mut loss = problem.residuals(theta, &mut cache, &mut r) + penalty(theta, decay);
    let mut mu = 1e-3;
    let mut nu = 2.0;
    let mut trial = vec![0.0; np];
    let mut normal = DMatrix::<f64>::zeros(np, np);
    let mut grad = DVector::<f64>::zeros(np);
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        // J^T J: most of the cost of an iteration.
        normal_equations(
            problem,
            theta,
            &cache,
            r.as_slice(),
            scratch,
            &mut product,
            &mut normal,
            &mut grad,
        );
        for j in 0..np {
            normal[(j, j)] += decay[j];
            grad[j] -= decay[j] * theta[j];
        }
        // Nielsen's damping update: shrink mu by how well the quadratic model
        // predicted the gain, grow it geometrically on a failed step.
        let mut accepted = None;
        while mu < 1e12 {
            let mut damped = normal.clone();
            for j in 0..np {
                damped[(j, j)] += mu * (normal[(j, j)] + 1e-12);
            }
            let Some(ch) = damped.cholesky() else {
                mu *= nu;
                nu *= 2.0;
                continue;
            };
            let step = ch.solve(&grad);
            let mut predicted = 0.0;
            for j in 0..np {
                trial[j] = theta[j] + step[j];
                predicted += step[j] * (grad[j] + mu * (normal[(j, j)] + 1e-12) * step[j]);
            }
            let trial_loss =
                problem.residuals(&trial, &mut cache_trial, &mut r_trial) + penalty(&trial, decay);
            if trial_loss.is_finite() && trial_loss < loss {
                let rho = (loss - trial_loss) / predicted.max(f64::MIN_POSITIVE);
                mu *= (1.0 / 3.0f64).max(1.0 - (2.0 * rho - 1.0).powi(3));
                mu = mu.max(1e-12);
                nu = 2.0;
                accepted = Some(trial_loss);
                break;
            }
            mu *= nu;
            nu *= 2.0;
        }
        let Some(new_loss) = accepted else { break };
        theta.copy_from_slice(&trial);
        std::mem::swap(&mut cache, &mut cache_trial);
        std::mem::swap(&mut r, &mut r_trial);
        let improvement = loss - new_loss;
        loss = new_loss;
        // The data term is in units of squared noise sigmas: once a step
        // gains less than a hundredth of one, or a ten-thousandth of the
        // loss (far below the loss's own sampling noise of about
        // sqrt(2 n)), the fit has settled.
        if improvement < LOSS_TOLERANCE.max(loss_fraction * loss) {
            break;
        }
    }
    (loss, iterations)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `y = a * exp(b x)`, a problem that is not a network, its rows scaled
    /// by `1 / sigma` for a noise scale of 1e-4.
    const SCALE: f64 = 1e4;
    struct Exponential {
        x: Vec<f64>,
        y: Vec<f64>,
    }

    impl LeastSquares for Exponential {
        type Cache = ();
        fn rows(&self) -> usize {
            self.x.len()
        }
        fn cache(&self) {}
        fn residuals(&self, t: &[f64], _: &mut (), r: &mut DVector<f64>) -> f64 {
            let mut sum = 0.0;
            for i in 0..self.x.len() {
                r[i] = SCALE * (self.y[i] - t[0] * (t[1] * self.x[i]).exp());
                sum += r[i] * r[i];
            }
            sum
        }
        fn jacobian(&self, t: &[f64], _: &(), rows: Range<usize>, jac: &mut [f64]) {
            let m = rows.len();
            for (j, i) in rows.enumerate() {
                let e = (t[1] * self.x[i]).exp();
                jac[j] = SCALE * e;
                jac[m + j] = SCALE * t[0] * self.x[i] * e;
            }
        }
    }

    /// A Jacobian given whole, as a problem hands it out.
    struct Given(DMatrix<f64>);

    impl LeastSquares for Given {
        type Cache = ();
        fn rows(&self) -> usize {
            self.0.nrows()
        }
        fn cache(&self) {}
        fn residuals(&self, _: &[f64], _: &mut (), _: &mut DVector<f64>) -> f64 {
            unreachable!()
        }
        fn jacobian(&self, _: &[f64], _: &(), rows: Range<usize>, jac: &mut [f64]) {
            let m = rows.len();
            for c in 0..self.0.ncols() {
                for (j, i) in rows.clone().enumerate() {
                    jac[c * m + j] = self.0[(i, c)];
                }
            }
        }
    }

    /// The normal equations without the transposed copy: the blocked
    /// product and the ordered products give the bits of `J^T J` and `J^T
    /// r` with it, the normal equations their values within rounding (to
    /// the bit where the CPU lacks AVX2), for the shapes training uses (a
    /// network's 49 weights, small problems that skip the blocked product,
    /// row counts that are not multiples of a block) and values of every
    /// sign and scale.
    #[test]
    fn normal_equations_are_the_products_of_the_transpose() {
        let mut rng = crate::rng::Rng::new(11);
        for (n, np) in [
            (1, 1),
            (7, 2),
            (50, 5),
            (64, 6),
            (960, 49),
            (2001, 49),
            (4000, 13),
            (9000, 7),
        ] {
            let jac = DMatrix::from_fn(n, np, |_, _| {
                rng.normal() * 10f64.powf(rng.range(-3.0, 3.0))
            });
            let r = DVector::from_fn(n, |_, _| rng.normal() * 100.0);
            let jt = jac.transpose();
            let (want_normal, want_grad) = (&jt * &jac, &jt * &r);
            let mut normal = DMatrix::from_element(np, np, f64::NAN);
            let mut grad = DVector::from_element(np, f64::NAN);
            blocked_product(jac.as_slice(), n, np, &mut normal);
            for (a, b) in normal.iter().zip(want_normal.iter()) {
                assert_eq!(a.to_bits(), b.to_bits(), "J^T J, {n} x {np}");
            }
            products_in_order(jac.as_slice(), r.as_slice(), grad.as_mut_slice());
            for (a, b) in grad.iter().zip(want_grad.iter()) {
                assert_eq!(a.to_bits(), b.to_bits(), "J^T r, {n} x {np}");
            }
            let columns: Vec<f64> = jac.iter().chain(r.iter()).copied().collect();
            let mut product = vec![f64::NAN; (np + 1) * (np + 1)];
            let theta = vec![0.0; np];
            let mut scratch = Vec::new();
            let problem = Given(jac.clone());
            normal_equations(
                &problem,
                &theta,
                &(),
                r.as_slice(),
                &mut scratch,
                &mut product,
                &mut normal,
                &mut grad,
            );
            // Made by blocks of rows, the products are those of one pass
            // over the whole matrix, to the bit.
            let mut whole = vec![0.0; (np + 1) * (np + 1)];
            if super::super::gram::gram(&columns, n, np + 1, &mut whole) {
                for j in 0..np {
                    for i in 0..np {
                        assert_eq!(normal[(i, j)].to_bits(), whole[i + j * (np + 1)].to_bits());
                    }
                    assert_eq!(grad[j].to_bits(), whole[j + np * (np + 1)].to_bits());
                }
            }
            assert!(scratch.len() <= (BLOCK_ROWS + super::super::gram::CHUNK) * (np + 1));
            let scale = jac.abs().transpose() * jac.abs();
            for ((a, b), s) in normal.iter().zip(want_normal.iter()).zip(scale.iter()) {
                assert!((a - b).abs() <= 1e-13 * s, "J^T J, {n} x {np}");
            }
            let scale = jac.abs().transpose() * r.abs();
            for ((a, b), s) in grad.iter().zip(want_grad.iter()).zip(scale.iter()) {
                assert!((a - b).abs() <= 1e-13 * s, "J^T r, {n} x {np}");
            }
        }
    }

    #[test]
    fn fits_a_problem_that_is_not_a_network() {
        let x: Vec<f64> = (0..50).map(|i| i as f64 * 0.05).collect();
        let y = x.iter().map(|x| 2.5 * (-1.3 * x).exp()).collect();
        let p = Exponential { x, y };
        let mut theta = [1.0, 0.0];
        let (loss, its) = levenberg_marquardt(&p, &mut theta, &[0.0, 0.0], 200, &mut Vec::new());
        // In squared noise sigmas: settled well inside the noise.
        assert!(loss < 1.0, "loss {loss}");
        assert!(its > 1);
        assert!(
            (theta[0] - 2.5).abs() < 1e-6 && (theta[1] + 1.3).abs() < 1e-6,
            "{theta:?}"
        );
    }
}
