//! The out-of-sample error estimate: cross-validation over heading sectors.
//!
//! Each fold leaves out every fifth 10-degree sector of reference heading;
//! the model is refitted without it ([`Model::fold_fit`]) and predicts the
//! fold's kept samples. The errors are averaged per sector, so that every
//! heading weighs alike: a car that drove mostly straight legs has most
//! samples at four headings, and a per-sample RMS would hide how badly the
//! sparse turns are predicted.

use crate::coverage::BIN_COUNT;
use crate::models::{Model, TrainData};

/// Number of folds; sample `i` is in fold `sector[i] % FOLDS`.
const FOLDS: usize = 5;

/// Cross-validated RMS error, degrees, of `model` fitted with robust
/// `weights` (0 = rejected, not scored) and noise scale `sigma` (radians).
pub(crate) fn cv_rms_deg(model: &dyn Model, data: &TrainData, weights: &[f64], sigma: f64) -> f64 {
    let fold = |i: usize| data.sector[i] % FOLDS;
    let mut errors = SectorRms::default();
    for k in 0..FOLDS {
        let held_out: Vec<usize> = (0..data.len())
            .filter(|&i| fold(i) == k && weights[i] > 0.0)
            .collect();
        if held_out.is_empty() {
            continue;
        }
        let without: Vec<f64> = (0..data.len())
            .map(|i| if fold(i) == k { 0.0 } else { weights[i] })
            .collect();
        let Some(refitted) = model.fold_fit(data, &data.balanced(&without), sigma) else {
            continue;
        };
        for &i in &held_out {
            errors.add(data.sector[i], refitted.residual(data, i).to_degrees());
        }
    }
    errors.rms()
}

/// Squared errors summed per 10-degree sector.
struct SectorRms {
    sum: [f64; BIN_COUNT],
    count: [usize; BIN_COUNT],
}

impl Default for SectorRms {
    fn default() -> Self {
        SectorRms {
            sum: [0.0; BIN_COUNT],
            count: [0; BIN_COUNT],
        }
    }
}

impl SectorRms {
    fn add(&mut self, sector: usize, error_deg: f64) {
        let k = sector.min(BIN_COUNT - 1);
        self.sum[k] += error_deg * error_deg;
        self.count[k] += 1;
    }

    /// RMS over the sectors that have errors, each sector weighing alike.
    fn rms(&self) -> f64 {
        let means: Vec<f64> = (0..BIN_COUNT)
            .filter(|&k| self.count[k] > 0)
            .map(|k| self.sum[k] / self.count[k] as f64)
            .collect();
        if means.is_empty() {
            0.0
        } else {
            (means.iter().sum::<f64>() / means.len() as f64).sqrt()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_sector_weighs_alike() {
        let mut e = SectorRms::default();
        for _ in 0..100 {
            e.add(0, 1.0);
        }
        e.add(5, 3.0);
        // Sector means 1 and 9: sqrt(5), not the per-sample RMS near 1.
        assert!((e.rms() - 5f64.sqrt()).abs() < 1e-12);
        assert_eq!(SectorRms::default().rms(), 0.0);
    }
}
