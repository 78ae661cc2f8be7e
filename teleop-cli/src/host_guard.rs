//! `teleop export-ssp`'s guard rail: would the exported system diverge in an FMI host?
//!
//! A host exchanges values once per communication step, the controller period, so it runs
//! the scenario as a sampled loop whatever its mode, and the algebraic loop of accelerations
//! and forces (docs/src/theory/sampled-stability.md) then needs filters. Each host has its
//! coupling (docs/src/fmi/hosts.md): fmpy's container FMU the sampled one, Ecos and libcosim
//! Jacobi with their initialization sweeps. The guard runs the scenario as the hosts do
//! (sampled at the controller period, the scenario's filters in the form the package names;
//! continuous mode's filters are the continuous `zoh_state`) in each host's coupling with the
//! stability map's runs ([`stability::simulate_coupled`]) and judges each with the map's
//! rule ([`stability::classify`]). A diverged run refuses the export unless `--force`; the
//! error names the cutoffs the map finds free of divergence in every host's coupling at that
//! period and form (the map's default cutoffs, its 3 s runs or the scenario's shorter
//! duration).
//!
//! The coupled runs are the native controller over the analytic sites, which the FMUs equal.
//! A rapier scenario is judged on the analytic plant of the same arms when it has one (not
//! with a rigid wall, which only rapier resolves); a three-link one has no coupled runs
//! (`run_system` is two-link). Those two are judged by the part of the rule that holds for
//! every plant: unfiltered, the sampled loop diverges in every coupling.

use crate::error::CliError;
use crate::outputs::Loaded;
use crate::stability::{self, MapSettings, Outcome};
use std::fmt::Write;
use std::path::Path;
use teleop_sim::cosim::Coupling;
use teleop_sim::family::TwoLink;
use teleop_sim::scenario::{
    ControllerKind, FilterFormName, ModeName, PlantKind, Scenario, ScenarioFile, SitesKind,
};

/// An FMI host the export is meant for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Host {
    /// Its name in messages.
    pub name: &'static str,
    /// How it couples the three FMUs.
    pub coupling: Coupling,
}

/// The hosts the package is tested with, in the book's order.
pub const HOSTS: [Host; 3] = [
    Host {
        name: "fmpy (container FMU)",
        coupling: Coupling::Sampled,
    },
    Host {
        name: "Ecos",
        coupling: Coupling::ECOS,
    },
    Host {
        name: "libcosim",
        coupling: Coupling::LIBCOSIM,
    },
];

/// What the guard found.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// No host's coupling diverges (the outcome per host; empty where only the filter rule
    /// could be applied).
    Runs(Vec<(Host, Outcome)>),
    /// At least one host's coupling diverges: why, with the stable range where known.
    Diverges(String),
}

/// The scenario as a host runs it, in the parts of the coupled runs: sampled at its
/// controller period with the map's plant substep and output interval, its own duration, its
/// filters in the exported form, the native controller over the analytic sites.
fn as_hosts_run(file: &ScenarioFile, form: FilterFormName) -> ScenarioFile {
    let mut f = file.clone();
    let sim = &mut f.simulation;
    sim.mode = ModeName::Sampled;
    sim.step = stability::plant_step(sim.controller_period);
    sim.output_interval = stability::output_interval(sim.controller_period);
    sim.plant = PlantKind::Analytic;
    sim.controller = ControllerKind::Native;
    sim.fmu = None;
    sim.sites = SitesKind::Native;
    (sim.master_site_fmu, sim.slave_site_fmu, sim.coupling) = (None, None, None);
    f.controller.filters.form = Some(form);
    f
}

/// The form the package gives the controller FMU.
fn exported_form(s: &Scenario<2, TwoLink>) -> FilterFormName {
    match s.controller.filters.form {
        teleop_core::FilterForm::ZohState => FilterFormName::ZohState,
        teleop_core::FilterForm::Digital { .. } => FilterFormName::Digital,
    }
}

/// Runs the guard on a loaded scenario.
pub fn check(scenario: &Loaded) -> Result<Verdict, CliError> {
    match scenario {
        Loaded::TwoLink(s) => check_two_link(s),
        Loaded::ThreeLink(s) => Ok(filter_rule(
            &s.file,
            s.controller.filters.acceleration_hz.is_none()
                && s.controller.filters.force_hz.is_none(),
            "a three-link scenario has no coupled runs to judge it by",
        )),
    }
}

/// The rule for every plant: both filters off diverges in every coupling.
fn filter_rule(file: &ScenarioFile, unfiltered: bool, why_only_this: &str) -> Verdict {
    if !unfiltered {
        return Verdict::Runs(Vec::new());
    }
    Verdict::Diverges(format!(
        "scenario {}: {} mode without measurement filters: a host runs it sampled at {} s, \
         where the unfiltered loop of accelerations and forces diverges within milliseconds in \
         every host's coupling (docs/src/theory/sampled-stability.md); set \
         [controller.filters] acceleration_hz and force_hz ({why_only_this}; \
         scenarios/three-link-sampled.toml and scenarios/contact-rigid.toml use 20 Hz)",
        file.name,
        crate::report::serde_name(&file.simulation.mode),
        file.simulation.controller_period,
    ))
}

