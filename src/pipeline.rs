//! Training, as named stages in order: from the sample window to a trained
//! model and its report, the same for every model kind.
//!
//! 1. **Coverage** ([`gates::coverage`]): enough samples for the model, no
//!    gap too wide to bridge, a compass that turns once with the vehicle.
//! 2. **Samples in the models' units** ([`TrainData`]): corrections
//!    centred on their mean, sectors, the coverage balance.
//! 3. **Consensus start** (robust only): a consensus of the physical
//!    hard/soft-iron model marks the disturbed samples, even where they
//!    outnumber the clean ones locally: in heading terms ([`iron`]) for
//!    heading models, in field terms ([`field`]) for field models.
//! 4. **Pre-fit** (models that need one): a stiff linear model, reweighted
//!    until settled, gives the weights and the noise scale before the model
//!    sees the data, so no restart starts from a fit dragged by the
//!    disturbances: a 4th-order harmonic series of the heading, or the
//!    linear field model.
//! 5. **The model's fit** ([`Model::fit`]), then (robust only) Tukey
//!    reweighting on its own residuals with run scans until the weights
//!    settle ([`reweight::settle`]).
//! 6. **Cross-validation** over heading sectors and over time
//!    ([`cross_validation`]).
//! 7. **Gates after the fit**: kept samples, quality; a signature change
//!    (for a field model, two stretches of the window whose fields miss
//!    each other, [`field::change_point`]; else the newest samples rejected
//!    across a wide range of headings) trains the newest regime alone, from
//!    its first sample, or refuses while it does not calibrate yet, so the
//!    previous model stays in use.
//! 8. **Compass headings** (field models that need the tilt): the heading
//!    network trained on the same samples, for `correct`, where the compass
//!    heading turns once with the vehicle.
//! 9. **Report.**
//!
//! Everything is sequential and seeded: the same samples in the same order
//! and the same configuration give a bit-identical model on one machine.

use crate::angle::{circular_mean_deg, wrap_180, wrap_pi};
use crate::config::{Config, ModelKind};
use crate::coverage;
use crate::cross_validation::cv_rms_deg;
use crate::error::Error;
use crate::field::{self, AttitudeSpread, SensorField, Spread};
pub(crate) use crate::fitted::Trained;
use crate::gates;
use crate::iron;
use crate::models::{
    self, Correction, FieldFit, HarmonicFit, Input, Model, TrainData, PREFIT_ORDER,
};
use crate::report::TrainReport;
use crate::robust::deviation_change;
use crate::robust::reweight::{self, Reweighted, SIGMA_FLOOR};
use crate::robust::{local_residuals, local_spread, mad_sigma, tukey_weight, TUKEY_C};
use crate::samples::SampleWindow;
use crate::trained::TrainedModel;
use crate::unreferenced;

// What a configuration chooses is decided here: the configuration is data
// (`config.rs` imports no model), the pipeline resolves it.
impl Config {
    /// The model kind a training on `window` fits: `model`, with
    /// [`ModelKind::Auto`] resolved by the samples.
    pub(crate) fn kind_for(&self, window: &SampleWindow) -> ModelKind {
        match self.model {
            ModelKind::Auto => {
                // Samples without a reference always carry the field.
                if window.len() > 0 && window.iter().all(|s| s.field.is_some()) {
                    ModelKind::Field
                } else {
                    ModelKind::Network
                }
            }
            kind => kind,
        }
    }

    /// Fewest samples a training accepts: one per free parameter of the
    /// model.
    pub fn min_samples(&self) -> usize {
        models::for_config(self).min_samples()
    }
}

/// Trains the model `config` asks for on the samples of `window`
/// ([`ModelKind::Auto`](crate::ModelKind::Auto) resolved by them).
///
/// Samples without a reference heading take part only in a field model,
/// and only where the referenced samples cannot calibrate it on their own
/// (too few, or a gap in their headings): then the field's shape alone
/// ([`unreferenced`]) calibrates, and the referenced samples fix its
/// offset. Otherwise training uses the referenced samples, and the others
/// are neither used nor marked rejected.
pub(crate) fn train(
    window: &SampleWindow,
    config: &Config,
    previous: Option<&Correction>,
) -> Result<Trained, Error> {
    let config = &Config {
        model: config.kind_for(window),
        ..config.clone()
    };
    let unreferenced = window.unreferenced();
    if unreferenced == 0 {
        return train_referenced(window, config, previous);
    }
    let referenced = window.referenced();
    let model = models::for_config(config);
    if model.input() == Input::Field
        && gates::coverage(&referenced, config, model.as_ref()).is_err()
    {
        return unreferenced::train(window, config);
    }
    if referenced.len() == 0 {
        return Err(Error::InsufficientData(format!(
            "the {unreferenced} samples carry no reference heading, and only a field model              (ModelKind::Field, MAGCAL_MODEL_FIELD, or the default) calibrates without one"
        )));
    }
    let mut trained = train_referenced(&referenced, config, previous)?;
    let mut flags = trained.rejected.into_iter();
    trained.rejected = window
        .iter()
        .map(|s| s.reference_deg.is_some() && flags.next().unwrap_or(false))
        .collect();
    Ok(trained)
}

