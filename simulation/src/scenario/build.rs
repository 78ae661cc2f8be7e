//! From a parsed file to a validated run.

use super::validate::*;
use super::*;
use crate::cosim::Coupling;
use crate::family::{ThreeLink, TwoLink};
use crate::friction::{JointFriction, StribeckFriction};
use crate::interaction::{Environment, Hand, Impedance, RotationalImpedance, Wall, Xy};
use crate::plant::{ArmSpec, PlantKind, PlantSpec};
use nalgebra::Vector2;
use teleop_core::{
    CartesianArm, ControllerConfig, Gains, PlanarArm, Switches, TwoLinkArm, Vector, theorem,
};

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

    /// Validates every value and assembles the run.
    pub fn build(&self) -> Result<Scenario, ScenarioError> {
        let gravity = non_negative("gravity", self.gravity)?;
        let sim = &self.simulation;
        let settings = sim.loop_settings()?;
        let period = settings.controller_period;

        let c = &self.controller;
        let tol = positive("controller.singularity_tolerance", c.singularity_tolerance)?;
        let arm = |side: &str,
                   a: &ArmSection|
         -> Result<(ArmSpec<2, TwoLink>, TwoLinkArm), ScenarioError> {
            params(&format!("{side}.true"), &a.true_params)?;
            params(&format!("{side}.nominal"), &a.nominal)?;
            non_negative(&format!("{side}.payload"), a.payload)?;
            let q0 =
                finite_xy(&format!("{side}.initial_q_deg"), &a.initial_q_deg)?.map(f64::to_radians);
            let f = &a.friction;
            let friction = StribeckFriction {
                joints: std::array::from_fn(|i| JointFriction {
                    coulomb: f.coulomb[i],
                    r#static: f.static_[i],
                    viscous: f.viscous[i],
                    stribeck_velocity: f.stribeck_velocity[i],
                }),
                epsilon: f.epsilon,
            };
            friction
                .validate()
                .map_err(|m| bad(format!("{side}.friction"), m))?;
            let spec = ArmSpec {
                params: a.true_params,
                payload: a.payload,
                friction,
                initial_q: q0,
                disturbance: finite_xy(
                    &format!("{side}.constant_disturbance"),
                    &a.constant_disturbance,
                )?,
            };
            let mut nominal = TwoLinkArm::new(a.nominal, gravity);
            nominal.singularity_tolerance = tol;
            for (which, model) in [("true", spec.arm(gravity)), ("nominal", nominal)] {
                let mut model = model;
                model.singularity_tolerance = tol;
                if let Err(e) = model.check_pose(&q0) {
                    return Err(bad(
                        format!("{side}.initial_q_deg"),
                        format!("singular initial pose for the {which} model: {e}"),
                    ));
                }
            }
            Ok((spec, nominal))
        };
        let (master, nominal_m) = arm("master", &self.master)?;
        let (slave, nominal_s) = arm("slave", &self.slave)?;
        let x0m = master.arm(gravity).forward_kinematics(&master.initial_q);
        let x0s = slave.arm(gravity).forward_kinematics(&slave.initial_q);
        let rest = |field: &str, r: &RestPosition, initial: Vector2<f64>| match r {
            RestPosition::Named(RestName::Initial) => Ok(initial),
            RestPosition::Point(p) => finite_xy(field, p),
        };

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
            rotation: RotationalImpedance::NONE,
        };
        let environment = match &self.environment {
            EnvironmentSection::SpringDamper {
                mass,
                damping,
                stiffness,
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
                    rotation: RotationalImpedance::NONE,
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
        let gains = Gains {
            kmv: g.kmv.matrix(),
            kmp: g.kmp.matrix(),
            ksv: g.ksv.matrix(),
            ksp: g.ksp.matrix(),
            cmf: g.cmf.matrix(),
            csf: g.csf.matrix(),
            lm: g.lm.matrix(),
            ls: g.ls.matrix(),
            gamma: c.gamma,
        };
        for (name, m) in gains.matrices() {
            let field = format!("controller.gains.{}", name.to_lowercase());
            if !m.iter().all(|v| v.is_finite()) {
                return Err(bad(field, "entries must be finite"));
            }
            let lmin = theorem::sym_eig_min(m);
            if lmin <= 0.0 {
                return Err(bad(
                    field,
                    format!(
                        "not positive definite (smallest eigenvalue of its symmetric part {lmin:.6})"
                    ),
                ));
            }
        }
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
        Ok(Scenario {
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
        })
    }
}

