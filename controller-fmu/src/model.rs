//! The controller as an [`fmi2_export::Model`]: parameters, held inputs, controller state and
//! the cached evaluation of the laws, free of anything the layer decides (call sequence,
//! value references, settability, bounds, time).
//!
//! Outputs are computed from (state, inputs) with [`DobController::evaluate`] and the
//! evaluation is cached until anything is set or the state advances. They are therefore valid
//! right after `fmi2ExitInitializationMode` and reflect inputs set after a step (the laws
//! (4)–(5) have direct feedthrough of `x`, `x'`, `x''`, `fh`, `fe`). The evaluation is cached
//! in its two parts: the nominal models at the inputs ([`DobController::nominal_terms`], most
//! of its cost) until an input or parameter is set, the laws with the observer and filter
//! states ([`DobController::evaluate_with`]) until the state advances too. So the outputs
//! read after `fmi2DoStep` cost only the state-dependent part, and equal a full evaluation
//! bit for bit.
//!
//! **No output is ever non-finite.** A set of values that would make an output (or a
//! calculated parameter) NaN or infinite — `master.qd[1] = 1e300` overflows `N̂x`, which is
//! quadratic in `q'` — is refused and every variable keeps its value: each set evaluates the
//! laws once (cached for the next step and outputs, so a master that sets all inputs in one
//! call pays nothing extra). Values that leave the laws undefined (a singular pose) are
//! accepted as before and reported by `fmi2GetReal` / `fmi2DoStep`, naming the side and
//! `|sin q2|`.

use crate::binding::{Binding, CalcId, InputSignal, Side};
use crate::directional;
use crate::family::ControllerFamily;
use crate::family::ThreeLink;
use crate::family::TwoLink;
use crate::parameters::{BuildError, ControllerOf, Parameters};
use crate::state::Snapshot;
use crate::table::{Fast, Table};
use fmi2_export::fmu_state::LayerState;
use fmi2_export::{Environment, Log, Model, ModelError, State, Step};
use modeldesc::{ModelDescription, Start};
use teleop_core::{
    ControllerError, ControllerState, Evaluation, Measurement, NominalTerms, Output, TheoremReport,
    Vector,
};

/// One instance of the two-link controller model (the FMU `dob_teleop`).
pub type ControllerModel = DobModel<2, TwoLink>;

/// One instance of the three-link controller model (the FMU `dob_teleop_3link`).
pub type ThreeLinkModel = DobModel<3, ThreeLink>;

/// One instance of the controller model of arm family `F`.
#[derive(Debug, Clone)]
pub struct DobModel<const N: usize, F: ControllerFamily<N>> {
    table: &'static Table,
    s: Snapshot<N, F>,
    controller: Result<ControllerOf<N, F>, BuildError>,
    /// The input-dependent part of the laws at the held inputs and parameters (`None`: not
    /// computed yet, or the inputs define none).
    terms: Option<NominalTerms<N>>,
    /// The laws at the held inputs, parameters and controller state.
    evaluation: Option<Evaluation<N>>,
}

/// Every output vector of an evaluation, in `OutputSignal::ALL` order.
fn output_parts<const N: usize>(o: &Output<N>) -> [&Vector<N>; 9] {
    [
        &o.fm, &o.tau_m, &o.dhat_m, &o.fs, &o.tau_s, &o.dhat_s, &o.dx, &o.dxd, &o.df,
    ]
}

fn measurement_field<const N: usize>(
    m: &mut Measurement<N>,
    signal: InputSignal,
) -> &mut Vector<N> {
    match signal {
        InputSignal::Q => &mut m.q,
        InputSignal::Qd => &mut m.qd,
        InputSignal::X => &mut m.x,
        InputSignal::Xd => &mut m.xd,
        InputSignal::Xdd => &mut m.xdd,
        InputSignal::Force => &mut m.force,
    }
}

/// Output number `k` (`signal × N + component`).
#[inline]
fn output_value<const N: usize>(o: &Output<N>, k: u8) -> f64 {
    output_parts(o)[usize::from(k) / N][usize::from(k) % N]
}

/// Every output in the order of their value references, vector by vector (flattened, the
/// output number `k` indexes it).
#[inline]
fn flat_outputs<const N: usize>(o: &Output<N>) -> [[f64; N]; 9] {
    let mut out = [[0.0; N]; 9];
    for (chunk, part) in out.iter_mut().zip(output_parts(o)) {
        chunk.copy_from_slice(part.as_slice());
    }
    out
}

