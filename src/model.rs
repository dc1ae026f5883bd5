//! A trained correction (the network, or another model kind) and a lookup
//! table that evaluates it in a few nanoseconds.
//!
//! Every model maps the compass heading to the correction `true - compass`.
//! Evaluating twelve logsig neurons costs twelve exponentials, so once
//! trained (or loaded) the model is tabulated with its exact slope at 2048
//! headings and `correct` runs a cubic Hermite interpolation: it differs
//! from the model by less than 1e-6 degrees (a test checks it) and is built
//! deterministically from the weights, so a loaded model corrects
//! bit-identically to the saved one.

use serde::{Deserialize, Serialize};

use crate::angle::wrap_360;
use crate::harmonic::Harmonic;
use crate::network::{Network, ScalarNetwork};

/// Nodes of the correction table round the circle.
const TABLE_NODES: usize = 2048;

/// What a training produced, by model kind. Each maps a compass heading to
/// the correction `true - compass`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Correction {
    /// The default: `offset + network(cos h, sin h)`, the network in radians.
    Network {
        /// Constant part of the correction, degrees.
        offset_deg: f64,
        /// The periodic-input network.
        network: Network,
    },
    /// `offset + harmonic series(h)`, the series in radians.
    Harmonic {
        /// Constant part of the correction, degrees.
        offset_deg: f64,
        /// The fitted series.
        harmonic: Harmonic,
    },
    /// The paper's literal network: true heading (turns) = network(h / 360).
    PaperNetwork {
        /// The scalar-input network.
        network: ScalarNetwork,
    },
}

impl Correction {
    /// The correction and its slope (degrees per degree) at a compass
    /// heading in `[0, 360]`, evaluated from the model itself.
    pub fn eval_deg(&self, compass_deg: f64) -> (f64, f64) {
        match self {
            Correction::Network {
                offset_deg,
                network,
            } => {
                let (y, dy) = network.eval_with_slope(compass_deg.to_radians());
                (offset_deg + y.to_degrees(), dy)
            }
            Correction::Harmonic {
                offset_deg,
                harmonic,
            } => {
                let (y, dy) = harmonic.eval_with_slope(compass_deg.to_radians());
                (offset_deg + y.to_degrees(), dy)
            }
            Correction::PaperNetwork { network } => {
                let (y, dy) = network.eval_with_slope(compass_deg / 360.0);
                (360.0 * y - compass_deg, dy - 1.0)
            }
        }
    }

    /// Checks sizes and finiteness; used when a model is loaded.
    pub fn validate(&self) -> Result<(), String> {
        let offset_ok = |o: &f64| {
            if o.is_finite() {
                Ok(())
            } else {
                Err("offset_deg is not finite".to_string())
            }
        };
        match self {
            Correction::Network {
                offset_deg,
                network,
            } => offset_ok(offset_deg).and(network.validate()),
            Correction::Harmonic {
                offset_deg,
                harmonic,
            } => offset_ok(offset_deg).and(harmonic.validate()),
            Correction::PaperNetwork { network } => network.validate(),
        }
    }

    /// Constant part of the correction, degrees (0 for the paper network,
    /// which has none).
    pub fn offset_deg(&self) -> f64 {
        match self {
            Correction::Network { offset_deg, .. } | Correction::Harmonic { offset_deg, .. } => {
                *offset_deg
            }
            Correction::PaperNetwork { .. } => 0.0,
        }
    }
}

/// The calibration that `correct` applies.
#[derive(Debug, Clone)]
pub struct TrainedModel {
    correction: Correction,
    /// Correction in degrees at each node `j * 360 / N`, `j = 0..=N`.
    values: Vec<f64>,
    /// Slope of the correction in degrees per node step, same layout.
    slopes: Vec<f64>,
}

impl TrainedModel {
    /// Tabulates a trained correction.
    pub fn new(correction: Correction) -> Self {
        let step_deg = 360.0 / TABLE_NODES as f64;
        let (values, slopes) = (0..=TABLE_NODES)
            .map(|j| {
                let (y, dy) = correction.eval_deg(j as f64 * step_deg);
                (y, dy * step_deg)
            })
            .unzip();
        TrainedModel {
            correction,
            values,
            slopes,
        }
    }

    /// The trained correction.
    pub fn correction(&self) -> &Correction {
        &self.correction
    }

    /// The correction `true - compass` in degrees, straight from the model.
    pub fn correction_exact_deg(&self, compass_deg: f64) -> f64 {
        self.correction.eval_deg(wrap_360(compass_deg)).0
    }

    /// True heading in `[0, 360)` for a compass heading in degrees (finite).
    #[inline]
    pub fn correct(&self, compass_deg: f64) -> f64 {
        let x = fast_wrap_360(compass_deg);
        let t = x * (TABLE_NODES as f64 / 360.0);
        let i = (t as usize).min(TABLE_NODES - 1);
        let u = t - i as f64;
        let (y0, y1) = (self.values[i], self.values[i + 1]);
        let (m0, m1) = (self.slopes[i], self.slopes[i + 1]);
        // Cubic Hermite basis on [0, 1].
        let u2 = u * u;
        let u3 = u2 * u;
        let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
        let h10 = u3 - 2.0 * u2 + u;
        let h01 = -2.0 * u3 + 3.0 * u2;
        let h11 = u3 - u2;
        let correction = h00 * y0 + h10 * m0 + h01 * y1 + h11 * m1;
        fast_wrap_360(x + correction)
    }
}

/// [`wrap_360`] without the division for the usual inputs within one turn.
#[inline]
fn fast_wrap_360(deg: f64) -> f64 {
    if (0.0..360.0).contains(&deg) {
        deg + 0.0 // -0.0 becomes 0.0
    } else if (-360.0..0.0).contains(&deg) {
        let r = deg + 360.0;
        if r >= 360.0 {
            0.0
        } else {
            r
        }
    } else if (360.0..720.0).contains(&deg) {
        deg - 360.0
    } else {
        wrap_360(deg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angle::wrap_180;

    #[test]
    fn table_matches_the_network() {
        let net = Network {
            w_cos: vec![3.0, -2.5, 0.4, 1.0],
            w_sin: vec![-1.0, 2.0, 4.0, -3.5],
            b_hidden: vec![0.2, -0.5, 1.0, 0.0],
            v: vec![0.6, -0.9, 0.3, 0.45],
            c: -0.1,
        };
        let m = TrainedModel::new(Correction::Network {
            offset_deg: 12.5,
            network: net,
        });
        let mut worst = 0.0f64;
        for k in 0..100_000 {
            let h = k as f64 * 0.0036 - 2.0;
            let want = wrap_360(h + m.correction_exact_deg(h));
            let got = m.correct(h);
            assert!((0.0..360.0).contains(&got));
            worst = worst.max(wrap_180(got - want).abs());
        }
        assert!(worst < 1e-6, "table differs from network by {worst} deg");
    }

    #[test]
    fn fast_wrap_agrees_with_wrap() {
        for x in [
            -1e9, -720.0, -360.0, -1e-17, 0.0, 359.999, 360.0, 719.0, 720.0, 1e12,
        ] {
            assert_eq!(fast_wrap_360(x), wrap_360(x), "{x}");
        }
    }
}
