//! The command-line example `examples/c/magcal_csv.c`: compiled with the C
//! compiler `cc` finds, linked against the `libmagcal.so` cargo just built
//! (found through an rpath), and run on CSV logs made by the library's own
//! simulator: `train` then `correct` must give accurate headings, in the
//! heading format and in the magnetometer format, and malformed input must
//! be refused with the file, the line number and the documented exit status.
//!
//! Linux only: the link line (rpath) is that of Linux.
#![cfg(target_os = "linux")]

use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

use magcal::sim::Rng;
use magcal::sim::{paper_draw, test_set, SimConfig, SimSample};
use magcal::{wrap_180, wrap_360};

mod common;
use common::*;

/// The tool's exit statuses (see the comment at the top of magcal_csv.c).
const EXIT_LIBRARY: i32 = 1;
const EXIT_DATA: i32 = 2;
const EXIT_USAGE: i32 = 64;

/// The tool, compiled once per test run (the tests share it).
fn tool() -> &'static Path {
    static TOOL: OnceLock<PathBuf> = OnceLock::new();
    TOOL.get_or_init(|| {
        let dir = fresh_dir("csv_tool", "build");
        let exe = dir.join("magcal_csv");
        let mut cmd = compiler(false, &dir);
        cmd.args(C_FLAGS)
            .arg("-I")
            .arg(manifest_dir().join("include"))
            .arg(manifest_dir().join("examples/c/magcal_csv.c"))
            .arg("-o")
            .arg(&exe);
        link_shared(&mut cmd);
        run_compiler(cmd, "examples/c/magcal_csv.c");
        exe
    })
}

/// Runs the tool with `args` in `dir` (so file names in messages are the
/// relative ones given), without LD_LIBRARY_PATH, feeding `stdin`.
fn run_with_stdin(dir: &Path, args: &[&str], stdin: &[u8]) -> Output {
    let mut child = Command::new(tool())
        .args(args)
        .current_dir(dir)
        .env_remove("LD_LIBRARY_PATH")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run magcal_csv: {e}"));
    let mut pipe = child.stdin.take().unwrap();
    // The tool may exit before reading everything (a usage error); a broken
    // pipe is then expected.
    let _ = pipe.write_all(stdin);
    drop(pipe);
    child.wait_with_output().expect("wait for magcal_csv")
}

fn run(dir: &Path, args: &[&str]) -> Output {
    run_with_stdin(dir, args, b"")
}

/// Runs the tool and fails the test unless it exits with 0.
fn run_ok(dir: &Path, args: &[&str]) -> Output {
    let output = run(dir, args);
    assert!(
        output.status.success(),
        "magcal_csv {} failed\n{}",
        args.join(" "),
        show(&output)
    );
    output
}

/// Runs the tool and fails the test unless it exits with `code`; returns stderr.
fn run_fails(dir: &Path, args: &[&str], code: i32) -> String {
    let output = run(dir, args);
    assert_eq!(
        output.status.code(),
        Some(code),
        "magcal_csv {}: expected exit status {code}\n{}",
        args.join(" "),
        show(&output)
    );
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// A CSV output of the tool: its header fields and its rows of numbers.
struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

fn parse_csv(text: &str) -> Csv {
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header line")
        .split(',')
        .map(str::to_owned)
        .collect::<Vec<_>>();
    let rows = lines
        .map(|line| {
            let row: Vec<f64> = line
                .split(',')
                .map(|f| {
                    f.parse()
                        .unwrap_or_else(|e| panic!("{f:?} in {line:?}: {e}"))
                })
                .collect();
            assert_eq!(row.len(), header.len(), "{line:?}");
            row
        })
        .collect();
    Csv { header, rows }
}

fn rms(errors: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = errors.fold((0.0, 0usize), |(s, n), e| (s + e * e, n + 1));
    (sum / n.max(1) as f64).sqrt()
}

/// The value of a "name: value" line of the train report.
fn report_value(stdout: &str, name: &str) -> f64 {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix(name))
        .and_then(|rest| rest.trim_start_matches(':').split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no \"{name}\" in the report:\n{stdout}"))
}

