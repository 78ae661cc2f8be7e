//! The plant sites of `teleop_sim::site` as FMI 2.0 co-simulation models for the generic layer
//! `fmi2-export`: the master arm with the operator's hand (`master_site`) and the slave arm
//! with its environment (`slave_site`), on the analytic equations of motion, and the same on
//! rapier2d (`master_site_rapier`, `slave_site_rapier`, with the rigid wall). Each is exported
//! by a thin `cdylib` crate (`fmus/master_site`, `fmus/slave_site`, `fmus/master_site_rapier`,
//! `fmus/slave_site_rapier`). The same for planar three-link arms in the task space
//! `(x, y, φ)` on the analytic equations: `master_site_3link`, `slave_site_3link`
//! ([`three_link`], crates `fmus/master_site_3link`, `fmus/slave_site_3link`), and on rapier:
//! `master_site_rapier_3link`, `slave_site_rapier_3link` (crates
//! `fmus/master_site_rapier_3link`, `fmus/slave_site_rapier_3link`), every module below
//! generic in the number of joints.
//!
//! - [`table`]: the one generator of the site FMUs' variable tables (shared names and value
//!   references), enumerations, capabilities and `<ModelStructure>`;
//! - [`start_values`]: the one mapping from a scenario to the start values by name;
//! - [`build`]: parameter values → site, each refusal naming the variable;
//! - [`model`]: [`MasterSiteModel`], [`SlaveSiteModel`], [`MasterSiteRapierModel`],
//!   [`SlaveSiteRapierModel`], [`MasterSite3LinkModel`], [`SlaveSite3LinkModel`],
//!   [`MasterSiteRapier3LinkModel`], [`SlaveSiteRapier3LinkModel`] (the
//!   [`fmi2_export::Model`]s, one generic `SiteModel`);
//! - [`three_link`]: the three-link sites, their defaults (the family's) and parameters;
//! - [`state`]: the FMU-state payload.
#![forbid(unsafe_code)]

pub mod build;
pub mod model;
pub mod start_values;
pub mod state;
pub mod table;
pub mod three_link;

pub use model::{
    MasterSite3LinkModel, MasterSiteModel, MasterSiteRapier3LinkModel, MasterSiteRapierModel,
    SlaveSite3LinkModel, SlaveSiteModel, SlaveSiteRapier3LinkModel, SlaveSiteRapierModel,
};
pub use start_values::{Backend, start_values};

/// The model description of the site FMU of the arm family named `family` (`"two_link"`,
/// `"three_link"`: [`table::Arms::name`]), `side` and `backend`; `None` if there is no such
/// family.
pub fn description_of(
    family: &str,
    side: teleop_sim::plant::Side,
    backend: Backend,
) -> Option<&'static modeldesc::ModelDescription> {
    let arms = table::Arms::ALL.into_iter().find(|a| a.name() == family)?;
    Some(&model::table_of(arms, side, backend).description)
}
