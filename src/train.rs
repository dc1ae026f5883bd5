//! Training the network: robust, regularised Levenberg-Marquardt.
//!
//! A few dozen weights and a few thousand samples are the textbook case for
//! Levenberg-Marquardt: the Jacobian comes from back-propagation (one
//! forward and one backward pass per sample) and the normal equations are
//! tiny. Around it:
//!
//! 1. a robust harmonic pre-fit finds the disturbed samples and the noise
//!    scale before the network sees any data, so no restart starts from a
//!    fit dragged by the disturbances;
//! 2. weight decay keeps the 49 weights from bending around what is left of
//!    the disturbances and the noise;
//! 3. several seeded restarts, the best penalised loss wins;
//! 4. Tukey reweighting on the network's own residuals, warm-started, until
//!    the weights settle (iteratively reweighted least squares).
//!
//! Everything is sequential and seeded: the same data in the same order and
//! the same settings give a bit-identical network.

use nalgebra::{DMatrix, DVector};

use crate::harmonic;
use crate::network::{logsig, Network};
use crate::rng::Rng;
use crate::robust::{mad_sigma, tukey_weight};

/// Training samples in the network's own units: the compass heading as
/// `(cos, sin)` and the centred correction in radians.
#[derive(Debug, Clone, Default)]
pub struct TrainData {
    /// `cos` of the compass heading.
    pub cos: Vec<f64>,
    /// `sin` of the compass heading.
    pub sin: Vec<f64>,
    /// Correction (reference - compass - centre), radians, wrapped to (-pi, pi].
    pub target: Vec<f64>,
}

impl TrainData {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.cos.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.cos.is_empty()
    }
}

/// What the trainer needs to know from the configuration.
#[derive(Debug, Clone)]
pub struct TrainSettings {
    /// Hidden neurons.
    pub hidden: usize,
    /// Seeded restarts (at least 1).
    pub restarts: usize,
    /// Levenberg-Marquardt iterations per restart and per reweighting round.
    pub max_iterations: usize,
    /// Weight decay, in units of one sample's normalised squared residual.
    pub weight_decay: f64,
    /// Robust (Tukey) loss; false gives plain least squares.
    pub robust: bool,
    /// Seed of the restarts.
    pub seed: u64,
}

/// A trained network and what training learned about the samples.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// The network.
    pub network: Network,
    /// Final weight of each sample in `[0, 1]`; 0 marks a rejected sample.
    pub weights: Vec<f64>,
    /// Robust noise scale of the residuals, radians.
    pub sigma: f64,
    /// Levenberg-Marquardt iterations, all restarts and rounds together.
    pub iterations: usize,
}

/// Smallest noise scale the robust weights assume (radians, ~0.006 deg):
/// noise-free data would otherwise make the Tukey cut reject model error.
const SIGMA_FLOOR: f64 = 1e-4;
/// Order of the robust harmonic pre-fit.
const PREFIT_ORDER: usize = 6;
/// Levenberg-Marquardt stops when an accepted step lowers the loss by less
/// than this (units: one sample's squared normalised residual).
const LOSS_TOLERANCE: f64 = 1e-2;
/// Iterations each restart gets before the best one is run to convergence.
const SCREEN_ITERATIONS: usize = 15;
/// Tukey's constant for the network's reweighting rounds, in noise sigmas.
/// The textbook 4.685 (95 % efficiency on pure Gaussian noise) keeps the
/// small disturbances, which offset a stretch of headings by two to four
/// sigmas and bend the fit; 3.0 rejects them. On the paper's protocol it
/// cuts the noise-free error at 25 % disturbed data from 0.52 to 0.36
/// degrees for a loss of 0.006 at 6.25 % (`examples/paper_tables`).
const REJECT_C: f64 = 3.0;
/// Most samples the restarts see (see [`Active::strided`]).
const RESTART_SAMPLES: usize = 2000;
/// Tukey reweighting rounds after the restarts.
const REWEIGHT_ROUNDS: usize = 4;

