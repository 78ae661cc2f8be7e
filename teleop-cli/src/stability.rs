//! `teleop stability-map`: where the sampled controller is stable, by controller period,
//! measurement filter cutoff and filter form.
//!
//! A sampled controller sees the accelerations and forces of the previous sample, which closes
//! the algebraic loop of docs/src/theory/sampled-stability.md with a gain above one for the paper's
//! parameters: unfiltered, it diverges within milliseconds. First-order low-pass filters on the
//! accelerations and forces (the same cutoff on both) bring the loop gain down, in either form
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
//! **Per coupling** (`--coupling`, issue 8 item 5). Without it each run is the scenario's own
//! sampled loop (`teleop run`). With it, each run is the co-simulation master
//! ([`teleop_sim::cosim::run`], through [`teleop_system::system::run_system`], the one builder of
//! every co-simulation run) with that coupling over the native components: the native
//! controller ([`teleop_sim::closed_loop::NativeSampled`]) and the two analytic sites
//! ([`teleop_sim::cosim::NativeSite`]). These are the
//! dynamics FMI hosts run: the controller FMU and the site FMUs equal these components in the
//! same master to round-off, in every coupling (`tests/fmu_cosim.rs`: max relative
//! difference < 1e-9 over 1 s), and each host equals the master in its coupling
//! (docs/src/fmi/hosts.md); running the components natively spares loading three FMUs per cell. The
//! controller's inputs start at the controller FMU's input start values (the initial pose at
//! rest, no acceleration or force: [`teleop_sim::cosim::ControllerInputs::at_rest`]), so that
//! the Jacobi couplings' first
//! sweep reads the commands the FMU would give instead of those of a zero pose (singular).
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
use teleop_sim::cosim::Coupling;
use teleop_sim::family::TwoLink;
use teleop_sim::plant::PlantError;
use teleop_sim::scenario::{
    ControllerKind, FilterFormName, FiltersSection, ModeName, PlantKind, Scenario, ScenarioFile,
};

/// Largest plant substep of the sampled runs (s).
pub const MAX_PLANT_STEP: f64 = 1e-4;

/// The map's default controller periods (s), as the command takes them.
pub const DEFAULT_PERIODS: &str = "0.25e-3,0.5e-3,1e-3,2e-3";
/// The map's default filter cutoffs (Hz).
pub const DEFAULT_CUTOFFS: &str = "5,10,20,30,50,100";
/// The map's default filter forms.
pub const DEFAULT_FORMS: &str = "zoh_state,digital";
/// The map's default duration of each run (s).
pub const DEFAULT_DURATION: f64 = 3.0;
/// The map's default start of the window where the error must be small (s; module docs).
pub const DEFAULT_AFTER: f64 = 2.0;
/// The map's default largest `‖Δx‖` after the window start for a stable run (m).
pub const DEFAULT_TOLERANCE: f64 = 0.05;

/// A filter form by its scenario-file name.
pub fn parse_form(text: &str) -> Result<FilterFormName, String> {
    match text {
        "zoh_state" => Ok(FilterFormName::ZohState),
        "digital" => Ok(FilterFormName::Digital),
        other => Err(format!(
            "unknown filter form {other:?} (zoh_state or digital)"
        )),
    }
}

/// What to sweep and how to judge.
#[derive(Debug, Clone, PartialEq)]
pub struct MapSettings {
    /// Controller periods (s).
    pub periods: Vec<f64>,
    /// Filter cutoffs (Hz), applied to accelerations and forces; "no filter" is always added.
    pub cutoffs: Vec<f64>,
    /// Filter forms, one table each (per coupling).
    pub forms: Vec<FilterFormName>,
    /// Couplings of the co-simulation master, one set of tables each; empty: the scenario's
    /// own sampled loop (`teleop run`), one table per form.
    pub couplings: Vec<Coupling>,
    /// Duration of each run (s).
    pub duration: f64,
    /// Start of the window where the error must be small (s).
    pub after: f64,
    /// Largest `‖Δx‖` (m) after `after` for a stable run.
    pub tolerance: f64,
}

