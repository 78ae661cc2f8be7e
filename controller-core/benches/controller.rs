//! Controller step costs: one evaluation of the laws (4)–(5) and one exact observer step, with
//! a 2×2 matrix inverse measured in the same run as the reference the figures are read against.
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Vector2, Vector3};
use std::hint::black_box;
use teleop_core::{
    ControllerConfig, ControllerState, DobController, FilterCutoffs, Gains, Measurement, PlanarArm,
    PlanarLink, Switches, TwoLinkArm, TwoLinkParams,
};

fn setup() -> (
    DobController<2, TwoLinkArm, TwoLinkArm>,
    Measurement<2>,
    Measurement<2>,
) {
    let arm = |m1, m2, l1, l2| TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2 }, 9.81);
    let c = DobController::new(ControllerConfig {
        master: arm(2.82, 2.36, 0.62, 0.56),
        slave: arm(1.16, 1.29, 0.38, 0.52),
        gains: Gains::paper(),
        switches: Switches::default(),
        filters: FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(20.0),
            form: teleop_core::FilterForm::ZohState,
        },
    })
    .unwrap();
    let m = Measurement {
        q: Vector2::new(0.52, 2.36),
        qd: Vector2::new(0.1, -0.2),
        x: Vector2::new(0.2, 0.4),
        xd: Vector2::new(0.05, 0.0),
        xdd: Vector2::new(0.3, -0.1),
        force: Vector2::new(-10.0, 2.0),
    };
    let s = Measurement {
        q: Vector2::new(0.0, 1.57),
        x: Vector2::new(0.5, 0.5),
        ..m
    };
    (c, m, s)
}

fn bench(c: &mut Criterion) {
    // Reference measured in the same run: one 2×2 matrix inverse (nalgebra's closed form).
    let a = nalgebra::Matrix2::new(2.0, 0.3, -0.4, 1.5);
    c.bench_function("reference: 2x2 matrix inverse", |b| {
        b.iter(|| black_box(a).try_inverse().unwrap())
    });
    let (ctrl, m, s) = setup();
    let st = ControllerState::initial(&m, &s);
    // Every input through black_box: evaluate may be inlined into the loop, and constant
    // inputs would let the compiler hoist the arm models out of it.
    c.bench_function("controller evaluate (laws 4-5)", |b| {
        b.iter(|| {
            ctrl.evaluate(black_box(&st), black_box(&m), black_box(&s))
                .unwrap()
        })
    });
    let ev = ctrl.evaluate(&st, &m, &s).unwrap();
    c.bench_function("observer advance (exact ZOH, 1 ms)", |b| {
        b.iter(|| {
            ctrl.advance(
                black_box(&st),
                black_box(&m),
                black_box(&s),
                black_box(&ev),
                1e-3,
            )
            .unwrap()
        })
    });
    c.bench_function("controller step (evaluate + advance)", |b| {
        b.iter(|| {
            let (st, m, s) = (black_box(&st), black_box(&m), black_box(&s));
            let ev = ctrl.evaluate(st, m, s).unwrap();
            ctrl.advance(st, m, s, &ev, 1e-3).unwrap()
        })
    });
}

/// The same step on three-link planar arms (recursive joint-space terms, generic Cartesian
/// formula): what an N = 3 controller costs.
fn bench_three_link(c: &mut Criterion) {
    let link = |mass, length, com, inertia| PlanarLink {
        mass,
        length,
        com,
        inertia,
    };
    let arm = PlanarArm::new(
        [
            link(2.1, 0.5, 0.19, 0.061),
            link(1.4, 0.42, 0.27, 0.023),
            link(0.65, 0.2, 0.08, 0.0042),
        ],
        9.81,
    );
    let i = Matrix3::identity();
    let ctrl = DobController::new(ControllerConfig {
        master: arm,
        slave: arm,
        gains: Gains {
            kmv: i * 10.0,
            kmp: i * 20.0,
            ksv: i * 10.0,
            ksp: i * 20.0,
            cmf: i,
            csf: i,
            lm: i * 20.0,
            ls: i * 20.0,
            gamma: 1.0,
        },
        switches: Switches::default(),
        filters: FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(20.0),
            form: teleop_core::FilterForm::ZohState,
        },
    })
    .unwrap();
    let m = Measurement {
        q: Vector3::new(0.52, 1.9, -0.6),
        qd: Vector3::new(0.1, -0.2, 0.3),
        x: Vector3::new(0.2, 0.4, 1.8),
        xd: Vector3::new(0.05, 0.0, 0.1),
        xdd: Vector3::new(0.3, -0.1, 0.2),
        force: Vector3::new(-10.0, 2.0, 0.5),
    };
    let s = Measurement {
        q: Vector3::new(0.0, 1.57, 0.4),
        x: Vector3::new(0.5, 0.5, 2.0),
        ..m
    };
    let st = ControllerState::initial(&m, &s);
    c.bench_function("controller step, three-link planar arms", |b| {
        b.iter(|| {
            let (st, m, s) = (black_box(&st), black_box(&m), black_box(&s));
            let ev = ctrl.evaluate(st, m, s).unwrap();
            ctrl.advance(st, m, s, &ev, 1e-3).unwrap()
        })
    });
}

criterion_group!(benches, bench, bench_three_link);
criterion_main!(benches);
