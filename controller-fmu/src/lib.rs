//! The DOB 4-channel bilateral teleoperation controller of `teleop-core` as an FMI 2.0
//! co-simulation model for the generic layer `fmi2-export`, generic in the number of joints
//! and the arm family (`teleop_sim::family`): the two-link model [`ControllerModel`] (exported
//! as the FMU `dob_teleop` by the thin `cdylib` crate `fmus/dob_teleop`) and the three-link
//! model [`ThreeLinkModel`] (FMU `dob_teleop_3link`, crate `fmus/dob_teleop_3link`).
//!
//! - [`family`]: what the controller FMU adds to an arm family (its text and table static);
//! - [`binding`]: what each variable means for the controller (a field of `teleop_core`'s
//!   types);
//! - [`table`]: the variable table (FMI attributes and bindings) and the model's identity,
//!   capabilities and units: one definition behind the XML, the accessors and the generated docs;
//! - [`structure`]: `<ModelStructure>` derived from the bindings by the structure of the laws
//!   (4)–(5);
//! - [`parameters`]: the typed parameters and the controller they define;
//! - [`model`]: [`ControllerModel`], the [`fmi2_export::Model`] implementation;
//! - [`start_values`]: the one mapping from a native two-link configuration to the
//!   parameters;
//! - [`state`]: the FMU-state payload;
//! - [`directional`]: `∂outputs/∂inputs` along a seed.
//!
//! The model can be driven natively through the layer's safe API, with the same checks and
//! messages as through the C ABI:
//!
//! ```
//! use controller_fmu::{ControllerModel, table};
//! use fmi2_export::{Environment, Instance, Model, Status};
//! let env = Environment { instance_name: "doc".into(), resource_location: None, logging_on: false };
//! let mut fmu = Instance::<ControllerModel>::instantiate(env, ControllerModel::description().guid()).unwrap();
//! let vr = |name: &str| table::by_name(name).unwrap().value_reference;
//! assert_eq!(fmu.setup_experiment(None, 0.0, Some(1.0)), Status::Ok);
//! assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
//! assert_eq!(fmu.exit_initialization_mode(), Status::Ok); // no theorem warning
//! assert_eq!(fmu.set_real(&[vr("master.fh[1]")], &[2.0]), Status::Ok); // held over the step
//! let mut f = [0.0; 2];
//! assert_eq!(fmu.get_real(&[vr("master.f[1]"), vr("slave.f[1]")], &mut f), Status::Ok);
//! assert_eq!(fmu.do_step(0.0, 1e-3, false), Status::Ok); // exact over the step
//! assert_eq!(fmu.time(), 1e-3);
//! ```
#![forbid(unsafe_code)]

pub mod binding;
pub mod directional;
pub mod family;
pub mod model;
pub mod parameters;
pub mod start_values;
pub mod state;
pub mod structure;
pub mod table;

pub use family::{ArmFamily, ControllerFamily, ThreeLink, TwoLink};
pub use model::{ControllerModel, DobModel, ThreeLinkModel};
pub use parameters::{BuildError, Controller, ControllerOf, Parameters};
pub use state::Snapshot;
pub use table::description;

/// The model description of the controller FMU of the arm family named `family` (an
/// [`ArmFamily::NAME`]), `None` if there is no such family.
pub fn description_of(family: &str) -> Option<&'static modeldesc::ModelDescription> {
    if family == TwoLink::NAME {
        Some(&<TwoLink as ControllerFamily<2>>::table().description)
    } else if family == ThreeLink::NAME {
        Some(&<ThreeLink as ControllerFamily<3>>::table().description)
    } else {
        None
    }
}
