//! The FMU in the project's own closed loop: sampled mode through the FMU equals the native
//! sampled controller, and continuous mode through the FMU's directional derivatives
//! converges to the native continuous mode as the communication step shrinks.

#[path = "fmu_support.rs"]
mod support;

use fmu_host::{DirectionalMaster, FmuController};
use teleop_sim::analytic_plant::AnalyticPlant;
use teleop_sim::closed_loop::{NativeSampled, Trajectory, run_continuous, run_sampled};
use teleop_sim::run::{native_controller, nominal_models};
use teleop_sim::scenario::Scenario;

const PAPER: &str = include_str!("../scenarios/paper.toml");

fn fmu_path() -> std::path::PathBuf {
    support::packaged().clone()
}

/// The paper scenario, sampled at 1 ms with 20 Hz filters (stable, notes §4), `duration` s,
/// with extra `[controller.filters]` keys (none: the sampled default form, `digital` at the
/// controller period; `form = "zoh_state"`).
fn sampled_paper_with(duration: f64, filter_keys: &str) -> Scenario {
    let text = PAPER
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace("duration = 10.0", &format!("duration = {duration}"))
        .replace(
            "[controller.filters]",
            &format!(
                "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n{filter_keys}\n"
            ),
        );
    Scenario::parse(&text).unwrap()
}

fn max_abs_difference(a: &Trajectory, b: &Trajectory) -> (f64, &'static str) {
    assert_eq!(a.samples.len(), b.samples.len());
    let mut worst = (0.0, "");
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert_eq!(x.time, y.time);
        for ((name, u), v) in teleop_sim::record::COLUMNS
            .iter()
            .zip(x.values())
            .zip(y.values())
        {
            let d = (u - v).abs() / u.abs().max(1.0);
            if d > worst.0 {
                worst = (d, name);
            }
        }
    }
    worst
}

#[test]
fn sampled_mode_through_the_fmu_equals_the_native_sampled_controller() {
    // Both filter forms: the FMU's filter.form / filter.samplePeriod come from the scenario.
    for keys in ["", "form = \"zoh_state\""] {
        let s = sampled_paper_with(3.0, keys);
        assert_eq!(
            matches!(
                s.controller.filters.form,
                teleop_core::FilterForm::Digital { .. }
            ),
            keys.is_empty()
        );
        sampled_run_matches(&s);
    }
}

fn sampled_run_matches(s: &Scenario) {
    let s = s.clone();
    let mut plant = AnalyticPlant::new(&s.plant).unwrap();
    let mut native = NativeSampled::new(native_controller(&s).unwrap());
    let reference = run_sampled(
        &mut plant,
        &mut native,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap();
    let mut plant = AnalyticPlant::new(&s.plant).unwrap();
    let mut fmu = FmuController::from_scenario(fmu_path(), &s).unwrap();
    let through_fmu = run_sampled(
        &mut plant,
        &mut fmu,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap();
    // The FMU runs the same teleop-core arithmetic on the same inputs: 1e-12 relative (the
    // brief's bound) leaves room only for a different evaluation order.
    let (worst, column) = max_abs_difference(&reference, &through_fmu);
    assert!(
        worst == 0.0,
        "{:?}: max relative difference {worst:e} in {column}",
        s.controller.filters.form
    );
    // The run moved: the master travelled and the observers estimated something.
    let last = reference.samples.last().unwrap();
    assert!(last.master.dhat.norm() > 0.1, "{:?}", last.master.dhat);
    assert_eq!(reference.samples.len(), 3001);
}

/// Continuous mode of the paper scenario, shortened to `duration`, samples every 10 ms.
fn continuous_paper(duration: f64) -> Scenario {
    let text = PAPER
        .replace("duration = 10.0", &format!("duration = {duration}"))
        .replace("output_interval = 1e-3", "output_interval = 1e-2");
    Scenario::parse(&text).unwrap()
}

/// Largest end-effector position difference (m) of both arms over the samples.
fn position_error(a: &Trajectory, b: &Trajectory) -> f64 {
    assert_eq!(a.samples.len(), b.samples.len());
    a.samples
        .iter()
        .zip(&b.samples)
        .map(|(x, y)| {
            assert!((x.time - y.time).abs() < 1e-9);
            (x.master.x - y.master.x)
                .amax()
                .max((x.slave.x - y.slave.x).amax())
        })
        .fold(0.0, f64::max)
}

#[test]
fn directional_derivative_master_converges_to_continuous_mode_at_first_order() {
    let duration = 1.0;
    let s = continuous_paper(duration);
    let mut plant = AnalyticPlant::new(&s.plant).unwrap();
    let controller = native_controller(&s).unwrap();
    // Reference: the native continuous mode, RK4 at 1e-4 with the loop solved at every stage.
    let reference = run_continuous(&mut plant, &controller, &s.settings, &mut |_| {}).unwrap();
    let mut errors = Vec::new();
    for h in [4e-4, 2e-4, 1e-4] {
        let mut settings = s.settings;
        settings.controller_period = h; // FMU communication step; plant RK4 stays at 1e-4
        let mut plant = AnalyticPlant::new(&s.plant).unwrap();
        let fmu = FmuController::from_scenario(fmu_path(), &s).unwrap();
        let mut master = DirectionalMaster::new(fmu).unwrap();
        let run = master
            .run(&mut plant, &nominal_models(&s), &settings)
            .unwrap();
        // The directional derivatives are exact (the laws are affine in x'', fh, fe): the
        // FMU's commands at the solved accelerations equal the linear prediction up to the
        // round-off of O(100 N) commands.
        assert!(
            run.max_loop_residual < 1e-9,
            "loop residual {:e}",
            run.max_loop_residual
        );
        assert_eq!(run.steps, (duration / h).round() as usize);
        errors.push(position_error(&reference, &run.trajectory));
    }
    eprintln!("max |x_fmu − x_continuous| for h = 4e-4, 2e-4, 1e-4 s: {errors:?}");
    // A zero-order hold over h is first-order accurate: halving h halves the difference
    // (ratios 2 ± 25 % allow for the higher-order terms at these step sizes).
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (1.5..=2.5).contains(&ratio),
            "error ratio {ratio} for halved h: {errors:?}"
        );
    }
    // The travel of the arms is O(0.1 m); at h = 1e-4 the hold error is a small fraction.
    assert!(errors[2] < 1e-3, "{errors:?}");
}
