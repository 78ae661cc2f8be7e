//! The planar two-link arm of the paper's Section IV.
//!
//! Craig's model: point masses `m1`, `m2` at the distal ends of links of length `l1`, `l2`,
//! revolute joints, gravity `g` along `-y` of the base frame. Joint-space terms
//! (docs/src/paper/departures.md, item 1):
//!
//! - `M11 = l2² m2 + 2 l1 l2 m2 c2 + l1² (m1 + m2)`, `M12 = l2² m2 + l1 l2 m2 c2`, `M22 = l2² m2`
//! - `V = [-m2 l1 l2 s2 qd2² - 2 m2 l1 l2 s2 qd1 qd2, m2 l1 l2 s2 qd1²]`
//! - `G = [m2 l2 g c12 + (m1 + m2) l1 g c1, m2 l2 g c12]`
//!
//! The paper prints the Cartesian model in the tool frame {3}; this implementation works in the
//! base frame {0} (see [`crate::arm`]). `sin(q2) = 0` (stretched or folded arm) is singular.

use crate::arm::{ArmError, CartesianArm, CartesianModel, JointTerms, Matrix, Vector};
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// Physical parameters of a two-link arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwoLinkParams {
    /// Point mass at the distal end of link 1 (kg).
    pub m1: f64,
    /// Point mass at the distal end of link 2, i.e. at the end effector (kg).
    pub m2: f64,
    /// Length of link 1 (m).
    pub l1: f64,
    /// Length of link 2 (m).
    pub l2: f64,
}

impl TwoLinkParams {
    /// The same arm carrying an extra point mass at the end effector (an unknown payload).
    pub fn with_payload(self, payload: f64) -> Self {
        Self {
            m2: self.m2 + payload,
            ..self
        }
    }

    /// Checks that masses and lengths are finite and positive, naming the first bad field.
    pub fn validate(&self) -> Result<(), (&'static str, f64)> {
        for (name, v) in [
            ("m1", self.m1),
            ("m2", self.m2),
            ("l1", self.l1),
            ("l2", self.l2),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((name, v));
            }
        }
        Ok(())
    }
}

/// Default smallest `|sin(q2)|` accepted; `Mx` grows like `1/sin²(q2)` near it.
pub const DEFAULT_SINGULARITY_TOLERANCE: f64 = 1e-3;

/// The planar two-link arm with point masses (the paper's master and slave).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkArm {
    /// Masses and lengths.
    pub params: TwoLinkParams,
    /// Gravitational acceleration along `-y` (m/s²).
    pub gravity: f64,
    /// Smallest `|sin(q2)|` for which the Cartesian model is evaluated.
    pub singularity_tolerance: f64,
    /// The constant factors of the joint-space terms, computed once by [`Self::new`].
    /// Build a changed arm with [`Self::new`]: changing `params` or `gravity` in place
    /// leaves these stale (debug builds assert against it).
    products: ConstantProducts,
}

/// The products of masses, lengths and gravity in the joint-space terms (module docs), each
/// evaluated in the same order as written there so that the terms are bit-identical to the
/// expressions evaluated in full.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ConstantProducts {
    /// `l2 · l2 · m2` (`M22`, and the constant part of `M11`, `M12`).
    l2l2m2: f64,
    /// `l1 · l2 · m2` (the `c2` factor of `M12`).
    l1l2m2: f64,
    /// `2 · l1 · l2 · m2` (the `c2` factor of `M11`).
    two_l1l2m2: f64,
    /// `l1 · l1 · (m1 + m2)` (in `M11`).
    l1l1m12: f64,
    /// `m2 · l1 · l2` (the `s2` factor of `V`; rounded differently from `l1l2m2`).
    m2l1l2: f64,
    /// `m2 · l2 · g` (the `c12` factor of `G`).
    m2l2g: f64,
    /// `(m1 + m2) · l1 · g` (the `c1` factor of `G1`).
    m12l1g: f64,
}

