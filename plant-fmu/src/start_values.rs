//! The one mapping from a scenario (`teleop_sim::scenario::Scenario`) to a site FMU's
//! parameter start values, by variable name and typed: every value a plant FMU gets comes from
//! the scenario TOML through here (the SSP exporter and the FMU master call it, and the
//! tables take their start values from `scenarios/paper.toml` through it).

use crate::table::{MAX_PROFILE_POINTS, enum_value};
use modeldesc::Start;
use nalgebra::Vector2;
use teleop_core::Vector;
use teleop_sim::arm_model::ArmParameters;
use teleop_sim::closed_loop::LoopSettings;
use teleop_sim::family::ArmFamily;
use teleop_sim::friction::JointFriction;
use teleop_sim::integrator::Integrator;
use teleop_sim::interaction::{Environment, ForceProfile, RotationalImpedance};
use teleop_sim::plant::{ArmSpec, Side};
use teleop_sim::scenario::{
    EnvironmentSection, FrictionSchemeName, RapierSection, RestName, RestPosition, Scenario,
};
use teleop_sim::site::{SiteInteraction, SiteSpec};

/// The site's simulation backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Backend {
    /// The analytic equations of motion (RK4 or the W-method).
    Analytic,
    /// A rapier2d-f64 multibody in a world of its own (`plant_rapier::RapierSite`); the only
    /// backend with the rigid wall.
    Rapier,
}

/// Start values by name, in the order they are added.
pub(crate) struct Out(pub(crate) Vec<(String, Start)>);

impl Out {
    pub(crate) fn real(&mut self, name: impl Into<String>, v: f64) {
        self.0.push((name.into(), Start::Real(v)));
    }
    /// `name[1]` … `name[N]`.
    pub(crate) fn vector<const N: usize>(&mut self, name: &str, v: &teleop_core::Vector<N>) {
        for (i, x) in v.iter().enumerate() {
            self.real(format!("{name}[{}]", i + 1), *x);
        }
    }
    fn xy(&mut self, name: &str, v: &Vector2<f64>) {
        self.real(format!("{name}[1]"), v[0]);
        self.real(format!("{name}[2]"), v[1]);
    }
    fn arr(&mut self, name: &str, v: &[f64; 2]) {
        self.xy(name, &Vector2::new(v[0], v[1]));
    }
    fn integer(&mut self, name: impl Into<String>, v: usize) -> Result<(), String> {
        let name = name.into();
        let v = i32::try_from(v).map_err(|_| format!("{name} = {v} does not fit an Integer"))?;
        self.0.push((name, Start::Integer(v)));
        Ok(())
    }
    pub(crate) fn enumeration(&mut self, name: impl Into<String>, ty: &str, item: &str) {
        self.0
            .push((name.into(), Start::Enumeration(enum_value(ty, item))));
    }
}

