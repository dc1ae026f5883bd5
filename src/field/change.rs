//! A change of the sensor's field during the window (a device switched on,
//! equipment moved), found from the field itself: split the window in an
//! older and a newest stretch, each covering enough headings to fix a
//! field of its own; at a change each stretch's hard and soft iron explain
//! it to the noise, while either misses the other by far more, at every
//! heading. The split may lie anywhere in the window, so a change is found
//! while the newer samples are a minority and still when they are the
//! majority, and it is placed to the sample. A passing disturbance covers
//! too few headings to fix a field of its own, and a slow drift misses by
//! too little.
//!
//! The rejection-based test ([`crate::robust::regime`]) sees a change only
//! while the older samples outvote the newer at their headings; a flexible
//! model bends towards the newer ones and rejects older ones instead, and
//! the change goes unseen until the window has turned over.

use std::ops::Range;

use nalgebra::DVector;

use super::levelled::{tilt_terms_of, NormalEquations};
use super::{LevelledFieldModel, SensorField, Variant};
use crate::angle::wrap_pi;
use crate::coverage::largest_gap_deg;
use crate::robust::{mad_sigma, tukey_weight, TUKEY_C};
use crate::samples::FieldReading;

/// Either stretch must span this much reference heading (degrees) to fix
/// a field of its own.
const MIN_SPAN_DEG: f64 = 270.0;
/// Fewest kept samples either stretch needs for a field of its own, and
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
/// stretches fix a field of their own; the best is then placed to the
/// sample ([`refine`]).
const GRID: usize = 40;
/// How far from the best candidate, in grid steps, the change is placed:
/// a stretch's own robust fit rejects the few samples of the other regime
/// it holds, so candidates a little past the change score as well as the
/// change itself.
const REACH: usize = 4;
/// One field for the whole window must miss a stretch by this many times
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

/// The index (oldest first) of the first sample of a newest stretch whose
/// field differs from the older samples', if there is one: the candidate
/// where one field for the whole window misses them most, relative to their
/// own fits, placed to the sample. The older stretch may be the larger or
/// the smaller: a change is found while it is in the window, whether the
/// newer samples are still outvoted or already the majority. Each stretch
/// is fitted robustly on its own: the whole window's fit rejects whichever
/// regime is the minority, and cannot say which samples are disturbed.
pub(crate) fn change_point(readings: &[FieldReading], psi: &[f64]) -> Option<usize> {
    let n = readings.len();
    let every = n.div_ceil(MAX_SCORED).max(1);
    let window = Split::new(readings.to_vec(), psi.to_vec(), None);
    // The candidates are scored on the thinned window, the change placed
    // on every sample.
    let thinned;
    let scored = if every > 1 {
        thinned = Split::new(
            readings.iter().step_by(every).copied().collect(),
            psi.iter().step_by(every).copied().collect(),
            Some(window.variant),
        );
        &thinned
    } else {
        &window
    };
    let m = scored.readings.len();
    let step = (m / GRID).max(1);
    let lowest = (MIN_SHARE * m as f64).round() as usize;
    let mut best: Option<(f64, Fits)> = None;
    for since in (step..m).step_by(step).filter(|&k| m - k >= lowest) {
        let Some(fits) = scored.fits(since) else {
            continue;
        };
        if let Some(ratio) = scored.ratio(&fits) {
            if best.as_ref().is_none_or(|(r, _)| ratio > *r) {
                best = Some((ratio, fits));
            }
        }
    }
    let (_, fits) = best?;
    let since = fits.since * every;
    let placed = refine(
        &window,
        &fits,
        scored.noise(&fits),
        since,
        REACH * step * every,
    );
    // Placed to the sample, the change must still stand on its own.
    match window.fits(placed) {
        Some(at) if window.ratio(&at).is_some() => Some(placed),
        _ => Some(since),
    }
}

/// The window's samples, to be split into an older and a newest stretch.
struct Split {
    readings: Vec<FieldReading>,
    psi: Vec<f64>,
    variant: Variant,
    /// Each reading's tilt terms.
    tilt: Vec<[f64; 2]>,
}

