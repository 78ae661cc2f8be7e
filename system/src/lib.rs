//! The teleoperation system on FMUs, imported with [`fmi2_import`]:
//!
//! - [`controller`]: [`FmuController`], the controller FMU as a `teleop_sim` sampled
//!   controller;
//! - [`components`]: the FMUs as components of the co-simulation master
//!   (`teleop_sim::cosim`);
//! - [`system`]: the three-FMU system (controller, master and slave sites) of a scenario as
//!   an SSP 1.0 package, and its run in the co-simulation master with any part native or an
//!   FMU ([`system::run_system`]; its exact coupling is continuous mode through FMUs).
#![deny(unsafe_code)]

pub mod components;
pub mod controller;
pub mod system;

pub use controller::FmuController;

/// Where `scripts/test` (`cargo xtask package`) puts the packaged FMU: under
/// `$CARGO_TARGET_DIR/fmu/` if that variable is set, else `<workspace>/target/fmu/`.
pub fn default_fmu_path() -> std::path::PathBuf {
    let workspace = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // A relative CARGO_TARGET_DIR is relative to the workspace root, where cargo is run.
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(|d| workspace.join(d))
        .unwrap_or_else(|| workspace.join("target"));
    target.join("fmu").join("dob_teleop.fmu")
}
