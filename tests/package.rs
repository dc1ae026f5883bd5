//! What `cargo package` publishes: the licence files are in the crate, the
//! README shows on crates.io without relative links, and the declared
//! `rust-version` is at least what every locked dependency declares.

use std::path::Path;
use std::process::Command;

mod common;
use common::{manifest_dir, show};

fn cargo() -> Command {
    let mut cmd = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    cmd.current_dir(manifest_dir());
    cmd
}

fn stdout_of(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(out.status.success(), "{cmd:?} failed\n{}", show(&out));
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

#[test]
fn crate_ships_the_licences() {
    // --allow-dirty: the test runs on work trees with uncommitted changes too.
    let listing = stdout_of(cargo().args(["package", "--list", "--allow-dirty", "--offline"]));
    let files: Vec<&str> = listing.lines().collect();
    for wanted in [
        "LICENSE-MIT",
        "LICENSE-APACHE",
        "README.md",
        "Cargo.lock",
        "include/magcal.h",
        "tests/data/broad/README.md",
    ] {
        assert!(
            files.contains(&wanted),
            "`cargo package --list` lacks {wanted}:\n{listing}"
        );
    }
    let mit = std::fs::read_to_string(manifest_dir().join("LICENSE-MIT")).unwrap();
    assert!(mit.contains("Copyright (c) the magcal developers"), "{mit}");
    assert!(mit.contains("Permission is hereby granted, free of charge"));
    let apache = std::fs::read_to_string(manifest_dir().join("LICENSE-APACHE")).unwrap();
    assert!(apache.contains("Version 2.0, January 2004"));
    assert!(apache.contains("END OF TERMS AND CONDITIONS"));
}

/// Links and images in a README shown on crates.io or PyPI: each is absolute
/// (`http...`) or an anchor on the same page.
fn relative_links(text: &str) -> Vec<String> {
    let mut bad = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find("](") {
        let target = &rest[at + 2..];
        let end = target.find(')').unwrap_or(target.len());
        let link = &target[..end];
        if !(link.starts_with("https://") || link.starts_with("http://") || link.starts_with('#')) {
            bad.push(link.to_string());
        }
        rest = &target[end..];
    }
    bad
}

#[test]
fn readmes_have_no_relative_links() {
    assert_eq!(
        relative_links("[a](b.md) ![c](https://x/y.svg) [d](#e)"),
        ["b.md"]
    );
    for readme in ["README.md", "bindings/python/README.md"] {
        let text = std::fs::read_to_string(manifest_dir().join(readme)).unwrap();
        let bad = relative_links(&text);
        assert!(
            bad.is_empty(),
            "{readme} has relative links, broken on crates.io and PyPI: {bad:?}"
        );
    }
}

/// A version "1.89" or "1.89.0" as (major, minor, patch).
fn version(text: &str) -> (u32, u32, u32) {
    let mut parts = text.split('.').map(|p| p.parse::<u32>().unwrap_or(0));
    (
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
    )
}

/// The MSRV claim, as far as it can be checked without older toolchains: no
/// package in Cargo.lock declares a newer `rust-version` than the crate's,
/// and at least one declares exactly it (so it is not set lower than needed
/// silently, nor higher than the dependencies need).
#[test]
fn rust_version_covers_the_locked_dependencies() {
    // The host's packages only (the lock also lists, say, wasm's).
    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    let info = stdout_of(Command::new(rustc).arg("-vV"));
    let host = info
        .lines()
        .find_map(|l| l.strip_prefix("host: "))
        .expect("rustc -vV names the host");
    let json = stdout_of(cargo().args([
        "metadata",
        "--format-version",
        "1",
        "--locked",
        "--filter-platform",
        host,
    ]));
    let ours = env!("CARGO_PKG_RUST_VERSION");
    assert!(!ours.is_empty(), "Cargo.toml sets no rust-version");
    let ours_v = version(ours);
    let metadata: serde_json::Value = serde_json::from_str(&json).expect("cargo metadata JSON");
    let mut newest = (0, 0, 0);
    let mut too_new = Vec::new();
    for package in metadata["packages"].as_array().expect("packages") {
        let name = package["name"].as_str().unwrap_or_default();
        let Some(declared) = package["rust_version"].as_str() else {
            continue;
        };
        let v = version(declared);
        if name != env!("CARGO_PKG_NAME") {
            newest = newest.max(v);
        }
        if v > ours_v {
            too_new.push(format!("{name} needs {declared}"));
        }
    }
    assert!(too_new.is_empty(), "rust-version = {ours}, but {too_new:?}");
    assert_eq!(
        (newest.0, newest.1),
        (ours_v.0, ours_v.1),
        "rust-version = {ours}, but the newest a dependency needs is {newest:?}"
    );
    assert!(Path::new(&manifest_dir().join("Cargo.lock")).is_file());
}

/// A Rust dependent builds the rlib alone: no cdylib or staticlib unless
/// the C library is asked for (`--features capi --crate-type ...`).
#[test]
fn rust_dependents_get_the_rlib_only() {
    let json = stdout_of(cargo().args(["metadata", "--format-version", "1", "--no-deps"]));
    let metadata: serde_json::Value = serde_json::from_str(&json).expect("cargo metadata JSON");
    let package = &metadata["packages"][0];
    let lib = package["targets"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "magcal")
        .expect("the library target, named magcal");
    assert_eq!(lib["crate_types"], serde_json::json!(["rlib"]), "{lib}");
    assert!(
        package["features"]["capi"].is_array(),
        "no capi feature: {}",
        package["features"]
    );
}
