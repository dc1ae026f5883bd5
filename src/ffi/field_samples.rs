//! The C calls of field samples in arrays (a log in one call) and of
//! auxiliary inputs (`MagcalConfig.aux_inputs`): converting, checking
//! pointers and counts, nothing the Rust API lacks.

use super::calibrator::MagcalCalibrator;
use super::guard::{as_mut, as_ref, as_slice, guard, Failure};
use super::status::MagcalStatus;
use crate::error::Error;

/// The readings of `n` samples given as arrays, each NULL only for `n == 0`.
///
/// # Safety
/// Each pointer must be NULL or point to `n` readable doubles.
unsafe fn readings(
    mx: *const f64,
    my: *const f64,
    mz: *const f64,
    n: usize,
) -> Result<Vec<[f64; 3]>, Failure> {
    // SAFETY: the caller guarantees NULL or `n` readable doubles.
    let mx = unsafe { as_slice(mx, n, "mx") }?;
    // SAFETY: as above.
    let my = unsafe { as_slice(my, n, "my") }?;
    // SAFETY: as above.
    let mz = unsafe { as_slice(mz, n, "mz") }?;
    Ok((0..n).map(|i| [mx[i], my[i], mz[i]]).collect())
}

/// The `rows` x `n_aux` doubles of a row-major array of auxiliary inputs
/// (NULL only when there are none).
///
/// # Safety
/// `aux` must be NULL or point to `rows * n_aux` readable doubles.
unsafe fn aux_rows<'a>(aux: *const f64, rows: usize, n_aux: usize) -> Result<&'a [f64], Failure> {
    let len = rows.checked_mul(n_aux).ok_or_else(|| {
        Error::InvalidArgument(format!(
            "{rows} rows of {n_aux} auxiliary inputs do not fit in memory"
        ))
    })?;
    // SAFETY: the caller guarantees NULL or `len` readable doubles.
    unsafe { as_slice(aux, len, "aux") }
}

/// Adds `n` raw magnetometer readings with their reference headings in one
/// call, oldest first, as `n` calls of `magcal_add_mag_sample` would:
/// reading `i` is `(mx[i], my[i], mz[i])` with `roll_deg[i]`,
/// `pitch_deg[i]` and `reference_deg[i]`. All or nothing: every element is
/// checked before any sample is added, and the message names the index of
/// the first bad one. A self-scheduled retraining runs where its count
/// falls within the batch. With `n == 0` every pointer may be NULL.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (NaN or infinity, pitch
/// outside [-90, 90], zero horizontal field; a calibrator with auxiliary
/// inputs: use `magcal_add_mag_samples_aux`).
///
/// # Safety
/// `cal` must be NULL or a live handle; each array NULL or `n` readable
/// doubles.
#[no_mangle]
pub unsafe extern "C" fn magcal_add_mag_samples(
    cal: *mut MagcalCalibrator,
    mx: *const f64,
    my: *const f64,
    mz: *const f64,
    roll_deg: *const f64,
    pitch_deg: *const f64,
    reference_deg: *const f64,
    n: usize,
) -> MagcalStatus {
    // SAFETY: the caller's promises are this function's.
    unsafe {
        magcal_add_mag_samples_aux(
            cal,
            mx,
            my,
            mz,
            roll_deg,
            pitch_deg,
            reference_deg,
            std::ptr::null(),
            0,
            n,
        )
    }
}

/// `magcal_add_mag_samples` without reference headings, as `n` calls of
/// `magcal_add_field_sample` would (all or nothing likewise).
///
/// Errors: as `magcal_add_mag_samples`.
///
/// # Safety
/// `cal` must be NULL or a live handle; each array NULL or `n` readable
/// doubles.
#[no_mangle]
pub unsafe extern "C" fn magcal_add_field_samples(
    cal: *mut MagcalCalibrator,
    mx: *const f64,
    my: *const f64,
    mz: *const f64,
    roll_deg: *const f64,
    pitch_deg: *const f64,
    n: usize,
) -> MagcalStatus {
    // SAFETY: the caller's promises are this function's.
    unsafe {
        magcal_add_field_samples_aux(cal, mx, my, mz, roll_deg, pitch_deg, std::ptr::null(), 0, n)
    }
}

