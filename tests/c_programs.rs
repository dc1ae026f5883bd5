//! The C programs: `examples/c/workflow.c`, `tests/c/test_api.c`,
//! `tests/c/test_concurrent.c` (one handle used from threads at once) and
//! `tests/c/test_shutdown.c` (calls from an `atexit` handler and a
//! pthread-key destructor, after thread-local storage is torn down) are
//! compiled against `include/magcal.h` with the C compiler `cc` finds,
//! linked against the library cargo just built (once as `libmagcal.so`,
//! found through an rpath, once statically with `libmagcal.a`), and run.
//! The header on its own must also compile cleanly as C89, C99, C11 and
//! C++17. `tests/c/test_api.c` also runs under AddressSanitizer and
//! UndefinedBehaviorSanitizer, and the workflow example and the shutdown
//! program under valgrind. `examples/c/benchmark.c` builds (with FANN
//! too) and runs in its quick mode.
//!
//! Linux only: the link lines (rpath, the system libraries of Rust's std)
//! are those of Linux.
#![cfg(target_os = "linux")]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::*;

#[derive(Clone, Copy, Debug)]
enum Link {
    Shared,
    Static,
}

/// Compiles `source` (relative to the crate root) into an executable in
/// `build_dir`, linked against the library in `link` mode.
fn build(source: &str, link: Link, build_dir: &Path) -> PathBuf {
    let root = manifest_dir();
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
        Link::Shared => link_shared(&mut cmd),
        Link::Static => link_static(&mut cmd),
    }
    run_compiler(cmd, &format!("{source} ({link:?})"));
    exe
}

fn workflow(link: Link) {
    let base = fresh_dir("c_programs", &format!("workflow-{link:?}").to_lowercase());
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
    let base = fresh_dir("c_programs", &format!("test_api-{link:?}").to_lowercase());
    let (build_dir, run_dir) = (base.join("build"), base.join("run"));
    fs::create_dir_all(&build_dir).unwrap();
    fs::create_dir_all(&run_dir).unwrap();
    let exe = build("tests/c/test_api.c", link, &build_dir);
    let output = run_program(&exe, &run_dir, &run_dir);
    assert_all_passed(&output);
}

fn test_shutdown(link: Link) {
    let base = fresh_dir(
        "c_programs",
        &format!("test_shutdown-{link:?}").to_lowercase(),
    );
    let (build_dir, run_dir) = (base.join("build"), base.join("run"));
    fs::create_dir_all(&build_dir).unwrap();
    fs::create_dir_all(&run_dir).unwrap();
    let exe = build("tests/c/test_shutdown.c", link, &build_dir);
    let output = run_program(&exe, &run_dir, &run_dir);
    assert_all_passed(&output);
    for name in ["main", "atexit", "pthread_key_destructor"] {
        let model = run_dir.join(format!("{name}.json"));
        assert!(
            model.is_file(),
            "{} not saved\n{}",
            model.display(),
            show(&output)
        );
    }
}

/// The shutdown program under valgrind's memcheck: no invalid read or
/// write, no use of uninitialised memory, no definite leak (but the one
/// `tests/c/valgrind.supp` explains), on every path it takes: training,
/// saving, loading, failures, and the calls during thread teardown.
/// Skipped, saying so, where valgrind is not installed.
#[test]
fn c_calls_during_shutdown_under_valgrind() {
    let Some(output) = under_valgrind("tests/c/test_shutdown.c", "test_shutdown", None) else {
        return;
    };
    assert_all_passed(&output);
}

/// The C workflow example (train, correct, save, load, compare) under
/// valgrind's memcheck, as `c_calls_during_shutdown_under_valgrind`. (The
/// full API test takes minutes under valgrind; the fuzz targets run the
/// same calls under AddressSanitizer.)
#[test]
fn workflow_example_under_valgrind() {
    let Some(output) = under_valgrind(
        "examples/c/workflow.c",
        "workflow",
        Some("magcal_model.json"),
    ) else {
        return;
    };
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("identical corrections"),
        "{}",
        show(&output)
    );
}

