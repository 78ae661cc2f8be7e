//! `teleop export-ssp`: a scenario's three-FMU system as an SSP 1.0 package, with the start
//! values of the controller (`teleop_system::controller::parameters`) and of the site FMUs
//! (`plant_fmu::start_values`) from the one mapping each FMU has.

use crate::error::CliError;
use modeldesc::variable::Start;
use plant_fmu::Backend;
use std::path::Path;
use teleop_sim::family::ArmFamily;
use teleop_sim::plant::Side;
use teleop_sim::scenario::{PlantKind, Scenario};
use teleop_ssp::{Parameter, ParameterValue};
use teleop_system::controller::SystemFamily;
use teleop_system::system::{SiteParameters, SystemFmus, export};

/// The site FMUs' start values for a scenario of any arm family as SSP parameters (an
/// Enumeration is set as its Integer value, as FMI 2.0 does).
pub fn site_parameters<const N: usize, F: ArmFamily<N>>(
    s: &Scenario<N, F>,
) -> Result<SiteParameters, CliError> {
    let backend = match s.file.simulation.plant {
        PlantKind::Analytic => Backend::Analytic,
        PlantKind::Rapier => Backend::Rapier,
    };
    as_parameters(|side| plant_fmu::start_values(s, side, backend))
}

/// Both sides' start values as SSP parameters.
fn as_parameters(
    values: impl Fn(Side) -> Result<Vec<(String, Start)>, String>,
) -> Result<SiteParameters, CliError> {
    let side = |side: Side| -> Result<Vec<Parameter>, CliError> {
        Ok(values(side)
            .map_err(CliError::Scenario)?
            .into_iter()
            .map(|(name, start)| Parameter {
                name,
                value: match start {
                    Start::Real(v) => ParameterValue::Real(v),
                    Start::Integer(v) | Start::Enumeration(v) => ParameterValue::Integer(v),
                    Start::Boolean(v) => ParameterValue::Boolean(v),
                    Start::String(v) => ParameterValue::String(v),
                },
            })
            .collect())
    };
    Ok(SiteParameters {
        master: side(Side::Master)?,
        slave: side(Side::Slave)?,
    })
}

/// Writes the package of `s` (a scenario of any arm family) to `out`, reading the family's
/// FMUs (`dob_teleop`, `master_site`, … or `dob_teleop_3link`, …; see
/// [`crate::fmu_dir::FmuDir::packaged`]) from `fmus`.
pub fn export_ssp<const N: usize, F: SystemFamily<N>>(
    s: &Scenario<N, F>,
    fmus: &SystemFmus,
    out: &Path,
) -> Result<(), CliError> {
    let sites = site_parameters(s)?;
    export(s, &sites, fmus, out).map_err(|e| CliError::Export(e.to_string()))
}
