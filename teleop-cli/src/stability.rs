//! `teleop stability-map`: where the sampled controller is stable, by controller period,
//! measurement filter cutoff and filter form.
//!
//! A sampled controller sees the accelerations and forces of the previous sample, which closes
//! the algebraic loop of notes §4 with a gain above one for the paper's parameters: unfiltered,
//! it diverges within milliseconds. First-order low-pass filters on the accelerations and forces
//! (the same cutoff on both) bring the loop gain down, in either form
//! ([`teleop_core::FilterForm`]): `zoh_state` (the continuous filter's state, read one period
//! late) or `digital` (includes the current sample). Each cell of the map is one run of the
//! paper scenario (with observers) in sampled mode with that period, cutoff and form (the
//! unfiltered column is the same for both forms and runs once), classified as
//!
//! - **stable**: no divergence and `max ‖Δx‖ < tolerance` (default 0.05 m) for `t ≥ after`
//!   (default 2 s);
//! - **unsettled**: no divergence, but the position error stays above the tolerance;
//! - **diverged**: the run stopped (a signal exceeded the divergence limit or became
//!   non-finite, or an arm reached a singular pose), at the reported time.
//!
//! Why the window starts at 2 s by default: the exact continuous-time run of the paper scenario
//! still has `max ‖Δx‖ = 0.055 m` over `t ≥ 1 s` (the transient is not over), so a 1 s window
//! with a 0.05 m tolerance would call even the ideal controller unsettled; over `t ≥ 2 s` the
//! continuous reference is at 5.3 mm, a tenfold margin. The map also reports that reference
//! (the base scenario as given, same duration) so each cell can be compared with it.

use crate::error::CliError;
use crate::figures::{FONT, ensure_font};
use crate::progress;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::fmt::Write;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use teleop_sim::closed_loop::{SimError, Trajectory};
use teleop_sim::plant::PlantError;
use teleop_sim::scenario::{FilterFormName, FiltersSection, ModeName, Scenario, ScenarioFile};

/// Largest plant substep of the sampled runs (s).
pub const MAX_PLANT_STEP: f64 = 1e-4;

/// What to sweep and how to judge.
#[derive(Debug, Clone, PartialEq)]
pub struct MapSettings {
    /// Controller periods (s).
    pub periods: Vec<f64>,
    /// Filter cutoffs (Hz), applied to accelerations and forces; "no filter" is always added.
    pub cutoffs: Vec<f64>,
    /// Filter forms, one table each.
    pub forms: Vec<FilterFormName>,
    /// Duration of each run (s).
    pub duration: f64,
    /// Start of the window where the error must be small (s).
    pub after: f64,
    /// Largest `‖Δx‖` (m) after `after` for a stable run.
    pub tolerance: f64,
}

impl MapSettings {
    /// Checks the values, naming the option.
    pub fn validate(&self) -> Result<(), CliError> {
        let bad = |option, message: String| Err(CliError::Option { option, message });
        if self.periods.is_empty() {
            return bad("periods", "give at least one period".into());
        }
        if let Some(p) = self.periods.iter().find(|p| !(p.is_finite() && **p > 0.0)) {
            return bad("periods", format!("{p} must be positive and finite"));
        }
        if let Some(c) = self.cutoffs.iter().find(|c| !(c.is_finite() && **c > 0.0)) {
            return bad("cutoffs", format!("{c} must be positive and finite"));
        }
        if self.forms.is_empty() && !self.cutoffs.is_empty() {
            return bad("forms", "give at least one filter form".into());
        }
        if !(self.after.is_finite() && self.after >= 0.0) {
            return bad("after", format!("{} must be finite and ≥ 0", self.after));
        }
        if !(self.duration.is_finite() && self.duration > self.after) {
            return bad(
                "duration",
                format!(
                    "{} s must be longer than --after {} s",
                    self.duration, self.after
                ),
            );
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return bad("tolerance", format!("{} must be positive", self.tolerance));
        }
        Ok(())
    }

