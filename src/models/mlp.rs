//! The one-hidden-layer logsig network both network models share, written
//! once for `D` inputs: its parameter layout, its forward pass, its
//! back-propagated Jacobian for the solver, and its training by seeded
//! restarts (the paper's eq. 5 and 6, with slope `beta = 1` folded into the
//! weights).
//!
//! `y = c + sum_k v_k logsig(sum_d w_dk x_d + b_k)`, its parameters laid out
//! `[w_0 | ... | w_(D-1) | b | v | c]`, each block one entry per neuron.

use nalgebra::{DMatrix, DVector};

use crate::config::MAX_HIDDEN_NEURONS;
use crate::error::Error;
use crate::models::{Model, TrainData};
use crate::rng::Rng;
use crate::solve::lm::{levenberg_marquardt, levenberg_marquardt_within, LeastSquares};

/// The paper's eq. (6), `f(v) = 1 / (1 + e^{-v})`.
#[inline]
pub(crate) fn logsig(a: f64) -> f64 {
    1.0 / (1.0 + (-a).exp())
}

/// A network's weights, flat (see the module doc for the layout).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Mlp<const D: usize> {
    hidden: usize,
    theta: Vec<f64>,
}

impl<const D: usize> Mlp<D> {
    /// Number of weights of a network with `hidden` neurons.
    pub(crate) const fn param_count(hidden: usize) -> usize {
        (D + 2) * hidden + 1
    }

    /// A network from its flat weights; checks the size, the neuron count
    /// and that every weight is finite.
    pub(crate) fn new(hidden: usize, theta: Vec<f64>) -> Result<Self, String> {
        if hidden == 0 || hidden > MAX_HIDDEN_NEURONS as usize {
            return Err(format!(
                "network has {hidden} hidden neurons, expected 1..={MAX_HIDDEN_NEURONS}"
            ));
        }
        if theta.len() != Self::param_count(hidden) {
            return Err("network weight arrays have different lengths".into());
        }
        if !theta.iter().all(|x| x.is_finite()) {
            return Err("network has a non-finite weight".into());
        }
        Ok(Mlp { hidden, theta })
    }

    /// Checks that the network has the configuration's hidden neurons;
    /// used when a model is loaded.
    pub(crate) fn check_hidden(&self, config: &crate::config::Config) -> Result<(), String> {
        if self.hidden == config.hidden_neurons as usize {
            Ok(())
        } else {
            Err(format!(
                "network has {} hidden neurons but its config says {}",
                self.hidden, config.hidden_neurons
            ))
        }
    }

    /// Block `b` of the layout: `0..D` input weights, `D` biases, `D + 1`
    /// output weights.
    pub(crate) fn block(&self, b: usize) -> &[f64] {
        &self.theta[b * self.hidden..(b + 1) * self.hidden]
    }

    /// The weights, flat.
    pub(crate) fn weights(&self) -> &[f64] {
        &self.theta
    }

    /// The output bias.
    pub(crate) fn output_bias(&self) -> f64 {
        self.theta[(D + 2) * self.hidden]
    }

    /// Output and its gradient with respect to the inputs.
    pub(crate) fn eval_with_gradient(&self, x: &[f64; D]) -> (f64, [f64; D]) {
        let (h, t) = (self.hidden, &self.theta);
        let mut y = t[(D + 2) * h];
        let mut grad = [0.0; D];
        for k in 0..h {
            let z = logsig(pre_activation(t, h, x, k));
            let v = t[(D + 1) * h + k];
            y += v * z;
            let dz = v * z * (1.0 - z);
            for (d, g) in grad.iter_mut().enumerate() {
                *g += dz * t[d * h + k];
            }
        }
        (y, grad)
    }
}

/// Neuron `k`'s input `sum_d w_dk x_d + b_k`: the one place it is computed.
#[inline]
fn pre_activation<const D: usize>(theta: &[f64], h: usize, x: &[f64; D], k: usize) -> f64 {
    let mut a = theta[k] * x[0] + theta[D * h + k];
    for d in 1..D {
        a += theta[d * h + k] * x[d];
    }
    a
}

/// Output of the network `theta` at `x`, the hidden activations into `z`.
#[inline]
fn forward<const D: usize>(theta: &[f64], h: usize, x: &[f64; D], z: &mut [f64]) -> f64 {
    let mut y = theta[(D + 2) * h];
    for k in 0..h {
        z[k] = logsig(pre_activation(theta, h, x, k));
        y += theta[(D + 1) * h + k] * z[k];
    }
    y
}

