//! Iteratively reweighted least squares with a run scan: the loop that
//! settles a robust fit's weights, the same for every model.
//!
//! Each round takes the fit's residuals, sets every sample's Tukey weight
//! from them (the noise scale measured over the samples still kept), and
//! refits with the new weights, until no weight moves. Then runs of
//! consecutive samples offset alike are rejected as well ([`flag_runs`]),
//! which single-sample weights cannot see, and the weights settle again.

use super::runs::flag_runs;
use super::{mad_sigma_kept, tukey_weight};

/// Tukey's constant of the rejection rounds, in noise sigmas. The textbook
/// 4.685 (95 % efficiency on pure Gaussian noise) keeps the small
/// disturbances, which offset a stretch of headings by two to four sigmas
/// and bend the fit; 3.0 rejects them (`examples/paper_tables` shows the
/// effect at each disturbed fraction).
pub(crate) const REJECT_C: f64 = 3.0;
/// Smallest noise scale the weights assume, radians of heading (about 0.06
/// degrees, finer than magnetic compasses resolve): on noise-free data the
/// cut would otherwise reject a model's own small misfit as disturbances.
pub(crate) const SIGMA_FLOOR: f64 = 1e-3;
/// Scans for disturbed runs after the weights first settle.
const RUN_SCANS: usize = 3;
/// The weights have settled when no weight moved by more than this.
const SETTLED: f64 = 1e-3;

/// A fit the loop can reweight: its residuals in radians of heading, and a
/// refit with new sample weights.
pub(crate) trait Reweighted {
    /// Each sample's residual, radians, into `out`.
    fn residuals(&self, out: &mut [f64]);
    /// Refits with the samples' robust `weights` and noise scale `sigma`
    /// (radians), starting from the current fit.
    fn refit(&mut self, weights: &[f64], sigma: f64);
}

/// Reweights and refits `fit` until its weights settle, with up to
/// `rounds_per_scan` refits before each run scan; `weights` holds the start
/// weights and receives the final ones (0 marks a rejected sample).
/// Returns the final noise scale, radians.
pub(crate) fn settle(fit: &mut dyn Reweighted, weights: &mut [f64], rounds_per_scan: usize) -> f64 {
    let n = weights.len();
    let mut residuals = vec![0.0; n];
    let mut in_runs = vec![false; n];
    let mut sigma = SIGMA_FLOOR;
    for scan in 0..=RUN_SCANS {
        let mut current = false;
        for _ in 0..rounds_per_scan {
            fit.residuals(&mut residuals);
            let change;
            (sigma, change) = reweight(&residuals, weights, &in_runs, REJECT_C, SIGMA_FLOOR);
            current = true;
            if change < SETTLED {
                break;
            }
            fit.refit(weights, sigma);
            current = false;
        }
        if scan == RUN_SCANS {
            break;
        }
        if !current {
            fit.residuals(&mut residuals);
        }
        if flag_runs(&residuals, weights, sigma, &mut in_runs) == 0 {
            break;
        }
    }
    sigma
}

/// One reweighting step: the noise scale of `residuals` over the samples
/// `weights` still keeps, then each sample's new Tukey weight at `c` scales
/// (zero where `excluded`). Returns the scale and the largest change of a
/// weight.
pub(crate) fn reweight(
    residuals: &[f64],
    weights: &mut [f64],
    excluded: &[bool],
    c: f64,
    floor: f64,
) -> (f64, f64) {
    let sigma = mad_sigma_kept(residuals, weights, floor);
    let mut change = 0.0f64;
    for i in 0..residuals.len() {
        let w = if excluded[i] {
            0.0
        } else {
            tukey_weight(residuals[i], c * sigma)
        };
        change = change.max((w - weights[i]).abs());
        weights[i] = w;
    }
    (sigma, change)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A constant fitted by weighted mean.
    struct Level<'a> {
        values: &'a [f64],
        level: f64,
        refits: usize,
    }

    impl Reweighted for Level<'_> {
        fn residuals(&self, out: &mut [f64]) {
            for (o, v) in out.iter_mut().zip(self.values) {
                *o = v - self.level;
            }
        }
        fn refit(&mut self, weights: &[f64], _sigma: f64) {
            let w: f64 = weights.iter().sum();
            self.level = self
                .values
                .iter()
                .zip(weights)
                .map(|(v, w)| v * w)
                .sum::<f64>()
                / w;
            self.refits += 1;
        }
    }

    #[test]
    fn settles_on_the_clean_level_and_rejects_outliers_and_a_run() {
        let mut rng = Rng::new(5);
        let mut values: Vec<f64> = (0..1000).map(|_| 0.01 * rng.normal()).collect();
        for v in &mut values[100..110] {
            *v += 1.0; // far outliers
        }
        for v in &mut values[500..530] {
            *v += 0.02; // a run at two sigmas: hidden one by one
        }
        let mut fit = Level {
            values: &values,
            level: 0.3,
            refits: 0,
        };
        let mut weights = vec![1.0; values.len()];
        let sigma = settle(&mut fit, &mut weights, 10);
        assert!(fit.level.abs() < 2e-3, "level {}", fit.level);
        assert!((sigma - 0.01).abs() < 2e-3, "sigma {sigma}");
        assert!(weights[100..110].iter().all(|&w| w == 0.0));
        let run_rejected = weights[500..530].iter().filter(|&&w| w == 0.0).count();
        assert!(run_rejected >= 24, "{run_rejected} of 30");
        assert!(fit.refits >= 2);
    }
}
