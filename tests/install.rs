//! The install path for C and C++ users, tested as separate consumers see it.
//!
//! Once per test run, into fresh directories under cargo's temporary
//! directory (`target/tmp/install/run-<pid>/`), the README's three commands:
//!
//! ```text
//! cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
//! cmake --build build
//! cmake --install build --prefix prefix
//! ```
//!
//! (with `-DMAGCAL_CARGO_TARGET_DIR` pointing at a cargo target directory,
//! `target/tmp/install/cargo/`, kept between runs, so that only the first
//! run compiles the dependencies in release: about 25 s on 2 cores, and 20 s
//! more for the `--crate-type staticlib` build of the `Libs.private` check).
//!
//! Then the tests check the installed files: the versioned SONAME and its
//! symlinks, the licences, the export list, `Libs.private` against what
//! rustc prints, the CMake version file, the Runtime/Development/Licenses
//! install components; run `ctest` in the build tree (the C and C++ test
//! programs); configure without warnings; build with
//! `-DMAGCAL_CARGO_TARGET=<host triple>` (about 40 s more: cargo's
//! `--target` directory is a build of its own); and build and run the
//! consumers:
//! `tests/cmake_consumer` (find_package, shared and static, against the
//! prefix and a copy of it elsewhere), `tests/pkgconfig_consumer` (a
//! Makefile using pkg-config, ditto) and `tests/cmake_subdir_consumer`
//! (add_subdirectory and FetchContent of this source tree).
//!
//! Needs pkg-config, make and binutils (readelf, nm) on PATH: without one
//! of them the tests fail and say what to install (`.ci/run` installs them).
//! CMake is taken from PATH, or else installed from PyPI into a venv under
//! cargo's temporary directory.
#![cfg(target_os = "linux")]

use std::collections::BTreeSet;
use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

mod common;
use common::show;

const VERSION: &str = env!("CARGO_PKG_VERSION");
const MAJOR: &str = env!("CARGO_PKG_VERSION_MAJOR");
const MINOR: &str = env!("CARGO_PKG_VERSION_MINOR");

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// `target/tmp/install/`: everything this file builds.
fn base() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("install")
}

/// `target/tmp/install/run-<pid>/`: this test run's builds and prefixes, so
/// that two `cargo test` at once in one tree do not wipe each other's.
fn work() -> PathBuf {
    base().join(format!("run-{}", std::process::id()))
}

/// Removes what earlier test runs left, when their process is gone.
fn remove_old_runs() {
    let Ok(entries) = fs::read_dir(base()) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some(pid) = name.strip_prefix("run-") {
            if !Path::new("/proc").join(pid).exists() {
                let _ = fs::remove_dir_all(entry.path());
            }
        }
    }
}

/// The SONAME rule (tests/common, CMakeLists.txt, setup.py).
fn soname() -> String {
    common::soname()
}

fn shared_file() -> String {
    format!("libmagcal.so.{VERSION}")
}

// --- running things ----------------------------------------------------------

/// The tools the tests run, with what to install when one is missing.
/// CMake is not among them: [`cmake`] falls back to PyPI's.
const TOOLS: &[(&str, &str)] = &[
    (
        "pkg-config",
        "install it: `apt-get install pkg-config` (or pkgconf)",
    ),
    ("make", "install it: `apt-get install make`"),
    ("readelf", "install binutils: `apt-get install binutils`"),
    ("nm", "install binutils: `apt-get install binutils`"),
];

fn on_path(name: &str) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::env::var_os("PATH").is_some_and(|path| {
        std::env::split_paths(&path).any(|dir| {
            fs::metadata(dir.join(name))
                .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
                .unwrap_or(false)
        })
    })
}

fn require_tools() {
    let missing: Vec<String> = TOOLS
        .iter()
        .filter(|(name, _)| !on_path(name))
        .map(|(name, hint)| format!("  {name} is not on PATH: {hint}"))
        .collect();
    assert!(
        missing.is_empty(),
        "tests/install.rs builds, installs and consumes the library with CMake, \
         pkg-config and make, and inspects it with binutils; missing:\n{}\n\
         (.ci/run installs them with apt-get)",
        missing.join("\n")
    );
}

