//! Compares the paper scenarios run with the W-method (and RK4 at 1e-4 s) against RK4 at
//! 1e-5 s: the largest differences of positions, Δx and forces over every output sample.
//!
//! `cargo run --release -p teleop-sim --example integrator_accuracy [TOLERANCE ...]` (default
//! 1e-6; RK4 at 1e-4, 2e-4 and 1e-3 s for comparison).
use std::time::Instant;
use teleop_sim::closed_loop::Trajectory;
use teleop_sim::family::TwoLink;
use teleop_sim::run::run_analytic;
use teleop_sim::scenario::Scenario;

const PAPER: &str = include_str!("../../scenarios/paper.toml");

fn variant(sampled: bool, integrator: &str, step: f64, tol: f64) -> Scenario<2, TwoLink> {
    let mut t = PAPER
        .replace(
            "step = 1e-4 ",
            &format!("step = {step}\ntolerance = {tol:e} "),
        )
        .replace(
            "integrator = \"rk4\"",
            &format!("integrator = \"{integrator}\""),
        );
    if sampled {
        t = t
            .replace("mode = \"continuous\"", "mode = \"sampled\"")
            .replace(
                "[controller.filters]",
                "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n",
            );
    }
    Scenario::<2, TwoLink>::parse(&t).unwrap()
}

fn diff(a: &Trajectory<2>, b: &Trajectory<2>) -> (f64, f64, f64, f64) {
    let (mut x, mut dx, mut f, mut df) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (p, q) in a.samples.iter().zip(&b.samples) {
        assert!((p.time - q.time).abs() < 1e-9);
        x = x
            .max((p.master.x - q.master.x).abs().max())
            .max((p.slave.x - q.slave.x).abs().max());
        dx = dx.max((p.dx - q.dx).abs().max());
        f = f
            .max((p.master.force - q.master.force).abs().max())
            .max((p.slave.force - q.slave.force).abs().max());
        df = df.max((p.df - q.df).abs().max());
    }
    (x, dx, df, f)
}

fn main() {
    let tols: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let tols = if tols.is_empty() { vec![1e-6] } else { tols };
    for sampled in [false, true] {
        let name = if sampled {
            "sampled 1 kHz, 20 Hz filters"
        } else {
            "continuous"
        };
        let reference = run_analytic(&variant(sampled, "rk4", 1e-5, 1.0), &mut |_| {}).unwrap();
        let mut cases = vec![("rk4", 1e-4, 0.0), ("rk4", 2e-4, 0.0), ("rk4", 1e-3, 0.0)];
        cases.extend(tols.iter().map(|&tol| ("rosenbrock", 1e-3, tol)));
        for (integ, h, tol) in cases {
            let s = variant(sampled, integ, h, tol.max(1e-300));
            let t0 = Instant::now();
            let r = run_analytic(&s, &mut |_| {});
            let wall = t0.elapsed().as_secs_f64();
            match r {
                Ok(tr) => {
                    let (x, dx, df, f) = diff(&tr, &reference);
                    println!(
                        "{name}: {integ} {h:e} s tol {tol:e}: max |x - x_ref| {x:.2e} m, \
                         |Δx - Δx_ref| {dx:.2e} m, |Δf - Δf_ref| {df:.2e} N, \
                         |fh, fe - ref| {f:.2e} N ({wall:.3} s)"
                    );
                }
                Err(e) => println!("{name}: {integ} {h:e} s: {e}"),
            }
        }
    }
}
