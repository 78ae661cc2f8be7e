//! Figures of a sweep (PNG, `plotters` bitmap backend, an embedded font; norms are written
//! `|Δx|` because the font has no `‖`):
//!
//! - `hist_<metric>.png`: histograms of the stable runs' metrics (`log10` for errors);
//! - `scatter_<parameter>.png`: post-settling `max |Δx|` against each numeric parameter,
//!   coloured by outcome (failed runs drawn in the top band);
//! - `stability_map.png`: with exactly two grid parameters, the converged share of each grid
//!   cell.

use crate::report::Table;
use crate::spec::{Distribution, Sweep};
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The family every figure uses.
pub const FONT: &str = "sans-serif";

/// Registers the embedded font (Ubuntu Light, from `epaint_default_fonts`) once per process.
pub fn ensure_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
                .map_err(|_| "the embedded Ubuntu Light font is not a valid TTF".to_string())
        })
        .clone()
}

const GREEN: RGBColor = RGBColor(40, 160, 80);
const ORANGE: RGBColor = RGBColor(230, 150, 30);
const RED: RGBColor = RGBColor(210, 50, 40);
const BLUE: RGBColor = RGBColor(0, 90, 181);

/// A file-name-safe version of a column name.
pub fn slug(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> String + '_ {
    move |e| format!("figure {}: {e}", path.display())
}

/// `(min, max)` padded by 5 % (a flat range widened).
fn range(v: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * hi.abs().max(1e-9)
    };
    Some((lo - pad, hi + pad))
}

/// A histogram of `values` with 30 bins.
pub fn histogram(path: &Path, title: &str, x_label: &str, values: &[f64]) -> Result<(), String> {
    ensure_font()?;
    let e = err(path);
    let (lo, hi) = range(values.iter().copied()).ok_or("no finite values to plot")?;
    let bins = 30usize;
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for v in values {
        counts[(((v - lo) / w) as usize).min(bins - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1);
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 26))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(lo..hi, 0.0..(top as f64 * 1.1))
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("runs")
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(&e)?;
    chart
        .draw_series(counts.iter().enumerate().map(|(i, &c)| {
            let x0 = lo + i as f64 * w;
            Rectangle::new([(x0, 0.0), (x0 + w, c as f64)], BLUE.mix(0.7).filled())
        }))
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

/// Runs' `(x, y, outcome)`: `y` is `log10 max |Δx|` (or `None` for a failed run).
pub type Point = (f64, Option<f64>, &'static str);

/// A scatter of the post-settling error against a parameter.
pub fn scatter(path: &Path, title: &str, x_label: &str, points: &[Point]) -> Result<(), String> {
    ensure_font()?;
    let e = err(path);
    let (x0, x1) = range(points.iter().map(|p| p.0)).ok_or("no points")?;
    let (y0, y1) = range(points.iter().filter_map(|p| p.1)).unwrap_or((-4.0, 0.0));
    let band = y1 + 0.1 * (y1 - y0);
    let root = BitMapBackend::new(path, (1000, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 24))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..(band + 0.1 * (y1 - y0)))
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("log10 max |Δx| after settling (m)")
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(&e)?;
    for (label, colour) in [
        ("converged", GREEN),
        ("stable, not converged", ORANGE),
        ("failed (top band)", RED),
    ] {
        let pts: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.2 == label)
            .map(|p| (p.0, p.1.unwrap_or(band)))
            .collect();
        chart
            .draw_series(
                pts.iter()
                    .map(|&(x, y)| Circle::new((x, y), 3, colour.filled())),
            )
            .map_err(&e)?
            .label(format!("{label} ({})", pts.len()))
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, colour.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

/// A grid of cells `(row, column) → converged share`, labelled by the grid values.
pub fn map(
    path: &Path,
    title: &str,
    (row_name, rows): (&str, &[String]),
    (col_name, cols): (&str, &[String]),
    share: &[Vec<Option<f64>>],
) -> Result<(), String> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    ensure_font()?;
    let e = err(path);
    let (cw, ch, left, top) = (110i32, 50i32, 190i32, 120i32);
    let width = (left + cw * cols.len() as i32 + 30).max(700);
    let height = top + ch * rows.len() as i32 + 40;
    let root = BitMapBackend::new(path, (width as u32, height as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let centred = |size: u32| {
        (FONT, size)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center))
    };
    root.draw(&Text::new(title.to_string(), (width / 2, 25), centred(22)))
        .map_err(&e)?;
    root.draw(&Text::new(
        col_name.to_string(),
        (left + cw * cols.len() as i32 / 2, top - 60),
        centred(17),
    ))
    .map_err(&e)?;
    root.draw(&Text::new(
        row_name.to_string(),
        (left / 2, top - 30),
        centred(17),
    ))
    .map_err(&e)?;
    for (j, c) in cols.iter().enumerate() {
        root.draw(&Text::new(
            c.clone(),
            (left + cw * j as i32 + cw / 2, top - 20),
            centred(15),
        ))
        .map_err(&e)?;
    }
    for (i, r) in rows.iter().enumerate() {
        let y = top + ch * i as i32;
        root.draw(&Text::new(r.clone(), (left / 2, y + ch / 2), centred(15)))
            .map_err(&e)?;
        for (j, s) in share[i].iter().enumerate() {
            let x = left + cw * j as i32;
            let colour = match s {
                // Red (none converged) to green (all).
                Some(f) => RGBColor(
                    (210.0 - 170.0 * f) as u8,
                    (50.0 + 110.0 * f) as u8,
                    (40.0 + 40.0 * f) as u8,
                ),
                None => RGBColor(200, 200, 200),
            };
            root.draw(&Rectangle::new(
                [(x + 1, y + 1), (x + cw - 1, y + ch - 1)],
                colour.filled(),
            ))
            .map_err(&e)?;
            let label = s.map_or("–".to_string(), |f| format!("{:.0} %", 100.0 * f));
            root.draw(&Text::new(label, (x + cw / 2, y + ch / 2), centred(15)))
                .map_err(&e)?;
        }
    }
    root.present().map_err(&e)?;
    Ok(())
}

fn outcome_class(outcome: &str, converged: &str) -> &'static str {
    match (outcome, converged) {
        ("stable", "true") => "converged",
        ("stable", _) => "stable, not converged",
        _ => "failed (top band)",
    }
}

