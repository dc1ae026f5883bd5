//! The default model: a logsig network on `(cos h, sin h)` of the compass
//! heading `h`, its output the correction `true - compass` in radians.
//!
//! The paper feeds the compass heading in as a scalar, which puts a seam at
//! 0/360 where the true mapping is continuous. Feeding `(cos h, sin h)`
//! instead makes every function the network can represent periodic, so the
//! seam disappears.

use serde::{Deserialize, Serialize};

use super::mlp::{Encoding, Mlp, NetworkFit, NetworkSettings};
use super::{check_kind, check_offset, Correction, HeadingCorrection, Stored, TrainData};
use crate::angle::wrap_pi;
use crate::config::{Config, ModelKind};
use crate::rng::Rng;

/// The network in training.
pub(crate) fn fit(settings: NetworkSettings) -> NetworkFit<Periodic, 2> {
    NetworkFit::new(settings)
}

/// The network's view of the samples.
pub(crate) struct Periodic;

impl Encoding<2> for Periodic {
    const RAD_PER_UNIT: f64 = 1.0;

    fn input(data: &TrainData, i: usize) -> [f64; 2] {
        [data.cos[i], data.sin[i]]
    }

    fn target(data: &TrainData, i: usize) -> f64 {
        data.correction[i]
    }

    fn wrap(r: f64) -> f64 {
        wrap_pi(r)
    }

    /// Restart 0 spreads the neurons' preferred headings evenly round the
    /// circle; the others draw them.
    fn start(hidden: usize, restart: usize, rng: &mut Rng) -> Vec<f64> {
        let h = hidden;
        let mut p = vec![0.0; Mlp::<2>::param_count(h)];
        let tau = std::f64::consts::TAU;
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

    fn correction(net: &Mlp<2>, offset_deg: f64) -> Correction {
        Correction(Stored::Network(Trained::new(net, offset_deg)))
    }
}

/// The trained model: `offset + network(cos h, sin h)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Trained {
    /// Constant part of the correction, degrees.
    offset_deg: f64,
    /// The network, its output in radians.
    network: Network,
}

impl Trained {
    /// The network's weights, flat.
    pub(crate) fn weights(&self) -> &[f64] {
        self.network.0.weights()
    }

    /// The trained form of `net`.
    pub(crate) fn new(net: &Mlp<2>, offset_deg: f64) -> Self {
        Trained {
            offset_deg,
            network: Network(net.clone()),
        }
    }

    /// Checks the offset and that the network has the configuration's size.
    pub(crate) fn check_size(&self, config: &Config) -> Result<(), String> {
        check_offset(self.offset_deg)?;
        self.network.0.check_hidden(config)
    }
}

impl HeadingCorrection for Trained {
    fn eval_deg(&self, compass_deg: f64) -> (f64, f64) {
        let (sin, cos) = compass_deg.to_radians().sin_cos();
        let (y, g) = self.network.0.eval_with_gradient(&[cos, sin]);
        // d/dh of (cos h, sin h) is (-sin h, cos h).
        (self.offset_deg + y.to_degrees(), g[1] * cos - g[0] * sin)
    }

    /// [`Trained::eval_deg`] of every heading, the network's rows together.
    fn eval_deg_all(&self, compass_deg: &[f64], out: &mut [(f64, f64)]) {
        let n = compass_deg.len();
        let (sin, cos): (Vec<f64>, Vec<f64>) =
            compass_deg.iter().map(|d| d.to_radians().sin_cos()).unzip();
        let (mut y, mut g0, mut g1) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.network
            .0
            .eval_with_gradient_rows([&cos, &sin], &mut y, [&mut g0, &mut g1]);
        for (i, o) in out[..n].iter_mut().enumerate() {
            *o = (
                self.offset_deg + y[i].to_degrees(),
                g1[i] * cos[i] - g0[i] * sin[i],
            );
        }
    }

    fn offset_deg(&self) -> f64 {
        self.offset_deg
    }

    fn check(&self, config: &Config) -> Result<(), String> {
        check_kind(config, ModelKind::Network)?;
        self.check_size(config)
    }
}

/// The periodic network, stored by its weights' names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Weights", into = "Weights")]
struct Network(Mlp<2>);

/// The model file's form of [`Network`].
#[derive(Serialize, Deserialize)]
struct Weights {
    /// Input weight of `cos h` for each hidden neuron.
    w_cos: Vec<f64>,
    /// Input weight of `sin h` for each hidden neuron.
    w_sin: Vec<f64>,
    /// Hidden bias (the paper's `-theta`) for each hidden neuron.
    b_hidden: Vec<f64>,
    /// Output weight of each hidden neuron.
    v: Vec<f64>,
    /// Output bias.
    c: f64,
}

impl TryFrom<Weights> for Network {
    type Error = String;

    fn try_from(w: Weights) -> Result<Self, String> {
        let h = w.v.len();
        if w.w_cos.len() != h || w.w_sin.len() != h || w.b_hidden.len() != h {
            return Err("network weight arrays have different lengths".into());
        }
        let theta = [w.w_cos, w.w_sin, w.b_hidden, w.v, vec![w.c]].concat();
        Mlp::new(h, theta).map(Network)
    }
}

impl From<Network> for Weights {
    fn from(n: Network) -> Self {
        let m = &n.0;
        Weights {
            w_cos: m.block(0).to_vec(),
            w_sin: m.block(1).to_vec(),
            b_hidden: m.block(2).to_vec(),
            v: m.block(3).to_vec(),
            c: m.output_bias(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Trained {
        let theta = vec![
            1.5, -0.7, 0.2, 0.3, 2.0, -1.1, 0.1, -0.4, 0.9, 0.8, -1.2, 0.5, 0.05,
        ];
        Trained {
            offset_deg: 3.0,
            network: Network(Mlp::new(3, theta).unwrap()),
        }
    }

    #[test]
    fn slope_matches_finite_difference_and_output_is_periodic() {
        let m = sample();
        for i in 0..12 {
            let x = i as f64 * 31.0 - 170.0;
            let (y, dy) = m.eval_deg(x);
            let e = 1e-6;
            let fd = (m.eval_deg(x + e).0 - m.eval_deg(x - e).0) / (2.0 * e);
            assert!((dy - fd).abs() < 1e-6, "{dy} vs {fd}");
            assert!((y - m.eval_deg(x + 360.0).0).abs() < 1e-9);
        }
    }

    #[test]
    fn stores_its_weights_by_name_and_refuses_bad_ones() {
        let m = sample();
        let json = serde_json::to_value(&m).unwrap();
        assert_eq!(json["network"]["w_sin"][1], 2.0);
        assert_eq!(json["network"]["c"], 0.05);
        let back: Trained = serde_json::from_value(json.clone()).unwrap();
        assert_eq!(back, m);
        let mut short = json.clone();
        short["network"]["w_sin"] = serde_json::json!([1.0]);
        assert!(serde_json::from_value::<Trained>(short).is_err());
        let mut huge = json;
        huge["network"]["v"][0] = serde_json::Value::Null;
        assert!(serde_json::from_value::<Trained>(huge).is_err());
    }
}
