//! The journal that makes a sweep resumable, and `runs.csv`.
//!
//! While a sweep runs, every finished run is appended to `DIR/runs.journal` as one line, with
//! a single `write` call: its `runs.csv` row ([`crate::row`]) and, as a last field, a checksum
//! of the row and the sweep's fingerprint. The first line identifies the sweep (name,
//! fingerprint, run count, journal format), the second is the header.
//!
//! Started again with the same sweep file and `--out`, a sweep reads the journal back and
//! keeps a row only when it is verified: its checksum matches, and [`crate::row::verify`]
//! reads it back as a row of this sweep, of a run whose drawn values are the seed's, written
//! exactly as the sweep writes it. Every other line — the torn last line of a killed sweep,
//! a corrupted or edited row, a row of another sweep — is not trusted: its run is run again,
//! and [`Journal::discarded`] says which lines were dropped and why (a torn last line is cut
//! off the file so that appends start on a fresh line). When every run is there, `runs.csv`
//! is written to a temporary file and renamed (an interrupted or failed write leaves the
//! journal and any earlier `runs.csv` as they were), then the journal is removed. So
//! `runs.csv` of a resumed sweep is byte for byte the one an uninterrupted sweep writes,
//! whatever the order in which runs finished, the thread count or the machine.
//!
//! The checksum catches accidents (torn writes, bit rot, a hand edit, a mixed-up directory),
//! not a deliberate forger who recomputes it: only running a run again proves its row.

use crate::row::{header, verify};
use crate::spec::{Sweep, fnv1a};
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};

/// The journal's file name.
pub const JOURNAL: &str = "runs.journal";
/// The table's file name.
pub const RUNS: &str = "runs.csv";
/// The journal format, in its first line.
pub const FORMAT: u32 = 2;
/// The longest journal line read back (a row of the shipped sweeps is ~300 bytes; a longer
/// line is dropped like any unverified one).
pub const MAX_LINE: usize = 1 << 16;

/// The first line of a journal.
fn identity(sweep: &Sweep) -> String {
    format!(
        "# teleop sweep {} fingerprint {:016x} runs {} journal {FORMAT}",
        sweep.file.name.replace(['\n', '\r'], " "),
        sweep.fingerprint,
        sweep.runs()
    )
}

/// The checksum field of `row` in the journal of `sweep` (FNV-1a of the sweep's fingerprint
/// and the row, in hexadecimal).
pub fn checksum(sweep: &Sweep, row: &str) -> String {
    format!(
        "{:016x}",
        fnv1a(&[&sweep.fingerprint.to_le_bytes(), row.as_bytes()])
    )
}