fn check_two_link(s: &Scenario<2, TwoLink>) -> Result<Verdict, CliError> {
    let form = exported_form(s);
    let file = as_hosts_run(&s.file, form);
    let unfiltered =
        s.controller.filters.acceleration_hz.is_none() && s.controller.filters.force_hz.is_none();
    // A rigid wall has no analytic plant: only the rule for every plant applies.
    let Ok(run) = file.build::<2, TwoLink>() else {
        return Ok(filter_rule(
            &s.file,
            unfiltered,
            "its rigid wall needs the rapier plant, which the coupled runs do not have",
        ));
    };
    let map = MapSettings::defaults();
    let mut outcomes = Vec::new();
    for host in HOSTS {
        let outcome = stability::classify(
            stability::simulate_coupled(&run, host.coupling),
            map.after.min(run.settings.duration / 2.0),
            map.tolerance,
        )
        .map_err(|source| CliError::Simulation {
            scenario: s.file.name.clone(),
            source,
        })?;
        outcomes.push((host, outcome));
    }
    let diverged: Vec<String> = outcomes
        .iter()
        .filter_map(|(h, o)| match o {
            Outcome::Diverged { time, .. } => Some(format!("{} at t = {time:.3} s", h.name)),
            _ => None,
        })
        .collect();
    if diverged.is_empty() {
        return Ok(Verdict::Runs(outcomes));
    }
    let period = s.settings.controller_period;
    let filters = &s.controller.filters;
    let cutoffs = match (filters.acceleration_hz, filters.force_hz) {
        (None, None) => "no filters".to_string(),
        (a, f) => format!(
            "{} filters of {} Hz (accelerations) and {} Hz (forces)",
            stability::form_name(form),
            a.unwrap_or(0.0),
            f.unwrap_or(0.0)
        ),
    };
    Ok(Verdict::Diverges(format!(
        "scenario {}: as a host runs it (sampled at {period} s, {cutoffs}) it diverges in {}; \
         {} (docs/src/theory/sampled-stability.md)",
        s.file.name,
        diverged.join(", "),
        stable_range(&file, period, form)?,
    )))
}

/// The cutoffs of the map's default list that diverge in no host's coupling at `period` with
/// `form`, as a sentence.
fn stable_range(
    base: &ScenarioFile,
    period: f64,
    form: FilterFormName,
) -> Result<String, CliError> {
    // The map's 3 s runs, or the scenario's shorter duration (what a host runs of it; the
    // unstable cells of the map diverge within 0.35 s).
    let defaults = MapSettings::defaults();
    let duration = defaults.duration.min(base.simulation.duration);
    let settings = MapSettings {
        periods: vec![period],
        forms: vec![form],
        couplings: HOSTS.iter().map(|h| h.coupling).collect(),
        duration,
        after: defaults.after.min(duration / 2.0),
        ..defaults
    };
    let cells = stability::run_map(base, &settings, &indicatif::ProgressBar::hidden())?;
    let ok: Vec<f64> = settings
        .cutoffs
        .iter()
        .copied()
        .filter(|&c| {
            HOSTS.iter().all(|h| {
                stability::find(&cells, Some(h.coupling), period, Some(c), form)
                    .is_some_and(|cell| !matches!(cell.outcome, Outcome::Diverged { .. }))
            })
        })
        .collect();
    let tried = settings
        .cutoffs
        .iter()
        .map(|c| format!("{c}"))
        .collect::<Vec<_>>()
        .join(", ");
    Ok(match (ok.first(), ok.last()) {
        (Some(lo), Some(hi)) => format!(
            "with {} filters at {period} s the stability map finds {lo}–{hi} Hz free of \
             divergence in every host's coupling (of {tried} Hz): set [controller.filters] \
             acceleration_hz and force_hz in that range, or pass --force",
            stability::form_name(form)
        ),
        _ => format!(
            "with {} filters at {period} s no cutoff of {tried} Hz is free of divergence in \
             every host's coupling: change the controller period or the filter form, or pass \
             --force",
            stability::form_name(form)
        ),
    })
}

/// One line per host of the runs the guard judged (none where only the filter rule applied).
pub fn summary(runs: &[(Host, Outcome)]) -> String {
    runs.iter()
        .map(|(h, o)| {
            format!(
                "{}: {} in its coupling ({})\n",
                h.name,
                o.label(),
                o.detail()
            )
        })
        .collect()
}

/// The few lines that run the package `ssp` in each host (the book's scripts, shortened).
pub fn how_to_run(ssp: &Path, duration: f64, period: f64) -> String {
    let p = ssp.display();
    let n = (duration / period).round();
    let ns = (period * 1e9).round();
    let set = teleop_system::system::PARAMETER_SET;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Run it in a host (docs/src/fmi/hosts.md has whole scripts):"
    );
    let _ = writeln!(
        s,
        "  fmpy, as a container FMU (fmpy's simulate_ssp cannot run this loop); from the \
         repository's tests/python:\n    \
         import ssp_hosts\n    \
         r = ssp_hosts.run_container(\"{p}\", {duration:?}, {period:?}, [(\"master\", \"x[1]\"), (\"slave\", \"x[1]\")], \".\")"
    );
    let _ = writeln!(
        s,
        "  Ecos (the parameter set applies only when named):\n    \
         from ecospy import EcosSimulation\n    \
         with EcosSimulation(ssp_path=\"{p}\", step_size={period:?}) as sim:\n        \
         sim.init(start_time=0.0, parameter_set=\"{set}\")\n        \
         sim.step({n})"
    );
    let _ = writeln!(
        s,
        "  libcosim (the step in nanoseconds):\n    \
         from libcosimpy.CosimExecution import CosimExecution\n    \
         ex = CosimExecution.from_ssp_file(\"{p}\", {ns})\n    \
         ex.step({n})"
    );
    s
}
