//! From a parsed file to a validated run of one arm family: every value checked, naming the
//! key of the first problem.

use super::validate::*;
use super::*;
use crate::arm_model::ArmParameters;
use crate::family::{self, ArmFamily, FamilyVisitor};
use crate::friction::StribeckFriction;
use crate::interaction::{Environment, Hand, Impedance, RotationalImpedance, Wall, Xy};
use crate::plant::{ArmSpec, PlantKind, PlantSpec};
use teleop_core::{CartesianArm, ControllerConfig, Gains, Switches, Vector};

/// `environment.kind = "compliant_wall"` of either arm family.
pub(super) fn compliant_wall<const N: usize>(
    point: &Xy,
    normal: &Xy,
    stiffness: f64,
    damping: f64,
) -> Result<Environment<N>, ScenarioError> {
    Ok(Environment::CompliantWall(Wall {
        point: finite_xy("environment.point", point)?,
        normal: unit_normal("environment.normal", normal)?,
        stiffness: positive("environment.stiffness", stiffness)?,
        damping: non_negative("environment.damping", damping)?,
    }))
}

/// `environment.kind = "rigid_wall"` of either arm family: rapier's contact solver only.
pub(super) fn rigid_wall<const N: usize>(
    sim: &SimulationSection,
    point: &Xy,
    normal: &Xy,
) -> Result<Environment<N>, ScenarioError> {
    if sim.plant != PlantKind::Rapier {
        return Err(bad(
            "environment.kind",
            "rigid_wall needs plant = \"rapier\" (the analytic plant has no contact solver; \
             use compliant_wall)",
        ));
    }
    Ok(Environment::RigidWall(Wall {
        point: finite_xy("environment.point", point)?,
        normal: unit_normal("environment.normal", normal)?,
        stiffness: 0.0,
        damping: 0.0,
    }))
}

impl ScenarioFile {
    /// `simulation.coupling` or the mode's default (see [`Scenario::coupling`]).
    pub fn coupling(&self) -> Coupling {
        self.simulation.coupling()
    }

