//! What a training run tells the user about the calibration.

use serde::{Deserialize, Serialize};

use crate::config::ModelKind;
use crate::field::FieldCalibration;

/// What became of an auxiliary input in a training
/// ([`Config::aux_inputs`](crate::Config::aux_inputs)).
///
/// ```
/// use magcal::{AuxState, Calibrator, Config};
///
/// // A level car whose heater relay (input 1) stayed on all drive.
/// let mut cal = Calibrator::new(Config { aux_inputs: 2, ..Config::default() })?;
/// for i in 0..720 {
///     let psi = (i as f64 * 0.5).to_radians();
///     let current = 20.0 * (1.0 + (7.3 * i as f64).sin()); // amperes
///     let mag = [psi.cos() + 0.3 + 0.02 * current, -psi.sin() - 0.1, 1.0];
///     cal.add_mag_sample_aux(mag, 0.0, 0.0, psi.to_degrees(), &[current, 1.0])?;
/// }
/// let report = cal.train()?;
/// assert_eq!(report.aux[0].state, AuxState::Fitted);
/// assert_eq!(report.aux[1].state, AuxState::Constant); // never varied
/// # Ok::<(), magcal::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AuxState {
    /// Its offset per unit was fitted from this training's samples.
    Fitted,
    /// Not fitted here (it did not vary, or not separably, or the window
    /// could not fit it): the offset an earlier
    /// training fitted (the stationary procedure, or the model in use) is
    /// kept.
    Kept,
    /// It never varied in the window: not fitted, offset 0 (its field is
    /// part of the hard iron the window shows).
    #[default]
    Constant,
    /// It varied together with the heading (a car that always brakes into
    /// the same turn): its field cannot be told from the soft and hard
    /// iron, and it is not fitted (offset 0, or the one kept from before).
    NotSeparable,
    /// It varied, but nothing in the window fixed it: no reference
    /// heading, not the stationary procedure's readings, and too few
    /// readings (or no ellipse or ellipsoid) for the shape to fit it
    /// without a reference: not fitted (offset 0, or the one kept from
    /// before). Add readings round a full turn, run the stationary
    /// procedure, or add samples with a reference.
    NeedsReference,
}

/// What a field model learnt of one auxiliary input.
///
/// ```
/// use magcal::{Calibrator, Config};
///
/// // A level car whose traction current adds 0.02 (x) and -0.01 (y) of
/// // the horizontal field per ampere at the magnetometer.
/// let mut cal = Calibrator::new(Config { aux_inputs: 1, ..Config::default() })?;
/// for i in 0..720 {
///     let psi = (i as f64 * 0.5).to_radians();
///     let current = 20.0 * (1.0 + (7.3 * i as f64).sin());
///     let mag = [
///         psi.cos() + 0.3 + 0.02 * current,
///         -psi.sin() - 0.1 - 0.01 * current,
///         1.0,
///     ];
///     cal.add_mag_sample_aux(mag, 0.0, 0.0, psi.to_degrees(), &[current])?;
/// }
/// let report = cal.train()?;
/// let aux = report.aux[0];
/// assert!((aux.per_unit[0] - 0.02).abs() < 1e-3 && (aux.per_unit[1] + 0.01).abs() < 1e-3);
/// assert!(aux.heading_error_deg > 5.0); // what compensating it removes
/// // Corrections take the current again.
/// let heading = cal.correct_mag_aux([1.0 + 0.3 + 0.6, -0.1 - 0.3, 1.0], 0.0, 0.0, &[30.0])?;
/// assert!(heading.abs() < 0.5 || heading > 359.5); // due north
/// # Ok::<(), magcal::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AuxCalibration {
    /// Whether the offset was fitted, kept, or why not.
    pub state: AuxState,
    /// The 3-D field per unit of the input, in the sensor's axes and unit
    /// (x forward, y right, z down), that corrections subtract. Levelled
    /// forms fit the vertical component only where the tilt varies (it
    /// reaches the heading only through the tilt); it is 0 otherwise.
    pub per_unit: [f64; 3],
    /// The input's standard deviation over the window's field samples.
    pub spread: f64,
    /// The heading error the compensation of this input removes over the
    /// window's samples: the RMS difference, degrees, between the model's
    /// headings of the readings with and without it.
    pub heading_error_deg: f64,
}

