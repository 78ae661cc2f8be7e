//! The human hand and the remote environment as impedances with exogenous forces.
//!
//! Section IV models both as `Z(s) = m s² + b s + k` per axis. Sign conventions follow
//! equations (1)–(2): `fh` is the force the hand exerts **on the master**, `fe` the force the
//! slave exerts **on the environment** (it enters (2) as `−fe`):
//!
//! - hand: `fh = fh*(t) − mh x''m − bh x'm − kh (xm − x_rest)`
//! - spring–damper environment: `fe = fe*(t) + me x''s + be x's + ke (xs − x_rest)`
//! - compliant wall (penalty): `fe = −max(0, k δ + b δ') n`, with penetration
//!   `δ = n · (p0 − xs)` into the half-plane behind the wall point `p0` with outward normal `n`.
//!
//! Rest positions default to the initial end-effector positions
//! (docs/src/paper/departures.md, item 5).
//!
//! The task space has `N` coordinates: `(x, y)` for two joints, `(x, y, φ)` for three
//! ([`teleop_core::PlanarTaskSpace`]). The impedance [`Impedance`] acts on the translational
//! axes `x, y`; on `φ` the hand and the spring–damper environment have a rotational stiffness
//! and damping ([`RotationalImpedance`], N·m/rad and N·m·s/rad) and an optional rotational
//! inertia `Jφ` (kg·m², default 0): the attached inertia is `diag(m, m, Jφ)` per axis
//! ([`AttachedInertia`]). Walls and exogenous force profiles act on `x, y` only (zero torque
//! on `φ`).

use nalgebra::{Matrix2, Vector2};
use teleop_core::{Matrix, Vector};

/// `v` with its rotational components (index ≥ 2, the `φ` of a three-link task space) zeroed:
/// what a point mass or a wall feels. The identity for `N = 2`.
#[inline]
pub fn translational<const N: usize>(v: &Vector<N>) -> Vector<N> {
    let mut out = *v;
    for i in 2..N {
        out[i] = 0.0;
    }
    out
}

/// An `(x, y)` vector embedded in the `N`-dimensional task space (zero on `φ`).
#[inline]
pub fn embed<const N: usize>(v: &Vector2<f64>) -> Vector<N> {
    Vector::<N>::from_fn(|i, _| if i < 2 { v[i] } else { 0.0 })
}

/// The `(x, y)` part of a task-space vector.
#[inline]
pub fn planar<const N: usize>(v: &Vector<N>) -> Vector2<f64> {
    Vector2::new(v[0], v[1])
}

/// An `(x, y)` matrix embedded in the task space (zero rows and columns on `φ`).
#[inline]
pub fn embed_matrix<const N: usize>(m: &Matrix2<f64>) -> Matrix<N> {
    Matrix::<N>::from_fn(|i, j| if i < 2 && j < 2 { m[(i, j)] } else { 0.0 })
}
use serde::{Deserialize, Serialize};

/// A two-axis vector in scenario files: `[x, y]`.
pub type Xy = [f64; 2];

/// An exogenous force `f*(t)` (N), per axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ForceProfile {
    /// `f* = 0` (the paper's choice).
    #[default]
    Zero,
    /// A constant force.
    Constant {
        /// The force (N).
        value: Xy,
    },
    /// `before` until `time`, `after` from then on.
    Step {
        /// Switching time (s).
        time: f64,
        /// Force before the step (N).
        before: Xy,
        /// Force after the step (N).
        after: Xy,
    },
    /// `offset + amplitude sin(2π f t + phase)`.
    Sine {
        /// Amplitude per axis (N).
        amplitude: Xy,
        /// Frequency (Hz).
        frequency_hz: f64,
        /// Phase (degrees).
        phase_deg: f64,
        /// Offset per axis (N).
        offset: Xy,
    },
    /// Linear interpolation between `(times[k], values[k])`, held constant outside.
    PiecewiseLinear {
        /// Strictly increasing times (s).
        times: Vec<f64>,
        /// Forces at those times (N).
        values: Vec<Xy>,
    },
}