impl ConstantProducts {
    fn of(p: &TwoLinkParams, g: f64) -> Self {
        let TwoLinkParams { m1, m2, l1, l2 } = *p;
        Self {
            l2l2m2: l2 * l2 * m2,
            l1l2m2: l1 * l2 * m2,
            two_l1l2m2: 2.0 * l1 * l2 * m2,
            l1l1m12: l1 * l1 * (m1 + m2),
            m2l1l2: m2 * l1 * l2,
            m2l2g: m2 * l2 * g,
            m12l1g: (m1 + m2) * l1 * g,
        }
    }

    /// Bit-equality, so that NaN parameters (an FMU before its start values) compare equal.
    fn same_bits(&self, other: &Self) -> bool {
        let bits = |p: &Self| {
            [
                p.l2l2m2,
                p.l1l2m2,
                p.two_l1l2m2,
                p.l1l1m12,
                p.m2l1l2,
                p.m2l2g,
                p.m12l1g,
            ]
            .map(f64::to_bits)
        };
        bits(self) == bits(other)
    }
}

impl TwoLinkArm {
    /// An arm with the given parameters, gravity `g` and the default singularity tolerance.
    pub fn new(params: TwoLinkParams, gravity: f64) -> Self {
        Self {
            params,
            gravity,
            singularity_tolerance: DEFAULT_SINGULARITY_TOLERANCE,
            products: ConstantProducts::of(&params, gravity),
        }
    }

    /// Positions of the elbow (mass 1) and of the end effector (mass 2).
    pub fn link_positions(&self, q: &Vector<2>) -> (Vector2<f64>, Vector2<f64>) {
        let TwoLinkParams { l1, l2, .. } = self.params;
        let elbow = Vector2::new(l1 * q[0].cos(), l1 * q[0].sin());
        let q12 = q[0] + q[1];
        (elbow, elbow + Vector2::new(l2 * q12.cos(), l2 * q12.sin()))
    }

    /// [`CartesianArm::joint_terms`] from the sines and cosines of the joint angles,
    /// `trig = [(sin q1, cos q1), (sin q2, cos q2)]`: for a host that has them already (or
    /// obtains them more cheaply than two `sin_cos`, e.g. by angle addition from a nearby
    /// pose); `joint_terms` is this with `sin_cos` of `q`, bit for bit.
    #[inline]
    pub fn joint_terms_from_trig(&self, trig: &[(f64, f64); 2], qd: &Vector<2>) -> JointTerms<2> {
        // The same expressions as the individual methods, with each sine and cosine once and
        // the constant products once per arm (bit for bit: the same order of evaluation).
        let TwoLinkParams { l1, l2, .. } = self.params;
        let p = &self.products;
        debug_assert!(
            p.same_bits(&ConstantProducts::of(&self.params, self.gravity)),
            "params or gravity changed in place: build the arm with TwoLinkArm::new"
        );
        let [(s1, c1), (s2, c2)] = *trig;
        // Angle addition instead of a third sin_cos: exact to a few ulp.
        let (s12, c12) = (s1 * c2 + c1 * s2, c1 * c2 - s1 * s2);
        let (w1, w12) = (qd[0], qd[0] + qd[1]);
        let jacobian = Matrix2::new(-l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12);
        let jdot = Matrix2::new(
            -l1 * c1 * w1 - l2 * c12 * w12,
            -l2 * c12 * w12,
            -l1 * s1 * w1 - l2 * s12 * w12,
            -l2 * s12 * w12,
        );
        let m12 = p.l2l2m2 + p.l1l2m2 * c2;
        let h = p.m2l1l2 * s2;
        JointTerms {
            x: Vector2::new(l1 * c1 + l2 * c12, l1 * s1 + l2 * s12),
            jacobian,
            jdot_qd: jdot * qd,
            inertia: Matrix2::new(p.l2l2m2 + p.two_l1l2m2 * c2 + p.l1l1m12, m12, m12, p.l2l2m2),
            coriolis: Vector2::new(
                -h * qd[1] * qd[1] - 2.0 * h * qd[0] * qd[1],
                h * qd[0] * qd[0],
            ),
            gravity: Vector2::new(p.m2l2g * c12 + p.m12l1g * c1, p.m2l2g * c12),
        }
    }
}

impl CartesianArm<2> for TwoLinkArm {
    fn forward_kinematics(&self, q: &Vector<2>) -> Vector<2> {
        self.link_positions(q).1
    }

