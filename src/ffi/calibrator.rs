//! The `MagcalCalibrator` handle and its functions.

use std::cell::RefCell;
use std::ffi::{c_char, CStr, CString};
use std::path::Path;

use super::guard::{as_mut, as_ref, as_slice, as_slice_mut, guard, Failure};
use super::status::{status_of, MagcalStatus, MAGCAL_STATUS_OK};
use super::types::{read_config, MagcalConfig, MagcalReport, ReportOut};
use crate::config::Config;
use crate::coverage::BIN_COUNT;
use crate::error::Error;
use crate::shared::SharedCalibrator;

/// An opaque calibrator: samples, configuration and the trained model.
/// Create it with `magcal_new` or `magcal_load`, release it with
/// `magcal_free`. Every call but `magcal_free` may run on any thread at the
/// same time as any other call on the handle (a training beside
/// corrections, adds beside a training).
pub struct MagcalCalibrator {
    pub(super) inner: SharedCalibrator,
}

thread_local! {
    /// The message `magcal_last_training` last gave on this thread: the
    /// thread's own copy, so that a training that another thread publishes
    /// meanwhile frees nothing the caller still reads.
    static TRAINING_MESSAGE: RefCell<Option<CString>> = const { RefCell::new(None) };
}

/// Number of bins `magcal_coverage` fills: one per 10 degrees.
pub const MAGCAL_COVERAGE_BINS: usize = 36;
const _: () = assert!(MAGCAL_COVERAGE_BINS == BIN_COUNT);

fn boxed(cal: SharedCalibrator) -> *mut MagcalCalibrator {
    Box::into_raw(Box::new(MagcalCalibrator { inner: cal }))
}

/// A path from a C string: any bytes on POSIX, where paths are bytes;
/// UTF-8 elsewhere.
///
/// # Safety
/// `path` must be NULL or a NUL-terminated string.
unsafe fn c_path<'a>(path: *const c_char) -> Result<&'a Path, Failure> {
    if path.is_null() {
        return Err(Failure::Null("path"));
    }
    // SAFETY: not NULL, and the caller guarantees a NUL-terminated string
    // that outlives the call.
    let bytes = unsafe { CStr::from_ptr(path) }.to_bytes();
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        Ok(Path::new(std::ffi::OsStr::from_bytes(bytes)))
    }
    #[cfg(not(unix))]
    {
        std::str::from_utf8(bytes)
            .map(Path::new)
            .map_err(|_| Error::InvalidArgument("path is not valid UTF-8".into()).into())
    }
}

/// The default configuration: 12 hidden neurons, the default seed, a window
/// of 10000 samples, robust loss; `struct_size` set and `reserved` zero.
#[no_mangle]
pub extern "C" fn magcal_config_default() -> MagcalConfig {
    MagcalConfig::from(&Config::default())
}

/// Creates a calibrator with no samples and no model.
///
/// `config` may be NULL for the defaults. On success `*out` receives a
/// handle to release with `magcal_free`; on failure `*out` is untouched.
///
/// Errors: `NULL_POINTER` (out), `INVALID_ARGUMENT` (a config field out of
/// range, a `struct_size` that is not a `MagcalConfig`'s, or a field this
/// library version does not know).
///
/// # Safety
/// `config` must be NULL or point to a `MagcalConfig` of `struct_size`
/// readable bytes; `out` must be NULL or point to writable storage for a
/// pointer.
#[no_mangle]
pub unsafe extern "C" fn magcal_new(
    config: *const MagcalConfig,
    out: *mut *mut MagcalCalibrator,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees `out` is NULL or writable.
        let out = unsafe { as_mut(out, "out") }?;
        let config = if config.is_null() {
            Config::default()
        } else {
            // SAFETY: not NULL; the caller guarantees `struct_size` bytes.
            unsafe { read_config(config) }?
        };
        *out = boxed(SharedCalibrator::new(config)?);
        Ok(())
    })
}

