//! The three-link site FMUs (`master_site_3link`, `slave_site_3link`) through the layer's safe
//! API: their tables (names, value references, units, start values equal to the three-link
//! controller FMU's arms), refusals naming the variable, the rotational impedance on `φ`,
//! and that the two-link tables are unchanged (their GUIDs).
#![allow(missing_docs)]

use fmi2_export::{Environment, Instance, Model, Status};
use modeldesc::{Causality, Start};
use plant_fmu::three_link::{self, LINKS};
use plant_fmu::{Backend, MasterSite3LinkModel, SlaveSite3LinkModel};
use teleop_core::{CartesianArm, PlanarArm};
use teleop_sim::plant::Side;
use teleop_sim::site::Site;

fn instance<M: Model>() -> Instance<M> {
    let env = Environment {
        instance_name: "t".into(),
        resource_location: None,
        logging_on: true,
    };
    Instance::<M>::instantiate(env, M::description().guid()).unwrap()
}

fn vr<M: Model>(name: &str) -> u32 {
    M::description()
        .by_name(name)
        .unwrap_or_else(|| panic!("no {name}"))
        .value_reference
}

fn start<M: Model>(name: &str) -> f64 {
    match M::description().by_name(name).unwrap().start {
        Some(Start::Real(x)) => x,
        ref s => panic!("{name}: start {s:?}"),
    }
}

fn unit<M: Model>(name: &str) -> String {
    M::description()
        .by_name(name)
        .unwrap()
        .unit
        .clone()
        .unwrap_or_default()
}

/// The two-link site FMUs' model descriptions are byte-identical to those before the
/// generator became generic in the number of joints: their GUIDs (a hash of the XML) are the
/// ones of the FMUs packaged from main before this change.
#[test]
fn the_two_link_descriptions_are_unchanged() {
    assert_eq!(
        plant_fmu::description_of("two_link", Side::Master, Backend::Analytic)
            .unwrap()
            .guid(),
        "{eb360458-fa0f-ea56-42b1-8160b6503b3b}"
    );
    assert_eq!(
        plant_fmu::description_of("two_link", Side::Slave, Backend::Analytic)
            .unwrap()
            .guid(),
        "{389762bc-a90d-c2b2-0a7e-5bd9eb044f4e}"
    );
    assert_eq!(
        plant_fmu::description_of("two_link", Side::Master, Backend::Rapier)
            .unwrap()
            .guid(),
        "{27c4e209-e732-fec9-0ee7-c7a720c63820}"
    );
    assert_eq!(
        plant_fmu::description_of("two_link", Side::Slave, Backend::Rapier)
            .unwrap()
            .guid(),
        "{b567c10f-3bfb-78c8-3b28-a8a524098299}"
    );
}

