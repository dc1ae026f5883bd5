//! The heading accuracy that a correction reports: on a drive that goes on
//! after the training, with noise and disturbed stretches, 60 to 75 % of
//! the errors lie within the reported accuracy and 90 to 97 % within twice
//! it; disturbed readings get a larger accuracy than clean ones.

use magcal::sim::{vehicle_draw, VehicleConfig};
use magcal::{wrap_180, Calibrator, Config};

mod common;

/// (fraction within the accuracy, within twice it, mean accuracy of the
/// disturbed readings, of the clean ones) over the second half of a drive
/// trained on the first.
fn score(cfg: &VehicleConfig, seed: u64) -> (f64, f64, f64, f64) {
    let cfg = VehicleConfig {
        samples: 2 * cfg.samples,
        turns: 2.0 * cfg.turns,
        ..cfg.clone()
    };
    let s = vehicle_draw(&cfg, seed);
    let (train, test) = s.training.split_at(s.training.len() / 2);
    let mut cal = Calibrator::new(Config::default()).unwrap();
    for x in train {
        cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
            .unwrap();
    }
    cal.train().unwrap();
    let (mut pairs, mut disturbed, mut clean) = (vec![], vec![], vec![]);
    for x in test {
        let (h, a) = cal
            .correct_mag_with_accuracy(x.mag, x.roll_deg, x.pitch_deg)
            .unwrap();
        assert_eq!(h, cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg).unwrap());
        pairs.push((wrap_180(h - x.true_deg).abs(), a));
        if x.disturbed {
            disturbed.push(a);
        } else {
            clean.push(a);
        }
    }
    let (within, within2) = common::accuracy::coverage(pairs);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    (within, within2, mean(&disturbed), mean(&clean))
}

#[test]
fn the_reported_accuracy_is_calibrated_on_simulated_vehicles() {
    for (name, cfg) in [
        ("car", VehicleConfig::car(3.0, 0.125)),
        ("boat", VehicleConfig::boat(0.125)),
        ("handheld", VehicleConfig::handheld(0.125)),
    ] {
        let (mut w1, mut w2) = (0.0, 0.0);
        let draws = 4;
        for seed in 0..draws {
            let (a, b, disturbed, clean) = score(&cfg, 60 + seed);
            println!(
                "{name} {seed}: {:.0} % within the accuracy, {:.0} % within twice it; \
                 accuracy {disturbed:.2} deg disturbed, {clean:.2} clean",
                100.0 * a,
                100.0 * b
            );
            assert!(disturbed > clean, "{name}: {disturbed} vs {clean}");
            w1 += a / draws as f64;
            w2 += b / draws as f64;
        }
        println!("{name}: {:.1} % / {:.1} %", 100.0 * w1, 100.0 * w2);
        assert!((0.60..=0.75).contains(&w1), "{name}: {w1}");
        assert!((0.90..=0.97).contains(&w2), "{name}: {w2}");
    }
}
