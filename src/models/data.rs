//! The samples in the models' units, computed once per training.

use crate::angle::{wrap_180, wrap_360};
use crate::coverage;
use crate::samples::{FieldReading, SampleWindow};

/// Training samples as every model and stage reads them.
#[derive(Debug, Clone)]
pub(crate) struct TrainData {
    /// Constant part of the correction (reference - compass), degrees, that
    /// `correction` is centred on.
    pub(crate) offset_deg: f64,
    /// The compass heading's cosine ([`TrainData::compass_rad`] is made
    /// from it and the sine: a million samples need no 8 MB for it).
    pub(crate) cos: Vec<f64>,
    /// Its sine.
    pub(crate) sin: Vec<f64>,
    /// Correction `reference - compass - offset`, radians in `[-pi, pi)`.
    pub(crate) correction: Vec<f64>,
    /// Reference heading in turns, `[0, 1)`.
    pub(crate) reference_turns: Vec<f64>,
    /// 10-degree sector of each sample's reference heading,
    /// `0..coverage::BIN_COUNT` ([`TrainData::sector`]).
    sectors: Vec<u8>,
    /// The coverage balance factor of each sector's samples
    /// ([`coverage::balance`]).
    balance: [f64; coverage::BIN_COUNT],
    /// The magnetometer reading of each sample, when every sample has one
    /// (added with `add_mag_sample`); empty otherwise.
    pub(crate) readings: Vec<FieldReading>,
    /// The tilt terms of each reading ([`crate::field::tilt_terms`]).
    pub(crate) tilt: Vec<[f64; 2]>,
    /// Each sample's residual scale from its reference's stated accuracy
    /// ([`reference_scales`]); empty when no sample states one, and then
    /// every sample's is 1.
    pub(crate) reference_scale: Vec<f64>,
}

/// A vehicle compass's own noise, degrees, against which a reference's
/// stated accuracy is weighed: a sample counts `1 / (s^2 + a^2)`.
pub(crate) const COMPASS_NOISE_DEG: f64 = 2.0;

/// The residual scales `sqrt((s^2 + a^2) / (s^2 + m^2))` of samples whose
/// references state the accuracies `a` (degrees; `None`: the median `m`
/// of those stated), `s` [`COMPASS_NOISE_DEG`]: 1 for a sample as good as
/// the window's typical one, the least-squares weight being `1 / scale^2`
/// and the residual judged in units of it. Empty when none states one.
fn reference_scales(accuracies: impl Iterator<Item = Option<f64>>) -> Vec<f64> {
    let accuracies: Vec<Option<f64>> = accuracies.collect();
    let mut stated: Vec<f64> = accuracies.iter().flatten().copied().collect();
    if stated.is_empty() {
        return vec![];
    }
    let k = stated.len() / 2;
    let median = *stated.select_nth_unstable_by(k, f64::total_cmp).1;
    let s2 = COMPASS_NOISE_DEG * COMPASS_NOISE_DEG;
    let typical = s2 + median * median;
    accuracies
        .iter()
        .map(|a| a.map_or(1.0, |a| ((s2 + a * a) / typical).sqrt()))
        .collect()
}

impl Default for TrainData {
    /// No samples.
    fn default() -> Self {
        Self::from_headings(std::iter::empty(), 0.0)
    }
}

impl TrainData {
    /// The samples, oldest first, corrections centred on `offset_deg`.
    pub(crate) fn new(window: &SampleWindow, offset_deg: f64) -> Self {
        let mut data = Self::from_headings(
            window.iter().map(|s| (s.compass_deg, s.reference())),
            offset_deg,
        );
        let readings: Option<Vec<FieldReading>> = window.iter().map(|s| s.field).collect();
        data.readings = readings.unwrap_or_default();
        data.tilt = data
            .readings
            .iter()
            .map(|r| crate::field::tilt_terms(r.roll_deg, r.pitch_deg))
            .collect();
        data.reference_scale = reference_scales(window.iter().map(|s| s.reference_accuracy_deg));
        data
    }

    /// (compass, reference) heading pairs in degrees, oldest first,
    /// corrections centred on `offset_deg`; no fields.
    pub(crate) fn from_headings(pairs: impl Iterator<Item = (f64, f64)>, offset_deg: f64) -> Self {
        // Each column allocated once at its final size (grown sample by
        // sample, a million samples' columns would round up to 2^20).
        let n = pairs.size_hint().0;
        let column = || Vec::with_capacity(n);
        let mut data = TrainData {
            offset_deg,
            cos: column(),
            sin: column(),
            correction: column(),
            reference_turns: column(),
            sectors: Vec::with_capacity(n),
            balance: [1.0; coverage::BIN_COUNT],
            readings: Vec::new(),
            tilt: Vec::new(),
            reference_scale: Vec::new(),
        };
        for (compass_deg, reference_deg) in pairs {
            let x = wrap_360(compass_deg).to_radians();
            let (sin, cos) = x.sin_cos();
            data.cos.push(cos);
            data.sin.push(sin);
            data.correction
                .push(wrap_180(reference_deg - compass_deg - offset_deg).to_radians());
            data.reference_turns.push(reference_deg / 360.0);
            data.sectors.push(coverage::bin_of(reference_deg) as u8);
        }
        data.balance = coverage::balance(&data.sectors);
        data
    }

    /// The 10-degree sector of sample `i`'s reference heading,
    /// `0..coverage::BIN_COUNT`.
    pub(crate) fn sector(&self, i: usize) -> usize {
        self.sectors[i] as usize
    }

    /// Number of samples.
    pub(crate) fn len(&self) -> usize {
        self.cos.len()
    }

    /// Compass heading of sample `i`, radians in `[0, 2 pi)`, from its
    /// cosine and sine (within a few ulps of the heading they were made
    /// from).
    pub(crate) fn compass_rad(&self, i: usize) -> f64 {
        let x = self.sin[i].atan2(self.cos[i]);
        if x < 0.0 {
            x + std::f64::consts::TAU
        } else {
            x
        }
    }

    /// Reference heading of sample `i`, radians.
    pub(crate) fn reference_rad(&self, i: usize) -> f64 {
        self.reference_turns[i] * std::f64::consts::TAU
    }

    /// The coverage balance factor of sample `i`.
    pub(crate) fn balance(&self, i: usize) -> f64 {
        self.balance[self.sectors[i] as usize]
    }

    /// Least-squares weights: `weights` times the coverage balance.
    pub(crate) fn balanced(&self, weights: &[f64]) -> Vec<f64> {
        if !self.reference_scale.is_empty() {
            return weights
                .iter()
                .zip(&self.reference_scale)
                .enumerate()
                .map(|(i, (w, f))| w * self.balance(i) / (f * f))
                .collect();
        }
        weights
            .iter()
            .enumerate()
            .map(|(i, w)| w * self.balance(i))
            .collect()
    }

    /// Divides residuals (of every sample, or of the samples `at`) by
    /// their samples' reference scales, where any sample states one: the
    /// robust weights then judge each against its own noise.
    pub(crate) fn scale_residuals(&self, at: Option<&[usize]>, residuals: &mut [f64]) {
        if self.reference_scale.is_empty() {
            return;
        }
        match at {
            Some(at) => {
                for (r, &i) in residuals.iter_mut().zip(at) {
                    *r /= self.reference_scale[i];
                }
            }
            None => {
                for (r, f) in residuals.iter_mut().zip(&self.reference_scale) {
                    *r /= f;
                }
            }
        }
    }
}
