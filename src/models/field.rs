//! The field models: hard and soft iron fitted to the levelled magnetometer
//! field against the reference heading ([`crate::field`]), alone or with
//! the default network on what that fit leaves over.
//!
//! The network corrects the field model's heading the way it corrects a
//! compass heading in the heading models: declination and mounting yaw are
//! already in the field model, so the network learns only the residual
//! (effects the linear model cannot express, such as a heading-dependent
//! field of the vehicle's own electrics). With weight decay it stays near
//! zero where the field model is right.

use serde::{Deserialize, Serialize};

use super::mlp::{NetworkFit, NetworkSettings};
use super::network::{self, Periodic};
use super::{check_kind, Correction, HeadingCorrection, Input, Model, Stored, TrainData};
use crate::angle::{circular_mean_deg, wrap_180, wrap_pi};
use crate::config::{Config, ModelKind};
use crate::error::Error;
use crate::field::aux::AuxOffsets;
use crate::field::{AttitudeSpread, SensorField, Spread, Variant};

/// Most solves before each run scan while reweighting the linear model.
const ROUNDS: usize = 40;

/// A field model in training: the linear fit, and the network on its
/// residual unless the model is the linear fit alone.
pub(crate) struct FieldFit {
    linear: Option<SensorField>,
    /// The form fitted, decided from the data at the first fit.
    variant: Variant,
    network: Option<NetworkFit<Periodic, 2>>,
    /// The samples as the network sees them: the linear fit's heading as
    /// the compass heading.
    inner: TrainData,
}

impl FieldFit {
    /// Hard and soft iron alone.
    pub(crate) fn linear() -> Self {
        FieldFit {
            linear: None,
            variant: Variant::Levelled { tilt: [false; 2] },
            network: None,
            inner: TrainData::default(),
        }
    }

    /// Hard and soft iron, then the network on the residual, warm-started
    /// from `start` (a previous residual network's weights) where given.
    pub(crate) fn with_network(settings: NetworkSettings, start: Option<&[f64]>) -> Self {
        FieldFit {
            network: Some(network::fit(settings).starting_from(start)),
            ..Self::linear()
        }
    }

    /// One weighted solve of the linear model, on the samples of
    /// reweighting round `round` ([`super::fit_indices`]).
    fn solve(
        data: &TrainData,
        weights: &[f64],
        variant: Variant,
        round: usize,
    ) -> Option<SensorField> {
        SensorField::fit(
            variant,
            super::fit_indices(data.len(), round)
                .map(|i| (data.readings[i], data.reference_rad(i), weights[i])),
        )
    }

    /// The linear model's heading of each sample, degrees, and the samples
    /// as the network sees them.
    fn inner_data(linear: &SensorField, data: &TrainData) -> TrainData {
        let pairs: Vec<(f64, f64)> = (0..data.len())
            .map(|i| {
                (
                    linear.heading_rad(&data.readings[i]).to_degrees(),
                    data.reference_rad(i).to_degrees(),
                )
            })
            .collect();
        let offset = circular_mean_deg(pairs.iter().map(|(h, r)| wrap_180(r - h)))
            .map(wrap_180)
            .unwrap_or(0.0);
        let mut inner = TrainData::from_headings(pairs.into_iter(), offset);
        inner.reference_scale = data.reference_scale.clone();
        inner
    }

    fn refit_linear(
        &mut self,
        data: &TrainData,
        weights: &[f64],
        round: usize,
    ) -> Result<(), Error> {
        let linear = Self::solve(data, weights, self.variant, round).ok_or_else(|| {
            Error::TrainingFailed(
                "the field fit is singular (too few distinct reference headings)".into(),
            )
        })?;
        if self.network.is_some() {
            self.inner = Self::inner_data(&linear, data);
        }
        self.linear = Some(linear);
        Ok(())
    }
}

impl Model for FieldFit {
    fn input(&self) -> Input {
        Input::Field
    }