/// Trains a network on `data`. Errors carry a human-readable reason.
pub fn fit(data: &TrainData, s: &TrainSettings) -> Result<TrainOutcome, String> {
    let n = data.len();
    let order = PREFIT_ORDER.min(n.saturating_sub(1) / 4).max(1);
    let prefit = harmonic::fit_robust(&data.cos, &data.sin, &data.target, order, SIGMA_FLOOR)
        .ok_or("the harmonic pre-fit is singular (too few distinct headings)")?;
    let mut sigma = prefit.sigma;
    let mut weights = if s.robust {
        prefit.weights
    } else {
        vec![1.0; n]
    };

    let decay = decay_vector(s.hidden, s.weight_decay);
    let mut rng = Rng::new(s.seed);
    let mut iterations = 0;
    let mut best: Option<(Vec<f64>, f64)> = None;
    let active = Active::new(data, &weights, sigma);
    // Restarts run on an evenly strided subset of a large data set, so their
    // cost does not grow with it; the winner is then refined on everything.
    let subset = active.strided(RESTART_SAMPLES);
    // With several restarts each is screened by a short run and only the
    // best is run to convergence.
    let screen = if s.restarts > 1 {
        SCREEN_ITERATIONS.min(s.max_iterations)
    } else {
        s.max_iterations
    };
    for restart in 0..s.restarts.max(1) {
        let mut theta = initial_params(s.hidden, restart, &mut rng);
        fit_output_layer(&mut theta, s.hidden, &subset, s.weight_decay);
        let (obj, its) = levenberg_marquardt(&mut theta, s.hidden, &subset, &decay, screen);
        iterations += its;
        if obj.is_finite() && best.as_ref().is_none_or(|(_, b)| obj < *b) {
            best = Some((theta, obj));
        }
    }
    let (mut theta, _) = best.ok_or("no restart reached a finite loss")?;
    if screen < s.max_iterations {
        let (_, its) = levenberg_marquardt(&mut theta, s.hidden, &subset, &decay, s.max_iterations);
        iterations += its;
    }
    if subset.len() < active.len() {
        let (_, its) = levenberg_marquardt(&mut theta, s.hidden, &active, &decay, s.max_iterations);
        iterations += its;
    }

    if s.robust {
        let mut residuals = vec![0.0; n];
        for _ in 0..REWEIGHT_ROUNDS {
            let net = Network::from_params(s.hidden, &theta);
            for i in 0..n {
                residuals[i] = data.target[i] - net.eval(data.cos[i], data.sin[i]);
            }
            sigma = mad_sigma(&residuals, SIGMA_FLOOR);
            let mut change = 0.0f64;
            for i in 0..n {
                let w = tukey_weight(residuals[i], REJECT_C * sigma);
                change = change.max((w - weights[i]).abs());
                weights[i] = w;
            }
            if change < 1e-3 {
                break;
            }
            let active = Active::new(data, &weights, sigma);
            let (_, its) =
                levenberg_marquardt(&mut theta, s.hidden, &active, &decay, s.max_iterations);
            iterations += its;
        }
    }

    let network = Network::from_params(s.hidden, &theta);
    if network.validate().is_err() {
        return Err("the optimiser produced non-finite weights".into());
    }
    Ok(TrainOutcome {
        network,
        weights,
        sigma,
        iterations,
    })
}

/// The samples with non-zero weight, each with its row scale
/// `sqrt(weight) / sigma`, so the data term is `sum (scale * residual)^2`.
struct Active {
    cos: Vec<f64>,
    sin: Vec<f64>,
    target: Vec<f64>,
    scale: Vec<f64>,
}

impl Active {
    fn new(data: &TrainData, weights: &[f64], sigma: f64) -> Self {
        let mut a = Active {
            cos: vec![],
            sin: vec![],
            target: vec![],
            scale: vec![],
        };
        for i in 0..data.len() {
            if weights[i] > 0.0 {
                a.cos.push(data.cos[i]);
                a.sin.push(data.sin[i]);
                a.target.push(data.target[i]);
                a.scale.push(weights[i].sqrt() / sigma);
            }
        }
        a
    }

    fn len(&self) -> usize {
        self.cos.len()
    }

    /// Every k-th sample, with rows scaled by `sqrt(k)` so the data term
    /// keeps its weight against the decay; at most about `max` samples.
    fn strided(&self, max: usize) -> Active {
        let k = self.len().div_ceil(max.max(1)).max(1);
        let factor = (k as f64).sqrt();
        let pick = |v: &[f64], f: f64| v.iter().step_by(k).map(|x| x * f).collect();
        Active {
            cos: pick(&self.cos, 1.0),
            sin: pick(&self.sin, 1.0),
            target: pick(&self.target, 1.0),
            scale: pick(&self.scale, factor),
        }
    }
}

/// Per-weight decay: every weight but the output bias.
fn decay_vector(hidden: usize, weight_decay: f64) -> Vec<f64> {
    let mut d = vec![weight_decay; Network::weight_count(hidden)];
    d[4 * hidden] = 0.0;
    d
}