fn arm<const N: usize, F: ArmFamily<N>>(o: &mut Out, gravity: f64, a: &ArmSpec<N, F>) {
    o.real("gravity", gravity);
    // The true arm's parameters (`arm.m1` … `arm.l2`, `arm.link[i].mass|length|com|inertia`).
    for i in 0..F::Params::PARAMETER_COUNT {
        if let (Some(p), Some(v)) = (F::Params::parameter(i), a.params.value(i)) {
            o.real(format!("arm.{}", p.name.fmu_name()), v);
        }
    }
    o.real("arm.payload", a.payload);
    o.vector("arm.disturbance", &a.disturbance);
    o.vector("arm.initialQ", &a.initial_q);
    let j = &a.friction.joints;
    let per_joint = |f: fn(&JointFriction) -> f64| Vector::<N>::from_fn(|i, _| f(&j[i]));
    o.vector("friction.coulomb", &per_joint(|f| f.coulomb));
    o.vector("friction.static", &per_joint(|f| f.r#static));
    o.vector("friction.viscous", &per_joint(|f| f.viscous));
    o.vector(
        "friction.stribeckVelocity",
        &per_joint(|f| f.stribeck_velocity),
    );
    o.real("friction.epsilon", a.friction.epsilon);
}

/// The rotational inertia and spring-damper on `φ` (three links and more; two-link tables have no such
/// variables).
fn rotation<const N: usize>(o: &mut Out, prefix: &str, r: &RotationalImpedance) {
    if N < 3 {
        return;
    }
    o.real(format!("{prefix}.rotation.inertia"), r.inertia);
    o.real(format!("{prefix}.rotation.damping"), r.damping);
    o.real(format!("{prefix}.rotation.stiffness"), r.stiffness);
}

/// Every parameter of a profile block: the chosen kind's values, zeros for the others.
pub(crate) fn profile(o: &mut Out, prefix: &str, p: &ForceProfile) -> Result<(), String> {
    let zero = [0.0, 0.0];
    let kind = match p {
        ForceProfile::Zero => "zero",
        ForceProfile::Constant { .. } => "constant",
        ForceProfile::Step { .. } => "step",
        ForceProfile::Sine { .. } => "sine",
        ForceProfile::PiecewiseLinear { .. } => "piecewise_linear",
    };
    o.enumeration(format!("{prefix}.kind"), "ForceProfileKind", kind);
    let value = match p {
        ForceProfile::Constant { value } => *value,
        _ => zero,
    };
    o.arr(&format!("{prefix}.value"), &value);
    let (time, before, after) = match p {
        ForceProfile::Step {
            time,
            before,
            after,
        } => (*time, *before, *after),
        _ => (0.0, zero, zero),
    };
    o.real(format!("{prefix}.time"), time);
    o.arr(&format!("{prefix}.before"), &before);
    o.arr(&format!("{prefix}.after"), &after);
    let (amplitude, frequency, phase, offset) = match p {
        ForceProfile::Sine {
            amplitude,
            frequency_hz,
            phase_deg,
            offset,
        } => (*amplitude, *frequency_hz, *phase_deg, *offset),
        _ => (zero, 0.0, 0.0, zero),
    };
    o.arr(&format!("{prefix}.amplitude"), &amplitude);
    o.real(format!("{prefix}.frequency"), frequency);
    o.real(format!("{prefix}.phase"), phase);
    o.arr(&format!("{prefix}.offset"), &offset);
    let (times, values): (&[f64], &[[f64; 2]]) = match p {
        ForceProfile::PiecewiseLinear { times, values } => (times, values),
        _ => (&[], &[]),
    };
    if times.len() > MAX_PROFILE_POINTS {
        return Err(format!(
            "{prefix}: a piecewise_linear profile of {} points; the FMU takes at most \
             {MAX_PROFILE_POINTS}",
            times.len()
        ));
    }
    o.0.push((
        format!("{prefix}.points"),
        Start::Integer(times.len().max(1) as i32),
    ));
    for k in 0..MAX_PROFILE_POINTS {
        o.real(
            format!("{prefix}.times[{}]", k + 1),
            times.get(k).copied().unwrap_or(0.0),
        );
    }
    for k in 0..MAX_PROFILE_POINTS {
        let v = values.get(k).copied().unwrap_or(zero);
        for (i, vi) in v.iter().enumerate() {
            o.real(format!("{prefix}.values[{},{}]", k + 1, i + 1), *vi);
        }
    }
    Ok(())
}

/// A site FMU's backend and its settings, as start values take them.
#[derive(Debug, Clone, Copy)]
pub enum BackendValues<'a> {
    /// The analytic backend: the integrator, its internal step (s) and the W-method's
    /// tolerance (`simulation.tolerance`, written whatever the integrator).
    Analytic {
        /// The integrator.
        integrator: Integrator,
        /// Internal step (s).
        step: f64,
        /// `integrator.tolerance`.
        tolerance: f64,
    },
    /// The rapier backend: its internal step (s) and the scenario's `[rapier]`.
    Rapier {
        /// Internal step (s).
        step: f64,
        /// `[rapier]` of the scenario.
        rapier: &'a RapierSection,
    },
}

impl<'a> BackendValues<'a> {
    /// The values of `backend` from a scenario's loop settings (integrator, step),
    /// `simulation.tolerance` and `[rapier]`.
    pub fn of(
        backend: Backend,
        settings: &LoopSettings,
        tolerance: f64,
        rapier: &'a RapierSection,
    ) -> Self {
        match backend {
            Backend::Analytic => Self::Analytic {
                integrator: settings.integrator,
                step: settings.step,
                tolerance,
            },
            Backend::Rapier => Self::Rapier {
                step: settings.step,
                rapier,
            },
        }
    }
}

/// `"initial"` or `"point"`: how a scenario gives a spring's rest position.
pub fn rest_kind(r: &RestPosition) -> &'static str {
    match r {
        RestPosition::Named(RestName::Initial) => "initial",
        RestPosition::Point(_) => "point",
    }
}

/// The start value of every parameter of the site FMU of `side` and `backend` for
/// `scenario` of any arm family (the two-link FMUs for two links, the `_3link` ones for
/// three), by variable name (inputs and outputs have none here). Parameters a kind does
/// not use (a sine's amplitude under a constant profile, the wall under a spring-damper)
/// get 0. Fails, naming the field, for what the FMU cannot represent (a piecewise-linear
/// profile of more than [`MAX_PROFILE_POINTS`] points).
pub fn start_values<const N: usize, F: ArmFamily<N>>(
    scenario: &Scenario<N, F>,
    side: Side,
    backend: Backend,
) -> Result<Vec<(String, Start)>, String> {
    let rest = match side {
        Side::Master => rest_kind(&scenario.file.hand.rest),
        Side::Slave => match &scenario.file.environment {
            EnvironmentSection::SpringDamper { rest, .. } => rest_kind(rest),
            _ => "point",
        },
    };
    let backend = BackendValues::of(
        backend,
        &scenario.settings,
        scenario.file.simulation.tolerance,
        &scenario.file.rapier,
    );
    site_start_values(&SiteSpec::of(&scenario.plant, side), rest, &backend)
}

