//! The plant FMUs' variable tables: one generator for every site FMU, so that variables
//! the FMUs share have the same names and value references (a user swaps one FMU for another
//! in an SSP without rewiring).
//!
//! | group                    | value references | variables                                  |
//! |--------------------------|------------------|--------------------------------------------|
//! | inputs                   | 0–3              | `f[i]`, `tau[i]`                           |
//! | outputs of both sites    | 100–              | `q`, `qd`, `x`, `xd`, `xdd`, force, ...   |
//! | slave-only outputs       | 150–             | `contact.force[i]`, `contact.penetration` |
//! | parameters of both sites | 200–             | gravity, arm, friction                     |
//! | master-only parameters   | 300–             | the hand and its exogenous force           |
//! | slave-only parameters    | 400–             | the environment and its exogenous force    |
//! | analytic-backend ones    | 600–             | the integrator                             |
//! | rapier-backend ones      | 601, 700–        | `integrator.step` (shared), rapier's options |
//!
//! Every parameter is `fixed` (the site is built from them at initialization). The start
//! values are the paper scenario's (`scenarios/paper.toml`) through
//! [`crate::start_values::start_values`], the one mapping from a scenario to these variables.

use crate::start_values::{Backend, start_values};
use modeldesc::{
    Causality, CoSimulationCapabilities, DefaultExperiment, DependencyKind, EnumerationItem,
    EnumerationType, Identity, Initial, ModelDescription, ModelStructure, NamingConvention,
    ScalarType, Spec, Start, UnitDefinition, Unknown, Variability, Variable,
};
use std::collections::HashMap;
use teleop_sim::plant::Side;

/// Most points of a `piecewise_linear` exogenous force profile.
pub const MAX_PROFILE_POINTS: usize = 8;

/// What an input is: the command's components.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputId {
    /// `f[i]`, Cartesian force through the true Jacobian (N).
    F(usize),
    /// `tau[i]`, joint torque (N·m).
    Tau(usize),
}

impl InputId {
    /// Position in the flat input array `[f[1..n], tau[1..n]]` of an arm with `n` joints
    /// (`[f1, f2, tau1, tau2]` for two): also the input's value reference.
    pub fn position(self, n: usize) -> usize {
        match self {
            Self::F(i) => i,
            Self::Tau(i) => n + i,
        }
    }
}

/// Which arms a site FMU's table is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Arms {
    /// The paper's two-link point-mass arms (`arm.m1` … `arm.l2`), task space `(x, y)`.
    TwoLink,
    /// Planar three-link arms (`arm.link[i].mass|length|com|inertia`), task space
    /// `(x, y, φ)` with `φ` the tip link's angle ([`crate::three_link`]).
    ThreeLink,
}

impl Arms {
    /// Every family of arms.
    pub const ALL: [Self; 2] = [Self::TwoLink, Self::ThreeLink];

    /// Number of joints (and of task coordinates).
    pub fn joints(self) -> usize {
        match self {
            Self::TwoLink => 2,
            Self::ThreeLink => 3,
        }
    }

    /// The family's name (`"two_link"`, `"three_link"`): what an FMU folder's metadata names
    /// it by.
    pub fn name(self) -> &'static str {
        match self {
            Self::TwoLink => "two_link",
            Self::ThreeLink => "three_link",
        }
    }

    /// What the family appends to every model identifier (`""`, `"_3link"`).
    pub fn identifier_suffix(self) -> &'static str {
        match self {
            Self::TwoLink => "",
            Self::ThreeLink => "_3link",
        }
    }
}

/// The unit of task coordinate `i` (0-based): `linear` on `x, y`, `angular` on `φ`.
fn task_unit(i: usize, linear: &'static str, angular: &'static str) -> &'static str {
    if i < 2 { linear } else { angular }
}

/// What an output is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputId {
    /// Joint position (rad).
    Q(usize),
    /// Joint velocity (rad/s).
    Qd(usize),
    /// End-effector position (m).
    X(usize),
    /// End-effector velocity (m/s).
    Xd(usize),
    /// End-effector acceleration (m/s²).
    Xdd(usize),
    /// Measured force `fh` (master) or `fe` (slave) (N).
    Force(usize),
    /// Contact force on the slave's end effector (N).
    ContactForce(usize),
    /// Wall penetration depth (m).
    Penetration,
    /// Joint friction torque (N·m).
    Friction(usize),
    /// Exogenous force `fh*` / `fe*` (N).
    Exogenous(usize),
    /// Mechanical energy of the arm with its payload (J).
    Energy,
}

impl OutputId {
    /// Whether the output depends directly on the command (analytic backend): `x''` and the
    /// forces are affine in `(f, tau)` at a state.
    pub fn has_feedthrough(self) -> bool {
        matches!(self, Self::Xdd(_) | Self::Force(_) | Self::ContactForce(_))
    }
}