impl ForceProfile {
    /// The force at time `t`, on the `x, y` axes of an `N`-dimensional task space (zero on
    /// `φ`).
    pub fn at<const N: usize>(&self, t: f64) -> Vector<N> {
        let v = |a: &Xy| embed::<N>(&Vector2::new(a[0], a[1]));
        match self {
            Self::Zero => Vector::<N>::zeros(),
            Self::Constant { value } => v(value),
            Self::Step {
                time,
                before,
                after,
            } => {
                if t < *time {
                    v(before)
                } else {
                    v(after)
                }
            }
            Self::Sine {
                amplitude,
                frequency_hz,
                phase_deg,
                offset,
            } => {
                let s =
                    (2.0 * std::f64::consts::PI * frequency_hz * t + phase_deg.to_radians()).sin();
                v(offset) + v(amplitude) * s
            }
            Self::PiecewiseLinear { times, values } => {
                let k = times.partition_point(|&tk| tk <= t);
                if k == 0 {
                    v(&values[0])
                } else if k == times.len() {
                    v(&values[k - 1])
                } else {
                    let (t0, t1) = (times[k - 1], times[k]);
                    let a = (t - t0) / (t1 - t0);
                    v(&values[k - 1]) * (1.0 - a) + v(&values[k]) * a
                }
            }
        }
    }

    /// Checks the profile's numbers, describing the first problem.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |a: &Xy| a.iter().all(|x| x.is_finite());
        match self {
            Self::Zero => Ok(()),
            Self::Constant { value } if finite(value) => Ok(()),
            Self::Step {
                time,
                before,
                after,
            } if time.is_finite() && finite(before) && finite(after) => Ok(()),
            Self::Sine {
                amplitude,
                frequency_hz,
                phase_deg,
                offset,
            } if finite(amplitude)
                && finite(offset)
                && frequency_hz.is_finite()
                && *frequency_hz >= 0.0
                && phase_deg.is_finite() =>
            {
                Ok(())
            }
            Self::PiecewiseLinear { times, values } => {
                if times.is_empty() || times.len() != values.len() {
                    return Err(format!(
                        "piecewise_linear needs as many values as times, at least one \
                         (got {} times, {} values)",
                        times.len(),
                        values.len()
                    ));
                }
                if !times.windows(2).all(|w| w[1] > w[0]) || !times.iter().all(|t| t.is_finite()) {
                    return Err("piecewise_linear times must be finite and increasing".into());
                }
                if !values.iter().all(finite) {
                    return Err("piecewise_linear values must be finite".into());
                }
                Ok(())
            }
            _ => Err(format!("non-finite or negative number in {self:?}")),
        }
    }
}

/// A mass–spring–damper impedance `m s² + b s + k`, the same on both axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Impedance {
    /// Mass (kg).
    pub mass: f64,
    /// Damping (N·s/m).
    pub damping: f64,
    /// Stiffness (N/m).
    pub stiffness: f64,
}

impl Impedance {
    /// The paper's human hand (after [15]): `mh = 11.6 kg`, `bh = 17 N·s/m`, `kh = 243 N/m`.
    pub const PAPER_HAND: Self = Self {
        mass: 11.6,
        damping: 17.0,
        stiffness: 243.0,
    };
    /// The paper's environment: `me = 0`, `be = 800 N·s/m`, `ke = 1000 N/m`.
    pub const PAPER_ENVIRONMENT: Self = Self {
        mass: 0.0,
        damping: 800.0,
        stiffness: 1000.0,
    };

    /// Checks that all three are finite and non-negative, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        for (n, v) in [
            ("mass", self.mass),
            ("damping", self.damping),
            ("stiffness", self.stiffness),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{n} = {v} must be finite and ≥ 0"));
            }
        }
        Ok(())
    }
}

/// A rotational impedance `Jφ s² + bφ s + kφ` on the task space's angle `φ` (three links):
/// the `φ` analogue of [`Impedance`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationalImpedance {
    /// Rotational inertia `Jφ` about the tip (kg·m²), inertia without weight like the
    /// translational mass; 0 when omitted.
    #[serde(default)]
    pub inertia: f64,
    /// Rotational damping (N·m·s/rad).
    pub damping: f64,
    /// Rotational stiffness (N·m/rad).
    pub stiffness: f64,
}

impl RotationalImpedance {
    /// No rotational inertia, spring or damper (and the only value used with two links).
    pub const NONE: Self = Self {
        inertia: 0.0,
        damping: 0.0,
        stiffness: 0.0,
    };

    /// Checks that all three are finite and non-negative, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        for (n, v) in [
            ("inertia", self.inertia),
            ("damping", self.damping),
            ("stiffness", self.stiffness),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{n} = {v} must be finite and ≥ 0"));
            }
        }
        Ok(())
    }
}