/// CMake: the one on PATH, or else one installed from PyPI (the `cmake`
/// package ships the binary) into a venv under cargo's temporary directory,
/// so that `cargo test` needs no set-up on a machine that has Python but not
/// CMake.
fn cmake() -> PathBuf {
    static CMAKE: OnceLock<PathBuf> = OnceLock::new();
    CMAKE
        .get_or_init(|| {
            if on_path("cmake") {
                return PathBuf::from("cmake");
            }
            let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cmake-venv");
            let bin = venv.join("bin/cmake");
            if !bin.is_file() {
                let python = if on_path("python3") {
                    "python3"
                } else {
                    "python"
                };
                run(Command::new(python).arg("-m").arg("venv").arg(&venv));
                run(Command::new(venv.join("bin/python")).args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "cmake>=3.16",
                ]));
            }
            assert!(
                bin.is_file(),
                "CMake is not on PATH and could not be installed from PyPI: \
                 install it (`apt-get install cmake` or `pip install cmake`)"
            );
            bin
        })
        .clone()
}

/// ctest, beside the CMake in use.
fn ctest() -> PathBuf {
    let cmake = cmake();
    match cmake.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join("ctest"),
        _ => PathBuf::from("ctest"),
    }
}

/// The host's Rust target triple (`rustc -vV`).
fn host_triple() -> String {
    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    stdout_of(command(rustc).arg("-vV"))
        .lines()
        .find_map(|l| l.strip_prefix("host: "))
        .expect("rustc -vV names the host")
        .to_string()
}

/// Every file and symlink under `dir`, relative to it.
fn tree(dir: &Path) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = fs::read_dir(&d) else {
            continue;
        };
        for entry in entries {
            let path = entry.unwrap().path();
            if fs::symlink_metadata(&path).unwrap().is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(dir).unwrap();
                found.insert(rel.to_string_lossy().into_owned());
            }
        }
    }
    found
}

/// A command without cargo's `LD_LIBRARY_PATH` (it holds `target/debug/deps`,
/// whose `libmagcal.so.0` would shadow the installed one).
fn command(program: impl AsRef<OsStr>) -> Command {
    let mut cmd = Command::new(program);
    cmd.env_remove("LD_LIBRARY_PATH");
    cmd
}

/// Runs `cmd`, whatever its exit status.
fn output_of(cmd: &mut Command) -> Output {
    cmd.output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"))
}

/// Runs `cmd` and fails the test with its output unless it succeeds.
fn run(cmd: &mut Command) -> Output {
    let start = Instant::now();
    let output = output_of(cmd);
    assert!(output.status.success(), "{cmd:?} failed\n{}", show(&output));
    eprintln!("{:6.1} s  {cmd:?}", start.elapsed().as_secs_f64());
    output
}

fn stdout_of(cmd: &mut Command) -> String {
    String::from_utf8_lossy(&run(cmd).stdout).into_owned()
}

/// An empty directory, made afresh.
fn fresh_dir(dir: &Path) -> PathBuf {
    if dir.symlink_metadata().is_ok() {
        fs::remove_dir_all(dir).unwrap_or_else(|e| panic!("remove {}: {e}", dir.display()));
    }
    fs::create_dir_all(dir).unwrap_or_else(|e| panic!("create {}: {e}", dir.display()));
    dir.to_path_buf()
}

// --- the installation, shared by the tests -----------------------------------

#[derive(Clone, Debug)]
struct Installed {
    /// The CMake build directory (configured with the defaults: BUILD_TESTING on).
    build: PathBuf,
    prefix: PathBuf,
    /// The cargo target directory of the CMake build (kept between runs).
    cargo_target: PathBuf,
}

impl Installed {
    fn lib(&self) -> PathBuf {
        self.prefix.join("lib")
    }
}

static INSTALLED: Mutex<Option<Result<Installed, String>>> = Mutex::new(None);

/// Configures, builds and installs once for all tests; a failure is
/// reported by the first test and repeated, briefly, by the others.
fn installed() -> Installed {
    let mut slot = INSTALLED.lock().unwrap_or_else(|e| e.into_inner());
    if slot.is_none() {
        let result = std::panic::catch_unwind(install).map_err(|panic| {
            panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        });
        *slot = Some(result);
    }
    match slot.as_ref().unwrap() {
        Ok(installed) => installed.clone(),
        Err(message) => panic!("the CMake build and install failed:\n{message}"),
    }
}

