//! Status codes: integers with named constants, never a Rust enum taken by
//! value from C (an out-of-range value would be undefined behaviour).

use std::ffi::c_char;

use crate::error::Error;

/// Result of every fallible call. The names and values are ABI: never renumber.
pub type MagcalStatus = i32;

/// Success.
pub const MAGCAL_STATUS_OK: MagcalStatus = 0;
/// A required pointer was NULL.
pub const MAGCAL_STATUS_NULL_POINTER: MagcalStatus = 1;
/// NaN or infinity, an out-of-range configuration value, a non-UTF-8 path.
pub const MAGCAL_STATUS_INVALID_ARGUMENT: MagcalStatus = 2;
/// `correct` or `save` before a successful training.
pub const MAGCAL_STATUS_NOT_TRAINED: MagcalStatus = 3;
/// Too few samples, a heading coverage gap, or headings that cannot be calibrated.
pub const MAGCAL_STATUS_INSUFFICIENT_DATA: MagcalStatus = 4;
/// The optimiser did not produce a usable network.
pub const MAGCAL_STATUS_TRAINING_FAILED: MagcalStatus = 5;
/// Reading or writing a file failed.
pub const MAGCAL_STATUS_IO: MagcalStatus = 6;
/// Not a magcal model, an unsupported version, or corrupt content.
pub const MAGCAL_STATUS_FORMAT: MagcalStatus = 7;
/// The caller's buffer is too small; the size needed was reported.
pub const MAGCAL_STATUS_BUFFER_TOO_SMALL: MagcalStatus = 8;
/// An internal error (a Rust panic) was caught at the boundary.
pub const MAGCAL_STATUS_PANIC: MagcalStatus = 9;

/// The status a Rust error maps to.
pub(crate) fn status_of(e: &Error) -> MagcalStatus {
    match e {
        Error::InvalidArgument(_) => MAGCAL_STATUS_INVALID_ARGUMENT,
        Error::NotTrained => MAGCAL_STATUS_NOT_TRAINED,
        Error::InsufficientData(_) => MAGCAL_STATUS_INSUFFICIENT_DATA,
        Error::TrainingFailed(_) => MAGCAL_STATUS_TRAINING_FAILED,
        Error::Io(_) => MAGCAL_STATUS_IO,
        Error::Format(_) => MAGCAL_STATUS_FORMAT,
    }
}

/// A static, NUL-terminated name for `status`, e.g. `"MAGCAL_STATUS_OK"`.
///
/// Any integer is accepted: unknown values give `"MAGCAL_STATUS_UNKNOWN"`.
/// The string is static: never free it.
#[no_mangle]
pub extern "C" fn magcal_status_string(status: MagcalStatus) -> *const c_char {
    let s: &'static std::ffi::CStr = match status {
        MAGCAL_STATUS_OK => c"MAGCAL_STATUS_OK",
        MAGCAL_STATUS_NULL_POINTER => c"MAGCAL_STATUS_NULL_POINTER",
        MAGCAL_STATUS_INVALID_ARGUMENT => c"MAGCAL_STATUS_INVALID_ARGUMENT",
        MAGCAL_STATUS_NOT_TRAINED => c"MAGCAL_STATUS_NOT_TRAINED",
        MAGCAL_STATUS_INSUFFICIENT_DATA => c"MAGCAL_STATUS_INSUFFICIENT_DATA",
        MAGCAL_STATUS_TRAINING_FAILED => c"MAGCAL_STATUS_TRAINING_FAILED",
        MAGCAL_STATUS_IO => c"MAGCAL_STATUS_IO",
        MAGCAL_STATUS_FORMAT => c"MAGCAL_STATUS_FORMAT",
        MAGCAL_STATUS_BUFFER_TOO_SMALL => c"MAGCAL_STATUS_BUFFER_TOO_SMALL",
        MAGCAL_STATUS_PANIC => c"MAGCAL_STATUS_PANIC",
        _ => c"MAGCAL_STATUS_UNKNOWN",
    };
    s.as_ptr()
}