/// What a variable means for the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// An input.
    Input(InputId),
    /// An output.
    Output(OutputId),
    /// A Real parameter: position in the parameter vector of Reals.
    Real(usize),
    /// An Integer or Enumeration parameter: position in the parameter vector of integers.
    Int(usize),
}

/// The checked description and the bindings, index for index, with the parameters by name.
#[derive(Debug)]
pub struct Table {
    /// Which arm.
    pub side: Side,
    /// Which backend.
    pub backend: Backend,
    /// Which arms.
    pub arms: Arms,
    /// The model description.
    pub description: ModelDescription,
    /// `bindings[i]` is what `description.variables()[i]` means.
    pub bindings: Vec<Binding>,
    /// Start values of the Real parameters, by their position.
    pub real_starts: Vec<f64>,
    /// Start values of the integer parameters, by their position.
    pub int_starts: Vec<i32>,
    reals: HashMap<String, usize>,
    ints: HashMap<String, usize>,
}

impl Table {
    /// The position of Real parameter `name` (panics if the table has none: a programming
    /// error caught by every test that builds a site).
    pub fn real(&self, name: &str) -> usize {
        *self
            .reals
            .get(name)
            .unwrap_or_else(|| panic!("no Real parameter {name} in the {:?} table", self.side))
    }

    /// The position of integer parameter `name`.
    pub fn int(&self, name: &str) -> usize {
        *self
            .ints
            .get(name)
            .unwrap_or_else(|| panic!("no integer parameter {name} in the {:?} table", self.side))
    }

    /// The name of the variable bound to `b`.
    pub fn name_of(&self, b: Binding) -> &str {
        self.bindings
            .iter()
            .position(|x| *x == b)
            .map(|i| self.description.variables()[i].name.as_str())
            .unwrap_or("?")
    }

    /// The variable named `name`.
    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.description.by_name(name)
    }

    /// The value reference of `name` (panics on an unknown name: for tests and tools).
    pub fn vr(&self, name: &str) -> u32 {
        self.by_name(name)
            .unwrap_or_else(|| panic!("no variable {name}"))
            .value_reference
    }
}

/// Capabilities of the analytic site FMUs: state get/set and serialization (the state is
/// a few numbers), exact directional derivatives (the affine response), any step size (a
/// step that is not a whole multiple of `integrator.step` ends with one shorter substep).
pub const ANALYTIC_CAPABILITIES: CoSimulationCapabilities = CoSimulationCapabilities {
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

/// Capabilities of the rapier site FMUs. FMU state get/set: a state is a copy of rapier's sets
/// (bodies, colliders, joints, multibodies, islands, broad and narrow phase, CCD) with a new
/// pipeline, and restoring one gives bit-identical futures (tested in `plant-rapier` and
/// through the C ABI). No serialization: rapier's sets serialize only with its
/// `serde-serialize` feature (not enabled in this workspace), and a hand-written encoding of
/// its private solver caches could not be checked against rapier's own. Directional
/// derivatives are exact: non-zero only before the first step (see [`model_structure`]).
pub const RAPIER_CAPABILITIES: CoSimulationCapabilities = CoSimulationCapabilities {
    can_serialize_fmu_state: false,
    ..ANALYTIC_CAPABILITIES
};

/// One enumeration type: name, description, items `(name, description)`.
pub type EnumerationSpec = (
    &'static str,
    &'static str,
    &'static [(&'static str, &'static str)],
);

/// The enumeration types and their item names (values 1, 2, ...).
pub const ENUMERATIONS: &[EnumerationSpec] = &[
    (
        "RestKind",
        "Where a spring's rest position is",
        &[
            ("initial", "The end effector's initial position"),
            ("point", "The point given by the rest coordinates"),
        ],
    ),
    (
        "ForceProfileKind",
        "Shape of an exogenous force f*(t)",
        &[
            ("zero", "f* = 0"),
            ("constant", "f* = value"),
            ("step", "before until time, after from then on"),
            ("sine", "offset + amplitude sin(2 pi frequency t + phase)"),
            (
                "piecewise_linear",
                "Linear between (times[k], values[k]), k <= points, held outside",
            ),
        ],
    ),
    (
        "EnvironmentKind",
        "What the slave touches",
        &[
            (
                "spring_damper",
                "Ze = me s^2 + be s + ke attached to the end effector",
            ),
            ("compliant_wall", "A penalty half-plane wall"),
            (
                "rigid_wall",
                "A rigid wall resolved by a contact solver (rapier backend)",
            ),
            ("free", "Nothing: fe = 0"),
        ],
    ),
    (
        "IntegratorKind",
        "The analytic site's integrator",
        &[
            ("rk4", "Classic fixed-step RK4 with the command held"),
            (
                "rosenbrock",
                "ROS34PW2 Rosenbrock-W method, error-controlled inside each step",
            ),
        ],
    ),
    (
        "FrictionScheme",
        "How the rapier site integrates the stiff Stribeck joint friction",
        &[
            (
                "linearly_implicit",
                "Friction slope in rapier's implicit joint damping, the rest as a torque: stable at any step",
            ),
            (
                "explicit",
                "Friction torque of the substep's initial velocity: stable only for small substeps",
            ),
        ],
    ),
];

/// The value of item `item` of enumeration `ty` (1-based, in [`ENUMERATIONS`] order).
pub fn enum_value(ty: &str, item: &str) -> i32 {
    let (_, _, items) = ENUMERATIONS
        .iter()
        .find(|(n, _, _)| *n == ty)
        .unwrap_or_else(|| panic!("no enumeration {ty}"));
    items
        .iter()
        .position(|(n, _)| *n == item)
        .map(|p| p as i32 + 1)
        .unwrap_or_else(|| panic!("no item {item} in {ty}"))
}

/// The name of item `value` of enumeration `ty`.
pub fn enum_item(ty: &str, value: i32) -> Option<&'static str> {
    let (_, _, items) = ENUMERATIONS.iter().find(|(n, _, _)| *n == ty)?;
    usize::try_from(value - 1)
        .ok()
        .and_then(|k| items.get(k))
        .map(|(n, _)| *n)
}

