//! [`RapierSite`]: one arm with its hand or environment in a rapier2d world of its own,
//! implementing [`teleop_sim::site::Site`], for arms of `N` links (see [`crate::rapier_plant`]
//! for the task space `(x, y, φ)` of three links).
//!
//! Per internal step `dt` ([`Site::advance`]), `substeps` times (`h = dt / substeps`), with the
//! state at the start of the substep:
//!
//! - command torque `τ_cmd = Jᵀ f + tau` through the **true** Jacobian
//!   ([`teleop_sim::site::SiteCommand`]);
//! - the interaction force as a force law at the end effector, through `Jᵀ`: the hand's
//!   `fh*(t) − bh x' − kh (x − rest)` on the master, `−fe` without inertia on the slave
//!   (spring–damper environment, penalty wall); its mass is attached at the tip as weightless
//!   inertia (see [`crate::multibody_arm`]);
//! - the arm's unmeasured constant disturbance force `ArmSpec::disturbance` at the tip;
//! - Stribeck friction `τ_f(q')` per [`FrictionScheme`];
//!
//! then rapier's pipeline is stepped by `h`. An [`Environment::RigidWall`] is a fixed
//! half-space collider touched only by the slave's tip ball (collision groups); its force is the
//! contact impulse summed over the step divided by `dt`.
//!
//! Outputs after a step: `q`, `q'` from the multibody, `x`, `x'` from the true kinematics,
//! `x'' = (x'(t+dt) − x'(t)) / dt` **realised by the last internal step** (rapier's
//! `generalized_acceleration()` is the last pipeline substep's, not the step's), and the forces
//! of [`teleop_sim::interaction`] at the new state with that `x''`: `fh = … − mh x''`,
//! `fe = … + me x''`, or for the rigid wall `fe = −(wall impulse on the tip)/dt`. So after the
//! first step no output depends on the command held now ([`Site::feedthrough`] is zero); before
//! it, `x''` and the forces are the true model's instantaneous response to the command (as on
//! the analytic site), re-evaluated whenever the command changes.

use crate::error::BuildError;
use crate::joint_friction::friction_slope;
use crate::multibody_arm::{JointReading, MultibodyArm, attached_inertia};
use crate::rapier_plant::{
    RapierPlant, RigidWallColliders, validate_arm, validate_wall, wall_impulse_on_tip, zero_sensors,
};
use crate::settings::{FrictionScheme, RapierSettings};
use crate::world::World;
use nalgebra::Vector2;
use teleop_core::{CartesianArm, Matrix, Vector};
use teleop_sim::analytic_plant::{AffineResponse, AnalyticArm, JointState};
use teleop_sim::analytic_site::affine_feedthrough;
use teleop_sim::family::{ArmFamily, TwoLink};
use teleop_sim::interaction::{Environment, Wall, embed, planar};
use teleop_sim::plant::{ContactReport, PlantError, Side, SideSensors};
use teleop_sim::site::{
    Site, SiteCommand, SiteFeedthrough, SiteInteraction, SiteSnapshot, SiteSpec,
};

/// One arm with its hand or environment, simulated by rapier2d (f64) in a world of its own,
/// with `N` joints and arm parameters `P` (the paper's two-link point masses by default).
pub struct RapierSite<const N: usize, F: ArmFamily<N>> {
    world: World,
    settings: RapierSettings,
    arm: MultibodyArm<N, F>,
    interaction: SiteInteraction<N>,
    rigid_wall: Option<RigidWallColliders>,
    step: f64,
    time: f64,
    steps: u64,
    command: SiteCommand<N>,
    sensors: SideSensors<N>,
    contact: ContactReport<N>,
}

impl<const N: usize, F: ArmFamily<N>> Clone for RapierSite<N, F> {
    /// An independent copy (a new rapier pipeline over copies of the sets, see
    /// [`World::duplicate`]).
    fn clone(&self) -> Self {
        Self {
            world: self.world.duplicate(),
            settings: self.settings,
            arm: self.arm,
            interaction: self.interaction.clone(),
            rigid_wall: self.rigid_wall,
            step: self.step,
            time: self.time,
            steps: self.steps,
            command: self.command,
            sensors: self.sensors,
            contact: self.contact,
        }
    }
}

