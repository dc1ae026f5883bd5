//! Vehicle currents: the heading error of simulated vehicles whose
//! magnetometer sees a field that follows a current (a drone's motors, an
//! electric car's traction current, a car's switched loads), with the
//! offsets per unit fitted (`Config::aux_inputs`), without them, and of the
//! same vehicle without the interference, with a reference heading and
//! without any (the offsets from the shape alone); the stationary
//! procedure; and the training time with two auxiliary inputs against
//! none. docs/currents.md's tables are what this
//! prints.
//!
//! `cargo run --release --example currents`

use std::time::Instant;

use magcal::sim::{currents_draw, CurrentProfile, CurrentsConfig, CurrentsScenario};
use magcal::{wrap_180, Calibrator, Config};

const SEEDS: u64 = 5;

/// A vehicle of `sim::currents_draw` at a level of interference.
type Vehicle = fn(f64) -> CurrentsConfig;

/// RMS error on the noise-free test readings, degrees (about the mean
/// offset where `about_offset`: a reference-free fit gives magnetic
/// heading).
fn test_rms(cal: &Calibrator, s: &CurrentsScenario, n: usize, about_offset: bool) -> f64 {
    let e: Vec<f64> = s
        .test
        .iter()
        .map(|x| {
            let v = &x.sample;
            let h = cal
                .correct_mag_aux(v.mag, v.roll_deg, v.pitch_deg, &x.aux[..n])
                .expect("a correction");
            wrap_180(h - v.true_deg)
        })
        .collect();
    let mean = if about_offset {
        e.iter().sum::<f64>() / e.len() as f64
    } else {
        0.0
    };
    (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / e.len() as f64).sqrt()
}

fn trained(s: &CurrentsScenario, n: usize) -> Calibrator {
    let mut cal = Calibrator::new(Config {
        aux_inputs: n as u32,
        ..Config::default()
    })
    .expect("a valid config");
    for x in &s.training {
        let v = &x.sample;
        cal.add_mag_sample_aux(v.mag, v.roll_deg, v.pitch_deg, v.reference_deg, &x.aux[..n])
            .expect("a valid sample");
    }
    cal.train().expect("a training");
    cal
}

/// Trained without any reference heading (the shape alone), with the
/// first `n` inputs; `None` where the training refused (the shape's gates).
fn reference_free(s: &CurrentsScenario, n: usize) -> Option<Calibrator> {
    let mut cal = Calibrator::new(Config {
        aux_inputs: n as u32,
        ..Config::default()
    })
    .expect("a valid config");
    for x in &s.training {
        let v = &x.sample;
        cal.add_field_sample_aux(v.mag, v.roll_deg, v.pitch_deg, &x.aux[..n])
            .expect("a valid sample");
    }
    cal.train().ok().map(|_| cal)
}

fn twin(cfg: &CurrentsConfig, seed: u64) -> CurrentsScenario {
    currents_draw(
        &CurrentsConfig {
            interference: 0.0,
            ..cfg.clone()
        },
        seed,
    )
}

/// Mean and worst of `f` over the seeds.
fn over_seeds(f: impl Fn(u64) -> f64) -> (f64, f64) {
    let v: Vec<f64> = (1..=SEEDS).map(f).collect();
    (
        v.iter().sum::<f64>() / v.len() as f64,
        v.iter().cloned().fold(0.0, f64::max),
    )
}