fn install() -> Installed {
    require_tools();
    remove_old_runs();
    let work = work();
    let build = fresh_dir(&work.join("build"));
    let prefix = fresh_dir(&work.join("prefix"));
    // Kept between runs and shared by concurrent ones (cargo locks it).
    let cargo_target = base().join("cargo");
    run(command(cmake())
        .arg("-S")
        .arg(root())
        .arg("-B")
        .arg(&build)
        .arg("-DCMAKE_BUILD_TYPE=Release")
        .arg(format!(
            "-DMAGCAL_CARGO_TARGET_DIR={}",
            cargo_target.display()
        )));
    run(command(cmake()).arg("--build").arg(&build));
    run(command(cmake())
        .arg("--install")
        .arg(&build)
        .arg("--prefix")
        .arg(&prefix));
    Installed {
        build,
        prefix,
        cargo_target,
    }
}

// --- checking programs -------------------------------------------------------

/// The `NEEDED` entries of an ELF file.
fn needed(file: &Path) -> Vec<String> {
    stdout_of(command("readelf").arg("-d").arg(file))
        .lines()
        .filter(|line| line.contains("(NEEDED)"))
        .filter_map(|line| {
            let start = line.find('[')? + 1;
            let end = line.rfind(']')?;
            Some(line[start..end].to_string())
        })
        .collect()
}

/// The file the dynamic loader maps for `libmagcal.so.<major>` when `exe`
/// starts (what `ldd` prints), canonicalised.
fn loaded_magcal(exe: &Path) -> PathBuf {
    let out = stdout_of(command(exe).env("LD_TRACE_LOADED_OBJECTS", "1"));
    let wanted = format!("{} => ", soname());
    let line = out
        .lines()
        .map(str::trim)
        .find(|line| line.starts_with(&wanted))
        .unwrap_or_else(|| panic!("{} does not load {}:\n{out}", exe.display(), soname()));
    let path = line[wanted.len()..].split(" (").next().unwrap();
    fs::canonicalize(path).unwrap_or_else(|e| panic!("{}: {path}: {e}\n{out}", exe.display()))
}

/// Runs a consumer program and checks that it ran to its end.
fn run_consumer(exe: &Path) {
    let out = run(&mut command(exe));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("magcal consumer ok"),
        "{} printed no success line\n{}",
        exe.display(),
        show(&out)
    );
}

/// `dir/consumer_shared` and `dir/consumer_static`: links as the names say
/// (the shared one loading libmagcal from `lib_dir`), and both run.
fn check_consumers(dir: &Path, lib_dir: &Path) {
    let shared = dir.join("consumer_shared");
    let static_ = dir.join("consumer_static");
    let needs = needed(&shared);
    assert!(
        needs.contains(&soname()),
        "{} needs {needs:?}, not {}",
        shared.display(),
        soname()
    );
    let loaded = loaded_magcal(&shared);
    let lib_dir = fs::canonicalize(lib_dir).unwrap();
    assert!(
        loaded.starts_with(&lib_dir),
        "{} loads {}, not the library in {}",
        shared.display(),
        loaded.display(),
        lib_dir.display()
    );
    let needs = needed(&static_);
    assert!(
        !needs.iter().any(|n| n.starts_with("libmagcal")),
        "{} is linked statically but needs {needs:?}",
        static_.display()
    );
    run_consumer(&shared);
    run_consumer(&static_);
}

/// Configures and builds `tests/cmake_consumer` against `prefix` in a fresh
/// `build`, and runs its programs.
fn cmake_consumer(prefix: &Path, build: &Path) {
    let build = fresh_dir(build);
    run(command(cmake())
        .arg("-S")
        .arg(root().join("tests/cmake_consumer"))
        .arg("-B")
        .arg(&build)
        .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix.display())));
    run(command(cmake()).arg("--build").arg(&build));
    check_consumers(&build, &prefix.join("lib"));
}

/// Builds `tests/pkgconfig_consumer/Makefile` against `prefix` in a fresh
/// `build`, with `PKG_CONFIG_PATH` set to the prefix's only, and runs it.
fn pkgconfig_consumer(prefix: &Path, build: &Path) {
    let build = fresh_dir(build);
    run(command("make")
        .arg("-C")
        .arg(&build)
        .arg("-f")
        .arg(root().join("tests/pkgconfig_consumer/Makefile"))
        .env("PKG_CONFIG_PATH", prefix.join("lib/pkgconfig"))
        .env_remove("PKG_CONFIG_LIBDIR")
        .env_remove("MAKEFLAGS"));
    check_consumers(&build, &prefix.join("lib"));
}

