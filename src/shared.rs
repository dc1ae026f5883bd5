//! A calibrator that trains beside the threads that correct with it.
//!
//! Three parts, each behind its own guard:
//! - the **published model** (an [`ArcSwap`]): the model, its report and
//!   the latest training's outcome, one immutable snapshot that a training
//!   replaces whole. A correction loads it without a lock and without
//!   writing any shared counter, so it never waits for a training, nor
//!   for a trainer that the scheduler paused in the middle of publishing.
//! - the **window** (a [`Calibrator`] in a mutex): adds, clearing and the
//!   window's queries hold it for their own work; a training holds it
//!   only to take the window's changes since the previous training when
//!   it begins (a list swapped out in constant time) and to record its
//!   outcome when it ends (and publish it), never while it fits.
//! - the **training** mutex, with the trainings' own copy of the window:
//!   one training at a time per calibrator (a second waits for the first
//!   to end, then trains on the window as it is then), which brings the
//!   copy up to date from the changes, outside the window's lock. The copy
//!   costs as much memory as the window; where the changes since the last
//!   training outnumber the window's samples, the window is copied whole
//!   under the lock instead.
//!
//! With [`Config::retrain_in_background`] a thread the calibrator owns
//! runs the scheduled trainings; dropping the calibrator stops it (after
//! the training in progress, if any) and joins it.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

use arc_swap::ArcSwap;

use crate::calibrator::{model_bytes, Calibrator, TrainingError};
use crate::config::Config;
use crate::coverage;
use crate::error::Error;
use crate::fitted::Fitted;
use crate::model_file::write_atomically;
use crate::pipeline;
use crate::report::TrainReport;
use crate::samples::{Sample, SampleWindow};

/// A [`Calibrator`] whose every method takes `&self` and may run on any
/// thread at the same time as any other: corrections, accuracies, the
/// report and saves go on while another thread trains, and samples added
/// during a training go to the window for the next one.
///
/// ```
/// use std::sync::Arc;
/// use magcal::{Config, SharedCalibrator};
/// let cal = Arc::new(SharedCalibrator::new(Config::default()).unwrap());
/// for i in 0..720 {
///     let truth = i as f64 * 0.5;
///     cal.add_sample(truth - 8.0 + 5.0 * truth.to_radians().sin(), truth).unwrap();
/// }
/// let trainer = {
///     let cal = Arc::clone(&cal);
///     std::thread::spawn(move || cal.train())
/// };
/// // Meanwhile: NotTrained until the model is published, then its answer.
/// let _ = cal.correct(92.0);
/// trainer.join().unwrap().unwrap();
/// let compass = 100.0 - 8.0 + 5.0 * 100f64.to_radians().sin();
/// assert!((cal.correct(compass).unwrap() - 100.0).abs() < 0.1);
/// ```
///
/// A correction sees the model in use before a training or the one after
/// it, never a mix, and [`SharedCalibrator::report`],
/// [`SharedCalibrator::last_training_error`] and
/// [`SharedCalibrator::trainings`] change with it. Two trainings on one
/// calibrator are serialised: the second waits for the first to end.
#[derive(Debug)]
pub struct SharedCalibrator {
    inner: Arc<Inner>,
    /// The background refit thread ([`Config::retrain_in_background`]).
    worker: Option<JoinHandle<()>>,
}

#[derive(Debug)]
struct Inner {
    /// Never changes: the configuration (also in `window`'s calibrator).
    config: Config,
    window: Mutex<Calibrator>,
    published: ArcSwap<Published>,
    /// The window as the latest training began, the trainings' own.
    training: Mutex<SampleWindow>,
    /// A scheduled training is due (background refits).
    due: AtomicBool,
    wake: Mutex<Wake>,
    wakeup: Condvar,
}

/// What a correction reads: one training's outcome, whole.
#[derive(Debug)]
struct Published {
    fitted: Option<Arc<Fitted>>,
    trainings: u64,
    last_error: Option<TrainingError>,
}

/// The background thread's state, under [`Inner::wake`].
#[derive(Debug, Default)]
struct Wake {
    stop: bool,
}

/// How often an idle background thread looks for a due refit. An add
/// that makes a refit due only sets [`Inner::due`]: waking a sleeping
/// thread is a system call, which would cost the add microseconds (tens,
/// on a busy machine); a refit that starts up to this much later changes
/// nothing. Stopping notifies the thread, at once.
const REFIT_POLL: std::time::Duration = std::time::Duration::from_millis(5);

