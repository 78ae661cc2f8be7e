//! The FMUs as components of the co-simulation master ([`teleop_sim::cosim`]): the controller
//! FMU and the site FMUs, with their directional derivatives (the exact coupling on FMUs).
#![deny(unsafe_code)]

use crate::controller::FmuController;
use fmi2_import::HostError;
use fmi2_import::ScalarType;
use fmi2_import::{Fmu, Instance, InstanceOptions};
use std::path::Path;
use teleop_core::Vector;
use teleop_sim::closed_loop::{ControllerOutputs, SimError};
use teleop_sim::cosim::{
    Component, ControllerComponent, ControllerFeedthrough, ControllerInputs, SiteFeedthrough,
    SiteInputs, SiteOutputs,
};
use teleop_sim::plant::{ContactReport, Side, SideSensors};
use teleop_ssp::{Parameter, ParameterValue};

/// One unit seed per known, the column of the unknowns' derivatives read into `d` by `set`:
/// `fmi2GetDirectionalDerivative` once per known, into the preallocated `seed` and `column`.
fn directional_columns(
    instance: &mut Instance,
    unknowns: &[u32],
    knowns: &[u32],
    seed: &mut [f64],
    column: &mut [f64],
    mut set: impl FnMut(usize, usize, f64),
) -> Result<(), HostError> {
    for j in 0..knowns.len() {
        seed.fill(0.0);
        seed[j] = 1.0;
        instance.get_directional_derivative(unknowns, knowns, seed, column)?;
        for (i, v) in column.iter().enumerate() {
            set(i, j, *v);
        }
    }
    Ok(())
}

/// The controller FMU (`N` joints) as a controller component: built in initialization mode
/// (`fmi2SetupExperiment`, `fmi2EnterInitializationMode`, the scenario's parameters), inputs
/// and outputs by `fmi2SetReal`/`fmi2GetReal`, the feedthrough from
/// `fmi2GetDirectionalDerivative` (one unit seed per measured acceleration or force), then
/// `fmi2ExitInitializationMode` and `fmi2DoStep`.
#[derive(Debug)]
pub struct FmuControllerComponent<const N: usize> {
    controller: FmuController<N>,
    /// [`ControllerFeedthrough::row_names`].
    unknowns: Vec<u32>,
    /// [`ControllerFeedthrough::column_names`].
    knowns: Vec<u32>,
    /// The seed and the derivative column of one directional-derivative call (`4N` each).
    seed: Vec<f64>,
    column: Vec<f64>,
    running: bool,
    time: f64,
}

impl<const N: usize> FmuControllerComponent<N> {
    /// Puts `controller` (reset first if it ran) into initialization mode at `t0` with its
    /// parameters set.
    pub fn new(mut controller: FmuController<N>, t0: f64) -> Result<Self, HostError> {
        let d = controller.fmu().description();
        let vrs = |names: Vec<String>| -> Result<Vec<u32>, HostError> {
            names.iter().map(|n| d.vr_of(n, ScalarType::Real)).collect()
        };
        let unknowns = vrs(ControllerFeedthrough::<N>::row_names())?;
        let knowns = vrs(ControllerFeedthrough::<N>::column_names())?;
        controller.enter_initialization(t0)?;
        Ok(Self {
            controller,
            seed: vec![0.0; knowns.len()],
            column: vec![0.0; unknowns.len()],
            unknowns,
            knowns,
            running: false,
            time: t0,
        })
    }

    /// The controller (its instance and log).
    pub fn controller(&mut self) -> &mut FmuController<N> {
        &mut self.controller
    }

    fn sim(&self) -> impl Fn(HostError) -> SimError + use<N> {
        let time = self.time;
        move |e| SimError::External {
            time,
            message: e.to_string(),
        }
    }
}

impl<const N: usize> Component for FmuControllerComponent<N> {
    type Inputs = ControllerInputs<N>;
    type Outputs = ControllerOutputs<N>;
    type Feedthrough = ControllerFeedthrough<N>;

    fn set_inputs(&mut self, inputs: &ControllerInputs<N>) -> Result<(), SimError> {
        let err = self.sim();
        self.controller
            .set_measurements(&inputs.master, &inputs.slave)
            .map_err(err)
    }

    fn outputs(&mut self) -> Result<ControllerOutputs<N>, SimError> {
        let err = self.sim();
        self.controller.read_outputs().map_err(err)
    }

