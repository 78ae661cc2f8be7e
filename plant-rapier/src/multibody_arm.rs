//! One arm of `N` revolute links as a rapier reduced-coordinate multibody.
//!
//! A fixed base and `N` links joined by revolute joints; link `i` has its joint at its local
//! origin and the next joint (or the tip) at `(lᵢ, 0)`. What the links weigh is plain data
//! from the arm's parameters ([`ArmParameters::link_bodies`]: each body's mass, centre of
//! mass along the link, rotational inertia and gravity scale, and an optional body welded at
//! the tip), so that every family's bodies are built here the same way:
//!
//! - the two-link point masses put a weightless share of the hand's or environment's mass
//!   `m_a` into link 2 (same point as `m2`), through link 2's gravity scale;
//! - distributed links carry `m_a` and the rotational inertia `Jφ` on a weightless body welded
//!   to the tip by a fixed (zero-DoF) multibody joint. It adds exactly
//!   `Jᵀ diag(m_a, m_a, Jφ) J`, the analytic plant's attached inertia ([`AttachedInertia`]).
//!
//! Rapier's defaults that would change the model are removed: the 0.1 N·m·s/rad
//! default damping of every multibody DoF, armature and dry friction are zeroed, bodies never
//! sleep, and colliders (the slave's tip ball only) have density 0.
//!
//! Joint torques `τ` are applied as body torques `τᵢ − τᵢ₊₁` on link `i` and `τ_N` on the
//! last link (joint `i + 1`'s actuator reacts on link `i`): link `i` turns with
//! `q1' + … + qᵢ'`, so the generalised force is `τ`.

use crate::error::BuildError;
use nalgebra::{SMatrix, SVector, Vector2};
use rapier2d_f64::prelude::*;
use teleop_core::{CartesianArm, Matrix};
use teleop_sim::arm_model::{ArmParameters, LinkBody};
use teleop_sim::arm_site::Interaction;
use teleop_sim::family::ArmFamily;
use teleop_sim::plant::ArmSpec;

/// Rapier's angular coordinate of a revolute joint in 2D (after the two linear ones).
const ANGLE: usize = 2;

/// What the hand or the environment attaches at the end effector as inertia without weight:
/// the simulation's per-axis `diag(m, m, Jφ)` ([`teleop_sim::interaction::AttachedInertia`]),
/// read from the hand or environment by [`attached_inertia`], carried by the bodies
/// [`ArmParameters::link_bodies`] gives.
pub use teleop_sim::interaction::AttachedInertia;

/// The inertia the hand (master) or the environment (slave) attaches at the tip.
pub fn attached_inertia<const N: usize>(interaction: &Interaction<'_, N>) -> AttachedInertia {
    interaction.attached()
}

/// A dynamic, never sleeping rapier body of a link body's mass properties and gravity scale.
fn rapier_body(body: &LinkBody) -> RigidBodyBuilder {
    RigidBodyBuilder::dynamic()
        .can_sleep(false)
        .gravity_scale(body.gravity_scale)
        .additional_mass_properties(MassProperties::new(
            Vector::new(body.com, 0.0),
            body.mass,
            body.inertia,
        ))
}

/// Checks an arm's parameters, naming the first bad one.
pub(crate) fn check_params<const N: usize, F: ArmFamily<N>>(
    side: &'static str,
    params: &F::Params,
) -> Result<(), BuildError> {
    params
        .validate()
        .map_err(|source| BuildError::ArmParameter { side, source })
}

/// Handles of one arm in a rapier world.
#[derive(Debug, Clone, Copy)]
pub struct MultibodyArm<const N: usize, F: ArmFamily<N>> {
    /// The true model (with payload), for kinematics and energy.
    pub model: F::Arm,
    /// The arm's specification (friction, initial pose).
    pub spec: ArmSpec<N, F>,
    /// Inertia attached at the tip without weight (kg; kg·m² on `φ`).
    pub attached: AttachedInertia,
    /// The fixed base.
    pub base: RigidBodyHandle,
    /// The links from the base (link `N` ends at the end effector).
    pub links: [RigidBodyHandle; N],
    /// The attached inertia's own body welded to the tip, if it has one.
    pub tip_body: Option<RigidBodyHandle>,
    /// The last revolute joint's handle, which also gives the multibody.
    pub last_joint: MultibodyJointHandle,
}

