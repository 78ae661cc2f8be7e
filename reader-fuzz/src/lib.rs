//! Structured fuzzing of the readers of the project: scenario files, sweep files, sweep
//! journals, SSP packages, FMU archives and model descriptions (read by the importer) and
//! serialized FMU states, on the stable toolchain.
//!
//! - [`driver`]: the one driver every reader shares (inputs from seeds, the invariants, the
//!   findings);
//! - [`formats`]: structured mutators of TOML, line-based text, XML and zip archives;
//! - [`zip_layout`]: changes of a zip archive's own structure (names, headers, data);
//! - [`targets`]: the readers, one file each.
//!
//! A smoke run is a test (`cargo test --release -p reader-fuzz`); the long run is the
//! `reader-fuzz` command (`cargo run --release -p reader-fuzz -- --minutes 10`), whose
//! supervisor runs the inputs in a worker process so that an abort or a hang is recorded
//! with the input that caused it.

pub mod driver;
pub mod formats;
pub mod targets;
pub mod zip_layout;
