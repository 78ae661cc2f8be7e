//! The FMUs as components of the co-simulation master ([`teleop_sim::cosim`]): the controller
//! FMU and the site FMUs, with their directional derivatives (the exact coupling on FMUs).
#![deny(unsafe_code)]

use crate::controller::{FmuController, input_values};
use crate::description::ScalarType;
use crate::error::HostError;
use crate::instance::{Fmu, Instance, InstanceOptions};
use nalgebra::{Matrix4, SMatrix, Vector2};
use std::path::Path;
use teleop_sim::closed_loop::{ControllerOutputs, SimError};
use teleop_sim::cosim::{
    Component, ControllerFeedthrough, ControllerInputs, SiteFeedthrough, SiteInputs, SiteOutputs,
};
use teleop_sim::plant::{ContactReport, Side, SideSensors};
use teleop_ssp::{Parameter, ParameterValue};

/// The controller FMU as a controller component: built in initialization mode
/// (`fmi2SetupExperiment`, `fmi2EnterInitializationMode`, the scenario's parameters), inputs
/// and outputs by `fmi2SetReal`/`fmi2GetReal`, the feedthrough from
/// `fmi2GetDirectionalDerivative` (one unit seed per measured acceleration or force), then
/// `fmi2ExitInitializationMode` and `fmi2DoStep`.
#[derive(Debug)]
pub struct FmuControllerComponent {
    controller: FmuController,
    /// [`ControllerFeedthrough::ROWS`].
    unknowns: [u32; 8],
    /// [`ControllerFeedthrough::COLUMNS`].
    knowns: [u32; 8],
    running: bool,
    time: f64,
}

impl FmuControllerComponent {
    /// Puts `controller` (reset first if it ran) into initialization mode at `t0` with its
    /// parameters set.
    pub fn new(mut controller: FmuController, t0: f64) -> Result<Self, HostError> {
        let d = controller.fmu().description();
        let vrs = |names: [&str; 8]| -> Result<[u32; 8], HostError> {
            let mut out = [0; 8];
            for (o, n) in out.iter_mut().zip(names) {
                *o = d.vr_of(n, ScalarType::Real)?;
            }
            Ok(out)
        };
        let unknowns = vrs(ControllerFeedthrough::ROWS)?;
        let knowns = vrs(ControllerFeedthrough::COLUMNS)?;
        if controller.initialized {
            controller.instance.reset()?;
        }
        let c = &mut controller;
        c.instance.setup_experiment(t0, None)?;
        c.instance.enter_initialization_mode()?;
        c.instance.set_real(&c.real_params.0, &c.real_params.1)?;
        c.instance.set_boolean(&c.bool_params.0, &c.bool_params.1)?;
        c.instance.set_integer(&c.enum_params.0, &c.enum_params.1)?;
        c.initialized = true;
        Ok(Self {
            controller,
            unknowns,
            knowns,
            running: false,
            time: t0,
        })
    }

    /// The controller (its instance and log).
    pub fn controller(&mut self) -> &mut FmuController {
        &mut self.controller
    }

    fn sim(&self) -> impl Fn(HostError) -> SimError + use<> {
        let time = self.time;
        move |e| SimError::External {
            time,
            message: e.to_string(),
        }
    }
}

impl Component for FmuControllerComponent {
    type Inputs = ControllerInputs;
    type Outputs = ControllerOutputs;
    type Feedthrough = ControllerFeedthrough;

    fn set_inputs(&mut self, inputs: &ControllerInputs) -> Result<(), SimError> {
        let err = self.sim();
        let c = &mut self.controller;
        c.instance
            .set_real(&c.inputs, &input_values(&inputs.master, &inputs.slave))
            .map_err(err)?;
        Ok(())
    }

    fn outputs(&mut self) -> Result<ControllerOutputs, SimError> {
        let err = self.sim();
        let c = &mut self.controller;
        let mut o = [0.0; 12];
        c.instance.get_real(&c.outputs, &mut o).map_err(err)?;
        // The order of `output_names`: per side f, tau, dHat.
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

    fn feedthrough(&mut self) -> Result<ControllerFeedthrough, SimError> {
        let err = self.sim();
        let mut d = SMatrix::<f64, 8, 8>::zeros();
        let mut column = [0.0; 8];
        for j in 0..8 {
            let mut seed = [0.0; 8];
            seed[j] = 1.0;
            self.controller
                .instance
                .get_directional_derivative(&self.unknowns, &self.knowns, &seed, &mut column)
                .map_err(&err)?;
            for (i, v) in column.iter().enumerate() {
                d[(i, j)] = *v;
            }
        }
        Ok(ControllerFeedthrough(d))
    }

    fn exit_initialization(&mut self) -> Result<(), SimError> {
        let err = self.sim();
        self.controller
            .instance
            .exit_initialization_mode()
            .map_err(err)?;
        self.running = true;
        Ok(())
    }

    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        self.time = t;
        if !self.running {
            return Err(SimError::Settings(
                "the controller FMU is stepped before its initialization ended".into(),
            ));
        }
        let err = self.sim();
        self.controller.instance.do_step(t, h).map_err(err)?;
        self.time = t + h;
        Ok(())
    }
}