/// Joint positions and velocities read from the multibody.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointReading<const N: usize> {
    /// `q` (rad).
    pub q: SVector<f64, N>,
    /// `q'` (rad/s).
    pub qd: SVector<f64, N>,
}

impl<const N: usize, F: ArmFamily<N>> MultibodyArm<N, F> {
    /// Builds the arm in `bodies`/`joints`, at rest in `spec.initial_q`, with `attached` at
    /// the tip. `N ≥ 1`.
    pub fn build(
        side: &'static str,
        spec: &ArmSpec<N, F>,
        attached: &AttachedInertia,
        gravity: f64,
        bodies: &mut RigidBodySet,
        joints: &mut MultibodyJointSet,
    ) -> Result<Self, BuildError> {
        let lengths = spec.params.lengths();
        let link_bodies = spec.params.link_bodies(spec.payload, attached);
        let base = bodies.insert(RigidBodyBuilder::fixed());
        let mut links = [base; N];
        let mut parent = base;
        let mut anchor = 0.0;
        let mut last_joint = None;
        for (i, body) in link_bodies.links.iter().enumerate() {
            let link = bodies.insert(rapier_body(body));
            let joint = RevoluteJointBuilder::new()
                .local_anchor1(Vector::new(anchor, 0.0))
                .local_anchor2(Vector::ZERO);
            last_joint = Some(
                joints
                    .insert(parent, link, joint, true)
                    .ok_or(BuildError::Multibody { side, joint: i + 1 })?,
            );
            links[i] = link;
            parent = link;
            anchor = lengths[i];
        }
        let last_joint = last_joint.ok_or(BuildError::Multibody { side, joint: 0 })?;
        let tip_body = match &link_bodies.tip {
            Some(body) => {
                let body = bodies.insert(rapier_body(body));
                let weld = FixedJointBuilder::new()
                    .local_anchor1(Vector::new(anchor, 0.0))
                    .local_anchor2(Vector::ZERO);
                joints
                    .insert(parent, body, weld, true)
                    .ok_or(BuildError::Multibody { side, joint: N + 1 })?;
                Some(body)
            }
            None => None,
        };
        let (mb, _) = joints
            .get_mut(last_joint)
            .ok_or(BuildError::Multibody { side, joint: N })?;
        // Resolve the fixed root first (it starts as a 3-DoF free joint) so that the DoF
        // vectors have their final size, then zero rapier's model additions.
        mb.forward_kinematics(bodies, true);
        mb.damping_mut().fill(0.0);
        mb.armature_mut().fill(0.0);
        mb.frictions_mut().fill(0.0);
        mb.apply_displacements(spec.initial_q.as_slice());
        mb.forward_kinematics(bodies, false);
        mb.update_rigid_bodies(bodies, true);
        Ok(Self {
            model: spec.arm(gravity),
            spec: *spec,
            attached: *attached,
            base,
            links,
            tip_body,
            last_joint,
        })
    }

    /// The last link (the one that ends at the end effector).
    pub fn last_link(&self) -> RigidBodyHandle {
        self.links[N - 1]
    }

    /// The last link's length: where the tip sits in its frame (m).
    pub fn tip_offset(&self) -> f64 {
        self.spec.params.lengths()[N - 1]
    }

