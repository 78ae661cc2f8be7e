//! `runs.csv` and the journal that makes a sweep resumable.
//!
//! While a sweep runs, every finished run is appended to `DIR/runs.journal` as one complete
//! CSV line written with a single `write` call (the first line identifies the sweep by its
//! fingerprint, the second is the header). A killed sweep leaves at most one incomplete last
//! line, which is ignored; started again with the same sweep file and `--out`, it skips every
//! run already in the journal. When all runs are there, `runs.csv` is written with the rows in
//! run order and the journal is removed. Rows are formatted from the results alone (numbers as
//! Rust's shortest round-trip decimal), so `runs.csv` does not depend on the order in which
//! runs finished, the thread count or the machine.

use crate::outcome::{Outcome, RunResult};
use crate::spec::{Draw, Sweep};
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use toml::Value;

/// The journal's file name.
pub const JOURNAL: &str = "runs.journal";
/// The table's file name.
pub const RUNS: &str = "runs.csv";

/// The columns after the parameters.
pub const RESULT_COLUMNS: [&str; 14] = [
    "outcome",
    "time_s",
    "cause",
    "max_dx_after_m",
    "rms_dx_m",
    "final_dx_m",
    "max_df_after_n",
    "max_observer_error_master_n",
    "max_observer_error_slave_n",
    "decay_rate_per_s",
    "converged",
    "theorem_holds",
    "rate_bound_per_s",
    "outcome_matches_theorem",
];

/// A field, quoted when it holds a comma, a quote or a line break.
pub fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A number as its shortest round-trip decimal (`NaN` never occurs in a row: absent is empty).
pub fn number(v: f64) -> String {
    format!("{v:?}")
}

fn value(v: &Value) -> String {
    match v {
        Value::Float(f) => number(*f),
        Value::Integer(i) => i.to_string(),
        Value::Boolean(b) => b.to_string(),
        Value::String(s) => field(s),
        other => field(&other.to_string()),
    }
}

/// The header of `runs.csv` for `sweep`.
pub fn header(sweep: &Sweep) -> String {
    let mut cols = vec!["run".to_string()];
    cols.extend(sweep.parameters.iter().map(|p| field(&p.name)));
    cols.extend(RESULT_COLUMNS.iter().map(|c| c.to_string()));
    cols.join(",")
}

/// One row (without the line break).
pub fn row(draw: &Draw, r: &RunResult) -> String {
    let mut f: Vec<String> = vec![draw.run.to_string()];
    f.extend(draw.values.iter().map(value));
    let opt = |v: Option<f64>| v.map_or(String::new(), number);
    match &r.outcome {
        Outcome::Stable(m) => {
            f.extend(["stable".into(), String::new(), String::new()]);
            f.extend(
                [
                    m.max_dx_after,
                    m.rms_dx,
                    m.final_dx,
                    m.max_df_after,
                    m.max_observer_error_master,
                    m.max_observer_error_slave,
                ]
                .map(number),
            );
            f.push(opt(m.decay_rate));
        }
        Outcome::Diverged { time, cause } | Outcome::Singular { time, cause } => {
            let label = if matches!(r.outcome, Outcome::Singular { .. }) {
                "singular"
            } else {
                "diverged"
            };
            f.extend([
                label.into(),
                opt(time.is_finite().then_some(*time)),
                field(cause),
            ]);
            f.extend(std::iter::repeat_n(String::new(), 7));
        }
    }
    f.push(r.converged.to_string());
    f.push(r.theorem_holds.to_string());
    f.push(opt(r.rate_bound));
    f.push((r.converged == r.theorem_holds).to_string());
    f.join(",")
}

