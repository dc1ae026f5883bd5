//! The main job: calibrate a simulated compass whose training data is partly
//! hit by magnetic disturbances, and show the heading error before and after;
//! then the common case, a car with a magnetometer and GNSS course, which the
//! field model calibrates, with each heading's accuracy.
//!
//! `cargo run --release --example calibrate_sim [disturbed_fraction] [seed]`
//! (both apply to the paper's compass and to the car)
//!
//! With `--markdown` the heading errors before and after come as the
//! markdown tables docs/heading.md (the paper's compass) and docs/field.md
//! (the car) show (tests/examples.rs checks that the pages and the example
//! agree), and the per-heading table is left out.

use magcal::sim::{paper_draw, score, vehicle_draw, SimConfig, VehicleConfig};
use magcal::{compass_heading, wrap_180};
use magcal::{Calibrator, Config};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let markdown = std::env::args().any(|a| a == "--markdown");
    let args: Vec<String> = std::env::args().filter(|a| a != "--markdown").collect();
    let fraction: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(0.125);
    let seed: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(1007);

    let cfg = SimConfig::paper(fraction);
    let scenario = paper_draw(&cfg, seed);
    let e = scenario.errors;
    println!("Simulated compass (Wang & Gao 2006, section 4), seed {seed}:");
    println!(
        "  bias x {:+.3}  bias y {:+.3}  scale x {:.3}  scale y {:.3}  declination {:+.2} deg",
        e.bias_x, e.bias_y, e.sf_x, e.sf_y, e.declination_deg
    );
    let disturbed = scenario.training.iter().filter(|s| s.disturbed).count();
    println!(
        "  {} training samples, {} ({:.2} %) hit by disturbances in {} stretches, noise {} per axis",
        scenario.training.len(),
        disturbed,
        100.0 * disturbed as f64 / scenario.training.len() as f64,
        cfg.segments,
        cfg.noise_sd
    );

    let mut cal = Calibrator::new(Config::default())?;
    for s in &scenario.training {
        cal.add_sample(s.compass_deg, s.true_deg)?;
    }
    let t0 = std::time::Instant::now();
    let report = cal.train()?;
    let elapsed = t0.elapsed();
    println!("\nTrained in {:.1} ms:", elapsed.as_secs_f64() * 1e3);
    println!(
        "  {} samples, {} rejected as disturbed, {} iterations, train RMS {:.2} deg, noise {:.2} deg, offset {:+.2} deg",
        report.samples_used,
        report.samples_rejected,
        report.iterations,
        report.train_rms_deg,
        report.noise_deg,
        report.offset_deg
    );

    let before = score(&e, 960, cfg.noise_sd, seed + 1, |c| c);
    let after = score(&e, 960, cfg.noise_sd, seed + 1, |c| {
        cal.correct(c).unwrap_or(f64::NAN)
    });
    if markdown {
        println!("\n| heading error on 960 fresh, disturbance-free random headings, degrees | before | after |");
        println!("|---|---|---|");
        println!(
            "| noisy test, RMS (the noise floor, a perfect calibration: {:.2}) | {:.2} | {:.2} |",
            after.floor_rms_deg, before.noisy_rms_deg, after.noisy_rms_deg
        );
        println!(
            "| noisy test, mean | {:.2} | {:.2} |",
            before.noisy_mean_deg, after.noisy_mean_deg
        );
        println!(
            "| noise-free, RMS (the model's own error) | {:.2} | {:.2} |",
            before.clean_rms_deg, after.clean_rms_deg
        );
        println!(
            "| training samples rejected as disturbed ({disturbed} of {} were) | | {} |",
            report.samples_used, report.samples_rejected
        );
        return car(fraction, seed, markdown);
    }
    println!("\nHeading error on 960 fresh, disturbance-free random headings:");
    println!("                       before        after");
    println!(
        "  noisy test, RMS   {:>8.2} deg {:>8.2} deg   (noise floor {:.2} deg: a perfect calibration)",
        before.noisy_rms_deg, after.noisy_rms_deg, after.floor_rms_deg
    );
    println!(
        "  noisy test, mean  {:>8.2} deg {:>8.2} deg",
        before.noisy_mean_deg, after.noisy_mean_deg
    );
    println!(
        "  noise-free, RMS   {:>8.2} deg {:>8.2} deg   (the model's own error)",
        before.clean_rms_deg, after.clean_rms_deg
    );
    println!("  (paper, 12.5 % disturbed: RMS 2.35 deg on the noisy test)");

    println!("\n  true    compass   corrected   error");
    for t in [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0, 359.5] {
        let c = e.compass_of(e.measure(t, [0.0, 0.0]));
        let h = cal.correct(c)?;
        println!("  {t:6.1}  {c:7.2}   {h:9.2}   {:+6.2}", wrap_180(h - t));
    }
    car(fraction, seed, markdown)
}

