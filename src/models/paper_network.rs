//! The paper's literal network: the compass heading as one scalar input
//! (in turns, `h / 360`), the true heading as one scalar output (in turns).
//!
//! Kept to show what the periodic input and the robust loss buy: its output
//! jumps where the heading wraps. With `robust: false` and `weight_decay: 0`
//! it is the paper's method; for comparison, not for use.

use serde::{Deserialize, Serialize};

use super::mlp::{Encoding, Mlp, NetworkFit, NetworkSettings};
use super::{check_kind, Correction, HeadingCorrection, Stored, TrainData};
use crate::config::{Config, ModelKind};
use crate::rng::Rng;

/// The paper's network in training.
pub(crate) fn fit(settings: NetworkSettings) -> NetworkFit<Scalar, 1> {
    NetworkFit::new(settings)
}

/// The paper's view of the samples: headings in turns.
pub(crate) struct Scalar;

impl Encoding<1> for Scalar {
    const RAD_PER_UNIT: f64 = std::f64::consts::TAU;

    fn input(data: &TrainData, i: usize) -> [f64; 1] {
        [(data.compass_rad(i) / std::f64::consts::TAU).rem_euclid(1.0)]
    }

    fn target(data: &TrainData, i: usize) -> f64 {
        data.reference_turns[i]
    }

    fn wrap(r: f64) -> f64 {
        r - r.round()
    }

    /// Steps spread over `[0, 1)` (restart 0) or drawn.
    fn start(hidden: usize, restart: usize, rng: &mut Rng) -> Vec<f64> {
        let h = hidden;
        let mut p = vec![0.0; Mlp::<1>::param_count(h)];
        for k in 0..h {
            let (centre, gain) = if restart == 0 {
                ((k as f64 + 0.5) / h as f64, 2.0 * h as f64)
            } else {
                (rng.uniform(), rng.range(h as f64, 3.0 * h as f64))
            };
            p[k] = gain;
            p[h + k] = -gain * centre;
        }
        p
    }

    fn correction(net: &Mlp<1>, _offset_deg: f64) -> Correction {
        Correction(Stored::PaperNetwork(Trained {
            network: ScalarNetwork(net.clone()),
        }))
    }
}

/// The trained model: true heading (turns) = network(compass heading in turns).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Trained {
    network: ScalarNetwork,
}

impl HeadingCorrection for Trained {
    fn eval_deg(&self, compass_deg: f64) -> (f64, f64) {
        let (y, g) = self.network.0.eval_with_gradient(&[compass_deg / 360.0]);
        (360.0 * y - compass_deg, g[0] - 1.0)
    }

    /// [`Trained::eval_deg`] of every heading, the network's rows together.
    fn eval_deg_all(&self, compass_deg: &[f64], out: &mut [(f64, f64)]) {
        let n = compass_deg.len();
        let x: Vec<f64> = compass_deg.iter().map(|d| d / 360.0).collect();
        let (mut y, mut g) = (vec![0.0; n], vec![0.0; n]);
        self.network
            .0
            .eval_with_gradient_rows([&x], &mut y, [&mut g]);
        for (i, o) in out[..n].iter_mut().enumerate() {
            *o = (360.0 * y[i] - compass_deg[i], g[i] - 1.0);
        }
    }

    fn offset_deg(&self) -> f64 {
        0.0
    }

    fn check(&self, config: &Config) -> Result<(), String> {
        check_kind(config, ModelKind::PaperNetwork)?;
        self.network.0.check_hidden(config)
    }
}

/// The scalar network, stored by its weights' names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Weights", into = "Weights")]
struct ScalarNetwork(Mlp<1>);

/// The model file's form of [`ScalarNetwork`].
#[derive(Serialize, Deserialize)]
struct Weights {
    /// Input weight of each hidden neuron.
    w: Vec<f64>,
    /// Hidden bias of each hidden neuron.
    b_hidden: Vec<f64>,
    /// Output weight of each hidden neuron.
    v: Vec<f64>,
    /// Output bias.
    c: f64,
}

impl TryFrom<Weights> for ScalarNetwork {
    type Error = String;

    fn try_from(w: Weights) -> Result<Self, String> {
        let h = w.v.len();
        if w.w.len() != h || w.b_hidden.len() != h {
            return Err("network weight arrays have different lengths".into());
        }
        let theta = [w.w, w.b_hidden, w.v, vec![w.c]].concat();
        Mlp::new(h, theta).map(ScalarNetwork)
    }
}

impl From<ScalarNetwork> for Weights {
    fn from(n: ScalarNetwork) -> Self {
        let m = &n.0;
        Weights {
            w: m.block(0).to_vec(),
            b_hidden: m.block(1).to_vec(),
            v: m.block(2).to_vec(),
            c: m.output_bias(),
        }
    }
}
