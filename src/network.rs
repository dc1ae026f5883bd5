//! The feed-forward network: periodic input, one logsig hidden layer, one
//! linear output (the paper's eq. 5 and 6, with slope `beta = 1` folded into
//! the weights).
//!
//! The paper feeds the compass heading in as a scalar, which puts a seam at
//! 0/360 where the true mapping is continuous. Feeding `(cos h, sin h)`
//! instead makes every function the network can represent periodic, so the
//! seam disappears.

use serde::{Deserialize, Serialize};

/// `y = c + sum_k v_k * logsig(w_cos_k cos h + w_sin_k sin h + b_k)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Network {
    /// Input weight of `cos h` for each hidden neuron.
    pub w_cos: Vec<f64>,
    /// Input weight of `sin h` for each hidden neuron.
    pub w_sin: Vec<f64>,
    /// Hidden bias (the paper's `-theta`) for each hidden neuron.
    pub b_hidden: Vec<f64>,
    /// Output weight of each hidden neuron.
    pub v: Vec<f64>,
    /// Output bias.
    pub c: f64,
}

/// The paper's eq. (6), `f(v) = 1 / (1 + e^{-v})`.
#[inline]
pub fn logsig(a: f64) -> f64 {
    1.0 / (1.0 + (-a).exp())
}

impl Network {
    /// Number of hidden neurons.
    pub fn hidden(&self) -> usize {
        self.v.len()
    }

    /// Number of trainable weights, `4H + 1`.
    pub fn weight_count(hidden: usize) -> usize {
        4 * hidden + 1
    }

    /// Rebuilds a network from a flat parameter vector laid out as
    /// `[w_cos | w_sin | b_hidden | v | c]`.
    pub fn from_params(hidden: usize, p: &[f64]) -> Self {
        let h = hidden;
        Network {
            w_cos: p[..h].to_vec(),
            w_sin: p[h..2 * h].to_vec(),
            b_hidden: p[2 * h..3 * h].to_vec(),
            v: p[3 * h..4 * h].to_vec(),
            c: p[4 * h],
        }
    }

    /// The flat parameter vector (see [`Network::from_params`]).
    pub fn params(&self) -> Vec<f64> {
        let mut p = Vec::with_capacity(Self::weight_count(self.hidden()));
        p.extend_from_slice(&self.w_cos);
        p.extend_from_slice(&self.w_sin);
        p.extend_from_slice(&self.b_hidden);
        p.extend_from_slice(&self.v);
        p.push(self.c);
        p
    }

    /// Checks sizes and finiteness; used when a model is loaded.
    pub fn validate(&self) -> Result<(), String> {
        let h = self.v.len();
        if h == 0 || h > 64 {
            return Err(format!("network has {h} hidden neurons, expected 1..=64"));
        }
        if self.w_cos.len() != h || self.w_sin.len() != h || self.b_hidden.len() != h {
            return Err("network weight arrays have different lengths".into());
        }
        if !self.params().iter().all(|x| x.is_finite()) {
            return Err("network has a non-finite weight".into());
        }
        Ok(())
    }

    /// Output for the input angle given by its cosine and sine.
    pub fn eval(&self, cos_x: f64, sin_x: f64) -> f64 {
        let mut y = self.c;
        for k in 0..self.v.len() {
            let a = self.w_cos[k] * cos_x + self.w_sin[k] * sin_x + self.b_hidden[k];
            y += self.v[k] * logsig(a);
        }
        y
    }

    /// Output and its derivative with respect to the input angle (radians).
    pub fn eval_with_slope(&self, x: f64) -> (f64, f64) {
        let (sin_x, cos_x) = x.sin_cos();
        let (mut y, mut dy) = (self.c, 0.0);
        for k in 0..self.v.len() {
            let a = self.w_cos[k] * cos_x + self.w_sin[k] * sin_x + self.b_hidden[k];
            let z = logsig(a);
            y += self.v[k] * z;
            dy += self.v[k] * z * (1.0 - z) * (self.w_sin[k] * cos_x - self.w_cos[k] * sin_x);
        }
        (y, dy)
    }
}

