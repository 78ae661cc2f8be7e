//! Teleoperation over a network: the critical round-trip delay of the paper scenario and of
//! the compliant-wall and rigid-wall contact scenarios, predicted from the linearised loop and
//! found in simulation; the neutral-radius cases; the map of the critical delay against the
//! environment stiffness, the gains and the filter cutoff; the effect of jitter and loss.
//!
//! `cargo run --release -p teleop-examples --example network_delay -- [--out DIR] [--quick]
//! [--sections cases,neutral,map,effects] [--cases paper,compliant,rigid]`
//!
//! Writes `DIR/network.md` (the tables of the sections run, all by default) and
//! `DIR/critical_delay_map.png` (default `out/network`). `--quick` shortens the simulated runs
//! (a smoke test; the tables in the documentation come from the full run).

mod cases;
mod effects;
mod map;
mod neutral;

use std::fmt::Write;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut out = PathBuf::from("out/network");
    let mut quick = false;
    let mut only = Vec::new();
    let mut sections = vec![
        "cases".to_string(),
        "neutral".into(),
        "map".into(),
        "effects".into(),
    ];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => out = PathBuf::from(args.next().ok_or("--out needs a directory")?),
            "--quick" => quick = true,
            "--cases" => {
                let list = args.next().ok_or("--cases needs a list")?;
                only = list.split(',').map(str::to_string).collect();
            }
            "--sections" => {
                let list = args.next().ok_or("--sections needs a list")?;
                sections = list.split(',').map(str::to_string).collect();
                if let Some(bad) = sections
                    .iter()
                    .find(|s| !["cases", "neutral", "map", "effects"].contains(&s.as_str()))
                {
                    return Err(
                        format!("unknown section {bad} (cases, neutral, map, effects)").into(),
                    );
                }
            }
            other => {
                return Err(format!(
                    "unknown argument {other} (--out DIR, --quick, --sections LIST, --cases LIST)"
                )
                .into());
            }
        }
    }
    std::fs::create_dir_all(&out)?;
    let mut md = String::new();
    writeln!(md, "# Critical delays\n")?;
    let probe_duration = if quick { 20.0 } else { 120.0 };
    let on = |name: &str| sections.iter().any(|s| s == name);
    // Jitter and loss are studied at half the simulated critical delays the cases find.
    if on("cases") || on("effects") {
        let results = cases::run_all(probe_duration, &only, &mut md)?;
        if on("effects") {
            effects::run(&results, quick, &mut md)?;
        }
    }
    if on("neutral") {
        neutral::run(probe_duration, &mut md)?;
    }
    if on("map") {
        map::run(&out, probe_duration, &mut md)?;
    }
    std::fs::write(out.join("network.md"), &md)?;
    println!("{md}");
    println!("wrote {}", out.join("network.md").display());
    Ok(())
}