/// Writes a training log of the paper's protocol (12.5 % of it disturbed)
/// in the 2-column format, with a header, comments, blank lines, spaces
/// around fields and some "\r\n" line endings, as a real log might have.
fn write_heading_log(path: &Path, training: &[SimSample]) {
    let mut text = String::from("# compass log, simulated\ncompass_deg, reference_deg\r\n\n");
    for (i, s) in training.iter().enumerate() {
        match i % 4 {
            0 => writeln!(text, "{:.6},{:.6}", s.compass_deg, s.true_deg),
            1 => write!(text, "  {:.6} ,\t{:.6}  \r\n", s.compass_deg, s.true_deg),
            2 => writeln!(text, "{:.6}, {:.6}", s.compass_deg, s.true_deg),
            _ => writeln!(text, "{:e},{:e}", s.compass_deg, s.true_deg),
        }
        .unwrap();
        if i % 100 == 50 {
            text.push_str("\n   # a comment in the middle\n\t\n");
        }
    }
    fs::write(path, text).unwrap();
}

/// Trains a model on draw `seed` of the paper's protocol in `dir`; returns
/// the scenario.
fn train_paper_model(dir: &Path, seed: u64, model: &str) -> magcal::sim::Scenario {
    let scenario = paper_draw(&SimConfig::paper(0.125), seed);
    write_heading_log(&dir.join("train.csv"), &scenario.training);
    let out = run_ok(dir, &["train", "train.csv", model, "--seed", "7"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("read 960 samples (2 columns) from train.csv"),
        "every data line is read, the header, comments and blank lines are not\n{}",
        show(&out)
    );
    assert_eq!(report_value(&stdout, "samples used"), 960.0, "{stdout}");
    for name in [
        "samples rejected",
        "train RMS",
        "noise",
        "max gap",
        "offset",
    ] {
        assert!(report_value(&stdout, name).is_finite(), "{stdout}");
    }
    // The two figures that say whether to trust the calibration: the
    // cross-validated error is a fraction of the uncalibrated compass's
    // (several degrees on the paper's sensors).
    let cv = report_value(&stdout, "CV RMS");
    let uncalibrated = report_value(&stdout, "uncalibrated RMS");
    assert!(
        stdout.contains("(cv_rms_deg:") && stdout.contains("(uncalibrated_rms_deg:"),
        "{stdout}"
    );
    assert!(
        cv > 0.0 && cv < 0.5 * uncalibrated,
        "cv {cv}, uncalibrated {uncalibrated}\n{stdout}"
    );
    assert!(uncalibrated > 2.0, "{stdout}");
    let text = fs::read_to_string(dir.join(model)).expect("the model was saved");
    assert!(text.contains("\"magcal-model\""), "{text}");
    scenario
}

#[test]
fn heading_log_trains_and_corrects_accurately() {
    let dir = fresh_dir("csv_tool", "heading");
    let scenario = train_paper_model(&dir, 1001, "model.json");

    // A fresh noise-free test set, with its reference column.
    let mut rng = Rng::new(77);
    let test = test_set(&scenario.errors, 500, 0.0, &mut rng);
    let mut text = String::from("compass_deg,reference_deg\n");
    for s in &test {
        writeln!(text, "{:.9},{:.9}", s.compass_deg, s.true_deg).unwrap();
    }
    fs::write(dir.join("test.csv"), text).unwrap();
    let out = run_ok(
        &dir,
        &["correct", "model.json", "test.csv", "corrected.csv"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("500 headings with a reference: RMS error before"),
        "{}",
        show(&out)
    );
    assert!(
        out.stdout.is_empty(),
        "the CSV went to the file\n{}",
        show(&out)
    );

    let csv = parse_csv(&fs::read_to_string(dir.join("corrected.csv")).unwrap());
    assert_eq!(
        csv.header,
        [
            "compass_deg",
            "true_deg",
            "reference_deg",
            "error_deg",
            "accuracy_deg"
        ]
    );
    assert_eq!(csv.rows.len(), test.len());
    for (row, s) in csv.rows.iter().zip(&test) {
        assert!((row[0] - s.compass_deg).abs() < 1e-5, "{row:?} {s:?}");
        assert!((0.0..360.0).contains(&row[1]), "{row:?}");
        assert!((row[2] - s.true_deg).abs() < 1e-5, "{row:?} {s:?}");
        assert!(
            wrap_180(row[3] - wrap_180(row[1] - row[2])).abs() < 1e-5,
            "error_deg is true_deg - reference_deg: {row:?}"
        );
    }
    let before = rms(test.iter().map(|s| wrap_180(s.compass_deg - s.true_deg)));
    let after = rms(csv
        .rows
        .iter()
        .zip(&test)
        .map(|(r, s)| wrap_180(r[1] - s.true_deg)));
    eprintln!("heading format: RMS error before {before:.3} deg, after {after:.3} deg");
    assert!(after < 0.8, "corrected RMS {after:.3} deg");
    assert!(
        after < before / 5.0,
        "corrected RMS {after:.3} is not much below the raw {before:.3}"
    );
    // The tool's own before/after summary agrees.
    let summary = |word: &str| -> f64 {
        stderr
            .split(&format!("{word} "))
            .nth(1)
            .and_then(|rest| rest.split(' ').next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no \"{word} <number>\" in {stderr}"))
    };
    assert!(
        (summary("before") - before).abs() < 1e-3,
        "{before}: {stderr}"
    );
    assert!((summary("after") - after).abs() < 1e-3, "{after}: {stderr}");

    // One column, from stdin, to stdout: the same corrections.
    let mut input = String::new();
    for s in &test {
        writeln!(input, "{:.9}", s.compass_deg).unwrap();
    }
    let out = run_with_stdin(&dir, &["correct", "model.json", "-"], input.as_bytes());
    assert!(out.status.success(), "{}", show(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let plain = parse_csv(&stdout);
    assert_eq!(plain.header, ["compass_deg", "true_deg", "accuracy_deg"]);
    assert_eq!(plain.rows.len(), test.len());
    for (p, r) in plain.rows.iter().zip(&csv.rows) {
        assert_eq!(
            p[..2],
            r[..2],
            "same corrections with and without reference"
        );
    }
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("RMS"),
        "no reference, no RMS\n{}",
        show(&out)
    );
}

/// Field of the Earth in the level frame, in microtesla: horizontal and
/// vertical (down) components.
const H: f64 = 20.0;
const Z: f64 = 45.0;

/// A magnetometer reading at heading `psi_deg` with roll and pitch: the
/// level-frame field of a compass with scale factors (1.15, 0.9) and a hard
/// iron of (5, -3) on the horizontal axes, plus `noise`, turned into the
/// body frame (x forward, y right, z down): `m = Rx(roll)^T Ry(pitch)^T h`,
/// which is what magcal's levelling undoes. Returns the reading and the
/// compass heading it must give.
fn mag_reading(psi_deg: f64, roll_deg: f64, pitch_deg: f64, noise: [f64; 3]) -> ([f64; 3], f64) {
    let (s, c) = psi_deg.to_radians().sin_cos();
    let h = [
        1.15 * H * c + 5.0 + noise[0],
        0.9 * -H * s - 3.0 + noise[1],
        Z + noise[2],
    ];
    let (sp, cp) = pitch_deg.to_radians().sin_cos();
    let (sr, cr) = roll_deg.to_radians().sin_cos();
    let v = [cp * h[0] - sp * h[2], h[1], sp * h[0] + cp * h[2]];
    let m = [v[0], cr * v[1] + sr * v[2], -sr * v[1] + cr * v[2]];
    let heading = wrap_360((-h[1]).atan2(h[0]).to_degrees());
    (m, heading)
}

/// Declination: reference (true) heading minus magnetic heading.
const DECLINATION: f64 = 3.5;

#[test]
fn magnetometer_log_trains_and_corrects_accurately() {
    let dir = fresh_dir("csv_tool", "magnetometer");
    let mut rng = Rng::new(2024);

    // One turn, a sample every half degree: level on even samples, tilted
    // (roll up to 20, pitch up to 15 degrees) on odd ones, with noise.
    let mut text = String::from("mx,my,mz,roll_deg,pitch_deg,reference_deg\n");
    for i in 0..720 {
        let psi = 0.5 * i as f64;
        let (roll, pitch) = if i % 2 == 0 {
            (0.0, 0.0)
        } else {
            (rng.range(-20.0, 20.0), rng.range(-15.0, 15.0))
        };
        let noise = [
            0.05 * rng.normal(),
            0.05 * rng.normal(),
            0.05 * rng.normal(),
        ];
        let (m, heading) = mag_reading(psi, roll, pitch, noise);
        // The generator and the library agree on the tilt convention.
        let lib = magcal::compass_heading(m, roll, pitch).unwrap();
        assert!(wrap_180(lib - heading).abs() < 1e-9, "{lib} vs {heading}");
        writeln!(
            text,
            "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
            m[0],
            m[1],
            m[2],
            roll,
            pitch,
            wrap_360(psi + DECLINATION)
        )
        .unwrap();
    }
    fs::write(dir.join("mag.csv"), text).unwrap();
    let out = run_ok(
        &dir,
        &[
            "train",
            "mag.csv",
            "mag-model.json",
            "--hidden",
            "8",
            "--seed",
            "3",
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("read 720 samples (6 columns)"),
        "{}",
        show(&out)
    );

    // Noise-free tilted test readings with a reference column ...
    let mut with_ref = String::from("mx,my,mz,roll_deg,pitch_deg,reference_deg\n");
    let mut without_ref = String::new();
    let mut expected = Vec::new();
    for _ in 0..300 {
        let psi = rng.range(0.0, 360.0);
        let (roll, pitch) = (rng.range(-25.0, 25.0), rng.range(-20.0, 20.0));
        let (m, heading) = mag_reading(psi, roll, pitch, [0.0; 3]);
        let fields = format!(
            "{:.9},{:.9},{:.9},{:.9},{:.9}",
            m[0], m[1], m[2], roll, pitch
        );
        let reference = wrap_360(psi + DECLINATION);
        writeln!(with_ref, "{fields},{reference:.9}").unwrap();
        writeln!(without_ref, "{fields}").unwrap();
        expected.push((heading, reference));
    }
    fs::write(dir.join("mag-test.csv"), with_ref).unwrap();
    fs::write(dir.join("mag-test-noref.csv"), without_ref).unwrap();

    let out = run_ok(&dir, &["correct", "mag-model.json", "mag-test.csv"]);
    let csv = parse_csv(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(
        csv.header,
        [
            "compass_deg",
            "true_deg",
            "reference_deg",
            "error_deg",
            "accuracy_deg"
        ]
    );
    assert_eq!(csv.rows.len(), expected.len());
    for (row, &(heading, reference)) in csv.rows.iter().zip(&expected) {
        // The tool computed the tilt-compensated compass heading.
        assert!(
            wrap_180(row[0] - heading).abs() < 1e-4,
            "compass {} vs {heading}",
            row[0]
        );
        assert!((row[2] - reference).abs() < 1e-5, "{row:?}");
    }
    let before = rms(expected.iter().map(|&(h, r)| wrap_180(h - r)));
    let after = rms(csv
        .rows
        .iter()
        .zip(&expected)
        .map(|(row, &(_, r))| wrap_180(row[1] - r)));
    eprintln!("magnetometer format: RMS error before {before:.3} deg, after {after:.3} deg");
    assert!(after < 0.8, "corrected RMS {after:.3} deg");
    assert!(
        after < before / 5.0,
        "corrected RMS {after:.3} is not much below the raw {before:.3}"
    );

    // ... and the same readings without it: the same two columns.
    let out = run_ok(
        &dir,
        &[
            "correct",
            "mag-model.json",
            "mag-test-noref.csv",
            "noref.csv",
        ],
    );
    assert!(out.stdout.is_empty(), "{}", show(&out));
    let plain = parse_csv(&fs::read_to_string(dir.join("noref.csv")).unwrap());
    assert_eq!(plain.header, ["compass_deg", "true_deg", "accuracy_deg"]);
    assert_eq!(plain.rows.len(), csv.rows.len());
    for (p, r) in plain.rows.iter().zip(&csv.rows) {
        assert_eq!(p[..2], r[..2]);
    }
}

/// The default window holds the whole file, even beyond the library's
/// default of 10000 samples; --max-samples keeps only the newest.
/// A car whose hard iron outweighs the Earth's field: the default (and
/// `--model field`) trains the field model on the magnetometer columns and
/// `correct` calibrates each reading's field; a heading model is refused,
/// naming the field model. Without the reference column, the field model
/// calibrates from the readings' shape to magnetic heading.
#[test]
fn a_field_model_trains_and_corrects_from_the_magnetometer_columns() {
    let dir = fresh_dir("csv_tool", "field");
    let s = magcal::sim::vehicle_draw(&magcal::sim::VehicleConfig::car(3.0, 0.0), 31);
    let write = |name: &str, rows: &[magcal::sim::VehicleSample]| {
        let mut text = String::from("mx,my,mz,roll_deg,pitch_deg,reference_deg\n");
        for x in rows {
            let [mx, my, mz] = x.mag;
            writeln!(
                text,
                "{mx:.9},{my:.9},{mz:.9},{:.9},{:.9},{:.9}",
                x.roll_deg, x.pitch_deg, x.reference_deg
            )
            .unwrap();
        }
        fs::write(dir.join(name), text).unwrap();
    };
    write("car.csv", &s.training);
    write("car-test.csv", &s.test);
    let refused = run_fails(
        &dir,
        &["train", "car.csv", "heading.json", "--model", "network"],
        1,
    );
    assert!(refused.contains("MAGCAL_MODEL_FIELD"), "{refused}");
    let by_default = run_ok(&dir, &["train", "car.csv", "auto.json"]);
    let stdout = String::from_utf8_lossy(&by_default.stdout);
    assert!(stdout.contains("model:            field\n"), "{stdout}");
    run_ok(&dir, &["train", "car.csv", "car.json", "--model", "field"]);
    let out = run_ok(&dir, &["correct", "car.json", "car-test.csv"]);
    let csv = parse_csv(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(csv.rows.len(), 720);
    let err = rms(csv.rows.iter().map(|r| r[3]));
    assert!(err < 0.4, "field model through the CSV tool: {err} deg RMS");
    // Each heading comes with its accuracy: positive, and most errors
    // within it.
    let within = csv
        .rows
        .iter()
        .filter(|r| r[4] > 0.0 && r[3].abs() <= r[4])
        .count();
    assert!(
        within * 2 > csv.rows.len(),
        "{within} of {}",
        csv.rows.len()
    );

    // Without a reference: a level car's readings alone, five columns.
    let level = magcal::sim::vehicle_draw(&magcal::sim::VehicleConfig::car(0.0, 0.0), 32);
    let mut text = String::from("mx,my,mz,roll_deg,pitch_deg\n");
    for x in &level.training {
        let [mx, my, mz] = x.mag;
        writeln!(
            text,
            "{mx:.9},{my:.9},{mz:.9},{:.9},{:.9}",
            x.roll_deg, x.pitch_deg
        )
        .unwrap();
    }
    fs::write(dir.join("free.csv"), text).unwrap();
    write("free-test.csv", &level.test);
    let out = run_ok(&dir, &["train", "free.csv", "free.json"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("hard_soft_iron (without reference"),
        "{stdout}"
    );
    let out = run_ok(&dir, &["correct", "free.json", "free-test.csv"]);
    let errors: Vec<f64> = parse_csv(&String::from_utf8_lossy(&out.stdout))
        .rows
        .iter()
        .map(|r| r[3])
        .collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let spread = rms(errors.iter().map(|e| e - mean));
    // Magnetic heading: off by the declination (14 deg) and the soft
    // iron's rotation, a constant; around it, a fraction of a degree.
    assert!(mean.abs() > 5.0, "no reference, yet offset {mean}");
    assert!(
        spread < 0.3,
        "reference-free through the CSV tool: {spread} deg"
    );
    let bad = run_fails(
        &dir,
        &["train", "car.csv", "x.json", "--model", "magic"],
        64,
    );
    assert!(bad.contains("unknown model"), "{bad}");
}

#[test]
fn whole_file_is_used_by_default() {
    let dir = fresh_dir("csv_tool", "window");
    let errors = paper_draw(&SimConfig::paper(0.0), 5).errors;
    let mut text = String::new();
    let n = 12_000;
    for i in 0..n {
        let truth = 360.0 * i as f64 / n as f64;
        let field = errors.measure(truth, [0.0, 0.0]);
        writeln!(text, "{:.6},{:.6}", errors.compass_of(field), truth).unwrap();
    }
    fs::write(dir.join("big.csv"), text).unwrap();

    let out = run_ok(&dir, &["train", "big.csv", "big.json", "--hidden", "4"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(report_value(&stdout, "samples used"), n as f64, "{stdout}");

    let out = run_ok(
        &dir,
        &[
            "train",
            "big.csv",
            "big.json",
            "--hidden",
            "4",
            "--max-samples",
            "11000",
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(report_value(&stdout, "samples used"), 11_000.0, "{stdout}");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("only the last 11000 of 12000"),
        "{}",
        show(&out)
    );

    // A window of the last 30 samples covers 1 degree: the library refuses.
    let stderr = run_fails(
        &dir,
        &["train", "big.csv", "small.json", "--max-samples", "30"],
        EXIT_LIBRARY,
    );
    assert!(
        stderr.contains("MAGCAL_STATUS_INSUFFICIENT_DATA"),
        "{stderr}"
    );
    assert!(!dir.join("small.json").exists());
}

/// Writes `content` to `name` in `dir`, runs `args`, and checks the exit
/// status 2 and a "name:line: ..." message containing `reason`.
fn check_malformed(dir: &Path, args: &[&str], name: &str, content: &[u8], line: u32, reason: &str) {
    fs::write(dir.join(name), content).unwrap();
    let stderr = run_fails(dir, args, EXIT_DATA);
    let prefix = format!("{name}:{line}: ");
    let message = stderr
        .lines()
        .find(|l| l.starts_with(&prefix))
        .unwrap_or_else(|| {
            panic!(
                "{:?}: expected a message starting with {prefix:?}\n{stderr}",
                String::from_utf8_lossy(content)
            )
        });
    assert!(
        message.contains(reason),
        "{:?}: expected {reason:?} in {message:?}",
        String::from_utf8_lossy(content)
    );
    assert!(!stderr.contains('\r'), "{stderr:?}");
}

#[test]
fn malformed_training_lines_are_rejected_with_their_line_number() {
    let dir = fresh_dir("csv_tool", "malformed-train");
    let long_line = format!("{},5\n", "1".repeat(2000));
    let cases: &[(&[u8], u32, &str)] = &[
        // Header, comment and blank lines count as lines.
        (
            b"compass_deg,reference_deg\n10,20\n# comment\n\n30,40,50\n",
            5,
            "expected 2 fields like the first data line (line 2), got 3",
        ),
        (b"10,20\n30,abc\n", 2, "field 2 (\"abc\") is not a number"),
        (
            b"10,20\n20,30\nnan,5\n",
            3,
            "field 1 (\"nan\") is not a finite number",
        ),
        (b"10,inf\n", 1, "field 2 (\"inf\") is not a finite number"),
        (b"10,20\n-INF,3\n", 2, "is not a finite number"),
        (b"10,20\n1e999,3\n", 2, "is not a finite number"),
        (
            b"10,20\n12.5x,3\n",
            2,
            "field 1 (\"12.5x\") is not a number",
        ),
        (b"10,20\n12 5,3\n", 2, "is not a number"),
        (b"10,\n", 1, "field 2 is empty"),
        (b"10,20\n,20\n", 2, "field 1 is empty"),
        (b"a,b\n1,2\nc,d\n", 3, "field 1 (\"c\") is not a number"),
        (b"1,2,3\n", 1, "expected 2, 5 or 6 fields, got 3"),
        (b"1\n", 1, "expected 2, 5 or 6 fields, got 1"),
        (b"1,2\n1,2,3,4,5,6\n", 2, "expected 2 fields"),
        (
            b"a,b\r\n1,2\r\n3,x\r\n",
            3,
            "field 2 (\"x\") is not a number",
        ),
        (long_line.as_bytes(), 1, "longer than 1024 characters"),
        (b"1,2\n3,4\0,5\n", 2, "NUL"),
        // The library refuses the reading: the line is still named.
        (b"1,0,0,0,95,10\n", 1, "MAGCAL_STATUS_INVALID_ARGUMENT"),
        (b"0,0,1,0,0,10\n", 1, "MAGCAL_STATUS_INVALID_ARGUMENT"),
    ];
    for &(content, line, reason) in cases {
        check_malformed(
            &dir,
            &["train", "bad.csv", "model.json"],
            "bad.csv",
            content,
            line,
            reason,
        );
        assert!(!dir.join("model.json").exists(), "no model from bad data");
    }
}

#[test]
fn malformed_correction_lines_are_rejected_with_their_line_number() {
    let dir = fresh_dir("csv_tool", "malformed-correct");
    train_paper_model(&dir, 1002, "model.json");
    let cases: &[(&[u8], u32, &str)] = &[
        (
            b"compass_deg\n10\n20,30,40\n",
            3,
            "expected 1 field like the first data line (line 2), got 3",
        ),
        (b"10,1,2\n", 1, "expected 1, 2, 5 or 6 fields, got 3"),
        (b"1,2,3,4,5,6,7\n", 1, "expected 1, 2, 5 or 6 fields, got 7"),
        (b"# c\n\n10\nnan\n", 4, "not a finite number"),
        (
            b"10,20\n30,north\n",
            2,
            "field 2 (\"north\") is not a number",
        ),
        (b"1,0,0,0,-91\n", 1, "pitch"),
    ];
    for &(content, line, reason) in cases {
        // The output file is not created when the input is bad.
        check_malformed(
            &dir,
            &["correct", "model.json", "bad.csv", "out.csv"],
            "bad.csv",
            content,
            line,
            reason,
        );
        assert!(!dir.join("out.csv").exists());
    }

    // A file with only a header, comments and blank lines: only the header.
    fs::write(dir.join("empty.csv"), "compass_deg\n# nothing yet\n\n").unwrap();
    let out = run_ok(&dir, &["correct", "model.json", "empty.csv"]);
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        "compass_deg,true_deg,accuracy_deg\n"
    );
}

#[test]
fn library_errors_exit_with_1_and_the_status_name() {
    let dir = fresh_dir("csv_tool", "library-errors");

    // Ten samples are far too few for 12 hidden neurons.
    let mut text = String::from("compass_deg,reference_deg\n");
    for i in 0..10 {
        writeln!(text, "{},{}", 36 * i + 3, 36 * i).unwrap();
    }
    fs::write(dir.join("few.csv"), text).unwrap();
    let stderr = run_fails(&dir, &["train", "few.csv", "model.json"], EXIT_LIBRARY);
    assert!(
        stderr.contains("MAGCAL_STATUS_INSUFFICIENT_DATA"),
        "{stderr}"
    );
    assert!(
        stderr.contains("10 samples"),
        "the library's message: {stderr}"
    );
    assert!(!dir.join("model.json").exists());

    // An empty file: no samples at all.
    fs::write(dir.join("none.csv"), "# empty\n").unwrap();
    let stderr = run_fails(&dir, &["train", "none.csv", "model.json"], EXIT_LIBRARY);
    assert!(
        stderr.contains("MAGCAL_STATUS_INSUFFICIENT_DATA"),
        "{stderr}"
    );

    // A configuration the library refuses.
    let stderr = run_fails(
        &dir,
        &["train", "few.csv", "model.json", "--hidden", "0"],
        EXIT_LIBRARY,
    );
    assert!(
        stderr.contains("MAGCAL_STATUS_INVALID_ARGUMENT"),
        "{stderr}"
    );

    // Missing files are named with the reason.
    let stderr = run_fails(&dir, &["train", "missing.csv", "model.json"], EXIT_LIBRARY);
    assert!(
        stderr.contains("cannot open missing.csv: No such file or directory"),
        "{stderr}"
    );
    let stderr = run_fails(&dir, &["correct", "missing.json", "few.csv"], EXIT_LIBRARY);
    assert!(
        stderr.contains("missing.json") && stderr.contains("MAGCAL_STATUS_IO"),
        "{stderr}"
    );
    fs::write(dir.join("not-a-model.json"), "{\"hello\": 1}").unwrap();
    let stderr = run_fails(
        &dir,
        &["correct", "not-a-model.json", "few.csv"],
        EXIT_LIBRARY,
    );
    assert!(stderr.contains("MAGCAL_STATUS_FORMAT"), "{stderr}");

    train_paper_model(&dir, 1003, "model.json");
    let stderr = run_fails(
        &dir,
        &["correct", "model.json", "missing.csv"],
        EXIT_LIBRARY,
    );
    assert!(
        stderr.contains("cannot open missing.csv: No such file or directory"),
        "{stderr}"
    );
    let stderr = run_fails(
        &dir,
        &["correct", "model.json", "few.csv", "no-such-dir/out.csv"],
        EXIT_LIBRARY,
    );
    assert!(
        stderr.contains("cannot create no-such-dir/out.csv"),
        "{stderr}"
    );
    let stderr = run_fails(
        &dir,
        &["train", "train.csv", "no-such-dir/m.json"],
        EXIT_LIBRARY,
    );
    assert!(stderr.contains("MAGCAL_STATUS_IO"), "{stderr}");
}

#[test]
fn wrong_usage_exits_with_64() {
    let dir = fresh_dir("csv_tool", "usage");
    let cases: &[&[&str]] = &[
        &[],
        &["frobnicate"],
        &["train"],
        &["train", "samples.csv"],
        &["train", "samples.csv", "model.json", "extra"],
        &["train", "samples.csv", "model.json", "--hidden"],
        &["train", "samples.csv", "model.json", "--hidden", "twelve"],
        &["train", "samples.csv", "model.json", "--seed", "-1"],
        &["train", "samples.csv", "model.json", "--max-samples", "1e6"],
        &[
            "train",
            "samples.csv",
            "model.json",
            "--max-samples",
            "4294967296",
        ],
        &["train", "samples.csv", "model.json", "--bogus"],
        &[
            "train",
            "samples.csv",
            "model.json",
            "--keep-per-sector",
            "-3",
        ],
        &["correct"],
        &["correct", "model.json"],
        &["correct", "model.json", "in.csv", "out.csv", "extra"],
        &["correct", "model.json", "in.csv", "--seed", "1"],
    ];
    for args in cases {
        let stderr = run_fails(&dir, args, EXIT_USAGE);
        assert!(stderr.contains("usage:"), "{args:?}\n{stderr}");
        assert!(stderr.starts_with("magcal_csv: "), "{args:?}\n{stderr}");
    }
    let out = run_ok(&dir, &["--help"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("magcal_csv train") && stdout.contains("magcal_csv correct"));
}

/// `train --export-c FILE.h` writes the model's C export (issue 23), its
/// prefix the file's stem, the same text the library gives the saved model.
#[test]
fn train_exports_the_model_as_c() {
    let dir = fresh_dir("csv_tool", "export_c");
    let scenario = paper_draw(&SimConfig::paper(0.125), 4);
    write_heading_log(&dir.join("train.csv"), &scenario.training);
    run_ok(
        &dir,
        &[
            "train",
            "train.csv",
            "model.json",
            "--export-c",
            "compass.h",
        ],
    );
    let header = fs::read_to_string(dir.join("compass.h")).unwrap();
    let cal = magcal::Calibrator::load(dir.join("model.json")).unwrap();
    let want = cal
        .model()
        .unwrap()
        .export_c("compass", cal.report().unwrap())
        .unwrap();
    assert!(
        header == want,
        "the tool's export differs from the library's"
    );
    let err = run_fails(
        &dir,
        &["train", "train.csv", "m2.json", "--export-c", "9lives.h"],
        EXIT_LIBRARY,
    );
    assert!(err.contains("C identifier"), "{err}");
    run_fails(
        &dir,
        &["train", "train.csv", "m3.json", "--export-c"],
        EXIT_USAGE,
    );
}

#[test]
fn auxiliary_inputs_are_columns_named_with_aux() {
    let dir = fresh_dir("csv_tool", "aux");
    let cfg = magcal::sim::CurrentsConfig::electric_car(1.0);
    let s = magcal::sim::currents_draw(&cfg, 33);
    // The current between the field's columns: found by its name.
    let write = |name: &str, rows: &[magcal::sim::CurrentSample]| {
        let mut text = String::from("mx,amps,my,mz,roll_deg,pitch_deg,reference_deg\n");
        for x in rows {
            let v = &x.sample;
            let [mx, my, mz] = v.mag;
            writeln!(
                text,
                "{mx:.9},{:.6},{my:.9},{mz:.9},{:.9},{:.9},{:.9}",
                x.aux[0], v.roll_deg, v.pitch_deg, v.reference_deg
            )
            .unwrap();
        }
        fs::write(dir.join(name), text).unwrap();
    };
    write("ecar.csv", &s.training);
    write("ecar-test.csv", &s.test);
    let out = run_ok(&dir, &["train", "ecar.csv", "ecar.json", "--aux", "amps"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("aux amps          fitted"), "{stdout}");
    let out = run_ok(
        &dir,
        &["correct", "ecar.json", "ecar-test.csv", "--aux", "amps"],
    );
    let csv = parse_csv(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(csv.rows.len(), 720);
    let compensated = rms(csv.rows.iter().map(|r| r[3]));
    assert!(compensated < 0.5, "{compensated} deg RMS");
    let bad = run_fails(&dir, &["train", "ecar.csv", "x.json", "--aux", "volts"], 2);
    assert!(bad.contains("no column of that name"), "{bad}");
    let refused = run_fails(&dir, &["correct", "ecar.json", "ecar-test.csv"], 2);
    assert!(refused.contains("expected"), "{refused}");
}
