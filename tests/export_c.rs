//! The C export (issue 23): `TrainedModel::export_c` and `magcal_export_c`.
//!
//! Every model kind is trained on the simulator, exported, and the header
//! compiled into a program that corrects the whole circle of compass
//! headings and 10 000 readings at the attitudes the model was trained on
//! (plus readings that must fail). The program runs and its headings and
//! accuracies are compared with the library's: within 1e-6 degrees in the
//! double form, 0.01 in the float form. On the host with the C compiler
//! `cc` finds, as C99 and C++17 with `-Wdouble-promotion -Wconversion`
//! warnings as errors (and with clang where installed); and where
//! `arm-none-eabi-gcc` and `qemu-system-arm` are installed (`.ci/run`
//! installs them), bare metal on a Cortex-M4F (float form) and a Cortex-M7
//! (double form) under QEMU with semihosting, where the float field
//! model's flash, static RAM and stack are checked against the issue's
//! targets too. The figures themselves come from `examples/export_c.rs`.
#![cfg(target_os = "linux")]

use std::ffi::CStr;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use magcal::sim::{
    drive_draw, paper_draw, vehicle_draw, DriveConfig, Route, SimConfig, VehicleConfig,
};
use magcal::{wrap_180, Calibrator, Config, FieldVariant, ModelKind};

mod common;
use common::*;

/// The warnings the issue names, as errors.
const WARNINGS: &[&str] = &[
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-Wdouble-promotion",
    "-Wconversion",
];

/// Readings each program corrects (the issue's 10 000), and compass
/// headings round the circle (and beyond it).
const READINGS: usize = 10_000;
const HEADINGS: usize = 10_000;

/// A trained model and what its programs correct.
struct Case {
    name: &'static str,
    cal: Calibrator,
    compass: Vec<f64>,
    /// `[mx, my, mz, roll_deg, pitch_deg]`.
    readings: Vec<[f64; 5]>,
}

/// Compass headings: the circle and a turn either side, and the edges.
fn headings() -> Vec<f64> {
    let mut h: Vec<f64> = (0..HEADINGS)
        .map(|k| -360.0 + 1080.0 * k as f64 / HEADINGS as f64 + 0.0123)
        .collect();
    h.extend([
        0.0,
        -0.0,
        359.999_999,
        360.0,
        720.0,
        1e6 + 0.5,
        -1e6 - 0.25,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ]);
    h
}

/// `READINGS` readings cycled from `training` (the attitudes the model was
/// trained on), then readings that must fail and edge cases.
fn readings(training: &[[f64; 5]]) -> Vec<[f64; 5]> {
    let mut r: Vec<[f64; 5]> = training.iter().copied().cycle().take(READINGS).collect();
    let x = training[0];
    r.extend([
        [f64::NAN, x[1], x[2], x[3], x[4]],
        [x[0], f64::INFINITY, x[2], x[3], x[4]],
        [x[0], x[1], x[2], f64::NAN, x[4]],
        [x[0], x[1], x[2], x[3], 90.5],
        [x[0], x[1], x[2], x[3], -91.0],
        [x[0], x[1], x[2], x[3], 90.0],
        [x[0], x[1], x[2], x[3] + 7200.0, x[4]],
        [x[0], x[1], x[2], -1e6 + x[3], x[4]],
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 40.0, 0.0, 0.0],
    ]);
    r
}

/// A heading model trained on the paper's protocol; its readings are a
/// tilting car's (a heading model corrects their compass heading).
fn heading_case(name: &'static str, model: ModelKind) -> Case {
    let draw = paper_draw(&SimConfig::paper(0.125), 3);
    let mut cal = Calibrator::new(Config {
        model,
        ..Config::default()
    })
    .unwrap();
    for s in &draw.training {
        cal.add_sample(s.compass_deg, s.reference_deg).unwrap();
    }
    cal.train().unwrap();
    let car = vehicle_draw(&VehicleConfig::car(3.0, 0.0), 3);
    let training: Vec<[f64; 5]> = car
        .training
        .iter()
        .map(|s| [s.mag[0], s.mag[1], s.mag[2], s.roll_deg, s.pitch_deg])
        .collect();
    Case {
        name,
        cal,
        compass: headings(),
        readings: readings(&training),
    }
}