/// [`train`] on what `window` shows training ([`SampleWindow::training_view`]:
/// the samples it kept by heading, then its own), the rejections of its own
/// samples alone.
///
/// With auxiliary inputs ([`Config::aux_inputs`]) the window goes through
/// [`crate::compensation::train`], the offsets of the inputs it does not
/// fit taken from `aux_prior` (the stationary procedure's, or the model in
/// use's); without them `aux_prior` is not read.
pub(crate) fn train_window(
    window: &SampleWindow,
    config: &Config,
    previous: Option<&Correction>,
    aux_prior: Option<&crate::field::aux::AuxOffsets>,
) -> Result<Trained, Error> {
    if config.aux_inputs > 0 {
        return crate::compensation::train(window, config, previous, aux_prior);
    }
    match window.training_view() {
        Some((view, lead)) => {
            let mut trained = train(&view, config, previous)?;
            trained.rejected.drain(..lead.min(trained.rejected.len()));
            Ok(trained)
        }
        None => train(window, config, previous),
    }
}

/// [`train`] on a window whose samples all carry a reference heading, its
/// network warm-started from `previous` where the configuration asks
/// ([`Config::warm_start`]).
fn train_referenced(
    window: &SampleWindow,
    config: &Config,
    previous: Option<&Correction>,
) -> Result<Trained, Error> {
    let mut model = models::starting_from(config, previous);
    // 1. Coverage.
    let max_gap_deg = gates::coverage(window, config, model.as_ref())?;
    // A field model's network cannot bridge a wide gap; its linear fit
    // can, and says where it extrapolates.
    if config.model == ModelKind::Field && max_gap_deg > config.max_gap_deg {
        return train_referenced(window, &linear_only(config), previous);
    }
    // 2. The samples in the models' units.
    let data = TrainData::new(window, mean_offset_deg(window));
    // 3. Consensus start.
    let start = match (config.robust, model.input()) {
        (false, _) => vec![1.0; data.len()],
        (true, Input::Heading) => consensus_start(&data),
        (true, Input::Field) => field_consensus_start(&data),
    };
    // 4. Pre-fit.
    let mut fit = if model.needs_prefit() {
        let mut prefit_model: Box<dyn Model> = match model.input() {
            Input::Heading => Box::new(HarmonicFit::new(
                PREFIT_ORDER.min(data.len().saturating_sub(1) / 4).max(1),
            )),
            Input::Field => Box::new(FieldFit::linear()),
        };
        prefit(prefit_model.as_mut(), &data, start, config.robust)?
    } else {
        Fit {
            weights: start,
            sigma: SIGMA_FLOOR,
            iterations: 0,
        }
    };
    // 5. The model's fit, reweighted until settled.
    fit.iterations += model.fit(&data, &data.balanced(&fit.weights), fit.sigma)?;
    fit.settle(model.as_mut(), &data, config.robust);
    // 6. Cross-validation.
    let cv = cv_rms_deg(model.as_ref(), &data, &fit.weights, fit.sigma);
    // 7. Gates after the fit.
    let noise_deg = fit.sigma.to_degrees();
    gates::kept(window, &fit.weights, config, model.as_ref())?;
    if config.model == ModelKind::Field && kept_gap_deg(window, &fit.weights) > config.max_gap_deg {
        return train_referenced(window, &linear_only(config), previous);
    }
    // A changed signature: the newest regime alone, if it calibrates.
    // Each stretch fitted on its own first (a field model's hard and soft
    // iron, a heading model's deviation card), which places the change to
    // the sample once both regimes fix a model of their own; the
    // rejections see it earlier, while the newest samples are outvoted.
    let change = config
        .robust
        .then(|| {
            let psi: Vec<f64> = (0..data.len()).map(|i| data.reference_rad(i)).collect();
            match model.input() {
                Input::Field => field::change_point(&data.readings, &psi),
                Input::Heading => {
                    let compass: Vec<f64> = (0..data.len()).map(|i| data.compass_rad(i)).collect();
                    deviation_change::change_point(&compass, &psi)
                }
            }
        })
        .flatten()
        .map(|since| gates::field_change(window, since))
        .or_else(|| gates::signature(window, &fit.weights, config));
    if let Some(change) = change {
        if window.len() > change.count {
            let newest = window.newest(change.count);
            // From scratch: the model in use is the older regime's.
            let mut trained = train_referenced(&newest, config, None)
                .map_err(|e| gates::changed_signature(&change, window.len(), &e))?;
            trained.report.signature_change = Some(change.since as u32);
            trained.report.samples_dropped = window.dropped().min(u32::MAX as u64) as u32;
            // The older regime's samples took no part: marked rejected.
            let mut rejected = vec![true; change.since];
            rejected.append(&mut trained.rejected);
            trained.rejected = rejected;
            return Ok(trained);
        }
    }
    match config.model {
        // A field network the samples do not pin down: the linear fit
        // alone, judged as one.
        ModelKind::Field => {
            if gates::quality(window, config, cv.by_sector, noise_deg).is_err() {
                return train_referenced(window, &linear_only(config), previous);
            }
        }
        ModelKind::HardSoftIron if config.robust => {
            let in_use = previous.map(|p| TrainedModel::new(p.clone()));
            gates::replaces(window, &cv.held_out, in_use.as_ref(), data.offset_deg)?;
        }
        _ => gates::quality(window, config, cv.by_sector, noise_deg)?,
    }
    // 8. A field model whose form needs the tilt gets the heading network
    // for compass headings, where they turn once with the vehicle.
    let mut correction = model.correction(data.offset_deg)?;
    if correction.field().is_some_and(|f| f.needs_tilt())
        && coverage::winding(window.iter().map(|s| (s.compass_deg, s.reference()))) == 1
    {
        let heading = Config {
            model: ModelKind::Network,
            ..config.clone()
        };
        if let Ok(t) = train_referenced(window, &heading, None) {
            correction = correction.with_compass(t.model.correction());
        }
    }
    // A levelled fit's covariance, for the accuracy where it extrapolates.
    if let Some(SensorField::Levelled(linear)) = correction.field().copied() {
        let rows = (0..data.len()).map(|i| {
            let r = &data.readings[i];
            let psi = data.reference_rad(i);
            (
                [r.levelled.x, r.levelled.y],
                (psi.cos(), psi.sin()),
                data.tilt[i],
                fit.weights[i],
            )
        });
        if let Some(spread) = Spread::of(&linear, rows) {
            correction = correction.with_spread(spread);
        }
    }
    let mut trained = TrainedModel::new(correction);
    // How its residuals grew with the attitude, for the accuracy in turns:
    // every sample's, the rejected ones too (the model's tables do not
    // depend on it, so they are built once).
    if trained.reads_field() {
        let rows = (0..data.len()).map(|i| {
            let r = &data.readings[i];
            let residual = trained
                .correct_mag(r.mag, r.roll_deg, r.pitch_deg)
                .map_or(f64::NAN, |h| {
                    wrap_pi((h.to_radians()) - data.reference_rad(i))
                });
            (r.roll_deg, r.pitch_deg, residual, fit.weights[i] > 0.0)
        });
        if let Some(attitude) = AttitudeSpread::of(rows) {
            trained = trained.with_attitude(attitude);
        }
    }
    // 9. Report.
    let field = trained.correction().field().map(|f| {
        f.calibration(
            (0..data.len()).map(|i| (data.readings[i], data.reference_rad(i), fit.weights[i])),
        )
    });
    let report = TrainReport {
        model: config.model,
        field,
        ..report(window, &fit, &trained, max_gap_deg, noise_deg, cv.rms_deg)
    };
    Ok(Trained {
        model: trained,
        report,
        rejected: fit.weights.iter().map(|&w| w == 0.0).collect(),
    })
}

