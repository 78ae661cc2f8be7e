//! The paper's Section IV study reproduced on the analytic plant, with numbers asserted.
//!
//! Thresholds come from the acceptance criteria or from arguments written next to them.

use teleop_sim::closed_loop::{Sample, SimError, Trajectory};
use teleop_sim::family::TwoLink;
use teleop_sim::run::run_analytic;
use teleop_sim::scenario::Scenario;

const PAPER: &str = include_str!("../../scenarios/paper.toml");
const NO_DOB: &str = include_str!("../../scenarios/paper-no-dob.toml");

fn run(text: &str) -> Result<Trajectory<2>, SimError> {
    run_analytic(&Scenario::<2, TwoLink>::parse(text).unwrap(), &mut |_| {})
}

fn max_after(t: &Trajectory<2>, t0: f64, f: impl Fn(&Sample<2>) -> f64) -> f64 {
    t.samples
        .iter()
        .filter(|s| s.time >= t0 - 1e-12)
        .map(|s| f(s).abs())
        .fold(0.0, f64::max)
}

fn at(t: &Trajectory<2>, time: f64) -> &Sample<2> {
    t.samples
        .iter()
        .find(|s| s.time >= time - 1e-9)
        .expect("time within the run")
}

/// A sampled variant of the paper scenario at period `h` with optional filter cutoffs (in
/// the sampled-mode default form, digital).
fn sampled(h: f64, cutoff_hz: Option<f64>, duration: f64) -> String {
    let mut s = PAPER
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace("duration = 10.0", &format!("duration = {duration}"))
        .replace(
            "output_interval = 1e-3",
            &format!("output_interval = {h}\ncontroller_period = {h}"),
        );
    if let Some(fc) = cutoff_hz {
        s = s.replace(
            "[controller.filters]",
            &format!("[controller.filters]\nacceleration_hz = {fc}\nforce_hz = {fc}\n"),
        );
    }
    s
}

#[test]
fn without_observer_the_position_error_settles_to_a_constant_offset() {
    // Figure 3: from t ≈ 2 s, Δx' ≈ 0 with a constant non-zero Δx (friction and model errors
    // are not compensated).
    let t = run(NO_DOB).unwrap();
    for axis in 0..2 {
        let start = at(&t, 0.0).dx[axis];
        let late = at(&t, 10.0).dx[axis];
        let mid = at(&t, 5.0).dx[axis];
        // Four times the observer-on bound of 5 mm: clearly non-zero.
        assert!(
            late.abs() > 0.02,
            "axis {axis}: offset {late} should be clearly non-zero"
        );
        // "Constant": over the last 5 s it creeps (friction regularised by tanh) by less than
        // 5 % of the initial error, while the initial transient covered 60–75 % of it.
        assert!(
            (late - mid).abs() < 0.05 * start.abs(),
            "axis {axis}: {mid} → {late}"
        );
    }
}

#[test]
fn with_observer_position_and_force_track_after_settling() {
    let t = run(PAPER).unwrap();
    let no = run(NO_DOB).unwrap();
    for axis in 0..2 {
        let dx = max_after(&t, 5.0, |s| s.dx[axis]);
        assert!(dx < 5e-3, "axis {axis}: max |Δx| after 5 s = {dx}");
        // At least an order of magnitude better than the conventional scheme.
        assert!(dx < 0.1 * max_after(&no, 5.0, |s| s.dx[axis]));
        // Force error: the lumped disturbance keeps moving after 5 s (the observer and the
        // friction's stick regime hunt slowly, period ≈ 7 s), and Δf ≈ −½(M̂m⁻¹Δdm + M̂s⁻¹Δds)
        // follows the observer lag Δd ≈ ḋ/L. It peaks at 0.124 N on axis 1 just after 5 s and
        // stays below 0.1 N from 5.5 s on (docs/src/paper/results.md).
        let df = max_after(&t, 5.5, |s| s.df[axis]);
        assert!(df < 0.1, "axis {axis}: max |Δf| after 5.5 s = {df}");
        let rms: f64 = {
            let post: Vec<f64> = t
                .samples
                .iter()
                .filter(|s| s.time >= 5.0)
                .map(|s| s.df[axis] * s.df[axis])
                .collect();
            (post.iter().sum::<f64>() / post.len() as f64).sqrt()
        };
        assert!(rms < 0.1, "axis {axis}: RMS Δf after 5 s = {rms}");
    }
}

