//! The Python bindings (`bindings/python`): installed into a venv the way a
//! user installs them (`pip install ./bindings/python`, which runs
//! `cargo build --release --lib` and ships `libmagcal.so` inside the
//! package), then `python -m pytest -q bindings/python/tests` against the
//! installed package, without LD_LIBRARY_PATH.
//!
//! The venv lives in `target/tmp/python_bindings/venv` and is reused while
//! it is healthy (numpy and pytest importable), so only the first run
//! downloads numpy and pytest from PyPI. The package build gets
//! `CARGO_TARGET_DIR` set to this run's target directory: its release build
//! reuses `target/release` instead of starting from scratch. Cargo holds the
//! target directory's lock only while it builds, not while the tests run,
//! so the nested build does not wait for this `cargo test`.
//!
//! Needs python3 (>= 3.8) with the venv module, and PyPI (pip) on the first
//! run and for pip's isolated build environment. `MAGCAL_TEST_PYTHON`
//! names another interpreter.
#![cfg(target_os = "linux")]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

mod common;
use common::show;

const INSTALL_HINT: &str = "install Python 3 (>= 3.8) with venv and pip \
     (Debian/Ubuntu: apt-get install python3 python3-venv python3-pip), \
     or point MAGCAL_TEST_PYTHON at such an interpreter";

/// Marks a venv whose numpy and pytest were installed completely.
const READY_STAMP: &str = ".magcal-ready";

fn repo_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// `target/tmp` is this run's temporary directory; its parent the target
/// directory (`CARGO_TARGET_DIR` or `target`).
fn target_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("CARGO_TARGET_TMPDIR has a parent")
        .to_path_buf()
}

fn work_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("python_bindings")
}

/// Runs `cmd`, failing the test with `why` and the command's output unless
/// it succeeds.
fn run(cmd: &mut Command, why: &str) -> Output {
    let started = Instant::now();
    let output = cmd
        .output()
        .unwrap_or_else(|e| panic!("{why}: cannot run {cmd:?}: {e}"));
    assert!(output.status.success(), "{why}\n{cmd:?}\n{}", show(&output));
    println!("{:6.1} s  {cmd:?}", started.elapsed().as_secs_f64());
    output
}

fn base_python() -> String {
    let python = std::env::var("MAGCAL_TEST_PYTHON").unwrap_or_else(|_| "python3".into());
    match Command::new(&python).arg("--version").output() {
        Ok(out) if out.status.success() => python,
        Ok(out) => panic!(
            "`{python} --version` failed: {INSTALL_HINT}\n{}",
            show(&out)
        ),
        Err(e) => panic!("cannot run `{python}` ({e}): {INSTALL_HINT}"),
    }
}

/// The venv's interpreter, after making the venv if it is missing or
/// broken (a half-finished install, a base Python that moved).
fn venv_python() -> PathBuf {
    let venv = work_dir().join("venv");
    let python = venv.join("bin").join("python");
    let healthy = venv.join(READY_STAMP).is_file()
        && Command::new(&python)
            .args(["-c", "import numpy, pytest"])
            .output()
            .is_ok_and(|o| o.status.success());
    if healthy {
        return python;
    }
    let base = base_python();
    if venv.exists() {
        fs::remove_dir_all(&venv).unwrap_or_else(|e| panic!("remove {}: {e}", venv.display()));
    }
    fs::create_dir_all(work_dir()).unwrap();
    run(
        Command::new(&base).args(["-m", "venv"]).arg(&venv),
        &format!("`{base} -m venv` failed: {INSTALL_HINT}"),
    );
    run(
        Command::new(&python).args(["-m", "pip", "--version"]),
        &format!("the venv has no pip: {INSTALL_HINT}"),
    );
    run(
        Command::new(&python).args(["-m", "pip", "install", "--quiet", "numpy", "pytest"]),
        "pip could not install numpy and pytest into the test venv (is PyPI reachable?)",
    );
    fs::write(venv.join(READY_STAMP), "numpy and pytest installed\n").unwrap();
    python
}

#[test]
fn python_package_installs_and_its_tests_pass() {
    let started = Instant::now();
    let python = venv_python();

    // As a user does it: the build backend runs cargo and ships the library.
    let install = run(
        Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--force-reinstall",
                "--no-deps",
                "./bindings/python",
            ])
            .current_dir(repo_root())
            .env("CARGO_TARGET_DIR", target_dir())
            .env_remove("MAGCAL_REPO_ROOT")
            .env("PYTHONDONTWRITEBYTECODE", "1"),
        "pip install ./bindings/python failed",
    );
    let install_log = String::from_utf8_lossy(&install.stdout);
    assert!(
        install_log.contains("Successfully installed magcal-"),
        "{}",
        show(&install)
    );

    // Against the installed package: no LD_LIBRARY_PATH (cargo sets one for
    // tests), no library override, nothing from the source tree.
    let tests = run(
        Command::new(&python)
            .args([
                "-m",
                "pytest",
                "-q",
                "-p",
                "no:cacheprovider",
                "bindings/python/tests",
            ])
            .current_dir(repo_root())
            .env_remove("LD_LIBRARY_PATH")
            .env_remove("MAGCAL_LIBRARY")
            .env_remove("PYTHONPATH")
            .env("PYTHONDONTWRITEBYTECODE", "1"),
        "the Python binding tests failed",
    );
    let stdout = String::from_utf8_lossy(&tests.stdout);
    let summary = stdout.lines().last().unwrap_or_default();
    assert!(
        summary.contains(" passed") && !summary.contains("failed") && !summary.contains("error"),
        "unexpected pytest summary {summary:?}\n{}",
        show(&tests)
    );
    println!("pytest: {summary}");
    println!("{:6.1} s  in all", started.elapsed().as_secs_f64());
}
