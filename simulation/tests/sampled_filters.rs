//! The two filter forms of a sampled controller (docs/src/theory/sampled-stability.md): at 1 ms with 50 Hz filters on the measured accelerations and forces, the
//! `zoh_state` form (the law reads the continuous filter's state, one period late) diverges,
//! while the `digital` form (`y_k = y_{k−1} + α (u_k − y_{k−1})`, with the current sample)
//! stays stable. The digital result is confirmed by a sampled loop written here from the
//! plant interface, with the filters outside an unfiltered controller.

use nalgebra::Vector2;
use teleop_core::{
    ControllerState, DobController, FilterCutoffs, FilterForm, Measurement, TwoLinkArm,
};
use teleop_sim::analytic_plant::AnalyticPlant;
use teleop_sim::closed_loop::{SimError, Trajectory};
use teleop_sim::family::TwoLink;
use teleop_sim::plant::{Command, Commands, Plant};
use teleop_sim::run::run_analytic;
use teleop_sim::scenario::Scenario;

const PAPER: &str = include_str!("../../scenarios/paper.toml");

/// The paper scenario sampled at 1 ms for `duration` s, with `filters` (TOML lines) in
/// `[controller.filters]`.
fn sampled(duration: f64, filters: &str) -> Scenario<2, TwoLink> {
    let text = PAPER
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace("duration = 10.0", &format!("duration = {duration}"))
        .replace(
            "output_interval = 1e-3",
            "output_interval = 1e-3\ncontroller_period = 1e-3",
        )
        .replace(
            "[controller.filters]",
            &format!("[controller.filters]\n{filters}\n"),
        );
    Scenario::<2, TwoLink>::parse(&text).unwrap()
}

/// `max ‖Δx‖` for `t ≥ 2 s`, the stability map's criterion.
fn settled_error(t: &Trajectory<2>) -> f64 {
    t.samples
        .iter()
        .filter(|s| s.time >= 2.0 - 1e-9)
        .map(|s| s.dx.norm())
        .fold(0.0, f64::max)
}

/// `(t, xm, xs)` at each controller period.
type Positions = Vec<(f64, Vector2<f64>, Vector2<f64>)>;

/// A sampled loop from the plant interface alone: every 1 ms read the sensors, low-pass the
/// accelerations and forces with `y_k = y_{k−1} + α (u_k − y_{k−1})`, evaluate an unfiltered
/// controller on the filtered signals, hold its Cartesian commands over ten 0.1 ms plant
/// steps, advance its observers over the period. Returns `(t, xm, xs)` every period.
fn independent_loop(
    s: &Scenario<2, TwoLink>,
    cutoff_hz: f64,
    duration: f64,
) -> Result<Positions, String> {
    let h = 1e-3;
    let alpha = 1.0 - (-2.0 * std::f64::consts::PI * cutoff_hz * h).exp();
    let mut config = s.controller;
    config.filters = FilterCutoffs::default();
    let c: DobController<2, TwoLinkArm, TwoLinkArm> =
        DobController::new(config).map_err(|e| e.to_string())?;
    let mut plant = AnalyticPlant::new(&s.plant).map_err(|e| e.to_string())?;
    let first = plant.sensors();
    let (mut ym, mut ys) = (first.master.measurement(), first.slave.measurement());
    let mut state = ControllerState::initial(&ym, &ys);
    let mut out = Vec::new();
    for k in 0..=(duration / h).round() as usize {
        let sensors = plant.sensors();
        for (y, u) in [
            (&mut ym, sensors.master.measurement()),
            (&mut ys, sensors.slave.measurement()),
        ] {
            let (xdd, force) = (
                y.xdd + (u.xdd - y.xdd) * alpha,
                y.force + (u.force - y.force) * alpha,
            );
            *y = Measurement { xdd, force, ..u };
        }
        out.push((k as f64 * h, sensors.master.x, sensors.slave.x));
        let ev = c
            .evaluate(&state, &ym, &ys)
            .map_err(|e| format!("t = {}: {e}", k as f64 * h))?;
        plant.set_commands(&Commands {
            master: Command::CartesianForce(ev.output.fm),
            slave: Command::CartesianForce(ev.output.fs),
        });
        state = c
            .advance(&state, &ym, &ys, &ev, h)
            .map_err(|e| e.to_string())?;
        for _ in 0..10 {
            plant
                .step(1e-4)
                .map_err(|e| format!("t = {}: {e}", k as f64 * h))?;
        }
        if !(ev.output.fm.norm() < 1e6 && ev.output.fs.norm() < 1e6) {
            return Err(format!("diverged at t = {}", k as f64 * h));
        }
    }
    Ok(out)
}

