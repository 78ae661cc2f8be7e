//! [`RapierPlant`]: the master and slave arms in rapier2d, implementing
//! [`teleop_sim::plant::Plant`], for arms of `N` links ([`crate::multibody_arm`]: the two-link
//! point masses by default, or `[PlanarLink; N]`).
//!
//! Per plant step `dt`, `substeps` times (`h = dt / substeps`), with the state at the start of
//! the substep:
//!
//! - command torque `τ_cmd`: `Jᵀ f` through the **true** Jacobian for
//!   [`Command::CartesianForce`], as given for [`Command::JointTorque`] (for three links the
//!   task space is `(x, y, φ)`: the `φ` component is a torque on the last link, which `Jᵀ`'s
//!   row of ones maps to every joint);
//! - interaction forces as force laws at the end effector, through `Jᵀ`: the hand's
//!   `fh*(t) − bh x' − kh (x − rest)` on the master, `−fe` without inertia on the slave
//!   (spring–damper environment, penalty wall), on `φ` the rotational spring–damper
//!   ([`teleop_sim::interaction::RotationalImpedance`]) as a torque on the last link; their
//!   masses are attached at the tip as weightless inertia (see [`crate::multibody_arm`]);
//! - the arm's unmeasured constant disturbance force `ArmSpec::disturbance` at the tip;
//! - Stribeck friction `τ_f(q')` per [`FrictionScheme`];
//!
//! then rapier's pipeline is stepped by `h`. A [`Environment::RigidWall`] is a fixed half-space
//! collider touched only by the slave's tip ball on its last link (collision groups; the master
//! has no collider);
//! its force is the contact impulse summed over the step divided by `dt`.
//!
//! Sensors after a step: `q`, `q'` from the multibody, `x`, `x'` from the true kinematics,
//! `x'' = (x'(t+dt) − x'(t)) / dt` realised by the step (rapier's
//! `generalized_acceleration()` is the last internal substep's, not the step's), and the forces
//! of [`teleop_sim::interaction`] at the new state with that `x''`: `fh = … − mh x''`,
//! `fe = … + me x''`, or for the rigid wall `fe = −(wall impulse on the tip)/dt`.

use crate::error::BuildError;
use crate::joint_friction::friction_slope;
use crate::multibody_arm::{JointReading, MultibodyArm, attached_inertia};
use crate::settings::{FrictionScheme, RapierSettings};
use crate::world::World;
use nalgebra::Vector2;
use rapier2d_f64::prelude::*;
use teleop_core::{CartesianArm, Matrix};
use teleop_sim::analytic_plant::{AnalyticArm, JointState};
use teleop_sim::arm_site::Interaction;
use teleop_sim::family::{ArmFamily, TwoLink};
use teleop_sim::interaction::{Environment, Hand, Wall, embed, planar};
use teleop_sim::plant::{
    ArmSpec, Command, Commands, ContactReport, Plant, PlantError, PlantSpec, Sensors, Side,
    SideSensors,
};

/// The rigid wall's rapier objects.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RigidWallColliders {
    pub(crate) wall: Wall,
    pub(crate) tip: ColliderHandle,
    pub(crate) surface: ColliderHandle,
}

/// The master–slave plant simulated by rapier2d (f64), with `N` joints per arm and arm
/// parameters `P` (the paper's two-link point masses by default).
pub struct RapierPlant<const N: usize, F: ArmFamily<N>> {
    world: World,
    settings: RapierSettings,
    master: MultibodyArm<N, F>,
    slave: MultibodyArm<N, F>,
    hand: Hand<N>,
    environment: Environment<N>,
    rigid_wall: Option<RigidWallColliders>,
    time: f64,
    steps: u64,
    commands: Commands<N>,
    sensors: Sensors<N>,
    contact: ContactReport<N>,
}

/// Collision group of the wall; the slave's tip is in [`TIP_GROUP`]. Each only sees the other.
const WALL_GROUP: Group = Group::GROUP_1;
/// Collision group of the slave's end-effector ball.
const TIP_GROUP: Group = Group::GROUP_2;

pub(crate) fn validate_arm<const N: usize, F: ArmFamily<N>>(
    side: &'static str,
    a: &ArmSpec<N, F>,
) -> Result<(), BuildError> {
    crate::multibody_arm::check_params::<N, F>(side, &a.params)?;
    if !(a.payload.is_finite() && a.payload >= 0.0) {
        return Err(BuildError::Payload {
            side,
            value: a.payload,
        });
    }
    for index in 0..N {
        if !a.initial_q[index].is_finite() {
            return Err(BuildError::InitialPose {
                side,
                index,
                value: a.initial_q[index],
            });
        }
    }
    if !a.disturbance.iter().all(|v| v.is_finite()) {
        return Err(BuildError::Disturbance {
            side,
            value: a.disturbance.iter().copied().collect(),
        });
    }
    a.friction
        .validate()
        .map_err(|message| BuildError::Friction { side, message })
}