/// The error that names why the parameters define no controller.
fn build_error(e: BuildError) -> ModelError {
    match e {
        BuildError::Nominal {
            side,
            name,
            value,
            requirement,
        } => ModelError::new(format!(
            "nominal {} parameter {} = {value} is not {requirement}",
            side.name(),
            name.fmu_name()
        )),
        BuildError::Controller(ControllerError::Gains(g)) => ModelError::new(format!(
            "Kv of (14) does not exist for the current gains: {g}"
        )),
        BuildError::Controller(source) => ModelError::new(source.to_string()),
    }
}

fn controller_error(e: ControllerError) -> ModelError {
    ModelError::new(e.to_string())
}

impl<const N: usize, F: ControllerFamily<N>> Snapshot<N, F> {
    /// Applies every start value of the table.
    fn start_values(table: &Table) -> Self {
        let mut s = Self::zero();
        for (v, b) in table.description.variables().iter().zip(&table.bindings) {
            match (&v.start, *b) {
                (
                    Some(Start::Real(x)),
                    Binding::Input {
                        side,
                        signal,
                        index,
                    },
                ) => s.flat_inputs_mut()[Self::input_position(side, signal, index)] = *x,
                (Some(Start::Real(x)), other) => {
                    if let Some(f) = s.params.real_mut(other) {
                        *f = *x;
                    }
                }
                (Some(Start::Boolean(x)), Binding::Switch(id)) => *s.params.switch_mut(id) = *x,
                (Some(Start::Enumeration(x)), Binding::FilterForm) => {
                    s.params.digital_filters = *x == crate::table::FILTER_FORM_DIGITAL
                }
                _ => {}
            }
        }
        s
    }
}

impl<const N: usize, F: ControllerFamily<N>> DobModel<N, F> {
    /// A new instance with every variable at its start value.
    pub fn new() -> Self {
        let table: &'static Table = F::table();
        let s = Snapshot::start_values(table);
        Self {
            table,
            controller: s.params.build(),
            s,
            terms: None,
            evaluation: None,
        }
    }

    /// The parameters.
    pub fn parameters(&self) -> &Parameters<N, F> {
        &self.s.params
    }

    /// The held inputs `(master, slave)`.
    pub fn inputs(&self) -> (Measurement<N>, Measurement<N>) {
        self.s.measurements()
    }

    /// The controller's state (observer estimates and filters) as the outputs see it: before
    /// initialization is complete it follows the inputs (`ControllerState::initial`).
    pub fn controller_state(&self) -> ControllerState<N> {
        if self.s.initialized {
            self.s.state
        } else {
            let (m, s) = self.s.measurements();
            ControllerState::initial(&m, &s)
        }
    }

    /// The controller built from the parameters, or why there is none.
    pub fn controller(&self) -> Result<&ControllerOf<N, F>, BuildError> {
        self.controller.as_ref().map_err(|e| *e)
    }

    fn built(&self) -> Result<&ControllerOf<N, F>, ModelError> {
        self.controller.as_ref().map_err(|e| build_error(*e))
    }

    /// Forgets both cached parts of the evaluation (an input or parameter changed).
    #[inline]
    fn inputs_changed(&mut self) {
        self.terms = None;
        self.evaluation = None;
    }

    /// The cached evaluation of the laws at the current state and inputs; the nominal terms
    /// are reused when only the state moved since they were computed.
    fn evaluation(&mut self) -> Result<&Evaluation<N>, ModelError> {
        if self.evaluation.is_none() {
            let c = self.controller.as_ref().map_err(|e| build_error(*e))?;
            if self.terms.is_none() {
                self.terms = Some(nominal_terms(&self.s, c).map_err(controller_error)?);
            }
            let Some(terms) = self.terms.as_ref() else {
                return Err(ModelError::fatal("nominal terms cache lost"));
            };
            self.evaluation = Some(evaluate_with(&self.s, c, terms));
        }
        // Just filled if it was empty.
        self.evaluation
            .as_ref()
            .ok_or_else(|| ModelError::fatal("evaluation cache lost"))
    }

