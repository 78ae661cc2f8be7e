//! The FMI 2.0 co-simulation C ABI written once, generic over a [`Model`].
//!
//! A model crate implements [`Model`] (its description, its typed semantics) and a thin
//! `cdylib` crate exports it with [`export_fmu!`]. Everything the standard's tables decide is
//! done here, once, for every model:
//!
//! - [`state_machine`]: the life cycle and the per-function table of allowed states;
//! - [`status`]: the status lattice;
//! - [`values`]: value references, types, causality/variability against the life cycle,
//!   NaN/Inf, declared `min`/`max` and enumeration items, checked before the model sees a
//!   value; every Real the model returns is checked finite;
//! - [`instance`]: the safe core of one instance (time handling of `fmi2DoStep`:
//!   communication point, step size, stop time; capabilities; FMU states);
//! - [`fmu_state`]: the registry of live FMU states (handles, never dereferenced) and the
//!   serialized framing (magic, version, GUID, length, CRC-32, life cycle and time);
//! - [`logging`]: categories, `fmi2SetDebugLogging`, messages buffered during a call;
//! - [`registry`]: the table of live instances that every `fmi2Component` is checked
//!   against (freed or foreign values are refused without being read);
//! - [`abi`]: the C functions (the crate's only `unsafe` code): caller arrays copied in and
//!   out through raw pointers, exclusive entry guarded by the registry's busy bit, messages
//!   delivered after the instance is released, `catch_unwind` everywhere;
//! - [`export_fmu!`]: the 34 `#[no_mangle]` symbols, each checked against its `fmi2-sys`
//!   `…TYPE`.
#![deny(unsafe_op_in_unsafe_fn)]

pub mod abi;
mod export;
pub mod fmu_state;
pub mod instance;
pub mod logging;
pub mod model;
pub mod registry;
pub mod state_machine;
pub mod status;
pub mod values;

/// The FMI C types ([`fmi2_sys`]), for the code [`export_fmu!`] expands to.
pub use fmi2_sys as sys;

pub use fmu_state::StateHandle;
pub use instance::{Instance, StatusKind, check_model};
pub use logging::{Log, Message};
pub use model::{Environment, Experiment, Model, ModelError, Severity, Step};
pub use state_machine::{Function, State};
pub use status::Status;

/// Relative tolerance of the time checks of `fmi2DoStep`: the communication point must equal
/// the FMU's time to `TIME_TOLERANCE · max(1, |t|)`, and a step may end that far past a
/// defined stop time. A master that accumulates `t += h` in double precision drifts by about
/// `n · ε · t` after `n` steps; `1e-9` admits 10⁶ steps of round-off while still catching a
/// skipped or repeated step of any size above a nanosecond at `t ≈ 1`.
pub const TIME_TOLERANCE: f64 = 1e-9;