/// The rows a network fit sees: inputs, targets and row scales
/// `sqrt(weight) / sigma`.
#[derive(Debug, Clone)]
struct Rows<const D: usize> {
    hidden: usize,
    x: Vec<[f64; D]>,
    target: Vec<f64>,
    scale: Vec<f64>,
}

impl<const D: usize> Rows<D> {
    /// The samples with a positive least-squares weight.
    fn new<E: Encoding<D>>(data: &TrainData, hidden: usize, weights: &[f64], sigma: f64) -> Self {
        let sigma = sigma / E::RAD_PER_UNIT;
        let mut rows = Rows {
            hidden,
            x: vec![],
            target: vec![],
            scale: vec![],
        };
        for (i, &w) in weights.iter().enumerate() {
            if w > 0.0 {
                rows.x.push(E::input(data, i));
                rows.target.push(E::target(data, i));
                rows.scale.push(w.sqrt() / sigma);
            }
        }
        rows
    }

    /// Every k-th row, scaled by `sqrt(k)` so the data term keeps its weight
    /// against the decay; at most about `max` rows.
    fn strided(&self, max: usize) -> Self {
        let k = self.x.len().div_ceil(max.max(1)).max(1);
        let factor = (k as f64).sqrt();
        Rows {
            hidden: self.hidden,
            x: self.x.iter().step_by(k).copied().collect(),
            target: self.target.iter().step_by(k).copied().collect(),
            scale: self.scale.iter().step_by(k).map(|s| s * factor).collect(),
        }
    }

    /// Given the hidden layer, the output layer is linear: solve it by
    /// weighted ridge least squares, so every restart starts from a
    /// sensible fit.
    fn fit_output_layer(&self, theta: &mut [f64], decay: f64) {
        let h = self.hidden;
        let q = h + 1;
        let mut m = DMatrix::<f64>::zeros(q, q);
        let mut rhs = DVector::<f64>::zeros(q);
        let mut z = vec![0.0; q];
        for i in 0..self.x.len() {
            forward(theta, h, &self.x[i], &mut z[..h]);
            z[h] = 1.0;
            let w = self.scale[i] * self.scale[i];
            for r in 0..q {
                rhs[r] += w * z[r] * self.target[i];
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
            theta[(D + 1) * h..].copy_from_slice(x.as_slice());
        }
    }
}

impl<const D: usize> LeastSquares for Rows<D> {
    /// The hidden activations, `hidden` per row.
    type Cache = Vec<f64>;

    fn rows(&self) -> usize {
        self.x.len()
    }

    fn cache(&self) -> Vec<f64> {
        vec![0.0; self.x.len() * self.hidden]
    }

    fn residuals(&self, theta: &[f64], z: &mut Vec<f64>, r: &mut DVector<f64>) -> f64 {
        let h = self.hidden;
        let mut sum = 0.0;
        for i in 0..self.x.len() {
            let f = forward(theta, h, &self.x[i], &mut z[i * h..(i + 1) * h]);
            let ri = self.scale[i] * (self.target[i] - f);
            r[i] = ri;
            sum += ri * ri;
        }
        sum
    }

    fn jacobian(&self, theta: &[f64], z: &Vec<f64>, jac: &mut DMatrix<f64>) {
        let h = self.hidden;
        let n = self.x.len();
        let (ob, ov, oc) = (D * h, (D + 1) * h, (D + 2) * h);
        assert_eq!(jac.shape(), (n, oc + 1));
        // Column by column (the matrix is column-major): each hidden unit's
        // columns are written row after row, not one strided store per
        // entry.
        let columns = jac.as_mut_slice();
        for k in 0..h {
            for (i, (x, &sc)) in self.x.iter().zip(&self.scale).enumerate() {
                let zk = z[i * h + k];
                let d = sc * theta[ov + k] * zk * (1.0 - zk);
                for (dim, xd) in x.iter().enumerate() {
                    columns[(dim * h + k) * n + i] = d * xd;
                }
                columns[(ob + k) * n + i] = d;
                columns[(ov + k) * n + i] = sc * zk;
            }
        }
        columns[oc * n..].copy_from_slice(&self.scale);
    }
}

/// How a network model presents the samples to an `Mlp<D>`: its input,
/// its target and how a residual wraps, in the network's own units.
pub(crate) trait Encoding<const D: usize> {
    /// Radians of heading per unit of the target.
    const RAD_PER_UNIT: f64;
    /// The network input of sample `i`.
    fn input(data: &TrainData, i: usize) -> [f64; D];
    /// The target of sample `i`.
    fn target(data: &TrainData, i: usize) -> f64;
    /// A residual in target units, wrapped onto the circle.
    fn wrap(r: f64) -> f64;
    /// The start weights of restart `restart`.
    fn start(hidden: usize, restart: usize, rng: &mut Rng) -> Vec<f64>;
    /// The trained correction.
    fn correction(net: &Mlp<D>, offset_deg: f64) -> crate::models::Correction;
}

/// Most samples a fit sees: beyond it an evenly strided subset carries the
/// fit. The network's few dozen weights gain nothing measurable from more,
/// and the Jacobian of ten million samples would need gigabytes; robust
/// weights are still set for every sample.
const FIT_SAMPLES: usize = 50_000;
/// Most samples the restarts see, so their cost does not grow with the
/// data; the winner is then refined on the larger subset.
const RESTART_SAMPLES: usize = 2000;
/// Iterations each restart gets before the best one is run to convergence.
const SCREEN_ITERATIONS: usize = 15;
/// Reweighting rounds before each run scan: each is a full refit.
const REWEIGHT_ROUNDS: usize = 4;
/// Iterations of a cross-validation refit: it starts from the final
/// network, a few steps from the fold's own optimum.
const CV_ITERATIONS: usize = 10;
/// Most samples a cross-validation refit sees; the estimate is then
/// slightly pessimistic on large windows, and its cost bounded.
const CV_SAMPLES: usize = 4000;

/// What training a network needs from the configuration.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NetworkSettings {
    pub(crate) hidden: usize,
    pub(crate) restarts: usize,
    pub(crate) max_iterations: usize,
    pub(crate) weight_decay: f64,
    pub(crate) seed: u64,
}

