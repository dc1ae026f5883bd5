//! The calibrator: collects (compass, reference) pairs, trains, corrects.

use std::path::Path;

use crate::angle::{circular_mean_deg, wrap_180, wrap_360};
use crate::config::{Config, ModelKind};
use crate::coverage;
use crate::error::Error;
use crate::heading::{heading_of, level};
use crate::model::TrainedModel;
use crate::model_file::{write_atomically, ModelFile, FORMAT_TAG, FORMAT_VERSION};
use crate::regime;
use crate::report::TrainReport;
use crate::samples::{Sample, SampleWindow};
use crate::train::{self, TrainData, TrainSettings};

/// Learns the compass's heading error from reference headings and removes it.
///
/// ```
/// use magcal::{Calibrator, Config};
/// let mut cal = Calibrator::new(Config::default()).unwrap();
/// for i in 0..720 {
///     let truth = i as f64 * 0.5;
///     // A compass 8 degrees off with a once-round swing of 5 degrees:
///     let compass = truth - 8.0 + 5.0 * truth.to_radians().sin();
///     cal.add_sample(compass, truth).unwrap();
/// }
/// let report = cal.train().unwrap();
/// assert!(report.train_rms_deg < 0.1);
/// let compass = 100.0 - 8.0 + 5.0 * 100f64.to_radians().sin();
/// assert!((cal.correct(compass).unwrap() - 100.0).abs() < 0.1);
/// ```
///
/// Thread safety: `&self` methods (`correct`, `save`, ...) may run from
/// many threads at once; `&mut self` methods need exclusive access, as Rust
/// enforces.
#[derive(Debug, Clone)]
pub struct Calibrator {
    config: Config,
    window: SampleWindow,
    model: Option<(TrainedModel, TrainReport)>,
}

