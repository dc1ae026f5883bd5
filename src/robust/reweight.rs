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
use crate::cpu::{multiversion, Level};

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
    /// The residuals of the samples `at` alone, into `out` (one each).
    fn residuals_at(&self, at: &[usize], out: &mut [f64]);
    /// A refit sees every `k`-th sample alone (`k` returned here), from
    /// the round's number modulo `k` on: the others' weights take no part
    /// in it.
    fn stride(&self) -> usize {
        1
    }
    /// Whether each round's refit moves on to the next `k`-th samples
    /// (a fit warm-started and stopped once it gains little, which then
    /// comes to rest on several subsets), or every round's are the first
    /// (an exact solve, which settles on them).
    fn rotates(&self) -> bool {
        false
    }
    /// Refits with the samples' robust `weights` and noise scale `sigma`
    /// (radians), starting from the current fit, on the samples of
    /// reweighting round `round` (see [`Reweighted::stride`]).
    fn refit(&mut self, weights: &[f64], sigma: f64, round: usize);
}

/// Reweights and refits `fit` until its weights settle, with up to
/// `rounds_per_scan` refits before each run scan; `weights` holds the start
/// weights and receives the final ones (0 marks a rejected sample).
/// Returns the final noise scale, radians.
///
/// Where a refit sees every `k`-th sample alone ([`Reweighted::stride`]),
/// each round reweights the samples its refit sees, and no others (a full
/// pass over every sample each round was most of a large window's
/// training), and where the fit rotates ([`Reweighted::rotates`]) the next
/// round moves on to the next `k`-th. Every sample is reweighted once the
/// rounds end, before each run scan (which looks for runs among all of
/// them) and at the end.
pub(crate) fn settle(fit: &mut dyn Reweighted, weights: &mut [f64], rounds_per_scan: usize) -> f64 {
    let n = weights.len();
    let stride = fit.stride().max(1);
    let mut residuals = vec![0.0; n];
    let mut in_runs = vec![false; n];
    let mut sigma = SIGMA_FLOOR;
    let mut round = 0;
    for scan in 0..=RUN_SCANS {
        let mut current = false;
        for _ in 0..rounds_per_scan {
            let change;
            let on = if fit.rotates() { round } else { 0 };
            (sigma, change) = if stride > 1 {
                let at: Vec<usize> = (on % stride..n).step_by(stride).collect();
                reweight_at(fit, &at, weights, &in_runs)
            } else {
                fit.residuals(&mut residuals);
                reweight(&residuals, weights, &in_runs, REJECT_C, SIGMA_FLOOR)
            };
            current = true;
            if change < SETTLED {
                break;
            }
            fit.refit(weights, sigma, on);
            round += 1;
            current = false;
        }
        if stride > 1 {
            fit.residuals(&mut residuals);
            (sigma, _) = reweight(&residuals, weights, &in_runs, REJECT_C, SIGMA_FLOOR);
        } else if !current {
            fit.residuals(&mut residuals);
        }
        if scan == RUN_SCANS {
            break;
        }
        if flag_runs(&residuals, weights, sigma, &mut in_runs) == 0 {
            break;
        }
    }
    sigma
}

/// One reweighting step on the samples `at` alone, their new weights
/// written into every sample's `weights` for the refit: [`reweight`]'s
/// scale and largest change.
fn reweight_at(
    fit: &dyn Reweighted,
    at: &[usize],
    weights: &mut [f64],
    excluded: &[bool],
) -> (f64, f64) {
    let mut residuals = vec![0.0; at.len()];
    fit.residuals_at(at, &mut residuals);
    let mut subset: Vec<f64> = at.iter().map(|&i| weights[i]).collect();
    let out: Vec<bool> = at.iter().map(|&i| excluded[i]).collect();
    let step = reweight(&residuals, &mut subset, &out, REJECT_C, SIGMA_FLOOR);
    for (&i, &w) in at.iter().zip(&subset) {
        weights[i] = w;
    }
    step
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
    (
        sigma,
        tukey(Level::best(), residuals, weights, excluded, cut),
    )
}

