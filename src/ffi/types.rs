//! The C views of [`Config`] and [`TrainReport`], their conversions, and
//! the rule that lets both structs grow.
//!
//! Both start with `size_t struct_size` and end with reserved space:
//! - New fields take reserved space first, so `sizeof` stays the same and
//!   `magcal_config_default()`, which returns the struct by value, stays
//!   safe across library versions. A new field's zero means "the default",
//!   so an older program, whose reserved space is zero, gets the defaults.
//! - A program that sets a field this library does not know (non-zero
//!   reserved space, or bytes past this library's struct) gets
//!   `MAGCAL_STATUS_INVALID_ARGUMENT` saying so, never a silently ignored
//!   setting.
//! - Once reserved space runs out the struct grows; `struct_size` then
//!   tells the library how much of it the caller has. A smaller (older)
//!   struct is read as far as it goes, the rest taken as defaults.
//! - The library writes a report only as far as the caller's
//!   `struct_size`, zeroes any part of it this library does not know, and
//!   sets `struct_size` to the bytes it filled.

use std::mem::{offset_of, size_of};

use super::guard::Failure;
use crate::config::{Config, ModelKind, MAX_AUX_INPUTS, MAX_KEEP_PER_SECTOR, MAX_RETRAIN_EVERY};
use crate::error::Error;
use crate::field::FieldVariant;
use crate::report::{AuxState, TrainReport};

/// Calibrator settings. Always start from `magcal_config_default()`, which
/// sets `struct_size` and zeroes `reserved`, and change the fields you need.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagcalConfig {
    /// `sizeof(MagcalConfig)` as the caller's header defines it (set by
    /// `magcal_config_default()`).
    pub struct_size: usize,
    /// Hidden logsig neurons, 1..=64 (default 12, as in the paper).
    pub hidden_neurons: u32,
    /// Seed of the training restarts: same samples and seed, same model.
    pub seed: u64,
    /// Sample window, 1..=10000000 (default 10000); the oldest is dropped.
    pub max_samples: u32,
    /// Seeded training restarts, 1..=64 (default 2).
    pub restarts: u32,
    /// Levenberg-Marquardt iterations per restart and round, 1..=10000 (default 100).
    pub max_iterations: u32,
    /// Weight decay, finite and >= 0 (default 1): larger is smoother.
    pub weight_decay: f64,
    /// Largest gap between reference headings training will bridge,
    /// degrees in (0, 180] (default 45).
    pub max_gap_deg: f64,
    /// 1: robust loss that rejects disturbed samples (default); 0: plain
    /// least squares as in the paper. Other values are invalid.
    pub robust: u32,
    /// The model: `MAGCAL_MODEL_AUTO` (default: the field model for field
    /// samples, else the network), `MAGCAL_MODEL_NETWORK`,
    /// `MAGCAL_MODEL_HARMONIC`, `MAGCAL_MODEL_PAPER_NETWORK`,
    /// `MAGCAL_MODEL_FIELD` or `MAGCAL_MODEL_HARD_SOFT_IRON`. Other values
    /// are invalid.
    pub model: u32,
    /// Order of the harmonic model, 1..=32 (default 4).
    pub harmonic_order: u32,
    /// Self-scheduled retraining, 0..=10000000 samples; 0 (the default) is
    /// off. Otherwise every `retrain_every`-th sample added since the last
    /// training (called or scheduled) or `magcal_clear_samples` trains the
    /// calibrator within that add, as `magcal_train` would. The add still
    /// returns `MAGCAL_STATUS_OK` and keeps its sample whatever the
    /// training does; a refused training keeps the previous model, and
    /// `magcal_last_training` gives its status and message. The add that
    /// trains takes as long as a training, unless `retrain_in_background`
    /// moves it to the library's thread.
    pub retrain_every: u64,
    /// 1: start each training's network from the model in use (same kind
    /// and size) instead of the seeded restarts, for online refits; the
    /// model then depends on the trainings before it as well as on the
    /// samples and seed. 0 (the default): every training from scratch.
    /// Other values are invalid.
    pub warm_start: u32,
    /// 1: the trainings `retrain_every` schedules run on a thread the
    /// library owns (one per handle, started by `magcal_new`/`magcal_load`
    /// and joined by `magcal_free`) instead of within the add, so that an
    /// add returns at once; the add that completes the count marks a
    /// refit due (no system call: the thread, idle, looks every 5 ms), and
    /// a count completed during a refit starts the next as soon as it ends. `magcal_last_training` tells each refit's outcome.
    /// Needs `retrain_every`. 0 (the default): within the add. Other
    /// values are invalid. (Took the place of 0.2.0's `reserved_pad`.)
    pub retrain_in_background: u32,
    /// Field samples (`magcal_add_mag_sample`, `magcal_add_field_sample`)
    /// that the window of `max_samples` lets go are kept, up to this many in
    /// each 10-degree sector of heading, and a training sees a sector's kept
    /// samples where the window holds fewer than that there: a turn made
    /// long ago still anchors a field fit after a long straight, and the
    /// newest samples dominate where they exist. A signature change that
    /// training finds drops them. 0..=100000; 0 (the default) is off.
    /// (Took the first of 0.2.0's `reserved`.)
    pub keep_per_sector: u64,
    /// Auxiliary inputs each field sample carries, 0..=4 (0, the default):
    /// battery current, throttle, a relay's state, any quantity that an
    /// interfering field at the magnetometer is linear in. With them,
    /// samples are added with `magcal_add_mag_sample_aux` and
    /// `magcal_add_field_sample_aux` (and their batch forms) and corrected
    /// with `magcal_correct_mag_aux` (and its batch and accuracy forms),
    /// each given exactly this many values; the field model fits a 3-D
    /// offset per unit of each, jointly with hard and soft iron. Field
    /// models only (`MAGCAL_MODEL_AUTO`, `_FIELD`, `_HARD_SOFT_IRON`).
    /// (Took the second of 0.2.0's `reserved`.)
    pub aux_inputs: u64,
    /// Space for fields of later versions: must be zero.
    pub reserved: [u64; 12],
}

