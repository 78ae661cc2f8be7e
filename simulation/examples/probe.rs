//! Development probe: prints a scenario's key signals at a few instants.
use teleop_sim::family::TwoLink;
fn main() {
    let path = std::env::args().nth(1).expect("scenario path");
    let step: f64 = std::env::args().nth(2).map_or(0.5, |s| s.parse().unwrap());
    let s = teleop_sim::scenario::Scenario::<2, TwoLink>::load(path.as_ref()).unwrap();
    let t0 = std::time::Instant::now();
    match teleop_sim::run::run_analytic(&s, &mut |_| {}) {
        Ok(traj) => {
            let mut next = 0.0;
            for x in &traj.samples {
                if x.time + 1e-9 >= next {
                    next += step;
                    println!(
                        "t={:5.2} xm=({:+.4},{:+.4}) xs=({:+.4},{:+.4}) fh=({:+.3},{:+.3}) fe=({:+.3},{:+.3}) pen={:.2e} d-dh m=({:+.3},{:+.3})",
                        x.time,
                        x.master.x[0],
                        x.master.x[1],
                        x.slave.x[0],
                        x.slave.x[1],
                        x.master.force[0],
                        x.master.force[1],
                        x.slave.force[0],
                        x.slave.force[1],
                        x.contact.penetration,
                        x.master.d[0] - x.master.dhat[0],
                        x.master.d[1] - x.master.dhat[1]
                    );
                }
            }
        }
        Err(e) => println!("error: {e}"),
    }
    println!("wall {:?}", t0.elapsed());
}
