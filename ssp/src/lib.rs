//! SSP 1.0 system structure packages (`.ssp`): the part of the standard a system of FMI 2.0
//! co-simulation FMUs needs, written so that fmpy, Ecos and libcosim load it, and read back.
//!
//! - [`model`]: components with typed connectors and parameter sets, connections, the default
//!   experiment;
//! - [`write`]: `SystemStructure.ssd`, the `.ssv` parameter sets and the deterministic archive;
//! - [`read`]: an archive back into a [`model::SystemStructure`].
#![forbid(unsafe_code)]

pub mod model;
pub mod read;
pub mod write;

pub use model::{
    Component, Connection, ConnectionGroup, Connector, ConnectorKind, ConnectorType,
    DefaultExperiment, Parameter, ParameterSet, ParameterValue, SystemStructure,
};
pub use read::Package;

/// What went wrong writing or reading a package.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The structure or a document is not what SSP 1.0 (or this reader) accepts.
    #[error("{0}")]
    Invalid(String),
}