    /// The full evaluation of the laws at the current state and inputs (what the outputs are
    /// read from).
    pub fn evaluate(&mut self) -> Result<Evaluation<N>, ModelError> {
        self.evaluation().copied()
    }

    /// Theorem 1–2 conditions for the current gains, with the violation policy applied.
    fn check_gains(&self, log: &mut Log) -> Result<(), ModelError> {
        let report = self.built()?.report();
        let Some(c) = report.first_failure() else {
            return Ok(());
        };
        let margin = c
            .margin
            .map_or_else(|| "does not exist".to_owned(), |m| format!("{m}"));
        let text = format!(
            "gains violate condition {} ({}): {} = {margin}; set theorem.violationIsWarning = \
             true to accept them with a warning",
            c.id, c.statement, c.margin_of
        );
        if self.s.params.violation_is_warning {
            log.warning(format_args!(
                "{text} (accepted: theorem.violationIsWarning = true)"
            ));
            Ok(())
        } else {
            Err(ModelError::new(text))
        }
    }

    /// Evaluates the laws after a set; `Err` names the first non-finite output or calculated
    /// parameter. Laws that cannot be evaluated (no controller, a singular pose) are not an
    /// error here: they are reported where the outputs are needed, as before.
    fn validate(&mut self, params_changed: bool) -> Result<(), String> {
        self.inputs_changed();
        let vars = self.table.description.variables();
        if params_changed {
            let r = TheoremReport::new(&self.s.params.gains);
            for (v, b) in vars.iter().zip(&self.table.bindings) {
                if let Binding::Calculated(id) = *b
                    && let Some(x) = calculated(&r, id)
                    && !x.is_finite()
                {
                    return Err(format!("{} = {}", v.name, fmi2_export::values::show(x)));
                }
            }
        }
        let Ok(c) = self.controller.as_ref() else {
            return Ok(());
        };
        let Ok(terms) = nominal_terms(&self.s, c) else {
            return Ok(());
        };
        let ev = evaluate_with(&self.s, c, &terms);
        let finite = output_parts(&ev.output)
            .iter()
            .all(|p| p.iter().all(|x| x.is_finite()));
        if finite {
            self.terms = Some(terms);
            self.evaluation = Some(ev);
            return Ok(());
        }
        for (v, f) in vars.iter().zip(&self.table.fast) {
            if let Fast::Output(k) = *f {
                let x = output_value(&ev.output, k);
                if !x.is_finite() {
                    return Err(format!("{} = {}", v.name, fmi2_export::values::show(x)));
                }
            }
        }
        Ok(())
    }

    /// The values of a refused set, for its message (at most four named).
    fn listed(&self, vars: &[usize], values: &[String]) -> String {
        let names = self.table.description.variables();
        let mut items: Vec<String> = vars
            .iter()
            .zip(values)
            .take(4)
            .map(|(&i, v)| format!("{} = {v}", names[i].name))
            .collect();
        if vars.len() > 4 {
            items.push(format!("and {} more", vars.len() - 4));
        }
        items.join(", ")
    }
}

/// The input-dependent part of the laws at the held inputs of `s`.
#[inline]
fn nominal_terms<const N: usize, F: ControllerFamily<N>>(
    s: &Snapshot<N, F>,
    c: &ControllerOf<N, F>,
) -> Result<NominalTerms<N>, ControllerError> {
    let (m, sl) = s.measurements();
    c.nominal_terms(&m, &sl)
}

/// The laws with `terms` (of the held inputs) at the controller state the outputs see: before
/// initialization is complete, the filters follow the inputs (`ControllerState::initial`).
#[inline]
fn evaluate_with<const N: usize, F: ControllerFamily<N>>(
    s: &Snapshot<N, F>,
    c: &ControllerOf<N, F>,
    terms: &NominalTerms<N>,
) -> Evaluation<N> {
    if s.initialized {
        c.evaluate_with(terms, &s.state)
    } else {
        c.evaluate_with(
            terms,
            &ControllerState::initial(terms.master(), terms.slave()),
        )
    }
}

impl<const N: usize, F: ControllerFamily<N>> Default for DobModel<N, F> {
    fn default() -> Self {
        Self::new()
    }
}