/// The paper's literal network: the compass heading as one scalar input
/// (in turns, `h / 360`), the true heading as one scalar output (in turns).
/// Kept to show what the periodic input and the robust loss buy: its
/// output jumps where the heading wraps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScalarNetwork {
    /// Input weight of each hidden neuron.
    pub w: Vec<f64>,
    /// Hidden bias of each hidden neuron.
    pub b_hidden: Vec<f64>,
    /// Output weight of each hidden neuron.
    pub v: Vec<f64>,
    /// Output bias.
    pub c: f64,
}

impl ScalarNetwork {
    /// Rebuilds from a flat vector laid out `[w | b_hidden | v | c]`.
    pub fn from_params(hidden: usize, p: &[f64]) -> Self {
        let h = hidden;
        ScalarNetwork {
            w: p[..h].to_vec(),
            b_hidden: p[h..2 * h].to_vec(),
            v: p[2 * h..3 * h].to_vec(),
            c: p[3 * h],
        }
    }

    /// Number of hidden neurons.
    pub fn hidden(&self) -> usize {
        self.v.len()
    }

    /// Checks sizes and finiteness.
    pub fn validate(&self) -> Result<(), String> {
        let h = self.v.len();
        if h == 0 || h > 64 {
            return Err(format!("network has {h} hidden neurons, expected 1..=64"));
        }
        if self.w.len() != h || self.b_hidden.len() != h {
            return Err("network weight arrays have different lengths".into());
        }
        let all = self
            .w
            .iter()
            .chain(&self.b_hidden)
            .chain(&self.v)
            .chain([&self.c]);
        if !all.into_iter().all(|x| x.is_finite()) {
            return Err("network has a non-finite weight".into());
        }
        Ok(())
    }

    /// Output and its derivative at input `x`.
    pub fn eval_with_slope(&self, x: f64) -> (f64, f64) {
        let (mut y, mut dy) = (self.c, 0.0);
        for k in 0..self.v.len() {
            let z = logsig(self.w[k] * x + self.b_hidden[k]);
            y += self.v[k] * z;
            dy += self.v[k] * z * (1.0 - z) * self.w[k];
        }
        (y, dy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_net() -> Network {
        Network {
            w_cos: vec![1.5, -0.7, 0.2],
            w_sin: vec![0.3, 2.0, -1.1],
            b_hidden: vec![0.1, -0.4, 0.9],
            v: vec![0.8, -1.2, 0.5],
            c: 0.05,
        }
    }

    #[test]
    fn params_round_trip() {
        let n = sample_net();
        assert_eq!(Network::from_params(3, &n.params()), n);
        assert_eq!(n.params().len(), Network::weight_count(3));
    }

    #[test]
    fn slope_matches_finite_difference_and_output_is_periodic() {
        let n = sample_net();
        for i in 0..12 {
            let x = i as f64 * 0.55 - 3.0;
            let (y, dy) = n.eval_with_slope(x);
            let e = 1e-6;
            let fd = (n.eval_with_slope(x + e).0 - n.eval_with_slope(x - e).0) / (2.0 * e);
            assert!((dy - fd).abs() < 1e-7, "{dy} vs {fd}");
            let y2 = n.eval_with_slope(x + 2.0 * std::f64::consts::PI).0;
            assert!((y - y2).abs() < 1e-12);
        }
    }

    #[test]
    fn logsig_saturates_without_nan() {
        assert_eq!(logsig(-1000.0), 0.0);
        assert_eq!(logsig(1000.0), 1.0);
        assert_eq!(logsig(0.0), 0.5);
    }

    #[test]
    fn validate_catches_bad_networks() {
        let mut n = sample_net();
        assert!(n.validate().is_ok());
        n.v[1] = f64::NAN;
        assert!(n.validate().is_err());
        let mut n = sample_net();
        n.w_sin.pop();
        assert!(n.validate().is_err());
    }
}