/// The inertia a hand or an environment attaches at the end effector, without weight: a
/// point mass on `x, y` and a rotational inertia on `φ` (three links), `diag(m, m, Jφ)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttachedInertia {
    /// The point mass on `x, y` (kg).
    pub mass: f64,
    /// The rotational inertia on `φ` (kg·m²; unused for two links).
    pub rotational: f64,
}

impl AttachedInertia {
    /// Nothing attached.
    pub const ZERO: Self = Self {
        mass: 0.0,
        rotational: 0.0,
    };

    /// Whether the rotational part acts: `N > 2` and `Jφ ≠ 0`. Otherwise every user skips
    /// it, so that two-link and `Jφ = 0` results keep their bits.
    #[inline]
    pub fn has_rotation<const N: usize>(&self) -> bool {
        N > 2 && self.rotational != 0.0
    }

    /// `diag(m, m, Jφ) a`: written as `translational(a) m` when the rotation does not act
    /// (the bits of the point-mass code).
    #[inline]
    pub fn times<const N: usize>(&self, a: &Vector<N>) -> Vector<N> {
        let mut out = translational(a) * self.mass;
        if self.has_rotation::<N>() {
            for i in 2..N {
                out[i] = a[i] * self.rotational;
            }
        }
        out
    }

    /// The per-axis inertia `diag(m, m, Jφ)` as a task-space matrix.
    pub fn matrix<const N: usize>(&self) -> Matrix<N> {
        Matrix::<N>::from_fn(|i, j| match (i == j, i < 2) {
            (false, _) => 0.0,
            (true, true) => self.mass,
            (true, false) => self.rotational,
        })
    }
}

/// The per-axis damping and stiffness of `(Impedance, RotationalImpedance)` in the task
/// space: `b`, `k` on `x, y`, the rotational ones on `φ`.
fn axis_gains<const N: usize>(
    imp: &Impedance,
    rot: &RotationalImpedance,
) -> (Vector<N>, Vector<N>) {
    let pick = |t: f64, r: f64| Vector::<N>::from_fn(|i, _| if i < 2 { t } else { r });
    (
        pick(imp.damping, rot.damping),
        pick(imp.stiffness, rot.stiffness),
    )
}

/// `−b ẋ − k (x − rest)` per axis, written for `N = 2` exactly as the scalar form
/// `−ẋ b − (x − rest) k` (the same bits as before the task space was generic).
#[inline]
fn spring_damper<const N: usize>(
    imp: &Impedance,
    rot: &RotationalImpedance,
    x: &Vector<N>,
    xd: &Vector<N>,
    rest: &Vector<N>,
) -> (Vector<N>, Vector<N>) {
    let mut damp = xd * imp.damping;
    let mut spring = (x - rest) * imp.stiffness;
    for i in 2..N {
        damp[i] = xd[i] * rot.damping;
        spring[i] = (x[i] - rest[i]) * rot.stiffness;
    }
    (damp, spring)
}

/// The human operator's hand, attached to the master's end effector, in an `N`-dimensional
/// task space (default: the two-link `(x, y)`).
#[derive(Debug, Clone, PartialEq)]
pub struct Hand<const N: usize> {
    /// Hand impedance `Zh` on the translational axes.
    pub impedance: Impedance,
    /// Spring rest position (m; for `N = 3` the rest angle of `φ`, rad, last).
    pub rest: Vector<N>,
    /// Exogenous operator force `fh*(t)`.
    pub exogenous: ForceProfile,
    /// Rotational stiffness and damping on `φ` (three links; [`RotationalImpedance::NONE`]
    /// for two).
    pub rotation: RotationalImpedance,
}

impl<const N: usize> Hand<N> {
    /// The hand force without its inertial part: `fh*(t) − bh x' − kh (x − rest)` (on `φ`
    /// with the rotational `bφ`, `kφ`). The plant adds `−mh x''` (and `−Jφ φ''`) as inertia
    /// (no weight).
    pub fn force_without_inertia(&self, t: f64, x: &Vector<N>, xd: &Vector<N>) -> Vector<N> {
        let (damp, spring) = spring_damper(&self.impedance, &self.rotation, x, xd, &self.rest);
        self.exogenous.at::<N>(t) - damp - spring
    }

    /// The measured hand force `fh` given the end-effector acceleration.
    pub fn force(&self, t: f64, x: &Vector<N>, xd: &Vector<N>, xdd: &Vector<N>) -> Vector<N> {
        self.force_without_inertia(t, x, xd) - self.attached().times(xdd)
    }