fn main() {
    println!("Heading error on 720 noise-free test readings at fresh headings, tilts and");
    println!("currents, RMS degrees, mean / worst of {SEEDS} draws; the interference as a");
    println!("fraction of the horizontal field at the largest current:");
    println!();
    println!("| vehicle | interference | no interference | compensated | not compensated |");
    println!("|---|---|---|---|---|");
    let vehicles: [(&str, Vehicle, &[f64]); 3] = [
        (
            "drone, 10-40 A, 3-D form",
            CurrentsConfig::drone,
            &[0.3, 0.6, 1.0],
        ),
        (
            "electric car, -100-300 A, 3 deg of tilt",
            CurrentsConfig::electric_car,
            &[0.3, 0.6, 1.0],
        ),
        (
            "car, two switched loads (0/1), level",
            CurrentsConfig::switched_loads,
            &[0.15],
        ),
    ];
    for (name, make, levels) in vehicles {
        for &level in levels {
            let cfg = make(level);
            let n = cfg.profile.inputs();
            let clean = over_seeds(|seed| {
                let t = twin(&cfg, seed);
                test_rms(&trained(&t, 0), &t, 0, false)
            });
            let compensated = over_seeds(|seed| {
                let s = currents_draw(&cfg, seed);
                test_rms(&trained(&s, n), &s, n, false)
            });
            let plain = over_seeds(|seed| {
                let s = currents_draw(&cfg, seed);
                test_rms(&trained(&s, 0), &s, 0, false)
            });
            println!(
                "| {name} | {:.0} % | {:.3} / {:.3} | {:.3} / {:.3} | {:.2} / {:.2} |",
                100.0 * level,
                clean.0,
                clean.1,
                compensated.0,
                compensated.1,
                plain.0,
                plain.1
            );
        }
    }

    println!();
    println!("Without any reference heading: the offsets fitted with the shape the readings");
    println!("trace (RMS about the mean offset: magnetic heading), mean / worst of {SEEDS} draws,");
    println!("and the fitted offset's horizontal error:");
    println!();
    println!("| vehicle | interference | no interference | compensated | not compensated | offset per unit, error |");
    println!("|---|---|---|---|---|---|");
    let vehicles: [(&str, Vehicle); 2] = [
        ("drone, 10-40 A, 3-D form", CurrentsConfig::drone),
        (
            "electric car, -100-300 A, 3 deg of tilt",
            CurrentsConfig::electric_car,
        ),
    ];
    for (name, make) in vehicles {
        for level in [0.3, 1.0] {
            let cfg = make(level);
            let clean = over_seeds(|seed| {
                let t = twin(&cfg, seed);
                test_rms(&reference_free(&t, 0).expect("a training"), &t, 0, true)
            });
            let compensated = over_seeds(|seed| {
                let s = currents_draw(&cfg, seed);
                test_rms(&reference_free(&s, 1).expect("a training"), &s, 1, true)
            });
            // Without the inputs the shape's gates may refuse the training.
            let plain: Vec<f64> = (1..=SEEDS)
                .filter_map(|seed| {
                    let s = currents_draw(&cfg, seed);
                    reference_free(&s, 0).map(|cal| test_rms(&cal, &s, 0, true))
                })
                .collect();
            let plain = if plain.is_empty() {
                format!("refused {SEEDS} of {SEEDS}")
            } else {
                let refused = SEEDS as usize - plain.len();
                format!(
                    "{:.2} / {:.2}{}",
                    plain.iter().sum::<f64>() / plain.len() as f64,
                    plain.iter().cloned().fold(0.0, f64::max),
                    if refused > 0 {
                        format!(" ({refused} of {SEEDS} refused)")
                    } else {
                        String::new()
                    }
                )
            };
            let err = (1..=SEEDS)
                .map(|seed| {
                    let s = currents_draw(&cfg, seed);
                    let cal = reference_free(&s, 1).expect("a training");
                    let got = cal.report().expect("a report").aux[0].per_unit;
                    let want = s.per_unit[0];
                    ((got[0] - want[0]).powi(2) + (got[1] - want[1]).powi(2)).sqrt()
                        / (want[0].powi(2) + want[1].powi(2)).sqrt()
                })
                .fold(0.0, f64::max);
            println!(
                "| {name} | {:.0} % | {:.3} / {:.3} | {:.3} / {:.3} | {plain} | {:.1} % at most |",
                100.0 * level,
                clean.0,
                clean.1,
                compensated.0,
                compensated.1,
                100.0 * err
            );
        }
    }

    println!();
    println!("The stationary procedure (drone held still at one heading, the current run");
    println!("0-40-0 A three times), then a calibration flight without a reference heading");
    println!("(RMS about the mean offset: magnetic heading), mean / worst of {SEEDS} draws:");
    println!();
    println!("| interference | no interference, reference-free | stationary, then reference-free (the flight refits) | offset per unit held still, error |");
    println!("|---|---|---|---|");
    for level in [0.3, 1.0] {
        let cfg = CurrentsConfig::drone(level);
        let clean = over_seeds(|seed| {
            let t = twin(&cfg, seed);
            let mut cal = Calibrator::new(Config::default()).expect("a valid config");
            for x in &t.training {
                let v = &x.sample;
                cal.add_field_sample(v.mag, v.roll_deg, v.pitch_deg)
                    .expect("a valid sample");
            }
            cal.train().expect("a training");
            test_rms(&cal, &t, 0, true)
        });
        let runs: Vec<(f64, f64)> = (1..=SEEDS)
            .map(|seed| {
                let s = currents_draw(&cfg, seed);
                let mut cal = Calibrator::new(Config {
                    aux_inputs: 1,
                    ..Config::default()
                })
                .expect("a valid config");
                for x in &s.stationary {
                    let v = &x.sample;
                    cal.add_field_sample_aux(v.mag, v.roll_deg, v.pitch_deg, &x.aux[..1])
                        .expect("a valid sample");
                }
                let _ = cal.train(); // refused: the offsets fitted, kept
                let kept = cal.aux_offsets()[0];
                let want = s.per_unit[0];
                let err = (0..3)
                    .map(|j| (kept[j] - want[j]).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / want.iter().map(|x| x * x).sum::<f64>().sqrt();
                cal.clear_samples();
                for x in &s.training {
                    let v = &x.sample;
                    cal.add_field_sample_aux(v.mag, v.roll_deg, v.pitch_deg, &x.aux[..1])
                        .expect("a valid sample");
                }
                cal.train().expect("a training");
                (test_rms(&cal, &s, 1, true), err)
            })
            .collect();
        let mean = runs.iter().map(|r| r.0).sum::<f64>() / runs.len() as f64;
        let worst = runs.iter().map(|r| r.0).fold(0.0, f64::max);
        let err = runs.iter().map(|r| r.1).fold(0.0, f64::max);
        println!(
            "| {:.0} % | {:.3} / {:.3} | {mean:.3} / {worst:.3} | {:.2} % at most |",
            100.0 * level,
            clean.0,
            clean.1,
            100.0 * err
        );
    }

    println!();
    println!("Training time, median of 9, 960 samples of the switched-load car:");
    println!();
    println!("| samples | no auxiliary inputs | two | ratio |");
    println!("|---|---|---|---|");
    assert_eq!(CurrentProfile::SwitchedLoads.inputs(), 2);
    let time = |s: &CurrentsScenario, n: usize| {
        let mut ms: Vec<f64> = (0..9)
            .map(|_| {
                let mut cal = Calibrator::new(Config {
                    aux_inputs: n as u32,
                    ..Config::default()
                })
                .expect("a valid config");
                for x in &s.training {
                    let v = &x.sample;
                    cal.add_mag_sample_aux(
                        v.mag,
                        v.roll_deg,
                        v.pitch_deg,
                        v.reference_deg,
                        &x.aux[..n],
                    )
                    .expect("a valid sample");
                }
                let start = Instant::now();
                cal.train().expect("a training");
                start.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        ms.sort_by(f64::total_cmp);
        ms[ms.len() / 2]
    };
    let cfg = CurrentsConfig::switched_loads(0.15);
    for (what, s) in [
        ("with the loads' field", currents_draw(&cfg, 1)),
        ("without it (the inputs still given)", twin(&cfg, 1)),
    ] {
        let (none, two) = (time(&s, 0), time(&s, 2));
        println!(
            "| {what} | {none:.1} ms | {two:.1} ms | {:.2} |",
            two / none
        );
    }
}
