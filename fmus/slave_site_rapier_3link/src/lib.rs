//! An FMU binary (named after the model identifier, see `Cargo.toml`): the three-link rapier slave site of
//! `plant-fmu` (one rapier2d-f64 world of its own, task space `(x, y, φ)`), exported with the
//! 34 FMI 2.0 co-simulation symbols of `fmi2-export`.

// No unsafe code of its own: what the macro expands to is written (and audited) in fmi2-export.
#![deny(unsafe_code)]

fmi2_export::export_fmu!(plant_fmu::SlaveSiteRapier3LinkModel);
