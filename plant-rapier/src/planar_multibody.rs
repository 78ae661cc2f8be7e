//! A planar arm of `N` links ([`teleop_core::PlanarArm`]) as a rapier reduced-coordinate
//! multibody, in a world of its own: the independent check of the recursive joint-space model
//! (mass matrix, tip Jacobian) for arms with distributed mass.
//!
//! A fixed base and `N` links joined by revolute joints. Link `i` is a rigid body with its
//! joint at its local origin, the next joint at `(lᵢ, 0)`, and mass properties only (no
//! collider): mass `mᵢ` with its centre at `(rᵢ, 0)` and rotational inertia `Iᵢ` about it. As in
//! [`crate::multibody_arm`], rapier's per-DoF damping, armature and dry friction are zeroed and
//! the bodies never sleep. The two-link plant ([`crate::multibody_arm`]) is not built from
//! this; it keeps its point-mass construction.

use crate::error::BuildError;
use nalgebra::{SMatrix, SVector, Vector2};
use rapier2d_f64::prelude::*;
use teleop_core::PlanarArm;

/// Rapier's angular coordinate of a revolute joint in 2D (after the two linear ones).
const ANGLE: usize = 2;

/// An `N`-link planar arm in its own rapier world.
pub struct PlanarMultibody<const N: usize> {
    arm: PlanarArm<N>,
    bodies: RigidBodySet,
    joints: MultibodyJointSet,
    links: [RigidBodyHandle; N],
    last_joint: MultibodyJointHandle,
}

impl<const N: usize> std::fmt::Debug for PlanarMultibody<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlanarMultibody")
            .field("arm", &self.arm)
            .field("pose", &self.pose())
            .finish_non_exhaustive()
    }
}

