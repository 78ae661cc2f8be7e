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
//! Rest positions default to the initial end-effector positions (notes §5).

use nalgebra::{Matrix2, Vector2};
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
    /// The force at time `t`.
    pub fn at(&self, t: f64) -> Vector2<f64> {
        let v = |a: &Xy| Vector2::new(a[0], a[1]);
        match self {
            Self::Zero => Vector2::zeros(),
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

/// The human operator's hand, attached to the master's end effector.
#[derive(Debug, Clone, PartialEq)]
pub struct Hand {
    /// Hand impedance `Zh`.
    pub impedance: Impedance,
    /// Spring rest position (m).
    pub rest: Vector2<f64>,
    /// Exogenous operator force `fh*(t)`.
    pub exogenous: ForceProfile,
}

impl Hand {
    /// The hand force without its inertial part: `fh*(t) − bh x' − kh (x − rest)`.
    /// The plant adds `−mh x''` as inertia (a point mass at the end effector, no weight).
    pub fn force_without_inertia(
        &self,
        t: f64,
        x: &Vector2<f64>,
        xd: &Vector2<f64>,
    ) -> Vector2<f64> {
        self.exogenous.at(t)
            - xd * self.impedance.damping
            - (x - self.rest) * self.impedance.stiffness
    }

    /// The measured hand force `fh` given the end-effector acceleration.
    pub fn force(
        &self,
        t: f64,
        x: &Vector2<f64>,
        xd: &Vector2<f64>,
        xdd: &Vector2<f64>,
    ) -> Vector2<f64> {
        self.force_without_inertia(t, x, xd) - xdd * self.impedance.mass
    }
}

/// What the slave touches.
#[derive(Debug, Clone, PartialEq)]
pub enum Environment {
    /// The paper's linear environment attached to the slave's end effector.
    SpringDamper {
        /// Environment impedance `Ze`.
        impedance: Impedance,
        /// Spring rest position (m).
        rest: Vector2<f64>,
        /// Exogenous environment force `fe*(t)`.
        exogenous: ForceProfile,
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

impl Environment {
    /// Mass the environment adds at the slave's end effector (kg), inertia only.
    pub fn attached_mass(&self) -> f64 {
        match self {
            Self::SpringDamper { impedance, .. } => impedance.mass,
            _ => 0.0,
        }
    }

    /// `fe` without its inertial part (for the rigid wall: zero, the engine supplies it).
    pub fn force_without_inertia(
        &self,
        t: f64,
        x: &Vector2<f64>,
        xd: &Vector2<f64>,
    ) -> Vector2<f64> {
        match self {
            Self::SpringDamper {
                impedance,
                rest,
                exogenous,
            } => exogenous.at(t) + xd * impedance.damping + (x - rest) * impedance.stiffness,
            // The slave pushes the wall with the opposite of the wall's reaction.
            Self::CompliantWall(w) => -w.contact_force(x, xd),
            Self::RigidWall(_) | Self::Free => Vector2::zeros(),
        }
    }

    /// `(∂fe⁰/∂x, ∂fe⁰/∂x')` of [`Self::force_without_inertia`] at `(x, x')`: `(ke I, be I)`
    /// for the spring–damper, `(k n nᵀ, b n nᵀ)` for a compliant wall while it pushes, zero
    /// otherwise. The stiff integrator's Jacobian uses them ([`crate::arm_site`]).
    pub fn linearization(
        &self,
        x: &Vector2<f64>,
        xd: &Vector2<f64>,
    ) -> (Matrix2<f64>, Matrix2<f64>) {
        match self {
            Self::SpringDamper { impedance, .. } => (
                Matrix2::identity() * impedance.stiffness,
                Matrix2::identity() * impedance.damping,
            ),
            Self::CompliantWall(w) => {
                let (d, dd) = w.penetration(x, xd);
                if d > 0.0 && w.stiffness * d + w.damping * dd > 0.0 {
                    let nn = w.normal * w.normal.transpose();
                    (nn * w.stiffness, nn * w.damping)
                } else {
                    (Matrix2::zeros(), Matrix2::zeros())
                }
            }
            Self::RigidWall(_) | Self::Free => (Matrix2::zeros(), Matrix2::zeros()),
        }
    }

    /// The measured `fe` given the end-effector acceleration.
    pub fn force(
        &self,
        t: f64,
        x: &Vector2<f64>,
        xd: &Vector2<f64>,
        xdd: &Vector2<f64>,
    ) -> Vector2<f64> {
        self.force_without_inertia(t, x, xd) + xdd * self.attached_mass()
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
        assert_eq!(p.at(0.0), Vector2::zeros());
        assert_eq!(p.at(1.5), Vector2::new(5.0, -1.0));
        assert_eq!(p.at(3.0), Vector2::new(10.0, -1.0));
        assert_eq!(p.at(9.0), Vector2::new(10.0, 0.0));
    }

    #[test]
    fn hand_pulls_back_toward_rest() {
        let h = Hand {
            impedance: Impedance::PAPER_HAND,
            rest: Vector2::new(0.5, 0.5),
            exogenous: ForceProfile::Zero,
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
