//! One FMU instance as safe Rust, free of FMI C types: parameters, held inputs, controller
//! state, time and life-cycle state.
//!
//! Every value access goes through the `modeldesc` variable table: a value reference is looked
//! up with [`modeldesc::by_vr`] and the variable's [`Binding`] says which field it reads or
//! writes; its causality and variability say when it may be set, its `min`/`max` which values
//! are accepted. There is no second list of names here.
//!
//! Outputs are computed on demand from (state, inputs) with [`DobController::evaluate`] and the
//! evaluation is cached until anything is set or the state advances. They are therefore valid
//! right after `fmi2ExitInitializationMode` and reflect inputs set after a step (the laws
//! (4)–(5) have direct feedthrough of `x`, `x'`, `x''`, `fh`, `fe`).
//!
//! Each method named after an FMI function checks the call sequence first
//! ([`crate::state_machine`]); an error other than an illegal call moves the instance to the
//! `error` state. The step path ([`Instance::set_real`] of inputs, [`Instance::do_step`],
//! [`Instance::get_real`] of outputs) does not allocate.
#![deny(unsafe_code)]

use crate::directional;
use crate::error::FmuError;
use crate::state_machine::{self, Function, State};
use modeldesc::{
    Binding, CalcId, Causality, FilterId, ScalarKind, Side, SwitchId, Variability, Variable,
};
use teleop_core::{
    ControllerConfig, ControllerError, ControllerState, DobController, Evaluation, FilterCutoffs,
    Gains, Measurement, Switches, TheoremReport, TwoLinkArm, TwoLinkParams, Vector,
};

/// The controller the FMU runs: two nominal two-link arms.
pub type Controller = DobController<2, TwoLinkArm, TwoLinkArm>;

/// Relative tolerance of the `currentCommunicationPoint` check of [`Instance::do_step`]:
/// `|t − time| ≤ 1e-9 · max(1, |time|)`. A master that accumulates `t += h` in double
/// precision drifts by about `n · ε · t` after `n` steps; `1e-9` admits 10⁶ steps of round-off
/// while still catching a skipped or repeated step of any size above a nanosecond at `t ≈ 1`.
pub const TIME_TOLERANCE: f64 = 1e-9;

/// Every parameter of the FMU, typed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters {
    /// Gains of (8)–(10) and (18)–(19).
    pub gains: Gains<2>,
    /// Nominal master model (hatted parameters).
    pub master_nominal: TwoLinkParams,
    /// Nominal slave model.
    pub slave_nominal: TwoLinkParams,
    /// Gravity of both nominal models (m/s²).
    pub gravity: f64,
    /// Smallest `|sin q2|` accepted by both nominal models.
    pub singularity_tolerance: f64,
    /// Observer and acceleration-term switches.
    pub switches: Switches,
    /// Acceleration filter cutoff (Hz); `0` is off.
    pub acceleration_cutoff_hz: f64,
    /// Force filter cutoff (Hz); `0` is off.
    pub force_cutoff_hz: f64,
    /// Theorem violations at initialization are a warning (`true`) or an error (`false`).
    pub violation_is_warning: bool,
}

/// Why the parameters do not define a controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BuildError {
    /// A nominal arm parameter is not positive and finite.
    Nominal {
        /// Which arm.
        side: Side,
        /// Which field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The controller refused the gains or filters.
    Controller(ControllerError),
}

impl Parameters {
    /// All-zero parameters, before the start values of the variable table are applied.
    fn zero() -> Self {
        let z = TwoLinkParams {
            m1: 0.0,
            m2: 0.0,
            l1: 0.0,
            l2: 0.0,
        };
        let zm = teleop_core::Matrix::<2>::zeros();
        Self {
            gains: Gains {
                kmv: zm,
                kmp: zm,
                ksv: zm,
                ksp: zm,
                cmf: zm,
                csf: zm,
                lm: zm,
                ls: zm,
                gamma: 0.0,
            },
            master_nominal: z,
            slave_nominal: z,
            gravity: 0.0,
            singularity_tolerance: 0.0,
            switches: Switches::default(),
            acceleration_cutoff_hz: 0.0,
            force_cutoff_hz: 0.0,
            violation_is_warning: false,
        }
    }

