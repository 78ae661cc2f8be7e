//! One rapier plant step (both arms, paper friction and hand, dt = 1 ms): free space under
//! gravity, and the slave pressing a rigid wall (gravity off).

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use plant_rapier::{RapierPlant, RapierSettings};
use std::hint::black_box;
use teleop_core::{CartesianArm, TwoLinkParams};
use teleop_sim::family::TwoLink;
use teleop_sim::friction::{JointFriction, StribeckFriction};
use teleop_sim::interaction::{Environment, ForceProfile, Hand, Impedance, Wall};
use teleop_sim::plant::{ArmSpec, Command, Commands, Plant, PlantSpec};

fn spec() -> PlantSpec<2, TwoLink> {
    let arm = |m: f64, q: [f64; 2]| ArmSpec {
        params: TwoLinkParams {
            m1: m,
            m2: m,
            l1: 0.5,
            l2: 0.5,
        },
        payload: 0.0,
        friction: StribeckFriction {
            joints: [JointFriction::PAPER; 2],
            epsilon: 1e-3,
        },
        initial_q: Vector2::new(q[0].to_radians(), q[1].to_radians()),
        disturbance: Vector2::zeros(),
    };
    PlantSpec {
        gravity: 9.81,
        master: arm(2.3, [30.0, 135.0]),
        slave: arm(1.5, [0.0, 90.0]),
        hand: Hand {
            impedance: Impedance::PAPER_HAND,
            rest: Vector2::new(-0.05, 0.38),
            exogenous: ForceProfile::Zero,
            rotation: teleop_sim::interaction::RotationalImpedance::NONE,
        },
        environment: Environment::Free,
    }
}

fn bench(c: &mut Criterion) {
    let mut free = RapierPlant::new(&spec(), RapierSettings::default()).unwrap();
    c.bench_function("rapier plant step (free, 1 ms)", |b| {
        b.iter(|| free.step(black_box(1e-3)).unwrap())
    });

    // Gravity off so the constant push keeps the slave on the wall.
    let mut s = spec();
    s.gravity = 0.0;
    let x0 = s
        .slave
        .arm(s.gravity)
        .forward_kinematics(&s.slave.initial_q);
    s.environment = Environment::RigidWall(Wall {
        point: x0 + Vector2::new(1e-3, 0.0),
        normal: Vector2::new(-1.0, 0.0),
        stiffness: 0.0,
        damping: 0.0,
    });
    let mut wall = RapierPlant::new(&s, RapierSettings::default()).unwrap();
    wall.set_commands(&Commands {
        master: Command::JointTorque(Vector2::zeros()),
        slave: Command::CartesianForce(Vector2::new(20.0, 0.0)),
    });
    for _ in 0..200 {
        wall.step(1e-3).unwrap();
    }
    assert!(
        wall.contact().penetration > 0.0,
        "the slave presses the wall"
    );
    c.bench_function("rapier plant step (rigid wall contact, 1 ms)", |b| {
        b.iter(|| wall.step(black_box(1e-3)).unwrap())
    });

    // Whole scenarios on rapier: the sampled paper scenario (1 kHz, 20 Hz filters, plant step
    // 1e-4 s, 10 s) and the rigid-wall contact scenario (10 s).
    let scenarios = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios");
    let paper = std::fs::read_to_string(format!("{scenarios}/paper.toml"))
        .unwrap()
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace("plant = \"analytic\"", "plant = \"rapier\"")
        .replace(
            "[controller.filters]",
            "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n",
        );
    let contact = std::fs::read_to_string(format!("{scenarios}/contact-rigid.toml")).unwrap();
    let mut g = c.benchmark_group("scenario on rapier, 10 s");
    g.sample_size(10);
    for (name, text) in [("paper, sampled 1 kHz", paper), ("contact-rigid", contact)] {
        let sc = teleop_sim::scenario::Scenario::<2, TwoLink>::parse(&text).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut plant = RapierPlant::from_scenario(&sc).unwrap();
                let mut ctrl = teleop_sim::closed_loop::NativeSampled::new(
                    teleop_sim::run::native_controller(&sc).unwrap(),
                );
                teleop_sim::closed_loop::run_sampled::<2, TwoLink, _, _>(
                    &mut plant,
                    &mut ctrl,
                    &teleop_sim::run::nominal_models(&sc),
                    &sc.settings,
                    &mut |_| {},
                )
                .unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
