//! A small safe importer of FMI 2.0 co-simulation FMUs, loaded with dlopen.
//!
//! - [`archive`]: unpacks a `.fmu` (zip) into a temporary directory removed on drop;
//! - [`description`]: a light reader of `modelDescription.xml` (identity, capabilities, the
//!   variable list);
//! - [`unpacked`]: an archive unpacked and its description read and checked, nothing loaded
//!   (what a host can check of an FMU without running it);
//! - [`library`]: `dlopen` of `binaries/linux64/<modelIdentifier>.so` and every FMI 2.0
//!   common and co-simulation function resolved by name into the `fmi2-sys` `…TYPE`s;
//! - [`logging`]: the logger callback, collecting each instance's messages;
//! - [`instance`]: the safe [`Fmu`] / [`Instance`] API (life cycle, get/set by value
//!   reference, steps, FMU states, directional derivatives), freeing on drop.
//!
//! `unsafe` code is confined to [`library`], [`logging`] and [`instance`] (the FFI), each
//! block with a `// SAFETY:` comment.
//!
//! ```no_run
//! use fmi2_import::{Fmu, InstanceOptions};
//! let fmu = Fmu::open("model.fmu")?;
//! let mut inst = fmu.instantiate(&InstanceOptions::new("demo"))?;
//! inst.setup_experiment(0.0, None)?;
//! inst.enter_initialization_mode()?;
//! inst.exit_initialization_mode()?;
//! let y = fmu.vr("y")?;
//! let mut out = [0.0];
//! inst.get_real(&[y], &mut out)?;
//! inst.do_step(0.0, 1e-3)?;
//! # Ok::<(), fmi2_import::HostError>(())
//! ```
#![deny(unsafe_op_in_unsafe_fn)]

pub mod archive;
pub mod description;
pub mod error;
pub mod instance;
pub mod library;
pub mod logging;
pub mod unpacked;

pub use description::{ModelDescription, ScalarType, VariableInfo};
pub use error::{CallError, HostError, Status};
pub use instance::{Fmu, FmuState, Instance, InstanceOptions};
pub use logging::LogMessage;
pub use unpacked::Unpacked;
