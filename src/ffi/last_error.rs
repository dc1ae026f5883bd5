//! The thread-local message of the last failed call (like `sqlite3_errmsg`).

use std::cell::RefCell;
use std::ffi::{c_char, CString};

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Records `message` as this thread's last error ("" clears it).
pub(crate) fn set(message: &str) {
    // Interior NULs would cut the C string short; they never come from
    // magcal itself, but a path in a message might carry one.
    let c = CString::new(message.replace('\0', "\\0")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = c);
}

/// This thread's last error message, or `""` if the last fallible call
/// succeeded.
///
/// The string belongs to the library and stays valid until the next magcal
/// call on the same thread; copy it to keep it. Never NULL, never free it.
#[no_mangle]
pub extern "C" fn magcal_last_error_message() -> *const c_char {
    // The CString lives in the thread-local until the next `set`.
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}