/// A field model trained on a vehicle; its readings are the training's.
fn field_case(
    name: &'static str,
    vehicle: VehicleConfig,
    model: ModelKind,
    variant: FieldVariant,
) -> Case {
    let draw = vehicle_draw(&vehicle, 3);
    let mut cal = Calibrator::new(Config {
        model,
        ..Config::default()
    })
    .unwrap();
    for s in &draw.training {
        cal.add_mag_sample(s.mag, s.roll_deg, s.pitch_deg, s.reference_deg)
            .unwrap();
    }
    let report = cal.train().unwrap();
    assert_eq!(report.field.map(|f| f.variant), Some(variant), "{name}");
    let training: Vec<[f64; 5]> = draw
        .training
        .iter()
        .chain(&draw.test)
        .map(|s| [s.mag[0], s.mag[1], s.mag[2], s.roll_deg, s.pitch_deg])
        .collect();
    Case {
        name,
        cal,
        compass: headings(),
        readings: readings(&training),
    }
}

/// A field model trained on the first half of a simulated drive (a phone
/// whose accelerometer turns pull, `magcal::sim::drive_draw`): its accuracy
/// grows with the attitude's departure; its readings are the whole drive's.
fn drive_case() -> Case {
    let drive = drive_draw(&DriveConfig::new(Route::UrbanGrid), 1);
    let n = drive.samples.len();
    let mut cal = Calibrator::new(Config::default()).unwrap();
    for s in drive.samples[..n / 2].iter().filter(|s| s.speed_mps >= 2.0) {
        cal.add_mag_sample(s.mag, s.roll_deg, s.pitch_deg, s.course_deg)
            .unwrap();
    }
    cal.train().unwrap();
    let training: Vec<[f64; 5]> = drive
        .samples
        .iter()
        .map(|s| [s.mag[0], s.mag[1], s.mag[2], s.roll_deg, s.pitch_deg])
        .collect();
    Case {
        name: "field_drive",
        cal,
        compass: headings(),
        readings: readings(&training),
    }
}

/// Every model kind and field form.
fn cases() -> Vec<Case> {
    vec![
        heading_case("network", ModelKind::Network),
        heading_case("harmonic", ModelKind::Harmonic),
        heading_case("paper_network", ModelKind::PaperNetwork),
        field_case(
            "field_levelled",
            VehicleConfig::car(0.0, 0.0),
            ModelKind::Field,
            FieldVariant::Levelled,
        ),
        field_case(
            "field_tilt",
            VehicleConfig::car(3.0, 0.0),
            ModelKind::Field,
            FieldVariant::LevelledTilt,
        ),
        // A hard iron half the Earth's field: the compass heading still
        // determines the true heading, and the field model corrects it
        // (level: through the field model inverted; tilting: through the
        // heading network trained beside it).
        field_case(
            "field_levelled_weak_iron",
            VehicleConfig {
                hard_iron_ratio: 0.5,
                ..VehicleConfig::car(0.0, 0.0)
            },
            ModelKind::Field,
            FieldVariant::Levelled,
        ),
        field_case(
            "field_tilt_weak_iron",
            VehicleConfig {
                hard_iron_ratio: 0.5,
                ..VehicleConfig::car(3.0, 0.0)
            },
            ModelKind::Field,
            FieldVariant::LevelledTilt,
        ),
        field_case(
            "field_body",
            VehicleConfig::handheld(0.0),
            ModelKind::Field,
            FieldVariant::Body,
        ),
        field_case(
            "hard_soft_iron",
            VehicleConfig::car(3.0, 0.0),
            ModelKind::HardSoftIron,
            FieldVariant::LevelledTilt,
        ),
        drive_case(),
    ]
}

/// What the library gives: `(heading, accuracy)`, NaN where it fails, for
/// the inputs as the program sees them (rounded to float for the float
/// form: a roll of a million degrees moves by a sixteenth of a degree, and
/// 359.999999 becomes 360).
fn expected(case: &Case, float: bool) -> Vec<(f64, f64)> {
    let nan = (f64::NAN, f64::NAN);
    let seen = |x: f64| if float { x as f32 as f64 } else { x };
    let mut e: Vec<(f64, f64)> = case
        .compass
        .iter()
        .map(|&c| case.cal.correct_with_accuracy(seen(c)).unwrap_or(nan))
        .collect();
    e.extend(case.readings.iter().map(|r| {
        let r = r.map(seen);
        case.cal
            .correct_mag_with_accuracy([r[0], r[1], r[2]], r[3], r[4])
            .unwrap_or(nan)
    }));
    e
}

