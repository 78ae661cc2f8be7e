//! The CLI's errors and their exit codes.

use std::path::PathBuf;
use teleop_sim::closed_loop::SimError;
use teleop_sim::summary::SummaryError;

/// Exit code of a run that failed while simulating (diverged, plant or controller error).
pub const EXIT_RUN_FAILED: u8 = 3;
/// Exit code of every other failure (bad scenario, missing file, I/O).
pub const EXIT_INPUT: u8 = 1;

/// Everything that makes a `teleop` command fail.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The scenario file cannot be read or is invalid (the message names the field or key).
    #[error("scenario: {0}")]
    Scenario(String),
    /// The plant could not be built from the scenario.
    #[error("{plant} plant: {message}")]
    PlantBuild {
        /// Which plant.
        plant: &'static str,
        /// Its builder's message.
        message: String,
    },
    /// The simulation stopped (divergence names the time and the signal).
    #[error("scenario {scenario}: {source}")]
    Simulation {
        /// Scenario name.
        scenario: String,
        /// Why it stopped.
        source: SimError,
    },
    /// The run's summary cannot be computed.
    #[error("summary: {0}")]
    Summary(#[from] SummaryError),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error("figure {}: {message}", path.display())]
    Figure {
        /// The PNG.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The packaged FMUs are not where they were looked for (the message names the places).
    #[error("FMUs: {0}")]
    Fmus(String),
    /// The SSP package could not be exported.
    #[error("export-ssp: {0}")]
    Export(String),
    /// A command-line value is out of range.
    #[error("--{option}: {message}")]
    Option {
        /// The option's long name.
        option: &'static str,
        /// What is wrong.
        message: String,
    },
}

impl CliError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Simulation { .. } => EXIT_RUN_FAILED,
            _ => EXIT_INPUT,
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }
}