/// A Real calculated parameter from the theorem report (`None` if it does not exist).
fn calculated<const N: usize>(r: &TheoremReport<N>, id: CalcId) -> Option<f64> {
    match id {
        CalcId::Kv { row, col } => r.kv.map(|m| m[(row, col)]),
        CalcId::Kp { row, col } => r.kp.map(|m| m[(row, col)]),
        CalcId::Kappa1 => r.kappa1,
        CalcId::Kappa2 => r.kappa2,
        CalcId::RateBound => r.rate_bound,
        CalcId::ConditionsHold => None,
    }
}

impl<const N: usize, F: ControllerFamily<N>> Model for DobModel<N, F> {
    type State = Snapshot<N, F>;

    /// 2: the filter form and sample period joined the payload.
    const STATE_VERSION: u16 = 2;

    fn description() -> &'static ModelDescription {
        &F::table().description
    }

    fn instantiate(_env: &Environment) -> Result<Self, ModelError> {
        Ok(Self::new())
    }

    /// Checks that the controller exists (`Kv` of (14), nominal models, filters) and the
    /// conditions of Theorems 1–2, then starts the observers at zero and the filters at the
    /// current inputs. A violated theorem condition is an error, or a warning when
    /// `theorem.violationIsWarning` is true; a missing `Kv` is always an error.
    fn exit_initialization_mode(&mut self, log: &mut Log) -> Result<(), ModelError> {
        self.check_gains(log)?;
        let (m, s) = self.s.measurements();
        self.s.state = ControllerState::initial(&m, &s);
        self.s.initialized = true;
        self.s.gains_changed = false;
        self.evaluation = None;
        Ok(())
    }

    /// Advances the observers and filters exactly over the step with the inputs held
    /// ([`DobController::advance`]). After a tunable parameter changed, the theorem
    /// conditions are checked again with the same policy as at initialization.
    fn do_step(&mut self, step: &Step, log: &mut Log) -> Result<(), ModelError> {
        if self.s.gains_changed {
            self.check_gains(log)?;
            self.s.gains_changed = false;
        }
        self.evaluation()?;
        let (Some(ev), Ok(c)) = (self.evaluation.as_ref(), self.controller.as_ref()) else {
            return Err(ModelError::fatal("evaluation cache lost"));
        };
        let (m, s) = self.s.measurements();
        let next = c
            .advance(&self.s.state, &m, &s, ev, step.size)
            .map_err(controller_error)?;
        if next
            .parts()
            .iter()
            .any(|p| p.iter().any(|x| !x.is_finite()))
        {
            return Err(ModelError::new(
                "the observer or filter state would become non-finite; state unchanged",
            ));
        }
        self.s.state = next;
        self.evaluation = None;
        Ok(())
    }

    fn get_real(
        &mut self,
        vars: &[usize],
        values: &mut [f64],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        let table = self.table;
        // The outputs in value-reference order, evaluated at the first output asked for.
        let mut outputs: Option<[[f64; N]; 9]> = None;
        let mut report: Option<TheoremReport<N>> = None;
        for (&i, out) in vars.iter().zip(values.iter_mut()) {
            *out = match table.fast[i] {
                Fast::Input(k) => self.s.flat_inputs()[usize::from(k)],
                Fast::Output(k) => {
                    if outputs.is_none() {
                        outputs = Some(flat_outputs(&self.evaluation()?.output));
                    }
                    outputs
                        .as_ref()
                        .map_or(0.0, |o| o.as_flattened()[usize::from(k)])
                }
                Fast::Other => match table.bindings[i] {
                    Binding::Calculated(id) => {
                        let r =
                            report.get_or_insert_with(|| TheoremReport::new(&self.s.params.gains));
                        calculated(r, id).ok_or_else(|| {
                            let name = &table.description.variables()[i].name;
                            let reason = match id {
                                CalcId::Kv { .. } | CalcId::Kp { .. } => {
                                    "(Cmf^-1 + Csf^-1) or a force gain is singular"
                                }
                                _ => "Kv or Kp does not exist",
                            };
                            ModelError::new(format!(
                                "{name} does not exist for the current gains: {reason}"
                            ))
                        })?
                    }
                    other => self.s.params.real(other).unwrap_or(0.0),
                },
            };
        }
        Ok(())
    }

    fn set_real(
        &mut self,
        vars: &[usize],
        values: &[f64],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        let table = self.table;
        // The step path sets inputs only: keep just those for a rollback, and the rest the
        // first time a parameter is met.
        let inputs_before = self.s.inputs;
        let mut all_before = None;
        for (&i, &x) in vars.iter().zip(values) {
            match table.fast[i] {
                Fast::Input(k) => self.s.flat_inputs_mut()[usize::from(k)] = x,
                _ => {
                    if all_before.is_none() {
                        all_before = Some((self.s, self.controller.clone()));
                    }
                    if let Some(f) = self.s.params.real_mut(table.bindings[i]) {
                        *f = x;
                    }
                }
            }
        }
        let params_changed = all_before.is_some();
        if params_changed {
            self.controller = self.s.params.build();
            // Tunable changes after initialization are re-checked at the next step.
            self.s.gains_changed |= self.s.initialized;
        }
        if let Err(culprit) = self.validate(params_changed) {
            if let Some((s, c)) = all_before {
                (self.s, self.controller) = (s, c);
            }
            self.s.inputs = inputs_before;
            self.inputs_changed();
            let shown: Vec<String> = values
                .iter()
                .map(|&v| fmi2_export::values::show(v))
                .collect();
            return Err(ModelError::new(format!(
                "{} would make {culprit}: refused, every variable keeps its value",
                self.listed(vars, &shown)
            )));
        }
        Ok(())
    }

    fn get_boolean(
        &mut self,
        vars: &[usize],
        values: &mut [bool],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        for (&i, out) in vars.iter().zip(values.iter_mut()) {
            *out = match self.table.bindings[i] {
                Binding::Switch(id) => *self.s.params.switch_mut(id),
                Binding::Calculated(CalcId::ConditionsHold) => {
                    TheoremReport::new(&self.s.params.gains).all_hold()
                }
                other => {
                    return Err(ModelError::fatal(format!(
                        "{other:?} is not a Boolean binding"
                    )));
                }
            };
        }
        Ok(())
    }

    fn get_integer(
        &mut self,
        vars: &[usize],
        values: &mut [i32],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        for (&i, out) in vars.iter().zip(values.iter_mut()) {
            *out = match self.table.bindings[i] {
                Binding::FilterForm if self.s.params.digital_filters => {
                    crate::table::FILTER_FORM_DIGITAL
                }
                Binding::FilterForm => crate::table::FILTER_FORM_ZOH_STATE,
                other => {
                    return Err(ModelError::fatal(format!(
                        "{other:?} is not an Integer binding"
                    )));
                }
            };
        }
        Ok(())
    }

    /// `filter.form` (fixed: before initialization only, checked by the layer, which also
    /// refuses a value that is not an item).
    fn set_integer(
        &mut self,
        vars: &[usize],
        values: &[i32],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        for (&i, &v) in vars.iter().zip(values) {
            if let Binding::FilterForm = self.table.bindings[i] {
                self.s.params.digital_filters = v == crate::table::FILTER_FORM_DIGITAL;
            }
        }
        self.controller = self.s.params.build();
        self.evaluation = None;
        Ok(())
    }

    fn set_boolean(
        &mut self,
        vars: &[usize],
        values: &[bool],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        let before = (self.s, self.controller.clone());
        for (&i, &b) in vars.iter().zip(values) {
            if let Binding::Switch(id) = self.table.bindings[i] {
                *self.s.params.switch_mut(id) = b;
            }
        }
        self.controller = self.s.params.build();
        self.s.gains_changed |= self.s.initialized;
        if let Err(culprit) = self.validate(true) {
            (self.s, self.controller) = before;
            self.inputs_changed();
            let shown: Vec<String> = values.iter().map(|v| v.to_string()).collect();
            return Err(ModelError::new(format!(
                "{} would make {culprit}: refused, every variable keeps its value",
                self.listed(vars, &shown)
            )));
        }
        Ok(())
    }

    /// `J dv_known` with `J = ∂outputs/∂inputs` at the current state and inputs
    /// ([`crate::directional`]); calculated parameters depend on gains only (zero).
    fn directional_derivative(
        &mut self,
        unknowns: &[usize],
        knowns: &[usize],
        seed: &[f64],
        out: &mut [f64],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        let bindings = &self.table.bindings;
        let mut seed_m = Measurement::zeros();
        let mut seed_s = Measurement::zeros();
        for (&i, &dv) in knowns.iter().zip(seed) {
            if let Binding::Input {
                side,
                signal,
                index,
            } = bindings[i]
            {
                let m = match side {
                    Side::Master => &mut seed_m,
                    Side::Slave => &mut seed_s,
                };
                measurement_field(m, signal)[index] += dv;
            }
        }
        let state = self.controller_state();
        let (m, s) = self.s.measurements();
        let delta = directional::output_derivative::<N, F>(
            self.built()?,
            &state,
            !self.s.initialized,
            &m,
            &s,
            &seed_m,
            &seed_s,
        )
        .map_err(controller_error)?;
        for (&i, o) in unknowns.iter().zip(out.iter_mut()) {
            *o = match bindings[i] {
                Binding::Output { signal, index } => signal.value(&delta)[index],
                _ => 0.0,
            };
        }
        Ok(())
    }

    fn get_state(&mut self) -> Result<Snapshot<N, F>, ModelError> {
        Ok(self.s)
    }

    fn set_state(&mut self, state: &Snapshot<N, F>, _log: &mut Log) -> Result<(), ModelError> {
        self.s = *state;
        self.controller = self.s.params.build();
        self.inputs_changed();
        Ok(())
    }

    fn encode_state(state: &Snapshot<N, F>, out: &mut Vec<u8>) {
        state.encode(out);
    }

    fn decode_state(
        bytes: &[u8],
        layer: &LayerState,
        log: &mut Log,
    ) -> Result<Snapshot<N, F>, ModelError> {
        let s = Snapshot::<N, F>::decode(bytes).map_err(ModelError::new)?;
        validate_snapshot(F::table(), &s, layer, log)?;
        Ok(s)
    }
}