/// The C API test program built with AddressSanitizer and
/// UndefinedBehaviorSanitizer (the C side instrumented, the library's heap
/// checked through the sanitizer's malloc): no report, and every check
/// passes. The fuzz targets run the library itself under ASan.
#[test]
fn c_api_tests_under_address_sanitizer() {
    let base = fresh_dir("c_programs", "test_api-asan");
    let (build_dir, run_dir) = (base.join("build"), base.join("run"));
    fs::create_dir_all(&build_dir).unwrap();
    fs::create_dir_all(&run_dir).unwrap();
    let root = manifest_dir();
    let exe = build_dir.join("test_api-asan");
    let mut cmd = compiler(false, &build_dir);
    cmd.args(C_FLAGS)
        .args([
            "-fsanitize=address,undefined",
            "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer",
        ])
        .arg("-I")
        .arg(root.join("include"))
        .arg(root.join("tests/c/test_api.c"))
        .arg("-o")
        .arg(&exe);
    link_shared(&mut cmd);
    run_compiler(cmd, "tests/c/test_api.c (ASan)");
    let output = std::process::Command::new(&exe)
        .arg(&run_dir)
        .current_dir(&run_dir)
        .env_remove("LD_LIBRARY_PATH")
        .env(
            "ASAN_OPTIONS",
            "detect_leaks=1:abort_on_error=0:exitcode=99",
        )
        .env("UBSAN_OPTIONS", "print_stacktrace=1:halt_on_error=1")
        .output()
        .expect("run the ASan build");
    assert!(
        output.status.success(),
        "sanitizer reports\n{}",
        show(&output)
    );
    assert_all_passed(&output);
}

/// Builds `source` against the shared library and runs it under valgrind
/// (`--error-exitcode`, full leak check, `tests/c/valgrind.supp`), its
/// argument a scratch directory or `file` in it; fails on any report.
/// `None`, saying so, where valgrind is not installed.
fn under_valgrind(source: &str, name: &str, file: Option<&str>) -> Option<std::process::Output> {
    use std::process::Command;
    if Command::new("valgrind").arg("--version").output().is_err() {
        eprintln!("SKIPPED: valgrind is not installed (apt-get install valgrind)");
        return None;
    }
    let base = fresh_dir("c_programs", &format!("{name}-valgrind"));
    let (build_dir, run_dir) = (base.join("build"), base.join("run"));
    fs::create_dir_all(&build_dir).unwrap();
    fs::create_dir_all(&run_dir).unwrap();
    let exe = build(source, Link::Shared, &build_dir);
    let arg = file.map_or(run_dir.clone(), |f| run_dir.join(f));
    let supp = manifest_dir().join("tests/c/valgrind.supp");
    let output = Command::new("valgrind")
        .args([
            "-q",
            "--error-exitcode=99",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite",
            "--track-origins=yes",
        ])
        .arg(format!("--suppressions={}", supp.display()))
        .arg(&exe)
        .arg(&arg)
        .current_dir(&run_dir)
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .expect("run valgrind");
    assert!(
        output.status.success(),
        "valgrind reports\n{}",
        show(&output)
    );
    Some(output)
}

/// `tests/c/test_concurrent.c`: corrections on one thread while another
/// trains the same handle over and over and adds, each correction a
/// model's answer bit for bit; background refits beside adds and
/// corrections, and `magcal_free` joining the refit thread.
#[test]
fn c_calls_on_threads_at_once() {
    let base = fresh_dir("c_programs", "test_concurrent");
    let (build_dir, run_dir) = (base.join("build"), base.join("run"));
    fs::create_dir_all(&build_dir).unwrap();
    fs::create_dir_all(&run_dir).unwrap();
    let exe = build("tests/c/test_concurrent.c", Link::Static, &build_dir);
    let output = run_program(&exe, Path::new("12"), &run_dir);
    assert_all_passed(&output);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains(", 0 no model's"), "{}", show(&output));
}

#[test]
fn c_calls_during_shutdown_shared() {
    test_shutdown(Link::Shared);
}