    /// The name of the arm family the file describes: the first registered family
    /// ([`family::NAMES`]) with as many joints as the master's arm has links (`[master.true]`,
    /// the two-link spelling, has two).
    pub fn family(&self) -> Result<&'static str, ScenarioError> {
        let n = joints(&self.master).ok_or_else(|| {
            bad(
                "master",
                "needs its arm: [master.arm] with links = [...] (or, for two-link arms, \
                 [master.true] with m1, m2, l1, l2)",
            )
        })?;
        if let Some(s) = joints(&self.slave).filter(|&s| s != n) {
            return Err(bad(
                "master.arm.links",
                format!("{n} links on the master, {s} on the slave: both arms have as many"),
            ));
        }
        family::NAMES
            .iter()
            .zip(family::JOINTS)
            .find(|(_, j)| **j == n)
            .map(|(name, _)| *name)
            .ok_or_else(|| {
                bad(
                    "master.arm.links",
                    format!(
                        "{n} links: no arm family has arms of {n} links (families: {})",
                        family::NAMES
                            .iter()
                            .zip(family::JOINTS)
                            .map(|(name, j)| format!("{name}, {j} links"))
                            .collect::<Vec<_>>()
                            .join("; ")
                    ),
                )
            })
    }

    /// Validates the file as its family ([`ScenarioFile::family`]) and runs `v` with the
    /// scenario.
    pub fn visit<V: ScenarioVisitor>(&self, v: V) -> Result<V::Output, ScenarioError> {
        struct Build<'a, V>(&'a ScenarioFile, V);
        impl<V: ScenarioVisitor> FamilyVisitor for Build<'_, V> {
            type Output = Result<V::Output, ScenarioError>;
            fn visit<const N: usize, F: ArmFamily<N>>(self) -> Self::Output {
                Ok(self.1.visit(self.0.build::<N, F>()?))
            }
        }
        let name = self.family()?;
        family::visit(name, Build(self, v)).map_err(|e| bad("master", e.to_string()))?
    }

    /// Validates every value as a scenario of family `F` and assembles the run.
    pub fn build<const N: usize, F: ArmFamily<N>>(&self) -> Result<Scenario<N, F>, ScenarioError> {
        if let Some(n) = joints(&self.master).filter(|&n| n != N) {
            return Err(bad(
                "master",
                format!(
                    "arms of {n} links: this needs the {} family, arms of {N} links",
                    F::NAME
                ),
            ));
        }
        let gravity = non_negative("gravity", self.gravity)?;
        let sim = &self.simulation;
        let settings = sim.loop_settings()?;
        let period = settings.controller_period;
        let c = &self.controller;
        let tol = positive("controller.singularity_tolerance", c.singularity_tolerance)?;
        let (master, nominal_m) = arm::<N, F>("master", &self.master, gravity, tol)?;
        let (slave, nominal_s) = arm::<N, F>("slave", &self.slave, gravity, tol)?;
        let x0m = master.arm(gravity).forward_kinematics(&master.initial_q);
        let x0s = slave.arm(gravity).forward_kinematics(&slave.initial_q);
        let angle = F::COORDINATES.iter().any(|c| c.is_angle);
        let h = &self.hand;
        let hand_imp = Impedance {
            mass: h.mass,
            damping: h.damping,
            stiffness: h.stiffness,
        };
        hand_imp.validate().map_err(|m| bad("hand", m))?;
        h.exogenous
            .validate()
            .map_err(|m| bad("hand.exogenous", m))?;
        let hand = Hand {
            impedance: hand_imp,
            rest: rest("hand.rest", &h.rest, x0m)?,
            exogenous: h.exogenous.clone(),
            rotation: rotation::<N, F>("hand.rotation", h.rotation)?,
        };
        let environment = match &self.environment {
            EnvironmentSection::SpringDamper {
                mass,
                damping,
                stiffness,
                rotation: rot,
                rest: r,
                exogenous,
            } => {
                let imp = Impedance {
                    mass: *mass,
                    damping: *damping,
                    stiffness: *stiffness,
                };
                imp.validate().map_err(|m| bad("environment", m))?;
                exogenous
                    .validate()
                    .map_err(|m| bad("environment.exogenous", m))?;
                Environment::SpringDamper {
                    impedance: imp,
                    rest: rest("environment.rest", r, x0s)?,
                    exogenous: exogenous.clone(),
                    rotation: rotation::<N, F>("environment.rotation", *rot)?,
                }
            }
            EnvironmentSection::CompliantWall {
                point,
                normal,
                stiffness,
                damping,
            } => compliant_wall(point, normal, *stiffness, *damping)?,
            EnvironmentSection::RigidWall { point, normal } => rigid_wall(sim, point, normal)?,
            EnvironmentSection::Free => Environment::Free,
        };
        let g = &c.gains;
        let m = |key: &str, l: &GainList| gain::<N>(&format!("controller.gains.{key}"), l);
        let gains = Gains {
            kmv: m("kmv", &g.kmv)?,
            kmp: m("kmp", &g.kmp)?,
            ksv: m("ksv", &g.ksv)?,
            ksp: m("ksp", &g.ksp)?,
            cmf: m("cmf", &g.cmf)?,
            csf: m("csf", &g.csf)?,
            lm: m("lm", &g.lm)?,
            ls: m("ls", &g.ls)?,
            gamma: c.gamma,
        };
        if !c.gamma.is_finite() {
            return Err(bad("controller.gamma", "must be finite"));
        }
        let filters = filter_cutoffs(&c.filters, sim.mode, period)?;
        let r = &self.rapier;
        positive(
            "rapier.contact_natural_frequency",
            r.contact_natural_frequency,
        )?;
        positive("rapier.contact_damping_ratio", r.contact_damping_ratio)?;
        if r.solver_iterations == 0 {
            return Err(bad("rapier.solver_iterations", "must be at least 1"));
        }
        positive(
            "summary.settle_time",
            self.summary.settle_time + f64::MIN_POSITIVE,
        )?;
        let scenario = Scenario {
            file: self.clone(),
            plant: PlantSpec {
                gravity,
                master,
                slave,
                hand,
                environment,
            },
            controller: ControllerConfig {
                master: nominal_m,
                slave: nominal_s,
                gains,
                switches: Switches {
                    observer: c.observer,
                    acceleration_terms: c.acceleration_terms,
                },
                filters,
            },
            settings,
        };
        if angle {
            check_loop_inertia(&scenario)?;
        }
        Ok(scenario)
    }
}