/// Releases a calibrator. NULL is a no-op. With background refits
/// (`MagcalConfig.retrain_in_background`) it stops the library's refit
/// thread and waits for it: a refit in progress ends first.
///
/// # Safety
/// `cal` must be NULL or a handle from `magcal_new`/`magcal_load`/
/// `magcal_load_from_buffer` not freed before, and unused by other threads
/// (no call on it in progress, none after).
#[no_mangle]
pub unsafe extern "C" fn magcal_free(cal: *mut MagcalCalibrator) {
    if !cal.is_null() {
        // SAFETY: the caller guarantees a handle from `boxed` (Box::into_raw)
        // not freed before. Dropping joins the refit thread, which catches
        // its own panics; the rest is plain Rust data.
        drop(unsafe { Box::from_raw(cal) });
    }
}

/// Adds a (compass heading, reference heading) pair in degrees. Any finite
/// values are accepted and wrapped to [0, 360). When the window is full the
/// oldest sample is dropped. Add samples in the order they were taken:
/// training looks for disturbed stretches in that order.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (NaN or infinity).
///
/// # Safety
/// `cal` must be NULL or a live handle (other threads may use it meanwhile).
#[no_mangle]
pub unsafe extern "C" fn magcal_add_sample(
    cal: *mut MagcalCalibrator,
    compass_heading_deg: f64,
    reference_heading_deg: f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        let cal = unsafe { as_ref(cal, "cal") }?;
        cal.inner
            .add_sample(compass_heading_deg, reference_heading_deg)?;
        Ok(())
    })
}

/// Adds `n` (compass heading, reference heading) pairs in degrees, oldest
/// first, as `n` calls of `magcal_add_sample` would. All or nothing: if any
/// value is NaN or infinite, no sample is added. With `n == 0` both
/// pointers may be NULL.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT`.
///
/// # Safety
/// `cal` must be NULL or a live handle (other threads may use it
/// meanwhile); `compass_deg` and `reference_deg` NULL or `n` readable
/// doubles each.
#[no_mangle]
pub unsafe extern "C" fn magcal_add_samples(
    cal: *mut MagcalCalibrator,
    compass_deg: *const f64,
    reference_deg: *const f64,
    n: usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or `n` readable doubles each.
        let compass = unsafe { as_slice(compass_deg, n, "compass_deg") }?;
        // SAFETY: as above.
        let reference = unsafe { as_slice(reference_deg, n, "reference_deg") }?;
        cal.inner.add_samples(compass, reference)?;
        Ok(())
    })
}

/// Adds a raw magnetometer reading (body frame: x forward, y right, z down;
/// any unit) with roll and pitch in degrees and the reference heading. The
/// compass heading is computed as `magcal_compass_heading` does, and the
/// levelled field is kept with the sample.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (NaN or infinity, pitch outside
/// [-90, 90], zero horizontal field).
///
/// # Safety
/// `cal` must be NULL or a live handle (other threads may use it meanwhile).
#[no_mangle]
pub unsafe extern "C" fn magcal_add_mag_sample(
    cal: *mut MagcalCalibrator,
    mx: f64,
    my: f64,
    mz: f64,
    roll_deg: f64,
    pitch_deg: f64,
    reference_heading_deg: f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        let cal = unsafe { as_ref(cal, "cal") }?;
        cal.inner
            .add_mag_sample([mx, my, mz], roll_deg, pitch_deg, reference_heading_deg)?;
        Ok(())
    })
}

/// `magcal_add_mag_sample` with the accuracy the reference's source states
/// for it, one standard deviation in degrees (u-blox `headAcc`, Android
/// `Location.getBearingAccuracyDegrees()`): the fit weighs the sample by
/// `1 / (s^2 + a^2)` (`s` a vehicle compass's noise, 2 degrees; samples
/// added without an accuracy count as the window's median stated one) and
/// judges its residual against `sqrt(s^2 + a^2)`, so that a course taken
/// at walking speed counts for little instead of being gated out by hand.
/// A reference stated worse than 15 degrees (a receiver standing still
/// says 180) is no help: the reading is kept without it, as
/// `magcal_add_field_sample` keeps one.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (NaN or infinity, a negative
/// accuracy, pitch outside [-90, 90], zero horizontal field).
///
/// # Safety
/// `cal` must be NULL or a live handle (other threads may use it meanwhile).
#[no_mangle]
pub unsafe extern "C" fn magcal_add_mag_sample_with_accuracy(
    cal: *mut MagcalCalibrator,
    mx: f64,
    my: f64,
    mz: f64,
    roll_deg: f64,
    pitch_deg: f64,
    reference_heading_deg: f64,
    reference_accuracy_deg: f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        let cal = unsafe { as_ref(cal, "cal") }?;
        cal.inner.add_mag_sample_with_accuracy(
            [mx, my, mz],
            roll_deg,
            pitch_deg,
            reference_heading_deg,
            reference_accuracy_deg,
        )?;
        Ok(())
    })
}

