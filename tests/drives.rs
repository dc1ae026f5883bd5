//! Simulated real drives (issue 21; `magcal::sim::drive_draw`), replayed
//! as `examples/drives` does: what the old gates refused calibrates now,
//! what is not determined is still refused, and online the readings get a
//! corrected heading once the car has turned through half the circle.
//! The figures are in docs/real-drives.md; these are the floors they must
//! keep.

#[path = "common/drives.rs"]
mod drives;

use drives::{half_split, half_split_truth, online, WINDOW_S};
use magcal::sim::{drive_draw, DriveConfig, Route};
use magcal::{Config, Error};

const SEEDS: [u64; 2] = [1, 2];

/// A drive on `route` without the signature change, for the half splits.
fn unchanged(route: Route, seed: u64) -> magcal::sim::Drive {
    drive_draw(
        &DriveConfig {
            change_at: 2.0,
            ..DriveConfig::new(route)
        },
        seed,
    )
}

#[test]
fn a_half_split_calibrates_where_the_fit_is_determined_and_says_why_where_not() {
    for route in Route::all() {
        for seed in SEEDS {
            let drive = unchanged(route, seed);
            let (report, scored) = half_split(&drive, &Config::default());
            let truth = half_split_truth(&drive);
            match (route, report) {
                // The highway's first half keeps within 20 degrees of one
                // direction: it determines no soft iron across it.
                (Route::Highway, Err(Error::InsufficientData(m))) => {
                    assert!(m.contains("determine the hard and soft iron"), "{m}")
                }
                (Route::Highway, other) => panic!("{route:?} {seed}: {other:?}"),
                (_, Ok(r)) => {
                    assert_eq!(scored.corrected(), 1.0);
                    // Within a degree and a half of the fit that knows
                    // which readings the loads disturbed (0.3 is the
                    // issue's target: not met on roundabouts yet).
                    assert!(
                        scored.median() < truth.median() + 1.5,
                        "{route:?} {seed}: median {} against {} ({r:?})",
                        scored.median(),
                        truth.median()
                    );
                    assert!(scored.quantile(0.9) < 20.0, "{route:?} {seed}");
                }
                (_, Err(e)) => panic!("{route:?} {seed}: refused: {e}"),
            }
        }
    }
}

#[test]
fn online_the_readings_are_corrected_once_the_car_has_turned_half_the_circle() {
    let config = Config {
        max_samples: WINDOW_S as u32,
        ..Config::default()
    };
    for route in [Route::UrbanGrid, Route::Roundabouts, Route::Commute] {
        for seed in SEEDS {
            let drive = drive_draw(&DriveConfig::new(route), seed);
            let o = online(&drive, &config);
            let after = o
                .trace
                .iter()
                .filter(|(t, _, _)| *t as usize > o.turned_half_at)
                .count();
            let share = after as f64 / (drive.samples.len() - o.turned_half_at - 1) as f64;
            // The accuracy holds most errors (the 60-75 % and
            // 90-97 % are not met on every route and seed yet).
            assert!(
                o.scored.within(1.0) > 0.6 && o.scored.within(2.0) > 0.88,
                "{route:?} {seed}: {} within the accuracy, {} within twice it",
                o.scored.within(1.0),
                o.scored.within(2.0)
            );
            assert!(
                share >= 0.95,
                "{route:?} {seed}: {share} corrected after 180 deg"
            );
            assert!(
                o.refused * 2 <= o.refits,
                "{route:?} {seed}: {} of {} refits refused: {:?}",
                o.refused,
                o.refits,
                o.reasons
            );
            // Where it corrects, not far from the fit that knows which
            // readings the loads disturbed (the target, 0.3 deg,
            // is met in town, not on roundabouts, where loads on for
            // minutes at a time cost any fit that cannot tell 1 to 2 deg:
            // docs/real-drives.md).
            assert!(
                o.scored.median() < o.truth.median() + 2.5,
                "{route:?} {seed}: median {} against {}",
                o.scored.median(),
                o.truth.median()
            );
        }
    }
}

