//! Errors of the fuzzer itself (bad command-line input, unreadable files, a broken FMU
//! archive). Invariant violations found in an FMU are not errors but [`crate::finding`]s.

/// Something the fuzzer could not do, naming what was wrong.
#[derive(Debug, thiserror::Error)]
pub enum FuzzError {
    /// The `.fmu` could not be unpacked or read.
    #[error("{fmu}: {message}")]
    Fmu {
        /// The archive.
        fmu: String,
        /// What was wrong.
        message: String,
    },
    /// The model description is malformed.
    #[error("modelDescription.xml: {0}")]
    Description(String),
    /// `dlopen` failed.
    #[error("cannot load {library}: {message}")]
    Load {
        /// The shared library.
        library: String,
        /// The loader's message.
        message: String,
    },
    /// The library lacks an FMI function.
    #[error("{library} does not export {function}")]
    MissingFunction {
        /// The shared library.
        library: String,
        /// The missing function.
        function: &'static str,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A replay file, expectation file or valgrind report is malformed.
    #[error("{path}: {message}")]
    Format {
        /// The file (with a line number where known).
        path: String,
        /// What was wrong.
        message: String,
    },
    /// A command-line argument or combination is invalid.
    #[error("{0}")]
    Usage(String),
    /// A sub-process (the supervised child, valgrind) could not be run.
    #[error("running {program}: {message}")]
    Process {
        /// The program.
        program: String,
        /// What went wrong.
        message: String,
    },
}

impl FuzzError {
    /// An [`FuzzError::Io`] for `path`.
    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        FuzzError::Io {
            path: path.as_ref().display().to_string(),
            source,
        }
    }
}
