//! A planar serial arm of `N` revolute links with distributed mass.
//!
//! Link `i` (from the base) has mass `mᵢ`, length `lᵢ`, its centre of mass at `rᵢ` along the
//! link from its proximal joint, and rotational inertia `Iᵢ` about that centre (normal to the
//! plane). Joint angles are relative (`θᵢ = q₁ + … + qᵢ` is link `i`'s absolute angle); gravity
//! `g` acts along `−y` of the base frame, as for the two-link arm of Section IV.
//!
//! Joint-space terms come from the standard recursive algorithms in planar spatial algebra
//! (Featherstone's 3-vectors `(ω, vx, vy)` of motion and `(n, fx, fy)` of force, all in the base
//! frame and referred to its origin, joint `i`'s motion subspace `Sᵢ = (1, pᵢ,y, −pᵢ,x)` at its
//! position `pᵢ`):
//!
//! - the **composite-rigid-body algorithm** for `M`: `Mᵢⱼ = Sᵢᵀ Iᶜ_max(i,j) Sⱼ` with the
//!   composite inertia `Iᶜₖ = Σ_{l ≥ k} I_l` of the links outboard of joint `k`;
//! - the **recursive Newton–Euler algorithm** for `V` (velocities only) and `G` (the base
//!   accelerated upward by `g`): `vᵢ = vᵢ₋₁ + Sᵢ q'ᵢ`, `aᵢ = aᵢ₋₁ + Sᵢ q''ᵢ + vᵢ × Sᵢ q'ᵢ`,
//!   `fᵢ = Iᵢ aᵢ + vᵢ ×* Iᵢ vᵢ`, `τᵢ = Sᵢᵀ Σ_{k ≥ i} f_k`; the gravity torques `G` alone
//!   are the closed form it reduces to at rest ([`PlanarArm::gravity_torques`]).
//!
//! The method needs a square Jacobian ([`crate::arm`]), so the task space has `N` coordinates
//! ([`PlanarTaskSpace`]): the tip's `(x, y)` for `N = 2`, and `(x, y, φ)` with
//! `φ = q₁ + q₂ + q₃` the tip link's angle for `N = 3`. The Cartesian model then follows from
//! the generic base-frame formulas of [`CartesianArm::cartesian`]. For both task spaces
//! `det J = l₁ l₂ sin q₂` (for `N = 3` the `φ` row reduces `J` to the Jacobian of the wrist
//! joint), so `sin q₂ = 0` is the singularity.
//!
//! The two-link arm of the paper is the case `N = 2` with point masses at the link ends
//! (`rᵢ = lᵢ`, `Iᵢ = 0`, [`PlanarLink::point_mass`]); [`crate::TwoLinkArm`] keeps its closed
//! form, tested equal to this one.

use crate::arm::{ArmError, CartesianArm, JointTerms, Matrix, Vector};
use crate::two_link::{DEFAULT_SINGULARITY_TOLERANCE, TwoLinkArm};
use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// The physical parameters of one link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanarLink {
    /// Mass (kg).
    pub mass: f64,
    /// Length from this link's joint to the next joint (or the tip) (m).
    pub length: f64,
    /// Distance of the centre of mass from this link's joint, along the link (m).
    pub com: f64,
    /// Rotational inertia about the centre of mass, normal to the plane (kg·m²).
    pub inertia: f64,
}

impl PlanarLink {
    /// A point mass at the distal end of the link (Craig's model of Section IV).
    pub const fn point_mass(mass: f64, length: f64) -> Self {
        Self {
            mass,
            length,
            com: length,
            inertia: 0.0,
        }
    }

    /// A uniform slender rod: centre of mass at mid-length, `I = m l² / 12`.
    pub const fn uniform_rod(mass: f64, length: f64) -> Self {
        Self {
            mass,
            length,
            com: length / 2.0,
            inertia: mass * length * length / 12.0,
        }
    }

    /// Checks that mass and length are positive and finite, the centre-of-mass offset finite
    /// and the inertia finite and non-negative, naming the first bad field.
    pub fn validate(&self) -> Result<(), (&'static str, f64)> {
        for (name, v, ok) in [
            ("mass", self.mass, self.mass > 0.0),
            ("length", self.length, self.length > 0.0),
            ("com", self.com, true),
            ("inertia", self.inertia, self.inertia >= 0.0),
        ] {
            if !(v.is_finite() && ok) {
                return Err((name, v));
            }
        }
        Ok(())
    }

