//! The field model on a simulated car whose hard iron is three times the
//! Earth's horizontal field: the compass heading sweeps only part of the
//! circle, heading-only calibration is refused, and the field model
//! calibrates from the magnetometer vector, level or tilted, clean or with
//! 12.5 % of the samples disturbed. Scored on fresh noise-free readings.

use magcal::sim::{vehicle_draw, VehicleConfig, VehicleScenario};
use magcal::{wrap_180, Calibrator, Config, Error, FieldVariant, ModelKind};

const DRAWS: u64 = 5;

fn trained(s: &VehicleScenario, model: ModelKind) -> Result<Calibrator, Error> {
    let mut cal = Calibrator::new(Config {
        model,
        ..Config::default()
    })?;
    for x in &s.training {
        cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)?;
    }
    cal.train()?;
    Ok(cal)
}

/// RMS error (degrees) over the noise-free test set.
fn rms0(cal: &Calibrator, s: &VehicleScenario) -> f64 {
    let se: f64 = s
        .test
        .iter()
        .map(|x| {
            let h = cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap();
            wrap_180(h - x.true_deg).powi(2)
        })
        .sum();
    (se / s.test.len() as f64).sqrt()
}

#[test]
fn the_field_model_calibrates_a_car_that_heading_calibration_refuses() {
    for (tilt_deg, disturbed) in [(0.0, 0.0), (0.0, 0.125), (3.0, 0.0), (3.0, 0.125)] {
        let cfg = VehicleConfig::car(tilt_deg, disturbed);
        let mut scores = vec![];
        for seed in 0..DRAWS {
            let s = vehicle_draw(&cfg, 500 + seed);
            // The compass heading covers only part of the circle.
            let refusal = trained(&s, ModelKind::Network).unwrap_err().to_string();
            assert!(
                refusal.contains("does not turn once") && refusal.contains("add_mag_sample"),
                "{refusal}"
            );
            let cal = trained(&s, ModelKind::Field).unwrap();
            let report = cal.report().unwrap();
            assert_eq!(report.model, ModelKind::Field);
            let field = report.field.unwrap();
            // The Earth's horizontal field is the unit; soft iron moves it
            // by up to 10 % per entry.
            assert!((field.field_strength - 1.0).abs() < 0.25, "{field:?}");
            let variant = if tilt_deg > 0.0 {
                FieldVariant::LevelledTilt
            } else {
                FieldVariant::Levelled
            };
            assert_eq!(field.variant, variant, "{field:?}");
            if disturbed > 0.0 {
                assert!(
                    report.samples_rejected > 0,
                    "tilt {tilt_deg}: nothing rejected"
                );
            }
            scores.push(rms0(&cal, &s));
        }
        let mean = scores.iter().sum::<f64>() / scores.len() as f64;
        let worst = scores.iter().copied().fold(0.0, f64::max);
        println!(
            "tilt {tilt_deg} deg, {disturbed} disturbed: RMS0 mean {mean:.3}, worst {worst:.3}"
        );
        assert!(
            mean <= 0.30,
            "tilt {tilt_deg}, {disturbed}: mean RMS0 {mean:.3}"
        );
        assert!(
            worst <= 0.45,
            "tilt {tilt_deg}, {disturbed}: worst RMS0 {worst:.3}"
        );
    }
}

#[test]
fn the_3d_field_model_calibrates_a_boat_and_a_handheld_device() {
    for (name, cfg) in [
        ("boat", VehicleConfig::boat(0.0)),
        ("boat, disturbed", VehicleConfig::boat(0.125)),
        ("handheld", VehicleConfig::handheld(0.0)),
        ("handheld, disturbed", VehicleConfig::handheld(0.125)),
    ] {
        let mut scores = vec![];
        for seed in 0..DRAWS {
            let s = vehicle_draw(&cfg, 700 + seed);
            let cal = trained(&s, ModelKind::Field).unwrap();
            let field = cal.report().unwrap().field.unwrap();
            assert_eq!(field.variant, FieldVariant::Body, "{name}");
            scores.push(rms0(&cal, &s));
        }
        let mean = scores.iter().sum::<f64>() / scores.len() as f64;
        let worst = scores.iter().copied().fold(0.0, f64::max);
        println!("{name}: RMS0 mean {mean:.3}, worst {worst:.3}");
        assert!(mean <= 0.30, "{name}: mean RMS0 {mean:.3}");
        // A hand-held device at 12.5 % disturbed keeps a few disturbed
        // samples that move its field but hardly its heading (rejection
        // reads heading residuals): its worst draw scores 0.47.
        assert!(worst <= 0.5, "{name}: worst RMS0 {worst:.3}");
    }
}

