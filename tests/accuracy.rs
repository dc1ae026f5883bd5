//! Accuracy on the paper's section 4 protocol (seeded, so deterministic):
//! 10 draws per level, each scored on fresh disturbance-free test sets of
//! 960 random headings, one as noisy as the training data (the paper's
//! set-up) and one noise-free (the model's own error).
//!
//! Targets for the default model: noise-free RMS at most 0.20 / 0.25 / 0.45
//! degrees at 6.25 / 12.5 / 25 % disturbed with no draw above 0.8; noisy RMS
//! within 0.10 of the noise floor (the paper is 0.4 / 0.9 / 2.9 above it)
//! and at most 1.70 at 12.5 % (the paper: 2.35); |mean| at most 0.10; the
//! cross-validated estimate within 30 % of the noisy test RMS in at least 9
//! of 10 draws.
//!
//! Ten draws' average depends on which ten (the order-4 truncation floor of
//! draws 1000-1009 is 0.20 degrees, of 1000-1099 0.12), so the robust
//! harmonic model is held to the peers' figures (0.22 / 0.25 / 0.47, plus
//! the 0.05 allowed) over 100 draws, and the network must beat it there.

use magcal::sim::{paper_draw, score, Score, SimConfig};
use magcal::{Calibrator, Config, Error, ModelKind, TrainReport};

fn run_level(fraction: f64) -> Vec<(Score, TrainReport)> {
    run_draws(fraction, 10, &Config::default())
}