    /// This link's spatial inertia about the base origin when its centre of mass is at `c`:
    /// `[[I + m|c|², −m cy, m cx], [−m cy, m, 0], [m cx, 0, m]]` (angular momentum about the
    /// origin, then linear momentum, for the velocity `(ω, v_origin)`).
    #[inline]
    fn spatial_inertia(&self, c: &Vector2<f64>) -> Matrix3<f64> {
        let m = self.mass;
        let (mx, my) = (m * c.x, m * c.y);
        Matrix3::new(
            self.inertia + m * c.norm_squared(),
            -my,
            mx,
            -my,
            m,
            0.0,
            mx,
            0.0,
            m,
        )
    }
}

/// A planar serial arm of `N` revolute joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarArm<const N: usize> {
    /// The links from the base to the tip.
    pub links: [PlanarLink; N],
    /// Gravitational acceleration along `−y` (m/s²).
    pub gravity: f64,
    /// Smallest `|sin q₂|` at which the Cartesian model is evaluated.
    pub singularity_tolerance: f64,
}

/// One task coordinate of a planar arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskCoordinate {
    /// The tip's `x` (m).
    X,
    /// The tip's `y` (m).
    Y,
    /// The tip link's absolute angle `φ = q₁ + … + q_N` (rad).
    Angle,
}

/// The task space of a planar arm with `N` joints: `N` coordinates, so that the Jacobian is
/// square. Implemented for `N = 2` (`x`, `y`) and `N = 3` (`x`, `y`, `φ`).
pub trait PlanarTaskSpace<const N: usize> {
    /// The task coordinates, in order.
    const COORDINATES: [TaskCoordinate; N];
}

impl PlanarTaskSpace<2> for PlanarArm<2> {
    const COORDINATES: [TaskCoordinate; 2] = [TaskCoordinate::X, TaskCoordinate::Y];
}

impl PlanarTaskSpace<3> for PlanarArm<3> {
    const COORDINATES: [TaskCoordinate; 3] =
        [TaskCoordinate::X, TaskCoordinate::Y, TaskCoordinate::Angle];
}

/// Where every link is at one pose, with each sine and cosine computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkPoses<const N: usize> {
    /// Absolute link angles `θᵢ = q₁ + … + qᵢ` (rad).
    pub angle: [f64; N],
    /// `cos θᵢ`.
    pub cos: [f64; N],
    /// `sin θᵢ`.
    pub sin: [f64; N],
    /// Position of each link's (proximal) joint (m); the first is the base origin.
    pub joint: [Vector2<f64>; N],
    /// Position of each link's centre of mass (m).
    pub com: [Vector2<f64>; N],
    /// Position of the tip, the last link's distal end (m).
    pub tip: Vector2<f64>,
}

/// Joint `i`'s motion subspace at position `p` (a unit rotation about `p`).
#[inline]
fn motion_subspace(p: &Vector2<f64>) -> Vector3<f64> {
    Vector3::new(1.0, p.y, -p.x)
}

/// Spatial cross product of motion vectors `m × n` (planar).
#[inline]
fn cross_motion(m: &Vector3<f64>, n: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(0.0, -m[0] * n[2] + n[0] * m[2], m[0] * n[1] - n[0] * m[1])
}

/// Spatial cross product of a motion and a force vector `m ×* f` (planar).
#[inline]
fn cross_force(m: &Vector3<f64>, f: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(m[1] * f[2] - m[2] * f[1], -m[0] * f[2], m[0] * f[1])
}

impl<const N: usize> PlanarArm<N> {
    /// An arm with the given links, gravity `g` and the default singularity tolerance.
    pub fn new(links: [PlanarLink; N], gravity: f64) -> Self {
        Self {
            links,
            gravity,
            singularity_tolerance: DEFAULT_SINGULARITY_TOLERANCE,
        }
    }

    /// Checks every link, naming the first bad one (0-based) and field.
    pub fn validate(&self) -> Result<(), (usize, &'static str, f64)> {
        for (i, link) in self.links.iter().enumerate() {
            link.validate().map_err(|(name, v)| (i, name, v))?;
        }
        Ok(())
    }

