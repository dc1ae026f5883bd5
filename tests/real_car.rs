//! A real car whose hard iron outweighs the Earth's horizontal field
//! (tests/data/nuance_car_circles, MIT, see its README and LICENSE): a
//! VN-100 in a car driving circles, GNSS course as the reference (good to
//! about 1.5 degrees RMS). Every heading-only model is refused; the field
//! model, trained on the first half of the drive, must score the second
//! half better than a levelled circle fit with one offset fitted on all of
//! the data (2.8 degrees RMS, the recording's README).

use std::path::Path;

use magcal::{wrap_180, Calibrator, Config, ModelKind};

mod common;

struct Row {
    t: f64,
    mag: [f64; 3],
    roll: f64,
    pitch: f64,
    reference: f64,
}

fn drive() -> Vec<Row> {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/nuance_car_circles/car_circles.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            Row {
                t: f[0],
                mag: [f[1], f[2], f[3]],
                roll: f[4],
                pitch: f[5],
                reference: f[6],
            }
        })
        .collect()
}

fn calibrate(rows: &[&Row], model: ModelKind) -> Result<Calibrator, magcal::Error> {
    let mut cal = Calibrator::new(Config {
        model,
        ..Config::default()
    })?;
    for r in rows {
        cal.add_mag_sample(r.mag, r.roll, r.pitch, r.reference)?;
    }
    cal.train()?;
    Ok(cal)
}

fn rms_deg(cal: &Calibrator, rows: &[&Row]) -> f64 {
    let se: f64 = rows
        .iter()
        .map(|r| {
            let h = cal.correct_mag(r.mag, r.roll, r.pitch).unwrap();
            wrap_180(h - r.reference).powi(2)
        })
        .sum();
    (se / rows.len() as f64).sqrt()
}

#[test]
fn the_field_model_trained_on_half_a_drive_beats_a_circle_fit_on_all_of_it() {
    let rows = drive();
    assert_eq!(rows.len(), 2482);
    let half = rows.last().unwrap().t / 2.0;
    let (first, second): (Vec<&Row>, Vec<&Row>) = rows.iter().partition(|r| r.t < half);

    let refusal = calibrate(&first, ModelKind::Network)
        .unwrap_err()
        .to_string();
    assert!(refusal.contains("does not turn once"), "{refusal}");

    let mut scores = vec![];
    for model in [ModelKind::HardSoftIron, ModelKind::Field] {
        let cal = calibrate(&first, model).unwrap();
        let report = cal.report().unwrap();
        let held_out = rms_deg(&cal, &second);
        println!(
            "{model:?}: second half {held_out:.2} deg RMS, first half {:.2}, cv {:.2}, \
             rejected {} of {}",
            rms_deg(&cal, &first),
            report.cv_rms_deg,
            report.samples_rejected,
            report.samples_used
        );
        assert!(
            held_out < 2.8,
            "{model:?}: {held_out:.2} deg on the second half"
        );
        // The report's estimate is honest about the held-out half.
        assert!(
            (report.cv_rms_deg - held_out).abs() <= 0.3 * held_out,
            "{model:?}: cv {:.2} against {held_out:.2} held out",
            report.cv_rms_deg
        );
        scores.push(held_out);
    }
    // The network on the field fit's residual helps here (the GNSS course's
    // crab in a steady turn and what the linear model cannot express).
    assert!(
        scores[1] < scores[0],
        "field + network {:.2} vs linear {:.2}",
        scores[1],
        scores[0]
    );
}

#[test]
fn the_reported_accuracy_holds_on_the_second_half_of_the_drive() {
    let rows = drive();
    let half = rows.last().unwrap().t / 2.0;
    let (first, second): (Vec<&Row>, Vec<&Row>) = rows.iter().partition(|r| r.t < half);
    let cal = calibrate(&first, ModelKind::Field).unwrap();
    let (w1, w2) = common::accuracy::coverage(second.iter().map(|r| {
        let (h, a) = cal
            .correct_mag_with_accuracy(r.mag, r.roll, r.pitch)
            .unwrap();
        (wrap_180(h - r.reference).abs(), a)
    }));
    println!(
        "real car: {:.1} % of the errors within the accuracy, {:.1} % within twice it",
        100.0 * w1,
        100.0 * w2
    );
    assert!((0.60..=0.75).contains(&w1), "{w1}");
    assert!((0.90..=0.97).contains(&w2), "{w2}");
}
