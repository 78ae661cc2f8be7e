//! Jitter and loss below the critical delay: each scenario from its own start over a link with
//! half its simulated critical round trip as the constant delay, with jitter and loss added;
//! the sweep's metrics of each run ([`teleop_sweep::outcome::metrics`]).

use crate::cases::{CaseResult, plant};
use std::fmt::Write;
use teleop_sim::channel::{ChannelSpec, Jitter, Loss, Order};
use teleop_sim::closed_loop::SimError;
use teleop_sim::network::{NetworkSpec, run_scenario};
use teleop_sweep::outcome::metrics;

/// The link variations, by name: `(jitter as a fraction of the one-way delay, order, loss)`.
fn variations() -> Vec<(&'static str, f64, Order, Loss)> {
    let ge = Loss::GilbertElliott {
        good_to_bad: 0.01,
        bad_to_good: 0.2,
        loss_good: 0.0,
        loss_bad: 1.0,
    };
    vec![
        ("constant delay", 0.0, Order::InOrder, Loss::None),
        ("jitter 50 %, in order", 0.5, Order::InOrder, Loss::None),
        (
            "jitter 50 %, out of order",
            0.5,
            Order::OutOfOrder,
            Loss::None,
        ),
        ("jitter 100 %, in order", 1.0, Order::InOrder, Loss::None),
        (
            "jitter 100 %, out of order",
            1.0,
            Order::OutOfOrder,
            Loss::None,
        ),
        (
            "loss 5 % independent",
            0.0,
            Order::InOrder,
            Loss::Independent { probability: 0.05 },
        ),
        (
            "loss 20 % independent",
            0.0,
            Order::InOrder,
            Loss::Independent { probability: 0.2 },
        ),
        (
            "loss 4.8 % in bursts of 5 (Gilbert–Elliott)",
            0.0,
            Order::InOrder,
            ge,
        ),
        (
            "jitter 100 % out of order + loss 20 %",
            1.0,
            Order::OutOfOrder,
            Loss::Independent { probability: 0.2 },
        ),
    ]
}

/// Writes the table.
pub fn run(
    results: &[CaseResult],
    quick: bool,
    md: &mut String,
) -> Result<(), Box<dyn std::error::Error>> {
    writeln!(md, "\n## Jitter and loss below the critical delay\n")?;
    writeln!(
        md,
        "| scenario | link | outcome | max ‖Δx‖ after settling (mm) | RMS ‖Δx‖ (mm) | max ‖Δf‖ after settling (N) |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|")?;
    for r in results {
        let s = &r.scenario;
        let h = s.settings.controller_period;
        let Some(critical) = r.simulated else {
            continue;
        };
        let one_way = (critical / 4) as f64 * h;
        for (i, (name, jitter, order, loss)) in variations().into_iter().enumerate() {
            if quick && i > 2 {
                break;
            }
            let channel = |seed: u64| ChannelSpec {
                delay: one_way,
                jitter: if jitter > 0.0 {
                    Jitter::Uniform {
                        max: jitter * one_way,
                    }
                } else {
                    Jitter::None
                },
                order,
                loss,
                seed,
                ..ChannelSpec::default()
            };
            let spec = NetworkSpec {
                to_slave: channel(1),
                to_master: channel(2),
            };
            let mut p = plant(r.rapier, s, &s.plant)?;
            let run = run_scenario(s, &spec, p.as_mut(), &mut |_| {});
            let row = match run {
                Ok(t) => {
                    let m = metrics(&t, s.file.summary.settle_time);
                    format!(
                        "stable | {:.2} | {:.2} | {:.3}",
                        m.max_dx_after * 1e3,
                        m.rms_dx * 1e3,
                        m.max_df_after
                    )
                }
                Err(SimError::Diverged { time, .. }) => {
                    format!("diverged at {time:.2} s | - | - | -")
                }
                Err(e) => format!("failed: {e} | - | - | -"),
            };
            writeln!(
                md,
                "| {} | {name}, one-way {:.0} ms | {row} |",
                r.name,
                one_way * 1e3
            )?;
        }
    }
    Ok(())
}