/// `config` for the field model's linear fit alone.
fn linear_only(config: &Config) -> Config {
    Config {
        model: ModelKind::HardSoftIron,
        ..config.clone()
    }
}

/// The largest gap between the reference headings of the samples kept.
fn kept_gap_deg(window: &SampleWindow, weights: &[f64]) -> f64 {
    coverage::largest_gap_deg(
        window
            .iter()
            .zip(weights)
            .filter(|(_, &w)| w > 0.0)
            .map(|(s, _)| s.reference()),
    )
}

/// The constant part of the correction: the circular mean of `reference -
/// compass`, degrees in `[-180, 180)`.
fn mean_offset_deg(window: &SampleWindow) -> f64 {
    circular_mean_deg(
        window
            .iter()
            .map(|s| wrap_180(s.reference() - s.compass_deg)),
    )
    .map(wrap_180)
    .unwrap_or(0.0)
}

/// Stage 3: the physical model's consensus weights, or (with fewer than ten
/// samples, or none fixing a model) Tukey weights about a running median.
fn consensus_start(data: &TrainData) -> Vec<f64> {
    // Made where needed rather than held through the consensus (8 MB in a
    // window of a million samples), every `k`-th sample's.
    let angles = |k: usize| -> Vec<f64> {
        let (sin, cos) = (data.sin.iter().step_by(k), data.cos.iter().step_by(k));
        sin.zip(cos).map(|(s, c)| s.atan2(*c)).collect()
    };
    // The rough noise scale from the samples a model's fit sees.
    let every = models::fit_stride(data.len());
    let correction: Vec<f64> = data.correction.iter().step_by(every).copied().collect();
    let spread = local_spread(&angles(every), &correction, SIGMA_FLOOR);
    iron::consensus_weights(
        &data.cos,
        &data.sin,
        |i| data.reference_rad(i),
        spread,
        SIGMA_FLOOR,
    )
    .unwrap_or_else(|| {
        local_residuals(&angles(1), &data.correction)
            .iter()
            .map(|&r| tukey_weight(r, TUKEY_C * spread))
            .collect()
    })
}