/// Summary of a successful training.
///
/// ```
/// use magcal::{Calibrator, Config, ModelKind};
///
/// let mut cal = Calibrator::new(Config::default())?;
/// for i in 0..720 {
///     let truth = i as f64 * 0.5;
///     cal.add_sample(truth + 4.0, truth)?; // a compass 4 degrees high
/// }
/// let report = cal.train()?;
/// assert_eq!(report.samples_used, 720);
/// assert_eq!(report.model, ModelKind::Network);
/// assert!(report.field.is_none()); // heading models calibrate no field
/// assert!((report.offset_deg + 4.0).abs() < 0.1); // true - compass
/// assert!(report.uncalibrated_rms_deg > 3.9); // the compass on its own
/// assert!(report.cv_rms_deg < 0.5); // what to expect out of sample
/// assert_eq!(cal.report(), Some(&report));
/// # Ok::<(), magcal::Error>(())
/// ```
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
    /// headings with inputs as noisy as the training data, the larger of
    /// two cross-validations. Over heading sectors: each fold leaves out
    /// every fifth 10-degree sector of reference heading and is predicted
    /// by a model trained on the rest, the errors averaged per sector so
    /// every heading weighs alike. Over time: each fold leaves out a fifth
    /// of the window in time order and is predicted where the rest covers
    /// its headings (real errors come in stretches). Rejected samples are
    /// not scored. A field model fitted without reference headings reports
    /// its error against the window's referenced samples, or with none the
    /// heading error its field residual implies.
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
    /// Where training found the vehicle's magnetic signature changed: the
    /// index (oldest first, in the window as trained) of the first sample
    /// of the newest regime, which the model was fitted on alone; `None`
    /// when no change was found.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signature_change: Option<u32>,
    /// What a field model learnt of the sensor (field models only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<FieldCalibration>,
    /// What a field model learnt of each auxiliary input
    /// ([`Config::aux_inputs`](crate::Config::aux_inputs)); empty without
    /// them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub aux: Vec<AuxCalibration>,
}

/// The model kind of a report written before reports named it (0.1).
fn default_kind() -> ModelKind {
    ModelKind::Network
}

impl TrainReport {
    /// Checks every field against what a training can produce; used when a
    /// model is loaded. Errors are wrapped onto the circle, so an RMS is at
    /// most 180 degrees; the noise is a scaled median of such errors; a gap
    /// is at most a turn.
    pub fn validate(&self) -> Result<(), String> {
        let in_range = |name: &str, v: f64, lo: f64, hi: f64| {
            if !v.is_finite() {
                Err(format!("report field {name} is not finite"))
            } else if !(lo..=hi).contains(&v) {
                Err(format!("report field {name} = {v} is not in [{lo}, {hi}]"))
            } else {
                Ok(())
            }
        };
        in_range("train_rms_deg", self.train_rms_deg, 0.0, 180.0)?;
        in_range("max_gap_deg", self.max_gap_deg, 0.0, 360.0)?;
        in_range("noise_deg", self.noise_deg, 0.0, MAX_NOISE_DEG)?;
        in_range("cv_rms_deg", self.cv_rms_deg, 0.0, 180.0)?;
        in_range(
            "uncalibrated_rms_deg",
            self.uncalibrated_rms_deg,
            0.0,
            180.0,
        )?;
        in_range("offset_deg", self.offset_deg, -180.0, 180.0)?;
        if self.offset_deg == 180.0 {
            return Err("report field offset_deg = 180 is not in [-180, 180)".into());
        }
        if self.samples_used == 0 {
            return Err("report used no samples".into());
        }
        if self.samples_used > MAX_WINDOW {
            return Err(format!(
                "report used {} samples, more than any window holds ({MAX_WINDOW})",
                self.samples_used
            ));
        }
        if self.signature_change.is_some_and(|k| k >= MAX_WINDOW) {
            return Err("report's signature change lies beyond any window".into());
        }
        if self.samples_rejected > self.samples_used {
            return Err("report rejects more samples than it used".into());
        }
        if let Some(f) = &self.field {
            let numbers = f.soft_iron.iter().chain(&f.hard_iron).chain(&f.tilt_terms);
            if !numbers
                .chain([
                    &f.field_strength,
                    &f.field_residual,
                    &f.field_residual_deg,
                    &f.coverage,
                    &f.misfit_rms,
                ])
                .all(|x| x.is_finite())
            {
                return Err("report's field calibration is not finite".into());
            }
            if !(0.0..=1.0).contains(&f.coverage) || !(0.0..=180.0).contains(&f.field_residual_deg)
            {
                return Err(
                    "report's field coverage is not in [0, 1] or its residual not in [0, 180] deg"
                        .into(),
                );
            }
            if f.field_strength <= 0.0 || f.field_residual < 0.0 {
                return Err(
                    "report's field calibration has a field strength <= 0 or a negative residual"
                        .into(),
                );
            }
        }
        Ok(())
    }
}

