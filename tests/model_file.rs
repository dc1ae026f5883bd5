//! Model files written by 0.1.0 (kept in `tests/data/models`, with what
//! 0.1.0's `correct` returned) still load, and correct the same.

use std::path::PathBuf;

use magcal::{wrap_180, Calibrator, ModelKind};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/models")
        .join(name)
}

/// (compass, corrected) pairs as 0.1.0 printed them.
fn corrections(kind: &str) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(data(&format!("v0.1.0-{kind}.corrections.csv"))).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let (c, t) = l.split_once(',').unwrap();
            (c.parse().unwrap(), t.parse().unwrap())
        })
        .collect()
}

#[test]
fn files_of_0_1_0_load_and_correct_as_0_1_0_did() {
    for (kind, model) in [
        ("network", ModelKind::Network),
        ("harmonic", ModelKind::Harmonic),
        ("paper_network", ModelKind::PaperNetwork),
    ] {
        let cal = Calibrator::load(data(&format!("v0.1.0-{kind}.json")))
            .unwrap_or_else(|e| panic!("{kind}: {e}"));
        assert_eq!(cal.config().model, model);
        let report = cal.report().unwrap();
        assert_eq!(report.samples_used, 960, "{kind}");
        // 0.1 reports do not name their kind: it is taken from the config.
        assert_eq!(report.model, model, "{kind}");
        let pairs = corrections(kind);
        assert_eq!(pairs.len(), 720);
        let worst = pairs
            .iter()
            .map(|&(c, t)| wrap_180(cal.correct(c).unwrap() - t).abs())
            .fold(0.0, f64::max);
        // The same weights through the same table: equal up to the order
        // of floating-point additions in the network's evaluation.
        assert!(worst < 1e-9, "{kind}: differs from 0.1.0 by {worst} deg");

        // Saved again by this version, it loads and corrects the same.
        let again = Calibrator::from_bytes(&cal.to_bytes().unwrap()).unwrap();
        for &(c, _) in pairs.iter().step_by(7) {
            assert_eq!(again.correct(c).unwrap(), cal.correct(c).unwrap(), "{kind}");
        }
        assert_eq!(again.model(), cal.model());
    }
}

#[test]
fn a_file_whose_model_disagrees_with_its_config_is_refused() {
    let text = std::fs::read_to_string(data("v0.1.0-network.json")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json["config"]["model"] = "harmonic".into();
    let bytes = serde_json::to_vec(&json).unwrap();
    let err = Calibrator::from_bytes(&bytes).unwrap_err();
    assert!(err.to_string().contains("kind"), "{err}");
    json["config"]["model"] = "network".into();
    json["config"]["hidden_neurons"] = 11.into();
    let err = Calibrator::from_bytes(&serde_json::to_vec(&json).unwrap()).unwrap_err();
    assert!(err.to_string().contains("hidden neurons"), "{err}");
}
