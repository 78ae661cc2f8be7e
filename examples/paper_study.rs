//! The paper's Section IV study through the library: with and without the observers.
//!
//! `cargo run --release -p teleop-examples --example paper_study`
use teleop_sim::family::TwoLink;
use teleop_sim::run::run_analytic;
use teleop_sim::scenario::Scenario;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios");
    for name in ["paper", "paper-no-dob"] {
        let s = Scenario::<2, TwoLink>::load(format!("{dir}/{name}.toml").as_ref())?;
        let t = run_analytic(&s, &mut |_| {})?;
        let post = t.samples.iter().filter(|x| x.time >= 5.0);
        let (mut dx, mut df) = ([0.0f64; 2], [0.0f64; 2]);
        for x in post {
            for k in 0..2 {
                dx[k] = dx[k].max(x.dx[k].abs());
                df[k] = df[k].max(x.df[k].abs());
            }
        }
        println!(
            "{name:13} after 5 s: max |Δx| = ({:.2e}, {:.2e}) m, max |Δf| = ({:.3}, {:.3}) N",
            dx[0], dx[1], df[0], df[1]
        );
    }
    Ok(())
}