    /// The cutoffs of the map's columns: `None` (no filter) then the given ones.
    pub fn columns(&self) -> Vec<Option<f64>> {
        std::iter::once(None)
            .chain(self.cutoffs.iter().copied().map(Some))
            .collect()
    }

    /// Every run of the map: per period the unfiltered run once, then each form × cutoff.
    pub fn jobs(&self) -> Vec<Job> {
        let mut jobs = Vec::new();
        for &period in &self.periods {
            jobs.push(Job {
                period,
                cutoff: None,
                form: None,
            });
            for &form in &self.forms {
                for &c in &self.cutoffs {
                    jobs.push(Job {
                        period,
                        cutoff: Some(c),
                        form: Some(form),
                    });
                }
            }
        }
        jobs
    }
}

/// One run of the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Job {
    /// Controller period (s).
    pub period: f64,
    /// Cutoff (Hz); `None` = no filter.
    pub cutoff: Option<f64>,
    /// Filter form; `None` without filters.
    pub form: Option<FilterFormName>,
}

/// The scenario-file name of a form.
pub fn form_name(form: FilterFormName) -> &'static str {
    match form {
        FilterFormName::ZohState => "zoh_state",
        FilterFormName::Digital => "digital",
    }
}

/// The plant substep for a controller period: the largest `period / n ≤ MAX_PLANT_STEP`, so
/// that it divides the period exactly.
pub fn plant_step(period: f64) -> f64 {
    // The slack keeps 1e-3 / 1e-4 = 10.000000000000002 at 10 substeps.
    let n = (period / MAX_PLANT_STEP - 1e-9).ceil().max(1.0);
    period / n
}

/// The output interval: the multiple of the period nearest 1 ms (at least one period).
pub fn output_interval(period: f64) -> f64 {
    period * (1e-3 / period).round().max(1.0)
}

/// The base scenario in sampled mode with this period, cutoff and filter form.
pub fn variant(
    base: &ScenarioFile,
    period: f64,
    cutoff: Option<f64>,
    form: Option<FilterFormName>,
    duration: f64,
) -> Result<Scenario, CliError> {
    let mut f = base.clone();
    f.simulation.mode = ModeName::Sampled;
    f.simulation.controller_period = period;
    f.simulation.step = plant_step(period);
    f.simulation.output_interval = output_interval(period);
    f.simulation.duration = duration;
    f.controller.filters = FiltersSection {
        acceleration_hz: cutoff,
        force_hz: cutoff,
        form,
    };
    f.build().map_err(|e| {
        CliError::Scenario(format!(
            "{} (period {period} s, cutoff {cutoff:?} Hz, form {}): {e}",
            base.name,
            form.map_or("default", form_name)
        ))
    })
}

/// How one run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Bounded and settled: `max ‖Δx‖` after the window start (m).
    Stable {
        /// `max ‖Δx‖` for `t ≥ after` (m).
        max_dx: f64,
    },
    /// Bounded but not settled.
    Unsettled {
        /// `max ‖Δx‖` for `t ≥ after` (m).
        max_dx: f64,
    },
    /// Stopped early.
    Diverged {
        /// When (s).
        time: f64,
        /// The offending signal or the error.
        cause: String,
    },
}

impl Outcome {
    /// `stable`, `unsettled` or `diverged`.
    pub fn label(&self) -> &'static str {
        match self {
            Self::Stable { .. } => "stable",
            Self::Unsettled { .. } => "unsettled",
            Self::Diverged { .. } => "diverged",
        }
    }

    /// The cell text: the maximum error or the divergence time.
    pub fn detail(&self) -> String {
        match self {
            Self::Stable { max_dx } | Self::Unsettled { max_dx } => format!("{max_dx:.1e} m"),
            Self::Diverged { time, .. } => format!("t = {time:.3} s"),
        }
    }
}

