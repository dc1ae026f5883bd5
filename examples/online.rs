//! Staying calibrated while the vehicle changes, replayed in time order
//! (prequential evaluation): every `STEP` seconds the calibrator is trained
//! again on the last `WINDOW` seconds of referenced samples (its window),
//! and the next `STEP` seconds are corrected with that model, as they would
//! be if the reference dropped out then.
//!
//! The drive: a simulated car (hard iron 3 times the horizontal field,
//! 3 degrees of tilt, 5 % of the samples in passing disturbances) for an
//! hour at 1 Hz, circling once every 150 s, with a device switched on half
//! way that moves the hard iron by half the horizontal field.
//!
//! `cargo run --release --example online [OUT_DIR]` prints the table and
//! writes `online_heading_error.svg` (default `target/figures`): the error
//! and the reported accuracy over time.

use std::path::PathBuf;
use std::time::Instant;

use magcal::sim::{vehicle_draw, VehicleConfig};
use magcal::{wrap_180, Calibrator, Config};
use plotters::prelude::*;

/// Seconds between refits, and of the window each refit sees.
const STEP: usize = 60;
const WINDOW: usize = 600;

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// One scored second: time, absolute error, reported accuracy.
struct Scored {
    t: usize,
    error: f64,
    accuracy: f64,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out_dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("target/figures"));
    let seconds = 3600;
    let step_at = seconds / 2;
    let cfg = VehicleConfig {
        samples: seconds,
        turns: seconds as f64 / 150.0,
        segments: 24,
        hard_iron_step: [0.0, 0.5, 0.0],
        step_at: 0.5,
        ..VehicleConfig::car(3.0, 0.05)
    };
    let drive = vehicle_draw(&cfg, 7).training;
    let mut cal = Calibrator::new(Config {
        max_samples: WINDOW as u32,
        ..Config::default()
    })?;
    let mut scored = vec![];
    let mut refit_ms = vec![];
    let mut changes = vec![];
    for block in drive.chunks(STEP).enumerate() {
        let (k, samples) = block;
        if cal.is_trained() {
            for (j, x) in samples.iter().enumerate() {
                let (h, a) = cal.correct_mag_with_accuracy(x.mag, x.roll_deg, x.pitch_deg)?;
                scored.push(Scored {
                    t: k * STEP + j,
                    error: wrap_180(h - x.true_deg).abs(),
                    accuracy: a,
                });
            }
        }
        for x in samples {
            cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)?;
        }
        let t = Instant::now();
        // A refused training keeps the previous model: as a user's would.
        if let Ok(report) = cal.train() {
            if let Some(since) = report.signature_change {
                let at = (k + 1) * STEP - cal.sample_count() + since as usize;
                changes.push(((k + 1) * STEP, at));
            }
        }
        refit_ms.push(t.elapsed().as_secs_f64() * 1e3);
    }

    let errors = |f: &dyn Fn(&Scored) -> bool| -> Vec<f64> {
        scored.iter().filter(|s| f(s)).map(|s| s.error).collect()
    };
    let all = errors(&|_| true);
    let rms = (all.iter().map(|e| e * e).sum::<f64>() / all.len() as f64).sqrt();
    let within =
        scored.iter().filter(|s| s.error <= s.accuracy).count() as f64 / scored.len() as f64;
    let within2 = scored
        .iter()
        .filter(|s| s.error <= 2.0 * s.accuracy)
        .count() as f64
        / scored.len() as f64;
    // The steady level: the median error of the hour's first half once
    // calibrated; recovered once a minute's median is back within 1 degree
    // of it.
    let steady = median(errors(&|s| s.t >= WINDOW && s.t < step_at));
    let recovered = scored
        .chunks(STEP)
        .find(|c| c[0].t >= step_at && median(c.iter().map(|s| s.error).collect()) <= steady + 1.0)
        .map(|c| c[0].t + STEP - step_at);
    println!("magcal online replay: a simulated car, 1 h at 1 Hz, refit every {STEP} s on the last {WINDOW} s");
    println!(
        "hard iron stepped by half the horizontal field at {step_at} s (one turn every 150 s)\n"
    );
    println!("| what | value |");
    println!("|---|---|");
    println!("| RMS error, all scored seconds | {rms:.2} deg |");
    println!("| median error | {:.2} deg |", median(all.clone()));
    println!(
        "| 90th percentile | {:.2} deg |",
        quantile(all.clone(), 0.9)
    );
    println!("| median error before the step (steady level) | {steady:.2} deg |");
    println!(
        "| median error from 10 min after the step | {:.2} deg |",
        median(errors(&|s| s.t >= step_at + WINDOW))
    );
    println!(
        "| errors within the reported accuracy | {:.1} % |",
        100.0 * within
    );
    println!("| within twice it | {:.1} % |", 100.0 * within2);
    match recovered {
        Some(s) => println!("| back within 1 deg of the steady level after the step | {s} s |"),
        None => println!("| back within 1 deg of the steady level after the step | never |"),
    }
    for (trained_at, at) in &changes {
        println!("| signature change found (training at {trained_at} s) | from {at} s |");
    }
    println!(
        "| refit of a {WINDOW}-sample window, median | {:.1} ms |",
        median(refit_ms.clone())
    );

    std::fs::create_dir_all(&out_dir)?;
    let path = out_dir.join("online_heading_error.svg");
    let root = SVGBackend::new(&path, (760, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Online replay: heading error and reported accuracy (hard iron steps at 1800 s)",
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0f64..seconds as f64, 0f64..20.0)?;
    chart
        .configure_mesh()
        .x_desc("time, s")
        .y_desc("degrees")
        .draw()?;
    chart
        .draw_series(scored.iter().map(|s| {
            Circle::new(
                (s.t as f64, s.error.min(20.0)),
                1,
                RGBColor(200, 30, 30).filled(),
            )
        }))?
        .label("|heading error|")
        .legend(|(x, y)| Circle::new((x + 8, y), 3, RGBColor(200, 30, 30).filled()));
    chart
        .draw_series(LineSeries::new(
            scored.iter().map(|s| (s.t as f64, s.accuracy.min(20.0))),
            RGBColor(30, 80, 200),
        ))?
        .label("reported accuracy")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RGBColor(30, 80, 200)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    println!("\nfigure: {}", path.display());
    Ok(())
}
