//! The model file: versioned JSON holding the network, the configuration and
//! the training report.
//!
//! Loading checks everything (format tag, version, sizes, finiteness, config
//! ranges) so that a corrupt or foreign file becomes [`Error::Format`], never
//! a calibrator that corrects wrongly. Floats round-trip exactly
//! (serde_json's `float_roundtrip`), so a loaded model corrects
//! bit-identically to the one saved.
//!
//! Reading is bounded: a file or buffer larger than [`MAX_MODEL_BYTES`] is
//! refused before it is read whole or parsed, and only regular files are
//! opened (a FIFO or a device such as `/dev/zero` is refused, never read).
//!
//! Writing is atomic and durable: a temporary file beside the target,
//! created exclusively (never through a symlink planted at its name) under
//! a name no other process can guess, given the target's permission bits,
//! synced, renamed over the target, and the directory synced. Saving
//! through a symlink replaces the file the link points to (the link stays).
//! Temporaries a killed save left behind are removed by a later save in the
//! same directory.

use std::ffi::OsString;
use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, SystemTime};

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

/// Largest model file or buffer accepted, bytes. The largest model a
/// configuration allows (64 hidden neurons, or the highest harmonic order)
/// writes some tens of kilobytes; anything beyond this is not a model.
pub(crate) const MAX_MODEL_BYTES: usize = 1 << 20;

/// What is read of a file before the rest: its format tag and version, so
/// that a foreign file is refused with a clear reason. Other fields are
/// skipped without being kept.
#[derive(Deserialize)]
struct Probe {
    format: Option<serde_json::Value>,
    version: Option<serde_json::Value>,
    report: Option<ReportProbe>,
}

/// Whether the report names its model kind (0.1 files do not).
#[derive(Deserialize)]
struct ReportProbe {
    model: Option<serde::de::IgnoredAny>,
}

impl ModelFile {
    /// Serialises to JSON bytes.
    pub(crate) fn to_json(&self) -> Vec<u8> {
        // Serialising plain structs of numbers and strings cannot fail.
        serde_json::to_vec_pretty(self).unwrap_or_default()
    }