/// Adds a raw magnetometer reading (body frame: x forward, y right, z down;
/// the unit of the other samples) with roll and pitch in degrees and no
/// reference heading: before GNSS is available, or while it is lost.
///
/// A field model (`MAGCAL_MODEL_FIELD` or the default `MAGCAL_MODEL_AUTO`)
/// whose referenced samples cannot calibrate on their own (too few, or a
/// gap in their headings) fits the hard and soft iron to the shape all the
/// readings trace (an ellipse of the levelled field near level, an
/// ellipsoid where the attitude varies); referenced samples, if any, fix
/// the one offset to true heading, and without them the calibration gives
/// magnetic heading (`MagcalReport.field_reference_free`). Once the
/// referenced samples calibrate on their own, training fits against the
/// reference alone and leaves these readings out. Heading models never use
/// them.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (NaN or infinity, pitch outside
/// [-90, 90], zero horizontal field).
///
/// # Safety
/// `cal` must be NULL or a live handle (other threads may use it meanwhile).
#[no_mangle]
pub unsafe extern "C" fn magcal_add_field_sample(
    cal: *mut MagcalCalibrator,
    mx: f64,
    my: f64,
    mz: f64,
    roll_deg: f64,
    pitch_deg: f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        let cal = unsafe { as_ref(cal, "cal") }?;
        cal.inner
            .add_field_sample([mx, my, mz], roll_deg, pitch_deg)?;
        Ok(())
    })
}

/// Number of samples in the window; 0 for NULL.
///
/// # Safety
/// `cal` must be NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn magcal_sample_count(cal: *const MagcalCalibrator) -> usize {
    // SAFETY: the caller guarantees NULL or a live handle.
    unsafe { cal.as_ref() }.map_or(0, |c| c.inner.sample_count())
}

/// Drops every sample. A trained model stays in use. A training in
/// progress meanwhile still publishes its model, and marks no sample.
///
/// Errors: `NULL_POINTER`.
///
/// # Safety
/// `cal` must be NULL or a live handle (other threads may use it meanwhile).
#[no_mangle]
pub unsafe extern "C" fn magcal_clear_samples(cal: *mut MagcalCalibrator) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        unsafe { as_ref(cal, "cal") }?.inner.clear_samples();
        Ok(())
    })
}

/// Trains on the samples in the window. On success the new model replaces
/// the old one and `*report` (if not NULL) is filled; on failure the old
/// model, if any, stays in use and `*report` is untouched. The error message
/// says what is missing (samples needed, the largest gap, empty bins).
/// Set `report->struct_size` first (`MagcalReport r = MAGCAL_REPORT_INIT;`).
///
/// Other threads may use the handle meanwhile: the window is copied when
/// the training begins (samples added during it go to the window for the
/// next one), the fit holds nothing that corrections, accuracies,
/// `magcal_get_report`, saves or adds wait for, and the new model, its
/// report and `magcal_last_training` are published together when it ends:
/// a correction gives the previous model's answer or the new one's, never
/// a mix. A second `magcal_train` on the handle meanwhile (or a scheduled
/// refit) waits for this one to end, then trains on the window as it is
/// then: trainings on one handle are serialised.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (a `struct_size` that is not
/// a `MagcalReport`'s), `INSUFFICIENT_DATA`, `TRAINING_FAILED`.
///
/// # Safety
/// `cal` must be NULL or a live handle (other threads may use it
/// meanwhile); `report` must be NULL or point to a writable `MagcalReport`
/// of `struct_size` bytes.
#[no_mangle]
pub unsafe extern "C" fn magcal_train(
    cal: *mut MagcalCalibrator,
    report: *mut MagcalReport,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        let cal = unsafe { as_ref(cal, "cal") }?;
        // The report's struct_size is checked before training, so a bad one
        // never leaves a new model behind an error.
        let out = if report.is_null() {
            None
        } else {
            // SAFETY: not NULL; the caller guarantees a writable report of
            // its struct_size.
            Some(unsafe { ReportOut::new(report) }?)
        };
        let r = cal.inner.train()?;
        if let Some(out) = out {
            out.write(&r);
        }
        Ok(())
    })
}