fn run_draws(fraction: f64, draws: u64, config: &Config) -> Vec<(Score, TrainReport)> {
    let cfg = SimConfig::paper(fraction);
    (0..draws)
        .map(|d| {
            let s = paper_draw(&cfg, 1000 + d);
            let mut cal = Calibrator::new(config.clone()).unwrap();
            for x in &s.training {
                cal.add_sample(x.compass_deg, x.reference_deg).unwrap();
            }
            let report = cal.train().unwrap();
            (
                score(&s.errors, 960, cfg.noise_sd, 5000 + d, |c| {
                    cal.correct(c).unwrap()
                }),
                report,
            )
        })
        .collect()
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = xs.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

fn check_level(fraction: f64, clean_target: f64) {
    let runs = run_level(fraction);
    let noisy = mean(runs.iter().map(|(s, _)| s.noisy_rms_deg));
    let clean = mean(runs.iter().map(|(s, _)| s.clean_rms_deg));
    let floor = mean(runs.iter().map(|(s, _)| s.floor_rms_deg));
    let bias = mean(runs.iter().map(|(s, _)| s.noisy_mean_deg));
    let worst = runs
        .iter()
        .map(|(s, _)| s.clean_rms_deg)
        .fold(0.0, f64::max);
    let cv_ok = runs
        .iter()
        .filter(|(s, r)| (r.cv_rms_deg - s.noisy_rms_deg).abs() <= 0.3 * s.noisy_rms_deg)
        .count();
    let level = fraction * 100.0;
    assert!(
        clean <= clean_target,
        "{level} %: noise-free RMS {clean:.3} > {clean_target}"
    );
    assert!(
        worst <= 0.8,
        "{level} %: a draw has noise-free RMS {worst:.3} > 0.8"
    );
    assert!(
        noisy - floor <= 0.10,
        "{level} %: noisy RMS {noisy:.3} is more than 0.10 above the floor {floor:.3}"
    );
    assert!(bias.abs() <= 0.10, "{level} %: mean error {bias:.3}");
    assert!(
        cv_ok >= 9,
        "{level} %: the CV estimate is within 30 % in only {cv_ok} of 10 draws"
    );
    if fraction == 0.125 {
        assert!(noisy <= 1.70, "12.5 %: noisy RMS {noisy:.3} > 1.70");
    }
}

#[test]
fn paper_protocol_6_25_percent_disturbed() {
    check_level(0.0625, 0.20);
}

#[test]
fn paper_protocol_12_5_percent_disturbed() {
    check_level(0.125, 0.25);
}

#[test]
fn paper_protocol_25_percent_disturbed() {
    check_level(0.25, 0.45);
}

#[test]
fn over_100_draws_the_robust_harmonic_meets_the_peer_figures_and_the_network_beats_it() {
    let harmonic = Config {
        model: ModelKind::Harmonic,
        harmonic_order: 4,
        ..Config::default()
    };
    for (fraction, peer) in [(0.0625, 0.22), (0.125, 0.25), (0.25, 0.47)] {
        let clean = |config: &Config| {
            mean(
                run_draws(fraction, 100, config)
                    .iter()
                    .map(|(s, _)| s.clean_rms_deg),
            )
        };
        let (h, n) = (clean(&harmonic), clean(&Config::default()));
        let level = fraction * 100.0;
        assert!(
            h <= peer + 0.05,
            "{level} %: robust harmonic RMS0 {h:.3} > {peer} + 0.05"
        );
        assert!(
            n < h,
            "{level} %: network {n:.3} not ahead of harmonic {h:.3}"
        );
    }
}

#[test]
fn rejected_samples_are_mostly_disturbed_ones() {
    let cfg = SimConfig::paper(0.25);
    let (mut hit, mut rejected) = (0, 0);
    for d in 0..5u64 {
        let s = paper_draw(&cfg, 1000 + d);
        let mut cal = Calibrator::new(Config::default()).unwrap();
        for x in &s.training {
            cal.add_sample(x.compass_deg, x.reference_deg).unwrap();
        }
        cal.train().unwrap();
        for (x, sample) in s.training.iter().zip(cal.samples()) {
            rejected += sample.rejected as usize;
            hit += (sample.rejected && x.disturbed) as usize;
        }
    }
    let precision = hit as f64 / rejected as f64;
    assert!(precision > 0.9, "precision {precision:.2}");
}

#[test]
fn a_hard_iron_stronger_than_the_field_is_refused_with_the_reason() {
    let cfg = SimConfig {
        hard_iron_ratio: Some(1.2),
        ..SimConfig::paper(0.125)
    };
    for d in 0..5u64 {
        let s = paper_draw(&cfg, 2000 + d);
        let mut cal = Calibrator::new(Config::default()).unwrap();
        for x in &s.training {
            cal.add_sample(x.compass_deg, x.reference_deg).unwrap();
        }
        match cal.train() {
            Err(Error::InsufficientData(m)) => assert!(m.contains("hard iron"), "{m}"),
            other => panic!("draw {d}: {other:?}"),
        }
    }
}

/// A window of 200,000 samples, where every fit sees every 4th sample and
/// the reweighting rounds those alone (a full pass before each run scan):
/// at 6.25 and 12.5 % disturbed, as close to the noise floor as the paper
/// protocol's 960 samples, the disturbed samples rejected in every part of
/// the window, and a cross-validated estimate within 10 %.
#[test]
fn a_large_window_trains_to_the_noise_floor() {
    let n = 200_000;
    for (fraction, draw) in [(0.0625, 1000), (0.125, 1001)] {
        let cfg = SimConfig {
            samples: n,
            ..SimConfig::paper(fraction)
        };
        let s = paper_draw(&cfg, draw);
        let config = Config {
            max_samples: n as u32,
            ..Config::default()
        };
        let mut cal = Calibrator::new(config).unwrap();
        for x in &s.training {
            cal.add_sample(x.compass_deg, x.reference_deg).unwrap();
        }
        let report = cal.train().unwrap();
        let sc = score(&s.errors, 960, cfg.noise_sd, 5000, |c| {
            cal.correct(c).unwrap()
        });
        let level = fraction * 100.0;
        assert!(
            sc.noisy_rms_deg - sc.floor_rms_deg <= 0.02,
            "{level} %: noisy RMS {:.3}, floor {:.3}",
            sc.noisy_rms_deg,
            sc.floor_rms_deg
        );
        assert!(
            sc.clean_rms_deg <= 0.15,
            "{level} %: noise-free RMS {:.3}",
            sc.clean_rms_deg
        );
        assert!(
            (report.cv_rms_deg - sc.noisy_rms_deg).abs() <= 0.1 * sc.noisy_rms_deg,
            "{level} %: CV {:.3} against {:.3}",
            report.cv_rms_deg,
            sc.noisy_rms_deg
        );
        // Rejections in each tenth of the window: the disturbed samples
        // that turn the heading by more than five noise sigmas (ten
        // degrees) go, and few clean ones (the fits saw every 4th sample;
        // the weights are every sample's).
        let rejected: Vec<bool> = cal.samples().map(|x| x.rejected).collect();
        let harmful = |x: &magcal::sim::SimSample| {
            let clean = s
                .errors
                .compass_of(s.errors.measure(x.true_deg, [0.0, 0.0]));
            let off = (x.compass_deg - clean).rem_euclid(360.0);
            x.disturbed && off.min(360.0 - off) > 10.0
        };
        for part in 0..10 {
            let range = part * n / 10..(part + 1) * n / 10;
            let harmful_here = range.clone().filter(|&i| harmful(&s.training[i])).count();
            let kept = range
                .clone()
                .filter(|&i| harmful(&s.training[i]) && !rejected[i])
                .count();
            let wrongly = range
                .filter(|&i| !s.training[i].disturbed && rejected[i])
                .count();
            assert!(
                kept * 50 <= harmful_here.max(50),
                "{level} %, tenth {part}: {kept} of {harmful_here} harmful samples kept"
            );
            assert!(
                wrongly * 50 <= n / 10,
                "{level} %, tenth {part}: {wrongly} clean samples rejected"
            );
        }
    }
}
