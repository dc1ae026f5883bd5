//! What the tests that build and run programs share: the compiler `cc`
//! finds, the library cargo just built, scratch directories and readable
//! failure output. Each test file includes it with `mod common;` and uses
//! what it needs.
#![allow(dead_code)]

pub mod accuracy;
pub mod broad;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// Warnings are errors: headers, examples and tests must compile cleanly.
pub const C_FLAGS: &[&str] = &["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"];
/// The same for C++.
pub const CXX_FLAGS: &[&str] = &["-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic"];

/// The system libraries Rust's std needs when `libmagcal.a` is linked into a
/// C program, from `cargo rustc --lib -- --print native-static-libs`
/// (Rust 1.95, x86_64-unknown-linux-gnu; tests/install.rs checks the list
/// against rustc). `-lm` is also the C programs' own.
pub const NATIVE_STATIC_LIBS: &[&str] = &[
    "-lgcc_s",
    "-lutil",
    "-lrt",
    "-lpthread",
    "-lm",
    "-ldl",
    "-lc",
];

/// The crate root.
pub fn manifest_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The triple `cc` configures its compiler for: `TARGET` if set, otherwise
/// this test's own architecture on Linux.
fn target_triple() -> String {
    std::env::var("TARGET").unwrap_or_else(|_| {
        let env = if cfg!(target_env = "musl") {
            "musl"
        } else {
            "gnu"
        };
        format!("{}-unknown-linux-{env}", std::env::consts::ARCH)
    })
}

/// The C (or C++) compiler with `cc`'s flags for the target, outside a
/// build script: everything cargo would pass through the environment is set
/// by hand.
pub fn compiler(cpp: bool, out_dir: &Path) -> Command {
    let target = target_triple();
    cc::Build::new()
        .cargo_metadata(false)
        .cargo_warnings(false)
        .target(&target)
        .host(&target)
        .opt_level(1)
        .debug(false)
        .cpp(cpp)
        .out_dir(out_dir)
        .get_compiler()
        .to_command()
}

/// The SONAME rule (CMakeLists.txt and bindings/python/setup.py apply it
/// too): `libmagcal.so.0.<minor>` while the major version is 0, as every
/// 0.x minor version may change the ABI (cargo-c's rule), and
/// `libmagcal.so.<major>` from 1.0.
pub fn soname() -> String {
    let major = env!("CARGO_PKG_VERSION_MAJOR");
    if major == "0" {
        format!("libmagcal.so.0.{}", env!("CARGO_PKG_VERSION_MINOR"))
    } else {
        format!("libmagcal.so.{major}")
    }
}

/// The directory holding the `libmagcal.so` and `libmagcal.a` built for
/// this test run. The crate builds only its rlib (`crate-type = ["rlib"]`),
/// so the C library is built here, once per test binary, as CMake and the
/// Python build do: `cargo rustc --lib --features capi --crate-type
/// cdylib,staticlib -- -C link-arg=-Wl,-soname,<soname>`, in this test's
/// profile and target directory (a test binary is
/// `target/<profile>/deps/<name>-*`), where its dependencies are compiled
/// already. Cargo locks the target directory, so test binaries running at
/// once wait for one build; an up-to-date library takes a fraction of a
/// second. Cargo writes both files into `deps/`; a program linked there
/// records the SONAME, so a `libmagcal.so.<...> -> libmagcal.so` link
/// beside it lets it run.
pub fn library_dir() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(build_c_library).clone()
}

/// `dir/<soname> -> libmagcal.so`, unless it is there already (test
/// binaries building at once may race to make it).
#[cfg(unix)]
fn link_soname(dir: &Path) {
    let link = dir.join(soname());
    if link.symlink_metadata().is_ok() {
        return;
    }
    if let Err(e) = std::os::unix::fs::symlink("libmagcal.so", &link) {
        assert!(
            link.symlink_metadata().is_ok(),
            "cannot create {}: {e}",
            link.display()
        );
    }
}

#[cfg(not(unix))]
fn link_soname(_dir: &Path) {}