#[test]
fn observer_error_vanishes_for_a_constant_disturbance_and_an_exact_model() {
    // Nominal = true parameters, no friction: the only lumped disturbance is a constant
    // unmeasured force. Theorem 2: exponential convergence (slowest closed-loop mode of
    // s² + Kv s + Kp with Kv = 10, Kp = 20 is e^{−2.76 t}; 12 s give e^{−33} ≈ 5e-15 relative).
    let text = PAPER
        .replace("duration = 10.0", "duration = 12.0")
        .replace(
            "m1 = 2.82\nm2 = 2.36\nl1 = 0.62\nl2 = 0.56",
            "m1 = 2.3\nm2 = 2.3\nl1 = 0.5\nl2 = 0.5",
        )
        .replace(
            "m1 = 1.16\nm2 = 1.29\nl1 = 0.38\nl2 = 0.52",
            "m1 = 1.5\nm2 = 1.5\nl1 = 0.5\nl2 = 0.5",
        )
        .replace("coulomb = [0.49, 0.49]", "coulomb = [0.0, 0.0]")
        .replace("static = [3.5, 3.5]", "static = [0.0, 0.0]")
        .replace("viscous = [0.15, 0.15]", "viscous = [0.0, 0.0]")
        .replacen(
            "constant_disturbance = [0.0, 0.0]",
            "constant_disturbance = [3.0, -5.0]",
            1,
        );
    assert!(text.contains("[3.0, -5.0]") && text.contains("m1 = 1.5\nm2 = 1.5\nl1 = 0.5"));
    let t = run(&text).unwrap();
    let end = t.samples.last().unwrap();
    for axis in 0..2 {
        let em = (end.master.d[axis] - end.master.dhat[axis]).abs();
        let es = (end.slave.d[axis] - end.slave.dhat[axis]).abs();
        assert!(
            em < 1e-6 && es < 1e-6,
            "axis {axis}: observer errors {em:e}, {es:e}"
        );
    }
    // The disturbance the observer tracks is the applied force itself: d = M̂ x'' + N̂ − fh − fm
    // with an exact model is the unmeasured force (3, −5) N on the master.
    assert!((end.master.d[0] - 3.0).abs() < 1e-6 && (end.master.d[1] + 5.0).abs() < 1e-6);
    assert!(end.slave.d.norm() < 1e-6);
}

#[test]
fn sampled_at_1_ms_without_filters_diverges_within_milliseconds() {
    // docs/src/theory/sampled-stability.md: the one-sample-delayed acceleration/force loop has gain
    // ≈ (M̂x Cmf − I) mh/(Mx + mh) > 1 for the paper's parameters.
    let err = run(&sampled(1e-3, None, 1.0)).unwrap_err();
    match err {
        SimError::Diverged { time, .. } => assert!(time < 0.05, "diverged late: {time}"),
        other => panic!("expected divergence, got {other}"),
    }
}

#[test]
fn sampled_at_1_ms_with_a_20_hz_filter_is_stable_and_close_to_continuous() {
    let c = run(&PAPER.replace("duration = 10.0", "duration = 4.0")).unwrap();
    let mut worst = [0.0f64; 2];
    for (i, form) in ["zoh_state", "digital"].into_iter().enumerate() {
        let text = sampled(1e-3, Some(20.0), 4.0).replace(
            "force_hz = 20\n",
            &format!("force_hz = 20\nform = \"{form}\"\n"),
        );
        assert!(text.contains(&format!("form = \"{form}\"")));
        let s = run(&text).unwrap();
        assert_eq!(s.samples.len(), c.samples.len());
        // The filter delays the measured accelerations and forces by ≈ 1/(2π·20 Hz) = 8 ms,
        // plus half a period of hold (and one more period in the zoh_state form); with
        // end-effector speeds below 1 m/s the trajectories can drift apart by at most
        // ≈ 1 m/s × 9.5 ms ≈ 9.5 mm.
        for (a, b) in s.samples.iter().zip(&c.samples) {
            assert!((a.time - b.time).abs() < 1e-9);
            worst[i] = worst[i].max((a.master.x - b.master.x).abs().max());
            worst[i] = worst[i].max((a.slave.x - b.slave.x).abs().max());
        }
        assert!(
            worst[i] < 9.5e-3,
            "{form}: max |x_sampled − x_continuous| = {}",
            worst[i]
        );
        for axis in 0..2 {
            assert!(max_after(&s, 3.0, |x| x.dx[axis]) < 5e-3);
        }
    }
    // The digital form, one period less delayed, stays closer to the continuous run.
    assert!(
        worst[1] < worst[0],
        "digital {} vs zoh_state {}",
        worst[1],
        worst[0]
    );
    eprintln!(
        "max |x_sampled − x_continuous| over 4 s: zoh_state {:.2e} m, digital {:.2e} m",
        worst[0], worst[1]
    );
}