/// Start of restart `r`: restart 0 spreads the neurons' preferred headings
/// evenly round the circle; the others draw them at random.
fn initial_params(hidden: usize, restart: usize, rng: &mut Rng) -> Vec<f64> {
    let h = hidden;
    let mut p = vec![0.0; Network::weight_count(h)];
    let tau = 2.0 * std::f64::consts::PI;
    for k in 0..h {
        let (phase, gain, bias) = if restart == 0 {
            (tau * k as f64 / h as f64, 2.0, 0.0)
        } else {
            (
                rng.range(0.0, tau),
                rng.range(1.0, 3.0),
                rng.range(-1.0, 1.0),
            )
        };
        p[k] = gain * phase.cos();
        p[h + k] = gain * phase.sin();
        p[2 * h + k] = bias;
    }
    p
}

/// Given the hidden layer, the output layer is linear: solve it by weighted
/// ridge least squares, so every restart starts from a sensible fit.
fn fit_output_layer(theta: &mut [f64], hidden: usize, a: &Active, weight_decay: f64) {
    let h = hidden;
    let q = h + 1;
    let mut m = DMatrix::<f64>::zeros(q, q);
    let mut rhs = DVector::<f64>::zeros(q);
    let mut z = vec![0.0; q];
    for i in 0..a.len() {
        for k in 0..h {
            z[k] = logsig(theta[k] * a.cos[i] + theta[h + k] * a.sin[i] + theta[2 * h + k]);
        }
        z[h] = 1.0;
        let w = a.scale[i] * a.scale[i];
        for r in 0..q {
            rhs[r] += w * z[r] * a.target[i];
            for c in 0..=r {
                m[(r, c)] += w * z[r] * z[c];
            }
        }
    }
    for r in 0..q {
        for c in 0..r {
            m[(c, r)] = m[(r, c)];
        }
        m[(r, r)] += if r < h { weight_decay } else { 1e-9 };
    }
    if let Some(ch) = m.cholesky() {
        let x = ch.solve(&rhs);
        theta[3 * h..3 * h + q].copy_from_slice(x.as_slice());
    }
}

/// Forward pass: hidden activations into `z` (row-major, `H` per sample)
/// and weighted residuals `scale * (target - f)` into `r`. Returns the data
/// term `sum r^2`.
fn forward(theta: &[f64], h: usize, a: &Active, z: &mut [f64], r: &mut DVector<f64>) -> f64 {
    let (wc, rest) = theta.split_at(h);
    let (ws, rest) = rest.split_at(h);
    let (b, rest) = rest.split_at(h);
    let (v, c) = rest.split_at(h);
    let mut sum = 0.0;
    for i in 0..a.len() {
        let (ci, si) = (a.cos[i], a.sin[i]);
        let zi = &mut z[i * h..(i + 1) * h];
        let mut f = c[0];
        for k in 0..h {
            zi[k] = logsig(wc[k] * ci + ws[k] * si + b[k]);
            f += v[k] * zi[k];
        }
        let ri = a.scale[i] * (a.target[i] - f);
        r[i] = ri;
        sum += ri * ri;
    }
    sum
}

/// Weighted Jacobian of the output by back-propagation, from the
/// activations of the last forward pass at `theta`.
fn jacobian(theta: &[f64], h: usize, a: &Active, z: &[f64], jac: &mut DMatrix<f64>) {
    let v = &theta[3 * h..4 * h];
    for i in 0..a.len() {
        let (ci, si, sc) = (a.cos[i], a.sin[i], a.scale[i]);
        let zi = &z[i * h..(i + 1) * h];
        for k in 0..h {
            let d = sc * v[k] * zi[k] * (1.0 - zi[k]);
            jac[(i, k)] = d * ci;
            jac[(i, h + k)] = d * si;
            jac[(i, 2 * h + k)] = d;
            jac[(i, 3 * h + k)] = sc * zi[k];
        }
        jac[(i, 4 * h)] = sc;
    }
}

fn penalty(theta: &[f64], decay: &[f64]) -> f64 {
    theta.iter().zip(decay).map(|(t, d)| d * t * t).sum()
}