#[test]
fn tilt_terms_matter_on_a_tilted_car_and_the_network_never_hurts() {
    let s = vehicle_draw(&VehicleConfig::car(3.0, 0.0), 77);
    let linear = trained(&s, ModelKind::HardSoftIron).unwrap();
    let field = trained(&s, ModelKind::Field).unwrap();
    let (l, f) = (rms0(&linear, &s), rms0(&field, &s));
    assert!(l < 0.4, "hard and soft iron alone: {l}");
    // The network adds nothing the linear model lacks here, and must not
    // make it worse by more than noise.
    assert!(f < l + 0.05, "field + network {f} vs linear {l}");
}

#[test]
fn a_field_model_corrects_readings_not_headings_and_round_trips_through_its_file() {
    let s = vehicle_draw(&VehicleConfig::car(2.0, 0.0), 3);
    let cal = trained(&s, ModelKind::Field).unwrap();
    let err = cal.correct(123.0).unwrap_err().to_string();
    assert!(err.contains("correct_mag"), "{err}");
    let mut out = [0.0; 1];
    assert!(cal.correct_batch(&[123.0], &mut out).is_err());

    let again = Calibrator::from_bytes(&cal.to_bytes().unwrap()).unwrap();
    assert_eq!(again.config().model, ModelKind::Field);
    for x in s.test.iter().step_by(9) {
        assert_eq!(
            again.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap(),
            cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap()
        );
    }
    // The batch form gives the same, all or nothing.
    let mag: Vec<[f64; 3]> = s.test.iter().map(|x| x.mag).collect();
    let roll: Vec<f64> = s.test.iter().map(|x| x.roll_deg).collect();
    let pitch: Vec<f64> = s.test.iter().map(|x| x.pitch_deg).collect();
    let mut batch = vec![0.0; mag.len()];
    cal.correct_mag_batch(&mag, &roll, &pitch, &mut batch)
        .unwrap();
    for (i, x) in s.test.iter().enumerate() {
        assert_eq!(
            batch[i],
            cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap()
        );
    }
    let mut bad_pitch = pitch.clone();
    bad_pitch[5] = f64::NAN;
    let mut untouched = vec![-1.0; mag.len()];
    let err = cal
        .correct_mag_batch(&mag, &roll, &bad_pitch, &mut untouched)
        .unwrap_err();
    assert!(err.to_string().contains("reading 5"), "{err}");
    assert!(untouched.iter().all(|&x| x == -1.0));
}

#[test]
fn a_field_model_needs_every_sample_to_carry_its_field() {
    let s = vehicle_draw(&VehicleConfig::car(0.0, 0.0), 4);
    let mut cal = Calibrator::new(Config {
        model: ModelKind::Field,
        ..Config::default()
    })
    .unwrap();
    for x in &s.training {
        cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
            .unwrap();
    }
    cal.add_sample(10.0, 20.0).unwrap();
    let err = cal.train().unwrap_err().to_string();
    assert!(
        err.contains("1 of 961 samples carry no magnetometer field"),
        "{err}"
    );
    // A heading model still corrects the compass heading of a reading.
    let heading = trained(
        &vehicle_draw(
            &VehicleConfig {
                hard_iron_ratio: 0.4,
                ..VehicleConfig::car(0.0, 0.0)
            },
            5,
        ),
        ModelKind::Network,
    )
    .unwrap();
    let x = &s.test[100];
    let via_mag = heading.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap();
    let compass = magcal::compass_heading(x.mag, x.roll_deg, x.pitch_deg).unwrap();
    assert_eq!(via_mag, heading.correct(compass).unwrap());
}

