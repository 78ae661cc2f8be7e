//! `teleop._native`: the Python extension module behind the `teleop` package.
//!
//! - [`run_scenario`]: one scenario (TOML text or JSON of the same tables) → the trajectory as
//!   one little-endian `f64` buffer with its column names, and the run summary as JSON (the
//!   Python side wraps them as numpy arrays and a dict);
//! - [`SweepSpec`]: a sweep (its file and base scenario texts, so that workers on other
//!   machines need no shared file system) and its runs' `runs.csv` rows;
//! - [`Journal`]: the resumable journal and the final `runs.csv`, `summary.md` and figures,
//!   exactly as `teleop sweep` writes them.
//!
//! Every simulation runs with the GIL released (`Python::detach`), so Python threads (and
//! Dask's) keep running while a run computes.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use std::path::PathBuf;
use std::time::Instant;
use teleop_core::TheoremReport;
use teleop_sim::record::COLUMNS;
use teleop_sim::scenario::{ControllerKind, ScenarioFile};
use teleop_sim::summary::Summary;
use teleop_sweep::spec::{Sweep, SweepFile};
use teleop_sweep::{journal, row};

create_exception!(
    _native,
    SimulationError,
    PyException,
    "A run stopped early: diverged, singular pose, plant or controller failure (the message \
     names the time and the signal)."
);

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Runs a scenario given as TOML text (`format = "toml"`) or as JSON of the same tables
/// (`format = "json"`, what the Python side makes of a dict). Returns
/// `(columns, data, rows, summary_json)`: `data` holds `rows × len(columns)` little-endian
/// `f64`, row by row.
#[pyfunction]
#[pyo3(signature = (text, format = "toml"))]
fn run_scenario<'py>(
    py: Python<'py>,
    text: &str,
    format: &str,
) -> PyResult<(Vec<&'static str>, Bound<'py, PyBytes>, usize, String)> {
    let file: ScenarioFile = match format {
        "toml" => toml::from_str(text).map_err(value_error)?,
        "json" => serde_json::from_str(text).map_err(value_error)?,
        other => {
            return Err(value_error(format!(
                "format {other:?}: use \"toml\" or \"json\""
            )));
        }
    };
    let s = file.build().map_err(value_error)?;
    if s.file.simulation.controller == ControllerKind::Fmu {
        return Err(value_error(
            "simulation.controller: the Python package runs the native controller (the FMU \
             equals it bit for bit); use `teleop run` for the FMU",
        ));
    }
    let started = Instant::now();
    let result = py.detach(|| teleop_sweep::outcome::simulate(&s));
    let wall = started.elapsed().as_secs_f64();
    let traj =
        result.map_err(|e| SimulationError::new_err(format!("scenario {}: {e}", s.file.name)))?;
    let report = TheoremReport::new(&s.controller.gains);
    let summary = Summary::new(&traj, &s, &report, wall).map_err(value_error)?;
    let json = serde_json::to_string(&summary).map_err(value_error)?;
    let mut data = Vec::with_capacity(traj.samples.len() * COLUMNS.len() * 8);
    for sample in &traj.samples {
        for v in sample.values() {
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok((
        COLUMNS.to_vec(),
        PyBytes::new(py, &data),
        traj.samples.len(),
        json,
    ))
}

/// A sweep and its runs.
#[pyclass(frozen, module = "teleop._native")]
struct SweepSpec {
    sweep: Sweep,
    text: String,
    base_text: String,
}

#[pymethods]
impl SweepSpec {
    /// Loads a sweep file (its base scenario resolved relative to it).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let text = teleop_sim::text_file::read(&path).map_err(PyOSError::new_err)?;
        let file: SweepFile =
            toml::from_str(&text).map_err(|e| value_error(format!("{}: {e}", path.display())))?;
        let base_path = path
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .join(&file.base);
        let base_text = teleop_sim::text_file::read(&base_path)
            .map_err(|e| value_error(format!("{}: base: {e}", path.display())))?;
        Self::from_texts(&text, &base_text)
            .map_err(|e| value_error(format!("{}: {e}", path.display())))
    }

    /// A sweep from its file's text and its base scenario's text.
    #[staticmethod]
    fn from_texts(text: &str, base_text: &str) -> PyResult<Self> {
        let file: SweepFile = toml::from_str(text).map_err(value_error)?;
        let sweep = Sweep::from_parts(file, text, base_text).map_err(value_error)?;
        Ok(Self {
            sweep,
            text: text.to_string(),
            base_text: base_text.to_string(),
        })
    }

    /// The sweep file's text.
    #[getter]
    fn text(&self) -> &str {
        &self.text
    }

    /// The base scenario's text.
    #[getter]
    fn base_text(&self) -> &str {
        &self.base_text
    }

    /// The sweep's name.
    #[getter]
    fn name(&self) -> &str {
        &self.sweep.file.name
    }

    /// Number of runs.
    #[getter]
    fn runs(&self) -> usize {
        self.sweep.runs()
    }

    /// Identity of the sweep (file and base texts), as in the journal.
    #[getter]
    fn fingerprint(&self) -> String {
        format!("{:016x}", self.sweep.fingerprint)
    }

    /// The `runs.csv` header.
    #[getter]
    fn header(&self) -> String {
        row::header(&self.sweep)
    }

    /// Builds every run's scenario (ValueError naming the run and the values if one is bad).
    fn check(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| self.sweep.check_all()).map_err(value_error)
    }

    /// Simulates the given runs (GIL released) and returns their `runs.csv` rows.
    fn rows(&self, py: Python<'_>, runs: Vec<usize>) -> PyResult<Vec<String>> {
        if let Some(r) = runs.iter().find(|r| **r >= self.sweep.runs()) {
            return Err(value_error(format!(
                "run {r} is beyond the sweep's {} runs",
                self.sweep.runs()
            )));
        }
        py.detach(|| {
            runs.iter()
                .map(|&r| teleop_sweep::execute::run_row(&self.sweep, r))
                .collect::<Result<Vec<_>, _>>()
        })
        .map_err(value_error)
    }
}