/// A lock that a panic elsewhere left poisoned still guards consistent
/// data: every change under these locks is completed or not begun.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Published {
    fn of(cal: &Calibrator) -> Self {
        Published {
            fitted: cal.fitted().cloned(),
            trainings: cal.trainings(),
            last_error: cal.last_training_failure().cloned(),
        }
    }
}

impl From<Calibrator> for SharedCalibrator {
    /// Shares `cal` (its samples and model); starts the background refit
    /// thread if its configuration asks for it.
    fn from(mut cal: Calibrator) -> Self {
        let config = cal.config().clone();
        cal.keep_changes();
        let inner = Arc::new(Inner {
            published: ArcSwap::from_pointee(Published::of(&cal)),
            training: Mutex::new(cal.window().clone()),
            window: Mutex::new(cal),
            due: AtomicBool::new(false),
            wake: Mutex::new(Wake::default()),
            wakeup: Condvar::new(),
            config,
        });
        let worker = if inner.config.retrain_in_background {
            let inner = Arc::clone(&inner);
            std::thread::Builder::new()
                .name("magcal-refit".into())
                .spawn(move || inner.refit_loop())
                .ok()
        } else {
            None
        };
        SharedCalibrator { inner, worker }
    }
}

impl Drop for SharedCalibrator {
    /// Stops the background refit thread and waits for it: a training in
    /// progress ends first.
    fn drop(&mut self) {
        if let Some(worker) = self.worker.take() {
            lock(&self.inner.wake).stop = true;
            self.inner.wakeup.notify_one();
            // A panic on the thread was caught there; nothing is left to report.
            let _ = worker.join();
        }
    }
}

impl Inner {
    /// The background thread: waits for a due training, runs it, again,
    /// until told to stop.
    fn refit_loop(&self) {
        loop {
            {
                let mut wake = lock(&self.wake);
                loop {
                    if wake.stop {
                        return;
                    }
                    if self.due.swap(false, Ordering::AcqRel) {
                        break;
                    }
                    wake = self
                        .wakeup
                        .wait_timeout(wake, REFIT_POLL)
                        .unwrap_or_else(PoisonError::into_inner)
                        .0;
                }
            }
            // A panic (a bug) is recorded by no one; the thread lives on
            // for the next refit.
            let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.train()));
        }
    }

    /// Makes a scheduled training due: runs it here, or leaves it for the
    /// background thread (which looks every [`REFIT_POLL`], and after
    /// each refit).
    fn schedule(&self) {
        if !self.config.retrain_in_background {
            // The outcome is recorded and published by train itself.
            let _ = self.train();
            return;
        }
        self.due.store(true, Ordering::Release);
    }

    /// [`SharedCalibrator::train`].
    fn train(&self) -> Result<TrainReport, Error> {
        // One training at a time, on its own copy of the window.
        let mut window = lock(&self.training);
        let (start, changes, previous, prior) = {
            let mut cal = lock(&self.window);
            let start = cal.begin_training();
            (
                start,
                cal.take_changes(),
                cal.fitted().cloned(),
                cal.aux_prior(),
            )
        };
        let emptied = changes.apply(&mut window);
        // The stationary procedure's samples fit the inputs' offsets alone.
        let outcome = match crate::compensation::stationary(&window, &self.config, prior.as_ref()) {
            Some(fit) => Err(fit),
            None => Ok(pipeline::train_window(
                &window,
                &self.config,
                previous.as_ref().map(|f| f.model.correction()),
                prior.as_ref(),
            )),
        };
        let mut cal = lock(&self.window);
        if let Some(buffer) = emptied {
            cal.recycle_changes(buffer);
        }
        let result = match outcome {
            Err(fit) => cal.finish_stationary(fit),
            Ok(outcome) => cal.finish_training(start, outcome),
        };
        let old = self.published.swap(Arc::new(Published::of(&cal)));
        drop(cal);
        if let Ok(report) = &result {
            // As the window forgot them (the copy's rejection marks are
            // not kept: training reads none), and its samples kept by
            // heading where the signature changed.
            window.forget_dropped(start.dropped());
            if report.signature_change.is_some() {
                window.drop_kept();
            }
        }
        drop(window);
        // The previous model is freed here (unless a correction still
        // holds it), not on a correcting thread.
        drop(old);
        drop(previous);
        result
    }

    /// Adds a sample and runs or schedules the training it completes.
    fn add(&self, sample: Sample) {
        let due = lock(&self.window).enqueue(sample);
        if due {
            self.schedule();
        }
    }
}

