//! Accuracy on the paper's section 4 protocol (seeded, so deterministic).
//!
//! 12.5 % of the training data disturbed, 10 draws: the mean calibrated RMS
//! error on a fresh disturbance-free test set must be at most 1.70 degrees
//! with test inputs as noisy as the training data (the paper: 2.35; the
//! noise alone costs about 1.46) and at most 0.60 degrees on noise-free
//! inputs (the model's own error).

use magcal::sim::{paper_draw, score, Score, SimConfig};
use magcal::{Calibrator, Config};

fn run_level(fraction: f64, draws: u64) -> Vec<Score> {
    let cfg = SimConfig::paper(fraction);
    (0..draws)
        .map(|d| {
            let s = paper_draw(&cfg, 1000 + d);
            let mut cal = Calibrator::new(Config::default()).unwrap();
            for x in &s.training {
                cal.add_sample(x.compass_deg, x.true_deg).unwrap();
            }
            cal.train().unwrap();
            score(&s.errors, 960, cfg.noise_sd, 5000 + d, |c| {
                cal.correct(c).unwrap()
            })
        })
        .collect()
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = xs.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn beats_the_paper_at_12_5_percent_disturbed() {
    let scores = run_level(0.125, 10);
    let noisy = mean(scores.iter().map(|s| s.noisy_rms_deg));
    let clean = mean(scores.iter().map(|s| s.clean_rms_deg));
    let floor = mean(scores.iter().map(|s| s.floor_rms_deg));
    eprintln!("12.5 %: noisy {noisy:.3} (floor {floor:.3}), noise-free {clean:.3}");
    assert!(noisy <= 1.70, "noisy-test RMS {noisy:.3} > 1.70");
    assert!(clean <= 0.60, "noise-free RMS {clean:.3} > 0.60");
    assert!(
        noisy - floor < 0.2,
        "{noisy:.3} is far above the floor {floor:.3}"
    );
}
