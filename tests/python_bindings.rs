//! The Python bindings (`bindings/python`), packaged and installed the way
//! they are published: `python -m build` makes the sdist from the source
//! tree and then the wheel from that sdist (so the sdist must carry the Rust
//! sources: one release build of the cdylib, through setuptools-rust); the
//! tests check what each archive holds (the licences, the crate's sources,
//! a stripped library, an honest platform tag), install the wheel into a
//! venv and run `python -m pytest -q bindings/python/tests` against it,
//! without LD_LIBRARY_PATH (those tests include `mypy --strict` on a user's
//! script).
//!
//! The venv lives in `target/tmp/python_bindings/venv` and is reused while
//! it is healthy (numpy, pytest, mypy, build and Dask importable), so only the
//! first run downloads them from PyPI. The package build gets
//! `CARGO_TARGET_DIR` set to this run's target directory: its release build
//! reuses the compiled dependencies in `target/release`. Cargo holds the
//! target directory's lock only while it builds, not while the tests run,
//! so the nested build does not wait for this `cargo test`.
//!
//! Needs python3 (>= 3.9) with the venv module, and PyPI (pip) on the first
//! run and for the isolated build environments (setuptools,
//! setuptools-rust). `MAGCAL_TEST_PYTHON` names another interpreter.
#![cfg(target_os = "linux")]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

mod common;
use common::show;

const INSTALL_HINT: &str = "install Python 3 (>= 3.9) with venv and pip \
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
            .args([
                "-c",
                "import numpy, pytest, mypy, build, auditwheel, dask.distributed",
            ])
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
        Command::new(&python).args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "numpy",
            "pytest",
            "mypy",
            "build",
            "auditwheel",
            "patchelf",
            // examples/python/fleet_dask.py on a local cluster (test_fleet.py).
            "dask[distributed]",
        ]),
        "pip could not install numpy, pytest, mypy, build, auditwheel, patchelf and \
         dask[distributed] into the test venv (is PyPI reachable?)",
    );
    fs::write(
        venv.join(READY_STAMP),
        "numpy, pytest, mypy, build, auditwheel, patchelf and dask[distributed] installed\n",
    )
    .unwrap();
    python
}

/// The names in a zip or tar archive, listed by Python's own modules.
fn archive_names(python: &Path, archive: &Path) -> Vec<String> {
    let script = "import sys, tarfile, zipfile\n\
                  p = sys.argv[1]\n\
                  names = zipfile.ZipFile(p).namelist() if p.endswith('.whl') \
                  else tarfile.open(p).getnames()\n\
                  print('\\n'.join(names))";
    let out = run(
        Command::new(python).arg("-c").arg(script).arg(archive),
        "cannot list the archive",
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_string)
        .collect()
}

/// The one file in `dir` whose name ends with `suffix`.
fn the_file(dir: &Path, suffix: &str) -> PathBuf {
    let found: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(suffix))
        .collect();
    assert_eq!(
        found.len(),
        1,
        "want one *{suffix} in {}: {found:?}",
        dir.display()
    );
    found[0].clone()
}

/// The sdist carries the package, its licences and the crate's sources.
fn check_sdist(python: &Path, sdist: &Path) {
    let names = archive_names(python, sdist);
    let top = sdist
        .file_name()
        .unwrap()
        .to_string_lossy()
        .trim_end_matches(".tar.gz")
        .to_string();
    for file in [
        "pyproject.toml",
        "setup.py",
        "LICENSE-MIT",
        "LICENSE-APACHE",
        "magcal_nn/__init__.py",
        "magcal_nn/py.typed",
        "rust/Cargo.toml",
        "rust/Cargo.lock",
        "rust/cbindgen.toml",
        "rust/src/lib.rs",
        "rust/src/ffi/mod.rs",
        "rust/include/magcal.h",
        "rust/LICENSE-MIT",
        "rust/LICENSE-APACHE",
    ] {
        let want = format!("{top}/{file}");
        assert!(names.contains(&want), "the sdist lacks {want}: {names:#?}");
    }
    assert!(
        !names.iter().any(|n| n.contains("/target/")),
        "the sdist holds a cargo target directory"
    );
}