impl SharedCalibrator {
    /// A calibrator with no samples and no model; with
    /// [`Config::retrain_in_background`], its refit thread started.
    pub fn new(config: Config) -> Result<Self, Error> {
        Ok(Calibrator::new(config)?.into())
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.inner.config
    }

    /// The published snapshot: lock-free, no shared counter written.
    #[inline]
    fn published(&self) -> arc_swap::Guard<Arc<Published>> {
        self.inner.published.load()
    }

    /// See [`Calibrator::add_sample`]. With [`Config::retrain_every`] the
    /// add that completes the count trains within the add, or with
    /// [`Config::retrain_in_background`] wakes the refit thread and
    /// returns.
    pub fn add_sample(
        &self,
        compass_heading_deg: f64,
        reference_heading_deg: f64,
    ) -> Result<(), Error> {
        Calibrator::heading_samples_allowed(&self.inner.config)?;
        let sample = Calibrator::heading_sample(compass_heading_deg, reference_heading_deg)?;
        self.inner.add(sample);
        Ok(())
    }

    /// See [`Calibrator::add_samples`]: all or nothing, a scheduled
    /// training where its count falls within the batch.
    pub fn add_samples(&self, compass_deg: &[f64], reference_deg: &[f64]) -> Result<(), Error> {
        Calibrator::heading_samples_allowed(&self.inner.config)?;
        Calibrator::check_pairs(compass_deg, reference_deg)?;
        let mut done = 0;
        while done < compass_deg.len() {
            // Under one lock up to the sample that completes a count.
            let mut due = false;
            {
                let mut cal = lock(&self.inner.window);
                while done < compass_deg.len() && !due {
                    let sample =
                        Calibrator::heading_sample(compass_deg[done], reference_deg[done])?;
                    due = cal.enqueue(sample);
                    done += 1;
                }
            }
            if due {
                self.inner.schedule();
            }
        }
        Ok(())
    }

    /// See [`Calibrator::add_mag_sample`].
    pub fn add_mag_sample(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        reference_heading_deg: f64,
    ) -> Result<(), Error> {
        self.add_mag_sample_aux(mag, roll_deg, pitch_deg, reference_heading_deg, &[])
    }

    /// The auxiliary inputs this calibrator's samples carry.
    fn takes(&self) -> usize {
        self.inner.config.aux_inputs as usize
    }

    /// See [`Calibrator::add_mag_sample_aux`].
    pub fn add_mag_sample_aux(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        reference_heading_deg: f64,
        aux: &[f64],
    ) -> Result<(), Error> {
        let sample = Calibrator::field_sample(
            mag,
            roll_deg,
            pitch_deg,
            Some(reference_heading_deg),
            aux,
            self.takes(),
        )?;
        self.inner.add(sample);
        Ok(())
    }

    /// See [`Calibrator::add_mag_sample_with_accuracy`].
    pub fn add_mag_sample_with_accuracy(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        reference_heading_deg: f64,
        reference_accuracy_deg: f64,
    ) -> Result<(), Error> {
        let sample = Calibrator::field_sample_with_accuracy(
            mag,
            roll_deg,
            pitch_deg,
            reference_heading_deg,
            reference_accuracy_deg,
            self.takes(),
        )?;
        self.inner.add(sample);
        Ok(())
    }

    /// See [`Calibrator::add_field_sample_aux`].
    pub fn add_field_sample_aux(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        aux: &[f64],
    ) -> Result<(), Error> {
        let sample = Calibrator::field_sample(mag, roll_deg, pitch_deg, None, aux, self.takes())?;
        self.inner.add(sample);
        Ok(())
    }

    /// See [`Calibrator::add_mag_samples`]: all or nothing, a scheduled
    /// training where its count falls within the batch.
    pub fn add_mag_samples(
        &self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        reference_deg: &[f64],
    ) -> Result<(), Error> {
        self.add_mag_samples_aux(mag, roll_deg, pitch_deg, reference_deg, &[])
    }

