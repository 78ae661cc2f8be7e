//! A robot described in Cartesian space.
//!
//! Equations (1)–(2) of the paper are written in Cartesian space with `Mx(q)` and `Nx(q, qd)`.
//! Every model here is defined by its joint-space dynamics `M(q) qdd + V(q, qd) + G(q) = tau`
//! and its forward kinematics `h(q)` in the **base frame**; the Cartesian model follows from
//! `x'' = J qdd + J' qd` and `tau = J^T f`:
//!
//! `Mx = J^-T M J^-1`, `Nx = J^-T (V + G) - Mx J' qd`.
//!
//! This is the frame-consistent form of the paper's Section IV model (docs/src/paper/departures.md,
//! item 1): the paper's `Mx`, `Gx` are in the tool frame {3}; they equal the base-frame ones
//! rotated by `q1 + q2`.

use nalgebra::{SMatrix, SVector};

/// A column vector of `N` reals (joint or Cartesian space).
pub type Vector<const N: usize> = SVector<f64, N>;
/// An `N x N` real matrix.
pub type Matrix<const N: usize> = SMatrix<f64, N, N>;

/// Why a Cartesian model could not be evaluated.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ArmError {
    /// The pose is (close to) a kinematic singularity: `Mx` is unbounded there.
    #[error("singular arm pose: {what} = {value:.3e}, below the tolerance {tolerance:.3e}")]
    Singular {
        /// The quantity that vanishes at the singularity (for the two-link arm `|sin(q2)|`).
        what: &'static str,
        /// Its value at this pose.
        value: f64,
        /// The smallest value accepted.
        tolerance: f64,
    },
    /// A joint position or velocity is NaN or infinite.
    #[error("non-finite joint state")]
    NonFinite,
    /// The joint-space inertia matrix is not positive definite (bad parameters).
    #[error("joint-space inertia matrix is not positive definite")]
    InertiaNotPositiveDefinite,
}

/// The Cartesian dynamic model of an arm at one state, in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianModel<const N: usize> {
    /// End-effector position `h(q)`.
    pub x: Vector<N>,
    /// End-effector velocity `J qd`.
    pub xd: Vector<N>,
    /// Base-frame Jacobian `J = dh/dq`.
    pub jacobian: Matrix<N>,
    /// `J^-1`.
    pub jacobian_inv: Matrix<N>,
    /// Cartesian inertia `Mx = J^-T M J^-1`.
    pub mx: Matrix<N>,
    /// `Mx^-1 = J M^-1 J^T` (computed directly, better conditioned than inverting `Mx`).
    pub mx_inv: Matrix<N>,
    /// Cartesian Coriolis, centrifugal and gravity forces `Nx = J^-T (V + G) - Mx J' qd`.
    pub nx: Vector<N>,
    /// `J' qd`, the velocity-product part of the end-effector acceleration.
    pub jdot_qd: Vector<N>,
}

/// Every joint-space term at one state, computed in one pass (shared trigonometry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTerms<const N: usize> {
    /// End-effector position `h(q)`.
    pub x: Vector<N>,
    /// Base-frame Jacobian.
    pub jacobian: Matrix<N>,
    /// `J' q'`.
    pub jdot_qd: Vector<N>,
    /// `M(q)`.
    pub inertia: Matrix<N>,
    /// `V(q, q')`.
    pub coriolis: Vector<N>,
    /// `G(q)`.
    pub gravity: Vector<N>,
}

/// A serial robot with `N` joints whose end effector moves in an `N`-dimensional task space.
///
/// Implement the joint-space terms; the Cartesian model is derived by
/// [`CartesianArm::cartesian`]. An n-DOF robot plugs in by implementing this trait with
/// `N = n` (square Jacobian).
pub trait CartesianArm<const N: usize> {
    /// Forward kinematics `x = h(q)` in the base frame.
    fn forward_kinematics(&self, q: &Vector<N>) -> Vector<N>;
    /// Base-frame Jacobian `dh/dq`.
    fn jacobian(&self, q: &Vector<N>) -> Matrix<N>;
    /// Time derivative of the base-frame Jacobian along `qd`.
    fn jacobian_dot(&self, q: &Vector<N>, qd: &Vector<N>) -> Matrix<N>;
    /// Joint-space inertia `M(q)`.
    fn joint_inertia(&self, q: &Vector<N>) -> Matrix<N>;
    /// Joint-space Coriolis and centrifugal torques `V(q, qd)`.
    fn joint_coriolis(&self, q: &Vector<N>, qd: &Vector<N>) -> Vector<N>;
    /// Joint-space gravity torques `G(q)`.
    fn joint_gravity(&self, q: &Vector<N>) -> Vector<N>;
    /// Rejects a pose at which the Cartesian model is unbounded.
    fn check_pose(&self, q: &Vector<N>) -> Result<(), ArmError>;