/// Stage 3 for field models: the field model's consensus weights (in the
/// form the samples' attitudes call for), or every sample weighing 1 when
/// there are too few for a consensus.
fn field_consensus_start(data: &TrainData) -> Vec<f64> {
    let psi: Vec<f64> = (0..data.len()).map(|i| data.reference_rad(i)).collect();
    let variant = field::Variant::for_tilt(&data.tilt);
    field::consensus_weights(variant, &data.readings, &psi, SIGMA_FLOOR)
        .unwrap_or_else(|| vec![1.0; data.len()])
}

/// Stage 4: a stiff linear pre-fit from the `start` weights, robust or
/// plain: for heading models a 4th-order harmonic series (its order
/// dropping for very few samples), for field models hard and soft iron.
fn prefit(
    model: &mut dyn Model,
    data: &TrainData,
    start: Vec<f64>,
    robust: bool,
) -> Result<Fit, Error> {
    let mut fit = Fit {
        weights: start,
        sigma: SIGMA_FLOOR,
        iterations: 0,
    };
    fit.iterations += model
        .fit(data, &data.balanced(&fit.weights), fit.sigma)
        .map_err(|e| Error::TrainingFailed(format!("the pre-fit failed: {e}")))?;
    fit.settle(model, data, robust);
    Ok(fit)
}

/// A fit's sample weights (0 = rejected), noise scale (radians) and the
/// iterations it took.
struct Fit {
    weights: Vec<f64>,
    sigma: f64,
    iterations: usize,
}

impl Fit {
    /// Robust: reweights and refits `model` until its weights settle.
    /// Plain: keeps the weights and measures the noise of the residuals.
    fn settle(&mut self, model: &mut dyn Model, data: &TrainData, robust: bool) {
        if robust {
            let rounds = model.rounds_per_scan();
            let mut settling = Settling {
                model,
                data,
                iterations: 0,
            };
            self.sigma = reweight::settle(&mut settling, &mut self.weights, rounds);
            self.iterations += settling.iterations;
        } else {
            let mut r = vec![0.0; data.len()];
            model.residuals(data, &mut r);
            self.sigma = mad_sigma(&r, SIGMA_FLOOR);
        }
    }
}

/// A model being reweighted: what [`reweight::settle`] drives.
struct Settling<'a> {
    model: &'a mut dyn Model,
    data: &'a TrainData,
    iterations: usize,
}