fn build_c_library() -> PathBuf {
    let exe = std::env::current_exe().expect("path of the test binary");
    let deps = exe.parent().expect("the test binary's directory");
    let profile_dir = deps.parent().expect("the profile directory");
    let target_dir = profile_dir.parent().expect("the target directory");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.args([
        "rustc",
        "--lib",
        "--features",
        "capi",
        "--crate-type",
        "cdylib,staticlib",
    ])
    .arg("--manifest-path")
    .arg(manifest_dir().join("Cargo.toml"))
    .arg("--target-dir")
    .arg(target_dir);
    match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") => {}
        Some("release") => {
            cmd.arg("--release");
        }
        Some(other) => {
            cmd.args(["--profile", other]);
        }
        None => panic!("no profile directory above {}", exe.display()),
    }
    // Cargo sets no SONAME on a cdylib (rust-lang/cargo#5045): the
    // packaging side passes it, as CMake and the Python build do.
    cmd.arg("--")
        .arg(format!("-Clink-arg=-Wl,-soname,{}", soname()));
    let output = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(
        output.status.success(),
        "building the C library failed\n{cmd:?}\n{}",
        show(&output)
    );
    for dir in [deps, profile_dir] {
        if dir.join("libmagcal.so").is_file() && dir.join("libmagcal.a").is_file() {
            link_soname(dir);
            return dir.to_path_buf();
        }
    }
    panic!(
        "{cmd:?} left no libmagcal.so and libmagcal.a in {} or its parent",
        deps.display()
    );
}

/// Adds the link against `libmagcal.so`: `-l:` names the file, so the .a
/// beside it is never picked; the rpath lets the program run without
/// LD_LIBRARY_PATH.
pub fn link_shared(cmd: &mut Command) {
    let lib_dir = library_dir();
    cmd.arg("-L")
        .arg(&lib_dir)
        .arg("-l:libmagcal.so")
        .arg(format!("-Wl,-rpath,{}", lib_dir.display()))
        .arg("-pthread")
        .arg("-lm");
}

/// Adds the static link against `libmagcal.a` and Rust std's system libraries.
pub fn link_static(cmd: &mut Command) {
    cmd.arg(library_dir().join("libmagcal.a"))
        .args(NATIVE_STATIC_LIBS);
}

/// A fresh, empty directory `group/name` under cargo's temporary directory.
pub fn fresh_dir(group: &str, name: &str) -> PathBuf {
    // option_env: examples/benchmark.rs includes this module too, and
    // cargo sets CARGO_TARGET_TMPDIR only for tests and benches.
    let Some(tmp) = option_env!("CARGO_TARGET_TMPDIR") else {
        panic!("fresh_dir is for tests: cargo sets no CARGO_TARGET_TMPDIR here");
    };
    let dir = Path::new(tmp).join(group).join(name);
    if dir.exists() {
        fs::remove_dir_all(&dir).unwrap_or_else(|e| panic!("remove {}: {e}", dir.display()));
    }
    fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("create {}: {e}", dir.display()));
    dir
}

/// A program's status and output, for a failure message.
pub fn show(output: &Output) -> String {
    format!(
        "status: {}\n--- stdout ---\n{}\n--- stderr ---\n{}",
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// Runs `exe` with `arg` in `dir`, without LD_LIBRARY_PATH (cargo sets one
/// for tests; a shared build must find the library through its rpath), and
/// fails the test with the program's output unless it exits with 0.
pub fn run_program(exe: &Path, arg: &Path, dir: &Path) -> Output {
    let output = Command::new(exe)
        .arg(arg)
        .current_dir(dir)
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", exe.display()));
    assert!(
        output.status.success(),
        "{} {} failed\n{}",
        exe.display(),
        arg.display(),
        show(&output)
    );
    output
}

/// Fails the test unless the program's last line is "N passed, 0 failed"
/// with N > 0: the C and C++ test programs end with that line, so a crash
/// half-way (or a program that checked nothing) is caught too.
pub fn assert_all_passed(output: &Output) {
    let stdout = String::from_utf8_lossy(&output.stdout);
    let last = stdout.lines().last().unwrap_or_default();
    let counts: Vec<u64> = last
        .strip_suffix(" failed")
        .and_then(|s| s.split_once(" passed, "))
        .map(|(p, f)| [p, f].iter().filter_map(|n| n.parse().ok()).collect())
        .unwrap_or_default();
    assert!(
        counts.len() == 2 && counts[0] > 0 && counts[1] == 0,
        "expected a last line \"N passed, 0 failed\"\n{}",
        show(output)
    );
}

/// Runs a compiler command and fails the test with its output on an error.
pub fn run_compiler(mut cmd: Command, what: &str) {
    let output = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run the compiler for {what}: {e}\n{cmd:?}"));
    assert!(
        output.status.success(),
        "compiling {what} failed\n{cmd:?}\n{}",
        show(&output)
    );
}