    fn feedthrough(&mut self) -> Result<ControllerFeedthrough<N>, SimError> {
        let err = self.sim();
        let mut d = ControllerFeedthrough::zeros();
        directional_columns(
            &mut self.controller.instance,
            &self.unknowns,
            &self.knowns,
            &mut self.seed,
            &mut self.column,
            |i, j, v| d.set(i, j, v),
        )
        .map_err(err)?;
        Ok(d)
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

/// The FMU exposes no nominal models: the recording evaluates its own (any arms `A`).
impl<const N: usize, A> ControllerComponent<N, A> for FmuControllerComponent<N> {}

/// A site FMU (`master_site`, `slave_site`; `N` joints) as a site component: built in
/// initialization mode with its parameter values set by name; inputs `f[1..N]`, `tau[1..N]`;
/// outputs `q`, `qd`, `x`, `xd`, `xdd` and `fh` (master) or `fe` (slave), and on the slave
/// `contact.force[1..N]`, `contact.penetration`; the feedthrough of `xdd` and the force on
/// `f`, `tau` from `fmi2GetDirectionalDerivative`.
#[derive(Debug)]
pub struct FmuSite<const N: usize> {
    _fmu: Fmu,
    instance: Instance,
    /// `f[1..N]`, `tau[1..N]`.
    inputs: Vec<u32>,
    /// The sensors in [`SideSensors`] order, then the contact (slave).
    outputs: Vec<u32>,
    /// `xdd[1..N]` and the force `[1..N]`.
    feedthrough: Vec<u32>,
    /// In-place buffers: the inputs (`2N`), the outputs, one seed and one column (`2N`).
    input_buffer: Vec<f64>,
    output_buffer: Vec<f64>,
    seed: Vec<f64>,
    column: Vec<f64>,
    slave: bool,
    running: bool,
    time: f64,
}

impl<const N: usize> FmuSite<N> {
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
        let indexed = |signal: &'static str| (1..=N).map(move |i| format!("{signal}[{i}]"));
        let inputs = indexed("f")
            .chain(indexed("tau"))
            .map(|n| vr(&n))
            .collect::<Result<Vec<_>, _>>()?;
        let names = crate::system::site_output_names_for(usize::from(slave), N);
        let outputs = names.iter().map(|n| vr(n)).collect::<Result<Vec<_>, _>>()?;
        let force = if slave { "fe" } else { "fh" };
        let feedthrough = indexed("xdd")
            .chain(indexed(force))
            .map(|n| vr(&n))
            .collect::<Result<Vec<_>, _>>()?;
        if let Ok(extra) = d.variable(&format!("q[{}]", N + 1)) {
            return Err(HostError::Argument {
                function: "FmuSite",
                what: format!("the FMU has {}: it is not a site of {N} joints", extra.name),
            });
        }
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
            input_buffer: vec![0.0; inputs.len()],
            output_buffer: vec![0.0; outputs.len()],
            seed: vec![0.0; inputs.len()],
            column: vec![0.0; feedthrough.len()],
            inputs,
            outputs,
            feedthrough,
            slave,
            running: false,
            time: t0,
        })
    }

    fn sim(&self) -> impl Fn(HostError) -> SimError + use<N> {
        let time = self.time;
        move |e| SimError::External {
            time,
            message: e.to_string(),
        }
    }
}

impl<const N: usize> Component for FmuSite<N> {
    type Inputs = SiteInputs<N>;
    type Outputs = SiteOutputs<N>;
    type Feedthrough = SiteFeedthrough<N>;

    fn set_inputs(&mut self, inputs: &SiteInputs<N>) -> Result<(), SimError> {
        let err = self.sim();
        for i in 0..N {
            self.input_buffer[i] = inputs.f[i];
            self.input_buffer[N + i] = inputs.tau[i];
        }
        self.instance
            .set_real(&self.inputs, &self.input_buffer)
            .map_err(err)?;
        Ok(())
    }

    fn outputs(&mut self) -> Result<SiteOutputs<N>, SimError> {
        let err = self.sim();
        self.instance
            .get_real(&self.outputs, &mut self.output_buffer)
            .map_err(err)?;
        let o = &self.output_buffer;
        let v = |k: usize| Vector::<N>::from_fn(|i, _| o[N * k + i]);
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
                    penetration: o[7 * N],
                }
            } else {
                ContactReport::default()
            },
        })
    }

    fn feedthrough(&mut self) -> Result<SiteFeedthrough<N>, SimError> {
        let err = self.sim();
        let mut d = SiteFeedthrough::zeros();
        directional_columns(
            &mut self.instance,
            &self.feedthrough,
            &self.inputs,
            &mut self.seed,
            &mut self.column,
            |i, j, v| d.set(i, j, v),
        )
        .map_err(err)?;
        Ok(d)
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
