//! An FMU binary (named after the model identifier, see `Cargo.toml`): the controller model of `controller-fmu`, exported with the 34
//! FMI 2.0 co-simulation symbols of `fmi2-export`. Nothing else lives here, so that model
//! crates can be linked together into one binary without duplicate `fmi2…` symbols.

// No unsafe code of its own: what the macro expands to is written (and audited) in fmi2-export.
#![deny(unsafe_code)]

fmi2_export::export_fmu!(controller_fmu::ControllerModel);