    fn jacobian(&self, q: &Vector<2>) -> Matrix<2> {
        let TwoLinkParams { l1, l2, .. } = self.params;
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        Matrix2::new(-l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12)
    }

    fn jacobian_dot(&self, q: &Vector<2>, qd: &Vector<2>) -> Matrix<2> {
        let TwoLinkParams { l1, l2, .. } = self.params;
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let w1 = qd[0];
        let w12 = qd[0] + qd[1];
        Matrix2::new(
            -l1 * c1 * w1 - l2 * c12 * w12,
            -l2 * c12 * w12,
            -l1 * s1 * w1 - l2 * s12 * w12,
            -l2 * s12 * w12,
        )
    }

    fn joint_inertia(&self, q: &Vector<2>) -> Matrix<2> {
        let TwoLinkParams { m1, m2, l1, l2 } = self.params;
        let c2 = q[1].cos();
        let m12 = l2 * l2 * m2 + l1 * l2 * m2 * c2;
        Matrix2::new(
            l2 * l2 * m2 + 2.0 * l1 * l2 * m2 * c2 + l1 * l1 * (m1 + m2),
            m12,
            m12,
            l2 * l2 * m2,
        )
    }

    fn joint_coriolis(&self, q: &Vector<2>, qd: &Vector<2>) -> Vector<2> {
        let TwoLinkParams { m2, l1, l2, .. } = self.params;
        let h = m2 * l1 * l2 * q[1].sin();
        Vector2::new(
            -h * qd[1] * qd[1] - 2.0 * h * qd[0] * qd[1],
            h * qd[0] * qd[0],
        )
    }

    fn joint_gravity(&self, q: &Vector<2>) -> Vector<2> {
        let TwoLinkParams { m1, m2, l1, l2 } = self.params;
        let g = self.gravity;
        let c1 = q[0].cos();
        let c12 = (q[0] + q[1]).cos();
        Vector2::new(
            m2 * l2 * g * c12 + (m1 + m2) * l1 * g * c1,
            m2 * l2 * g * c12,
        )
    }

    fn joint_terms(&self, q: &Vector<2>, qd: &Vector<2>) -> JointTerms<2> {
        self.joint_terms_from_trig(&[q[0].sin_cos(), q[1].sin_cos()], qd)
    }