    fn multibody<'a>(&self, joints: &'a MultibodyJointSet) -> &'a Multibody {
        joints
            .get(self.last_joint)
            .expect("the arm's multibody joint is never removed")
            .0
    }

    fn multibody_mut<'a>(&self, joints: &'a mut MultibodyJointSet) -> &'a mut Multibody {
        joints
            .get_mut(self.last_joint)
            .expect("the arm's multibody joint is never removed")
            .0
    }

    /// `q`, `q'` from the multibody's generalised coordinates.
    pub fn joints(&self, joints: &MultibodyJointSet) -> JointReading<N> {
        let mb = self.multibody(joints);
        let v = mb.generalized_velocity();
        JointReading {
            q: SVector::<f64, N>::from_fn(|i, _| {
                mb.link(i + 1).expect("links 1..=N exist").joint().coords()[ANGLE]
            }),
            qd: SVector::<f64, N>::from_fn(|i, _| v[i]),
        }
    }

    /// Moves the arm to joint state `r` (positions through the multibody's displacements and
    /// forward kinematics, which also place the link bodies).
    pub fn set_joints(
        &self,
        bodies: &mut RigidBodySet,
        joints: &mut MultibodyJointSet,
        r: &JointReading<N>,
    ) {
        let now = self.joints(joints);
        let mb = self.multibody_mut(joints);
        let dq = r.q - now.q;
        mb.apply_displacements(dq.as_slice());
        mb.forward_kinematics(bodies, false);
        mb.update_rigid_bodies(bodies, true);
        let mut v = mb.generalized_velocity_mut();
        for i in 0..N {
            v[i] = r.qd[i];
        }
    }

    /// Sets rapier's (implicitly integrated) per-DoF damping (N·m·s/rad).
    pub fn set_damping(&self, joints: &mut MultibodyJointSet, d: &SVector<f64, N>) {
        let damping = self.multibody_mut(joints).damping_mut();
        for i in 0..N {
            damping[i] = d[i];
        }
    }

    /// Rapier's per-DoF damping, armature and dry friction (all zero unless set).
    pub fn dof_extras(&self, joints: &MultibodyJointSet) -> [SVector<f64, N>; 3] {
        let mb = self.multibody(joints);
        let v = |d: &rapier2d_f64::math::DVector| SVector::<f64, N>::from_fn(|i, _| d[i]);
        [v(mb.damping()), v(mb.armature()), v(mb.frictions())]
    }

    /// Holds joint torques `tau` on the arm until the next call.
    pub fn set_joint_torques(&self, bodies: &mut RigidBodySet, tau: &SVector<f64, N>) {
        for (i, h) in self.links.iter().enumerate() {
            // Joint i + 1's actuator reacts on link i.
            let t = if i + 1 < N {
                tau[i] - tau[i + 1]
            } else {
                tau[i]
            };
            let rb = &mut bodies[*h];
            rb.reset_torques(false);
            rb.add_torque(t, false);
        }
    }

    /// Rapier's joint-space mass matrix at the current pose: its augmented mass evaluated with
    /// `dt = 0` (no damping or spring terms; armature is zero), inverted column by column.
    pub fn mass_matrix(
        &self,
        bodies: &RigidBodySet,
        joints: &mut MultibodyJointSet,
    ) -> Option<Matrix<N>> {
        let mb = self.multibody_mut(joints);
        // Re-runs forward kinematics and assembles the mass matrix with dt = 0.
        mb.dof_inverse_inertia(bodies);
        let lu = mb.inv_augmented_mass();
        let mut inv = Matrix::<N>::zeros();
        for k in 0..N {
            let mut e = rapier2d_f64::math::DVector::zeros(N);
            e[k] = 1.0;
            let col = lu.solve(&e)?;
            for r in 0..N {
                inv[(r, k)] = col[r];
            }
        }
        inv.try_inverse()
    }

    /// Rapier's Jacobian of the tip with respect to `q`, from the multibody's body Jacobian of
    /// the last link (of its centre of mass `c`: linear rows, then the angular row `Jω`) of
    /// the last forward kinematics, moved to the tip `t` by `v_t = v_c + ω ẑ × (t − c)`: the
    /// rows `(x, y)` for two links, `(x, y, φ)` for three.
    pub fn tip_jacobian(&self, bodies: &RigidBodySet, joints: &MultibodyJointSet) -> Matrix<N> {
        let j = self.multibody(joints).body_jacobian(N);
        let c = bodies[self.last_link()].center_of_mass();
        let d = self.tip_from_bodies(bodies) - Vector2::new(c.x, c.y);
        SMatrix::from_fn(|r, k| match r {
            0 => j[(0, k)] - d.y * j[(2, k)],
            1 => j[(1, k)] + d.x * j[(2, k)],
            _ => j[(2, k)],
        })
    }

    /// End-effector position from the last link body's pose as rapier holds it.
    pub fn tip_from_bodies(&self, bodies: &RigidBodySet) -> Vector2<f64> {
        let p = bodies[self.last_link()].position() * Vector::new(self.tip_offset(), 0.0);
        Vector2::new(p.x, p.y)
    }

    /// End-effector position and velocity from the true kinematics.
    pub fn cartesian(&self, r: &JointReading<N>) -> (SVector<f64, N>, SVector<f64, N>) {
        (
            self.model.forward_kinematics(&r.q),
            self.model.jacobian(&r.q) * r.qd,
        )
    }
}