/// Classifies a finished or failed run. Settings errors are not outcomes: they are returned.
pub fn classify(
    result: Result<Trajectory, SimError>,
    after: f64,
    tolerance: f64,
) -> Result<Outcome, SimError> {
    match result {
        Ok(traj) => {
            let max_dx = traj
                .samples
                .iter()
                .filter(|s| s.time >= after - 1e-9)
                .map(|s| s.dx.norm())
                .fold(0.0, f64::max);
            Ok(if max_dx < tolerance {
                Outcome::Stable { max_dx }
            } else {
                Outcome::Unsettled { max_dx }
            })
        }
        Err(SimError::Diverged { time, signal, .. }) => Ok(Outcome::Diverged {
            time,
            cause: signal.to_string(),
        }),
        Err(e @ SimError::Controller { time, .. })
        | Err(e @ SimError::External { time, .. })
        | Err(e @ SimError::Plant(PlantError::Arm { time, .. })) => Ok(Outcome::Diverged {
            time,
            cause: e.to_string(),
        }),
        Err(e) => Err(e),
    }
}

/// One cell of the map.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Controller period (s).
    pub period: f64,
    /// Cutoff (Hz); `None` = no filter.
    pub cutoff: Option<f64>,
    /// Filter form; `None` without filters.
    pub form: Option<FilterFormName>,
    /// Plant substep (s).
    pub step: f64,
    /// Outcome.
    pub outcome: Outcome,
}

/// The cell of `period` and column `cutoff` in the table of `form`.
pub fn find(
    cells: &[Cell],
    period: f64,
    cutoff: Option<f64>,
    form: FilterFormName,
) -> Option<&Cell> {
    cells.iter().find(|x| {
        x.period == period && x.cutoff == cutoff && (cutoff.is_none() || x.form == Some(form))
    })
}

/// Runs every job of the map on two threads; the bar counts finished runs.
pub fn run_map(
    base: &ScenarioFile,
    settings: &MapSettings,
    bar: &indicatif::ProgressBar,
) -> Result<Vec<Cell>, CliError> {
    settings.validate()?;
    let jobs = settings.jobs();
    // Build every variant first so that a bad value fails before any run.
    let scenarios = jobs
        .iter()
        .map(|j| variant(base, j.period, j.cutoff, j.form, settings.duration))
        .collect::<Result<Vec<_>, _>>()?;
    let next = AtomicUsize::new(0);
    let cells: Mutex<Vec<Option<Result<Cell, CliError>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get().min(2));
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(s) = scenarios.get(i) else { break };
                    let Job {
                        period,
                        cutoff,
                        form,
                    } = jobs[i];
                    let result = crate::dispatch::simulate(s, &mut |_| {});
                    let cell = match result {
                        Ok(traj) => Ok(Ok(traj)),
                        Err(CliError::Simulation { source, .. }) => Ok(Err(source)),
                        Err(e) => Err(e),
                    }
                    .and_then(|r| {
                        classify(r, settings.after, settings.tolerance).map_err(|source| {
                            CliError::Simulation {
                                scenario: s.file.name.clone(),
                                source,
                            }
                        })
                    })
                    .map(|outcome| Cell {
                        period,
                        cutoff,
                        form,
                        step: s.settings.step,
                        outcome,
                    });
                    bar.set_message(format!(
                        "period {period} s, cutoff {}{}",
                        cutoff.map_or("none".into(), |c| format!("{c} Hz")),
                        form.map_or(String::new(), |f| format!(", {}", form_name(f)))
                    ));
                    bar.inc(1);
                    cells.lock().unwrap_or_else(|p| p.into_inner())[i] = Some(cell);
                }
            });
        }
    });
    bar.finish();
    cells
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .map(|c| c.expect("every job index below jobs.len() is taken by a worker"))
        .collect()
}

fn cutoff_name(c: Option<f64>) -> String {
    c.map_or("none".into(), |c| format!("{c} Hz"))
}