/// A C literal of any double the inputs hold.
fn c_double(x: f64) -> String {
    if x.is_nan() {
        "(double)NAN".into()
    } else if x.is_infinite() {
        if x > 0.0 {
            "(double)INFINITY"
        } else {
            "-(double)INFINITY"
        }
        .into()
    } else {
        format!("{x:e}")
    }
}

/// The program that corrects the case's inputs with the export `mc.h` and
/// prints, per input, the plain function's heading, the accuracy form's
/// heading and the accuracy (-1 where it was not written).
fn program(case: &Case) -> String {
    let mut s = String::from(
        "#include \"mc.h\"\n#include <stdio.h>\n\n\
         static const double compass_in[] = {\n",
    );
    for &c in &case.compass {
        s.push_str(&format!("    {},\n", c_double(c)));
    }
    s.push_str("};\n\nstatic const double readings_in[][5] = {\n");
    for r in &case.readings {
        let r: Vec<String> = r.iter().map(|&x| c_double(x)).collect();
        s.push_str(&format!("    {{{}}},\n", r.join(", ")));
    }
    s.push_str(
        r#"};

static void show(mc_real plain, mc_real heading, mc_real accuracy)
{
    printf("%.17g %.17g %.17g\n", (double)plain, (double)heading, (double)accuracy);
}

int main(void)
{
    unsigned k;
    for (k = 0; k < sizeof compass_in / sizeof compass_in[0]; k++) {
        mc_real x = (mc_real)compass_in[k], accuracy = (mc_real)-1;
        mc_real plain = mc_correct(x);
        mc_real heading = mc_correct_with_accuracy(x, &accuracy);
        show(plain, heading, accuracy);
    }
    for (k = 0; k < sizeof readings_in / sizeof readings_in[0]; k++) {
        const double *r = readings_in[k];
        mc_real accuracy = (mc_real)-1;
        mc_real plain = mc_correct_mag((mc_real)r[0], (mc_real)r[1], (mc_real)r[2],
                                       (mc_real)r[3], (mc_real)r[4]);
        mc_real heading = mc_correct_mag_with_accuracy((mc_real)r[0], (mc_real)r[1],
            (mc_real)r[2], (mc_real)r[3], (mc_real)r[4], &accuracy);
        show(plain, heading, accuracy);
    }
    (void)mc_correct_with_accuracy((mc_real)1, (mc_real *)0);
    (void)mc_correct_mag_with_accuracy((mc_real)1, (mc_real)0, (mc_real)0, (mc_real)0,
                                       (mc_real)0, (mc_real *)0);
    printf("done\n");
    return 0;
}
"#,
    );
    s
}

fn parse(word: &str) -> f64 {
    let w = word.trim_start_matches('-');
    if w.eq_ignore_ascii_case("nan") {
        f64::NAN
    } else {
        word.parse()
            .unwrap_or_else(|_| panic!("not a number: {word:?}"))
    }
}

/// Compares a program's output with the library's: the largest heading
/// and accuracy differences, degrees. Fails on a NaN where the library
/// has a heading or the other way round, a heading outside [0, 360), an
/// accuracy written for a NaN heading, or forms that disagree.
fn compare(what: &str, stdout: &str, want: &[(f64, f64)]) -> (f64, f64) {
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.last(), Some(&"done"), "{what}: output ends early");
    assert_eq!(lines.len() - 1, want.len(), "{what}: line count");
    let (mut worst_h, mut worst_a) = (0.0f64, 0.0f64);
    for (k, (line, &(h, a))) in lines.iter().zip(want).enumerate() {
        let w: Vec<f64> = line.split_whitespace().map(parse).collect();
        let [plain, heading, accuracy] = w[..] else {
            panic!("{what}: line {k}: {line:?}");
        };
        assert!(
            plain.to_bits() == heading.to_bits() || (plain.is_nan() && heading.is_nan()),
            "{what}: line {k}: the forms differ: {line}"
        );
        if h.is_nan() {
            assert!(
                heading.is_nan(),
                "{what}: line {k}: library fails, C gives {line}"
            );
            assert_eq!(accuracy, -1.0, "{what}: line {k}: accuracy written for NaN");
            continue;
        }
        assert!(
            (0.0..360.0).contains(&heading),
            "{what}: line {k}: {line} (library {h})"
        );
        worst_h = worst_h.max(wrap_180(heading - h).abs());
        worst_a = worst_a.max((accuracy - a).abs());
    }
    (worst_h, worst_a)
}

