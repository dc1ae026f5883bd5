//! The one-hidden-layer logsig network both network models share, written
//! once for `D` inputs: its parameter layout, its forward pass, its
//! back-propagated Jacobian for the solver, and its training by seeded
//! restarts (the paper's eq. 5 and 6, with slope `beta = 1` folded into the
//! weights).
//!
//! `y = c + sum_k v_k logsig(sum_d w_dk x_d + b_k)`, its parameters laid out
//! `[w_0 | ... | w_(D-1) | b | v | c]`, each block one entry per neuron.

use std::cell::RefCell;
use std::ops::Range;

use nalgebra::{DMatrix, DVector};

use crate::config::MAX_HIDDEN_NEURONS;
use crate::cpu::{multiversion, Level};
use crate::error::Error;
use crate::models::{Model, TrainData};
use crate::rng::Rng;
use crate::solve::lm::{levenberg_marquardt, levenberg_marquardt_within, LeastSquares};

/// The paper's eq. (6), `f(v) = 1 / (1 + e^{-v})`: 0 below -709 (where
/// `e^{-v}` overflows), 1 above 708 (where it is below half an ulp of 1),
/// NaN for NaN.
#[inline(always)]
pub(crate) fn logsig(a: f64) -> f64 {
    let x = -a;
    let z = 1.0 / (1.0 + exp_within(x));
    if x > EXP_MAX {
        0.0
    } else {
        z
    }
}

/// Largest argument [`exp_within`] takes: `e^709` is finite, `2^1023`
/// its largest power of two.
const EXP_MAX: f64 = 709.0;
/// Smallest: `e^-708` is still a normal number.
const EXP_MIN: f64 = -708.0;

