//! The packaged FMU as the controller of the sampled paper scenario, against the native one.
//!
//! Build the FMU first: `cargo xtask package`, then
//! `cargo run --release -p teleop-examples --example fmu_in_the_loop`.
use teleop_sim::analytic_plant::AnalyticPlant;
use teleop_sim::closed_loop::{NativeSampled, run_sampled};
use teleop_sim::family::TwoLink;
use teleop_sim::run::{native_controller, nominal_models};
use teleop_sim::scenario::Scenario;
use teleop_system::{FmuController, default_fmu_path};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml");
    let text = std::fs::read_to_string(path)?
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace("duration = 10.0", "duration = 3.0")
        .replace(
            "[controller.filters]",
            // zoh_state here; the FMU runs the digital form too (its filter.form parameter).
            "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\nform = \"zoh_state\"\n",
        );
    let s = Scenario::<2, TwoLink>::parse(&text)?;
    let fmu = default_fmu_path();
    let mut via_fmu = FmuController::from_scenario(&fmu, &s)?;
    let mut native = NativeSampled::new(native_controller(&s)?);
    let a = run_sampled::<2, TwoLink, _, _>(
        &mut AnalyticPlant::new(&s.plant)?,
        &mut via_fmu,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )?;
    let b = run_sampled::<2, TwoLink, _, _>(
        &mut AnalyticPlant::new(&s.plant)?,
        &mut native,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )?;
    let worst = a
        .samples
        .iter()
        .zip(&b.samples)
        .map(|(x, y)| {
            (x.master.f - y.master.f)
                .abs()
                .max()
                .max((x.slave.f - y.slave.f).abs().max())
        })
        .fold(0.0, f64::max);
    println!(
        "{}: {} samples, max |f_fmu − f_native| = {worst:e} N",
        fmu.display(),
        a.samples.len()
    );
    Ok(())
}
