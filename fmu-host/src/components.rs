//! The FMUs as components of the co-simulation master ([`teleop_sim::cosim`]): the controller
//! FMU with its directional derivatives (the exact coupling on FMUs).
#![deny(unsafe_code)]

use crate::controller::{FmuController, input_values};
use crate::description::ScalarType;
use crate::error::HostError;
use nalgebra::{SMatrix, Vector2};
use teleop_sim::closed_loop::{ControllerOutputs, SimError};
use teleop_sim::cosim::{Component, ControllerFeedthrough, ControllerInputs};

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
