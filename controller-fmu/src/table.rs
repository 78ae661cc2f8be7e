//! The controller FMU's variable table, built once: every variable's FMI attributes (for
//! `modeldesc`) and its [`Binding`] (for the model), in value-reference order, plus the model's
//! identity, capabilities, units and `<ModelStructure>` ([`crate::structure`]).
//!
//! Value references are dense within groups and globally unique (one numbering space for
//! Real and Boolean, so a getter of the wrong type can name the mistake):
//!
//! | group                  | first vr               | layout                                     |
//! |------------------------|------------------------|--------------------------------------------|
//! | inputs                 | [`INPUT_VR_BASE`]      | side × 6 N + signal × N + component        |
//! | outputs                | [`OUTPUT_VR_BASE`]     | signal × N + component                     |
//! | parameters             | [`PARAMETER_VR_BASE`]  | gains (8 × N², row-major), γ, nominal, ... |
//! | calculated parameters  | [`CALCULATED_VR_BASE`] | Kv, Kp (row-major), κ1, κ2, rate, holds    |
//!
//! with `N` the number of joints ([`DIM`] = 2 for the two-link FMU, 3 for the three-link
//! one). `ModelVariables` lists the variables in this order, so the 1-based FMI index of a
//! variable is its position plus one. One generator, [`build_table`], loops over `0..N` for
//! every vector and matrix; the nominal arm parameters (`m1, m2, l1, l2` for two links,
//! `link[i].mass, link[i].length, link[i].com, link[i].inertia` for planar links), the
//! the identity and the start values come from the family (`teleop_sim::family::ArmFamily`,
//! with the FMU's text from [`ControllerFamily`]). Task coordinates that are
//! angles (`φ` of the three-link arm) get angular units: `rad` for positions, `N.m` for their
//! forces, and the matching units of the gain entries that couple them.

use crate::binding::{
    Binding, CalcId, FilterId, GainId, InputSignal, OutputSignal, Side, SwitchId,
};
use crate::family::{ControllerFamily, TwoLink, initial_q, initial_x};
use crate::structure;
use modeldesc::{
    Causality, CoSimulationCapabilities, DefaultExperiment, Identity, Initial, ModelDescription,
    NamingConvention, ScalarType, Spec, Start, UnitDefinition, Variability, Variable,
};
use std::sync::LazyLock;
use teleop_sim::arm_model::ArmParameters;

/// First value reference of the inputs.
pub const INPUT_VR_BASE: u32 = 0;
/// First value reference of the outputs.
pub const OUTPUT_VR_BASE: u32 = 100;
/// First value reference of the parameters.
pub const PARAMETER_VR_BASE: u32 = 200;
/// First value reference of the calculated parameters.
pub const CALCULATED_VR_BASE: u32 = 400;

/// The enumeration type of `filter.form`.
pub const FILTER_FORM_TYPE: &str = "FilterForm";
/// `filter.form = zoh_state`.
pub const FILTER_FORM_ZOH_STATE: i32 = 1;
/// `filter.form = digital`.
pub const FILTER_FORM_DIGITAL: i32 = 2;

/// Number of joints and of Cartesian axes of the two-link FMU.
pub const DIM: usize = 2;

/// `modelName` of the two-link FMU.
pub const MODEL_NAME: &str = <TwoLink as ControllerFamily<2>>::MODEL_NAME;

/// Gravitational acceleration of the nominal models (m/s²): the start value of `gravity`.
pub const GRAVITY: f64 = 9.81;

/// The capabilities of this FMU.
pub const CAPABILITIES: CoSimulationCapabilities = CoSimulationCapabilities {
    needs_execution_tool: false,
    can_handle_variable_communication_step_size: true,
    can_interpolate_inputs: false,
    max_output_derivative_order: 0,
    can_run_asynchronuously: false,
    can_be_instantiated_only_once_per_process: false,
    can_not_use_memory_management_functions: true,
    can_get_and_set_fmu_state: true,
    can_serialize_fmu_state: true,
    provides_directional_derivative: true,
};