/// The common case: a car's magnetometer (hard iron three times the Earth's
/// horizontal field, tilting by 3 degrees) with GNSS course as the
/// reference, the same share of the samples disturbed. The default model
/// trains the field model on magnetometer samples; every corrected heading
/// comes with its accuracy (the error's expected size, one sigma).
fn car(fraction: f64, seed: u64, markdown: bool) -> Result<(), Box<dyn std::error::Error>> {
    let scenario = vehicle_draw(&VehicleConfig::car(3.0, fraction), seed);
    let mut cal = Calibrator::new(Config::default())?;
    for s in &scenario.training {
        cal.add_mag_sample(s.mag, s.roll_deg, s.pitch_deg, s.reference_deg)?;
    }
    let report = cal.train()?;
    let disturbed = scenario.training.iter().filter(|s| s.disturbed).count();
    let (mut before, mut after) = (0.0, 0.0);
    let mut accuracies = Vec::with_capacity(scenario.test.len());
    for s in &scenario.test {
        let compass = compass_heading(s.mag, s.roll_deg, s.pitch_deg)?;
        let (h, accuracy) = cal.correct_mag_with_accuracy(s.mag, s.roll_deg, s.pitch_deg)?;
        let error = wrap_180(h - s.true_deg);
        before += wrap_180(compass - s.true_deg).powi(2);
        after += error * error;
        accuracies.push(accuracy);
    }
    let n = scenario.test.len() as f64;
    let (before, after) = ((before / n).sqrt(), (after / n).sqrt());
    accuracies.sort_by(f64::total_cmp);
    let accuracy = accuracies[accuracies.len() / 2];
    let model = format!("{:?}", report.model).to_lowercase();
    if markdown {
        println!(
            "\n| a car, magnetometer and GNSS course: {} fresh noise-free readings | before | after |",
            scenario.test.len()
        );
        println!("|---|---|---|");
        println!("| heading error, RMS, degrees | {before:.2} | {after:.2} |");
        println!(
            "| each heading's accuracy (a reading as noisy as the training's), median, degrees | | {accuracy:.2} |"
        );
        println!(
            "| training samples rejected as disturbed ({disturbed} of {} were) | | {} |",
            report.samples_used, report.samples_rejected
        );
        return Ok(());
    }
    println!("\nThe common case, a car with a magnetometer and GNSS course, seed {seed}:");
    println!(
        "  hard iron 3 times the Earth's horizontal field, tilting 3 deg, {} samples, {disturbed} disturbed",
        scenario.training.len()
    );
    println!(
        "  trained the {model} model: {} rejected as disturbed, expected error {:.2} deg",
        report.samples_rejected, report.cv_rms_deg
    );
    println!(
        "  heading error on {} fresh noise-free readings: the compass alone {before:.2} deg RMS, corrected {after:.2} deg RMS",
        scenario.test.len()
    );
    println!(
        "  each corrected heading's accuracy: median {accuracy:.2} deg (the error expected of a reading as noisy as the training's)"
    );
    Ok(())
}
