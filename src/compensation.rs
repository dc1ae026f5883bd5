//! Training with auxiliary inputs ([`Config::aux_inputs`]): the offsets
//! per unit fitted ([`crate::field::aux`]), the readings compensated, the
//! field model trained on them as on any others, and the report's figures
//! per input.
//!
//! A configuration without auxiliary inputs never comes here: its
//! trainings are the plain pipeline's, bit for bit.

use crate::angle::wrap_180;
use crate::config::Config;
use crate::error::Error;
use crate::field::aux::{self, AuxFit, AuxOffsets};
use crate::field::{aux_unreferenced, tilt_terms, Variant};
use crate::models::Correction;
use crate::pipeline::{self, Trained};
use crate::report::{AuxCalibration, AuxState};
use crate::samples::{FieldReading, SampleWindow};
use crate::trained::TrainedModel;

/// Fewest referenced field samples the joint fit of the offsets takes;
/// with fewer, the shape of all the readings fits them
/// ([`aux_unreferenced`]), or the stationary procedure.
const MIN_REFERENCED: usize = 30;

/// The window training sees ([`SampleWindow::training_view`]) and how many
/// kept samples lead it.
fn view_of(window: &SampleWindow) -> (std::borrow::Cow<'_, SampleWindow>, usize) {
    match window.training_view() {
        Some((view, lead)) => (std::borrow::Cow::Owned(view), lead),
        None => (std::borrow::Cow::Borrowed(window), 0),
    }
}

/// The stationary procedure: `Some` with the offsets when every sample of
/// the window is a field reading, all at one attitude and heading, and the
/// inputs that vary explain their field ([`aux::stationary`]).
pub(crate) fn stationary(
    window: &SampleWindow,
    config: &Config,
    prior: Option<&AuxOffsets>,
) -> Option<AuxFit> {
    let n = config.aux_inputs as usize;
    if n == 0 {
        return None;
    }
    let (view, _) = view_of(window);
    let readings: Vec<FieldReading> = view.iter().filter_map(|s| s.field).collect();
    if readings.len() != view.len() {
        return None;
    }
    aux::stationary(&readings, n, prior)
}

/// What a training on the stationary procedure's samples says: the
/// offsets fitted, kept for the next training.
pub(crate) fn stationary_outcome(fit: &AuxFit) -> Error {
    let offsets: Vec<String> = fit
        .offsets
        .per_unit
        .iter()
        .zip(&fit.states)
        .enumerate()
        .map(|(k, (c, state))| {
            format!(
                "input {k}: ({:.6}, {:.6}, {:.6}) per unit, {}",
                c[0],
                c[1],
                c[2],
                match state {
                    AuxState::Fitted => "fitted",
                    AuxState::Kept => "kept from before",
                    _ => "not varied",
                }
            )
        })
        .collect();
    Error::InsufficientData(format!(
        "the samples are stationary (one attitude and heading, the auxiliary inputs varying): \
         the offsets per unit of the inputs were fitted from them and are kept for the next \
         training, [{}]; the heading itself needs samples over a turn (the stationary \
         procedure, docs/currents.md)",
        offsets.join("; ")
    ))
}

/// Trains the model `config` asks for on `window`, whose field samples
/// carry [`Config::aux_inputs`] auxiliary inputs: the offsets are fitted
/// jointly with hard and soft iron on the referenced samples, or without
/// enough of them jointly with the shape the readings trace (or kept from
/// `prior`, the stationary procedure's or the model in use's, for the
/// inputs not fitted), the readings compensated, and the compensated
/// window trained as [`pipeline::train`] trains any.
pub(crate) fn train(
    window: &SampleWindow,
    config: &Config,
    previous: Option<&Correction>,
    prior: Option<&AuxOffsets>,
) -> Result<Trained, Error> {
    let n = config.aux_inputs as usize;
    let (view, lead) = view_of(window);
    let referenced: Vec<(FieldReading, f64)> = view
        .iter()
        .filter_map(|s| Some((s.field?, s.reference_deg?.to_radians())))
        .collect();
    let fit = if referenced.len() >= MIN_REFERENCED {
        let readings: Vec<FieldReading> = referenced.iter().map(|x| x.0).collect();
        let psi: Vec<f64> = referenced.iter().map(|x| x.1).collect();
        let tilt: Vec<[f64; 2]> = readings
            .iter()
            .map(|r| tilt_terms(r.roll_deg, r.pitch_deg))
            .collect();
        aux::fit(&readings, &psi, n, Variant::for_tilt(&tilt), prior)
    } else {
        let readings: Vec<FieldReading> = view.iter().filter_map(|s| s.field).collect();
        let tilt: Vec<[f64; 2]> = readings
            .iter()
            .map(|r| tilt_terms(r.roll_deg, r.pitch_deg))
            .collect();
        aux_unreferenced(&readings, n, Variant::for_tilt(&tilt), prior)
    };
    let compensated = view
        .map_fields(|r| aux::compensated(r, &fit.offsets))
        .ok_or_else(|| {
            Error::TrainingFailed(
                "a reading compensated for its auxiliary inputs has no heading (the fitted \
                 offsets are far beyond the field)"
                    .into(),
            )
        })?;
    let mut trained = pipeline::train(&compensated, config, previous)?;
    trained.rejected.drain(..lead.min(trained.rejected.len()));
    let removed = heading_error_removed(&trained.model, &compensated, &fit.offsets);
    trained.model = trained.model.with_aux(fit.offsets.clone());
    trained.report.aux = (0..n)
        .map(|k| AuxCalibration {
            state: fit.states[k],
            per_unit: fit.offsets.per_unit[k],
            spread: fit.spread[k],
            heading_error_deg: removed[k],
        })
        .collect();
    Ok(trained)
}

/// Per input, the RMS difference (degrees) between `model`'s headings of
/// the compensated readings of `window` and of the same readings with that
/// input's field left in: the heading error its compensation removes.
fn heading_error_removed(
    model: &TrainedModel,
    window: &SampleWindow,
    offsets: &AuxOffsets,
) -> Vec<f64> {
    (0..offsets.count())
        .map(|k| {
            let c = offsets.per_unit[k];
            let (mut sum, mut count) = (0.0, 0usize);
            for r in window.iter().filter_map(|s| s.field) {
                let a = r.aux[k];
                let with = [
                    r.mag[0] + c[0] * a,
                    r.mag[1] + c[1] * a,
                    r.mag[2] + c[2] * a,
                ];
                if let (Ok(h0), Ok(h1)) = (
                    model.correct_mag(r.mag, r.roll_deg, r.pitch_deg),
                    model.correct_mag(with, r.roll_deg, r.pitch_deg),
                ) {
                    sum += wrap_180(h1 - h0).powi(2);
                    count += 1;
                }
            }
            (sum / count.max(1) as f64).sqrt()
        })
        .collect()
}
