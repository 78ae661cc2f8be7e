//! Scenario files (TOML): every parameter of a run, named, with unknown keys rejected.
//!
//! One schema for every arm family: `[master.arm]` lists the links from the base (the
//! general form, any number of joints) and `[master.true]` with `m1, m2, l1, l2` is its
//! two-link spelling; per-joint values are lists, each gain a list (diagonal) or a matrix;
//! an arm whose tip has an angle coordinate (`φ`) adds the rotational impedances
//! `hand.rotation` and `environment.rotation`. The number of links chooses the family
//! ([`ScenarioFile::family`]); [`load`] and [`parse`] run a [`ScenarioVisitor`] with the
//! validated [`Scenario<N, F>`] of that family.
//!
//! See `scenarios/paper.toml` and `scenarios/three-link.toml` for complete, commented
//! examples. Parsing is strict: an unknown key is an error naming the key, and
//! [`ScenarioFile::build`] rejects invalid values naming the field (negative mass, a gain
//! matrix that is not positive definite, a singular initial pose, a step that does not divide
//! the period, …).
//!
//! The modules: [`file`](self) the format (sections and keys), `simulation` the
//! `[simulation]` section and its checks, `validate` the checks of single values, `build`
//! from a file to a run, `loop_inertia` the continuous loop's acceleration matrix.

mod build;
mod file;
mod key_path;
mod loop_inertia;
mod simulation;
#[cfg(test)]
mod tests;
mod validate;

pub use crate::plant::PlantKind;
pub use file::*;
pub use key_path::{KeyPath, Override, apply_overrides, as_number, merge};
pub use loop_inertia::{loop_inertia, loop_inertia_margin};
pub use simulation::*;

use crate::analytic_plant::AnalyticPlant;
use crate::closed_loop::LoopSettings;
use crate::cosim::Coupling;
use crate::family::ArmFamily;
use crate::plant::PlantSpec;
use teleop_core::ControllerConfig;

/// A field that failed validation, with the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct ScenarioError {
    /// Dotted path of the field, e.g. `controller.gains.lm`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

pub(crate) fn bad(field: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError {
        field: field.into(),
        message: message.into(),
    }
}

/// A validated scenario of arm family `F` (`N` joints per arm), ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario<const N: usize, F: ArmFamily<N>> {
    /// The file it came from (for reports).
    pub file: ScenarioFile,
    /// Plant specification.
    pub plant: PlantSpec<N, F>,
    /// Controller configuration with the nominal models.
    pub controller: ControllerConfig<N, F::Arm, F::Arm>,
    /// Loop settings.
    pub settings: LoopSettings,
}

/// Code run with a scenario of the family its file names ([`load`], [`parse`],
/// [`ScenarioFile::visit`]).
pub trait ScenarioVisitor {
    /// What the code returns.
    type Output;
    /// Runs the code with `scenario`.
    fn visit<const N: usize, F: ArmFamily<N>>(self, scenario: Scenario<N, F>) -> Self::Output;
}

/// Parses scenario text into its file (unknown keys named).
pub fn parse_file(text: &str) -> Result<ScenarioFile, String> {
    toml::from_str(text).map_err(|e| e.to_string())
}

/// Parses scenario text into its file with `overrides` applied in order (`--set`); an
/// error names the file's key (with its line) or the override's.
pub fn parse_file_with(text: &str, overrides: &[Override]) -> Result<ScenarioFile, String> {
    parse_file_in(text, overrides, None)
}

/// The keys of `[simulation]` that are paths.
const PATH_KEYS: [&str; 3] = ["fmu", "master_site_fmu", "slave_site_fmu"];

