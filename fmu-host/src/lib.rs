//! A small safe host that loads an FMI 2.0 co-simulation FMU with dlopen.
//!
//! - [`archive`]: unpacks a `.fmu` (zip) into a temporary directory removed on drop;
//! - [`description`]: a light reader of `modelDescription.xml` (identity, capabilities, the
//!   variable list);
//! - [`library`]: `dlopen` of `binaries/linux64/<modelIdentifier>.so` and every FMI 2.0
//!   common and co-simulation function resolved by name into the `fmi2-sys` `…TYPE`s;
//! - [`logging`]: the logger callback, collecting each instance's messages;
//! - [`instance`]: the safe [`Fmu`] / [`Instance`] API (life cycle, get/set by value
//!   reference, steps, FMU states, directional derivatives), freeing on drop;
//! - [`controller`]: [`FmuController`], the FMU as a `teleop_sim` sampled controller;
//! - [`components`]: the FMUs as components of the co-simulation master
//!   (`teleop_sim::cosim`);
//! - [`system`]: the three-FMU system (controller, master and slave sites) of a scenario as
//!   an SSP 1.0 package, and its run in the co-simulation master with any part native or an
//!   FMU ([`system::run_system`]; its exact coupling is continuous mode through FMUs).
//!
//! `unsafe` code is confined to [`library`], [`logging`] and [`instance`] (the FFI), each
//! block with a `// SAFETY:` comment.
//!
//! ```no_run
//! use fmu_host::{Fmu, InstanceOptions};
//! let fmu = Fmu::open("target/fmu/dob_teleop.fmu")?;
//! let mut inst = fmu.instantiate(&InstanceOptions::new("demo"))?;
//! inst.setup_experiment(0.0, None)?;
//! inst.enter_initialization_mode()?;
//! inst.exit_initialization_mode()?;
//! let f1 = fmu.vr("master.f[1]")?;
//! let mut out = [0.0];
//! inst.get_real(&[f1], &mut out)?;
//! inst.do_step(0.0, 1e-3)?;
//! # Ok::<(), fmu_host::HostError>(())
//! ```
#![deny(unsafe_op_in_unsafe_fn)]

pub mod archive;
pub mod components;
pub mod controller;
pub mod description;
pub mod error;
pub mod instance;
pub mod library;
pub mod logging;
pub mod system;

pub use controller::FmuController;
pub use description::{ModelDescription, ScalarType, VariableInfo};
pub use error::{CallError, HostError, Status};
pub use instance::{Fmu, FmuState, Instance, InstanceOptions};
pub use logging::LogMessage;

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