impl Reweighted for Settling<'_> {
    fn residuals(&self, out: &mut [f64]) {
        self.model.residuals(self.data, out);
        self.data.scale_residuals(None, out);
    }

    fn residuals_at(&self, at: &[usize], out: &mut [f64]) {
        self.model.residuals_at(self.data, at, out);
        self.data.scale_residuals(Some(at), out);
    }

    fn stride(&self) -> usize {
        models::fit_stride(self.data.len())
    }

    fn rotates(&self) -> bool {
        self.model.rotates()
    }

    fn refit(&mut self, weights: &[f64], sigma: f64, round: usize) {
        self.iterations += self
            .model
            .refit(self.data, &self.data.balanced(weights), sigma, round);
    }
}

/// Stage 8: the report of a successful training, as far as every model
/// kind has it.
fn report(
    window: &SampleWindow,
    fit: &Fit,
    trained: &TrainedModel,
    max_gap_deg: f64,
    noise_deg: f64,
    cv_rms_deg: f64,
) -> TrainReport {
    let kept = || {
        window
            .iter()
            .zip(&fit.weights)
            .filter(|(_, &w)| w > 0.0)
            .map(|(s, _)| s)
    };
    let kept_count = kept().count();
    let rms_over_kept = |error: &dyn Fn(&crate::samples::Sample) -> f64| {
        (kept().map(|s| error(&s).powi(2)).sum::<f64>() / kept_count.max(1) as f64).sqrt()
    };
    TrainReport {
        samples_used: window.len() as u32,
        samples_rejected: (window.len() - kept_count) as u32,
        iterations: fit.iterations.min(u32::MAX as usize) as u32,
        train_rms_deg: rms_over_kept(&|s| {
            let corrected = match (trained.reads_field(), s.field) {
                (true, Some(f)) => trained.correct_mag(f.mag, f.roll_deg, f.pitch_deg),
                _ => trained.correct(s.compass_deg),
            };
            wrap_180(s.reference() - corrected.unwrap_or(f64::NAN))
        }),
        max_gap_deg,
        noise_deg,
        offset_deg: trained.correction().offset_deg(),
        cv_rms_deg,
        uncalibrated_rms_deg: rms_over_kept(&|s| wrap_180(s.reference() - s.compass_deg)),
        samples_dropped: window.dropped().min(u32::MAX as u64) as u32,
        model: crate::config::ModelKind::Network,
        field: None,
        signature_change: None,
        aux: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angle::wrap_360;
    use crate::config::ModelKind;
    use crate::rng::Rng;
    use crate::samples::Sample;

    #[test]
    fn min_samples_are_the_models() {
        assert_eq!(Config::default().min_samples(), 49);
        let harmonic = Config {
            model: ModelKind::Harmonic,
            ..Config::default()
        };
        assert_eq!(harmonic.min_samples(), 9);
    }

    /// `n` samples of one even turn whose correction is `f(compass)`
    /// (radians), compass headings perturbed by `noise(i)` degrees.
    fn window_from(f: impl Fn(f64) -> f64, n: usize, noise: impl Fn(usize) -> f64) -> SampleWindow {
        let mut w = SampleWindow::new(n);
        for i in 0..n {
            let x = i as f64 * 360.0 / n as f64;
            let reference = x + f(x.to_radians()).to_degrees();
            w.push(Sample {
                compass_deg: wrap_360(x + noise(i)),
                reference_deg: Some(wrap_360(reference)),
                field: None,
                reference_accuracy_deg: None,
                rejected: false,
            });
        }
        w
    }

    fn config(model: ModelKind) -> Config {
        Config {
            model,
            restarts: 2,
            max_iterations: 200,
            weight_decay: 1e-3,
            seed: 1,
            ..Config::default()
        }
    }

    #[test]
    fn every_model_fits_a_smooth_periodic_correction() {
        let f = |x: f64| 0.3 * x.sin() + 0.1 * (2.0 * x).cos() - 0.05;
        let w = window_from(f, 400, |_| 0.0);
        for (model, tol_deg) in [(ModelKind::Network, 0.1), (ModelKind::Harmonic, 1e-6)] {
            let t = train(&w, &config(model), None).unwrap();
            for s in w.iter() {
                let err = wrap_180(t.model.correct(s.compass_deg).unwrap() - s.reference());
                assert!(
                    err.abs() < tol_deg,
                    "{model:?}: {err} deg at {}",
                    s.compass_deg
                );
            }
            assert!(t.report.iterations > 0);
            assert!(
                t.report.cv_rms_deg < 0.5,
                "{model:?}: cv {}",
                t.report.cv_rms_deg
            );
            assert_eq!(t.report.samples_rejected, 0, "{model:?}");
        }
    }

    /// The tables come from each kind's evaluation of many headings
    /// together: its one-heading evaluation's bits.
    #[test]
    fn every_kind_evaluates_many_headings_as_one() {
        let f = |x: f64| 0.3 * x.sin() + 0.1 * (2.0 * x).cos() - 0.05;
        let w = window_from(f, 400, |_| 0.0);
        let at: Vec<f64> = (0..=720).map(|j| j as f64 * 0.5).collect();
        for model in [
            ModelKind::Network,
            ModelKind::Harmonic,
            ModelKind::PaperNetwork,
        ] {
            let t = train(&w, &config(model), None).unwrap();
            let correction = t.model.correction();
            let mut all = vec![(0.0, 0.0); at.len()];
            correction.eval_deg_all(&at, &mut all);
            for (&x, &(y, dy)) in at.iter().zip(&all) {
                let (want, want_dy) = correction.eval_deg(x);
                assert_eq!(
                    (y.to_bits(), dy.to_bits()),
                    (want.to_bits(), want_dy.to_bits()),
                    "{model:?} at {x}"
                );
            }
        }
    }

    #[test]
    fn the_paper_network_breaks_at_the_seam() {
        // A constant correction of 40 degrees: the true heading as a function
        // of the compass heading jumps from 360 to 0 at compass 320. With
        // noisy compass headings, samples near the jump have targets near 0
        // and near 1 turn, and least squares averages them.
        let mut rng = Rng::new(3);
        let noise: Vec<f64> = (0..720).map(|_| 1.5 * rng.normal()).collect();
        let w = window_from(|_| 40f64.to_radians(), 720, |i| noise[i]);
        let c = Config {
            robust: false,
            weight_decay: 0.0,
            ..config(ModelKind::PaperNetwork)
        };
        let t = train(&w, &c, None).unwrap();
        let err = |x_deg: f64| wrap_180(t.model.correct(x_deg).unwrap() - x_deg - 40.0).abs();
        assert!(
            err(100.0) < 2.0,
            "far from the seam it fits: {}",
            err(100.0)
        );
        let worst = (0..400)
            .map(|k| err(300.0 + k as f64 * 0.1))
            .fold(0.0, f64::max);
        assert!(worst > 20.0, "at the seam it cannot: {worst}");
    }

    #[test]
    fn is_deterministic() {
        let w = window_from(|x| 0.2 * (x + 0.3).sin(), 200, |i| (i as f64 * 0.7).sin());
        let a = train(&w, &config(ModelKind::Network), None).unwrap();
        let b = train(&w, &config(ModelKind::Network), None).unwrap();
        assert_eq!(a.model, b.model);
        assert_eq!(a.report, b.report);
    }

    #[test]
    fn rejects_a_disturbed_stretch_in_every_robust_model() {
        let f = |x: f64| 0.3 * x.sin();
        let mut w = window_from(f, 480, |_| 0.0);
        for c in w.compass_mut().skip(200).take(15) {
            *c = wrap_360(*c - 0.4f64.to_degrees());
        }
        for model in [ModelKind::Network, ModelKind::Harmonic] {
            let t = train(&w, &config(model), None).unwrap();
            assert!(t.rejected[200..215].iter().all(|&r| r), "{model:?}");
            assert_eq!(t.report.samples_rejected, 15, "{model:?}");
            let x: f64 = 207.0 * 360.0 / 480.0;
            let want = x + f(x.to_radians()).to_degrees();
            let err = wrap_180(t.model.correct(x).unwrap() - want);
            assert!(err.abs() < 0.3, "{model:?}: {err} deg");
        }
    }

    #[test]
    fn a_harmonic_model_needs_only_its_own_coefficients() {
        let w = window_from(|x| 0.1 * x.cos(), 12, |_| 0.0);
        let c = Config {
            max_gap_deg: 60.0,
            ..config(ModelKind::Harmonic)
        };
        let t = train(&w, &c, None).unwrap();
        assert!(t.report.train_rms_deg < 0.01, "{}", t.report.train_rms_deg);
        let few = window_from(|x| 0.1 * x.cos(), 5, |_| 0.0);
        let message = match train(&few, &c, None) {
            Err(Error::InsufficientData(m)) => m,
            other => panic!("{:?}", other.map(|t| t.report)),
        };
        assert!(
            message.contains("need at least 9 for a harmonic series of order 4"),
            "{message}"
        );
    }
}
