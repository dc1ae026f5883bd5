//! A trained model with its report, kept whole: what a calibrator corrects
//! with. [`Calibrator`](crate::Calibrator) holds one, and
//! [`SharedCalibrator`](crate::SharedCalibrator) publishes each new one to
//! its correcting threads at once, so that a correction uses one model
//! and the report and accuracy of that same model.

use crate::error::Error;
use crate::report::TrainReport;
use crate::trained::{wrong_aux_count, TrainedModel};

/// A model and the report of the training (or file) that gave it; never
/// changed once made.
#[derive(Debug)]
pub(crate) struct Fitted {
    /// The calibration `correct` applies.
    pub(crate) model: TrainedModel,
    /// Its report.
    pub(crate) report: TrainReport,
}

/// What a successful training leaves.
pub(crate) struct Trained {
    /// The calibration `correct` applies.
    pub(crate) model: TrainedModel,
    /// Its report.
    pub(crate) report: TrainReport,
    /// Which samples of the window were rejected as disturbed.
    pub(crate) rejected: Vec<bool>,
}

impl Fitted {
    /// See [`Calibrator::correct`](crate::Calibrator::correct).
    #[inline]
    pub(crate) fn correct(&self, compass_heading_deg: f64) -> Result<f64, Error> {
        self.no_aux("a compass heading")?;
        check_finite("compass_heading_deg", compass_heading_deg)?;
        self.model.correct(compass_heading_deg)
    }