    /// Link angles, joint, centre-of-mass and tip positions at `q`.
    pub fn poses(&self, q: &Vector<N>) -> LinkPoses<N> {
        let mut out = LinkPoses {
            angle: [0.0; N],
            cos: [0.0; N],
            sin: [0.0; N],
            joint: [Vector2::zeros(); N],
            com: [Vector2::zeros(); N],
            tip: Vector2::zeros(),
        };
        let mut theta = 0.0;
        let mut p = Vector2::zeros();
        for (i, link) in self.links.iter().enumerate() {
            theta += q[i];
            let (s, c) = theta.sin_cos();
            let u = Vector2::new(c, s);
            out.angle[i] = theta;
            out.cos[i] = c;
            out.sin[i] = s;
            out.joint[i] = p;
            out.com[i] = p + u * link.com;
            p += u * link.length;
        }
        out.tip = p;
        out
    }

    /// `M(q)` by the composite-rigid-body algorithm.
    pub fn mass_matrix(&self, poses: &LinkPoses<N>) -> Matrix<N> {
        let s: [Vector3<f64>; N] = std::array::from_fn(|i| motion_subspace(&poses.joint[i]));
        let mut m = Matrix::<N>::zeros();
        let mut composite = Matrix3::zeros();
        for i in (0..N).rev() {
            composite += self.links[i].spatial_inertia(&poses.com[i]);
            // Column i below the diagonal: joints j ≤ i see the composite of links ≥ i.
            let f = composite * s[i];
            for j in 0..=i {
                let mij = s[j].dot(&f);
                m[(i, j)] = mij;
                m[(j, i)] = mij;
            }
        }
        m
    }

    /// Inverse dynamics `τ = M q'' + V + G` by the recursive Newton–Euler algorithm, with
    /// gravity scaled by `gravity_scale` (1 for the arm's, 0 for none).
    pub fn newton_euler(
        &self,
        poses: &LinkPoses<N>,
        qd: &Vector<N>,
        qdd: &Vector<N>,
        gravity_scale: f64,
    ) -> Vector<N> {
        let mut v = Vector3::zeros();
        // Gravity as an upward acceleration of the base.
        let mut a = Vector3::new(0.0, 0.0, self.gravity * gravity_scale);
        let mut s = [Vector3::zeros(); N];
        let mut f = [Vector3::zeros(); N];
        for i in 0..N {
            s[i] = motion_subspace(&poses.joint[i]);
            let vj = s[i] * qd[i];
            v += vj;
            a += s[i] * qdd[i] + cross_motion(&v, &vj);
            let inertia = self.links[i].spatial_inertia(&poses.com[i]);
            f[i] = inertia * a + cross_force(&v, &(inertia * v));
        }
        let mut tau = Vector::<N>::zeros();
        let mut outboard = Vector3::zeros();
        for i in (0..N).rev() {
            outboard += f[i];
            tau[i] = s[i].dot(&outboard);
        }
        tau
    }

    /// `G(q) = ∂U/∂q` with `U = g Σ mᵢ yᵢ`: `Gⱼ = g Σ_{i ≥ j} mᵢ (cᵢ − pⱼ)ₓ`, the moment
    /// about joint `j` of the weights outboard of it (what Newton–Euler gives at rest).
    pub fn gravity_torques(&self, poses: &LinkPoses<N>) -> Vector<N> {
        let mut g = Vector::<N>::zeros();
        // Outboard sums of mᵢ and mᵢ cᵢ,x, so that Gⱼ = g (Σ mᵢ cᵢ,x − pⱼ,x Σ mᵢ).
        let (mut mass, mut moment) = (0.0, 0.0);
        for j in (0..N).rev() {
            let m = self.links[j].mass;
            mass += m;
            moment += m * poses.com[j].x;
            g[j] = self.gravity * (moment - poses.joint[j].x * mass);
        }
        g
    }

    /// `τ = M(q) q'' + V(q, q') + G(q)`: the joint torques that produce `q''`.
    pub fn inverse_dynamics(&self, q: &Vector<N>, qd: &Vector<N>, qdd: &Vector<N>) -> Vector<N> {
        self.newton_euler(&self.poses(q), qd, qdd, 1.0)
    }