#[test]
fn at_1_ms_with_50_hz_filters_the_digital_form_is_stable_and_the_zoh_state_form_diverges() {
    let filters =
        |form: &str| format!("acceleration_hz = 50.0\nforce_hz = 50.0\nform = \"{form}\"");
    // zoh_state: diverges within a tenth of a second (the map: 0.096 s).
    match run_analytic(&sampled(3.0, &filters("zoh_state")), &mut |_| {}) {
        Err(SimError::Diverged { time, .. }) => assert!(time < 0.2, "diverged late: {time}"),
        other => panic!("expected divergence, got {other:?}"),
    }
    // digital: bounded, and settled as the continuous run (5.3 mm over t ≥ 2 s) to within the
    // map's 0.05 m tolerance.
    let s = sampled(3.0, &filters("digital"));
    assert_eq!(
        s.controller.filters.form,
        FilterForm::Digital { period: 1e-3 }
    );
    let t = run_analytic(&s, &mut |_| {}).unwrap();
    let settled = settled_error(&t);
    assert!(settled < 0.05, "max ‖Δx‖ after 2 s = {settled}");
    // The independent loop: stable too, and the same run. It differs from the project's
    // loop only in how α is rounded (exp vs exp_m1, a few ulp) and in the order of the filter
    // arithmetic; a stable loop keeps such differences at round-off, far below 1e-9 m.
    let independent = independent_loop(&s, 50.0, 3.0).unwrap();
    assert_eq!(independent.len(), t.samples.len());
    let mut worst = 0.0f64;
    for ((time, xm, xs), sample) in independent.iter().zip(&t.samples) {
        assert!((time - sample.time).abs() < 1e-9);
        worst = worst.max((xm - sample.master.x).abs().max());
        worst = worst.max((xs - sample.slave.x).abs().max());
        if *time >= 2.0 {
            assert!(
                (xm - xs).norm() < 0.05,
                "independent loop: ‖Δx‖ at {time} s"
            );
        }
    }
    eprintln!("independent loop vs run_sampled, 50 Hz digital: max |Δx position| {worst:e} m");
    assert!(worst < 1e-9, "independent loop vs run_sampled: {worst:e} m");
}

#[test]
fn the_independent_loop_with_the_zoh_state_delay_diverges_too() {
    // The check of the check: the independent loop fed with the previous period's filter
    // output (one period later, as the zoh_state form does) diverges at 50 Hz.
    let s = sampled(1.0, "");
    let h = 1e-3;
    let alpha = 1.0 - (-2.0 * std::f64::consts::PI * 50.0 * h).exp();
    let mut config = s.controller;
    config.filters = FilterCutoffs::default();
    let c: DobController<2, TwoLinkArm, TwoLinkArm> = DobController::new(config).unwrap();
    let mut plant = AnalyticPlant::new(&s.plant).unwrap();
    let first = plant.sensors();
    let (mut ym, mut ys) = (first.master.measurement(), first.slave.measurement());
    let mut state = ControllerState::initial(&ym, &ys);
    let mut diverged = None;
    for k in 0..1000 {
        let sensors = plant.sensors();
        let (mut um, mut us) = (sensors.master.measurement(), sensors.slave.measurement());
        // The law reads the filter state from before this sample ...
        (um.xdd, um.force, us.xdd, us.force) = (ym.xdd, ym.force, ys.xdd, ys.force);
        let ev = c.evaluate(&state, &um, &us).unwrap();
        if !(ev.output.fm.norm() < 1e6 && ev.output.fs.norm() < 1e6) {
            diverged = Some(k as f64 * h);
            break;
        }
        plant.set_commands(&Commands {
            master: Command::CartesianForce(ev.output.fm),
            slave: Command::CartesianForce(ev.output.fs),
        });
        state = c.advance(&state, &um, &us, &ev, h).unwrap();
        // ... and the sample enters the state afterwards.
        for (y, u) in [(&mut ym, sensors.master), (&mut ys, sensors.slave)] {
            y.xdd += (u.xdd - y.xdd) * alpha;
            y.force += (u.force - y.force) * alpha;
        }
        if (0..10).any(|_| plant.step(1e-4).is_err()) {
            diverged = Some(k as f64 * h);
            break;
        }
    }
    let time = diverged.expect("the one-period-late loop should diverge within 1 s");
    eprintln!("independent one-period-late loop, 50 Hz: diverged at {time} s");
    assert!(time < 0.2, "diverged at {time} s");
}
