//! Unpacking a `.fmu` (a zip archive) into a temporary directory.
#![deny(unsafe_code)]

use crate::error::HostError;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A directory under the system temporary directory, removed (with its contents) on drop.
#[derive(Debug)]
pub struct TempDir {
    path: PathBuf,
}

impl TempDir {
    /// Creates a fresh, empty directory named after `prefix`, the process id and a counter.
    pub fn new(prefix: &str) -> Result<Self, HostError> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let base = std::env::temp_dir();
        // `create_dir` fails if the name exists, so two hosts never share a directory.
        loop {
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let path = base.join(format!("{prefix}-{}-{n}", std::process::id()));
            match std::fs::create_dir(&path) {
                Ok(()) => return Ok(Self { path }),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(source) => {
                    return Err(HostError::Io {
                        path: path.display().to_string(),
                        source,
                    });
                }
            }
        }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        // Best effort: a leftover temporary directory is harmless.
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// Extracts every entry of the archive at `fmu` into a new [`TempDir`].
///
/// Entry names that would leave the directory (`..`, absolute paths) are refused by the zip
/// reader's `extract`.
pub fn extract(fmu: &Path) -> Result<TempDir, HostError> {
    let shown = fmu.display().to_string();
    let file = std::fs::File::open(fmu).map_err(|source| HostError::Io {
        path: shown.clone(),
        source,
    })?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| archive_error(&shown, e))?;
    let dir = TempDir::new("fmi2-import")?;
    zip.extract(dir.path())
        .map_err(|e| archive_error(&shown, e))?;
    Ok(dir)
}

/// The zip error with its cause: zip's own message for an I/O failure is only "i/o error",
/// which does not say whether reading the archive or writing the unpacked files failed.
fn archive_error(path: &str, e: zip::result::ZipError) -> HostError {
    let message = match &e {
        zip::result::ZipError::Io(io) => format!("i/o error: {io}"),
        other => other.to_string(),
    };
    HostError::Archive {
        path: path.to_string(),
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_dirs_are_distinct_and_removed_on_drop() {
        let a = TempDir::new("fmi2-import-test").unwrap();
        let b = TempDir::new("fmi2-import-test").unwrap();
        assert_ne!(a.path(), b.path());
        std::fs::write(a.path().join("f"), b"x").unwrap();
        let p = a.path().to_path_buf();
        drop(a);
        assert!(!p.exists());
    }

    #[test]
    fn a_file_that_is_not_a_zip_is_refused_naming_it() {
        let d = TempDir::new("fmi2-import-test").unwrap();
        let f = d.path().join("not.fmu");
        std::fs::write(&f, b"definitely not a zip archive").unwrap();
        let e = extract(&f).unwrap_err();
        assert!(matches!(e, HostError::Archive { .. }), "{e}");
        assert!(e.to_string().contains("not.fmu"), "{e}");
    }
}
