//! An FMU binary (named after the model identifier, see `Cargo.toml`): the analytic three-link master site of `plant-fmu`,
//! exported with the 34 FMI 2.0 co-simulation symbols of `fmi2-export`.

// No unsafe code of its own: what the macro expands to is written (and audited) in fmi2-export.
#![deny(unsafe_code)]

fmi2_export::export_fmu!(plant_fmu::MasterSite3LinkModel);