/// Writes the case's header and program into a fresh directory.
fn write_case(group: &str, case: &Case) -> PathBuf {
    let dir = fresh_dir(group, case.name);
    let header = case
        .cal
        .model()
        .unwrap()
        .export_c("mc", case.cal.report().unwrap())
        .unwrap();
    fs::write(dir.join("mc.h"), header).unwrap();
    fs::write(dir.join("main.c"), program(case)).unwrap();
    dir
}

/// Compiles and runs `main.c` in `dir` with `cmd` (a compiler and its
/// language flags), in the float form where `float`; its output.
fn host_run(mut cmd: Command, dir: &Path, name: &str, float: bool) -> String {
    let exe = dir.join(name);
    cmd.args(WARNINGS).arg("-O2");
    if float {
        cmd.arg("-DMC_FLOAT");
    }
    cmd.arg("-I")
        .arg(dir)
        .arg(dir.join("main.c"))
        .arg("-o")
        .arg(&exe)
        .arg("-lm");
    run_compiler(cmd, name);
    let output = Command::new(&exe).output().unwrap();
    assert!(output.status.success(), "{name}\n{}", show(&output));
    String::from_utf8(output.stdout).unwrap()
}

/// The tolerances of the issue: (double, float) degrees.
const DOUBLE_TOLERANCE: f64 = 1e-6;
const FLOAT_TOLERANCE: f64 = 0.01;

fn check(what: &str, stdout: &str, want: &[(f64, f64)], float: bool) {
    let (h, a) = compare(what, stdout, want);
    let tol = if float {
        FLOAT_TOLERANCE
    } else {
        DOUBLE_TOLERANCE
    };
    eprintln!("{what}: heading within {h:.3e} deg, accuracy within {a:.3e} deg");
    assert!(h <= tol, "{what}: heading differs by {h} deg");
    assert!(a <= tol, "{what}: accuracy differs by {a} deg");
}

