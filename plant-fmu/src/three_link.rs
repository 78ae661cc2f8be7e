//! The three-link analytic site FMUs `master_site_3link` and `slave_site_3link`: planar
//! three-link arms (`[PlanarLink; 3]`, task space `(x, y, φ)` with `φ` the tip link's angle)
//! with the hand or the environment, from the same table generator, model and payload codec
//! as the two-link site FMUs.
//!
//! Their defaults ([`default_spec`]) are the three-link family's (`teleop_sim::family::ThreeLink`:
//! true arms, initial poses, joint friction, the hand's and environment's rotational
//! spring-dampers on `φ`, the same defaults as the three-link controller FMU's) and otherwise
//! the paper scenario's (`scenarios/paper.toml`: gravity, the hand and environment
//! impedances, the integrator and its step).

use crate::build::{ParameterValues, Reader, site_spec_with};
use crate::start_values::{Backend, BackendValues, site_start_values};
use crate::table::Table;
use modeldesc::Start;
use teleop_core::{CartesianArm, PlanarLink, Vector};
use teleop_sim::arm_model::ArmParameters;
use teleop_sim::family::{ArmFamily, ThreeLink};
use teleop_sim::integrator::Integrator;
use teleop_sim::interaction::{Environment, Hand};
use teleop_sim::plant::{ArmSpec, Side};
use teleop_sim::site::{SiteInteraction, SiteSpec};

/// Number of links.
pub const LINKS: usize = 3;

/// The site specification of three planar links.
pub type ThreeLinkSpec = SiteSpec<LINKS, ThreeLink>;

/// The native site the FMUs simulate.
pub type ThreeLinkSite = teleop_sim::analytic_site::AnalyticSite<LINKS, ThreeLink>;

/// The default site of `side` (the FMU's start values), built here without the table.
pub fn default_spec(side: Side) -> ThreeLinkSpec {
    let paper = crate::table::paper();
    let plant = &paper.plant;
    let family = ThreeLink::defaults();
    let defaults = family.arm(side);
    let two = match side {
        Side::Master => &plant.master,
        Side::Slave => &plant.slave,
    };
    let arm = ArmSpec::<LINKS, ThreeLink> {
        params: defaults.true_arm,
        payload: two.payload,
        friction: defaults.friction,
        initial_q: Vector::<LINKS>::from(defaults.initial_q),
        disturbance: Vector::<LINKS>::zeros(),
    };
    let x0 = arm.arm(plant.gravity).forward_kinematics(&arm.initial_q);
    let interaction = match side {
        Side::Master => SiteInteraction::Hand(Hand {
            impedance: plant.hand.impedance,
            rest: x0,
            exogenous: plant.hand.exogenous.clone(),
            rotation: family.hand_rotation,
        }),
        Side::Slave => {
            let Environment::SpringDamper {
                impedance,
                exogenous,
                ..
            } = &plant.environment
            else {
                panic!("scenarios/paper.toml has a spring-damper environment")
            };
            SiteInteraction::Environment(Environment::SpringDamper {
                impedance: *impedance,
                rest: x0,
                exogenous: exogenous.clone(),
                rotation: family.environment_rotation,
            })
        }
    };
    SiteSpec {
        gravity: plant.gravity,
        arm,
        interaction,
    }
}

/// The default integrator and internal step (the paper scenario's).
pub fn default_integrator() -> (Integrator, f64) {
    let paper = crate::table::paper();
    (paper.settings.integrator, paper.settings.step)
}

/// The default native site of `side`: what the FMU simulates at its start values.
pub fn default_site(side: Side) -> ThreeLinkSite {
    let (integrator, step) = default_integrator();
    ThreeLinkSite::new(&default_spec(side), integrator, step)
        .unwrap_or_else(|e| panic!("the default three-link {side:?} site: {e}"))
}

/// The start value of every parameter of the three-link FMU of `side` and `backend`, by
/// name: the default site through the one mapping of every site FMU (the paper scenario's
/// integrator, or its `[rapier]` options).
pub(crate) fn start_values(side: Side, backend: Backend) -> Vec<(String, Start)> {
    let paper = crate::table::paper();
    let (integrator, step) = default_integrator();
    let backend = match backend {
        Backend::Analytic => BackendValues::Analytic {
            integrator,
            step,
            tolerance: paper.file.simulation.tolerance,
        },
        Backend::Rapier => BackendValues::Rapier {
            step,
            rapier: &paper.file.rapier,
        },
    };
    site_start_values(&default_spec(side), "initial", &backend)
        .unwrap_or_else(|e| panic!("the default three-link {side:?} site: {e}"))
}

/// The three-link site specification the parameters define, or why there is none (naming
/// the variable).
pub fn site_spec(table: &Table, values: &ParameterValues) -> Result<ThreeLinkSpec, String> {
    site_spec_with(table, values, |r: &Reader| {
        let links: [PlanarLink; LINKS] = std::array::from_fn(|i| {
            let name = |f: &str| format!("arm.link[{}].{f}", i + 1);
            PlanarLink {
                mass: r.r(&name("mass")),
                length: r.r(&name("length")),
                com: r.r(&name("com")),
                inertia: r.r(&name("inertia")),
            }
        });
        for i in 0..LINKS {
            r.positive(&format!("arm.link[{}].mass", i + 1))?;
            r.positive(&format!("arm.link[{}].length", i + 1))?;
        }
        // What remains (finite com, inertia ≥ 0) the layer has checked against the declared
        // bounds; the arm's own check names the link and field for anything else.
        ArmParameters::<LINKS>::validate(&links).map_err(|m| format!("arm.link: {m}"))?;
        Ok(links)
    })
}
