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
    assert!(residuals.len() == weights.len() && excluded.len() == weights.len());
    let cut = c * sigma;
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, all the function needs.
            return (sigma, unsafe {
                tukey_avx512(residuals, weights, excluded, cut)
            });
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, all the function needs.
            return (sigma, unsafe {
                tukey_avx2(residuals, weights, excluded, cut)
            });
        }
    }
    (sigma, tukey_inline(residuals, weights, excluded, cut))
}

/// [`tukey_inline`] compiled for AVX-512: eight samples at a time, the
/// same operations on each, so the same weights.
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn tukey_avx512(residuals: &[f64], weights: &mut [f64], excluded: &[bool], cut: f64) -> f64 {
    tukey_inline(residuals, weights, excluded, cut)
}

/// [`tukey_inline`] compiled for AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn tukey_avx2(residuals: &[f64], weights: &mut [f64], excluded: &[bool], cut: f64) -> f64 {
    tukey_inline(residuals, weights, excluded, cut)
}

/// Each sample's Tukey weight at `cut` into `weights` (zero where
/// `excluded`); returns the largest change of a weight, a change that is
/// not a number not counted (as `f64::max` would have it). Written so
/// that it vectorises: the largest change is the largest of the changes'
/// bits, which order as the non-negative numbers they are.
#[inline(always)]
fn tukey_inline(residuals: &[f64], weights: &mut [f64], excluded: &[bool], cut: f64) -> f64 {
    let mut largest = 0u64;
    for ((&r, w), &out) in residuals.iter().zip(weights.iter_mut()).zip(excluded) {
        let new = if out { 0.0 } else { tukey_weight(r, cut) };
        let change = (new - *w).abs();
        let bits = if change.is_nan() { 0 } else { change.to_bits() };
        largest = largest.max(bits);
        *w = new;
    }
    f64::from_bits(largest)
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

    /// The vectorised weights are [`tukey_weight`]'s to the bit, and the
    /// change the largest as `f64::max` finds it (a NaN not counted), on
    /// every path the CPU has.
    #[test]
    fn weights_are_tukeys_and_the_change_the_largest() {
        let mut rng = Rng::new(31);
        for n in [0usize, 1, 7, 8, 9, 1001] {
            let residuals: Vec<f64> = (0..n)
                .map(|i| match i % 97 {
                    13 => f64::NAN,
                    14 => f64::INFINITY,
                    _ => rng.normal(),
                })
                .collect();
            let old: Vec<f64> = (0..n).map(|_| rng.range(0.0, 1.0)).collect();
            let excluded: Vec<bool> = (0..n).map(|i| i % 5 == 3).collect();
            let cut = 2.5;
            let want: Vec<f64> = (0..n)
                .map(|i| {
                    if excluded[i] {
                        0.0
                    } else {
                        tukey_weight(residuals[i], cut)
                    }
                })
                .collect();
            let want_change = (0..n).fold(0.0f64, |m, i| m.max((want[i] - old[i]).abs()));
            type Path = fn(&[f64], &mut [f64], &[bool], f64) -> f64;
            let mut paths: Vec<Path> = vec![tukey_inline];
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2.
                    paths.push(|r, w, e, c| unsafe { tukey_avx2(r, w, e, c) });
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has AVX-512F.
                    paths.push(|r, w, e, c| unsafe { tukey_avx512(r, w, e, c) });
                }
            }
            for path in paths {
                let mut w = old.clone();
                let change = path(&residuals, &mut w, &excluded, cut);
                assert_eq!(change.to_bits(), want_change.to_bits(), "{n}");
                for (a, b) in w.iter().zip(&want) {
                    assert_eq!(a.to_bits(), b.to_bits(), "{n}");
                }
            }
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