impl MapSettings {
    /// The command's defaults: every default period, cutoff and form, no coupling.
    pub fn defaults() -> Self {
        let numbers = |list: &str| -> Vec<f64> {
            list.split(',')
                .map(|v| v.parse().expect("the default lists are numbers"))
                .collect()
        };
        Self {
            periods: numbers(DEFAULT_PERIODS),
            cutoffs: numbers(DEFAULT_CUTOFFS),
            forms: DEFAULT_FORMS
                .split(',')
                .map(|f| parse_form(f).expect("the default forms are forms"))
                .collect(),
            couplings: Vec::new(),
            duration: DEFAULT_DURATION,
            after: DEFAULT_AFTER,
            tolerance: DEFAULT_TOLERANCE,
        }
    }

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

    /// The couplings of the map's tables: `None` (the scenario's own loop) without
    /// `couplings`.
    pub fn coupling_rows(&self) -> Vec<Option<Coupling>> {
        if self.couplings.is_empty() {
            vec![None]
        } else {
            self.couplings.iter().copied().map(Some).collect()
        }
    }

    /// Every run of the map: per coupling and period the unfiltered run once, then each
    /// form × cutoff.
    pub fn jobs(&self) -> Vec<Job> {
        let mut jobs = Vec::new();
        for coupling in self.coupling_rows() {
            for &period in &self.periods {
                jobs.push(Job {
                    coupling,
                    period,
                    cutoff: None,
                    form: None,
                });
                for &form in &self.forms {
                    for &c in &self.cutoffs {
                        jobs.push(Job {
                            coupling,
                            period,
                            cutoff: Some(c),
                            form: Some(form),
                        });
                    }
                }
            }
        }
        jobs
    }
}

/// One run of the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Job {
    /// Coupling of the co-simulation master; `None`: the scenario's own loop.
    pub coupling: Option<Coupling>,
    /// Controller period (s).
    pub period: f64,
    /// Cutoff (Hz); `None` = no filter.
    pub cutoff: Option<f64>,
    /// Filter form; `None` without filters.
    pub form: Option<FilterFormName>,
}

/// The `--coupling` name of a coupling: `sampled`, `ecos` (Jacobi, 2 initialization
/// updates), `libcosim` (Jacobi, 3), `jacobi-N` (another N), `exact`.
pub fn coupling_name(coupling: Coupling) -> String {
    match coupling {
        Coupling::Sampled => "sampled".into(),
        c if c == Coupling::ECOS => "ecos".into(),
        c if c == Coupling::LIBCOSIM => "libcosim".into(),
        Coupling::Jacobi { init_updates } => format!("jacobi-{init_updates}"),
        Coupling::Exact => "exact".into(),
    }
}

/// What a coupling does, for the tables' headings.
fn coupling_description(coupling: Coupling) -> String {
    match coupling {
        Coupling::Sampled => "the controller reads the sites' outputs at t_k and its command is \
                              applied over [t_k, t_k+1): the native sampled loop and fmpy's \
                              container FMU"
            .into(),
        Coupling::Jacobi { init_updates } => format!(
            "Jacobi: the sites apply the command read at t_k before the new inputs were set, \
             one more period of delay on x'', fh, fe ({init_updates} input updates in \
             initialization mode{})",
            match init_updates {
                2 => ": Ecos",
                3 => ": libcosim",
                _ => "",
            }
        ),
        Coupling::Exact => "the acceleration/force loop solved at every communication point \
                            from the components' directional derivatives (this project's \
                            master only)"
            .into(),
    }
}

