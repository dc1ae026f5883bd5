//! The samples a model's solve sees in a large window: every k-th, the
//! same for every model kind and for the robust stages that start them.

/// Most samples a model's solve sees: beyond it the samples at every
/// [`fit_stride`]-th index carry the fit. A network's few dozen weights or
/// a series' 65 coefficients gain nothing measurable from more, and the
/// Jacobian of ten million samples would need gigabytes; robust weights are
/// still set for every sample.
const FIT_SAMPLES: usize = 50_000;

/// The stride of the samples a model's solve sees in a window of `len`:
/// indices `0, k, 2k, ...` (those still weighted), the same for every
/// model kind, so that a field model's linear fit and its network see the
/// same samples and the reweighting knows which ones move the fit.
pub(crate) fn fit_stride(len: usize) -> usize {
    len.div_ceil(FIT_SAMPLES).max(1)
}

/// The indices a model's solve sees in a window of `len` at reweighting
/// round `round`: every [`fit_stride`]-th, from `round` modulo the stride
/// on (all of them in a window of at most `FIT_SAMPLES`). Each round of a
/// large window's reweighting refits on the next of these subsets, so
/// that the fit, warm-started round after round, comes to rest on several
/// of them rather than on one.
pub(crate) fn fit_indices(len: usize, round: usize) -> std::iter::StepBy<std::ops::Range<usize>> {
    let k = fit_stride(len);
    ((round % k).min(len)..len).step_by(k)
}