/// The report of the model in use (after `magcal_train` or `magcal_load`).
/// Set `report->struct_size` first (`MAGCAL_REPORT_INIT`).
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (`struct_size`), `NOT_TRAINED`.
///
/// # Safety
/// `cal` must be NULL or a live handle; `report` NULL or a writable
/// `MagcalReport` of `struct_size` bytes.
#[no_mangle]
pub unsafe extern "C" fn magcal_get_report(
    cal: *const MagcalCalibrator,
    report: *mut MagcalReport,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        if report.is_null() {
            return Err(Failure::Null("report"));
        }
        // SAFETY: not NULL; the caller guarantees a writable report of its
        // struct_size.
        let out = unsafe { ReportOut::new(report) }?;
        out.write(&cal.inner.report().ok_or(Error::NotTrained)?);
        Ok(())
    })
}

/// The outcome of the most recent training, called (`magcal_train`) or
/// scheduled (`MagcalConfig.retrain_every`, on the library's thread with
/// `retrain_in_background`): `*status` gets its status,
/// `MAGCAL_STATUS_OK` when it succeeded or none has run (then
/// `magcal_get_report` gives its report), else the status `magcal_train`
/// would have returned (`INSUFFICIENT_DATA`, `TRAINING_FAILED`), and the
/// previous model, if any, is still in use. `*message` (if not NULL) gets
/// its message, `""` on success; the string belongs to the calling thread
/// and stays valid until this thread's next `magcal_last_training` (a
/// training that ends meanwhile on another thread does not touch it).
/// `*trainings` (if not NULL) gets the number of trainings finished so
/// far, successful or not: a number that moved tells that a scheduled
/// training ran. The three are of one training, published with its model.
///
/// Errors: `NULL_POINTER` (`cal`, `status`).
///
/// # Safety
/// `cal` must be NULL or a live handle; `status` NULL or writable;
/// `message` NULL or writable storage for a pointer; `trainings` NULL or
/// writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_last_training(
    cal: *const MagcalCalibrator,
    status: *mut MagcalStatus,
    message: *mut *const c_char,
    trainings: *mut u64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees `status` is NULL or writable.
        let status = unsafe { as_mut(status, "status") }?;
        let (count, error) = cal.inner.last_training();
        // SAFETY: the caller guarantees `message` is NULL or writable.
        let message = unsafe { message.as_mut() };
        if let Some(message) = message {
            // Interior NULs would cut the C string short; magcal's own
            // messages carry none.
            let text = error.as_ref().map(|e| e.to_string()).unwrap_or_default();
            let text = CString::new(text.replace('\0', "\\0")).unwrap_or_default();
            *message = TRAINING_MESSAGE
                .try_with(|slot| match slot.try_borrow_mut() {
                    Ok(mut slot) => slot.insert(text).as_ptr(),
                    Err(_) => c"".as_ptr(),
                })
                // This thread's storage is gone (a call from its
                // destructors): the status still says what happened.
                .unwrap_or(c"".as_ptr());
        }
        *status = error.as_ref().map_or(MAGCAL_STATUS_OK, status_of);
        // SAFETY: the caller guarantees `trainings` is NULL or writable.
        if let Some(trainings) = unsafe { trainings.as_mut() } {
            *trainings = count;
        }
        Ok(())
    })
}