/// `magcal_add_mag_sample` with the reading's auxiliary inputs: `aux`
/// holds `n_aux` values (battery current, throttle, a relay's state: any
/// quantity the interfering field is linear in), and `n_aux` must equal
/// `MagcalConfig.aux_inputs`. The field model fits a 3-D offset per unit
/// of each, jointly with hard and soft iron; corrections then take the
/// values again (`magcal_correct_mag_aux`).
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (NaN or infinity, pitch
/// outside [-90, 90], zero horizontal field, `n_aux` not
/// `MagcalConfig.aux_inputs`).
///
/// # Safety
/// `cal` must be NULL or a live handle; `aux` NULL or `n_aux` readable
/// doubles.
#[no_mangle]
pub unsafe extern "C" fn magcal_add_mag_sample_aux(
    cal: *mut MagcalCalibrator,
    mx: f64,
    my: f64,
    mz: f64,
    roll_deg: f64,
    pitch_deg: f64,
    reference_deg: f64,
    aux: *const f64,
    n_aux: usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or `n_aux` readable doubles.
        let aux = unsafe { as_slice(aux, n_aux, "aux") }?;
        cal.inner
            .add_mag_sample_aux([mx, my, mz], roll_deg, pitch_deg, reference_deg, aux)?;
        Ok(())
    })
}

/// `magcal_add_field_sample` (no reference heading) with the reading's
/// auxiliary inputs, as `magcal_add_mag_sample_aux`.
///
/// Errors: as `magcal_add_mag_sample_aux`.
///
/// # Safety
/// `cal` must be NULL or a live handle; `aux` NULL or `n_aux` readable
/// doubles.
#[no_mangle]
pub unsafe extern "C" fn magcal_add_field_sample_aux(
    cal: *mut MagcalCalibrator,
    mx: f64,
    my: f64,
    mz: f64,
    roll_deg: f64,
    pitch_deg: f64,
    aux: *const f64,
    n_aux: usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or `n_aux` readable doubles.
        let aux = unsafe { as_slice(aux, n_aux, "aux") }?;
        cal.inner
            .add_field_sample_aux([mx, my, mz], roll_deg, pitch_deg, aux)?;
        Ok(())
    })
}

/// `magcal_add_mag_samples` with auxiliary inputs: `aux` is row-major,
/// `n` rows of `n_aux` values (row `i` the inputs of reading `i`), `n_aux`
/// equal to `MagcalConfig.aux_inputs`. All or nothing, the message naming
/// the first bad sample's index.
///
/// Errors: as `magcal_add_mag_samples`, and `INVALID_ARGUMENT` for an
/// `n_aux` that is not `MagcalConfig.aux_inputs`.
///
/// # Safety
/// `cal` must be NULL or a live handle; each array NULL or `n` readable
/// doubles; `aux` NULL or `n * n_aux` readable doubles.
#[no_mangle]
pub unsafe extern "C" fn magcal_add_mag_samples_aux(
    cal: *mut MagcalCalibrator,
    mx: *const f64,
    my: *const f64,
    mz: *const f64,
    roll_deg: *const f64,
    pitch_deg: *const f64,
    reference_deg: *const f64,
    aux: *const f64,
    n_aux: usize,
    n: usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or `n` readable doubles each.
        let mag = unsafe { readings(mx, my, mz, n) }?;
        // SAFETY: as above.
        let roll = unsafe { as_slice(roll_deg, n, "roll_deg") }?;
        // SAFETY: as above.
        let pitch = unsafe { as_slice(pitch_deg, n, "pitch_deg") }?;
        // SAFETY: as above.
        let reference = unsafe { as_slice(reference_deg, n, "reference_deg") }?;
        check_n_aux(cal, n_aux)?;
        // SAFETY: the caller guarantees NULL or `n * n_aux` readable doubles.
        let aux = unsafe { aux_rows(aux, n, n_aux) }?;
        cal.inner
            .add_mag_samples_aux(&mag, roll, pitch, reference, aux)?;
        Ok(())
    })
}