/// Splits a CSV line into fields (quotes as [`field`] writes them).
pub fn split(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', true) => quoted = false,
            ('"', false) if cur.is_empty() => quoted = true,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// The first line of a journal.
fn identity(sweep: &Sweep) -> String {
    format!(
        "# teleop sweep {} fingerprint {:016x} runs {}",
        sweep.file.name.replace('\n', " "),
        sweep.fingerprint,
        sweep.runs()
    )
}

/// Why the output directory cannot be used.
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
    /// The directory holds another sweep's journal.
    #[error("{}: {message}", path.display())]
    Mismatch {
        /// The journal.
        path: PathBuf,
        /// What differs.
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
    path: PathBuf,
    file: File,
    rows: BTreeMap<usize, String>,
    columns: usize,
}

impl Journal {
    /// Opens (resuming) or creates the journal of `sweep` in `dir`.
    pub fn open(dir: &Path, sweep: &Sweep) -> Result<Self, JournalError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let path = dir.join(JOURNAL);
        let id = identity(sweep);
        let head = header(sweep);
        let columns = split(&head).len();
        let mut rows = BTreeMap::new();
        if path.exists() {
            let text = std::fs::read_to_string(&path).map_err(io(&path))?;
            let mut lines = text.split_inclusive('\n');
            let first = lines.next().unwrap_or("").trim_end();
            if first != id {
                return Err(JournalError::Mismatch {
                    path,
                    message: format!(
                        "holds another sweep (`{first}`, this one is `{id}`): use another --out \
                         or delete the journal"
                    ),
                });
            }
            for line in lines {
                // A line without its line break was being written when the sweep stopped.
                let Some(line) = line.strip_suffix('\n') else {
                    continue;
                };
                if line == head {
                    continue;
                }
                let f = split(line);
                if f.len() != columns {
                    continue;
                }
                if let Ok(run) = f[0].parse::<usize>()
                    && run < sweep.runs()
                {
                    rows.entry(run).or_insert_with(|| line.to_string());
                }
            }
            // Drop a torn last line so that appends start on a fresh line.
            if !text.is_empty() && !text.ends_with('\n') {
                let keep = text.rfind('\n').map_or(0, |i| i + 1);
                let f = OpenOptions::new()
                    .write(true)
                    .open(&path)
                    .map_err(io(&path))?;
                f.set_len(keep as u64).map_err(io(&path))?;
            }
        } else {
            std::fs::write(&path, format!("{id}\n{head}\n")).map_err(io(&path))?;
        }
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(io(&path))?;
        Ok(Self {
            path,
            file,
            rows,
            columns,
        })
    }

    /// Runs already recorded.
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

    /// Appends a finished run (one `write` of the whole line).
    pub fn record(&mut self, run: usize, line: &str) -> Result<(), JournalError> {
        debug_assert_eq!(split(line).len(), self.columns);
        if self.rows.contains_key(&run) {
            return Ok(());
        }
        self.file
            .write_all(format!("{line}\n").as_bytes())
            .map_err(io(&self.path))?;
        self.rows.insert(run, line.to_string());
        Ok(())
    }

    /// Writes `runs.csv` (header, rows in run order) once every run is recorded, and removes
    /// the journal. Returns the table's path.
    pub fn finish(self, dir: &Path, sweep: &Sweep) -> Result<PathBuf, JournalError> {
        let missing = (0..sweep.runs())
            .filter(|r| !self.rows.contains_key(r))
            .count();
        if missing > 0 {
            return Err(JournalError::Mismatch {
                path: self.path,
                message: format!("{missing} runs are missing"),
            });
        }
        let mut text = header(sweep);
        text.push('\n');
        for line in self.rows.values() {
            text.push_str(line);
            text.push('\n');
        }
        let out = dir.join(RUNS);
        let tmp = dir.join("runs.csv.tmp");
        std::fs::write(&tmp, text).map_err(io(&tmp))?;
        std::fs::rename(&tmp, &out).map_err(io(&out))?;
        drop(self.file);
        std::fs::remove_file(&self.path).map_err(io(&self.path))?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_round_trip_through_split() {
        let fields = ["12", "a,b", "say \"hi\"", "", "1e-7"];
        let line: Vec<String> = fields.iter().map(|f| field(f)).collect();
        assert_eq!(split(&line.join(",")), fields);
        assert_eq!(number(0.1), "0.1");
        assert_eq!(number(1e-7), "1e-7");
        assert_eq!(number(2.0), "2.0");
    }
}
