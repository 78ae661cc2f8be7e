//! The FMU as a [`SampledController`] of `teleop_sim`: the same closed loop, CLI and scenario
//! files run the packaged FMU instead of the in-process controller.
#![deny(unsafe_code)]

use fmi2_import::HostError;
use fmi2_import::ScalarType;
use fmi2_import::{Fmu, Instance, InstanceOptions};
use std::path::Path;
use teleop_core::{ControllerConfig, Measurement, PlanarArm, TwoLinkArm, Vector};
use teleop_sim::closed_loop::{ControllerOutputs, SampledController, SimError};
use teleop_sim::family::{ArmFamily, ThreeLink, TwoLink};
use teleop_sim::scenario::Scenario;

/// The native controller's configuration type (two nominal two-link arms).
pub type Config = ControllerConfig<2, TwoLinkArm, TwoLinkArm>;

/// Input names in the order [`FmuController`] writes them for arms of `n` joints: the
/// controller FMU's inputs in value-reference order (`controller_fmu::table::input_names`:
/// per side `q`, `qd`, `x`, `xd`, `xdd` and the measured force, `fh` on the master, `fe` on
/// the slave, components `1..n`).
pub fn input_names_for(n: usize) -> Vec<String> {
    controller_fmu::table::input_names(n)
}

/// [`input_names_for`] two joints.
pub fn input_names() -> Vec<String> {
    input_names_for(2)
}

/// Output names in the order of [`FmuController`]'s reads for arms of `n` joints: the
/// controller FMU's command outputs (`OutputSignal::COMMANDS`: per side `f`, `tau`, `dHat`,
/// components `1..n`).
pub fn output_names_for(n: usize) -> Vec<String> {
    controller_fmu::table::output_names(n, controller_fmu::binding::OutputSignal::COMMANDS)
}

/// [`output_names_for`] two joints.
pub fn output_names() -> Vec<String> {
    output_names_for(2)
}

/// Writes the `12N` input values of both measurements into `out`, in [`input_names_for`]
/// order (`out` has at least `12N` entries).
pub fn write_input_values<const N: usize>(
    master: &Measurement<N>,
    slave: &Measurement<N>,
    out: &mut [f64],
) {
    for (k, m) in [master, slave].into_iter().enumerate() {
        for (s, signal) in [m.q, m.qd, m.x, m.xd, m.xdd, m.force].iter().enumerate() {
            for i in 0..N {
                out[6 * N * k + N * s + i] = signal[i];
            }
        }
    }
}

/// The 24 input values of both two-joint measurements, in [`input_names`] order.
pub fn input_values(master: &Measurement<2>, slave: &Measurement<2>) -> [f64; 24] {
    let mut v = [0.0; 24];
    write_input_values(master, slave, &mut v);
    v
}

/// The controller outputs from the `6N` values read in [`output_names_for`] order.
pub fn outputs_from<const N: usize>(o: &[f64]) -> ControllerOutputs<N> {
    let v = |k: usize| Vector::<N>::from_fn(|i, _| o[N * k + i]);
    ControllerOutputs {
        fm: v(0),
        tau_m: v(1),
        dhat_m: v(2),
        fs: v(3),
        tau_s: v(4),
        dhat_s: v(5),
    }
}

/// Real, Boolean and Enumeration (item value) parameter values by variable name.
pub type NamedParameters = (Vec<(String, f64)>, Vec<(String, bool)>, Vec<(String, i32)>);

/// The FMU parameters (by variable name) that reproduce a native controller configuration:
/// [`controller_fmu::start_values::start_values`] (the one mapping), split by type.
pub fn parameters(config: &Config) -> Result<NamedParameters, HostError> {
    let values =
        controller_fmu::start_values::start_values(config).map_err(|what| HostError::Argument {
            function: "FmuController",
            what,
        })?;
    let (mut reals, mut booleans, mut enums) = (Vec::new(), Vec::new(), Vec::new());
    for (name, v) in values {
        match v {
            modeldesc::Start::Real(x) => reals.push((name, x)),
            modeldesc::Start::Boolean(b) => booleans.push((name, b)),
            modeldesc::Start::Enumeration(v) => enums.push((name, v)),
            other => {
                return Err(HostError::Argument {
                    function: "FmuController",
                    what: format!(
                        "{name}: the host sets no {:?} parameters",
                        other.scalar_type()
                    ),
                });
            }
        }
    }
    Ok((reals, booleans, enums))
}