/// Why the output directory cannot be used, or a row not be recorded.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    /// File system error.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The directory holds another sweep's journal, or runs are missing.
    #[error("{}: {message}", path.display())]
    Mismatch {
        /// The journal.
        path: PathBuf,
        /// What differs.
        message: String,
    },
    /// A row to record is not one this sweep writes.
    #[error("{}: row refused: {message}", path.display())]
    Row {
        /// The journal.
        path: PathBuf,
        /// What is wrong with the row.
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> JournalError + '_ {
    move |source| JournalError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The append-only journal of a sweep in its output directory.
#[derive(Debug)]
pub struct Journal {
    dir: PathBuf,
    path: PathBuf,
    sweep: Sweep,
    file: File,
    /// Bytes of complete lines in the file.
    len: u64,
    rows: BTreeMap<usize, String>,
    discarded: Vec<String>,
    /// Set when a write failed: nothing more is appended.
    failed: Option<String>,
}

/// One line of the journal read back: the row without its checksum, if verified.
fn read_row(sweep: &Sweep, line: &[u8]) -> Result<(usize, String), String> {
    let line = std::str::from_utf8(line).map_err(|_| "not UTF-8".to_owned())?;
    let (row, sum) = line
        .rsplit_once(',')
        .ok_or_else(|| "not a row".to_owned())?;
    if sum != checksum(sweep, row) {
        return Err(format!("checksum {sum:?} does not match the row"));
    }
    Ok((verify(sweep, row)?, row.to_owned()))
}

/// One line of a file being read back.
enum Line {
    /// The end of the file.
    End,
    /// A line of this many bytes with its line break (in the buffer).
    Whole(u64),
    /// A line longer than [`MAX_LINE`], skipped: this many bytes.
    TooLong(u64),
    /// The last line, without its line break.
    Torn,
}

fn next_line(reader: &mut impl BufRead, buf: &mut Vec<u8>) -> std::io::Result<Line> {
    buf.clear();
    let n = reader
        .by_ref()
        .take(MAX_LINE as u64 + 1)
        .read_until(b'\n', buf)?;
    if n == 0 {
        return Ok(Line::End);
    }
    if buf.ends_with(b"\n") {
        return Ok(Line::Whole(n as u64));
    }
    if n <= MAX_LINE {
        return Ok(Line::Torn);
    }
    let mut rest = Vec::new();
    let m = reader.read_until(b'\n', &mut rest)?;
    Ok(if rest.ends_with(b"\n") {
        Line::TooLong((n + m) as u64)
    } else {
        Line::Torn
    })
}

/// Reads an existing journal of `sweep` back: the length of its complete lines (a torn last
/// line is cut off the file), the verified rows by run, the dropped lines.
#[allow(clippy::type_complexity)]
fn read_back(
    path: &Path,
    sweep: &Sweep,
) -> Result<(u64, BTreeMap<usize, String>, Vec<String>), JournalError> {
    let id = identity(sweep);
    let head = header(sweep);
    let mut reader = BufReader::new(File::open(path).map_err(io(path))?);
    let mut rows = BTreeMap::new();
    let mut discarded = Vec::new();
    let mut buf = Vec::new();
    let mut complete = 0u64;
    let mut number = 0usize;
    loop {
        let line = next_line(&mut reader, &mut buf).map_err(io(path))?;
        number += 1;
        let body = match line {
            Line::End => break,
            Line::Whole(n) => {
                complete += n;
                &buf[..buf.len() - 1]
            }
            Line::TooLong(n) => {
                complete += n;
                discarded.push(format!("line {number}: longer than {MAX_LINE} bytes"));
                continue;
            }
            Line::Torn => {
                discarded.push(format!("line {number}: incomplete (cut off)"));
                break;
            }
        };
        if number == 1 && body != id.as_bytes() {
            return Err(JournalError::Mismatch {
                path: path.to_path_buf(),
                message: format!(
                    "holds another sweep (`{}`, this one is `{id}`): use another --out or \
                     delete the journal",
                    String::from_utf8_lossy(body)
                ),
            });
        }
        if number == 1 || (number == 2 && body == head.as_bytes()) {
            continue;
        }
        match read_row(sweep, body) {
            Ok((run, row)) => {
                rows.entry(run).or_insert(row);
            }
            Err(e) => discarded.push(format!("line {number}: {e}")),
        }
    }
    if complete == 0 {
        return Err(JournalError::Mismatch {
            path: path.to_path_buf(),
            message: "holds no complete line (not a journal of a sweep): delete it".into(),
        });
    }
    // Drop a torn last line so that appends start on a fresh line.
    OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|f| f.set_len(complete))
        .map_err(io(path))?;
    Ok((complete, rows, discarded))
}

