//! What a model implements: its typed semantics, nothing of the C boundary.
//!
//! The layer decides everything its table can decide before the model sees a call: the call
//! sequence, value references (known, of the accessor's type), causality and variability
//! against the life-cycle state, NaN/Inf and declared `min`/`max` of every value set, the
//! communication point, step size and stop time of `fmi2DoStep`, the capability flags, and
//! that no Real the model returns is NaN or infinite. Variables reach the model as positions
//! in [`Model::description`]`().variables()` (resolved once per call from the value references).

use crate::fmu_state::LayerState;
use crate::logging::Log;
use modeldesc::ModelDescription;
use std::fmt;

/// Where the instance lives (from `fmi2Instantiate`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Environment {
    /// `instanceName` (non-blank, checked by the layer).
    pub instance_name: String,
    /// `fmuResourceLocation`, if the master passed one.
    pub resource_location: Option<String>,
    /// `loggingOn`.
    pub logging_on: bool,
}

/// The arguments of `fmi2SetupExperiment` (checked: finite, `stop ≥ start`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Experiment {
    /// The tolerance, if defined.
    pub tolerance: Option<f64>,
    /// `startTime`.
    pub start_time: f64,
    /// `stopTime`, if defined.
    pub stop_time: Option<f64>,
}

/// One communication step (checked: `time` is the FMU's time, `size > 0`, the end within the
/// stop time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// `currentCommunicationPoint`.
    pub time: f64,
    /// `communicationStepSize`.
    pub size: f64,
    /// `noSetFMUStatePriorToCurrentPoint`.
    pub no_set_fmu_state_prior: bool,
}

/// How bad a model's failure is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// `fmi2Error`; the instance moves to `error`.
    Error,
    /// `fmi2Error` of an optional function the model does not provide; the state is kept.
    Unsupported,
    /// `fmi2Discard` (from `do_step` only: the step was not completed, `stepFailed`); from any
    /// other function it is reported as [`Severity::Error`].
    Discard,
    /// `fmi2Fatal`: the model's state is corrupted; only `fmi2FreeInstance` remains.
    Fatal,
}

/// Why a model call failed; the message is logged prefixed with the FMI function's name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelError {
    /// Status and effect on the life-cycle state.
    pub severity: Severity,
    /// What went wrong, naming the variable or value (no function name: the layer adds it).
    pub message: String,
}

impl ModelError {
    /// An `fmi2Error`.
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Error,
            message: message.into(),
        }
    }

    /// An optional capability the model does not have (state unchanged).
    pub fn unsupported(message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Unsupported,
            message: message.into(),
        }
    }

    /// A discarded step.
    pub fn discard(message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Discard,
            message: message.into(),
        }
    }

    /// A corrupted model.
    pub fn fatal(message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Fatal,
            message: message.into(),
        }
    }
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ModelError {}

fn no_variables(kind: &str) -> ModelError {
    ModelError::new(format!("the model has no {kind} variables"))
}