/// A window that keeps its headings: after a full turn, ten minutes one
/// way fill the newest-samples window with one direction, which does not
/// determine the field fit; with `keep_per_sector` the turn's samples,
/// kept by heading, still anchor it, and a found change drops them.
#[test]
fn a_window_that_keeps_its_headings_still_calibrates_after_a_long_straight() {
    use magcal::sim::{vehicle_draw, VehicleConfig};
    let car = vehicle_draw(
        &VehicleConfig {
            samples: 720,
            turns: 2.0,
            ..VehicleConfig::car(2.0, 0.0)
        },
        3,
    );
    let straight: Vec<_> = car.training.iter().filter(|s| s.true_deg < 8.0).collect();
    let calibrate = |keep_per_sector: u32| {
        let mut cal = magcal::Calibrator::new(Config {
            max_samples: 600,
            keep_per_sector,
            ..Config::default()
        })
        .unwrap();
        for s in &car.training {
            cal.add_mag_sample(s.mag, s.roll_deg, s.pitch_deg, s.reference_deg)
                .unwrap();
        }
        for k in 0..600 {
            let s = straight[k % straight.len()];
            cal.add_mag_sample(s.mag, s.roll_deg, s.pitch_deg, s.reference_deg)
                .unwrap();
        }
        (cal.train(), cal)
    };
    match calibrate(0).0 {
        Err(Error::InsufficientData(m)) => {
            assert!(m.contains("determine the hard and soft iron"), "{m}")
        }
        other => panic!("{other:?}"),
    }
    let (report, cal) = calibrate(20);
    let report = report.expect("the kept turn anchors the fit");
    // The window's 600 and up to 20 kept in each of the 35 other sectors
    // (the two turns put about 20 in each; the reference's noise moves a
    // few across sector edges).
    let used = report.samples_used as usize;
    assert!((600 + 30 * 20..=600 + 35 * 20).contains(&used), "{used}");
    let worst = car
        .test
        .iter()
        .map(|x| {
            let (h, _) = cal
                .correct_mag_with_accuracy(x.mag, x.roll_deg, x.pitch_deg)
                .unwrap();
            magcal::wrap_180(h - x.true_deg).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 2.0, "worst error {worst}");
}

/// On the simulated commute the kept headings spare most refusals.
#[test]
fn kept_headings_spare_the_commute_its_refusals() {
    for seed in SEEDS {
        let drive = drive_draw(&DriveConfig::new(Route::Commute), seed);
        let refused = |keep_per_sector: u32| {
            online(
                &drive,
                &Config {
                    max_samples: WINDOW_S as u32,
                    keep_per_sector,
                    ..Config::default()
                },
            )
            .refused
        };
        let (without, with) = (refused(0), refused(30));
        assert!(
            with * 2 <= without,
            "seed {seed}: {with} refused, {without} without"
        );
    }
}

/// Without a reference a shape fit of part of the circle must refuse, not
/// calibrate wrongly: the highway's first half (16 degrees of heading, its
/// readings blurred by switched loads) was accepted, erring by some 120
/// degrees. Every reference-free half split either refuses or calibrates
/// to within a few degrees. (That the town routes refuse is issue 21's
/// open failure: docs/real-drives.md.)
#[test]
fn without_a_reference_a_partial_circle_refuses_rather_than_misleads() {
    use drives::half_split_unreferenced;
    for route in Route::all() {
        for seed in SEEDS {
            let drive = unchanged(route, seed);
            match half_split_unreferenced(&drive, &Config::default()) {
                (Ok(r), scored) => assert!(
                    scored.median() < 5.0,
                    "{route:?} {seed}: median {} ({r:?})",
                    scored.median()
                ),
                (Err(Error::InsufficientData(_)), _) => {}
                (Err(e), _) => panic!("{route:?} {seed}: {e}"),
            }
        }
    }
    let highway = unchanged(Route::Highway, 2);
    match half_split_unreferenced(&highway, &Config::default()).0 {
        Err(Error::InsufficientData(m)) => assert!(m.contains("do not lie on one ellipse"), "{m}"),
        other => panic!("{other:?}"),
    }
}

/// In a turn the phone's accelerometer leans with the pull and the heading
/// errs by several degrees: the accuracy of a turning reading grows with
/// its attitude's departure (`field::AttitudeSpread`), so that its errors
/// are within twice it about as often as a straight reading's. A saved
/// and loaded calibration gives the same accuracy to the bit.
#[test]
fn the_accuracy_grows_in_turns_where_the_pull_tilts_the_phone() {
    for route in [Route::UrbanGrid, Route::Roundabouts, Route::Commute] {
        let (mut turning, mut straight) = (vec![], vec![]);
        for seed in SEEDS {
            let drive = unchanged(route, seed);
            let n = drive.samples.len();
            let mut cal = magcal::Calibrator::new(Config::default()).unwrap();
            for s in drive.samples[..n / 2]
                .iter()
                .filter(|s| drives::referenced(s))
            {
                cal.add_mag_sample(s.mag, s.roll_deg, s.pitch_deg, s.course_deg)
                    .unwrap();
            }
            cal.train().unwrap();
            let loaded = magcal::Calibrator::from_bytes(&cal.to_bytes().unwrap()).unwrap();
            for s in &drive.samples[n / 2..] {
                let (h, acc) = cal
                    .correct_mag_with_accuracy(s.mag, s.roll_deg, s.pitch_deg)
                    .unwrap();
                let again = loaded
                    .correct_mag_with_accuracy(s.mag, s.roll_deg, s.pitch_deg)
                    .unwrap();
                assert_eq!(
                    (h.to_bits(), acc.to_bits()),
                    (again.0.to_bits(), again.1.to_bits())
                );
                let e = magcal::wrap_180(h - s.mean_true_deg).abs();
                if s.load_on {
                    continue;
                }
                if s.turned_deg > 5.0 {
                    turning.push((e, acc));
                } else {
                    straight.push((e, acc));
                }
            }
        }
        let within2 = |v: &[(f64, f64)]| {
            v.iter().filter(|(e, a)| *e <= 2.0 * a).count() as f64 / v.len() as f64
        };
        let mean_acc = |v: &[(f64, f64)]| v.iter().map(|p| p.1).sum::<f64>() / v.len() as f64;
        let (t, s) = (within2(&turning), within2(&straight));
        println!(
            "{route:?}: turning {} readings {:.0} % within twice the accuracy (mean {:.1}), \
             straight {:.0} % (mean {:.1})",
            turning.len(),
            100.0 * t,
            mean_acc(&turning),
            100.0 * s,
            mean_acc(&straight)
        );
        assert!(
            turning.len() > 50,
            "{route:?}: {} turning readings",
            turning.len()
        );
        assert!(
            t >= 0.9,
            "{route:?}: turning readings {t} within twice the accuracy"
        );
        assert!(mean_acc(&turning) > 1.5 * mean_acc(&straight), "{route:?}");
    }
}
