//! Controller step costs: one evaluation of the laws (4)–(5) and one exact observer step, with
//! a 2×2 matrix inverse measured in the same run as the reference the figures are read against.
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use std::hint::black_box;
use teleop_core::{
    ControllerConfig, ControllerState, DobController, FilterCutoffs, Gains, Measurement, Switches,
    TwoLinkArm, TwoLinkParams,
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
    c.bench_function("controller evaluate (laws 4-5)", |b| {
        b.iter(|| {
            ctrl.evaluate(black_box(&st), black_box(&m), black_box(&s))
                .unwrap()
        })
    });
    let ev = ctrl.evaluate(&st, &m, &s).unwrap();
    c.bench_function("observer advance (exact ZOH, 1 ms)", |b| {
        b.iter(|| {
            ctrl.advance(black_box(&st), &m, &s, black_box(&ev), 1e-3)
                .unwrap()
        })
    });
    c.bench_function("controller step (evaluate + advance)", |b| {
        b.iter(|| {
            let ev = ctrl.evaluate(black_box(&st), &m, &s).unwrap();
            ctrl.advance(&st, &m, &s, &ev, 1e-3).unwrap()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
