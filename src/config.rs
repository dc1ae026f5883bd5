//! Calibrator settings and their valid ranges.

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Which model maps the compass heading to the true heading.
///
/// ```
/// use magcal::{Calibrator, Config, ModelKind};
///
/// assert_eq!(Config::default().model, ModelKind::Auto);
/// // Compass headings only: Auto trains the heading network.
/// let mut cal = Calibrator::new(Config::default())?;
/// for i in 0..720 {
///     let truth = i as f64 * 0.5;
///     cal.add_sample(truth - 3.0 + 2.0 * truth.to_radians().sin(), truth)?;
/// }
/// assert_eq!(cal.train()?.model, ModelKind::Network);
/// # Ok::<(), magcal::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The default: the samples choose. A window whose referenced samples
    /// all carry the magnetometer field
    /// ([`add_mag_sample`](crate::Calibrator::add_mag_sample),
    /// [`add_field_sample`](crate::Calibrator::add_field_sample)) trains
    /// [`ModelKind::Field`]; any other trains [`ModelKind::Network`]. The
    /// report says which.
    Auto,
    /// A logsig network on `(cos h, sin h)`, robust and regularised: the
    /// paper's method, improved.
    Network,
    /// A harmonic (Fourier) series of order `harmonic_order`: the classical
    /// deviation card. Order 2 without the robust loss is Bowditch's
    /// five-coefficient "swinging" model. Needs fewer samples.
    Harmonic,
    /// The paper's literal network: scalar heading in, scalar heading out.
    /// With `robust: false` and `weight_decay: 0` it is the paper's method,
    /// seam at 0/360 included; for comparison, not for use.
    PaperNetwork,
    /// Hard and soft iron fitted to the levelled magnetometer field against
    /// the reference heading, then the default network on what that fit
    /// leaves over. Needs samples added with
    /// [`add_mag_sample`](crate::Calibrator::add_mag_sample), and corrects
    /// readings with [`correct_mag`](crate::Calibrator::correct_mag). Works
    /// where the hard iron is stronger than the Earth's field.
    Field,
    /// The field model's hard and soft iron alone, without the network: the
    /// classical magnetometer calibration, for comparison or few samples.
    HardSoftIron,
}

impl ModelKind {
    /// Whether a configuration of this kind can train a model of `kind`:
    /// itself; for `Auto`, the kinds the samples choose between; for the
    /// field models, the linear fit alone that reference-free training
    /// gives (reported as `HardSoftIron`).
    pub(crate) fn trains(self, kind: ModelKind) -> bool {
        use ModelKind::*;
        self == kind
            || matches!(
                (self, kind),
                (Auto, Network | Field | HardSoftIron) | (Field, HardSoftIron)
            )
    }
}