/// The FMU parameters (by variable name) that reproduce a native controller of two planar
/// arms of `N` links (`PlanarArm<N>`, e.g. the three-link FMU `dob_teleop_3link`): the gains
/// `gains.K[i,j]` and `gains.gamma`, per arm and link `{side}.nominal.link[i].mass`, `length`,
/// `com`, `inertia`, gravity, the singularity tolerance, the filters and switches, named as
/// [`controller_fmu::start_values::start_values`] names them for two links (gravity and the
/// singularity tolerance are one parameter each, so both arms must agree on them; errors name
/// the field).
pub fn planar_parameters<const N: usize>(
    config: &ControllerConfig<N, PlanarArm<N>, PlanarArm<N>>,
) -> Result<NamedParameters, HostError> {
    let (m, s) = (&config.master, &config.slave);
    let err = |what: String| HostError::Argument {
        function: "FmuController",
        what,
    };
    for (what, a, b) in [
        ("gravity", m.gravity, s.gravity),
        (
            "singularity_tolerance",
            m.singularity_tolerance,
            s.singularity_tolerance,
        ),
    ] {
        if a != b {
            return Err(err(format!(
                "the FMU has one {what} for both nominal arms; master {a} != slave {b}"
            )));
        }
    }
    let mut reals = Vec::new();
    for (name, matrix) in config.gains.matrices() {
        for i in 0..N {
            for j in 0..N {
                reals.push((format!("gains.{name}[{},{}]", i + 1, j + 1), matrix[(i, j)]));
            }
        }
    }
    reals.push(("gains.gamma".into(), config.gains.gamma));
    for (side, arm) in [("master", m), ("slave", s)] {
        for (i, l) in arm.links.iter().enumerate() {
            for (field, v) in [
                ("mass", l.mass),
                ("length", l.length),
                ("com", l.com),
                ("inertia", l.inertia),
            ] {
                reals.push((format!("{side}.nominal.link[{}].{field}", i + 1), v));
            }
        }
    }
    reals.push(("gravity".into(), m.gravity));
    reals.push(("singularityTolerance".into(), m.singularity_tolerance));
    let f = &config.filters;
    // The FMU's cutoff 0 means "off", the native `None`.
    reals.push((
        "filter.accelerationCutoff".into(),
        f.acceleration_hz.unwrap_or(0.0),
    ));
    reals.push(("filter.forceCutoff".into(), f.force_hz.unwrap_or(0.0)));
    let (form, period) = match f.form {
        teleop_core::FilterForm::ZohState => (controller_fmu::table::FILTER_FORM_ZOH_STATE, 1e-3),
        teleop_core::FilterForm::Digital { period } => {
            (controller_fmu::table::FILTER_FORM_DIGITAL, period)
        }
    };
    reals.push(("filter.samplePeriod".into(), period));
    let booleans = vec![
        ("observer.enabled".into(), config.switches.observer),
        (
            "accelerationTerms".into(),
            config.switches.acceleration_terms,
        ),
        ("theorem.violationIsWarning".into(), true),
    ];
    Ok((reals, booleans, vec![("filter.form".into(), form)]))
}

/// What the system needs of an arm family beyond [`ArmFamily`] (which names its FMUs): the
/// controller FMU's parameters that reproduce a native controller of the family.
pub trait SystemFamily<const N: usize>: ArmFamily<N> {
    /// The parameters (by variable name) of the family's controller FMU for `config`:
    /// [`parameters`] for two links, [`planar_parameters`] for planar arms of `N` links.
    fn controller_parameters(
        config: &ControllerConfig<N, Self::Arm, Self::Arm>,
    ) -> Result<NamedParameters, HostError>;
}