    fn min_samples(&self) -> usize {
        match &self.network {
            Some(n) => n.min_samples(),
            None => 3,
        }
    }

    fn describe(&self) -> String {
        match &self.network {
            Some(n) => format!("a field model with a network of {}", n.describe()),
            None => "a hard- and soft-iron field model".into(),
        }
    }

    fn needs_prefit(&self) -> bool {
        self.network.is_some()
    }

    fn rounds_per_scan(&self) -> usize {
        match &self.network {
            Some(n) => n.rounds_per_scan(),
            None => ROUNDS,
        }
    }

    fn fit(&mut self, data: &TrainData, weights: &[f64], sigma: f64) -> Result<usize, Error> {
        self.variant = Variant::for_tilt(&data.tilt);
        self.refit_linear(data, weights, 0)?;
        Ok(1 + match self.network.as_mut() {
            Some(n) => n.fit(&self.inner, weights, sigma)?,
            None => 0,
        })
    }

    /// A singular solve (the weights left too few distinct headings) keeps
    /// the previous fit; the gates then refuse the training.
    /// With the network as the network does (the linear fit and the
    /// network then see the same samples); alone too, since the pre-fit's
    /// weights start the network's (on one subset the field network's
    /// noise-free error was a quarter larger over 24 drives of 200 000
    /// samples; with every fit rotating, as with the earlier moving subset).
    fn rotates(&self) -> bool {
        true
    }

    fn refit(&mut self, data: &TrainData, weights: &[f64], sigma: f64, round: usize) -> usize {
        if self.refit_linear(data, weights, round).is_err() {
            return 1;
        }
        1 + match self.network.as_mut() {
            Some(n) => n.refit(&self.inner, weights, sigma, round),
            None => 0,
        }
    }

    fn fold_fit(&self, data: &TrainData, weights: &[f64], sigma: f64) -> Option<Box<dyn Model>> {
        let linear = Self::solve(data, weights, self.variant, 0)?;
        let (network, inner) = match &self.network {
            Some(n) => {
                let inner = Self::inner_data(&linear, data);
                (Some(n.fold(&inner, weights, sigma)), inner)
            }
            None => (None, TrainData::default()),
        };
        Some(Box::new(FieldFit {
            linear: Some(linear),
            variant: self.variant,
            network,
            inner,
        }))
    }

    fn residual(&self, data: &TrainData, i: usize) -> f64 {
        match (&self.network, &self.linear) {
            (Some(n), Some(_)) => n.residual(&self.inner, i),
            (None, Some(l)) => wrap_pi(data.reference_rad(i) - l.heading_rad(&data.readings[i])),
            _ => 0.0,
        }
    }

    fn correction(&self, _offset_deg: f64) -> Result<Correction, Error> {
        let field = self
            .linear
            .ok_or_else(|| Error::TrainingFailed("the field model was not fitted".into()))?;
        let residual = match &self.network {
            Some(n) => Some(network::Trained::new(&n.network()?, self.inner.offset_deg)),
            None => None,
        };
        Ok(Correction(Stored::Field(Trained {
            field,
            residual,
            compass: None,
            spread: None,
            attitude: None,
            aux: None,
        })))
    }
}

/// The trained field model: the linear fit's heading, then (unless the
/// model is the linear fit alone) the network's correction of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Trained {
    field: SensorField,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    residual: Option<network::Trained>,
    /// The default heading network trained on the same samples' compass
    /// headings, for `correct` (compass heading in), where the field
    /// model's form needs the tilt and the compass heading turns once with
    /// the vehicle: what a heading-only calibration gives such a sensor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    compass: Option<network::Trained>,
    /// A levelled fit's coefficient covariance, for the accuracy where it
    /// extrapolates ([`Spread`]); none in files from before it, and for
    /// the 3-D form.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spread: Option<Box<Spread>>,
    /// How the residuals grew with the attitude's departure, for the
    /// accuracy in turns ([`AttitudeSpread`]); none in files from before
    /// it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    attitude: Option<Box<AttitudeSpread>>,
    /// The offsets per unit of the auxiliary inputs, which a correction
    /// subtracts from the reading first ([`AuxOffsets`]); none for a model
    /// trained without them, and in files from before them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    aux: Option<Box<AuxOffsets>>,
}

