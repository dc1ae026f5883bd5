//! Real recordings (BROAD, CC-BY-4.0; tests/data/broad): the library on a
//! real magnetometer with an optical reference.
//!
//! - trial 07 (no disturbance, fast rotation): trained on four seconds in
//!   five, the calibrated heading on the fifth must not be worse than the
//!   compass's own, and the report must be honest about it;
//! - trial 32 (a magnet 1 cm from the sensor, 58 uT, for part of the trial):
//!   while the magnet is on, its hard iron outweighs the Earth's horizontal
//!   field, and training on that stretch must refuse and say so.

use std::path::Path;

use magcal::wrap_180;
use magcal::{compass_heading, Calibrator, Config, Error};

mod common;
use common::broad::{read, Row};

fn trial(name: &str) -> Vec<Row> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/broad")
        .join(name);
    read(&path).unwrap()
}

fn rms(e: &[f64]) -> f64 {
    (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
}

#[test]
fn a_real_compass_is_calibrated_without_getting_worse() {
    let rows: Vec<Row> = trial("07_undisturbed_fast_rotation_B.csv")
        .into_iter()
        .filter(|r| r.moving)
        .collect();
    let held_out = |r: &Row| (r.t as i64) % 5 == 0;
    let mut cal = Calibrator::new(Config::default()).unwrap();
    let (mut before, mut test) = (vec![], vec![]);
    for r in &rows {
        let c = compass_heading(r.mag, r.roll, r.pitch).unwrap();
        if !held_out(r) {
            cal.add_sample(c, r.heading).unwrap();
        } else if r.deviation <= 5.0 {
            before.push(wrap_180(c - r.heading));
            test.push((c, r.heading));
        }
    }
    let report = cal.train().unwrap();
    let after: Vec<f64> = test
        .iter()
        .map(|&(c, h)| wrap_180(cal.correct(c).unwrap() - h))
        .collect();
    let (before, after) = (rms(&before), rms(&after));
    eprintln!("trial 07: {report:?}; held-out RMS {before:.2} -> {after:.2} deg");
    assert!(
        after <= before,
        "calibration made it worse: {before:.2} -> {after:.2} deg"
    );
    // The estimate does not promise more than the held-out seconds show.
    assert!(
        report.cv_rms_deg >= 0.8 * after,
        "CV {:.2} vs held-out {after:.2}",
        report.cv_rms_deg
    );
}

#[test]
fn a_magnet_stronger_than_the_field_is_refused_with_the_reason() {
    let rows = trial("32_disturbed_attached_magnet_1cm.csv");
    let mut cal = Calibrator::new(Config::default()).unwrap();
    let magnet_on = rows.iter().filter(|r| r.moving && r.deviation > 20.0);
    for r in magnet_on {
        if let Ok(c) = compass_heading(r.mag, r.roll, r.pitch) {
            cal.add_sample(c, r.heading).unwrap();
        }
    }
    assert!(cal.sample_count() > 500, "{} samples", cal.sample_count());
    match cal.train() {
        Err(Error::InsufficientData(m)) => {
            assert!(m.contains("hard iron"), "{m}")
        }
        other => panic!("{other:?}"),
    }
}