#[test]
fn c_calls_during_shutdown_static() {
    test_shutdown(Link::Static);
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

/// `examples/c/benchmark.c --quick`, without FANN and with it: it builds
/// cleanly and every figure it prints is a positive time. (Its figures are
/// for docs/performance.md; no test asserts a speed.)
fn benchmark_program(fann: bool) {
    let name = if fann { "benchmark-fann" } else { "benchmark" };
    let base = fresh_dir("c_programs", name);
    let root = manifest_dir();
    let exe = base.join(name);
    let mut cmd = compiler(false, &base);
    cmd.args(C_FLAGS)
        .arg("-I")
        .arg(root.join("include"))
        .arg(root.join("examples/c/benchmark.c"))
        .arg("-o")
        .arg(&exe);
    if fann {
        cmd.arg("-DMAGCAL_BENCH_FANN");
    }
    link_shared(&mut cmd);
    if fann {
        cmd.arg("-ldoublefann");
    }
    let output = cmd.output().expect("cannot run the C compiler");
    assert!(
        output.status.success(),
        "compiling examples/c/benchmark.c{} failed{}\n{}",
        if fann { " with FANN" } else { "" },
        if fann {
            " (FANN's header and library: apt-get install libfann-dev)"
        } else {
            ""
        },
        show(&output)
    );
    let output = Command::new(&exe)
        .arg("--quick")
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .expect("cannot run the benchmark");
    assert!(output.status.success(), "{}", show(&output));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert_eq!(
        stdout.lines().last(),
        Some("benchmark done"),
        "{}",
        show(&output)
    );
    let mut figures = vec![];
    for line in stdout.lines().filter(|l| l.contains(" runs)")) {
        // "what   MEDIAN UNIT  (min A, max B, N runs)"
        let median: f64 = line
            .split_once("  (min")
            .and_then(|(head, _)| head.split_whitespace().rev().nth(1))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no median in {line:?}\n{}", show(&output)));
        assert!(median > 0.0 && median.is_finite(), "{line}");
        figures.push(line);
    }
    let expected = if fann { 8 } else { 6 };
    assert_eq!(figures.len(), expected, "{}", show(&output));
    for what in [
        "magcal_train",
        "magcal_correct,",
        "magcal_correct_batch, n = 1024",
        "field model: magcal_train",
        "field model: magcal_correct_mag,",
    ] {
        assert!(stdout.contains(what), "no {what}\n{}", show(&output));
    }
    assert_eq!(stdout.contains("FANN: train"), fann, "{}", show(&output));
}

#[test]
fn benchmark_program_runs() {
    benchmark_program(false);
}

#[test]
fn benchmark_program_runs_with_fann() {
    benchmark_program(true);
}

/// The header alone, and included twice (the include guard), compiles
/// without a warning in the language standard `std` (`-std=...`).
fn check_header(cpp: bool, std: &str) {
    let lang = if cpp { "c++" } else { "c" };
    let dir = fresh_dir("c_programs", &format!("header-{std}"));
    let header = manifest_dir().join("include").join("magcal.h");
    let base = if cpp { CXX_FLAGS } else { C_FLAGS };
    // The shared flags with their -std= replaced.
    let std_flag = format!("-std={std}");
    let flags: Vec<&str> = base
        .iter()
        .map(|f| {
            if f.starts_with("-std=") {
                std_flag.as_str()
            } else {
                f
            }
        })
        .collect();
    let flags = &flags[..];

    let mut alone = compiler(cpp, &dir);
    alone
        .args(flags)
        .args(["-x", lang, "-fsyntax-only"])
        .arg(&header);
    run_compiler(alone, &format!("include/magcal.h as {std}"));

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
    run_compiler(twice, &format!("a {std} file including magcal.h twice"));
}

/// C89/C90 is what many embedded toolchains still build: no `//` comments,
/// no declarations after statements, no `inline`.
#[test]
fn header_is_clean_c89() {
    check_header(false, "c89");
}

#[test]
fn header_is_clean_c99() {
    check_header(false, "c99");
}

#[test]
fn header_is_clean_c11() {
    check_header(false, "c11");
}

#[test]
fn header_is_clean_cpp17() {
    check_header(true, "c++17");
}

/// The ```c block under `heading` in `file` (README.md or a guide page), as
/// printed.
fn code_block(file: &str, heading: &str) -> String {
    let text = fs::read_to_string(manifest_dir().join(file)).unwrap();
    let section = text
        .split_once(&format!("\n{heading}\n"))
        .unwrap_or_else(|| panic!("{file} has no {heading:?}"))
        .1;
    let code = section
        .split_once("```c\n")
        .and_then(|(_, rest)| rest.split_once("\n```\n"))
        .unwrap_or_else(|| panic!("no ```c block under {heading:?} in {file}"))
        .0;
    format!("{code}\n")
}

/// Compiles the ```c block under `heading` in `file` as printed (with the
/// warnings flags of every C program here), links it against the library,
/// runs it in a scratch directory and returns its output and the directory.
fn run_code_block(file: &str, heading: &str, scratch: &str) -> (Output, PathBuf) {
    let base = fresh_dir("c_programs", scratch);
    let source = base.join("app.c");
    fs::write(&source, code_block(file, heading)).unwrap();
    let exe = base.join("app");
    let mut cmd = compiler(false, &base);
    cmd.args(C_FLAGS)
        .arg("-I")
        .arg(manifest_dir().join("include"))
        .arg(&source)
        .arg("-o")
        .arg(&exe);
    link_shared(&mut cmd);
    run_compiler(cmd, &format!("the C program under {heading:?} in {file}"));
    let output = run_program(&exe, Path::new(""), &base);
    (output, base)
}

/// The number printed after `prefix` and before `suffix` on a line of `stdout`.
fn printed(stdout: &str, prefix: &str, suffix: &str, output: &Output) -> f64 {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix(prefix))
        .and_then(|l| l.split_once(suffix))
        .and_then(|(v, _)| v.parse().ok())
        .unwrap_or_else(|| panic!("no {prefix:?} printed\n{}", show(output)))
}

