//! Levenberg-Marquardt for a one-hidden-layer logsig network with one or two
//! inputs, on weighted, regularised least squares.
//!
//! The loss is `sum_i (scale_i * (target_i - f(x_i)))^2 + sum_j decay_j
//! theta_j^2`. The Jacobian comes from back-propagation; `J^T J` from the
//! blocked matrix product. A few dozen weights and thousands of samples are
//! the textbook case for this method.
//!
//! Parameters are laid out `[w1 | w2 (two inputs only) | b | v | c]`: input
//! weights, hidden biases, output weights, output bias.

use nalgebra::{DMatrix, DVector};

use crate::network::logsig;

/// Samples a fit sees: one or two input features, a target and a row
/// scale `sqrt(weight) / sigma`.
#[derive(Debug, Clone)]
pub(crate) struct Problem {
    inputs: usize,
    f1: Vec<f64>,
    f2: Vec<f64>,
    target: Vec<f64>,
    scale: Vec<f64>,
}

/// Number of weights of a network with `inputs` inputs and `hidden` neurons.
pub(crate) fn param_count(inputs: usize, hidden: usize) -> usize {
    (inputs + 2) * hidden + 1
}

impl Problem {
    /// The samples `i` with `weights[i] > 0` and `keep(i)`. `f2` is ignored
    /// for one input.
    pub(crate) fn new(
        inputs: usize,
        features: (&[f64], &[f64]),
        target: &[f64],
        weights: &[f64],
        sigma: f64,
        keep: impl Fn(usize) -> bool,
    ) -> Self {
        let mut p = Problem {
            inputs,
            f1: vec![],
            f2: vec![],
            target: vec![],
            scale: vec![],
        };
        for i in 0..target.len() {
            if weights[i] > 0.0 && keep(i) {
                p.f1.push(features.0[i]);
                p.f2.push(if inputs == 2 { features.1[i] } else { 0.0 });
                p.target.push(target[i]);
                p.scale.push(weights[i].sqrt() / sigma);
            }
        }
        p
    }

    pub(crate) fn len(&self) -> usize {
        self.f1.len()
    }

    /// Every k-th sample, rows scaled by `sqrt(k)` so the data term keeps
    /// its weight against the decay; at most about `max` samples.
    pub(crate) fn strided(&self, max: usize) -> Problem {
        let k = self.len().div_ceil(max.max(1)).max(1);
        let factor = (k as f64).sqrt();
        let pick = |v: &[f64], f: f64| v.iter().step_by(k).map(|x| x * f).collect();
        Problem {
            inputs: self.inputs,
            f1: pick(&self.f1, 1.0),
            f2: pick(&self.f2, 1.0),
            target: pick(&self.target, 1.0),
            scale: pick(&self.scale, factor),
        }
    }
}

/// Offsets of the parameter blocks: (w2, b, v, c); w2 == w1 block for one input.
fn offsets(inputs: usize, h: usize) -> (usize, usize, usize, usize) {
    let w2 = if inputs == 2 { h } else { 0 };
    (w2, inputs * h, (inputs + 1) * h, (inputs + 2) * h)
}

/// Network output at one input.
pub(crate) fn predict(theta: &[f64], inputs: usize, h: usize, f1: f64, f2: f64) -> f64 {
    let (o2, ob, ov, oc) = offsets(inputs, h);
    let mut y = theta[oc];
    for k in 0..h {
        let mut a = theta[k] * f1 + theta[ob + k];
        if inputs == 2 {
            a += theta[o2 + k] * f2;
        }
        y += theta[ov + k] * logsig(a);
    }
    y
}

/// Given the hidden layer, the output layer is linear: solve it by weighted
/// ridge least squares, so every restart starts from a sensible fit.
pub(crate) fn fit_output_layer(theta: &mut [f64], h: usize, p: &Problem, decay: f64) {
    let (o2, ob, ov, _) = offsets(p.inputs, h);
    let q = h + 1;
    let mut m = DMatrix::<f64>::zeros(q, q);
    let mut rhs = DVector::<f64>::zeros(q);
    let mut z = vec![0.0; q];
    for i in 0..p.len() {
        for k in 0..h {
            let mut a = theta[k] * p.f1[i] + theta[ob + k];
            if p.inputs == 2 {
                a += theta[o2 + k] * p.f2[i];
            }
            z[k] = logsig(a);
        }
        z[h] = 1.0;
        let w = p.scale[i] * p.scale[i];
        for r in 0..q {
            rhs[r] += w * z[r] * p.target[i];
            for c in 0..=r {
                m[(r, c)] += w * z[r] * z[c];
            }
        }
    }
    for r in 0..q {
        for c in 0..r {
            m[(c, r)] = m[(r, c)];
        }
        m[(r, r)] += if r < h { decay } else { 0.0 } + 1e-9;
    }
    if let Some(ch) = m.cholesky() {
        let x = ch.solve(&rhs);
        theta[ov..ov + q].copy_from_slice(x.as_slice());
    }
}