/// The resumable journal of a sweep in an output directory.
#[pyclass(module = "teleop._native")]
struct Journal {
    journal: Option<journal::Journal>,
    dir: PathBuf,
    sweep: Sweep,
}

#[pymethods]
impl Journal {
    /// Opens (resuming) or creates the journal of `spec` in `dir`.
    #[new]
    fn new(spec: &SweepSpec, dir: PathBuf) -> PyResult<Self> {
        let j = journal::Journal::open(&dir, &spec.sweep)
            .map_err(|e| PyOSError::new_err(e.to_string()))?;
        Ok(Self {
            journal: Some(j),
            dir,
            sweep: spec.sweep.clone(),
        })
    }

    /// Runs already recorded.
    fn done(&self) -> PyResult<Vec<usize>> {
        Ok(self.open()?.done().collect())
    }

    /// Runs not recorded yet, in run order.
    fn pending(&self) -> PyResult<Vec<usize>> {
        let j = self.open()?;
        Ok((0..self.sweep.runs()).filter(|r| !j.contains(*r)).collect())
    }

    /// Journal lines dropped on opening (not trusted: their runs are pending again), each
    /// with its line number and the reason.
    fn discarded(&self) -> PyResult<Vec<String>> {
        Ok(self.open()?.discarded().to_vec())
    }

    /// Appends a finished run's row (ValueError if it is not the row this sweep writes for
    /// run `run`, OSError if the file cannot be written).
    fn record(&mut self, run: usize, row: &str) -> PyResult<()> {
        let j = self
            .journal
            .as_mut()
            .ok_or_else(|| value_error("the journal is finished"))?;
        j.record(run, row).map_err(|e| match e {
            journal::JournalError::Row { .. } => value_error(e),
            _ => PyOSError::new_err(e.to_string()),
        })
    }

    /// Writes `runs.csv` (all runs needed), `summary.md` and the figures; removes the journal.
    /// Returns the paths written.
    fn finish(&mut self, py: Python<'_>) -> PyResult<Vec<PathBuf>> {
        let j = self
            .journal
            .take()
            .ok_or_else(|| value_error("the journal is finished"))?;
        let (dir, sweep) = (&self.dir, &self.sweep);
        py.detach(|| {
            let runs = j.finish().map_err(|e| e.to_string())?;
            let (summary, figures) =
                teleop_sweep::report::write(dir, sweep).map_err(|e| e.to_string())?;
            let mut out = vec![runs, summary];
            out.extend(figures);
            Ok::<_, String>(out)
        })
        .map_err(PyOSError::new_err)
    }
}

impl Journal {
    fn open(&self) -> PyResult<&journal::Journal> {
        self.journal
            .as_ref()
            .ok_or_else(|| value_error("the journal is finished"))
    }
}

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add_class::<SweepSpec>()?;
    m.add_class::<Journal>()?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add("COLUMNS", COLUMNS.to_vec())?;
    Ok(())
}
