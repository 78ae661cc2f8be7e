//! An FMU binary (named after the model identifier, see `Cargo.toml`): the three-link controller model of `controller-fmu`
//! (`DobController<3, PlanarArm<3>, PlanarArm<3>>` in the task space `(x, y, φ)`), exported
//! with the 34 FMI 2.0 co-simulation symbols of `fmi2-export`. Nothing else lives here, so
//! that model crates can be linked together into one binary without duplicate `fmi2…`
//! symbols.

// No unsafe code of its own: what the macro expands to is written (and audited) in fmi2-export.
#![deny(unsafe_code)]

fmi2_export::export_fmu!(controller_fmu::ThreeLinkModel);