/// Configures, builds and runs `tests/cmake_subdir_consumer`, which builds
/// this source tree as part of itself.
fn subdir_consumer(name: &str, fetchcontent: bool) {
    let installed = installed();
    let build = fresh_dir(&work().join(name));
    run(command(cmake())
        .arg("-S")
        .arg(root().join("tests/cmake_subdir_consumer"))
        .arg("-B")
        .arg(&build)
        .arg("-DCMAKE_BUILD_TYPE=Release")
        .arg(format!(
            "-DMAGCAL_VIA_FETCHCONTENT={}",
            if fetchcontent { "ON" } else { "OFF" }
        ))
        // The install's cargo directory: cargo finds the library up to date.
        .arg(format!(
            "-DMAGCAL_CARGO_TARGET_DIR={}",
            installed.cargo_target.display()
        )));
    run(command(cmake()).arg("--build").arg(&build));
    let lib_dir = if fetchcontent {
        build.join("_deps/magcal-build/lib")
    } else {
        build.join("magcal/lib")
    };
    check_consumers(&build, &lib_dir);
}

// --- the tests ---------------------------------------------------------------

#[test]
fn installs_the_documented_layout() {
    let installed = installed();
    let lib = installed.lib();

    let real = lib.join(shared_file());
    let meta = fs::symlink_metadata(&real).unwrap_or_else(|e| panic!("{}: {e}", real.display()));
    assert!(meta.is_file(), "{} is not a regular file", real.display());
    for (link, target) in [
        (soname(), shared_file()),
        ("libmagcal.so".to_string(), soname()),
    ] {
        let path = lib.join(&link);
        let points_to = fs::read_link(&path)
            .unwrap_or_else(|e| panic!("{} is not a symlink: {e}", path.display()));
        assert_eq!(points_to, Path::new(&target), "{}", path.display());
    }
    for file in [
        "lib/libmagcal.a",
        "lib/pkgconfig/magcal.pc",
        "lib/cmake/magcal/magcalConfig.cmake",
        "lib/cmake/magcal/magcalConfigVersion.cmake",
    ] {
        assert!(
            installed.prefix.join(file).is_file(),
            "{file} not installed"
        );
    }
    // The licences, as they are in the tree.
    for licence in ["LICENSE-MIT", "LICENSE-APACHE"] {
        let copy = installed.prefix.join("share/licenses/magcal").join(licence);
        assert_eq!(
            fs::read(&copy).unwrap_or_else(|e| panic!("{}: {e}", copy.display())),
            fs::read(root().join(licence)).unwrap(),
            "installed {licence} differs from the tree's"
        );
    }
    // The headers, as they are in the tree; the C++ wrapper if there is one.
    for header in ["magcal.h", "magcal.hpp"] {
        let source = root().join("include").join(header);
        let copy = installed.prefix.join("include").join(header);
        if source.exists() {
            assert_eq!(
                fs::read(&copy).unwrap_or_else(|e| panic!("{}: {e}", copy.display())),
                fs::read(&source).unwrap(),
                "installed {header} differs from include/{header}"
            );
        } else {
            assert!(!copy.exists(), "{header} installed but not in include/");
        }
    }
}

#[test]
fn shared_library_has_a_versioned_soname() {
    let installed = installed();
    let expected = format!("Library soname: [{}]", soname());
    let dynamic = stdout_of(
        command("readelf")
            .arg("-d")
            .arg(installed.lib().join(shared_file())),
    );
    assert!(dynamic.contains(&expected), "installed library:\n{dynamic}");

    // The libmagcal.so built for this test run as packagers build it
    // (`cargo rustc --crate-type cdylib -- -C link-arg=-Wl,-soname,...`, in
    // target/<profile>/deps/) has it too, with the libmagcal.so.<major>
    // symlink that programs linked against it need.
    let deps = common::library_dir();
    let deps = deps.as_path();
    let cargo_lib = deps.join("libmagcal.so");
    let dynamic = stdout_of(command("readelf").arg("-d").arg(&cargo_lib));
    assert!(
        dynamic.contains(&expected),
        "{}:\n{dynamic}",
        cargo_lib.display()
    );
    let link = deps.join(soname());
    assert_eq!(
        fs::canonicalize(&link).unwrap_or_else(|e| panic!("{}: {e}", link.display())),
        fs::canonicalize(&cargo_lib).unwrap(),
        "{} does not lead to libmagcal.so",
        link.display()
    );
}