    /// Total mechanical energy `½ q'ᵀ M q' + g Σ mᵢ yᵢ` (J).
    pub fn total_energy(&self, q: &Vector<N>, qd: &Vector<N>) -> f64 {
        let poses = self.poses(q);
        let kinetic = 0.5 * qd.dot(&(self.mass_matrix(&poses) * qd));
        let potential: f64 = self
            .links
            .iter()
            .zip(&poses.com)
            .map(|(l, c)| l.mass * self.gravity * c.y)
            .sum();
        kinetic + potential
    }
}

impl<const N: usize> PlanarArm<N>
where
    Self: PlanarTaskSpace<N>,
{
    /// The task coordinates at these poses.
    fn task(&self, poses: &LinkPoses<N>) -> Vector<N> {
        Vector::<N>::from_fn(|r, _| match Self::COORDINATES[r] {
            TaskCoordinate::X => poses.tip.x,
            TaskCoordinate::Y => poses.tip.y,
            TaskCoordinate::Angle => poses.angle[N - 1],
        })
    }

    /// `J = ∂(task)/∂q`: column `j` is the tip's velocity `ẑ × (tip − pⱼ)` and `φ`'s `1` for a
    /// unit rate of joint `j`.
    fn task_jacobian(&self, poses: &LinkPoses<N>) -> Matrix<N> {
        Matrix::<N>::from_fn(|r, j| {
            let d = poses.tip - poses.joint[j];
            match Self::COORDINATES[r] {
                TaskCoordinate::X => -d.y,
                TaskCoordinate::Y => d.x,
                TaskCoordinate::Angle => 1.0,
            }
        })
    }

    /// `J'` along `q'`: column `j` is `−Σ_{i ≥ j} lᵢ θ'ᵢ (cos θᵢ, sin θᵢ)` and `0` for `φ`.
    fn task_jacobian_dot(&self, poses: &LinkPoses<N>, qd: &Vector<N>) -> Matrix<N> {
        let mut rate = 0.0;
        let theta_d: [f64; N] = std::array::from_fn(|i| {
            rate += qd[i];
            rate
        });
        let mut out = Matrix::<N>::zeros();
        let (mut sx, mut sy) = (0.0, 0.0);
        for j in (0..N).rev() {
            let l = self.links[j].length * theta_d[j];
            sx -= l * poses.cos[j];
            sy -= l * poses.sin[j];
            for (r, c) in Self::COORDINATES.iter().enumerate() {
                out[(r, j)] = match c {
                    TaskCoordinate::X => sx,
                    TaskCoordinate::Y => sy,
                    TaskCoordinate::Angle => 0.0,
                };
            }
        }
        out
    }
}

