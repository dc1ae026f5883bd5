//! Call sequences through the C API, with NULLs, NaNs and odd configs,
//! decoded from arbitrary bytes: statuses only, no crash, out-parameters
//! written only on success.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../checks.rs"]
mod checks;

fuzz_target!(|data: &[u8]| checks::c_calls(data));
