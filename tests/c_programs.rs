//! The C programs: `examples/c/workflow.c` and `tests/c/test_api.c` are
//! compiled against `include/magcal.h` with the C compiler `cc` finds,
//! linked against the library cargo just built (once as `libmagcal.so`,
//! found through an rpath, once statically with `libmagcal.a`), and run.
//! The header on its own must also compile cleanly as C99 and as C++17.
//!
//! Linux only: the link lines (rpath, the system libraries of Rust's std)
//! are those of Linux.
#![cfg(target_os = "linux")]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Warnings are errors: the header and the programs must compile cleanly.
const C_FLAGS: &[&str] = &["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"];
const CXX_FLAGS: &[&str] = &["-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic"];

/// The system libraries Rust's std needs when `libmagcal.a` is linked into a
/// C program, from `cargo rustc --lib -- --print native-static-libs`
/// (Rust 1.95, x86_64-unknown-linux-gnu); `-lm` is also the C programs' own.
const NATIVE_STATIC_LIBS: &[&str] = &[
    "-lgcc_s",
    "-lutil",
    "-lrt",
    "-lpthread",
    "-lm",
    "-ldl",
    "-lc",
];

#[derive(Clone, Copy, Debug)]
enum Link {
    Shared,
    Static,
}

fn manifest_dir() -> &'static Path {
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
fn compiler(cpp: bool, out_dir: &Path) -> Command {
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
/// this test run. This test binary is `target/<profile>/deps/c_programs-*`.
/// Cargo writes the library's cdylib and staticlib into `deps/` whenever it
/// builds the library, and copies them up to `target/<profile>/` only when
/// the library itself was asked for (`cargo build`, a plain `cargo test`),
/// so `deps/` is preferred: after `cargo test --test c_programs` the copies
/// one level up may be older than the code.
fn library_dir() -> PathBuf {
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

/// A fresh, empty directory under cargo's temporary directory.
fn fresh_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("c_programs")
        .join(name);
    if dir.exists() {
        fs::remove_dir_all(&dir).unwrap_or_else(|e| panic!("remove {}: {e}", dir.display()));
    }
    fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("create {}: {e}", dir.display()));
    dir
}

fn show(output: &Output) -> String {
    format!(
        "status: {}\n--- stdout ---\n{}\n--- stderr ---\n{}",
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// Runs a compiler command and fails the test with its output on an error.
fn run_compiler(mut cmd: Command, what: &str) {
    let output = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run the compiler for {what}: {e}\n{cmd:?}"));
    assert!(
        output.status.success(),
        "compiling {what} failed\n{cmd:?}\n{}",
        show(&output)
    );
}

/// Compiles `source` (relative to the crate root) into an executable in
/// `build_dir`, linked against the library in `link` mode.
fn build(source: &str, link: Link, build_dir: &Path) -> PathBuf {
    let root = manifest_dir();
    let lib_dir = library_dir();
    let stem = Path::new(source).file_stem().unwrap().to_string_lossy();
    let exe = build_dir.join(format!("{stem}-{link:?}").to_lowercase());
    let mut cmd = compiler(false, build_dir);
    cmd.args(C_FLAGS)
        .arg("-I")
        .arg(root.join("include"))
        .arg(root.join(source))
        .arg("-o")
        .arg(&exe);
    match link {
        Link::Shared => {
            // `-l:` names the file, so the .a beside it is never picked; the
            // rpath lets the program run without LD_LIBRARY_PATH.
            cmd.arg("-L")
                .arg(&lib_dir)
                .arg("-l:libmagcal.so")
                .arg(format!("-Wl,-rpath,{}", lib_dir.display()))
                .arg("-lm");
        }
        Link::Static => {
            cmd.arg(lib_dir.join("libmagcal.a"))
                .args(NATIVE_STATIC_LIBS);
        }
    }
    run_compiler(cmd, &format!("{source} ({link:?})"));
    exe
}

/// Runs `exe` with `arg` in `dir`, without LD_LIBRARY_PATH (cargo sets one
/// for tests; the shared build must find the library through its rpath),
/// and fails the test with the program's output unless it exits with 0.
fn run_program(exe: &Path, arg: &Path, dir: &Path) -> Output {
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

fn workflow(link: Link) {
    let base = fresh_dir(&format!("workflow-{link:?}").to_lowercase());
    let (build_dir, run_dir) = (base.join("build"), base.join("run"));
    fs::create_dir_all(&build_dir).unwrap();
    fs::create_dir_all(&run_dir).unwrap();
    let exe = build("examples/c/workflow.c", link, &build_dir);
    // The example takes the model path (not a directory) as argv[1].
    let model = run_dir.join("magcal_model.json");
    let output = run_program(&exe, &model, &run_dir);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("identical corrections"),
        "unexpected output\n{}",
        show(&output)
    );
    let text = fs::read_to_string(&model).expect("the example saved its model");
    assert!(text.contains("\"magcal-model\""), "{text}");
}

fn test_api(link: Link) {
    let base = fresh_dir(&format!("test_api-{link:?}").to_lowercase());
    let (build_dir, run_dir) = (base.join("build"), base.join("run"));
    fs::create_dir_all(&build_dir).unwrap();
    fs::create_dir_all(&run_dir).unwrap();
    let exe = build("tests/c/test_api.c", link, &build_dir);
    let output = run_program(&exe, &run_dir, &run_dir);
    // The last line is "N passed, M failed": the program ran to its end.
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
        show(&output)
    );
}

#[test]
fn workflow_example_shared() {
    workflow(Link::Shared);
}

#[test]
fn workflow_example_static() {
    workflow(Link::Static);
}

#[test]
fn c_api_tests_shared() {
    test_api(Link::Shared);
}

#[test]
fn c_api_tests_static() {
    test_api(Link::Static);
}

/// The header alone, and included twice (the include guard), compiles
/// without a warning.
fn check_header(cpp: bool) {
    let lang = if cpp { "c++" } else { "c" };
    let dir = fresh_dir(&format!("header-{lang}"));
    let header = manifest_dir().join("include").join("magcal.h");
    let flags = if cpp { CXX_FLAGS } else { C_FLAGS };

    let mut alone = compiler(cpp, &dir);
    alone
        .args(flags)
        .args(["-x", lang, "-fsyntax-only"])
        .arg(&header);
    run_compiler(alone, &format!("include/magcal.h as {lang}"));

    let unit = dir.join(if cpp { "twice.cpp" } else { "twice.c" });
    fs::write(
        &unit,
        "#include \"magcal.h\"\n#include \"magcal.h\"\n\
         int main(void) { return magcal_version() == 0; }\n",
    )
    .unwrap();
    let mut twice = compiler(cpp, &dir);
    twice
        .args(flags)
        .arg("-I")
        .arg(manifest_dir().join("include"))
        .arg("-c")
        .arg(&unit)
        .arg("-o")
        .arg(dir.join("twice.o"));
    run_compiler(twice, &format!("a {lang} file including magcal.h twice"));
}

#[test]
fn header_is_clean_c99() {
    check_header(false);
}

#[test]
fn header_is_clean_cpp17() {
    check_header(true);
}
