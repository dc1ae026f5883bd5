//! Model kinds: each maps a sample to its true heading, behind one trait.
//!
//! A model kind is one file here: its trained form (what the model file
//! stores and `correct` evaluates) and its training (the [`Model`] trait the
//! pipeline drives). The pipeline knows no kind by name; [`for_config`] is
//! the one place a configuration picks one, and [`Correction`] the one
//! place a file's `"kind"` tag does.

mod data;
pub(crate) mod field;
mod harmonic;
mod mlp;
mod network;
mod paper_network;

use serde::{Deserialize, Serialize};

use crate::config::{Config, ModelKind};
use crate::error::Error;

use crate::field::SensorField;
pub(crate) use crate::solve::subset::{fit_indices, fit_stride};
pub(crate) use data::TrainData;
pub(crate) use field::FieldFit;
pub(crate) use harmonic::{fit_series, HarmonicFit, PREFIT_ORDER};

/// What a model reads from each sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Input {
    /// The compass heading.
    Heading,
    /// The levelled magnetometer field.
    Field,
}

/// A model kind in training, as the pipeline drives it.
///
/// Weights handed to a model are least-squares weights (the robust weight
/// times the coverage balance, 0 to leave a sample out); `sigma` is the
/// noise scale in radians of heading, which a model converts to its own
/// units. Residuals are radians of heading, wrapped onto the circle.
pub(crate) trait Model {
    /// What the model reads from each sample.
    fn input(&self) -> Input {
        Input::Heading
    }

    /// Fewest samples a training accepts: one per free parameter.
    fn min_samples(&self) -> usize;

    /// The model's size for messages ("12 hidden neurons").
    fn describe(&self) -> String;

    /// Whether the stiff robust pre-fit should settle the weights before
    /// this model sees the data. A non-convex model needs a start the
    /// disturbances have not dragged; a linear one fits robustly from the
    /// consensus weights itself.
    fn needs_prefit(&self) -> bool {
        true
    }

    /// Refits before each run scan while reweighting (cheap linear fits can
    /// take more).
    fn rounds_per_scan(&self) -> usize;

    /// The first fit, from the data alone. Returns the iterations taken.
    fn fit(&mut self, data: &TrainData, weights: &[f64], sigma: f64) -> Result<usize, Error>;

    /// Whether the refits of a large window move on to the next subset
    /// each reweighting round ([`fit_indices`]): a network's, warm-started
    /// and stopped once a step gains little, then rests on several subsets
    /// (on one alone its noise-free error was up to three times as large);
    /// an exact linear solve keeps to the first, where its weights settle.
    fn rotates(&self) -> bool {
        false
    }

    /// A refit with new weights, warm-started from the current fit, on the
    /// samples of reweighting round `round` ([`fit_indices`]; 0 unless the
    /// model [`Model::rotates`]). Returns the iterations taken.
    fn refit(&mut self, data: &TrainData, weights: &[f64], sigma: f64, round: usize) -> usize;

    /// A copy refitted for a cross-validation fold (its samples weighted 0),
    /// as cheaply as gives a fair estimate; `None` if the fold's samples fix
    /// no model.
    fn fold_fit(&self, data: &TrainData, weights: &[f64], sigma: f64) -> Option<Box<dyn Model>>;

    /// Residual of sample `i`, radians.
    fn residual(&self, data: &TrainData, i: usize) -> f64;

    /// Every sample's residual, radians, into `out` (one per sample):
    /// [`Model::residual`] of each, which a model may compute faster
    /// together (to the same bits).
    fn residuals(&self, data: &TrainData, out: &mut [f64]) {
        for (i, r) in out.iter_mut().enumerate() {
            *r = self.residual(data, i);
        }
    }

    /// The residuals of the samples `at`, radians, into `out` (one each),
    /// as [`Model::residuals`].
    fn residuals_at(&self, data: &TrainData, at: &[usize], out: &mut [f64]) {
        for (r, &i) in out.iter_mut().zip(at) {
            *r = self.residual(data, i);
        }
    }

    /// The trained correction, its constant part `offset_deg`.
    fn correction(&self, offset_deg: f64) -> Result<Correction, Error>;
}

/// The model a configuration asks for, not yet fitted.
pub(crate) fn for_config(config: &Config) -> Box<dyn Model> {
    starting_from(config, None)
}