/// One run of `s` in the co-simulation master with `coupling` over the native controller and
/// the analytic sites (module docs): [`teleop_system::system::run_system`] with every part native.
pub fn simulate_coupled(
    s: &Scenario<2, TwoLink>,
    coupling: Coupling,
) -> Result<Trajectory<2>, SimError> {
    use teleop_system::system::{SystemError, SystemParts, run_system};
    let native = SystemParts {
        controller: None,
        sites: None,
    };
    match run_system(s, &native, coupling, &mut |_| {}) {
        Ok(run) => Ok(run.trajectory),
        Err(SystemError::Simulation(e)) => Err(e),
        Err(SystemError::Host(e)) => Err(SimError::Settings(e.to_string())),
    }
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
) -> Result<Scenario<2, TwoLink>, CliError> {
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
    result: Result<Trajectory<2>, SimError>,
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
    /// Coupling; `None`: the scenario's own loop.
    pub coupling: Option<Coupling>,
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

/// The cell of `period` and column `cutoff` in the table of `coupling` and `form`.
pub fn find(
    cells: &[Cell],
    coupling: Option<Coupling>,
    period: f64,
    cutoff: Option<f64>,
    form: FilterFormName,
) -> Option<&Cell> {
    cells.iter().find(|x| {
        x.coupling == coupling
            && x.period == period
            && x.cutoff == cutoff
            && (cutoff.is_none() || x.form == Some(form))
    })
}

/// Refuses a base scenario the coupled runs cannot take: they run the native controller on
/// the analytic sites.
fn check_coupled_base(base: &ScenarioFile, settings: &MapSettings) -> Result<(), CliError> {
    if settings.couplings.is_empty() {
        return Ok(());
    }
    let what = if base.simulation.plant != PlantKind::Analytic {
        "simulation.plant is not \"analytic\""
    } else if base.simulation.controller != ControllerKind::Native {
        "simulation.controller is not \"native\""
    } else {
        return Ok(());
    };
    Err(CliError::Option {
        option: "coupling",
        message: format!(
            "the coupled runs use the native controller on the analytic sites (the FMUs equal \
             them), but in scenario {} {what}",
            base.name
        ),
    })
}

/// Runs every job of the map on two threads; the bar counts finished runs.
pub fn run_map(
    base: &ScenarioFile,
    settings: &MapSettings,
    bar: &indicatif::ProgressBar,
) -> Result<Vec<Cell>, CliError> {
    settings.validate()?;
    check_coupled_base(base, settings)?;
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
                        coupling,
                        period,
                        cutoff,
                        form,
                    } = jobs[i];
                    let result = match coupling {
                        None => crate::dispatch::simulate(s, &mut |_| {}),
                        Some(c) => simulate_coupled(s, c).map_err(|source| CliError::Simulation {
                            scenario: s.file.name.clone(),
                            source,
                        }),
                    };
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
                        coupling,
                        period,
                        cutoff,
                        form,
                        step: s.settings.step,
                        outcome,
                    });
                    bar.set_message(format!(
                        "{}period {period} s, cutoff {}{}",
                        coupling.map_or(String::new(), |c| format!("{}, ", coupling_name(c))),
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

/// `stability.csv`: one row per run; a first column `coupling` when the map has couplings.
pub fn csv(cells: &[Cell]) -> String {
    let coupled = cells.iter().any(|c| c.coupling.is_some());
    let mut out = String::from(if coupled { "coupling," } else { "" });
    out.push_str(
        "period_s,cutoff_hz,form,plant_step_s,outcome,max_dx_after_m,diverged_at_s,cause\n",
    );
    for c in cells {
        if coupled {
            let _ = write!(out, "{},", c.coupling.map_or(String::new(), coupling_name));
        }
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

/// The map's tables: (coupling, form) pairs, coupling-major.
fn tables(settings: &MapSettings) -> Vec<(Option<Coupling>, FilterFormName)> {
    settings
        .coupling_rows()
        .into_iter()
        .flat_map(|c| settings.forms.iter().map(move |&f| (c, f)))
        .collect()
}

/// `stability.md`: a period × cutoff table per filter form (per coupling, if any).
pub fn markdown(cells: &[Cell], settings: &MapSettings, scenario: &str) -> String {
    let cols = settings.columns();
    let mut out = format!(
        "# Stability of the sampled controller ({scenario}, with observers)\n\n\
         Each cell: one {} s run in sampled mode, the same first-order low-pass cutoff on the \
         measured accelerations and forces. *stable*: no divergence and max ‖Δx‖ < {} m for \
         t ≥ {} s (value shown); *unsettled*: bounded but above that; *diverged*: the run \
         stopped at the time shown. The unfiltered column is one run, shown in every table{}.\n",
        settings.duration,
        settings.tolerance,
        settings.after,
        if settings.couplings.is_empty() {
            ""
        } else {
            " of its coupling. Each run is the co-simulation master with the coupling named over \
             the native controller and the analytic sites (the FMUs equal them)"
        }
    );
    for (coupling, form) in tables(settings) {
        if let Some(c) = coupling {
            let _ = write!(
                out,
                "\n## coupling = \"{}\", form = \"{}\"\n\nCoupling: {}. Form: {}.\n\n\
                 | period \\ cutoff |",
                coupling_name(c),
                form_name(form),
                coupling_description(c),
                form_description(form)
            );
        } else {
            let _ = write!(
                out,
                "\n## form = \"{}\"\n\n{}.\n\n| period \\ cutoff |",
                form_name(form),
                form_description(form)
            );
        }
        for c in &cols {
            let _ = write!(out, " {} |", cutoff_name(*c));
        }
        out.push_str("\n|---|");
        out.push_str(&"---|".repeat(cols.len()));
        out.push('\n');
        for &p in &settings.periods {
            let _ = write!(out, "| {} ms |", p * 1e3);
            for &c in &cols {
                match find(cells, coupling, p, c, form) {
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
    let blocks = tables(settings);
    let forms = blocks.len().max(1) as i32;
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
    for (b, (coupling, form)) in blocks.iter().enumerate() {
        let top = title + block * b as i32 + 110;
        root.draw(&Text::new(
            match coupling {
                None => format!("filter form \"{}\"", form_name(*form)),
                Some(c) => format!(
                    "coupling \"{}\", filter form \"{}\"",
                    coupling_name(*c),
                    form_name(*form)
                ),
            },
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
                match find(cells, *coupling, p, c, *form) {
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

/// Why `teleop stability-map` refuses a three-link base scenario (the file at `path`): a
/// cell's outcome is `max ‖Δx‖` after the window against `--tolerance` in metres, and a
/// three-link `Δx = (Δx, Δy, Δφ)` mixes metres with the wrist's radians, so the map's one
/// quantity has no unit for `N = 3` (a translational-only norm would be a new definition,
/// not this map); and every sampled three-link run of today's scenario diverges after
/// about 0.8 s (docs/src/theory/three-links.md), so every cell would be "diverged".
pub fn three_link_refusal(scenario: &str) -> String {
    format!(
        "{scenario}: stability-map is two-link only: its outcome is max ‖Δx‖ against --tolerance in \
         metres, and a three-link Δx mixes metres (x, y) with radians (φ); also every sampled \
         three-link run diverges after about 0.8 s (docs/src/theory/three-links.md). \
         Run the three-link scenario with `teleop run`"
    )
}

/// Runs the map and writes `stability.csv`, `stability.md` and `stability.png` into `out`.
pub fn run(
    base: &Scenario<2, TwoLink>,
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

    fn paper() -> Scenario<2, TwoLink> {
        let paper = crate::shipped::by_name("paper").unwrap();
        crate::outputs::load(&crate::shipped::Source::Shipped(paper), &[]).unwrap()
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
            couplings: vec![],
            duration: 3.0,
            after: 2.0,
            tolerance: 0.05,
        };
        let cell = |cutoff, form, outcome| Cell {
            coupling: None,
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
            couplings: vec![],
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

    #[test]
    fn coupled_maps_have_a_table_per_coupling_and_form() {
        let settings = MapSettings {
            periods: vec![1e-3],
            cutoffs: vec![50.0],
            forms: vec![FilterFormName::Digital],
            couplings: vec![Coupling::Sampled, Coupling::ECOS],
            duration: 3.0,
            after: 2.0,
            tolerance: 0.05,
        };
        // Per coupling: the unfiltered run, then the one filtered run.
        let jobs = settings.jobs();
        assert_eq!(jobs.len(), 4);
        assert_eq!(jobs[2].coupling, Some(Coupling::ECOS));
        assert_eq!((jobs[2].cutoff, jobs[3].cutoff), (None, Some(50.0)));
        let cell = |coupling, cutoff, outcome| Cell {
            coupling: Some(coupling),
            period: 1e-3,
            cutoff,
            form: cutoff.map(|_| FilterFormName::Digital),
            step: 1e-4,
            outcome,
        };
        let diverged = |time| Outcome::Diverged {
            time,
            cause: "x".into(),
        };
        let cells = [
            cell(Coupling::Sampled, None, diverged(0.007)),
            cell(
                Coupling::Sampled,
                Some(50.0),
                Outcome::Stable { max_dx: 5.4e-3 },
            ),
            cell(Coupling::ECOS, None, diverged(0.004)),
            cell(Coupling::ECOS, Some(50.0), diverged(0.09)),
        ];
        let md = markdown(&cells, &settings, "paper");
        let sampled = md
            .find("## coupling = \"sampled\", form = \"digital\"")
            .unwrap();
        let ecos = md
            .find("## coupling = \"ecos\", form = \"digital\"")
            .unwrap();
        assert!(
            md[sampled..ecos].contains("| 1 ms | diverged (t = 0.007 s) | stable (5.4e-3 m) |")
        );
        assert!(md[ecos..].contains("| 1 ms | diverged (t = 0.004 s) | diverged (t = 0.090 s) |"));
        assert!(md[ecos..].contains("2 input updates in initialization mode: Ecos"));
        let csv = csv(&cells);
        assert!(
            csv.starts_with("coupling,period_s,cutoff_hz,form,"),
            "{csv}"
        );
        assert!(
            csv.contains("\necos,0.001,50.0,digital,0.0001,diverged,"),
            "{csv}"
        );
        assert_eq!(
            coupling_name(Coupling::Jacobi { init_updates: 5 }),
            "jacobi-5"
        );
        assert_eq!(coupling_name(Coupling::LIBCOSIM), "libcosim");
    }

    #[test]
    fn coupled_runs_start_from_the_controller_fmus_input_start_values() {
        // The FMU's start values come from its own table (the paper's Section IV pose at
        // rest); the map's from the analytic sites of paper.toml: both the forward kinematics
        // of the same joint angles, equal to round-off (1e-15 m on 1 m arms).
        use controller_fmu::family::{TwoLink, initial_q, initial_x};
        use teleop_sim::cosim::{Component, ControllerInputs, NativeSite};
        use teleop_sim::plant::Side;
        let s = paper();
        let sensors = |side| {
            NativeSite::new(s.analytic_site(side).unwrap())
                .outputs()
                .unwrap()
                .sensors
        };
        let start = ControllerInputs::at_rest(&sensors(Side::Master), &sensors(Side::Slave));
        for (m, q, x) in [
            (
                &start.master,
                initial_q::<2, TwoLink>(Side::Master),
                initial_x::<2, TwoLink>(Side::Master),
            ),
            (
                &start.slave,
                initial_q::<2, TwoLink>(Side::Slave),
                initial_x::<2, TwoLink>(Side::Slave),
            ),
        ] {
            for i in 0..2 {
                assert!((m.q[i] - q[i]).abs() < 1e-15, "{m:?}");
                assert!((m.x[i] - x[i]).abs() < 1e-15, "{m:?}");
            }
            assert_eq!((m.qd.amax(), m.xd.amax()), (0.0, 0.0));
            assert_eq!((m.xdd.amax(), m.force.amax()), (0.0, 0.0));
        }
    }

    fn coupled_cell(coupling: Coupling, cutoff: f64, form: FilterFormName) -> Outcome {
        let s = variant(&paper().file, 1e-3, Some(cutoff), Some(form), 3.0).unwrap();
        classify(simulate_coupled(&s, coupling), 2.0, 0.05).unwrap()
    }

    #[test]
    fn a_slow_filter_is_stable_in_every_coupling() {
        // At 2 Hz and 1 ms, α = 1 − e^{−2π·2·1e-3} = 0.0125: near the Nyquist rate, where one
        // or two periods of delay turn the loop around, the filter passes α / (2 − α) = 0.6 %
        // of the acceleration/force loop, whose gain (spectral radius 3.1, docs/src/theory/sampled-stability.md) it brings
        // to 0.02 ≪ 1, whatever the coupling's delay; at low frequencies the loop is the
        // continuous one, which is stable. Every coupling, both forms, must settle.
        for coupling in [
            Coupling::Sampled,
            Coupling::ECOS,
            Coupling::LIBCOSIM,
            Coupling::Exact,
        ] {
            for form in [FilterFormName::ZohState, FilterFormName::Digital] {
                let o = coupled_cell(coupling, 2.0, form);
                assert_eq!(o.label(), "stable", "{coupling:?} {form:?}: {o:?}");
            }
        }
    }

    #[test]
    fn the_jacobi_delay_moves_the_digital_boundary_below_the_zoh_state_one() {
        // Jacobi: the command applied from t_k is the controller's output at its new state but
        // at the inputs of t_{k−1}. For the digital filter that state already holds the
        // sample u_{k−1} (z_k = (1−α) z_{k−1} + α u_{k−1}), and the output adds it again:
        // (1−α) z_k + α u_{k−1} = (1−α)² z_{k−1} + α (2−α) u_{k−1}. The newest sample is one
        // period old, as in the sampled loop's zoh_state form (which reads z_k: weight α), and
        // weighted about twice as much: at least as unstable as zoh_state at the same cutoff,
        // roughly zoh_state at twice the cutoff. The sampled loop's zoh_state form diverges at
        // 1 ms from 50 Hz (an independent loop in simulation/tests/sampled_filters.rs: 0.093
        // s), so the digital form in Ecos' and libcosim's coupling must diverge at 50 Hz and
        // at 30 Hz (like zoh_state at 60 Hz), while in the sampled coupling it is stable at
        // 50 Hz (the same independent loop).
        let form = FilterFormName::Digital;
        let sampled = coupled_cell(Coupling::Sampled, 50.0, form);
        assert_eq!(sampled.label(), "stable", "{sampled:?}");
        for coupling in [Coupling::ECOS, Coupling::LIBCOSIM] {
            for cutoff in [30.0, 50.0] {
                let o = coupled_cell(coupling, cutoff, form);
                assert_eq!(o.label(), "diverged", "{coupling:?} {cutoff} Hz: {o:?}");
            }
        }
    }

    #[test]
    fn coupled_maps_refuse_plants_they_cannot_run() {
        let mut base = paper().file;
        base.simulation.plant = PlantKind::Rapier;
        let settings = MapSettings {
            periods: vec![1e-3],
            cutoffs: vec![],
            forms: vec![FilterFormName::Digital],
            couplings: vec![Coupling::ECOS],
            duration: 3.0,
            after: 2.0,
            tolerance: 0.05,
        };
        let bar = indicatif::ProgressBar::hidden();
        let e = run_map(&base, &settings, &bar).unwrap_err().to_string();
        assert!(
            e.starts_with("--coupling") && e.contains("simulation.plant"),
            "{e}"
        );
    }
}