/// `magcal_add_field_samples` with auxiliary inputs, `aux` row-major as in
/// `magcal_add_mag_samples_aux`.
///
/// Errors: as `magcal_add_mag_samples_aux`.
///
/// # Safety
/// `cal` must be NULL or a live handle; each array NULL or `n` readable
/// doubles; `aux` NULL or `n * n_aux` readable doubles.
#[no_mangle]
pub unsafe extern "C" fn magcal_add_field_samples_aux(
    cal: *mut MagcalCalibrator,
    mx: *const f64,
    my: *const f64,
    mz: *const f64,
    roll_deg: *const f64,
    pitch_deg: *const f64,
    aux: *const f64,
    n_aux: usize,
    n: usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle; it is shared (Sync).
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or `n` readable doubles each.
        let mag = unsafe { readings(mx, my, mz, n) }?;
        // SAFETY: as above.
        let roll = unsafe { as_slice(roll_deg, n, "roll_deg") }?;
        // SAFETY: as above.
        let pitch = unsafe { as_slice(pitch_deg, n, "pitch_deg") }?;
        check_n_aux(cal, n_aux)?;
        // SAFETY: the caller guarantees NULL or `n * n_aux` readable doubles.
        let aux = unsafe { aux_rows(aux, n, n_aux) }?;
        cal.inner.add_field_samples_aux(&mag, roll, pitch, aux)?;
        Ok(())
    })
}

/// Refuses an `n_aux` that is not the configuration's, before reading the
/// array it sizes.
fn check_n_aux(cal: &MagcalCalibrator, n_aux: usize) -> Result<(), Failure> {
    let takes = cal.inner.config().aux_inputs as usize;
    if n_aux != takes {
        return Err(Error::InvalidArgument(format!(
            "n_aux is {n_aux}, but this calibrator takes {takes} auxiliary inputs \
             (MagcalConfig.aux_inputs)"
        ))
        .into());
    }
    Ok(())
}

/// `magcal_correct_mag` of a reading with its auxiliary inputs: `aux`
/// holds `n_aux` values, `n_aux` equal to `MagcalConfig.aux_inputs` (0,
/// with `aux` NULL, for a calibrator without them, which then corrects as
/// `magcal_correct_mag`, to the bit). Their fitted field is taken off the
/// reading before the calibration applies. Safe to call from many threads
/// at once on the same handle.
///
/// Errors: `NULL_POINTER`, `INVALID_ARGUMENT` (as `magcal_correct_mag`, and
/// `n_aux` not `MagcalConfig.aux_inputs`), `NOT_TRAINED`.
///
/// # Safety
/// `cal` must be NULL or a live handle; `aux` NULL or `n_aux` readable
/// doubles; `true_heading_deg` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_correct_mag_aux(
    cal: *const MagcalCalibrator,
    mx: f64,
    my: f64,
    mz: f64,
    roll_deg: f64,
    pitch_deg: f64,
    aux: *const f64,
    n_aux: usize,
    true_heading_deg: *mut f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or `n_aux` readable doubles.
        let aux = unsafe { as_slice(aux, n_aux, "aux") }?;
        // SAFETY: the caller guarantees NULL or a writable double.
        let out = unsafe { as_mut(true_heading_deg, "true_heading_deg") }?;
        *out = cal
            .inner
            .correct_mag_aux([mx, my, mz], roll_deg, pitch_deg, aux)?;
        Ok(())
    })
}