/// The fits of the stretches before and from `since`, and the weights
/// their own reweighting gave the samples (0 = rejected).
struct Fits {
    since: usize,
    older: SensorField,
    newest: SensorField,
    weights: Vec<f64>,
}

impl Fits {
    fn kept(&self, range: Range<usize>) -> impl Iterator<Item = usize> + '_ {
        range.filter(|&i| self.weights[i] > 0.0)
    }
}

impl Split {
    /// The samples with their tilt terms, in the field form `variant` (by
    /// default the one their tilts call for).
    fn new(readings: Vec<FieldReading>, psi: Vec<f64>, variant: Option<Variant>) -> Self {
        let tilt: Vec<[f64; 2]> = readings
            .iter()
            .map(|r| super::tilt_terms(r.roll_deg, r.pitch_deg))
            .collect();
        Split {
            variant: variant.unwrap_or_else(|| Variant::for_tilt(&tilt)),
            readings,
            psi,
            tilt,
        }
    }

    /// The noise of the stretches' own fits: the larger RMS of the two,
    /// radians, at least `SIGMA_FLOOR`.
    fn noise(&self, f: &Fits) -> f64 {
        let n = self.readings.len();
        self.rms(f, &f.older, 0..f.since)
            .max(self.rms(f, &f.newest, f.since..n))
            .max(SIGMA_FLOOR)
    }

    /// The heading error of `model` at sample `i`, radians.
    fn residual(&self, model: &SensorField, i: usize) -> f64 {
        wrap_pi(self.psi[i] - model.heading_rad(&self.readings[i]))
    }

    /// The RMS heading error of `model` over the kept samples of `range`.
    fn rms(&self, f: &Fits, model: &SensorField, range: Range<usize>) -> f64 {
        let (mut sum, mut count) = (0.0, 0usize);
        for i in f.kept(range) {
            sum += self.residual(model, i).powi(2);
            count += 1;
        }
        (sum / count.max(1) as f64).sqrt()
    }

    /// Whether the samples of `range` kept by `weights` fix a field.
    fn fixes(&self, range: Range<usize>, weights: &[f64]) -> bool {
        let len = range.len();
        let kept: Vec<f64> = range
            .filter(|&i| weights[i] > 0.0)
            .map(|i| self.psi[i].to_degrees())
            .collect();
        kept.len() >= MIN_SAMPLES
            && kept.len() as f64 >= MIN_KEPT_SHARE * len as f64
            && 360.0 - largest_gap_deg(kept) >= MIN_SPAN_DEG
    }

    /// Both stretches' robust fits, where each fixes a field of its own.
    fn fits(&self, since: usize) -> Option<Fits> {
        let n = self.readings.len();
        let mut weights = vec![1.0; n];
        if !self.fixes(0..since, &weights) || !self.fixes(since..n, &weights) {
            return None;
        }
        let mut fits = self.fit(since, weights.clone())?;
        for _ in 0..ROUNDS {
            for (range, model) in [(0..since, fits.older), (since..n, fits.newest)] {
                let r: Vec<f64> = range.clone().map(|i| self.residual(&model, i)).collect();
                let sigma = mad_sigma(&r, SIGMA_FLOOR);
                for (i, r) in range.zip(r) {
                    weights[i] = tukey_weight(r / sigma, TUKEY_C);
                }
            }
            if !self.fixes(0..since, &weights) || !self.fixes(since..n, &weights) {
                return None;
            }
            fits = self.fit(since, weights.clone())?;
        }
        Some(fits)
    }

    /// Both stretches' weighted least-squares fits.
    fn fit(&self, since: usize, weights: Vec<f64>) -> Option<Fits> {
        if let Variant::Levelled { tilt } = self.variant {
            if tilt.iter().any(|&t| t) {
                return self.levelled_with_common_tilt(since, tilt, weights);
            }
        }
        let fit = |range: Range<usize>| {
            SensorField::fit(
                self.variant,
                range.map(|i| (self.readings[i], self.psi[i], weights[i])),
            )
        };
        Some(Fits {
            since,
            older: fit(0..since)?,
            newest: fit(since..self.readings.len())?,
            weights,
        })
    }

