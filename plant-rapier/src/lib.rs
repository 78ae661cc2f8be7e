//! Master and slave arms simulated in rapier2d (f64) with joint friction and contact.
//!
//! - [`multibody_arm`]: one arm of `N` links as a reduced-coordinate multibody, built from the
//!   link bodies its family's parameters give (`teleop_sim::arm_model::LinkBodies`): mass,
//!   centre of mass, inertia and gravity scale per link, the hand's or environment's inertia
//!   on a body welded to the tip where the links cannot carry it;
//! - [`planar_multibody`]: an `N`-link [`teleop_core::PlanarArm`] (centre-of-mass offsets,
//!   link inertias) as a multibody, the check of its recursive mass matrix and Jacobian;
//! - [`rapier_plant`]: [`RapierPlant`], the [`teleop_sim::plant::Plant`] with hand,
//!   environment, Stribeck friction and a rigid wall resolved by rapier's contact solver, for
//!   any arm family (`RapierPlant<2, TwoLink>`, `RapierPlant<3, ThreeLink>` in `(x, y, φ)`);
//! - [`rapier_site`]: [`RapierSite`], one arm with its hand or environment in a world of its
//!   own, the [`teleop_sim::site::Site`] of the rapier site FMUs (any `N` likewise);
//! - [`settings`]: substeps, solver iterations, friction scheme, contact softness;
//! - [`joint_friction`]: the friction slope used by the linearly implicit scheme;
//! - [`world`]: rapier's sets and pipeline;
//! - [`error`]: typed build errors.
//!
//! Measured (see the tests and `examples/rapier_figures.rs`): rapier's joint-space mass
//! matrix equals `TwoLinkArm::joint_inertia` (+ `m_a JᵀJ`) to 1e-9; the open-loop paper motion
//! (2 s, gravity and friction) converges to the analytic RK4 at order ≈ 1 (max |Δq| 0.78,
//! 0.36, 0.17, 0.087 rad at dt = 2, 1, 0.5, 0.25 ms with one solver iteration); explicit
//! friction is stable up to `2 / ((Fs/ε) λmax(M⁻¹))`; the rigid wall's contact force equals
//! the push at steady state and its stiffness is `m_eff (2π f)²`.
#![forbid(unsafe_code)]

pub mod error;
pub mod joint_friction;
pub mod multibody_arm;
pub mod planar_multibody;
pub mod rapier_plant;
pub mod rapier_site;
pub mod settings;
pub mod world;

pub use error::BuildError;
pub use multibody_arm::{AttachedInertia, attached_inertia};
pub use planar_multibody::PlanarMultibody;
pub use rapier_plant::{RapierPlant, validate_spec};
pub use rapier_site::{RapierSite, RapierSiteState};
pub use settings::{FrictionScheme, RapierSettings};

#[cfg(test)]
mod test_support;
