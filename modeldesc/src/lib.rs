//! FMI 2.0 co-simulation model descriptions for any model: what a model says about itself,
//! checked once, written as `modelDescription.xml`, hashed into its GUID and tabulated for a
//! README. Nothing here knows what a variable means; a model crate binds its variables to its
//! own fields.
//!
//! - [`variable`]: one scalar variable (name, value reference, type Real/Integer/Boolean/
//!   String/Enumeration, causality, variability, initial, start, unit, min/max, description);
//! - [`parts`]: identity, capabilities, units, enumeration types, log categories, default
//!   experiment, `<ModelStructure>` (outputs and initial unknowns with their dependencies and
//!   dependency kinds);
//! - [`description`]: [`Spec`] → [`ModelDescription`] (checked, O(1) lookup by value
//!   reference, XML, GUID = SHA-256 of the canonical XML);
//! - [`check`]: the checks every description gets (unique and dense value references, the
//!   structured-name grammar, legal attribute combinations of the FMI 2.0.4 tables, ...);
//! - [`xml`]: the writer; [`markdown`]: the README table; [`naming`]: the structured grammar.
//!
//! ```
//! use modeldesc::*;
//! let spec = Spec {
//!     identity: Identity {
//!         model_name: "Gain".into(),
//!         model_identifier: "gain".into(),
//!         description: "y = k u".into(),
//!         version: "1".into(),
//!         generation_tool: "example".into(),
//!     },
//!     naming: NamingConvention::Structured,
//!     capabilities: CoSimulationCapabilities {
//!         needs_execution_tool: false,
//!         can_handle_variable_communication_step_size: true,
//!         can_interpolate_inputs: false,
//!         max_output_derivative_order: 0,
//!         can_run_asynchronuously: false,
//!         can_be_instantiated_only_once_per_process: false,
//!         can_not_use_memory_management_functions: true,
//!         can_get_and_set_fmu_state: false,
//!         can_serialize_fmu_state: false,
//!         provides_directional_derivative: false,
//!     },
//!     units: vec![],
//!     enumerations: vec![],
//!     log_categories: vec![],
//!     default_experiment: None,
//!     variables: vec![
//!         Variable::new("u", 0, ScalarType::Real, Causality::Input, Variability::Continuous)
//!             .start(Start::Real(0.0)),
//!         Variable::new("y", 1, ScalarType::Real, Causality::Output, Variability::Continuous)
//!             .initial(Initial::Calculated),
//!     ],
//!     structure: ModelStructure {
//!         outputs: vec![Unknown { vr: 1, dependencies: Some(vec![0]), kinds: None }],
//!         initial_unknowns: vec![Unknown { vr: 1, dependencies: Some(vec![0]), kinds: None }],
//!     },
//! };
//! let md = ModelDescription::new(spec)?;
//! assert_eq!(md.index_of(1), Some(1));
//! assert!(md.xml().contains(&format!("guid=\"{}\"", md.guid())));
//! # Ok::<(), modeldesc::DescriptionError>(())
//! ```
#![forbid(unsafe_code)]

pub mod check;
pub mod description;
pub mod markdown;
pub mod naming;
pub mod parts;
pub mod variable;
pub mod xml;

pub use description::{DescriptionError, ModelDescription, NamingConvention, Spec, guid_of};
pub use parts::{
    BASE_UNITS, CoSimulationCapabilities, DefaultExperiment, DependencyKind, EnumerationItem,
    EnumerationType, Identity, LogCategory, ModelStructure, UnitDefinition, Unknown,
};
pub use variable::{Causality, Initial, ScalarType, Start, Variability, Variable};