impl<const N: usize, F: ArmFamily<N>> std::fmt::Debug for RapierSite<N, F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierSite")
            .field("side", &self.side())
            .field("time", &self.time)
            .field("steps", &self.steps)
            .field("sensors", &self.sensors)
            .finish_non_exhaustive()
    }
}

/// Checks a hand or an environment, naming the first bad field.
pub(crate) fn validate_interaction<const N: usize>(
    i: &SiteInteraction<N>,
) -> Result<(), BuildError> {
    match i {
        SiteInteraction::Hand(hand) => {
            hand.validate().map_err(BuildError::Hand)?;
            hand.exogenous
                .validate()
                .map_err(|m| BuildError::Hand(format!("exogenous force: {m}")))?;
            if !hand.rest.iter().all(|v| v.is_finite()) {
                return Err(BuildError::Hand(format!(
                    "rest {:?} must be finite",
                    hand.rest
                )));
            }
        }
        // Two links have no φ axis: their rotational impedance is NONE and unused.
        SiteInteraction::Environment(Environment::SpringDamper {
            impedance,
            rest,
            exogenous,
            rotation,
        }) => {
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
        SiteInteraction::Environment(Environment::CompliantWall(w) | Environment::RigidWall(w)) => {
            validate_wall(w)?
        }
        SiteInteraction::Environment(Environment::Free) => {}
    }
    Ok(())
}

impl<const N: usize, F: ArmFamily<N>> RapierSite<N, F> {
    /// Builds the site at rest in its initial pose at time 0 with no command; [`Site::step`]
    /// splits a step into internal steps of `step` (each `settings.substeps` pipeline calls).
    pub fn new(
        spec: &SiteSpec<N, F>,
        settings: RapierSettings,
        step: f64,
    ) -> Result<Self, BuildError> {
        settings.validate()?;
        if !spec.gravity.is_finite() {
            return Err(BuildError::Gravity(spec.gravity));
        }
        if !(step.is_finite() && step > 0.0) {
            return Err(BuildError::Settings {
                field: "step",
                value: step,
            });
        }
        let side = spec.side();
        validate_arm(side.name(), &spec.arm)?;
        validate_interaction(&spec.interaction)?;
        let mut world = World::new(spec.gravity, &settings);
        let arm = MultibodyArm::build(
            side.name(),
            &spec.arm,
            &attached_inertia(&spec.interaction.as_interaction()),
            spec.gravity,
            &mut world.bodies,
            &mut world.multibody_joints,
        )?;
        let rigid_wall = match &spec.interaction {
            SiteInteraction::Environment(Environment::RigidWall(w)) => Some(
                RapierPlant::<N, F>::build_wall(&mut world, &arm, w, &settings),
            ),
            _ => None,
        };
        // A zero-length step makes rapier apply the new bodies' mass properties and build the
        // contact graph; nothing moves.
        world.step(0.0);
        let mut site = Self {
            world,
            settings,
            arm,
            interaction: spec.interaction.clone(),
            rigid_wall,
            step,
            time: 0.0,
            steps: 0,
            command: SiteCommand::zero(),
            sensors: zero_sensors(),
            contact: ContactReport::default(),
        };
        site.initial_sensors().map_err(BuildError::InitialState)?;
        Ok(site)
    }

    /// The same site starting at time `t0` (the exogenous forces are functions of time);
    /// only before the first step.
    pub fn starting_at(mut self, t0: f64) -> Result<Self, PlantError> {
        if self.steps != 0 {
            return Err(PlantError::Unsupported(
                "a rapier site's start time can only be set before its first step".into(),
            ));
        }
        self.time = t0;
        self.initial_sensors()?;
        Ok(self)
    }

    /// The settings the site was built with.
    pub fn settings(&self) -> &RapierSettings {
        &self.settings
    }

    /// The arm's rapier handles and true model.
    pub fn arm(&self) -> &MultibodyArm<N, F> {
        &self.arm
    }

    /// The hand or environment.
    pub fn interaction(&self) -> &SiteInteraction<N> {
        &self.interaction
    }

    /// Joint positions and velocities, read from the multibody.
    pub fn joint_reading(&self) -> JointReading<N> {
        self.arm.joints(&self.world.multibody_joints)
    }

    /// Joint positions and velocities in the analytic plant's type.
    pub fn joint_state(&self) -> JointState<N> {
        let r = self.joint_reading();
        JointState { q: r.q, qd: r.qd }
    }

    /// Rapier's joint-space mass matrix at the current pose (including the mass attached at
    /// the tip as `m_a JᵀJ`).
    pub fn mass_matrix(&mut self) -> Option<Matrix<N>> {
        let arm = self.arm;
        arm.mass_matrix(&self.world.bodies, &mut self.world.multibody_joints)
    }

    /// Rapier's tip Jacobian (from the multibody's body Jacobian).
    pub fn rapier_tip_jacobian(&self) -> Matrix<N> {
        self.arm
            .tip_jacobian(&self.world.bodies, &self.world.multibody_joints)
    }

    /// Rapier's per-DoF `[damping, armature, dry friction]`.
    pub fn dof_extras(&self) -> [Vector<N>; 3] {
        self.arm.dof_extras(&self.world.multibody_joints)
    }

    /// End-effector position on the last link's body as rapier holds it.
    pub fn rapier_tip(&self) -> Vector2<f64> {
        self.arm.tip_from_bodies(&self.world.bodies)
    }

    /// Moves the arm to a joint state; `x''` and the forces are re-evaluated from the true
    /// model's instantaneous response, as at time zero.
    pub fn set_joint_state(&mut self, state: &JointState<N>) -> Result<(), PlantError> {
        let arm = self.arm;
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

    /// Number of internal steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The rigid wall, if the environment is one.
    pub fn rigid_wall(&self) -> Option<Wall> {
        self.rigid_wall.map(|w| w.wall)
    }

    /// Applies command, interaction and friction torques for the next pipeline call.
    fn apply_torques(&mut self, t: f64) {
        let arm = self.arm;
        let r = arm.joints(&self.world.multibody_joints);
        let (x, xd) = arm.cartesian(&r);
        let j = arm.model.jacobian(&r.q);
        let tau_cmd = self.command.torque(&j);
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
        // The spec's unmeasured disturbance acts at the tip like the interaction force (for
        // the rigid wall the interaction's force law is zero: the contact solver supplies it).
        let f_tip =
            self.interaction.as_interaction().force_on_arm(t, &x, &xd) + arm.spec.disturbance;
        let tau = tau_cmd + j.transpose() * f_tip - explicit_friction;
        arm.set_joint_torques(&mut self.world.bodies, &tau);
    }

    /// Outputs at the current state with `x''` and the forces from the true model's
    /// instantaneous response (before any step is realised).
    fn initial_sensors(&mut self) -> Result<(), PlantError> {
        let r = self.arm.joints(&self.world.multibody_joints);
        let resp = self.instantaneous_response(&r)?;
        let xdd = resp.xdd(&self.command.torque(&resp.jacobian));
        self.sensors = self.side_sensors(&r, &xdd, Vector2::zeros());
        self.contact = self.contact_report(Vector2::zeros());
        Ok(())
    }

    fn instantaneous_response(&self, r: &JointReading<N>) -> Result<AffineResponse<N>, PlantError> {
        let analytic = AnalyticArm {
            model: self.arm.model,
            spec: self.arm.spec,
        };
        let interaction = self.interaction.as_interaction();
        analytic
            .response(
                &JointState { q: r.q, qd: r.qd },
                self.arm.attached,
                |x, xd| interaction.force_on_arm(self.time, x, xd),
            )
            .map_err(|source| PlantError::Arm {
                side: self.side().name(),
                time: self.time,
                source,
            })
    }

    fn side_sensors(
        &self,
        r: &JointReading<N>,
        xdd: &Vector<N>,
        wall_force_on_tip: Vector2<f64>,
    ) -> SideSensors<N> {
        let (x, xd) = self.arm.cartesian(r);
        let force = match &self.interaction {
            // The slave pushes the wall with the opposite of the wall's force on it.
            SiteInteraction::Environment(Environment::RigidWall(_)) => {
                -embed::<N>(&wall_force_on_tip)
            }
            i => i.as_interaction().measured_force(self.time, &x, &xd, xdd),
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
        let s = &self.sensors;
        match &self.interaction {
            // The wall sees the tip's (x, y) only.
            SiteInteraction::Environment(Environment::RigidWall(w)) => ContactReport {
                force: embed(&wall_force_on_tip),
                penetration: w.penetration(&planar(&s.x), &planar(&s.xd)).0.max(0.0),
            },
            i => i.contact(s),
        }
    }
}

impl<const N: usize, F: ArmFamily<N>> Site<N> for RapierSite<N, F> {
    fn side(&self) -> Side {
        self.interaction.side()
    }

    fn backend(&self) -> &'static str {
        "rapier"
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn step_size(&self) -> f64 {
        self.step
    }

    fn command(&self) -> SiteCommand<N> {
        self.command
    }

    fn set_command(&mut self, command: &SiteCommand<N>) {
        self.command = *command;
        // Before the first step x'' is the model's instantaneous response, which depends on
        // the command; afterwards it is the acceleration realised by the last step.
        if self.steps == 0 {
            // The state was valid when built; an error here would have surfaced there.
            let _ = self.initial_sensors();
        }
    }

    fn advance(&mut self, dt: f64) -> Result<(), PlantError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PlantError::StepSize(dt));
        }
        let c = self.command;
        if !c.f.iter().chain(c.tau.iter()).all(|v| v.is_finite()) {
            let list = |v: &Vector<N>| {
                v.iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            return Err(PlantError::Unsupported(format!(
                "{} site at t = {:.6} s: command f = [{}] N, tau = [{}] N.m is not finite",
                self.side().name(),
                self.time,
                list(&c.f),
                list(&c.tau)
            )));
        }
        let n = self.settings.substeps;
        let h = dt / n as f64;
        let xd_before = self.sensors.xd;
        let mut wall_impulse = Vector2::zeros();
        for k in 0..n {
            let t = self.time + k as f64 * h;
            self.apply_torques(t);
            self.world.step(h);
            if self.world.quarantined() {
                // Rapier froze a body instead of failing: the state is no longer the arm's.
                return Err(PlantError::Arm {
                    side: self.side().name(),
                    time: t + h,
                    source: teleop_core::ArmError::NonFinite,
                });
            }
            wall_impulse += wall_impulse_on_tip(&self.world, self.rigid_wall.as_ref());
        }
        self.time += dt;
        self.steps += 1;
        let wall_force = wall_impulse / dt;
        let r = self.arm.joints(&self.world.multibody_joints);
        if !r.q.iter().chain(r.qd.iter()).all(|v| v.is_finite()) {
            return Err(PlantError::Arm {
                side: self.side().name(),
                time: self.time,
                source: teleop_core::ArmError::NonFinite,
            });
        }
        let xd = self.arm.cartesian(&r).1;
        let xdd = (xd - xd_before) / dt;
        self.sensors = self.side_sensors(&r, &xdd, wall_force);
        self.contact = self.contact_report(wall_force);
        Ok(())
    }

    fn sensors(&self) -> SideSensors<N> {
        self.sensors
    }

    fn contact(&self) -> ContactReport<N> {
        self.contact
    }

    fn friction_torque(&self) -> Vector<N> {
        self.arm.spec.friction.torque(&self.sensors.qd)
    }

    fn exogenous_force(&self) -> Vector<N> {
        self.interaction.exogenous_force(self.time)
    }

    fn energy(&self) -> f64 {
        let r = self.joint_reading();
        self.arm.model.energy(&r.q, &r.qd)
    }

    fn feedthrough(&self) -> SiteFeedthrough<N> {
        if self.steps != 0 {
            return SiteFeedthrough::zero();
        }
        match self.instantaneous_response(&self.joint_reading()) {
            Ok(resp) => affine_feedthrough(&resp, &self.interaction),
            Err(_) => SiteFeedthrough::zero(),
        }
    }
}

/// A [`RapierSite`]'s dynamic state: the rapier sets (bodies, colliders, joints, multibodies,
/// islands, broad and narrow phase, CCD; the pipeline holds only scratch memory), time, step
/// count, command and the outputs of the last step.
pub struct RapierSiteState<const N: usize> {
    pub(crate) world: World,
    pub(crate) time: f64,
    pub(crate) steps: u64,
    pub(crate) command: SiteCommand<N>,
    pub(crate) sensors: SideSensors<N>,
    pub(crate) contact: ContactReport<N>,
}

impl<const N: usize> Clone for RapierSiteState<N> {
    fn clone(&self) -> Self {
        Self {
            world: self.world.duplicate(),
            time: self.time,
            steps: self.steps,
            command: self.command,
            sensors: self.sensors,
            contact: self.contact,
        }
    }
}

impl<const N: usize, F: ArmFamily<N>> SiteSnapshot for RapierSite<N, F> {
    type Snapshot = RapierSiteState<N>;

    fn snapshot(&self) -> RapierSiteState<N> {
        RapierSiteState {
            world: self.world.duplicate(),
            time: self.time,
            steps: self.steps,
            command: self.command,
            sensors: self.sensors,
            contact: self.contact,
        }
    }

    fn restore(&mut self, s: &RapierSiteState<N>) {
        self.world = s.world.duplicate();
        self.time = s.time;
        self.steps = s.steps;
        self.command = s.command;
        self.sensors = s.sensors;
        self.contact = s.contact;
    }
}

impl RapierSite<2, TwoLink> {
    /// The rapier site of `side` of a scenario (`[rapier]` for the engine's options, the
    /// scenario's `simulation.step` as the internal step).
    pub fn from_scenario(
        s: &teleop_sim::scenario::Scenario<2, TwoLink>,
        side: Side,
    ) -> Result<Self, BuildError> {
        Self::new(
            &SiteSpec::of(&s.plant, side),
            RapierSettings::from(&s.file.rapier),
            s.settings.step,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_sim::closed_loop::{NativeSampled, Trajectory, run_sampled};
    use teleop_sim::plant::Plant;
    use teleop_sim::record::COLUMNS;
    use teleop_sim::run::{native_controller, nominal_models};
    use teleop_sim::scenario::Scenario;
    use teleop_sim::site::SitePair;

    fn scenario(file: &str, edit: impl Fn(String) -> String) -> Scenario<2, TwoLink> {
        let path = format!("{}/../scenarios/{file}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(path).unwrap();
        Scenario::<2, TwoLink>::parse(&edit(text)).unwrap()
    }

    /// The paper scenario sampled at 1 kHz on rapier with 20 Hz digital filters (the rapier
    /// cross-check of docs/src/theory/plants.md), shortened to `duration`.
    fn paper_on_rapier(duration: f64) -> Scenario<2, TwoLink> {
        scenario("paper.toml", |t| {
            t.replace("mode = \"continuous\"", "mode = \"sampled\"")
                .replace("plant = \"analytic\"", "plant = \"rapier\"")
                .replace("duration = 10.0", &format!("duration = {duration:?}"))
                .replace(
                    "[controller.filters]",
                    "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n",
                )
        })
    }

    fn rigid_contact(duration: f64) -> Scenario<2, TwoLink> {
        scenario("contact-rigid.toml", |t| {
            t.replace("duration = 10.0", &format!("duration = {duration:?}"))
        })
    }

    fn run(s: &Scenario<2, TwoLink>, plant: &mut dyn Plant<2>) -> Trajectory<2> {
        let mut ctrl = NativeSampled::new(native_controller(s).unwrap());
        run_sampled::<2, TwoLink, _, _>(
            plant,
            &mut ctrl,
            &nominal_models(s),
            &s.settings,
            &mut |_| {},
        )
        .unwrap()
    }

    fn site_pair(
        s: &Scenario<2, TwoLink>,
    ) -> SitePair<RapierSite<2, TwoLink>, RapierSite<2, TwoLink>> {
        SitePair {
            master: RapierSite::from_scenario(s, Side::Master).unwrap(),
            slave: RapierSite::from_scenario(s, Side::Slave).unwrap(),
        }
    }

    /// Largest difference between two trajectories over every CSV column, with its column.
    fn worst_difference(a: &Trajectory<2>, b: &Trajectory<2>) -> (f64, &'static str, f64) {
        assert_eq!(a.samples.len(), b.samples.len());
        let mut worst = (0.0, "", 0.0);
        for (x, y) in a.samples.iter().zip(&b.samples) {
            assert_eq!(x.time.to_bits(), y.time.to_bits());
            for ((u, v), name) in x.values().iter().zip(y.values()).zip(COLUMNS) {
                let d = (u - v).abs();
                if d > worst.0 || (d.is_nan() && !worst.0.is_nan()) {
                    worst = (d, name, x.time);
                }
            }
        }
        worst
    }

    #[test]
    fn two_rapier_sites_reproduce_the_rapier_plant_bit_for_bit() {
        // The plant puts both multibodies in one world; each site has its own. The arms never
        // interact (no collider on the master, the slave's tip sees only the wall), rapier
        // solves each multibody on its own and the per-arm force laws are the same
        // expressions, so the two must give the same bits, in free space and in contact.
        for s in [paper_on_rapier(10.0), rigid_contact(10.0)] {
            let mut plant = RapierPlant::from_scenario(&s).unwrap();
            let mut pair = site_pair(&s);
            let (a, b) = (run(&s, &mut plant), run(&s, &mut pair));
            let worst = worst_difference(&a, &b);
            assert_eq!(
                worst.0, 0.0,
                "{}: worst difference {worst:?} (value, column, time)",
                s.file.name
            );
            if s.plant.environment != Environment::Free {
                // The contact run must actually touch the wall.
                let max_contact = a
                    .samples
                    .iter()
                    .map(|x| x.contact.force.norm())
                    .fold(0.0, f64::max);
                assert!(max_contact > 5.0, "no contact: {max_contact} N");
            }
        }
    }

    /// Steps `site` through `n` periods of 1 ms under a deterministic command sequence and
    /// returns every output's bits after each period.
    fn record(site: &mut RapierSite<2, TwoLink>, first: usize, n: usize) -> Vec<u64> {
        let mut out = vec![];
        for k in first..first + n {
            let kf = k as f64;
            site.set_command(&SiteCommand {
                f: Vector2::new(20.0 + 15.0 * (0.7 * kf).sin(), -8.0 * (0.3 * kf).cos()),
                tau: Vector2::new(0.5 * (0.11 * kf).sin(), 0.2),
            });
            site.step(1e-3).unwrap();
            let s = site.sensors();
            let c = site.contact();
            for v in [s.q, s.qd, s.x, s.xd, s.xdd, s.force, c.force] {
                out.extend(v.iter().map(|x| x.to_bits()));
            }
            out.push(c.penetration.to_bits());
            out.push(site.time().to_bits());
            out.push(site.energy().to_bits());
        }
        out
    }

    #[test]
    fn restored_snapshots_and_clones_give_bit_identical_futures() {
        // In contact with the rigid wall (the narrow phase's contact state matters) and in
        // free space, with the linearly implicit friction scheme (joint damping is state).
        for s in [rigid_contact(1.0), paper_on_rapier(1.0)] {
            let mut site = RapierSite::from_scenario(&s, Side::Slave).unwrap();
            let _ = record(&mut site, 0, 300);
            let snap = site.snapshot();
            let copy = site.clone();
            let reference = record(&mut site, 300, 200);
            // Back into the same site (its pipeline has run on since).
            site.restore(&snap);
            assert_eq!(
                record(&mut site, 300, 200),
                reference,
                "{}: restore",
                s.file.name
            );
            // Into a freshly built site.
            let mut fresh = RapierSite::from_scenario(&s, Side::Slave).unwrap();
            fresh.restore(&snap);
            assert_eq!(
                record(&mut fresh, 300, 200),
                reference,
                "{}: fresh",
                s.file.name
            );
            let mut copy = copy;
            assert_eq!(
                record(&mut copy, 300, 200),
                reference,
                "{}: clone",
                s.file.name
            );
        }
        // The contact case did touch the wall before the snapshot was taken.
        let mut site = RapierSite::from_scenario(&rigid_contact(1.0), Side::Slave).unwrap();
        let _ = record(&mut site, 0, 300);
        assert!(site.contact().penetration > 0.0 || site.contact().force.norm() > 0.0);
    }

    #[test]
    fn before_the_first_step_outputs_are_the_instantaneous_response_after_it_realised() {
        // Before a step, x'' is the true model's response to the command (as the analytic
        // site's); the feedthrough is that affine map, so changing the command by δ changes
        // x'' by ∂x''/∂f δ to round-off (affine: no truncation error; 1e-12 relative covers
        // the ~10 flops of the 2×2 products). After a step, nothing depends on the command.
        let s = paper_on_rapier(1.0);
        for side in [Side::Master, Side::Slave] {
            let mut site = RapierSite::from_scenario(&s, side).unwrap();
            let ft = site.feedthrough();
            let a = site.sensors().xdd;
            let c = SiteCommand {
                f: Vector2::new(3.0, -2.0),
                tau: Vector2::new(0.5, 0.25),
            };
            site.set_command(&c);
            let b = site.sensors().xdd;
            let predicted = a + ft.xdd_f * c.f + ft.xdd_tau * c.tau;
            assert!(
                (b - predicted).norm() <= 1e-12 * (1.0 + b.norm()),
                "{b} vs {predicted}"
            );
            site.step(1e-3).unwrap();
            assert_eq!(site.feedthrough(), SiteFeedthrough::ZERO);
            let before = site.sensors();
            site.set_command(&SiteCommand::ZERO);
            assert_eq!(site.sensors(), before);
        }
    }

    #[test]
    fn bad_sites_and_steps_are_refused_naming_the_field() {
        let s = rigid_contact(1.0);
        let mut spec = SiteSpec::of(&s.plant, Side::Slave);
        if let SiteInteraction::Environment(Environment::RigidWall(w)) = &mut spec.interaction {
            w.normal = Vector2::new(1.0, 1.0);
        } else {
            panic!("contact-rigid has a rigid wall");
        }
        let e = RapierSite::new(&spec, RapierSettings::default(), 1e-4).unwrap_err();
        assert!(e.to_string().contains("normal"), "{e}");
        let spec = SiteSpec::of(&s.plant, Side::Master);
        for step in [0.0, -1e-4, f64::NAN] {
            let e = RapierSite::new(&spec, RapierSettings::default(), step).unwrap_err();
            assert!(e.to_string().contains("step"), "{e}");
        }
        let mut site = RapierSite::new(&spec, RapierSettings::default(), 1e-4).unwrap();
        for dt in [0.0, -1e-3, f64::INFINITY] {
            assert!(matches!(site.step(dt), Err(PlantError::StepSize(_))));
        }
        let mut spec = SiteSpec::of(&s.plant, Side::Master);
        spec.arm.params.l2 = -0.5;
        let e = RapierSite::new(&spec, RapierSettings::default(), 1e-4).unwrap_err();
        assert!(e.to_string().contains("l2"), "{e}");
        // A step that blows up is an error, not NaN outputs.
        let mut site = RapierSite::new(
            &SiteSpec::of(&s.plant, Side::Master),
            RapierSettings::default(),
            1e-4,
        )
        .unwrap();
        site.set_command(&SiteCommand {
            f: Vector2::new(f64::NAN, 0.0),
            tau: Vector2::zeros(),
        });
        assert!(site.step(1e-3).is_err());
    }
}