/// The wheel: the library inside the package, stripped; the licences in
/// its metadata; tagged for any Python 3 on this platform. Returns the
/// newest glibc symbol version the library needs, `(2, minor)`.
fn check_wheel(python: &Path, wheel: &Path, scratch: &Path) -> (u32, u32) {
    let name = wheel.file_name().unwrap().to_string_lossy().into_owned();
    let out = run(
        Command::new(python).args([
            "-c",
            "import sysconfig; print(sysconfig.get_platform().replace('-', '_').replace('.', '_'))",
        ]),
        "sysconfig",
    );
    let platform = String::from_utf8_lossy(&out.stdout).trim().to_string();
    let version = env!("CARGO_PKG_VERSION");
    assert_eq!(
        name,
        format!("magcal_nn-{version}-py3-none-{platform}.whl"),
        "wheel name"
    );
    let names = archive_names(python, wheel);
    for file in [
        "magcal_nn/_lib/libmagcal.so".to_string(),
        "magcal_nn/py.typed".to_string(),
        format!("magcal_nn-{version}.dist-info/licenses/LICENSE-MIT"),
        format!("magcal_nn-{version}.dist-info/licenses/LICENSE-APACHE"),
    ] {
        assert!(names.contains(&file), "the wheel lacks {file}: {names:#?}");
    }
    // Stripped: no symbol table, no debug sections; the C API stays exported.
    let lib = scratch.join("libmagcal.so");
    run(
        Command::new(python)
            .args([
                "-c",
                "import sys, zipfile; open(sys.argv[2], 'wb').write(\
                 zipfile.ZipFile(sys.argv[1]).read('magcal_nn/_lib/libmagcal.so'))",
            ])
            .arg(wheel)
            .arg(&lib),
        "cannot extract the library from the wheel",
    );
    let sections = run(
        Command::new("readelf").arg("-S").arg(&lib),
        "readelf -S (binutils) on the wheel's library",
    );
    let sections = String::from_utf8_lossy(&sections.stdout);
    assert!(
        !sections.contains(".symtab") && !sections.contains(".debug_"),
        "the wheel's library is not stripped:\n{sections}"
    );
    // The installed C library's SONAME (setup.py passes it to the link).
    let tags = run(
        Command::new("readelf").arg("-d").arg(&lib),
        "readelf -d on the wheel's library",
    );
    let tags = String::from_utf8_lossy(&tags.stdout);
    assert!(
        tags.contains(&format!("Library soname: [{}]", common::soname())),
        "the wheel's library has another SONAME than {}:\n{tags}",
        common::soname()
    );
    let dynamic = run(
        Command::new("readelf").args(["--dyn-syms", "-W"]).arg(&lib),
        "readelf --dyn-syms",
    );
    let dynamic = String::from_utf8_lossy(&dynamic.stdout);
    assert!(dynamic.contains("magcal_train"), "{dynamic}");
    // What auditwheel would see: the newest glibc symbol version needed.
    let newest = dynamic
        .split("@GLIBC_")
        .skip(1)
        .filter_map(|s| s.split(|c: char| !(c.is_ascii_digit() || c == '.')).next())
        .max_by_key(|v| {
            v.split('.')
                .map(|p| p.parse::<u32>().unwrap_or(0))
                .collect::<Vec<_>>()
        });
    println!("wheel {name}: the library needs glibc {newest:?}");
    let newest = newest.expect("the library references glibc");
    let mut parts = newest.split('.').map(|p| p.parse::<u32>().unwrap_or(0));
    (parts.next().unwrap_or(2), parts.next().unwrap_or(0))
}

/// `auditwheel repair`: the uploadable wheel, tagged with the lowest
/// manylinux policy the library's glibc references allow (what PyPI takes
/// for Linux). Returns its path.
fn repair_wheel(python: &Path, wheel: &Path, glibc: (u32, u32), out: &Path) -> PathBuf {
    let bin = python.parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    run(
        Command::new(python)
            .args(["-m", "auditwheel", "repair", "-w"])
            .arg(out)
            .arg(wheel)
            .env("PATH", path), // patchelf from the venv
        "auditwheel repair",
    );
    let repaired = the_file(out, ".whl");
    let name = repaired.file_name().unwrap().to_string_lossy().into_owned();
    let version = env!("CARGO_PKG_VERSION");
    let arch = std::env::consts::ARCH;
    assert_eq!(
        name,
        format!(
            "magcal_nn-{version}-py3-none-manylinux_{}_{}_{arch}.whl",
            glibc.0, glibc.1
        ),
        "the repaired wheel's tag"
    );
    repaired
}

#[test]
fn python_package_builds_installs_and_its_tests_pass() {
    let started = Instant::now();
    let python = venv_python();
    let dist = work_dir().join("dist");
    if dist.exists() {
        fs::remove_dir_all(&dist).unwrap();
    }
    fs::create_dir_all(&dist).unwrap();

    // As a release is made: the sdist from the tree, the wheel from the sdist.
    run(
        Command::new(&python)
            .args(["-m", "build", "--outdir"])
            .arg(&dist)
            .arg("bindings/python")
            .current_dir(repo_root())
            .env("CARGO_TARGET_DIR", target_dir())
            .env("PYTHONDONTWRITEBYTECODE", "1"),
        "python -m build bindings/python (sdist, then the wheel from it) failed",
    );
    let sdist = the_file(&dist, ".tar.gz");
    let wheel = the_file(&dist, ".whl");
    check_sdist(&python, &sdist);
    let glibc = check_wheel(&python, &wheel, &dist);
    // Stays as the std of the Rust toolchain needs (pthread_key_create,
    // stat64): 2.34 with the toolchain here; no hypot@2.35.
    assert!(glibc <= (2, 34), "the library needs glibc {glibc:?}");
    let wheelhouse = dist.join("wheelhouse");
    let wheel = repair_wheel(&python, &wheel, glibc, &wheelhouse);

    let install = run(
        Command::new(&python)
            .args(["-m", "pip", "install", "--force-reinstall", "--no-deps"])
            .arg(&wheel)
            .env("PYTHONDONTWRITEBYTECODE", "1"),
        "pip install of the wheel failed",
    );
    let install_log = String::from_utf8_lossy(&install.stdout);
    assert!(
        install_log.contains("Successfully installed magcal-nn-"),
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