fn have(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The export on the host: every model kind, both forms, as C99 with the
/// compiler `cc` finds and with clang where installed, and as C++17.
#[test]
fn the_export_corrects_as_the_library_does_on_the_host() {
    let (mut refused_compass, mut field_compass, mut attitude) = (0, 0, 0);
    for case in cases() {
        let dir = write_case("export_c", &case);
        let header = fs::read_to_string(dir.join("mc.h")).unwrap();
        attitude += header.contains("_impl_attitude2(roll_deg, pitch_deg)") as usize;
        if header.contains("#define MC_CORRECTS_COMPASS 0") {
            refused_compass += 1;
        } else if header.contains("#define MC_READS_FIELD 1") {
            field_compass += 1;
        }
        for float in [false, true] {
            let form = if float { "float" } else { "double" };
            let want = expected(&case, float);
            let mut cc = compiler(false, &dir);
            cc.arg("-std=c99");
            let out = host_run(cc, &dir, &format!("c99-{form}"), float);
            check(&format!("{} C99 {form}", case.name), &out, &want, float);
            let mut cxx = compiler(true, &dir);
            cxx.args(["-x", "c++", "-std=c++17"]);
            let out = host_run(cxx, &dir, &format!("cxx-{form}"), float);
            check(&format!("{} C++ {form}", case.name), &out, &want, float);
            if have("clang") {
                let mut clang = Command::new("clang");
                clang.arg("-std=c99");
                let out = host_run(clang, &dir, &format!("clang-{form}"), float);
                check(&format!("{} clang {form}", case.name), &out, &want, float);
            } else {
                eprintln!("clang not installed: the export is compiled with cc only");
            }
        }
    }
    // The simulator's car has a hard iron above the Earth's field: a field
    // model whose compass heading cannot be corrected, NaN from C as the
    // library refuses.
    assert!(
        refused_compass > 0,
        "no case exercised a refused compass heading"
    );
    // The weak hard iron's field models correct compass headings (the
    // inverted levelled model, the tilt form's heading network).
    assert!(
        field_compass >= 2,
        "field models correcting compass headings: {field_compass}"
    );
    // The drive's accuracy with its attitude term, written out.
    assert!(attitude >= 1, "no case exported the attitude term");
}

/// The header's shape: its two includes only, no file-scope object that is
/// not const, the names the issue fixes, the comment that says what made it.
#[test]
fn the_header_is_self_contained_and_says_what_it_is() {
    let case = field_case(
        "shape",
        VehicleConfig::car(3.0, 0.0),
        ModelKind::Field,
        FieldVariant::LevelledTilt,
    );
    let header = case
        .cal
        .model()
        .unwrap()
        .export_c("nav_compass", case.cal.report().unwrap())
        .unwrap();
    let includes: Vec<&str> = header
        .lines()
        .filter(|l| l.starts_with("#include"))
        .collect();
    assert_eq!(includes, ["#include <stdint.h>", "#include <math.h>"]);
    for line in header.lines().filter(|l| l.starts_with("static")) {
        assert!(
            line.starts_with("static const ") || line.starts_with("static inline "),
            "a file-scope object that is not const: {line}"
        );
    }
    for name in [
        "typedef float nav_compass_real;",
        "typedef double nav_compass_real;",
        "#ifdef NAV_COMPASS_FLOAT",
        "static inline nav_compass_real nav_compass_correct(nav_compass_real compass_deg)",
        "static inline nav_compass_real nav_compass_correct_mag(nav_compass_real mx,",
        "static inline nav_compass_real nav_compass_correct_with_accuracy(",
        "static inline nav_compass_real nav_compass_correct_mag_with_accuracy(",
        &format!("Generated by magcal {}", magcal::VERSION),
        "x forward, y right, z down",
        "-fno-math-errno",
        "LevelledTilt form",
        &format!("{} samples used", case.cal.report().unwrap().samples_used),
    ] {
        assert!(header.contains(name), "the header lacks {name:?}");
    }
    for bad in [
        "",
        "1compass",
        "_compass",
        "com-pass",
        "compass!",
        "çompass",
        &"c".repeat(33),
    ] {
        let e = case
            .cal
            .model()
            .unwrap()
            .export_c(bad, case.cal.report().unwrap());
        assert!(
            matches!(e, Err(magcal::Error::InvalidArgument(_))),
            "{bad:?}: {e:?}"
        );
    }
    assert!(case
        .cal
        .model()
        .unwrap()
        .export_c(&"c".repeat(32), case.cal.report().unwrap())
        .is_ok());
}

/// `magcal_export_c`: the size query, the buffer, every refusal.
#[test]
fn magcal_export_c_queries_writes_and_refuses() {
    use magcal::ffi::*;
    use std::ptr;
    let message = || {
        // SAFETY: the library's message is a NUL-terminated string.
        unsafe { CStr::from_ptr(magcal_last_error_message()) }
            .to_string_lossy()
            .into_owned()
    };
    let mut cal = ptr::null_mut();
    // SAFETY: NULL config (the defaults), `cal` writable.
    assert_eq!(
        unsafe { magcal_new(ptr::null(), &mut cal) },
        MAGCAL_STATUS_OK
    );
    let prefix = c"compass";
    let mut written = 0usize;
    // SAFETY: a live handle, a NUL-terminated prefix, `written` writable.
    let status = unsafe { magcal_export_c(cal, prefix.as_ptr(), ptr::null_mut(), 0, &mut written) };
    assert_eq!(status, MAGCAL_STATUS_NOT_TRAINED, "{}", message());
    assert_eq!(written, 0);
    let draw = paper_draw(&SimConfig::paper(0.0), 5);
    for s in &draw.training {
        // SAFETY: a live handle.
        assert_eq!(
            unsafe { magcal_add_sample(cal, s.compass_deg, s.reference_deg) },
            MAGCAL_STATUS_OK
        );
    }
    // SAFETY: a live handle, no report.
    assert_eq!(
        unsafe { magcal_train(cal, ptr::null_mut()) },
        MAGCAL_STATUS_OK
    );
    // Size query.
    // SAFETY: as above.
    let status = unsafe { magcal_export_c(cal, prefix.as_ptr(), ptr::null_mut(), 0, &mut written) };
    assert_eq!(status, MAGCAL_STATUS_OK, "{}", message());
    assert!(written > 100_000, "{written}");
    let need = written;
    // Too small: the size again, the buffer untouched.
    let mut buf = vec![b'#'; need - 1];
    written = 0;
    // SAFETY: `buf` has `need - 1` writable bytes.
    let status = unsafe {
        magcal_export_c(
            cal,
            prefix.as_ptr(),
            buf.as_mut_ptr().cast(),
            need - 1,
            &mut written,
        )
    };
    assert_eq!(status, MAGCAL_STATUS_BUFFER_TOO_SMALL);
    assert_eq!(written, need);
    assert!(buf.iter().all(|&b| b == b'#'));
    assert!(message().contains(&need.to_string()), "{}", message());
    // Written: the text of TrainedModel::export_c.
    let mut buf = vec![0u8; need + 10];
    // SAFETY: `buf` has `need + 10` writable bytes.
    let status = unsafe {
        magcal_export_c(
            cal,
            prefix.as_ptr(),
            buf.as_mut_ptr().cast(),
            buf.len(),
            &mut written,
        )
    };
    assert_eq!(status, MAGCAL_STATUS_OK, "{}", message());
    assert_eq!(written, need);
    let text = std::str::from_utf8(&buf[..written]).unwrap();
    assert!(text.contains("static inline compass_real compass_correct(compass_real compass_deg)"));
    assert!(buf[written..].iter().all(|&b| b == 0));
    // Refusals.
    // SAFETY: NULL pointers are what is tested; everything else is valid.
    unsafe {
        assert_eq!(
            magcal_export_c(
                ptr::null(),
                prefix.as_ptr(),
                ptr::null_mut(),
                0,
                &mut written
            ),
            MAGCAL_STATUS_NULL_POINTER
        );
        assert!(message().contains("cal"), "{}", message());
        assert_eq!(
            magcal_export_c(cal, ptr::null(), ptr::null_mut(), 0, &mut written),
            MAGCAL_STATUS_NULL_POINTER
        );
        assert!(message().contains("prefix"), "{}", message());
        assert_eq!(
            magcal_export_c(cal, prefix.as_ptr(), ptr::null_mut(), 0, ptr::null_mut()),
            MAGCAL_STATUS_NULL_POINTER
        );
        assert!(message().contains("written"), "{}", message());
        for bad in [c"", c"9lives", c"two words", c"_x"] {
            written = 7;
            assert_eq!(
                magcal_export_c(cal, bad.as_ptr(), ptr::null_mut(), 0, &mut written),
                MAGCAL_STATUS_INVALID_ARGUMENT
            );
            assert_eq!(written, 7);
            assert!(message().contains("C identifier"), "{}", message());
        }
        let invalid = [0xffu8, 0x41, 0];
        assert_eq!(
            magcal_export_c(
                cal,
                invalid.as_ptr().cast(),
                ptr::null_mut(),
                0,
                &mut written
            ),
            MAGCAL_STATUS_INVALID_ARGUMENT
        );
        magcal_free(cal);
    }
}

#[path = "common/export_c.rs"]
mod cortex_m;

/// The export on a bare-metal Cortex-M4F (float form) and Cortex-M7
/// (double form) under QEMU: every model kind, the same inputs as on the
/// host, the same tolerances; and for the float field model (tilt form,
/// with and without a compass-heading table) the issue's targets: at most 24 KiB of flash, no static RAM, at most 256 bytes of
/// stack (instructions are counted by examples/export_c.rs, not asserted).
#[test]
fn the_export_runs_on_a_cortex_m_under_qemu() {
    if let Some(why) = cortex_m::arm_tools_missing() {
        eprintln!("skipped: {why}");
        return;
    }
    for case in cases() {
        let dir = write_case("export_c_cortex_m", &case);
        for target in [cortex_m::M4F, cortex_m::M7] {
            let elf = cortex_m::arm_build(&dir, &target, &dir.join("main.c"), &[], "compare");
            let out = cortex_m::qemu_run(&elf, &target, false);
            let want = expected(&case, target.float);
            check(
                &format!("{} {}", case.name, target.name),
                &out,
                &want,
                target.float,
            );
        }
        // The field model as a car trains it, with one table (a strong hard
        // iron) and with two (a weak one: the compass heading too).
        if case.name == "field_tilt" || case.name == "field_tilt_weak_iron" {
            let training: Vec<[f64; 5]> = case.readings[..READINGS].to_vec();
            let headings: Vec<f64> = case.compass[..READINGS].to_vec();
            fs::write(
                dir.join("inputs.h"),
                cortex_m::inputs_h(&training, &headings),
            )
            .unwrap();
            let f = cortex_m::arm_figures(&dir, &cortex_m::M4F);
            eprintln!("{} on the Cortex-M4F: {f:?}", case.name);
            assert!(f.flash <= 24 * 1024, "{f:?}");
            assert_eq!(f.ram, 0, "{f:?}");
            assert!(f.stack_static <= 256 && f.stack_measured <= 256, "{f:?}");
            assert!(f.instructions_mag > 0.0, "{f:?}");
            // The float form computes in float alone: no double instruction
            // and no call (soft double, libm) in the correction.
            let elf = dir.join("figures-cortex-m4f.elf");
            let listing = Command::new("arm-none-eabi-objdump")
                .arg("-d")
                .arg(&elf)
                .output()
                .unwrap();
            let listing = String::from_utf8_lossy(&listing.stdout);
            let body: Vec<&str> = listing
                .split("\n\n")
                .filter(|block| block.contains("<do_mag>:") || block.contains("<do_compass>:"))
                .collect();
            // (do_compass may be folded away where it returns NaN alone.)
            assert!(
                body.iter().any(|b| b.contains("<do_mag>:")),
                "no do_mag in {}",
                elf.display()
            );
            for line in body.iter().flat_map(|b| b.lines()) {
                assert!(
                    !line.contains(".f64") && !line.contains("\tbl\t"),
                    "{}: {line}",
                    case.name
                );
            }
        }
    }
}

/// The driver loop of `docs/microcontroller.md` compiles against an
/// export, float and double, with the issue's warnings as errors; and its
/// export function against `magcal.h`.
#[test]
fn the_driver_snippet_of_the_guide_compiles() {
    let page = fs::read_to_string(manifest_dir().join("docs/microcontroller.md")).unwrap();
    let export = page
        .split("## 1. Train on the host and export")
        .nth(1)
        .and_then(|s| s.split("```c\n").nth(1))
        .and_then(|s| s.split("```").next())
        .expect("the guide's export snippet");
    let dir = fresh_dir("export_c", "export_snippet");
    let file = dir.join("export.c");
    // The snippet defines a static function; the program calls it.
    fs::write(
        &file,
        format!(
            "{export}\nint main(void)\n{{\n    \
             return export_header((const MagcalCalibrator *)0, \"compass.h\") == 0 ? 1 : 0;\n}}\n"
        ),
    )
    .unwrap();
    let mut cc = compiler(false, &dir);
    cc.args(C_FLAGS)
        .arg("-I")
        .arg(manifest_dir().join("include"))
        .arg(&file)
        .arg("-o")
        .arg(dir.join("export"));
    link_shared(&mut cc);
    run_compiler(cc, "the guide's export snippet");
    // With no calibrator it fails (NULL_POINTER) and writes nothing.
    let out = Command::new(dir.join("export"))
        .current_dir(&dir)
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", show(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cal is NULL"));
    assert!(!dir.join("compass.h").exists());

    let section = page
        .split("## 3. In a driver loop")
        .nth(1)
        .expect("the guide's driver section");
    let snippet = section
        .split("```c\n")
        .nth(1)
        .and_then(|s| s.split("```").next())
        .expect("the driver snippet");
    let case = heading_case("snippet", ModelKind::Network);
    let dir = fresh_dir("export_c", "snippet");
    let header = case
        .cal
        .model()
        .unwrap()
        .export_c("compass", case.cal.report().unwrap())
        .unwrap();
    fs::write(dir.join("compass.h"), header).unwrap();
    for float in [true, false] {
        // The double form: the page's floats become compass_real.
        let source = if float {
            snippet.to_string()
        } else {
            snippet
                .replace("#define COMPASS_FLOAT", "/* double */")
                .replace("float ", "compass_real ")
                .replace("0.0f", "0.0")
        };
        assert_eq!(source.contains("#define COMPASS_FLOAT"), float);
        let file = dir.join(format!("driver-{float}.c"));
        fs::write(&file, source).unwrap();
        let mut cc = compiler(false, &dir);
        cc.arg("-std=c99")
            .args(WARNINGS)
            .arg("-c")
            .arg("-I")
            .arg(&dir)
            .arg(&file)
            .arg("-o")
            .arg(dir.join(format!("driver-{float}.o")));
        run_compiler(cc, &format!("the guide's driver snippet (float {float})"));
    }
}

