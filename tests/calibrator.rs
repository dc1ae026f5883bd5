//! The Rust API end to end: training, correction, the seam, the window,
//! determinism, model files and every error path.

use magcal::sim::Rng;
use magcal::sim::{paper_draw, test_set, SensorErrors, SimConfig};
use magcal::wrap_180;
use magcal::{Calibrator, Config, Error};

fn errors() -> SensorErrors {
    SensorErrors {
        bias_x: 0.3,
        bias_y: -0.2,
        sf_x: 1.4,
        sf_y: 1.1,
        declination_deg: 9.0,
    }
}

/// A calibrator fed `n` noise-free samples of `e` over the whole circle.
fn fed(e: &SensorErrors, n: usize, config: Config) -> Calibrator {
    let mut cal = Calibrator::new(config).unwrap();
    for i in 0..n {
        let t = i as f64 * 360.0 / n as f64;
        cal.add_sample(e.compass_of(e.measure(t, [0.0, 0.0])), t)
            .unwrap();
    }
    cal
}

fn max_error(cal: &Calibrator, e: &SensorErrors) -> f64 {
    (0..3600)
        .map(|k| {
            let t = k as f64 * 0.1;
            let c = e.compass_of(e.measure(t, [0.0, 0.0]));
            wrap_180(cal.correct(c).unwrap() - t).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn trains_and_corrects_across_the_seam() {
    let e = errors();
    let mut cal = fed(&e, 720, Config::default());
    let report = cal.train().unwrap();
    assert_eq!(report.samples_used, 720);
    assert_eq!(report.samples_rejected, 0);
    assert!(report.train_rms_deg < 0.05, "{report:?}");
    assert!((report.max_gap_deg - 0.5).abs() < 1e-9);
    assert!(report.iterations > 0);
    // The correction's constant part carries the declination.
    assert!(wrap_180(report.offset_deg + 9.0).abs() < 5.0, "{report:?}");
    assert!(max_error(&cal, &e) < 0.1);
    // Headings just either side of north come out either side of north.
    for t in [359.9, 359.99, 0.0, 0.01, 0.1] {
        let c = e.compass_of(e.measure(t, [0.0, 0.0]));
        let h = cal.correct(c).unwrap();
        assert!((0.0..360.0).contains(&h));
        assert!(wrap_180(h - t).abs() < 0.1, "{t} -> {h}");
    }
    // Any finite input is a heading: a full turn more or less changes nothing.
    let c = 123.4;
    let h = cal.correct(c).unwrap();
    assert!(wrap_180(cal.correct(c + 720.0).unwrap() - h).abs() < 1e-9);
    assert!(wrap_180(cal.correct(c - 3600.0).unwrap() - h).abs() < 1e-9);
}

#[test]
fn add_samples_is_all_or_nothing() {
    let mut cal = Calibrator::new(Config::default()).unwrap();
    cal.add_samples(&[1.0, 2.0, 370.0], &[3.0, 4.0, -5.0])
        .unwrap();
    let got: Vec<(f64, Option<f64>)> = cal
        .samples()
        .map(|s| (s.compass_deg, s.reference_deg))
        .collect();
    assert_eq!(
        got,
        vec![(1.0, Some(3.0)), (2.0, Some(4.0)), (10.0, Some(355.0))]
    );
    assert!(matches!(
        cal.add_samples(&[1.0, f64::NAN], &[1.0, 2.0]),
        Err(Error::InvalidArgument(_))
    ));
    assert!(matches!(
        cal.add_samples(&[1.0], &[1.0, 2.0]),
        Err(Error::InvalidArgument(_))
    ));
    assert_eq!(cal.sample_count(), 3);
}

#[test]
fn mag_samples_keep_their_levelled_field() {
    let mut cal = Calibrator::new(Config::default()).unwrap();
    // Level sensor, heading 90: body field (0, -H, Z).
    cal.add_mag_sample([0.0, -20.0, 45.0], 0.0, 0.0, 91.0)
        .unwrap();
    let s = cal.samples().next().unwrap();
    assert!((s.compass_deg - 90.0).abs() < 1e-12);
    assert_eq!(s.reference_deg, Some(91.0));
    let f = s.field.unwrap();
    assert_eq!(
        (f.mag, f.roll_deg, f.pitch_deg),
        ([0.0, -20.0, 45.0], 0.0, 0.0)
    );
    assert!((f.levelled.x).abs() < 1e-12 && (f.levelled.y + 20.0).abs() < 1e-12);
    cal.add_sample(10.0, 12.0).unwrap();
    assert!(cal.samples().nth(1).unwrap().field.is_none());
}

#[test]
fn window_is_bounded_and_retraining_follows_the_environment() {
    let config = Config {
        max_samples: 720,
        ..Config::default()
    };
    let old = errors();
    let mut cal = fed(&old, 720, config.clone());
    cal.train().unwrap();
    // The vehicle's iron changes: new samples push the old ones out.
    let new = SensorErrors {
        bias_x: -0.25,
        declination_deg: -4.0,
        ..old
    };
    for i in 0..720 {
        let t = i as f64 * 0.5;
        cal.add_sample(new.compass_of(new.measure(t, [0.0, 0.0])), t)
            .unwrap();
        assert!(cal.sample_count() <= 720);
    }
    assert_eq!(cal.sample_count(), 720);
    // Until retrained, the old model stays in use.
    assert!(max_error(&cal, &old) < 0.1);
    let report = cal.train().unwrap();
    assert!(max_error(&cal, &new) < 0.1);
    // Every old sample was pushed out, and the report says so.
    assert_eq!(report.samples_dropped, 720);
    assert_eq!(cal.train().unwrap().samples_dropped, 0);
    // The compass uncalibrated is far worse than the calibration promises.
    assert!(
        report.uncalibrated_rms_deg > 5.0 && report.cv_rms_deg < 0.5,
        "{report:?}"
    );
    cal.clear_samples();
    assert_eq!(cal.sample_count(), 0);
    assert!(cal.correct(50.0).is_ok());
}

#[test]
fn same_samples_and_seed_give_bit_identical_models() {
    let s = paper_draw(&SimConfig::paper(0.125), 77);
    let train = |seed| {
        let mut cal = Calibrator::new(Config {
            seed,
            ..Config::default()
        })
        .unwrap();
        for x in &s.training {
            cal.add_sample(x.compass_deg, x.true_deg).unwrap();
        }
        let r = cal.train().unwrap();
        (cal, r)
    };
    let (a, ra) = train(5);
    let (b, rb) = train(5);
    assert_eq!(ra, rb);
    assert_eq!(a.to_bytes().unwrap(), b.to_bytes().unwrap());
    for k in 0..1000 {
        let c = k as f64 * 0.36;
        assert_eq!(
            a.correct(c).unwrap().to_bits(),
            b.correct(c).unwrap().to_bits()
        );
    }
    let (c, _) = train(6);
    assert_ne!(
        a.model().unwrap().correction(),
        c.model().unwrap().correction()
    );
}

#[test]
fn model_files_round_trip_bit_identically() {
    let mut cal = fed(&errors(), 360, Config::default());
    let report = cal.train().unwrap();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("roundtrip");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.json");
    cal.save(&path).unwrap();
    let loaded = Calibrator::load(&path).unwrap();
    let from_bytes = Calibrator::from_bytes(&cal.to_bytes().unwrap()).unwrap();
    assert_eq!(loaded.report(), Some(&report));
    assert_eq!(loaded.config(), cal.config());
    assert_eq!(loaded.sample_count(), 0);
    let mut rng = Rng::new(1);
    for _ in 0..5000 {
        let c = rng.range(-720.0, 720.0);
        let want = cal.correct(c).unwrap().to_bits();
        assert_eq!(loaded.correct(c).unwrap().to_bits(), want);
        assert_eq!(from_bytes.correct(c).unwrap().to_bits(), want);
    }
    // No temporary file is left beside the model.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("model.json")]);
}

#[test]
fn a_failed_save_leaves_the_good_file_and_a_failed_train_the_good_model() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("failsafe");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.json");
    let mut cal = fed(&errors(), 360, Config::default());
    cal.train().unwrap();
    cal.save(&path).unwrap();
    let before = std::fs::read(&path).unwrap();
    let untrained = Calibrator::new(Config::default()).unwrap();
    assert!(matches!(untrained.save(&path), Err(Error::NotTrained)));
    assert_eq!(std::fs::read(&path).unwrap(), before);

    let h = cal.correct(42.0).unwrap();
    cal.clear_samples();
    for i in 0..100 {
        cal.add_sample(i as f64, i as f64).unwrap(); // only 0..100 degrees
    }
    assert!(matches!(cal.train(), Err(Error::InsufficientData(_))));
    assert_eq!(cal.correct(42.0).unwrap(), h);
}

#[test]
fn every_error_path_says_what_is_wrong() {
    let bad_config = Config {
        hidden_neurons: 0,
        ..Config::default()
    };
    assert!(matches!(
        Calibrator::new(bad_config),
        Err(Error::InvalidArgument(_))
    ));

    let mut cal = Calibrator::new(Config::default()).unwrap();
    for (c, r) in [
        (f64::NAN, 0.0),
        (0.0, f64::INFINITY),
        (f64::NEG_INFINITY, 1.0),
    ] {
        assert!(matches!(
            cal.add_sample(c, r),
            Err(Error::InvalidArgument(_))
        ));
    }
    assert!(matches!(
        cal.add_mag_sample([1.0, f64::NAN, 0.0], 0.0, 0.0, 0.0),
        Err(Error::InvalidArgument(_))
    ));
    assert!(matches!(
        cal.add_mag_sample([0.0, 0.0, 50.0], 0.0, 0.0, 0.0),
        Err(Error::InvalidArgument(_))
    ));
    assert!(matches!(
        cal.add_mag_sample([1.0, 0.0, 0.0], 0.0, 95.0, 0.0),
        Err(Error::InvalidArgument(_))
    ));
    assert_eq!(cal.sample_count(), 0, "rejected samples are not stored");

    assert!(matches!(cal.correct(10.0), Err(Error::NotTrained)));
    assert!(matches!(
        cal.correct_batch(&[1.0], &mut [0.0]),
        Err(Error::NotTrained)
    ));
    assert!(matches!(cal.to_bytes(), Err(Error::NotTrained)));

    // Too few samples: the message names the count needed and the gap.
    for i in 0..10 {
        cal.add_sample(i as f64 * 36.0, i as f64 * 36.0).unwrap();
    }
    match cal.train() {
        Err(Error::InsufficientData(m)) => {
            assert!(m.contains("need at least 49"), "{m}");
            assert!(m.contains("36.0 deg"), "{m}");
        }
        other => panic!("{other:?}"),
    }

    // A 90-degree gap: the message names it and the empty bins.
    let e = errors();
    let mut cal = Calibrator::new(Config::default()).unwrap();
    for i in 0..540 {
        let t = 90.0 + i as f64 * 0.5;
        cal.add_sample(e.compass_of(e.measure(t, [0.0, 0.0])), t)
            .unwrap();
    }
    match cal.train() {
        Err(Error::InsufficientData(m)) => {
            assert!(m.contains("90.5 deg"), "{m}");
            assert!(m.contains("0-90"), "{m}");
        }
        other => panic!("{other:?}"),
    }

    // Hard iron stronger than the Earth's field.
    let strong = SensorErrors {
        bias_x: 1.6,
        ..errors()
    };
    let mut cal = fed(&strong, 720, Config::default());
    match cal.train() {
        Err(Error::InsufficientData(m)) => assert!(m.contains("hard iron"), "{m}"),
        other => panic!("{other:?}"),
    }

    // A mirrored axis: the compass turns the other way.
    let mut cal = Calibrator::new(Config::default()).unwrap();
    for i in 0..720 {
        let t = i as f64 * 0.5;
        cal.add_sample(360.0 - t, t).unwrap();
    }
    match cal.train() {
        Err(Error::InsufficientData(m)) => assert!(m.contains("axis convention"), "{m}"),
        other => panic!("{other:?}"),
    }

    // Batch: length mismatch and a NaN anywhere write nothing.
    let mut cal = fed(&errors(), 360, Config::default());
    cal.train().unwrap();
    let mut out = [7.0; 3];
    assert!(matches!(
        cal.correct_batch(&[1.0, 2.0], &mut out),
        Err(Error::InvalidArgument(_))
    ));
    assert!(matches!(
        cal.correct_batch(&[1.0, f64::NAN, 3.0], &mut out),
        Err(Error::InvalidArgument(_))
    ));
    assert_eq!(out, [7.0; 3]);
    assert!(matches!(
        cal.correct(f64::NAN),
        Err(Error::InvalidArgument(_))
    ));

    // Files: missing, not JSON, not a model, wrong version, corrupt content.
    assert!(matches!(
        Calibrator::load("/nonexistent/dir/model.json"),
        Err(Error::Io(_))
    ));
    assert!(matches!(
        cal.save("/nonexistent/dir/model.json"),
        Err(Error::Io(_))
    ));
    let good = String::from_utf8(cal.to_bytes().unwrap()).unwrap();
    let cases = [
        ("not json".to_string(), "not JSON"),
        ("{\"a\": 1}".to_string(), "not a magcal model"),
        (
            good.replace("\"version\": 1", "\"version\": 999"),
            "version 999",
        ),
        (
            good.replace("\"hidden_neurons\": 12", "\"hidden_neurons\": 11"),
            "hidden neurons",
        ),
        (
            good.replace("\"c\": ", "\"c\": \"x\", \"old_c\": "),
            "corrupt",
        ),
        (
            good.replace("\"max_samples\": 10000", "\"max_samples\": 0"),
            "max_samples",
        ),
    ];
    for (text, needle) in cases {
        match Calibrator::from_bytes(text.as_bytes()) {
            Err(Error::Format(m)) => assert!(m.contains(needle), "{needle}: {m}"),
            other => panic!("{needle}: {other:?}"),
        }
    }
}

#[test]
fn disturbed_samples_are_rejected_and_counted() {
    let s = paper_draw(&SimConfig::paper(0.25), 3);
    let mut cal = Calibrator::new(Config::default()).unwrap();
    for x in &s.training {
        cal.add_sample(x.compass_deg, x.true_deg).unwrap();
    }
    let report = cal.train().unwrap();
    assert!(report.samples_rejected > 20, "{report:?}");
    assert!(report.samples_rejected < 300, "{report:?}");
    // The report's noise estimate is close to the simulated heading noise.
    assert!((0.5..3.0).contains(&report.noise_deg), "{report:?}");
    let mut rng = Rng::new(9);
    let clean = test_set(&s.errors, 960, 0.0, &mut rng);
    let rms = (clean
        .iter()
        .map(|x| wrap_180(cal.correct(x.compass_deg).unwrap() - x.true_deg).powi(2))
        .sum::<f64>()
        / clean.len() as f64)
        .sqrt();
    assert!(rms < 1.0, "rms {rms}");
}

#[test]
fn concurrent_saves_to_one_path_never_corrupt_it() {
    // `save` takes &self, so threads may share a calibrator and save at once.
    let mut a = fed(&errors(), 360, Config::default());
    a.train().unwrap();
    let mut b = fed(
        &errors(),
        360,
        Config {
            hidden_neurons: 3,
            ..Config::default()
        },
    );
    b.train().unwrap();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("race");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.json");
    for _ in 0..50 {
        std::thread::scope(|s| {
            for cal in [&a, &b, &a] {
                let path = &path;
                s.spawn(move || cal.save(path).unwrap());
            }
        });
        let loaded = Calibrator::load(&path).unwrap();
        let h = loaded.config().hidden_neurons;
        assert!(h == 12 || h == 3);
    }
    let leftovers = std::fs::read_dir(&dir).unwrap().count();
    assert_eq!(leftovers, 1, "temporary files left behind");
}

#[test]
fn io_errors_name_the_file() {
    match Calibrator::load("/nonexistent/magcal-model.json") {
        Err(e @ Error::Io(_)) => assert!(
            e.to_string().contains("/nonexistent/magcal-model.json"),
            "{e}"
        ),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_changed_magnetic_signature_is_followed_not_outvoted() {
    // Two turns: the first with one hard iron, the second (the newest 40 %)
    // after equipment was moved. The older samples outnumber the newer ones
    // at every heading, so a robust fit keeps them and rejects the newer,
    // and the model would be wrong for the vehicle as it is now: training
    // finds the change and fits the newest regime alone once it calibrates,
    // and until then refuses, keeping the previous model.
    let old = errors();
    let new = SensorErrors {
        bias_x: 0.0,
        bias_y: 0.15,
        ..old
    };
    let mut rng = Rng::new(5);
    let mut reading = |e: &SensorErrors, t: f64| {
        let extra = [0.035 * rng.normal(), 0.035 * rng.normal()];
        e.compass_of(e.measure(t, extra))
    };
    let mut cal = Calibrator::new(Config::default()).unwrap();
    for i in 0..576 {
        let t = i as f64 * 360.0 / 576.0;
        cal.add_sample(reading(&old, t), t).unwrap();
    }
    let before = cal.train().unwrap();
    assert_eq!(before.signature_change, None);
    let old_model = cal.model().unwrap().clone();
    // Half a turn after the change: found, but the newest regime alone
    // has a gap; the previous model stays in use.
    for i in 0..192 {
        let t = i as f64 * 360.0 / 384.0;
        cal.add_sample(reading(&new, t), t).unwrap();
    }
    match cal.train() {
        Err(Error::InsufficientData(m)) => {
            assert!(m.contains("signature seems to have changed"), "{m}");
            assert!(m.contains("of 768"), "{m}");
            assert!(m.contains("previous model stays in use"), "{m}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(cal.model(), Some(&old_model));
    // A full turn after the change: the newest regime calibrates alone.
    for i in 192..384 {
        let t = i as f64 * 360.0 / 384.0;
        cal.add_sample(reading(&new, t), t).unwrap();
    }
    let report = cal.train().unwrap();
    let since = report.signature_change.expect("the change is reported") as usize;
    assert!(
        (570..=600).contains(&since),
        "change found at sample {since}"
    );
    assert_eq!(report.samples_used as usize, 960 - since);
    // The older regime's samples are marked rejected.
    assert!(cal.samples().take(since).all(|s| s.rejected));
    let worst = (0..360)
        .map(|k| {
            let t = k as f64;
            let c = new.compass_of(new.measure(t, [0.0, 0.0]));
            wrap_180(cal.correct(c).unwrap() - t).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1.0, "worst error {worst}");

    // Collected again after the change, the samples calibrate the vehicle
    // as it is now, with no change to find.
    cal.clear_samples();
    for i in 0..720 {
        let t = i as f64 * 0.5;
        cal.add_sample(reading(&new, t), t).unwrap();
    }
    assert_eq!(cal.train().unwrap().signature_change, None);
    let worst = (0..360)
        .map(|k| {
            let t = k as f64;
            let c = new.compass_of(new.measure(t, [0.0, 0.0]));
            wrap_180(cal.correct(c).unwrap() - t).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1.0, "worst error {worst}");
}

#[test]
fn a_heading_models_change_is_found_once_the_newer_samples_are_the_majority() {
    // One turn of the older signature, then two turns of the newer: the
    // newer samples outvote the older at every heading, so the rejections
    // would mark the older ones disturbed and see no change. Each
    // stretch's own deviation card finds and places it.
    let old = errors();
    let new = SensorErrors {
        bias_x: 0.0,
        bias_y: 0.15,
        ..old
    };
    let mut rng = Rng::new(6);
    let mut reading = |e: &SensorErrors, t: f64| {
        let extra = [0.035 * rng.normal(), 0.035 * rng.normal()];
        e.compass_of(e.measure(t, extra))
    };
    let mut cal = Calibrator::new(Config::default()).unwrap();
    for i in 0..360 {
        let t = i as f64;
        cal.add_sample(reading(&old, t), t).unwrap();
    }
    for i in 0..600 {
        let t = (i as f64 * 720.0 / 600.0) % 360.0;
        cal.add_sample(reading(&new, t), t).unwrap();
    }
    let report = cal.train().unwrap();
    let since = report.signature_change.expect("the change is found") as usize;
    assert!(since.abs_diff(360) <= 5, "change found at sample {since}");
    assert_eq!(report.samples_used as usize, 960 - since);
    assert!(cal.samples().take(since).all(|s| s.rejected));
    let worst = max_error(&cal, &new);
    assert!(worst < 1.0, "worst error {worst}");
}

#[test]
fn passing_disturbances_over_several_turns_are_not_a_heading_models_change() {
    // Three turns of one signature, an eighth of the samples in passing
    // disturbances (stretches of 15 samples, up to 0.4 of the field, each
    // its own direction): no stretch of the window has a deviation card of
    // its own, and no change is found.
    let e = errors();
    for seed in 0..4 {
        let mut rng = Rng::new(70 + seed);
        let mut cal = Calibrator::new(Config {
            max_samples: 1200,
            ..Config::default()
        })
        .unwrap();
        let mut disturbance = [0.0, 0.0];
        for i in 0..1200 {
            let t = (i as f64 * 1080.0 / 1200.0) % 360.0;
            if i % 120 == 60 {
                let (a, m) = (rng.uniform() * 360.0, 0.1 + 0.3 * rng.uniform());
                let (s, c) = a.to_radians().sin_cos();
                disturbance = [m * c, m * s];
            } else if i % 120 == 75 {
                disturbance = [0.0, 0.0];
            }
            let extra = [
                disturbance[0] + 0.035 * rng.normal(),
                disturbance[1] + 0.035 * rng.normal(),
            ];
            cal.add_sample(e.compass_of(e.measure(t, extra)), t)
                .unwrap();
        }
        let report = cal.train().unwrap();
        assert_eq!(report.signature_change, None, "draw {seed}");
        assert!(max_error(&cal, &e) < 1.0, "draw {seed}");
    }
}

#[test]
fn a_self_scheduled_retraining_follows_the_vehicle_and_a_refusal_loses_nothing() {
    // The scenario of the test above, with the library training itself
    // every 96 samples instead of the user calling train.
    let old = errors();
    let new = SensorErrors {
        bias_x: 0.0,
        bias_y: 0.15,
        ..old
    };
    let mut rng = Rng::new(5);
    let mut reading = |e: &SensorErrors, t: f64| {
        let extra = [0.035 * rng.normal(), 0.035 * rng.normal()];
        e.compass_of(e.measure(t, extra))
    };
    let mut cal = Calibrator::new(Config {
        retrain_every: 96,
        ..Config::default()
    })
    .unwrap();
    assert_eq!(cal.trainings(), 0);
    assert!(cal.last_training_error().is_none());
    for i in 0..576 {
        let t = i as f64 * 360.0 / 576.0;
        // Every add succeeds and keeps its sample, whatever the training
        // it set off did.
        cal.add_sample(reading(&old, t), t).unwrap();
        assert_eq!(cal.sample_count(), i + 1);
        assert_eq!(cal.trainings(), (i as u64 + 1) / 96, "after {} adds", i + 1);
        if i == 95 {
            // A quarter of the circle: refused, and the reason kept.
            match cal.last_training_error() {
                Some(Error::InsufficientData(m)) => assert!(m.contains("gap"), "{m}"),
                other => panic!("{other:?}"),
            }
            assert!(!cal.is_trained());
        }
    }
    // The sixth scheduled training saw the whole circle.
    assert!(cal.last_training_error().is_none());
    assert_eq!(cal.report().unwrap().samples_used, 576);
    let mut old_model = cal.model().unwrap().clone();
    let worst = max_error(&cal, &old);
    assert!(worst < 1.0, "worst error {worst}");

    // A quarter turn after the change the newest samples are outvoted (a
    // model of the older regime), half a turn after it the scheduled
    // training finds the change but the newest regime does not calibrate
    // yet: the previous model stays.
    for i in 0..192 {
        let t = i as f64 * 360.0 / 384.0;
        cal.add_sample(reading(&new, t), t).unwrap();
        if i == 95 {
            assert_eq!(cal.trainings(), 7);
            assert!(cal.last_training_error().is_none());
            assert!(cal.model() != Some(&old_model));
            old_model = cal.model().unwrap().clone();
        }
    }
    assert_eq!((cal.trainings(), cal.sample_count()), (8, 768));
    match cal.last_training_error() {
        Some(Error::InsufficientData(m)) => {
            assert!(m.contains("signature seems to have changed"), "{m}")
        }
        other => panic!("{other:?}"),
    }
    assert!(cal.model() == Some(&old_model), "the model changed");
    // A full turn after it: the model follows the vehicle as it is now.
    for i in 192..384 {
        let t = i as f64 * 360.0 / 384.0;
        cal.add_sample(reading(&new, t), t).unwrap();
    }
    assert_eq!(cal.trainings(), 10);
    assert!(cal.last_training_error().is_none());
    let since = cal.report().unwrap().signature_change.expect("change") as usize;
    assert!((570..=600).contains(&since), "change found at {since}");
    assert!(max_error(&cal, &new) < 1.0);

    // A called training restarts the count, and so does clearing.
    cal.train().unwrap();
    assert_eq!(cal.trainings(), 11);
    for i in 0..95 {
        cal.add_sample(reading(&new, i as f64), i as f64).unwrap();
    }
    assert_eq!(cal.trainings(), 11);
    cal.clear_samples();
    for i in 0..95 {
        let t = i as f64 * 360.0 / 96.0;
        cal.add_sample(reading(&new, t), t).unwrap();
    }
    assert_eq!(cal.trainings(), 11);
    cal.add_sample(reading(&new, 356.25), 356.25).unwrap();
    assert_eq!(cal.trainings(), 12);
    // A batch trains where the count falls within it.
    let t: Vec<f64> = (0..200).map(|i| i as f64 * 1.8).collect();
    let c: Vec<f64> = t.iter().map(|&t| reading(&new, t)).collect();
    cal.add_samples(&c, &t).unwrap();
    assert_eq!((cal.trainings(), cal.sample_count()), (14, 296));

    // The setting is part of the model file; a file written before it
    // existed loads with it off.
    let bytes = cal.to_bytes().unwrap();
    assert_eq!(
        Calibrator::from_bytes(&bytes)
            .unwrap()
            .config()
            .retrain_every,
        96
    );
    let mut file: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    let removed = file["config"]
        .as_object_mut()
        .unwrap()
        .remove("retrain_every");
    assert_eq!(removed, Some(serde_json::json!(96)));
    let older = serde_json::to_vec(&file).unwrap();
    assert_eq!(
        Calibrator::from_bytes(&older)
            .unwrap()
            .config()
            .retrain_every,
        0
    );
}

/// `warm_start`: a refit after the window moved on starts from the model in
/// use, for the default network and for the field model's network, and
/// takes fewer iterations to a model as accurate; the same history gives
/// the same model.
#[test]
fn a_warm_start_refits_from_the_model_in_use() {
    use magcal::sim::{vehicle_draw, VehicleConfig};
    let paper = paper_draw(&SimConfig::paper(0.125), 21);
    let car = vehicle_draw(&VehicleConfig::car(3.0, 0.125), 21);
    type Add<'a> = Box<dyn Fn(&mut Calibrator, usize) + 'a>;
    type Score<'a> = Box<dyn Fn(&Calibrator) -> f64 + 'a>;
    let rms = |e: Vec<f64>| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    let cases: [(&str, usize, Add, Score); 2] = [
        (
            "network",
            paper.training.len(),
            Box::new(|cal, i| {
                let x = &paper.training[i];
                cal.add_sample(x.compass_deg, x.true_deg).unwrap();
            }),
            Box::new(|cal| {
                rms(test_set(&paper.errors, 720, 0.0, &mut Rng::new(5))
                    .iter()
                    .map(|x| wrap_180(cal.correct(x.compass_deg).unwrap() - x.true_deg))
                    .collect())
            }),
        ),
        (
            "field",
            car.training.len(),
            Box::new(|cal, i| {
                let x = &car.training[i];
                cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
                    .unwrap();
            }),
            Box::new(|cal| {
                rms(car
                    .test
                    .iter()
                    .map(|x| {
                        wrap_180(
                            cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap() - x.true_deg,
                        )
                    })
                    .collect())
            }),
        ),
    ];
    for (name, n, add, score) in cases {
        let refit = |warm_start: bool| {
            let mut cal = Calibrator::new(Config {
                warm_start,
                max_samples: (n - 60) as u32,
                ..Config::default()
            })
            .unwrap();
            (0..n - 60).for_each(|i| add(&mut cal, i));
            cal.train().unwrap();
            // The window moves on by 60 samples, and is trained again.
            (n - 60..n).for_each(|i| add(&mut cal, i));
            let report = cal.train().unwrap();
            (report, score(&cal), cal.to_bytes().unwrap())
        };
        let (cold, cold_rms, _) = refit(false);
        let (warm, warm_rms, warm_file) = refit(true);
        println!(
            "{name}: cold {} iterations, RMS {cold_rms:.3}; warm {} iterations, RMS {warm_rms:.3}",
            cold.iterations, warm.iterations
        );
        assert!(warm.iterations < cold.iterations, "{name}");
        assert!((warm_rms - cold_rms).abs() < 0.05, "{name}");
        assert_eq!(
            refit(true).2,
            warm_file,
            "{name}: the same history, the same model"
        );
    }
}

/// A reference that states its accuracy weighs its sample by it: on a car
/// whose every other reference is a course taken at walking speed (8 deg
/// of noise, stated as such), the fit with the stated accuracies errs on
/// the noise-free test set about as the good half alone does, far less
/// than the same samples without; a stated
/// accuracy beyond 15 deg keeps the reading without its reference; a
/// negative or non-finite accuracy is refused and adds nothing.
#[test]
fn a_reference_weighs_its_sample_by_its_stated_accuracy() {
    use magcal::sim::{vehicle_draw, VehicleConfig};
    let car = vehicle_draw(&VehicleConfig::car(3.0, 0.0), 5);
    let mut rng = Rng::new(11);
    let noisy: Vec<(f64, f64)> = car
        .training
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let sd = if i % 2 == 0 { 8.0 } else { 0.5 };
            (s.true_deg + sd * rng.normal(), sd)
        })
        .collect();
    // 0: the stated accuracies ignored; 1: given; 2: the good half alone.
    let rms = |feed: u8| {
        let mut cal = Calibrator::new(Config::default()).unwrap();
        for (s, &(reference, sd)) in car.training.iter().zip(&noisy) {
            if feed == 2 && sd > 1.0 {
                continue;
            }
            if feed == 1 {
                cal.add_mag_sample_with_accuracy(s.mag, s.roll_deg, s.pitch_deg, reference, sd)
                    .unwrap();
            } else {
                cal.add_mag_sample(s.mag, s.roll_deg, s.pitch_deg, reference)
                    .unwrap();
            }
        }
        cal.train().unwrap();
        let sum: f64 = car
            .test
            .iter()
            .map(|x| {
                let h = cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap();
                wrap_180(h - x.true_deg).powi(2)
            })
            .sum();
        (sum / car.test.len() as f64).sqrt()
    };
    let (plain, weighted, good) = (rms(0), rms(1), rms(2));
    println!(
        "noise-free test RMS: {plain:.3} deg without the accuracies, {weighted:.3} with, \
         {good:.3} on the good half alone"
    );
    // The noisy half, weighed by its accuracy, costs a third or less of
    // what it costs unweighed (0.235 and 0.258 against 0.233 here).
    assert!(
        weighted - good < 0.3 * (plain - good),
        "{weighted} vs {plain}, {good}"
    );

    let mut cal = Calibrator::new(Config::default()).unwrap();
    let s = &car.training[0];
    cal.add_mag_sample_with_accuracy(s.mag, s.roll_deg, s.pitch_deg, 10.0, 1.5)
        .unwrap();
    cal.add_mag_sample_with_accuracy(s.mag, s.roll_deg, s.pitch_deg, 10.0, 180.0)
        .unwrap();
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        let e = cal
            .add_mag_sample_with_accuracy(s.mag, s.roll_deg, s.pitch_deg, 10.0, bad)
            .unwrap_err();
        assert!(matches!(e, Error::InvalidArgument(_)), "{e:?}");
    }
    let kept: Vec<_> = cal.samples().collect();
    assert_eq!(kept.len(), 2);
    assert_eq!(kept[0].reference_accuracy_deg, Some(1.5));
    assert_eq!(kept[0].reference_deg, Some(10.0));
    assert_eq!(
        (kept[1].reference_deg, kept[1].reference_accuracy_deg),
        (None, None)
    );
}