    /// Both stretches' levelled fields `m_h = P u(psi) + q + K t` with
    /// their own `P` and `q` and one `K`, by weighted least squares: a
    /// change of the hard iron moves `q` (and the soft iron `P`), not how
    /// the tilt moves the field, and a stretch of a turn or two sees too
    /// little of the tilt (a car's rolls and pitches last minutes) to fix
    /// `K` alone: fitted apart, each stretch's `K` would miss the other's
    /// tilts without any change.
    fn levelled_with_common_tilt(
        &self,
        since: usize,
        tilt: [bool; 2],
        weights: Vec<f64>,
    ) -> Option<Fits> {
        let columns: Vec<usize> = (0..2).filter(|&j| tilt[j]).collect();
        let np = 6 + columns.len();
        let mut normal = NormalEquations::new(np);
        let mut a = DVector::<f64>::zeros(np);
        for (i, &w) in weights.iter().enumerate() {
            if w == 0.0 {
                continue;
            }
            let (s, c) = self.psi[i].sin_cos();
            let o = if i < since { 0 } else { 3 };
            a.fill(0.0);
            a[o] = c;
            a[o + 1] = s;
            a[o + 2] = 1.0;
            for (k, &j) in columns.iter().enumerate() {
                a[6 + k] = self.tilt[i][j];
            }
            let m = self.readings[i].levelled;
            normal.add(&a, w, [m.x, m.y]);
        }
        let (x, y) = normal.solve()?;
        let k = tilt_terms_of(&x, &y, &columns, 6);
        let stretch = |o: usize| {
            let model = LevelledFieldModel {
                p: [x[o], x[o + 1], y[o], y[o + 1]],
                q: [x[o + 2], y[o + 2]],
                k,
            };
            model.validate().ok().map(|_| SensorField::Levelled(model))
        };
        Some(Fits {
            since,
            older: stretch(0)?,
            newest: stretch(3)?,
            weights,
        })
    }

    /// How many times one field for the whole window misses either
    /// stretch by more than the stretches' own fields miss themselves, if
    /// that is a change. The one field is fitted to the samples both
    /// stretches kept: at a change it is a compromise that misses the
    /// minority regime (or both, evenly split). Scoring a stretch's own
    /// fit on the other stretch instead would take a tilt the stretches'
    /// few minutes do not fix (`K`) for a change: the whole window fixes
    /// it better.
    fn ratio(&self, f: &Fits) -> Option<f64> {
        let n = self.readings.len();
        let (older, newest) = (0..f.since, f.since..n);
        let one = SensorField::fit(
            self.variant,
            (0..n).map(|i| (self.readings[i], self.psi[i], f.weights[i])),
        )?;
        let own = self
            .rms(f, &f.newest, newest.clone())
            .max(self.rms(f, &f.older, older.clone()));
        let miss = self.rms(f, &one, newest).max(self.rms(f, &one, older));
        (miss > RATIO * own && miss > MIN_MISS).then(|| miss / own.max(1e-9))
    }
}

/// The change point near `since` (within `reach` samples) that the two
/// fits of `f` place best: least squares, the older fit's squared errors
/// before it plus the newest fit's from it on, the latest of equals. Every
/// sample counts, the stretches' own rejections too (a sample of the other
/// regime is what a stretch that straddles the change rejects), each error
/// clipped at Tukey's limit of the stretches' noise `sigma` so that a
/// passing disturbance, which neither fit explains, weighs nothing.
fn refine(split: &Split, f: &Fits, sigma: f64, since: usize, reach: usize) -> usize {
    let n = split.readings.len();
    let clip = (TUKEY_C * sigma).powi(2);
    let (lo, hi) = (since.saturating_sub(reach), (since + reach).min(n));
    // The cost at `s` less the cost at `lo`: moving the change past a
    // sample trades its newest-fit error for its older-fit error.
    let (mut cost, mut best) = (0.0, (0.0, lo));
    for s in lo..hi {
        let error = |model: &SensorField| split.residual(model, s).powi(2).min(clip);
        cost += error(&f.older) - error(&f.newest);
        if cost <= best.0 {
            best = (cost, s + 1);
        }
    }
    best.1
}
