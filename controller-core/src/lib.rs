//! Disturbance-observer-based (DOB) 4-channel bilateral teleoperation controller.
//!
//! This crate holds the method of the seed paper ("Control of Nonlinear Bilateral
//! Teleoperation Systems Subject to Disturbances") as plain Rust with typed inputs and
//! outputs, free of FMI and of any simulation concern:
//!
//! - [`arm`]: the Cartesian-space robot description every model implements, with the
//!   base-frame `Mx`, `Nx` derived from joint space;
//! - [`two_link`]: the planar two-link arm of the paper's Section IV (Craig's point masses),
//!   in closed form;
//! - [`planar_arm`]: a planar serial arm of `N` links with distributed mass (composite
//!   rigid body and Newton–Euler recursions), task space `(x, y)` or `(x, y, φ)`;
//! - [`gains`]: the gain matrices of (8)–(10) and (18)–(19) and the derived `Kv`, `Kp` of (14)–(15);
//! - [`theorem`]: the conditions of Theorems 1 and 2 and the rate bound of Remark 4;
//! - [`filter`]: first-order low-pass filters on measured accelerations and forces, in the
//!   `zoh_state` and `digital` forms;
//! - [`controller`]: the control laws (4)–(5) and observers (18)–(19);
//! - [`law`]: one side's law, observer and filters, the arithmetic every controller runs;
//! - [`split`]: the law split into a master side and a slave side that exchange messages
//!   over a network.
//!
//! The step path ([`controller::DobController::evaluate`], [`controller::DobController::advance`])
//! works on statically sized `nalgebra` types and never allocates.
#![forbid(unsafe_code)]

pub mod arm;
pub mod controller;
pub mod filter;
pub mod gains;
pub mod law;
pub mod planar_arm;
pub mod split;
pub mod theorem;
pub mod two_link;

pub use arm::{ArmError, CartesianArm, CartesianModel, JointTerms, Matrix, Vector};
pub use controller::{
    ControllerConfig, ControllerError, ControllerState, DobController, Evaluation, Feedthrough,
    Measurement, NominalTerms, Output, Switches,
};
pub use filter::{FilterCutoffs, FilterForm};
pub use gains::{DerivedGains, GainError, Gains};
pub use law::{SideName, Signals};
pub use planar_arm::{LinkPoses, PlanarArm, PlanarLink, PlanarTaskSpace, TaskCoordinate};
pub use theorem::{Condition, TheoremReport};
pub use two_link::{TwoLinkArm, TwoLinkParams};