/// Minimises `sum (scale * (target - f))^2 + sum decay_j theta_j^2` from the
/// given start. Returns the final loss and the iterations taken.
fn levenberg_marquardt(
    theta: &mut [f64],
    h: usize,
    a: &Active,
    decay: &[f64],
    max_iterations: usize,
) -> (f64, usize) {
    let n = a.len();
    let p = theta.len();
    let mut jac = DMatrix::<f64>::zeros(n, p);
    let mut r = DVector::<f64>::zeros(n);
    let mut z = vec![0.0; n * h];
    let mut r_trial = DVector::<f64>::zeros(n);
    let mut z_trial = vec![0.0; n * h];
    let mut loss = forward(theta, h, a, &mut z, &mut r) + penalty(theta, decay);
    let mut mu = 1e-3;
    let mut nu = 2.0;
    let mut trial = vec![0.0; p];
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        jacobian(theta, h, a, &z, &mut jac);
        // J^T J through the blocked matrix product (matrixmultiply): it is
        // most of the cost of an iteration.
        let jt = jac.transpose();
        let mut normal = &jt * &jac;
        let mut grad = &jt * &r;
        for j in 0..p {
            normal[(j, j)] += decay[j];
            grad[j] -= decay[j] * theta[j];
        }
        // Nielsen's damping update: shrink mu by how well the quadratic model
        // predicted the gain, grow it geometrically on a failed step.
        let mut accepted = None;
        while mu < 1e12 {
            let mut damped = normal.clone();
            for j in 0..p {
                damped[(j, j)] += mu * (normal[(j, j)] + 1e-12);
            }
            let Some(ch) = damped.cholesky() else {
                mu *= nu;
                nu *= 2.0;
                continue;
            };
            let step = ch.solve(&grad);
            let mut predicted = 0.0;
            for j in 0..p {
                trial[j] = theta[j] + step[j];
                predicted += step[j] * (grad[j] + mu * (normal[(j, j)] + 1e-12) * step[j]);
            }
            let trial_loss =
                forward(&trial, h, a, &mut z_trial, &mut r_trial) + penalty(&trial, decay);
            if trial_loss.is_finite() && trial_loss < loss {
                let rho = (loss - trial_loss) / predicted.max(f64::MIN_POSITIVE);
                mu *= (1.0 / 3.0f64).max(1.0 - (2.0 * rho - 1.0).powi(3));
                mu = mu.max(1e-12);
                nu = 2.0;
                accepted = Some(trial_loss);
                break;
            }
            mu *= nu;
            nu *= 2.0;
        }
        let Some(new_loss) = accepted else { break };
        theta.copy_from_slice(&trial);
        std::mem::swap(&mut z, &mut z_trial);
        std::mem::swap(&mut r, &mut r_trial);
        let improvement = loss - new_loss;
        loss = new_loss;
        // The data term is in units of squared noise sigmas: once a step
        // gains less than a hundredth of one, or a ten-thousandth of the
        // loss (far below the loss's own sampling noise of about
        // sqrt(2 n)), the fit has settled.
        if improvement < LOSS_TOLERANCE.max(1e-4 * loss) {
            break;
        }
    }
    (loss, iterations)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data_from(f: impl Fn(f64) -> f64, n: usize) -> TrainData {
        let mut d = TrainData::default();
        for i in 0..n {
            let x = i as f64 / n as f64 * 2.0 * std::f64::consts::PI;
            d.cos.push(x.cos());
            d.sin.push(x.sin());
            d.target.push(f(x));
        }
        d
    }

    fn settings() -> TrainSettings {
        TrainSettings {
            hidden: 12,
            restarts: 2,
            max_iterations: 200,
            weight_decay: 1e-3,
            robust: true,
            seed: 1,
        }
    }

    #[test]
    fn fits_a_smooth_periodic_function() {
        let f = |x: f64| 0.3 * x.sin() + 0.1 * (2.0 * x).cos() - 0.05;
        let d = data_from(f, 400);
        let out = fit(&d, &settings()).unwrap();
        for i in 0..d.len() {
            let got = out.network.eval(d.cos[i], d.sin[i]);
            assert!((got - d.target[i]).abs() < 2e-3, "{got} vs {}", d.target[i]);
        }
        assert!(out.iterations > 0);
    }

    #[test]
    fn is_deterministic() {
        let d = data_from(|x| 0.2 * (x + 0.3).sin(), 200);
        let a = fit(&d, &settings()).unwrap();
        let b = fit(&d, &settings()).unwrap();
        assert_eq!(a.network, b.network);
        assert_eq!(a.iterations, b.iterations);
    }

    #[test]
    fn rejects_a_disturbed_stretch() {
        let f = |x: f64| 0.3 * x.sin();
        let mut d = data_from(f, 480);
        for t in d.target.iter_mut().skip(200).take(15) {
            *t += 0.4;
        }
        let out = fit(&d, &settings()).unwrap();
        assert!(out.weights[200..215].iter().all(|&w| w == 0.0));
        let got = out.network.eval(d.cos[207], d.sin[207]);
        let want = f(207.0 / 480.0 * 2.0 * std::f64::consts::PI);
        assert!((got - want).abs() < 5e-3, "{got} vs {want}");
    }
}