/// `e^x` for `x` in `[EXP_MIN, EXP_MAX]` (clamped there; NaN stays NaN),
/// within one ulp: fdlibm's `exp` (as musl has it), written without
/// branches, calls or table so that a loop of them vectorises; libm's
/// `exp` was a third of the network's training. Plain multiplies and adds
/// (no fused ones), so every CPU gives the same bits.
#[inline(always)]
// fdlibm's constants as it prints them.
#[allow(clippy::excessive_precision)]
fn exp_within(x: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    const INV_LN2: f64 = std::f64::consts::LOG2_E;
    // 1.5 * 2^52: adding it rounds to an integer, which then sits in the
    // low bits of the sum.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    const P1: f64 = 1.666_666_666_666_660_190_37e-1;
    const P2: f64 = -2.777_777_777_701_559_338_42e-3;
    const P3: f64 = 6.613_756_321_437_934_361_17e-5;
    const P4: f64 = -1.653_390_220_546_525_153_90e-6;
    const P5: f64 = 4.138_136_797_057_238_460_39e-8;
    // Comparisons rather than f64::clamp, which would turn NaN into a bound.
    let x = if x > EXP_MAX { EXP_MAX } else { x };
    let x = if x < EXP_MIN { EXP_MIN } else { x };
    // x = k ln 2 + r, |r| <= ln 2 / 2; k ln2_hi is exact.
    let shifted = x * INV_LN2 + ROUND;
    let k = shifted - ROUND;
    let hi = x - k * LN2_HI;
    let lo = k * LN2_LO;
    let r = hi - lo;
    // e^r from fdlibm's rational approximation.
    let rr = r * r;
    let c = r - rr * (P1 + rr * (P2 + rr * (P3 + rr * (P4 + rr * P5))));
    let er = 1.0 + (r * c / (2.0 - c) - lo + hi);
    // 2^k from its exponent bits; k is within -1021..=1023.
    let k_bits = shifted.to_bits().wrapping_sub(ROUND.to_bits());
    er * f64::from_bits(k_bits.wrapping_add(1023) << 52)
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

impl<const D: usize> Mlp<D> {
    /// [`Mlp::eval_with_gradient`] of every row of the input columns `x`,
    /// outputs into `y` and the gradient's components into `grad`: neuron
    /// after neuron over all rows, so that the loops vectorise (AVX-512 or
    /// AVX2 where the CPU has them), each row's sums in the order of the
    /// one-row form, to the bit its result. A model's 2049 table nodes
    /// were an eighth of the time a model took to load.
    pub(crate) fn eval_with_gradient_rows(
        &self,
        x: [&[f64]; D],
        y: &mut [f64],
        grad: [&mut [f64]; D],
    ) {
        gradient_rows(Level::best(), self, x, y, grad);
    }
}

multiversion! {
    /// [`gradient_rows_inline`] at `level` (no fused multiply-adds: the
    /// same bits on each).
    fn gradient_rows<const D: usize>(
        net: &Mlp<D>,
        x: [&[f64]; D],
        y: &mut [f64],
        grad: [&mut [f64]; D],
    ) = gradient_rows_inline;
}

#[inline(always)]
fn gradient_rows_inline<const D: usize>(
    net: &Mlp<D>,
    x: [&[f64]; D],
    y: &mut [f64],
    mut grad: [&mut [f64]; D],
) {
    let (h, t) = (net.hidden, &net.theta);
    let n = y.len();
    let x: [&[f64]; D] = std::array::from_fn(|d| &x[d][..n]);
    y.fill(t[(D + 2) * h]);
    for g in grad.iter_mut() {
        g[..n].fill(0.0);
    }
    for k in 0..h {
        let v = t[(D + 1) * h + k];
        for i in 0..n {
            let xi: [f64; D] = std::array::from_fn(|d| x[d][i]);
            let z = logsig(pre_activation(t, h, &xi, k));
            y[i] += v * z;
            let dz = v * z * (1.0 - z);
            for (d, g) in grad.iter_mut().enumerate() {
                g[i] += dz * t[d * h + k];
            }
        }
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

multiversion! {
    /// The network's outputs at the `y.len()` inputs whose coordinates are
    /// the columns `x` (input `d` of row `i` at `x[d][i]`), the hidden
    /// activations into `z` (neuron `k`'s at `z[k * n + i]`, `n = y.len()`):
    /// neuron after neuron over every row, so that each loop runs over rows
    /// independently and vectorises, each row's sums in the order of
    /// [`forward`] (to the bit its result).
    /// Eight rows at a time with AVX-512, four with AVX2: the same
    /// operations lane by lane (no fused multiply-adds), so the same bits.
    fn forward_rows<const D: usize>(
        theta: &[f64],
        h: usize,
        x: [&[f64]; D],
        z: &mut [f64],
        y: &mut [f64],
    ) = forward_rows_inline;
}

#[inline(always)]
fn forward_rows_inline<const D: usize>(
    theta: &[f64],
    h: usize,
    x: [&[f64]; D],
    z: &mut [f64],
    y: &mut [f64],
) {
    let n = y.len();
    let x: [&[f64]; D] = std::array::from_fn(|d| &x[d][..n]);
    y.fill(theta[(D + 2) * h]);
    for (k, zk) in z[..h * n].chunks_exact_mut(n.max(1)).enumerate().take(h) {
        let (w0, b) = (theta[k], theta[D * h + k]);
        for (i, zi) in zk.iter_mut().enumerate() {
            let mut a = w0 * x[0][i] + b;
            for d in 1..D {
                a += theta[d * h + k] * x[d][i];
            }
            *zi = logsig(a);
        }
        let v = theta[(D + 1) * h + k];
        for (yi, zi) in y.iter_mut().zip(zk.iter()) {
            *yi += v * zi;
        }
    }
}

/// Which samples a network fit's rows hold.
#[derive(Debug, Clone, Copy)]
enum Pick {
    /// Every k-th kept sample, to at most about this many rows (as
    /// [`Rows::strided`] would take them, without a copy of every sample
    /// first): a cross-validation fold, whose held-out samples a stride of
    /// indices could line up with.
    Kept(usize),
    /// The kept samples among those at every k-th index from an offset
    /// ([`crate::models::fit_indices`]): a fit's own, which the other
    /// samples' robust weights do not move.
    Index { stride: usize, from: usize },
}

/// The rows a network fit sees: inputs (one column per input), targets and
/// row scales `sqrt(weight) / sigma`.
#[derive(Debug, Clone)]
struct Rows<const D: usize> {
    hidden: usize,
    x: [Vec<f64>; D],
    target: Vec<f64>,
    scale: Vec<f64>,
}

impl<const D: usize> Rows<D> {
    /// The samples with a positive least-squares weight that `pick` takes,
    /// each row scaled by `sqrt(k)` for the stride `k` it picks at, so the
    /// data term keeps its weight against the decay.
    fn new<E: Encoding<D>>(
        data: &TrainData,
        hidden: usize,
        weights: &[f64],
        sigma: f64,
        pick: Pick,
    ) -> Self {
        let sigma = sigma / E::RAD_PER_UNIT;
        let kept = |i: &(usize, &f64)| *i.1 > 0.0;
        // Every `index`-th sample from `from` on, of those the kept every
        // `then`-th.
        let (index, from, then) = match pick {
            Pick::Kept(max) => {
                let count = weights.iter().filter(|&&w| w > 0.0).count();
                (1, 0, count.div_ceil(max.max(1)).max(1))
            }
            Pick::Index { stride, from } => (stride.max(1), from, 1),
        };
        let picked = || {
            let by_index = weights.iter().enumerate().skip(from).step_by(index);
            by_index.filter(kept).step_by(then)
        };
        let count = picked().count();
        let factor = ((index * then) as f64).sqrt();
        let mut rows = Rows {
            hidden,
            x: std::array::from_fn(|_| Vec::with_capacity(count)),
            target: Vec::with_capacity(count),
            scale: Vec::with_capacity(count),
        };
        for (i, &w) in picked() {
            let x = E::input(data, i);
            for d in 0..D {
                rows.x[d].push(x[d]);
            }
            rows.target.push(E::target(data, i));
            rows.scale.push(w.sqrt() / sigma * factor);
        }
        rows
    }

    /// The input columns.
    fn columns(&self) -> [&[f64]; D] {
        std::array::from_fn(|d| self.x[d].as_slice())
    }

    /// Every k-th row, scaled by `sqrt(k)` so the data term keeps its weight
    /// against the decay; at most about `max` rows.
    fn strided(&self, max: usize) -> Self {
        let k = self.target.len().div_ceil(max.max(1)).max(1);
        let factor = (k as f64).sqrt();
        Rows {
            hidden: self.hidden,
            x: std::array::from_fn(|d| self.x[d].iter().step_by(k).copied().collect()),
            target: self.target.iter().step_by(k).copied().collect(),
            scale: self.scale.iter().step_by(k).map(|s| s * factor).collect(),
        }
    }

    /// Given the hidden layer, the output layer is linear: solve it by
    /// weighted ridge least squares, so every restart starts from a
    /// sensible fit.
    fn fit_output_layer(&self, theta: &mut [f64], decay: f64) {
        let h = self.hidden;
        let n = self.rows();
        let q = h + 1;
        let mut m = DMatrix::<f64>::zeros(q, q);
        let mut rhs = DVector::<f64>::zeros(q);
        let mut hidden = vec![0.0; n * h];
        let mut y = vec![0.0; n];
        forward_rows(Level::best(), theta, h, self.columns(), &mut hidden, &mut y);
        let mut z = vec![0.0; q];
        for i in 0..n {
            for k in 0..h {
                z[k] = hidden[k * n + i];
            }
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
    /// The hidden activations, neuron after neuron (`rows` per neuron).
    type Cache = Vec<f64>;

    fn rows(&self) -> usize {
        self.target.len()
    }

    fn cache(&self) -> Vec<f64> {
        vec![0.0; self.rows() * self.hidden]
    }

    fn residuals(&self, theta: &[f64], z: &mut Vec<f64>, r: &mut DVector<f64>) -> f64 {
        let y = r.as_mut_slice();
        forward_rows(Level::best(), theta, self.hidden, self.columns(), z, y);
        let mut sum = 0.0;
        for ((ri, &t), &sc) in y.iter_mut().zip(&self.target).zip(&self.scale) {
            *ri = sc * (t - *ri);
            sum += *ri * *ri;
        }
        sum
    }

    fn jacobian(&self, theta: &[f64], z: &Vec<f64>, rows: Range<usize>, columns: &mut [f64]) {
        let h = self.hidden;
        let n = self.rows();
        let m = rows.len();
        let (ob, ov, oc) = (D * h, (D + 1) * h, (D + 2) * h);
        assert_eq!(columns.len(), m * (oc + 1));
        assert_eq!(z.len(), n * h);
        assert!(rows.end <= n);
        let scale = &self.scale[rows.clone()];
        // Column by column (the matrix is column-major), each a loop over
        // the rows that vectorises.
        for k in 0..h {
            let zk = &z[k * n + rows.start..k * n + rows.end];
            let v = theta[ov + k];
            let (head, tail) = columns.split_at_mut(ov * m);
            let bias = &mut head[(ob + k) * m..(ob + k + 1) * m];
            let out = &mut tail[k * m..(k + 1) * m];
            for (((b, o), &zi), &sc) in bias.iter_mut().zip(out).zip(zk).zip(scale) {
                *b = sc * v * zi * (1.0 - zi);
                *o = sc * zi;
            }
            let (inputs, rest) = head.split_at_mut(ob * m);
            let bias = &rest[k * m..(k + 1) * m];
            for d in 0..D {
                let column = &mut inputs[(d * h + k) * m..(d * h + k + 1) * m];
                let x = &self.x[d][rows.clone()];
                for ((c, &b), &xd) in column.iter_mut().zip(bias).zip(x) {
                    *c = b * xd;
                }
            }
        }
        columns[oc * m..].copy_from_slice(scale);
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
    /// The solver's Jacobian buffer, kept between this training's fits
    /// (not cloned with the fit).
    scratch: RefCell<Vec<f64>>,
    encoding: std::marker::PhantomData<E>,
}

impl<E: Encoding<D>, const D: usize> NetworkFit<E, D> {
    /// A network not yet fitted.
    pub(crate) fn new(settings: NetworkSettings) -> Self {
        NetworkFit {
            settings,
            theta: vec![0.0; Mlp::<D>::param_count(settings.hidden)],
            warm: false,
            scratch: RefCell::default(),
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

    fn rows(&self, data: &TrainData, weights: &[f64], sigma: f64, pick: Pick) -> Rows<D> {
        Rows::new::<E>(data, self.settings.hidden, weights, sigma, pick)
    }

    /// The rows of a fit at reweighting round `round` (as against a
    /// cross-validation fold's).
    fn fit_rows(&self, data: &TrainData, weights: &[f64], sigma: f64, round: usize) -> Rows<D> {
        let stride = crate::models::fit_stride(data.len());
        let from = crate::models::fit_indices(data.len(), round)
            .next()
            .unwrap_or(0);
        self.rows(data, weights, sigma, Pick::Index { stride, from })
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
        let rows = self.rows(data, weights, sigma, Pick::Kept(CV_SAMPLES));
        let mut fold = self.clone();
        levenberg_marquardt_within(
            &rows,
            &mut fold.theta,
            &self.decay(),
            CV_ITERATIONS,
            1e-3,
            &mut self.scratch.borrow_mut(),
        );
        fold
    }
}

impl<E, const D: usize> Clone for NetworkFit<E, D> {
    fn clone(&self) -> Self {
        NetworkFit {
            settings: self.settings,
            theta: self.theta.clone(),
            warm: self.warm,
            scratch: RefCell::default(),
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
    /// the best is run to convergence on the subset, then on the fit's
    /// rows.
    fn fit(&mut self, data: &TrainData, weights: &[f64], sigma: f64) -> Result<usize, Error> {
        let s = self.settings;
        let decay = self.decay();
        let mut rng = Rng::new(s.seed);
        let active = self.fit_rows(data, weights, sigma, 0);
        let scratch = &mut self.scratch.borrow_mut();
        if self.warm {
            // From the previous model: a few steps from the optimum.
            let its =
                levenberg_marquardt(&active, &mut self.theta, &decay, s.max_iterations, scratch).1;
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
            let (loss, its) = levenberg_marquardt(&subset, &mut theta, &decay, screen, scratch);
            iterations += its;
            if loss.is_finite() && best.as_ref().is_none_or(|(_, b)| loss < *b) {
                best = Some((theta, loss));
            }
        }
        let (mut theta, _) =
            best.ok_or_else(|| Error::TrainingFailed("no restart reached a finite loss".into()))?;
        if screen < s.max_iterations {
            iterations +=
                levenberg_marquardt(&subset, &mut theta, &decay, s.max_iterations, scratch).1;
        }
        if subset.rows() < active.rows() {
            iterations +=
                levenberg_marquardt(&active, &mut theta, &decay, s.max_iterations, scratch).1;
        }
        self.theta = theta;
        Ok(iterations)
    }

    fn rotates(&self) -> bool {
        true
    }

    fn refit(&mut self, data: &TrainData, weights: &[f64], sigma: f64, round: usize) -> usize {
        let active = self.fit_rows(data, weights, sigma, round);
        let decay = self.decay();
        levenberg_marquardt(
            &active,
            &mut self.theta,
            &decay,
            self.settings.max_iterations,
            &mut self.scratch.borrow_mut(),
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

    fn residuals(&self, data: &TrainData, out: &mut [f64]) {
        self.residuals_by(data, |j| j, out);
    }

    fn residuals_at(&self, data: &TrainData, at: &[usize], out: &mut [f64]) {
        self.residuals_by(data, |j| at[j], out);
    }

    fn correction(&self, offset_deg: f64) -> Result<crate::models::Correction, Error> {
        Ok(E::correction(&self.network()?, offset_deg))
    }
}

/// Rows evaluated together by [`NetworkFit::residuals_by`].
const BLOCK: usize = 256;

impl<E: Encoding<D>, const D: usize> NetworkFit<E, D> {
    /// [`Model::residual`] of sample `sample(j)` into `out[j]`, for every
    /// `j`, a block of rows at a time through [`forward_rows`]: the same
    /// bits.
    fn residuals_by(&self, data: &TrainData, sample: impl Fn(usize) -> usize, out: &mut [f64]) {
        let h = self.settings.hidden;
        let mut x = [[0.0; BLOCK]; D];
        let mut z = vec![0.0; BLOCK * h];
        let mut y = [0.0; BLOCK];
        for (block, out) in out.chunks_mut(BLOCK).enumerate() {
            let m = out.len();
            for j in 0..m {
                let input = E::input(data, sample(block * BLOCK + j));
                for d in 0..D {
                    x[d][j] = input[d];
                }
            }
            let columns: [&[f64]; D] = std::array::from_fn(|d| &x[d][..m]);
            forward_rows(Level::best(), &self.theta, h, columns, &mut z, &mut y[..m]);
            for (j, r) in out.iter_mut().enumerate() {
                let i = sample(block * BLOCK + j);
                *r = E::wrap(E::target(data, i) - y[j]) * E::RAD_PER_UNIT;
            }
        }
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

    /// Within an ulp of the library's `exp` (itself within about half
    /// one of the true value) over the range training sees and beyond.
    #[test]
    fn exp_is_within_an_ulp() {
        let mut rng = Rng::new(4);
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let x = match i % 4 {
                0 => rng.range(-1.0, 1.0),
                1 => rng.range(-40.0, 40.0),
                2 => rng.range(EXP_MIN, EXP_MAX),
                _ => (i as f64 - 100_000.0) * 1e-3,
            };
            let (got, want) = (exp_within(x), x.exp());
            let ulp = (want.to_bits() as i64 - got.to_bits() as i64).abs();
            assert!(ulp <= 1, "exp({x}) = {got}, library {want}");
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst < 2.3e-16, "{worst}");
        assert_eq!(exp_within(0.0), 1.0);
        assert!((exp_within(1.0) - std::f64::consts::E).abs() <= f64::EPSILON * 2.0);
        assert!(exp_within(f64::NAN).is_nan());
        assert_eq!(exp_within(1e6), exp_within(EXP_MAX));
        assert_eq!(exp_within(-1e6), exp_within(EXP_MIN));
    }

    #[test]
    fn logsig_saturates_without_nan() {
        assert_eq!(logsig(-1000.0), 0.0);
        assert_eq!(logsig(1000.0), 1.0);
        assert_eq!(logsig(0.0), 0.5);
        assert!(logsig(f64::NAN).is_nan());
        for a in [-30.0f64, -3.0, -0.1, 0.7, 5.0, 36.0] {
            let want = 1.0 / (1.0 + (-a).exp());
            assert!((logsig(a) - want).abs() <= 2.0 * f64::EPSILON * want, "{a}");
        }
    }

    /// The rows' vectorised pass gives the bits of the one-row one.
    #[test]
    fn forward_rows_is_forward() {
        let mut rng = Rng::new(6);
        let h = 7;
        let theta: Vec<f64> = (0..Mlp::<2>::param_count(h))
            .map(|_| 3.0 * rng.normal())
            .collect();
        for n in [0, 1, 3, 4, 5, 63] {
            let x: [Vec<f64>; 2] =
                std::array::from_fn(|_| (0..n).map(|_| rng.range(-1.5, 1.5)).collect());
            // The dispatched pass at every width the CPU runs.
            for level in Level::available() {
                let mut z = vec![0.0; n * h];
                let mut y = vec![0.0; n];
                let columns = [x[0].as_slice(), x[1].as_slice()];
                forward_rows::<2>(level, &theta, h, columns, &mut z, &mut y);
                for i in 0..n {
                    let mut zi = [0.0; 7];
                    let want = forward(&theta, h, &[x[0][i], x[1][i]], &mut zi);
                    assert_eq!(y[i].to_bits(), want.to_bits());
                    for k in 0..h {
                        assert_eq!(z[k * n + i].to_bits(), zi[k].to_bits());
                    }
                }
            }
        }
    }

    /// The gradient rows are the one-row form's to the bit, for one input
    /// and two, on every path the CPU has.
    #[test]
    fn gradient_rows_are_eval_with_gradient() {
        fn check<const D: usize>(rng: &mut Rng) {
            let h = 5;
            let theta: Vec<f64> = (0..Mlp::<D>::param_count(h))
                .map(|_| 3.0 * rng.normal())
                .collect();
            let net = Mlp::<D>::new(h, theta).unwrap();
            for n in [0, 1, 7, 8, 9, 2049] {
                let x: [Vec<f64>; D] =
                    std::array::from_fn(|_| (0..n).map(|_| rng.range(-1.5, 1.5)).collect());
                // The method (the widest path), then every width the CPU runs.
                let levels = Level::available();
                for level in std::iter::once(None).chain(levels.into_iter().map(Some)) {
                    let mut y = vec![0.0; n];
                    let mut g: [Vec<f64>; D] = std::array::from_fn(|_| vec![1.0; n]);
                    let columns: [&[f64]; D] = std::array::from_fn(|d| x[d].as_slice());
                    let grads: [&mut [f64]; D] = {
                        let mut it = g.iter_mut();
                        std::array::from_fn(|_| it.next().unwrap().as_mut_slice())
                    };
                    match level {
                        None => net.eval_with_gradient_rows(columns, &mut y, grads),
                        Some(level) => gradient_rows(level, &net, columns, &mut y, grads),
                    }
                    for i in 0..n {
                        let (want, want_g) =
                            net.eval_with_gradient(&std::array::from_fn(|d| x[d][i]));
                        assert_eq!(y[i].to_bits(), want.to_bits());
                        for d in 0..D {
                            assert_eq!(g[d][i].to_bits(), want_g[d].to_bits());
                        }
                    }
                }
            }
        }
        let mut rng = Rng::new(12);
        check::<1>(&mut rng);
        check::<2>(&mut rng);
    }

    #[test]
    fn new_checks_sizes_and_finiteness() {
        assert!(Mlp::<1>::new(2, vec![0.0; 7]).is_ok());
        assert!(Mlp::<1>::new(2, vec![0.0; 6]).is_err());
        assert!(Mlp::<1>::new(0, vec![0.0; 1]).is_err());
        assert!(Mlp::<1>::new(2, vec![f64::NAN; 7]).is_err());
    }
}
