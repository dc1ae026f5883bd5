//! How well reported accuracies cover the errors, shared by the tests that
//! check them on simulated and real drives.

/// The fractions of `(absolute error, reported accuracy)` pairs whose
/// error lies within the accuracy, and within twice it.
pub fn coverage(pairs: impl IntoIterator<Item = (f64, f64)>) -> (f64, f64) {
    let (mut within, mut within2, mut n) = (0usize, 0usize, 0usize);
    for (error, accuracy) in pairs {
        within += usize::from(error <= accuracy);
        within2 += usize::from(error <= 2.0 * accuracy);
        n += 1;
    }
    let n = n.max(1) as f64;
    (within as f64 / n, within2 as f64 / n)
}