pub(crate) fn validate_wall(w: &Wall) -> Result<(), BuildError> {
    let e = |m: String| Err(BuildError::Environment(m));
    if !(w.point.iter().all(|v| v.is_finite())) {
        return e(format!("wall point {:?} must be finite", w.point));
    }
    let norm = w.normal.norm();
    if !norm.is_finite() || (norm - 1.0).abs() >= 1e-9 {
        return e(format!(
            "wall normal {:?} must be a unit vector (norm {})",
            w.normal,
            w.normal.norm()
        ));
    }
    for (n, v) in [("stiffness", w.stiffness), ("damping", w.damping)] {
        if !(v.is_finite() && v >= 0.0) {
            return e(format!("wall {n} = {v} must be finite and ≥ 0"));
        }
    }
    Ok(())
}

/// Checks a plant specification, naming the first bad field.
pub fn validate_spec<const N: usize, F: ArmFamily<N>>(
    spec: &PlantSpec<N, F>,
) -> Result<(), BuildError> {
    if !spec.gravity.is_finite() {
        return Err(BuildError::Gravity(spec.gravity));
    }
    validate_arm("master", &spec.master)?;
    validate_arm("slave", &spec.slave)?;
    spec.hand.validate().map_err(BuildError::Hand)?;
    spec.hand
        .exogenous
        .validate()
        .map_err(|m| BuildError::Hand(format!("exogenous force: {m}")))?;
    if !spec.hand.rest.iter().all(|v| v.is_finite()) {
        return Err(BuildError::Hand(format!(
            "rest {:?} must be finite",
            spec.hand.rest
        )));
    }
    match &spec.environment {
        Environment::SpringDamper {
            impedance,
            rest,
            exogenous,
            rotation,
        } => {
            impedance.validate().map_err(BuildError::Environment)?;
            rotation
                .validate()
                .map_err(|m| BuildError::Environment(format!("rotation.{m}")))?;
            exogenous
                .validate()
                .map_err(|m| BuildError::Environment(format!("exogenous force: {m}")))?;
            if !rest.iter().all(|v| v.is_finite()) {
                return Err(BuildError::Environment(format!(
                    "rest {rest:?} must be finite"
                )));
            }
        }
        Environment::CompliantWall(w) | Environment::RigidWall(w) => validate_wall(w)?,
        Environment::Free => {}
    }
    Ok(())
}

pub(crate) fn to_na(v: Vector) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}

impl<const N: usize, F: ArmFamily<N>> RapierPlant<N, F> {
    /// Builds the plant at its initial state (at rest, zero commands).
    pub fn new(spec: &PlantSpec<N, F>, settings: RapierSettings) -> Result<Self, BuildError> {
        settings.validate()?;
        validate_spec(spec)?;
        let mut world = World::new(spec.gravity, &settings);
        let master = MultibodyArm::build(
            "master",
            &spec.master,
            &attached_inertia(&Interaction::Hand(&spec.hand)),
            spec.gravity,
            &mut world.bodies,
            &mut world.multibody_joints,
        )?;
        let slave = MultibodyArm::build(
            "slave",
            &spec.slave,
            &attached_inertia(&Interaction::Environment(&spec.environment)),
            spec.gravity,
            &mut world.bodies,
            &mut world.multibody_joints,
        )?;
        let rigid_wall = match &spec.environment {
            Environment::RigidWall(w) => Some(Self::build_wall(&mut world, &slave, w, &settings)),
            _ => None,
        };
        // A zero-length step makes rapier apply the new bodies' mass properties and build the
        // contact graph; nothing moves.
        world.step(0.0);
        let mut plant = Self {
            world,
            settings,
            master,
            slave,
            hand: spec.hand.clone(),
            environment: spec.environment.clone(),
            rigid_wall,
            time: 0.0,
            steps: 0,
            commands: Commands::zero(),
            sensors: Sensors {
                master: zero_sensors(),
                slave: zero_sensors(),
            },
            contact: ContactReport::default(),
        };
        plant.initial_sensors().map_err(BuildError::InitialState)?;
        Ok(plant)
    }