/// A model exported as an FMI 2.0 co-simulation FMU by [`crate::export_fmu!`].
///
/// Required: the description, instantiation, initialization exit, the step, Real access.
/// Everything else has a default that refuses (the layer only calls it when the description
/// has variables of that type or declares the capability).
pub trait Model: Sized + Send + 'static {
    /// What `fmi2GetFMUstate` copies (besides the layer's own life cycle and time).
    type State: Clone + Send + 'static;

    /// Version of [`Model::encode_state`]'s payload; bump it when the layout changes.
    const STATE_VERSION: u16 = 1;

    /// The model's description, built once (the layer keeps the reference per instance).
    fn description() -> &'static ModelDescription;

    /// A new instance with every variable at its start value.
    fn instantiate(env: &Environment) -> Result<Self, ModelError>;

    /// `fmi2Reset`: back to the start values.
    fn reset(&mut self, env: &Environment) -> Result<(), ModelError> {
        *self = Self::instantiate(env)?;
        Ok(())
    }

    /// `fmi2SetupExperiment` (the layer keeps start and stop time itself).
    fn setup_experiment(
        &mut self,
        _experiment: &Experiment,
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        Ok(())
    }

    /// `fmi2EnterInitializationMode`.
    fn enter_initialization_mode(&mut self, _log: &mut Log) -> Result<(), ModelError> {
        Ok(())
    }

    /// `fmi2ExitInitializationMode`.
    fn exit_initialization_mode(&mut self, log: &mut Log) -> Result<(), ModelError>;

    /// `fmi2DoStep` over `[step.time, step.time + step.size]`.
    fn do_step(&mut self, step: &Step, log: &mut Log) -> Result<(), ModelError>;

    /// `fmi2Terminate`.
    fn terminate(&mut self, _log: &mut Log) -> Result<(), ModelError> {
        Ok(())
    }

    /// `fmi2GetReal`: `values[k]` of variable `vars[k]` (every one a Real).
    fn get_real(
        &mut self,
        vars: &[usize],
        values: &mut [f64],
        log: &mut Log,
    ) -> Result<(), ModelError>;

    /// `fmi2SetReal`: every value is finite, within the declared bounds and settable now.
    /// A model that refuses any value must leave every variable unchanged.
    fn set_real(&mut self, vars: &[usize], values: &[f64], log: &mut Log)
    -> Result<(), ModelError>;

    /// `fmi2GetInteger` of Integer and Enumeration variables.
    fn get_integer(
        &mut self,
        _vars: &[usize],
        _values: &mut [i32],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        Err(no_variables("Integer"))
    }

    /// `fmi2SetInteger` (values within bounds and, for enumerations, item values).
    fn set_integer(
        &mut self,
        _vars: &[usize],
        _values: &[i32],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        Err(no_variables("Integer"))
    }

    /// `fmi2GetBoolean`.
    fn get_boolean(
        &mut self,
        _vars: &[usize],
        _values: &mut [bool],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        Err(no_variables("Boolean"))
    }

    /// `fmi2SetBoolean`.
    fn set_boolean(
        &mut self,
        _vars: &[usize],
        _values: &[bool],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        Err(no_variables("Boolean"))
    }

    /// `fmi2GetString`: pushes one string per variable onto `values` (empty on entry).
    fn get_string(
        &mut self,
        _vars: &[usize],
        _values: &mut Vec<String>,
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        Err(no_variables("String"))
    }

    /// `fmi2SetString`.
    fn set_string(
        &mut self,
        _vars: &[usize],
        _values: &[String],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        Err(no_variables("String"))
    }

    /// `fmi2GetDirectionalDerivative`: `out = (∂unknowns/∂knowns) seed`; unknowns are outputs
    /// or calculated parameters, knowns inputs, the seed finite (checked by the layer).
    fn directional_derivative(
        &mut self,
        _unknowns: &[usize],
        _knowns: &[usize],
        _seed: &[f64],
        _out: &mut [f64],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        Err(ModelError::unsupported(
            "providesDirectionalDerivative is false",
        ))
    }

    /// `fmi2SetRealInputDerivatives` (called only with `canInterpolateInputs = true`).
    fn set_real_input_derivatives(
        &mut self,
        _vars: &[usize],
        _orders: &[i32],
        _values: &[f64],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        Err(ModelError::unsupported(
            "canInterpolateInputs is false: inputs are held constant over a step",
        ))
    }

    /// `fmi2GetRealOutputDerivatives` (called only with `maxOutputDerivativeOrder > 0`).
    fn get_real_output_derivatives(
        &mut self,
        _vars: &[usize],
        _orders: &[i32],
        _values: &mut [f64],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        Err(ModelError::unsupported(
            "maxOutputDerivativeOrder is 0: no output derivatives are provided",
        ))
    }

    /// `fmi2GetFMUstate` (called only with `canGetAndSetFMUstate = true`).
    fn get_state(&mut self) -> Result<Self::State, ModelError> {
        Err(ModelError::unsupported("canGetAndSetFMUstate is false"))
    }

    /// `fmi2SetFMUstate` / restore after `fmi2DeSerializeFMUstate`.
    fn set_state(&mut self, _state: &Self::State, _log: &mut Log) -> Result<(), ModelError> {
        Err(ModelError::unsupported("canGetAndSetFMUstate is false"))
    }

    /// The payload of a serialized state (framed, checksummed and versioned by the layer).
    fn encode_state(_state: &Self::State, _out: &mut Vec<u8>) {}

    /// Reads a payload written by [`Model::encode_state`] of [`Model::STATE_VERSION`],
    /// validating every value like the setters do (finite, declared bounds, model
    /// invariants) and against `layer`, the life cycle and times of the same FMU state (the
    /// model's own record of them must agree, and a state past initialization must pass the
    /// checks initialization makes): a forged or corrupted payload is refused with a message.
    /// Warnings (a check whose policy accepts) go to `log`.
    fn decode_state(
        _bytes: &[u8],
        _layer: &LayerState,
        _log: &mut Log,
    ) -> Result<Self::State, ModelError> {
        Err(ModelError::unsupported("canSerializeFMUstate is false"))
    }
}
