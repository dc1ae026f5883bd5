//! The samples in the models' units, computed once per training.

use crate::angle::wrap_180;
use crate::coverage;
use crate::samples::Sample;

/// Training samples as every model and stage reads them.
#[derive(Debug, Clone, Default)]
pub(crate) struct TrainData {
    /// Constant part of the correction (reference - compass), degrees, that
    /// `correction` is centred on.
    pub(crate) offset_deg: f64,
    /// Compass heading, radians in `[0, 2 pi)`.
    pub(crate) compass_rad: Vec<f64>,
    /// Its cosine.
    pub(crate) cos: Vec<f64>,
    /// Its sine.
    pub(crate) sin: Vec<f64>,
    /// Correction `reference - compass - offset`, radians in `[-pi, pi)`.
    pub(crate) correction: Vec<f64>,
    /// Reference heading in turns, `[0, 1)`.
    pub(crate) reference_turns: Vec<f64>,
    /// 10-degree sector of each sample's reference heading,
    /// `0..coverage::BIN_COUNT`.
    pub(crate) sector: Vec<usize>,
    /// Each sample's coverage balance factor ([`coverage::balance`]).
    pub(crate) balance: Vec<f64>,
}

impl TrainData {
    /// The samples, oldest first, corrections centred on `offset_deg`.
    pub(crate) fn new<'a>(samples: impl Iterator<Item = &'a Sample>, offset_deg: f64) -> Self {
        let mut data = TrainData {
            offset_deg,
            ..TrainData::default()
        };
        for s in samples {
            let x = s.compass_deg.to_radians();
            let (sin, cos) = x.sin_cos();
            data.compass_rad.push(x);
            data.cos.push(cos);
            data.sin.push(sin);
            data.correction
                .push(wrap_180(s.reference_deg - s.compass_deg - offset_deg).to_radians());
            data.reference_turns.push(s.reference_deg / 360.0);
            data.sector.push(coverage::bin_of(s.reference_deg));
        }
        data.balance = coverage::balance(&data.sector);
        data
    }

    /// Number of samples.
    pub(crate) fn len(&self) -> usize {
        self.compass_rad.len()
    }

    /// Least-squares weights: `weights` times the coverage balance.
    pub(crate) fn balanced(&self, weights: &[f64]) -> Vec<f64> {
        weights
            .iter()
            .zip(&self.balance)
            .map(|(w, b)| w * b)
            .collect()
    }
}