impl SystemFamily<2> for TwoLink {
    fn controller_parameters(config: &Config) -> Result<NamedParameters, HostError> {
        parameters(config)
    }
}

impl SystemFamily<3> for ThreeLink {
    fn controller_parameters(
        config: &ControllerConfig<3, PlanarArm<3>, PlanarArm<3>>,
    ) -> Result<NamedParameters, HostError> {
        planar_parameters(config)
    }
}

/// The packaged FMU driven as a sampled controller, for arms of `N` joints (the two-link FMU
/// `dob_teleop` by default, `dob_teleop_3link` for `N = 3`).
///
/// [`SampledController::initialize`] runs `fmi2SetupExperiment`, enters initialization mode,
/// sets the parameters (of the scenario's controller) and the first measurements, and exits
/// initialization mode (observers at zero, filters at the measurements, as the native
/// controller). [`SampledController::outputs`] sets the `12N` inputs and reads the `6N`
/// outputs; [`SampledController::step`] is `fmi2DoStep`. A second `initialize` resets the
/// instance. The value references are read from the model description by name.
pub struct FmuController<const N: usize> {
    fmu: Fmu,
    pub(crate) instance: Instance,
    pub(crate) real_params: (Vec<u32>, Vec<f64>),
    pub(crate) bool_params: (Vec<u32>, Vec<bool>),
    pub(crate) enum_params: (Vec<u32>, Vec<i32>),
    pub(crate) inputs: Vec<u32>,
    pub(crate) outputs: Vec<u32>,
    /// The `12N` input values, written in place before each `fmi2SetReal`.
    pub(crate) input_buffer: Vec<f64>,
    /// The `6N` output values, read in place by `fmi2GetReal`.
    pub(crate) output_buffer: Vec<f64>,
    pub(crate) initialized: bool,
    time: f64,
}

impl<const N: usize> std::fmt::Debug for FmuController<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuController")
            .field("joints", &N)
            .field("library", &self.fmu.library_path())
            .field("time", &self.time)
            .finish_non_exhaustive()
    }
}

impl<const N: usize> FmuController<N> {
    /// Opens the controller FMU at `fmu_path` (the family's: `dob_teleop`,
    /// `dob_teleop_3link`) and prepares it for the scenario's controller.
    pub fn from_scenario<F: SystemFamily<N>>(
        fmu_path: impl AsRef<Path>,
        scenario: &Scenario<N, F>,
    ) -> Result<Self, HostError> {
        let fmu = Fmu::open(fmu_path)?;
        Self::with_parameters(
            fmu,
            &F::controller_parameters(&scenario.controller)?,
            &scenario.file.name,
        )
    }
}

impl FmuController<2> {
    /// Instantiates `fmu` (instance name `name`) for `config`.
    pub fn new(fmu: Fmu, config: &Config, name: &str) -> Result<Self, HostError> {
        Self::with_parameters(fmu, &parameters(config)?, name)
    }
}

