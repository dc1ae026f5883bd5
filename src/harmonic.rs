//! Robust harmonic (Fourier) fit of the heading correction.
//!
//! The classical deviation model (Bowditch's "swinging") writes the
//! correction as `A + B sin h + C cos h + D sin 2h + E cos 2h`; higher orders
//! follow the same pattern. It is linear in its coefficients, so a robust fit
//! is a few weighted least-squares solves. The network trainer uses it to
//! find the disturbed samples before the network sees them.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::robust::{mad_sigma, reweight, running_median, tukey_weight, TUKEY_C};
use crate::runs::flag_runs;

/// Half-width of the running-median window the robust fit starts from.
const START_HALF_WIDTH_DEG: f64 = 20.0;
/// Headings at which the running median is taken (every 5 degrees).
const START_GRID: usize = 72;
/// Random five-sample subsets the consensus start tries.
const CONSENSUS_TRIALS: usize = 200;
/// Most samples a consensus candidate is scored on.
const CONSENSUS_SCORED: usize = 2000;
/// Most samples a least-squares solve of a robust fit sees.
const SOLVE_SAMPLES: usize = 50_000;
/// Most weighted least-squares solves of a robust fit.
const MAX_ROUNDS: usize = 40;
/// Most scans for disturbed runs, each followed by reweighting.
const RUN_SCANS: usize = 3;
/// Fixed seed of the consensus start: the same data give the same start.
const CONSENSUS_SEED: u64 = 0x5eed_c0de;

/// Most coefficients a series has (order 32).
pub const MAX_COEFFICIENTS: usize = 65;

/// Coefficients of `c0 + sum_k (a_k cos kx + b_k sin kx)`, x in radians.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Harmonic {
    /// `[c0, a_1, b_1, a_2, b_2, ...]`.
    pub coefficients: Vec<f64>,
}

impl Harmonic {
    /// Order of the series (highest multiple of the heading).
    pub fn order(&self) -> usize {
        (self.coefficients.len() - 1) / 2
    }

    /// Checks the length (odd, order 1..=32) and finiteness.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.coefficients.len();
        if n < 3 || n % 2 == 0 || n > MAX_COEFFICIENTS {
            return Err(format!(
                "harmonic series has {n} coefficients, expected 2 * order + 1"
            ));
        }
        if !self.coefficients.iter().all(|c| c.is_finite()) {
            return Err("harmonic series has a non-finite coefficient".into());
        }
        Ok(())
    }

    /// Value and derivative at angle `x` (radians).
    pub fn eval_with_slope(&self, x: f64) -> (f64, f64) {
        let (s, c) = x.sin_cos();
        let mut storage = [0.0; MAX_COEFFICIENTS];
        let basis = &mut storage[..self.coefficients.len()];
        fill_basis(c, s, basis);
        let mut y = self.coefficients[0];
        let mut dy = 0.0;
        for k in 1..=self.order() {
            let (ck, sk) = (basis[2 * k - 1], basis[2 * k]);
            let (a, b) = (self.coefficients[2 * k - 1], self.coefficients[2 * k]);
            y += a * ck + b * sk;
            dy += k as f64 * (b * ck - a * sk);
        }
        (y, dy)
    }

    /// Evaluates the series at the angle whose cosine and sine are given.
    pub fn eval(&self, cos_x: f64, sin_x: f64) -> f64 {
        let mut storage = [0.0; MAX_COEFFICIENTS];
        let basis = &mut storage[..self.coefficients.len()];
        fill_basis(cos_x, sin_x, basis);
        basis
            .iter()
            .zip(&self.coefficients)
            .map(|(b, c)| b * c)
            .sum()
    }
}

/// Writes `[1, cos x, sin x, cos 2x, sin 2x, ...]` into `out` by the angle
/// addition recurrence (no further trigonometric calls).
pub fn fill_basis(cos_x: f64, sin_x: f64, out: &mut [f64]) {
    out[0] = 1.0;
    let (mut ck, mut sk) = (1.0, 0.0);
    let mut j = 1;
    while j + 1 < out.len() {
        let c_next = ck * cos_x - sk * sin_x;
        sk = sk * cos_x + ck * sin_x;
        ck = c_next;
        out[j] = ck;
        out[j + 1] = sk;
        j += 2;
    }
}