    /// The inertia the hand attaches at the master's end effector: `mh` on `x, y`, `Jφ` on `φ`.
    pub fn attached(&self) -> AttachedInertia {
        AttachedInertia {
            mass: self.impedance.mass,
            rotational: self.rotation.inertia,
        }
    }

    /// `(K, B)` of the hand's spring and damper per task axis (diagonal).
    pub fn stiffness_damping(&self) -> (Matrix<N>, Matrix<N>) {
        let (b, k) = axis_gains::<N>(&self.impedance, &self.rotation);
        (
            Matrix::<N>::from_diagonal(&k),
            Matrix::<N>::from_diagonal(&b),
        )
    }

    /// Checks the impedances, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        self.impedance.validate()?;
        self.rotation
            .validate()
            .map_err(|e| format!("rotation.{e}"))
    }
}

/// What the slave touches, in an `N`-dimensional task space (default: two links).
#[derive(Debug, Clone, PartialEq)]
pub enum Environment<const N: usize> {
    /// The paper's linear environment attached to the slave's end effector.
    SpringDamper {
        /// Environment impedance `Ze` on the translational axes.
        impedance: Impedance,
        /// Spring rest position (m; for `N = 3` the rest angle of `φ`, rad, last).
        rest: Vector<N>,
        /// Exogenous environment force `fe*(t)`.
        exogenous: ForceProfile,
        /// Rotational stiffness and damping on `φ` ([`RotationalImpedance::NONE`] for two
        /// links).
        rotation: RotationalImpedance,
    },
    /// A compliant half-plane wall: penalty force from penetration (any plant).
    CompliantWall(Wall),
    /// A rigid wall collider resolved by the physics engine's contact solver (rapier only).
    RigidWall(Wall),
    /// Free space: `fe = 0`.
    Free,
}

/// A straight wall: the half-plane behind `point` as seen along `normal`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// A point on the wall surface (m).
    pub point: Vector2<f64>,
    /// Unit outward normal (pointing into free space).
    pub normal: Vector2<f64>,
    /// Penalty stiffness (N/m) for the compliant wall; unused by the rigid wall.
    pub stiffness: f64,
    /// Penalty damping (N·s/m), acting only while in contact and only pushing.
    pub damping: f64,
}

impl Wall {
    /// Penetration depth `δ = n · (p0 − x)` (positive inside the wall) and its rate.
    pub fn penetration(&self, x: &Vector2<f64>, xd: &Vector2<f64>) -> (f64, f64) {
        (self.normal.dot(&(self.point - x)), -self.normal.dot(xd))
    }

    /// The penalty force the wall exerts on the end effector (N): `max(0, k δ + b δ') n`
    /// while `δ > 0`.
    pub fn contact_force(&self, x: &Vector2<f64>, xd: &Vector2<f64>) -> Vector2<f64> {
        let (d, dd) = self.penetration(x, xd);
        if d <= 0.0 {
            return Vector2::zeros();
        }
        self.normal * (self.stiffness * d + self.damping * dd).max(0.0)
    }
}

impl<const N: usize> Environment<N> {
    /// Mass the environment adds at the slave's end effector (kg), inertia only.
    pub fn attached_mass(&self) -> f64 {
        match self {
            Self::SpringDamper { impedance, .. } => impedance.mass,
            _ => 0.0,
        }
    }

    /// The inertia the environment attaches at the slave's end effector: `me` on `x, y`,
    /// `Jφ` on `φ` (spring–damper only; walls and free space attach nothing).
    pub fn attached(&self) -> AttachedInertia {
        match self {
            Self::SpringDamper {
                impedance,
                rotation,
                ..
            } => AttachedInertia {
                mass: impedance.mass,
                rotational: rotation.inertia,
            },
            _ => AttachedInertia::ZERO,
        }
    }

    /// `fe` without its inertial part (for the rigid wall: zero, the engine supplies it).
    /// Walls act on `x, y` only.
    pub fn force_without_inertia(&self, t: f64, x: &Vector<N>, xd: &Vector<N>) -> Vector<N> {
        match self {
            Self::SpringDamper {
                impedance,
                rest,
                exogenous,
                rotation,
            } => {
                let (damp, spring) = spring_damper(impedance, rotation, x, xd, rest);
                exogenous.at::<N>(t) + damp + spring
            }
            // The slave pushes the wall with the opposite of the wall's reaction.
            Self::CompliantWall(w) => embed(&-w.contact_force(&planar(x), &planar(xd))),
            Self::RigidWall(_) | Self::Free => Vector::<N>::zeros(),
        }
    }

