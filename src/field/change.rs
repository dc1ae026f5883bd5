//! A change of the sensor's field during the window (a device switched on,
//! equipment moved), found from the field itself: the hard and soft iron
//! fitted to the newest stretch alone explain it to the noise, while those
//! fitted to the older samples miss it by far more, at every heading it
//! covered. A passing disturbance covers too few headings to fix a field
//! of its own, or too short a stretch.
//!
//! The rejection-based test ([`crate::robust::regime`]) sees a change only
//! while the older samples outvote the newer at their headings; a flexible
//! model bends towards the newer ones and rejects older ones instead, and
//! the change goes unseen until the window has turned over.

use super::{SensorField, Variant};
use crate::angle::wrap_pi;
use crate::coverage::largest_gap_deg;
use crate::samples::FieldReading;

/// The newest stretch must span this much reference heading (degrees) to
/// fix a field of its own.
const MIN_SPAN_DEG: f64 = 270.0;
/// ... and hold this share of the window at least, and at most a third of
/// it: the older stretch must be the clear majority, its fit (tilt terms
/// included) better determined than the newest's.
const MIN_SHARE: f64 = 0.05;
const MAX_SHARE: f64 = 1.0 / 3.0;
/// Candidate change points tried, evenly between those shares.
const CANDIDATES: usize = 10;
/// Fewest kept samples either stretch needs for a field of its own.
const MIN_SAMPLES: usize = 60;
/// The older fit must miss the newest stretch by this many times the RMS of
/// either stretch's own fit, and by `MIN_MISS` radians (about 2 degrees) at
/// least: an older stretch that is itself a mixture fits itself badly.
const RATIO: f64 = 3.0;
const MIN_MISS: f64 = 0.035;

/// The index (oldest first) of the first sample of a newest stretch whose
/// field differs from the older samples', if there is one: the candidate
/// where the older fit misses the newest stretch most, relative to the two
/// stretches' own fits. `weights` (0 = rejected) leave disturbed samples out
/// of every fit and score.
pub(crate) fn change_point(
    readings: &[FieldReading],
    psi: &[f64],
    weights: &[f64],
) -> Option<usize> {
    let n = readings.len();
    let tilt: Vec<[f64; 2]> = readings
        .iter()
        .map(|r| super::tilt_terms(r.roll_deg, r.pitch_deg))
        .collect();
    let variant = Variant::for_tilt(&tilt);
    let fit = |range: std::ops::Range<usize>| {
        SensorField::fit(variant, range.map(|i| (readings[i], psi[i], weights[i])))
    };
    let rms = |model: &SensorField, range: std::ops::Range<usize>| {
        let (mut sum, mut count) = (0.0, 0usize);
        for i in range {
            if weights[i] > 0.0 {
                sum += wrap_pi(psi[i] - model.heading_rad(&readings[i])).powi(2);
                count += 1;
            }
        }
        (sum / count.max(1) as f64).sqrt()
    };
    let mut best: Option<(f64, usize)> = None;
    for k in 0..CANDIDATES {
        let share = MIN_SHARE + (MAX_SHARE - MIN_SHARE) * k as f64 / (CANDIDATES - 1) as f64;
        let m = (share * n as f64).round() as usize;
        if m >= n {
            continue;
        }
        let since = n - m;
        let span = |range: std::ops::Range<usize>| {
            let kept: Vec<f64> = range
                .filter(|&i| weights[i] > 0.0)
                .map(|i| psi[i].to_degrees())
                .collect();
            (kept.len(), 360.0 - largest_gap_deg(kept.iter().copied()))
        };
        let (new_kept, new_span) = span(since..n);
        let (old_kept, old_span) = span(0..since);
        if new_span < MIN_SPAN_DEG
            || old_span < MIN_SPAN_DEG
            || new_kept < MIN_SAMPLES
            || old_kept < MIN_SAMPLES
        {
            continue;
        }
        let (Some(newest), Some(older)) = (fit(since..n), fit(0..since)) else {
            continue;
        };
        let own = rms(&newest, since..n).max(rms(&older, 0..since));
        let miss = rms(&older, since..n);
        if miss > RATIO * own && miss > MIN_MISS {
            let ratio = miss / own.max(1e-9);
            if best.is_none_or(|(r, _)| ratio > r) {
                best = Some((ratio, since));
            }
        }
    }
    best.map(|(_, since)| since)
}