/// The default experiment: 10 s at a 1 ms communication step.
pub const DEFAULT_EXPERIMENT: DefaultExperiment = DefaultExperiment {
    start_time: 0.0,
    stop_time: 10.0,
    step_size: 1e-3,
};

/// The step path's view of a binding: inputs and outputs as positions in the flat order of
/// their value references (one byte), everything else through [`Table::bindings`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fast {
    /// Input number `k` (`side × 6 N + signal × N + component`).
    Input(u8),
    /// Output number `k` (`signal × N + component`).
    Output(u8),
    /// A parameter or calculated parameter.
    Other,
}

/// The checked description and the bindings, index for index.
#[derive(Debug)]
pub struct Table {
    /// The model description (variables in value-reference order).
    pub description: ModelDescription,
    /// `bindings[i]` is what `description.variables()[i]` means.
    pub bindings: Vec<Binding>,
    /// `fast[i]` is the step path's view of `bindings[i]`.
    pub fast: Vec<Fast>,
}

/// The two-link FMU's table, built and checked on first use.
pub static TABLE: LazyLock<Table> = LazyLock::new(build_table::<2, TwoLink>);

impl Table {
    /// The variable named `name` (linear search: for tools and tests, not the step path).
    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.description.by_name(name)
    }

    /// The binding of the variable named `name`.
    pub fn binding(&self, name: &str) -> Option<Binding> {
        let i = self
            .description
            .index_of(self.by_name(name)?.value_reference)?;
        self.bindings.get(i).copied()
    }
}

/// Builds and checks the variable table of family `F` (panics if the generated description
/// is invalid: a programming error, caught by every test that loads the table).
pub fn build_table<const N: usize, F: ControllerFamily<N>>() -> Table {
    let (variables, bindings): (Vec<Variable>, Vec<Binding>) = build::<N, F>().into_iter().unzip();
    let structure = structure::model_structure(&variables, &bindings);
    let spec = Spec {
        identity: Identity {
            model_name: F::MODEL_NAME.into(),
            model_identifier: F::controller_identifier(),
            description: F::DESCRIPTION.into(),
            version: env!("CARGO_PKG_VERSION").into(),
            generation_tool: "teleop modeldesc".into(),
        },
        naming: NamingConvention::Structured,
        capabilities: CAPABILITIES,
        units: units((0..N).any(F::is_angle)),
        enumerations: vec![modeldesc::EnumerationType {
            name: FILTER_FORM_TYPE.into(),
            description: "Discrete form of the first-order low-pass filters".into(),
            items: vec![
                modeldesc::EnumerationItem {
                    name: "zoh_state".into(),
                    value: FILTER_FORM_ZOH_STATE,
                    description: "The continuous filter's state, advanced exactly over each step"
                        .into(),
                },
                modeldesc::EnumerationItem {
                    name: "digital".into(),
                    value: FILTER_FORM_DIGITAL,
                    description: "The digital low-pass including the current sample (alpha)".into(),
                },
            ],
        }],
        log_categories: fmi2_export::logging::categories(),
        default_experiment: Some(DEFAULT_EXPERIMENT),
        variables,
        structure,
    };
    let description = ModelDescription::new(spec)
        .unwrap_or_else(|e| panic!("the controller's variable table is invalid: {e}"));
    let fast = bindings
        .iter()
        .zip(description.variables())
        .map(|(b, v)| match b {
            Binding::Input { .. } => Fast::Input((v.value_reference - INPUT_VR_BASE) as u8),
            Binding::Output { .. } => Fast::Output((v.value_reference - OUTPUT_VR_BASE) as u8),
            _ => Fast::Other,
        })
        .collect();
    Table {
        description,
        bindings,
        fast,
    }
}

/// The two-link controller FMU's model description.
pub fn description() -> &'static ModelDescription {
    &TABLE.description
}

/// The variable named `name` (linear search: for tools and tests, not the step path).
pub fn by_name(name: &str) -> Option<&'static Variable> {
    TABLE.description.by_name(name)
}

/// The value reference of component `index` (0-based) of input `signal` of `side` in the
/// two-link FMU.
pub fn input_vr(side: Side, signal: InputSignal, index: usize) -> u32 {
    input_vr_of(DIM, side, signal, index)
}

