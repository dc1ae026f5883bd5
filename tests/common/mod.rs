//! What the tests that build and run programs share: the compiler `cc`
//! finds, the library cargo just built, scratch directories and readable
//! failure output. Each test file includes it with `mod common;` and uses
//! what it needs.
#![allow(dead_code)]

pub mod broad;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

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

/// The directory holding the `libmagcal.so` and `libmagcal.a` built for
/// this test run. A test binary is `target/<profile>/deps/<name>-*`. Cargo
/// writes the library's cdylib and staticlib into `deps/` whenever it builds
/// the library, and copies them up to `target/<profile>/` only when the
/// library itself was asked for (`cargo build`, a plain `cargo test`), so
/// `deps/` is preferred: after `cargo test --test NAME` the copies one level
/// up may be older than the code.
pub fn library_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("path of the test binary");
    let deps = exe.parent().expect("the test binary's directory");
    let candidates = [deps, deps.parent().expect("the profile directory")];
    for dir in candidates {
        if dir.join("libmagcal.so").is_file() && dir.join("libmagcal.a").is_file() {
            return dir.to_path_buf();
        }
    }
    panic!(
        "libmagcal.so and libmagcal.a not found in {} or its parent; \
         Cargo.toml must keep crate-type cdylib and staticlib",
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
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(group)
        .join(name);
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
