//! The rapier world: all of rapier's sets and the pipeline, stepped with a given `dt`.

use crate::settings::RapierSettings;
use rapier2d_f64::prelude::*;

/// Every rapier structure the plant needs, owned together.
pub struct World {
    /// Rigid bodies (bases and links of both arms, the wall).
    pub bodies: RigidBodySet,
    /// Colliders (slave tip ball and wall, only for a rigid wall).
    pub colliders: ColliderSet,
    /// Unused (no impulse joints), required by the pipeline.
    pub impulse_joints: ImpulseJointSet,
    /// The two arms' reduced-coordinate multibodies.
    pub multibody_joints: MultibodyJointSet,
    /// Rapier's integration parameters (its `dt` is set at every step).
    pub params: IntegrationParameters,
    gravity: Vector,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    /// Contact pairs (read for the wall force).
    pub narrow_phase: NarrowPhase,
    ccd: CCDSolver,
    soft_bodies: SoftBodySet,
    pipeline: PhysicsPipeline,
}

impl World {
    /// An empty world with gravity `g` along −y and the settings' solver parameters.
    pub fn new(gravity: f64, settings: &RapierSettings) -> Self {
        let softness = SpringCoefficients::new(
            settings.contact_natural_frequency,
            settings.contact_damping_ratio,
        );
        let params = IntegrationParameters {
            num_solver_iterations: settings.solver_iterations,
            // One side of the wall contact is fixed, so rapier uses the static softness.
            contact_softness: softness,
            static_contact_softness: softness,
            // Stale contact points would bias the force read-back; the scene is tiny.
            contact_recycling: false,
            ..IntegrationParameters::default()
        };
        Self {
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            params,
            gravity: Vector::new(0.0, -gravity),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            ccd: CCDSolver::new(),
            soft_bodies: SoftBodySet::new(),
            pipeline: PhysicsPipeline::new(),
        }
    }

    /// A copy of every set with a **new** pipeline: rapier's `PhysicsPipeline` is not `Clone`
    /// and holds only workspace buffers (its own note), so the copy's future is decided by the
    /// sets alone. `rapier_site`'s snapshot tests check that the copy's future is bit-identical.
    pub fn duplicate(&self) -> Self {
        Self {
            bodies: self.bodies.clone(),
            colliders: self.colliders.clone(),
            impulse_joints: self.impulse_joints.clone(),
            multibody_joints: self.multibody_joints.clone(),
            params: self.params,
            gravity: self.gravity,
            islands: self.islands.clone(),
            broad_phase: self.broad_phase.clone(),
            narrow_phase: self.narrow_phase.clone(),
            ccd: self.ccd.clone(),
            soft_bodies: self.soft_bodies.clone(),
            pipeline: PhysicsPipeline::new(),
        }
    }

    /// Whether rapier's last step met non-finite state: it then disables the body, rolls it
    /// back to its last valid pose and zeroes its velocity instead of failing, which the caller
    /// must report.
    pub fn quarantined(&self) -> bool {
        !self.pipeline.quarantine().is_empty()
    }

    /// One pipeline step of length `h` (user torques held).
    pub fn step(&mut self, h: f64) {
        self.params.dt = h;
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }
}