#[cfg(test)]
mod tests {
    use crate::test_support::{paper_spec, uniform};
    use crate::{RapierPlant, RapierSettings};
    use nalgebra::Vector2;
    use teleop_core::CartesianArm;
    use teleop_sim::analytic_plant::JointState;
    use teleop_sim::friction::JointFriction;
    use teleop_sim::plant::Side;

    #[test]
    fn mass_matrix_and_jacobian_equal_the_analytic_model_at_random_poses() {
        let mut spec = paper_spec(JointFriction::PAPER);
        // A payload on the slave and the paper's hand mass on the master: rapier's M must be
        // M(m2 + payload) + m_h JᵀJ (Craig's model plus a weightless point mass at the tip).
        spec.slave.payload = 0.7;
        spec.hand.impedance.mass = 11.6;
        let mut p = RapierPlant::new(&spec, RapierSettings::default()).unwrap();
        let mut rnd = uniform(7);
        for _ in 0..40 {
            for (side, arm_spec, m_a) in [
                (Side::Master, &spec.master, 11.6),
                (Side::Slave, &spec.slave, 0.0),
            ] {
                let q = Vector2::new((rnd() - 0.5) * 6.0, (rnd() - 0.5) * 6.0);
                p.set_joint_state(
                    side,
                    &JointState {
                        q,
                        qd: Vector2::zeros(),
                    },
                )
                .unwrap();
                let model = arm_spec.arm(9.81);
                let j = model.jacobian(&q);
                let expect = model.joint_inertia(&q) + j.transpose() * j * m_a;
                let m = p.mass_matrix(side).unwrap();
                // Both are sums of a few products of O(1) numbers; rapier's goes through an LU
                // inverse and back (cond(M) ≤ ~1e3 here): 1e-9 relative is ample.
                let rel = (m - expect).abs().max() / expect.abs().max();
                assert!(
                    rel < 1e-9,
                    "{side:?} q = {q:?}: {m} vs {expect} (rel {rel:e})"
                );
                // The multibody's body Jacobian of link 2's centre of mass (the tip) and its
                // position: exact kinematics, round-off only.
                let jr = p.rapier_tip_jacobian(side);
                assert!((jr - j).abs().max() < 1e-12, "{jr} vs {j}");
                let x = model.forward_kinematics(&q);
                assert!((p.rapier_tip(side) - x).norm() < 1e-12);
                // The pose is set as a displacement from the previous one: round-off only.
                assert!((p.joint_reading(side).q - q).abs().max() < 1e-14);
            }
        }
        // Rapier's defaults that would alter the model are gone: 0.1 N·m·s/rad damping per
        // DoF, armature, dry friction.
        for side in [Side::Master, Side::Slave] {
            assert_eq!(p.dof_extras(side), [Vector2::zeros(); 3]);
        }
    }
}