/// [`for_config`], its network warm-started from `previous` where the
/// configuration asks ([`Config::warm_start`]) and the previous model is a
/// network of the same kind (the default network, or a field model's
/// residual network).
pub(crate) fn starting_from(config: &Config, previous: Option<&Correction>) -> Box<dyn Model> {
    let start = previous
        .filter(|_| config.warm_start)
        .and_then(|c| c.network_weights(config.model));
    let networks = mlp::NetworkSettings {
        hidden: config.hidden_neurons as usize,
        restarts: config.restarts as usize,
        max_iterations: config.max_iterations as usize,
        weight_decay: config.weight_decay,
        seed: config.seed,
    };
    match config.model {
        // Auto before the samples resolve it: the heading model's needs.
        ModelKind::Network | ModelKind::Auto => {
            Box::new(network::fit(networks).starting_from(start))
        }
        ModelKind::Harmonic => Box::new(HarmonicFit::new(config.harmonic_order as usize)),
        ModelKind::PaperNetwork => Box::new(paper_network::fit(networks)),
        ModelKind::Field => Box::new(FieldFit::with_network(networks, start)),
        ModelKind::HardSoftIron => Box::new(FieldFit::linear()),
    }
}

/// A trained model in the form `correct` evaluates and the model file
/// stores.
pub(crate) trait HeadingCorrection {
    /// The correction `true - compass` and its slope (degrees per degree)
    /// at a compass heading in `[0, 360]`, evaluated from the model itself.
    fn eval_deg(&self, compass_deg: f64) -> (f64, f64);

    /// [`HeadingCorrection::eval_deg`] of every heading into `out` (one
    /// each), to the bit, as fast as the model evaluates many together.
    fn eval_deg_all(&self, compass_deg: &[f64], out: &mut [(f64, f64)]) {
        for (o, &x) in out.iter_mut().zip(compass_deg) {
            *o = self.eval_deg(x);
        }
    }

    /// Constant part of the correction, degrees.
    fn offset_deg(&self) -> f64;

    /// Checks that the model is the one `config` describes (kind, size) and
    /// that its numbers are usable; used when a model is loaded.
    fn check(&self, config: &Config) -> Result<(), String>;

    /// The field model whose heading this model corrects, for a model that
    /// reads the magnetometer field rather than the compass heading.
    fn field(&self) -> Option<&SensorField> {
        None
    }

    /// A field model's correction of the compass heading, where it keeps
    /// one ([`Correction::with_compass`]).
    fn compass(&self) -> Option<&dyn HeadingCorrection> {
        None
    }
}

/// The trained models, by the `"kind"` tag of the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
enum Stored {
    Network(network::Trained),
    Harmonic(harmonic::Trained),
    PaperNetwork(paper_network::Trained),
    Field(field::Trained),
}

/// What a training produced: a model that maps a compass heading to the
/// correction `true - compass`. Compare two with `==`; save one with
/// [`Calibrator::save`](crate::Calibrator::save).
///
/// ```
/// use magcal::{Calibrator, Config};
///
/// let mut cal = Calibrator::new(Config::default())?;
/// for i in 0..720 {
///     let truth = i as f64 * 0.5;
///     cal.add_sample(truth + 4.0, truth)?;
/// }
/// cal.train()?;
/// // The same samples and seed give the same correction, bit for bit, and a
/// // saved model loads to it.
/// let again = Calibrator::from_bytes(&cal.to_bytes()?)?;
/// let correction = cal.model().unwrap().correction();
/// assert_eq!(again.model().unwrap().correction(), correction);
/// assert!((correction.offset_deg() + 4.0).abs() < 0.1);
/// # Ok::<(), magcal::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Correction(Stored);

impl Correction {
    /// The weights of the network a model of `kind` would train, where
    /// this correction has one: a warm start's ([`starting_from`]).
    fn network_weights(&self, kind: ModelKind) -> Option<&[f64]> {
        match (&self.0, kind) {
            (Stored::Network(m), ModelKind::Network) => Some(m.weights()),
            (Stored::Field(m), ModelKind::Field) => m.residual_weights(),
            _ => None,
        }
    }