/// `stability.csv`: one row per run.
pub fn csv(cells: &[Cell]) -> String {
    let mut out = String::from(
        "period_s,cutoff_hz,form,plant_step_s,outcome,max_dx_after_m,diverged_at_s,cause\n",
    );
    for c in cells {
        let cutoff = c.cutoff.map_or(String::new(), |v| format!("{v:?}"));
        let form = c.form.map_or("", form_name);
        let (max_dx, at, cause) = match &c.outcome {
            Outcome::Stable { max_dx } | Outcome::Unsettled { max_dx } => {
                (format!("{max_dx:?}"), String::new(), String::new())
            }
            Outcome::Diverged { time, cause } => (
                String::new(),
                format!("{time:?}"),
                format!("\"{}\"", cause.replace('"', "'")),
            ),
        };
        let _ = writeln!(
            out,
            "{:?},{cutoff},{form},{:?},{},{max_dx},{at},{cause}",
            c.period,
            c.step,
            c.outcome.label()
        );
    }
    out
}

/// What a form does, for the tables' headings.
fn form_description(form: FilterFormName) -> &'static str {
    match form {
        FilterFormName::ZohState => {
            "the continuous filter's state, advanced exactly over each period; the law reads \
             the state, so a sample reaches it one period after it was taken"
        }
        FilterFormName::Digital => {
            "y_k = y_{k−1} + α (u_k − y_{k−1}), α = 1 − e^{−ωc h}; the law reads y_k, which \
             includes the current sample"
        }
    }
}

/// `stability.md`: a period × cutoff table per filter form.
pub fn markdown(cells: &[Cell], settings: &MapSettings, scenario: &str) -> String {
    let cols = settings.columns();
    let mut out = format!(
        "# Stability of the sampled controller ({scenario}, with observers)\n\n\
         Each cell: one {} s run in sampled mode, the same first-order low-pass cutoff on the \
         measured accelerations and forces. *stable*: no divergence and max ‖Δx‖ < {} m for \
         t ≥ {} s (value shown); *unsettled*: bounded but above that; *diverged*: the run \
         stopped at the time shown. The unfiltered column is one run, shown in every table.\n",
        settings.duration, settings.tolerance, settings.after
    );
    for &form in &settings.forms {
        let _ = write!(
            out,
            "\n## form = \"{}\"\n\n{}.\n\n| period \\ cutoff |",
            form_name(form),
            form_description(form)
        );
        for c in &cols {
            let _ = write!(out, " {} |", cutoff_name(*c));
        }
        out.push_str("\n|---|");
        out.push_str(&"---|".repeat(cols.len()));
        out.push('\n');
        for &p in &settings.periods {
            let _ = write!(out, "| {} ms |", p * 1e3);
            for &c in &cols {
                match find(cells, p, c, form) {
                    Some(x) => {
                        let _ = write!(out, " {} ({}) |", x.outcome.label(), x.outcome.detail());
                    }
                    None => out.push_str(" – |"),
                }
            }
            out.push('\n');
        }
    }
    out
}

/// Fill colour of an outcome.
fn colour(o: &Outcome) -> RGBColor {
    match o {
        Outcome::Stable { .. } => RGBColor(120, 200, 120),
        Outcome::Unsettled { .. } => RGBColor(245, 200, 90),
        Outcome::Diverged { .. } => RGBColor(225, 95, 85),
    }
}

