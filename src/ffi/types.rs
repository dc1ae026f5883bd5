//! The C views of [`Config`] and [`TrainReport`], and their conversions.

use crate::config::{Config, ModelKind};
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
    /// The model: `MAGCAL_MODEL_NETWORK` (default), `MAGCAL_MODEL_HARMONIC`
    /// or `MAGCAL_MODEL_PAPER_NETWORK`. Other values are invalid.
    pub model: u32,
    /// Order of the harmonic model, 1..=32 (default 4).
    pub harmonic_order: u32,
}

/// The default model: a robust, regularised logsig network on (cos h, sin h).
pub const MAGCAL_MODEL_NETWORK: u32 = 0;
/// A harmonic series of order `harmonic_order`, the classical deviation
/// card; order 2 with `robust = 0` is Bowditch's five-coefficient model.
/// Needs fewer samples than the network.
pub const MAGCAL_MODEL_HARMONIC: u32 = 1;
/// The paper's literal network (scalar heading in, scalar heading out); with
/// `robust = 0` and `weight_decay = 0` it is the paper's method, seam at
/// 0/360 included. For comparison, not for use.
pub const MAGCAL_MODEL_PAPER_NETWORK: u32 = 2;

fn model_code(m: ModelKind) -> u32 {
    match m {
        ModelKind::Network => MAGCAL_MODEL_NETWORK,
        ModelKind::Harmonic => MAGCAL_MODEL_HARMONIC,
        ModelKind::PaperNetwork => MAGCAL_MODEL_PAPER_NETWORK,
    }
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
            model: model_code(c.model),
            harmonic_order: c.harmonic_order,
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
        let model = match c.model {
            MAGCAL_MODEL_NETWORK => ModelKind::Network,
            MAGCAL_MODEL_HARMONIC => ModelKind::Harmonic,
            MAGCAL_MODEL_PAPER_NETWORK => ModelKind::PaperNetwork,
            v => {
                return Err(Error::InvalidArgument(format!(
                    "model must be 0, 1 or 2, got {v}"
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
            model,
            harmonic_order: c.harmonic_order,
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
    /// Out-of-sample error estimate, degrees: the RMS error to expect from
    /// corrected headings as noisy as the training data (cross-validation
    /// over heading sectors, every sector weighing alike; rejected samples
    /// not scored).
    pub cv_rms_deg: f64,
    /// RMS of (reference - compass) over the samples kept: the compass with
    /// no calibration, to set `cv_rms_deg` against.
    pub uncalibrated_rms_deg: f64,
    /// Samples the full window dropped (oldest first) since the previous
    /// successful training: data that training never saw.
    pub samples_dropped: u32,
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
            cv_rms_deg: r.cv_rms_deg,
            uncalibrated_rms_deg: r.uncalibrated_rms_deg,
            samples_dropped: r.samples_dropped,
        }
    }
}
