//! Unpacking a `.fmu` (a zip archive) into a temporary directory.
#![deny(unsafe_code)]

use crate::error::HostError;
use std::io::Read;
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

/// Bounds on an archive an importer unpacks. An FMU is a few megabytes and a few dozen
/// entries; the bounds only stop hostile archives (zip bombs, millions of entries) before they
/// fill the disk or exhaust memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// The archive file's size, bytes.
    pub archive_bytes: u64,
    /// Entries (files and directories).
    pub entries: usize,
    /// Bytes of all entries together once inflated, counted while inflating (whatever the
    /// archive's headers claim).
    pub unpacked_bytes: u64,
}

impl Limits {
    /// What [`extract`] applies: 1 GiB archive, 4,096 entries, 1 GiB unpacked.
    pub const DEFAULT: Limits = Limits {
        archive_bytes: 1 << 30,
        entries: 4096,
        unpacked_bytes: 1 << 30,
    };
}

/// Unpacks the `.fmu` at `fmu` into a fresh temporary directory, within [`Limits::DEFAULT`].
pub fn extract(fmu: &Path) -> Result<TempDir, HostError> {
    extract_within(fmu, &Limits::DEFAULT)
}

/// [`extract`] within `limits`. Every entry must unpack inside the directory (no absolute
/// paths, no `..`), symbolic links and duplicate names are refused, and file modes keep at
/// most `rwxr-xr-x`.
pub fn extract_within(fmu: &Path, limits: &Limits) -> Result<TempDir, HostError> {
    let shown = fmu.display().to_string();
    let refuse = |message: String| HostError::Archive {
        path: shown.clone(),
        message,
    };
    let io = |path: &Path, source: std::io::Error| HostError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::File::open(fmu).map_err(|source| io(fmu, source))?;
    let size = file.metadata().map_err(|source| io(fmu, source))?.len();
    if size > limits.archive_bytes {
        return Err(refuse(format!(
            "the archive is {size} bytes, more than the limit of {} bytes",
            limits.archive_bytes
        )));
    }
    let mut zip = zip::ZipArchive::new(file).map_err(|e| archive_error(&shown, e))?;
    // The zip reader keeps one entry per name (the last): a name listed twice would go unseen.
    let listed = std::fs::File::open(fmu)
        .and_then(|mut f| listed_entries(&mut f))
        .map_err(|source| io(fmu, source))?;
    if listed.is_some_and(|n| n > zip.len() as u64) {
        return Err(refuse(format!(
            "the central directory lists {} entries under {} names: a name appears twice",
            listed.unwrap_or(0),
            zip.len()
        )));
    }
    if zip.len() > limits.entries {
        return Err(refuse(format!(
            "{} entries, more than the limit of {}",
            zip.len(),
            limits.entries
        )));
    }
    let dir = TempDir::new("fmi2-import")?;
    let mut budget = limits.unpacked_bytes;
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(|e| archive_error(&shown, e))?;
        let name = entry.name().to_string();
        if entry.is_symlink() {
            return Err(refuse(format!("entry `{name}` is a symbolic link")));
        }
        let Some(relative) = entry.enclosed_name() else {
            return Err(refuse(format!(
                "entry `{name}` would unpack outside the archive's directory"
            )));
        };
        let target = dir.path().join(relative);
        if entry.is_dir() {
            std::fs::create_dir_all(&target).map_err(|source| io(&target, source))?;
            continue;
        }
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent).map_err(|source| io(parent, source))?;
        }
        let mut out = match std::fs::File::create_new(&target) {
            Ok(out) => out,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                return Err(refuse(format!("entry `{name}` appears twice")));
            }
            Err(source) => return Err(io(&target, source)),
        };
        // One byte over the budget is enough to know it is exceeded.
        let copied = std::io::copy(&mut (&mut entry).take(budget.saturating_add(1)), &mut out)
            .map_err(|e| refuse(format!("entry `{name}`: {e}")))?;
        if copied > budget {
            return Err(refuse(format!(
                "the entries unpack to more than the limit of {} bytes (at `{name}`)",
                limits.unpacked_bytes
            )));
        }
        budget -= copied;
        #[cfg(unix)]
        if let Some(mode) = entry.unix_mode() {
            use std::os::unix::fs::PermissionsExt;
            let permissions = std::fs::Permissions::from_mode(mode & 0o755);
            std::fs::set_permissions(&target, permissions).map_err(|source| io(&target, source))?;
        }
    }
    Ok(dir)
}

