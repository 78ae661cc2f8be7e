//! Stribeck joint friction (Section IV of the paper, after [16]).
//!
//! `τ_i = Fc sgn(qd)(1 − e^{−qd²/vs²}) + Fs sgn(qd) e^{−qd²/vs²} + Fv qd`, with `sgn`
//! regularised as `tanh(qd / ε)` (`ε = 0`: the exact sign). Friction opposes motion: the joint
//! balance is `M qdd + V + G = τ − τ_friction` (notes §5). With the paper's `Fs = 3.5 N·m` and
//! `ε = 1e-3 rad/s` the slope at rest is `Fs/ε = 3500 N·m·s/rad`: stiff, so explicit
//! integrators need steps well below `2 M / (Fs/ε)`.

use serde::{Deserialize, Serialize};
use teleop_core::Vector;

/// Friction coefficients of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointFriction {
    /// Coulomb coefficient `Fc` (N·m).
    pub coulomb: f64,
    /// Static coefficient `Fs` (N·m).
    pub r#static: f64,
    /// Viscous coefficient `Fv` (N·m·s/rad).
    pub viscous: f64,
    /// Stribeck velocity `vs` (rad/s).
    pub stribeck_velocity: f64,
}

impl JointFriction {
    /// The paper's coefficients: `Fc = 0.49`, `Fs = 3.5`, `Fv = 0.15`, `vs = 0.189`.
    pub const PAPER: Self = Self {
        coulomb: 0.49,
        r#static: 3.5,
        viscous: 0.15,
        stribeck_velocity: 0.189,
    };

    /// No friction.
    pub const NONE: Self = Self {
        coulomb: 0.0,
        r#static: 0.0,
        viscous: 0.0,
        stribeck_velocity: 1.0,
    };
}

/// Stribeck friction on every joint of an arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StribeckFriction<const N: usize> {
    /// Per-joint coefficients.
    pub joints: [JointFriction; N],
    /// Regularisation velocity `ε` of `tanh(qd/ε)` (rad/s); `0` means the exact sign.
    pub epsilon: f64,
}

