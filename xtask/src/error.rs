//! The one error type of xtask: every variant names the offending file, value or command.

use std::path::PathBuf;

/// Why an xtask command failed.
#[derive(Debug, thiserror::Error)]
pub enum XtaskError {
    /// Bad command line.
    #[error("{0}")]
    Usage(String),
    /// A file or directory could not be read or written.
    #[error("{action} `{path}`: {source}")]
    Io {
        /// What was being done (e.g. "reading").
        action: &'static str,
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An external program could not be started or exited with failure.
    #[error("`{command}` failed: {detail}")]
    Command {
        /// The command line, for the message.
        command: String,
        /// Exit status and/or captured stderr.
        detail: String,
    },
    /// `cargo metadata` output lacked something expected.
    #[error("cargo metadata: {0}")]
    Metadata(String),
    /// An FMU folder's declaration is missing, malformed or disagrees with its model.
    #[error("{}: {detail}", manifest.display())]
    FmuFolder {
        /// The folder's `Cargo.toml`.
        manifest: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A pinned header's content does not match its SHA-256.
    #[error(
        "header `{file}` has SHA-256 {actual}, expected {expected} (fmi-sys 0.6.0 as pinned); \
         refusing to generate bindings from unverified input"
    )]
    HeaderHash {
        /// Header file name.
        file: &'static str,
        /// Pinned digest.
        expected: &'static str,
        /// Digest of the file found.
        actual: String,
    },
    /// libclang could not be loaded.
    #[error("{0}")]
    Libclang(String),
    /// bindgen failed.
    #[error("bindgen failed on the FMI 2.0 headers: {0}")]
    Bindgen(String),
    /// The committed bindings differ from freshly generated ones.
    #[error("{0}")]
    Drift(String),
    /// Writing the FMU archive failed.
    #[error("writing FMU archive `{path}`: {detail}")]
    Zip {
        /// The archive.
        path: PathBuf,
        /// What went wrong.
        detail: String,
    },
    /// A packaged FMU does not work as its description says (the binary and the description
    /// disagree, or it does not load).
    #[error("checking the packaged `{fmu}`: {detail}")]
    PackageCheck {
        /// The archive.
        fmu: PathBuf,
        /// What went wrong.
        detail: String,
    },
    /// The shared library exports a wrong symbol set.
    #[error("{0}")]
    Symbols(String),
}

impl XtaskError {
    /// Wraps an I/O error with the action and path it concerns.
    pub fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
    ) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| XtaskError::Io {
            action,
            path,
            source,
        }
    }
}