fn units(arms: Arms) -> Vec<UnitDefinition> {
    let u = UnitDefinition::mechanical;
    let mut deg = u("deg", 0, 0, 0, 1);
    deg.factor = std::f64::consts::PI / 180.0;
    let mut out = vec![
        u("rad", 0, 0, 0, 1),
        u("rad/s", 0, 0, -1, 1),
        u("m", 0, 1, 0, 0),
        u("m/s", 0, 1, -1, 0),
        u("m/s2", 0, 1, -2, 0),
        u("N", 1, 1, -2, 0),
        u("N.m", 1, 2, -2, 0),
        u("N.m.s/rad", 1, 2, -1, -1),
        u("N.s/m", 1, 0, -1, 0),
        u("N/m", 1, 0, -2, 0),
        u("J", 1, 2, -2, 0),
        u("kg", 1, 0, 0, 0),
        u("s", 0, 0, 1, 0),
        u("Hz", 0, 0, -1, 0),
        u("1", 0, 0, 0, 0),
        deg,
    ];
    if arms == Arms::ThreeLink {
        // φ's acceleration, the rotational spring, and the links' inertias (appended, so the
        // two-link list stays as it was).
        out.extend([
            u("rad/s2", 0, 0, -2, 1),
            u("N.m/rad", 1, 2, -2, -1),
            u("kg.m2", 1, 2, 0, 0),
        ]);
    }
    out
}

/// One parameter before numbering.
struct Param {
    name: String,
    start_kind: Kind,
    unit: Option<&'static str>,
    description: String,
    min: Option<f64>,
    max: Option<f64>,
}

