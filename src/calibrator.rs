//! The calibrator: collects (compass, reference) pairs, trains, corrects.

use std::path::Path;
use std::sync::Arc;

use crate::angle::wrap_360;
use crate::compensation;
use crate::config::Config;
use crate::coverage;
use crate::error::Error;
use crate::field::aux::{AuxFit, AuxOffsets};
use crate::fitted::{check_finite, Fitted};
use crate::heading::{heading_of, level};
use crate::model_file::{read_bounded, write_atomically, ModelFile, FORMAT_TAG, FORMAT_VERSION};
use crate::pipeline;
use crate::pipeline::Trained;
use crate::report::TrainReport;
use crate::samples::{FieldReading, Sample, SampleWindow, MAX_REFERENCE_ACCURACY_DEG};
use crate::trained::TrainedModel;

/// An error's message without its kind.
fn message(e: &Error) -> String {
    match e {
        Error::InvalidArgument(m)
        | Error::InsufficientData(m)
        | Error::TrainingFailed(m)
        | Error::Format(m) => m.clone(),
        other => other.to_string(),
    }
}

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
/// Trained by [`Calibrator::train`], or by the adds themselves every
/// [`Config::retrain_every`] samples: a calibrator fed in time order then
/// keeps a model for the vehicle as it is now, and
/// [`Calibrator::last_training_error`] says why the latest training, if
/// it refused, kept the previous model.
///
/// Thread safety: `&self` methods (`correct`, `save`, ...) may run from
/// many threads at once; `&mut self` methods need exclusive access, as Rust
/// enforces. To train while other threads correct, use
/// [`SharedCalibrator`](crate::SharedCalibrator).
#[derive(Debug, Clone)]
pub struct Calibrator {
    config: Config,
    window: SampleWindow,
    model: Option<Arc<Fitted>>,
    /// Samples added since the last training began or the window was
    /// cleared, for [`Config::retrain_every`].
    added_since_training: u32,
    /// Trainings finished, called or scheduled, successful or not.
    trainings: u64,
    /// The error of the most recent training, if it failed.
    last_training_error: Option<TrainingError>,
    /// Samples pushed since the calibrator was made, and windows cleared:
    /// where a training that began earlier finds its samples now.
    pushed: u64,
    clears: u64,
    /// The window's changes since the last training began, for a
    /// [`SharedCalibrator`](crate::SharedCalibrator)'s copy of the window
    /// (`None`: not kept).
    log: Option<ChangeLog>,
    /// The offsets per unit of the auxiliary inputs that the stationary
    /// procedure fitted, for the next training (which then keeps them for
    /// the inputs it does not fit); `None` once a training succeeds, its
    /// model carrying the offsets.
    aux_kept: Option<AuxOffsets>,
}

/// A window's changes, in order, for another copy of it to follow.
#[derive(Debug, Clone, Default)]
pub(crate) struct ChangeLog {
    changes: Vec<Change>,
    /// More changes than the window holds came: the copy is made anew.
    overflowed: bool,
    /// An empty buffer that a training gave back once it had replayed its
    /// changes ([`Calibrator::recycle_changes`]), for the next log: an add
    /// then pushes into memory already allocated and paged in, instead of
    /// growing a new log from nothing after each training (a reallocation
    /// and, past malloc's mmap threshold, a page fault every few dozen
    /// adds).
    spare: Vec<Change>,
}

/// One change of a window.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Change {
    Push(Sample),
    Clear,
}

/// What a copy of the window needs to become the window again.
#[derive(Debug)]
pub(crate) enum Changes {
    /// These changes, in order, since the copy was last brought up to date.
    Since(Vec<Change>),
    /// The window itself (the changes were too many to keep).
    Whole(SampleWindow),
}

impl Changes {
    /// Brings `copy`, the window as the previous training began, up to
    /// the window now.
    /// Gives back the list's buffer, emptied, for
    /// [`Calibrator::recycle_changes`].
    pub(crate) fn apply(self, copy: &mut SampleWindow) -> Option<Vec<Change>> {
        match self {
            Changes::Since(mut changes) => {
                for change in changes.drain(..) {
                    match change {
                        Change::Push(sample) => copy.push(sample),
                        Change::Clear => copy.clear(),
                    }
                }
                Some(changes)
            }
            Changes::Whole(window) => {
                *copy = window;
                None
            }
        }
    }
}

/// Where the window stood when a training began: what it needs to mark
/// its rejections on the window that samples added meanwhile moved on.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TrainingStart {
    pushed: u64,
    clears: u64,
    len: usize,
    dropped: u64,
}

