//! PNG figures of a run, like the paper's Figures 3–8, drawn with `plotters`' bitmap backend.
//!
//! Text is drawn with a TTF embedded in the binary (Ubuntu Light from the
//! `epaint_default_fonts` crate, Ubuntu Font Licence 1.0) registered with plotters' `ab_glyph`
//! font table, so no system font is needed.

use crate::error::CliError;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::path::Path;
use std::sync::OnceLock;
use teleop_core::Vector;
use teleop_sim::closed_loop::{Sample, Trajectory};

/// The family every figure uses; registered by [`ensure_font`].
pub const FONT: &str = "sans-serif";

/// Registers the embedded font once per process.
pub fn ensure_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
                .map_err(|_| "the embedded Ubuntu Light font is not a valid TTF".to_string())
        })
        .clone()
}

/// One curve of a panel.
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// Line colour.
    pub color: RGBColor,
    /// Dashed (slave, estimates) or solid.
    pub dashed: bool,
    /// `(t, value)` points.
    pub points: Vec<(f64, f64)>,
}

/// One plot: a title, a y-axis description with units, curves against time.
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// y-axis description with units, e.g. `position (m)`.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
}

/// The colours of axis 1 / axis 2, master / slave (colour-blind friendly pairs).
const BLUE: RGBColor = RGBColor(0, 90, 181);
const ORANGE: RGBColor = RGBColor(220, 50, 32);
const GREEN: RGBColor = RGBColor(0, 140, 70);
const PURPLE: RGBColor = RGBColor(130, 60, 160);

fn series<const N: usize>(
    label: String,
    color: RGBColor,
    dashed: bool,
    s: &[Sample<N>],
    f: impl Fn(&Sample<N>) -> f64,
) -> Series {
    Series {
        label,
        color,
        dashed,
        points: s.iter().map(|x| (x.time, f(x))).collect(),
    }
}

/// Limits of the y axis: the data range padded by 5 %, widened when the data is flat.
fn y_range(panel: &Panel) -> (f64, f64) {
    let (lo, hi) = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        0.05 * span
    } else {
        // A flat signal: show it in the middle of a small band.
        0.5 * hi.abs().max(1e-6)
    };
    (lo - pad, hi + pad)
}

/// Draws `panels` stacked vertically under `title` into a PNG at `path`.
pub fn draw(path: &Path, title: &str, panels: &[Panel]) -> Result<(), CliError> {
    let fail = |message: String| CliError::Figure {
        path: path.to_path_buf(),
        message,
    };
    ensure_font().map_err(fail)?;
    let (t0, t1) = panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0)))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
            (a.min(t), b.max(t))
        });
    if !(t0.is_finite() && t1 > t0) {
        return Err(fail("need at least two samples to plot".into()));
    }
    let height = 80 + 340 * panels.len() as u32;
    let root = BitMapBackend::new(path, (1200, height)).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| fail(e.to_string());
    root.fill(&WHITE).map_err(e)?;
    let root = root
        .titled(title, (FONT, 30).into_font().color(&BLACK))
        .map_err(e)?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let (lo, hi) = y_range(panel);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, (FONT, 22))
            .margin(12)
            .margin_right(30)
            .x_label_area_size(48)
            .y_label_area_size(90)
            .build_cartesian_2d(t0..t1, lo..hi)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("time t (s)")
            .y_desc(panel.y_label.as_str())
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        for s in &panel.series {
            let style = ShapeStyle::from(&s.color).stroke_width(2);
            let legend_style = style;
            let anno = if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(
                        s.points.iter().copied(),
                        10,
                        6,
                        style,
                    ))
                    .map_err(e)?
            } else {
                chart
                    .draw_series(LineSeries::new(s.points.iter().copied(), style))
                    .map_err(e)?
            };
            let dashed = s.dashed;
            anno.label(s.label.as_str()).legend(move |(x, y)| {
                let pts = if dashed {
                    vec![(x, y), (x + 9, y), (x + 9, y), (x + 12, y), (x + 21, y)]
                } else {
                    vec![(x, y), (x + 21, y)]
                };
                PathElement::new(pts, legend_style)
            });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// `contact.png`: the force the wall exerts on the slave, the operator's force, penetration.
