//! The stiff W-method integrator against RK4 at 1e-5 s on the paper scenarios: continuous
//! (`scenarios/paper.toml`) and its sampled 1 kHz variant with 20 Hz filters, 10 s each.
//!
//! The reference is RK4 at 1e-5 s, ten times finer than the step its stability needs: its own
//! error is below 1e-8 m and 1e-4 N (RK4 at 1e-4 s already agrees with it to 4e-8 m in
//! position). The acceptance bounds are the issue's: at every output sample (1 ms),
//! `|Δx − Δx_ref| ≤ 1e-5 m` and `|Δf − Δf_ref| ≤ 1e-3 N`, per axis; the end-effector positions
//! themselves are held to the same 1e-5 m.

use teleop_sim::closed_loop::Trajectory;
use teleop_sim::family::TwoLink;
use teleop_sim::run::run_analytic;
use teleop_sim::scenario::Scenario;

const PAPER: &str = include_str!("../../scenarios/paper.toml");

fn variant(sampled: bool, integrator: &str, step: f64) -> Scenario<2, TwoLink> {
    assert!(PAPER.contains("step = 1e-4 ") && PAPER.contains("integrator = \"rk4\""));
    let mut t = PAPER
        .replacen("step = 1e-4 ", &format!("step = {step} "), 1)
        .replacen(
            "integrator = \"rk4\"",
            &format!("integrator = \"{integrator}\""),
            1,
        );
    if sampled {
        t = t
            .replacen("mode = \"continuous\"", "mode = \"sampled\"", 1)
            .replacen(
                "[controller.filters]",
                "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n",
                1,
            );
    }
    Scenario::<2, TwoLink>::parse(&t).unwrap()
}

/// Largest per-axis differences of (positions, Δx, Δf) over the common samples.
fn worst(a: &Trajectory<2>, b: &Trajectory<2>) -> (f64, f64, f64) {
    assert_eq!(a.samples.len(), b.samples.len());
    let (mut x, mut dx, mut df) = (0.0f64, 0.0f64, 0.0f64);
    for (p, q) in a.samples.iter().zip(&b.samples) {
        assert!((p.time - q.time).abs() < 1e-9);
        x = x
            .max((p.master.x - q.master.x).abs().max())
            .max((p.slave.x - q.slave.x).abs().max());
        dx = dx.max((p.dx - q.dx).abs().max());
        df = df.max((p.df - q.df).abs().max());
    }
    (x, dx, df)
}

fn check(sampled: bool) {
    let reference = run_analytic(&variant(sampled, "rk4", 1e-5), &mut |_| {}).unwrap();
    let fast = run_analytic(&variant(sampled, "rosenbrock", 1e-3), &mut |_| {}).unwrap();
    assert_eq!(reference.samples.len(), 10_001);
    let (x, dx, df) = worst(&fast, &reference);
    eprintln!(
        "sampled = {sampled}: max |x − x_ref| {x:.2e} m, |Δx − Δx_ref| {dx:.2e} m, |Δf − Δf_ref| {df:.2e} N"
    );
    assert!(x <= 1e-5, "positions differ by {x:e} m");
    assert!(dx <= 1e-5, "Δx differs by {dx:e} m");
    assert!(df <= 1e-3, "Δf differs by {df:e} N");
}

#[test]
fn continuous_paper_scenario_matches_fine_rk4() {
    check(false);
}

#[test]
fn sampled_paper_scenario_matches_fine_rk4() {
    check(true);
}
