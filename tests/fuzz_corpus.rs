//! The fuzz targets' corpus (`fuzz/corpus/`) and the inputs that once
//! failed (`fuzz/regressions/`), replayed on the stable toolchain with the
//! targets' own checks (`fuzz/checks.rs`), so that `cargo test` keeps every
//! finding fixed. `cargo +nightly fuzz run model_file` (or `c_calls`)
//! searches for more.

use std::fs;
use std::path::{Path, PathBuf};

#[path = "../fuzz/checks.rs"]
mod checks;

/// The files of `fuzz/<dir>/<target>`, sorted.
fn inputs(dir: &str, target: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join(dir)
        .join(target);
    let mut files: Vec<PathBuf> = match fs::read_dir(&root) {
        Ok(entries) => entries.map(|e| e.unwrap().path()).collect(),
        Err(_) => vec![],
    };
    files.retain(|p| p.is_file() && p.file_name().is_some_and(|n| n != ".gitkeep"));
    files.sort();
    files
}

fn replay(target: &str, check: fn(&[u8])) -> usize {
    let mut n = 0;
    for dir in ["corpus", "regressions"] {
        for path in inputs(dir, target) {
            let bytes = fs::read(&path).unwrap();
            let outcome = std::panic::catch_unwind(|| check(&bytes));
            assert!(outcome.is_ok(), "{} fails its check", path.display());
            n += 1;
        }
    }
    n
}

#[test]
fn model_file_corpus_replays() {
    let n = replay("model_file", checks::model_bytes);
    assert!(
        n >= 3,
        "the corpus holds the 0.1.0 model files, found {n} inputs"
    );
    // The corpus's models load: the replay exercises the accepting path.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/model_file");
    for kind in ["network", "harmonic", "paper_network"] {
        let bytes = fs::read(dir.join(format!("v0.1.0-{kind}.json"))).unwrap();
        assert!(magcal::Calibrator::from_bytes(&bytes).is_ok(), "{kind}");
    }
}

#[test]
fn c_calls_corpus_replays() {
    let n = replay("c_calls", checks::c_calls);
    assert!(n >= 3, "found {n} inputs");
}