/// Weighted least-squares fit with a tiny ridge for conditioning. Returns
/// `None` if the normal equations are singular.
pub fn fit_weighted(
    cos: &[f64],
    sin: &[f64],
    target: &[f64],
    weights: &[f64],
    order: usize,
) -> Option<Harmonic> {
    let p = 2 * order + 1;
    let mut ata = DMatrix::<f64>::zeros(p, p);
    let mut atb = DVector::<f64>::zeros(p);
    let mut basis = vec![0.0; p];
    for i in 0..cos.len() {
        let w = weights[i];
        if w == 0.0 {
            continue;
        }
        fill_basis(cos[i], sin[i], &mut basis);
        for a in 0..p {
            let wa = w * basis[a];
            atb[a] += wa * target[i];
            for b in 0..=a {
                ata[(a, b)] += wa * basis[b];
            }
        }
    }
    for a in 0..p {
        for b in 0..a {
            ata[(b, a)] = ata[(a, b)];
        }
        ata[(a, a)] += 1e-9 * (1.0 + ata[(a, a)]);
    }
    let chol = ata.cholesky()?;
    let x = chol.solve(&atb);
    Some(Harmonic {
        coefficients: x.iter().copied().collect(),
    })
}

/// A robust fit and the weights it ended with.
#[derive(Debug, Clone)]
pub struct RobustFit {
    /// The fitted series.
    pub harmonic: Harmonic,
    /// Final Tukey weight of each sample, in `[0, 1]`; 0 means rejected.
    pub weights: Vec<f64>,
    /// Robust noise scale of the residuals, in the target's units.
    pub sigma: f64,
    /// Weighted least-squares solves taken.
    pub rounds: usize,
}

/// How a robust fit weighs and rejects samples.
#[derive(Debug, Clone, Copy)]
pub struct Robustness<'a> {
    /// Tukey's constant, in noise sigmas.
    pub tukey_c: f64,
    /// Smallest noise scale assumed, in the target's units.
    pub sigma_floor: f64,
    /// Weights to start from; `None` starts from a consensus of
    /// second-order curves.
    pub start: Option<&'a [f64]>,
    /// A fixed factor on each sample's least-squares weight (for example to
    /// even out uneven heading coverage); `None` is 1 for every sample. It
    /// does not enter the rejection.
    pub balance: Option<&'a [f64]>,
}

impl<'a> Robustness<'a> {
    /// Tukey's constant `tukey_c` and the floor, no start, no balance.
    pub fn new(tukey_c: f64, sigma_floor: f64) -> Self {
        Robustness {
            tukey_c,
            sigma_floor,
            start: None,
            balance: None,
        }
    }
}

/// `weights` times `balance`, sample by sample.
pub fn balanced(weights: &[f64], balance: Option<&[f64]>) -> Vec<f64> {
    match balance {
        Some(b) => weights.iter().zip(b).map(|(w, b)| w * b).collect(),
        None => weights.to_vec(),
    }
}

/// Tukey reweighting until the weights settle, with runs of samples offset
/// alike (in the order given) rejected as well.
pub fn fit_robust(
    cos: &[f64],
    sin: &[f64],
    target: &[f64],
    order: usize,
    how: &Robustness,
) -> Option<RobustFit> {
    let n = cos.len();
    let (tukey_c, sigma_floor) = (how.tukey_c, how.sigma_floor);
    let mut weights = match how.start {
        Some(w) => w.to_vec(),
        None => consensus_weights(cos, sin, target, sigma_floor),
    };
    // Beyond SOLVE_SAMPLES an evenly strided subset carries the solves (a
    // series of at most 65 coefficients gains nothing from more); every
    // sample still gets its weight.
    let stride = n.div_ceil(SOLVE_SAMPLES).max(1);
    let solve = |weights: &[f64]| {
        let mut w = balanced(weights, how.balance);
        if stride > 1 {
            for (i, x) in w.iter_mut().enumerate() {
                if i % stride != 0 {
                    *x = 0.0;
                }
            }
        }
        fit_weighted(cos, sin, target, &w, order)
    };
    let mut fit = solve(&weights)?;
    let mut residuals = vec![0.0; n];
    let mut sigma = sigma_floor;
    let mut rounds = 1;
    let residuals_of = |fit: &Harmonic, out: &mut [f64]| {
        for i in 0..n {
            out[i] = target[i] - fit.eval(cos[i], sin[i]);
        }
    };
    // Once the weights settle, runs of samples offset alike are rejected
    // too (`runs`), and the weights settle again without them.
    let mut in_runs = vec![false; n];
    let mut scans = 0;
    for _ in 0..MAX_ROUNDS {
        residuals_of(&fit, &mut residuals);
        let (s, change) = reweight(&residuals, &mut weights, &in_runs, tukey_c, sigma_floor);
        sigma = s;
        fit = solve(&weights)?;
        rounds += 1;
        if change < 1e-3 {
            residuals_of(&fit, &mut residuals);
            if scans == RUN_SCANS || flag_runs(&residuals, &weights, sigma, &mut in_runs) == 0 {
                break;
            }
            scans += 1;
        }
    }
    Some(RobustFit {
        harmonic: fit,
        weights,
        sigma,
        rounds,
    })
}