impl TrainingStart {
    /// Samples the window had dropped when the training began: a copy of
    /// the window forgets them too when the training succeeds.
    pub(crate) fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// A training's error, kept by the calibrator. [`Error`] is not `Clone`
/// (its `Io` variant), and a training never gives `Io`; a copy keeps the
/// kind and the message.
#[derive(Debug)]
pub(crate) struct TrainingError(pub(crate) Error);

impl Clone for TrainingError {
    fn clone(&self) -> Self {
        TrainingError(match &self.0 {
            Error::InvalidArgument(m) => Error::InvalidArgument(m.clone()),
            Error::NotTrained => Error::NotTrained,
            Error::InsufficientData(m) => Error::InsufficientData(m.clone()),
            Error::TrainingFailed(m) => Error::TrainingFailed(m.clone()),
            Error::Io(e) => Error::Io(std::io::Error::new(e.kind(), e.to_string())),
            Error::Format(m) => Error::Format(m.clone()),
        })
    }
}

impl Calibrator {
    /// Bytes the sample window takes per sample (its headings and flags;
    /// the window's storage grows by doubling). A function, not a
    /// constant: cbindgen would put an associated constant in the header.
    pub const fn window_bytes_per_sample() -> usize {
        SampleWindow::BYTES_PER_SAMPLE
    }

    /// Bytes a sample added with its magnetometer reading
    /// ([`Calibrator::add_mag_sample`], [`Calibrator::add_field_sample`])
    /// takes on top, for the reading.
    pub const fn window_bytes_per_reading() -> usize {
        SampleWindow::BYTES_PER_READING
    }