/// [`parse_file_with`] of the text of a file in `dir`: the file's relative paths
/// ([`PATH_KEYS`]) are relative to `dir`, so a scenario runs the same from any working
/// directory; a path given by an override is taken as given (relative to the working
/// directory, as any path on a command line).
fn parse_file_in(
    text: &str,
    overrides: &[Override],
    dir: Option<&std::path::Path>,
) -> Result<ScenarioFile, String> {
    // The file alone first: its own errors point at its lines.
    let mut file = parse_file(text)?;
    if overrides.is_empty() {
        if let Some(dir) = dir {
            let sim = &mut file.simulation;
            for p in [
                &mut sim.fmu,
                &mut sim.master_site_fmu,
                &mut sim.slave_site_fmu,
            ]
            .into_iter()
            .flatten()
            {
                if p.is_relative() {
                    *p = dir.join(&*p);
                }
            }
        }
        return Ok(file);
    }
    let mut t: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    if let Some(dir) = dir
        && let Some(toml::Value::Table(sim)) = t.get_mut("simulation")
    {
        for key in PATH_KEYS {
            if let Some(toml::Value::String(p)) = sim.get_mut(key)
                && std::path::Path::new(p.as_str()).is_relative()
            {
                // The file was read as UTF-8 text; a directory that is not UTF-8 keeps the
                // path as written (relative to the working directory) rather than mangle it.
                if let Some(joined) = dir.join(p.as_str()).to_str() {
                    *p = joined.to_owned();
                }
            }
        }
    }
    apply_overrides(&mut t, overrides)?;
    toml::Value::Table(t)
        .try_into()
        .map_err(|e: toml::de::Error| e.to_string().trim().to_string())
}

/// Parses and validates scenario text of any family, then runs `v` with it.
pub fn parse<V: ScenarioVisitor>(text: &str, v: V) -> Result<V::Output, String> {
    parse_with(text, &[], v)
}

/// [`parse`] with `overrides` applied to the text first.
pub fn parse_with<V: ScenarioVisitor>(
    text: &str,
    overrides: &[Override],
    v: V,
) -> Result<V::Output, String> {
    parse_file_with(text, overrides)?
        .visit(v)
        .map_err(|e| e.to_string())
}

/// Reads and validates a scenario file of any family, then runs `v` with it; errors name
/// the file.
pub fn load<V: ScenarioVisitor>(path: &std::path::Path, v: V) -> Result<V::Output, String> {
    load_with(path, &[], v)
}

/// [`load`] with `overrides` applied to the file's text first.
pub fn load_with<V: ScenarioVisitor>(
    path: &std::path::Path,
    overrides: &[Override],
    v: V,
) -> Result<V::Output, String> {
    let text = crate::text_file::read(path)?;
    parse_file_in(&text, overrides, path.parent())
        .and_then(|f| f.visit(v).map_err(|e| e.to_string()))
        .map_err(|e| format!("{}: {e}", path.display()))
}

impl<const N: usize, F: ArmFamily<N>> Scenario<N, F> {
    /// Reads and validates a scenario file of family `F`.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        Self::load_with(path, &[])
    }

    /// [`Scenario::load`] with `overrides` applied to the file's text first.
    pub fn load_with(path: &std::path::Path, overrides: &[Override]) -> Result<Self, String> {
        let text = crate::text_file::read(path)?;
        parse_file_in(&text, overrides, path.parent())
            .and_then(|f| f.build().map_err(|e| e.to_string()))
            .map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses and validates scenario text of family `F`.
    pub fn parse(text: &str) -> Result<Self, String> {
        parse_file(text)?.build().map_err(|e| e.to_string())
    }

    /// How the controller and the sites exchange values: `simulation.coupling`, by default
    /// [`Coupling::Exact`] in continuous mode and [`Coupling::Sampled`] in sampled mode.
    pub fn coupling(&self) -> Coupling {
        self.file.coupling()
    }

    /// The analytic plant of this scenario at its initial state, with the scenario's
    /// integrator.
    pub fn analytic_plant(&self) -> Result<AnalyticPlant<N, F>, crate::plant::PlantError> {
        AnalyticPlant::new(&self.plant).map(|p| p.with_integrator(self.settings.integrator))
    }

    /// [`loop_inertia`] at the initial poses.
    pub fn initial_loop_inertia(&self) -> Result<nalgebra::DMatrix<f64>, teleop_core::ArmError> {
        let p = &self.plant;
        let g = p.gravity;
        loop_inertia(
            [&p.master.arm(g), &p.slave.arm(g)],
            [&self.controller.master, &self.controller.slave],
            [&p.master.initial_q, &p.slave.initial_q],
            &self.controller.gains,
            self.controller.switches.acceleration_terms,
            (p.hand.attached(), p.environment.attached()),
        )
    }
}

/// The visitor that only validates: `parse(text, Check)` checks a scenario of any family
/// and returns its loop settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Check;

impl ScenarioVisitor for Check {
    type Output = LoopSettings;
    fn visit<const N: usize, F: ArmFamily<N>>(self, s: Scenario<N, F>) -> LoopSettings {
        s.settings
    }
}
