//! The runs of the site FMU models (`crate::site`): their parameter settings and the native
//! sites those define, built without the FMUs' tables.

use crate::site::{Case, push_command, reals, smooth_command};
use plant_fmu::three_link::{ThreeLinkSite, default_integrator, default_site, default_spec};
use plant_rapier::RapierSite;
use teleop_core::CartesianArm;
use teleop_sim::analytic_site::AnalyticSite;
use teleop_sim::family::{ThreeLink, TwoLink};
use teleop_sim::interaction::{Environment, Wall};
use teleop_sim::plant::Side;
use teleop_sim::scenario::Scenario;
use teleop_sim::site::{Site, SiteInteraction, SiteSpec};

/// Two links, analytic: the start values, which are the paper scenario's site.
pub fn analytic_two_link(side: Side) -> Vec<Case<AnalyticSite<2, TwoLink>>> {
    vec![Case {
        what: "paper",
        starts: vec![],
        native: plant_fmu::table::paper().analytic_site(side).unwrap(),
        command: smooth_command::<2>,
        steps: 500,
        reaches_wall: false,
    }]
}

/// Three links, analytic: the start values (the default three-link site with the hand, or
/// the spring-damper environment with its rotational part, built from
/// `three_link::default_spec`), and for the slave a compliant floor 2 cm below the initial
/// tip that the arm, falling under gravity and the commanded `f[2] < 0`, reaches within the
/// run.
pub fn analytic_three_link(side: Side) -> Vec<Case<ThreeLinkSite>> {
    let mut cases = vec![Case {
        what: "default",
        starts: vec![],
        native: default_site(side),
        command: smooth_command::<3>,
        steps: 500,
        reaches_wall: false,
    }];
    if side == Side::Slave {
        let mut spec = default_spec(side);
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
        let mut starts = reals(&[
            ("environment.wall.point[1]", wall.point[0]),
            ("environment.wall.point[2]", wall.point[1]),
            ("environment.wall.normal[1]", 0.0),
            ("environment.wall.normal[2]", 1.0),
            ("environment.wall.stiffness", wall.stiffness),
            ("environment.wall.damping", wall.damping),
        ]);
        starts.push((
            "environment.kind".into(),
            modeldesc::Start::Enumeration(kind),
        ));
        cases.push(Case {
            what: "compliant floor",
            starts,
            native: ThreeLinkSite::new(&spec, integrator, step).unwrap(),
            command: smooth_command::<3>,
            steps: 500,
            reaches_wall: true,
        });
    }
    cases
}

/// Two links on rapier: `scenarios/contact-rigid.toml` (the slave pushed into the rigid wall
/// 0.1 m to its right), its start values through the one mapping `plant_fmu::start_values`.
pub fn rapier_two_link(side: Side) -> Case<RapierSite<2, TwoLink>> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/contact-rigid.toml"
    );
    let s = Scenario::<2, TwoLink>::load(std::path::Path::new(path)).unwrap();
    Case {
        what: "contact-rigid",
        starts: plant_fmu::start_values(&s, side, plant_fmu::Backend::Rapier).unwrap(),
        native: RapierSite::from_scenario(&s, side).unwrap(),
        command: push_command::<2>,
        steps: 800,
        reaches_wall: side == Side::Slave,
    }
}

/// Three links on rapier: `scenarios/three-link.toml` in sampled mode on rapier at the rapier
/// step 1e-4 s, the environment a rigid wall 0.1 m to the right of the slave's initial tip
/// (normal −x), as `scenarios/contact-rigid.toml` is for two links; its start values through
/// `plant_fmu::start_values`.
pub fn rapier_three_link(side: Side) -> Case<RapierSite<3, ThreeLink>> {
    let text = include_str!("../../scenarios/three-link.toml");
    let edit = |text: &str, edits: &[(&str, &str)]| {
        let mut t = text.to_owned();
        for (from, to) in edits {
            assert!(t.contains(from), "three-link.toml: {from}");
            t = t.replacen(from, to, 1);
        }
        t
    };
    let rapier = edit(
        text,
        &[
            (
                "mode = \"continuous\"",
                "mode = \"sampled\"\ncontroller_period = 1e-3",
            ),
            ("step = 1e-3", "step = 1e-4"),
            ("plant = \"analytic\"", "plant = \"rapier\""),
        ],
    );
    let native = |s: &Scenario<3, ThreeLink>, side| {
        RapierSite::<3, ThreeLink>::new(
            &SiteSpec::of(&s.plant, side),
            plant_rapier::RapierSettings::from(&s.file.rapier),
            s.settings.step,
        )
        .unwrap()
    };
    // The slave's initial tip, from the spring-damper scenario's own site.
    let free = Scenario::<3, ThreeLink>::parse(&rapier).unwrap();
    let x0 = native(&free, Side::Slave).sensors().x;
    let wall = format!(
        "kind = \"rigid_wall\"\npoint = [{}, {}]\nnormal = [-1.0, 0.0]",
        x0[0] + 0.1,
        x0[1]
    );
    let contact = edit(
        &rapier,
        &[(
            "kind = \"spring_damper\"\nmass = 0.0\ndamping = 800.0\nstiffness = 1000.0\n\
             rotation = { damping = 20.0, stiffness = 25.0 }\nrest = \"initial\"\n\
             exogenous = { kind = \"zero\" }",
            &wall,
        )],
    );
    let s = Scenario::<3, ThreeLink>::parse(&contact).unwrap();
    Case {
        what: "three-link rigid wall",
        starts: plant_fmu::start_values(&s, side, plant_fmu::Backend::Rapier).unwrap(),
        native: native(&s, side),
        command: push_command::<3>,
        steps: 800,
        reaches_wall: side == Side::Slave,
    }
}
