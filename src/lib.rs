//! magcal: magnetic compass calibration with a small robust neural network.
//!
//! Hard- and soft-iron errors, scale factors and declination bend a compass
//! heading into a smooth nonlinear function of the true heading (Wang & Gao,
//! *Meas. Sci. Technol.* 17 (2006) 153). While a reference heading is at hand
//! (GPS/INS), a [`Calibrator`] collects (compass, reference) pairs and trains a
//! one-hidden-layer logsig network on them; afterwards [`Calibrator::correct`]
//! turns the compass heading into a true heading on its own. No declination,
//! bias or scale factor is asked of the user.
//!
//! Beyond the paper: the heading enters the network as `(cos, sin)` so that
//! 0/360 is no seam; disturbed samples are rejected rather than fitted (a
//! consensus of the physical hard/soft-iron model, Tukey weights, and a scan
//! for stretches offset alike); weight decay keeps the fit smooth; sparse
//! headings weigh as much as dense ones; and training refuses with a reason
//! when the data cannot give a good calibration (too few samples, a
//! coverage gap, a hard iron stronger than the Earth's field, a magnetic
//! signature that changed while the samples were taken).
//!
//! The C ABI over this API lives in [`ffi`]; its header is `include/magcal.h`.
#![deny(missing_docs)]
// Numerical loops index several arrays by the same sample or weight index,
// as the equations do; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

pub mod angle;
mod calibrator;
mod config;
pub mod coverage;
mod error;
#[cfg(feature = "capi")]
pub mod ffi;
pub mod harmonic;
pub mod heading;
mod iron;
mod lm;
mod model;
pub mod model_file;
pub mod network;
mod regime;
mod report;
pub mod rng;
pub mod robust;
mod runs;
mod samples;
pub mod sim;
pub mod train;

pub use calibrator::Calibrator;
pub use config::{Config, ModelKind, DEFAULT_SEED};
pub use error::Error;
pub use heading::{compass_heading, LevelledField};
pub use model::{Correction, TrainedModel};
pub use report::TrainReport;
pub use samples::Sample;

/// This library's version, `MAJOR.MINOR.PATCH`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
