//! The one mapping from a scenario (`teleop_sim::scenario::Scenario`) to a site FMU's
//! parameter start values, by variable name and typed: every value a plant FMU gets comes from
//! the scenario TOML through here (the SSP exporter and the FMU master call it, and the
//! tables take their start values from `scenarios/paper.toml` through it).

use crate::table::{MAX_PROFILE_POINTS, enum_value};
use modeldesc::Start;
use nalgebra::Vector2;
use teleop_sim::integrator::Integrator;
use teleop_sim::interaction::{Environment, ForceProfile};
use teleop_sim::plant::{ArmSpec, Side};
use teleop_sim::scenario::{
    EnvironmentSection, FrictionSchemeName, RestName, RestPosition, Scenario,
};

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

fn arm(o: &mut Out, gravity: f64, a: &ArmSpec) {
    o.real("gravity", gravity);
    o.real("arm.m1", a.params.m1);
    o.real("arm.m2", a.params.m2);
    o.real("arm.l1", a.params.l1);
    o.real("arm.l2", a.params.l2);
    o.real("arm.payload", a.payload);
    o.xy("arm.disturbance", &a.disturbance);
    o.xy("arm.initialQ", &a.initial_q);
    let j = &a.friction.joints;
    o.arr("friction.coulomb", &[j[0].coulomb, j[1].coulomb]);
    o.arr("friction.static", &[j[0].r#static, j[1].r#static]);
    o.arr("friction.viscous", &[j[0].viscous, j[1].viscous]);
    o.arr(
        "friction.stribeckVelocity",
        &[j[0].stribeck_velocity, j[1].stribeck_velocity],
    );
    o.real("friction.epsilon", a.friction.epsilon);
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

fn rest_kind(r: &RestPosition) -> &'static str {
    match r {
        RestPosition::Named(RestName::Initial) => "initial",
        RestPosition::Point(_) => "point",
    }
}

/// The start value of every parameter of the site FMU of `side` and `backend` for
/// `scenario`, by variable name (inputs and outputs have none here). Parameters a kind does
/// not use (a sine's amplitude under a constant profile, the wall under a spring-damper)
/// get 0. Fails, naming the field, for what the FMU cannot represent (a piecewise-linear
/// profile of more than [`MAX_PROFILE_POINTS`] points).
pub fn start_values(
    scenario: &Scenario,
    side: Side,
    backend: Backend,
) -> Result<Vec<(String, Start)>, String> {
    let plant = &scenario.plant;
    let mut o = Out(Vec::new());
    match side {
        Side::Master => {
            arm(&mut o, plant.gravity, &plant.master);
            let h = &plant.hand;
            o.real("hand.mass", h.impedance.mass);
            o.real("hand.damping", h.impedance.damping);
            o.real("hand.stiffness", h.impedance.stiffness);
            o.enumeration(
                "hand.rest.kind",
                "RestKind",
                rest_kind(&scenario.file.hand.rest),
            );
            o.xy("hand.rest", &h.rest);
            profile(&mut o, "hand.exogenous", &h.exogenous)?;
        }
        Side::Slave => {
            arm(&mut o, plant.gravity, &plant.slave);
            let (kind, mass, damping, stiffness, rest, exo) = match &plant.environment {
                Environment::SpringDamper {
                    impedance,
                    rest,
                    exogenous,
                    ..
                } => (
                    "spring_damper",
                    impedance.mass,
                    impedance.damping,
                    impedance.stiffness,
                    *rest,
                    exogenous.clone(),
                ),
                Environment::CompliantWall(_) => (
                    "compliant_wall",
                    0.0,
                    0.0,
                    0.0,
                    Vector2::zeros(),
                    ForceProfile::Zero,
                ),
                Environment::RigidWall(_) => (
                    "rigid_wall",
                    0.0,
                    0.0,
                    0.0,
                    Vector2::zeros(),
                    ForceProfile::Zero,
                ),
                Environment::Free => ("free", 0.0, 0.0, 0.0, Vector2::zeros(), ForceProfile::Zero),
            };
            o.enumeration("environment.kind", "EnvironmentKind", kind);
            o.real("environment.mass", mass);
            o.real("environment.damping", damping);
            o.real("environment.stiffness", stiffness);
            let rk = match &scenario.file.environment {
                EnvironmentSection::SpringDamper { rest, .. } => rest_kind(rest),
                _ => "point",
            };
            o.enumeration("environment.rest.kind", "RestKind", rk);
            o.xy("environment.rest", &rest);
            profile(&mut o, "environment.exogenous", &exo)?;
            let wall = match &plant.environment {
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
        }
    }
    match backend {
        Backend::Analytic => {
            let kind = match scenario.settings.integrator {
                Integrator::Rk4 => "rk4",
                Integrator::Rosenbrock { .. } => "rosenbrock",
            };
            o.enumeration("integrator.kind", "IntegratorKind", kind);
            o.real("integrator.step", scenario.settings.step);
            o.real("integrator.tolerance", scenario.file.simulation.tolerance);
        }
        Backend::Rapier => {
            let r = &scenario.file.rapier;
            o.real("integrator.step", scenario.settings.step);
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