/// Draws every figure of the sweep into `dir`; returns their paths.
pub fn draw_all(dir: &Path, sweep: &Sweep, t: &Table) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    let name = &sweep.file.name;
    for (col, what, log) in [
        ("max_dx_after_m", "max |Δx| after settling (m)", true),
        ("max_df_after_n", "max |Δf| after settling (N)", true),
        ("decay_rate_per_s", "decay rate of |Δx| (1/s)", false),
    ] {
        let v: Vec<f64> = t
            .numbers(col)
            .into_iter()
            .flatten()
            .filter(|x| x.is_finite() && (!log || *x > 0.0))
            .map(|x| if log { x.log10() } else { x })
            .collect();
        if v.is_empty() {
            continue;
        }
        let p = dir.join(format!("hist_{}.png", slug(col)));
        let label = if log {
            format!("log10 {what}")
        } else {
            what.to_string()
        };
        histogram(&p, &format!("{name}: {what}, stable runs"), &label, &v)?;
        out.push(p);
    }
    let outcome = t.text("outcome");
    let converged = t.text("converged");
    let dx = t.numbers("max_dx_after_m");
    for p in &sweep.parameters {
        let xs = t.numbers(&p.name);
        if xs.iter().any(Option::is_none) {
            continue;
        }
        let pts: Vec<Point> = xs
            .iter()
            .zip(&dx)
            .enumerate()
            .map(|(i, (x, y))| {
                (
                    x.expect("checked"),
                    y.filter(|v| *v > 0.0).map(f64::log10),
                    outcome_class(outcome[i], converged[i]),
                )
            })
            .collect();
        let path = dir.join(format!("scatter_{}.png", slug(&p.name)));
        let x_label = if p.relative {
            format!("{} (factor on the base value)", p.name)
        } else {
            p.name.clone()
        };
        scatter(
            &path,
            &format!("{name}: post-settling error vs {}", p.name),
            &x_label,
            &pts,
        )?;
        out.push(path);
    }
    let grid = sweep.grid();
    if grid.len() == 2 {
        let (ri, ci) = (grid[0].0, grid[1].0);
        let labels = |i: usize| match &sweep.parameters[i].distribution {
            Distribution::Grid(v) => v.iter().map(|x| x.to_string()).collect::<Vec<_>>(),
            _ => unreachable!("grid parameters"),
        };
        let (rows, cols) = (labels(ri), labels(ci));
        let mut counts = vec![vec![(0usize, 0usize); cols.len()]; rows.len()];
        let samples = sweep.file.samples;
        for (k, c) in converged.iter().enumerate() {
            let run: usize = t.rows[k][0]
                .parse()
                .map_err(|_| "bad run index".to_string())?;
            let point = run / samples;
            let (r, col) = (point / cols.len(), point % cols.len());
            counts[r][col].1 += 1;
            if *c == "true" {
                counts[r][col].0 += 1;
            }
        }
        let share: Vec<Vec<Option<f64>>> = counts
            .iter()
            .map(|row| {
                row.iter()
                    .map(|&(c, n)| (n > 0).then(|| c as f64 / n as f64))
                    .collect()
            })
            .collect();
        let path = dir.join("stability_map.png");
        map(
            &path,
            &format!("{name}: converged share per grid cell"),
            (&sweep.parameters[ri].name, &rows),
            (&sweep.parameters[ci].name, &cols),
            &share,
        )?;
        out.push(path);
    }
    Ok(out)
}