    /// `(∂fe⁰/∂x, ∂fe⁰/∂x')` of [`Self::force_without_inertia`] at `(x, x')`: `(ke I, be I)`
    /// for the spring–damper, `(k n nᵀ, b n nᵀ)` for a compliant wall while it pushes, zero
    /// otherwise. The stiff integrator's Jacobian uses them ([`crate::arm_site`]).
    pub fn linearization(&self, x: &Vector<N>, xd: &Vector<N>) -> (Matrix<N>, Matrix<N>) {
        match self {
            Self::SpringDamper {
                impedance,
                rotation,
                ..
            } => {
                let (b, k) = axis_gains::<N>(impedance, rotation);
                (
                    Matrix::<N>::from_diagonal(&k),
                    Matrix::<N>::from_diagonal(&b),
                )
            }
            Self::CompliantWall(w) => {
                let (d, dd) = w.penetration(&planar(x), &planar(xd));
                if d > 0.0 && w.stiffness * d + w.damping * dd > 0.0 {
                    let nn = w.normal * w.normal.transpose();
                    (
                        embed_matrix(&(nn * w.stiffness)),
                        embed_matrix(&(nn * w.damping)),
                    )
                } else {
                    (Matrix::<N>::zeros(), Matrix::<N>::zeros())
                }
            }
            Self::RigidWall(_) | Self::Free => (Matrix::<N>::zeros(), Matrix::<N>::zeros()),
        }
    }

    /// The measured `fe` given the end-effector acceleration.
    pub fn force(&self, t: f64, x: &Vector<N>, xd: &Vector<N>, xdd: &Vector<N>) -> Vector<N> {
        self.force_without_inertia(t, x, xd) + self.attached().times(xdd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn piecewise_linear_interpolates_and_holds() {
        let p = ForceProfile::PiecewiseLinear {
            times: vec![1.0, 2.0, 4.0],
            values: vec![[0.0, 0.0], [10.0, -2.0], [10.0, 0.0]],
        };
        p.validate().unwrap();
        assert_eq!(p.at::<2>(0.0), Vector2::zeros());
        assert_eq!(p.at::<2>(1.5), Vector2::new(5.0, -1.0));
        assert_eq!(p.at::<2>(3.0), Vector2::new(10.0, -1.0));
        assert_eq!(p.at::<2>(9.0), Vector2::new(10.0, 0.0));
        // Three links: the profile acts on x, y; no torque on φ.
        assert_eq!(p.at::<3>(1.5), Vector::<3>::new(5.0, -1.0, 0.0));
    }

    #[test]
    fn hand_pulls_back_toward_rest() {
        let h = Hand {
            impedance: Impedance::PAPER_HAND,
            rest: Vector2::new(0.5, 0.5),
            exogenous: ForceProfile::Zero,
            rotation: RotationalImpedance::NONE,
        };
        let f = h.force(
            0.0,
            &Vector2::new(0.6, 0.5),
            &Vector2::zeros(),
            &Vector2::zeros(),
        );
        assert!((f.x + 243.0 * 0.1).abs() < 1e-12 && f.y == 0.0);
    }

    #[test]
    fn compliant_wall_pushes_only_when_penetrated() {
        let w = Wall {
            point: Vector2::new(1.0, 0.0),
            normal: Vector2::new(-1.0, 0.0),
            stiffness: 1e4,
            damping: 10.0,
        };
        // 2 mm inside, moving further in at 0.1 m/s: force −(1e4·0.002 + 10·0.1) along x.
        let f = w.contact_force(&Vector2::new(1.002, 0.0), &Vector2::new(0.1, 0.0));
        assert!((f.x + 21.0).abs() < 1e-12);
        // Outside: nothing; leaving fast while barely inside: no pulling.
        assert_eq!(
            w.contact_force(&Vector2::new(0.9, 0.0), &Vector2::zeros()),
            Vector2::zeros()
        );
        let f = w.contact_force(&Vector2::new(1.0001, 0.0), &Vector2::new(-1.0, 0.0));
        assert_eq!(f, Vector2::zeros());
    }

    #[test]
    fn profile_rejects_unknown_keys() {
        let e = toml::from_str::<ForceProfile>("kind = \"constant\"\nvalue = [1, 2]\nbogus = 3\n");
        assert!(e.unwrap_err().to_string().contains("bogus"));
    }
}