/// The functions `include/magcal.h` declares: a declaration starts a line
/// (comments and defines do not) and names `magcal_...(`.
fn declared_functions() -> BTreeSet<String> {
    let header = fs::read_to_string(root().join("include/magcal.h")).unwrap();
    header
        .lines()
        .filter(|line| !line.is_empty() && !line.starts_with([' ', '\t', '/', '*', '#', '}', '{']))
        .filter_map(|line| {
            let open = line.find('(')?;
            let name_start = line[..open].rfind(|c: char| !(c.is_alphanumeric() || c == '_'))? + 1;
            let name = &line[name_start..open];
            name.starts_with("magcal_").then(|| name.to_string())
        })
        .collect()
}

#[test]
fn exports_only_the_c_api() {
    let installed = installed();
    let listing = stdout_of(
        command("nm")
            .args(["-D", "--defined-only"])
            .arg(installed.lib().join(shared_file())),
    );
    let exported: BTreeSet<String> = listing
        .lines()
        .filter_map(|line| line.split_whitespace().last())
        .map(|name| name.split('@').next().unwrap().to_string())
        .collect();
    let foreign: Vec<&String> = exported
        .iter()
        .filter(|name| !name.starts_with("magcal_"))
        .collect();
    assert!(
        foreign.is_empty(),
        "libmagcal.so exports symbols outside the C API: {foreign:?}\n{listing}"
    );
    let declared = declared_functions();
    assert!(declared.len() >= 10, "header parse found only {declared:?}");
    assert_eq!(
        exported, declared,
        "exported symbols (left) differ from the functions include/magcal.h declares (right)"
    );
}

/// `Libs.private` of the installed magcal.pc, the static target's
/// `INTERFACE_LINK_LIBRARIES` and `pkg-config --static --libs` all carry the
/// system libraries rustc names for a static link of the library.
#[test]
fn static_link_libraries_match_rustc() {
    let installed = installed();
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = run(command(cargo)
        .args([
            "rustc",
            "--release",
            "--lib",
            "--features",
            "capi",
            "--crate-type",
            "staticlib",
        ])
        .arg("--manifest-path")
        .arg(root().join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&installed.cargo_target)
        .args(["--", "--print", "native-static-libs"]));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let marker = "native-static-libs: ";
    let rustc: Vec<&str> = text
        .lines()
        .find_map(|line| line.split_once(marker).map(|(_, libs)| libs))
        .unwrap_or_else(|| panic!("rustc printed no {marker:?} line:\n{text}"))
        .split_whitespace()
        .collect();
    assert!(!rustc.is_empty(), "{text}");

    let pc_path = installed.lib().join("pkgconfig/magcal.pc");
    let pc = fs::read_to_string(&pc_path).unwrap();
    let private: Vec<&str> = pc
        .lines()
        .find_map(|line| line.strip_prefix("Libs.private:"))
        .unwrap_or_else(|| panic!("no Libs.private in {}:\n{pc}", pc_path.display()))
        .split_whitespace()
        .collect();
    assert_eq!(private, rustc, "magcal.pc's Libs.private vs rustc");
    assert!(
        pc.lines().any(|l| l == "prefix=${pcfiledir}/../.."),
        "magcal.pc is not relocatable:\n{pc}"
    );

    let pkg_config = |args: &[&str]| {
        stdout_of(
            command("pkg-config")
                .args(args)
                .arg("magcal")
                .env("PKG_CONFIG_PATH", installed.lib().join("pkgconfig"))
                .env_remove("PKG_CONFIG_LIBDIR"),
        )
    };
    assert_eq!(pkg_config(&["--modversion"]).trim(), VERSION);
    let static_libs = pkg_config(&["--static", "--libs"]);
    let tokens: Vec<&str> = static_libs.split_whitespace().collect();
    let at = tokens
        .iter()
        .position(|t| *t == "-lmagcal")
        .unwrap_or_else(|| panic!("no -lmagcal in {static_libs}"));
    assert_eq!(&tokens[at + 1..], &rustc[..], "pkg-config --static --libs");

    let config =
        fs::read_to_string(installed.lib().join("cmake/magcal/magcalConfig.cmake")).unwrap();
    let wanted = format!("INTERFACE_LINK_LIBRARIES \"{}\"", rustc.join(";"));
    assert!(
        config.contains(&wanted),
        "magcalConfig.cmake lacks {wanted}:\n{config}"
    );
}