    pub(crate) fn build_wall(
        world: &mut World,
        slave: &MultibodyArm<N, F>,
        w: &Wall,
        settings: &RapierSettings,
    ) -> RigidWallColliders {
        let r = settings.tip_radius;
        // The half-space surface sits r behind the wall point, so the ball of radius r
        // touches it exactly when the end-effector point reaches the wall point.
        let origin = w.point - w.normal * r;
        let body = world
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(Vector::new(origin.x, origin.y)));
        let surface =
            ColliderBuilder::new(SharedShape::halfspace(Vector::new(w.normal.x, w.normal.y)))
                .friction(0.0)
                .collision_groups(InteractionGroups::new(
                    WALL_GROUP,
                    TIP_GROUP,
                    InteractionTestMode::And,
                ));
        let surface = world
            .colliders
            .insert_with_parent(surface, body, &mut world.bodies);
        // Density 0: the collider adds no mass to the last link. Frictionless, like the
        // penalty wall.
        let tip = ColliderBuilder::ball(r)
            .translation(Vector::new(slave.tip_offset(), 0.0))
            .density(0.0)
            .friction(0.0)
            .collision_groups(InteractionGroups::new(
                TIP_GROUP,
                WALL_GROUP,
                InteractionTestMode::And,
            ));
        let tip = world
            .colliders
            .insert_with_parent(tip, slave.last_link(), &mut world.bodies);
        RigidWallColliders {
            wall: *w,
            tip,
            surface,
        }
    }

    /// The settings the plant was built with.
    pub fn settings(&self) -> &RapierSettings {
        &self.settings
    }

    /// One arm's rapier handles and true model.
    pub fn arm(&self, side: Side) -> &MultibodyArm<N, F> {
        match side {
            Side::Master => &self.master,
            Side::Slave => &self.slave,
        }
    }

    /// Joint positions and velocities of one arm, read from its multibody.
    pub fn joint_reading(&self, side: Side) -> JointReading<N> {
        self.arm(side).joints(&self.world.multibody_joints)
    }

    /// Joint states `[master, slave]`, in the analytic plant's type.
    pub fn joint_states(&self) -> [JointState<N>; 2] {
        [Side::Master, Side::Slave].map(|s| {
            let r = self.joint_reading(s);
            JointState { q: r.q, qd: r.qd }
        })
    }

    /// Rapier's joint-space mass matrix of one arm at its current pose (including the mass
    /// attached at the tip as `m_a JᵀJ`).
    pub fn mass_matrix(&mut self, side: Side) -> Option<Matrix<N>> {
        let arm = *self.arm(side);
        arm.mass_matrix(&self.world.bodies, &mut self.world.multibody_joints)
    }

    /// Rapier's tip Jacobian of one arm (from its multibody's body Jacobian).
    pub fn rapier_tip_jacobian(&self, side: Side) -> Matrix<N> {
        self.arm(side)
            .tip_jacobian(&self.world.bodies, &self.world.multibody_joints)
    }

    /// Rapier's per-DoF `[damping, armature, dry friction]` of one arm.
    pub fn dof_extras(&self, side: Side) -> [teleop_core::Vector<N>; 3] {
        self.arm(side).dof_extras(&self.world.multibody_joints)
    }

    /// Moves one arm to a joint state; `x''` and the forces are re-evaluated from the true
    /// model's instantaneous response, as at time zero.
    pub fn set_joint_state(&mut self, side: Side, state: &JointState<N>) -> Result<(), PlantError> {
        let arm = *self.arm(side);
        arm.set_joints(
            &mut self.world.bodies,
            &mut self.world.multibody_joints,
            &JointReading {
                q: state.q,
                qd: state.qd,
            },
        );
        // A zero-length pipeline step applies the pose change (mass properties, contacts).
        self.world.step(0.0);
        self.initial_sensors()
    }

    /// End-effector position on one arm's last link body as rapier holds it (for checking that
    /// rapier's forward kinematics match the true model).
    pub fn rapier_tip(&self, side: Side) -> Vector2<f64> {
        self.arm(side).tip_from_bodies(&self.world.bodies)
    }

    fn command(&self, side: Side) -> Command<N> {
        match side {
            Side::Master => self.commands.master,
            Side::Slave => self.commands.slave,
        }
    }

    /// The interaction force on the arm's tip without its inertial part (N).
    fn external_force(
        &self,
        side: Side,
        t: f64,
        x: &teleop_core::Vector<N>,
        xd: &teleop_core::Vector<N>,
    ) -> teleop_core::Vector<N> {
        match side {
            Side::Master => self.hand.force_without_inertia(t, x, xd),
            // The environment's force on the slave is −fe (zero for the rigid wall: the
            // contact solver supplies it).
            Side::Slave => -self.environment.force_without_inertia(t, x, xd),
        }
    }

    /// Applies command, interaction and friction torques for the next pipeline call.
    fn apply_torques(&mut self, side: Side, t: f64) {
        let arm = *self.arm(side);
        let r = arm.joints(&self.world.multibody_joints);
        let (x, xd) = arm.cartesian(&r);
        let jt = arm.model.jacobian(&r.q).transpose();
        let tau_cmd = match self.command(side) {
            Command::CartesianForce(f) => jt * f,
            Command::JointTorque(tau) => tau,
        };
        let friction = arm.spec.friction.torque(&r.qd);
        let explicit_friction = match self.settings.friction_scheme {
            FrictionScheme::Explicit => friction,
            FrictionScheme::LinearlyImplicit => {
                // Rapier's implicit damping takes the (non-negative) slope; the rest of the
                // friction is applied explicitly.
                let d = friction_slope(&arm.spec.friction, &r.qd).map(|s| s.max(0.0));
                arm.set_damping(&mut self.world.multibody_joints, &d);
                friction - d.component_mul(&r.qd)
            }
        };
        // The spec's unmeasured disturbance acts at the tip like the interaction force.
        let f_tip = self.external_force(side, t, &x, &xd) + arm.spec.disturbance;
        let tau = tau_cmd + jt * f_tip - explicit_friction;
        arm.set_joint_torques(&mut self.world.bodies, &tau);
    }

    /// The rigid wall's contact impulse on the slave's tip during the last pipeline call.
    fn wall_impulse_on_tip(&self) -> Vector2<f64> {
        wall_impulse_on_tip(&self.world, self.rigid_wall.as_ref())
    }

    /// Sensors and contact at the initial state: `x''` and the forces from the true model's
    /// instantaneous response (no step has been realised yet).
    fn initial_sensors(&mut self) -> Result<(), PlantError> {
        let mut out = [zero_sensors(); 2];
        for (k, side) in [Side::Master, Side::Slave].into_iter().enumerate() {
            let arm = *self.arm(side);
            let r = arm.joints(&self.world.multibody_joints);
            let analytic = AnalyticArm {
                model: arm.model,
                spec: arm.spec,
            };
            let resp = analytic
                .response(&JointState { q: r.q, qd: r.qd }, arm.attached, |x, xd| {
                    self.external_force(side, self.time, x, xd)
                })
                .map_err(|source| PlantError::Arm {
                    side: side.name(),
                    time: self.time,
                    source,
                })?;
            let xdd = resp.xdd(&resp.torque(&self.command(side)));
            out[k] = self.side_sensors(side, &r, &xdd, Vector2::zeros());
        }
        self.sensors = Sensors {
            master: out[0],
            slave: out[1],
        };
        self.contact = self.contact_report(Vector2::zeros());
        Ok(())
    }

    fn side_sensors(
        &self,
        side: Side,
        r: &JointReading<N>,
        xdd: &teleop_core::Vector<N>,
        wall_force_on_tip: Vector2<f64>,
    ) -> SideSensors<N> {
        let arm = self.arm(side);
        let (x, xd) = arm.cartesian(r);
        let force = match side {
            Side::Master => self.hand.force(self.time, &x, &xd, xdd),
            Side::Slave => match self.environment {
                // The slave pushes the wall with the opposite of the wall's force on it.
                Environment::RigidWall(_) => -embed::<N>(&wall_force_on_tip),
                _ => self.environment.force(self.time, &x, &xd, xdd),
            },
        };
        SideSensors {
            q: r.q,
            qd: r.qd,
            x,
            xd,
            xdd: *xdd,
            force,
        }
    }

    fn contact_report(&self, wall_force_on_tip: Vector2<f64>) -> ContactReport<N> {
        let s = &self.sensors.slave;
        // Walls see the tip's (x, y) only.
        let (x, xd) = (planar(&s.x), planar(&s.xd));
        match &self.environment {
            Environment::RigidWall(w) => ContactReport {
                force: embed(&wall_force_on_tip),
                penetration: w.penetration(&x, &xd).0.max(0.0),
            },
            Environment::CompliantWall(w) => ContactReport {
                force: embed(&w.contact_force(&x, &xd)),
                penetration: w.penetration(&x, &xd).0.max(0.0),
            },
            _ => ContactReport {
                force: -s.force,
                penetration: 0.0,
            },
        }
    }

    /// Number of plant steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The rigid wall, if the environment is one.
    pub fn rigid_wall(&self) -> Option<Wall> {
        self.rigid_wall.map(|w| w.wall)
    }
}