    /// See [`Calibrator::add_mag_samples_aux`].
    pub fn add_mag_samples_aux(
        &self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        reference_deg: &[f64],
        aux: &[f64],
    ) -> Result<(), Error> {
        let samples = Calibrator::field_samples(
            mag,
            roll_deg,
            pitch_deg,
            Some(reference_deg),
            aux,
            self.takes(),
        )?;
        self.add_all(samples);
        Ok(())
    }

    /// See [`Calibrator::add_field_samples`].
    pub fn add_field_samples(
        &self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
    ) -> Result<(), Error> {
        self.add_field_samples_aux(mag, roll_deg, pitch_deg, &[])
    }

    /// See [`Calibrator::add_field_samples_aux`].
    pub fn add_field_samples_aux(
        &self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        aux: &[f64],
    ) -> Result<(), Error> {
        let samples = Calibrator::field_samples(mag, roll_deg, pitch_deg, None, aux, self.takes())?;
        self.add_all(samples);
        Ok(())
    }

    /// Adds checked samples in order, under one lock up to each sample
    /// that completes a count of [`Config::retrain_every`].
    fn add_all(&self, samples: Vec<Sample>) {
        let mut samples = samples.into_iter().peekable();
        while samples.peek().is_some() {
            let mut due = false;
            {
                let mut cal = lock(&self.inner.window);
                while !due {
                    let Some(sample) = samples.next() else { break };
                    due = cal.enqueue(sample);
                }
            }
            if due {
                self.inner.schedule();
            }
        }
    }