impl<const N: usize> StribeckFriction<N> {
    /// Friction torques `τ_friction(qd)` (they are subtracted from the joint torques).
    pub fn torque(&self, qd: &Vector<N>) -> Vector<N> {
        let inv_eps = if self.epsilon > 0.0 {
            1.0 / self.epsilon
        } else {
            0.0
        };
        Vector::<N>::from_fn(|i, _| {
            let j = &self.joints[i];
            let v = qd[i];
            let sgn = if inv_eps > 0.0 {
                fast_tanh(v * inv_eps)
            } else if v == 0.0 {
                0.0
            } else {
                v.signum()
            };
            let r = v / j.stribeck_velocity;
            let stribeck = exp_neg(r * r);
            sgn * (j.coulomb + (j.r#static - j.coulomb) * stribeck) + j.viscous * v
        })
    }

    /// `∂τ_friction/∂qd` per joint (N·m·s/rad): the diagonal of the friction's Jacobian, the
    /// stiff term of the plant ([`crate::integrator`]). With `s = tanh(v/ε)`, `e = e^{−v²/vs²}`:
    /// `(1 − s²)/ε · (Fc + (Fs − Fc) e) − s (Fs − Fc) e · 2v/vs² + Fv`; at rest `Fs/ε + Fv`.
    /// With `ε = 0` the sign's slope (a Dirac at rest) is left out.
    pub fn slope(&self, qd: &Vector<N>) -> Vector<N> {
        let inv_eps = if self.epsilon > 0.0 {
            1.0 / self.epsilon
        } else {
            0.0
        };
        Vector::<N>::from_fn(|i, _| {
            let j = &self.joints[i];
            let v = qd[i];
            let (sgn, dsgn) = if inv_eps > 0.0 {
                let s = fast_tanh(v * inv_eps);
                (s, (1.0 - s * s) * inv_eps)
            } else if v == 0.0 {
                (0.0, 0.0)
            } else {
                (v.signum(), 0.0)
            };
            let vs2 = j.stribeck_velocity * j.stribeck_velocity;
            let e = exp_neg((v * v) / vs2);
            let level = j.coulomb + (j.r#static - j.coulomb) * e;
            let dlevel = -(j.r#static - j.coulomb) * e * 2.0 * v / vs2;
            dsgn * level + sgn * dlevel + j.viscous
        })
    }

    /// Checks that coefficients are finite and non-negative and `vs > 0`, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            return Err(format!("epsilon = {} must be finite and ≥ 0", self.epsilon));
        }
        for (i, j) in self.joints.iter().enumerate() {
            for (name, v) in [
                ("coulomb", j.coulomb),
                ("static", j.r#static),
                ("viscous", j.viscous),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(format!(
                        "joint {}: {name} = {v} must be finite and ≥ 0",
                        i + 1
                    ));
                }
            }
            if !(j.stribeck_velocity.is_finite() && j.stribeck_velocity > 0.0) {
                return Err(format!(
                    "joint {}: stribeck_velocity = {} must be finite and > 0",
                    i + 1,
                    j.stribeck_velocity
                ));
            }
        }
        Ok(())
    }
}

/// `e^{−u}` for `u ≥ 0` (the Stribeck factor `e^{−(q̇/vs)²}`): below `u = 1/64` (with the
/// paper's `ε` and `vs`, every stick-phase evaluation, `|q̇| < 19 ε`) the Taylor polynomial of degree 7, whose
/// remainder `u⁸/8! < 1e-19` is far below half an ulp of the result (≈ 1), instead of libm's
/// `exp`; above, `exp`. The two agree to 2 ulp (test below).
#[inline]
pub fn exp_neg(u: f64) -> f64 {
    if u < 1.0 / 64.0 {
        // Horner form of Σ (−u)ᵏ/k!, k = 0..7 (multiplications only: no divisions).
        const C: [f64; 8] = [
            1.0,
            -1.0,
            1.0 / 2.0,
            -1.0 / 6.0,
            1.0 / 24.0,
            -1.0 / 120.0,
            1.0 / 720.0,
            -1.0 / 5040.0,
        ];
        C.iter().rev().fold(0.0, |p, &c| p * u + c)
    } else {
        (-u).exp()
    }
}

/// `tanh(x) = sign(x) (1 − 2/(e^{2|x|} + 1))`: one `exp` instead of libm's `expm1`-based
/// `tanh` (the plant's hottest call). Absolute error ≤ 2 ulp of 1, i.e. ≈ 4e-16 — what matters
/// for a torque `Fs · sgn`; the relative error near 0 is irrelevant there.
#[inline]
pub fn fast_tanh(x: f64) -> f64 {
    let a = x.abs();
    if a > 19.1 {
        // tanh(19.1) rounds to 1 in f64.
        return x.signum();
    }
    let t = 1.0 - 2.0 / ((2.0 * a).exp() + 1.0);
    if x < 0.0 { -t } else { t }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn paper(eps: f64) -> StribeckFriction<2> {
        StribeckFriction {
            joints: [JointFriction::PAPER; 2],
            epsilon: eps,
        }
    }

    #[test]
    fn limits_of_the_stribeck_curve() {
        let f = paper(1e-3);
        // Just above rest (qd = 1e-2 ≫ ε, ≪ vs): ≈ Fs + Fv qd with e^{-(qd/vs)²} ≈ 1 − 0.0028.
        let qd = 1e-2;
        let s = (-(qd * qd) / (0.189f64 * 0.189)).exp();
        let expect = (0.49 * (1.0 - s) + 3.5 * s) * (qd / 1e-3).tanh() + 0.15 * qd;
        let t = f.torque(&Vector2::new(qd, -qd));
        assert!((t[0] - expect).abs() < 1e-12);
        assert!((t[1] + t[0]).abs() < 1e-15, "odd in qd");
        // Fast (qd = 3 ≫ vs): Coulomb plus viscous.
        let t = f.torque(&Vector2::new(3.0, 0.0));
        assert!((t[0] - (0.49 + 0.15 * 3.0)).abs() < 1e-9);
        assert_eq!(t[1], 0.0);
    }

    #[test]
    fn fast_tanh_matches_libm_to_a_few_ulp_of_one() {
        let mut x = -25.0;
        while x < 25.0 {
            assert!(
                (fast_tanh(x) - x.tanh()).abs() <= 4.0 * f64::EPSILON,
                "x = {x}"
            );
            x += 0.0137;
        }
        assert_eq!(fast_tanh(0.0), 0.0);
        assert_eq!(fast_tanh(f64::INFINITY), 1.0);
        assert_eq!(fast_tanh(-800.0), -1.0);
    }

    #[test]
    fn exp_neg_matches_libm_to_two_ulp() {
        // Dense below the switch at 1/64 (the polynomial), and across it.
        for k in 0..=20_000 {
            let u = k as f64 * (1.0 / 64.0) / 19_000.0;
            let (a, b) = (exp_neg(u), (-u).exp());
            assert!(
                (a - b).abs() <= 2.0 * f64::EPSILON * b,
                "u = {u}: {a} vs {b}"
            );
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(800.0), 0.0);
    }

    #[test]
    fn slope_is_the_derivative_of_the_torque() {
        // Central differences with δ = 1e-10 rad/s: the truncation δ² τ'''/6 (τ''' ≈ Fs/ε³ =
        // 3.5e9) is ≈ 6e-12, the round-off ≈ 1e-16 · Fs / δ ≈ 3.5e-6, against slopes up to 3500.
        let f = paper(1e-3);
        for v in [0.0, 3e-4, -1e-3, 2.5e-3, 0.05, -0.189, 0.7, 3.0] {
            let d = 1e-10;
            let tp = f.torque(&Vector2::new(v + d, 0.0))[0];
            let tm = f.torque(&Vector2::new(v - d, 0.0))[0];
            let fd = (tp - tm) / (2.0 * d);
            let s = f.slope(&Vector2::new(v, 0.0))[0];
            assert!(
                (s - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                "v = {v}: {s} vs {fd}"
            );
        }
        // At rest: Fs/ε + Fv = 3500.15 (the stiffness the README quotes).
        assert!((f.slope(&Vector2::zeros())[0] - 3500.15).abs() < 1e-9);
    }

    #[test]
    fn epsilon_zero_is_the_exact_sign() {
        let f = paper(0.0);
        let t = f.torque(&Vector2::new(1e-12, 0.0));
        assert!((t[0] - 3.5).abs() < 1e-9);
        assert_eq!(f.torque(&Vector2::zeros()), Vector2::zeros());
    }

    #[test]
    fn negative_coefficient_is_named() {
        let mut f = paper(1e-3);
        f.joints[1].viscous = -1.0;
        assert!(f.validate().unwrap_err().contains("joint 2: viscous"));
    }
}
