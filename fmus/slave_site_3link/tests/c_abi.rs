//! `slave_site_3link` through its C ABI: see `fmus/site_c_abi.rs`.
#![allow(missing_docs)]

use plant_fmu::three_link::{ThreeLinkSite, default_integrator, default_spec};
use slave_site_3link as fmu;
use teleop_sim::interaction::{Environment, Wall};
use teleop_sim::site::SiteInteraction;

type SiteFmuModel = plant_fmu::SlaveSite3LinkModel;
type NativeSite = ThreeLinkSite;
const SIDE: teleop_sim::plant::Side = teleop_sim::plant::Side::Slave;
const N: usize = 3;

/// The start values (the spring-damper environment with its rotational part), and a
/// compliant floor 2 cm below the initial tip that the arm, falling under gravity and the
/// commanded `f[2] < 0`, reaches within the run.
fn cases() -> Vec<Case> {
    let mut spec = default_spec(SIDE);
    let x0 = spec
        .arm
        .arm(spec.gravity)
        .forward_kinematics(&spec.arm.initial_q);
    let wall = Wall {
        point: nalgebra::Vector2::new(x0[0], x0[1] - 0.02),
        normal: nalgebra::Vector2::new(0.0, 1.0),
        stiffness: 5000.0,
        damping: 50.0,
    };
    spec.interaction = SiteInteraction::Environment(Environment::CompliantWall(wall));
    let (integrator, step) = default_integrator();
    let kind = plant_fmu::table::enum_value("EnvironmentKind", "compliant_wall");
    vec![
        Case {
            what: "spring-damper",
            reals: vec![],
            ints: vec![],
            native: plant_fmu::three_link::default_site(SIDE),
            contact: false,
        },
        Case {
            what: "compliant floor",
            reals: vec![
                ("environment.wall.point[1]", wall.point[0]),
                ("environment.wall.point[2]", wall.point[1]),
                ("environment.wall.normal[1]", 0.0),
                ("environment.wall.normal[2]", 1.0),
                ("environment.wall.stiffness", wall.stiffness),
                ("environment.wall.damping", wall.damping),
            ],
            ints: vec![("environment.kind", kind)],
            native: ThreeLinkSite::new(&spec, integrator, step).unwrap(),
            contact: true,
        },
    ]
}

use teleop_core::CartesianArm;

include!("../../site_c_abi.rs");
