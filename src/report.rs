//! What a training run tells the user about the calibration.

use serde::{Deserialize, Serialize};

/// Summary of a successful training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Samples in the window that training saw.
    pub samples_used: u32,
    /// Samples given zero weight by the robust loss (taken as disturbed).
    pub samples_rejected: u32,
    /// Levenberg-Marquardt iterations over all restarts and rounds.
    pub iterations: u32,
    /// RMS of (reference - corrected) over the samples kept, degrees.
    pub train_rms_deg: f64,
    /// Largest gap between reference headings, degrees.
    pub max_gap_deg: f64,
    /// Robust estimate of the heading noise (scaled MAD of residuals), degrees.
    pub noise_deg: f64,
    /// Constant part of the correction (reference - compass), degrees in
    /// `[-180, 180)`: declination plus mounting offset.
    pub offset_deg: f64,
    /// Out-of-sample error estimate, degrees: the RMS error of corrected
    /// headings with inputs as noisy as the training data, by
    /// cross-validation over heading sectors (each fold leaves out every
    /// fifth 10-degree sector of reference heading and is predicted by a
    /// model trained on the rest; the errors are averaged per 10-degree
    /// sector, so every heading weighs alike). Rejected samples are not
    /// scored.
    pub cv_rms_deg: f64,
    /// RMS of (reference - compass) over the samples kept: the compass with
    /// no calibration, to set `cv_rms_deg` against.
    #[serde(default)]
    pub uncalibrated_rms_deg: f64,
    /// Samples the full window dropped (oldest first) since the previous
    /// successful training: data that training never saw.
    #[serde(default)]
    pub samples_dropped: u32,
}

impl TrainReport {
    /// Checks that every number is finite; used when a model is loaded.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("train_rms_deg", self.train_rms_deg),
            ("max_gap_deg", self.max_gap_deg),
            ("noise_deg", self.noise_deg),
            ("offset_deg", self.offset_deg),
            ("cv_rms_deg", self.cv_rms_deg),
            ("uncalibrated_rms_deg", self.uncalibrated_rms_deg),
        ] {
            if !v.is_finite() {
                return Err(format!("report field {name} is not finite"));
            }
        }
        if self.samples_rejected > self.samples_used {
            return Err("report rejects more samples than it used".into());
        }
        Ok(())
    }
}
