//! The FMU as a [`SampledController`] of `teleop_sim`: the same closed loop, CLI and scenario
//! files run the packaged FMU instead of the in-process controller.
#![deny(unsafe_code)]

use crate::description::ScalarType;
use crate::error::HostError;
use crate::instance::{Fmu, Instance, InstanceOptions};
use nalgebra::Vector2;
use std::path::Path;
use teleop_core::{ControllerConfig, Measurement, TwoLinkArm};
use teleop_sim::closed_loop::{ControllerOutputs, SampledController, SimError};
use teleop_sim::scenario::Scenario;

/// The native controller's configuration type (two nominal two-link arms).
pub type Config = ControllerConfig<2, TwoLinkArm, TwoLinkArm>;

/// Input names in the order [`FmuController`] writes them: per side `q`, `qd`, `x`, `xd`,
/// `xdd` and the measured force (`fh` on the master, `fe` on the slave), components 1 and 2.
pub fn input_names() -> Vec<String> {
    let mut out = Vec::with_capacity(24);
    for (side, force) in [("master", "fh"), ("slave", "fe")] {
        for signal in ["q", "qd", "x", "xd", "xdd", force] {
            for i in 1..=2 {
                out.push(format!("{side}.{signal}[{i}]"));
            }
        }
    }
    out
}

/// Output names in the order of [`FmuController`]'s reads: per side `f`, `tau`, `dHat`.
pub fn output_names() -> Vec<String> {
    let mut out = Vec::with_capacity(12);
    for side in ["master", "slave"] {
        for signal in ["f", "tau", "dHat"] {
            for i in 1..=2 {
                out.push(format!("{side}.{signal}[{i}]"));
            }
        }
    }
    out
}

/// The 24 input values of both measurements, in [`input_names`] order.
pub fn input_values(master: &Measurement<2>, slave: &Measurement<2>) -> [f64; 24] {
    let mut v = [0.0; 24];
    for (k, m) in [master, slave].into_iter().enumerate() {
        for (s, signal) in [m.q, m.qd, m.x, m.xd, m.xdd, m.force].iter().enumerate() {
            v[12 * k + 2 * s] = signal[0];
            v[12 * k + 2 * s + 1] = signal[1];
        }
    }
    v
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

/// The packaged FMU driven as a sampled controller.
///
/// [`SampledController::initialize`] runs `fmi2SetupExperiment`, enters initialization mode,
/// sets the parameters of the scenario's controller and the first measurements, and exits
/// initialization mode (observers at zero, filters at the measurements, as the native
/// controller). [`SampledController::outputs`] sets the 24 inputs and reads the 12 outputs;
/// [`SampledController::step`] is `fmi2DoStep`. A second `initialize` resets the instance.
pub struct FmuController {
    fmu: Fmu,
    pub(crate) instance: Instance,
    pub(crate) real_params: (Vec<u32>, Vec<f64>),
    pub(crate) bool_params: (Vec<u32>, Vec<bool>),
    pub(crate) enum_params: (Vec<u32>, Vec<i32>),
    pub(crate) inputs: Vec<u32>,
    pub(crate) outputs: Vec<u32>,
    pub(crate) initialized: bool,
    time: f64,
}

impl std::fmt::Debug for FmuController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuController")
            .field("library", &self.fmu.library_path())
            .field("time", &self.time)
            .finish_non_exhaustive()
    }
}

impl FmuController {
    /// Opens the FMU at `fmu_path` and prepares it for the scenario's controller.
    pub fn from_scenario(
        fmu_path: impl AsRef<Path>,
        scenario: &Scenario,
    ) -> Result<Self, HostError> {
        let fmu = Fmu::open(fmu_path)?;
        Self::new(fmu, &scenario.controller, &scenario.file.name)
    }

    /// Instantiates `fmu` (instance name `name`) for `config`.
    pub fn new(fmu: Fmu, config: &Config, name: &str) -> Result<Self, HostError> {
        let d = fmu.description();
        let (reals, booleans, enums) = parameters(config)?;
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
        let inputs = vrs(input_names())?;
        let outputs = vrs(output_names())?;
        let instance = fmu.instantiate(&InstanceOptions::new(name))?;
        Ok(Self {
            fmu,
            instance,
            real_params,
            bool_params,
            enum_params,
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

    fn init(
        &mut self,
        t0: f64,
        master: &Measurement<2>,
        slave: &Measurement<2>,
    ) -> Result<(), HostError> {
        if self.initialized {
            self.instance.reset()?;
        }
        let inst = &mut self.instance;
        inst.setup_experiment(t0, None)?;
        inst.enter_initialization_mode()?;
        inst.set_real(&self.real_params.0, &self.real_params.1)?;
        inst.set_boolean(&self.bool_params.0, &self.bool_params.1)?;
        inst.set_integer(&self.enum_params.0, &self.enum_params.1)?;
        inst.set_real(&self.inputs, &input_values(master, slave))?;
        inst.exit_initialization_mode()?;
        self.initialized = true;
        Ok(())
    }
}

impl SampledController for FmuController {
    fn initialize(
        &mut self,
        t0: f64,
        master: &Measurement<2>,
        slave: &Measurement<2>,
    ) -> Result<(), SimError> {
        self.time = t0;
        self.init(t0, master, slave).map_err(|e| self.sim_error(e))
    }

    fn outputs(
        &mut self,
        master: &Measurement<2>,
        slave: &Measurement<2>,
    ) -> Result<ControllerOutputs, SimError> {
        let mut o = [0.0; 12];
        let r = self
            .instance
            .set_real(&self.inputs, &input_values(master, slave))
            .and_then(|_| self.instance.get_real(&self.outputs, &mut o));
        r.map_err(|e| self.sim_error(e))?;
        let v = |k: usize| Vector2::new(o[2 * k], o[2 * k + 1]);
        Ok(ControllerOutputs {
            fm: v(0),
            tau_m: v(1),
            dhat_m: v(2),
            fs: v(3),
            tau_s: v(4),
            dhat_s: v(5),
        })
    }

    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        self.time = t;
        self.instance.do_step(t, h).map_err(|e| self.sim_error(e))?;
        self.time = t + h;
        Ok(())
    }
}
