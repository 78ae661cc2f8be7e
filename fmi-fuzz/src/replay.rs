//! Replay files: a JSON header line, then one [`Action`] per line (JSON Lines), so a
//! sequence reads like a C call trace and can be cut and edited by hand.

use crate::action::Action;
use crate::error::FuzzError;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The format version written in every header.
pub const FORMAT: u32 = 1;

/// The first line of a replay file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// Always [`FORMAT`].
    pub fmi_fuzz_replay: u32,
    /// `modelIdentifier` of the FMU the sequence was recorded on.
    pub model_identifier: String,
    /// The run seed, if the sequence came from `run`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The epoch within that run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epoch: Option<u64>,
    /// Free text: why the sequence was kept.
    #[serde(default)]
    pub note: String,
}

/// Writes `header` and the action lines (already JSON) to `path`, creating its directory.
pub fn write(path: &Path, header: &Header, actions: &[String]) -> Result<(), FuzzError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| FuzzError::io(dir, e))?;
    }
    let mut f =
        std::io::BufWriter::new(std::fs::File::create(path).map_err(|e| FuzzError::io(path, e))?);
    let head = serde_json::to_string(header).expect("header serializes");
    writeln!(f, "{head}").map_err(|e| FuzzError::io(path, e))?;
    for a in actions {
        writeln!(f, "{a}").map_err(|e| FuzzError::io(path, e))?;
    }
    f.flush().map_err(|e| FuzzError::io(path, e))
}

/// Reads a replay file; every line must parse (errors name the line).
pub fn read(path: &Path) -> Result<(Header, Vec<Action>), FuzzError> {
    let text = std::fs::read_to_string(path).map_err(|e| FuzzError::io(path, e))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let bad = |line: usize, message: String| FuzzError::Format {
        path: format!("{}:{}", path.display(), line + 1),
        message,
    };
    let (n, first) = lines
        .next()
        .ok_or_else(|| bad(0, "empty file: no replay header".into()))?;
    let header: Header =
        serde_json::from_str(first).map_err(|e| bad(n, format!("not a replay header: {e}")))?;
    if header.fmi_fuzz_replay != FORMAT {
        return Err(bad(
            n,
            format!(
                "replay format {} (this fmi-fuzz reads {FORMAT})",
                header.fmi_fuzz_replay
            ),
        ));
    }
    let actions = lines
        .map(|(n, l)| serde_json::from_str(l).map_err(|e| bad(n, format!("not an action: {e}"))))
        .collect::<Result<_, _>>()?;
    Ok((header, actions))
}

/// `path` itself if it is a file, else the `*.jsonl` files in the directory, sorted.
pub fn files(path: &Path) -> Result<Vec<PathBuf>, FuzzError> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let entries = std::fs::read_dir(path).map_err(|e| FuzzError::io(path, e))?;
    let mut out: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "jsonl"))
        .collect();
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::Call;

    #[test]
    fn a_written_file_reads_back_and_bad_lines_are_named() {
        let dir = fmi2_import::archive::TempDir::new("fmi-fuzz-test").unwrap();
        let path = dir.path().join("a.jsonl");
        let header = Header {
            fmi_fuzz_replay: FORMAT,
            model_identifier: "m".into(),
            seed: Some(3),
            epoch: None,
            note: "n".into(),
        };
        let a = Action::new(Call::Reset { inst: Some(1) });
        write(&path, &header, &[serde_json::to_string(&a).unwrap()]).unwrap();
        let (h, actions) = read(&path).unwrap();
        assert_eq!((h, actions), (header, vec![a]));
        std::fs::write(&path, "{\"fmi_fuzz_replay\":1,\"model_identifier\":\"m\"}\n{\"call\":{\"fn\":\"fmi2Nope\"}}\n").unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("a.jsonl:2"), "{e}");
        assert_eq!(files(dir.path()).unwrap(), vec![path]);
    }
}