    fn model(&self) -> &dyn HeadingCorrection {
        match &self.0 {
            Stored::Network(m) => m,
            Stored::Harmonic(m) => m,
            Stored::PaperNetwork(m) => m,
            Stored::Field(m) => m,
        }
    }

    /// The correction and its slope (degrees per degree) at a compass
    /// heading in `[0, 360]`.
    pub(crate) fn eval_deg(&self, compass_deg: f64) -> (f64, f64) {
        self.model().eval_deg(compass_deg)
    }

    /// [`Correction::eval_deg`] of every heading into `out` (one each).
    pub(crate) fn eval_deg_all(&self, compass_deg: &[f64], out: &mut [(f64, f64)]) {
        self.model().eval_deg_all(compass_deg, out)
    }

    /// Constant part of the correction, degrees: declination plus mounting
    /// offset (0 for the paper's network, which has none).
    pub fn offset_deg(&self) -> f64 {
        self.model().offset_deg()
    }

    /// The field model whose heading [`Correction::eval_deg`] corrects, for
    /// a model that reads the magnetometer field.
    pub(crate) fn field(&self) -> Option<&SensorField> {
        self.model().field()
    }

    /// A field model's heading network for compass headings, if it keeps
    /// one.
    pub(crate) fn compass(&self) -> Option<&dyn HeadingCorrection> {
        self.model().compass()
    }

    /// A field model with `heading` (a trained default network on the same
    /// samples) to correct compass headings; any other model unchanged.
    pub(crate) fn with_compass(mut self, heading: &Correction) -> Correction {
        if let (Stored::Field(f), Stored::Network(n)) = (&mut self.0, &heading.0) {
            f.set_compass(n.clone());
        }
        self
    }

    /// A field model with its linear fit's coefficient covariance; any
    /// other model unchanged.
    pub(crate) fn with_spread(mut self, spread: crate::field::Spread) -> Correction {
        if let Stored::Field(f) = &mut self.0 {
            f.set_spread(spread);
        }
        self
    }

    /// Adds a field model's residual growth with the attitude.
    pub(crate) fn with_attitude(mut self, attitude: crate::field::AttitudeSpread) -> Correction {
        if let Stored::Field(f) = &mut self.0 {
            f.set_attitude(attitude);
        }
        self
    }

    /// A field model with the offsets per unit of its auxiliary inputs;
    /// any other model unchanged.
    pub(crate) fn with_aux(mut self, aux: crate::field::aux::AuxOffsets) -> Correction {
        if let Stored::Field(f) = &mut self.0 {
            f.set_aux(aux);
        }
        self
    }

    /// A field model's residual growth with the attitude, where it keeps one.
    pub(crate) fn attitude(&self) -> Option<&crate::field::AttitudeSpread> {
        match &self.0 {
            Stored::Field(f) => f.attitude(),
            _ => None,
        }
    }

    /// A field model's offsets per unit of its auxiliary inputs, where it
    /// takes any.
    pub(crate) fn aux(&self) -> Option<&crate::field::aux::AuxOffsets> {
        match &self.0 {
            Stored::Field(f) => f.aux(),
            _ => None,
        }
    }

    /// A field model's coefficient covariance, where it keeps one.
    pub(crate) fn spread(&self) -> Option<&crate::field::Spread> {
        match &self.0 {
            Stored::Field(f) => f.spread(),
            _ => None,
        }
    }

    /// Checks a loaded model against its configuration: also that it takes
    /// the auxiliary inputs the configuration declares.
    pub(crate) fn check(&self, config: &Config) -> Result<(), String> {
        let takes = self.aux().map_or(0, |a| a.count());
        if takes != config.aux_inputs as usize {
            return Err(format!(
                "the model takes {takes} auxiliary inputs but its configuration declares {}",
                config.aux_inputs
            ));
        }
        if let Some(a) = self.aux() {
            a.validate()?;
        }
        self.model().check(config)
    }
}

/// Checks that a stored model's kind is the one its configuration names.
fn check_kind(config: &Config, kind: ModelKind) -> Result<(), String> {
    if config.model.trains(kind) {
        Ok(())
    } else {
        Err("the model's kind differs from its config's".into())
    }
}

/// Checks a stored offset.
fn check_offset(offset_deg: f64) -> Result<(), String> {
    if offset_deg.is_finite() {
        Ok(())
    } else {
        Err("offset_deg is not finite".into())
    }
}