pub fn draw_contact<const N: usize>(
    dir: &Path,
    name: &str,
    traj: &Trajectory<N>,
) -> Result<(), CliError> {
    let s = &traj.samples;
    let axis = |i: usize| Panel {
        title: format!("contact force on the slave vs hand force, axis {}", i + 1),
        y_label: format!("force (axis {}) (N)", i + 1),
        series: vec![
            series(format!("hand f_h [{}]", i + 1), BLUE, false, s, move |x| {
                x.master.force[i]
            }),
            series(
                format!("contact −f_e [{}]", i + 1),
                ORANGE,
                true,
                s,
                move |x| -x.contact.force[i],
            ),
        ],
    };
    draw(
        &dir.join("contact.png"),
        &format!("{name}: contact force and penetration"),
        &[
            axis(0),
            axis(1),
            Panel {
                title: "penetration into the wall".into(),
                y_label: "penetration (mm)".into(),
                series: vec![series("penetration".into(), GREEN, false, s, |x| {
                    x.contact.penetration * 1e3
                })],
            },
        ],
    )
}

/// `position.png`, `force.png`, `disturbance_master.png`, `disturbance_slave.png` in `dir`:
/// one panel per task-space axis (for three links the third is `φ`, in rad, N·m).
pub fn draw_run<const N: usize>(
    dir: &Path,
    name: &str,
    traj: &Trajectory<N>,
) -> Result<(), CliError> {
    type Pick<const N: usize> = fn(&Sample<N>) -> Vector<N>;
    let s = &traj.samples;
    let per_axis = |i: usize, what: &str, unit: &str, m: (&str, Pick<N>), sl: (&str, Pick<N>)| {
        // The third axis of a three-link task space is the angle φ.
        let unit = if i >= 2 { rotational(unit) } else { unit };
        Panel {
            title: format!("{what}, axis {}", i + 1),
            y_label: format!("{what} (axis {}) ({unit})", i + 1),
            series: vec![
                series(format!("{} [{}]", m.0, i + 1), BLUE, false, s, move |x| {
                    m.1(x)[i]
                }),
                series(format!("{} [{}]", sl.0, i + 1), ORANGE, true, s, move |x| {
                    sl.1(x)[i]
                }),
            ],
        }
    };
    let error = |what: &str, sym: &str, def: &str, unit: &str, f: Pick<N>| {
        let colours = [GREEN, PURPLE, BLACK];
        let unit = if N > 2 {
            format!("{unit}; axis 3: {}", rotational(unit))
        } else {
            unit.to_string()
        };
        Panel {
            title: format!("{what} {sym} = {def}"),
            y_label: format!("{sym} ({unit})"),
            series: (0..N)
                .map(|i| {
                    series(
                        format!("{sym}[{}]", i + 1),
                        colours[i.min(2)],
                        false,
                        s,
                        move |x| f(x)[i],
                    )
                })
                .collect(),
        }
    };
    let xm: (&str, Pick<N>) = ("master x_m", |x| x.master.x);
    let xs: (&str, Pick<N>) = ("slave x_s", |x| x.slave.x);
    let mut panels: Vec<Panel> = (0..N)
        .map(|i| per_axis(i, "position", "m", xm, xs))
        .collect();
    panels.push(error("position error", "Δx", "x_m − x_s", "m", |x| x.dx));
    draw(
        &dir.join("position.png"),
        &format!("{name}: end-effector positions and position error"),
        &panels,
    )?;
    let fh: (&str, Pick<N>) = ("hand f_h", |x| x.master.force);
    let fe: (&str, Pick<N>) = ("environment f_e", |x| x.slave.force);
    let mut panels: Vec<Panel> = (0..N).map(|i| per_axis(i, "force", "N", fh, fe)).collect();
    panels.push(error("force error", "Δf", "f_h − f_e", "N", |x| x.df));
    draw(
        &dir.join("force.png"),
        &format!("{name}: interaction forces and force error"),
        &panels,
    )?;
    for (file, side, d, dh) in [
        (
            "disturbance_master.png",
            "master",
            (|x: &Sample<N>| x.master.d) as Pick<N>,
            (|x: &Sample<N>| x.master.dhat) as Pick<N>,
        ),
        (
            "disturbance_slave.png",
            "slave",
            |x: &Sample<N>| x.slave.d,
            |x: &Sample<N>| x.slave.dhat,
        ),
    ] {
        let panels: Vec<Panel> = (0..N)
            .map(|i| per_axis(i, "disturbance", "N", ("d", d), ("estimate dHat", dh)))
            .collect();
        draw(
            &dir.join(file),
            &format!("{name}: {side} lumped disturbance d and its estimate dHat"),
            &panels,
        )?;
    }
    Ok(())
}

/// The unit of a translational quantity's rotational counterpart on `φ`.
fn rotational(unit: &str) -> &'static str {
    match unit {
        "m" => "rad",
        _ => "N·m",
    }
}
