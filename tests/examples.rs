//! `cargo run --example broad` works on a fresh clone: it reads the trials
//! the repository ships (`tests/data/broad`), or a directory given as its
//! argument, and names a missing directory in its error.

use std::path::Path;
use std::process::{Command, Output};

mod common;
use common::{manifest_dir, show};

/// `cargo run --example broad -- args` in the dev profile (this test's own),
/// from a working directory outside the repository.
fn broad(args: &[&Path]) -> Output {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    Command::new(cargo)
        .args(["run", "--quiet", "--example", "broad", "--manifest-path"])
        .arg(manifest_dir().join("Cargo.toml"))
        .arg("--")
        .args(args)
        .current_dir(std::env::temp_dir())
        .output()
        .expect("cannot run cargo")
}

#[test]
fn broad_example_reads_the_shipped_trials() {
    let out = broad(&[]);
    assert!(out.status.success(), "{}", show(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("07_undisturbed_fast_rotation_B")
            && stdout.contains("32_disturbed_attached_magnet_1cm"),
        "{}",
        show(&out)
    );
}

#[test]
fn broad_example_names_a_missing_directory() {
    let missing = std::env::temp_dir().join("magcal-no-such-broad-dir");
    let out = broad(&[&missing]);
    assert!(!out.status.success(), "{}", show(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&missing.display().to_string()),
        "the error does not name {}\n{}",
        missing.display(),
        show(&out)
    );
}

/// The lines of the table printed under `<!-- printed by: COMMAND -->` in
/// the guide page `page`, up to `<!-- end of printed table -->`.
fn printed_table(page: &str, command: &str) -> Vec<String> {
    let text = std::fs::read_to_string(manifest_dir().join(page)).unwrap();
    let marker = format!("<!-- printed by: {command} -->\n");
    let block = text
        .split_once(&marker)
        .and_then(|(_, rest)| rest.split_once("<!-- end of printed table -->"))
        .unwrap_or_else(|| panic!("{page} has no table printed by {command:?}"))
        .0;
    block.lines().map(str::to_string).collect()
}

/// The markdown tables in `stdout`: each a run of lines starting with `|`.
fn tables(stdout: &str) -> Vec<Vec<String>> {
    let mut found: Vec<Vec<String>> = Vec::new();
    let mut in_table = false;
    for line in stdout.lines() {
        if line.starts_with('|') {
            if !in_table {
                found.push(Vec::new());
            }
            found.last_mut().unwrap().push(line.to_string());
        }
        in_table = line.starts_with('|');
    }
    found
}

/// `cargo run --example real OUT_DIR --markdown`: the field model on the
/// shipped real recordings, side by side with heading-only calibration, and
/// its figure; the table it prints is the one docs/field.md shows.
#[test]
fn real_example_compares_the_models_on_the_shipped_recordings() {
    let out_dir = std::env::temp_dir().join(format!("magcal-real-example-{}", std::process::id()));
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Command::new(cargo)
        .args(["run", "--quiet", "--example", "real", "--manifest-path"])
        .arg(manifest_dir().join("Cargo.toml"))
        .arg("--")
        .arg(&out_dir)
        .arg("--markdown")
        .current_dir(std::env::temp_dir())
        .output()
        .expect("cannot run cargo");
    assert!(out.status.success(), "{}", show(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let table: Vec<String> = stdout
        .lines()
        .filter(|l| l.starts_with('|'))
        .map(str::to_string)
        .collect();
    let car: Vec<&str> = table
        .iter()
        .find(|l| l.starts_with("| car circles"))
        .unwrap_or_else(|| panic!("no car row\n{stdout}"))
        .split('|')
        .map(str::trim)
        .collect();
    // | recording | compass | heading model | field fit alone | field fit + network | cv |
    assert!(car[3].contains("refused: hard iron"), "{car:?}");
    let field_plus_net: f64 = car[5].parse().unwrap();
    assert!(field_plus_net < 2.8, "{car:?}");
    assert_eq!(
        table,
        printed_table(
            "docs/field.md",
            "cargo run --release --example real -- --markdown"
        ),
        "docs/field.md shows another table than the example prints: paste the example's"
    );
    let figure = out_dir.join("real_car_heading_error.svg");
    assert!(
        std::fs::metadata(&figure).is_ok_and(|m| m.len() > 1000),
        "{}",
        figure.display()
    );
    let _ = std::fs::remove_dir_all(&out_dir);
}

/// `cargo run --example calibrate_sim -- --markdown`, the main job: the
/// paper's compass's table is the one docs/heading.md shows and the car's
/// the one docs/field.md shows, the calibration brings the compass's noisy
/// RMS near its floor, and the field model calibrates the car.
#[test]
fn calibrate_sim_prints_the_tables_docs_heading_and_field_show() {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "run",
            "--quiet",
            "--example",
            "calibrate_sim",
            "--manifest-path",
        ])
        .arg(manifest_dir().join("Cargo.toml"))
        .args(["--", "--markdown"])
        .current_dir(std::env::temp_dir())
        .output()
        .expect("cannot run cargo");
    assert!(out.status.success(), "{}", show(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let tables = tables(&stdout);
    assert_eq!(tables.len(), 2, "{stdout}");
    let command = "cargo run --release --example calibrate_sim -- --markdown";
    assert_eq!(tables[0].len(), 6, "{stdout}");
    assert_eq!(
        tables[0],
        printed_table("docs/heading.md", command),
        "docs/heading.md shows another table than the example prints: paste the example's"
    );
    assert_eq!(
        tables[1],
        printed_table("docs/field.md", command),
        "docs/field.md shows another table than the example prints: paste the example's"
    );
    // The car: the compass alone is far off (hard iron three times the
    // field), the field model within a degree.
    let cells =
        |row: &str| -> Vec<String> { row.split('|').map(|c| c.trim().to_string()).collect() };
    let error = tables[1]
        .iter()
        .find(|r| r.starts_with("| heading error, RMS"))
        .map(|r| cells(r))
        .unwrap_or_else(|| panic!("no heading error row: {stdout}"));
    let before: f64 = error[2].parse().unwrap();
    let after: f64 = error[3].parse().unwrap();
    assert!(
        before > 10.0 && after < 1.0,
        "car: {before} before, {after} after"
    );
}

/// `cargo run --example paper_tables -- --markdown`: the three tables it
/// ends with are the ones docs/heading.md shows. Ignored by default: the
/// example takes 30 s to a minute here in the test profile; run it with
/// `cargo test --test examples -- --ignored paper_tables`. The rows of the
/// paper's literal least-squares network are left out of the comparison:
/// that fit moves with the last bits of the arithmetic (another CPU),
/// where magcal's rows do not.
#[test]
#[ignore]
fn paper_tables_prints_the_tables_docs_heading_md_shows() {
    let out_dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("paper_tables_figures");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "run",
            "--quiet",
            "--example",
            "paper_tables",
            "--manifest-path",
        ])
        .arg(manifest_dir().join("Cargo.toml"))
        .arg("--")
        .arg(&out_dir)
        .arg("--markdown")
        .current_dir(std::env::temp_dir())
        .output()
        .expect("cannot run cargo");
    assert!(out.status.success(), "{}", show(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let printed = tables(&stdout);
    assert_eq!(printed.len(), 3, "{stdout}");
    let stable = |rows: &[String]| -> Vec<String> {
        rows.iter()
            .filter(|r| !r.contains("paper's 1-12-1 net"))
            .cloned()
            .collect()
    };
    for (i, table) in printed.iter().enumerate() {
        let page = printed_table(
            "docs/heading.md",
            &format!(
                "cargo run --release --example paper_tables -- --markdown (table {} of 3)",
                i + 1
            ),
        );
        assert_eq!(
            stable(table),
            stable(&page),
            "docs/heading.md's table {} is not what the example prints: paste the example's",
            i + 1
        );
    }
}

/// `cargo run --example benchmark -- --quick --no-python`: the runner
/// builds the C library and the C benchmark, runs them beside the Rust API,
/// and prints every section (Python is left out: its venv belongs to
/// tests/python_bindings.rs, which runs the Python benchmark itself).
#[test]
fn benchmark_example_runs_quick() {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "run",
            "--quiet",
            "--example",
            "benchmark",
            "--manifest-path",
        ])
        .arg(manifest_dir().join("Cargo.toml"))
        .args(["--", "--quick", "--no-python"])
        .current_dir(std::env::temp_dir())
        .output()
        .expect("cannot run cargo");
    assert!(out.status.success(), "{}", show(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    for what in [
        "== Rust API ==",
        "Calibrator::correct_batch, n = 1024",
        "== C, through libmagcal.so",
        "magcal_correct_batch, n = 1024",
        "benchmark done",
    ] {
        assert!(stdout.contains(what), "no {what:?}\n{}", show(&out));
    }
}

/// `cargo run --example online OUT_DIR`: the prequential replay of an hour's
/// drive prints its table and writes its figure.
#[test]
fn online_example_replays_a_drive() {
    let out_dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("online_example");
    let _ = std::fs::remove_dir_all(&out_dir);
    let out = Command::new(env!("CARGO"))
        .args(["run", "--quiet", "--example", "online", "--manifest-path"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml"))
        .arg("--")
        .arg(&out_dir)
        .output()
        .expect("cargo run");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for line in [
        "| median error before the step (steady level) |",
        "| median error during the reference dropouts |",
        "| errors within the reported accuracy |",
        "| signature change found | at the ",
        // No passing disturbance (nor the drift) taken for a change.
        "| changes found away from the step (disturbances taken for a change) | 0 |",
    ] {
        assert!(stdout.contains(line), "{line}\n{stdout}");
    }
    // The figures in a row, in the order printed.
    let figures = |row: &str| -> Vec<f64> {
        let line = stdout
            .lines()
            .find(|l| l.starts_with(row))
            .unwrap_or_else(|| panic!("no row {row}\n{stdout}"));
        line[row.len()..]
            .split(|c: char| !(c.is_ascii_digit() || c == '.'))
            .filter_map(|w| w.parse().ok())
            .collect()
    };
    // Issue 13's targets, from scratch and with warm starts (a column
    // each): after the refit, no worse than the new regime fitted alone
    // plus 0.2 degrees, also while the window still holds the old regime;
    // back within 1 degree of the steady level within a turn (150 s) of
    // the step.
    for row in [
        "| median error after the refit that found the change, new regime fitted alone |",
        "| the same over the first 600 s after the step |",
    ] {
        let f = figures(row);
        assert!(
            f.len() == 4 && f[0] <= f[1] + 0.2 && f[2] <= f[3] + 0.2,
            "{row} {f:?}\n{stdout}"
        );
    }
    // "146 s (1.0 turns) | 146 s (1.0 turns)"
    let back = figures("| back within 1 deg of the steady level after the step |");
    assert!(
        back.len() == 4 && back[0] <= 150.0 && back[2] <= 150.0,
        "{back:?}\n{stdout}"
    );
    // Both refit times measured: the 600-sample window and 40 Hz's 24 000.
    assert_eq!(
        figures("| refit of a 600-sample window, median, largest |").len(),
        4
    );
    assert_eq!(
        figures("| refit of ten minutes at 40 Hz (24000 samples), median |").len(),
        2
    );
    assert!(out_dir.join("online_heading_error.svg").is_file());
    // docs/online.md shows the table as printed, less the refit times
    // (which depend on the machine).
    let hour: Vec<String> = tables(&stdout)[0]
        .iter()
        .filter(|l| !l.starts_with("| refit of"))
        .cloned()
        .collect();
    assert_eq!(
        hour,
        printed_table("docs/online.md", "cargo run --release --example online"),
        "docs/online.md shows another table than the example prints: paste the example's"
    );
}

/// `cargo run --example online -- OUT_DIR --broad`: BROAD's magnet trials
/// replayed the same way; the magnet's removal is found, and placed, in
/// the trials whose magnet moves the heading most.
#[test]
fn online_example_replays_the_broad_magnet_trials() {
    let out_dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("online_example_broad");
    let out = Command::new(env!("CARGO"))
        .args(["run", "--quiet", "--example", "online", "--manifest-path"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml"))
        .arg("--")
        .arg(&out_dir)
        .arg("--broad")
        .output()
        .expect("cargo run");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for trial in ["32", "33", "34"] {
        let row = stdout
            .lines()
            .find(|l| l.starts_with(&format!("| {trial} |")))
            .unwrap_or_else(|| panic!("no row for trial {trial}\n{stdout}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        // | trial | deviation | RMS, p90 | within | medians | removed at |
        // could calibrate from | change found | ...
        let seconds = |cell: &str| -> f64 { cell.trim_end_matches(" s").parse().unwrap() };
        let removed = seconds(cells[6]);
        let after = |key: &str| -> f64 {
            cells[8]
                .split(key)
                .nth(1)
                .and_then(|f| f.split(" s").next())
                .and_then(|f| f.parse().ok())
                .unwrap_or_else(|| panic!("removal not found: {row}"))
        };
        // Placed within 2 s, and found at the first refit at which the
        // magnet-free samples alone calibrate, or at the next (the change
        // search needs both regimes to fix a model; the newest alone may
        // calibrate a refit sooner).
        assert!((after("from ") - removed).abs() < 2.0, "{row}");
        let lag = after("at the ") - seconds(cells[7]);
        assert!((-0.01..5.1).contains(&lag), "{row}");
    }
    // The BROAD table, the run's second, is the one docs/online.md shows.
    assert_eq!(
        tables(&stdout).get(1),
        Some(&printed_table(
            "docs/online.md",
            "cargo run --release --example online -- --broad"
        )),
        "docs/online.md shows another table than the example prints: paste the example's"
    );
}

/// `cargo run --example realtime -- --quick`: corrections beside
/// trainings and adds with background refits run, every answer a model's
/// (the example exits with 1 otherwise), every section printed.
#[test]
fn realtime_example_runs_quick() {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Command::new(cargo)
        .args(["run", "--quiet", "--example", "realtime", "--manifest-path"])
        .arg(manifest_dir().join("Cargo.toml"))
        .args(["--", "--quick"])
        .current_dir(std::env::temp_dir())
        .output()
        .expect("cannot run cargo");
    assert!(out.status.success(), "{}", show(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    for what in [
        "| no training, 1 kHz |",
        "| 24000 samples, flat out |",
        "| 1200 samples, 1 kHz |",
        "| cold 16-page read, 1 kHz (no library call) |",
        "| 1200, refit/40, flat out |",
        "\n0 answers no model's\n",
    ] {
        assert!(stdout.contains(what), "no {what:?}\n{}", show(&out));
    }
    assert!(
        !stdout.contains("answers were no model's"),
        "{}",
        show(&out)
    );
}