    /// The Cartesian model in closed form (the same model as the generic
    /// [`CartesianArm::cartesian`], with each sine and cosine computed once and no matrix
    /// inversion or factorisation):
    ///
    /// - `det J = l1 l2 s2`, so `J⁻¹` is the adjugate over it;
    /// - `Mx = m2 I + (m1 / s2²) u uᵀ` with `u = (c12, s12)`: the paper's frame-{3}
    ///   `diag(m2 + m1/s2², m2)` rotated by `q1 + q2` (docs/src/paper/departures.md, item 1);
    /// - `Mx⁻¹ = J M⁻¹ Jᵀ = (s2² I + (m1/m2) u⊥ u⊥ᵀ) / (m1 + m2 s2²)` with `u⊥ = (−s12, c12)`,
    ///   the inverse of the above (Sherman–Morrison), written with positive terms only so that
    ///   it has no cancellation near the singularity;
    /// - `Nx = J⁻ᵀ (V + G) − Mx J' q'`.
    ///
    /// `M` is positive definite exactly when `m2 > 0` and `m1 + m2 s2² > 0` (its trailing
    /// entry `l2² m2` and its determinant `l1² l2² m2 (m1 + m2 s2²)`).
    #[inline(always)]
    fn cartesian(&self, q: &Vector<2>, qd: &Vector<2>) -> Result<CartesianModel<2>, ArmError> {
        if !(q.iter().all(|v| v.is_finite()) && qd.iter().all(|v| v.is_finite())) {
            return Err(ArmError::NonFinite);
        }
        let TwoLinkParams { m1, m2, l1, l2 } = self.params;
        let g = self.gravity;
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        // The same test as `check_pose`, with the sine already at hand.
        if s2.abs() < self.singularity_tolerance {
            return Err(ArmError::Singular {
                what: "|sin(q2)|",
                value: s2.abs(),
                tolerance: self.singularity_tolerance,
            });
        }
        let det = l1 * l2 * s2;
        if !(det.is_finite() && det != 0.0) {
            return Err(ArmError::Singular {
                what: "det(J)",
                value: det,
                tolerance: 0.0,
            });
        }
        let dm = m1 + m2 * s2 * s2;
        if !(m2 > 0.0 && dm > 0.0) {
            return Err(ArmError::InertiaNotPositiveDefinite);
        }
        let (s12, c12) = (s1 * c2 + c1 * s2, c1 * c2 - s1 * s2);
        let (w1, w12) = (qd[0], qd[0] + qd[1]);
        let (j11, j12, j21, j22) = (-l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12);
        let jacobian = Matrix2::new(j11, j12, j21, j22);
        let inv_det = 1.0 / det;
        let jacobian_inv =
            Matrix2::new(j22 * inv_det, -j12 * inv_det, -j21 * inv_det, j11 * inv_det);
        let a = m1 / (s2 * s2);
        let (cc, cs, ss) = (c12 * c12, c12 * s12, s12 * s12);
        let mx = Matrix2::new(m2 + a * cc, a * cs, a * cs, m2 + a * ss);
        let (r, k) = (m1 / m2, 1.0 / dm);
        let s22 = s2 * s2;
        let mx_inv = Matrix2::new(
            (s22 + r * ss) * k,
            -(r * cs) * k,
            -(r * cs) * k,
            (s22 + r * cc) * k,
        );
        let jdot_qd = Vector2::new(
            -l1 * c1 * w1 * w1 - l2 * c12 * w12 * w12,
            -l1 * s1 * w1 * w1 - l2 * s12 * w12 * w12,
        );
        let h = m2 * l1 * l2 * s2;
        let g12 = m2 * l2 * g * c12;
        let vg = Vector2::new(
            -h * qd[1] * qd[1] - 2.0 * h * qd[0] * qd[1] + g12 + (m1 + m2) * l1 * g * c1,
            h * qd[0] * qd[0] + g12,
        );
        let nx = jacobian_inv.transpose() * vg - mx * jdot_qd;
        Ok(CartesianModel {
            x: Vector2::new(l1 * c1 + l2 * c12, l1 * s1 + l2 * s12),
            xd: jacobian * qd,
            jacobian,
            jacobian_inv,
            mx,
            mx_inv,
            nx,
            jdot_qd,
        })
    }

    fn check_pose(&self, q: &Vector<2>) -> Result<(), ArmError> {
        let s2 = q[1].sin().abs();
        if s2 < self.singularity_tolerance {
            return Err(ArmError::Singular {
                what: "|sin(q2)|",
                value: s2,
                tolerance: self.singularity_tolerance,
            });
        }
        Ok(())
    }