/// The rigid wall's contact impulse on the tip during the last pipeline call (zero without a
/// wall or out of contact).
pub(crate) fn wall_impulse_on_tip(
    world: &World,
    wall: Option<&RigidWallColliders>,
) -> Vector2<f64> {
    let Some(w) = wall else {
        return Vector2::zeros();
    };
    let Some(pair) = world.narrow_phase.contact_pair(w.tip, w.surface) else {
        return Vector2::zeros();
    };
    // `total_impulse` is Σ impulse · n1 with n1 pointing from collider 1 into collider 2:
    // it pushes collider 2 and pulls collider 1 back.
    let i = to_na(pair.total_impulse());
    if pair.collider2 == w.tip { i } else { -i }
}

pub(crate) fn zero_sensors<const N: usize>() -> SideSensors<N> {
    let z = teleop_core::Vector::<N>::zeros();
    SideSensors {
        q: z,
        qd: z,
        x: z,
        xd: z,
        xdd: z,
        force: z,
    }
}

impl<const N: usize, F: ArmFamily<N>> Plant<N> for RapierPlant<N, F> {
    fn name(&self) -> &'static str {
        "rapier"
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn set_commands(&mut self, commands: &Commands<N>) {
        self.commands = *commands;
        // Before the first step x'' is the model's instantaneous response, which depends on
        // the command; afterwards it is the acceleration realised by the last step.
        if self.steps == 0 {
            // The state was valid when built; an error here would have surfaced there.
            let _ = self.initial_sensors();
        }
    }