/// A site FMU (`master_site`, `slave_site`) as a site component: built in initialization mode
/// with its parameter values set by name; inputs `f[1..2]`, `tau[1..2]`; outputs `q`, `qd`,
/// `x`, `xd`, `xdd` and `fh` (master) or `fe` (slave), and on the slave `contact.force[1..2]`,
/// `contact.penetration`; the feedthrough of `xdd` and the force on `f`, `tau` from
/// `fmi2GetDirectionalDerivative`.
#[derive(Debug)]
pub struct FmuSite {
    _fmu: Fmu,
    instance: Instance,
    /// `f[1..2]`, `tau[1..2]`.
    inputs: [u32; 4],
    /// The sensors in [`SideSensors`] order, then the contact (slave).
    outputs: Vec<u32>,
    /// `xdd[1..2]` and the force `[1..2]`.
    feedthrough: [u32; 4],
    slave: bool,
    running: bool,
    time: f64,
}

impl FmuSite {
    /// Opens the site FMU at `path` for `side`, instantiates it as `name`, sets it up at `t0`
    /// and enters initialization mode with `parameters` set.
    pub fn new(
        path: &Path,
        side: Side,
        name: &str,
        parameters: &[Parameter],
        t0: f64,
    ) -> Result<Self, HostError> {
        let fmu = Fmu::open(path)?;
        let slave = side == Side::Slave;
        let d = fmu.description();
        let vr = |n: &str| d.vr_of(n, ScalarType::Real);
        let inputs = [vr("f[1]")?, vr("f[2]")?, vr("tau[1]")?, vr("tau[2]")?];
        let names = crate::system::site_output_names(usize::from(slave));
        let outputs = names.iter().map(|n| vr(n)).collect::<Result<Vec<_>, _>>()?;
        let force = if slave { "fe" } else { "fh" };
        let feedthrough = [
            vr("xdd[1]")?,
            vr("xdd[2]")?,
            vr(&format!("{force}[1]"))?,
            vr(&format!("{force}[2]"))?,
        ];
        let mut instance = fmu.instantiate(&InstanceOptions::new(name))?;
        instance.setup_experiment(t0, None)?;
        instance.enter_initialization_mode()?;
        for p in parameters {
            let v = d.variable(&p.name)?;
            let r = v.value_reference;
            match (&p.value, v.kind) {
                (ParameterValue::Real(x), ScalarType::Real) => instance.set_real(&[r], &[*x])?,
                (ParameterValue::Integer(x), ScalarType::Integer | ScalarType::Enumeration) => {
                    instance.set_integer(&[r], &[*x])?
                }
                (ParameterValue::Boolean(x), ScalarType::Boolean) => {
                    instance.set_boolean(&[r], &[*x])?
                }
                (ParameterValue::String(x), ScalarType::String) => {
                    instance.set_string(&[r], &[x.as_str()])?
                }
                (value, kind) => {
                    return Err(HostError::Argument {
                        function: "FmuSite",
                        what: format!(
                            "parameter {}: a {} value for a {kind:?} variable",
                            p.name,
                            value.type_name()
                        ),
                    });
                }
            };
        }
        Ok(Self {
            _fmu: fmu,
            instance,
            inputs,
            outputs,
            feedthrough,
            slave,
            running: false,
            time: t0,
        })
    }

    fn sim(&self) -> impl Fn(HostError) -> SimError + use<> {
        let time = self.time;
        move |e| SimError::External {
            time,
            message: e.to_string(),
        }
    }
}

impl Component for FmuSite {
    type Inputs = SiteInputs;
    type Outputs = SiteOutputs;
    type Feedthrough = SiteFeedthrough;

    fn set_inputs(&mut self, inputs: &SiteInputs) -> Result<(), SimError> {
        let err = self.sim();
        let v = [inputs.f[0], inputs.f[1], inputs.tau[0], inputs.tau[1]];
        self.instance.set_real(&self.inputs, &v).map_err(err)?;
        Ok(())
    }

    fn outputs(&mut self) -> Result<SiteOutputs, SimError> {
        let err = self.sim();
        let mut o = [0.0; 15];
        let n = self.outputs.len();
        self.instance
            .get_real(&self.outputs, &mut o[..n])
            .map_err(err)?;
        let v = |k: usize| Vector2::new(o[2 * k], o[2 * k + 1]);
        Ok(SiteOutputs {
            sensors: SideSensors {
                q: v(0),
                qd: v(1),
                x: v(2),
                xd: v(3),
                xdd: v(4),
                force: v(5),
            },
            contact: if self.slave {
                ContactReport {
                    force: v(6),
                    penetration: o[14],
                }
            } else {
                ContactReport::default()
            },
        })
    }

    fn feedthrough(&mut self) -> Result<SiteFeedthrough, SimError> {
        let err = self.sim();
        let mut d = Matrix4::zeros();
        let mut column = [0.0; 4];
        for j in 0..4 {
            let mut seed = [0.0; 4];
            seed[j] = 1.0;
            self.instance
                .get_directional_derivative(&self.feedthrough, &self.inputs, &seed, &mut column)
                .map_err(&err)?;
            for (i, v) in column.iter().enumerate() {
                d[(i, j)] = *v;
            }
        }
        Ok(SiteFeedthrough(d))
    }

    fn exit_initialization(&mut self) -> Result<(), SimError> {
        let err = self.sim();
        self.instance.exit_initialization_mode().map_err(err)?;
        self.running = true;
        Ok(())
    }

    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        self.time = t;
        if !self.running {
            return Err(SimError::Settings(
                "a site FMU is stepped before its initialization ended".into(),
            ));
        }
        let err = self.sim();
        self.instance.do_step(t, h).map_err(err)?;
        self.time = t + h;
        Ok(())
    }
}