/// The start value of every parameter of a site FMU of any arm (family `F` of `N` joints)
/// that simulates `spec`, by variable name, in the table's order: the one mapping behind
/// [`start_values`] (two links) and the three-link FMUs' (`crate::three_link`). `rest` is
/// `"initial"` or `"point"` ([`rest_kind`]) for the hand's or the spring-damper
/// environment's rest (a wall or free space has none: give `"point"`). Unused parameters
/// get 0; fails, naming the field, for what the FMU cannot represent.
pub(crate) fn site_start_values<const N: usize, F: ArmFamily<N>>(
    spec: &SiteSpec<N, F>,
    rest: &str,
    backend: &BackendValues<'_>,
) -> Result<Vec<(String, Start)>, String> {
    let mut o = Out(Vec::new());
    arm(&mut o, spec.gravity, &spec.arm);
    match &spec.interaction {
        SiteInteraction::Hand(h) => {
            o.real("hand.mass", h.impedance.mass);
            o.real("hand.damping", h.impedance.damping);
            o.real("hand.stiffness", h.impedance.stiffness);
            o.enumeration("hand.rest.kind", "RestKind", rest);
            o.vector("hand.rest", &h.rest);
            profile(&mut o, "hand.exogenous", &h.exogenous)?;
            rotation::<N>(&mut o, "hand", &h.rotation);
        }
        SiteInteraction::Environment(environment) => {
            let (kind, mass, damping, stiffness, rest_point, exo, rot) = match environment {
                Environment::SpringDamper {
                    impedance,
                    rest,
                    exogenous,
                    rotation,
                } => (
                    "spring_damper",
                    impedance.mass,
                    impedance.damping,
                    impedance.stiffness,
                    *rest,
                    exogenous.clone(),
                    *rotation,
                ),
                other => (
                    match other {
                        Environment::CompliantWall(_) => "compliant_wall",
                        Environment::RigidWall(_) => "rigid_wall",
                        _ => "free",
                    },
                    0.0,
                    0.0,
                    0.0,
                    Vector::<N>::zeros(),
                    ForceProfile::Zero,
                    RotationalImpedance::NONE,
                ),
            };
            o.enumeration("environment.kind", "EnvironmentKind", kind);
            o.real("environment.mass", mass);
            o.real("environment.damping", damping);
            o.real("environment.stiffness", stiffness);
            o.enumeration("environment.rest.kind", "RestKind", rest);
            o.vector("environment.rest", &rest_point);
            profile(&mut o, "environment.exogenous", &exo)?;
            let wall = match environment {
                Environment::CompliantWall(w) | Environment::RigidWall(w) => *w,
                _ => teleop_sim::interaction::Wall {
                    point: Vector2::zeros(),
                    normal: Vector2::x(),
                    stiffness: 0.0,
                    damping: 0.0,
                },
            };
            o.xy("environment.wall.point", &wall.point);
            o.xy("environment.wall.normal", &wall.normal);
            o.real("environment.wall.stiffness", wall.stiffness);
            o.real("environment.wall.damping", wall.damping);
            rotation::<N>(&mut o, "environment", &rot);
        }
    }
    match *backend {
        BackendValues::Analytic {
            integrator,
            step,
            tolerance,
        } => {
            let kind = match integrator {
                Integrator::Rk4 => "rk4",
                Integrator::Rosenbrock { .. } => "rosenbrock",
            };
            o.enumeration("integrator.kind", "IntegratorKind", kind);
            o.real("integrator.step", step);
            o.real("integrator.tolerance", tolerance);
        }
        BackendValues::Rapier { step, rapier: r } => {
            o.real("integrator.step", step);
            o.integer("rapier.substeps", r.substeps)?;
            o.integer("rapier.solverIterations", r.solver_iterations)?;
            let scheme = match r.friction_scheme {
                FrictionSchemeName::LinearlyImplicit => "linearly_implicit",
                FrictionSchemeName::Explicit => "explicit",
            };
            o.enumeration("rapier.frictionScheme", "FrictionScheme", scheme);
            o.real(
                "rapier.contact.naturalFrequency",
                r.contact_natural_frequency,
            );
            o.real("rapier.contact.dampingRatio", r.contact_damping_ratio);
            o.real("rapier.tipRadius", r.tip_radius);
        }
    }
    Ok(o.0)
}