/// A robust, regularised logsig network on (cos h, sin h): the paper's
/// method, improved.
pub const MAGCAL_MODEL_NETWORK: u32 = 0;
/// A harmonic series of order `harmonic_order`, the classical deviation
/// card; order 2 with `robust = 0` is Bowditch's five-coefficient model.
/// Needs fewer samples than the network.
pub const MAGCAL_MODEL_HARMONIC: u32 = 1;
/// The paper's literal network (scalar heading in, scalar heading out); with
/// `robust = 0` and `weight_decay = 0` it is the paper's method, seam at
/// 0/360 included. For comparison, not for use.
pub const MAGCAL_MODEL_PAPER_NETWORK: u32 = 2;

/// Hard and soft iron fitted to the levelled magnetometer field against
/// the reference heading, then the default network on what that fit leaves
/// over. Needs samples from `magcal_add_mag_sample`; corrects readings with
/// `magcal_correct_mag`. Works where the hard iron is stronger than the
/// Earth's field.
pub const MAGCAL_MODEL_FIELD: u32 = 3;
/// The field model's hard and soft iron alone, without the network; also
/// what a field model reports when it was fitted without reference
/// headings (`magcal_add_field_sample`).
pub const MAGCAL_MODEL_HARD_SOFT_IRON: u32 = 4;
/// The default: the samples choose. A window whose samples all carry the
/// magnetometer field (`magcal_add_mag_sample`, `magcal_add_field_sample`)
/// trains `MAGCAL_MODEL_FIELD`; any other `MAGCAL_MODEL_NETWORK`. The
/// report's `model` says which.
pub const MAGCAL_MODEL_AUTO: u32 = 5;

/// `MagcalReport.field_variant` of a heading model.
pub const MAGCAL_FIELD_NONE: u32 = 0;
/// The levelled field of a vehicle that stays level.
pub const MAGCAL_FIELD_LEVELLED: u32 = 1;
/// The levelled field with tilt terms: a vehicle tilting by a few degrees.
pub const MAGCAL_FIELD_LEVELLED_TILT: u32 = 2;
/// The body-frame field in 3-D: attitudes that vary widely.
pub const MAGCAL_FIELD_BODY: u32 = 3;

