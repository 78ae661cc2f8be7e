//! Closed-loop costs: the continuous-mode right-hand side (algebraic loop solved) and the
//! whole paper scenario in each mode, with RK4 at 1e-4 s (the reference) and the W-method.
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use teleop_core::{ControllerState, Measurement};
use teleop_sim::analytic_plant::AnalyticPlant;
use teleop_sim::closed_loop::{LoopState, NativeController, evaluate_continuous};
use teleop_sim::family::TwoLink;
use teleop_sim::run::run_analytic;
use teleop_sim::scenario::Scenario;

const PAPER: &str = include_str!("../../scenarios/paper.toml");

fn sampled_paper_text() -> String {
    PAPER
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace(
            "[controller.filters]",
            "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n",
        )
}

fn sampled_paper() -> Scenario<2, TwoLink> {
    Scenario::<2, TwoLink>::parse(&sampled_paper_text()).unwrap()
}

/// The scenario with the W-method at 1 ms intervals (error-controlled steps inside).
fn rosenbrock(text: &str) -> Scenario<2, TwoLink> {
    let text = text
        .replace("step = 1e-4 ", "step = 1e-3 ")
        .replace("integrator = \"rk4\"", "integrator = \"rosenbrock\"");
    Scenario::<2, TwoLink>::parse(&text).unwrap()
}

fn bench(c: &mut Criterion) {
    let s = Scenario::<2, TwoLink>::parse(PAPER).unwrap();
    let plant = AnalyticPlant::new(&s.plant).unwrap();
    let ctrl = NativeController::<2, TwoLink>::new(s.controller).unwrap();
    let y = LoopState {
        joints: plant.joint_states(),
        ctrl: ControllerState::initial(&Measurement::zeros(), &Measurement::zeros()),
    };
    c.bench_function("closed-loop rhs (continuous, loop solved)", |b| {
        b.iter(|| {
            evaluate_continuous(&plant, &ctrl, s.settings.actuation, black_box(&y), 0.1).unwrap()
        })
    });
    let mut g = c.benchmark_group("paper scenario 10 s");
    g.sample_size(10);
    g.bench_function("continuous, RK4 1e-4 s", |b| {
        b.iter(|| run_analytic(black_box(&s), &mut |_| {}).unwrap())
    });
    let cw = rosenbrock(PAPER);
    g.bench_function("continuous, Rosenbrock-W 1 ms", |b| {
        b.iter(|| run_analytic(black_box(&cw), &mut |_| {}).unwrap())
    });
    let sp = sampled_paper();
    g.bench_function("sampled 1 kHz, 20 Hz filters, plant 1e-4 s", |b| {
        b.iter(|| run_analytic(black_box(&sp), &mut |_| {}).unwrap())
    });
    let sw = rosenbrock(&sampled_paper_text());
    g.bench_function(
        "sampled 1 kHz, 20 Hz filters, plant Rosenbrock-W 1 ms",
        |b| b.iter(|| run_analytic(black_box(&sw), &mut |_| {}).unwrap()),
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
