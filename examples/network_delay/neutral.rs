//! The neutral-radius cases: without filters the messages carry each side's acceleration and
//! force, which depend directly on the message received, so the delayed loop is a neutral
//! system whose difference operator has the spectral radius `ρ(D_m D_s)`. Above 1 the loop is
//! unstable for every positive delay; below 1 it keeps its stability for small delays.
//!
//! The continuous loop (each side's acceleration–force loop solved exactly) is simulated in
//! the co-simulation master's exact coupling on two analytic sites, at 1 ms.

use std::fmt::Write;
use teleop_core::split::split;
use teleop_sim::analytic_site::AnalyticSite;
use teleop_sim::closed_loop::{NominalModels, SimError};
use teleop_sim::cosim::{CosimSettings, Coupling, NativeSite};
use teleop_sim::delay_stability::simulate::{Probe, largest_stable_near, probe_exact};
use teleop_sim::delay_stability::{DelayLoop, OperatingPoint, plant_at, spectrum};
use teleop_sim::family::TwoLink;
use teleop_sim::plant::Side;
use teleop_sim::run::run_analytic;
use teleop_sim::scenario::Scenario;
use teleop_sim::site::SiteSpec;

const PAPER: &str = include_str!("../../scenarios/paper.toml");

/// The cases: the paper; the slave's nominal masses doubled (its law then commands twice the
/// force the arm needs for the master's acceleration: `ρ > 1`); the paper with a light hand
/// (`ρ < 1` by a wider margin).
fn cases() -> Vec<(&'static str, Vec<(&'static str, &'static str)>)> {
    vec![
        ("paper", vec![]),
        (
            "slave nominal masses × 2",
            vec![("m1 = 1.16", "m1 = 2.32"), ("m2 = 1.29", "m2 = 2.58")],
        ),
        ("hand mass 2 kg", vec![("mass = 11.6", "mass = 2.0")]),
    ]
}

fn scenario(edits: &[(&str, &str)]) -> Result<Scenario<2, TwoLink>, String> {
    let mut text = PAPER.to_string();
    for (a, b) in edits {
        if !text.contains(a) {
            return Err(format!("paper.toml: no `{a}`"));
        }
        text = text.replacen(a, b, 1);
    }
    Scenario::<2, TwoLink>::parse(&text)
}

/// Writes the neutral-radius table.
pub fn run(duration: f64, md: &mut String) -> Result<(), Box<dyn std::error::Error>> {
    writeln!(md, "\n## Neutral radius (no filters, continuous loop)\n")?;
    writeln!(
        md,
        "| case | ρ(D_m D_s) | zero-delay max Re (1/s) | predicted (Padé 2, 4, 8) | simulated, exact coupling at 1 ms (growth at 1 ms) | growth at 1 ms, period 0.1 ms (1/s) |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|")?;
    let h = 1e-3;
    for (name, edits) in cases() {
        let s = scenario(&edits)?;
        eprintln!("neutral {name}: reference run");
        let reference = run_analytic(&s, &mut |_| {})?;
        let last = reference.samples.last().ok_or("empty run")?;
        let (master, slave) = split(s.controller)?;
        let l = DelayLoop::new(&s.plant, master.clone(), slave.clone(), last.time);
        let op = l.equilibrium(&OperatingPoint::guess_from(last))?;
        let p = l.continuous(&op)?;
        let (cm, cs) = l.continuous_models(&op)?;
        let guess = p.crossing.map_or(0.05, |c| c.delay);
        let pade: Vec<String> = [2, 4, 8]
            .iter()
            .map(|&n| {
                spectrum::pade_critical_delay(&cm, &cs, n, guess)
                    .map_or("-".into(), |t| format!("{:.2}", t * 1e3))
            })
            .collect();
        let nominal = NominalModels {
            master: s.controller.master,
            slave: s.controller.slave,
        };
        let mut kicked = plant_at(&s.plant, &op);
        kicked.slave.initial_q[0] += 1e-6;
        // A run with the controller period `period`, a round trip of `d` periods, lasting
        // `duration` seconds.
        let run_at = |period: f64, d: usize, duration: f64| -> Result<_, SimError> {
            let settings = CosimSettings {
                coupling: Coupling::Exact,
                actuation: s.settings.actuation,
                start_time: 0.0,
                period,
                periods: 0,
                record_every: 1,
                divergence_limit: s.settings.divergence_limit,
            };
            let probe = Probe {
                duration,
                ..Probe::default()
            };
            let site = |side| {
                AnalyticSite::new(
                    &SiteSpec::of(&kicked, side),
                    s.settings.integrator,
                    s.settings.step,
                )
            };
            let mut m = NativeSite::new(site(Side::Master)?);
            let mut sl = NativeSite::new(site(Side::Slave)?);
            let g = probe_exact::<2, teleop_sim::family::TwoLink, _, _>(
                &mut m,
                &mut sl,
                (&master, &slave),
                &op,
                d,
                &settings,
                &nominal,
                &probe,
            )?;
            eprintln!("neutral {name}: period {period}, d = {d}: {g:?}");
            Ok(g)
        };
        let run = |d: usize| run_at(h, d, duration);
        // From the predicted crossing (in periods of 1 ms); the runs decide every delay.
        let guess = match (p.neutral_radius > 1.0, p.crossing) {
            (false, Some(c)) => (c.delay / h).ceil() as usize,
            _ => 1,
        };
        let at_one = run(1)?;
        // Unstable at one period already: the neutral growth, no crossing to bisect.
        let simulated = if at_one.stable() {
            largest_stable_near(
                |d| Ok(run(d)?.stable()),
                guess,
                crate::cases::MAX_PERIODS,
                crate::cases::RESOLUTION,
            )?
        } else {
            run(0)?.stable().then_some(0)
        };
        // The same 1 ms round trip at a tenth of the period: the exact coupling holds each
        // command over a period, which near the friction's 3500 1/s mode is not the
        // continuous loop the prediction describes.
        let fine = run_at(h / 10.0, 10, 10.0)?;
        let growth = |g: &teleop_sim::delay_stability::simulate::Growth| {
            g.diverged_at.map_or(format!("{:.3}", g.rate), |t| {
                format!("diverged at {t:.3} s")
            })
        };
        writeln!(
            md,
            "| {name} | {:.3} | {:.3} | {} ({}) | {} ({}) | {} |",
            p.neutral_radius,
            p.zero_delay,
            match (p.neutral_radius > 1.0, p.crossing) {
                (true, _) => "0 (every delay)".to_string(),
                (false, Some(c)) => format!(
                    "{:.2} ms at {:.2} Hz",
                    c.delay * 1e3,
                    c.frequency / std::f64::consts::TAU
                ),
                (false, None) => "none".to_string(),
            },
            pade.join(", "),
            simulated.map_or("unstable at 0".into(), |d| format!("{d} ms")),
            growth(&at_one),
            growth(&fine),
        )?;
    }
    Ok(())
}