    /// A calibrator with no samples and no model.
    pub fn new(config: Config) -> Result<Self, Error> {
        config.validate()?;
        Ok(Calibrator {
            window: SampleWindow::keeping(
                config.max_samples as usize,
                config.keep_per_sector as usize,
            ),
            config,
            model: None,
            added_since_training: 0,
            trainings: 0,
            last_training_error: None,
            pushed: 0,
            clears: 0,
            log: None,
            aux_kept: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Puts a sample into the window and, when [`Config::retrain_every`]
    /// asks for it, trains. The sample stays added whatever the training
    /// does: its error is kept for [`Calibrator::last_training_error`].
    fn push(&mut self, sample: Sample) {
        if self.enqueue(sample) {
            // The outcome is recorded by train itself.
            let _ = self.train();
        }
    }

    /// Puts a sample into the window; true when [`Config::retrain_every`]
    /// asks for a training now (the caller runs it, here or on a thread).
    pub(crate) fn enqueue(&mut self, sample: Sample) -> bool {
        self.window.push(sample);
        self.pushed += 1;
        self.note(Change::Push(sample));
        let every = self.config.retrain_every;
        if every == 0 {
            return false;
        }
        self.added_since_training = self.added_since_training.saturating_add(1);
        self.added_since_training >= every
    }

    /// The sample of a (compass heading, reference heading) pair, as
    /// [`Calibrator::add_sample`] checks and adds it.
    pub(crate) fn heading_sample(
        compass_heading_deg: f64,
        reference_heading_deg: f64,
    ) -> Result<Sample, Error> {
        check_finite("compass_heading_deg", compass_heading_deg)?;
        check_finite("reference_heading_deg", reference_heading_deg)?;
        Ok(Sample {
            compass_deg: wrap_360(compass_heading_deg),
            reference_deg: Some(wrap_360(reference_heading_deg)),
            field: None,
            reference_accuracy_deg: None,
            rejected: false,
        })
    }

    /// Checks the pairs [`Calibrator::add_samples`] adds, all before any.
    pub(crate) fn check_pairs(compass_deg: &[f64], reference_deg: &[f64]) -> Result<(), Error> {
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
        Ok(())
    }

    /// Fails for a calibrator with auxiliary inputs: a heading-only sample
    /// carries none.
    pub(crate) fn heading_samples_allowed(config: &Config) -> Result<(), Error> {
        match config.aux_inputs {
            0 => Ok(()),
            n => Err(Error::InvalidArgument(format!(
                "this calibrator takes {n} auxiliary inputs (Config::aux_inputs), which a \
                 compass-heading sample does not carry: add magnetometer readings with \
                 add_mag_sample_aux (magcal_add_mag_sample_aux)"
            ))),
        }
    }

    /// The sample of a magnetometer reading, as
    /// [`Calibrator::add_mag_sample`] (with a reference) and
    /// [`Calibrator::add_field_sample`] (without) check and add it, with
    /// its auxiliary inputs `aux` (exactly `takes` of them,
    /// [`Config::aux_inputs`]).
    pub(crate) fn field_sample(
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        reference_heading_deg: Option<f64>,
        aux: &[f64],
        takes: usize,
    ) -> Result<Sample, Error> {
        if aux.len() != takes {
            return Err(Error::InvalidArgument(format!(
                "{} auxiliary inputs given, but this calibrator takes {takes} \
                 (Config::aux_inputs, MagcalConfig.aux_inputs){}",
                aux.len(),
                if takes == 0 {
                    ": call the form without _aux"
                } else {
                    ": add with the _aux forms (add_mag_sample_aux, magcal_add_mag_sample_aux)"
                }
            )));
        }
        if let Some(r) = reference_heading_deg {
            check_finite("reference_heading_deg", r)?;
        }
        let mut inputs = [0.0; 4];
        for (k, &a) in aux.iter().enumerate() {
            check_finite(&format!("aux[{k}]"), a)?;
            inputs[k] = a;
        }
        let field = level(mag, roll_deg, pitch_deg)?;
        let compass = heading_of(field)?;
        Ok(Sample {
            compass_deg: compass,
            reference_deg: reference_heading_deg.map(wrap_360),
            field: Some(FieldReading {
                mag,
                roll_deg,
                pitch_deg,
                levelled: field,
                aux: inputs,
            }),
            reference_accuracy_deg: None,
            rejected: false,
        })
    }

    /// The sample of a magnetometer reading whose reference carries its
    /// stated accuracy, as [`Calibrator::add_mag_sample_with_accuracy`]
    /// checks and adds it: beyond [`MAX_REFERENCE_ACCURACY_DEG`] the
    /// reading is kept without its reference.
    pub(crate) fn field_sample_with_accuracy(
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        reference_heading_deg: f64,
        reference_accuracy_deg: f64,
        takes: usize,
    ) -> Result<Sample, Error> {
        check_finite("reference_heading_deg", reference_heading_deg)?;
        if !(reference_accuracy_deg.is_finite() && reference_accuracy_deg >= 0.0) {
            return Err(Error::InvalidArgument(format!(
                "reference_accuracy_deg must be a finite number of degrees, 0 or more (got {reference_accuracy_deg})"
            )));
        }
        if reference_accuracy_deg > MAX_REFERENCE_ACCURACY_DEG {
            return Self::field_sample(mag, roll_deg, pitch_deg, None, &[], takes);
        }
        let mut sample = Self::field_sample(
            mag,
            roll_deg,
            pitch_deg,
            Some(reference_heading_deg),
            &[],
            takes,
        )?;
        sample.reference_accuracy_deg = Some(reference_accuracy_deg);
        Ok(sample)
    }

    /// The samples of many magnetometer readings, all checked before any is
    /// returned: `mag[i]`, `roll_deg[i]`, `pitch_deg[i]`, `reference_deg[i]`
    /// where given, and row `i` of `aux` (row-major, `takes` a row).
    pub(crate) fn field_samples(
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        reference_deg: Option<&[f64]>,
        aux: &[f64],
        takes: usize,
    ) -> Result<Vec<Sample>, Error> {
        let n = mag.len();
        if roll_deg.len() != n
            || pitch_deg.len() != n
            || reference_deg.is_some_and(|r| r.len() != n)
        {
            return Err(Error::InvalidArgument(format!(
                "{n} readings but {} rolls, {} pitches{}",
                roll_deg.len(),
                pitch_deg.len(),
                reference_deg.map_or(String::new(), |r| format!(" and {} references", r.len()))
            )));
        }
        if aux.len() != n * takes {
            return Err(Error::InvalidArgument(format!(
                "{n} readings of {takes} auxiliary inputs (Config::aux_inputs) need {} values \
                 in aux (row-major, n x n_aux), got {}",
                n * takes,
                aux.len()
            )));
        }
        (0..n)
            .map(|i| {
                Self::field_sample(
                    mag[i],
                    roll_deg[i],
                    pitch_deg[i],
                    reference_deg.map(|r| r[i]),
                    &aux[i * takes..(i + 1) * takes],
                    takes,
                )
                .map_err(|e| Error::InvalidArgument(format!("sample {i}: {}", message(&e))))
            })
            .collect()
    }

    /// The auxiliary inputs this calibrator's samples carry.
    fn takes(&self) -> usize {
        self.config.aux_inputs as usize
    }

    /// Adds a (compass heading, reference heading) pair, both in degrees; any
    /// finite values, wrapped to `[0, 360)`. Add samples in the order they
    /// were taken: training looks for disturbed stretches in that order.
    pub fn add_sample(
        &mut self,
        compass_heading_deg: f64,
        reference_heading_deg: f64,
    ) -> Result<(), Error> {
        Self::heading_samples_allowed(&self.config)?;
        let sample = Self::heading_sample(compass_heading_deg, reference_heading_deg)?;
        self.push(sample);
        Ok(())
    }

    /// Adds many (compass, reference) pairs at once, oldest first. All or
    /// nothing: if any value is not finite, or the lengths differ, no
    /// sample is added. A self-scheduled retraining
    /// ([`Config::retrain_every`]) runs where its count falls within the
    /// batch, as one add at a time would.
    pub fn add_samples(&mut self, compass_deg: &[f64], reference_deg: &[f64]) -> Result<(), Error> {
        Self::heading_samples_allowed(&self.config)?;
        Self::check_pairs(compass_deg, reference_deg)?;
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
        let sample = Self::field_sample(
            mag,
            roll_deg,
            pitch_deg,
            Some(reference_heading_deg),
            &[],
            self.takes(),
        )?;
        self.push(sample);
        Ok(())
    }

    /// [`Calibrator::add_mag_sample`] with the accuracy the reference's
    /// source states for it: one standard deviation in degrees, as u-blox
    /// receivers give `headAcc` and Android `Location.getBearingAccuracyDegrees`.
    /// The fit weighs each sample by `1 / (s^2 + a^2)`, with `s` a
    /// vehicle compass's noise (2 degrees) and `a` the stated accuracy
    /// (samples added without one count as the window's median stated
    /// accuracy), and judges its residual against `sqrt(s^2 + a^2)`: a
    /// course taken at walking speed counts for little, and is not
    /// rejected as a disturbance for being noisy. A reference stated worse
    /// than 15 degrees (a receiver standing still says 180) is no help to
    /// a fit of a few degrees' noise: the reading is kept without it, as
    /// [`Calibrator::add_field_sample`] would. A negative or non-finite
    /// accuracy is refused.
    pub fn add_mag_sample_with_accuracy(
        &mut self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        reference_heading_deg: f64,
        reference_accuracy_deg: f64,
    ) -> Result<(), Error> {
        let sample = Self::field_sample_with_accuracy(
            mag,
            roll_deg,
            pitch_deg,
            reference_heading_deg,
            reference_accuracy_deg,
            self.takes(),
        )?;
        self.push(sample);
        Ok(())
    }

    /// [`Calibrator::add_mag_sample`] with the reading's auxiliary inputs
    /// (battery current, throttle, a relay's state: exactly
    /// [`Config::aux_inputs`] of them, finite), whose field the field model
    /// fits and corrections then take off (docs/currents.md).
    pub fn add_mag_sample_aux(
        &mut self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        reference_heading_deg: f64,
        aux: &[f64],
    ) -> Result<(), Error> {
        let sample = Self::field_sample(
            mag,
            roll_deg,
            pitch_deg,
            Some(reference_heading_deg),
            aux,
            self.takes(),
        )?;
        self.push(sample);
        Ok(())
    }

    /// [`Calibrator::add_field_sample`] with the reading's auxiliary inputs
    /// ([`Calibrator::add_mag_sample_aux`]).
    pub fn add_field_sample_aux(
        &mut self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        aux: &[f64],
    ) -> Result<(), Error> {
        let sample = Self::field_sample(mag, roll_deg, pitch_deg, None, aux, self.takes())?;
        self.push(sample);
        Ok(())
    }

    /// Adds many magnetometer readings with their reference headings at
    /// once, oldest first ([`Calibrator::add_mag_sample`] for each). All or
    /// nothing: if any value is not finite, a pitch is out of range or the
    /// lengths differ, no sample is added, and the error names the first
    /// bad sample's index. A self-scheduled retraining runs where its count
    /// falls within the batch, as one add at a time would.
    pub fn add_mag_samples(
        &mut self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        reference_deg: &[f64],
    ) -> Result<(), Error> {
        self.add_mag_samples_aux(mag, roll_deg, pitch_deg, reference_deg, &[])
    }

    /// [`Calibrator::add_mag_samples`] with the auxiliary inputs, `aux`
    /// row-major: `mag.len()` rows of [`Config::aux_inputs`] values.
    pub fn add_mag_samples_aux(
        &mut self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        reference_deg: &[f64],
        aux: &[f64],
    ) -> Result<(), Error> {
        let samples = Self::field_samples(
            mag,
            roll_deg,
            pitch_deg,
            Some(reference_deg),
            aux,
            self.takes(),
        )?;
        for sample in samples {
            self.push(sample);
        }
        Ok(())
    }

    /// Adds many magnetometer readings without a reference heading at
    /// once ([`Calibrator::add_field_sample`] for each; all or nothing, as
    /// [`Calibrator::add_mag_samples`]).
    pub fn add_field_samples(
        &mut self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
    ) -> Result<(), Error> {
        self.add_field_samples_aux(mag, roll_deg, pitch_deg, &[])
    }

    /// [`Calibrator::add_field_samples`] with the auxiliary inputs, `aux`
    /// row-major as in [`Calibrator::add_mag_samples_aux`].
    pub fn add_field_samples_aux(
        &mut self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        aux: &[f64],
    ) -> Result<(), Error> {
        let samples = Self::field_samples(mag, roll_deg, pitch_deg, None, aux, self.takes())?;
        for sample in samples {
            self.push(sample);
        }
        Ok(())
    }

    /// Adds a raw body-frame magnetometer reading with its tilt and no
    /// reference heading (before GNSS is available, or while it is lost).
    ///
    /// What training does with such readings: a field model
    /// ([`ModelKind::Field`](crate::ModelKind::Field), or the default
    /// [`ModelKind::Auto`](crate::ModelKind::Auto)) whose referenced samples
    /// cannot calibrate on their own (too few, or a gap in their headings)
    /// fits the hard and soft iron to the shape all the readings trace (an
    /// ellipse of the levelled field for a vehicle that stays near level,
    /// an ellipsoid where the attitude varies), and the referenced samples,
    /// if any, fix the one offset between magnetic and true heading; with
    /// none the calibration gives magnetic heading
    /// ([`FieldCalibration::reference_free`](crate::FieldCalibration::reference_free)).
    /// Once the referenced samples calibrate on their own, training fits
    /// against the reference heading alone (far better conditioned) and
    /// leaves these readings out. Heading models never use them.
    pub fn add_field_sample(
        &mut self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Result<(), Error> {
        let sample = Self::field_sample(mag, roll_deg, pitch_deg, None, &[], self.takes())?;
        self.push(sample);
        Ok(())
    }

    /// Samples in the window.
    pub fn sample_count(&self) -> usize {
        self.window.len()
    }

    /// The samples, oldest first, by value (the window stores them by
    /// column).
    pub fn samples(&self) -> impl ExactSizeIterator<Item = Sample> + '_ {
        self.window.iter()
    }

    /// Drops every sample; a trained model stays usable. A self-scheduled
    /// retraining ([`Config::retrain_every`]) counts its samples afresh.
    pub fn clear_samples(&mut self) {
        self.window.clear();
        self.clears += 1;
        self.note(Change::Clear);
        self.added_since_training = 0;
    }

    /// Trainings run so far, called ([`Calibrator::train`]) or scheduled
    /// ([`Config::retrain_every`]), successful or not: a count that moves
    /// tells that a training ran (it counts a training when it finishes).
    pub fn trainings(&self) -> u64 {
        self.trainings
    }

    /// The error of the most recent training, called or scheduled, if it
    /// failed; `None` when it succeeded or none has run. A failed training
    /// keeps the previous model in use ([`Calibrator::report`] is still
    /// its report); this says why the newest samples did not calibrate (a
    /// gap in their headings, a signature change whose newest regime does
    /// not calibrate yet, ...).
    pub fn last_training_error(&self) -> Option<&Error> {
        self.last_training_error.as_ref().map(|e| &e.0)
    }

    /// The kept error, for [`SharedCalibrator`](crate::SharedCalibrator)
    /// to publish.
    pub(crate) fn last_training_failure(&self) -> Option<&TrainingError> {
        self.last_training_error.as_ref()
    }

    /// True once a training has succeeded (or a model was loaded).
    pub fn is_trained(&self) -> bool {
        self.model.is_some()
    }

    /// The report of the model in use.
    pub fn report(&self) -> Option<&TrainReport> {
        self.model.as_ref().map(|f| &f.report)
    }

    /// The model in use.
    pub fn model(&self) -> Option<&TrainedModel> {
        self.model.as_ref().map(|f| &f.model)
    }

    /// The model in use with its report, shared.
    pub(crate) fn fitted(&self) -> Option<&Arc<Fitted>> {
        self.model.as_ref()
    }

    /// The window, for a training to copy.
    pub(crate) fn window(&self) -> &SampleWindow {
        &self.window
    }

    /// Starts keeping the window's changes ([`Calibrator::take_changes`]).
    pub(crate) fn keep_changes(&mut self) {
        self.log = Some(ChangeLog::default());
    }

    /// A copy without the change log.
    pub(crate) fn without_changes(&self) -> Calibrator {
        Calibrator {
            log: None,
            ..self.clone()
        }
    }

    /// Records a change for the log, if one is kept; past as many changes
    /// as the window holds, the log is dropped and the next
    /// [`Calibrator::take_changes`] gives the window whole.
    fn note(&mut self, change: Change) {
        let Some(log) = &mut self.log else { return };
        if log.overflowed {
            return;
        }
        if log.changes.len() >= self.config.max_samples as usize {
            log.changes = Vec::new();
            log.overflowed = true;
            return;
        }
        log.changes.push(change);
    }

    /// The changes since the last call (taken in constant time), or the
    /// window itself, copied, when there were too many.
    pub(crate) fn take_changes(&mut self) -> Changes {
        let Some(log) = self.log.as_mut() else {
            return Changes::Whole(self.window.clone());
        };
        let changes = std::mem::replace(&mut log.changes, std::mem::take(&mut log.spare));
        if std::mem::take(&mut log.overflowed) {
            return Changes::Whole(self.window.clone());
        }
        Changes::Since(changes)
    }

    /// Keeps `buffer`, a list of changes that [`Changes::apply`] emptied,
    /// for the log after the next [`Calibrator::take_changes`] (the larger
    /// of it and the spare already kept).
    pub(crate) fn recycle_changes(&mut self, mut buffer: Vec<Change>) {
        let Some(log) = self.log.as_mut() else { return };
        buffer.clear();
        if buffer.capacity() > log.spare.capacity() {
            log.spare = buffer;
        }
    }

    /// The model in use, or `NotTrained`. A match, not `ok_or`: the
    /// error would be built (and dropped) on every successful `correct`.
    #[inline]
    /// The trained model as one self-contained C99 header, for a
    /// microcontroller ([`TrainedModel::export_c`], its report this
    /// model's): `NotTrained` without one.
    pub fn export_c(&self, prefix: &str) -> Result<String, Error> {
        self.trained()?.export_c(prefix)
    }

    fn trained(&self) -> Result<&Fitted, Error> {
        match &self.model {
            Some(fitted) => Ok(fitted),
            None => Err(Error::NotTrained),
        }
    }

    /// Sample count per 10-degree bin of reference heading (bin 0 is
    /// `[0, 10)`), to show which headings are still missing.
    pub fn coverage(&self) -> [u32; coverage::BIN_COUNT] {
        coverage::histogram(self.window.iter().filter_map(|s| s.reference_deg))
    }

    /// Trains on the samples in the window: checks coverage, finds the
    /// disturbed samples (a consensus of the physical hard/soft-iron model,
    /// then Tukey weights on a stiff pre-fit and on the model's own
    /// residuals, and a scan for disturbed stretches), fits the model,
    /// estimates its out-of-sample error by cross-validation over heading
    /// sectors, and refuses, with a reason, a calibration that cannot be
    /// trusted. On success the new model replaces the old and the samples
    /// training rejected are marked ([`Sample::rejected`]); on failure the
    /// old model (if any) stays in use. Either way the outcome is
    /// recorded ([`Calibrator::last_training_error`],
    /// [`Calibrator::trainings`]) and a self-scheduled retraining
    /// ([`Config::retrain_every`]) counts its samples from here.
    ///
    /// With auxiliary inputs ([`Config::aux_inputs`]), a window of the
    /// stationary procedure (every sample at one attitude and heading, the
    /// inputs varying) fits their offsets per unit and keeps them for the
    /// next training, which fails with `InsufficientData` saying so: the
    /// heading itself needs a turn (docs/currents.md).
    pub fn train(&mut self) -> Result<TrainReport, Error> {
        let start = self.begin_training();
        let prior = self.aux_prior();
        if let Some(fit) = compensation::stationary(&self.window, &self.config, prior.as_ref()) {
            return self.finish_stationary(fit);
        }
        let previous = self.model.as_ref().map(|f| f.model.correction());
        let outcome = pipeline::train_window(&self.window, &self.config, previous, prior.as_ref());
        self.finish_training(start, outcome)
    }

    /// The offsets per unit of the auxiliary inputs a training keeps for
    /// those it does not fit: the stationary procedure's, else the model
    /// in use's.
    pub(crate) fn aux_prior(&self) -> Option<AuxOffsets> {
        self.aux_kept
            .clone()
            .or_else(|| self.model.as_ref().and_then(|f| f.model.aux().cloned()))
    }

    /// The offsets per unit of the auxiliary inputs that the next training
    /// keeps for the inputs it does not fit (the stationary procedure's,
    /// else the model in use's), one `[x, y, z]` per input; empty without
    /// any.
    pub fn aux_offsets(&self) -> Vec<[f64; 3]> {
        self.aux_prior().map_or_else(Vec::new, |a| a.per_unit)
    }

    /// The last step of a training on the stationary procedure's samples:
    /// the offsets kept for the next training, the outcome recorded as a
    /// refusal that says so.
    pub(crate) fn finish_stationary(&mut self, fit: AuxFit) -> Result<TrainReport, Error> {
        self.trainings = self.trainings.saturating_add(1);
        let error = compensation::stationary_outcome(&fit);
        self.aux_kept = Some(fit.offsets);
        let kept = TrainingError(error);
        let returned = kept.clone().0;
        self.last_training_error = Some(kept);
        Err(returned)
    }

    /// The first step of [`Calibrator::train`]: a scheduled retraining
    /// counts its samples from here, and the window's position is noted
    /// for [`Calibrator::finish_training`]. Between the two the window
    /// (copied, for a training beside other calls) may move on.
    pub(crate) fn begin_training(&mut self) -> TrainingStart {
        self.added_since_training = 0;
        TrainingStart {
            pushed: self.pushed,
            clears: self.clears,
            len: self.window.len(),
            dropped: self.window.dropped(),
        }
    }

    /// The last step of [`Calibrator::train`]: records the outcome of a
    /// training on the window as it was at `start`. On success the new
    /// model replaces the old, the samples of that window still held are
    /// marked as training judged them (none after a clearing), and the
    /// samples dropped before `start` are no longer counted.
    pub(crate) fn finish_training(
        &mut self,
        start: TrainingStart,
        outcome: Result<Trained, Error>,
    ) -> Result<TrainReport, Error> {
        self.trainings = self.trainings.saturating_add(1);
        let trained = match outcome {
            Ok(trained) => trained,
            Err(e) => {
                let kept = TrainingError(e);
                let returned = kept.clone().0;
                self.last_training_error = Some(kept);
                return Err(returned);
            }
        };
        self.last_training_error = None;
        self.aux_kept = None;
        if self.clears == start.clears {
            // The window at `start` plus the samples pushed since; those
            // of its samples dropped meanwhile come first.
            let since = self.pushed - start.pushed;
            let gone = (start.len as u64 + since).saturating_sub(self.window.len() as u64);
            let gone = usize::try_from(gone).unwrap_or(usize::MAX);
            self.window
                .set_rejected(trained.rejected.get(gone..).unwrap_or(&[]));
        }
        if trained.report.signature_change.is_some() {
            // What the window kept by heading is the older regime's.
            self.window.drop_kept();
        }
        self.window.forget_dropped(start.dropped);
        self.model = Some(Arc::new(Fitted {
            model: trained.model,
            report: trained.report.clone(),
        }));
        Ok(trained.report)
    }

    /// True heading in `[0, 360)` for a compass heading in degrees. A
    /// field model ([`ModelKind::Field`](crate::ModelKind::Field)) corrects
    /// a compass heading only where it determines the true heading (a hard
    /// iron weaker than the Earth's field; for a sensor that tilts, through
    /// a heading network trained beside it, and
    /// [`Calibrator::correct_mag`] is the more accurate); elsewhere it
    /// needs the reading: [`Calibrator::correct_mag`].
    #[inline]
    pub fn correct(&self, compass_heading_deg: f64) -> Result<f64, Error> {
        self.trained()?.correct(compass_heading_deg)
    }

    /// True heading in `[0, 360)` for a raw body-frame magnetometer reading
    /// (x forward, y right, z down; the unit of the training samples) with
    /// its roll and pitch in degrees, for a model of any kind: a heading
    /// model corrects the reading's compass heading (eq. 1 and 2), a field
    /// model calibrates the field itself.
    #[inline]
    pub fn correct_mag(&self, mag: [f64; 3], roll_deg: f64, pitch_deg: f64) -> Result<f64, Error> {
        self.trained()?.correct_mag(mag, roll_deg, pitch_deg)
    }

    /// [`Calibrator::correct_mag`] of a reading with its auxiliary inputs
    /// ([`Config::aux_inputs`]; `aux.len()` must equal it, else
    /// `InvalidArgument`): their fitted field is taken off the reading
    /// before the calibration applies. A model trained without auxiliary
    /// inputs takes `&[]` and corrects as `correct_mag`, to the bit.
    #[inline]
    pub fn correct_mag_aux(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        aux: &[f64],
    ) -> Result<f64, Error> {
        self.trained()?
            .correct_mag_aux(mag, roll_deg, pitch_deg, aux)
    }

    /// [`Calibrator::correct_mag_with_accuracy`] of a reading with its
    /// auxiliary inputs ([`Calibrator::correct_mag_aux`]).
    pub fn correct_mag_with_accuracy_aux(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        aux: &[f64],
    ) -> Result<(f64, f64), Error> {
        self.trained()?
            .correct_mag_with_accuracy_aux(mag, roll_deg, pitch_deg, aux)
    }

    /// [`Calibrator::correct_mag_batch`] with the auxiliary inputs, `aux`
    /// row-major: `mag.len()` rows of [`Config::aux_inputs`] values.
    pub fn correct_mag_batch_aux(
        &self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        aux: &[f64],
        true_deg: &mut [f64],
    ) -> Result<(), Error> {
        self.trained()?
            .correct_mag_batch_aux(mag, roll_deg, pitch_deg, aux, true_deg)
    }

    /// [`Calibrator::correct_mag`] with the heading's estimated accuracy,
    /// degrees: `(true heading, accuracy)`. The accuracy is an estimate of
    /// the heading's error as a standard deviation (about two in three
    /// errors lie within it, nineteen in twenty within twice it): the
    /// calibration's out-of-sample error (`cv_rms_deg`) and, for a field
    /// model, how far this reading's field lies from the fitted Earth
    /// field (its strength, and in 3-D its dip) beyond what the clean
    /// training readings showed, so that a disturbed reading or a changed
    /// hard iron shows as a large accuracy.
    pub fn correct_mag_with_accuracy(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Result<(f64, f64), Error> {
        self.trained()?
            .correct_mag_with_accuracy(mag, roll_deg, pitch_deg)
    }

    /// [`Calibrator::correct`] with the heading's estimated accuracy,
    /// degrees (see [`Calibrator::correct_mag_with_accuracy`]): a compass
    /// heading carries no field to check, so the accuracy is the
    /// calibration's out-of-sample error.
    pub fn correct_with_accuracy(&self, compass_heading_deg: f64) -> Result<(f64, f64), Error> {
        self.trained()?.correct_with_accuracy(compass_heading_deg)
    }

    /// Corrects `compass_deg` into `true_deg` (same length). Nothing is
    /// written unless every input is finite.
    pub fn correct_batch(&self, compass_deg: &[f64], true_deg: &mut [f64]) -> Result<(), Error> {
        self.trained()?.correct_batch(compass_deg, true_deg)
    }

    /// [`Calibrator::correct_mag`] for many readings: `mag[i]`, `roll_deg[i]`
    /// and `pitch_deg[i]` into `true_deg[i]` (all the same length). Nothing
    /// is written unless every reading can be corrected.
    pub fn correct_mag_batch(
        &self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        true_deg: &mut [f64],
    ) -> Result<(), Error> {
        self.trained()?
            .correct_mag_batch(mag, roll_deg, pitch_deg, true_deg)
    }

    /// The trained model as JSON bytes: a versioned file holding the model,
    /// the configuration and the report, validated whole when loaded.
    pub fn to_bytes(&self) -> Result<Vec<u8>, Error> {
        model_bytes(self.trained()?, &self.config)
    }

    /// A trained calibrator (with no samples) from JSON bytes.
    ///
    /// The model is checked whole: the file's structure, every number, the
    /// configuration, the report's ranges, and the correction the model
    /// computes round the circle (finite, within a turn, with a sane slope),
    /// so that a loaded model never corrects to a non-finite heading. Over
    /// 1 MiB is refused unparsed. Every refusal is [`Error::Format`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, Error> {
        let file = ModelFile::from_json(bytes)?;
        let model = TrainedModel::new(file.model);
        model
            .check()
            .map_err(|e| Error::Format(format!("model: {e}")))?;
        let mut cal = Calibrator::new(file.config)?;
        cal.model = Some(Arc::new(Fitted {
            model,
            report: file.report,
        }));
        Ok(cal)
    }

    /// Saves the trained model to `path`, atomically and durably: a
    /// temporary file beside the target, created exclusively under an
    /// unpredictable name (`.NAME.PID.RANDOM.magcal-tmp`), is written,
    /// synced and renamed over the target, and the directory synced; an
    /// existing file is replaced only by a complete new one and keeps its
    /// permission bits. If `path` is a symlink, the file it points to is
    /// replaced (the link stays a link). A read-only file at `path` is
    /// replaced too (a rename needs write permission on the directory, not
    /// on the file), and the new file is read-only like it: make the
    /// directory read-only to keep a model from being overwritten.
    /// Temporaries of that pattern that a killed save left in the
    /// directory (older than ten minutes, or of a process no longer
    /// running) are removed.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), Error> {
        let bytes = self.to_bytes()?;
        write_atomically(path.as_ref(), &bytes)
    }

    /// Loads a model saved by [`Calibrator::save`]. Only a regular file is
    /// read (a FIFO or device is refused with [`Error::Io`], without
    /// blocking), and one over 1 MiB is refused with [`Error::Format`]
    /// after reading at most that much.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, Error> {
        let bytes = read_bounded(path.as_ref())?;
        Self::from_bytes(&bytes)
    }
}

/// The model file of `fitted` trained with `config`
/// ([`Calibrator::to_bytes`]).
pub(crate) fn model_bytes(fitted: &Fitted, config: &Config) -> Result<Vec<u8>, Error> {
    Ok(ModelFile {
        format: FORMAT_TAG.into(),
        version: FORMAT_VERSION,
        written_by: format!("magcal {}", crate::VERSION),
        model: fitted.model.correction().clone(),
        config: config.clone(),
        report: fitted.report.clone(),
    }
    .to_json())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A compass 8 degrees off with a swing of 5, and a stretch of 30
    /// samples disturbed by 30 degrees.
    fn sample(i: usize) -> (f64, f64) {
        let truth = (i as f64 * 0.5) % 360.0;
        let disturbance = if (100..130).contains(&i) { 30.0 } else { 0.0 };
        (
            truth - 8.0 + 5.0 * truth.to_radians().sin() + disturbance,
            truth,
        )
    }

    fn fed(range: std::ops::Range<usize>, cal: &mut Calibrator) {
        for i in range {
            let (c, r) = sample(i);
            cal.add_sample(c, r).unwrap();
        }
    }

    /// A training that began before 100 more samples came (and pushed the
    /// 60 oldest out of the full window) marks its verdicts on the samples
    /// it judged where they are now, the new ones unmarked, and leaves
    /// the 60 drops for the next training to report.
    #[test]
    fn a_training_marks_the_window_that_moved_on_during_it() {
        let config = Config {
            max_samples: 800,
            ..Config::default()
        };
        let mut cal = Calibrator::new(config.clone()).unwrap();
        fed(0..760, &mut cal);
        let start = cal.begin_training();
        let window = cal.window().clone();
        fed(760..860, &mut cal);
        let trained = pipeline::train(&window, &config, None).unwrap();
        let judged = trained.rejected.clone();
        assert!(judged[100..130].iter().filter(|&&r| r).count() >= 25);
        let report = cal.finish_training(start, Ok(trained)).unwrap();
        assert_eq!(report.samples_used, 760);
        let marks: Vec<bool> = cal.samples().map(|s| s.rejected).collect();
        let mut want = judged[60..].to_vec();
        want.extend([false; 100]);
        assert_eq!(marks, want);
        assert_eq!(cal.window.dropped(), 60);
        assert_eq!(cal.trainings(), 1);
        // The next training reports those drops.
        assert_eq!(cal.train().unwrap().samples_dropped, 60);
    }

    /// A window cleared during a training keeps no verdict of it; the
    /// model is still published.
    #[test]
    fn a_training_over_a_cleared_window_marks_nothing() {
        let mut cal = Calibrator::new(Config::default()).unwrap();
        fed(0..760, &mut cal);
        let start = cal.begin_training();
        let window = cal.window().clone();
        cal.clear_samples();
        fed(0..200, &mut cal);
        let trained = pipeline::train(&window, cal.config(), None).unwrap();
        cal.finish_training(start, Ok(trained)).unwrap();
        assert!(cal.is_trained());
        assert_eq!(cal.sample_count(), 200);
        assert!(cal.samples().all(|s| !s.rejected));
    }
}
