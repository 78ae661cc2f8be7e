//! Teleoperation into a rigid wall on the rapier plant: operator force vs contact force.
//!
//! `cargo run --release -p teleop-examples --example rapier_contact`
use teleop_sim::closed_loop::{NativeSampled, run_sampled};
use teleop_sim::family::TwoLink;
use teleop_sim::run::{native_controller, nominal_models};
use teleop_sim::scenario::Scenario;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/contact-rigid.toml"
    );
    let s = Scenario::<2, TwoLink>::load(path.as_ref())?;
    let mut plant = plant_rapier::RapierPlant::from_scenario(&s)?;
    let mut c = NativeSampled::new(native_controller(&s)?);
    let t = run_sampled::<2, TwoLink, _, _>(
        &mut plant,
        &mut c,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )?;
    println!("  t (s)   fh (N)   fe (N)  contact (N)  penetration (mm)");
    for x in t.samples.iter().filter(|x| (x.time * 2.0).fract() < 1e-9) {
        println!(
            "{:7.2} {:8.3} {:8.3} {:10.3} {:12.4}",
            x.time,
            x.master.force.x,
            x.slave.force.x,
            -x.contact.force.x,
            x.contact.penetration * 1e3
        );
    }
    Ok(())
}