/// The C code of each model kind.
const MODEL_CODES: [(ModelKind, u32); 6] = [
    (ModelKind::Auto, MAGCAL_MODEL_AUTO),
    (ModelKind::Network, MAGCAL_MODEL_NETWORK),
    (ModelKind::Harmonic, MAGCAL_MODEL_HARMONIC),
    (ModelKind::PaperNetwork, MAGCAL_MODEL_PAPER_NETWORK),
    (ModelKind::Field, MAGCAL_MODEL_FIELD),
    (ModelKind::HardSoftIron, MAGCAL_MODEL_HARD_SOFT_IRON),
];

/// The smallest `struct_size` any version accepts: the fields of 0.2.0,
/// without the reserved space (which began where `retrain_every` is).
const CONFIG_MIN_SIZE: usize = offset_of!(MagcalConfig, retrain_every);
/// The smallest report any version fills: the fields of 0.2.0.
const REPORT_MIN_SIZE: usize = offset_of!(MagcalReport, aux_inputs);
// New fields take reserved space; the report's auxiliary inputs outgrew
// it (0.2.0's was 336 bytes, its reserved space from `aux_inputs` on).
const _: () = assert!(size_of::<MagcalReport>() == 512);
const _: () = assert!(offset_of!(MagcalReport, aux_inputs) == 336 - 72);
const _: () = assert!(size_of::<MagcalConfig>() == 200);
/// A `struct_size` beyond this is taken for an uninitialised field.
const MAX_STRUCT_SIZE: usize = 4096;

impl From<&Config> for MagcalConfig {
    fn from(c: &Config) -> Self {
        MagcalConfig {
            struct_size: size_of::<MagcalConfig>(),
            hidden_neurons: c.hidden_neurons,
            seed: c.seed,
            max_samples: c.max_samples,
            restarts: c.restarts,
            max_iterations: c.max_iterations,
            weight_decay: c.weight_decay,
            max_gap_deg: c.max_gap_deg,
            robust: c.robust as u32,
            model: model_code(c.model),
            harmonic_order: c.harmonic_order,
            retrain_every: u64::from(c.retrain_every),
            warm_start: c.warm_start as u32,
            retrain_in_background: c.retrain_in_background as u32,
            keep_per_sector: u64::from(c.keep_per_sector),
            aux_inputs: u64::from(c.aux_inputs),
            reserved: [0; 12],
        }
    }
}

impl TryFrom<&MagcalConfig> for Config {
    type Error = Error;