/// How a [`Calibrator`](crate::Calibrator) samples, trains and refuses.
///
/// Start from [`Config::default`] and change what you need; [`Config::validate`]
/// says what is out of range.
///
/// ```
/// use magcal::{Calibrator, Config, ModelKind};
///
/// let config = Config {
///     model: ModelKind::Harmonic, // the classical deviation card
///     retrain_every: 60,          // train within every 60th add
///     ..Config::default()
/// };
/// config.validate()?;
/// assert_eq!(config.min_samples(), 9); // 2 x order 4 + 1
/// let cal = Calibrator::new(config)?;
/// assert_eq!(cal.config().retrain_every, 60);
/// # Ok::<(), magcal::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Hidden logsig neurons, 1..=64 (the paper: 12).
    pub hidden_neurons: u32,
    /// Seed of the training restarts: same samples and seed, same model.
    pub seed: u64,
    /// Sample window, 1..=10,000,000; the oldest sample is dropped when full.
    pub max_samples: u32,
    /// Seeded training restarts, 1..=64 (default 2); the best penalised loss
    /// wins. A third restart changes no figure of `examples/paper_tables`.
    pub restarts: u32,
    /// Levenberg-Marquardt iterations per restart and reweighting round, 1..=10,000.
    pub max_iterations: u32,
    /// Weight decay, finite and >= 0: larger is smoother.
    pub weight_decay: f64,
    /// Largest gap between reference headings that training will bridge,
    /// degrees, in (0, 180].
    pub max_gap_deg: f64,
    /// Robust (Tukey) loss that rejects disturbed samples; false gives plain
    /// least squares, as in the paper.
    pub robust: bool,
    /// The model to train.
    pub model: ModelKind,
    /// Order of the harmonic model, 1..=32 (used by [`ModelKind::Harmonic`]).
    pub harmonic_order: u32,
    /// Self-scheduled retraining, 0..=10,000,000 samples; 0 (the default)
    /// is off. Otherwise every `retrain_every`-th sample added since the
    /// last training (called or scheduled) or since the window was cleared
    /// trains the calibrator within that add, as [`Calibrator::train`]
    /// would. The add itself succeeds and keeps its sample whatever the
    /// training does; a refused training keeps the previous model, and
    /// its error is [`Calibrator::last_training_error`]. The add that
    /// trains takes as long as a training.
    ///
    /// [`Calibrator::train`]: crate::Calibrator::train
    /// [`Calibrator::last_training_error`]: crate::Calibrator::last_training_error
    #[serde(default)]
    pub retrain_every: u32,
    /// Start each training's network from the model in use, where it is of
    /// the same kind and size, instead of the seeded restarts: a refit of a
    /// window that moved by a few samples (online refits,
    /// [`Config::retrain_every`]) is a few steps from its optimum. The
    /// model then depends on the trainings before it as well as on the
    /// samples and seed (the same sequence of adds and trainings gives the
    /// same models). Off by default: every training from scratch.
    #[serde(default)]
    pub warm_start: bool,
    /// Samples carrying the magnetometer field that the window lets go are
    /// kept, up to this many in each 10-degree sector of heading, and
    /// training sees a sector's kept samples where the window itself holds
    /// fewer than that there: a turn made long ago still anchors the field
    /// fit while the newest samples dominate where they exist. A found
    /// signature change drops them. 0..=100,000; 0 is off (the newest
    /// `max_samples` alone).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub keep_per_sector: u32,
    /// Runs the trainings [`Config::retrain_every`] schedules on a thread
    /// the calibrator owns instead of within the add, so that an add
    /// returns at once ([`SharedCalibrator`], and the C API, C++ and
    /// Python, which are built on it). The add that completes the count
    /// marks a refit due (no system call: the thread, idle, looks every
    /// 5 ms, and after each refit); samples added during a training go to the
    /// window for the next one, and a count completed during a training
    /// starts the next training as soon as it ends. Needs `retrain_every`.
    /// A plain [`Calibrator`] has no thread and trains within the add, as
    /// without this setting. Off by default.
    ///
    /// [`SharedCalibrator`]: crate::SharedCalibrator
    /// [`Calibrator`]: crate::Calibrator
    #[serde(default, skip_serializing_if = "is_false")]
    pub retrain_in_background: bool,
    /// Auxiliary inputs each field sample carries, 0..=4 (0, the default):
    /// battery current, throttle, a relay's state, any quantity that an
    /// interfering field at the magnetometer is linear in (a drone's
    /// motors, an electric car's traction current, switched loads). With
    /// them, samples are added with
    /// [`add_mag_sample_aux`](crate::Calibrator::add_mag_sample_aux) or
    /// [`add_field_sample_aux`](crate::Calibrator::add_field_sample_aux)
    /// and corrected with
    /// [`correct_mag_aux`](crate::Calibrator::correct_mag_aux), the values
    /// given again; the field model fits a 3-D offset per unit of each,
    /// jointly with hard and soft iron (docs/currents.md). Field models
    /// only.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub aux_inputs: u32,
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

/// Most hidden neurons a network may have.
pub(crate) const MAX_HIDDEN_NEURONS: u32 = 64;
/// Highest order of the harmonic model.
pub(crate) const MAX_HARMONIC_ORDER: u32 = 32;

/// Longest self-scheduled retraining period, samples: as long as the
/// longest window.
pub(crate) const MAX_RETRAIN_EVERY: u32 = 10_000_000;

/// Most samples kept per sector of heading ([`Config::keep_per_sector`]).
pub(crate) const MAX_KEEP_PER_SECTOR: u32 = 100_000;

/// Most auxiliary inputs a field sample may carry ([`Config::aux_inputs`]).
pub(crate) const MAX_AUX_INPUTS: u32 = 4;

/// Default seed: the bytes of "magcal".
pub const DEFAULT_SEED: u64 = 0x6d61_6763_616c;

