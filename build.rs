//! Build script: gives the shared library a versioned SONAME on Linux.
//!
//! Cargo sets no SONAME on a cdylib (rust-lang/cargo#5045), so a program
//! linked against `libmagcal.so` would record the bare file name and a
//! packaged `libmagcal.so.0.2 -> libmagcal.so.0.2.0` could not be found by it.
//! With `-soname libmagcal.so.0.<minor>` (from 1.0: `.so.<major>`) every build, plain cargo or the CMake
//! build, produces a library that programs record as `libmagcal.so.<major>`.
//!
//! A program linked against the library in cargo's own output directory
//! (`target/<profile>/` or its `deps/`, as `tests/c_programs.rs` and the
//! README's `cc ... -L target/release -lmagcal` line do) then looks for
//! `libmagcal.so.<major>` at run time, which cargo does not write. This script
//! therefore also puts a relative symlink `libmagcal.so.<major> ->
//! libmagcal.so` in both directories (best effort: it never fails the build).

use std::env;
use std::path::{Path, PathBuf};

/// `[lib] name` in Cargo.toml.
const LIB_NAME: &str = "magcal";

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("linux") {
        return;
    }
    // Only the C library (feature `capi`, built as a cdylib) has a SONAME;
    // a Rust dependent's build gets no cdylib link argument to warn about.
    if env::var_os("CARGO_FEATURE_CAPI").is_none() {
        return;
    }
    let major = env::var("CARGO_PKG_VERSION_MAJOR").expect("cargo sets CARGO_PKG_VERSION_MAJOR");
    let minor = env::var("CARGO_PKG_VERSION_MINOR").expect("cargo sets CARGO_PKG_VERSION_MINOR");
    // While the major version is 0 every minor version may change the ABI,
    // so the SONAME carries it (cargo-c's rule); from 1.0 the major alone.
    let soname = if major == "0" {
        format!("lib{LIB_NAME}.so.0.{minor}")
    } else {
        format!("lib{LIB_NAME}.so.{major}")
    };
    // Cargo warns that the package "does not contain a cdylib target" even
    // when `cargo rustc --crate-type cdylib` builds one, as CMake's build
    // does, and in the tests' builds (their dev-dependency turns `capi`
    // on): rust-lang/cargo#16487. The argument reaches the cdylib link.
    println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,{soname}");

    for dir in output_dirs() {
        link_soname(&dir, &soname);
    }
}

/// `target/<profile>/` and `target/<profile>/deps/`, where cargo writes the
/// cdylib. `OUT_DIR` is `target/<profile>/build/<pkg>-<hash>/out`.
fn output_dirs() -> Vec<PathBuf> {
    let Some(out_dir) = env::var_os("OUT_DIR") else {
        return Vec::new();
    };
    let Some(profile_dir) = Path::new(&out_dir).ancestors().nth(3) else {
        return Vec::new();
    };
    vec![profile_dir.join("deps"), profile_dir.to_path_buf()]
}

/// `dir/<soname> -> lib<name>.so`, unless something is there already.
#[cfg(unix)]
fn link_soname(dir: &Path, soname: &str) {
    let link = dir.join(soname);
    if !dir.is_dir() || link.symlink_metadata().is_ok() {
        return;
    }
    if let Err(e) = std::os::unix::fs::symlink(format!("lib{LIB_NAME}.so"), &link) {
        println!("cargo:warning=cannot create {}: {e}", link.display());
    }
}

#[cfg(not(unix))]
fn link_soname(_dir: &Path, _soname: &str) {}