    fn try_from(c: &MagcalConfig) -> Result<Self, Error> {
        if c.reserved.iter().any(|&r| r != 0) {
            return Err(unknown_fields("MagcalConfig"));
        }
        let warm_start = match c.warm_start {
            0 => false,
            1 => true,
            v => {
                return Err(Error::InvalidArgument(format!(
                    "warm_start must be 0 or 1, got {v}"
                )))
            }
        };
        let retrain_in_background = match c.retrain_in_background {
            0 => false,
            1 => true,
            v => {
                return Err(Error::InvalidArgument(format!(
                    "retrain_in_background must be 0 or 1, got {v}"
                )))
            }
        };
        let robust = match c.robust {
            0 => false,
            1 => true,
            v => {
                return Err(Error::InvalidArgument(format!(
                    "robust must be 0 or 1, got {v}"
                )))
            }
        };
        let model = MODEL_CODES
            .iter()
            .find(|(_, code)| *code == c.model)
            .map(|(k, _)| *k)
            .ok_or_else(|| {
                Error::InvalidArgument(format!(
                    "model must be one of the MAGCAL_MODEL_* codes 0..={}, got {}",
                    MODEL_CODES.len() - 1,
                    c.model
                ))
            })?;
        let retrain_every = u32::try_from(c.retrain_every)
            .ok()
            .filter(|&n| n <= MAX_RETRAIN_EVERY)
            .ok_or_else(|| {
                Error::InvalidArgument(format!(
                    "retrain_every must be 0 (off) or up to {MAX_RETRAIN_EVERY} samples, got {}",
                    c.retrain_every
                ))
            })?;
        let config = Config {
            hidden_neurons: c.hidden_neurons,
            seed: c.seed,
            max_samples: c.max_samples,
            restarts: c.restarts,
            max_iterations: c.max_iterations,
            weight_decay: c.weight_decay,
            max_gap_deg: c.max_gap_deg,
            robust,
            model,
            harmonic_order: c.harmonic_order,
            retrain_every,
            warm_start,
            retrain_in_background,
            keep_per_sector: u32::try_from(c.keep_per_sector)
                .ok()
                .filter(|&n| n <= MAX_KEEP_PER_SECTOR)
                .ok_or_else(|| {
                    Error::InvalidArgument(format!(
                        "keep_per_sector must be 0 (off) or up to {MAX_KEEP_PER_SECTOR}, got {}",
                        c.keep_per_sector
                    ))
                })?,
            aux_inputs: u32::try_from(c.aux_inputs)
                .ok()
                .filter(|&n| n <= MAX_AUX_INPUTS)
                .ok_or_else(|| {
                    Error::InvalidArgument(format!(
                        "aux_inputs must be 0 to {MAX_AUX_INPUTS}, got {}",
                        c.aux_inputs
                    ))
                })?,
        };
        config.validate()?;
        Ok(config)
    }
}

fn model_code(kind: ModelKind) -> u32 {
    MODEL_CODES
        .iter()
        .find(|(k, _)| *k == kind)
        .map_or(MAGCAL_MODEL_NETWORK, |(_, code)| *code)
}

fn unknown_fields(what: &str) -> Error {
    Error::InvalidArgument(format!(
        "this {what} sets fields that magcal {} does not know (non-zero reserved space or \
         bytes past its struct): the program was built against a newer magcal.h; link the \
         newer library",
        crate::VERSION
    ))
}

/// Checks a caller's `struct_size` of a struct whose smallest size is `min`.
fn check_struct_size(what: &str, size: usize, min: usize) -> Result<(), Failure> {
    if (min..=MAX_STRUCT_SIZE).contains(&size) {
        Ok(())
    } else {
        Err(Error::InvalidArgument(format!(
            "{what}.struct_size is {size}, expected sizeof({what}) ({} in magcal {}): start \
             from magcal_config_default() or MAGCAL_REPORT_INIT",
            if what == "MagcalConfig" {
                size_of::<MagcalConfig>()
            } else {
                size_of::<MagcalReport>()
            },
            crate::VERSION
        ))
        .into())
    }
}

/// Reads a caller's configuration, honouring its `struct_size`.
///
/// # Safety
/// `ptr` must point to a readable `size_t` and, if that holds a size
/// accepted here, to that many readable bytes.
pub(crate) unsafe fn read_config(ptr: *const MagcalConfig) -> Result<Config, Failure> {
    // SAFETY: the caller guarantees the leading size_t is readable;
    // read_unaligned takes no alignment for granted.
    let size = unsafe { ptr.cast::<usize>().read_unaligned() };
    check_struct_size("MagcalConfig", size, CONFIG_MIN_SIZE)?;
    let ours = size_of::<MagcalConfig>();
    let mut config = MagcalConfig::from(&Config::default());
    // SAFETY: `size` bytes are readable (the caller's promise for an
    // accepted size), and `config` is a distinct local of `ours` bytes; only
    // the smaller of the two is copied.
    unsafe {
        std::ptr::copy_nonoverlapping(
            ptr.cast::<u8>(),
            (&mut config as *mut MagcalConfig).cast::<u8>(),
            size.min(ours),
        )
    };
    if size > ours {
        // SAFETY: bytes `ours..size` are within the caller's `size` bytes.
        let tail = unsafe { std::slice::from_raw_parts(ptr.cast::<u8>().add(ours), size - ours) };
        if tail.iter().any(|&b| b != 0) {
            return Err(unknown_fields("MagcalConfig").into());
        }
    }
    Ok(Config::try_from(&config)?)
}