/// Inputs `f[1..3], tau[1..3]` at 0–5, outputs from 100 with three components each, the
/// slave's contact outputs from 150, the parameter groups at 200/300/400/600; on `φ` forces
/// are torques and positions angles.
#[test]
fn the_tables_have_three_components_and_their_units() {
    fn check<M: Model>(force: &str) {
        let md = M::description();
        assert_eq!(md.model_identifier(), md.model_identifier().trim());
        let inputs: Vec<(String, u32)> = md
            .variables()
            .iter()
            .filter(|v| v.causality == Causality::Input)
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        let want: Vec<(String, u32)> = ["f", "tau"]
            .iter()
            .flat_map(|n| (1..=LINKS).map(move |i| format!("{n}[{i}]")))
            .zip(0..)
            .collect();
        assert_eq!(inputs, want);
        // Outputs: q, qd, x, xd, xdd, the force, friction.tau, exogenous.f, three each, then
        // energy, consecutive from 100.
        let names = [
            "q",
            "qd",
            "x",
            "xd",
            "xdd",
            force,
            "friction.tau",
            "exogenous.f",
        ];
        for (k, n) in names.iter().enumerate() {
            for i in 0..LINKS {
                let name = format!("{n}[{}]", i + 1);
                assert_eq!(vr::<M>(&name), 100 + (LINKS * k + i) as u32, "{name}");
            }
        }
        assert_eq!(vr::<M>("energy"), 124);
        assert!(M::description().by_name("q[4]").is_none());
        for (name, u) in [
            ("f[1]", "N"),
            ("f[3]", "N.m"),
            ("tau[3]", "N.m"),
            ("q[3]", "rad"),
            ("x[2]", "m"),
            ("x[3]", "rad"),
            ("xd[3]", "rad/s"),
            ("xdd[1]", "m/s2"),
            ("xdd[3]", "rad/s2"),
            (&format!("{force}[2]"), "N"),
            (&format!("{force}[3]"), "N.m"),
            ("exogenous.f[3]", "N.m"),
            ("arm.link[3].inertia", "kg.m2"),
            ("arm.link[2].com", "m"),
            ("arm.disturbance[3]", "N.m"),
            ("friction.coulomb[3]", "N.m"),
        ] {
            assert_eq!(unit::<M>(name), u, "{name}");
        }
        // Per link mass, length, centre of mass, inertia from 201 (gravity at 200).
        assert_eq!(vr::<M>("gravity"), 200);
        assert_eq!(vr::<M>("arm.link[1].mass"), 201);
        assert_eq!(vr::<M>("arm.link[3].inertia"), 212);
        assert_eq!(vr::<M>("integrator.kind"), 600);
    }
    check::<MasterSite3LinkModel>("fh");
    check::<SlaveSite3LinkModel>("fe");
    assert_eq!(vr::<SlaveSite3LinkModel>("contact.force[3]"), 152);
    assert_eq!(vr::<SlaveSite3LinkModel>("contact.penetration"), 153);
    assert_eq!(unit::<SlaveSite3LinkModel>("contact.force[3]"), "N.m");
    assert_eq!(vr::<MasterSite3LinkModel>("hand.mass"), 300);
    assert_eq!(vr::<SlaveSite3LinkModel>("environment.kind"), 400);
    assert_eq!(unit::<MasterSite3LinkModel>("hand.rest[3]"), "rad");
    assert_eq!(
        unit::<MasterSite3LinkModel>("hand.rotation.stiffness"),
        "N.m/rad"
    );
    assert_eq!(
        unit::<SlaveSite3LinkModel>("environment.rotation.damping"),
        "N.m.s/rad"
    );
    // Shared variables have the same value references in both three-link FMUs.
    let master = MasterSite3LinkModel::description();
    for v in SlaveSite3LinkModel::description().variables() {
        if let Some(m) = master.by_name(&v.name) {
            assert_eq!(m.value_reference, v.value_reference, "{}", v.name);
        }
    }
}

/// The start values are the three-link family's true arms and initial poses (those the
/// three-link controller FMU starts from), the paper's hand and environment impedances and the
/// first two joints' friction.
#[test]
fn the_defaults_are_the_three_link_familys_arms() {
    use teleop_sim::family::{ArmFamily, ThreeLink};
    let d = ThreeLink::defaults();
    fn arm<M: Model>(links: &[teleop_core::PlanarLink; LINKS], q: &[f64; LINKS]) {
        for (i, l) in links.iter().enumerate() {
            let name = |f: &str| format!("arm.link[{}].{f}", i + 1);
            assert_eq!(start::<M>(&name("mass")), l.mass);
            assert_eq!(start::<M>(&name("length")), l.length);
            assert_eq!(start::<M>(&name("com")), l.com);
            assert_eq!(start::<M>(&name("inertia")), l.inertia);
            assert_eq!(start::<M>(&format!("arm.initialQ[{}]", i + 1)), q[i]);
        }
        // The paper's Stribeck coefficients on joints 1-2 (scenarios/paper.toml).
        for i in 1..=2 {
            assert_eq!(start::<M>(&format!("friction.coulomb[{i}]")), 0.49);
            assert_eq!(start::<M>(&format!("friction.static[{i}]")), 3.5);
        }
        assert_eq!(start::<M>("gravity"), 9.81);
        assert_eq!(start::<M>("integrator.step"), 1e-4);
    }
    arm::<MasterSite3LinkModel>(&d.master.true_arm, &d.master.initial_q);
    arm::<SlaveSite3LinkModel>(&d.slave.true_arm, &d.slave.initial_q);
    // The wrist rods by hand (0.8 kg and 1.0 kg, 0.3 m): I = m l² / 12, com = l / 2; the
    // inertia to round-off (a few ulps of 6e-3).
    let inertia = start::<SlaveSite3LinkModel>("arm.link[3].inertia");
    assert!((inertia - 0.8 * 0.3 * 0.3 / 12.0).abs() < 1e-17);
    assert_eq!(start::<MasterSite3LinkModel>("arm.link[3].com"), 0.15);
    assert_eq!(start::<MasterSite3LinkModel>("arm.link[3].mass"), 1.0);
    assert_eq!(start::<MasterSite3LinkModel>("hand.mass"), 11.6);
    assert_eq!(start::<SlaveSite3LinkModel>("environment.damping"), 800.0);
    assert_eq!(
        start::<MasterSite3LinkModel>("hand.rotation.stiffness"),
        1.0
    );
    assert_eq!(
        start::<SlaveSite3LinkModel>("environment.rotation.damping"),
        0.05
    );
    // The initial tip (x, y, φ) is the controller FMU's initial task position (the true
    // arm's forward kinematics), which it checks by hand.
    for side in [Side::Master, Side::Slave] {
        let site = three_link::default_site(side);
        let x = site.sensors().x;
        let want = controller_fmu::family::initial_x::<3, ThreeLink>(side);
        for i in 0..LINKS {
            // The same forward kinematics on the same links: a few ulps at most.
            assert!((x[i] - want[i]).abs() < 1e-15, "{side:?} x[{}]", i + 1);
        }
        let a = d.arm(side);
        let fk = PlanarArm::new(a.true_arm, 9.81).forward_kinematics(&a.initial_q.into());
        assert_eq!(fk, x);
    }
}