impl<const N: usize> CartesianArm<N> for PlanarArm<N>
where
    Self: PlanarTaskSpace<N>,
{
    fn forward_kinematics(&self, q: &Vector<N>) -> Vector<N> {
        self.task(&self.poses(q))
    }

    fn jacobian(&self, q: &Vector<N>) -> Matrix<N> {
        self.task_jacobian(&self.poses(q))
    }

    fn jacobian_dot(&self, q: &Vector<N>, qd: &Vector<N>) -> Matrix<N> {
        self.task_jacobian_dot(&self.poses(q), qd)
    }

    fn joint_inertia(&self, q: &Vector<N>) -> Matrix<N> {
        self.mass_matrix(&self.poses(q))
    }

    fn joint_coriolis(&self, q: &Vector<N>, qd: &Vector<N>) -> Vector<N> {
        self.newton_euler(&self.poses(q), qd, &Vector::zeros(), 0.0)
    }

    fn joint_gravity(&self, q: &Vector<N>) -> Vector<N> {
        self.gravity_torques(&self.poses(q))
    }

    fn joint_terms(&self, q: &Vector<N>, qd: &Vector<N>) -> JointTerms<N> {
        let poses = self.poses(q);
        let z = Vector::zeros();
        JointTerms {
            x: self.task(&poses),
            jacobian: self.task_jacobian(&poses),
            jdot_qd: self.task_jacobian_dot(&poses, qd) * qd,
            inertia: self.mass_matrix(&poses),
            coriolis: self.newton_euler(&poses, qd, &z, 0.0),
            gravity: self.gravity_torques(&poses),
        }
    }

    /// `|sin q₂|` below the tolerance: `det J = l₁ l₂ sin q₂` vanishes (module docs).
    fn check_pose(&self, q: &Vector<N>) -> Result<(), ArmError> {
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

    fn energy(&self, q: &Vector<N>, qd: &Vector<N>) -> f64 {
        self.total_energy(q, qd)
    }
}

impl From<TwoLinkArm> for PlanarArm<2> {
    /// The paper's two-link arm: point masses at the link ends.
    fn from(arm: TwoLinkArm) -> Self {
        let p = arm.params;
        Self {
            links: [
                PlanarLink::point_mass(p.m1, p.l1),
                PlanarLink::point_mass(p.m2, p.l2),
            ],
            gravity: arm.gravity,
            singularity_tolerance: arm.singularity_tolerance,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::two_link::TwoLinkParams;
    use nalgebra::{SMatrix, Vector3 as V3};

    /// Deterministic uniform numbers in [0, 1) (SplitMix64).
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
        /// A pose with `|sin q2| > 0.05` and a velocity.
        fn state<const N: usize>(&mut self) -> (Vector<N>, Vector<N>) {
            loop {
                let q = Vector::<N>::from_fn(|_, _| self.range(-3.1, 3.1));
                let qd = Vector::<N>::from_fn(|_, _| self.range(-2.0, 2.0));
                if q[1].sin().abs() > 0.05 {
                    return (q, qd);
                }
            }
        }
    }

    /// A three-link arm with centre-of-mass offsets away from the link ends and non-zero
    /// inertias (no point-mass or uniform-rod special case).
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

    fn rel<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
        (a - b).abs().max() / a.abs().max().max(b.abs().max()).max(1e-300)
    }

    #[test]
    fn the_two_link_arm_is_the_point_mass_case() {
        let two = TwoLinkArm::new(
            TwoLinkParams {
                m1: 2.3,
                m2: 1.7,
                l1: 0.62,
                l2: 0.56,
            },
            9.81,
        );
        let planar = PlanarArm::from(two);
        let mut rng = Rng(11);
        let mut worst = 0.0f64;
        for _ in 0..500 {
            let (q, qd) = rng.state::<2>();
            let (a, b) = (planar.joint_terms(&q, &qd), two.joint_terms(&q, &qd));
            for d in [
                rel(&a.x, &b.x),
                rel(&a.jacobian, &b.jacobian),
                rel(&a.jdot_qd, &b.jdot_qd),
                rel(&a.inertia, &b.inertia),
                rel(&a.coriolis, &b.coriolis),
                rel(&a.gravity, &b.gravity),
            ] {
                worst = worst.max(d);
            }
            let (a, b) = (
                planar.cartesian(&q, &qd).unwrap(),
                two.cartesian(&q, &qd).unwrap(),
            );
            for d in [
                rel(&a.mx, &b.mx),
                rel(&a.mx_inv, &b.mx_inv),
                rel(&a.nx, &b.nx),
                rel(&a.jacobian_inv, &b.jacobian_inv),
            ] {
                worst = worst.max(d);
            }
            let (ea, eb) = (planar.energy(&q, &qd), two.energy(&q, &qd));
            worst = worst.max((ea - eb).abs() / ea.abs().max(eb.abs()));
        }
        // Different algorithms for the same numbers: recursions vs Craig's closed forms, and
        // the generic Cartesian formula vs the closed form (whose difference is ≲ 5e-14,
        // see two_link): 1e-12 relative.
        eprintln!("PlanarArm<2> vs TwoLinkArm: worst relative difference {worst:e}");
        assert!(worst < 1e-12, "{worst:e}");
    }

    #[test]
    fn composite_rigid_body_inertia_equals_the_jacobian_sum_formula() {
        // M = Σᵢ mᵢ Jcᵢᵀ Jcᵢ + Iᵢ Jωᵢᵀ Jωᵢ, with the centre-of-mass Jacobian written from the
        // link angles: column j ≤ i is Σ_{j ≤ k < i} l_k (−sin θ_k, cos θ_k) + rᵢ (−sin θᵢ, cos θᵢ).
        let arm = three_link();
        let mut rng = Rng(3);
        for _ in 0..200 {
            let (q, _) = rng.state::<3>();
            let theta = [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
            let perp = |t: f64| Vector2::new(-t.sin(), t.cos());
            let mut m = Matrix::<3>::zeros();
            for (i, link) in arm.links.iter().enumerate() {
                let mut jc = SMatrix::<f64, 2, 3>::zeros();
                let mut jw = SMatrix::<f64, 1, 3>::zeros();
                for j in 0..=i {
                    let mut col = perp(theta[i]) * link.com;
                    for (t, l) in theta.iter().zip(&arm.links).take(i).skip(j) {
                        col += perp(*t) * l.length;
                    }
                    jc.set_column(j, &col);
                    jw[j] = 1.0;
                }
                m += jc.transpose() * jc * link.mass + jw.transpose() * jw * link.inertia;
            }
            let crba = arm.joint_inertia(&q);
            // Sums of a few O(1) products in both: round-off.
            assert!(rel(&crba, &m) < 1e-13, "{crba} vs {m}");
            assert_eq!(crba, crba.transpose());
            assert!(crba.cholesky().is_some());
        }
    }

    #[test]
    fn newton_euler_bias_matches_the_christoffel_symbols_and_the_potential() {
        // V_i = Σ_jk (∂M_ij/∂q_k − ½ ∂M_jk/∂q_i) q'_j q'_k and G = ∂U/∂q, with the derivatives
        // by central differences (step 1e-6: truncation ~1e-12, round-off ~1e-10).
        let arm = three_link();
        let mut rng = Rng(5);
        for _ in 0..50 {
            let (q, qd) = rng.state::<3>();
            let h = 1e-6;
            let e = |k: usize| {
                let mut d = Vector::<3>::zeros();
                d[k] = h;
                d
            };
            let dm: [Matrix<3>; 3] = std::array::from_fn(|k| {
                (arm.joint_inertia(&(q + e(k))) - arm.joint_inertia(&(q - e(k)))) / (2.0 * h)
            });
            let mut v = Vector::<3>::zeros();
            for i in 0..3 {
                for j in 0..3 {
                    for k in 0..3 {
                        v[i] += (dm[k][(i, j)] - 0.5 * dm[i][(j, k)]) * qd[j] * qd[k];
                    }
                }
            }
            let z = Vector::<3>::zeros();
            let g = Vector::<3>::from_fn(|k, _| {
                (arm.energy(&(q + e(k)), &z) - arm.energy(&(q - e(k)), &z)) / (2.0 * h)
            });
            let (vr, gr) = (arm.joint_coriolis(&q, &qd), arm.joint_gravity(&q));
            assert!(
                (vr - v).abs().max() < 1e-7 * (1.0 + v.abs().max()),
                "{vr} vs {v}"
            );
            assert!(
                (gr - g).abs().max() < 1e-7 * (1.0 + g.abs().max()),
                "{gr} vs {g}"
            );
            // Inverse dynamics is M q'' + V + G.
            let qdd = V3::new(0.3, -1.1, 2.0);
            let tau = arm.inverse_dynamics(&q, &qd, &qdd);
            let expect = arm.joint_inertia(&q) * qdd + vr + gr;
            assert!((tau - expect).abs().max() < 1e-12 * (1.0 + expect.abs().max()));
        }
    }

    #[test]
    fn task_jacobian_and_its_derivative_match_finite_differences() {
        let arm = three_link();
        let mut rng = Rng(9);
        for _ in 0..50 {
            let (q, qd) = rng.state::<3>();
            let x = arm.forward_kinematics(&q);
            // φ is the sum of the joint angles.
            assert!((x[2] - q.sum()).abs() < 1e-15);
            let h = 1e-6;
            let mut jfd = Matrix::<3>::zeros();
            for k in 0..3 {
                let mut d = Vector::<3>::zeros();
                d[k] = h;
                let col = (arm.forward_kinematics(&(q + d)) - arm.forward_kinematics(&(q - d)))
                    / (2.0 * h);
                jfd.set_column(k, &col);
            }
            assert!((arm.jacobian(&q) - jfd).abs().max() < 1e-8);
            let jdot = (arm.jacobian(&(q + qd * h)) - arm.jacobian(&(q - qd * h))) / (2.0 * h);
            assert!((arm.jacobian_dot(&q, &qd) - jdot).abs().max() < 1e-7);
            // One-pass terms equal the individual methods (the same functions).
            let t = arm.joint_terms(&q, &qd);
            assert_eq!(t.jdot_qd, arm.jacobian_dot(&q, &qd) * qd);
            assert_eq!(t.gravity, arm.joint_gravity(&q));
            assert_eq!(t.coriolis, arm.joint_coriolis(&q, &qd));
        }
    }

    #[test]
    fn joint_and_cartesian_forms_give_the_same_acceleration() {
        let arm = three_link();
        let mut rng = Rng(13);
        for _ in 0..100 {
            let (q, qd) = rng.state::<3>();
            let f = V3::new(
                rng.range(-20.0, 20.0),
                rng.range(-20.0, 20.0),
                rng.range(-3.0, 3.0),
            );
            let model = arm.cartesian(&q, &qd).unwrap();
            let qdd = arm
                .joint_acceleration(&q, &qd, &(model.jacobian.transpose() * f))
                .unwrap();
            let joint = model.jacobian * qdd + model.jdot_qd;
            let cartesian = model.mx_inv * (f - model.nx);
            // cond(J)² eps with |sin q2| > 0.05.
            assert!((joint - cartesian).abs().max() < 1e-9 * (1.0 + joint.abs().max()));
        }
    }

    /// `(q, q')` advanced by one classical RK4 step of the free arm (τ = 0).
    fn rk4(arm: &PlanarArm<3>, q: &Vector<3>, qd: &Vector<3>, h: f64) -> (Vector<3>, Vector<3>) {
        let z = Vector::<3>::zeros();
        let f = |q: &Vector<3>, qd: &Vector<3>| (*qd, arm.joint_acceleration(q, qd, &z).unwrap());
        let k1 = f(q, qd);
        let k2 = f(&(q + k1.0 * (h / 2.0)), &(qd + k1.1 * (h / 2.0)));
        let k3 = f(&(q + k2.0 * (h / 2.0)), &(qd + k2.1 * (h / 2.0)));
        let k4 = f(&(q + k3.0 * h), &(qd + k3.1 * h));
        (
            q + (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (h / 6.0),
            qd + (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (h / 6.0),
        )
    }

    #[test]
    fn the_free_arm_conserves_energy_under_gravity() {
        // Released from rest, swinging under gravity for 2 s (several link rotations' worth of
        // energy exchange). RK4 is fourth order, so the energy error at step h is C h⁴: halving
        // h must divide the drift by ≈ 16, which shows the error is the integrator's and bounds
        // the dynamics' own non-conservation by the h → 0 extrapolation.
        let arm = three_link();
        let q0 = V3::new(0.3, 1.1, -0.7);
        let e0 = arm.energy(&q0, &Vector::zeros());
        let scale = arm.links.iter().map(|l| l.mass * 9.81 * 1.12).sum::<f64>(); // m g |reach|
        let drift = |h: f64| {
            let (mut q, mut qd) = (q0, Vector::<3>::zeros());
            let mut worst = 0.0f64;
            for _ in 0..(2.0 / h).round() as usize {
                (q, qd) = rk4(&arm, &q, &qd, h);
                worst = worst.max((arm.energy(&q, &qd) - e0).abs());
            }
            worst
        };
        let (d1, d2) = (drift(1e-3), drift(5e-4));
        eprintln!(
            "energy drift over 2 s: {d1:.3e} J at 1 ms, {d2:.3e} J at 0.5 ms ({:.1}x)",
            d1 / d2
        );
        assert!(d1 < 1e-6 * scale, "drift {d1:e} J of {scale} J");
        // Fourth order: 2⁴ = 16, within a factor of 1.5 either way.
        assert!((10.0..25.0).contains(&(d1 / d2)), "ratio {}", d1 / d2);
        // Richardson: with drift(h) = C h⁴ + D, the dynamics' own non-conservation
        // D = (16 d2 − d1)/15 is a small fraction of the 0.5 ms integrator error (the
        // estimate carries the higher-order terms that make the ratio differ from 16).
        let own = (16.0 * d2 - d1) / 15.0;
        eprintln!("extrapolated to h → 0: {own:.3e} J");
        assert!(own.abs() < 0.2 * d2, "extrapolated drift {own:e} J");
    }

    #[test]
    fn singular_and_invalid_poses_are_typed_errors() {
        let arm = three_link();
        for q2 in [
            0.0,
            1e-9,
            -1e-4,
            std::f64::consts::PI,
            -std::f64::consts::PI + 1e-5,
        ] {
            let q = V3::new(0.3, q2, 0.8);
            let err = arm.cartesian(&q, &Vector::zeros()).unwrap_err();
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
        // The third joint's angle is not a singularity of (x, y, φ).
        for q3 in [0.0, std::f64::consts::PI] {
            assert!(
                arm.cartesian(&V3::new(0.3, 1.0, q3), &Vector::zeros())
                    .is_ok()
            );
        }
        assert_eq!(
            arm.cartesian(&V3::new(0.3, 1.0, f64::NAN), &Vector::zeros()),
            Err(ArmError::NonFinite)
        );
        // A last link whose mass sits on its joint and has no inertia gives M no q3 inertia.
        let mut degenerate = arm;
        degenerate.links[2].com = 0.0;
        degenerate.links[2].inertia = 0.0;
        assert_eq!(
            degenerate.cartesian(&V3::new(0.3, 1.0, 0.2), &Vector::zeros()),
            Err(ArmError::InertiaNotPositiveDefinite)
        );
        let two = PlanarArm::<2>::new([PlanarLink::uniform_rod(1.0, 0.5); 2], 9.81);
        assert!(matches!(
            two.cartesian(&Vector2::new(1.0, 0.0), &Vector2::zeros()),
            Err(ArmError::Singular { .. })
        ));
    }

    #[test]
    fn invalid_links_are_named() {
        let mut arm = three_link();
        assert_eq!(arm.validate(), Ok(()));
        arm.links[1].inertia = -0.1;
        assert_eq!(arm.validate(), Err((1, "inertia", -0.1)));
        arm.links[1].inertia = 0.1;
        arm.links[2].mass = f64::NAN;
        assert!(matches!(arm.validate(), Err((2, "mass", v)) if v.is_nan()));
    }

    #[test]
    fn the_controller_runs_on_three_link_arms() {
        // The DOB laws are generic in N: with a three-link arm as nominal model, and the plant
        // equal to it with d = d̂, the master's closed loop is (6):
        // x''m = x''s − Kmv Δx' − Kmp Δx + Cmf Δf.
        use crate::{
            ControllerConfig, ControllerState, DobController, FilterCutoffs, Gains, Measurement,
            Switches,
        };
        let i = Matrix::<3>::identity();
        let gains = Gains {
            kmv: i * 10.0,
            kmp: i * 20.0,
            ksv: i * 10.0,
            ksp: i * 20.0,
            cmf: i,
            csf: i,
            lm: i * 20.0,
            ls: i * 20.0,
            gamma: 1.0,
        };
        let c = DobController::new(ControllerConfig {
            master: three_link(),
            slave: three_link(),
            gains,
            switches: Switches::default(),
            filters: FilterCutoffs::default(),
        })
        .unwrap();
        let mut rng = Rng(17);
        let meas = |rng: &mut Rng| {
            let (q, qd) = rng.state::<3>();
            Measurement {
                q,
                qd,
                x: Vector::<3>::from_fn(|_, _| rng.range(-0.5, 0.5)),
                xd: Vector::<3>::from_fn(|_, _| rng.range(-1.0, 1.0)),
                xdd: Vector::<3>::from_fn(|_, _| rng.range(-5.0, 5.0)),
                force: Vector::<3>::from_fn(|_, _| rng.range(-10.0, 10.0)),
            }
        };
        let (m, s) = (meas(&mut rng), meas(&mut rng));
        let mut st = ControllerState::initial(&m, &s);
        st.dhat_m = V3::new(0.4, -0.3, 0.05);
        let ev = c.evaluate(&st, &m, &s).unwrap();
        let nm = ev.nominal_master;
        let xdd_m = nm.mx_inv * (ev.output.fm + m.force + st.dhat_m - nm.nx);
        let expect = s.xdd - gains.kmv * (m.xd - s.xd) - gains.kmp * (m.x - s.x)
            + gains.cmf * (m.force - s.force);
        assert!((xdd_m - expect).abs().max() < 1e-9 * (1.0 + expect.abs().max()));
        let next = c.advance(&st, &m, &s, &ev, 1e-3).unwrap();
        assert!(next.dhat_m.iter().all(|v| v.is_finite()) && next.dhat_m != st.dhat_m);
    }
}