/// Summary of a successful training. Set `struct_size` before a call fills
/// it: `MagcalReport report = MAGCAL_REPORT_INIT;`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagcalReport {
    /// In: `sizeof(MagcalReport)` as the caller's header defines it. Out:
    /// the bytes this library filled (less, for an older library).
    pub struct_size: usize,
    /// Samples in the window that training saw.
    pub samples_used: u32,
    /// Samples given zero weight as disturbances.
    pub samples_rejected: u32,
    /// Levenberg-Marquardt iterations over all restarts and rounds.
    pub iterations: u32,
    /// RMS residual over the samples kept, degrees.
    pub train_rms_deg: f64,
    /// Largest gap between reference headings (a reference-free field
    /// model: between its own headings), degrees.
    pub max_gap_deg: f64,
    /// Robust estimate of the heading noise, degrees.
    pub noise_deg: f64,
    /// Constant part of the correction (declination plus mounting offset),
    /// degrees in [-180, 180).
    pub offset_deg: f64,
    /// Out-of-sample error estimate, degrees: the RMS error to expect from
    /// corrected headings as noisy as the training data, the larger of
    /// cross-validation over heading sectors (every sector weighing alike)
    /// and over time (fifths of the window in time order; real errors come
    /// in stretches). Rejected samples are not scored. A field model fitted
    /// without reference headings gives its error against the referenced
    /// samples, or with none the heading error its field residual implies.
    pub cv_rms_deg: f64,
    /// RMS of (reference - compass) over the samples kept: the compass with
    /// no calibration, to set `cv_rms_deg` against.
    pub uncalibrated_rms_deg: f64,
    /// Samples the full window dropped (oldest first) since the previous
    /// successful training: data that training never saw.
    pub samples_dropped: u32,
    /// The model kind trained (`MAGCAL_MODEL_*`).
    pub model: u32,
    /// Field models: the form fitted, from how much the samples' attitude
    /// varied (`MAGCAL_FIELD_*`); `MAGCAL_FIELD_NONE` for heading models.
    pub field_variant: u32,
    /// Field models: soft iron, 3x3 row-major. `MAGCAL_FIELD_BODY`: `S` of
    /// `m = S R^T n + b`, normalised to determinant 1. Levelled forms: `P`
    /// of `m_h = P u(psi) + q + K t` (soft iron and scale factors, with
    /// declination and the mounting yaw folded in) in the top-left 2x2.
    pub soft_iron: [f64; 9],
    /// Field models: hard iron, magnetometer units. `MAGCAL_FIELD_BODY`:
    /// `b`, 3-D; levelled forms: `q`, the levelled hard iron, and 0.
    pub hard_iron: [f64; 3],
    /// `MAGCAL_FIELD_LEVELLED_TILT`: `K`, 2x2 row-major, columns pitch and
    /// roll (`t = (sin pitch, sin roll)`): how tilt moves the levelled field.
    pub tilt_terms: [f64; 4],
    /// Field models: the horizontal field strength the fit implies.
    pub field_strength: f64,
    /// Field models: RMS distance of the kept samples' levelled field from
    /// the model, magnetometer units.
    pub field_residual: f64,
    /// Field models: the heading error that residual amounts to, degrees.
    pub field_residual_deg: f64,
    /// Field models: how much of the circle (levelled forms: 10-degree
    /// sectors of heading) or of the sphere (`MAGCAL_FIELD_BODY`: 72
    /// equal-area cells of the calibrated field's direction) the kept
    /// samples cover, 0 to 1.
    pub field_coverage: f64,
    /// Field models: 1 when the hard and soft iron were fitted without a
    /// reference heading (`magcal_add_field_sample`): the heading is then
    /// the magnetic heading plus the one offset that referenced samples, if
    /// any, fixed; 0 otherwise.
    pub field_reference_free: u32,
    /// Zero; keeps the reserved space 8-byte aligned.
    pub reserved_pad: u32,
    /// 1 when training found the vehicle's magnetic signature changed (the
    /// newest samples disagreed with the older ones across a wide range of
    /// headings) and fitted the newest regime alone; 0 otherwise.
    pub signature_changed: u32,
    /// With `signature_changed`: the index (oldest first) of the newest
    /// regime's first sample in the window; samples before it are marked
    /// rejected (`magcal_rejected`). 0 otherwise.
    pub signature_change_sample: u32,
    /// Field models with auxiliary inputs (`MagcalConfig.aux_inputs`): how
    /// many; 0 otherwise, and the `aux_` fields below are then zero. (The
    /// `aux_` fields took 0.2.0's reserved space and grew the struct.)
    pub aux_inputs: u32,
    /// Per input: `MAGCAL_AUX_FITTED` (fitted from this training's
    /// samples), `MAGCAL_AUX_KEPT` (not fitted here; the offset an earlier
    /// training or the stationary procedure fitted is kept),
    /// `MAGCAL_AUX_CONSTANT` (never varied in the window: not fitted, 0),
    /// `MAGCAL_AUX_NOT_SEPARABLE` (varied together with the heading: not
    /// fitted) or `MAGCAL_AUX_NEEDS_REFERENCE` (varied, but neither a
    /// reference heading nor the stationary procedure fixed it).
    pub aux_state: [u32; 4],
    /// Zero; keeps the doubles that follow 8-byte aligned.
    pub reserved_pad2: u32,
    /// Per input: the heading error its compensation removes over the
    /// window's samples, degrees RMS.
    pub aux_heading_error_deg: [f64; 4],
    /// Per input: its 3-D field per unit, `[x, y, z]` in the sensor's axes
    /// and unit (row `k` for input `k`), that corrections subtract.
    pub aux_per_unit: [f64; 12],
    /// Per input: its standard deviation over the window's field samples.
    pub aux_spread: [f64; 4],
    /// Space for fields of later versions; this version writes zeros.
    pub reserved: [u64; 8],
}