impl Trained {
    /// The residual network's weights, where it has one.
    pub(crate) fn residual_weights(&self) -> Option<&[f64]> {
        self.residual.as_ref().map(network::Trained::weights)
    }
}

impl Trained {
    /// A field model of the linear fit alone, such as the reference-free
    /// shape fit gives.
    pub(crate) fn alone(field: SensorField) -> Correction {
        Correction(Stored::Field(Trained {
            field,
            residual: None,
            compass: None,
            spread: None,
            attitude: None,
            aux: None,
        }))
    }

    /// Adds the heading network that corrects compass headings.
    pub(crate) fn set_compass(&mut self, network: network::Trained) {
        self.compass = Some(network);
    }

    /// Adds the linear fit's coefficient covariance.
    pub(crate) fn set_spread(&mut self, spread: Spread) {
        self.spread = Some(Box::new(spread));
    }

    /// The linear fit's coefficient covariance, where it has one.
    pub(crate) fn spread(&self) -> Option<&Spread> {
        self.spread.as_deref()
    }

    /// Adds the residuals' growth with the attitude.
    pub(crate) fn set_attitude(&mut self, attitude: AttitudeSpread) {
        self.attitude = Some(Box::new(attitude));
    }

    /// The residuals' growth with the attitude, where it has one.
    pub(crate) fn attitude(&self) -> Option<&AttitudeSpread> {
        self.attitude.as_deref()
    }

    /// Adds the offsets per unit of the auxiliary inputs.
    pub(crate) fn set_aux(&mut self, aux: AuxOffsets) {
        self.aux = Some(Box::new(aux));
    }

    /// The offsets per unit of the auxiliary inputs, where it takes any.
    pub(crate) fn aux(&self) -> Option<&AuxOffsets> {
        self.aux.as_deref()
    }
}

impl HeadingCorrection for Trained {
    /// The correction of the linear fit's heading, `compass_deg` here.
    fn eval_deg(&self, compass_deg: f64) -> (f64, f64) {
        match &self.residual {
            Some(r) => r.eval_deg(compass_deg),
            None => (0.0, 0.0),
        }
    }

    fn eval_deg_all(&self, compass_deg: &[f64], out: &mut [(f64, f64)]) {
        match &self.residual {
            Some(r) => r.eval_deg_all(compass_deg, out),
            None => out[..compass_deg.len()].fill((0.0, 0.0)),
        }
    }

    fn offset_deg(&self) -> f64 {
        self.residual.as_ref().map_or(0.0, |r| r.offset_deg())
    }

    fn check(&self, config: &Config) -> Result<(), String> {
        match &self.residual {
            Some(r) => {
                check_kind(config, ModelKind::Field)?;
                r.check_size(config)?;
            }
            // The linear fit alone: what HardSoftIron trains, and what any
            // field model trains without a reference heading.
            None => check_kind(config, ModelKind::HardSoftIron)?,
        }
        if let Some(c) = &self.compass {
            c.check_size(config)?;
        }
        if self.spread.as_ref().is_some_and(|s| !s.is_valid()) {
            return Err("field model's spread is not finite".into());
        }
        if self.attitude.as_ref().is_some_and(|s| !s.is_valid()) {
            return Err("field model's attitude spread is not valid".into());
        }
        self.field.validate()
    }

    fn field(&self) -> Option<&SensorField> {
        Some(&self.field)
    }

    fn compass(&self) -> Option<&dyn HeadingCorrection> {
        self.compass.as_ref().map(|c| c as &dyn HeadingCorrection)
    }
}
