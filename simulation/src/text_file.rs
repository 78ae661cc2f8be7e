//! Reading a text file a user names (a scenario, a sweep, a sweep's base scenario): a regular
//! file of at most [`MAX_TEXT_BYTES`], so that a path to a device (`/dev/zero`), a FIFO or a
//! huge file is refused with a message instead of reading forever or filling memory.

use std::io::Read;
use std::path::Path;

/// The largest text file read (the shipped scenarios and sweeps are a few kB).
pub const MAX_TEXT_BYTES: u64 = 16 << 20;

/// The text of the file at `path`; the error names the path and what is wrong.
pub fn read(path: &Path) -> Result<String, String> {
    let fail = |why: String| format!("cannot read {}: {why}", path.display());
    let file = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
    let meta = file.metadata().map_err(|e| fail(e.to_string()))?;
    if !meta.is_file() {
        return Err(fail("not a regular file".into()));
    }
    let too_big = |n: u64| {
        fail(format!(
            "{n} bytes, more than the {MAX_TEXT_BYTES} a text file may have"
        ))
    };
    if meta.len() > MAX_TEXT_BYTES {
        return Err(too_big(meta.len()));
    }
    let mut text = String::new();
    // Bounded again while reading: the file may grow.
    file.take(MAX_TEXT_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| fail(e.to_string()))?;
    if text.len() as u64 > MAX_TEXT_BYTES {
        return Err(too_big(text.len() as u64));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_directories_are_refused_by_name() {
        // Was: `read_to_string("/dev/zero")` never returned (an endless file).
        let e = read(Path::new("/dev/zero")).unwrap_err();
        assert_eq!(e, "cannot read /dev/zero: not a regular file");
        assert!(
            read(Path::new("/"))
                .unwrap_err()
                .contains("not a regular file")
        );
        assert!(
            read(Path::new("/no/such/file"))
                .unwrap_err()
                .starts_with("cannot read /no/such/file: ")
        );
        let text =
            read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml")).unwrap();
        assert!(text.contains("name = \"paper\""));
    }
}
