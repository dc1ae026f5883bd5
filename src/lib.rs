//! magcal: magnetic compass calibration, from the paper's neural network to
//! a hard- and soft-iron field model, with online refits and an accuracy for
//! every heading.
//!
//! Hard- and soft-iron errors, scale factors and declination bend a compass
//! heading into a smooth nonlinear function of the true heading (Wang & Gao,
//! *Meas. Sci. Technol.* 17 (2006) 153). While a reference heading is at hand
//! (GNSS course, an INS), a [`Calibrator`] collects samples and trains on
//! them; afterwards it corrects every reading on its own. No declination,
//! bias or scale factor is asked of the user.
//!
//! # The common case: a car with a magnetometer and GNSS course
//!
//! ```
//! use magcal::{Calibrator, Config, FieldVariant, ModelKind};
//!
//! // Stands in for your sensor: a level car, its magnetometer (x forward,
//! // y right, z down, uT) with a hard iron 1.5 times the Earth's
//! // horizontal field and some soft iron, at a given true heading.
//! let reading = |heading_deg: f64, noise: f64| {
//!     let m = (heading_deg + 14.0).to_radians(); // declination -14 deg
//!     let (north, east) = (20.0 * m.cos(), -20.0 * m.sin());
//!     [1.10 * north + 0.05 * east + 25.0 + noise, 0.05 * north + 0.95 * east - 18.0, 55.0]
//! };
//! let mut cal = Calibrator::new(Config::default())?; // ModelKind::Auto
//! for i in 0..720 {
//!     let course = (i % 360) as f64; // while the GNSS course is good
//!     let noise = ((i * 37) % 11) as f64 * 0.04 - 0.2;
//!     cal.add_mag_sample(reading(course, noise), 0.0, 0.0, course)?; // roll, pitch 0
//! }
//! let report = cal.train()?;
//! assert_eq!(report.model, ModelKind::Field); // field samples: the field model
//! assert_eq!(report.field.unwrap().variant, FieldVariant::Levelled);
//! // Afterwards, on its own: a reading's true heading and its accuracy.
//! let (heading, accuracy) = cal.correct_mag_with_accuracy(reading(123.0, 0.0), 0.0, 0.0)?;
//! assert!((heading - 123.0).abs() < 0.5, "{heading}");
//! assert!(accuracy > 0.0 && accuracy < 1.0, "{accuracy}");
//! # Ok::<(), magcal::Error>(())
//! ```
//!
//! # What is here
//!
//! - [`Calibrator`]: the sample window ([`Calibrator::add_sample`] for a
//!   compass heading, [`Calibrator::add_mag_sample`] for a magnetometer
//!   reading with roll and pitch, [`Calibrator::add_field_sample`] for one
//!   without a reference), [`Calibrator::train`], the corrections
//!   ([`Calibrator::correct`], [`Calibrator::correct_mag`], their batch and
//!   `_with_accuracy` forms) and the model file ([`Calibrator::save`],
//!   [`Calibrator::load`], [`Calibrator::to_bytes`]).
//! - [`Config`] and [`ModelKind`]: the heading network (the paper's method,
//!   robust: the heading as `(cos, sin)` so that 0/360 is no seam,
//!   disturbed samples rejected by a consensus of the physical
//!   hard/soft-iron model, Tukey weights and a scan for stretches offset
//!   alike, weight decay, sparse headings weighed as much as dense ones), a
//!   harmonic series, the paper's literal network, and the field models,
//!   which calibrate the magnetometer vector itself (needed where the hard
//!   iron outweighs the Earth's field, as in most cars; without a reference
//!   they fit the shape the readings trace, to magnetic heading).
//!   [`ModelKind::Auto`], the default, lets the samples choose.
//! - Training refuses, with a reason ([`Error::InsufficientData`]), what
//!   cannot give a good calibration: too few samples, a coverage gap, a
//!   compass that turns the wrong way, a hard iron stronger than the field
//!   for a heading model, a magnetic signature that changed and does not
//!   calibrate yet.
//! - [`TrainReport`] (with [`FieldCalibration`] for field models): the
//!   cross-validated error `cv_rms_deg`, the samples rejected, a signature
//!   change found.
//! - Staying calibrated: [`Config::retrain_every`] trains within the adds
//!   (or, with [`Config::retrain_in_background`], on a thread of its own),
//!   [`SharedCalibrator`] trains on one thread while others correct,
//!   [`Config::warm_start`] starts each refit from the model in use,
//!   [`Config::keep_per_sector`] keeps old turns by heading, and a changed
//!   magnetic signature is followed (the newest regime fitted alone).
//! - The heading maths of the paper's eq. (1) and (2), z down:
//!   [`compass_heading`], [`level`], [`heading_of`]; angles: [`wrap_360`],
//!   [`wrap_180`].
//! - [`sim`]: the paper's simulation protocol and a vehicle's magnetometer,
//!   for tests, examples and benchmarks; it is not part of calibrating and
//!   may change between minor versions.
//!
//! The C ABI over this API lives in `ffi` (with the `capi` feature); its
//! header is `include/magcal.h`, with a C++ wrapper and a Python binding
//! over it. The user guide, one page per question (models, sensor frames,
//! the field model, online refits and training beside corrections
//! ([`SharedCalibrator`]), accuracy, the C API, performance), is in
//! the repository's [`docs/`](https://github.com/magcal/magcal/tree/main/docs).
#![deny(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]
// Numerical loops index several arrays by the same sample or weight index,
// as the equations do; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