impl Default for Config {
    fn default() -> Self {
        Config {
            hidden_neurons: 12,
            seed: DEFAULT_SEED,
            max_samples: 10_000,
            restarts: 2,
            max_iterations: 100,
            weight_decay: 1.0,
            max_gap_deg: 45.0,
            robust: true,
            model: ModelKind::Auto,
            harmonic_order: 4,
            retrain_every: 0,
            warm_start: false,
            keep_per_sector: 0,
            retrain_in_background: false,
            aux_inputs: 0,
        }
    }
}

impl Config {
    /// Checks every field against its range.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |m: String| Err(Error::InvalidArgument(m));
        if !(1..=MAX_HIDDEN_NEURONS).contains(&self.hidden_neurons) {
            return bad(format!(
                "hidden_neurons must be 1..={MAX_HIDDEN_NEURONS}, got {}",
                self.hidden_neurons
            ));
        }
        if !(1..=10_000_000).contains(&self.max_samples) {
            return bad(format!(
                "max_samples must be 1..=10000000, got {}",
                self.max_samples
            ));
        }
        if !(1..=64).contains(&self.restarts) {
            return bad(format!("restarts must be 1..=64, got {}", self.restarts));
        }
        if !(1..=10_000).contains(&self.max_iterations) {
            return bad(format!(
                "max_iterations must be 1..=10000, got {}",
                self.max_iterations
            ));
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad(format!(
                "weight_decay must be finite and >= 0, got {}",
                self.weight_decay
            ));
        }
        if !(self.max_gap_deg.is_finite() && self.max_gap_deg > 0.0 && self.max_gap_deg <= 180.0) {
            return bad(format!(
                "max_gap_deg must be in (0, 180], got {}",
                self.max_gap_deg
            ));
        }
        if !(1..=MAX_HARMONIC_ORDER).contains(&self.harmonic_order) {
            return bad(format!(
                "harmonic_order must be 1..={MAX_HARMONIC_ORDER}, got {}",
                self.harmonic_order
            ));
        }
        if self.keep_per_sector > MAX_KEEP_PER_SECTOR {
            return bad(format!(
                "keep_per_sector must be 0 (off) or up to {MAX_KEEP_PER_SECTOR}, got {}",
                self.keep_per_sector
            ));
        }
        if self.aux_inputs > MAX_AUX_INPUTS {
            return bad(format!(
                "aux_inputs must be 0 to {MAX_AUX_INPUTS}, got {}",
                self.aux_inputs
            ));
        }
        if self.aux_inputs > 0
            && !matches!(
                self.model,
                ModelKind::Auto | ModelKind::Field | ModelKind::HardSoftIron
            )
        {
            return bad(format!(
                "aux_inputs ({}) needs a field model (Auto, Field or HardSoftIron): a heading \
                 model sees the compass heading alone",
                self.aux_inputs
            ));
        }
        if self.retrain_every > MAX_RETRAIN_EVERY {
            return bad(format!(
                "retrain_every must be 0 (off) or up to {MAX_RETRAIN_EVERY} samples, got {}",
                self.retrain_every
            ));
        }
        if self.retrain_in_background && self.retrain_every == 0 {
            return bad(
                "retrain_in_background needs retrain_every (the samples between refits)".into(),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_ranges_are_checked() {
        assert!(Config::default().validate().is_ok());
        let cases: [fn(&mut Config); 16] = [
            |c| c.harmonic_order = 0,
            |c| c.harmonic_order = 33,
            |c| c.hidden_neurons = 0,
            |c| c.hidden_neurons = 65,
            |c| c.max_samples = 0,
            |c| c.restarts = 0,
            |c| c.max_iterations = 0,
            |c| c.weight_decay = f64::NAN,
            |c| c.weight_decay = -1.0,
            |c| c.max_gap_deg = 0.0,
            |c| c.max_gap_deg = 181.0,
            |c| c.retrain_every = 10_000_001,
            |c| c.keep_per_sector = 100_001,
            |c| c.retrain_in_background = true,
            |c| c.aux_inputs = 5,
            |c| {
                c.aux_inputs = 1;
                c.model = ModelKind::Network;
            },
        ];
        for set in cases {
            let mut c = Config::default();
            set(&mut c);
            assert!(
                matches!(c.validate(), Err(Error::InvalidArgument(_))),
                "{c:?}"
            );
        }
    }
}