/// The value reference of component `index` (0-based) of output `signal` in the two-link FMU.
pub fn output_vr(signal: OutputSignal, index: usize) -> u32 {
    output_vr_of(DIM, signal, index)
}

/// The name of component `index` (0-based) of input `signal` of `side`: `master.q[1]`,
/// `slave.fe[2]` (the table's).
pub fn input_name_of(side: Side, signal: InputSignal, index: usize) -> String {
    format!(
        "{}.{}[{}]",
        side.name(),
        input_name(side, signal),
        index + 1
    )
}

/// The name of component `index` (0-based) of output `signal`: `master.f[1]` (the table's).
pub fn output_name_of(signal: OutputSignal, index: usize) -> String {
    format!("{}[{}]", output_meta(signal).0, index + 1)
}

/// Every input of an FMU of `dim` joints, in value-reference order: per side `q`, `qd`, `x`,
/// `xd`, `xdd` and the measured force (`fh` on the master, `fe` on the slave).
pub fn input_names(dim: usize) -> Vec<String> {
    let mut out = Vec::with_capacity(2 * InputSignal::ALL.len() * dim);
    for side in Side::ALL {
        for signal in InputSignal::ALL {
            out.extend((0..dim).map(|index| input_name_of(side, signal, index)));
        }
    }
    out
}

/// The outputs `signals` of an FMU of `dim` joints, each with its `dim` components, in the
/// order given.
pub fn output_names(dim: usize, signals: &[OutputSignal]) -> Vec<String> {
    signals
        .iter()
        .flat_map(|&signal| (0..dim).map(move |index| output_name_of(signal, index)))
        .collect()
}

/// [`input_vr`] for an FMU of `dim` joints.
pub fn input_vr_of(dim: usize, side: Side, signal: InputSignal, index: usize) -> u32 {
    let side = Side::ALL.iter().position(|s| *s == side).unwrap_or(0);
    let signal = InputSignal::ALL
        .iter()
        .position(|s| *s == signal)
        .unwrap_or(0);
    INPUT_VR_BASE + (side * InputSignal::ALL.len() * dim + signal * dim + index) as u32
}

/// [`output_vr`] for an FMU of `dim` joints.
pub fn output_vr_of(dim: usize, signal: OutputSignal, index: usize) -> u32 {
    let signal = OutputSignal::ALL
        .iter()
        .position(|s| *s == signal)
        .unwrap_or(0);
    OUTPUT_VR_BASE + (signal * dim + index) as u32
}

/// Every unit the variables use (`N = kg m s^-2`, `Hz = s^-1`, `1` dimensionless), and with
/// an angular task coordinate those of its entries (`rad` is dimensionless in SI, so an entry
/// coupling a length to an angle has the unit of the length).
fn units(angular: bool) -> Vec<UnitDefinition> {
    let u = UnitDefinition::mechanical;
    let mut out = vec![
        u("rad", 0, 0, 0, 1),
        u("rad/s", 0, 0, -1, 1),
        u("m", 0, 1, 0, 0),
        u("m/s", 0, 1, -1, 0),
        u("m/s2", 0, 1, -2, 0),
        u("N", 1, 1, -2, 0),
        u("N.m", 1, 2, -2, 0),
        u("kg", 1, 0, 0, 0),
        u("1/kg", -1, 0, 0, 0),
        u("Hz", 0, 0, -1, 0),
        u("1/s", 0, 0, -1, 0),
        u("1/s2", 0, 0, -2, 0),
        u("s", 0, 0, 1, 0),
        u("1", 0, 0, 0, 0),
    ];
    if angular {
        out.extend([
            u("rad/s2", 0, 0, -2, 1),
            u("kg.m2", 1, 2, 0, 0),
            u("1/(m.s)", 0, -1, -1, 0),
            u("1/(m.s2)", 0, -1, -2, 0),
            u("1/(kg.m)", -1, -1, 0, 0),
            u("1/(kg.m2)", -1, -2, 0, 0),
        ]);
    }
    out
}

