//! Beyond the paper's set-up (`SimConfig::harder_cases`): the default model
//! must either calibrate well or refuse with a reason, never return a bad
//! model silently. "Well" here: a noise-free test RMS of at most 1.5
//! degrees on every draw (the paper's own simulation averages 2.35 on the
//! noisy test at 12.5 % disturbed; a 3-sample reference lag alone costs
//! about 1.1). 10 seeded draws per case. Only the 60-degree gap and the hard
//! iron stronger than the field may be refused, and they must be.

use magcal::sim::{paper_draw, score, SimConfig};
use magcal::{Calibrator, Config, Error};

/// (trained, refused) counts for one case; panics on a bad model.
fn outcomes(label: &str, cfg: &SimConfig) -> (usize, Vec<String>) {
    let mut trained = 0;
    let mut reasons = vec![];
    for d in 0..10u64 {
        let s = paper_draw(cfg, 2000 + d);
        let mut cal = Calibrator::new(Config::default()).unwrap();
        for x in &s.training {
            cal.add_sample(x.compass_deg, x.reference_deg).unwrap();
        }
        match cal.train() {
            Ok(report) => {
                let sc = score(&s.errors, 960, cfg.noise_sd, 7000 + d, |c| {
                    cal.correct(c).unwrap()
                });
                assert!(
                    sc.clean_rms_deg <= 1.5,
                    "{label}, draw {d}: a model with noise-free RMS {:.2} deg was returned ({report:?})",
                    sc.clean_rms_deg
                );
                trained += 1;
            }
            Err(Error::InsufficientData(m)) => reasons.push(m),
            Err(e) => panic!("{label}, draw {d}: unexpected error {e}"),
        }
    }
    (trained, reasons)
}

#[test]
fn every_harder_case_calibrates_well_or_refuses_with_a_reason() {
    for (label, cfg) in SimConfig::harder_cases() {
        let (trained, reasons) = outcomes(label, &cfg);
        eprintln!("{label}: {trained} trained, {} refused", reasons.len());
        match label {
            "a 60-degree gap in coverage" => {
                assert_eq!(trained, 0, "{label}");
                assert!(
                    reasons
                        .iter()
                        .all(|m| m.contains("largest gap") && m.contains("100-160")),
                    "{reasons:?}"
                );
            }
            "hard iron 1.2 times the field" => {
                assert_eq!(trained, 0, "{label}");
                assert!(
                    reasons.iter().all(|m| m.contains("hard iron")),
                    "{reasons:?}"
                );
            }
            "40 % disturbed"
            | "biases up to 0.9 of the field"
            | "scale factors up to 3"
            | "96 training samples"
            | "car driving rectangles (few samples in turns)"
            | "reference noise 2 deg and a lag of 3 samples" => {
                assert_eq!(trained, 10, "{label}: refused {reasons:?}");
            }
            other => panic!("a harder case this test does not know: {other}"),
        }
    }
}