    /// Parses and validates JSON bytes.
    pub(crate) fn from_json(bytes: &[u8]) -> Result<Self, Error> {
        if bytes.is_empty() {
            return Err(Error::Format("empty model".into()));
        }
        check_size(bytes.len())?;
        // Parsed twice, straight from the bytes each time (no intermediate
        // tree, whose size is a multiple of the input's).
        let probe: Probe =
            serde_json::from_slice(bytes).map_err(|e| Error::Format(format!("not JSON: {e}")))?;
        if probe.format.as_ref().and_then(|f| f.as_str()) != Some(FORMAT_TAG) {
            return Err(Error::Format(format!(
                "not a magcal model (no \"format\": \"{FORMAT_TAG}\")"
            )));
        }
        match probe.version.as_ref().and_then(|v| v.as_u64()) {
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
        let names_kind = probe.report.is_some_and(|r| r.model.is_some());
        let mut file: ModelFile = serde_json::from_slice(bytes)
            .map_err(|e| Error::Format(format!("corrupt model: {e}")))?;
        if !names_kind {
            file.report.model = file.config.model;
        }
        if !file.config.model.trains(file.report.model) {
            return Err(Error::Format(
                "the report's model kind is not one its config trains".into(),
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
        let offset = self.model.offset_deg();
        if !(-180.0..180.0).contains(&offset) {
            return Err(Error::Format(format!(
                "the model's offset_deg {offset} is not in [-180, 180)"
            )));
        }
        self.report.validate().map_err(Error::Format)?;
        if self.report.offset_deg != offset {
            return Err(Error::Format(format!(
                "the report's offset_deg {} differs from the model's {offset}",
                self.report.offset_deg
            )));
        }
        if self.report.samples_used > self.config.max_samples {
            return Err(Error::Format(format!(
                "the report used {} samples, more than the window of {} holds",
                self.report.samples_used, self.config.max_samples
            )));
        }
        Ok(())
    }
}

/// Refuses a model of `len` bytes if it is over [`MAX_MODEL_BYTES`].
fn check_size(len: usize) -> Result<(), Error> {
    if len > MAX_MODEL_BYTES {
        Err(Error::Format(format!(
            "{len} bytes or more: larger than any model ({MAX_MODEL_BYTES} bytes at most)"
        )))
    } else {
        Ok(())
    }
}

/// Reads a model file: only a regular file (checked before it is opened, so
/// that a FIFO cannot block, and again on the open file), and at most
/// [`MAX_MODEL_BYTES`] of it.
pub(crate) fn read_bounded(path: &Path) -> Result<Vec<u8>, Error> {
    let not_regular = || {
        Error::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{}: not a regular file", path.display()),
        ))
    };
    let meta = fs::metadata(path).map_err(|e| with_path(e, path))?;
    if !meta.file_type().is_file() {
        return Err(not_regular());
    }
    let mut options = fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // Should the path have become a FIFO since the check, opening it
        // must not wait for a writer; on a regular file the flag does
        // nothing.
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(|e| with_path(e, path))?;
    if !file
        .metadata()
        .map_err(|e| with_path(e, path))?
        .file_type()
        .is_file()
    {
        return Err(not_regular());
    }
    let mut bytes = Vec::with_capacity((meta.len() as usize).min(MAX_MODEL_BYTES + 1));
    file.take(MAX_MODEL_BYTES as u64 + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| with_path(e, path))?;
    check_size(bytes.len())?;
    Ok(bytes)
}

/// The marker every temporary file's name ends with:
/// `.NAME.PID.RANDOM.magcal-tmp`, NAME (cut to [`TMP_STEM_BYTES`]) the
/// target's, RANDOM 16 hex digits.
const TMP_SUFFIX: &str = ".magcal-tmp";
/// Bytes of the target's name kept in a temporary's: the whole name stays
/// within the 255 bytes file systems allow, however long the target's.
const TMP_STEM_BYTES: usize = 200;
/// A temporary older than this, or whose process is gone, was left by a
/// killed save: the next save in its directory removes it.
const STALE_AFTER: Duration = Duration::from_secs(10 * 60);
/// Symlinks followed from the target, at most (as Linux's `ELOOP` limit).
const MAX_SYMLINKS: usize = 40;

/// Writes `bytes` to `path` without ever leaving a half-written file where a
/// good one was: write a temporary file beside it, sync it, rename, sync the
/// directory. If `path` is a symlink, the file it points to (through any
/// chain of links) is replaced and the link kept. An existing file keeps its
/// permission bits (not its owner).
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    let target = resolve_symlinks(path).map_err(|e| with_path(e, path))?;
    let name = target
        .file_name()
        .ok_or_else(|| Error::InvalidArgument(format!("{} is not a file path", path.display())))?
        .to_owned();
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    remove_stale_temporaries(&dir);
    let mode = fs::metadata(&target).ok().map(|m| m.permissions());
    let (tmp, mut file) = create_temporary(&dir, &name).map_err(|e| with_path(e, path))?;
    let result = (|| {
        if let Some(mode) = mode {
            file.set_permissions(mode)?;
        }
        file.write_all(bytes)?;
        file.sync_all()?;
        drop(file);
        fs::rename(&tmp, &target)?;
        sync_dir(&dir)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(|e| with_path(e, path))
}

/// `path` with its final component's symlinks followed (the directories on
/// the way are left as they are: the rename happens beside the real file).
fn resolve_symlinks(path: &Path) -> std::io::Result<PathBuf> {
    let mut current = path.to_path_buf();
    for _ in 0..MAX_SYMLINKS {
        match fs::symlink_metadata(&current) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = fs::read_link(&current)?;
                current = match current.parent() {
                    Some(dir) if link.is_relative() => dir.join(link),
                    _ => link,
                };
            }
            // A regular file, or nothing yet (a new file, or a dangling
            // link's destination): write there.
            _ => return Ok(current),
        }
    }
    Err(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        "too many levels of symbolic links",
    ))
}

