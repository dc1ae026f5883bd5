//! The C++ wrapper `include/magcal.hpp`: `examples/cpp/workflow.cpp` and
//! `tests/cpp/test_wrapper.cpp` are compiled as C++17 with the C++ compiler
//! `cc` finds, warnings as errors, linked against the `libmagcal.so` cargo
//! just built (found through an rpath), and run in a fresh directory. The
//! header must also survive being included twice in one translation unit,
//! and in two translation units of one program (everything in it inline).
//! `tests/cpp/test_no_exceptions.cpp` exercises the status-returning
//! members built with `-fno-exceptions` (the wrapper's no-exceptions mode)
//! and, the same source, with exceptions.
//!
//! Linux only: the link lines (rpath, -pthread) are those of Linux.
#![cfg(target_os = "linux")]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::*;

/// The C++ compiler with the strict flags and the include directory.
fn cxx_compiler(out_dir: &Path) -> Command {
    let mut cmd = compiler(true, out_dir);
    cmd.args(CXX_FLAGS)
        .arg("-I")
        .arg(manifest_dir().join("include"));
    cmd
}

/// Compiles `sources` (relative to the crate root) into the executable
/// `name` in `build_dir`, linked against `libmagcal.so`.
fn build(sources: &[PathBuf], name: &str, build_dir: &Path) -> PathBuf {
    build_with(sources, name, build_dir, &[])
}

/// As [`build`], with extra compiler flags.
fn build_with(sources: &[PathBuf], name: &str, build_dir: &Path, flags: &[&str]) -> PathBuf {
    let exe = build_dir.join(name);
    let mut cmd = cxx_compiler(build_dir);
    cmd.args(flags).args(sources).arg("-o").arg(&exe);
    link_shared(&mut cmd);
    run_compiler(cmd, name);
    exe
}

/// Build and run directories under a fresh `name` directory.
fn build_and_run_dirs(name: &str) -> (PathBuf, PathBuf) {
    let base = fresh_dir("cpp_wrapper", name);
    let (build_dir, run_dir) = (base.join("build"), base.join("run"));
    fs::create_dir_all(&build_dir).unwrap();
    fs::create_dir_all(&run_dir).unwrap();
    (build_dir, run_dir)
}

#[test]
fn cpp_workflow_example() {
    let (build_dir, run_dir) = build_and_run_dirs("workflow");
    let source = manifest_dir().join("examples/cpp/workflow.cpp");
    let exe = build(&[source], "workflow_cpp", &build_dir);
    // The example takes the model path (not a directory) as argv[1].
    let model = run_dir.join("magcal_model.json");
    let output = run_program(&exe, &model, &run_dir);
    let stdout = String::from_utf8_lossy(&output.stdout);
    for want in [
        "MAGCAL_STATUS_NOT_TRAINED", // the deliberate error, caught and printed
        "trained on 720 samples",
        "identical corrections",
    ] {
        assert!(
            stdout.contains(want),
            "output lacks {want:?}\n{}",
            show(&output)
        );
    }
    let text = fs::read_to_string(&model).expect("the example saved its model");
    assert!(text.contains("\"magcal-model\""), "{text}");
}

#[test]
fn cpp_wrapper_tests() {
    let (build_dir, run_dir) = build_and_run_dirs("test_wrapper");
    let source = manifest_dir().join("tests/cpp/test_wrapper.cpp");
    let exe = build(&[source], "test_wrapper", &build_dir);
    let output = run_program(&exe, &run_dir, &run_dir);
    assert_all_passed(&output);
}

/// magcal.hpp alone compiles cleanly; included twice in one translation
/// unit (the include guard), and in two translation units linked into one
/// program (no non-inline definitions), it builds and runs.
#[test]
fn cpp_header_is_clean_and_inline() {
    let dir = fresh_dir("cpp_wrapper", "header");
    let header = manifest_dir().join("include").join("magcal.hpp");

    let mut alone = cxx_compiler(&dir);
    alone.args(["-x", "c++", "-fsyntax-only"]).arg(&header);
    run_compiler(alone, "include/magcal.hpp on its own");

    let twice = dir.join("twice.cpp");
    fs::write(
        &twice,
        "#include \"magcal.hpp\"\n#include \"magcal.hpp\"\n\
         #include <string>\n\
         std::string other_unit();\n\
         int main() {\n\
         \x20   magcal::Calibrator cal;\n\
         \x20   cal.add_sample(10.0, 20.0);\n\
         \x20   return (cal.sample_count() == 1 && other_unit() == magcal::version()) ? 0 : 1;\n\
         }\n",
    )
    .unwrap();
    let other = dir.join("other.cpp");
    fs::write(
        &other,
        "#include \"magcal.hpp\"\n\
         #include <string>\n\
         std::string other_unit() {\n\
         \x20   magcal::Calibrator cal(magcal::default_config());\n\
         \x20   try {\n\
         \x20       (void)cal.correct(1.0);\n\
         \x20   } catch (const magcal::Error &e) {\n\
         \x20       if (e.status() == MAGCAL_STATUS_NOT_TRAINED) return magcal::version();\n\
         \x20   }\n\
         \x20   return std::string();\n\
         }\n",
    )
    .unwrap();
    let exe = build(&[twice, other], "two_units", &dir);
    run_program(&exe, &dir, &dir);
}

/// Embedded C++ often builds with -fno-exceptions: magcal.hpp then leaves
/// out its throwing members and the status-returning ones do the workflow.
#[test]
fn cpp_wrapper_without_exceptions() {
    let (build_dir, run_dir) = build_and_run_dirs("no_exceptions");
    let source = manifest_dir().join("tests/cpp/test_no_exceptions.cpp");
    let exe = build_with(
        &[source],
        "test_no_exceptions",
        &build_dir,
        &["-fno-exceptions"],
    );
    let output = run_program(&exe, &run_dir, &run_dir);
    assert_all_passed(&output);
}

/// The status-returning members exist with exceptions too.
#[test]
fn cpp_wrapper_status_members_with_exceptions() {
    let (build_dir, run_dir) = build_and_run_dirs("status_with_exceptions");
    let source = manifest_dir().join("tests/cpp/test_no_exceptions.cpp");
    let exe = build_with(
        &[source],
        "test_status_members",
        &build_dir,
        &["-DMAGCAL_EXPECT_EXCEPTIONS"],
    );
    let output = run_program(&exe, &run_dir, &run_dir);
    assert_all_passed(&output);
}