/// A decoded state is checked like the values of the setters: every Real input and
/// parameter finite and within its declared bounds, the controller state finite, a
/// controller that exists once initialization is complete, and outputs that are finite. Its
/// `initialized` flag must match the life cycle `layer` restores (set exactly after
/// initialization), and a state past initialization passes the theorem check of
/// `fmi2ExitInitializationMode` again, with its policy: a state that could step with gains
/// initialization refuses is refused.
fn validate_snapshot<const N: usize, F: ControllerFamily<N>>(
    table: &'static Table,
    s: &Snapshot<N, F>,
    layer: &LayerState,
    log: &mut Log,
) -> Result<(), ModelError> {
    // `error` may be entered from any state, so either value of the flag is possible there.
    let past_initialization = matches!(
        layer.lifecycle,
        State::StepComplete | State::StepFailed | State::Terminated
    );
    let before_initialization = matches!(
        layer.lifecycle,
        State::Instantiated | State::InitializationMode
    );
    if (past_initialization && !s.initialized) || (before_initialization && s.initialized) {
        return Err(ModelError::new(format!(
            "its life cycle {} contradicts its initialized flag ({}): the flag is set exactly \
             by fmi2ExitInitializationMode",
            layer.lifecycle, s.initialized
        )));
    }
    for (v, b) in table.description.variables().iter().zip(&table.bindings) {
        let value = match *b {
            Binding::Input {
                side,
                signal,
                index,
            } => s.flat_inputs()[Snapshot::<N, F>::input_position(side, signal, index)],
            Binding::Switch(_) | Binding::Output { .. } | Binding::Calculated(_) => continue,
            other => match s.params.real(other) {
                Some(x) => x,
                None => continue,
            },
        };
        fmi2_export::values::check_real(v, value).map_err(ModelError::new)?;
    }
    if s.state
        .parts()
        .iter()
        .any(|p| p.iter().any(|x| !x.is_finite()))
    {
        return Err(ModelError::new(
            "the observer or filter state is not finite",
        ));
    }
    let controller = s.params.build();
    if s.initialized
        && let Err(e) = controller
    {
        return Err(ModelError::new(format!(
            "it is initialized, but its parameters define no controller: {}",
            build_error(e)
        )));
    }
    let mut model = DobModel::<N, F> {
        table,
        s: *s,
        controller,
        terms: None,
        evaluation: None,
    };
    if let Err(culprit) = model.validate(true) {
        return Err(ModelError::new(format!("its values would make {culprit}")));
    }
    if past_initialization {
        model.check_gains(log)?;
    }
    Ok(())
}