    /// The filter cutoffs, `0` meaning off.
    pub fn filters(&self) -> FilterCutoffs {
        let on = |v: f64| (v != 0.0).then_some(v);
        FilterCutoffs {
            acceleration_hz: on(self.acceleration_cutoff_hz),
            force_hz: on(self.force_cutoff_hz),
            form: teleop_core::FilterForm::ZohState,
        }
    }

    /// The nominal arm of `side`.
    pub fn arm(&self, side: Side) -> TwoLinkArm {
        let params = match side {
            Side::Master => self.master_nominal,
            Side::Slave => self.slave_nominal,
        };
        TwoLinkArm {
            params,
            gravity: self.gravity,
            singularity_tolerance: self.singularity_tolerance,
        }
    }

    /// Builds the controller these parameters define.
    pub fn build(&self) -> Result<Controller, BuildError> {
        for side in Side::ALL {
            self.arm(side)
                .params
                .validate()
                .map_err(|(field, value)| BuildError::Nominal { side, field, value })?;
        }
        DobController::new(ControllerConfig {
            master: self.arm(Side::Master),
            slave: self.arm(Side::Slave),
            gains: self.gains,
            switches: self.switches,
            filters: self.filters(),
        })
        .map_err(BuildError::Controller)
    }
}

/// Everything an FMU state snapshot holds (`fmi2GetFMUstate`, serialized by
/// [`crate::serialize`]). The controller and the cached evaluation are rebuilt from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot {
    /// Parameters.
    pub params: Parameters,
    /// Held master inputs.
    pub master: Measurement<2>,
    /// Held slave inputs.
    pub slave: Measurement<2>,
    /// Observer and filter states.
    pub state: ControllerState<2>,
    /// Current time (s).
    pub time: f64,
    /// Start time of `fmi2SetupExperiment` (s).
    pub start_time: f64,
    /// Stop time, if defined.
    pub stop_time: Option<f64>,
    /// Whether `fmi2ExitInitializationMode` has completed since instantiation or reset.
    pub initialized: bool,
    /// Whether a tunable gain changed since the theorem conditions were last checked.
    pub gains_changed: bool,
    /// Life-cycle state.
    pub lifecycle: State,
}

impl Snapshot {
    /// A snapshot with every field zero (the serializer's template).
    pub fn placeholder() -> Self {
        Self {
            params: Parameters::zero(),
            master: Measurement::zeros(),
            slave: Measurement::zeros(),
            state: ControllerState::initial(&Measurement::zeros(), &Measurement::zeros()),
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            initialized: false,
            gains_changed: false,
            lifecycle: State::Instantiated,
        }
    }
}

/// A warning to report with `fmi2Warning` (the call itself succeeded); the message starts
/// with the function's name, like the errors' messages.
#[derive(Debug, Clone, PartialEq)]
pub struct Warning(pub String);

/// One FMU instance.
#[derive(Debug, Clone)]
pub struct Instance {
    s: Snapshot,
    controller: Result<Controller, BuildError>,
    evaluation: Option<Evaluation<2>>,
}

impl Default for Instance {
    fn default() -> Self {
        Self::new()
    }
}

impl Instance {
    /// A new instance in state `instantiated`, every variable at its start value.
    pub fn new() -> Self {
        let mut s = Snapshot::placeholder();
        apply_start_values(&mut s);
        Self {
            controller: s.params.build(),
            s,
            evaluation: None,
        }
    }

    /// The life-cycle state.
    pub fn state(&self) -> State {
        self.s.lifecycle
    }

    /// The current time (s).
    pub fn time(&self) -> f64 {
        self.s.time
    }

    /// The parameters.
    pub fn parameters(&self) -> &Parameters {
        &self.s.params
    }

    /// The held inputs `(master, slave)`.
    pub fn inputs(&self) -> (&Measurement<2>, &Measurement<2>) {
        (&self.s.master, &self.s.slave)
    }

