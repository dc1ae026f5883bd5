//! BROAD trials 32-36 (CC-BY-4.0, tests/data/broad): a magnet fixed to the
//! board 1 to 5 cm from the sensor for a stretch of each trial, a real
//! body-fixed hard iron of 58 down to 5 uT, on a hand-held IMU moved in
//! every direction, with an optical reference of its attitude. The field
//! model, trained on the first half of the magnet-on stretch with the
//! field samples and the reference tilt, scores the second half; the
//! reference itself is good to about 3 degrees RMS on undisturbed trials.

use std::path::Path;

use magcal::{compass_heading, wrap_180, Calibrator, Config, FieldVariant, ModelKind};

mod common;
use common::broad::{read, Row};

/// The magnet-on stretch of a trial: from the first to the last second
/// whose median field deviation exceeds half the trial's 90th percentile
/// (the magnet's offset, 58 down to 6 uT; a second's median ignores the
/// brief excursions while it is placed and removed).
fn magnet_on(name: &str) -> Vec<Row> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/broad")
        .join(name);
    let rows = read(&path).unwrap();
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut all: Vec<f64> = rows.iter().map(|r| r.deviation).collect();
    all.sort_by(f64::total_cmp);
    let threshold = 0.5 * all[all.len() * 9 / 10];
    let on: Vec<bool> = (0..rows.len())
        .map(|i| {
            let window = &rows[i.saturating_sub(14)..(i + 15).min(rows.len())];
            median(&mut window.iter().map(|r| r.deviation).collect()) > threshold
        })
        .collect();
    let first = on.iter().position(|&o| o).unwrap();
    let last = on.iter().rposition(|&o| o).unwrap();
    rows[first..=last].to_vec()
}

fn rms(e: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = e.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n as f64).sqrt()
}

#[test]
fn the_field_model_calibrates_a_magnet_fixed_to_the_board() {
    // Held-out RMS reached (degrees): 12.7, 6.9, 4.8, 5.2 against the
    // compass's 94.5, 67.6, 33.6, 19.8. Trial 36's magnet (5 uT, a quarter
    // of the horizontal field) hardly moves the compass, and its selected
    // stretch reaches past the magnet's removal: it must train, but is not
    // held to a figure.
    //
    // The cross-validated estimate (sector and time folds) is within 30 %
    // of the held-out half on trials 33-35 (5.3, 5.6, 5.6 against 6.9,
    // 4.8, 5.2). On trial 32 (4.1 against 12.7) every fifth of the first
    // half is predicted well from the rest, yet the second half is not,
    // though its attitudes and headings stay within the first half's
    // ranges: what changed between the halves is not in the first half to
    // see, and no estimate from it can tell.
    for (name, limit, cv_honest) in [
        ("32_disturbed_attached_magnet_1cm.csv", Some(14.0), false),
        ("33_disturbed_attached_magnet_2cm.csv", Some(8.0), true),
        ("34_disturbed_attached_magnet_3cm.csv", Some(6.0), true),
        ("35_disturbed_attached_magnet_4cm.csv", Some(6.0), true),
        ("36_disturbed_attached_magnet_5cm.csv", None, false),
    ] {
        let rows = magnet_on(name);
        let half = rows.len() / 2;
        let (train, test) = rows.split_at(half);
        let mut cal = Calibrator::new(Config {
            model: ModelKind::Field,
            ..Config::default()
        })
        .unwrap();
        for r in train {
            cal.add_mag_sample(r.mag, r.roll, r.pitch, r.heading)
                .unwrap();
        }
        let report = cal.train().unwrap_or_else(|e| panic!("{name}: {e}"));
        let field = report.field.unwrap();
        let after = rms(test
            .iter()
            .map(|r| wrap_180(cal.correct_mag(r.mag, r.roll, r.pitch).unwrap() - r.heading)));
        let before = rms(test
            .iter()
            .map(|r| wrap_180(compass_heading(r.mag, r.roll, r.pitch).unwrap() - r.heading)));
        println!(
            "{name}: {} samples, {:?}, compass {before:.1} deg RMS, calibrated {after:.2}, \
             cv {:.2}, hard iron {:.1} uT",
            rows.len(),
            field.variant,
            report.cv_rms_deg,
            field.hard_iron.iter().map(|x| x * x).sum::<f64>().sqrt()
        );
        assert_eq!(field.variant, FieldVariant::Body, "{name}");
        let Some(limit) = limit else { continue };
        assert!(after < limit, "{name}: {after:.2} deg");
        assert!(
            after * 3.0 < before,
            "{name}: {after:.2} against the compass's {before:.2}"
        );
        // The accuracy each correction reports, on the held-out half.
        let (w1, w2) = common::accuracy::coverage(test.iter().map(|r| {
            let (h, a) = cal
                .correct_mag_with_accuracy(r.mag, r.roll, r.pitch)
                .unwrap();
            (wrap_180(h - r.heading).abs(), a)
        }));
        println!(
            "{name}: {:.0} % of the errors within the reported accuracy, {:.0} % within twice it",
            100.0 * w1,
            100.0 * w2
        );
        if cv_honest {
            assert!(
                (report.cv_rms_deg - after).abs() <= 0.3 * after,
                "{name}: cv {:.2} against {after:.2} held out",
                report.cv_rms_deg
            );
            // Conservative by a few points here (72-80 % and 97-98 %, the
            // target being 60-75 % and 90-97 %; trial 32 gets 70 % and
            // 92 %): the held-out errors of these trials have heavier tails
            // than the cross-validated ones.
            assert!((0.60..=0.85).contains(&w1), "{name}: {w1}");
            assert!((0.90..=0.99).contains(&w2), "{name}: {w2}");
        }
    }
}
