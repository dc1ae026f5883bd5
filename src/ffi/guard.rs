//! The boundary every fallible entry point goes through: it catches panics,
//! maps errors to status codes and records the message.

use std::any::Any;
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::last_error;
use super::status::*;
use crate::error::Error;

/// Why a C call failed: a Rust error, or something only C callers can do.
pub(crate) enum Failure {
    /// A required pointer was NULL; names the parameter.
    Null(&'static str),
    /// A caller's buffer is too small; says how large it must be.
    TooSmall(String),
    /// An error from the Rust API.
    Core(Error),
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        Failure::Core(e)
    }
}

/// Runs `body`, turning its outcome into a status and this thread's last
/// error message. Nothing escapes: a panic becomes `MAGCAL_STATUS_PANIC`.
///
/// Safe to call while the calling thread is being torn down: the message
/// bookkeeping ([`last_error`]) never touches a destroyed thread-local, and
/// a success allocates nothing.
pub(crate) fn guard(body: impl FnOnce() -> Result<(), Failure>) -> MagcalStatus {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => {
            last_error::clear();
            MAGCAL_STATUS_OK
        }
        Ok(Err(failure)) => fail(Ok(failure)),
        Err(payload) => fail(Err(payload)),
    }
}

/// The failure half of [`guard`], out of line: a successful call (the hot
/// path of `magcal_correct`) then carries none of its formatting code.
#[cold]
#[inline(never)]
fn fail(outcome: Result<Failure, Box<dyn Any + Send>>) -> MagcalStatus {
    let (status, message) = match outcome {
        Ok(Failure::Null(name)) => (MAGCAL_STATUS_NULL_POINTER, format!("{name} is NULL")),
        Ok(Failure::TooSmall(m)) => (MAGCAL_STATUS_BUFFER_TOO_SMALL, m),
        Ok(Failure::Core(e)) => (status_of(&e), e.to_string()),
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            (
                MAGCAL_STATUS_PANIC,
                format!("internal error (please report): {what}"),
            )
        }
    };
    last_error::set(&message);
    status
}

/// A shared reference from a C pointer, or `Failure::Null`.
///
/// # Safety
/// `ptr` must be NULL or point to a live, properly aligned `T`.
pub(crate) unsafe fn as_ref<'a, T>(ptr: *const T, name: &'static str) -> Result<&'a T, Failure> {
    // SAFETY: NULL is handled by `as_ref`; otherwise the caller guarantees a
    // live, aligned `T`.
    unsafe { ptr.as_ref() }.ok_or(Failure::Null(name))
}

/// An exclusive reference from a C pointer, or `Failure::Null`.
///
/// # Safety
/// `ptr` must be NULL or point to a live, properly aligned `T` that nothing
/// else uses during the call.
pub(crate) unsafe fn as_mut<'a, T>(ptr: *mut T, name: &'static str) -> Result<&'a mut T, Failure> {
    // SAFETY: NULL is handled by `as_mut`; otherwise the caller guarantees a
    // live, aligned `T` that nothing else uses during the call.
    unsafe { ptr.as_mut() }.ok_or(Failure::Null(name))
}

/// A slice from a C array, or `Failure::Null` (an empty array may be NULL).
///
/// # Safety
/// `ptr` must be NULL or point to `len` readable, initialised `T`.
pub(crate) unsafe fn as_slice<'a, T>(
    ptr: *const T,
    len: usize,
    name: &'static str,
) -> Result<&'a [T], Failure> {
    if len == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(Failure::Null(name));
    }
    // SAFETY: not NULL, and the caller guarantees `len` readable `T`.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// A mutable slice from a C array, or `Failure::Null` (an empty array may
/// be NULL).
///
/// # Safety
/// `ptr` must be NULL or point to `len` writable `T` that nothing else
/// uses during the call.
pub(crate) unsafe fn as_slice_mut<'a, T>(
    ptr: *mut T,
    len: usize,
    name: &'static str,
) -> Result<&'a mut [T], Failure> {
    if len == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return Err(Failure::Null(name));
    }
    // SAFETY: not NULL, and the caller guarantees `len` writable `T` that
    // nothing else uses.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, len) })
}