    /// The controller's state (observer estimates and filters) as the outputs see it: before
    /// initialization is complete it follows the inputs (`ControllerState::initial`).
    pub fn controller_state(&self) -> ControllerState<2> {
        if self.s.initialized {
            self.s.state
        } else {
            ControllerState::initial(&self.s.master, &self.s.slave)
        }
    }

    /// The controller built from the parameters, or why there is none.
    pub fn controller(&self) -> Result<&Controller, BuildError> {
        self.controller.as_ref().map_err(|e| *e)
    }

    /// Records an error's effect on the life-cycle state and passes it on.
    fn fail<T>(&mut self, e: FmuError) -> Result<T, FmuError> {
        if let Some(next) = e.next_state() {
            self.s.lifecycle = next;
        }
        Err(e)
    }

    /// Checks the call sequence for `function`.
    fn enter(&self, function: Function) -> Result<(), FmuError> {
        Ok(state_machine::check(function, self.s.lifecycle)?)
    }

    /// Runs `body` after the call-sequence check; an error moves the instance to `error`.
    fn call<T>(
        &mut self,
        function: Function,
        body: impl FnOnce(&mut Self) -> Result<T, FmuError>,
    ) -> Result<T, FmuError> {
        self.enter(function)?;
        match body(self) {
            Ok(v) => Ok(v),
            Err(e) => self.fail(e),
        }
    }

    /// Marks the instance fatally broken (after a panic caught at the C boundary).
    pub fn set_fatal(&mut self) {
        self.s.lifecycle = State::Fatal;
    }