#[derive(Clone, Copy)]
enum Kind {
    Real,
    Integer,
    Enumeration(&'static str),
}

fn real(name: impl Into<String>, unit: &'static str, description: impl Into<String>) -> Param {
    Param {
        name: name.into(),
        start_kind: Kind::Real,
        unit: Some(unit),
        description: description.into(),
        min: None,
        max: None,
    }
}

impl Param {
    fn min(mut self, v: f64) -> Self {
        self.min = Some(v);
        self
    }
}

fn integer(name: impl Into<String>, description: &str) -> Param {
    Param {
        name: name.into(),
        start_kind: Kind::Integer,
        unit: None,
        description: description.into(),
        min: None,
        max: None,
    }
}

fn enumeration(name: impl Into<String>, ty: &'static str, description: &str) -> Param {
    Param {
        name: name.into(),
        start_kind: Kind::Enumeration(ty),
        unit: None,
        description: description.into(),
        min: None,
        max: None,
    }
}

fn xy(out: &mut Vec<Param>, name: &str, unit: &'static str, description: &str, min: Option<f64>) {
    vector(out, name, 2, |_| unit, description, min);
}

/// `name[1]` … `name[n]`, component `i` (0-based) in `unit(i)`.
fn vector(
    out: &mut Vec<Param>,
    name: &str,
    n: usize,
    unit: impl Fn(usize) -> &'static str,
    description: &str,
    min: Option<f64>,
) {
    for i in 0..n {
        let mut p = real(format!("{name}[{}]", i + 1), unit(i), description);
        p.min = min;
        out.push(p);
    }
}

/// The true arm's parameters: the two-link point masses, or per link mass, length, centre of
/// mass and inertia.
fn arm_parameters(arms: Arms) -> Vec<Param> {
    match arms {
        Arms::TwoLink => vec![
            real(
                "arm.m1",
                "kg",
                "True point mass at the distal end of link 1",
            )
            .min(0.0),
            real("arm.m2", "kg", "True point mass at the end effector").min(0.0),
            real("arm.l1", "m", "True length of link 1").min(0.0),
            real("arm.l2", "m", "True length of link 2").min(0.0),
        ],
        Arms::ThreeLink => (1..=arms.joints())
            .flat_map(|i| {
                let name = |f: &str| format!("arm.link[{i}].{f}");
                [
                    real(name("mass"), "kg", format!("True link-{i} mass")).min(0.0),
                    real(
                        name("length"),
                        "m",
                        format!("True link-{i} length (joint to next joint or tip)"),
                    )
                    .min(0.0),
                    // The centre of mass may lie anywhere on the link's line: no bound.
                    real(
                        name("com"),
                        "m",
                        format!("True link-{i} centre-of-mass distance from its joint"),
                    ),
                    real(
                        name("inertia"),
                        "kg.m2",
                        format!("True link-{i} rotational inertia about its centre of mass"),
                    )
                    .min(0.0),
                ]
            })
            .collect(),
    }
}

/// The parameters of both sites.
fn common_parameters(arms: Arms) -> Vec<Param> {
    let n = arms.joints();
    let mut p = vec![real("gravity", "m/s2", "Gravitational acceleration along -y").min(0.0)];
    p.extend(arm_parameters(arms));
    p.push(
        real(
            "arm.payload",
            "kg",
            "Extra point mass at the end effector, unknown to the controller",
        )
        .min(0.0),
    );
    vector(
        &mut p,
        "arm.disturbance",
        n,
        |i| task_unit(i, "N", "N.m"),
        "Constant unmeasured Cartesian force on the end effector",
        None,
    );
    let joints = |p: &mut Vec<Param>, name, unit, what, min| {
        vector(p, name, n, |_| unit, what, min);
    };
    joints(
        &mut p,
        "arm.initialQ",
        "rad",
        "Initial joint angles (the arm starts at rest)",
        None,
    );
    joints(
        &mut p,
        "friction.coulomb",
        "N.m",
        "Coulomb friction Fc per joint",
        Some(0.0),
    );
    joints(
        &mut p,
        "friction.static",
        "N.m",
        "Static friction Fs per joint",
        Some(0.0),
    );
    joints(
        &mut p,
        "friction.viscous",
        "N.m.s/rad",
        "Viscous friction Fv per joint",
        Some(0.0),
    );
    joints(
        &mut p,
        "friction.stribeckVelocity",
        "rad/s",
        "Stribeck velocity vs per joint",
        Some(0.0),
    );
    p.push(
        real(
            "friction.epsilon",
            "rad/s",
            "tanh(qd/epsilon) regularisation of sgn(qd); 0 = exact sign",
        )
        .min(0.0),
    );
    p
}

fn profile(out: &mut Vec<Param>, prefix: &str, what: &str) {
    out.push(enumeration(
        format!("{prefix}.kind"),
        "ForceProfileKind",
        &format!("Shape of the exogenous force {what}"),
    ));
    xy(
        out,
        &format!("{prefix}.value"),
        "N",
        "constant: the force",
        None,
    );
    out.push(real(format!("{prefix}.time"), "s", "step: switching time"));
    xy(
        out,
        &format!("{prefix}.before"),
        "N",
        "step: force before",
        None,
    );
    xy(
        out,
        &format!("{prefix}.after"),
        "N",
        "step: force after",
        None,
    );
    xy(
        out,
        &format!("{prefix}.amplitude"),
        "N",
        "sine: amplitude",
        None,
    );
    out.push(real(format!("{prefix}.frequency"), "Hz", "sine: frequency").min(0.0));
    out.push(real(format!("{prefix}.phase"), "deg", "sine: phase"));
    xy(out, &format!("{prefix}.offset"), "N", "sine: offset", None);
    out.push(Param {
        name: format!("{prefix}.points"),
        start_kind: Kind::Integer,
        unit: None,
        description: "piecewise_linear: number of points used".into(),
        min: Some(1.0),
        max: Some(MAX_PROFILE_POINTS as f64),
    });
    for k in 1..=MAX_PROFILE_POINTS {
        out.push(real(
            format!("{prefix}.times[{k}]"),
            "s",
            "piecewise_linear: increasing times",
        ));
    }
    for k in 1..=MAX_PROFILE_POINTS {
        for i in 1..=2 {
            out.push(real(
                format!("{prefix}.values[{k},{i}]"),
                "N",
                "piecewise_linear: force at times[k]",
            ));
        }
    }
}

fn rest(out: &mut Vec<Param>, prefix: &str, arms: Arms) {
    out.push(enumeration(
        format!("{prefix}.rest.kind"),
        "RestKind",
        "initial: the rest position is the end effector's initial position; point: rest[i]",
    ));
    let what = match arms {
        Arms::TwoLink => "Spring rest position (used when rest.kind = point)",
        Arms::ThreeLink => {
            "Spring rest position, rest[3] the rest angle of phi (used when rest.kind = point)"
        }
    };
    vector(
        out,
        &format!("{prefix}.rest"),
        arms.joints(),
        |i| task_unit(i, "m", "rad"),
        what,
        None,
    );
}

/// The rotational inertia and spring-damper on `φ` (three links only: two have no `φ` axis).
fn rotation(out: &mut Vec<Param>, prefix: &str, arms: Arms, what: &str) {
    if arms == Arms::TwoLink {
        return;
    }
    out.push(
        real(
            format!("{prefix}.rotation.inertia"),
            "kg.m2",
            format!("{what}rotational inertia on phi (the phi analogue of the mass)"),
        )
        .min(0.0),
    );
    out.push(
        real(
            format!("{prefix}.rotation.damping"),
            "N.m.s/rad",
            format!("{what}rotational damping on phi"),
        )
        .min(0.0),
    );
    out.push(
        real(
            format!("{prefix}.rotation.stiffness"),
            "N.m/rad",
            format!("{what}rotational stiffness on phi"),
        )
        .min(0.0),
    );
}

fn master_parameters(arms: Arms) -> Vec<Param> {
    let mut p = vec![
        real("hand.mass", "kg", "Hand mass mh").min(0.0),
        real("hand.damping", "N.s/m", "Hand damping bh").min(0.0),
        real("hand.stiffness", "N/m", "Hand stiffness kh").min(0.0),
    ];
    rest(&mut p, "hand", arms);
    profile(&mut p, "hand.exogenous", "fh*(t) of the operator");
    rotation(&mut p, "hand", arms, "Hand ");
    p
}

fn slave_parameters(arms: Arms) -> Vec<Param> {
    let mut p = vec![
        enumeration(
            "environment.kind",
            "EnvironmentKind",
            "What the slave touches",
        ),
        real("environment.mass", "kg", "spring_damper: mass me").min(0.0),
        real("environment.damping", "N.s/m", "spring_damper: damping be").min(0.0),
        real(
            "environment.stiffness",
            "N/m",
            "spring_damper: stiffness ke",
        )
        .min(0.0),
    ];
    rest(&mut p, "environment", arms);
    profile(&mut p, "environment.exogenous", "fe*(t) of the environment");
    xy(
        &mut p,
        "environment.wall.point",
        "m",
        "compliant_wall / rigid_wall: a point on the surface",
        None,
    );
    xy(
        &mut p,
        "environment.wall.normal",
        "1",
        "compliant_wall / rigid_wall: outward normal (normalised at initialization)",
        None,
    );
    p.push(
        real(
            "environment.wall.stiffness",
            "N/m",
            "compliant_wall: penalty stiffness",
        )
        .min(0.0),
    );
    p.push(
        real(
            "environment.wall.damping",
            "N.s/m",
            "compliant_wall: penalty damping",
        )
        .min(0.0),
    );
    rotation(&mut p, "environment", arms, "spring_damper: ");
    p
}

fn analytic_parameters() -> Vec<Param> {
    vec![
        enumeration("integrator.kind", "IntegratorKind", "The integrator"),
        real(
            "integrator.step",
            "s",
            "Internal step: fmi2DoStep takes whole steps of it, and one shorter last step \
             when the communication step is not a whole multiple",
        )
        .min(0.0),
        real(
            "integrator.tolerance",
            "rad",
            "rosenbrock: relative error tolerance per internal step",
        )
        .min(0.0),
    ]
}

/// The rapier backend's internal step (the name and value reference the analytic FMUs give
/// it, 601).
fn rapier_step() -> Vec<Param> {
    vec![
        real(
            "integrator.step",
            "s",
            "Internal step: fmi2DoStep takes whole steps of it, and one shorter last step \
             when the communication step is not a whole multiple",
        )
        .min(0.0),
    ]
}

/// Rapier's options (`[rapier]` of a scenario).
fn rapier_parameters() -> Vec<Param> {
    vec![
        integer(
            "rapier.substeps",
            "Pipeline calls per internal step; the applied torques are recomputed before each",
        )
        .min(1.0),
        integer(
            "rapier.solverIterations",
            "Rapier's solver iterations (its internal substeps) per pipeline call",
        )
        .min(1.0),
        enumeration(
            "rapier.frictionScheme",
            "FrictionScheme",
            "How the Stribeck joint friction is integrated",
        ),
        real(
            "rapier.contact.naturalFrequency",
            "Hz",
            "rigid_wall: natural frequency of rapier's soft contact (wall stiffness m_eff (2 pi f)^2)",
        )
        .min(0.0),
        real(
            "rapier.contact.dampingRatio",
            "1",
            "rigid_wall: damping ratio of rapier's soft contact",
        )
        .min(0.0),
        real(
            "rapier.tipRadius",
            "m",
            "rigid_wall: radius of the end-effector ball collider (the wall is shifted by it)",
        )
        .min(0.0),
    ]
}

/// The measured motion signals of a site, the first of its outputs, each with its `n`
/// components; the measured force ([`force_name`]) follows them.
pub const SENSORS: [&str; 5] = ["q", "qd", "x", "xd", "xdd"];

/// The slave site's contact outputs: the force vector, then the penetration depth.
pub const CONTACT: [&str; 2] = ["contact.force", "contact.penetration"];

/// The measured force of `side`: `fh` (the hand's, master) or `fe` (the environment's, slave).
pub fn force_name(side: Side) -> &'static str {
    match side {
        Side::Master => "fh",
        Side::Slave => "fe",
    }
}

