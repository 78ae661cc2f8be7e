//! The critical delay of the sampled paper scenario against the environment stiffness, the
//! local PD gains and the filter cutoff, predicted (sampled and continuous), with simulated
//! points; drawn to `critical_delay_map.png`.

use crate::cases::cases;
use plotters::prelude::*;
use std::fmt::Write;
use std::path::Path;
use teleop_core::split::split;
use teleop_sim::delay_stability::{DelayLoop, OperatingPoint};
use teleop_sim::family::TwoLink;
use teleop_sim::interaction::Environment;
use teleop_sim::scenario::Scenario;
use teleop_sweep::figures::{FONT, ensure_font};

/// One point of the map.
struct Point {
    x: f64,
    sampled_ms: Option<f64>,
    continuous_ms: Option<f64>,
    simulated_ms: Option<f64>,
}

/// A family of variations of the base scenario.
struct Panel {
    title: &'static str,
    x_label: &'static str,
    values: Vec<f64>,
    apply: fn(&mut Scenario<2, TwoLink>, f64),
}

fn panels() -> Vec<Panel> {
    vec![
        Panel {
            title: "environment stiffness",
            x_label: "ke (N/m)",
            values: vec![100.0, 300.0, 1000.0, 3000.0, 1e4, 3e4, 1e5],
            apply: |s, v| {
                if let Environment::SpringDamper { impedance, .. } = &mut s.plant.environment {
                    impedance.stiffness = v;
                }
            },
        },
        Panel {
            title: "local PD gains (Kmp, Ksp, Kmv, Ksv scaled)",
            x_label: "gain scale",
            values: vec![0.25, 0.5, 1.0, 2.0, 4.0],
            apply: |s, v| {
                let g = &mut s.controller.gains;
                g.kmp *= v;
                g.ksp *= v;
                g.kmv *= v;
                g.ksv *= v;
            },
        },
        Panel {
            title: "filter cutoff (accelerations and forces)",
            x_label: "fc (Hz)",
            values: vec![5.0, 10.0, 20.0, 30.0, 50.0],
            apply: |s, v| {
                s.controller.filters.acceleration_hz = Some(v);
                s.controller.filters.force_hz = Some(v);
            },
        },
    ]
}

/// The map's points for one panel: predictions at every value, simulations (runs of
/// `duration` seconds) at the first, middle and last.
fn points(panel: &Panel, duration: f64) -> Result<Vec<Point>, Box<dyn std::error::Error>> {
    let base = cases()?.into_iter().next().ok_or("no paper case")?;
    let h = base.scenario.settings.controller_period;
    // The base operating point from the base run's rest; each variation's from there.
    let reference = crate::cases::from_start(&base, 0, base.scenario.settings.duration)?;
    let base_guess = OperatingPoint::guess_from(reference.samples.last().ok_or("empty")?);
    // Continuation: each value's equilibrium from the previous one's (the rest moves with
    // the stiffness); a value whose equilibrium Newton's method does not find is left out.
    let mut guess = base_guess;
    let mut out = Vec::new();
    let n = panel.values.len();
    for (i, &v) in panel.values.iter().enumerate() {
        let mut s = base.scenario.clone();
        (panel.apply)(&mut s, v);
        let (master, slave) = split(s.controller)?;
        let l = DelayLoop::new(&s.plant, master.clone(), slave.clone(), base.op_time);
        let op = match l
            .equilibrium(&guess)
            .or_else(|_| l.equilibrium(&base_guess))
        {
            Ok(op) => op,
            Err(e) => {
                eprintln!("map {}: {v}: no operating point: {e}", panel.title);
                continue;
            }
        };
        guess = op;
        let samp = l.sampled(&op, h)?;
        let cont = l.continuous(&op)?;
        let sampled_ms = samp
            .crossing
            .filter(|_| samp.stable_at_zero(true))
            .map(|c| (c.delay.ceil() - 1.0) * h * 1e3);
        let continuous_ms = cont
            .crossing
            .filter(|_| cont.stable_at_zero(false))
            .map(|c| c.delay * 1e3);
        let simulate = i == 0 || i == n / 2 || i == n - 1;
        let simulated_ms = if simulate {
            let guess = samp.crossing.map_or(1000, |c| c.delay.ceil() as usize);
            let d = crate::cases::About::new(false, &s, &op, duration)
                .critical((&master, &slave), guess)?;
            d.map(|d| d as f64 * h * 1e3)
        } else {
            None
        };
        eprintln!(
            "map {}: {v}: sampled {sampled_ms:?} continuous {continuous_ms:?} simulated {simulated_ms:?}",
            panel.title
        );
        out.push(Point {
            x: v,
            sampled_ms,
            continuous_ms,
            simulated_ms,
        });
    }
    Ok(out)
}

fn draw(path: &Path, data: &[(Panel, Vec<Point>)]) -> Result<(), Box<dyn std::error::Error>> {
    ensure_font()?;
    let root = BitMapBackend::new(path, (1500, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, data.len()));
    for (area, (panel, pts)) in areas.iter().zip(data) {
        let ys = pts
            .iter()
            .flat_map(|p| [p.sampled_ms, p.continuous_ms, p.simulated_ms])
            .flatten();
        let y_max = ys.fold(1.0, f64::max) * 1.15;
        let (first, last) = (panel.values.first(), panel.values.last());
        let (x0, x1) = first.zip(last).ok_or("a panel without values")?;
        let (x0, x1) = (x0 * 0.8, x1 * 1.25);
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title, (FONT, 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d((x0..x1).log_scale(), 0.0..y_max)?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label)
            .y_desc("critical round-trip delay (ms)")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()?;
        let series = |f: fn(&Point) -> Option<f64>| -> Vec<(f64, f64)> {
            pts.iter().filter_map(|p| f(p).map(|y| (p.x, y))).collect()
        };
        chart
            .draw_series(LineSeries::new(
                series(|p| p.sampled_ms),
                BLUE.stroke_width(2),
            ))?
            .label("predicted, sampled (z^-d)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
        chart
            .draw_series(LineSeries::new(
                series(|p| p.continuous_ms),
                RED.stroke_width(2),
            ))?
            .label("predicted, continuous (e^-sT)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        chart
            .draw_series(
                series(|p| p.simulated_ms)
                    .into_iter()
                    .map(|(x, y)| Circle::new((x, y), 5, BLACK.filled())),
            )?
            .label("simulated")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.filled()));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// Computes the map, draws it into `out` and writes its table to `md`.
pub fn run(out: &Path, duration: f64, md: &mut String) -> Result<(), Box<dyn std::error::Error>> {
    let mut data = Vec::new();
    for panel in panels() {
        let pts = points(&panel, duration)?;
        data.push((panel, pts));
    }
    let path = out.join("critical_delay_map.png");
    draw(&path, &data)?;
    writeln!(md, "\n## Critical delay map (paper, sampled 1 kHz)\n")?;
    writeln!(
        md,
        "![critical delay map]({})\n",
        path.file_name().and_then(|f| f.to_str()).unwrap_or("")
    )?;
    let ms = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1}"));
    for (panel, pts) in &data {
        writeln!(
            md,
            "| {} | sampled (ms) | continuous (ms) | simulated (ms) |",
            panel.x_label
        )?;
        writeln!(md, "|---|---|---|---|")?;
        for p in pts {
            writeln!(
                md,
                "| {} | {} | {} | {} |",
                p.x,
                ms(p.sampled_ms),
                ms(p.continuous_ms),
                ms(p.simulated_ms)
            )?;
        }
        writeln!(md)?;
    }
    Ok(())
}
