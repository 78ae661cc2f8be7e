//! The three-link analytic site FMUs `master_site_3link` and `slave_site_3link`: planar
//! three-link arms (`[PlanarLink; 3]`, task space `(x, y, φ)` with `φ` the tip link's angle)
//! with the hand or the environment, from the same table generator, model and payload codec
//! as the two-link site FMUs.
//!
//! Their defaults ([`default_spec`]) are the three-link controller FMU's true arms and
//! initial poses (`controller_fmu::three_link`: the paper's Section IV arms with a wrist rod as
//! link 3), and otherwise the paper scenario's (`scenarios/paper.toml`: gravity, the hand and
//! environment impedances, the Stribeck friction of joints 1–2, the integrator and its step),
//! with what the paper does not have chosen here: a lighter friction on the wrist joint (the
//! paper's `Fs/ε` slope on the wrist's small inertia would make RK4 at 1e-4 s unstable) and
//! rotational spring-dampers on `φ` for the hand and the environment.

use crate::build::{ParameterValues, Reader, site_spec_with};
use crate::start_values::{Backend, BackendValues, rest_kind, site_start_values};
use crate::table::Table;
use modeldesc::Start;
use teleop_core::{CartesianArm, PlanarLink, Vector};
use teleop_sim::arm_model::ArmParameters;
use teleop_sim::family::ThreeLink;
use teleop_sim::friction::{JointFriction, StribeckFriction};
use teleop_sim::integrator::Integrator;
use teleop_sim::interaction::{Environment, Hand, RotationalImpedance};
use teleop_sim::plant::{ArmSpec, Side};
use teleop_sim::scenario::{EnvironmentSection, Scenario};
use teleop_sim::site::{SiteInteraction, SiteSpec};

/// Number of links.
pub const LINKS: usize = 3;

/// The site specification of three planar links.
pub type ThreeLinkSpec = SiteSpec<LINKS, ThreeLink>;

/// The native site the FMUs simulate.
pub type ThreeLinkSite = teleop_sim::analytic_site::AnalyticSite<LINKS, ThreeLink>;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// True master links: the paper's 2.3 kg, 0.5 m point masses twice and a 0.4 kg, 0.15 m
/// wrist rod (the three-link controller FMU's `TRUE_MASTER`).
pub const TRUE_MASTER: [PlanarLink; LINKS] = [
    PlanarLink::point_mass(2.3, 0.5),
    PlanarLink::point_mass(2.3, 0.5),
    PlanarLink::uniform_rod(0.4, 0.15),
];

/// True slave links: the paper's 1.5 kg, 0.5 m twice and a 0.3 kg, 0.12 m wrist rod
/// (`TRUE_SLAVE` of the controller FMU).
pub const TRUE_SLAVE: [PlanarLink; LINKS] = [
    PlanarLink::point_mass(1.5, 0.5),
    PlanarLink::point_mass(1.5, 0.5),
    PlanarLink::uniform_rod(0.3, 0.12),
];

/// Initial master joint angles `(30°, 135°, −75°)` (rad; the controller FMU's).
pub const INITIAL_Q_MASTER: [f64; LINKS] = [30.0 * DEG, 135.0 * DEG, -75.0 * DEG];

/// Initial slave joint angles `(0, 90°, 15°)` (rad; the controller FMU's).
pub const INITIAL_Q_SLAVE: [f64; LINKS] = [0.0, 90.0 * DEG, 15.0 * DEG];

/// The wrist joint's Stribeck friction: `Fc = 0.005`, `Fs = 0.01 N·m`, `Fv = 0.0015
/// N·m·s/rad` (a hundredth of the paper's Coulomb and viscous levels) with the paper's
/// Stribeck velocity. With `ε = 1e-3 rad/s` the slope at rest, `Fs/ε = 10 N·m·s/rad`, on the
/// slave wrist's `m l²/3 = 1.4e-3 kg·m²` is a rate of 7e3 1/s, `h λ = 0.7` at the paper's
/// RK4 step of 1e-4 s (RK4 is stable to 2.78 on the real axis).
pub const WRIST_FRICTION: JointFriction = JointFriction {
    coulomb: 0.005,
    r#static: 0.01,
    viscous: 0.0015,
    stribeck_velocity: 0.189,
};

/// The hand's rotational spring-damper on `φ`: a wrist held loosely (1 N·m/rad,
/// 0.1 N·m·s/rad).
pub const HAND_ROTATION: RotationalImpedance = RotationalImpedance {
    inertia: 0.0,
    damping: 0.1,
    stiffness: 1.0,
};

/// The environment's rotational spring-damper on `φ` (0.5 N·m/rad, 0.05 N·m·s/rad): small
/// beside the translational `be = 800 N·s/m`, which already resists the wrist's rotation
/// through the tip (`be l₃² ≈ 11.5 N·m·s/rad`).
pub const ENVIRONMENT_ROTATION: RotationalImpedance = RotationalImpedance {
    inertia: 0.0,
    damping: 0.05,
    stiffness: 0.5,
};

/// The default site of `side` (the FMU's start values), built here without the table.
pub fn default_spec(side: Side) -> ThreeLinkSpec {
    let paper = crate::table::paper();
    let plant = &paper.plant;
    let (links, q, two) = match side {
        Side::Master => (TRUE_MASTER, INITIAL_Q_MASTER, &plant.master),
        Side::Slave => (TRUE_SLAVE, INITIAL_Q_SLAVE, &plant.slave),
    };
    let j = &two.friction.joints;
    let arm = ArmSpec::<LINKS, ThreeLink> {
        params: links,
        payload: two.payload,
        friction: StribeckFriction {
            joints: [j[0], j[1], WRIST_FRICTION],
            epsilon: two.friction.epsilon,
        },
        initial_q: Vector::<LINKS>::from(q),
        disturbance: Vector::<LINKS>::zeros(),
    };
    let x0 = arm.arm(plant.gravity).forward_kinematics(&arm.initial_q);
    let interaction = match side {
        Side::Master => SiteInteraction::Hand(Hand {
            impedance: plant.hand.impedance,
            rest: x0,
            exogenous: plant.hand.exogenous.clone(),
            rotation: HAND_ROTATION,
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
                rotation: ENVIRONMENT_ROTATION,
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

/// The start value of every parameter of the three-link site FMU of `side` for a
/// three-link scenario, by variable name (the two-link [`crate::start_values()`] for
/// three links): the scenario's arms, hand or environment with its rotational
/// spring-damper, integrator and step (`backend` analytic) or `[rapier]` options. Fails,
/// naming the field, for what the FMU cannot represent (a piecewise-linear profile of more
/// than [`crate::table::MAX_PROFILE_POINTS`] points).
pub fn scenario_start_values(
    scenario: &Scenario<3, ThreeLink>,
    side: Side,
    backend: Backend,
) -> Result<Vec<(String, Start)>, String> {
    let rest = match side {
        Side::Master => rest_kind(&scenario.file.hand.rest),
        Side::Slave => match &scenario.file.environment {
            EnvironmentSection::SpringDamper { rest, .. } => rest_kind(rest),
            _ => "point",
        },
    };
    let backend = BackendValues::of(
        backend,
        &scenario.settings,
        scenario.file.simulation.tolerance,
        &scenario.file.rapier,
    );
    site_start_values(&SiteSpec::of(&scenario.plant, side), rest, &backend)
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