    fn step(&mut self, dt: f64) -> Result<(), PlantError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PlantError::StepSize(dt));
        }
        let n = self.settings.substeps;
        let h = dt / n as f64;
        let xd_before = [self.sensors.master.xd, self.sensors.slave.xd];
        let mut wall_impulse = Vector2::zeros();
        for k in 0..n {
            let t = self.time + k as f64 * h;
            self.apply_torques(Side::Master, t);
            self.apply_torques(Side::Slave, t);
            self.world.step(h);
            wall_impulse += self.wall_impulse_on_tip();
        }
        self.time += dt;
        self.steps += 1;
        let wall_force = wall_impulse / dt;
        let mut out = [zero_sensors(); 2];
        for (k, side) in [Side::Master, Side::Slave].into_iter().enumerate() {
            let arm = self.arm(side);
            let r = arm.joints(&self.world.multibody_joints);
            if !r.q.iter().chain(r.qd.iter()).all(|v| v.is_finite()) {
                return Err(PlantError::Arm {
                    side: side.name(),
                    time: self.time,
                    source: teleop_core::ArmError::NonFinite,
                });
            }
            let xd = arm.cartesian(&r).1;
            let xdd = (xd - xd_before[k]) / dt;
            out[k] = self.side_sensors(side, &r, &xdd, wall_force);
        }
        self.sensors = Sensors {
            master: out[0],
            slave: out[1],
        };
        self.contact = self.contact_report(wall_force);
        Ok(())
    }

    fn sensors(&self) -> Sensors<N> {
        self.sensors
    }

    fn contact(&self) -> ContactReport<N> {
        self.contact
    }

    fn energy(&self) -> f64 {
        [Side::Master, Side::Slave]
            .into_iter()
            .map(|s| {
                let r = self.joint_reading(s);
                self.arm(s).model.energy(&r.q, &r.qd)
            })
            .sum()
    }
}

