//! Vehicle currents (auxiliary inputs): a field that follows a current,
//! fitted as an offset per unit jointly with hard and soft iron, against
//! the same vehicle without the interference (`sim::currents_draw`).

use magcal::sim::{currents_draw, CurrentProfile, CurrentsConfig, CurrentsScenario};
use magcal::{wrap_180, AuxState, Calibrator, Config, Error};

/// RMS heading error on the scenario's noise-free test readings, degrees,
/// about the mean offset where `about_offset` (a reference-free fit gives
/// magnetic heading).
fn test_rms(cal: &Calibrator, s: &CurrentsScenario, aux: bool, about_offset: bool) -> f64 {
    let n = cal.config().aux_inputs as usize;
    let errors: Vec<f64> = s
        .test
        .iter()
        .map(|x| {
            let h = if aux {
                cal.correct_mag_aux(
                    x.sample.mag,
                    x.sample.roll_deg,
                    x.sample.pitch_deg,
                    &x.aux[..n],
                )
            } else {
                cal.correct_mag(x.sample.mag, x.sample.roll_deg, x.sample.pitch_deg)
            };
            wrap_180(h.unwrap() - x.sample.true_deg)
        })
        .collect();
    let mean = if about_offset {
        errors.iter().sum::<f64>() / errors.len() as f64
    } else {
        0.0
    };
    (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt()
}

fn config(aux_inputs: u32) -> Config {
    Config {
        aux_inputs,
        ..Config::default()
    }
}

/// Trains on the training samples with their reference, compensating the
/// profile's inputs where `aux`.
fn referenced(s: &CurrentsScenario, inputs: usize, aux: bool) -> Calibrator {
    let n = if aux { inputs } else { 0 };
    let mut cal = Calibrator::new(config(n as u32)).unwrap();
    for x in &s.training {
        let v = &x.sample;
        cal.add_mag_sample_aux(v.mag, v.roll_deg, v.pitch_deg, v.reference_deg, &x.aux[..n])
            .unwrap();
    }
    cal.train().unwrap();
    cal
}

#[test]
fn compensation_brings_the_drone_and_electric_car_within_0_2_deg_of_no_interference() {
    for make in [CurrentsConfig::drone, CurrentsConfig::electric_car] {
        for interference in [0.3, 1.0] {
            for seed in 1..=2 {
                let cfg = make(interference);
                let inputs = cfg.profile.inputs();
                let s = currents_draw(&cfg, seed);
                let twin = currents_draw(
                    &CurrentsConfig {
                        interference: 0.0,
                        ..cfg.clone()
                    },
                    seed,
                );
                let clean = test_rms(&referenced(&twin, inputs, false), &twin, false, false);
                let cal = referenced(&s, inputs, true);
                let compensated = test_rms(&cal, &s, true, false);
                let report = cal.report().unwrap();
                assert_eq!(report.aux.len(), 1);
                assert_eq!(report.aux[0].state, AuxState::Fitted);
                // The fitted offset is the simulated one, to a few per cent:
                // in 3-D for the drone; the car's levelled form sees the
                // vertical part only through its 3 degrees of tilt.
                let (got, want) = (report.aux[0].per_unit, s.per_unit[0]);
                let axes = if cfg.profile == CurrentProfile::Drone {
                    3
                } else {
                    2
                };
                let err = (0..axes)
                    .map(|j| (got[j] - want[j]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let size = want[..axes].iter().map(|x| x * x).sum::<f64>().sqrt();
                assert!(
                    err < 0.05 * size,
                    "{:?} {interference} {seed}: {got:?} vs {want:?}",
                    cfg.profile
                );
                assert!(report.aux[0].heading_error_deg > 1.0, "{report:?}");
                let plain = referenced(&s, inputs, false);
                let uncompensated = test_rms(&plain, &s, false, false);
                println!(
                    "{:?} {:.0} % seed {seed}: no interference {clean:.3}, compensated \
                     {compensated:.3}, uncompensated {uncompensated:.3} deg",
                    cfg.profile,
                    100.0 * interference
                );
                assert!(
                    compensated < clean + 0.2,
                    "{:?} {interference} {seed}: {compensated} vs {clean}",
                    cfg.profile
                );
                assert!(uncompensated > compensated + 0.5, "{uncompensated}");
            }
        }
    }
}

#[test]
fn switched_loads_are_two_inputs_fitted_together() {
    let cfg = CurrentsConfig::switched_loads(0.15);
    let s = currents_draw(&cfg, 3);
    let twin = currents_draw(
        &CurrentsConfig {
            interference: 0.0,
            ..cfg.clone()
        },
        3,
    );
    let clean = test_rms(&referenced(&twin, 2, false), &twin, false, false);
    let cal = referenced(&s, 2, true);
    let report = cal.report().unwrap();
    assert_eq!(
        report.aux.iter().map(|a| a.state).collect::<Vec<_>>(),
        [AuxState::Fitted, AuxState::Fitted]
    );
    assert!(test_rms(&cal, &s, true, false) < clean + 0.2);
}

#[test]
fn an_input_that_never_varies_changes_nothing_to_the_bit() {
    let cfg = CurrentsConfig::electric_car(0.0);
    let s = currents_draw(&cfg, 4);
    let plain = referenced(&s, 1, false);
    let mut held = Calibrator::new(config(1)).unwrap();
    for x in &s.training {
        let v = &x.sample;
        held.add_mag_sample_aux(v.mag, v.roll_deg, v.pitch_deg, v.reference_deg, &[7.5])
            .unwrap();
    }
    let report = held.train().unwrap();
    assert_eq!(report.aux[0].state, AuxState::Constant);
    assert_eq!(report.aux[0].per_unit, [0.0; 3]);
    for x in &s.test {
        let v = &x.sample;
        let a = plain.correct_mag(v.mag, v.roll_deg, v.pitch_deg).unwrap();
        let b = held
            .correct_mag_aux(v.mag, v.roll_deg, v.pitch_deg, &[x.aux[0]])
            .unwrap();
        assert_eq!(a.to_bits(), b.to_bits());
    }
}

#[test]
fn a_model_without_aux_inputs_corrects_as_before_to_the_bit() {
    let cfg = CurrentsConfig::drone(0.0);
    let s = currents_draw(&cfg, 5);
    let cal = referenced(&s, 1, false);
    // The model file says nothing of auxiliary inputs...
    let bytes = cal.to_bytes().unwrap();
    let text = String::from_utf8(bytes.clone()).unwrap();
    assert!(!text.contains("aux"), "{text}");
    let loaded = Calibrator::from_bytes(&bytes).unwrap();
    assert_eq!(loaded.model().unwrap().aux_inputs(), 0);
    // ...and every form corrects alike.
    let mag: Vec<[f64; 3]> = s.test.iter().map(|x| x.sample.mag).collect();
    let roll: Vec<f64> = s.test.iter().map(|x| x.sample.roll_deg).collect();
    let pitch: Vec<f64> = s.test.iter().map(|x| x.sample.pitch_deg).collect();
    let mut batch = vec![0.0; mag.len()];
    let mut batch_aux = vec![0.0; mag.len()];
    cal.correct_mag_batch(&mag, &roll, &pitch, &mut batch)
        .unwrap();
    cal.correct_mag_batch_aux(&mag, &roll, &pitch, &[], &mut batch_aux)
        .unwrap();
    for i in 0..mag.len() {
        let h = cal.correct_mag(mag[i], roll[i], pitch[i]).unwrap();
        let h_aux = cal.correct_mag_aux(mag[i], roll[i], pitch[i], &[]).unwrap();
        let h_loaded = loaded.correct_mag(mag[i], roll[i], pitch[i]).unwrap();
        let (a, acc) = cal
            .correct_mag_with_accuracy(mag[i], roll[i], pitch[i])
            .unwrap();
        let (b, acc_aux) = cal
            .correct_mag_with_accuracy_aux(mag[i], roll[i], pitch[i], &[])
            .unwrap();
        for other in [h_aux, h_loaded, batch[i], batch_aux[i], a, b] {
            assert_eq!(h.to_bits(), other.to_bits());
        }
        assert_eq!(acc.to_bits(), acc_aux.to_bits());
    }
    // The batch add trains the same model as one add at a time.
    let mut batched = Calibrator::new(config(0)).unwrap();
    let t = &s.training;
    batched
        .add_mag_samples(
            &t.iter().map(|x| x.sample.mag).collect::<Vec<_>>(),
            &t.iter().map(|x| x.sample.roll_deg).collect::<Vec<_>>(),
            &t.iter().map(|x| x.sample.pitch_deg).collect::<Vec<_>>(),
            &t.iter().map(|x| x.sample.reference_deg).collect::<Vec<_>>(),
        )
        .unwrap();
    batched.train().unwrap();
    assert_eq!(batched.to_bytes().unwrap(), bytes);
}

#[test]
fn the_stationary_procedure_fixes_the_offsets_and_a_reference_free_turn_keeps_them() {
    let cfg = CurrentsConfig::drone(1.0);
    let s = currents_draw(&cfg, 6);
    let mut cal = Calibrator::new(config(1)).unwrap();
    for x in &s.stationary {
        let v = &x.sample;
        cal.add_field_sample_aux(v.mag, v.roll_deg, v.pitch_deg, &x.aux[..1])
            .unwrap();
    }
    let err = cal.train().unwrap_err();
    assert!(
        matches!(&err, Error::InsufficientData(m) if m.contains("stationary")),
        "{err}"
    );
    assert!(!cal.is_trained());
    let kept = cal.aux_offsets();
    let want = s.per_unit[0];
    let size = want.iter().map(|x| x * x).sum::<f64>().sqrt();
    let off = (0..3)
        .map(|j| (kept[0][j] - want[j]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(off < 0.02 * size, "{kept:?} vs {want:?}");
    // The heading calibration, without a reference, the current held: the
    // stationary offset is kept (a training with it varying fits its own,
    // as a referenced one does).
    cal.clear_samples();
    let held = s.training.iter().map(|x| x.aux[0]).sum::<f64>() / s.training.len() as f64;
    for x in &s.training {
        let v = &x.sample;
        let field = v.mag;
        let mag = [
            field[0] - want[0] * (x.aux[0] - held),
            field[1] - want[1] * (x.aux[0] - held),
            field[2] - want[2] * (x.aux[0] - held),
        ];
        cal.add_field_sample_aux(mag, v.roll_deg, v.pitch_deg, &[held])
            .unwrap();
    }
    let report = cal.train().unwrap();
    assert_eq!(report.aux[0].state, AuxState::Kept);
    assert_eq!(report.aux[0].per_unit, kept[0]);
    let compensated = test_rms(&cal, &s, true, true);
    let twin = currents_draw(
        &CurrentsConfig {
            interference: 0.0,
            ..cfg.clone()
        },
        6,
    );
    let mut clean = Calibrator::new(config(0)).unwrap();
    for x in &twin.training {
        let v = &x.sample;
        clean
            .add_field_sample(v.mag, v.roll_deg, v.pitch_deg)
            .unwrap();
    }
    clean.train().unwrap();
    let clean = test_rms(&clean, &twin, false, true);
    println!("stationary, then reference-free: {compensated:.3} vs {clean:.3} deg");
    assert!(compensated < clean + 0.2, "{compensated} vs {clean}");
}

/// Trains on the training samples without their reference (the shape
/// alone), compensating the profile's inputs where `aux`.
fn unreferenced(s: &CurrentsScenario, inputs: usize, aux: bool) -> Calibrator {
    let n = if aux { inputs } else { 0 };
    let mut cal = Calibrator::new(config(n as u32)).unwrap();
    for x in &s.training {
        let v = &x.sample;
        cal.add_field_sample_aux(v.mag, v.roll_deg, v.pitch_deg, &x.aux[..n])
            .unwrap();
    }
    cal.train().unwrap();
    cal
}

#[test]
fn without_a_reference_the_shape_fits_the_offsets_of_the_car_and_drone() {
    for make in [CurrentsConfig::electric_car, CurrentsConfig::drone] {
        for interference in [0.3, 1.0] {
            for seed in 1..=2 {
                let cfg = make(interference);
                let inputs = cfg.profile.inputs();
                let s = currents_draw(&cfg, seed);
                let twin = currents_draw(
                    &CurrentsConfig {
                        interference: 0.0,
                        ..cfg.clone()
                    },
                    seed,
                );
                // Magnetic heading: the error about its mean offset.
                let clean = test_rms(&unreferenced(&twin, inputs, false), &twin, false, true);
                let cal = unreferenced(&s, inputs, true);
                let compensated = test_rms(&cal, &s, true, true);
                let report = cal.report().unwrap();
                assert_eq!(report.aux.len(), 1);
                assert_eq!(report.aux[0].state, AuxState::Fitted, "{report:?}");
                let (got, want) = (report.aux[0].per_unit, s.per_unit[0]);
                let err = (0..2)
                    .map(|j| (got[j] - want[j]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let size = want[..2].iter().map(|x| x * x).sum::<f64>().sqrt();
                let uncompensated = test_rms(&unreferenced(&s, inputs, false), &s, false, true);
                println!(
                    "{:?} {:.0} % seed {seed}, no reference: no interference {clean:.3}, \
                     compensated {compensated:.3}, uncompensated {uncompensated:.3} deg; \
                     horizontal offset error {:.2} %",
                    cfg.profile,
                    100.0 * interference,
                    100.0 * err / size
                );
                // The 3-D form's offset of the drone at 30 % is small against
                // the readings' noise: 4.6 % off on seed 1 (examples/currents
                // prints the worst of five seeds).
                let tolerance = if cfg.profile == CurrentProfile::Drone {
                    0.1
                } else {
                    0.05
                };
                assert!(
                    err < tolerance * size,
                    "{:?} {interference} {seed}: {got:?} vs {want:?}",
                    cfg.profile
                );
                assert!(
                    compensated < clean + 0.2,
                    "{:?} {interference} {seed}: {compensated} vs {clean}",
                    cfg.profile
                );
                assert!(uncompensated > compensated + 0.5, "{uncompensated}");
            }
        }
    }
}

#[test]
fn without_a_reference_an_input_that_follows_the_heading_is_not_fitted() {
    // No field follows the current here: the shape is the vehicle's own.
    let cfg = CurrentsConfig::electric_car(0.0);
    let s = currents_draw(&cfg, 7);
    let mut cal = Calibrator::new(config(1)).unwrap();
    let mut constant = Calibrator::new(config(1)).unwrap();
    for x in &s.training {
        let v = &x.sample;
        let a = 100.0 * v.true_deg.to_radians().sin();
        cal.add_field_sample_aux(v.mag, v.roll_deg, v.pitch_deg, &[a])
            .unwrap();
        constant
            .add_field_sample_aux(v.mag, v.roll_deg, v.pitch_deg, &[7.5])
            .unwrap();
    }
    let report = cal.train().unwrap();
    assert_eq!(report.aux[0].state, AuxState::NotSeparable);
    assert_eq!(report.aux[0].per_unit, [0.0; 3]);
    let report = constant.train().unwrap();
    assert_eq!(report.aux[0].state, AuxState::Constant);
    assert_eq!(report.aux[0].per_unit, [0.0; 3]);
}

#[test]
fn an_input_that_follows_the_heading_is_flagged_not_separable() {
    let cfg = CurrentsConfig::electric_car(0.5);
    let s = currents_draw(&cfg, 7);
    let mut cal = Calibrator::new(config(1)).unwrap();
    for x in &s.training {
        let v = &x.sample;
        // Braking into the same turn: the current follows the heading.
        let a = 100.0 * v.true_deg.to_radians().sin();
        cal.add_mag_sample_aux(v.mag, v.roll_deg, v.pitch_deg, v.reference_deg, &[a])
            .unwrap();
    }
    let report = cal.train().unwrap();
    assert_eq!(report.aux[0].state, AuxState::NotSeparable);
    assert_eq!(report.aux[0].per_unit, [0.0; 3]);
}

#[test]
fn wrong_counts_and_bad_values_are_refused_naming_them() {
    let mut cal = Calibrator::new(config(2)).unwrap();
    let bad = |e: Error, want: &str| match e {
        Error::InvalidArgument(m) => assert!(m.contains(want), "{m}"),
        other => panic!("{other}"),
    };
    bad(
        cal.add_mag_sample([1.0, 0.0, 0.5], 0.0, 0.0, 10.0)
            .unwrap_err(),
        "takes 2",
    );
    bad(
        cal.add_mag_sample_aux([1.0, 0.0, 0.5], 0.0, 0.0, 10.0, &[1.0])
            .unwrap_err(),
        "1 auxiliary inputs given",
    );
    bad(cal.add_sample(1.0, 2.0).unwrap_err(), "auxiliary");
    bad(
        cal.add_field_sample_aux([1.0, 0.0, 0.5], 0.0, 0.0, &[1.0, f64::NAN])
            .unwrap_err(),
        "aux[1]",
    );
    // A batch is all or nothing, the bad element's index named.
    let mag = [[1.0, 0.0, 0.5]; 4];
    let zeros = [0.0; 4];
    let mut aux = [1.0; 8];
    aux[5] = f64::INFINITY;
    bad(
        cal.add_mag_samples_aux(&mag, &zeros, &zeros, &zeros, &aux)
            .unwrap_err(),
        "sample 2",
    );
    bad(
        cal.add_field_samples_aux(&mag, &zeros, &zeros, &aux[..6])
            .unwrap_err(),
        "need 8 values",
    );
    assert_eq!(cal.sample_count(), 0);
    let mut plain = Calibrator::new(config(0)).unwrap();
    let mut pitch = zeros;
    pitch[3] = 95.0;
    bad(
        plain.add_field_samples(&mag, &zeros, &pitch).unwrap_err(),
        "sample 3",
    );
    assert_eq!(plain.sample_count(), 0);
    assert!(Calibrator::new(config(5)).is_err());
}

#[test]
fn older_model_files_load_as_taking_no_inputs() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/models");
    let mut loaded = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            let cal = Calibrator::load(&path).unwrap();
            assert_eq!(cal.config().aux_inputs, 0);
            assert_eq!(cal.model().unwrap().aux_inputs(), 0);
            assert!(cal.aux_offsets().is_empty());
            // The forms with inputs take none, and correct alike.
            let m = [0.8, -0.3, 0.4];
            assert_eq!(
                cal.correct_mag(m, 2.0, -1.0).unwrap().to_bits(),
                cal.correct_mag_aux(m, 2.0, -1.0, &[]).unwrap().to_bits()
            );
            assert!(cal.correct_mag_aux(m, 2.0, -1.0, &[1.0]).is_err());
            loaded += 1;
        }
    }
    assert!(loaded >= 3, "{loaded}");
}