multiversion! {
    /// [`tukey_inline`] at `level`: eight samples at a time with AVX-512,
    /// four with AVX2, the same operations on each, so the same weights.
    fn tukey(residuals: &[f64], weights: &mut [f64], excluded: &[bool], cut: f64) -> f64 = tukey_inline;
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

    /// A constant fitted by weighted mean of every `stride`-th value.
    struct Level<'a> {
        values: &'a [f64],
        level: f64,
        stride: usize,
        rotating: bool,
        refits: usize,
        /// The rounds each refit was asked for.
        rounds: Vec<usize>,
        /// Residuals of every sample computed, and of a subset.
        full_passes: std::cell::Cell<usize>,
        subset_passes: std::cell::Cell<usize>,
    }

    impl<'a> Level<'a> {
        fn new(values: &'a [f64], stride: usize) -> Self {
            Level {
                values,
                level: 0.3,
                stride,
                rotating: false,
                refits: 0,
                rounds: vec![],
                full_passes: Default::default(),
                subset_passes: Default::default(),
            }
        }
    }

    impl Reweighted for Level<'_> {
        fn residuals(&self, out: &mut [f64]) {
            self.full_passes.set(self.full_passes.get() + 1);
            for (o, v) in out.iter_mut().zip(self.values) {
                *o = v - self.level;
            }
        }
        fn residuals_at(&self, at: &[usize], out: &mut [f64]) {
            self.subset_passes.set(self.subset_passes.get() + 1);
            for (o, &i) in out.iter_mut().zip(at) {
                *o = self.values[i] - self.level;
            }
        }
        fn stride(&self) -> usize {
            self.stride
        }
        fn rotates(&self) -> bool {
            self.rotating
        }
        fn refit(&mut self, weights: &[f64], _sigma: f64, round: usize) {
            let (mut sum, mut w) = (0.0, 0.0);
            let n = self.values.len();
            for i in (round % self.stride..n).step_by(self.stride) {
                sum += self.values[i] * weights[i];
                w += weights[i];
            }
            self.level = sum / w;
            self.refits += 1;
            self.rounds.push(round);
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
            for level in crate::cpu::Level::available() {
                let mut w = old.clone();
                let change = tukey(level, &residuals, &mut w, &excluded, cut);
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
        let mut fit = Level::new(&values, 1);
        let mut weights = vec![1.0; values.len()];
        let sigma = settle(&mut fit, &mut weights, 10);
        assert!(fit.level.abs() < 2e-3, "level {}", fit.level);
        assert!((sigma - 0.01).abs() < 2e-3, "sigma {sigma}");
        assert!(weights[100..110].iter().all(|&w| w == 0.0));
        let run_rejected = weights[500..530].iter().filter(|&&w| w == 0.0).count();
        assert!(run_rejected >= 24, "{run_rejected} of 30");
        assert!(fit.refits >= 2);
        assert_eq!(fit.subset_passes.get(), 0);
    }

    /// A refit that sees every 7th sample, the same ones or the next 7th
    /// each round: the rounds reweight those alone,
    /// every sample is reweighted once a scan (the outliers and the run
    /// between the fit's samples rejected too), and the result is the
    /// unstrided one's within the subset's noise.
    #[test]
    fn a_strided_fit_settles_on_its_samples_and_weighs_every_sample() {
        let mut rng = Rng::new(9);
        let mut values: Vec<f64> = (0..20_000).map(|_| 0.01 * rng.normal()).collect();
        for v in values.iter_mut().skip(3).step_by(50) {
            *v += 1.0; // far outliers, among the fit's samples and between
        }
        for v in &mut values[5000..5200] {
            *v += 0.02;
        }
        let mut all = Level::new(&values, 1);
        let mut w_all = vec![1.0; values.len()];
        let sigma_all = settle(&mut all, &mut w_all, 4);
        let mut strided = Level::new(&values, 7);
        let mut weights = vec![1.0; values.len()];
        let sigma = settle(&mut strided, &mut weights, 4);
        assert!(strided.subset_passes.get() >= 2);
        assert!(strided.full_passes.get() <= RUN_SCANS + 1);
        assert!(
            (strided.level - all.level).abs() < 5e-4,
            "{} {}",
            strided.level,
            all.level
        );
        assert!(
            (sigma - sigma_all).abs() < 0.03 * sigma_all,
            "{sigma} {sigma_all}"
        );
        assert!(values
            .iter()
            .zip(&weights)
            .all(|(v, &w)| *v < 0.5 || w == 0.0));
        let run_rejected = weights[5000..5200].iter().filter(|&&w| w == 0.0).count();
        assert!(run_rejected >= 180, "{run_rejected} of 200");
        assert!(strided.rounds.iter().all(|&r| r == 0));
        // Rotating: each refit on the next 7th of the samples, the same
        // outcome.
        let mut rotating = Level::new(&values, 7);
        rotating.rotating = true;
        let mut w_rot = vec![1.0; values.len()];
        let sigma_rot = settle(&mut rotating, &mut w_rot, 4);
        assert!(rotating.rounds.windows(2).all(|r| r[1] == r[0] + 1));
        assert!(rotating.rounds.len() >= 2, "{:?}", rotating.rounds);
        assert!((rotating.level - all.level).abs() < 5e-4);
        assert!((sigma_rot - sigma_all).abs() < 0.03 * sigma_all);
        assert!(values
            .iter()
            .zip(&w_rot)
            .all(|(v, &w)| *v < 0.5 || w == 0.0));
        // Every sample's weight is its Tukey weight about the final level
        // at the final scale, unless a run took it.
        let cut = REJECT_C * sigma;
        for (i, (&v, &w)) in values.iter().zip(&weights).enumerate() {
            if w > 0.0 || !(5000..5200).contains(&i) {
                assert_eq!(w, tukey_weight(v - strided.level, cut), "{i}");
            }
        }
    }
}