    /// `fmi2SetupExperiment`: sets the start time (and remembers the stop time).
    pub fn setup_experiment(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), FmuError> {
        self.call(Function::SetupExperiment, |me| {
            if !start_time.is_finite() {
                return Err(FmuError::InvalidArgument {
                    function: Function::SetupExperiment.name(),
                    argument: "startTime",
                    reason: "not finite",
                });
            }
            if let Some(stop) = stop_time
                && !(stop.is_finite() && stop >= start_time)
            {
                return Err(FmuError::InvalidArgument {
                    function: Function::SetupExperiment.name(),
                    argument: "stopTime",
                    reason: "not finite or before startTime",
                });
            }
            me.s.start_time = start_time;
            me.s.stop_time = stop_time;
            me.s.time = start_time;
            Ok(())
        })
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Result<(), FmuError> {
        self.call(Function::EnterInitializationMode, |me| {
            me.s.time = me.s.start_time;
            me.s.lifecycle = State::InitializationMode;
            Ok(())
        })
    }

    /// `fmi2ExitInitializationMode`: checks that the controller exists (`Kv` of (14), nominal
    /// models, filters) and the conditions of Theorems 1–2, then starts the observers at zero
    /// and the filters at the current inputs.
    ///
    /// A violated theorem condition is an error, or a [`Warning`] when
    /// `theorem.violationIsWarning` is true; a missing `Kv` is always an error.
    pub fn exit_initialization_mode(&mut self) -> Result<Option<Warning>, FmuError> {
        let f = Function::ExitInitializationMode;
        self.call(f, |me| {
            let warning = me.check_gains(f)?;
            me.s.state = ControllerState::initial(&me.s.master, &me.s.slave);
            me.s.initialized = true;
            me.s.gains_changed = false;
            me.s.lifecycle = State::StepComplete;
            me.evaluation = None;
            Ok(warning)
        })
    }

    /// The controller, or the error that names why it does not exist.
    fn built(&self, function: Function) -> Result<&Controller, FmuError> {
        self.controller
            .as_ref()
            .map_err(|e| build_error(function, *e))
    }

    /// Theorem 1–2 conditions for the current gains, with the violation policy applied.
    fn check_gains(&self, function: Function) -> Result<Option<Warning>, FmuError> {
        let report = self.built(function)?.report();
        let Some(c) = report.first_failure() else {
            return Ok(None);
        };
        let e = FmuError::Theorem {
            function,
            id: c.id,
            statement: c.statement,
            margin_of: c.margin_of,
            margin: c
                .margin
                .map_or_else(|| "does not exist".to_owned(), |m| format!("{m}")),
        };
        if self.s.params.violation_is_warning {
            Ok(Some(Warning(format!(
                "{e} (accepted: theorem.violationIsWarning = true)"
            ))))
        } else {
            Err(e)
        }
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Result<(), FmuError> {
        self.call(Function::Terminate, |me| {
            me.s.lifecycle = State::Terminated;
            Ok(())
        })
    }

    /// `fmi2Reset`: back to `instantiated` with every variable at its start value.
    pub fn reset(&mut self) -> Result<(), FmuError> {
        self.call(Function::Reset, |me| {
            *me = Instance::new();
            Ok(())
        })
    }

    /// The variable with value reference `vr`, of type `kind`.
    fn lookup(
        function: Function,
        vr: u32,
        kind: ScalarKind,
    ) -> Result<&'static Variable, FmuError> {
        let v = modeldesc::by_vr(vr).ok_or(FmuError::UnknownValueReference { function, vr })?;
        if v.kind != kind {
            return Err(FmuError::WrongType {
                function,
                vr,
                name: static_name(v),
                expected: kind.as_str(),
                actual: v.kind.as_str(),
            });
        }
        Ok(v)
    }

    /// Whether `v` may be set now (FMI 2.0.4 §4.2.4: inputs and tunable parameters after
    /// initialization, every input and exact parameter before).
    fn check_settable(&self, function: Function, v: &'static Variable) -> Result<(), FmuError> {
        let state = self.s.lifecycle;
        let what = match (v.causality, v.variability) {
            (Causality::Input, _) => return Ok(()),
            (Causality::Parameter, Variability::Tunable) => return Ok(()),
            (Causality::Parameter, _) if state != State::StepComplete => return Ok(()),
            (Causality::Parameter, _) => "fixed parameter",
            (Causality::Output, _) => "output",
            (Causality::CalculatedParameter, _) => "calculated parameter",
        };
        Err(FmuError::NotSettable {
            function,
            vr: v.value_reference,
            name: static_name(v),
            what,
            state,
        })
    }

    /// `fmi2SetReal`. All values are checked (type, settability, finiteness, declared
    /// `[min, max]`) before any is applied, so a rejected call changes nothing.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), FmuError> {
        let f = Function::SetReal;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            for (&vr, &value) in vrs.iter().zip(values) {
                let v = Self::lookup(f, vr, ScalarKind::Real)?;
                me.check_settable(f, v)?;
                check_value(f, v, value)?;
            }
            let mut params_changed = false;
            for (&vr, &value) in vrs.iter().zip(values) {
                let v = Self::lookup(f, vr, ScalarKind::Real)?;
                params_changed |= me.write_real(v.binding, value);
            }
            me.after_set(params_changed);
            Ok(())
        })
    }

    /// `fmi2SetBoolean`, checked like [`Instance::set_real`].
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), FmuError> {
        let f = Function::SetBoolean;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            for &vr in vrs {
                let v = Self::lookup(f, vr, ScalarKind::Boolean)?;
                me.check_settable(f, v)?;
            }
            for (&vr, &value) in vrs.iter().zip(values) {
                let v = Self::lookup(f, vr, ScalarKind::Boolean)?;
                write_boolean(&mut me.s.params, v.binding, value);
            }
            me.after_set(!vrs.is_empty());
            Ok(())
        })
    }

    fn after_set(&mut self, params_changed: bool) {
        self.evaluation = None;
        if params_changed {
            self.controller = self.s.params.build();
            // Tunable changes after initialization are re-checked at the next step.
            self.s.gains_changed |= self.s.initialized;
        }
    }

    /// Writes a checked Real value; returns whether a parameter changed.
    fn write_real(&mut self, binding: Binding, value: f64) -> bool {
        match binding {
            Binding::Input {
                side,
                signal,
                index,
            } => {
                input_mut(&mut self.s, side, signal)[index] = value;
                false
            }
            other => write_real_parameter(&mut self.s.params, other, value),
        }
    }

    /// The cached evaluation of the laws at the current state and inputs.
    fn evaluation(&mut self, function: Function) -> Result<Evaluation<2>, FmuError> {
        if let Some(ev) = self.evaluation {
            return Ok(ev);
        }
        let state = self.controller_state();
        let ev = self
            .built(function)?
            .evaluate(&state, &self.s.master, &self.s.slave)
            .map_err(|source| FmuError::Controller { function, source })?;
        self.evaluation = Some(ev);
        Ok(ev)
    }

    /// The full evaluation of the laws at the current state and inputs (what the outputs are
    /// read from), without a call-sequence check; errors are reported as from `fmi2GetReal`.
    pub fn evaluate(&mut self) -> Result<Evaluation<2>, FmuError> {
        self.evaluation(Function::GetReal)
    }

    /// `fmi2GetReal`.
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), FmuError> {
        let f = Function::GetReal;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            let mut report: Option<TheoremReport<2>> = None;
            for (&vr, out) in vrs.iter().zip(values.iter_mut()) {
                let v = Self::lookup(f, vr, ScalarKind::Real)?;
                *out = match v.binding {
                    Binding::Input {
                        side,
                        signal,
                        index,
                    } => input(&me.s, side, signal)[index],
                    Binding::Output { signal, index } => {
                        signal.value(&me.evaluation(f)?.output)[index]
                    }
                    Binding::Calculated(id) => {
                        let r =
                            report.get_or_insert_with(|| TheoremReport::new(&me.s.params.gains));
                        calculated_real(f, v, r, id)?
                    }
                    other => read_real_parameter(&me.s.params, other),
                };
            }
            Ok(())
        })
    }

    /// `fmi2GetBoolean`.
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), FmuError> {
        let f = Function::GetBoolean;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            for (&vr, out) in vrs.iter().zip(values.iter_mut()) {
                let v = Self::lookup(f, vr, ScalarKind::Boolean)?;
                *out = match v.binding {
                    Binding::Switch(id) => *switch_mut(&mut me.s.params, id),
                    Binding::Calculated(CalcId::ConditionsHold) => {
                        TheoremReport::new(&me.s.params.gains).all_hold()
                    }
                    // The table has no other Boolean binding; refuse rather than guess.
                    _ => {
                        return Err(FmuError::WrongType {
                            function: f,
                            vr,
                            name: static_name(v),
                            expected: "Boolean",
                            actual: "Real",
                        });
                    }
                };
            }
            Ok(())
        })
    }

    /// `fmi2GetInteger` / `fmi2GetString` / `fmi2SetInteger` / `fmi2SetString`: there are no
    /// Integer or String variables, so any value reference is unknown (an empty call is OK).
    pub fn no_such_type(&mut self, function: Function, vrs: &[u32]) -> Result<(), FmuError> {
        self.call(function, |_| match vrs.first() {
            None => Ok(()),
            Some(&vr) => match modeldesc::by_vr(vr) {
                None => Err(FmuError::UnknownValueReference { function, vr }),
                Some(v) => Err(FmuError::WrongType {
                    function,
                    vr,
                    name: static_name(v),
                    expected: match function {
                        Function::GetString | Function::SetString => "String",
                        _ => "Integer",
                    },
                    actual: v.kind.as_str(),
                }),
            },
        })
    }

    /// `fmi2DoStep`: advances the observers and filters exactly over `[t, t + h]` with the
    /// inputs held ([`DobController::advance`]).
    ///
    /// `t` must equal the FMU's time within [`TIME_TOLERANCE`]` · max(1, |time|)`; the new
    /// time is `t + h`, so the FMU follows the master's own arithmetic. After a tunable gain
    /// changed, the theorem conditions are checked again with the same policy as at
    /// initialization (a [`Warning`] or an error).
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<Option<Warning>, FmuError> {
        let f = Function::DoStep;
        self.call(f, |me| {
            if !(h.is_finite() && h > 0.0) {
                return Err(FmuError::StepSize(h));
            }
            let tolerance = TIME_TOLERANCE * me.s.time.abs().max(1.0);
            // Written so that a NaN `t` fails the check too.
            let on_time = (t - me.s.time).abs() <= tolerance;
            if !on_time {
                return Err(FmuError::TimeMismatch {
                    expected: me.s.time,
                    got: t,
                    tolerance,
                });
            }
            let warning = if me.s.gains_changed {
                let w = me.check_gains(f)?;
                me.s.gains_changed = false;
                w
            } else {
                None
            };
            let ev = me.evaluation(f)?;
            let next = me
                .built(f)?
                .advance(&me.s.state, &me.s.master, &me.s.slave, &ev, h)
                .map_err(|source| FmuError::Controller {
                    function: f,
                    source,
                })?;
            me.s.state = next;
            me.s.time = t + h;
            me.evaluation = None;
            Ok(warning)
        })
    }

    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`: the time of the last completed step.
    pub fn last_successful_time(&mut self) -> Result<f64, FmuError> {
        self.call(Function::GetRealStatus, |me| Ok(me.s.time))
    }

    /// Checks the call sequence of a function that has no effect beyond it (status
    /// inquiries, unsupported optional functions), without changing the state.
    pub fn check_call(&self, function: Function) -> Result<(), FmuError> {
        self.enter(function)
    }

    /// Reports an error raised outside the instance methods (e.g. a null pointer found by the
    /// C layer): applies its effect on the life-cycle state and returns it.
    pub fn record<T>(&mut self, e: FmuError) -> Result<T, FmuError> {
        self.fail(e)
    }

    /// `fmi2GetDirectionalDerivative`: `dv_unknown = J dv_known` with `J = ∂outputs/∂inputs`
    /// at the current state and inputs ([`crate::directional`]). Unknowns must be outputs (or
    /// calculated parameters, which do not depend on inputs), knowns must be inputs.
    pub fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<(), FmuError> {
        let f = Function::GetDirectionalDerivative;
        self.call(f, |me| {
            same_len(f, knowns.len(), dv_known.len(), "dvKnown[]")?;
            same_len(f, unknowns.len(), dv_unknown.len(), "dvUnknown[]")?;
            let mut seed_m = Measurement::zeros();
            let mut seed_s = Measurement::zeros();
            for (&vr, &dv) in knowns.iter().zip(dv_known) {
                let v = Self::lookup(f, vr, ScalarKind::Real)?;
                let Binding::Input {
                    side,
                    signal,
                    index,
                } = v.binding
                else {
                    return Err(FmuError::DerivativeArgument {
                        function: f,
                        vr,
                        name: static_name(v),
                        role: "a known",
                        reason: "the knowns must be inputs",
                    });
                };
                if !dv.is_finite() {
                    return Err(FmuError::NonFiniteValue {
                        function: f,
                        vr,
                        name: static_name(v),
                        value: dv,
                    });
                }
                let seed = match side {
                    Side::Master => &mut seed_m,
                    Side::Slave => &mut seed_s,
                };
                measurement_field(seed, signal)[index] += dv;
            }
            for &vr in unknowns {
                let v = Self::lookup(f, vr, ScalarKind::Real)?;
                if !matches!(v.binding, Binding::Output { .. } | Binding::Calculated(_)) {
                    return Err(FmuError::DerivativeArgument {
                        function: f,
                        vr,
                        name: static_name(v),
                        role: "an unknown",
                        reason: "the unknowns must be outputs or calculated parameters",
                    });
                }
            }
            let state = me.controller_state();
            let delta = directional::output_derivative(
                me.built(f)?,
                &state,
                !me.s.initialized,
                &me.s.master,
                &me.s.slave,
                &seed_m,
                &seed_s,
            )
            .map_err(|source| FmuError::Controller {
                function: f,
                source,
            })?;
            for (&vr, out) in unknowns.iter().zip(dv_unknown.iter_mut()) {
                *out = match modeldesc::by_vr(vr).map(|v| v.binding) {
                    Some(Binding::Output { signal, index }) => signal.value(&delta)[index],
                    // Calculated parameters depend on gains only.
                    _ => 0.0,
                };
            }
            Ok(())
        })
    }

    /// `fmi2GetFMUstate`: a copy of everything that defines the instance.
    pub fn snapshot(&self) -> Result<Snapshot, FmuError> {
        self.enter(Function::GetFmuState)?;
        Ok(self.s)
    }

    /// `fmi2SetFMUstate`: restores a snapshot, including its life-cycle state (this is how a
    /// master recovers from `error`).
    pub fn restore(&mut self, snapshot: &Snapshot) -> Result<(), FmuError> {
        self.call(Function::SetFmuState, |me| {
            me.s = *snapshot;
            me.controller = me.s.params.build();
            me.evaluation = None;
            Ok(())
        })
    }

    /// The raw snapshot without a call-sequence check (for the C layer's serialization, which
    /// checks the sequence itself).
    pub fn snapshot_unchecked(&self) -> Snapshot {
        self.s
    }
}

/// Rejects value arrays whose length differs from the value-reference array's (the C layer
/// always passes equal lengths; the safe API checks instead of silently truncating).
fn same_len(
    function: Function,
    vrs: usize,
    values: usize,
    argument: &'static str,
) -> Result<(), FmuError> {
    if vrs == values {
        Ok(())
    } else {
        Err(FmuError::InvalidArgument {
            function: function.name(),
            argument,
            reason: "length differs from the number of value references",
        })
    }
}

/// The variable's name as a `&'static str` (the table is a `static`, so its names live for
/// the whole program).
fn static_name(v: &'static Variable) -> &'static str {
    v.name.as_str()
}

/// Applies every start value of the table to `s`.
fn apply_start_values(s: &mut Snapshot) {
    for v in modeldesc::variables() {
        match v.start {
            Some(modeldesc::StartValue::Real(x)) => match v.binding {
                Binding::Input {
                    side,
                    signal,
                    index,
                } => input_mut(s, side, signal)[index] = x,
                other => {
                    write_real_parameter(&mut s.params, other, x);
                }
            },
            Some(modeldesc::StartValue::Boolean(b)) => write_boolean(&mut s.params, v.binding, b),
            None => {}
        }
    }
}

/// Rejects NaN and infinities and values outside the declared `[min, max]`.
fn check_value(function: Function, v: &'static Variable, value: f64) -> Result<(), FmuError> {
    if !value.is_finite() {
        return Err(FmuError::NonFiniteValue {
            function,
            vr: v.value_reference,
            name: static_name(v),
            value,
        });
    }
    let min = v.min.unwrap_or(f64::NEG_INFINITY);
    let max = v.max.unwrap_or(f64::INFINITY);
    if !(min..=max).contains(&value) {
        return Err(FmuError::OutOfRange {
            function,
            vr: v.value_reference,
            name: static_name(v),
            value,
            min,
            max,
        });
    }
    Ok(())
}

fn measurement_field(m: &mut Measurement<2>, signal: modeldesc::InputSignal) -> &mut Vector<2> {
    use modeldesc::InputSignal::*;
    match signal {
        Q => &mut m.q,
        Qd => &mut m.qd,
        X => &mut m.x,
        Xd => &mut m.xd,
        Xdd => &mut m.xdd,
        Force => &mut m.force,
    }
}

fn input_mut(s: &mut Snapshot, side: Side, signal: modeldesc::InputSignal) -> &mut Vector<2> {
    let m = match side {
        Side::Master => &mut s.master,
        Side::Slave => &mut s.slave,
    };
    measurement_field(m, signal)
}

fn input(s: &Snapshot, side: Side, signal: modeldesc::InputSignal) -> Vector<2> {
    use modeldesc::InputSignal::*;
    let m = match side {
        Side::Master => &s.master,
        Side::Slave => &s.slave,
    };
    match signal {
        Q => m.q,
        Qd => m.qd,
        X => m.x,
        Xd => m.xd,
        Xdd => m.xdd,
        Force => m.force,
    }
}

fn nominal_mut(p: &mut Parameters, side: Side) -> &mut TwoLinkParams {
    match side {
        Side::Master => &mut p.master_nominal,
        Side::Slave => &mut p.slave_nominal,
    }
}

fn filter_mut(p: &mut Parameters, id: FilterId) -> &mut f64 {
    match id {
        FilterId::Acceleration => &mut p.acceleration_cutoff_hz,
        FilterId::Force => &mut p.force_cutoff_hz,
    }
}

fn switch_mut(p: &mut Parameters, id: SwitchId) -> &mut bool {
    match id {
        SwitchId::ObserverEnabled => &mut p.switches.observer,
        SwitchId::AccelerationTerms => &mut p.switches.acceleration_terms,
        SwitchId::ViolationIsWarning => &mut p.violation_is_warning,
    }
}

/// The Real parameter field a binding names (`None` for inputs, outputs, calculated
/// parameters and Booleans).
fn real_parameter_mut(p: &mut Parameters, binding: Binding) -> Option<&mut f64> {
    Some(match binding {
        Binding::Gain { gain, row, col } => &mut gain.matrix_mut(&mut p.gains)[(row, col)],
        Binding::Gamma => &mut p.gains.gamma,
        Binding::Nominal { side, param } => param.value_mut(nominal_mut(p, side)),
        Binding::Gravity => &mut p.gravity,
        Binding::SingularityTolerance => &mut p.singularity_tolerance,
        Binding::FilterCutoff(id) => filter_mut(p, id),
        Binding::Input { .. }
        | Binding::Output { .. }
        | Binding::Switch(_)
        | Binding::Calculated(_) => return None,
    })
}

/// Writes a Real parameter; returns whether the binding was one.
fn write_real_parameter(p: &mut Parameters, binding: Binding, value: f64) -> bool {
    match real_parameter_mut(p, binding) {
        Some(field) => {
            *field = value;
            true
        }
        None => false,
    }
}

fn read_real_parameter(p: &Parameters, binding: Binding) -> f64 {
    let mut copy = *p;
    real_parameter_mut(&mut copy, binding).map_or(0.0, |v| *v)
}

fn write_boolean(p: &mut Parameters, binding: Binding, value: bool) {
    if let Binding::Switch(id) = binding {
        *switch_mut(p, id) = value;
    }
}

/// A Real calculated parameter from the theorem report.
fn calculated_real(
    function: Function,
    v: &'static Variable,
    r: &TheoremReport<2>,
    id: CalcId,
) -> Result<f64, FmuError> {
    let missing = |reason: &str| FmuError::Undefined {
        function,
        name: static_name(v),
        reason: reason.to_owned(),
    };
    match id {
        CalcId::Kv { row, col } => {
            r.kv.map(|m| m[(row, col)])
                .ok_or_else(|| missing("(Cmf^-1 + Csf^-1) or a force gain is singular"))
        }
        CalcId::Kp { row, col } => {
            r.kp.map(|m| m[(row, col)])
                .ok_or_else(|| missing("(Cmf^-1 + Csf^-1) or a force gain is singular"))
        }
        CalcId::Kappa1 => r.kappa1.ok_or_else(|| missing("Kv or Kp does not exist")),
        CalcId::Kappa2 => r.kappa2.ok_or_else(|| missing("Kv or Kp does not exist")),
        CalcId::RateBound => r
            .rate_bound
            .ok_or_else(|| missing("Kv or Kp does not exist")),
        CalcId::ConditionsHold => Err(FmuError::WrongType {
            function,
            vr: v.value_reference,
            name: static_name(v),
            expected: "Real",
            actual: "Boolean",
        }),
    }
}

/// The error that names why the parameters define no controller.
fn build_error(function: Function, e: BuildError) -> FmuError {
    match e {
        BuildError::Nominal { side, field, value } => FmuError::NominalParameter {
            side: side.as_str(),
            field,
            value,
        },
        BuildError::Controller(ControllerError::Gains(g)) => FmuError::Undefined {
            function,
            name: "Kv of (14)",
            reason: g.to_string(),
        },
        BuildError::Controller(source) => FmuError::Controller { function, source },
    }
}

#[cfg(test)]
mod tests;
