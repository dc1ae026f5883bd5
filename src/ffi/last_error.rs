//! The thread-local message of the last failed call (like `sqlite3_errmsg`).
//!
//! A C program may call magcal while its thread is being torn down (an
//! `atexit` handler, a pthread-key destructor, a C++ static destructor), when
//! the thread-local is already destroyed. Every access therefore goes
//! through `LocalKey::try_with`: a message that cannot be kept is dropped,
//! never a reason to abort; the status code still says what happened.

use std::cell::{Cell, RefCell};
use std::ffi::{c_char, CStr, CString};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

/// How many threads hold a message. Zero (a program whose calls succeed)
/// lets a successful call skip its thread-local storage altogether, which
/// in a shared library is a call into the dynamic loader. Each thread adds
/// and removes only its own message, and reads its own updates in order,
/// so it never reads zero while it holds one (relaxed order suffices).
static HOLDERS: AtomicUsize = AtomicUsize::new(0);

/// A thread's message; removes itself from [`HOLDERS`] when the thread's
/// storage is torn down.
struct Slot(RefCell<Option<CString>>);

impl Slot {
    /// Replaces the message, counting the thread in or out of [`HOLDERS`].
    fn replace(&self, message: Option<CString>) -> bool {
        let Ok(mut slot) = self.0.try_borrow_mut() else {
            return false;
        };
        match (slot.is_some(), message.is_some()) {
            (false, true) => {
                HOLDERS.fetch_add(1, Relaxed);
            }
            (true, false) => {
                HOLDERS.fetch_sub(1, Relaxed);
            }
            _ => {}
        }
        *slot = message;
        slot.is_some()
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        if self.0.get_mut().is_some() {
            HOLDERS.fetch_sub(1, Relaxed);
        }
    }
}

thread_local! {
    /// `None` is the empty message: a successful call stores nothing.
    static LAST_ERROR: Slot = const { Slot(RefCell::new(None)) };
    /// Whether LAST_ERROR holds a message. A plain `Cell<bool>` has no
    /// destructor, so it is never torn down and touching it registers
    /// nothing: successful calls read only this flag, and a thread that
    /// never fails never initialises LAST_ERROR (whose destructor a thread
    /// in its pthread-key destructors could no longer run).
    static HAS_MESSAGE: Cell<bool> = const { Cell::new(false) };
}

/// What `magcal_last_error_message` returns when there is no message, or
/// when this thread's storage is gone.
const EMPTY: &CStr = c"";

/// Records `message` as this thread's last error ("" clears it). Does
/// nothing once this thread's thread-local storage is destroyed.
pub(crate) fn set(message: &str) {
    if message.is_empty() {
        clear();
        return;
    }
    // Interior NULs would cut the C string short; they never come from
    // magcal itself, but a path in a message might carry one.
    let c = CString::new(message.replace('\0', "\\0")).ok();
    let stored = LAST_ERROR.try_with(|e| e.replace(c)).unwrap_or(false);
    let _ = HAS_MESSAGE.try_with(|h| h.set(stored));
}

/// Clears this thread's last error; allocates nothing, and writes nothing
/// when the message is already empty (the path of every successful call,
/// which reads one shared counter while no thread holds a message).
#[inline]
pub(crate) fn clear() {
    if HOLDERS.load(Relaxed) == 0 || !HAS_MESSAGE.try_with(Cell::get).unwrap_or(false) {
        return;
    }
    let _ = LAST_ERROR.try_with(|e| e.replace(None));
    let _ = HAS_MESSAGE.try_with(|h| h.set(false));
}

/// This thread's last error message, or `""` if the last fallible call
/// succeeded (also `""` when called while the thread is being torn down,
/// after its thread-local storage is gone: the status code then is the only
/// report).
///
/// The string belongs to the library and stays valid until the next magcal
/// call on the same thread; copy it to keep it. Never NULL, never free it.
#[no_mangle]
pub extern "C" fn magcal_last_error_message() -> *const c_char {
    // The CString lives in the thread-local until the next `set`; EMPTY is
    // static.
    if !HAS_MESSAGE.try_with(Cell::get).unwrap_or(false) {
        return EMPTY.as_ptr();
    }
    LAST_ERROR
        .try_with(|e| match e.0.try_borrow() {
            Ok(slot) => slot.as_deref().map_or(EMPTY.as_ptr(), CStr::as_ptr),
            Err(_) => EMPTY.as_ptr(),
        })
        .unwrap_or(EMPTY.as_ptr())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message() -> String {
        // SAFETY: the pointer is never NULL and points to a NUL-terminated
        // string that lives until the next `set` on this thread.
        unsafe { CStr::from_ptr(magcal_last_error_message()) }
            .to_string_lossy()
            .into_owned()
    }

    #[test]
    fn set_clear_and_interior_nul() {
        assert_eq!(message(), "");
        set("bad\0path");
        assert_eq!(message(), "bad\\0path");
        set("");
        assert_eq!(message(), "");
        set("again");
        clear();
        assert_eq!(message(), "");
    }

    /// A destructor of another thread-local that runs after LAST_ERROR's
    /// is gone: setting and reading the message must not panic.
    #[test]
    fn calls_during_thread_teardown_do_not_panic() {
        struct Late;
        impl Drop for Late {
            fn drop(&mut self) {
                set("during teardown");
                let _ = magcal_last_error_message();
                clear();
                let _ = magcal_last_error_message();
            }
        }
        thread_local! {
            static LATE: Late = const { Late };
        }
        let outcome = std::thread::spawn(|| {
            // LATE is registered first, so it is destroyed after LAST_ERROR
            // (destructors run in reverse order of registration).
            LATE.with(|_| {});
            set("alive");
            assert_eq!(message(), "alive");
        })
        .join();
        assert!(outcome.is_ok());
    }
}