    fn energy(&self, q: &Vector<2>, qd: &Vector<2>) -> f64 {
        let kinetic = 0.5 * qd.dot(&(self.joint_inertia(q) * qd));
        let (elbow, tip) = self.link_positions(q);
        kinetic + self.gravity * (self.params.m1 * elbow.y + self.params.m2 * tip.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::Generic;
    use approx::assert_relative_eq;

    fn master() -> TwoLinkArm {
        TwoLinkArm::new(
            TwoLinkParams {
                m1: 2.3,
                m2: 2.3,
                l1: 0.5,
                l2: 0.5,
            },
            9.81,
        )
    }

    /// Deterministic pseudo-random poses (SplitMix64) with `|sin q2| > 0.05`.
    fn poses(n: usize) -> Vec<(Vector<2>, Vector<2>)> {
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = move || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut out = Vec::new();
        while out.len() < n {
            let q = Vector2::new(
                (next() - 0.5) * 2.0 * std::f64::consts::PI,
                (next() - 0.5) * 2.0 * std::f64::consts::PI,
            );
            let qd = Vector2::new((next() - 0.5) * 4.0, (next() - 0.5) * 4.0);
            if q[1].sin().abs() > 0.05 {
                out.push((q, qd));
            }
        }
        out
    }

    /// The paper's frame-{3} `Mx`, `Gx` (Section IV, Craig's example), as printed.
    fn paper_frame3(arm: &TwoLinkArm, q: &Vector<2>) -> (Matrix<2>, Vector<2>) {
        let TwoLinkParams { m1, m2, .. } = arm.params;
        let g = arm.gravity;
        let s2 = q[1].sin();
        let c1 = q[0].cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        (
            Matrix2::new(m2 + m1 / (s2 * s2), 0.0, 0.0, m2),
            Vector2::new(m1 * g * c1 / s2 + m2 * g * s12, m2 * g * c12),
        )
    }

    #[test]
    fn base_frame_mx_and_gravity_equal_paper_frame3_rotated() {
        let arm = master();
        for (q, _) in poses(100) {
            let zero = Vector2::zeros();
            let model = arm.cartesian(&q, &zero).unwrap();
            let (mx3, gx3) = paper_frame3(&arm, &q);
            let r = nalgebra::Rotation2::new(q[0] + q[1]).into_inner();
            let mx0 = r * mx3 * r.transpose();
            let gx0 = r * gx3;
            // Both sides are O(1/s2²) with s2 ≥ 0.05; 1e-12 relative to the largest entry.
            let scale = mx0.abs().max();
            assert!((model.mx - mx0).abs().max() <= 1e-12 * scale, "Mx at {q:?}");
            // At rest Nx is gravity only.
            let gscale = gx0.abs().max().max(1.0);
            assert!(
                (model.nx - gx0).abs().max() <= 1e-12 * gscale,
                "Gx at {q:?}"
            );
            // Symmetric positive definite.
            assert_eq!(model.mx, model.mx.transpose());
            assert!(model.mx.cholesky().is_some());
            // mx_inv is the inverse of mx.
            let eye = model.mx * model.mx_inv;
            assert!((eye - Matrix2::identity()).abs().max() < 1e-11);
        }
    }

    #[test]
    fn joint_and_cartesian_forms_give_the_same_acceleration() {
        let arm = master();
        for (i, (q, qd)) in poses(50).into_iter().enumerate() {
            let f = Vector2::new(
                (i as f64 * 0.37).sin() * 20.0,
                (i as f64 * 0.71).cos() * 20.0,
            );
            let model = arm.cartesian(&q, &qd).unwrap();
            let tau = model.jacobian.transpose() * f;
            let qdd = arm.joint_acceleration(&q, &qd, &tau).unwrap();
            let xdd_joint = model.jacobian * qdd + model.jdot_qd;
            let xdd_cart = model.mx_inv * (f - model.nx);
            let scale = xdd_joint.abs().max().max(1.0);
            // Both are O(cond(J)²) eps computations; cond(J) ≤ ~40 for |s2| > 0.05.
            assert!((xdd_joint - xdd_cart).abs().max() < 1e-9 * scale);
        }
    }

    #[test]
    fn jacobian_and_its_derivative_match_finite_differences() {
        let arm = master();
        for (q, qd) in poses(20) {
            // Central differences: truncation O(h²) with h = 1e-6, round-off O(eps/h).
            let h = 1e-6;
            let mut jfd = Matrix2::zeros();
            for k in 0..2 {
                let mut dq = Vector2::zeros();
                dq[k] = h;
                let col = (arm.forward_kinematics(&(q + dq)) - arm.forward_kinematics(&(q - dq)))
                    / (2.0 * h);
                jfd.set_column(k, &col);
            }
            assert_relative_eq!(arm.jacobian(&q), jfd, epsilon = 1e-8);
            let jdot_fd = (arm.jacobian(&(q + qd * h)) - arm.jacobian(&(q - qd * h))) / (2.0 * h);
            assert_relative_eq!(arm.jacobian_dot(&q, &qd), jdot_fd, epsilon = 1e-7);
        }
    }

    #[test]
    fn coriolis_matches_the_christoffel_symbols_of_the_inertia() {
        // V_i = sum_jk (dM_ij/dq_k - 0.5 dM_jk/dq_i) qd_j qd_k, with dM/dq by central differences.
        let arm = master();
        for (q, qd) in poses(20) {
            let h = 1e-6;
            let dm = |k: usize| {
                let mut dq = Vector2::zeros();
                dq[k] = h;
                (arm.joint_inertia(&(q + dq)) - arm.joint_inertia(&(q - dq))) / (2.0 * h)
            };
            let d = [dm(0), dm(1)];
            let mut v = Vector2::zeros();
            for i in 0..2 {
                for j in 0..2 {
                    for k in 0..2 {
                        v[i] += (d[k][(i, j)] - 0.5 * d[i][(j, k)]) * qd[j] * qd[k];
                    }
                }
            }
            assert_relative_eq!(arm.joint_coriolis(&q, &qd), v, epsilon = 1e-7);
        }
    }

    #[test]
    fn gravity_is_the_gradient_of_the_potential_energy() {
        let arm = master();
        for (q, _) in poses(20) {
            let h = 1e-6;
            let z = Vector2::zeros();
            let mut g = Vector2::zeros();
            for k in 0..2 {
                let mut dq = Vector2::zeros();
                dq[k] = h;
                g[k] = (arm.energy(&(q + dq), &z) - arm.energy(&(q - dq), &z)) / (2.0 * h);
            }
            assert_relative_eq!(arm.joint_gravity(&q), g, epsilon = 1e-7);
        }
    }

    #[test]
    fn one_pass_joint_terms_equal_the_individual_methods() {
        let arm = master();
        for (q, qd) in poses(30) {
            let t = arm.joint_terms(&q, &qd);
            // Same floating-point expressions, so equal to round-off of sin/cos reuse.
            assert_relative_eq!(t.x, arm.forward_kinematics(&q), epsilon = 1e-15);
            assert_relative_eq!(t.jacobian, arm.jacobian(&q), epsilon = 1e-15);
            assert_relative_eq!(t.jdot_qd, arm.jacobian_dot(&q, &qd) * qd, epsilon = 1e-14);
            assert_relative_eq!(t.inertia, arm.joint_inertia(&q), epsilon = 1e-14);
            assert_relative_eq!(t.coriolis, arm.joint_coriolis(&q, &qd), epsilon = 1e-14);
            assert_relative_eq!(t.gravity, arm.joint_gravity(&q), epsilon = 1e-13);
        }
    }

    /// The products computed once per arm change no bit: `M`, `V` and `G` against the
    /// module-doc formulas evaluated in full, left to right, from the same sines and cosines.
    #[test]
    fn constant_products_leave_the_joint_terms_bit_identical() {
        let arm = TwoLinkArm::new(master().params.with_payload(0.37), 9.81);
        let TwoLinkParams { m1, m2, l1, l2 } = arm.params;
        let g = arm.gravity;
        for (q, qd) in poses(30) {
            let trig = [q[0].sin_cos(), q[1].sin_cos()];
            let [(s1, c1), (s2, c2)] = trig;
            let c12 = c1 * c2 - s1 * s2;
            let t = arm.joint_terms_from_trig(&trig, &qd);
            let m11 = l2 * l2 * m2 + 2.0 * l1 * l2 * m2 * c2 + l1 * l1 * (m1 + m2);
            let m12 = l2 * l2 * m2 + l1 * l2 * m2 * c2;
            assert_eq!(t.inertia, Matrix2::new(m11, m12, m12, l2 * l2 * m2));
            let v1 = -m2 * l1 * l2 * s2 * qd[1] * qd[1] - 2.0 * (m2 * l1 * l2 * s2) * qd[0] * qd[1];
            let v2 = m2 * l1 * l2 * s2 * qd[0] * qd[0];
            assert_eq!(t.coriolis, Vector2::new(v1, v2));
            let g2 = m2 * l2 * g * c12;
            assert_eq!(t.gravity, Vector2::new(g2 + (m1 + m2) * l1 * g * c1, g2));
        }
    }

    #[test]
    fn singular_pose_is_a_typed_error_not_a_huge_number() {
        let arm = master();
        for q2 in [
            0.0,
            1e-9,
            -1e-4,
            std::f64::consts::PI,
            std::f64::consts::PI + 1e-5,
        ] {
            let q = Vector2::new(0.3, q2);
            let err = arm.cartesian(&q, &Vector2::zeros()).unwrap_err();
            assert!(
                matches!(
                    err,
                    ArmError::Singular {
                        what: "|sin(q2)|",
                        ..
                    }
                ),
                "{err}"
            );
        }
        let q = Vector2::new(f64::NAN, 1.0);
        assert_eq!(
            arm.cartesian(&q, &Vector2::zeros()),
            Err(ArmError::NonFinite)
        );
    }

    /// Largest entry-wise difference relative to the larger matrix's largest entry.
    fn rel<const R: usize, const C: usize>(
        a: &nalgebra::SMatrix<f64, R, C>,
        b: &nalgebra::SMatrix<f64, R, C>,
    ) -> f64 {
        (a - b).abs().max() / a.abs().max().max(b.abs().max()).max(f64::MIN_POSITIVE)
    }

    #[test]
    fn closed_form_cartesian_model_equals_the_generic_formula() {
        // Both compute the same model in floating point; the generic path's error grows like
        // cond(J)² eps through J⁻ᵀ M J⁻¹ (cond(J) ≲ 40 for |s2| > 0.05, and
        // 40² · 2.2e-16 ≈ 4e-13), so 1e-12 relative to each quantity's largest entry.
        let mut worst = 0.0f64;
        for arm in [
            master(),
            TwoLinkArm::new(
                TwoLinkParams {
                    m1: 1.16,
                    m2: 1.29,
                    l1: 0.38,
                    l2: 0.52,
                },
                9.81,
            ),
        ] {
            for (q, qd) in poses(2000) {
                let a = arm.cartesian(&q, &qd).unwrap();
                let b = Generic(&arm).cartesian(&q, &qd).unwrap();
                for d in [
                    rel(&a.x, &b.x),
                    rel(&a.xd, &b.xd),
                    rel(&a.jacobian, &b.jacobian),
                    rel(&a.jacobian_inv, &b.jacobian_inv),
                    rel(&a.mx, &b.mx),
                    rel(&a.mx_inv, &b.mx_inv),
                    rel(&a.nx, &b.nx),
                    rel(&a.jdot_qd, &b.jdot_qd),
                ] {
                    worst = worst.max(d);
                }
            }
        }
        eprintln!("closed form vs generic: worst relative difference {worst:e}");
        assert!(worst < 1e-12, "worst relative difference {worst:e}");
    }

    #[test]
    fn closed_form_rejects_what_the_generic_formula_rejects() {
        let arm = master();
        let z = Vector2::zeros();
        for q in [
            Vector2::new(0.3, 0.0),
            Vector2::new(0.3, 1e-4),
            Vector2::new(f64::NAN, 1.0),
        ] {
            assert_eq!(
                arm.cartesian(&q, &z).unwrap_err(),
                Generic(&arm).cartesian(&q, &z).unwrap_err()
            );
        }
        // A non-physical mass makes M indefinite: both refuse it.
        let bad = TwoLinkArm::new(
            TwoLinkParams {
                m2: -1.0,
                ..arm.params
            },
            arm.gravity,
        );
        let q = Vector2::new(0.3, 1.2);
        assert_eq!(
            bad.cartesian(&q, &z),
            Err(ArmError::InertiaNotPositiveDefinite)
        );
        assert_eq!(
            Generic(&bad).cartesian(&q, &z),
            Err(ArmError::InertiaNotPositiveDefinite)
        );
        // m1 < −m2 s2² also (det M < 0 while M22 > 0).
        let bad = TwoLinkArm::new(
            TwoLinkParams {
                m1: -3.0,
                ..arm.params
            },
            arm.gravity,
        );
        assert_eq!(
            bad.cartesian(&q, &z),
            Err(ArmError::InertiaNotPositiveDefinite)
        );
        assert_eq!(
            Generic(&bad).cartesian(&q, &z),
            Err(ArmError::InertiaNotPositiveDefinite)
        );
        // A zero length makes J singular.
        let bad = TwoLinkArm::new(
            TwoLinkParams {
                l1: 0.0,
                ..arm.params
            },
            arm.gravity,
        );
        assert!(matches!(
            bad.cartesian(&q, &z),
            Err(ArmError::Singular { what: "det(J)", .. })
        ));
        assert!(matches!(
            Generic(&bad).cartesian(&q, &z),
            Err(ArmError::Singular { what: "det(J)", .. })
        ));
    }

    #[test]
    fn payload_adds_to_the_end_effector_mass() {
        let p = master().params.with_payload(0.7);
        assert_relative_eq!(p.m2, 3.0);
        assert_eq!(p.m1, 2.3);
    }
}