/// `magcal_correct_mag_with_accuracy` of a reading with its auxiliary
/// inputs, as `magcal_correct_mag_aux`.
///
/// Errors: as `magcal_correct_mag_aux`, and `INVALID_ARGUMENT` for one
/// pointer given for both outputs; nothing is written unless both can be.
///
/// # Safety
/// `cal` must be NULL or a live handle; `aux` NULL or `n_aux` readable
/// doubles; `true_heading_deg` and `accuracy_deg` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn magcal_correct_mag_with_accuracy_aux(
    cal: *const MagcalCalibrator,
    mx: f64,
    my: f64,
    mz: f64,
    roll_deg: f64,
    pitch_deg: f64,
    aux: *const f64,
    n_aux: usize,
    true_heading_deg: *mut f64,
    accuracy_deg: *mut f64,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        if !true_heading_deg.is_null() && true_heading_deg == accuracy_deg {
            return Err(Error::InvalidArgument(
                "true_heading_deg and accuracy_deg point to the same double".into(),
            )
            .into());
        }
        // SAFETY: the caller guarantees NULL or `n_aux` readable doubles.
        let aux = unsafe { as_slice(aux, n_aux, "aux") }?;
        // SAFETY: the caller guarantees NULL or a writable double.
        let heading = unsafe { as_mut(true_heading_deg, "true_heading_deg") }?;
        // SAFETY: as above.
        let accuracy = unsafe { as_mut(accuracy_deg, "accuracy_deg") }?;
        (*heading, *accuracy) =
            cal.inner
                .correct_mag_with_accuracy_aux([mx, my, mz], roll_deg, pitch_deg, aux)?;
        Ok(())
    })
}

/// `magcal_correct_mag_batch` with auxiliary inputs: `aux` row-major, `n`
/// rows of `n_aux` values, `n_aux` equal to `MagcalConfig.aux_inputs`.
/// Nothing is written unless every reading can be corrected; the message
/// names the first that cannot.
///
/// Errors: as `magcal_correct_mag_batch`, and `INVALID_ARGUMENT` for an
/// `n_aux` that is not `MagcalConfig.aux_inputs`.
///
/// # Safety
/// `cal` must be NULL or a live handle; each input NULL or `n` readable
/// doubles; `aux` NULL or `n * n_aux` readable doubles; `true_deg` NULL or
/// `n` writable doubles (it may be one of the input arrays).
#[no_mangle]
pub unsafe extern "C" fn magcal_correct_mag_batch_aux(
    cal: *const MagcalCalibrator,
    mx: *const f64,
    my: *const f64,
    mz: *const f64,
    roll_deg: *const f64,
    pitch_deg: *const f64,
    aux: *const f64,
    n_aux: usize,
    true_deg: *mut f64,
    n: usize,
) -> MagcalStatus {
    guard(|| {
        // SAFETY: the caller guarantees a live handle.
        let cal = unsafe { as_ref(cal, "cal") }?;
        // SAFETY: the caller guarantees NULL or `n` readable doubles each.
        let mag = unsafe { readings(mx, my, mz, n) }?;
        // SAFETY: as above.
        let roll = unsafe { as_slice(roll_deg, n, "roll_deg") }?;
        // SAFETY: as above.
        let pitch = unsafe { as_slice(pitch_deg, n, "pitch_deg") }?;
        check_n_aux(cal, n_aux)?;
        // SAFETY: the caller guarantees NULL or `n * n_aux` readable doubles.
        let aux = unsafe { aux_rows(aux, n, n_aux) }?;
        let mut corrected = vec![0.0; n];
        cal.inner
            .correct_mag_batch_aux(&mag, roll, pitch, aux, &mut corrected)?;
        if n > 0 && true_deg.is_null() {
            return Err(Failure::Null("true_deg"));
        }
        if n > 0 {
            // SAFETY: not NULL and `n` writable doubles (the caller's
            // promise); a raw copy from our own vector, so an output array
            // that is one of the inputs aliases no live reference used again.
            unsafe { std::ptr::copy_nonoverlapping(corrected.as_ptr(), true_deg, n) };
        }
        Ok(())
    })
}