#[test]
fn a_field_model_corrects_compass_headings_where_they_determine_the_true_heading() {
    // Hard iron half the field, level: the compass heading turns once with
    // the vehicle, so a program that corrects compass headings keeps
    // working with a field model.
    let cfg = VehicleConfig {
        hard_iron_ratio: 0.5,
        ..VehicleConfig::car(0.0, 0.0)
    };
    let s = vehicle_draw(&cfg, 9);
    let cal = trained(&s, ModelKind::Field).unwrap();
    let (mut se_heading, mut se_mag) = (0.0, 0.0);
    for x in &s.test {
        let compass = magcal::compass_heading(x.mag, x.roll_deg, x.pitch_deg).unwrap();
        se_heading += wrap_180(cal.correct(compass).unwrap() - x.true_deg).powi(2);
        se_mag +=
            wrap_180(cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap() - x.true_deg).powi(2);
    }
    let n = s.test.len() as f64;
    let (via_heading, via_mag) = ((se_heading / n).sqrt(), (se_mag / n).sqrt());
    // The compass heading goes through the fitted locus, the reading
    // through its own field: they differ by the fit's small misfit.
    assert!(
        via_heading < 0.2,
        "through the compass heading: {via_heading} deg RMS"
    );
    assert!(
        (via_heading - via_mag).abs() < 0.05,
        "{via_heading} against {via_mag} through the reading"
    );
    let mut out = vec![0.0; 2];
    cal.correct_batch(&[10.0, 200.0], &mut out).unwrap();
    assert_eq!(out[0], cal.correct(10.0).unwrap());
}

/// A calibrator fed `s`'s training readings without their reference.
fn trained_without_reference(s: &VehicleScenario) -> Result<Calibrator, Error> {
    let mut cal = Calibrator::new(Config::default())?;
    for x in &s.training {
        cal.add_field_sample(x.mag, x.roll_deg, x.pitch_deg)?;
    }
    cal.train()?;
    Ok(cal)
}

/// RMS error (degrees) over the noise-free test set after removing the
/// mean error: a reference-free calibration gives magnetic heading, one
/// constant offset (declination, mounting yaw) from the true heading.
fn rms0_about_offset(cal: &Calibrator, s: &VehicleScenario) -> (f64, f64) {
    let e: Vec<f64> = s
        .test
        .iter()
        .map(|x| wrap_180(cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap() - x.true_deg))
        .collect();
    let mean = e.iter().sum::<f64>() / e.len() as f64;
    let ms = e.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / e.len() as f64;
    (ms.sqrt(), mean)
}

#[test]
fn without_a_reference_the_readings_shape_calibrates_to_magnetic_heading() {
    // (scenario, form, limit on every draw's RMS0 about its offset)
    let cases = [
        ("boat", VehicleConfig::boat(0.0), FieldVariant::Body, 1.0),
        (
            "boat, disturbed",
            VehicleConfig::boat(0.125),
            FieldVariant::Body,
            1.0,
        ),
        (
            "handheld",
            VehicleConfig::handheld(0.0),
            FieldVariant::Body,
            1.0,
        ),
        (
            "handheld, disturbed",
            VehicleConfig::handheld(0.125),
            FieldVariant::Body,
            1.0,
        ),
        (
            "level car",
            VehicleConfig::car(0.0, 0.0),
            FieldVariant::Levelled,
            0.3,
        ),
        (
            "level car, disturbed",
            VehicleConfig::car(0.0, 0.125),
            FieldVariant::Levelled,
            0.3,
        ),
        // A car tilting by 3 degrees: through the tilt, the vertical field
        // and the vertical hard iron leak into the levelled field; an
        // ellipse alone takes that for noise (1.5-2.2 deg RMS0), the tilt
        // terms fitted with it remove it (0.20, worst 0.23; disturbed 0.29,
        // worst 0.40).
        (
            "car, 3 deg tilt",
            VehicleConfig::car(3.0, 0.0),
            FieldVariant::LevelledTilt,
            0.5,
        ),
        (
            "car, 3 deg tilt, disturbed",
            VehicleConfig::car(3.0, 0.125),
            FieldVariant::LevelledTilt,
            0.5,
        ),
    ];
    for (name, cfg, variant, limit) in cases {
        let mut scores = vec![];
        for seed in 0..DRAWS {
            let s = vehicle_draw(&cfg, 900 + seed);
            let cal = trained_without_reference(&s).unwrap();
            let report = cal.report().unwrap();
            let field = report.field.unwrap();
            assert!(field.reference_free, "{name}");
            assert_eq!(field.variant, variant, "{name}");
            assert_eq!(report.model, ModelKind::HardSoftIron, "{name}");
            assert_eq!(report.offset_deg, 0.0, "{name}: no reference, no offset");
            let (rms, offset) = rms0_about_offset(&cal, &s);
            // Magnetic heading is the true heading less the declination
            // (-14 deg), off by the soft iron's rotation, which no reading
            // shows.
            assert!((offset - 14.0).abs() < 8.0, "{name}: offset {offset}");
            if cfg.disturbed_fraction > 0.0 {
                assert!(report.samples_rejected > 0, "{name}: nothing rejected");
            }
            scores.push(rms);
        }
        let mean = scores.iter().sum::<f64>() / scores.len() as f64;
        let worst = scores.iter().copied().fold(0.0, f64::max);
        println!("{name}, no reference: RMS0 about the offset mean {mean:.3}, worst {worst:.3}");
        assert!(worst <= limit, "{name}: worst {worst:.3} > {limit}");
    }
}