/// A network model in training: the settings, the encoding and the weights.
pub(crate) struct NetworkFit<E, const D: usize> {
    settings: NetworkSettings,
    theta: Vec<f64>,
    /// The first fit starts from `theta` (a previous model's weights)
    /// rather than from the seeded restarts.
    warm: bool,
    encoding: std::marker::PhantomData<E>,
}

impl<E: Encoding<D>, const D: usize> NetworkFit<E, D> {
    /// A network not yet fitted.
    pub(crate) fn new(settings: NetworkSettings) -> Self {
        NetworkFit {
            settings,
            theta: vec![0.0; Mlp::<D>::param_count(settings.hidden)],
            warm: false,
            encoding: std::marker::PhantomData,
        }
    }

    /// The fit warm-started from `weights` (a trained network's), where
    /// they fit this network's size and are finite; else unchanged.
    pub(crate) fn starting_from(mut self, weights: Option<&[f64]>) -> Self {
        if let Some(w) = weights {
            if w.len() == self.theta.len() && w.iter().all(|x| x.is_finite()) {
                self.theta.copy_from_slice(w);
                self.warm = true;
            }
        }
        self
    }

    /// Per-weight decay: every weight but the output bias (the last one).
    fn decay(&self) -> Vec<f64> {
        let mut d = vec![self.settings.weight_decay; self.theta.len()];
        d[self.theta.len() - 1] = 0.0;
        d
    }

    fn rows(&self, data: &TrainData, weights: &[f64], sigma: f64) -> Rows<D> {
        Rows::new::<E>(data, self.settings.hidden, weights, sigma)
    }

    /// The fitted network, checked.
    pub(crate) fn network(&self) -> Result<Mlp<D>, Error> {
        Mlp::new(self.settings.hidden, self.theta.clone()).map_err(|e| {
            Error::TrainingFailed(format!("the optimiser produced an unusable network: {e}"))
        })
    }

    /// A copy refitted for a cross-validation fold: a few iterations from
    /// the current weights, on at most `CV_SAMPLES` samples.
    pub(crate) fn fold(&self, data: &TrainData, weights: &[f64], sigma: f64) -> Self {
        let rows = self.rows(data, weights, sigma).strided(CV_SAMPLES);
        let mut fold = self.clone();
        levenberg_marquardt_within(&rows, &mut fold.theta, &self.decay(), CV_ITERATIONS, 1e-3);
        fold
    }
}

impl<E, const D: usize> Clone for NetworkFit<E, D> {
    fn clone(&self) -> Self {
        NetworkFit {
            settings: self.settings,
            theta: self.theta.clone(),
            warm: self.warm,
            encoding: std::marker::PhantomData,
        }
    }
}