/// Corrects one compass heading (any finite degrees) into a true heading in
/// [0, 360), with the model in use when the call began: safe beside any
/// other call on the handle, a training's too.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT`, `NOT_TRAINED`.
///
/// # Safety
/// `cal` must be NULL or a live handle; `true_heading_deg` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_correct(
    cal: *const MagcalCalibrator,
    compass_heading_deg: f64,
    true_heading_deg: *mut f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or a writable double.
        let out = unsafe { as_mut(true_heading_deg, "true_heading_deg") }?;
        *out = cal.inner.correct(compass_heading_deg)?;
        Ok(())
    })
}

/// Corrects `n` compass headings. `true_deg` may be the same array as
/// `compass_deg` (in place). Nothing is written unless every input is
/// finite. With `n == 0` both pointers may be NULL.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT`, `NOT_TRAINED`.
///
/// # Safety
/// `cal` must be NULL or a live handle; `compass_deg` must be NULL or point
/// to `n` readable doubles and `true_deg` NULL or to `n` writable doubles.
#[no_mangle]
pub unsafe extern "C" fn magcal_correct_batch(
    cal: *const MagcalCalibrator,
    compass_deg: *const f64,
    true_deg: *mut f64,
    n: usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        if n > 0 && compass_deg.is_null() {
            return Err(Failure::Null("compass_deg"));
        }
        if n > 0 && true_deg.is_null() {
            return Err(Failure::Null("true_deg"));
        }
        let input_start = compass_deg as usize;
        let output_start = true_deg as usize;
        let bytes = n.saturating_mul(std::mem::size_of::<f64>());
        let overlap = n > 0
            && input_start < output_start.saturating_add(bytes)
            && output_start < input_start.saturating_add(bytes);
        // Rust slices may not alias: overlapping arrays (in place) copy the
        // input first, before the output slice exists.
        let copied;
        let input = if overlap {
            // SAFETY: the caller guarantees `n` readable doubles; the slice
            // is dropped (copied) before the output slice is made.
            copied = unsafe { as_slice(compass_deg, n, "compass_deg") }?.to_vec();
            &copied[..]
        } else {
            // SAFETY: `n` readable doubles, disjoint from the output.
            unsafe { as_slice(compass_deg, n, "compass_deg") }?
        };
        // SAFETY: the caller guarantees `n` writable doubles; no live slice
        // aliases them (the input was copied where it overlaps).
        let output = unsafe { as_slice_mut(true_deg, n, "true_deg") }?;
        cal.inner.correct_batch(input, output)?;
        Ok(())
    })
}

/// Corrects one raw magnetometer reading (body frame: x forward, y right,
/// z down; the unit of the training samples) with its roll and pitch in
/// degrees into a true heading in [0, 360). Works for every model: a
/// heading model corrects the reading's compass heading (as
/// `magcal_compass_heading` computes it), a field model
/// (`MAGCAL_MODEL_FIELD`) calibrates the field itself. Safe to call from
/// many threads at once on the same handle.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (NaN or infinity, pitch
/// outside [-90, 90], a zero horizontal field for a heading model),
/// `NOT_TRAINED`.
///
/// # Safety
/// `cal` must be NULL or a live handle; `true_heading_deg` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_correct_mag(
    cal: *const MagcalCalibrator,
    mx: f64,
    my: f64,
    mz: f64,
    roll_deg: f64,
    pitch_deg: f64,
    true_heading_deg: *mut f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or a writable double.
        let out = unsafe { as_mut(true_heading_deg, "true_heading_deg") }?;
        *out = cal.inner.correct_mag([mx, my, mz], roll_deg, pitch_deg)?;
        Ok(())
    })
}

/// Refuses one pointer given for two outputs: writing both through it
/// would be two mutable references to one double.
fn distinct(a: *mut f64, b: *mut f64) -> Result<(), Failure> {
    if !a.is_null() && a == b {
        return Err(Error::InvalidArgument(
            "true_heading_deg and accuracy_deg point to the same double".into(),
        )
        .into());
    }
    Ok(())
}