/// Creates a new temporary file in `dir` for target `name`, exclusively
/// (`O_CREAT | O_EXCL`, and `O_NOFOLLOW`): an existing file or symlink at
/// the name is an error, never opened. Retries a few names on a collision.
fn create_temporary(dir: &Path, name: &std::ffi::OsStr) -> std::io::Result<(PathBuf, fs::File)> {
    let mut last = None;
    for _ in 0..8 {
        let tmp = dir.join(temporary_name(name, std::process::id(), random_u64()));
        let mut options = fs::OpenOptions::new();
        options.write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            options.custom_flags(libc::O_NOFOLLOW).mode(0o666);
        }
        match options.open(&tmp) {
            Ok(f) => return Ok((tmp, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last.unwrap_or_else(|| std::io::Error::other("no temporary file name")))
}

/// `.NAME.PID.RANDOM.magcal-tmp`, NAME cut to [`TMP_STEM_BYTES`] bytes.
fn temporary_name(name: &std::ffi::OsStr, pid: u32, random: u64) -> OsString {
    let mut tmp = OsString::from(".");
    tmp.push(truncated(name, TMP_STEM_BYTES));
    tmp.push(format!(".{pid}.{random:016x}{TMP_SUFFIX}"));
    tmp
}

/// At most `max` bytes of `name` (on a character boundary off unix).
fn truncated(name: &std::ffi::OsStr, max: usize) -> OsString {
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let b = name.as_bytes();
        std::ffi::OsStr::from_bytes(&b[..b.len().min(max)]).to_owned()
    }
    #[cfg(not(unix))]
    {
        let s = name.to_string_lossy();
        let mut end = s.len().min(max);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        OsString::from(&s[..end])
    }
}

/// The process id in a temporary file name of ours, or `None` if the name
/// is not one.
fn temporary_pid(file_name: &std::ffi::OsStr) -> Option<u32> {
    let s = file_name.to_str()?;
    let rest = s.strip_prefix('.')?.strip_suffix(TMP_SUFFIX)?;
    let mut parts = rest.rsplitn(3, '.');
    let random = parts.next()?;
    let pid = parts.next()?;
    let stem = parts.next()?;
    let is_pid = !pid.is_empty() && pid.len() <= 10 && pid.bytes().all(|b| b.is_ascii_digit());
    let is_random = random.len() == 16 && random.bytes().all(|b| b.is_ascii_hexdigit());
    if stem.is_empty() || !is_pid || !is_random {
        return None;
    }
    pid.parse().ok()
}

/// Removes the temporaries a killed save left in `dir`: regular files
/// (never symlinks or directories) whose names are exactly of our pattern,
/// older than [`STALE_AFTER`] or made by a process that no longer runs.
/// Best effort: whatever cannot be read or removed is left.
fn remove_stale_temporaries(dir: &Path) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    let now = SystemTime::now();
    for entry in entries.flatten() {
        let Some(pid) = temporary_pid(&entry.file_name()) else {
            continue;
        };
        let Ok(meta) = fs::symlink_metadata(entry.path()) else {
            continue;
        };
        if !meta.file_type().is_file() {
            continue;
        }
        let old = meta
            .modified()
            .ok()
            .and_then(|t| now.duration_since(t).ok())
            .is_some_and(|age| age > STALE_AFTER);
        if old || !process_alive(pid) {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// Whether process `pid` runs (on this machine's view of pids).
fn process_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        if pid <= 0 {
            return false;
        }
        // SAFETY: kill with signal 0 sends nothing; it only checks that
        // the process exists.
        let r = unsafe { libc::kill(pid, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        // No cheap check: leave it to the age rule.
        true
    }
}

/// 64 bits no other process can predict: std's per-process random hash
/// keys (seeded from the operating system) over the time, the process id
/// and a counter.
fn random_u64() -> u64 {
    use std::collections::hash_map::RandomState;
    use std::hash::{BuildHasher, Hasher};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut h = RandomState::new().build_hasher();
    h.write_u64(COUNTER.fetch_add(1, Ordering::Relaxed));
    h.write_u32(std::process::id());
    if let Ok(t) = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH) {
        h.write_u128(t.as_nanos());
    }
    h.finish()
}

/// Syncs a directory, so that a rename in it survives a power cut. File
/// systems that cannot sync a directory say so with `EINVAL`: not an error.
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        match fs::File::open(dir).and_then(|d| d.sync_all()) {
            Err(e) if e.kind() == std::io::ErrorKind::InvalidInput => Ok(()),
            other => other,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// An I/O error that names the file it happened to.
pub(crate) fn with_path(e: std::io::Error, path: &Path) -> Error {
    Error::Io(std::io::Error::new(
        e.kind(),
        format!("{}: {e}", path.display()),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_are_recognised_and_only_ours() {
        let name = temporary_name(std::ffi::OsStr::new("compass.json"), 4242, 0xdead_beef);
        assert_eq!(name, ".compass.json.4242.00000000deadbeef.magcal-tmp");
        assert_eq!(temporary_pid(&name), Some(4242));
        for other in [
            "compass.json",
            ".compass.json.tmp4242-0",
            ".compass.json.4242.deadbeef.magcal-tmp",
            ".compass.json.42x2.00000000deadbeef.magcal-tmp",
            "..4242.00000000deadbeef.magcal-tmp",
            ".compass.json.4242.00000000deadbeef.magcal-tmp~",
        ] {
            assert_eq!(temporary_pid(std::ffi::OsStr::new(other)), None, "{other}");
        }
    }

    #[test]
    fn temporary_names_fit_in_255_bytes() {
        let long = "n".repeat(255);
        let name = temporary_name(std::ffi::OsStr::new(&long), u32::MAX, u64::MAX);
        assert!(name.len() <= 255, "{}", name.len());
        assert_eq!(temporary_pid(&name), Some(u32::MAX));
    }

    #[test]
    fn random_parts_differ() {
        let a: Vec<u64> = (0..100).map(|_| random_u64()).collect();
        let mut b = a.clone();
        b.sort_unstable();
        b.dedup();
        assert_eq!(a.len(), b.len());
    }
}
