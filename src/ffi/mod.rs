//! The C ABI: opaque handles, status codes, a thread-local error message.
//!
//! This layer only converts types, checks pointers and numbers, catches
//! panics and records errors; every computation is the Rust API's. The
//! header `include/magcal.h` is generated from these files by cbindgen.
//!
//! Conventions (rustls-ffi and blazesym-c are the models):
//! - every fallible call returns a [`MagcalStatus`] and sets the message
//!   that `magcal_last_error_message` returns (empty on success);
//! - out-parameters are written only on success (the one exception,
//!   `magcal_save_to_buffer`, reports the size it needs);
//! - `const MagcalCalibrator *` calls only read, `MagcalCalibrator *` calls
//!   change the handle; every call but `magcal_free` may run on any thread
//!   beside any other on the same handle (it wraps a `SharedCalibrator`);
//! - a panic never crosses the boundary: it becomes `MAGCAL_STATUS_PANIC`.

mod calibrator;
mod export_c;
mod field_samples;
mod guard;
mod last_error;
mod status;
mod types;

pub use calibrator::*;
pub use export_c::magcal_export_c;
pub use field_samples::*;
pub use last_error::magcal_last_error_message;
pub use status::*;
pub use types::*;
