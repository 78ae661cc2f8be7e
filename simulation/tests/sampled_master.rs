//! `run_sampled` is the co-simulation master (`cosim::run`, sampled coupling) over the plant's
//! two sites and the controller: it reproduces, bit for bit, the loop it replaced, written
//! here from the plant and sampled-controller interfaces alone (read the sensors at `t_k`,
//! evaluate, hold the command over the period's plant substeps, advance the controller).

use nalgebra::Vector2;
use teleop_sim::closed_loop::{
    ControllerOutputs, NativeSampled, SampledController, SimError, Trajectory, make_sample,
    run_sampled,
};
use teleop_sim::family::TwoLink;
use teleop_sim::plant::Plant;
use teleop_sim::run::{native_controller, nominal_models};
use teleop_sim::scenario::Scenario;

const PAPER: &str = include_str!("../../scenarios/paper.toml");

fn sampled(edits: &[(&str, &str)]) -> Scenario<2, TwoLink> {
    let mut text = PAPER
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace("duration = 10.0", "duration = 2.0")
        .replace(
            "output_interval = 1e-3",
            "output_interval = 2e-3\ncontroller_period = 1e-3",
        );
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    Scenario::<2, TwoLink>::parse(&text).unwrap()
}

/// The loop before the master: the plant read at each period, the command held over its
/// substeps, the lumped disturbance of the previous command, a sample every `every` periods.
fn reference(s: &Scenario<2, TwoLink>) -> Result<Trajectory<2>, SimError> {
    let settings = &s.settings;
    let nominal = nominal_models(s);
    let mut plant = s.analytic_plant()?;
    let mut controller = NativeSampled::new(native_controller(s)?);
    let h = settings.controller_period;
    let substeps = (h / settings.step).round() as usize;
    let every = (settings.output_interval / h).round() as usize;
    let periods = (settings.duration / h).round() as usize;
    let t0 = plant.time();
    let first = plant.sensors();
    controller.initialize(t0, &first.master.measurement(), &first.slave.measurement())?;
    let mut samples = Vec::new();
    let zero = Vector2::zeros();
    let mut applied = ControllerOutputs {
        fm: zero,
        fs: zero,
        tau_m: zero,
        tau_s: zero,
        dhat_m: zero,
        dhat_s: zero,
    };
    for k in 0..=periods {
        let t = t0 + k as f64 * h;
        let sensors = plant.sensors();
        let out =
            controller.outputs(&sensors.master.measurement(), &sensors.slave.measurement())?;
        if k % every == 0 {
            let (d_m, d_s) = nominal.lumped_disturbance(&sensors, &applied.fm, &applied.fs, t)?;
            samples.push(make_sample(t, &sensors, &out, d_m, d_s, plant.contact()));
        }
        if k == periods {
            break;
        }
        plant.set_commands(&out.commands(settings.actuation));
        applied = out;
        controller.step(t, h)?;
        for _ in 0..substeps {
            plant.step(settings.step)?;
        }
    }
    Ok(Trajectory { samples })
}

fn through_master(s: &Scenario<2, TwoLink>) -> Trajectory<2> {
    let mut plant = s.analytic_plant().unwrap();
    let mut c = NativeSampled::new(native_controller(s).unwrap());
    run_sampled::<2, TwoLink, _, _>(
        &mut plant,
        &mut c,
        &nominal_models(s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap()
}

#[test]
fn the_master_reproduces_the_sampled_loop_bit_for_bit() {
    let filters = (
        "[controller.filters]",
        "[controller.filters]\nacceleration_hz = 50.0\nforce_hz = 50.0\n",
    );
    let zoh = (
        "[controller.filters]",
        "[controller.filters]\nacceleration_hz = 10.0\nforce_hz = 10.0\nform = \"zoh_state\"\n",
    );
    let digital20 = (
        "[controller.filters]",
        "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n",
    );
    let torque = ("actuation = \"cartesian\"", "actuation = \"joint_torque\"");
    // (Without filters the paper's loop diverges at 1 kHz: docs/src/theory/sampled-stability.md.)
    for (what, edits) in [
        ("digital 50 Hz filters", vec![filters]),
        (
            "digital 20 Hz filters, joint torques",
            vec![digital20, torque],
        ),
        ("zoh_state 10 Hz filters", vec![zoh]),
    ] {
        let s = sampled(&edits);
        let a = reference(&s).unwrap();
        let b = through_master(&s);
        assert_eq!(a.samples.len(), 1001, "{what}");
        assert_eq!(a.samples.len(), b.samples.len(), "{what}");
        for (x, y) in a.samples.iter().zip(&b.samples) {
            let (u, v) = (x.values(), y.values());
            assert!(
                u.iter().zip(&v).all(|(p, q)| p.to_bits() == q.to_bits()),
                "{what} at t = {}: {u:?} vs {v:?}",
                x.time
            );
        }
    }
}