impl Calibrator {
    /// A calibrator with no samples and no model.
    pub fn new(config: Config) -> Result<Self, Error> {
        config.validate()?;
        Ok(Calibrator {
            window: SampleWindow::new(config.max_samples as usize),
            config,
            model: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Adds a (compass heading, reference heading) pair, both in degrees; any
    /// finite values, wrapped to `[0, 360)`. Add samples in the order they
    /// were taken: training looks for disturbed stretches in that order.
    pub fn add_sample(
        &mut self,
        compass_heading_deg: f64,
        reference_heading_deg: f64,
    ) -> Result<(), Error> {
        check_finite("compass_heading_deg", compass_heading_deg)?;
        check_finite("reference_heading_deg", reference_heading_deg)?;
        self.window.push(Sample {
            compass_deg: wrap_360(compass_heading_deg),
            reference_deg: wrap_360(reference_heading_deg),
            field: None,
            rejected: false,
        });
        Ok(())
    }

    /// Adds many (compass, reference) pairs at once, oldest first. All or
    /// nothing: if any value is not finite, or the lengths differ, no
    /// sample is added.
    pub fn add_samples(&mut self, compass_deg: &[f64], reference_deg: &[f64]) -> Result<(), Error> {
        if compass_deg.len() != reference_deg.len() {
            return Err(Error::InvalidArgument(format!(
                "{} compass headings but {} reference headings",
                compass_deg.len(),
                reference_deg.len()
            )));
        }
        for (i, (&c, &r)) in compass_deg.iter().zip(reference_deg).enumerate() {
            check_finite(&format!("compass_deg[{i}]"), c)?;
            check_finite(&format!("reference_deg[{i}]"), r)?;
        }
        for (&c, &r) in compass_deg.iter().zip(reference_deg) {
            self.add_sample(c, r)?;
        }
        Ok(())
    }

    /// Adds a raw body-frame magnetometer reading (x forward, y right, z
    /// down; any unit) with its tilt and the reference heading. The compass
    /// heading is computed with eq. (1) and (2) and the levelled field kept.
    pub fn add_mag_sample(
        &mut self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        reference_heading_deg: f64,
    ) -> Result<(), Error> {
        check_finite("reference_heading_deg", reference_heading_deg)?;
        let field = level(mag, roll_deg, pitch_deg)?;
        let compass = heading_of(field)?;
        self.window.push(Sample {
            compass_deg: compass,
            reference_deg: wrap_360(reference_heading_deg),
            field: Some(field),
            rejected: false,
        });
        Ok(())
    }

    /// Samples in the window.
    pub fn sample_count(&self) -> usize {
        self.window.len()
    }

    /// The samples, oldest first.
    pub fn samples(&self) -> impl ExactSizeIterator<Item = &Sample> + '_ {
        self.window.iter()
    }

    /// Drops every sample; a trained model stays usable.
    pub fn clear_samples(&mut self) {
        self.window.clear();
    }

    /// True once a training has succeeded (or a model was loaded).
    pub fn is_trained(&self) -> bool {
        self.model.is_some()
    }

    /// The report of the model in use.
    pub fn report(&self) -> Option<&TrainReport> {
        self.model.as_ref().map(|(_, r)| r)
    }

    /// The model in use.
    pub fn model(&self) -> Option<&TrainedModel> {
        self.model.as_ref().map(|(m, _)| m)
    }

    /// Sample count per 10-degree bin of reference heading (bin 0 is
    /// `[0, 10)`), to show which headings are still missing.
    pub fn coverage(&self) -> [u32; coverage::BIN_COUNT] {
        coverage::histogram(self.window.iter().map(|s| s.reference_deg))
    }

    /// Trains on the samples in the window. On success the new model
    /// replaces the old; on failure the old model (if any) stays in use.
    pub fn train(&mut self) -> Result<TrainReport, Error> {
        let gap = self.check_coverage()?;
        let offset_deg = circular_mean_deg(
            self.window
                .iter()
                .map(|s| wrap_180(s.reference_deg - s.compass_deg)),
        )
        .map(wrap_180)
        .unwrap_or(0.0);
        let outcome = train::fit(
            &self.train_data(offset_deg),
            &self.train_settings(offset_deg),
        )
        .map_err(Error::TrainingFailed)?;
        let noise_deg = match self.config.model {
            ModelKind::PaperNetwork => outcome.sigma * 360.0,
            _ => outcome.sigma.to_degrees(),
        };
        let kept: Vec<&Sample> = self
            .window
            .iter()
            .zip(&outcome.weights)
            .filter(|(_, &w)| w > 0.0)
            .map(|(s, _)| s)
            .collect();
        self.check_outcome(&kept, outcome.cv_rms_deg, noise_deg)?;
        self.check_recent_change(&outcome.weights)?;

        let model = TrainedModel::new(outcome.correction);
        let rms_over_kept = |error: &dyn Fn(&Sample) -> f64| {
            (kept.iter().map(|s| error(s).powi(2)).sum::<f64>() / kept.len() as f64).sqrt()
        };
        let report = TrainReport {
            samples_used: self.window.len() as u32,
            samples_rejected: (self.window.len() - kept.len()) as u32,
            iterations: outcome.iterations as u32,
            train_rms_deg: rms_over_kept(&|s| {
                wrap_180(s.reference_deg - model.correct(s.compass_deg))
            }),
            max_gap_deg: gap,
            noise_deg,
            offset_deg: model.correction().offset_deg(),
            cv_rms_deg: outcome.cv_rms_deg,
            uncalibrated_rms_deg: rms_over_kept(&|s| wrap_180(s.reference_deg - s.compass_deg)),
            samples_dropped: self.window.dropped().min(u32::MAX as u64) as u32,
        };
        for (sample, &w) in self.window.iter_mut().zip(&outcome.weights) {
            sample.rejected = w == 0.0;
        }
        self.window.reset_dropped();
        self.model = Some((model, report.clone()));
        Ok(report)
    }

    /// Before training: enough samples, no gap too wide to bridge, and a
    /// compass that turns once when the vehicle does. Returns the largest
    /// gap between reference headings.
    fn check_coverage(&self) -> Result<f64, Error> {
        let n = self.window.len();
        let needed = self.config.min_samples();
        let gap = coverage::largest_gap_deg(self.window.iter().map(|s| s.reference_deg));
        if n < needed {
            return Err(Error::InsufficientData(format!(
                "{n} samples, need at least {needed} for {} hidden neurons \
                 (largest gap between reference headings: {gap:.1} deg)",
                self.config.hidden_neurons
            )));
        }
        if gap > self.config.max_gap_deg {
            let empty = coverage::describe_empty_bins(&self.coverage());
            return Err(Error::InsufficientData(format!(
                "the largest gap between reference headings is {gap:.1} deg, more than \
                 max_gap_deg {:.1}; empty 10-degree bins: {empty}",
                self.config.max_gap_deg
            )));
        }
        match coverage::winding(self.window.iter().map(|s| (s.compass_deg, s.reference_deg))) {
            1 => Ok(gap),
            0 => {
                let span =
                    360.0 - coverage::largest_gap_deg(self.window.iter().map(|s| s.compass_deg));
                Err(Error::InsufficientData(format!(
                    "the compass heading does not turn once while the reference heading does \
                     (it spans about {span:.0} of 360 deg): the hard iron is stronger than the \
                     Earth's horizontal field, so one compass heading belongs to two true \
                     headings and no heading-only calibration can work; move the sensor away \
                     from the iron or calibrate the magnetometer itself"
                )))
            }
            w => Err(Error::InsufficientData(format!(
                "the compass heading turns {w} times while the reference heading turns once: \
                 check the axis convention (x forward, y right, z down) and the heading sign"
            ))),
        }
    }

    /// The window in the trainer's units, corrections centred on `offset_deg`.
    fn train_data(&self, offset_deg: f64) -> TrainData {
        let mut data = TrainData::default();
        for s in self.window.iter() {
            data.compass_rad.push(s.compass_deg.to_radians());
            data.correction
                .push(wrap_180(s.reference_deg - s.compass_deg - offset_deg).to_radians());
            data.reference_turns.push(s.reference_deg / 360.0);
            data.sector.push(coverage::bin_of(s.reference_deg));
        }
        data
    }

    fn train_settings(&self, offset_deg: f64) -> TrainSettings {
        TrainSettings {
            model: self.config.model,
            harmonic_order: self.config.harmonic_order as usize,
            offset_deg,
            hidden: self.config.hidden_neurons as usize,
            restarts: self.config.restarts as usize,
            max_iterations: self.config.max_iterations as usize,
            weight_decay: self.config.weight_decay,
            robust: self.config.robust,
            seed: self.config.seed,
        }
    }

    /// After training: enough clean samples left, still no wide gap once the
    /// disturbed ones are out, and (robust loss only) a model that predicts
    /// left-out headings about as well as the noise allows.
    fn check_outcome(
        &self,
        kept: &[&Sample],
        cv_rms_deg: f64,
        noise_deg: f64,
    ) -> Result<(), Error> {
        let n = self.window.len();
        let rejected = n - kept.len();
        if kept.len() < self.config.min_samples() || rejected * 2 > n {
            return Err(Error::InsufficientData(format!(
                "{rejected} of {n} samples look disturbed; too few clean samples are left"
            )));
        }
        let kept_gap = coverage::largest_gap_deg(kept.iter().map(|s| s.reference_deg));
        if kept_gap > self.config.max_gap_deg {
            return Err(Error::InsufficientData(format!(
                "after rejecting {rejected} disturbed samples the largest gap between reference \
                 headings is {kept_gap:.1} deg, more than max_gap_deg {:.1}",
                self.config.max_gap_deg
            )));
        }
        // The quality gate: a model that predicts left-out headings much worse
        // than the noise explains has not been pinned down by the data (sparse
        // or clustered headings, disturbances it could not tell apart).
        // Plain least squares (robust off, the paper's set-up) has no gate.
        if self.config.robust
            && cv_rms_deg > QUALITY_RATIO * noise_deg
            && cv_rms_deg - noise_deg > QUALITY_MARGIN_DEG
        {
            return Err(Error::InsufficientData(format!(
                "the calibration does not generalise: its cross-validated error is \
                 {cv_rms_deg:.2} deg against a noise of {noise_deg:.2} deg, so the samples do not \
                 pin the correction down between headings; add samples at more headings \
                 (coverage per 10 degrees: fewest {} in a bin) or with fewer disturbances",
                self.coverage().iter().min().copied().unwrap_or(0)
            )));
        }
        Ok(())
    }

    /// After training (robust loss only): the newest samples must not have
    /// been rejected across a wide range of headings, the mark of a new
    /// magnetic signature that the older samples outvoted (`regime`).
    fn check_recent_change(&self, weights: &[f64]) -> Result<(), Error> {
        if !self.config.robust {
            return Ok(());
        }
        let rejected: Vec<bool> = weights.iter().map(|&w| w == 0.0).collect();
        let reference: Vec<f64> = self.window.iter().map(|s| s.reference_deg).collect();
        match regime::recent_change(&rejected, &reference) {
            None => Ok(()),
            Some(c) => Err(Error::InsufficientData(format!(
                "the newest {} samples (from sample {} of {}) disagree with the older ones \
                 over {:.0} deg of heading, more than a passing disturbance covers: the \
                 vehicle's magnetic signature seems to have changed (equipment moved, cargo \
                 loaded); clear the samples and collect new ones",
                c.count,
                c.since + 1,
                rejected.len(),
                c.span_deg
            ))),
        }
    }

    /// True heading in `[0, 360)` for a compass heading in degrees.
    pub fn correct(&self, compass_heading_deg: f64) -> Result<f64, Error> {
        let (model, _) = self.model.as_ref().ok_or(Error::NotTrained)?;
        check_finite("compass_heading_deg", compass_heading_deg)?;
        Ok(model.correct(compass_heading_deg))
    }

    /// Corrects `compass_deg` into `true_deg` (same length). Nothing is
    /// written unless every input is finite.
    pub fn correct_batch(&self, compass_deg: &[f64], true_deg: &mut [f64]) -> Result<(), Error> {
        let (model, _) = self.model.as_ref().ok_or(Error::NotTrained)?;
        if compass_deg.len() != true_deg.len() {
            return Err(Error::InvalidArgument(format!(
                "input has {} headings but output has room for {}",
                compass_deg.len(),
                true_deg.len()
            )));
        }
        if let Some(i) = compass_deg.iter().position(|x| !x.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "compass heading {i} is not finite ({})",
                compass_deg[i]
            )));
        }
        for (out, &c) in true_deg.iter_mut().zip(compass_deg) {
            *out = model.correct(c);
        }
        Ok(())
    }

    /// The trained model as JSON bytes (see [`crate::model_file`]).
    pub fn to_bytes(&self) -> Result<Vec<u8>, Error> {
        let (model, report) = self.model.as_ref().ok_or(Error::NotTrained)?;
        Ok(ModelFile {
            format: FORMAT_TAG.into(),
            version: FORMAT_VERSION,
            written_by: format!("magcal {}", crate::VERSION),
            model: model.correction().clone(),
            config: self.config.clone(),
            report: report.clone(),
        }
        .to_json())
    }

    /// A trained calibrator (with no samples) from JSON bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, Error> {
        let file = ModelFile::from_json(bytes)?;
        let mut cal = Calibrator::new(file.config)?;
        cal.model = Some((TrainedModel::new(file.model), file.report));
        Ok(cal)
    }

    /// Saves the trained model to `path`, atomically: an existing file is
    /// replaced only by a complete new one.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), Error> {
        let bytes = self.to_bytes()?;
        write_atomically(path.as_ref(), &bytes)
    }

    /// Loads a model saved by [`Calibrator::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| crate::model_file::with_path(e, path))?;
        Self::from_bytes(&bytes)
    }
}

/// A training is refused when its cross-validated error exceeds this many
/// times the noise (on the simulator, good models stay below 1.22, while
/// models fitted to clustered headings that fail between them reach
/// 1.57)...
const QUALITY_RATIO: f64 = 1.4;
/// ...and the noise by this many degrees (noise-free data has tiny noise).
const QUALITY_MARGIN_DEG: f64 = 0.5;

fn check_finite(name: &str, v: f64) -> Result<(), Error> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::InvalidArgument(format!(
            "{name} is not finite ({v})"
        )))
    }
}