/// The outputs a controller reads from the site of `side` with `n` joints, in value-reference
/// order: [`SENSORS`] and [`force_name`], components `1..n`.
pub fn sensor_names(side: Side, n: usize) -> Vec<String> {
    let signals = SENSORS.into_iter().chain([force_name(side)]);
    signals
        .flat_map(|s| (1..=n).map(move |i| format!("{s}[{i}]")))
        .collect()
}

/// The slave site's contact outputs for `n` joints, in value-reference order ([`CONTACT`]).
pub fn contact_names(n: usize) -> Vec<String> {
    let force = (1..=n).map(|i| format!("{}[{i}]", CONTACT[0]));
    force.chain([CONTACT[1].to_owned()]).collect()
}

/// Inputs and outputs of a site (on `φ`, for three links, forces are torques and positions
/// angles).
fn io(side: Side, arms: Arms) -> Vec<(Variable, Binding)> {
    let n = arms.joints();
    let mut out = Vec::new();
    for (name, unit, what, make) in [
        (
            "f",
            ["N", "N.m"],
            "Cartesian force on the end effector, applied through the true Jacobian (tau = J^T f + tau)",
            InputId::F as fn(usize) -> InputId,
        ),
        (
            "tau",
            ["N.m", "N.m"],
            "Joint torques applied directly (tau = J^T f + tau)",
            InputId::Tau,
        ),
    ] {
        for i in 0..n {
            let id = make(i);
            let unit = task_unit(i, unit[0], unit[1]);
            let v = Variable::new(
                format!("{name}[{}]", i + 1),
                id.position(n) as u32,
                ScalarType::Real,
                Causality::Input,
                Variability::Continuous,
            )
            .description(what)
            .unit(unit)
            .start(Start::Real(0.0));
            out.push((v, Binding::Input(id)));
        }
    }
    let force = match side {
        Side::Master => "Hand force on the master measured at the end effector",
        Side::Slave => "Environment force measured at the slave's end effector",
    };
    let exo = match side {
        Side::Master => "The operator's exogenous force fh*(t)",
        Side::Slave => "The environment's exogenous force fe*(t) (0 for walls and free space)",
    };
    let mut vr = 100;
    let push = |out: &mut Vec<(Variable, Binding)>, name: String, unit, what, id, vr: &mut u32| {
        let v = Variable::new(
            name,
            *vr,
            ScalarType::Real,
            Causality::Output,
            Variability::Continuous,
        )
        .description(what)
        .unit(unit)
        .initial(Initial::Calculated);
        out.push((v, Binding::Output(id)));
        *vr += 1;
    };
    // Name, units on (x, y) and on φ, description.
    type VecOut = (
        &'static str,
        [&'static str; 2],
        &'static str,
        fn(usize) -> OutputId,
    );
    let vectors: [VecOut; 8] = [
        (SENSORS[0], ["rad", "rad"], "Joint positions", OutputId::Q),
        (
            SENSORS[1],
            ["rad/s", "rad/s"],
            "Joint velocities",
            OutputId::Qd,
        ),
        (
            SENSORS[2],
            ["m", "rad"],
            "End-effector position (base frame)",
            OutputId::X,
        ),
        (
            SENSORS[3],
            ["m/s", "rad/s"],
            "End-effector velocity",
            OutputId::Xd,
        ),
        (
            SENSORS[4],
            ["m/s2", "rad/s2"],
            "End-effector acceleration under the current command (depends on f, tau)",
            OutputId::Xdd,
        ),
        (force_name(side), ["N", "N.m"], force, OutputId::Force),
        (
            "friction.tau",
            ["N.m", "N.m"],
            "Joint friction torque at the current velocity",
            OutputId::Friction,
        ),
        ("exogenous.f", ["N", "N.m"], exo, OutputId::Exogenous),
    ];
    for (name, unit, what, make) in vectors {
        for i in 0..n {
            push(
                &mut out,
                format!("{name}[{}]", i + 1),
                task_unit(i, unit[0], unit[1]),
                what,
                make(i),
                &mut vr,
            );
        }
    }
    push(
        &mut out,
        "energy".into(),
        "J",
        "Mechanical energy of the arm with its payload (kinetic + potential)",
        OutputId::Energy,
        &mut vr,
    );
    if side == Side::Slave {
        let mut vr = 150;
        for i in 0..n {
            push(
                &mut out,
                format!("{}[{}]", CONTACT[0], i + 1),
                task_unit(i, "N", "N.m"),
                "Force of the environment on the end effector (-fe; a wall's penalty force)",
                OutputId::ContactForce(i),
                &mut vr,
            );
        }
        push(
            &mut out,
            CONTACT[1].into(),
            "m",
            "Penetration depth into a wall (0 otherwise)",
            OutputId::Penetration,
            &mut vr,
        );
    }
    out
}

/// The model identifier of the site FMU of `arms`, `side` and `backend`:
/// `{side}_site{_rapier}{suffix}` (`master_site`, `slave_site_rapier_3link`).
pub fn model_identifier(arms: Arms, side: Side, backend: Backend) -> String {
    let backend = match backend {
        Backend::Analytic => "",
        Backend::Rapier => "_rapier",
    };
    format!("{}_site{backend}{}", side.name(), arms.identifier_suffix())
}

/// Builds and checks the table of one two-link site FMU.
pub fn build(side: Side, backend: Backend) -> Table {
    build_for(side, backend, Arms::TwoLink)
}

/// Builds and checks the table of one site FMU of `arms` and `backend`.
pub fn build_for(side: Side, backend: Backend, arms: Arms) -> Table {
    let starts: HashMap<String, Start> = match arms {
        Arms::TwoLink => start_values(&paper(), side, backend).unwrap_or_else(|e| {
            panic!("the paper scenario does not map onto the {side:?} site: {e}")
        }),
        Arms::ThreeLink => crate::three_link::start_values(side, backend),
    }
    .into_iter()
    .collect();
    let mut rows = io(side, arms);
    let mut groups: Vec<(u32, Vec<Param>)> = vec![
        (200, common_parameters(arms)),
        match side {
            Side::Master => (300, master_parameters(arms)),
            Side::Slave => (400, slave_parameters(arms)),
        },
    ];
    match backend {
        Backend::Analytic => groups.push((600, analytic_parameters())),
        Backend::Rapier => {
            groups.push((601, rapier_step()));
            groups.push((700, rapier_parameters()));
        }
    }
    let (mut reals, mut ints) = (HashMap::new(), HashMap::new());
    let (mut real_starts, mut int_starts) = (Vec::new(), Vec::new());
    for (base, params) in groups {
        for (k, p) in params.into_iter().enumerate() {
            let start = starts
                .get(&p.name)
                .unwrap_or_else(|| panic!("no start value for {}", p.name))
                .clone();
            let (kind, binding) = match (p.start_kind, &start) {
                (Kind::Real, Start::Real(x)) => {
                    reals.insert(p.name.clone(), real_starts.len());
                    real_starts.push(*x);
                    (ScalarType::Real, Binding::Real(real_starts.len() - 1))
                }
                (Kind::Integer, Start::Integer(x))
                | (Kind::Enumeration(_), Start::Enumeration(x)) => {
                    ints.insert(p.name.clone(), int_starts.len());
                    int_starts.push(*x);
                    let kind = if matches!(p.start_kind, Kind::Integer) {
                        ScalarType::Integer
                    } else {
                        ScalarType::Enumeration
                    };
                    (kind, Binding::Int(int_starts.len() - 1))
                }
                _ => panic!("start value of {} has the wrong type", p.name),
            };
            let mut v = Variable::new(
                p.name,
                base + k as u32,
                kind,
                Causality::Parameter,
                Variability::Fixed,
            )
            .description(p.description)
            .initial(Initial::Exact)
            .start(start);
            v.unit = p.unit.map(str::to_owned);
            v.min = p.min;
            v.max = p.max;
            if let Kind::Enumeration(ty) = p.start_kind {
                v = v.declared_type(ty);
            }
            rows.push((v, binding));
        }
    }
    let (variables, bindings): (Vec<Variable>, Vec<Binding>) = rows.into_iter().unzip();
    let structure = model_structure(&variables, &bindings);
    let identifier = model_identifier(arms, side, backend);
    let enumerations = ENUMERATIONS
        .iter()
        .filter(|(n, _, _)| {
            variables
                .iter()
                .any(|v| v.declared_type.as_deref() == Some(n))
        })
        .map(|(name, description, items)| EnumerationType {
            name: (*name).into(),
            description: (*description).into(),
            items: items
                .iter()
                .enumerate()
                .map(|(k, (n, d))| EnumerationItem {
                    name: (*n).into(),
                    value: k as i32 + 1,
                    description: (*d).into(),
                })
                .collect(),
        })
        .collect();
    let what = match (side, backend) {
        (Side::Master, _) => {
            "the master arm with the operator's hand (impedance and exogenous force)"
        }
        (Side::Slave, Backend::Analytic) => {
            "the slave arm with its environment (spring-damper, compliant wall or free)"
        }
        (Side::Slave, Backend::Rapier) => {
            "the slave arm with its environment (spring-damper, compliant or rigid wall, or free)"
        }
    };
    let how = match backend {
        Backend::Analytic => {
            "analytic equations of motion with Stribeck joint friction, \
                              integrated exactly for held inputs"
        }
        Backend::Rapier => {
            "a rapier2d-f64 multibody with Stribeck joint friction (a rigid wall \
                            by rapier's contact solver), stepped with the inputs held"
        }
    };
    let model_name = match (arms, side, backend) {
        (Arms::TwoLink, Side::Master, Backend::Analytic) => "MasterSite",
        (Arms::TwoLink, Side::Slave, Backend::Analytic) => "SlaveSite",
        (Arms::TwoLink, Side::Master, Backend::Rapier) => "MasterSiteRapier",
        (Arms::TwoLink, Side::Slave, Backend::Rapier) => "SlaveSiteRapier",
        (Arms::ThreeLink, Side::Master, Backend::Analytic) => "MasterSite3Link",
        (Arms::ThreeLink, Side::Slave, Backend::Analytic) => "SlaveSite3Link",
        (Arms::ThreeLink, Side::Master, Backend::Rapier) => "MasterSiteRapier3Link",
        (Arms::ThreeLink, Side::Slave, Backend::Rapier) => "SlaveSiteRapier3Link",
    };
    let description = match arms {
        Arms::TwoLink => format!(
            "Planar two-link arm site of the DOB teleoperation project: {what}, {how} \
             tau = J^T f + tau"
        ),
        Arms::ThreeLink => format!(
            "Planar three-link arm site of the DOB teleoperation project in the task space \
             (x, y, phi), phi the tip link's angle: {what}, {how} tau = J^T f + tau"
        ),
    };
    let spec = Spec {
        identity: Identity {
            model_name: model_name.into(),
            model_identifier: identifier.clone(),
            description,
            version: env!("CARGO_PKG_VERSION").into(),
            generation_tool: "teleop modeldesc".into(),
        },
        naming: NamingConvention::Structured,
        capabilities: match backend {
            Backend::Analytic => ANALYTIC_CAPABILITIES,
            Backend::Rapier => RAPIER_CAPABILITIES,
        },
        units: units(arms),
        enumerations,
        log_categories: fmi2_export::logging::categories(),
        default_experiment: Some(DefaultExperiment {
            start_time: 0.0,
            stop_time: 10.0,
            step_size: 1e-3,
        }),
        variables,
        structure,
    };
    let description = ModelDescription::new(spec)
        .unwrap_or_else(|e| panic!("the {identifier} variable table is invalid: {e}"));
    Table {
        side,
        backend,
        arms,
        description,
        bindings,
        real_starts,
        int_starts,
        reals,
        ints,
    }
}

/// `<ModelStructure>`: `x''` and the forces depend on every input (affinely, with a factor
/// that depends on the state: `dependent`), the other outputs on none (they are functions of
/// the state). The same for the rapier backend, where the dependency holds only until the
/// first step (afterwards `x''` and the forces are those realised by the last step, and their
/// directional derivatives are exactly zero): a declared dependency may vanish, an undeclared
/// one must not exist, and at the start time `x''` does respond to the command. Initial unknowns: every output, dependencies omitted (they depend on the
/// parameters, and `x''` and the forces on the inputs too).
fn model_structure(variables: &[Variable], bindings: &[Binding]) -> ModelStructure {
    let inputs: Vec<u32> = variables
        .iter()
        .zip(bindings)
        .filter(|(_, b)| matches!(b, Binding::Input(_)))
        .map(|(v, _)| v.value_reference)
        .collect();
    let mut s = ModelStructure::default();
    for (v, b) in variables.iter().zip(bindings) {
        if let Binding::Output(id) = b {
            let deps = if id.has_feedthrough() {
                inputs.clone()
            } else {
                Vec::new()
            };
            let kinds = vec![DependencyKind::Dependent; deps.len()];
            s.outputs.push(Unknown {
                vr: v.value_reference,
                dependencies: Some(deps),
                kinds: Some(kinds),
            });
            s.initial_unknowns.push(Unknown {
                vr: v.value_reference,
                dependencies: None,
                kinds: None,
            });
        }
    }
    s
}

/// The paper scenario (the start values of every table).
pub fn paper() -> teleop_sim::scenario::Scenario<2, teleop_sim::family::TwoLink> {
    teleop_sim::scenario::Scenario::<2, teleop_sim::family::TwoLink>::parse(include_str!(
        "../../scenarios/paper.toml"
    ))
    .unwrap_or_else(|e| panic!("scenarios/paper.toml: {e}"))
}
