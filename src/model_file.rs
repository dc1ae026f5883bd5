//! The model file: versioned JSON holding the network, the configuration and
//! the training report.
//!
//! Loading checks everything (format tag, version, sizes, finiteness, config
//! ranges) so that a corrupt or foreign file becomes [`Error::Format`], never
//! a calibrator that corrects wrongly. Floats round-trip exactly
//! (serde_json's `float_roundtrip`), so a loaded model corrects
//! bit-identically to the one saved.

use std::fs;
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::error::Error;
use crate::models::Correction;
use crate::report::TrainReport;

/// The `format` tag every magcal model carries.
pub(crate) const FORMAT_TAG: &str = "magcal-model";
/// The version this build writes and reads.
pub(crate) const FORMAT_VERSION: u32 = 1;

/// The file's content.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct ModelFile {
    /// Always [`FORMAT_TAG`].
    pub(crate) format: String,
    /// Always [`FORMAT_VERSION`] for this build.
    pub(crate) version: u32,
    /// Library version that wrote the file, for diagnostics.
    pub(crate) written_by: String,
    /// The trained model.
    pub(crate) model: Correction,
    /// The configuration it was trained with.
    pub(crate) config: Config,
    /// The training report.
    pub(crate) report: TrainReport,
}

impl ModelFile {
    /// Serialises to JSON bytes.
    pub(crate) fn to_json(&self) -> Vec<u8> {
        // Serialising plain structs of numbers and strings cannot fail.
        serde_json::to_vec_pretty(self).unwrap_or_default()
    }

    /// Parses and validates JSON bytes.
    pub(crate) fn from_json(bytes: &[u8]) -> Result<Self, Error> {
        let probe: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|e| Error::Format(format!("not JSON: {e}")))?;
        if probe.get("format").and_then(|f| f.as_str()) != Some(FORMAT_TAG) {
            return Err(Error::Format(format!(
                "not a magcal model (no \"format\": \"{FORMAT_TAG}\")"
            )));
        }
        match probe.get("version").and_then(|v| v.as_u64()) {
            Some(v) if v == FORMAT_VERSION as u64 => {}
            Some(v) => {
                return Err(Error::Format(format!(
                    "model format version {v} is not supported (this build reads {FORMAT_VERSION})"
                )))
            }
            None => return Err(Error::Format("model has no format version".into())),
        }
        // Reports of 0.1 files do not name their model kind: it is the
        // config's.
        let names_kind = probe.get("report").and_then(|r| r.get("model")).is_some();
        let mut file: ModelFile = serde_json::from_value(probe)
            .map_err(|e| Error::Format(format!("corrupt model: {e}")))?;
        if !names_kind {
            file.report.model = file.config.model;
        }
        if file.report.model != file.config.model {
            return Err(Error::Format(
                "the report's model kind differs from its config's".into(),
            ));
        }
        file.validate()?;
        Ok(file)
    }

    fn validate(&self) -> Result<(), Error> {
        self.config
            .validate()
            .map_err(|e| Error::Format(format!("model config: {e}")))?;
        self.model.check(&self.config).map_err(Error::Format)?;
        self.report.validate().map_err(Error::Format)
    }
}

/// Writes `bytes` to `path` without ever leaving a half-written file where a
/// good one was: write a temporary file beside it, flush it to disk, rename.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    let name = path
        .file_name()
        .ok_or_else(|| Error::InvalidArgument(format!("{} is not a file path", path.display())))?;
    // Unique per process and call: saves from several threads (allowed on a
    // shared handle) must not write into each other's temporary file.
    static SAVES: AtomicU64 = AtomicU64::new(0);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(
        ".tmp{}-{}",
        std::process::id(),
        SAVES.fetch_add(1, Ordering::Relaxed)
    ));
    let tmp = path.with_file_name(tmp_name);
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(|e| with_path(e, path))
}

/// An I/O error that names the file it happened to.
pub(crate) fn with_path(e: std::io::Error, path: &Path) -> Error {
    Error::Io(std::io::Error::new(
        e.kind(),
        format!("{}: {e}", path.display()),
    ))
}