/// One arm of `[side]`: its spec and the controller's nominal model, checked.
fn arm<const N: usize, F: ArmFamily<N>>(
    side: &str,
    a: &ArmSection,
    gravity: f64,
    tol: f64,
) -> Result<(ArmSpec<N, F>, F::Arm), ScenarioError> {
    let true_field = if a.arm.is_some() {
        format!("{side}.arm")
    } else {
        format!("{side}.true")
    };
    let true_params = family_params::<N, F>(&true_field, &true_links::<N>(side, a)?)?;
    let nominal_field = format!("{side}.nominal");
    let nominal_params = family_params::<N, F>(
        &nominal_field,
        &nominal_links::<N>(&nominal_field, &a.nominal)?,
    )?;
    non_negative(&format!("{side}.payload"), a.payload)?;
    let q0 = vector::<N>(&format!("{side}.initial_q_deg"), &a.initial_q_deg)?.map(f64::to_radians);
    let f = &a.friction;
    let per_joint = |key: &str, v: &[f64]| vector::<N>(&format!("{side}.friction.{key}"), v);
    let (fc, fs, fv, vs) = (
        per_joint("coulomb", &f.coulomb)?,
        per_joint("static", &f.static_)?,
        per_joint("viscous", &f.viscous)?,
        per_joint("stribeck_velocity", &f.stribeck_velocity)?,
    );
    let friction = StribeckFriction::from_columns([&fc, &fs, &fv, &vs], f.epsilon)
        .map_err(|m| bad(format!("{side}.friction"), m))?;
    let disturbance = match &a.constant_disturbance {
        None => Vector::<N>::zeros(),
        Some(d) => vector::<N>(&format!("{side}.constant_disturbance"), d)?,
    };
    let spec = ArmSpec {
        params: true_params,
        payload: a.payload,
        friction,
        initial_q: q0,
        disturbance,
    };
    let nominal = nominal_params.nominal_model(gravity, tol);
    // The pose check depends on the joint angles and the tolerance only, not on the masses:
    // the true model without its payload checks the true arm.
    let true_model = true_params.nominal_model(gravity, tol);
    for (which, model) in [("true", true_model), ("nominal", nominal)] {
        if let Err(e) = model.check_pose(&q0) {
            return Err(bad(
                format!("{side}.initial_q_deg"),
                format!("singular initial pose for the {which} model: {e}"),
            ));
        }
    }
    Ok((spec, nominal))
}

/// A spring's rest point: `(x, y)` given or the initial tip; any further coordinate (an
/// angle) rests at its initial value.
fn rest<const N: usize>(
    field: &str,
    r: &RestPosition,
    initial: Vector<N>,
) -> Result<Vector<N>, ScenarioError> {
    match r {
        RestPosition::Named(RestName::Initial) => Ok(initial),
        RestPosition::Point(p) => {
            let p = finite_xy(field, p)?;
            let mut out = initial;
            out[0] = p.x;
            out[1] = p.y;
            Ok(out)
        }
    }
}

/// The rotational impedance `field` on the angle coordinate: required where the family has
/// one, refused where it has none.
fn rotation<const N: usize, F: ArmFamily<N>>(
    field: &str,
    r: Option<RotationSection>,
) -> Result<RotationalImpedance, ScenarioError> {
    let angle = F::COORDINATES.iter().any(|c| c.is_angle);
    match (r, angle) {
        (Some(r), true) => {
            let r = RotationalImpedance::from(r);
            r.validate().map_err(|m| bad(field, m))?;
            Ok(r)
        }
        (None, false) => Ok(RotationalImpedance::NONE),
        (None, true) => Err(bad(
            field,
            format!(
                "missing: the {} arms' tip has an angle coordinate; give rotation = {{ \
                 damping, stiffness }} (and optionally inertia)",
                F::LABEL
            ),
        )),
        (Some(_), false) => Err(bad(
            field,
            format!(
                "the {} arms' tip has no angle coordinate: remove the key",
                F::LABEL
            ),
        )),
    }
}

/// The continuous loop needs a loop inertia with eigenvalues in the right half-plane (see
/// [`loop_inertia`]). Checked for families with an angle coordinate only: there the common
/// rotation of both tips has no inertia of its own in the loop, and nominal errors decide the
/// sign. On `x, y` alone the hand's and environment's masses keep it away from zero for the
/// shipped scenarios, and two-link files never had this check (sweeps over those masses
/// keep running the cases they always ran).
fn check_loop_inertia<const N: usize, F: ArmFamily<N>>(
    scenario: &Scenario<N, F>,
) -> Result<(), ScenarioError> {
    let e = scenario
        .initial_loop_inertia()
        .map_err(|err| bad("master.initial_q_deg", err.to_string()))?;
    let margin = loop_inertia_margin(&e);
    if margin.is_nan() {
        return Err(bad(
            "master.nominal",
            "the loop inertia E of the nominal and true arms at the initial poses has no \
             computable eigenvalues (an entry is not finite: masses, lengths or inertias \
             out of any physical range)",
        ));
    }
    if margin <= 0.0 {
        return Err(bad(
            "master.nominal",
            format!(
                "with acceleration_terms the loop inertia E of the nominal and true arms has \
                 an eigenvalue of real part {margin:.4} ≤ 0 at the initial poses: the common \
                 rotation φ of both tips has no inertia in the loop, and the continuous \
                 loop diverges within milliseconds. Nominal wrist links (master.nominal / \
                 slave.nominal links[2]) lighter than the true ones push it below zero: use \
                 nominal wrists at least as heavy as the true ones, or set \
                 controller.acceleration_terms = false (docs/src/theory/three-links.md)"
            ),
        ));
    }
    Ok(())
}