/// `MagcalReport.aux_state` of an input fitted from this training's samples.
pub const MAGCAL_AUX_FITTED: u32 = 1;
/// `MagcalReport.aux_state` of an input not fitted here whose earlier
/// offset (the stationary procedure's, or the previous model's) is kept.
pub const MAGCAL_AUX_KEPT: u32 = 2;
/// `MagcalReport.aux_state` of an input that never varied in the window:
/// not fitted, offset 0 (its field is part of the hard iron).
pub const MAGCAL_AUX_CONSTANT: u32 = 3;
/// `MagcalReport.aux_state` of an input that varied together with the
/// heading: it cannot be told from the soft and hard iron, and is not fitted.
pub const MAGCAL_AUX_NOT_SEPARABLE: u32 = 4;
/// `MagcalReport.aux_state` of an input that varied where neither a
/// reference heading nor the stationary procedure could fix its offset.
pub const MAGCAL_AUX_NEEDS_REFERENCE: u32 = 5;

/// The C code of an input's state.
fn aux_state_code(state: AuxState) -> u32 {
    match state {
        AuxState::Fitted => MAGCAL_AUX_FITTED,
        AuxState::Kept => MAGCAL_AUX_KEPT,
        AuxState::Constant => MAGCAL_AUX_CONSTANT,
        AuxState::NotSeparable => MAGCAL_AUX_NOT_SEPARABLE,
        AuxState::NeedsReference => MAGCAL_AUX_NEEDS_REFERENCE,
    }
}