impl RapierPlant<2, TwoLink> {
    /// The rapier plant of a scenario (`[rapier]` section for the engine's options).
    pub fn from_scenario(
        s: &teleop_sim::scenario::Scenario<2, TwoLink>,
    ) -> Result<Self, BuildError> {
        Self::new(&s.plant, RapierSettings::from(&s.file.rapier))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{paper_spec, uniform};
    use teleop_sim::analytic_plant::AnalyticPlant;
    use teleop_sim::arm_model::{ParameterError, ParameterName};
    use teleop_sim::family::TwoLink;
    use teleop_sim::friction::JointFriction;
    use teleop_sim::interaction::{ForceProfile, Impedance};

    fn settings(iters: usize, scheme: FrictionScheme) -> RapierSettings {
        RapierSettings {
            solver_iterations: iters,
            friction_scheme: scheme,
            ..RapierSettings::default()
        }
    }

    /// Every force law on: hand impedance with mass, a spring–damper environment with mass,
    /// payload, disturbances, viscous-only friction (smooth).
    fn loaded_spec() -> PlantSpec<2, TwoLink> {
        let mut spec = paper_spec(JointFriction {
            viscous: 0.15,
            ..JointFriction::NONE
        });
        spec.slave.payload = 0.4;
        spec.master.disturbance = Vector2::new(1.5, -0.5);
        spec.slave.disturbance = Vector2::new(-2.0, 1.0);
        spec.hand = Hand {
            impedance: Impedance::PAPER_HAND,
            rest: Vector2::new(0.1, 0.5),
            exogenous: ForceProfile::Constant { value: [3.0, -2.0] },
            rotation: teleop_sim::interaction::RotationalImpedance::NONE,
        };
        spec.environment = Environment::SpringDamper {
            impedance: Impedance {
                mass: 0.8,
                damping: 30.0,
                stiffness: 200.0,
            },
            rest: Vector2::new(0.45, 0.55),
            exogenous: ForceProfile::Constant { value: [1.0, 0.5] },
            rotation: teleop_sim::interaction::RotationalImpedance::NONE,
        };
        spec
    }

    #[test]
    fn initial_sensors_equal_the_analytic_plant() {
        let spec = loaded_spec();
        let mut a = AnalyticPlant::new(&spec).unwrap();
        let mut r = RapierPlant::new(&spec, RapierSettings::default()).unwrap();
        let cmds = Commands {
            master: Command::CartesianForce(Vector2::new(4.0, -3.0)),
            slave: Command::JointTorque(Vector2::new(1.0, 2.0)),
        };
        a.set_commands(&cmds);
        r.set_commands(&cmds);
        // Both evaluate the same model at the same state (rapier's through its multibody
        // pose): round-off only.
        let (sa, sr) = (a.sensors(), r.sensors());
        for (x, y) in [(sa.master, sr.master), (sa.slave, sr.slave)] {
            for (u, v) in [(x.q, y.q), (x.x, y.x), (x.xdd, y.xdd), (x.force, y.force)] {
                assert!((u - v).norm() < 1e-9 * (1.0 + u.norm()), "{u} vs {v}");
            }
        }
    }

    #[test]
    fn forward_dynamics_match_the_analytic_model_at_first_order_in_the_step() {
        // Same state and torques: rapier's realised x'' over one step h vs the analytic
        // instantaneous x''. Semi-implicit Euler's error is O(h) (the step's mean acceleration
        // differs from the initial one by ~h/2·|x'''|, plus rapier's semi-implicit Coriolis
        // term ~h): dividing h by ten must divide the error by ten (9–11 allows the O(h²)
        // remainder), and with |x'''| ≲ 300 m/s³ at these speeds (|q'| ≤ 2 rad/s, stiff hand
        // and environment laws) the error at h = 1e-6 is below 3e-4 m/s².
        let spec = loaded_spec();
        let mut rnd = uniform(11);
        let cmds = Commands {
            master: Command::CartesianForce(Vector2::new(4.0, -3.0)),
            slave: Command::JointTorque(Vector2::new(1.0, 2.0)),
        };
        for _ in 0..8 {
            let states: [JointState<2>; 2] = std::array::from_fn(|_| JointState {
                q: Vector2::new((rnd() - 0.5) * 3.0, 0.4 + rnd() * 2.3),
                qd: Vector2::new((rnd() - 0.5) * 4.0, (rnd() - 0.5) * 4.0),
            });
            let mut a = AnalyticPlant::new(&spec).unwrap();
            a.set_commands(&cmds);
            a.set_joint_states(0.0, states).unwrap();
            let expect = a.sensors();
            let mut errs = vec![];
            for h in [1e-5, 1e-6] {
                let mut r = RapierPlant::new(&spec, settings(1, FrictionScheme::Explicit)).unwrap();
                r.set_commands(&cmds);
                r.set_joint_state(Side::Master, &states[0]).unwrap();
                r.set_joint_state(Side::Slave, &states[1]).unwrap();
                r.step(h).unwrap();
                let s = r.sensors();
                let e = (s.master.xdd - expect.master.xdd)
                    .norm()
                    .max((s.slave.xdd - expect.slave.xdd).norm());
                errs.push(e);
            }
            assert!(errs[1] < 3e-4, "error at h = 1e-6: {errs:?}");
            let ratio = errs[0] / errs[1];
            assert!(
                (9.0..11.0).contains(&ratio),
                "first order: ratio {ratio} ({errs:?})"
            );
        }
    }
    #[test]
    fn open_loop_motion_converges_to_the_analytic_plant_at_first_order() {
        // Paper poses, gravity, paper friction, no hand/environment/commands, 2 s. Reference:
        // the analytic plant's RK4 at 5e-5 s (stable: 5e-5 · Fs/ε · λmax(M⁻¹) ≈ 0.8 < 2.78, and
        // its error ~1e-8 rad is far below rapier's ≥ 1e-2 rad).
        let spec = paper_spec(JointFriction::PAPER);
        let (coarse, h_ref) = (2e-3, 5e-5);
        let mut reference = AnalyticPlant::new(&spec).unwrap();
        let samples: Vec<[JointState<2>; 2]> = (0..1000)
            .map(|_| {
                for _ in 0..40 {
                    reference.step(h_ref).unwrap();
                }
                reference.joint_states()
            })
            .collect();
        let mut errs = vec![];
        let dts = [coarse, coarse / 2.0, coarse / 4.0];
        for (k, dt) in dts.iter().enumerate() {
            let mut p =
                RapierPlant::new(&spec, settings(1, FrictionScheme::LinearlyImplicit)).unwrap();
            let mut err: f64 = 0.0;
            for r in &samples {
                for _ in 0..(1 << k) {
                    p.step(*dt).unwrap();
                }
                let s = p.joint_states();
                for i in 0..2 {
                    err = err.max((s[i].q - r[i].q).abs().max());
                }
            }
            errs.push(err);
        }
        // Least-squares slope of log(err) against log(dt).
        let (lx, ly): (Vec<f64>, Vec<f64>) =
            dts.iter().zip(&errs).map(|(d, e)| (d.ln(), e.ln())).unzip();
        let (mx, my) = (lx.iter().sum::<f64>() / 3.0, ly.iter().sum::<f64>() / 3.0);
        let slope = lx
            .iter()
            .zip(&ly)
            .map(|(x, y)| (x - mx) * (y - my))
            .sum::<f64>()
            / lx.iter().map(|x| (x - mx) * (x - mx)).sum::<f64>();
        // First order: slope 1 (the swinging double pendulum amplifies the error, so the
        // constant is large; 0.8–1.3 allows the higher-order remainder at these steps).
        assert!(
            (0.8..1.3).contains(&slope),
            "order {slope}, errors {errs:?}"
        );
        assert!(errs[2] < 0.3, "errors {errs:?}");
    }

    /// Does |q'| of the slave grow over 400 steps of length `h`, starting inside the
    /// friction's linear region (|q'| ≪ ε) without gravity?
    fn friction_velocity_grows(h: f64, scheme: FrictionScheme) -> bool {
        let mut spec = paper_spec(JointFriction::PAPER);
        spec.gravity = 0.0;
        let mut p = RapierPlant::new(&spec, settings(1, scheme)).unwrap();
        let v0 = Vector2::new(1e-5, -1e-5);
        let q = spec.slave.initial_q;
        p.set_joint_state(Side::Slave, &JointState { q, qd: v0 })
            .unwrap();
        for _ in 0..400 {
            p.step(h).unwrap();
        }
        p.joint_states()[1].qd.norm() > v0.norm()
    }

    #[test]
    fn explicit_friction_is_stable_exactly_below_two_over_slope_times_inverse_inertia() {
        // Linearised at rest, explicit friction maps q' → (I − h k M⁻¹) q' with
        // k = Fs/ε + Fv: stable iff h < h* = 2 / (k λmax(M⁻¹)).
        let spec = paper_spec(JointFriction::PAPER);
        let m = spec.slave.arm(0.0).joint_inertia(&spec.slave.initial_q);
        let lmax = m.try_inverse().unwrap().symmetric_eigenvalues().max();
        let h_star = 2.0 / ((3.5 / 1e-3 + 0.15) * lmax);
        assert!(!friction_velocity_grows(
            0.95 * h_star,
            FrictionScheme::Explicit
        ));
        assert!(friction_velocity_grows(
            1.05 * h_star,
            FrictionScheme::Explicit
        ));
        // The linearly implicit scheme puts the slope into rapier's implicit damping.
        assert!(!friction_velocity_grows(
            20.0 * h_star,
            FrictionScheme::LinearlyImplicit
        ));
    }

    /// Slave at `q` pushing with `push` along −n into a wall 1 mm ahead; gravity off.
    fn pushed_into_wall(
        q: [f64; 2],
        normal: Vector2<f64>,
        push: f64,
        rigid: bool,
    ) -> RapierPlant<2, TwoLink> {
        let mut spec = paper_spec(JointFriction::NONE);
        spec.gravity = 0.0;
        spec.slave.initial_q = Vector2::new(q[0].to_radians(), q[1].to_radians());
        let x0 = spec
            .slave
            .arm(0.0)
            .forward_kinematics(&spec.slave.initial_q);
        let wall = Wall {
            point: x0 - normal * 1e-3,
            normal,
            stiffness: 2e4,
            damping: 50.0,
        };
        spec.environment = if rigid {
            Environment::RigidWall(wall)
        } else {
            Environment::CompliantWall(wall)
        };
        let mut p = RapierPlant::new(&spec, RapierSettings::default()).unwrap();
        p.set_commands(&Commands {
            master: Command::JointTorque(Vector2::zeros()),
            slave: Command::CartesianForce(-normal * push),
        });
        for _ in 0..1500 {
            p.step(1e-3).unwrap();
        }
        p
    }

    #[test]
    fn rigid_wall_contact_force_equals_the_push_at_steady_state() {
        let n = Vector2::new(-0.8, -0.6);
        for (q, push) in [([0.0, 90.0], 10.0), ([-45.0, 100.0], 25.0)] {
            let p = pushed_into_wall(q, n, push, true);
            let (s, c) = (p.sensors().slave, p.contact());
            // Static balance of a frictionless contact: the normal force equals the push
            // (1e-6 relative: the contact has settled, the arm only drifts tangentially).
            assert!(
                (s.force.dot(&-n) - push).abs() < 1e-6 * push,
                "fe {}",
                s.force
            );
            let tangent = Vector2::new(0.6, -0.8);
            assert!(
                s.force.dot(&tangent).abs() < 1e-6 * push,
                "tangential fe {}",
                s.force
            );
            assert!((c.force + s.force).norm() < 1e-12, "contact force is −fe");
            // Rapier's soft contact acts like a spring m_eff (2π f)² with m_eff the arm's
            // Cartesian mass along n: the penetration follows (1 % for the pose drift).
            let model = p.arm(Side::Slave).model;
            let mx = model.cartesian(&s.q, &s.qd).unwrap().mx;
            let m_eff = 1.0 / n.dot(&(mx.try_inverse().unwrap() * n));
            let k = m_eff * (2.0 * std::f64::consts::PI * 60.0f64).powi(2);
            let rel = c.penetration * k / push - 1.0;
            assert!(rel.abs() < 0.01, "δ {} vs {}", c.penetration, push / k);
        }
    }

    #[test]
    fn compliant_wall_is_the_penalty_law() {
        let n = Vector2::new(-1.0, 0.0);
        let p = pushed_into_wall([0.0, 90.0], n, 10.0, false);
        let (s, c) = (p.sensors().slave, p.contact());
        // At rest the penalty force k δ balances the push: δ = 10 / 2e4 = 0.5 mm (the arm has
        // settled: the damper's share b δ' is below 1e-6 N).
        assert!(
            (c.penetration - 10.0 / 2e4).abs() < 1e-9,
            "δ {}",
            c.penetration
        );
        assert!((s.force.dot(&-n) - 10.0).abs() < 1e-5);
        assert!((c.force + s.force).norm() < 1e-12);
    }

    #[test]
    fn every_bad_field_is_a_typed_error() {
        let ok = paper_spec(JointFriction::PAPER);
        let build = |f: &dyn Fn(&mut PlantSpec<2, TwoLink>)| {
            let mut s = ok.clone();
            f(&mut s);
            RapierPlant::new(&s, RapierSettings::default()).err()
        };
        assert!(matches!(
            build(&|s| s.slave.params.l2 = -0.5),
            Some(BuildError::ArmParameter {
                side: "slave",
                source: ParameterError {
                    name: ParameterName::Named("l2"),
                    ..
                },
            })
        ));
        assert!(matches!(
            build(&|s| s.master.params.m1 = f64::NAN),
            Some(BuildError::ArmParameter {
                side: "master",
                source: ParameterError {
                    name: ParameterName::Named("m1"),
                    ..
                },
            })
        ));
        assert!(matches!(
            build(&|s| s.master.payload = -1.0),
            Some(BuildError::Payload { side: "master", .. })
        ));
        assert!(matches!(
            build(&|s| s.slave.initial_q[1] = f64::INFINITY),
            Some(BuildError::InitialPose {
                side: "slave",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            build(&|s| s.slave.disturbance.x = f64::NAN),
            Some(BuildError::Disturbance { side: "slave", .. })
        ));
        match build(&|s| s.master.friction.joints[1].viscous = -1.0) {
            Some(BuildError::Friction {
                side: "master",
                message,
            }) => {
                assert!(message.contains("joint 2: viscous"), "{message}")
            }
            e => panic!("{e:?}"),
        }
        assert!(matches!(
            build(&|s| s.gravity = f64::NAN),
            Some(BuildError::Gravity(_))
        ));
        match build(&|s| s.hand.impedance.damping = -3.0) {
            Some(BuildError::Hand(m)) => assert!(m.contains("damping"), "{m}"),
            e => panic!("{e:?}"),
        }
        let wall = Wall {
            point: Vector2::new(1.0, 0.0),
            normal: Vector2::new(-2.0, 0.0),
            stiffness: 1.0,
            damping: 0.0,
        };
        match build(&|s| s.environment = Environment::RigidWall(wall)) {
            Some(BuildError::Environment(m)) => assert!(m.contains("unit"), "{m}"),
            e => panic!("{e:?}"),
        }
        let wall = Wall {
            normal: Vector2::new(-1.0, 0.0),
            stiffness: -1.0,
            ..wall
        };
        match build(&|s| s.environment = Environment::CompliantWall(wall)) {
            Some(BuildError::Environment(m)) => assert!(m.contains("stiffness"), "{m}"),
            e => panic!("{e:?}"),
        }
        let env = Environment::SpringDamper {
            impedance: Impedance {
                mass: -1.0,
                ..Impedance::PAPER_ENVIRONMENT
            },
            rest: Vector2::zeros(),
            exogenous: ForceProfile::Zero,
            rotation: teleop_sim::interaction::RotationalImpedance::NONE,
        };
        match build(&|s| s.environment = env.clone()) {
            Some(BuildError::Environment(m)) => assert!(m.contains("mass"), "{m}"),
            e => panic!("{e:?}"),
        }
        let d = RapierSettings::default();
        for (bad, field) in [
            (RapierSettings { substeps: 0, ..d }, "substeps"),
            (
                RapierSettings {
                    solver_iterations: 0,
                    ..d
                },
                "solver_iterations",
            ),
            (
                RapierSettings {
                    contact_natural_frequency: 0.0,
                    ..d
                },
                "contact_natural_frequency",
            ),
            (
                RapierSettings {
                    contact_damping_ratio: f64::NAN,
                    ..d
                },
                "contact_damping_ratio",
            ),
            (
                RapierSettings {
                    tip_radius: -0.01,
                    ..d
                },
                "tip_radius",
            ),
        ] {
            match RapierPlant::new(&ok, bad) {
                Err(BuildError::Settings { field: f, .. }) => assert_eq!(f, field),
                Err(e) => panic!("{e}"),
                Ok(_) => panic!("{field} accepted"),
            }
        }
        let mut p = RapierPlant::new(&ok, d).unwrap();
        for dt in [0.0, -1e-3, f64::NAN] {
            assert!(matches!(p.step(dt), Err(PlantError::StepSize(_))));
        }
        // The conversion for callers that want a PlantError keeps the field's name.
        let e: PlantError = BuildError::Gravity(f64::NAN).into();
        assert!(e.to_string().contains("gravity"));
    }

    #[test]
    fn substeps_split_the_step() {
        // Two substeps of 1 ms make the same pipeline calls and torque updates as two plant
        // steps of 1 ms: identical states.
        let spec = paper_spec(JointFriction::PAPER);
        let two = RapierSettings {
            substeps: 2,
            ..RapierSettings::default()
        };
        let mut a = RapierPlant::new(&spec, two).unwrap();
        let mut b = RapierPlant::new(&spec, RapierSettings::default()).unwrap();
        for _ in 0..50 {
            a.step(2e-3).unwrap();
            b.step(1e-3).unwrap();
            b.step(1e-3).unwrap();
        }
        assert!((a.time() - 0.1).abs() < 1e-12 && (b.time() - 0.1).abs() < 1e-12);
        assert_eq!(a.joint_states(), b.joint_states());
        assert!(a.joint_states()[0].qd.norm() > 0.1, "the master swings");
    }
}
