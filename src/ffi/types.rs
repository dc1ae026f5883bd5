//! The C views of [`Config`] and [`TrainReport`], and their conversions.

use crate::config::Config;
use crate::error::Error;
use crate::report::TrainReport;

/// Calibrator settings. Always start from `magcal_config_default()` and
/// change the fields you need.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagcalConfig {
    /// Hidden logsig neurons, 1..=64 (default 12, as in the paper).
    pub hidden_neurons: u32,
    /// Seed of the training restarts: same samples and seed, same model.
    pub seed: u64,
    /// Sample window, 1..=10000000 (default 10000); the oldest is dropped.
    pub max_samples: u32,
    /// Seeded training restarts, 1..=64 (default 3).
    pub restarts: u32,
    /// Levenberg-Marquardt iterations per restart and round, 1..=10000 (default 100).
    pub max_iterations: u32,
    /// Weight decay, finite and >= 0 (default 1): larger is smoother.
    pub weight_decay: f64,
    /// Largest gap between reference headings training will bridge,
    /// degrees in (0, 180] (default 45).
    pub max_gap_deg: f64,
    /// 1: robust loss that rejects disturbed samples (default); 0: plain
    /// least squares as in the paper. Other values are invalid.
    pub robust: u32,
}

impl From<&Config> for MagcalConfig {
    fn from(c: &Config) -> Self {
        MagcalConfig {
            hidden_neurons: c.hidden_neurons,
            seed: c.seed,
            max_samples: c.max_samples,
            restarts: c.restarts,
            max_iterations: c.max_iterations,
            weight_decay: c.weight_decay,
            max_gap_deg: c.max_gap_deg,
            robust: c.robust as u32,
        }
    }
}

impl TryFrom<&MagcalConfig> for Config {
    type Error = Error;

    fn try_from(c: &MagcalConfig) -> Result<Self, Error> {
        let robust = match c.robust {
            0 => false,
            1 => true,
            v => {
                return Err(Error::InvalidArgument(format!(
                    "robust must be 0 or 1, got {v}"
                )))
            }
        };
        let config = Config {
            hidden_neurons: c.hidden_neurons,
            seed: c.seed,
            max_samples: c.max_samples,
            restarts: c.restarts,
            max_iterations: c.max_iterations,
            weight_decay: c.weight_decay,
            max_gap_deg: c.max_gap_deg,
            robust,
        };
        config.validate()?;
        Ok(config)
    }
}

/// Summary of a successful training.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagcalReport {
    /// Samples in the window that training saw.
    pub samples_used: u32,
    /// Samples given zero weight as disturbances.
    pub samples_rejected: u32,
    /// Levenberg-Marquardt iterations over all restarts and rounds.
    pub iterations: u32,
    /// RMS residual over the samples kept, degrees.
    pub train_rms_deg: f64,
    /// Largest gap between reference headings, degrees.
    pub max_gap_deg: f64,
    /// Robust estimate of the heading noise, degrees.
    pub noise_deg: f64,
    /// Constant part of the correction (declination plus mounting offset),
    /// degrees in [-180, 180).
    pub offset_deg: f64,
}

impl From<&TrainReport> for MagcalReport {
    fn from(r: &TrainReport) -> Self {
        MagcalReport {
            samples_used: r.samples_used,
            samples_rejected: r.samples_rejected,
            iterations: r.iterations,
            train_rms_deg: r.train_rms_deg,
            max_gap_deg: r.max_gap_deg,
            noise_deg: r.noise_deg,
            offset_deg: r.offset_deg,
        }
    }
}