/// The README's C quickstart (a car with a magnetometer and GNSS course)
/// compiles as printed, trains the field model and corrects a reading with
/// its accuracy.
#[test]
fn readme_c_quickstart_compiles_and_runs() {
    let (output, base) = run_code_block("README.md", "## C quickstart", "readme-quickstart");
    let stdout = String::from_utf8_lossy(&output.stdout);
    // The simulated car heads 123 degrees true.
    let heading = printed(&stdout, "true heading ", " deg", &output);
    assert!(
        (heading - 123.0).abs() < 1.0,
        "{heading}\n{}",
        show(&output)
    );
    let accuracy = printed(
        &stdout,
        &format!("true heading {heading:.1} deg, accuracy "),
        " deg",
        &output,
    );
    assert!(
        accuracy > 0.0 && accuracy < 2.0,
        "{accuracy}\n{}",
        show(&output)
    );
    assert!(stdout.starts_with("model field,"), "{}", show(&output));
    assert!(
        base.join("compass.json").is_file(),
        "the quickstart saved no model"
    );
}

/// The heading-compass program of docs/c-api.md compiles as printed, links
/// against the library and trains.
#[test]
fn guide_c_api_heading_example_compiles_and_runs() {
    let (output, base) =
        run_code_block("docs/c-api.md", "## A heading compass in C", "guide-c-api");
    let stdout = String::from_utf8_lossy(&output.stdout);
    // The simulated compass reads 4 degrees high: corrected, 123 again.
    let heading = printed(&stdout, "true heading ", " deg", &output);
    assert!(
        (heading - 123.0).abs() < 0.5,
        "{heading}\n{}",
        show(&output)
    );
    assert!(
        stdout.contains("rejected 0 disturbed samples"),
        "{}",
        show(&output)
    );
    assert!(
        base.join("compass.json").is_file(),
        "the guide's example saved no model"
    );
}