impl<const N: usize> FmuController<N> {
    /// Instantiates `fmu` (instance name `name`), an FMU of `N` joints (inputs
    /// `master.q[1..N]`, …), with the parameter values `params` (by name, set in
    /// initialization mode; [`parameters`] for two links, [`planar_parameters`] for planar
    /// arms; parameters not named keep their start values).
    pub fn with_parameters(
        fmu: Fmu,
        params: &NamedParameters,
        name: &str,
    ) -> Result<Self, HostError> {
        let d = fmu.description();
        let (reals, booleans, enums) = params;
        let real_params = reals
            .iter()
            .map(|(n, v)| Ok((d.vr_of(n, ScalarType::Real)?, *v)))
            .collect::<Result<Vec<_>, HostError>>()?
            .into_iter()
            .unzip();
        let bool_params = booleans
            .iter()
            .map(|(n, v)| Ok((d.vr_of(n, ScalarType::Boolean)?, *v)))
            .collect::<Result<Vec<_>, HostError>>()?
            .into_iter()
            .unzip();
        let enum_params = enums
            .iter()
            .map(|(n, v)| Ok((d.vr_of(n, ScalarType::Enumeration)?, *v)))
            .collect::<Result<Vec<_>, HostError>>()?
            .into_iter()
            .unzip();
        let vrs = |names: Vec<String>| {
            names
                .iter()
                .map(|n| d.vr_of(n, ScalarType::Real))
                .collect::<Result<Vec<_>, _>>()
        };
        let inputs = vrs(input_names_for(N))?;
        let outputs = vrs(output_names_for(N))?;
        // An FMU of more joints would also have these names: refuse it by its next index.
        if let Ok(extra) = d.variable(&format!("master.q[{}]", N + 1)) {
            return Err(HostError::Argument {
                function: "FmuController",
                what: format!(
                    "the FMU has {} (value reference {}): it is not for arms of {N} joints",
                    extra.name, extra.value_reference
                ),
            });
        }
        let instance = fmu.instantiate(&InstanceOptions::new(name))?;
        Ok(Self {
            fmu,
            instance,
            real_params,
            bool_params,
            enum_params,
            input_buffer: vec![0.0; inputs.len()],
            output_buffer: vec![0.0; outputs.len()],
            inputs,
            outputs,
            initialized: false,
            time: 0.0,
        })
    }

    /// The FMU instance (for tests: its log, states, directional derivatives).
    pub fn instance(&mut self) -> &mut Instance {
        &mut self.instance
    }

    /// The opened FMU.
    pub fn fmu(&self) -> &Fmu {
        &self.fmu
    }

    fn sim_error(&self, e: HostError) -> SimError {
        SimError::External {
            time: self.time,
            message: e.to_string(),
        }
    }

    /// Sets the `12N` inputs of both measurements.
    pub(crate) fn set_measurements(
        &mut self,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<(), HostError> {
        write_input_values(master, slave, &mut self.input_buffer);
        self.instance.set_real(&self.inputs, &self.input_buffer)?;
        Ok(())
    }

    /// Reads the `6N` outputs.
    pub(crate) fn read_outputs(&mut self) -> Result<ControllerOutputs<N>, HostError> {
        self.instance
            .get_real(&self.outputs, &mut self.output_buffer)?;
        Ok(outputs_from(&self.output_buffer))
    }

    /// Sets up the experiment at `t0`, enters initialization mode and sets the parameters
    /// (resetting the instance first if it ran).
    pub(crate) fn enter_initialization(&mut self, t0: f64) -> Result<(), HostError> {
        if self.initialized {
            self.instance.reset()?;
        }
        let inst = &mut self.instance;
        inst.setup_experiment(t0, None)?;
        inst.enter_initialization_mode()?;
        inst.set_real(&self.real_params.0, &self.real_params.1)?;
        inst.set_boolean(&self.bool_params.0, &self.bool_params.1)?;
        inst.set_integer(&self.enum_params.0, &self.enum_params.1)?;
        self.initialized = true;
        Ok(())
    }

    fn init(
        &mut self,
        t0: f64,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<(), HostError> {
        self.enter_initialization(t0)?;
        self.set_measurements(master, slave)?;
        self.instance.exit_initialization_mode()?;
        Ok(())
    }
}

impl<const N: usize, A> SampledController<N, A> for FmuController<N> {
    fn initialize(
        &mut self,
        t0: f64,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<(), SimError> {
        self.time = t0;
        self.init(t0, master, slave).map_err(|e| self.sim_error(e))
    }

    fn outputs(
        &mut self,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<ControllerOutputs<N>, SimError> {
        let r = self
            .set_measurements(master, slave)
            .and_then(|_| self.read_outputs());
        r.map_err(|e| self.sim_error(e))
    }

    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        self.time = t;
        self.instance.do_step(t, h).map_err(|e| self.sim_error(e))?;
        self.time = t + h;
        Ok(())
    }
}