/// Each bad value is refused at fmi2ExitInitializationMode with a message naming it; values
/// outside the declared bounds at fmi2SetReal.
#[test]
fn bad_three_link_parameters_are_named() {
    fn refused<M: Model>(name: &str, v: f64, needle: &str) {
        let mut fmu = instance::<M>();
        assert_eq!(fmu.setup_experiment(None, 0.0, None), Status::Ok);
        assert_eq!(fmu.set_real(&[vr::<M>(name)], &[v]), Status::Ok);
        assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
        assert_eq!(fmu.exit_initialization_mode(), Status::Error, "{name}");
        let text: String = fmu.take_messages().into_iter().map(|m| m.text).collect();
        assert!(text.contains(needle), "{needle}: {text}");
    }
    refused::<MasterSite3LinkModel>("arm.link[2].mass", 0.0, "arm.link[2].mass");
    refused::<SlaveSite3LinkModel>("arm.link[3].length", 0.0, "arm.link[3].length");
    refused::<SlaveSite3LinkModel>("integrator.step", 0.0, "integrator.step");
    // q2 = 0: links 1 and 2 aligned, the (x, y, φ) Jacobian singular.
    refused::<MasterSite3LinkModel>("arm.initialQ[2]", 0.0, "arm.initialQ");
    let mut fmu = instance::<SlaveSite3LinkModel>();
    for name in [
        "environment.rotation.inertia",
        "environment.rotation.damping",
        "environment.rotation.stiffness",
        "arm.link[1].inertia",
    ] {
        assert_eq!(
            fmu.set_real(&[vr::<SlaveSite3LinkModel>(name)], &[-1.0]),
            Status::Error,
            "{name}"
        );
    }
    let mut fmu = instance::<MasterSite3LinkModel>();
    assert_eq!(
        fmu.set_real(
            &[vr::<MasterSite3LinkModel>("hand.rotation.stiffness")],
            &[-1.0]
        ),
        Status::Error
    );
    // A centre of mass off the link (no declared bound) is a valid arm.
    let mut fmu = instance::<MasterSite3LinkModel>();
    assert_eq!(fmu.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(
        fmu.set_real(&[vr::<MasterSite3LinkModel>("arm.link[1].com")], &[-0.1]),
        Status::Ok
    );
    assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
    assert_eq!(fmu.exit_initialization_mode(), Status::Ok);
}

/// The rotational spring on `φ` acts as a torque `−kφ (φ − φ_rest)` in the measured force:
/// with the hand's rest angle moved by `δ` and the hand's inertia and damping at rest, `fh[3]`
/// at the start is `kφ δ` (the translational rest is the initial tip: `fh[1..2]` are 0).
#[test]
fn the_rotational_hand_spring_is_a_torque_on_phi() {
    let mut fmu = instance::<MasterSite3LinkModel>();
    let point = plant_fmu::table::enum_value("RestKind", "point");
    let x0 = three_link::default_site(Side::Master).sensors().x;
    let delta = 0.1;
    assert_eq!(fmu.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(
        fmu.set_integer(&[vr::<MasterSite3LinkModel>("hand.rest.kind")], &[point]),
        Status::Ok
    );
    let rest: Vec<u32> = (1..=3)
        .map(|i| vr::<MasterSite3LinkModel>(&format!("hand.rest[{i}]")))
        .collect();
    assert_eq!(
        fmu.set_real(&rest, &[x0[0], x0[1], x0[2] + delta]),
        Status::Ok
    );
    // No hand mass: fh has no inertial part, so it is the spring alone at rest.
    assert_eq!(
        fmu.set_real(&[vr::<MasterSite3LinkModel>("hand.mass")], &[0.0]),
        Status::Ok
    );
    assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
    assert_eq!(fmu.exit_initialization_mode(), Status::Ok);
    let fh: Vec<u32> = (1..=3)
        .map(|i| vr::<MasterSite3LinkModel>(&format!("fh[{i}]")))
        .collect();
    let mut y = [0.0; 3];
    assert_eq!(fmu.get_real(&fh, &mut y), Status::Ok);
    let k = 1.0; // the three-link family's hand rotation stiffness (N·m/rad)
    // −k (φ − φ_rest) = k δ, to the round-off of φ_rest = φ0 + δ (a few ulps of 1.6 rad).
    assert!((y[2] - k * delta).abs() < 1e-14, "fh[3] = {}", y[2]);
    assert_eq!(y[0], 0.0);
    assert_eq!(y[1], 0.0);
}

/// Over the default experiment (10 s, steps of 1e-3 s) with no command, both default sites
/// stay finite and come to rest: the arm sags under gravity against the hand or environment
/// spring and the damping removes the motion (RK4 at 1e-4 s is stable on the light wrist).
#[test]
fn the_default_sites_settle_over_the_default_experiment() {
    for side in [Side::Master, Side::Slave] {
        let mut site = three_link::default_site(side);
        for _ in 0..10_000 {
            site.step(1e-3).unwrap();
        }
        let s = site.sensors();
        assert!(s.q.iter().all(|v| v.is_finite()), "{side:?}: {:?}", s.q);
        // At rest to 1e-2 rad/s: the slowest mode (the master's hand, 17 N·s/m on 11.6 kg
        // plus the arm, a decay time of about 1.5 s) has decayed by e^-6 over 10 s from
        // velocities of order 1 rad/s.
        assert!(s.qd.norm() < 1e-2, "{side:?}: qd = {:?}", s.qd);
    }
}

/// A three-link scenario maps onto every parameter of each three-link table (and nothing
/// else), and the site the FMU builds from those values is the scenario's own site
/// (`SiteSpec::of` of its plant): the arms link by link, friction per joint, the hand and
/// the environment with their rotational inertias, spring-dampers and rests, for
/// `scenarios/three-link.toml` and its variant with explicit rest points and inertias.
#[test]
fn a_three_link_scenario_maps_onto_the_site_it_describes() {
    use plant_fmu::build::ParameterValues;
    use plant_fmu::table::{Arms, build_for};
    use std::collections::BTreeSet;
    let text = include_str!("../../scenarios/three-link.toml");
    let pointed = text
        .replacen("rest = \"initial\"", "rest = [0.5, 0.6]", 1)
        .replacen("rest = \"initial\"", "rest = [0.7, 0.1]", 1)
        // The rotational inertias (0 in the file) must reach the site too.
        .replacen(
            "rotation = { damping",
            "rotation = { inertia = 0.02, damping",
            2,
        );
    assert_ne!(pointed, text);
    for text in [text, pointed.as_str()] {
        let scenario =
            teleop_sim::scenario::Scenario::<3, teleop_sim::family::ThreeLink>::parse(text)
                .unwrap();
        for side in [Side::Master, Side::Slave] {
            let table = build_for(side, plant_fmu::Backend::Analytic, Arms::ThreeLink);
            let mapped =
                plant_fmu::start_values(&scenario, side, plant_fmu::Backend::Analytic).unwrap();
            let names: BTreeSet<&str> = mapped.iter().map(|(n, _)| n.as_str()).collect();
            let params: BTreeSet<&str> = table
                .description
                .variables()
                .iter()
                .filter(|v| v.causality == Causality::Parameter)
                .map(|v| v.name.as_str())
                .collect();
            assert_eq!(params, names, "{side:?}");
            assert_eq!(mapped.len(), names.len(), "no name mapped twice");
            let mut values = ParameterValues::start(&table);
            for (name, v) in &mapped {
                match v {
                    Start::Real(x) => values.reals[table.real(name)] = *x,
                    Start::Integer(k) | Start::Enumeration(k) => values.ints[table.int(name)] = *k,
                    other => panic!("{name}: {other:?}"),
                }
            }
            let spec = three_link::site_spec(&table, &values).unwrap();
            assert_eq!(
                spec,
                teleop_sim::site::SiteSpec::of(&scenario.plant, side),
                "{side:?}"
            );
        }
    }
}
