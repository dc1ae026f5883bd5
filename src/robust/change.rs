//! A change of the vehicle's magnetic signature during the window (a device
//! switched on, equipment moved), found by fitting each stretch on its own:
//! split the window in an older and a newest stretch, each covering enough
//! headings to fix a model of its own; at a change each stretch's model
//! explains it to the noise, while one model for the whole window misses
//! either by far more, at every heading. The split may lie anywhere in the
//! window, so a change is found while the newer samples are a minority and
//! still when they are the majority, and it is placed to the sample. A
//! passing disturbance covers too few headings to fix a model of its own,
//! and a slow drift misses by too little.
//!
//! The search is written once over [`Stretches`]: the field models fit each
//! stretch's hard and soft iron ([`crate::field::change_point`]), the
//! heading models each stretch's deviation curve
//! ([`super::deviation_change`]).
//!
//! The rejection-based test ([`super::regime`]) sees a change only while
//! the older samples outvote the newer at their headings; a flexible model
//! bends towards the newer ones and rejects older ones instead, and the
//! change goes unseen until the window has turned over.

use std::ops::Range;

use super::{mad_sigma, tukey_weight, TUKEY_C};
use crate::coverage::largest_gap_deg;

/// Either stretch must span this much reference heading (degrees) to fix
/// a model of its own.
const MIN_SPAN_DEG: f64 = 270.0;
/// Fewest kept samples either stretch needs for a model of its own, and
/// the least share of the window the newest stretch holds.
const MIN_SAMPLES: usize = 60;
const MIN_SHARE: f64 = 0.05;
/// Each stretch's own robust fit must keep this share of its samples at
/// least: a passing disturbance is a few percent of a stretch, while a
/// stretch that straddles the change would keep only its majority regime.
const MIN_KEPT_SHARE: f64 = 0.8;
/// Reweighting rounds of each stretch's own fit (Tukey weights on its own
/// residuals), from plain least squares.
const ROUNDS: usize = 2;
/// Floor of a stretch's noise scale, radians.
const SIGMA_FLOOR: f64 = 1e-3;
/// Candidate change points: every `1 / GRID` of the window, wherever both
/// stretches fix a model of their own; the best is then placed to the
/// sample ([`refine`]).
const GRID: usize = 40;
/// How far from the best candidate, in grid steps, the change is placed:
/// a stretch's own robust fit rejects the few samples of the other regime
/// it holds, so candidates a little past the change score as well as the
/// change itself.
const REACH: usize = 4;
/// One model for the whole window must miss a stretch by this many times
/// the RMS of either stretch's own fit, and by `MIN_MISS` radians (about 2
/// degrees) at least: a stretch that is itself a mixture fits itself
/// badly, and a slow drift misses by too little.
const RATIO: f64 = 3.0;
const MIN_MISS: f64 = 0.035;
/// Most samples the candidates are scored on: a longer window (ten minutes
/// of a 40 Hz sensor are 24 000) is thinned evenly to this many at most,
/// so that the search costs what a window of this size costs, while the
/// change is still placed on every sample. Neighbouring samples of a fast
/// sensor repeat each other's heading.
const MAX_SCORED: usize = 2400;

/// A window's samples as the search sees them: what a stretch's model is,
/// how it is fitted and how far it misses a sample.
pub(crate) trait Stretches: Sized {
    /// One stretch's fitted model.
    type Fit;
    /// Samples in the window, oldest first.
    fn len(&self) -> usize;
    /// Sample `i`'s reference heading, radians.
    fn reference_rad(&self, i: usize) -> f64;
    /// The heading error of `fit` at sample `i`, radians.
    fn residual(&self, fit: &Self::Fit, i: usize) -> f64;
    /// The weighted least-squares fits of the samples before `since` and
    /// from it on (a weight of 0 leaves a sample out), if both fit.
    fn fit_stretches(&self, since: usize, weights: &[f64]) -> Option<[Self::Fit; 2]>;
    /// One weighted least-squares fit of the whole window.
    fn fit_window(&self, weights: &[f64]) -> Option<Self::Fit>;
    /// Every `every`-th sample, in the same model form.
    fn thinned(&self, every: usize) -> Self;
}

/// The index (oldest first) of the first sample of a newest stretch whose
/// model differs from the older samples', if there is one: the candidate
/// where one model for the whole window misses them most, relative to
/// their own fits, placed to the sample. The older stretch may be the
/// larger or the smaller: a change is found while it is in the window,
/// whether the newer samples are still outvoted or already the majority.
/// Each stretch is fitted robustly on its own: the whole window's fit
/// rejects whichever regime is the minority, and cannot say which samples
/// are disturbed.
pub(crate) fn change_point<S: Stretches>(window: &S) -> Option<usize> {
    let n = window.len();
    let every = n.div_ceil(MAX_SCORED).max(1);
    // The candidates are scored on the thinned window, the change placed
    // on every sample.
    let thinned;
    let scored = if every > 1 {
        thinned = window.thinned(every);
        &thinned
    } else {
        window
    };
    let m = scored.len();
    let step = (m / GRID).max(1);
    let lowest = (MIN_SHARE * m as f64).round() as usize;
    let mut best: Option<(f64, Fits<S::Fit>)> = None;
    for since in (step..m).step_by(step).filter(|&k| m - k >= lowest) {
        let Some(fits) = robust_fits(scored, since) else {
            continue;
        };
        if let Some(ratio) = ratio(scored, &fits) {
            if best.as_ref().is_none_or(|(r, _)| ratio > *r) {
                best = Some((ratio, fits));
            }
        }
    }
    let (_, fits) = best?;
    let since = fits.since * every;
    let placed = refine(
        window,
        &fits,
        noise(scored, &fits),
        since,
        REACH * step * every,
    );
    // Placed to the sample, the change must still stand on its own.
    match robust_fits(window, placed) {
        Some(at) if ratio(window, &at).is_some() => Some(placed),
        _ => Some(since),
    }
}