    /// All joint-space terms at once; override to share work between them.
    fn joint_terms(&self, q: &Vector<N>, qd: &Vector<N>) -> JointTerms<N> {
        JointTerms {
            x: self.forward_kinematics(q),
            jacobian: self.jacobian(q),
            jdot_qd: self.jacobian_dot(q, qd) * qd,
            inertia: self.joint_inertia(q),
            coriolis: self.joint_coriolis(q, qd),
            gravity: self.joint_gravity(q),
        }
    }

    /// Total mechanical energy (kinetic plus potential), used to check integrators.
    fn energy(&self, q: &Vector<N>, qd: &Vector<N>) -> f64;

    /// Joint accelerations `M^-1 (tau - V - G)` for applied joint torques `tau`.
    fn joint_acceleration(
        &self,
        q: &Vector<N>,
        qd: &Vector<N>,
        tau: &Vector<N>,
    ) -> Result<Vector<N>, ArmError> {
        let m = self
            .joint_inertia(q)
            .cholesky()
            .ok_or(ArmError::InertiaNotPositiveDefinite)?;
        Ok(m.solve(&(tau - self.joint_coriolis(q, qd) - self.joint_gravity(q))))
    }

    /// The Cartesian model at `(q, qd)`, or an error at a singular pose.
    fn cartesian(&self, q: &Vector<N>, qd: &Vector<N>) -> Result<CartesianModel<N>, ArmError> {
        if !(q.iter().all(|v| v.is_finite()) && qd.iter().all(|v| v.is_finite())) {
            return Err(ArmError::NonFinite);
        }
        self.check_pose(q)?;
        let t = self.joint_terms(q, qd);
        let jacobian = t.jacobian;
        let jacobian_inv = jacobian.try_inverse().ok_or(ArmError::Singular {
            what: "det(J)",
            value: 0.0,
            tolerance: 0.0,
        })?;
        let m = t.inertia;
        let chol = m.cholesky().ok_or(ArmError::InertiaNotPositiveDefinite)?;
        let mx = jacobian_inv.transpose() * m * jacobian_inv;
        // Symmetrise away round-off: both are symmetric by construction.
        let mx = (mx + mx.transpose()) * 0.5;
        let mx_inv = jacobian * chol.solve(&jacobian.transpose());
        let mx_inv = (mx_inv + mx_inv.transpose()) * 0.5;
        let jdot_qd = t.jdot_qd;
        let nx = jacobian_inv.transpose() * (t.coriolis + t.gravity) - mx * jdot_qd;
        Ok(CartesianModel {
            x: t.x,
            xd: jacobian * qd,
            jacobian,
            jacobian_inv,
            mx,
            mx_inv,
            nx,
            jdot_qd,
        })
    }
}

/// Test oracle: an arm seen only through its joint-space terms, so that
/// [`CartesianArm::cartesian`] runs the trait's generic formula even for arms that override it
/// with a closed form.
#[cfg(test)]
pub(crate) struct Generic<'a, A>(pub &'a A);

#[cfg(test)]
impl<const N: usize, A: CartesianArm<N>> CartesianArm<N> for Generic<'_, A> {
    fn forward_kinematics(&self, q: &Vector<N>) -> Vector<N> {
        self.0.forward_kinematics(q)
    }
    fn jacobian(&self, q: &Vector<N>) -> Matrix<N> {
        self.0.jacobian(q)
    }
    fn jacobian_dot(&self, q: &Vector<N>, qd: &Vector<N>) -> Matrix<N> {
        self.0.jacobian_dot(q, qd)
    }
    fn joint_inertia(&self, q: &Vector<N>) -> Matrix<N> {
        self.0.joint_inertia(q)
    }
    fn joint_coriolis(&self, q: &Vector<N>, qd: &Vector<N>) -> Vector<N> {
        self.0.joint_coriolis(q, qd)
    }
    fn joint_gravity(&self, q: &Vector<N>) -> Vector<N> {
        self.0.joint_gravity(q)
    }
    fn check_pose(&self, q: &Vector<N>) -> Result<(), ArmError> {
        self.0.check_pose(q)
    }
    fn joint_terms(&self, q: &Vector<N>, qd: &Vector<N>) -> JointTerms<N> {
        self.0.joint_terms(q, qd)
    }
    fn energy(&self, q: &Vector<N>, qd: &Vector<N>) -> f64 {
        self.0.energy(q, qd)
    }
}