impl Journal {
    /// Opens (resuming) or creates the journal of `sweep` in `dir`.
    pub fn open(dir: &Path, sweep: &Sweep) -> Result<Self, JournalError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let path = dir.join(JOURNAL);
        let fresh = match std::fs::symlink_metadata(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => true,
            Err(e) => return Err(io(&path)(e)),
            Ok(m) if !m.is_file() => {
                return Err(JournalError::Mismatch {
                    path,
                    message: "is not a regular file (a journal is one the sweep wrote)".into(),
                });
            }
            // Nothing to lose in an empty file.
            Ok(m) => m.len() == 0,
        };
        let (len, rows, discarded) = if fresh {
            // Written whole and renamed: a kill leaves no journal or a complete header.
            let text = format!("{}\n{}\n", identity(sweep), header(sweep));
            let tmp = dir.join("runs.journal.tmp");
            std::fs::write(&tmp, &text).map_err(io(&tmp))?;
            std::fs::rename(&tmp, &path).map_err(io(&path))?;
            (text.len() as u64, BTreeMap::new(), Vec::new())
        } else {
            read_back(&path, sweep)?
        };
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(io(&path))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            path,
            sweep: sweep.clone(),
            file,
            len,
            rows,
            discarded,
            failed: None,
        })
    }

    /// Runs already recorded (verified).
    pub fn done(&self) -> impl Iterator<Item = usize> + '_ {
        self.rows.keys().copied()
    }

    /// Whether `run` is recorded.
    pub fn contains(&self, run: usize) -> bool {
        self.rows.contains_key(&run)
    }

    /// Number of recorded runs.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether no run is recorded.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The journal lines dropped on opening (not trusted: their runs run again), each with
    /// its line number and the reason.
    pub fn discarded(&self) -> &[String] {
        &self.discarded
    }

    /// Appends the finished run `run`'s row (one `write` of the whole line), after checking
    /// that it is a row this sweep writes for that run ([`crate::row::verify`]). A failed
    /// write is cut back off the file, and nothing more is appended after it.
    pub fn record(&mut self, run: usize, row: &str) -> Result<(), JournalError> {
        let refuse = |path: &Path, message: String| JournalError::Row {
            path: path.to_path_buf(),
            message,
        };
        let found = verify(&self.sweep, row).map_err(|m| refuse(&self.path, m))?;
        if found != run {
            return Err(refuse(
                &self.path,
                format!("the row is run {found}'s, not run {run}'s"),
            ));
        }
        if let Some(m) = &self.failed {
            return Err(refuse(&self.path, format!("an earlier write failed ({m})")));
        }
        if self.rows.contains_key(&run) {
            return Ok(());
        }
        let line = format!("{row},{}\n", checksum(&self.sweep, row));
        if let Err(e) = self.file.write_all(line.as_bytes()) {
            // Best effort: a partial line would be dropped on resuming anyway.
            let _ = self.file.set_len(self.len);
            self.failed = Some(e.to_string());
            return Err(io(&self.path)(e));
        }
        self.len += line.len() as u64;
        self.rows.insert(run, row.to_owned());
        Ok(())
    }

    /// Writes `runs.csv` (header, rows in run order) once every run is recorded, and removes
    /// the journal. Returns the table's path.
    pub fn finish(self) -> Result<PathBuf, JournalError> {
        let missing = (0..self.sweep.runs())
            .filter(|r| !self.rows.contains_key(r))
            .count();
        if missing > 0 {
            return Err(JournalError::Mismatch {
                path: self.path,
                message: format!("{missing} runs are missing"),
            });
        }
        let mut text = header(&self.sweep);
        text.push('\n');
        for line in self.rows.values() {
            text.push_str(line);
            text.push('\n');
        }
        let out = self.dir.join(RUNS);
        let tmp = self.dir.join("runs.csv.tmp");
        if let Err(e) = std::fs::write(&tmp, text) {
            let _ = std::fs::remove_file(&tmp);
            return Err(io(&tmp)(e));
        }
        std::fs::rename(&tmp, &out).map_err(io(&out))?;
        drop(self.file);
        std::fs::remove_file(&self.path).map_err(io(&self.path))?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::outcome::{Metrics, Outcome, RunResult};
    use crate::row::row;
    use crate::spec::SweepFile;

    const PAPER: &str = include_str!("../../scenarios/paper.toml");

    fn sweep() -> Sweep {
        let text = "name = \"j\"\nbase = \"paper.toml\"\nsamples = 4\nseed = 2\n\
                    [[parameter]]\nkey = \"hand.mass\"\ndistribution = \"uniform\"\nlow = 1.0\nhigh = 2.0\n";
        let file: SweepFile = toml::from_str(text).unwrap();
        Sweep::from_parts(file, text, PAPER).unwrap()
    }

    /// A result as a run could end (the journal checks rows, it does not re-run them).
    fn result(run: usize) -> RunResult {
        RunResult {
            outcome: Outcome::Stable(Metrics {
                max_dx_after: 1e-3 * (run + 1) as f64,
                rms_dx: 0.25,
                final_dx: 1e-4,
                max_df_after: 0.125,
                max_observer_error_master: 2.0,
                max_observer_error_slave: 3.0,
                decay_rate: Some(2.5),
            }),
            theorem_holds: true,
            rate_bound: Some(0.3),
            converged: true,
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("teleop-journal-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn record_refuses_rows_this_sweep_does_not_write() {
        let s = sweep();
        let dir = scratch("record");
        let mut j = Journal::open(&dir, &s).unwrap();
        let good = row(&s.draw(1), &result(1));
        let refused =
            |j: &mut Journal, run: usize, r: &str| j.record(run, r).unwrap_err().to_string();
        // Was a debug_assert on the field count only.
        assert!(refused(&mut j, 1, &format!("{good},x")).contains("fields, the header has"));
        assert!(refused(&mut j, 2, &good).contains("the row is run 1's, not run 2's"));
        // A drawn value that is not the seed's, a number not written as the sweep writes it.
        let f: Vec<&str> = good.split(',').collect();
        let other_mass = [f[0], "1.5", &f[2..].join(",")].join(",");
        assert!(refused(&mut j, 1, &other_mass).contains("column hand.mass"));
        let padded = good.replacen(",0.25,", ",0.250,", 1);
        assert!(refused(&mut j, 1, &padded).contains("column rms_dx_m"));
        assert!(
            refused(&mut j, 9, &good.replacen('1', "9", 1)).contains("not a run of this sweep")
        );
        j.record(1, &good).unwrap();
        assert_eq!(j.done().collect::<Vec<_>>(), [1]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn resuming_trusts_only_verified_lines() {
        let s = sweep();
        let dir = scratch("resume");
        let mut j = Journal::open(&dir, &s).unwrap();
        for run in 0..4 {
            j.record(run, &row(&s.draw(run), &result(run))).unwrap();
        }
        drop(j);
        let path = dir.join(JOURNAL);
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        // Row 0 with its error metrics zeroed (the checksum left): was taken into runs.csv.
        let zeroed = lines[2].replacen(",0.001,", ",0.0,", 1);
        assert_ne!(zeroed, lines[2]);
        // Row 1 zeroed and resealed: the checksum matches, the row does not read back as
        // this sweep's (the metric would be 0.0, allowed — so change a drawn value instead).
        let f: Vec<&str> = lines[3].rsplitn(2, ',').collect();
        let forged_row = f[1].replacen(&f[1].split(',').nth(1).unwrap().to_string(), "1.5", 1);
        let resealed = format!("{forged_row},{}", checksum(&s, &forged_row));
        // Row 2 with a line break inside: two lines, neither a row.
        let broken = format!("{}\n{}", &lines[4][..7], &lines[4][7..]);
        let edited = format!(
            "{}\n{}\n{zeroed}\n{resealed}\n{broken}\n{}\n{}",
            lines[0],
            lines[1],
            lines[5],
            &lines[5][..9]
        );
        std::fs::write(&path, &edited).unwrap();
        let j = Journal::open(&dir, &s).unwrap();
        assert_eq!(j.done().collect::<Vec<_>>(), [3], "{:?}", j.discarded());
        let d = j.discarded().join("\n");
        assert!(d.contains("line 3: checksum"), "{d}");
        assert!(d.contains("line 4: run 1: column hand.mass"), "{d}");
        assert!(d.contains("line 5:") && d.contains("line 6:"), "{d}");
        assert!(d.contains("line 8: incomplete (cut off)"), "{d}");
        drop(j);
        // The torn line is cut off the file: appends start on a fresh line.
        let after = std::fs::read_to_string(&path).unwrap();
        assert!(
            after.ends_with('\n') && after.len() == edited.len() - 9,
            "{after:?}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_journal_that_is_not_a_file_or_of_another_sweep_is_refused() {
        let s = sweep();
        let dir = scratch("other");
        std::fs::create_dir_all(dir.join(JOURNAL)).unwrap();
        assert!(
            Journal::open(&dir, &s)
                .unwrap_err()
                .to_string()
                .contains("not a regular file")
        );
        std::fs::remove_dir(dir.join(JOURNAL)).unwrap();
        std::fs::write(
            dir.join(JOURNAL),
            "# teleop sweep j fingerprint 0 runs 4 journal 2\n",
        )
        .unwrap();
        assert!(
            Journal::open(&dir, &s)
                .unwrap_err()
                .to_string()
                .contains("holds another sweep")
        );
        // An empty file (nothing to lose) is a fresh journal.
        std::fs::write(dir.join(JOURNAL), "").unwrap();
        assert!(Journal::open(&dir, &s).unwrap().is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
