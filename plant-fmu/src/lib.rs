//! The plant sites of `teleop_sim::site` as FMI 2.0 co-simulation models for the generic layer
//! `fmi2-export`: the master arm with the operator's hand (`master_site`) and the slave arm
//! with its environment (`slave_site`), on the analytic equations of motion. Each is exported
//! by a thin `cdylib` crate (`fmus/master_site`, `fmus/slave_site`).
//!
//! - [`table`]: the one generator of the site FMUs' variable tables (shared names and value
//!   references), enumerations, capabilities and `<ModelStructure>`;
//! - [`start_values`]: the one mapping from a scenario to the start values by name;
//! - [`build`]: parameter values → site, each refusal naming the variable;
//! - [`model`]: [`MasterSiteModel`], [`SlaveSiteModel`] (the [`fmi2_export::Model`]s);
//! - [`state`]: the FMU-state payload.
#![forbid(unsafe_code)]

pub mod build;
pub mod model;
pub mod start_values;
pub mod state;
pub mod table;

pub use model::{MasterSiteModel, SlaveSiteModel};
pub use start_values::{Backend, start_values};

/// The model description of `master_site`.
pub fn master_description() -> &'static modeldesc::ModelDescription {
    <MasterSiteModel as fmi2_export::Model>::description()
}

/// The model description of `slave_site`.
pub fn slave_description() -> &'static modeldesc::ModelDescription {
    <SlaveSiteModel as fmi2_export::Model>::description()
}