/// `magcal_correct_mag` that also gives the heading's estimated accuracy,
/// degrees (as `CLHeading.headingAccuracy`): an estimate of its error as a
/// standard deviation (about two errors in three lie within it, nineteen in
/// twenty within twice it). It combines the calibration's out-of-sample
/// error (`MagcalReport.cv_rms_deg`) with, for a field model, how far this
/// reading's field lies from the fitted Earth field (its strength, and in
/// 3-D its dip), so that a disturbed reading or a changed hard iron shows as
/// a large accuracy rather than a confident wrong heading. Safe to call
/// from many threads at once on the same handle.
///
/// Errors: as `magcal_correct_mag`, and `INVALID_ARGUMENT` for one pointer
/// given for both outputs; nothing is written unless both can be.
///
/// # Safety
/// `cal` must be NULL or a live handle; `true_heading_deg` and
/// `accuracy_deg` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_correct_mag_with_accuracy(
    cal: *const MagcalCalibrator,
    mx: f64,
    my: f64,
    mz: f64,
    roll_deg: f64,
    pitch_deg: f64,
    true_heading_deg: *mut f64,
    accuracy_deg: *mut f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        distinct(true_heading_deg, accuracy_deg)?;
        // SAFETY: the caller guarantees NULL or a writable double.
        let heading = unsafe { as_mut(true_heading_deg, "true_heading_deg") }?;
        // SAFETY: as above.
        let accuracy = unsafe { as_mut(accuracy_deg, "accuracy_deg") }?;
        (*heading, *accuracy) =
            cal.inner
                .correct_mag_with_accuracy([mx, my, mz], roll_deg, pitch_deg)?;
        Ok(())
    })
}

/// `magcal_correct` that also gives the heading's estimated accuracy,
/// degrees (see `magcal_correct_mag_with_accuracy`): a compass heading
/// carries no field to check, so it is the calibration's out-of-sample
/// error.
///
/// Errors: as `magcal_correct`, and `INVALID_ARGUMENT` for one pointer
/// given for both outputs; nothing is written unless both can be.
///
/// # Safety
/// `cal` must be NULL or a live handle; `true_heading_deg` and
/// `accuracy_deg` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_correct_with_accuracy(
    cal: *const MagcalCalibrator,
    compass_heading_deg: f64,
    true_heading_deg: *mut f64,
    accuracy_deg: *mut f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        distinct(true_heading_deg, accuracy_deg)?;
        // SAFETY: the caller guarantees NULL or a writable double.
        let heading = unsafe { as_mut(true_heading_deg, "true_heading_deg") }?;
        // SAFETY: as above.
        let accuracy = unsafe { as_mut(accuracy_deg, "accuracy_deg") }?;
        (*heading, *accuracy) = cal.inner.correct_with_accuracy(compass_heading_deg)?;
        Ok(())
    })
}

/// `magcal_correct_mag` for `n` readings given as arrays: reading `i` is
/// `(mx[i], my[i], mz[i])` with `roll_deg[i]` and `pitch_deg[i]`; its true
/// heading goes to `true_deg[i]`. Nothing is written unless every reading
/// can be corrected; the message names the first that cannot. With
/// `n == 0` every pointer may be NULL.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT`, `NOT_TRAINED`.
///
/// # Safety
/// `cal` must be NULL or a live handle; each input NULL or `n` readable
/// doubles; `true_deg` NULL or `n` writable doubles (it may be one of the
/// input arrays).
#[no_mangle]
pub unsafe extern "C" fn magcal_correct_mag_batch(
    cal: *const MagcalCalibrator,
    mx: *const f64,
    my: *const f64,
    mz: *const f64,
    roll_deg: *const f64,
    pitch_deg: *const f64,
    true_deg: *mut f64,
    n: usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or `n` readable doubles.
        let mx = unsafe { as_slice(mx, n, "mx") }?;
        // SAFETY: as above.
        let my = unsafe { as_slice(my, n, "my") }?;
        // SAFETY: as above.
        let mz = unsafe { as_slice(mz, n, "mz") }?;
        // SAFETY: as above.
        let roll = unsafe { as_slice(roll_deg, n, "roll_deg") }?;
        // SAFETY: as above.
        let pitch = unsafe { as_slice(pitch_deg, n, "pitch_deg") }?;
        let mag: Vec<[f64; 3]> = (0..n).map(|i| [mx[i], my[i], mz[i]]).collect();
        let mut corrected = vec![0.0; n];
        cal.inner
            .correct_mag_batch(&mag, roll, pitch, &mut corrected)?;
        if n > 0 && true_deg.is_null() {
            return Err(Failure::Null("true_deg"));
        }
        if n > 0 {
            // SAFETY: not NULL and `n` writable doubles (the caller's
            // promise); a raw copy from our own vector, so an output array
            // that is one of the inputs (in place) aliases no live reference
            // that is used again.
            unsafe { std::ptr::copy_nonoverlapping(corrected.as_ptr(), true_deg, n) };
        }
        Ok(())
    })
}