#[test]
fn cmake_find_package_consumer() {
    let installed = installed();
    cmake_consumer(&installed.prefix, &work().join("cmake-consumer"));
}

/// magcalConfigVersion.cmake follows the SONAME: `find_package(magcal
/// 0.<minor>)` is satisfied (the consumer test); an older 0.x minor version,
/// whose ABI differs, is not, and neither is 1.0.
#[test]
fn cmake_version_requirement() {
    let installed = installed();
    let older = format!(
        "{MAJOR}.{}",
        MINOR.parse::<u32>().unwrap_or(1).saturating_sub(1)
    );
    for requested in [older.as_str(), "1.0"] {
        let build = fresh_dir(&work().join(format!("cmake-consumer-{requested}")));
        let out = output_of(
            command(cmake())
                .arg("-S")
                .arg(root().join("tests/cmake_consumer"))
                .arg("-B")
                .arg(&build)
                .arg(format!(
                    "-DCMAKE_PREFIX_PATH={}",
                    installed.prefix.display()
                ))
                .arg(format!("-DMAGCAL_REQUIRED_VERSION={requested}")),
        );
        let text = show(&out);
        assert!(
            !out.status.success(),
            "find_package(magcal {requested}) accepted {VERSION}\n{text}"
        );
        // CMake wraps its message: compare with the whitespace collapsed.
        let words = text.split_whitespace().collect::<Vec<_>>().join(" ");
        assert!(
            words.contains(&format!(
                "compatible with requested version \"{requested}\""
            )) && words.contains(&format!("magcalConfig.cmake, version: {VERSION}")),
            "configure failed, but not on the version\n{text}"
        );
    }
}

#[test]
fn pkg_config_consumer() {
    let installed = installed();
    pkgconfig_consumer(&installed.prefix, &work().join("pkgconfig-consumer"));
}

/// A copy of the prefix in another directory works on its own: nothing in
/// it names the original, and the consumers built against the copy load the
/// copy's library.
#[test]
fn relocated_prefix() {
    let installed = installed();
    let moved = fresh_dir(&work().join("relocated/some/other/place")).join("magcal");
    run(command("cp").arg("-a").arg(&installed.prefix).arg(&moved));

    let original = installed.prefix.to_string_lossy().into_owned();
    let mut stack = vec![moved.clone()];
    while let Some(dir) = stack.pop() {
        for entry in fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let meta = fs::symlink_metadata(&path).unwrap();
            if meta.is_dir() {
                stack.push(path);
            } else if meta.is_file() {
                let bytes = fs::read(&path).unwrap();
                assert!(
                    !bytes
                        .windows(original.len())
                        .any(|w| w == original.as_bytes()),
                    "{} names the original prefix {original}",
                    path.display()
                );
            }
        }
    }

    cmake_consumer(&moved, &work().join("relocated-cmake-consumer"));
    pkgconfig_consumer(&moved, &work().join("relocated-pkgconfig-consumer"));
}

#[test]
fn add_subdirectory_consumer() {
    subdir_consumer("subdir-consumer", false);
}

#[test]
fn fetchcontent_consumer() {
    subdir_consumer("fetchcontent-consumer", true);
}

/// `cmake --install --component` installs what packagers split: Runtime
/// (the versioned library and its SONAME link), Development (the rest a
/// build needs) and Licenses; together exactly the full install.
#[test]
fn install_components_split_the_prefix() {
    let installed = installed();
    let mut parts = Vec::new();
    for component in ["Runtime", "Development", "Licenses"] {
        let prefix = fresh_dir(&work().join("components").join(component));
        run(command(cmake())
            .arg("--install")
            .arg(&installed.build)
            .args(["--component", component])
            .arg("--prefix")
            .arg(&prefix));
        parts.push((component, tree(&prefix)));
    }
    let lib = |name: &str| format!("lib/{name}");
    let expect: [(&str, Vec<String>); 3] = [
        ("Runtime", vec![lib(&shared_file()), lib(&soname())]),
        (
            "Development",
            vec![
                "include/magcal.h".into(),
                "include/magcal.hpp".into(),
                lib("libmagcal.a"),
                lib("libmagcal.so"),
                lib("pkgconfig/magcal.pc"),
                lib("cmake/magcal/magcalConfig.cmake"),
                lib("cmake/magcal/magcalConfigVersion.cmake"),
            ],
        ),
        (
            "Licenses",
            vec![
                "share/licenses/magcal/LICENSE-APACHE".into(),
                "share/licenses/magcal/LICENSE-MIT".into(),
            ],
        ),
    ];
    let mut union = BTreeSet::new();
    for ((component, files), (_, wanted)) in parts.iter().zip(expect) {
        let wanted: BTreeSet<String> = wanted
            .into_iter()
            .filter(|f| f != "include/magcal.hpp" || root().join(f).exists())
            .collect();
        assert_eq!(files, &wanted, "component {component}");
        union.extend(files.iter().cloned());
    }
    assert_eq!(
        union,
        tree(&installed.prefix),
        "the components vs the full install"
    );
}