impl<E: Encoding<D> + 'static, const D: usize> Model for NetworkFit<E, D> {
    fn min_samples(&self) -> usize {
        Mlp::<D>::param_count(self.settings.hidden)
    }

    fn describe(&self) -> String {
        format!("{} hidden neurons", self.settings.hidden)
    }

    fn rounds_per_scan(&self) -> usize {
        REWEIGHT_ROUNDS
    }

    /// Seeded restarts, each screened by a short run on a strided subset;
    /// the best is run to convergence on the subset, then on up to
    /// `FIT_SAMPLES` samples.
    fn fit(&mut self, data: &TrainData, weights: &[f64], sigma: f64) -> Result<usize, Error> {
        let s = self.settings;
        let decay = self.decay();
        let mut rng = Rng::new(s.seed);
        let active = self.rows(data, weights, sigma).strided(FIT_SAMPLES);
        if self.warm {
            // From the previous model: a few steps from the optimum.
            let its = levenberg_marquardt(&active, &mut self.theta, &decay, s.max_iterations).1;
            return Ok(its);
        }
        let subset = active.strided(RESTART_SAMPLES);
        let screen = if s.restarts > 1 {
            SCREEN_ITERATIONS.min(s.max_iterations)
        } else {
            s.max_iterations
        };
        let mut iterations = 0;
        let mut best: Option<(Vec<f64>, f64)> = None;
        for restart in 0..s.restarts.max(1) {
            let mut theta = E::start(s.hidden, restart, &mut rng);
            subset.fit_output_layer(&mut theta, s.weight_decay);
            let (loss, its) = levenberg_marquardt(&subset, &mut theta, &decay, screen);
            iterations += its;
            if loss.is_finite() && best.as_ref().is_none_or(|(_, b)| loss < *b) {
                best = Some((theta, loss));
            }
        }
        let (mut theta, _) =
            best.ok_or_else(|| Error::TrainingFailed("no restart reached a finite loss".into()))?;
        if screen < s.max_iterations {
            iterations += levenberg_marquardt(&subset, &mut theta, &decay, s.max_iterations).1;
        }
        if subset.rows() < active.rows() {
            iterations += levenberg_marquardt(&active, &mut theta, &decay, s.max_iterations).1;
        }
        self.theta = theta;
        Ok(iterations)
    }

    fn refit(&mut self, data: &TrainData, weights: &[f64], sigma: f64) -> usize {
        let active = self.rows(data, weights, sigma).strided(FIT_SAMPLES);
        let decay = self.decay();
        levenberg_marquardt(
            &active,
            &mut self.theta,
            &decay,
            self.settings.max_iterations,
        )
        .1
    }

    fn fold_fit(&self, data: &TrainData, weights: &[f64], sigma: f64) -> Option<Box<dyn Model>> {
        Some(Box::new(self.fold(data, weights, sigma)))
    }

    fn residual(&self, data: &TrainData, i: usize) -> f64 {
        let mut z = [0.0; MAX_HIDDEN_NEURONS as usize];
        let y = forward(
            &self.theta,
            self.settings.hidden,
            &E::input(data, i),
            &mut z,
        );
        E::wrap(E::target(data, i) - y) * E::RAD_PER_UNIT
    }

    fn correction(&self, offset_deg: f64) -> Result<crate::models::Correction, Error> {
        Ok(E::correction(&self.network()?, offset_deg))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_matches_finite_differences() {
        let theta = vec![
            1.5, -0.7, 0.2, 0.3, 2.0, -1.1, 0.1, -0.4, 0.9, 0.8, -1.2, 0.5, 0.05,
        ];
        let net = Mlp::<2>::new(3, theta).unwrap();
        let x = [0.3, -0.8];
        let (y, g) = net.eval_with_gradient(&x);
        for d in 0..2 {
            let e = 1e-6;
            let (mut hi, mut lo) = (x, x);
            hi[d] += e;
            lo[d] -= e;
            let fd = (net.eval_with_gradient(&hi).0 - net.eval_with_gradient(&lo).0) / (2.0 * e);
            assert!((g[d] - fd).abs() < 1e-7, "{} vs {fd}", g[d]);
        }
        let mut z = [0.0; 3];
        assert_eq!(forward(&net.theta, 3, &x, &mut z), y);
    }

    #[test]
    fn logsig_saturates_without_nan() {
        assert_eq!(logsig(-1000.0), 0.0);
        assert_eq!(logsig(1000.0), 1.0);
        assert_eq!(logsig(0.0), 0.5);
    }

    #[test]
    fn new_checks_sizes_and_finiteness() {
        assert!(Mlp::<1>::new(2, vec![0.0; 7]).is_ok());
        assert!(Mlp::<1>::new(2, vec![0.0; 6]).is_err());
        assert!(Mlp::<1>::new(0, vec![0.0; 1]).is_err());
        assert!(Mlp::<1>::new(2, vec![f64::NAN; 7]).is_err());
    }
}
