//! Typed errors of the host: what failed, with the FMI status and the FMU's own messages.

use crate::logging::LogMessage;
use std::fmt;

/// An FMI 2.0 status (`fmi2Status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Status {
    /// `fmi2OK`.
    Ok,
    /// `fmi2Warning`.
    Warning,
    /// `fmi2Discard`.
    Discard,
    /// `fmi2Error`.
    Error,
    /// `fmi2Fatal`.
    Fatal,
    /// `fmi2Pending`.
    Pending,
}

impl Status {
    /// The status of a raw `fmi2Status`; `None` for a value outside the enum.
    pub fn from_raw(raw: fmi2_sys::fmi2Status) -> Option<Self> {
        use fmi2_sys::*;
        #[allow(non_upper_case_globals)]
        Some(match raw {
            fmi2OK => Self::Ok,
            fmi2Warning => Self::Warning,
            fmi2Discard => Self::Discard,
            fmi2Error => Self::Error,
            fmi2Fatal => Self::Fatal,
            fmi2Pending => Self::Pending,
            _ => return None,
        })
    }

    /// The C enumerator's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "fmi2OK",
            Self::Warning => "fmi2Warning",
            Self::Discard => "fmi2Discard",
            Self::Error => "fmi2Error",
            Self::Fatal => "fmi2Fatal",
            Self::Pending => "fmi2Pending",
        }
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An FMI function that returned `fmi2Discard`, `fmi2Error`, `fmi2Fatal` or `fmi2Pending`
/// (or null, for `fmi2Instantiate`), with the messages the FMU logged during the call.
#[derive(Debug, Clone, PartialEq)]
pub struct CallError {
    /// The function called, e.g. `fmi2DoStep`.
    pub function: &'static str,
    /// Its status (`Error` for a null `fmi2Instantiate`).
    pub status: Status,
    /// What the FMU logged during the call.
    pub messages: Vec<LogMessage>,
}

impl CallError {
    /// Whether any message of the call contains `needle`.
    pub fn mentions(&self, needle: &str) -> bool {
        self.messages.iter().any(|m| m.message.contains(needle))
    }
}

impl fmt::Display for CallError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} returned {}", self.function, self.status)?;
        for m in &self.messages {
            write!(f, "; {}: {}", m.category, m.message)?;
        }
        Ok(())
    }
}

impl std::error::Error for CallError {}

/// Why the host could not do what was asked.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The `.fmu` is not a readable zip archive.
    #[error("{path}: not a readable FMU archive: {message}")]
    Archive {
        /// The archive.
        path: String,
        /// What the zip reader said.
        message: String,
    },
    /// `modelDescription.xml` is malformed or lacks something the host needs.
    #[error("modelDescription.xml: {0}")]
    Description(String),
    /// The shared library could not be loaded.
    #[error("cannot load {path}: {message}")]
    Load {
        /// The library.
        path: String,
        /// What the dynamic loader said.
        message: String,
    },
    /// The library does not export an FMI function.
    #[error("{path} does not export {function}")]
    MissingFunction {
        /// The library.
        path: String,
        /// The missing symbol.
        function: &'static str,
    },
    /// No variable of that name in the model description.
    #[error("no variable named {0:?} in modelDescription.xml")]
    UnknownVariable(String),
    /// A variable exists but has another type than the call needs.
    #[error("variable {name:?} is {actual:?}, not {expected:?}")]
    VariableType {
        /// Its name.
        name: String,
        /// The type needed.
        expected: crate::description::ScalarType,
        /// Its type.
        actual: crate::description::ScalarType,
    },
    /// Arrays of different lengths were passed for one call.
    #[error("{function}: {what}")]
    Argument {
        /// The function.
        function: &'static str,
        /// What is inconsistent.
        what: String,
    },
    /// The FMU reported a value the host refuses to use (a size above a limit).
    #[error("{function}: the FMU reported {what}")]
    Reported {
        /// The function that reported it.
        function: &'static str,
        /// What it reported, and the limit.
        what: String,
    },
    /// An FMI call failed.
    #[error(transparent)]
    Call(#[from] CallError),
}

impl HostError {
    /// The failed call, if this is an FMI call error.
    pub fn call(&self) -> Option<&CallError> {
        match self {
            Self::Call(c) => Some(c),
            _ => None,
        }
    }
}