/// The fits of the stretches before and from `since`, and the weights
/// their own reweighting gave the samples (0 = rejected).
struct Fits<F> {
    since: usize,
    older: F,
    newest: F,
    weights: Vec<f64>,
}

impl<F> Fits<F> {
    fn kept(&self, range: Range<usize>) -> impl Iterator<Item = usize> + '_ {
        range.filter(|&i| self.weights[i] > 0.0)
    }
}

/// The RMS heading error of `fit` over the samples of `range` that `f`
/// kept.
fn rms<S: Stretches>(s: &S, f: &Fits<S::Fit>, fit: &S::Fit, range: Range<usize>) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for i in f.kept(range) {
        sum += s.residual(fit, i).powi(2);
        count += 1;
    }
    (sum / count.max(1) as f64).sqrt()
}

/// The noise of the stretches' own fits: the larger RMS of the two,
/// radians, at least `SIGMA_FLOOR`.
fn noise<S: Stretches>(s: &S, f: &Fits<S::Fit>) -> f64 {
    rms(s, f, &f.older, 0..f.since)
        .max(rms(s, f, &f.newest, f.since..s.len()))
        .max(SIGMA_FLOOR)
}

/// Whether the samples of `range` kept by `weights` fix a model.
fn fixes<S: Stretches>(s: &S, range: Range<usize>, weights: &[f64]) -> bool {
    let len = range.len();
    let kept: Vec<f64> = range
        .filter(|&i| weights[i] > 0.0)
        .map(|i| s.reference_rad(i).to_degrees())
        .collect();
    kept.len() >= MIN_SAMPLES
        && kept.len() as f64 >= MIN_KEPT_SHARE * len as f64
        && 360.0 - largest_gap_deg(kept) >= MIN_SPAN_DEG
}

/// Both stretches' robust fits, where each fixes a model of its own.
fn robust_fits<S: Stretches>(s: &S, since: usize) -> Option<Fits<S::Fit>> {
    let n = s.len();
    let mut weights = vec![1.0; n];
    let both_fix = |w: &[f64]| fixes(s, 0..since, w) && fixes(s, since..n, w);
    if !both_fix(&weights) {
        return None;
    }
    let fit = |weights: Vec<f64>| {
        let [older, newest] = s.fit_stretches(since, &weights)?;
        Some(Fits {
            since,
            older,
            newest,
            weights,
        })
    };
    let mut fits = fit(weights.clone())?;
    for _ in 0..ROUNDS {
        for (range, model) in [(0..since, &fits.older), (since..n, &fits.newest)] {
            let r: Vec<f64> = range.clone().map(|i| s.residual(model, i)).collect();
            let sigma = mad_sigma(&r, SIGMA_FLOOR);
            for (i, r) in range.zip(r) {
                weights[i] = tukey_weight(r / sigma, TUKEY_C);
            }
        }
        if !both_fix(&weights) {
            return None;
        }
        fits = fit(weights.clone())?;
    }
    Some(fits)
}

/// How many times one model for the whole window misses either stretch by
/// more than the stretches' own models miss themselves, if that is a
/// change. The one model is fitted to the samples both stretches kept: at
/// a change it is a compromise that misses the minority regime (or both,
/// evenly split). Scoring a stretch's own fit on the other stretch instead
/// would take what a stretch of a turn or two does not fix (a car's tilt
/// terms) for a change: the whole window fixes it better.
fn ratio<S: Stretches>(s: &S, f: &Fits<S::Fit>) -> Option<f64> {
    let n = s.len();
    let (older, newest) = (0..f.since, f.since..n);
    let one = s.fit_window(&f.weights)?;
    let own = rms(s, f, &f.newest, newest.clone()).max(rms(s, f, &f.older, older.clone()));
    let miss = rms(s, f, &one, newest).max(rms(s, f, &one, older));
    (miss > RATIO * own && miss > MIN_MISS).then(|| miss / own.max(1e-9))
}

/// The change point near `since` (within `reach` samples) that the two
/// fits of `f` place best: least squares, the older fit's squared errors
/// before it plus the newest fit's from it on, the latest of equals. Every
/// sample counts, the stretches' own rejections too (a sample of the other
/// regime is what a stretch that straddles the change rejects), each error
/// clipped at Tukey's limit of the stretches' noise `sigma` so that a
/// passing disturbance, which neither fit explains, weighs nothing.
fn refine<S: Stretches>(s: &S, f: &Fits<S::Fit>, sigma: f64, since: usize, reach: usize) -> usize {
    let n = s.len();
    let clip = (TUKEY_C * sigma).powi(2);
    let (lo, hi) = (since.saturating_sub(reach), (since + reach).min(n));
    // The cost at `k` less the cost at `lo`: moving the change past a
    // sample trades its newest-fit error for its older-fit error.
    let (mut cost, mut best) = (0.0, (0.0, lo));
    for k in lo..hi {
        let error = |fit: &S::Fit| s.residual(fit, k).powi(2).min(clip);
        cost += error(&f.older) - error(&f.newest);
        if cost <= best.0 {
            best = (cost, k + 1);
        }
    }
    best.1
}