/// `stability.png`: one grid per filter form, period (rows) vs cutoff (columns), coloured by
/// outcome.
pub fn draw(path: &Path, cells: &[Cell], settings: &MapSettings) -> Result<(), CliError> {
    let fail = |message: String| CliError::Figure {
        path: path.to_path_buf(),
        message,
    };
    ensure_font().map_err(fail)?;
    let cols = settings.columns();
    let rows = &settings.periods;
    let (cw, ch) = (150i32, 70i32);
    let (left, title) = (170i32, 60i32);
    // Each form's block: its heading and axis labels (110 px), then the grid.
    let block = 110 + ch * rows.len() as i32 + 20;
    let forms = settings.forms.len().max(1) as i32;
    let width = (left + cw * cols.len() as i32 + 30).max(700);
    let height = (title + block * forms + 110) as u32;
    let root = BitMapBackend::new(path, (width as u32, height)).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| fail(e.to_string());
    root.fill(&WHITE).map_err(e)?;
    let centred = |size: u32| {
        (FONT, size)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center))
    };
    root.draw(&Text::new(
        "Sampled controller stability: period vs filter cutoff",
        (width / 2, 28),
        centred(24),
    ))
    .map_err(e)?;
    for (b, form) in settings.forms.iter().enumerate() {
        let top = title + block * b as i32 + 110;
        root.draw(&Text::new(
            format!("filter form \"{}\"", form_name(*form)),
            (width / 2, top - 85),
            centred(20),
        ))
        .map_err(e)?;
        root.draw(&Text::new(
            "filter cutoff on accelerations and forces",
            (left + cw * cols.len() as i32 / 2, top - 52),
            centred(17),
        ))
        .map_err(e)?;
        root.draw(&Text::new(
            "controller period",
            (left / 2, top - 22),
            centred(17),
        ))
        .map_err(e)?;
        for (j, c) in cols.iter().enumerate() {
            root.draw(&Text::new(
                cutoff_name(*c),
                (left + cw * j as i32 + cw / 2, top - 22),
                centred(17),
            ))
            .map_err(e)?;
        }
        for (i, &p) in rows.iter().enumerate() {
            let y0 = top + ch * i as i32;
            root.draw(&Text::new(
                format!("{} ms", p * 1e3),
                (left / 2, y0 + ch / 2),
                centred(17),
            ))
            .map_err(e)?;
            for (j, &c) in cols.iter().enumerate() {
                let x0 = left + cw * j as i32;
                let rect = [(x0, y0), (x0 + cw, y0 + ch)];
                match find(cells, p, c, *form) {
                    Some(cell) => {
                        root.draw(&Rectangle::new(rect, colour(&cell.outcome).filled()))
                            .map_err(e)?;
                        root.draw(&Text::new(
                            cell.outcome.label(),
                            (x0 + cw / 2, y0 + ch / 2 - 11),
                            centred(16),
                        ))
                        .map_err(e)?;
                        root.draw(&Text::new(
                            cell.outcome.detail(),
                            (x0 + cw / 2, y0 + ch / 2 + 11),
                            centred(14),
                        ))
                        .map_err(e)?;
                    }
                    None => root
                        .draw(&Rectangle::new(rect, RGBColor(230, 230, 230).filled()))
                        .map_err(e)?,
                }
                root.draw(&Rectangle::new(rect, BLACK.stroke_width(1)))
                    .map_err(e)?;
            }
        }
    }
    let legend_y = title + block * forms + 15;
    let legend = [
        (
            Outcome::Stable { max_dx: 0.0 },
            format!(
                "stable: max |Δx| < {} m for t ≥ {} s",
                settings.tolerance, settings.after
            ),
        ),
        (
            Outcome::Unsettled { max_dx: 0.0 },
            "unsettled: bounded, error above that".to_string(),
        ),
        (
            Outcome::Diverged {
                time: 0.0,
                cause: String::new(),
            },
            "diverged: stopped at the time shown".to_string(),
        ),
    ];
    for (k, (o, text)) in legend.iter().enumerate() {
        let y = legend_y + 30 * k as i32;
        root.draw(&Rectangle::new(
            [(left, y - 9), (left + 18, y + 9)],
            colour(o).filled(),
        ))
        .map_err(e)?;
        root.draw(&Text::new(
            text.clone(),
            (left + 28, y),
            (FONT, 16)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// `max ‖Δx‖` for `t ≥ after` of the base scenario run as given (its own mode) for `duration`,
/// or the reason it failed: the reference each cell is compared with.
pub fn reference(base: &ScenarioFile, settings: &MapSettings) -> Result<f64, String> {
    let mut f = base.clone();
    f.simulation.duration = settings.duration;
    let s = f.build().map_err(|e| e.to_string())?;
    let traj = crate::dispatch::simulate(&s, &mut |_| {}).map_err(|e| e.to_string())?;
    Ok(traj
        .samples
        .iter()
        .filter(|x| x.time >= settings.after - 1e-9)
        .map(|x| x.dx.norm())
        .fold(0.0, f64::max))
}

/// Runs the map and writes `stability.csv`, `stability.md` and `stability.png` into `out`.
pub fn run(
    base: &Scenario,
    settings: &MapSettings,
    out: &Path,
) -> Result<(Vec<Cell>, String), CliError> {
    settings.validate()?;
    let n = settings.jobs().len() as u64;
    let bar = progress::runs(n, "stability map");
    let cells = run_map(&base.file, settings, &bar)?;
    std::fs::create_dir_all(out).map_err(CliError::io(out))?;
    crate::outputs::write_text(out.join("stability.csv"), &csv(&cells))?;
    let mut md = markdown(&cells, settings, &base.file.name);
    let mode = crate::report::serde_name(&base.file.simulation.mode);
    let _ = writeln!(
        md,
        "\nReference: the base scenario as given ({mode} mode, {} s): {}.",
        settings.duration,
        match reference(&base.file, settings) {
            Ok(m) => format!("max ‖Δx‖ = {m:.2e} m for t ≥ {} s", settings.after),
            Err(e) => format!("failed: {e}"),
        }
    );
    crate::outputs::write_text(out.join("stability.md"), &md)?;
    draw(&out.join("stability.png"), &cells, settings)?;
    Ok((cells, md))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plant_step_divides_the_period_and_respects_the_maximum() {
        // 0.25 ms / 1e-4 = 2.5 → 3 substeps of 83.3 µs; the others are whole multiples.
        for (period, substeps) in [
            (0.25e-3, 3.0),
            (0.5e-3, 5.0),
            (1e-3, 10.0),
            (2e-3, 20.0),
            (5e-5, 1.0),
        ] {
            let h = plant_step(period);
            assert!(h <= MAX_PLANT_STEP * (1.0 + 1e-12), "{period}: {h}");
            assert!(
                (period / h - substeps).abs() < 1e-9,
                "{period}: {}",
                period / h
            );
        }
        assert_eq!(output_interval(0.25e-3), 1e-3);
        assert_eq!(output_interval(2e-3), 2e-3);
    }

    fn paper() -> Scenario {
        Scenario::load(&crate::paper::default_scenarios_dir().join("paper.toml")).unwrap()
    }

    #[test]
    fn variants_are_sampled_with_the_requested_filters() {
        let s = variant(
            &paper().file,
            0.25e-3,
            Some(20.0),
            Some(FilterFormName::Digital),
            3.0,
        )
        .unwrap();
        assert_eq!(s.settings.mode, teleop_sim::closed_loop::Mode::Sampled);
        assert_eq!(s.controller.filters.acceleration_hz, Some(20.0));
        assert_eq!(s.controller.filters.force_hz, Some(20.0));
        assert_eq!(
            s.controller.filters.form,
            teleop_core::FilterForm::Digital { period: 0.25e-3 }
        );
        assert_eq!(s.settings.controller_period, 0.25e-3);
        assert!(s.controller.switches.observer);
        let z = variant(
            &paper().file,
            1e-3,
            Some(5.0),
            Some(FilterFormName::ZohState),
            3.0,
        );
        assert_eq!(
            z.unwrap().controller.filters.form,
            teleop_core::FilterForm::ZohState
        );
        let none = variant(&paper().file, 1e-3, None, None, 3.0).unwrap();
        assert_eq!(none.controller.filters.acceleration_hz, None);
    }

    #[test]
    fn classification_follows_the_definitions() {
        let e = SimError::Diverged {
            time: 0.012,
            signal: "master.f[1]",
            value: 2e6,
            limit: 1e6,
        };
        assert_eq!(
            classify(Err(e), 1.0, 0.05).unwrap(),
            Outcome::Diverged {
                time: 0.012,
                cause: "master.f[1]".into()
            }
        );
        assert!(classify(Err(SimError::Settings("x".into())), 1.0, 0.05).is_err());
        // ‖Δx‖ = 5 e^{−t} (a 3-4-5 vector): its maximum for t ≥ 1 s is 5/e = 1.839 m at t = 1 s.
        let side = teleop_sim::closed_loop::SideSample {
            q: Default::default(),
            x: Default::default(),
            force: Default::default(),
            f: Default::default(),
            d: Default::default(),
            dhat: Default::default(),
        };
        let traj = Trajectory {
            samples: (0..=300)
                .map(|k| {
                    let t = k as f64 * 0.01;
                    teleop_sim::closed_loop::Sample {
                        time: t,
                        master: side,
                        slave: side,
                        dx: nalgebra::Vector2::new(3.0, 4.0) * (-t).exp(),
                        dxd: Default::default(),
                        df: Default::default(),
                        contact: Default::default(),
                    }
                })
                .collect(),
        };
        let max = 5.0 * (-1.0f64).exp();
        match classify(Ok(traj.clone()), 1.0, 0.05).unwrap() {
            Outcome::Unsettled { max_dx } => assert!((max_dx - max).abs() < 1e-12),
            o => panic!("{o:?}"),
        }
        match classify(Ok(traj), 1.0, 2.0).unwrap() {
            Outcome::Stable { max_dx } => assert!((max_dx - max).abs() < 1e-12),
            o => panic!("{o:?}"),
        }
    }

    #[test]
    fn each_form_has_a_table_sharing_the_unfiltered_run() {
        let settings = MapSettings {
            periods: vec![1e-3],
            cutoffs: vec![50.0],
            forms: vec![FilterFormName::ZohState, FilterFormName::Digital],
            duration: 3.0,
            after: 2.0,
            tolerance: 0.05,
        };
        let cell = |cutoff, form, outcome| Cell {
            period: 1e-3,
            cutoff,
            form,
            step: 1e-4,
            outcome,
        };
        let cells = [
            cell(
                None,
                None,
                Outcome::Diverged {
                    time: 0.007,
                    cause: "x".into(),
                },
            ),
            cell(
                Some(50.0),
                Some(FilterFormName::ZohState),
                Outcome::Diverged {
                    time: 0.096,
                    cause: "x".into(),
                },
            ),
            cell(
                Some(50.0),
                Some(FilterFormName::Digital),
                Outcome::Stable { max_dx: 5.4e-3 },
            ),
        ];
        let md = markdown(&cells, &settings, "paper");
        let zoh = md.find("## form = \"zoh_state\"").unwrap();
        let digital = md.find("## form = \"digital\"").unwrap();
        let (zoh_table, digital_table) = (&md[zoh..digital], &md[digital..]);
        assert!(zoh_table.contains("| 1 ms | diverged (t = 0.007 s) | diverged (t = 0.096 s) |"));
        assert!(digital_table.contains("| 1 ms | diverged (t = 0.007 s) | stable (5.4e-3 m) |"));
        let csv = csv(&cells);
        assert!(csv.starts_with("period_s,cutoff_hz,form,"));
        assert!(csv.contains("\n0.001,50.0,digital,0.0001,stable,"), "{csv}");
    }

    #[test]
    fn settings_are_validated_naming_the_option() {
        let mut m = MapSettings {
            periods: vec![1e-3],
            cutoffs: vec![20.0],
            forms: vec![FilterFormName::ZohState, FilterFormName::Digital],
            duration: 3.0,
            after: 1.0,
            tolerance: 0.05,
        };
        assert!(m.validate().is_ok());
        assert_eq!(m.columns(), vec![None, Some(20.0)]);
        // The unfiltered run once, then each form's filtered runs.
        let jobs = m.jobs();
        assert_eq!(jobs.len(), 3);
        assert_eq!((jobs[0].cutoff, jobs[0].form), (None, None));
        assert_eq!(jobs[2].form, Some(FilterFormName::Digital));
        m.forms.clear();
        assert!(m.validate().unwrap_err().to_string().starts_with("--forms"));
        m.forms = vec![FilterFormName::Digital];
        m.duration = 0.5;
        let e = m.validate().unwrap_err().to_string();
        assert!(e.starts_with("--duration"), "{e}");
        m.duration = 3.0;
        m.periods = vec![-1e-3];
        assert!(
            m.validate()
                .unwrap_err()
                .to_string()
                .starts_with("--periods")
        );
    }
}