impl From<&TrainReport> for MagcalReport {
    fn from(r: &TrainReport) -> Self {
        MagcalReport {
            struct_size: size_of::<MagcalReport>(),
            samples_used: r.samples_used,
            samples_rejected: r.samples_rejected,
            iterations: r.iterations,
            train_rms_deg: r.train_rms_deg,
            max_gap_deg: r.max_gap_deg,
            noise_deg: r.noise_deg,
            offset_deg: r.offset_deg,
            cv_rms_deg: r.cv_rms_deg,
            uncalibrated_rms_deg: r.uncalibrated_rms_deg,
            samples_dropped: r.samples_dropped,
            model: model_code(r.model),
            field_variant: r.field.map_or(MAGCAL_FIELD_NONE, |f| match f.variant {
                FieldVariant::Levelled => MAGCAL_FIELD_LEVELLED,
                FieldVariant::LevelledTilt => MAGCAL_FIELD_LEVELLED_TILT,
                FieldVariant::Body => MAGCAL_FIELD_BODY,
            }),
            soft_iron: r.field.map_or([0.0; 9], |f| f.soft_iron),
            hard_iron: r.field.map_or([0.0; 3], |f| f.hard_iron),
            tilt_terms: r.field.map_or([0.0; 4], |f| f.tilt_terms),
            field_strength: r.field.map_or(0.0, |f| f.field_strength),
            field_residual: r.field.map_or(0.0, |f| f.field_residual),
            field_residual_deg: r.field.map_or(0.0, |f| f.field_residual_deg),
            field_coverage: r.field.map_or(0.0, |f| f.coverage),
            field_reference_free: r.field.map_or(0, |f| u32::from(f.reference_free)),
            reserved_pad: 0,
            signature_changed: u32::from(r.signature_change.is_some()),
            signature_change_sample: r.signature_change.unwrap_or(0),
            aux_inputs: r.aux.len() as u32,
            aux_state: std::array::from_fn(|k| r.aux.get(k).map_or(0, |a| aux_state_code(a.state))),
            reserved_pad2: 0,
            aux_heading_error_deg: std::array::from_fn(|k| {
                r.aux.get(k).map_or(0.0, |a| a.heading_error_deg)
            }),
            aux_per_unit: std::array::from_fn(|i| {
                r.aux.get(i / 3).map_or(0.0, |a| a.per_unit[i % 3])
            }),
            aux_spread: std::array::from_fn(|k| r.aux.get(k).map_or(0.0, |a| a.spread)),
            reserved: [0; 8],
        }
    }
}

/// A caller's report, checked before any work is done, to be written on
/// success.
pub(crate) struct ReportOut {
    ptr: *mut MagcalReport,
    size: usize,
}

impl ReportOut {
    /// Checks the `struct_size` of the report at `ptr` (not NULL).
    ///
    /// # Safety
    /// `ptr` must point to a writable `MagcalReport` of the caller's
    /// `struct_size` bytes, used by no one else during the call.
    pub(crate) unsafe fn new(ptr: *mut MagcalReport) -> Result<Self, Failure> {
        // SAFETY: the caller guarantees the leading size_t is readable.
        let size = unsafe { ptr.cast::<usize>().read_unaligned() };
        check_struct_size("MagcalReport", size, REPORT_MIN_SIZE)?;
        Ok(ReportOut { ptr, size })
    }

    /// Writes `report` as far as the caller's struct goes, zeroes the rest
    /// of it, and sets its `struct_size` to the bytes filled.
    pub(crate) fn write(self, report: &TrainReport) {
        let ours = size_of::<MagcalReport>();
        let filled = self.size.min(ours);
        let mut value = MagcalReport::from(report);
        value.struct_size = filled;
        let dst = self.ptr.cast::<u8>();
        // SAFETY: the caller's struct has `self.size` writable bytes (the
        // promise of `new`); `value` is a distinct local of `ours` bytes and
        // only `filled <= min(self.size, ours)` of them are copied.
        unsafe {
            std::ptr::copy_nonoverlapping((&value as *const MagcalReport).cast::<u8>(), dst, filled)
        };
        if self.size > ours {
            // SAFETY: bytes `ours..self.size` are within the caller's struct.
            unsafe { std::ptr::write_bytes(dst.add(ours), 0, self.size - ours) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_model_kind_has_a_code_and_back() {
        for kind in [
            ModelKind::Auto,
            ModelKind::Network,
            ModelKind::Harmonic,
            ModelKind::PaperNetwork,
            ModelKind::Field,
            ModelKind::HardSoftIron,
        ] {
            let c = Config {
                model: kind,
                ..Config::default()
            };
            let back = Config::try_from(&MagcalConfig::from(&c)).unwrap();
            assert_eq!(back, c);
        }
    }
}