/// The number of entries the end of central directory record of the zip archive `file`
/// declares (APPNOTE 4.3.16, or 4.3.14 for ZIP64), or `None` if it cannot be found (the zip
/// reader, which found it, then says why). The zip reader keeps one entry per name, so a count
/// above its `len()` is a name listed twice, an entry the reader would silently drop; the SSP
/// reader checks its archives with it too.
pub fn listed_entries<R: Read + std::io::Seek>(file: &mut R) -> std::io::Result<Option<u64>> {
    use std::io::SeekFrom;
    let len = file.seek(SeekFrom::End(0))?;
    // The record is 22 bytes and its comment at most 65,535.
    let tail_len = len.min(22 + 65_535);
    file.seek(SeekFrom::Start(len - tail_len))?;
    let mut tail = Vec::new();
    file.by_ref().take(tail_len).read_to_end(&mut tail)?;
    let Some(end) = tail
        .windows(4)
        .rposition(|w| w == b"PK\x05\x06")
        .filter(|&e| e + 22 <= tail.len())
    else {
        return Ok(None);
    };
    let total = u16::from_le_bytes([tail[end + 10], tail[end + 11]]);
    if total != u16::MAX {
        return Ok(Some(u64::from(total)));
    }
    // ZIP64: the locator (20 bytes, just before) gives the offset of the ZIP64 record, whose
    // entry count is at byte 32.
    let Some(locator) = end
        .checked_sub(20)
        .filter(|&l| &tail[l..l + 4] == b"PK\x06\x07")
    else {
        return Ok(Some(u64::from(total)));
    };
    let mut at = [0u8; 8];
    at.copy_from_slice(&tail[locator + 8..locator + 16]);
    let mut record = [0u8; 40];
    file.seek(SeekFrom::Start(u64::from_le_bytes(at)))?;
    if file.read_exact(&mut record).is_err() || &record[..4] != b"PK\x06\x06" {
        return Ok(None);
    }
    let mut count = [0u8; 8];
    count.copy_from_slice(&record[32..40]);
    Ok(Some(u64::from_le_bytes(count)))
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
pub(crate) mod tests {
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

    /// Writes a zip of `entries` (name, contents) at `path`.
    pub(crate) fn zip_of(path: &Path, entries: &[(&str, &[u8])]) {
        use std::io::Write;
        let mut w = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
        for (name, bytes) in entries {
            w.start_file(*name, zip::write::SimpleFileOptions::default())
                .unwrap();
            w.write_all(bytes).unwrap();
        }
        w.finish().unwrap();
    }

    fn refusal(entries: &[(&str, &[u8])], limits: &Limits) -> String {
        let d = TempDir::new("fmi2-import-test").unwrap();
        let f = d.path().join("a.fmu");
        zip_of(&f, entries);
        match extract_within(&f, limits) {
            Err(e @ HostError::Archive { .. }) => e.to_string(),
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn a_good_archive_unpacks_with_its_contents() {
        let d = TempDir::new("fmi2-import-test").unwrap();
        let f = d.path().join("a.fmu");
        zip_of(
            &f,
            &[
                ("modelDescription.xml", b"<x/>"),
                ("binaries/linux64/m.so", b"elf"),
            ],
        );
        let out = extract(&f).unwrap();
        assert_eq!(
            std::fs::read(out.path().join("binaries/linux64/m.so")).unwrap(),
            b"elf"
        );
        assert_eq!(
            std::fs::read(out.path().join("modelDescription.xml")).unwrap(),
            b"<x/>"
        );
    }

    #[test]
    fn entries_that_escape_the_directory_are_refused_naming_them() {
        for name in ["../evil.so", "/etc/evil.so", "a/../../evil.so"] {
            let e = refusal(&[(name, b"x")], &Limits::DEFAULT);
            assert!(e.contains(name) && e.contains("outside"), "{name}: {e}");
        }
    }

    #[test]
    fn too_many_entries_and_duplicates_are_refused() {
        let few = Limits {
            entries: 2,
            ..Limits::DEFAULT
        };
        let e = refusal(&[("a", b"1"), ("b", b"2"), ("c", b"3")], &few);
        assert!(e.contains("3 entries") && e.contains("limit of 2"), "{e}");
        let e = refusal(&[("a", b"1"), ("./a", b"2")], &Limits::DEFAULT);
        assert!(e.contains("appears twice"), "{e}");
    }

    #[test]
    fn a_name_listed_twice_in_the_central_directory_is_refused() {
        // The writer refuses duplicates: write `~`, then rename it `a` in both headers. The
        // zip reader then shows one entry `a` (the second): the first was silently dropped.
        let d = TempDir::new("fmi2-import-test").unwrap();
        let f = d.path().join("a.fmu");
        let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        let stored = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        for (name, bytes) in [("a", b"first"), ("~", b"other")] {
            w.start_file(name, stored).unwrap();
            std::io::Write::write_all(&mut w, bytes).unwrap();
        }
        let mut bytes = w.finish().unwrap().into_inner();
        assert_eq!(
            bytes.iter().filter(|&&b| b == b'~').count(),
            2,
            "the two headers"
        );
        for b in bytes.iter_mut().filter(|b| **b == b'~') {
            *b = b'a';
        }
        std::fs::write(&f, &bytes).unwrap();
        match extract(&f) {
            Err(e @ HostError::Archive { .. }) => assert!(
                e.to_string()
                    .contains("lists 2 entries under 1 names: a name appears twice"),
                "{e}"
            ),
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn the_unpacked_size_is_counted_while_inflating() {
        // 600 + 600 bytes against a 1,000-byte budget: the first entry fits, the second does not.
        let small = Limits {
            unpacked_bytes: 1000,
            ..Limits::DEFAULT
        };
        let zeros = [0u8; 600];
        let e = refusal(&[("a", &zeros), ("b", &zeros)], &small);
        assert!(
            e.contains("limit of 1000 bytes") && e.contains("`b`"),
            "{e}"
        );
        // Exactly at the budget is accepted.
        let d = TempDir::new("fmi2-import-test").unwrap();
        let f = d.path().join("a.fmu");
        zip_of(&f, &[("a", &zeros[..500]), ("b", &zeros[..500])]);
        assert!(extract_within(&f, &small).is_ok());
    }

    #[test]
    fn an_archive_over_the_size_limit_is_refused_before_reading() {
        let tiny = Limits {
            archive_bytes: 10,
            ..Limits::DEFAULT
        };
        let e = refusal(&[("a", b"some bytes")], &tiny);
        assert!(e.contains("more than the limit of 10 bytes"), "{e}");
    }
}