/// A model trained with auxiliary inputs exports `mc_correct_mag_aux` and
/// its accuracy form, which correct as the library's `_aux` forms do (the
/// drone's 3-D form, the electric car's levelled form with tilt terms),
/// and a compass heading as the library does not: NaN.
#[test]
fn the_export_takes_auxiliary_inputs_as_the_library_does() {
    use magcal::sim::{currents_draw, CurrentsConfig};
    for (name, cfg) in [
        ("aux_drone", CurrentsConfig::drone(1.0)),
        ("aux_ecar", CurrentsConfig::electric_car(1.0)),
    ] {
        let s = currents_draw(&cfg, 8);
        let mut cal = Calibrator::new(Config {
            aux_inputs: 1,
            ..Config::default()
        })
        .unwrap();
        for x in &s.training {
            let v = &x.sample;
            cal.add_mag_sample_aux(v.mag, v.roll_deg, v.pitch_deg, v.reference_deg, &x.aux[..1])
                .unwrap();
        }
        cal.train().unwrap();
        let dir = fresh_dir("export_c", name);
        let header = cal.export_c("mc").unwrap();
        assert!(header.contains("#define MC_AUX_INPUTS 1"), "{name}");
        assert!(header.contains("#define MC_CORRECTS_COMPASS 0"), "{name}");
        fs::write(dir.join("mc.h"), header).unwrap();
        let mut rows: Vec<[f64; 6]> = s
            .test
            .iter()
            .map(|x| {
                let v = &x.sample;
                [
                    v.mag[0],
                    v.mag[1],
                    v.mag[2],
                    v.roll_deg,
                    v.pitch_deg,
                    x.aux[0],
                ]
            })
            .collect();
        rows.push([1.0, 0.0, 0.5, 0.0, 0.0, f64::NAN]);
        let mut program = String::from(
            "#include \"mc.h\"\n#include <stdio.h>\n\nstatic const double in[][6] = {\n",
        );
        for r in &rows {
            let r: Vec<String> = r.iter().map(|&x| c_double(x)).collect();
            program.push_str(&format!("    {{{}}},\n", r.join(", ")));
        }
        program.push_str(
            r#"};

int main(void)
{
    unsigned k;
    printf("%.17g %.17g %.17g\n", (double)mc_correct((mc_real)10), (double)mc_correct((mc_real)10),
           -1.0);
    for (k = 0; k < sizeof in / sizeof in[0]; k++) {
        const double *r = in[k];
        mc_real aux[1], accuracy = (mc_real)-1;
        mc_real plain, heading;
        aux[0] = (mc_real)r[5];
        plain = mc_correct_mag_aux((mc_real)r[0], (mc_real)r[1], (mc_real)r[2], (mc_real)r[3],
                                   (mc_real)r[4], aux);
        heading = mc_correct_mag_with_accuracy_aux((mc_real)r[0], (mc_real)r[1], (mc_real)r[2],
                                                   (mc_real)r[3], (mc_real)r[4], aux, &accuracy);
        printf("%.17g %.17g %.17g\n", (double)plain, (double)heading, (double)accuracy);
    }
    printf("done\n");
    return 0;
}
"#,
        );
        fs::write(dir.join("main.c"), program).unwrap();
        for float in [false, true] {
            let seen = |x: f64| if float { x as f32 as f64 } else { x };
            let nan = (f64::NAN, f64::NAN);
            let mut want = vec![nan];
            want.extend(rows.iter().map(|r| {
                let r = r.map(seen);
                cal.correct_mag_with_accuracy_aux([r[0], r[1], r[2]], r[3], r[4], &[r[5]])
                    .unwrap_or(nan)
            }));
            let form = if float { "float" } else { "double" };
            let mut cc = compiler(false, &dir);
            cc.arg("-std=c99");
            let out = host_run(cc, &dir, &format!("c99-{form}"), float);
            check(&format!("{name} C99 {form}"), &out, &want, float);
        }
    }
}
