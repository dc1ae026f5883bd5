//! Real recordings: the BROAD benchmark's IMU trials (CC-BY-4.0, Laidig et
//! al., Data 6(7), 2021), an optical reference heading against magnetic north.
//!
//! `cargo run --release --example broad [data_dir] [--interleaved]`
//! (default: `tests/data/broad` of this repository, trials 07 and 32; the
//! directory of all seven trials can be given instead)
//!
//! For each trial: the tilt-compensated compass heading (eq. 1 and 2, with
//! the reference tilt) against the reference heading, calibrated on the
//! first 60 % of the motion phase and scored on the rest (with
//! `--interleaved`: scored on every fifth second, trained on the others).
//!
//! What it shows: hand-held 3-D motion is not a vehicle. Trial 02 never
//! covers the circle and is refused; trial 32's magnet (58 uT) outweighs
//! the horizontal field and is refused for it; in trials 33-36 the magnet
//! is attached for more than half the motion, so the calibration learns
//! that regime (a body-fixed hard iron is a calibration, not a disturbance)
//! and does not fit the magnet-free stretch it is scored on.

use std::path::{Path, PathBuf};

use magcal::wrap_180;
use magcal::{compass_heading, Calibrator, Config};

#[path = "../tests/common/broad.rs"]
#[allow(dead_code)]
mod broad;
use broad::{read, Row};

fn rms(e: &[f64]) -> f64 {
    (e.iter().map(|x| x * x).sum::<f64>() / e.len().max(1) as f64).sqrt()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let interleaved = args.iter().any(|a| a == "--interleaved");
    let dir = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/broad"));
    let entries = std::fs::read_dir(&dir)
        .map_err(|e| format!("cannot read the BROAD trials in {}: {e}", dir.display()))?;
    let mut names: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    if names.is_empty() {
        return Err(format!("no BROAD trial (*.csv) in {}", dir.display()).into());
    }
    names.sort();
    println!(
        "{:<36} {:>6} {:>9} {:>9} {:>9} {:>8} {:>9}",
        "trial", "train", "rejected", "before", "after", "CV", "disturbed"
    );
    for path in names {
        let rows: Vec<Row> = read(&path)?.into_iter().filter(|r| r.moving).collect();
        let split = rows.len() * 6 / 10;
        let is_test = |i: usize, r: &Row| {
            if interleaved {
                (r.t as i64) % 5 == 0
            } else {
                i >= split
            }
        };
        let compass: Vec<f64> = rows
            .iter()
            .map(|r| compass_heading(r.mag, r.roll, r.pitch).unwrap_or(f64::NAN))
            .collect();
        let mut cal = Calibrator::new(Config::default())?;
        for (i, (r, &c)) in rows.iter().zip(&compass).enumerate() {
            if c.is_finite() && !is_test(i, r) {
                cal.add_sample(c, r.heading)?;
            }
        }
        let name = path
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        let disturbed =
            rows.iter().filter(|r| r.deviation > 5.0).count() as f64 / rows.len() as f64;
        let test: Vec<(&Row, f64)> = rows
            .iter()
            .zip(compass.iter().copied())
            .enumerate()
            .filter(|(i, (r, _))| is_test(*i, r) && r.deviation <= 5.0)
            .map(|(_, x)| x)
            .collect();
        let before: Vec<f64> = test.iter().map(|(r, c)| wrap_180(c - r.heading)).collect();
        match cal.train() {
            Ok(report) => {
                let after: Vec<f64> = test
                    .iter()
                    .map(|(r, c)| wrap_180(cal.correct(*c).unwrap_or(f64::NAN) - r.heading))
                    .collect();
                println!(
                    "{name:<36} {:>6} {:>9} {:>9.2} {:>9.2} {:>8.2} {:>8.0} %",
                    report.samples_used,
                    report.samples_rejected,
                    rms(&before),
                    rms(&after),
                    report.cv_rms_deg,
                    disturbed * 100.0
                );
            }
            Err(e) => {
                let t0 = rows.first().map_or(0.0, |r| r.t);
                let short: String = e.to_string().chars().take(110).collect();
                println!(
                    "{name:<36} {:>6} refused (t0 {t0:.0} s): {short}...",
                    cal.sample_count()
                );
            }
        }
    }
    let scored = if interleaved {
        "every fifth second"
    } else {
        "the last 40 %"
    };
    println!("\nbefore/after: RMS heading error (deg) on {scored} of the motion phase, undisturbed samples;");
    println!("disturbed: share of the motion phase with a field deviation above 5 uT.");
    Ok(())
}
