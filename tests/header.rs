//! The committed `include/magcal.h` must be exactly what cbindgen makes from
//! the code, and its version macros must match Cargo.toml.
//! Regenerate with `MAGCAL_BLESS=1 cargo test --test header`.

use std::path::Path;

fn generate() -> String {
    let root = env!("CARGO_MANIFEST_DIR");
    let config = cbindgen::Config::from_file(Path::new(root).join("cbindgen.toml"))
        .expect("read cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_crate(root)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header");
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).expect("header is UTF-8")
}

#[test]
fn committed_header_matches_the_code() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("include/magcal.h");
    let fresh = generate();
    if std::env::var_os("MAGCAL_BLESS").is_some() {
        std::fs::write(&path, &fresh).expect("write include/magcal.h");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == fresh,
        "include/magcal.h is out of date with src/ffi; regenerate it with \
         `MAGCAL_BLESS=1 cargo test --test header` and commit it"
    );
}

#[test]
fn only_magcal_names_reach_the_header() {
    let header = generate();
    for line in header.lines().filter(|l| l.starts_with("#define ")) {
        let name = line.split_whitespace().nth(1).unwrap();
        assert!(
            name.starts_with("MAGCAL_"),
            "{name} leaked into the header: add it to [export] exclude in cbindgen.toml"
        );
    }
    let is_prototype =
        |l: &&str| l.contains('(') && l.starts_with(|c: char| c.is_ascii_alphabetic());
    for line in header.lines().filter(is_prototype) {
        if let Some(name) = line
            .split('(')
            .next()
            .and_then(|s| s.split_whitespace().last())
        {
            let name = name.trim_start_matches('*');
            assert!(
                name.starts_with("magcal_"),
                "function {name} is not magcal_*"
            );
        }
    }
}

#[test]
fn version_macros_match_cargo_toml() {
    let header =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("include/magcal.h"))
            .unwrap();
    for (name, value) in [
        ("MAGCAL_VERSION_MAJOR", env!("CARGO_PKG_VERSION_MAJOR")),
        ("MAGCAL_VERSION_MINOR", env!("CARGO_PKG_VERSION_MINOR")),
        ("MAGCAL_VERSION_PATCH", env!("CARGO_PKG_VERSION_PATCH")),
    ] {
        let line = format!("#define {name} {value}\n");
        assert!(header.contains(&line), "header lacks `{}`", line.trim());
    }
    // SAFETY: magcal_version returns a static NUL-terminated string.
    let version = unsafe { std::ffi::CStr::from_ptr(magcal::ffi::magcal_version()) };
    assert_eq!(version.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
}