/// Saves the trained model to `path` (any bytes on POSIX; UTF-8 on
/// Windows). The file is written beside the target under an unpredictable
/// temporary name, created exclusively, synced and renamed over it (the
/// directory synced too), so an existing file is never left half-written;
/// it keeps its permission bits. A read-only file at `path` is replaced
/// all the same (the rename needs write permission on the directory, not
/// on the file) and the new file is read-only too: to protect a model,
/// make its directory read-only. A symlink at `path` is followed: the
/// file it points to is replaced. Temporaries a killed save left in the
/// directory are removed. Saves the model in use when the call began,
/// beside a training.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (an empty path, or on
/// Windows a path that is not UTF-8), `NOT_TRAINED`, `IO`.
///
/// # Safety
/// `cal` must be NULL or a live handle; `path` NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn magcal_save(
    cal: *const MagcalCalibrator,
    path: *const c_char,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or a NUL-terminated string.
        let path = unsafe { c_path(path) }?;
        cal.inner.save(path)?;
        Ok(())
    })
}

/// Loads a model saved by `magcal_save`. On success `*out` receives a new
/// trained handle (with no samples); on failure `*out` is untouched. Only
/// a regular file is read (a FIFO or device fails with `IO`, without
/// blocking); a file over 1 MiB fails with `FORMAT`, read no further.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT`, `IO`, `FORMAT`.
///
/// # Safety
/// `path` must be NULL or a NUL-terminated string; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_load(
    path: *const c_char,
    out: *mut *mut MagcalCalibrator,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees NULL or writable storage.
        let out = unsafe { as_mut(out, "out") }?;
        // SAFETY: the caller guarantees NULL or a NUL-terminated string.
        let path = unsafe { c_path(path) }?;
        *out = boxed(SharedCalibrator::load(path)?);
        Ok(())
    })
}

/// Writes the trained model (JSON, not NUL-terminated) into `buf`, for
/// storage without a file system (flash, EEPROM, a parameter server).
///
/// `*written` receives the byte count on success. With `buf == NULL` it
/// receives the size needed and the call returns `OK` (a size query); with a
/// `capacity` too small it receives the size needed and the call returns
/// `BUFFER_TOO_SMALL`, leaving `buf` untouched.
///
/// Errors: `NULL_POINTER` (cal, written), `NOT_TRAINED`, `BUFFER_TOO_SMALL`.
///
/// # Safety
/// `cal` must be NULL or a live handle; `buf` NULL or `capacity` writable
/// bytes; `written` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_save_to_buffer(
    cal: *const MagcalCalibrator,
    buf: *mut c_char,
    capacity: usize,
    written: *mut usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or a writable size_t.
        let written = unsafe { as_mut(written, "written") }?;
        let bytes = cal.inner.to_bytes()?;
        *written = bytes.len();
        if buf.is_null() {
            return Ok(());
        }
        if capacity < bytes.len() {
            return Err(Failure::TooSmall(format!(
                "the model needs {} bytes, the buffer has {capacity}",
                bytes.len()
            )));
        }
        // SAFETY: `buf` is not NULL and has `capacity >= bytes.len()`
        // writable bytes (the caller's promise); `bytes` is our own vector.
        unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf.cast::<u8>(), bytes.len()) };
        Ok(())
    })
}