    /// See [`Calibrator::correct_mag`](crate::Calibrator::correct_mag).
    #[inline]
    pub(crate) fn correct_mag(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Result<f64, Error> {
        if self.model.aux_inputs() != 0 {
            return Err(wrong_aux_count(self.model.aux_inputs(), 0));
        }
        self.model.correct_mag(mag, roll_deg, pitch_deg)
    }

    /// See [`Calibrator::correct_mag_aux`](crate::Calibrator::correct_mag_aux).
    #[inline]
    pub(crate) fn correct_mag_aux(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        aux: &[f64],
    ) -> Result<f64, Error> {
        self.model.correct_mag_aux(mag, roll_deg, pitch_deg, aux)
    }

    /// Fails for a model with auxiliary inputs: `what` carries none.
    #[inline]
    fn no_aux(&self, what: &str) -> Result<(), Error> {
        match self.model.aux_inputs() {
            0 => Ok(()),
            n => Err(Error::InvalidArgument(format!(
                "this calibration takes {n} auxiliary inputs (Config::aux_inputs), which {what} \
                 does not carry: call correct_mag_aux (magcal_correct_mag_aux) with the reading \
                 and its inputs"
            ))),
        }
    }

    /// See [`Calibrator::correct_mag_with_accuracy`](crate::Calibrator::correct_mag_with_accuracy).
    pub(crate) fn correct_mag_with_accuracy(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Result<(f64, f64), Error> {
        self.correct_mag_with_accuracy_aux(mag, roll_deg, pitch_deg, &[])
    }

    /// See [`Calibrator::correct_mag_with_accuracy_aux`](crate::Calibrator::correct_mag_with_accuracy_aux).
    pub(crate) fn correct_mag_with_accuracy_aux(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        aux: &[f64],
    ) -> Result<(f64, f64), Error> {
        let mag = self.model.compensate(mag, aux)?;
        let (heading, misfit) = self
            .model
            .correct_mag_with_misfit(mag, roll_deg, pitch_deg)?;
        // The fit's own uncertainty and the attitude's pull, independent
        // (not hypot: it would tie the library to glibc 2.35; a model
        // without the pull's term gives the spread alone, to the bit).
        let spread = self.model.spread_deg(mag, roll_deg, pitch_deg);
        let pull = self.model.attitude_deg(roll_deg, pitch_deg);
        let spread = if pull == 0.0 {
            spread
        } else {
            (spread * spread + pull * pull).sqrt()
        };
        Ok((
            heading,
            crate::accuracy::accuracy_deg(&self.report, misfit, spread),
        ))
    }

    /// The model as one C99 header ([`TrainedModel::export_c`](crate::TrainedModel::export_c)),
    /// its comment from this model's report.
    pub(crate) fn export_c(&self, prefix: &str) -> Result<String, Error> {
        self.model.export_c(prefix, &self.report)
    }

    /// See [`Calibrator::correct_with_accuracy`](crate::Calibrator::correct_with_accuracy).
    pub(crate) fn correct_with_accuracy(
        &self,
        compass_heading_deg: f64,
    ) -> Result<(f64, f64), Error> {
        let heading = self.correct(compass_heading_deg)?;
        Ok((
            heading,
            crate::accuracy::accuracy_deg(&self.report, None, 0.0),
        ))
    }

    /// See [`Calibrator::correct_batch`](crate::Calibrator::correct_batch).
    pub(crate) fn correct_batch(
        &self,
        compass_deg: &[f64],
        true_deg: &mut [f64],
    ) -> Result<(), Error> {
        self.no_aux("a compass heading")?;
        let table = self.model.compass_table()?;
        if compass_deg.len() != true_deg.len() {
            return Err(Error::InvalidArgument(format!(
                "input has {} headings but output has room for {}",
                compass_deg.len(),
                true_deg.len()
            )));
        }
        // The position of a bad value is looked for only once there is one.
        if !crate::trained::all_finite(compass_deg) {
            let i = compass_deg
                .iter()
                .position(|x| !x.is_finite())
                .unwrap_or_default();
            return Err(Error::InvalidArgument(format!(
                "compass heading {i} is not finite ({})",
                compass_deg[i]
            )));
        }
        table.eval_batch(compass_deg, true_deg);
        Ok(())
    }

    /// See [`Calibrator::correct_mag_batch`](crate::Calibrator::correct_mag_batch).
    pub(crate) fn correct_mag_batch(
        &self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        true_deg: &mut [f64],
    ) -> Result<(), Error> {
        self.correct_mag_batch_aux(mag, roll_deg, pitch_deg, &[], true_deg)
    }

    /// See [`Calibrator::correct_mag_batch_aux`](crate::Calibrator::correct_mag_batch_aux):
    /// `aux` row-major, `mag.len()` rows of the model's inputs.
    pub(crate) fn correct_mag_batch_aux(
        &self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        aux: &[f64],
        true_deg: &mut [f64],
    ) -> Result<(), Error> {
        let n = mag.len();
        let takes = self.model.aux_inputs();
        if aux.len() != n * takes {
            return Err(Error::InvalidArgument(format!(
                "{n} readings of {takes} auxiliary inputs need {} values, got {}",
                n * takes,
                aux.len()
            )));
        }
        if roll_deg.len() != n || pitch_deg.len() != n || true_deg.len() != n {
            return Err(Error::InvalidArgument(format!(
                "{n} readings but {} rolls, {} pitches and room for {} headings",
                roll_deg.len(),
                pitch_deg.len(),
                true_deg.len()
            )));
        }
        let mut corrected = Vec::with_capacity(n);
        for i in 0..n {
            let heading = self
                .model
                .compensate(mag[i], &aux[i * takes..(i + 1) * takes])
                .and_then(|m| self.model.correct_mag(m, roll_deg[i], pitch_deg[i]))
                .map_err(|e| Error::InvalidArgument(format!("reading {i}: {e}")))?;
            corrected.push(heading);
        }
        true_deg.copy_from_slice(&corrected);
        Ok(())
    }
}

/// `Ok` for a finite value, else `InvalidArgument` naming it.
#[inline]
pub(crate) fn check_finite(name: &str, v: f64) -> Result<(), Error> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(not_finite(name, v))
    }
}

#[cold]
fn not_finite(name: &str, v: f64) -> Error {
    Error::InvalidArgument(format!("{name} is not finite ({v})"))
}