impl LinkScenarioFile {
    /// Validates every value and assembles the run.
    pub fn build(&self) -> Result<ThreeLinkScenario, ScenarioError> {
        const N: usize = THREE;
        let gravity = non_negative("gravity", self.gravity)?;
        let sim = &self.simulation;
        let settings = sim.loop_settings()?;
        let period = settings.controller_period;
        let c = &self.controller;
        let tol = positive("controller.singularity_tolerance", c.singularity_tolerance)?;
        type Built = (ArmSpec<N, ThreeLink>, PlanarArm<N>);
        let arm = |side: &str, a: &LinkArmSection| -> Result<Built, ScenarioError> {
            let true_links = links::<N>(&format!("{side}.arm"), &a.arm)?;
            let nominal_links = links::<N>(&format!("{side}.nominal"), &a.nominal)?;
            non_negative(&format!("{side}.payload"), a.payload)?;
            let q0 = vector::<N>(&format!("{side}.initial_q_deg"), &a.initial_q_deg)?
                .map(f64::to_radians);
            let f = &a.friction;
            let per_joint =
                |key: &str, v: &[f64]| vector::<N>(&format!("{side}.friction.{key}"), v);
            let (fc, fs, fv, vs) = (
                per_joint("coulomb", &f.coulomb)?,
                per_joint("static", &f.static_)?,
                per_joint("viscous", &f.viscous)?,
                per_joint("stribeck_velocity", &f.stribeck_velocity)?,
            );
            let friction = StribeckFriction {
                joints: std::array::from_fn(|i| JointFriction {
                    coulomb: fc[i],
                    r#static: fs[i],
                    viscous: fv[i],
                    stribeck_velocity: vs[i],
                }),
                epsilon: f.epsilon,
            };
            friction
                .validate()
                .map_err(|m| bad(format!("{side}.friction"), m))?;
            let disturbance = match &a.constant_disturbance {
                None => Vector::<N>::zeros(),
                Some(d) => vector::<N>(&format!("{side}.constant_disturbance"), d)?,
            };
            let spec = ArmSpec {
                params: true_links,
                payload: a.payload,
                friction,
                initial_q: q0,
                disturbance,
            };
            let mut nominal = PlanarArm::new(nominal_links, gravity);
            nominal.singularity_tolerance = tol;
            let mut true_model: PlanarArm<N> = spec.arm(gravity);
            true_model.singularity_tolerance = tol;
            for (which, model) in [("true", true_model), ("nominal", nominal)] {
                if let Err(e) = model.check_pose(&q0) {
                    return Err(bad(
                        format!("{side}.initial_q_deg"),
                        format!("singular initial pose for the {which} model: {e}"),
                    ));
                }
            }
            Ok((spec, nominal))
        };
        let (master, nominal_m) = arm("master", &self.master)?;
        let (slave, nominal_s) = arm("slave", &self.slave)?;
        let x0m = master.arm(gravity).forward_kinematics(&master.initial_q);
        let x0s = slave.arm(gravity).forward_kinematics(&slave.initial_q);
        // The rest point on x, y; the rest angle is the initial φ.
        let rest = |field: &str,
                    r: &RestPosition,
                    initial: Vector<N>|
         -> Result<Vector<N>, ScenarioError> {
            match r {
                RestPosition::Named(RestName::Initial) => Ok(initial),
                RestPosition::Point(p) => {
                    let p = finite_xy(field, p)?;
                    Ok(Vector::<N>::new(p.x, p.y, initial[2]))
                }
            }
        };
        let rotation =
            |field: &str, r: RotationSection| -> Result<RotationalImpedance, ScenarioError> {
                let r = RotationalImpedance::from(r);
                r.validate().map_err(|m| bad(field, m))?;
                Ok(r)
            };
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
            rotation: rotation("hand.rotation", h.rotation)?,
        };
        let environment = match &self.environment {
            LinkEnvironmentSection::SpringDamper {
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
                    rotation: rotation("environment.rotation", *rot)?,
                }
            }
            LinkEnvironmentSection::CompliantWall {
                point,
                normal,
                stiffness,
                damping,
            } => compliant_wall(point, normal, *stiffness, *damping)?,
            LinkEnvironmentSection::RigidWall { point, normal } => rigid_wall(sim, point, normal)?,
            LinkEnvironmentSection::Free => Environment::Free,
        };
        let g = &c.gains;
        let m = |key: &str, l: &GainList| l.matrix::<N>(&format!("controller.gains.{key}"));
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
        for (name, mat) in gains.matrices() {
            let field = format!("controller.gains.{}", name.to_lowercase());
            let lmin = theorem::sym_eig_min(mat);
            if lmin <= 0.0 {
                return Err(bad(
                    field,
                    format!(
                        "not positive definite (smallest eigenvalue of its symmetric part {lmin:.6})"
                    ),
                ));
            }
        }
        if !c.gamma.is_finite() {
            return Err(bad("controller.gamma", "must be finite"));
        }
        let filters = filter_cutoffs(&c.filters, sim.mode, period)?;
        positive(
            "summary.settle_time",
            self.summary.settle_time + f64::MIN_POSITIVE,
        )?;
        let scenario = ThreeLinkScenario {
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
        // The continuous loop needs a loop inertia with eigenvalues in the right half-plane
        // (see [`loop_inertia`]); without the acceleration terms it is block-diagonal.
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
        Ok(scenario)
    }
}