mod accuracy;
mod angle;
mod calibrator;
mod compensation;
mod config;
mod coverage;
mod cpu;
mod cross_validation;
mod error;
#[cfg(feature = "capi")]
pub mod ffi;
mod field;
mod fitted;
mod gates;
mod heading;
mod iron;
mod model_file;
mod models;
mod pipeline;
mod report;
mod reserve;
mod rng;
mod robust;
mod samples;
mod shared;
pub mod sim;
mod solve;
mod trained;
mod unreferenced;

pub use angle::{wrap_180, wrap_360};
pub use calibrator::Calibrator;
pub use config::{Config, ModelKind, DEFAULT_SEED};
pub use error::Error;
pub use field::{FieldCalibration, FieldVariant};
pub use heading::{compass_heading, heading_of, level, LevelledField};
pub use models::Correction;
pub use report::{AuxCalibration, AuxState, TrainReport};
/// A magnetometer reading as a sample keeps it (`Sample::field`):
///
/// ```
/// use magcal::{Calibrator, Config};
///
/// let mut cal = Calibrator::new(Config::default())?;
/// // Facing magnetic east, the right side 30 degrees down.
/// let (h, v, r) = (20.0_f64, 45.0_f64, 30f64.to_radians());
/// let mag = [0.0, -h * r.cos() + v * r.sin(), h * r.sin() + v * r.cos()];
/// cal.add_field_sample(mag, 30.0, 0.0)?; // no reference heading
/// let reading = cal.samples().next().unwrap().field.expect("a field sample");
/// assert_eq!((reading.mag, reading.roll_deg, reading.pitch_deg), (mag, 30.0, 0.0));
/// // Levelled (eq. 1): the horizontal field points to the left, -y.
/// assert!(reading.levelled.x.abs() < 1e-9 && (reading.levelled.y + 20.0).abs() < 1e-9);
/// # Ok::<(), magcal::Error>(())
/// ```
pub use samples::FieldReading;
/// A sample as the window holds it (see [`Calibrator::samples`]):
///
/// ```
/// use magcal::{Calibrator, Config, Sample};
///
/// let mut cal = Calibrator::new(Config::default())?;
/// cal.add_sample(100.0, 96.0)?;
/// cal.add_mag_sample([20.0, 0.0, 45.0], 0.0, 0.0, 3.0)?; // level, facing magnetic north
/// let samples: Vec<Sample> = cal.samples().collect();
/// assert_eq!(samples[0].reference_deg, Some(96.0));
/// assert!(samples[0].field.is_none() && !samples[0].rejected);
/// assert_eq!(samples[1].compass_deg, 0.0); // eq. (1) and (2) of the reading
/// # Ok::<(), magcal::Error>(())
/// ```
pub use samples::Sample;
pub use shared::SharedCalibrator;
pub use trained::TrainedModel;

/// This library's version, `MAJOR.MINOR.PATCH`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