impl<const N: usize> PlanarMultibody<N> {
    /// Builds the arm at joint angles `q`, at rest. `N` must be at least 1.
    pub fn new(arm: &PlanarArm<N>, q: &SVector<f64, N>) -> Result<Self, BuildError> {
        let mut bodies = RigidBodySet::new();
        let mut joints = MultibodyJointSet::new();
        let mut parent = bodies.insert(RigidBodyBuilder::fixed());
        let mut anchor = 0.0;
        let mut links = [parent; N];
        let mut last_joint = None;
        for (i, link) in arm.links.iter().enumerate() {
            let body = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .additional_mass_properties(MassProperties::new(
                        Vector::new(link.com, 0.0),
                        link.mass,
                        link.inertia,
                    )),
            );
            let joint = RevoluteJointBuilder::new()
                .local_anchor1(Vector::new(anchor, 0.0))
                .local_anchor2(Vector::ZERO);
            last_joint = Some(joints.insert(parent, body, joint, true).ok_or(
                BuildError::Multibody {
                    side: "planar",
                    joint: i + 1,
                },
            )?);
            // No pipeline step ever runs in this world: apply the mass properties now (there
            // are no colliders, so they are exactly the ones given).
            bodies[body].recompute_mass_properties_from_colliders(&ColliderSet::new());
            links[i] = body;
            parent = body;
            anchor = link.length;
        }
        let last_joint = last_joint.ok_or(BuildError::Multibody {
            side: "planar",
            joint: 0,
        })?;
        let mb = joints
            .get_mut(last_joint)
            .ok_or(BuildError::Multibody {
                side: "planar",
                joint: N,
            })?
            .0;
        // Resolve the fixed root first (it starts as a free joint) so that the DoF vectors
        // have their final size, then zero rapier's model additions.
        mb.forward_kinematics(&bodies, true);
        mb.damping_mut().fill(0.0);
        mb.armature_mut().fill(0.0);
        mb.frictions_mut().fill(0.0);
        let mut out = Self {
            arm: *arm,
            bodies,
            joints,
            links,
            last_joint,
        };
        out.set_pose(q);
        Ok(out)
    }

    fn multibody(&self) -> &Multibody {
        self.joints
            .get(self.last_joint)
            .expect("the arm's multibody joint is never removed")
            .0
    }

    /// The joint angles `q` of the multibody's generalised coordinates.
    pub fn pose(&self) -> SVector<f64, N> {
        let mb = self.multibody();
        SVector::from_fn(|i, _| mb.link(i + 1).expect("links 1..=N exist").joint().coords()[ANGLE])
    }

    /// Moves the arm to `q` (a displacement of the generalised coordinates, then forward
    /// kinematics, which also places the link bodies).
    pub fn set_pose(&mut self, q: &SVector<f64, N>) {
        let dq = q - self.pose();
        let bodies = &mut self.bodies;
        let mb = self
            .joints
            .get_mut(self.last_joint)
            .expect("the arm's multibody joint is never removed")
            .0;
        mb.apply_displacements(dq.as_slice());
        mb.forward_kinematics(bodies, false);
        mb.update_rigid_bodies(bodies, true);
    }

    /// Rapier's joint-space mass matrix at the current pose: its augmented mass with `dt = 0`
    /// (no damping or spring terms; armature is zero), inverted column by column.
    pub fn mass_matrix(&mut self) -> Option<SMatrix<f64, N, N>> {
        let bodies = &self.bodies;
        let mb = self
            .joints
            .get_mut(self.last_joint)
            .expect("the arm's multibody joint is never removed")
            .0;
        mb.dof_inverse_inertia(bodies);
        let lu = mb.inv_augmented_mass();
        let mut inv = SMatrix::<f64, N, N>::zeros();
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

    /// The tip (the last link's distal end) in the base frame, from the last body's pose.
    pub fn tip(&self) -> Vector2<f64> {
        let length = self.arm.links[N - 1].length;
        let p = self.bodies[self.links[N - 1]].position() * Vector::new(length, 0.0);
        Vector2::new(p.x, p.y)
    }

    /// Rapier's Jacobian of the tip's `(x, y)` and of the last link's angle with respect to
    /// `q`: the multibody's body Jacobian of the last link (of its centre of mass `c`, linear
    /// rows, then the angular row `Jω`), moved to the tip `t` by `v_t = v_c + ω ẑ × (t − c)`.
    pub fn tip_jacobian(&self) -> SMatrix<f64, 3, N> {
        let j = self.multibody().body_jacobian(N);
        let c = self.bodies[self.links[N - 1]].center_of_mass();
        let d = self.tip() - Vector2::new(c.x, c.y);
        SMatrix::from_fn(|r, k| match r {
            0 => j[(0, k)] - d.y * j[(2, k)],
            1 => j[(1, k)] + d.x * j[(2, k)],
            _ => j[(2, k)],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use teleop_core::{CartesianArm, PlanarLink, TwoLinkArm, TwoLinkParams};

    /// Three links with centre-of-mass offsets away from the link ends and non-zero inertias.
    fn three_link() -> PlanarArm<3> {
        PlanarArm::new(
            [
                PlanarLink {
                    mass: 2.1,
                    length: 0.5,
                    com: 0.19,
                    inertia: 0.061,
                },
                PlanarLink {
                    mass: 1.4,
                    length: 0.42,
                    com: 0.27,
                    inertia: 0.023,
                },
                PlanarLink {
                    mass: 0.65,
                    length: 0.2,
                    com: 0.08,
                    inertia: 0.0042,
                },
            ],
            9.81,
        )
    }

    #[test]
    fn rapier_mass_matrix_and_tip_jacobian_equal_the_recursive_model_for_three_links() {
        let arm = three_link();
        let mut rnd = crate::test_support::uniform(21);
        let mut mb = PlanarMultibody::new(&arm, &Vector3::new(0.3, 1.0, -0.5)).unwrap();
        let (mut worst_m, mut worst_j) = (0.0f64, 0.0f64);
        for _ in 0..100 {
            let q = Vector3::new(
                (rnd() - 0.5) * 6.0,
                (rnd() - 0.5) * 6.0,
                (rnd() - 0.5) * 6.0,
            );
            mb.set_pose(&q);
            // The pose is set as a displacement from the previous one: round-off only.
            assert!((mb.pose() - q).abs().max() < 1e-13);
            let expect = arm.joint_inertia(&q);
            let m = mb.mass_matrix().unwrap();
            worst_m = worst_m.max((m - expect).abs().max() / expect.abs().max());
            // (x, y, φ): the model's task Jacobian is exactly these rows.
            let j = arm.jacobian(&q);
            let jr = mb.tip_jacobian();
            worst_j = worst_j.max((jr - j).abs().max());
            assert!((mb.tip() - arm.poses(&q).tip).norm() < 1e-12);
        }
        eprintln!("rapier vs PlanarArm<3>: mass matrix {worst_m:e} relative, Jacobian {worst_j:e}");
        // rapier's M goes through its own recursion, an LU inverse and back (cond(M) ≲ 1e3
        // here): 1e-9 relative, the bound. The Jacobian is kinematics only.
        assert!(worst_m < 1e-9, "mass matrix: {worst_m:e}");
        assert!(worst_j < 1e-9, "Jacobian: {worst_j:e}");
        // Rapier's defaults that would alter the model are gone.
        let dofs = mb.multibody();
        assert!(
            dofs.damping()
                .iter()
                .chain(dofs.armature().iter())
                .all(|v| *v == 0.0)
        );
    }

    #[test]
    fn two_point_mass_links_reproduce_the_two_link_arm() {
        // The same multibody construction with Craig's point masses gives the closed-form
        // two-link model: the plant's own construction and this one agree.
        let two = TwoLinkArm::new(
            TwoLinkParams {
                m1: 2.3,
                m2: 2.3,
                l1: 0.5,
                l2: 0.5,
            },
            9.81,
        );
        let planar = PlanarArm::from(two);
        let mut mb = PlanarMultibody::new(&planar, &Vector2::new(0.2, 1.2)).unwrap();
        let mut rnd = crate::test_support::uniform(4);
        for _ in 0..40 {
            let q = Vector2::new((rnd() - 0.5) * 6.0, (rnd() - 0.5) * 6.0);
            mb.set_pose(&q);
            let expect = two.joint_inertia(&q);
            let m = mb.mass_matrix().unwrap();
            assert!((m - expect).abs().max() / expect.abs().max() < 1e-9);
            let j = mb.tip_jacobian();
            let jr = SMatrix::<f64, 2, 2>::from_fn(|r, k| j[(r, k)]);
            assert!((jr - two.jacobian(&q)).abs().max() < 1e-12);
        }
    }
}