#[test]
fn a_few_referenced_samples_fix_the_offset_of_a_reference_free_fit() {
    let s = vehicle_draw(&VehicleConfig::boat(0.0), 21);
    let mut cal = Calibrator::new(Config::default()).unwrap();
    for (i, x) in s.training.iter().enumerate() {
        // GNSS for the first 40 readings only: 30 degrees of heading, too
        // few to calibrate on their own.
        if i < 40 {
            cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
                .unwrap();
        } else {
            cal.add_field_sample(x.mag, x.roll_deg, x.pitch_deg)
                .unwrap();
        }
    }
    let report = cal.train().unwrap();
    assert!(report.field.unwrap().reference_free);
    assert!((report.offset_deg + 14.0).abs() < 8.0, "{report:?}");
    let (rms, mean) = rms0_about_offset(&cal, &s);
    // The offset of 40 references from one stretch of heading is as good
    // as the fit is there (its error wanders by a few tenths round the
    // circle) plus their noise averaged (0.5 / sqrt(40) deg).
    assert!(mean.abs() < 1.0, "offset left {mean}");
    assert!(rms < 1.0, "{rms}");
    // The referenced samples took no part in the shape: their error is
    // out of sample.
    assert!(
        report.cv_rms_deg > 0.0 && report.cv_rms_deg < 2.0,
        "{report:?}"
    );
}

#[test]
fn once_the_referenced_samples_calibrate_the_others_are_left_out() {
    let s = vehicle_draw(&VehicleConfig::car(0.0, 0.0), 22);
    let mut cal = Calibrator::new(Config::default()).unwrap();
    for x in &s.training {
        cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
            .unwrap();
        cal.add_field_sample(x.mag, x.roll_deg, x.pitch_deg)
            .unwrap();
    }
    let report = cal.train().unwrap();
    assert_eq!(report.model, ModelKind::Field);
    assert!(!report.field.unwrap().reference_free);
    assert_eq!(report.samples_used as usize, s.training.len());
    assert!(rms0(&cal, &s) < 0.3);
    // Unused samples are not marked rejected.
    assert!(cal
        .samples()
        .filter(|x| x.reference_deg.is_none())
        .all(|x| !x.rejected));

    // A heading model has no use for readings without a reference.
    let mut heading = Calibrator::new(Config {
        model: ModelKind::Network,
        ..Config::default()
    })
    .unwrap();
    for x in &s.training {
        heading
            .add_field_sample(x.mag, x.roll_deg, x.pitch_deg)
            .unwrap();
    }
    let err = heading.train().unwrap_err().to_string();
    assert!(err.contains("no reference heading"), "{err}");
}

#[test]
fn a_reference_free_model_round_trips_and_refuses_what_it_cannot_fit() {
    let s = vehicle_draw(&VehicleConfig::handheld(0.0), 23);
    let cal = trained_without_reference(&s).unwrap();
    let again = Calibrator::from_bytes(&cal.to_bytes().unwrap()).unwrap();
    assert_eq!(again.report(), cal.report());
    for x in s.test.iter().step_by(7) {
        assert_eq!(
            again.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap(),
            cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap()
        );
    }
    // Half a turn of readings leaves a gap the shape cannot bridge.
    let half = VehicleScenario {
        training: s.training[..s.training.len() / 4].to_vec(),
        test: vec![],
    };
    let err = trained_without_reference(&half).unwrap_err().to_string();
    assert!(err.contains("full circle"), "{err}");
    let few = VehicleScenario {
        training: s.training[..10].to_vec(),
        test: vec![],
    };
    let err = trained_without_reference(&few).unwrap_err().to_string();
    assert!(
        err.contains("10 field readings, need at least 20")
            && err.contains("without reference headings"),
        "{err}"
    );
}

