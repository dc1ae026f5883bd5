//! What a training run tells the user about the calibration.

use serde::{Deserialize, Serialize};

use crate::config::ModelKind;

/// Which form of the field model a training fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FieldVariant {
    /// The levelled field `m_h = P u(psi) + q` of a vehicle that stays
    /// level (the vertical hard iron is not observable, and does not matter).
    Levelled,
    /// The levelled field with tilt terms, `+ K t`, `t = (sin pitch, sin
    /// roll)`: a vehicle tilting by a few degrees (a car).
    LevelledTilt,
    /// The body-frame field in 3-D, `m = S R^T n + b`: attitudes that vary
    /// widely (a boat, a drone, a hand-held device).
    Body,
}

/// What a field model learnt of the sensor, in the magnetometer's units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldCalibration {
    /// The form fitted, chosen from how much the samples' attitude varied.
    pub variant: FieldVariant,
    /// Soft iron, 3x3 row-major. `Body`: `S`, normalised to determinant 1.
    /// Levelled forms: `P` (soft iron and scale factors of the levelled
    /// field, declination and mounting yaw folded in) in the top-left 2x2,
    /// zeros elsewhere.
    pub soft_iron: [f64; 9],
    /// Hard iron. `Body`: `b`, 3-D. Levelled forms: `q`, the levelled hard
    /// iron, and 0.
    pub hard_iron: [f64; 3],
    /// `LevelledTilt`: `K`, 2x2 row-major, columns pitch and roll (how tilt
    /// moves the levelled field: the vertical hard iron, and the vertical
    /// field through soft iron); zero in a column not observable, and for
    /// the other forms.
    pub tilt_terms: [f64; 4],
    /// The Earth field's horizontal strength the fit implies.
    pub field_strength: f64,
    /// RMS distance of the kept samples' field from the model.
    pub field_residual: f64,
}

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
    /// The model kind trained.
    #[serde(default = "default_kind")]
    pub model: ModelKind,
    /// What a field model learnt of the sensor (field models only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<FieldCalibration>,
}

/// The model kind of a report written before reports named it (0.1).
fn default_kind() -> ModelKind {
    ModelKind::Network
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
        if let Some(f) = &self.field {
            let numbers = f.soft_iron.iter().chain(&f.hard_iron).chain(&f.tilt_terms);
            if !numbers
                .chain([&f.field_strength, &f.field_residual])
                .all(|x| x.is_finite())
            {
                return Err("report's field calibration is not finite".into());
            }
        }
        Ok(())
    }
}