/// Loads a model from `len` bytes written by `magcal_save_to_buffer`. The
/// model is checked whole (its structure, numbers, report and the
/// correction it computes round the circle); over 1 MiB is refused
/// unparsed. An empty buffer may be NULL with `len` 0 (it fails with
/// `FORMAT`, "empty model").
///
/// Errors: `NULL_POINTER` (out; buf with `len > 0`), `FORMAT`.
///
/// # Safety
/// `buf` must be NULL or point to `len` readable bytes; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_load_from_buffer(
    buf: *const c_char,
    len: usize,
    out: *mut *mut MagcalCalibrator,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees NULL or writable storage.
        let out = unsafe { as_mut(out, "out") }?;
        // SAFETY: the caller guarantees NULL or `len` readable bytes.
        let bytes = unsafe { as_slice(buf.cast::<u8>(), len, "buf") }?;
        *out = boxed(SharedCalibrator::from_bytes(bytes)?);
        Ok(())
    })
}

/// Fills `counts[0..36]` with the number of samples per 10-degree bin of
/// reference heading (bin 0 is [0, 10)), so a user interface can show which
/// headings are still missing. `len` must be at least
/// `MAGCAL_COVERAGE_BINS` (36).
///
/// Errors: `NULL_POINTER`, `BUFFER_TOO_SMALL`.
///
/// # Safety
/// `cal` must be NULL or a live handle; `counts` NULL or `len` writable `uint32_t`.
#[no_mangle]
pub unsafe extern "C" fn magcal_coverage(
    cal: *const MagcalCalibrator,
    counts: *mut u32,
    len: usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        if counts.is_null() {
            return Err(Failure::Null("counts"));
        }
        if len < BIN_COUNT {
            return Err(Failure::TooSmall(format!(
                "coverage needs {BIN_COUNT} bins, got {len}"
            )));
        }
        let bins = cal.inner.coverage();
        // SAFETY: not NULL, and `len >= BIN_COUNT` writable `uint32_t` (the
        // caller's promise for `len`).
        unsafe { std::slice::from_raw_parts_mut(counts, BIN_COUNT) }.copy_from_slice(&bins);
        Ok(())
    })
}

/// Fills `flags[0..n]` for the `n` samples in the window, oldest first: 1
/// where the last successful training rejected the sample as disturbed, 0
/// where it kept it (and for samples added since it began). A user interface can
/// mark them, and a logger can drop them.
///
/// `*written` receives `n` on success. With `flags == NULL` it receives `n`
/// and the call returns `OK` (a size query); with `len < n` it receives `n`
/// and the call returns `BUFFER_TOO_SMALL`, leaving `flags` untouched.
///
/// Errors: `NULL_POINTER` (cal, written), `BUFFER_TOO_SMALL`.
///
/// # Safety
/// `cal` must be NULL or a live handle; `flags` NULL or `len` writable bytes;
/// `written` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_rejected(
    cal: *const MagcalCalibrator,
    flags: *mut u8,
    len: usize,
    written: *mut usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or a writable size_t.
        let written = unsafe { as_mut(written, "written") }?;
        let rejected = cal.inner.rejected();
        let n = rejected.len();
        *written = n;
        if flags.is_null() {
            return Ok(());
        }
        if len < n {
            return Err(Failure::TooSmall(format!(
                "the window holds {n} samples, the buffer has room for {len}"
            )));
        }
        // SAFETY: not NULL, and `len >= n` writable bytes.
        let out = unsafe { std::slice::from_raw_parts_mut(flags, n) };
        for (flag, &r) in out.iter_mut().zip(&rejected) {
            *flag = u8::from(r);
        }
        Ok(())
    })
}

/// Compass heading in [0, 360) degrees from a body-frame field (x forward,
/// y right, z down) and roll and pitch in degrees: the paper's eq. (1), with
/// the z-down signs, and eq. (2).
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (NaN or infinity, pitch outside
/// [-90, 90], zero horizontal field).
///
/// # Safety
/// `heading_deg` must be NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_compass_heading(
    mx: f64,
    my: f64,
    mz: f64,
    roll_deg: f64,
    pitch_deg: f64,
    heading_deg: *mut f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees NULL or a writable double.
        let out = unsafe { as_mut(heading_deg, "heading_deg") }?;
        *out = crate::heading::compass_heading([mx, my, mz], roll_deg, pitch_deg)?;
        Ok(())
    })
}

/// The library version, e.g. `"0.1.0"`: static, never free it.
#[no_mangle]
pub extern "C" fn magcal_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}