    /// See [`Calibrator::add_field_sample`].
    pub fn add_field_sample(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Result<(), Error> {
        self.add_field_sample_aux(mag, roll_deg, pitch_deg, &[])
    }

    /// Samples in the window.
    pub fn sample_count(&self) -> usize {
        lock(&self.inner.window).sample_count()
    }

    /// See [`Calibrator::clear_samples`]. A training in progress still
    /// publishes its model; it marks no sample.
    pub fn clear_samples(&self) {
        lock(&self.inner.window).clear_samples();
    }

    /// See [`Calibrator::coverage`].
    pub fn coverage(&self) -> [u32; coverage::BIN_COUNT] {
        lock(&self.inner.window).coverage()
    }

    /// For each sample in the window, oldest first: whether the last
    /// successful training rejected it ([`Sample::rejected`]; samples added
    /// since it began are not rejected).
    pub fn rejected(&self) -> Vec<bool> {
        lock(&self.inner.window)
            .samples()
            .map(|s| s.rejected)
            .collect()
    }

    /// The samples, oldest first, copied.
    pub fn samples(&self) -> Vec<Sample> {
        lock(&self.inner.window).samples().collect()
    }

    /// See [`Calibrator::train`], beside the other calls: the window is
    /// copied when the training begins (samples added during it go to the
    /// next), the fit holds no lock that a correction, an add or a query
    /// waits for, and the new model, its report and the outcome are
    /// published at once when it ends. A training while another runs on
    /// this calibrator waits for it to end, then trains.
    pub fn train(&self) -> Result<TrainReport, Error> {
        self.inner.train()
    }

    /// Trainings finished so far, called or scheduled, successful or not.
    pub fn trainings(&self) -> u64 {
        self.published().trainings
    }

    /// The error of the most recent training, if it failed (a copy: see
    /// [`Calibrator::last_training_error`]).
    pub fn last_training_error(&self) -> Option<Error> {
        self.published().last_error.clone().map(|e| e.0)
    }

    /// The trainings finished and the latest one's error, read together.
    pub fn last_training(&self) -> (u64, Option<Error>) {
        let p = self.published();
        (p.trainings, p.last_error.clone().map(|e| e.0))
    }

    /// True once a training has succeeded (or a model was loaded).
    pub fn is_trained(&self) -> bool {
        self.published().fitted.is_some()
    }

    /// The model in use as one self-contained C99 header, for a
    /// microcontroller ([`TrainedModel::export_c`](crate::TrainedModel::export_c), its report the model's
    /// own): `NotTrained` without one.
    pub fn export_c(&self, prefix: &str) -> Result<String, Error> {
        self.with_model(|f| f.export_c(prefix))
    }

    /// The report of the model in use (a copy).
    pub fn report(&self) -> Option<TrainReport> {
        self.published().fitted.as_ref().map(|f| f.report.clone())
    }

    /// The model in use, or `NotTrained`, loaded once for one call.
    #[inline]
    fn with_model<T>(&self, f: impl FnOnce(&Fitted) -> Result<T, Error>) -> Result<T, Error> {
        match &self.published().fitted {
            Some(fitted) => f(fitted),
            None => Err(Error::NotTrained),
        }
    }

    /// See [`Calibrator::correct`]: the model in use when the call began.
    #[inline]
    pub fn correct(&self, compass_heading_deg: f64) -> Result<f64, Error> {
        self.with_model(|m| m.correct(compass_heading_deg))
    }

    /// See [`Calibrator::correct_mag`].
    #[inline]
    pub fn correct_mag(&self, mag: [f64; 3], roll_deg: f64, pitch_deg: f64) -> Result<f64, Error> {
        self.with_model(|m| m.correct_mag(mag, roll_deg, pitch_deg))
    }

    /// See [`Calibrator::correct_mag_aux`].
    #[inline]
    pub fn correct_mag_aux(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        aux: &[f64],
    ) -> Result<f64, Error> {
        self.with_model(|m| m.correct_mag_aux(mag, roll_deg, pitch_deg, aux))
    }

    /// See [`Calibrator::correct_mag_with_accuracy_aux`].
    pub fn correct_mag_with_accuracy_aux(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        aux: &[f64],
    ) -> Result<(f64, f64), Error> {
        self.with_model(|m| m.correct_mag_with_accuracy_aux(mag, roll_deg, pitch_deg, aux))
    }

    /// See [`Calibrator::correct_mag_batch_aux`]: every reading by one
    /// model.
    pub fn correct_mag_batch_aux(
        &self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        aux: &[f64],
        true_deg: &mut [f64],
    ) -> Result<(), Error> {
        self.with_model(|m| m.correct_mag_batch_aux(mag, roll_deg, pitch_deg, aux, true_deg))
    }

    /// See [`Calibrator::aux_offsets`].
    pub fn aux_offsets(&self) -> Vec<[f64; 3]> {
        lock(&self.inner.window).aux_offsets()
    }

    /// See [`Calibrator::correct_mag_with_accuracy`]: the heading and the
    /// accuracy of one model.
    pub fn correct_mag_with_accuracy(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Result<(f64, f64), Error> {
        self.with_model(|m| m.correct_mag_with_accuracy(mag, roll_deg, pitch_deg))
    }

    /// See [`Calibrator::correct_with_accuracy`].
    pub fn correct_with_accuracy(&self, compass_heading_deg: f64) -> Result<(f64, f64), Error> {
        self.with_model(|m| m.correct_with_accuracy(compass_heading_deg))
    }

    /// See [`Calibrator::correct_batch`]: every heading by one model.
    pub fn correct_batch(&self, compass_deg: &[f64], true_deg: &mut [f64]) -> Result<(), Error> {
        self.with_model(|m| m.correct_batch(compass_deg, true_deg))
    }

    /// See [`Calibrator::correct_mag_batch`]: every reading by one model.
    pub fn correct_mag_batch(
        &self,
        mag: &[[f64; 3]],
        roll_deg: &[f64],
        pitch_deg: &[f64],
        true_deg: &mut [f64],
    ) -> Result<(), Error> {
        self.with_model(|m| m.correct_mag_batch(mag, roll_deg, pitch_deg, true_deg))
    }

    /// See [`Calibrator::to_bytes`]: the model in use when the call began.
    pub fn to_bytes(&self) -> Result<Vec<u8>, Error> {
        self.with_model(|m| model_bytes(m, &self.inner.config))
    }

    /// See [`Calibrator::from_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, Error> {
        Ok(Calibrator::from_bytes(bytes)?.into())
    }

    /// See [`Calibrator::save`].
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), Error> {
        let bytes = self.to_bytes()?;
        write_atomically(path.as_ref(), &bytes)
    }

    /// See [`Calibrator::load`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, Error> {
        Ok(Calibrator::load(path)?.into())
    }

    /// A plain [`Calibrator`] with this one's samples and model, as they
    /// are now (a training in progress is not waited for).
    pub fn to_calibrator(&self) -> Calibrator {
        lock(&self.inner.window).without_changes()
    }
}