/// Start weights least squares cannot give: Tukey weights of the residuals
/// about the second-order curve most samples agree with (MSAC), its
/// threshold set by [`local_spread`]. Least squares would start from a fit
/// dragged by the disturbances.
fn consensus_weights(cos: &[f64], sin: &[f64], target: &[f64], sigma_floor: f64) -> Vec<f64> {
    let spread = local_spread(cos, sin, target, sigma_floor);
    let (start, sigma) = match consensus_residuals(cos, sin, target, spread) {
        Some(r) => {
            let sigma = mad_sigma(&r, sigma_floor);
            (r, sigma)
        }
        None => (local_residuals(cos, sin, target), spread),
    };
    start
        .iter()
        .map(|&r| tukey_weight(r, TUKEY_C * sigma))
        .collect()
}

/// Residuals about a running median of `target` round the circle (a robust
/// local level, which disturbed stretches shorter than its window cannot
/// move).
fn local_residuals(cos: &[f64], sin: &[f64], target: &[f64]) -> Vec<f64> {
    let angles: Vec<f64> = sin.iter().zip(cos).map(|(s, c)| s.atan2(*c)).collect();
    let level = running_median(
        &angles,
        target,
        START_HALF_WIDTH_DEG.to_radians(),
        START_GRID,
    );
    target.iter().zip(&level).map(|(t, l)| t - l).collect()
}

/// A rough robust noise scale of `target` that needs no model: the spread
/// of its residuals about a running median, at least `sigma_floor`.
pub fn local_spread(cos: &[f64], sin: &[f64], target: &[f64], sigma_floor: f64) -> f64 {
    mad_sigma(&local_residuals(cos, sin, target), sigma_floor)
}

/// Residuals of the second-order series that most samples agree with
/// (MSAC: random minimal subsets of five samples, each scored by its
/// truncated squared residuals over all samples). A smooth curve through the
/// majority cannot bend to follow a run of disturbed samples, even where
/// they outnumber the clean ones locally.
fn consensus_residuals(cos: &[f64], sin: &[f64], target: &[f64], sigma: f64) -> Option<Vec<f64>> {
    let n = cos.len();
    if n < 10 {
        return None;
    }
    let tau2 = (3.0 * sigma).max(1e-9).powi(2);
    // Candidates are scored on an evenly strided subset of a large data set.
    let stride = n.div_ceil(CONSENSUS_SCORED).max(1);
    let mut rng = crate::rng::Rng::new(CONSENSUS_SEED);
    let mut best: Option<(f64, Harmonic)> = None;
    let mut w = vec![0.0; n];
    for _ in 0..CONSENSUS_TRIALS {
        for x in w.iter_mut() {
            *x = 0.0;
        }
        for _ in 0..5 {
            w[rng.below(n)] = 1.0;
        }
        let Some(fit) = fit_weighted(cos, sin, target, &w, 2) else {
            continue;
        };
        let cost: f64 = (0..n)
            .step_by(stride)
            .map(|i| (target[i] - fit.eval(cos[i], sin[i])).powi(2).min(tau2))
            .sum();
        if best.as_ref().is_none_or(|(b, _)| cost < *b) {
            best = Some((cost, fit));
        }
    }
    let (_, fit) = best?;
    Some(
        (0..n)
            .map(|i| target[i] - fit.eval(cos[i], sin[i]))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_series_and_ignores_a_block_of_outliers() {
        let n = 360;
        let xs: Vec<f64> = (0..n).map(|i| (i as f64).to_radians()).collect();
        let cos: Vec<f64> = xs.iter().map(|x| x.cos()).collect();
        let sin: Vec<f64> = xs.iter().map(|x| x.sin()).collect();
        let truth = |x: f64| 0.1 + 0.3 * x.cos() - 0.2 * (2.0 * x).sin();
        let mut target: Vec<f64> = xs.iter().map(|&x| truth(x)).collect();
        for t in target.iter_mut().skip(100).take(20) {
            *t += 0.5;
        }
        let fit = fit_robust(&cos, &sin, &target, 3, &Robustness::new(TUKEY_C, 1e-6)).unwrap();
        for &x in &xs {
            let got = fit.harmonic.eval(x.cos(), x.sin());
            assert!((got - truth(x)).abs() < 1e-6, "at {x}: {got}");
        }
        assert!(fit.weights[100..120].iter().all(|&w| w == 0.0));
        assert_eq!(fit.weights.iter().filter(|&&w| w == 0.0).count(), 20);
        assert_eq!(fit.harmonic.order(), 3);
        for &x in &xs {
            let (y, dy) = fit.harmonic.eval_with_slope(x);
            assert!((y - truth(x)).abs() < 1e-6);
            let want = -0.3 * x.sin() - 0.4 * (2.0 * x).cos();
            assert!((dy - want).abs() < 1e-5, "{dy} vs {want}");
        }
    }
}
