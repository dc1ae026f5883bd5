//! The model-file loader on arbitrary bytes: no panic, and whatever loads
//! corrects every heading to a finite one and saves and loads the same.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../checks.rs"]
mod checks;

fuzz_target!(|data: &[u8]| checks::model_bytes(data));