/// Whether task coordinate `index` of family `F` is linear (m) or angular (rad).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Axis {
    Linear,
    Angular,
}

fn axis<const N: usize, F: ControllerFamily<N>>(index: usize) -> Axis {
    if F::is_angle(index) {
        Axis::Angular
    } else {
        Axis::Linear
    }
}

/// The unit of a task-space signal (`m`, `m/s`, `m/s2` or `N`) on an angular axis.
fn angular_unit(linear: &'static str) -> &'static str {
    match linear {
        "m" => "rad",
        "m/s" => "rad/s",
        "m/s2" => "rad/s2",
        "N" => "N.m",
        other => other,
    }
}

/// The unit of entry `(row, col)` of a gain whose diagonal entries have `unit`, mapping the
/// column's quantity onto the row's: `Kmv`-like gains map motion to motion (`[x_row] /
/// [x_col]`), `Lm`-like force to force (`[f_row] / [f_col]`), `Cmf`-like force to motion.
fn gain_entry_unit(gain: GainId, unit: &'static str, row: Axis, col: Axis) -> &'static str {
    use Axis::*;
    use GainId::*;
    match (gain, row, col) {
        (_, Linear, Linear) => unit,
        (Cmf | Csf, Angular, Angular) => "1/(kg.m2)",
        (Cmf | Csf, _, _) => "1/(kg.m)",
        (_, Angular, Angular) => unit,
        // motion: m / rad = m; force: N / N.m = 1/m.
        (Kmv | Ksv, Linear, Angular) | (Lm | Ls, Angular, Linear) => "m/s",
        (Kmv | Ksv, Angular, Linear) | (Lm | Ls, Linear, Angular) => "1/(m.s)",
        (Kmp | Ksp, Linear, Angular) => "m/s2",
        (Kmp | Ksp, Angular, Linear) => "1/(m.s2)",
    }
}

fn input_description(side: Side, signal: InputSignal) -> (&'static str, &'static str) {
    use InputSignal::*;
    match (side, signal) {
        (Side::Master, Q) => ("rad", "Measured master joint position"),
        (Side::Master, Qd) => ("rad/s", "Measured master joint velocity"),
        (Side::Master, X) => ("m", "Measured master end-effector position (base frame)"),
        (Side::Master, Xd) => ("m/s", "Measured master end-effector velocity"),
        (Side::Master, Xdd) => ("m/s2", "Measured master end-effector acceleration"),
        (Side::Master, Force) => ("N", "Hand force fh measured on the master"),
        (Side::Slave, Q) => ("rad", "Measured slave joint position"),
        (Side::Slave, Qd) => ("rad/s", "Measured slave joint velocity"),
        (Side::Slave, X) => ("m", "Measured slave end-effector position (base frame)"),
        (Side::Slave, Xd) => ("m/s", "Measured slave end-effector velocity"),
        (Side::Slave, Xdd) => ("m/s2", "Measured slave end-effector acceleration"),
        (Side::Slave, Force) => ("N", "Environment force fe measured on the slave"),
    }
}

fn input_name(side: Side, signal: InputSignal) -> &'static str {
    use InputSignal::*;
    match (side, signal) {
        (_, Q) => "q",
        (_, Qd) => "qd",
        (_, X) => "x",
        (_, Xd) => "xd",
        (_, Xdd) => "xdd",
        (Side::Master, Force) => "fh",
        (Side::Slave, Force) => "fe",
    }
}

/// Start value of an input: the family's initial pose at rest, no force
/// (docs/src/paper/departures.md, item 5).
fn input_start<const N: usize, F: ControllerFamily<N>>(
    side: Side,
    signal: InputSignal,
    index: usize,
) -> f64 {
    match signal {
        InputSignal::Q => initial_q::<N, F>(side)[index],
        InputSignal::X => initial_x::<N, F>(side)[index],
        InputSignal::Qd | InputSignal::Xd | InputSignal::Xdd | InputSignal::Force => 0.0,
    }
}

fn output_meta(signal: OutputSignal) -> (&'static str, &'static str, &'static str) {
    use OutputSignal::*;
    match signal {
        Fm => ("master.f", "N", "Master Cartesian command force fm of (4)"),
        TauM => (
            "master.tau",
            "N.m",
            "Master joint torques J_m^T fm through the nominal Jacobian",
        ),
        DhatM => (
            "master.dHat",
            "N",
            "Master disturbance estimate of observer (18)",
        ),
        Fs => ("slave.f", "N", "Slave Cartesian command force fs of (5)"),
        TauS => (
            "slave.tau",
            "N.m",
            "Slave joint torques J_s^T fs through the nominal Jacobian",
        ),
        DhatS => (
            "slave.dHat",
            "N",
            "Slave disturbance estimate of observer (19)",
        ),
        Dx => ("error.dx", "m", "Position tracking error xm - xs"),
        Dxd => ("error.dxd", "m/s", "Velocity tracking error xm' - xs'"),
        Df => (
            "error.df",
            "N",
            "Force tracking error fh - fe (of the signals the law uses, filtered if on)",
        ),
    }
}

fn gain_meta(gain: GainId) -> (&'static str, &'static str) {
    use GainId::*;
    match gain {
        Kmv => ("1/s", "Master local velocity gain Kmv of (8)"),
        Kmp => ("1/s2", "Master local position gain Kmp of (8)"),
        Ksv => ("1/s", "Slave local velocity gain Ksv of (8)"),
        Ksp => ("1/s2", "Slave local position gain Ksp of (8)"),
        Cmf => ("1/kg", "Master force reflection gain Cmf of (9)"),
        Csf => ("1/kg", "Slave force reflection gain Csf of (9)"),
        Lm => ("1/s", "Master observer gain Lm of (18)"),
        Ls => ("1/s", "Slave observer gain Ls of (19)"),
    }
}

/// The description of a task-space variable, noting the angular coordinate (`φ`).
fn task_description<const N: usize, F: ControllerFamily<N>>(
    description: &str,
    index: usize,
) -> String {
    if F::is_angle(index) {
        format!(
            "{description} (component {}: tip-link angle phi)",
            index + 1
        )
    } else {
        description.to_owned()
    }
}

/// Builds the table in value-reference order.
fn build<const N: usize, F: ControllerFamily<N>>() -> Vec<(Variable, Binding)> {
    use Causality as C;
    use ScalarType as T;
    use Variability as V;
    let mut out = Vec::new();

    // Inputs: Real, continuous, start required, no `initial` attribute (FMI 2.0 §2.2.7).
    for side in Side::ALL {
        for signal in InputSignal::ALL {
            let (unit, description) = input_description(side, signal);
            let task = !matches!(signal, InputSignal::Q | InputSignal::Qd);
            for index in 0..N {
                let (unit, description) = if task && F::is_angle(index) {
                    (
                        angular_unit(unit),
                        task_description::<N, F>(description, index),
                    )
                } else {
                    (unit, description.to_owned())
                };
                let v = Variable::new(
                    input_name_of(side, signal, index),
                    input_vr_of(N, side, signal, index),
                    T::Real,
                    C::Input,
                    V::Continuous,
                )
                .description(description)
                .unit(unit)
                .start(Start::Real(input_start::<N, F>(side, signal, index)));
                out.push((
                    v,
                    Binding::Input {
                        side,
                        signal,
                        index,
                    },
                ));
            }
        }
    }

    // Outputs: Real, continuous, initial = calculated (no start).
    for signal in OutputSignal::ALL {
        let (_, unit, description) = output_meta(signal);
        let task = !matches!(signal, OutputSignal::TauM | OutputSignal::TauS);
        for index in 0..N {
            let (unit, description) = if task && F::is_angle(index) {
                (
                    angular_unit(unit),
                    task_description::<N, F>(description, index),
                )
            } else {
                (unit, description.to_owned())
            };
            let v = Variable::new(
                output_name_of(signal, index),
                output_vr_of(N, signal, index),
                T::Real,
                C::Output,
                V::Continuous,
            )
            .description(description)
            .initial(Initial::Calculated)
            .unit(unit);
            out.push((v, Binding::Output { signal, index }));
        }
    }

    // Parameters: initial = exact with a start value, numbered from PARAMETER_VR_BASE.
    let mut vr = PARAMETER_VR_BASE;
    let mut param = |out: &mut Vec<(Variable, Binding)>,
                     name: String,
                     variability: Variability,
                     start: Start,
                     unit: Option<&str>,
                     description: &str,
                     binding: Binding| {
        let kind = start.scalar_type();
        let mut v = Variable::new(name, vr, kind, C::Parameter, variability)
            .description(description)
            .initial(Initial::Exact)
            .start(start);
        v.unit = unit.map(str::to_owned);
        out.push((v, binding));
        vr += 1;
    };
    let defaults = F::defaults();
    let paper = defaults.gains;
    for gain in GainId::ALL {
        let (unit, description) = gain_meta(gain);
        for row in 0..N {
            for col in 0..N {
                let unit = gain_entry_unit(gain, unit, axis::<N, F>(row), axis::<N, F>(col));
                param(
                    &mut out,
                    format!("gains.{}[{},{}]", gain.as_str(), row + 1, col + 1),
                    V::Tunable,
                    Start::Real(gain.matrix(&paper)[(row, col)]),
                    Some(unit),
                    description,
                    Binding::Gain { gain, row, col },
                );
            }
        }
    }
    param(
        &mut out,
        "gains.gamma".into(),
        V::Tunable,
        Start::Real(paper.gamma),
        Some("1/s"),
        "Observer coupling constant gamma > 0 of (18)-(19)",
        Binding::Gamma,
    );
    for side in Side::ALL {
        let nominal = &defaults.arm(side).nominal;
        for index in 0..F::Params::PARAMETER_COUNT {
            let Some(p) = F::Params::parameter(index) else {
                continue;
            };
            param(
                &mut out,
                format!("{}.nominal.{}", side.name(), p.name.fmu_name()),
                V::Fixed,
                Start::Real(nominal.value(index).unwrap_or(f64::NAN)),
                Some(p.unit),
                &format!("Nominal {} {}", side.name(), p.description()),
                Binding::Nominal { side, index },
            );
            if let Some((v, _)) = out.last_mut() {
                v.min = p.lower_bound;
            }
        }
    }
    param(
        &mut out,
        "gravity".into(),
        V::Fixed,
        Start::Real(GRAVITY),
        Some("m/s2"),
        "Gravitational acceleration along -y of the nominal models",
        Binding::Gravity,
    );
    if let Some((v, _)) = out.last_mut() {
        v.min = Some(0.0);
    }
    param(
        &mut out,
        "singularityTolerance".into(),
        V::Fixed,
        Start::Real(teleop_core::two_link::DEFAULT_SINGULARITY_TOLERANCE),
        Some("1"),
        "Smallest |sin(q2)| at which the nominal Cartesian models are evaluated",
        Binding::SingularityTolerance,
    );
    if let Some((v, _)) = out.last_mut() {
        v.min = Some(0.0);
        v.max = Some(1.0);
    }
    for (name, variability, start, switch, description) in [
        (
            "observer.enabled",
            V::Tunable,
            true,
            SwitchId::ObserverEnabled,
            "Use the disturbance observers (false: the conventional scheme, dHat = 0)",
        ),
        (
            "accelerationTerms",
            V::Tunable,
            true,
            SwitchId::AccelerationTerms,
            "Keep the acceleration terms of C1, C4 in (10) (Remark 2)",
        ),
        (
            "theorem.violationIsWarning",
            V::Fixed,
            false,
            SwitchId::ViolationIsWarning,
            "Gains violating Theorems 1-2: warning if true, error at initialization if false",
        ),
    ] {
        param(
            &mut out,
            name.into(),
            variability,
            Start::Boolean(start),
            None,
            description,
            Binding::Switch(switch),
        );
    }
    for (name, filter, description) in [
        (
            "filter.accelerationCutoff",
            FilterId::Acceleration,
            "Cutoff of the first-order filters on the measured accelerations (0 = off)",
        ),
        (
            "filter.forceCutoff",
            FilterId::Force,
            "Cutoff of the first-order filters on the measured forces (0 = off)",
        ),
    ] {
        param(
            &mut out,
            name.into(),
            V::Fixed,
            Start::Real(F::FILTER_CUTOFF_HZ),
            Some("Hz"),
            description,
            Binding::FilterCutoff(filter),
        );
        if let Some((v, _)) = out.last_mut() {
            v.min = Some(0.0);
        }
    }
    // The form of both filters. Default zoh_state: an FMU is stepped at whatever size its
    // master chooses, and zoh_state is exact at any step; digital is tied to its period (a
    // scenario's sampled default), which the host then passes with the form.
    param(
        &mut out,
        "filter.form".into(),
        V::Fixed,
        Start::Enumeration(FILTER_FORM_ZOH_STATE),
        None,
        "Form of both filters: zoh_state (continuous filter state, exact at any step) or \
         digital (y_k = y_(k-1) + alpha (u_k - y_(k-1)), every fmi2DoStep of filter.samplePeriod)",
        Binding::FilterForm,
    );
    if let Some((v, _)) = out.last_mut() {
        v.declared_type = Some(FILTER_FORM_TYPE.into());
    }
    param(
        &mut out,
        "filter.samplePeriod".into(),
        V::Fixed,
        Start::Real(1e-3),
        Some("s"),
        "Sample period of the digital form (alpha = 1 - exp(-2 pi fc h)); every \
         communication step must have this length while a filter is on",
        Binding::FilterPeriod,
    );
    if let Some((v, _)) = out.last_mut() {
        v.min = Some(0.0);
    }

    // Calculated parameters: tunable because the gains are, initial = calculated.
    let mut vr = CALCULATED_VR_BASE;
    let mut calc = |out: &mut Vec<(Variable, Binding)>,
                    kind: ScalarType,
                    name: String,
                    unit: Option<&str>,
                    description: &str,
                    id: CalcId| {
        let mut v = Variable::new(name, vr, kind, C::CalculatedParameter, V::Tunable)
            .description(description)
            .initial(Initial::Calculated);
        v.unit = unit.map(str::to_owned);
        out.push((v, Binding::Calculated(id)));
        vr += 1;
    };
    for (symbol, unit, description) in [
        ("Kv", "1/s", "Error-dynamics damping Kv of (14)"),
        ("Kp", "1/s2", "Error-dynamics stiffness Kp of (15)"),
    ] {
        for row in 0..N {
            for col in 0..N {
                let unit = gain_entry_unit(
                    if symbol == "Kv" {
                        GainId::Kmv
                    } else {
                        GainId::Kmp
                    },
                    unit,
                    axis::<N, F>(row),
                    axis::<N, F>(col),
                );
                let id = if symbol == "Kv" {
                    CalcId::Kv { row, col }
                } else {
                    CalcId::Kp { row, col }
                };
                calc(
                    &mut out,
                    T::Real,
                    format!("theorem.{symbol}[{},{}]", row + 1, col + 1),
                    Some(unit),
                    description,
                    id,
                );
            }
        }
    }
    // κ1 and κ2 mix quantities of different dimensions (Remark 4 works in numbers): no unit.
    calc(
        &mut out,
        T::Real,
        "theorem.kappa1".into(),
        None,
        "kappa1 = max{1, lambda_max(Kp + gamma Kv)} of Remark 4",
        CalcId::Kappa1,
    );
    calc(
        &mut out,
        T::Real,
        "theorem.kappa2".into(),
        None,
        "kappa2 = min{lambda_min(Kv - gamma I), gamma lambda_min(Kp), lambda_min(Lm), \
         lambda_min(Ls)} of Remark 4",
        CalcId::Kappa2,
    );
    calc(
        &mut out,
        T::Real,
        "theorem.rateBound".into(),
        Some("1/s"),
        "kappa2 / kappa1, lower bound of the exponential convergence rate (Remark 4)",
        CalcId::RateBound,
    );
    calc(
        &mut out,
        T::Boolean,
        "theorem.conditionsHold".into(),
        None,
        "Every checkable condition of Theorems 1 and 2 holds for the current gains",
        CalcId::ConditionsHold,
    );
    out
}

#[cfg(test)]
mod tests;