/// The largest window a configuration allows (`Config::max_samples`).
const MAX_WINDOW: u32 = 10_000_000;

/// The largest noise estimate, degrees: the scaled median absolute error
/// (1.4826 times the median) of errors of at most 180 degrees.
const MAX_NOISE_DEG: f64 = 1.4826 * 180.0 + 1e-9;

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> TrainReport {
        TrainReport {
            samples_used: 960,
            samples_rejected: 59,
            iterations: 58,
            train_rms_deg: 1.71,
            max_gap_deg: 0.375,
            noise_deg: 1.7,
            offset_deg: -12.47,
            cv_rms_deg: 1.75,
            uncalibrated_rms_deg: 20.3,
            samples_dropped: 0,
            model: ModelKind::Network,
            field: None,
            signature_change: None,
            aux: Vec::new(),
        }
    }

    #[test]
    fn a_trained_report_passes() {
        assert_eq!(good().validate(), Ok(()));
        let edges = TrainReport {
            offset_deg: -180.0,
            max_gap_deg: 360.0,
            train_rms_deg: 0.0,
            samples_rejected: 960,
            ..good()
        };
        assert_eq!(edges.validate(), Ok(()));
    }

    /// A named change to a report.
    type Change = (&'static str, Box<dyn Fn(&mut TrainReport)>);

    #[test]
    fn every_field_out_of_range_is_refused() {
        let cases: Vec<Change> = vec![
            ("offset_deg", Box::new(|r| r.offset_deg = 1e308)),
            ("offset_deg", Box::new(|r| r.offset_deg = 180.0)),
            ("offset_deg", Box::new(|r| r.offset_deg = -180.5)),
            ("offset_deg", Box::new(|r| r.offset_deg = f64::NAN)),
            ("train_rms_deg", Box::new(|r| r.train_rms_deg = -0.1)),
            ("train_rms_deg", Box::new(|r| r.train_rms_deg = 180.1)),
            ("max_gap_deg", Box::new(|r| r.max_gap_deg = -1.0)),
            ("max_gap_deg", Box::new(|r| r.max_gap_deg = 361.0)),
            ("noise_deg", Box::new(|r| r.noise_deg = -1e-3)),
            ("noise_deg", Box::new(|r| r.noise_deg = 1e9)),
            ("noise_deg", Box::new(|r| r.noise_deg = f64::INFINITY)),
            ("cv_rms_deg", Box::new(|r| r.cv_rms_deg = -2.0)),
            ("cv_rms_deg", Box::new(|r| r.cv_rms_deg = 200.0)),
            (
                "uncalibrated_rms_deg",
                Box::new(|r| r.uncalibrated_rms_deg = -1.0),
            ),
            (
                "uncalibrated_rms_deg",
                Box::new(|r| r.uncalibrated_rms_deg = 1e3),
            ),
            ("no samples", Box::new(|r| r.samples_used = 0)),
            (
                "more than any window",
                Box::new(|r| r.samples_used = u32::MAX),
            ),
            ("rejects more", Box::new(|r| r.samples_rejected = 961)),
        ];
        for (what, change) in cases {
            let mut r = good();
            change(&mut r);
            let err = r.validate().expect_err(what);
            assert!(err.contains(what), "{what}: {err}");
        }
    }
}
