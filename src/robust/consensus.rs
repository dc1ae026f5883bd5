//! Minimal-subset consensus (MSAC): the model most samples agree with,
//! found without any fit that the disturbed samples could drag.
//!
//! Each trial fits a model exactly to a few randomly drawn samples and
//! scores it by its truncated squared residuals, `sum min(r^2, tau^2)`,
//! so a candidate gains from every sample it explains and loses at most
//! `tau^2` to any sample it does not. A candidate drawn from clean samples
//! explains the clean majority, even where disturbed stretches outnumber
//! the clean samples locally. The draws are seeded: the same data give the
//! same consensus.

use crate::rng::Rng;

/// How a consensus draws its candidates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Consensus {
    /// Samples a candidate is fitted to (the model's minimal subset).
    pub subset_size: usize,
    /// Candidates drawn.
    pub trials: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// Squared residual at which a sample stops counting against a candidate.
    pub tau2: f64,
}

impl Consensus {
    /// The candidate with the lowest truncated cost among `trials` draws of
    /// `subset_size` of `n` samples. `fit` fits a candidate to the given
    /// sample indices (distinct, in increasing order), or gives `None` when
    /// they fix no model; `residuals` scores a candidate (it may normalise
    /// the candidate, as a homogeneous model's sign). `None` when no draw
    /// gives a candidate.
    pub(crate) fn best<M>(
        &self,
        n: usize,
        fit: impl FnMut(&[usize]) -> Option<M>,
        mut residuals: impl FnMut(&mut M) -> Vec<f64>,
    ) -> Option<M> {
        let tau2 = self.tau2;
        self.best_by_cost(n, fit, |m, _| {
            residuals(m).iter().map(|r| (r * r).min(tau2)).sum()
        })
    }

    /// [`Consensus::best`], each candidate scored by `cost(candidate,
    /// bound)`: its truncated cost, in whatever way the model computes it
    /// fastest. `bound` is the best cost so far: a candidate that reaches
    /// it loses, so `cost` may stop there and return any value at least
    /// `bound`.
    pub(crate) fn best_by_cost<M>(
        &self,
        n: usize,
        mut fit: impl FnMut(&[usize]) -> Option<M>,
        mut cost: impl FnMut(&mut M, f64) -> f64,
    ) -> Option<M> {
        if n == 0 {
            return None;
        }
        let mut rng = Rng::new(self.seed);
        let mut best: Option<(f64, M)> = None;
        let mut subset = vec![0usize; self.subset_size];
        for _ in 0..self.trials {
            for k in subset.iter_mut() {
                *k = rng.below(n);
            }
            subset.sort_unstable();
            let mut distinct = subset.clone();
            distinct.dedup();
            let Some(mut candidate) = fit(&distinct) else {
                continue;
            };
            let bound = best.as_ref().map_or(f64::INFINITY, |(b, _)| *b);
            let cost = cost(&mut candidate, bound);
            if best.as_ref().is_none_or(|(b, _)| cost < *b) {
                best = Some((cost, candidate));
            }
        }
        best.map(|(_, m)| m)
    }
}

/// Reweighted refits after a consensus.
const REFITS: usize = 5;

impl Consensus {
    /// Start weights for a robust fit: the consensus model of `n` samples
    /// ([`Consensus::best`], residuals scored on every `stride`-th sample),
    /// refined ([`Consensus::refine`]). `None` with fewer than ten samples
    /// or when no subset gives a model.
    pub(crate) fn start_weights<M>(
        &self,
        n: usize,
        stride: usize,
        fit_subset: impl FnMut(&[usize]) -> Option<M>,
        fit_weighted: impl Fn(usize, &[f64]) -> Option<M>,
        mut residuals: impl FnMut(&mut M, usize) -> Vec<f64>,
        floor: f64,
    ) -> Option<Vec<f64>> {
        if n < 10 {
            return None;
        }
        let model = self.best(n, fit_subset, |m| residuals(m, stride.max(1)))?;
        self.refine(n, model, fit_weighted, residuals, floor)
    }

    /// Each of `n` samples' weight under the consensus `model` refined: its
    /// inliers (`r^2 < tau2`) refitted with `fit_weighted` and then
    /// Tukey-reweighted `REFITS` times, the noise scale over the kept
    /// samples (at least `floor`). The refits see the samples a model's
    /// fit sees (all but in a large window, there every k-th,
    /// [`crate::solve::subset::fit_stride`]); every sample's weight comes from
    /// the last refit. `fit_weighted(k, w)` fits samples `0, k, 2k, ...`
    /// with weights `w`; `residuals(model, k)` gives those samples'
    /// residuals (it may normalise the model, as a homogeneous model's
    /// sign). `None` when a refit gives no model.
    pub(crate) fn refine<M>(
        &self,
        n: usize,
        mut model: M,
        fit_weighted: impl Fn(usize, &[f64]) -> Option<M>,
        mut residuals: impl FnMut(&mut M, usize) -> Vec<f64>,
        floor: f64,
    ) -> Option<Vec<f64>> {
        let every = crate::solve::subset::fit_stride(n);
        let mut weights: Vec<f64> = residuals(&mut model, every)
            .iter()
            .map(|x| if x * x < self.tau2 { 1.0 } else { 0.0 })
            .collect();
        for round in 0..=REFITS {
            if round > 0 {
                model = fit_weighted(every, &weights)?;
            }
            let r = residuals(&mut model, every);
            let s = super::mad_sigma_kept(&r, &weights, floor);
            if round == REFITS && every > 1 {
                let r = residuals(&mut model, 1);
                return Some(
                    r.iter()
                        .map(|&x| super::tukey_weight(x, super::TUKEY_C * s))
                        .collect(),
                );
            }
            for (w, &x) in weights.iter_mut().zip(&r) {
                *w = super::tukey_weight(x, super::TUKEY_C * s);
            }
        }
        Some(weights)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_line_most_samples_lie_on() {
        // 60 samples on y = 2x + 1, 40 on y = -x + 5: the consensus of
        // two-sample lines is the majority's.
        let xs: Vec<f64> = (0..100).map(|i| i as f64 * 0.1).collect();
        let ys: Vec<f64> = xs
            .iter()
            .enumerate()
            .map(|(i, x)| if i % 5 < 3 { 2.0 * x + 1.0 } else { -x + 5.0 })
            .collect();
        let c = Consensus {
            subset_size: 2,
            trials: 50,
            seed: 1,
            tau2: 0.01,
        };
        let (a, b) = c
            .best(
                xs.len(),
                |s| {
                    let [i, j] = [*s.first()?, *s.get(1)?];
                    let a = (ys[j] - ys[i]) / (xs[j] - xs[i]);
                    Some((a, ys[i] - a * xs[i]))
                },
                |&mut (a, b)| xs.iter().zip(&ys).map(|(x, y)| y - a * x - b).collect(),
            )
            .unwrap();
        assert!((a - 2.0).abs() < 1e-9 && (b - 1.0).abs() < 1e-9, "{a} {b}");
    }
}
