//! The paper's Tables 1-3 on its own protocol (section 4): 6.25, 12.5 and
//! 25 % of the training data disturbed, 10 seeded draws each.
//!
//! `cargo run --release --example paper_tables`
//!
//! Each draw is scored on two fresh, disturbance-free test sets of 960
//! random headings: one with the training noise (the paper's set-up) and one
//! noise-free (the model's own error). The noise floor is what a perfect
//! calibration scores on the noisy set.

use std::time::Instant;

use magcal::sim::{paper_draw, score, SimConfig};
use magcal::{Calibrator, Config};

/// The paper's averages: (disturbed fraction, table, mean, RMS).
const PAPER: [(f64, u32, f64, f64); 3] = [
    (0.0625, 2, -0.236, 1.907),
    (0.125, 1, -0.176, 2.35),
    (0.25, 3, -0.855, 4.373),
];

fn main() -> Result<(), magcal::Error> {
    let started = Instant::now();
    for (fraction, table, paper_mean, paper_rms) in PAPER {
        let cfg = SimConfig::paper(fraction);
        println!(
            "Table {table}: {:.2} % of the training data disturbed (magcal default model)",
            fraction * 100.0
        );
        println!(
            "  {:>4} {:>7} {:>7} {:>6} {:>6} {:>8} | {:>7} {:>7} | {:>7} {:>6} | {:>8}",
            "test",
            "bias-x",
            "bias-y",
            "SF-x",
            "SF-y",
            "decl",
            "mean",
            "RMS",
            "RMS0",
            "floor",
            "rejected"
        );
        let mut sums = [0.0; 5];
        for draw in 0..10u64 {
            let s = paper_draw(&cfg, 1000 + draw);
            let mut cal = Calibrator::new(Config::default())?;
            for x in &s.training {
                cal.add_sample(x.compass_deg, x.true_deg)?;
            }
            let report = cal.train()?;
            let sc = score(&s.errors, 960, cfg.noise_sd, 5000 + draw, |c| {
                cal.correct(c).unwrap_or(f64::NAN)
            });
            let e = s.errors;
            println!(
                "  {:>4} {:>7.3} {:>7.3} {:>6.3} {:>6.3} {:>8.3} | {:>7.3} {:>7.3} | {:>7.3} {:>6.3} | {:>8}",
                draw + 1,
                e.bias_x,
                e.bias_y,
                e.sf_x,
                e.sf_y,
                e.declination_deg,
                sc.noisy_mean_deg,
                sc.noisy_rms_deg,
                sc.clean_rms_deg,
                sc.floor_rms_deg,
                report.samples_rejected
            );
            for (sum, v) in sums.iter_mut().zip([
                sc.noisy_mean_deg,
                sc.noisy_rms_deg,
                sc.clean_rms_deg,
                sc.floor_rms_deg,
                report.samples_rejected as f64,
            ]) {
                *sum += v / 10.0;
            }
        }
        println!(
            "  magcal average: mean {:+.3}  RMS {:.3}  (noise floor {:.3}, {:+.3} above it)  noise-free RMS0 {:.3}",
            sums[0],
            sums[1],
            sums[3],
            sums[1] - sums[3],
            sums[2]
        );
        println!("  paper average:  mean {paper_mean:+.3}  RMS {paper_rms:.3}\n");
    }
    println!("mean/RMS: noisy test set, as in the paper; RMS0: noise-free test set; degrees.");
    println!("{:.1} s in all", started.elapsed().as_secs_f64());
    Ok(())
}