#[test]
fn the_network_learns_what_the_field_model_cannot_express() {
    // The vehicle's own electrics add a field that follows the heading
    // (second and third harmonics): hard and soft iron cannot express it,
    // the network on the field model's heading learns it.
    let cfg = VehicleConfig {
        electrics: 0.05,
        ..VehicleConfig::car(0.0, 0.0)
    };
    for seed in 0..3 {
        let s = vehicle_draw(&cfg, 40 + seed);
        let linear = trained(&s, ModelKind::HardSoftIron).unwrap();
        let field = trained(&s, ModelKind::Field).unwrap();
        let (l, f) = (rms0(&linear, &s), rms0(&field, &s));
        println!("electrics: hard and soft iron {l:.3}, with the network {f:.3}");
        assert!(l > 1.0, "the effect shows: {l}");
        assert!(f < 0.3 * l && f < 0.4, "the network learns it: {f} vs {l}");
    }
}

#[test]
fn a_hard_iron_that_steps_is_found_and_the_newest_regime_fitted() {
    // Four turns at 150 samples a turn; a device switched on after three
    // moves the hard iron by half the horizontal field. A window of 600.
    let cfg = VehicleConfig {
        samples: 630,
        turns: 4.2,
        hard_iron_step: [0.0, 0.5, 0.0],
        step_at: 450.0 / 630.0,
        ..VehicleConfig::car(3.0, 0.0)
    };
    let s = vehicle_draw(&cfg, 8);
    let mut cal = Calibrator::new(Config::default()).unwrap();
    for x in &s.training[..450] {
        cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
            .unwrap();
    }
    assert_eq!(cal.train().unwrap().signature_change, None);
    let before = cal.clone();
    for x in &s.training[450..] {
        cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
            .unwrap();
    }
    let report = cal.train().unwrap();
    let since = report.signature_change.expect("the step is found") as usize;
    assert!((440..=460).contains(&since), "found at {since}");
    let rms = |cal: &Calibrator| {
        let e: Vec<f64> = s.training[460..]
            .iter()
            .map(|x| {
                wrap_180(cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap() - x.true_deg)
            })
            .collect();
        (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt()
    };
    let (old, new) = (rms(&before), rms(&cal));
    println!("after the step: the old model {old:.2} deg, the refit {new:.2}");
    assert!(old > 5.0 && new < 1.5, "{old} {new}");
}

#[test]
fn a_step_in_a_fast_sensors_ten_minutes_is_found_and_placed() {
    // The same drive at 40 samples a second, a window of ten minutes (24 000
    // samples): the change search scores its candidates on a thinned window
    // and places the change on every sample.
    let rate = 40;
    let cfg = VehicleConfig {
        samples: 630 * rate,
        turns: 4.2,
        hard_iron_step: [0.0, 0.5, 0.0],
        step_at: 450.0 / 630.0,
        ..VehicleConfig::car(3.0, 0.0)
    };
    let s = vehicle_draw(&cfg, 8);
    let mut cal = Calibrator::new(Config {
        max_samples: 600 * rate as u32,
        ..Config::default()
    })
    .unwrap();
    let step = 450 * rate;
    for x in &s.training[..step] {
        cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
            .unwrap();
    }
    assert_eq!(cal.train().unwrap().signature_change, None);
    for x in &s.training[step..] {
        cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
            .unwrap();
    }
    let report = cal.train().unwrap();
    let since = report.signature_change.expect("the step is found") as usize;
    // The window's first sample is the drive's 1200th (30 s).
    let at = since + 30 * rate;
    println!("step at sample {step}, found at {at}");
    assert!(at.abs_diff(step) <= 2 * rate, "found at {at}, not {step}");
    let e: Vec<f64> = s.training[step + 10 * rate..]
        .iter()
        .map(|x| wrap_180(cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap() - x.true_deg))
        .collect();
    let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
    println!("after the step: the refit {rms:.2} deg");
    assert!(rms < 1.5, "{rms}");
}

#[test]
fn passing_disturbances_are_not_taken_for_a_change() {
    for (name, cfg) in [
        ("car", VehicleConfig::car(3.0, 0.125)),
        ("boat", VehicleConfig::boat(0.125)),
        ("handheld", VehicleConfig::handheld(0.125)),
    ] {
        for seed in 0..DRAWS {
            let s = vehicle_draw(&cfg, 500 + seed);
            let cal = trained(&s, ModelKind::Field).unwrap();
            assert_eq!(
                cal.report().unwrap().signature_change,
                None,
                "{name} {seed}"
            );
        }
    }
}