/// `ctest` in the build tree runs the C and C++ test programs and examples.
#[test]
fn ctest_runs_the_c_and_cpp_programs() {
    let installed = installed();
    let out = run(command(ctest())
        .arg("--output-on-failure")
        .current_dir(&installed.build));
    let text = String::from_utf8_lossy(&out.stdout);
    for name in [
        "magcal_c_api",
        "magcal_c_workflow",
        "magcal_cpp_wrapper",
        "magcal_cpp_workflow",
    ] {
        assert!(text.contains(name), "ctest did not run {name}\n{text}");
    }
    // "100% tests passed, 0 tests failed out of 4" (CMake 3) or
    // "100% tests passed out of 4" (CMake 4).
    assert!(
        text.contains("100% tests passed") && text.contains("out of 4"),
        "{text}"
    );
}

/// `-DMAGCAL_CARGO_TARGET=<triple>` (here the host's, spelled out) builds
/// with `cargo --target` and stages that build, from the same cargo target
/// directory as the host build; `--target` in MAGCAL_CARGO_FLAGS is refused.
#[test]
fn cargo_target_option_stages_the_targets_library() {
    let installed = installed();
    let triple = host_triple();
    let build = fresh_dir(&work().join("cross-build"));
    run(command(cmake())
        .arg("-S")
        .arg(root())
        .arg("-B")
        .arg(&build)
        .arg("-DCMAKE_BUILD_TYPE=Release")
        .arg("-DBUILD_TESTING=OFF")
        .arg(format!("-DMAGCAL_CARGO_TARGET={triple}"))
        .arg(format!(
            "-DMAGCAL_CARGO_TARGET_DIR={}",
            installed.cargo_target.display()
        )));
    run(command(cmake()).arg("--build").arg(&build));
    let cargo_out = installed.cargo_target.join(&triple).join("release");
    for (built, staged) in [
        ("libmagcal.so", shared_file()),
        ("libmagcal.a", "libmagcal.a".to_string()),
    ] {
        let built = cargo_out.join(built);
        let staged = build.join("lib").join(staged);
        assert_eq!(
            fs::read(&staged).unwrap_or_else(|e| panic!("{}: {e}", staged.display())),
            fs::read(&built).unwrap_or_else(|e| panic!("{}: {e}", built.display())),
            "{} is not the --target {triple} build",
            staged.display()
        );
    }

    let refused = fresh_dir(&work().join("cross-flags"));
    let out = output_of(
        command(cmake())
            .arg("-S")
            .arg(root())
            .arg("-B")
            .arg(&refused)
            .arg(format!("-DMAGCAL_CARGO_FLAGS=--target;{triple}")),
    );
    let text = show(&out);
    assert!(
        !out.status.success(),
        "--target in MAGCAL_CARGO_FLAGS accepted\n{text}"
    );
    assert!(text.contains("MAGCAL_CARGO_TARGET"), "{text}");
}

/// No author warnings (CMake 4 warns about installing files that are not
/// the unique output of one target).
#[test]
fn configure_prints_no_warnings() {
    installed();
    let build = fresh_dir(&work().join("warnings-build"));
    let out = run(command(cmake())
        .arg("-S")
        .arg(root())
        .arg("-B")
        .arg(&build)
        .arg("-DCMAKE_BUILD_TYPE=Release")
        .arg("-Wdev")
        .arg(format!(
            "-DMAGCAL_CARGO_TARGET_DIR={}",
            installed().cargo_target.display()
        )));
    let text = show(&out);
    assert!(!text.contains("CMake Warning"), "{text}");
}