/// Forward pass: hidden activations into `z` (H per sample) and weighted
/// residuals into `r`. Returns the data term `sum r^2`.
fn forward(theta: &[f64], h: usize, p: &Problem, z: &mut [f64], r: &mut DVector<f64>) -> f64 {
    let (o2, ob, ov, oc) = offsets(p.inputs, h);
    let two = p.inputs == 2;
    let mut sum = 0.0;
    for i in 0..p.len() {
        let (x1, x2) = (p.f1[i], p.f2[i]);
        let zi = &mut z[i * h..(i + 1) * h];
        let mut f = theta[oc];
        for k in 0..h {
            let mut a = theta[k] * x1 + theta[ob + k];
            if two {
                a += theta[o2 + k] * x2;
            }
            zi[k] = logsig(a);
            f += theta[ov + k] * zi[k];
        }
        let ri = p.scale[i] * (p.target[i] - f);
        r[i] = ri;
        sum += ri * ri;
    }
    sum
}

/// Weighted Jacobian of the output by back-propagation, from the
/// activations of the last forward pass at `theta`.
fn jacobian(theta: &[f64], h: usize, p: &Problem, z: &[f64], jac: &mut DMatrix<f64>) {
    let (o2, ob, ov, oc) = offsets(p.inputs, h);
    let two = p.inputs == 2;
    for i in 0..p.len() {
        let (x1, x2, sc) = (p.f1[i], p.f2[i], p.scale[i]);
        let zi = &z[i * h..(i + 1) * h];
        for k in 0..h {
            let d = sc * theta[ov + k] * zi[k] * (1.0 - zi[k]);
            jac[(i, k)] = d * x1;
            if two {
                jac[(i, o2 + k)] = d * x2;
            }
            jac[(i, ob + k)] = d;
            jac[(i, ov + k)] = sc * zi[k];
        }
        jac[(i, oc)] = sc;
    }
}

fn penalty(theta: &[f64], decay: &[f64]) -> f64 {
    theta.iter().zip(decay).map(|(t, d)| d * t * t).sum()
}

/// Levenberg-Marquardt stops when an accepted step lowers the loss by less
/// than this (units: one sample's squared normalised residual).
const LOSS_TOLERANCE: f64 = 1e-2;

/// Minimises the loss from the given start. Returns the final loss and the
/// iterations taken.
pub(crate) fn levenberg_marquardt(
    theta: &mut [f64],
    h: usize,
    p: &Problem,
    decay: &[f64],
    max_iterations: usize,
) -> (f64, usize) {
    let n = p.len();
    let np = theta.len();
    let mut jac = DMatrix::<f64>::zeros(n, np);
    let mut r = DVector::<f64>::zeros(n);
    let mut z = vec![0.0; n * h];
    let mut r_trial = DVector::<f64>::zeros(n);
    let mut z_trial = vec![0.0; n * h];
    let mut loss = forward(theta, h, p, &mut z, &mut r) + penalty(theta, decay);
    let mut mu = 1e-3;
    let mut nu = 2.0;
    let mut trial = vec![0.0; np];
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        jacobian(theta, h, p, &z, &mut jac);
        // J^T J through the blocked matrix product (matrixmultiply): it is
        // most of the cost of an iteration.
        let jt = jac.transpose();
        let mut normal = &jt * &jac;
        let mut grad = &jt * &r;
        for j in 0..np {
            normal[(j, j)] += decay[j];
            grad[j] -= decay[j] * theta[j];
        }
        // Nielsen's damping update: shrink mu by how well the quadratic model
        // predicted the gain, grow it geometrically on a failed step.
        let mut accepted = None;
        while mu < 1e12 {
            let mut damped = normal.clone();
            for j in 0..np {
                damped[(j, j)] += mu * (normal[(j, j)] + 1e-12);
            }
            let Some(ch) = damped.cholesky() else {
                mu *= nu;
                nu *= 2.0;
                continue;
            };
            let step = ch.solve(&grad);
            let mut predicted = 0.0;
            for j in 0..np {
                trial[j] = theta[j] + step[j];
                predicted += step[j] * (grad[j] + mu * (normal[(j, j)] + 1e-12) * step[j]);
            }
            let trial_loss =
                forward(&trial, h, p, &mut z_trial, &mut r_trial) + penalty(&trial, decay);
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
