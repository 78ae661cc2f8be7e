//! Scenario files (TOML): every parameter of a run, named, with unknown keys rejected.
//!
//! See `scenarios/paper.toml` for a complete, commented example. Parsing is strict: an unknown
//! key is an error naming the key, and [`ScenarioFile::build`] rejects invalid values naming
//! the field (negative mass, a gain matrix that is not positive definite, a singular initial
//! pose, a step that does not divide the period, …).

mod build;
mod file;
mod link_file;
mod loop_inertia;
mod simulation;
#[cfg(test)]
mod tests;
mod validate;

pub use file::*;
pub use link_file::*;
pub use loop_inertia::{loop_inertia, loop_inertia_margin};
pub use simulation::*;

use crate::analytic_plant::AnalyticPlant;
use crate::closed_loop::LoopSettings;
use crate::cosim::Coupling;
use crate::family::{ThreeLink, TwoLink};
pub use crate::plant::PlantKind;
use crate::plant::PlantSpec;
use teleop_core::{ControllerConfig, PlanarArm, PlanarLink, TwoLinkArm};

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

/// A validated scenario, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The file it came from (for reports).
    pub file: ScenarioFile,
    /// Plant specification.
    pub plant: PlantSpec<2, TwoLink>,
    /// Controller configuration with the nominal models.
    pub controller: ControllerConfig<2, TwoLinkArm, TwoLinkArm>,
    /// Loop settings.
    pub settings: LoopSettings,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = crate::text_file::read(path)?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses and validates scenario text.
    pub fn parse(text: &str) -> Result<Self, String> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| e.to_string())?;
        file.build().map_err(|e| e.to_string())
    }

    /// How the controller and the sites exchange values: `simulation.coupling`, by default
    /// [`Coupling::Exact`] in continuous mode and [`Coupling::Sampled`] in sampled mode.
    pub fn coupling(&self) -> Coupling {
        self.file.coupling()
    }

    /// The analytic plant of this scenario at its initial state, with the scenario's
    /// integrator.
    pub fn analytic_plant(&self) -> Result<AnalyticPlant<2, TwoLink>, crate::plant::PlantError> {
        AnalyticPlant::new(&self.plant).map(|p| p.with_integrator(self.settings.integrator))
    }
}
/// The three-link arms' links.
pub type Links3 = [PlanarLink; THREE];

/// A validated three-link scenario, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct ThreeLinkScenario {
    /// The file it came from.
    pub file: LinkScenarioFile,
    /// Plant specification.
    pub plant: PlantSpec<THREE, ThreeLink>,
    /// Controller configuration with the nominal models.
    pub controller: ControllerConfig<THREE, PlanarArm<THREE>, PlanarArm<THREE>>,
    /// Loop settings.
    pub settings: LoopSettings,
}

/// A scenario of either arm family: the two-link file (`[master.true]`) or a link list
/// (`[master.arm]`).
#[derive(Debug, Clone, PartialEq)]
pub enum AnyScenario {
    /// The paper's two-link arms.
    TwoLink(Box<Scenario>),
    /// Arms of three links.
    ThreeLink(Box<ThreeLinkScenario>),
}

impl AnyScenario {
    /// Reads and validates a scenario file of either family.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = crate::text_file::read(path)?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses scenario text: a `[master.arm]` table makes it a three-link scenario.
    pub fn parse(text: &str) -> Result<Self, String> {
        let value: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        let links = value.get("master").and_then(|m| m.get("arm")).is_some();
        if links {
            ThreeLinkScenario::parse(text).map(|s| Self::ThreeLink(Box::new(s)))
        } else {
            Scenario::parse(text).map(|s| Self::TwoLink(Box::new(s)))
        }
    }

    /// The scenario's name.
    pub fn name(&self) -> &str {
        match self {
            Self::TwoLink(s) => &s.file.name,
            Self::ThreeLink(s) => &s.file.name,
        }
    }

    /// The loop settings.
    pub fn settings(&self) -> &LoopSettings {
        match self {
            Self::TwoLink(s) => &s.settings,
            Self::ThreeLink(s) => &s.settings,
        }
    }
}

impl ThreeLinkScenario {
    /// Reads and validates a three-link scenario file.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = crate::text_file::read(path)?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses and validates three-link scenario text.
    pub fn parse(text: &str) -> Result<Self, String> {
        let file: LinkScenarioFile = toml::from_str(text).map_err(|e| e.to_string())?;
        file.build().map_err(|e| e.to_string())
    }

    /// The analytic plant at its initial state, with the scenario's integrator.
    pub fn analytic_plant(
        &self,
    ) -> Result<AnalyticPlant<THREE, ThreeLink>, crate::plant::PlantError> {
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
