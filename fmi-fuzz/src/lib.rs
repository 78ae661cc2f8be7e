//! `fmi-fuzz`: a seeded, reproducible call-sequence fuzzer for any FMI 2.0 co-simulation FMU,
//! with a valgrind memcheck driver and a thread-determinism check.
//!
//! - [`fmu`]: unpack the `.fmu`, read `modelDescription.xml`, `dlopen` the binary and resolve
//!   the 34 common + co-simulation functions (raw `fmi2-sys` function types);
//! - [`callbacks`]: the host's C-variadic logger (`csrc/callbacks.c`), per-instance message
//!   sinks, re-entrant calls from the logger;
//! - [`oracle`]: **the documented call-state table** and life-cycle rules (the one place to
//!   change if the table changes);
//! - [`action`]: one recorded call with its (possibly bad) arguments, as JSON;
//! - [`generate`]: the seeded generator; [`executor`]: runs actions, checks invariants,
//!   tracks instances, FMU states and serializations; [`check`]: the status checks;
//! - [`driver`], [`supervisor`]: the loop, the watchdog, child processes that turn crashes and
//!   hangs into findings, replay files, minimization; [`replay`]: the file format;
//! - [`expect`]: known-defect lists; [`memcheck`]: valgrind; [`threads`]: 8 threads vs one;
//!   [`sequences`]: valid sequences (memcheck cycles, thread sequences); [`corpus`]: building a
//!   replay corpus.
#![deny(unsafe_op_in_unsafe_fn)]

pub mod action;
pub mod callbacks;
pub mod check;
pub mod corpus;
pub mod driver;
pub mod error;
pub mod executor;
pub mod expect;
pub mod finding;
pub mod fmu;
pub mod generate;
pub mod memcheck;
pub mod memory;
pub mod oracle;
pub mod replay;
pub mod rng;
pub mod sequences;
pub mod supervisor;
pub mod threads;

pub use error::FuzzError;
pub use finding::Finding;
pub use fmu::FmuFile;

/// Runs `count` cycles of [`sequences::cycle`] in this process; the first failed status or
/// finding is an error naming the cycle and call.
pub fn cycles(fmu: &FmuFile, count: u64) -> Result<(), String> {
    let mut exec = executor::Executor::new(fmu).map_err(|e| e.to_string())?;
    let actions = sequences::cycle(fmu);
    for c in 0..count {
        for (i, a) in actions.iter().enumerate() {
            let o = exec.execute(a);
            if o.skipped
                || !o.findings.is_empty()
                || !o.status.is_none_or(oracle::status::succeeded)
            {
                return Err(format!(
                    "cycle {c}, call #{i} {}: status {:?}, findings {:?}",
                    o.func,
                    o.status.map(oracle::status::name),
                    o.findings
                        .iter()
                        .map(ToString::to_string)
                        .collect::<Vec<_>>()
                ));
            }
        }
    }
    Ok(())
}

/// The directory `cargo xtask package` writes FMUs to: `$CARGO_TARGET_DIR/fmu` or
/// `<workspace>/target/fmu`.
pub fn default_fmu_dir() -> std::path::PathBuf {
    let workspace = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // A relative CARGO_TARGET_DIR is relative to the workspace root, where cargo is run.
    std::env::var_os("CARGO_TARGET_DIR")
        .map_or_else(|| workspace.join("target"), |d| workspace.join(d))
        .join("fmu")
}
