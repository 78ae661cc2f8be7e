//! Stribeck joint friction (Section IV of the paper, after [16]).
//!
//! `τ_i = Fc sgn(qd)(1 − e^{−qd²/vs²}) + Fs sgn(qd) e^{−qd²/vs²} + Fv qd`, with `sgn`
//! regularised as `tanh(qd / ε)` (`ε = 0`: the exact sign). Friction opposes motion: the joint
//! balance is `M qdd + V + G = τ − τ_friction` (docs/src/paper/departures.md, item 5). With the
//! paper's `Fs = 3.5 N·m` and `ε = 1e-3 rad/s` the slope at rest is `Fs/ε = 3500 N·m·s/rad`: stiff,
//! so explicit integrators need steps well below `2 M / (Fs/ε)`.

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
    /// The friction of per-joint coefficient columns (as scenario files and the site FMUs give
    /// them: `coulomb`, `static`, `viscous`, `stribeck_velocity`, each with one entry per
    /// joint) and `ε`, validated ([`Self::validate`]).
    pub fn from_columns(
        [coulomb, r#static, viscous, stribeck_velocity]: [&Vector<N>; 4],
        epsilon: f64,
    ) -> Result<Self, String> {
        let friction = Self {
            joints: std::array::from_fn(|i| JointFriction {
                coulomb: coulomb[i],
                r#static: r#static[i],
                viscous: viscous[i],
                stribeck_velocity: stribeck_velocity[i],
            }),
            epsilon,
        };
        friction.validate()?;
        Ok(friction)
    }

    /// Friction torques `τ_friction(qd)` (they are subtracted from the joint torques).
    pub fn torque(&self, qd: &Vector<N>) -> Vector<N> {
        self.torque_using(qd, f64::exp)
    }

    /// [`Self::torque`] with [`fast_exp`] in place of libm's `exp` (in `tanh(qd/ε)` and the
    /// Stribeck factor): within a few ulp of it, at about half the instructions. The W-method
    /// evaluates [`Self::torque_branch_free`] (equal to this to a few ulp; this with `ε = 0`);
    /// RK4 and the rapier plant keep [`Self::torque`], bit for bit.
    pub fn torque_fast(&self, qd: &Vector<N>) -> Vector<N> {
        self.torque_using(qd, fast_exp)
    }

    /// [`Self::torque_fast`] without a branch per joint, for the W-method's stage rates (the
    /// plant's hottest evaluation): `tanh(q̇/ε)` of `|q̇/ε|` clamped at 19.1 (where the formula
    /// gives exactly ±1, as the signum above it does) and the Stribeck factor by [`fast_exp`]
    /// of `−min((q̇/vs)², 700)` instead of the stick phase's polynomial (both within 2 ulp of
    /// `e^{−u}`; below `e^{−700}` the factor cannot change `Fc + (Fs − Fc) e` in its last bit).
    /// The same operations on every joint let the compiler compute the joints of an arm
    /// together in SIMD registers: about two thirds of the instructions of
    /// [`Self::torque_fast`] (≈ 120 instead of ≈ 180 for two joints, callgrind), and
    /// equal to it to a few ulp (test below). With `ε = 0` (the exact sign): [`Self::torque_fast`].
    #[inline(never)]
    pub fn torque_branch_free(&self, qd: &Vector<N>) -> Vector<N> {
        if self.epsilon.is_nan() || self.epsilon <= 0.0 {
            return self.torque_fast(qd);
        }
        let Exponentials {
            x, e2, stribeck, ..
        } = self.exponentials(qd);
        let mut torque = Vector::<N>::zeros();
        for i in 0..N {
            let j = &self.joints[i];
            let t = 1.0 - 2.0 / (e2[i] + 1.0);
            let sgn = if x[i] < 0.0 { -t } else { t };
            torque[i] =
                sgn * (j.coulomb + (j.r#static - j.coulomb) * stribeck[i]) + j.viscous * qd[i];
        }
        torque
    }

    /// [`Self::torque_branch_free`] and the slope `∂τ_friction/∂qd` of [`Self::slope`] from
    /// the same `tanh(qd/ε)` and Stribeck factor: the W-method evaluates the slope (its
    /// Jacobian's stiff diagonal) at points where it evaluates the torque anyway, and the two
    /// exponentials per joint were most of the slope's cost. The torque is
    /// [`Self::torque_branch_free`]'s bit for bit; the slope equals [`Self::slope`] to rounding
    /// (its factor `2q̇/vs²` is formed as `2 (q̇/vs)/vs`, the torque's ratio). With `ε = 0`:
    /// [`Self::torque_fast`] and [`Self::slope`].
    #[inline(never)]
    pub fn torque_and_slope_fast(&self, qd: &Vector<N>) -> (Vector<N>, Vector<N>) {
        if self.epsilon.is_nan() || self.epsilon <= 0.0 {
            return (self.torque_fast(qd), self.slope(qd));
        }
        let inv_eps = 1.0 / self.epsilon;
        // The same batch as `torque_branch_free`: the torque's bits are its bits.
        let Exponentials { x, r, e2, stribeck } = self.exponentials(qd);
        let mut torque = Vector::<N>::zeros();
        let mut slope = Vector::<N>::zeros();
        for i in 0..N {
            let j = &self.joints[i];
            let t = 1.0 - 2.0 / (e2[i] + 1.0);
            let sgn = if x[i] < 0.0 { -t } else { t };
            let drop = j.r#static - j.coulomb;
            let level = j.coulomb + drop * stribeck[i];
            torque[i] = sgn * level + j.viscous * qd[i];
            let dlevel = -drop * stribeck[i] * 2.0 * r[i] / j.stribeck_velocity;
            slope[i] = (1.0 - sgn * sgn) * inv_eps * level + sgn * dlevel + j.viscous;
        }
        (torque, slope)
    }

    /// The exponentials of the branch-free torque (ε > 0): `x = q̇/ε`, `r = q̇/vs`,
    /// `e2 = exp(2 min(|x|, 19.1))` (for `tanh |x| = 1 − 2/(e2 + 1)`, exactly ±1 beyond the
    /// clamp) and the Stribeck factor `exp(−min(r², 700))`, both exponentials of every joint
    /// as one batch (each step a loop over the batch, which the compiler vectorises).
    #[inline(always)]
    fn exponentials(&self, qd: &Vector<N>) -> Exponentials<N> {
        let inv_eps = 1.0 / self.epsilon;
        let x: [f64; N] = std::array::from_fn(|i| qd[i] * inv_eps);
        let r: [f64; N] = std::array::from_fn(|i| qd[i] / self.joints[i].stribeck_velocity);
        let mut arg = [[0.0; N]; 2];
        for i in 0..N {
            arg[0][i] = 2.0 * x[i].abs().min(19.1);
            arg[1][i] = -(r[i] * r[i]).min(700.0);
        }
        let [e2, stribeck] = exp_batch(&arg);
        Exponentials { x, r, e2, stribeck }
    }

    /// The torque with `exp` as the exponential.
    #[inline(always)]
    fn torque_using(&self, qd: &Vector<N>, exp: impl Fn(f64) -> f64) -> Vector<N> {
        let inv_eps = if self.epsilon > 0.0 {
            1.0 / self.epsilon
        } else {
            0.0
        };
        Vector::<N>::from_fn(|i, _| {
            let j = &self.joints[i];
            let v = qd[i];
            let sgn = if inv_eps > 0.0 {
                tanh_using(v * inv_eps, &exp)
            } else if v == 0.0 {
                0.0
            } else {
                v.signum()
            };
            let r = v / j.stribeck_velocity;
            let stribeck = exp_neg_using(r * r, &exp);
            sgn * (j.coulomb + (j.r#static - j.coulomb) * stribeck) + j.viscous * v
        })
    }

    /// `∂τ_friction/∂qd` per joint (N·m·s/rad): the diagonal of the friction's Jacobian, the
    /// stiff term of the plant ([`crate::integrator`]). With `s = tanh(v/ε)`, `e = e^{−v²/vs²}`:
    /// `(1 − s²)/ε · (Fc + (Fs − Fc) e) − s (Fs − Fc) e · 2v/vs² + Fv`; at rest `Fs/ε + Fv`.
    /// With `ε = 0` the sign's slope (a Dirac at rest) is left out. Its exponentials are
    /// [`fast_exp`]'s (only the W-method's Jacobian approximation uses the slope).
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
                let s = tanh_using(v * inv_eps, fast_exp);
                (s, (1.0 - s * s) * inv_eps)
            } else if v == 0.0 {
                (0.0, 0.0)
            } else {
                (v.signum(), 0.0)
            };
            let vs2 = j.stribeck_velocity * j.stribeck_velocity;
            let e = exp_neg_using((v * v) / vs2, fast_exp);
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
    exp_neg_using(u, f64::exp)
}

/// [`exp_neg`] with `exp` above the polynomial's range.
#[inline(always)]
fn exp_neg_using(u: f64, exp: impl Fn(f64) -> f64) -> f64 {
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
        exp(-u)
    }
}

/// `tanh(x) = sign(x) (1 − 2/(e^{2|x|} + 1))`: one `exp` instead of libm's `expm1`-based
/// `tanh` (the plant's hottest call). Absolute error ≤ 2 ulp of 1, i.e. ≈ 4e-16 — what matters
/// for a torque `Fs · sgn`; the relative error near 0 is irrelevant there.
#[inline]
pub fn fast_tanh(x: f64) -> f64 {
    tanh_using(x, f64::exp)
}

/// [`fast_tanh`] with `exp` as the exponential.
#[inline(always)]
fn tanh_using(x: f64, exp: impl Fn(f64) -> f64) -> f64 {
    let a = x.abs();
    if a > 19.1 {
        // tanh(19.1) rounds to 1 in f64.
        return x.signum();
    }
    let t = 1.0 - 2.0 / (exp(2.0 * a) + 1.0);
    if x < 0.0 { -t } else { t }
}

/// `2^{j/32}`, `j = 0..31`, correctly rounded (decimal expansions to 60 digits, rounded once;
/// the test checks them against `exp2`). A `static`, not a `const`: a `const` array indexed
/// at run time may be materialised on the stack at every use.
// Shortest round-trip forms of the correctly rounded values.
#[allow(clippy::excessive_precision, clippy::approx_constant)]
static EXP2_32THS: [f64; 32] = [
    1.0,
    1.0218971486541166,
    1.0442737824274138,
    1.0671404006768237,
    1.0905077326652577,
    1.1143867425958924,
    1.1387886347566916,
    1.1637248587775775,
    1.189207115002721,
    1.215247359980469,
    1.241857812073484,
    1.2690509571917332,
    1.2968395546510096,
    1.3252366431597413,
    1.3542555469368927,
    1.383909881963832,
    1.4142135623730951,
    1.4451808069770467,
    1.4768261459394993,
    1.5091644275934228,
    1.5422108254079407,
    1.5759808451078865,
    1.6104903319492543,
    1.645755478153965,
    1.681792830507429,
    1.718619298122478,
    1.7562521603732995,
    1.7947090750031072,
    1.8340080864093424,
    1.8741676341103,
    1.9152065613971474,
    1.9571441241754002,
];

/// `e^x` within 1 ulp of libm's `exp` (2 ulp of the true value: test below) for the
/// friction's exponentials, inlined: about two thirds of the instructions of the libm call.
///
/// `x = (32 m + j) ln2/32 + r` with `m, j` integers, `0 ≤ j < 32` and `|r| ≤ ln2/64`
/// (Cody–Waite: `ln 2` split in a 32-bit head, whose products with `32 m + j` are exact, and
/// a tail), then `e^x = 2^m · 2^{j/32} · e^r` with `e^r − 1` its Taylor polynomial of degree 6
/// (remainder `|r|⁷/7! < 4e-18`, below 1/30 ulp) and `2^m` added to the exponent bits.
/// Rounding: the table entry's (½ ulp), the sum `t + t (e^r − 1)` (½ ulp) and the polynomial's
/// (≈ 1e-18 relative). Outside `|x| ≤ 700` (where the result or `2^m` could leave the normal
/// range) and for NaN: libm's `exp`.
#[inline]
pub fn fast_exp(x: f64) -> f64 {
    // One comparison that NaN fails too (237,000 calls per sampled paper run).
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(x.abs() <= 700.0) {
        return x.exp();
    }
    fast_exp_in_range(x)
}

/// [`fast_exp_in_range`] of every element, each step of the computation a loop over all of
/// them (the form the compiler turns into SIMD operations); the same operations, so the same
/// bits.
#[inline(always)]
fn exp_batch<const N: usize, const M: usize>(x: &[[f64; N]; M]) -> [[f64; N]; M] {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    const INV_LN2_32: f64 = 32.0 / std::f64::consts::LN_2;
    #[allow(clippy::excessive_precision)]
    const LN2_HI_32: f64 = 6.931_471_803_691_238_164_90e-1 / 32.0;
    #[allow(clippy::excessive_precision)]
    const LN2_LO_32: f64 = 1.908_214_929_270_587_700_02e-10 / 32.0;
    let mut k = [[0i64; N]; M];
    let mut y = [[0.0; N]; M];
    for m in 0..M {
        for i in 0..N {
            let shifted = x[m][i] * INV_LN2_32 + SHIFT;
            k[m][i] = (shifted.to_bits() as i64).wrapping_sub(SHIFT.to_bits() as i64);
            let n = shifted - SHIFT;
            let r = (x[m][i] - n * LN2_HI_32) - n * LN2_LO_32;
            y[m][i] = r
                * (1.0
                    + r * (1.0 / 2.0
                        + r * (1.0 / 6.0
                            + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
        }
    }
    for m in 0..M {
        for i in 0..N {
            let t = EXP2_32THS[(k[m][i] & 31) as usize];
            let e = t + t * y[m][i];
            y[m][i] =
                f64::from_bits((e.to_bits() as i64).wrapping_add((k[m][i] >> 5) << 52) as u64);
        }
    }
    y
}

/// [`fast_exp`] for `|x| ≤ 700` (not checked: the caller clamps), without a branch.
#[inline(always)]
fn fast_exp_in_range(x: f64) -> f64 {
    // 1.5 · 2^52: adding it rounds to an integer held in the low bits of the mantissa.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    const INV_LN2_32: f64 = 32.0 / std::f64::consts::LN_2;
    // fdlibm's split of ln 2 (head 0x3FE62E42FEE00000, 32 significant bits), over 32.
    #[allow(clippy::excessive_precision)]
    const LN2_HI_32: f64 = 6.931_471_803_691_238_164_90e-1 / 32.0;
    #[allow(clippy::excessive_precision)]
    const LN2_LO_32: f64 = 1.908_214_929_270_587_700_02e-10 / 32.0;
    let shifted = x * INV_LN2_32 + SHIFT;
    let k = (shifted.to_bits() as i64).wrapping_sub(SHIFT.to_bits() as i64);
    let n = shifted - SHIFT;
    // |n| ≤ 700 · 32/ln2 < 2^15: n · LN2_HI_32 is exact, and so is the subtraction (Sterbenz).
    let r = (x - n * LN2_HI_32) - n * LN2_LO_32;
    // e^r − 1 = r + r²/2 + … + r⁶/720 (Horner).
    let q = r
        * (1.0
            + r * (1.0 / 2.0
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    let t = EXP2_32THS[(k & 31) as usize];
    let y = t + t * q;
    // Times 2^m, m = k >> 5 (arithmetic shift: floor division), on the exponent field.
    f64::from_bits((y.to_bits() as i64).wrapping_add((k >> 5) << 52) as u64)
}

/// What [`StribeckFriction`]'s branch-free evaluations share, per joint.
struct Exponentials<const N: usize> {
    x: [f64; N],
    r: [f64; N],
    e2: [f64; N],
    stribeck: [f64; N],
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn columns_become_joints_and_bad_values_are_refused() {
        let col = |a: f64, b: f64| Vector2::new(a, b);
        let (c, s, v, vs) = (col(1.0, 2.0), col(3.0, 4.0), col(5.0, 6.0), col(7.0, 8.0));
        let f = StribeckFriction::from_columns([&c, &s, &v, &vs], 0.1).unwrap();
        let second = f.joints[1];
        assert_eq!(
            (
                second.coulomb,
                second.r#static,
                second.viscous,
                second.stribeck_velocity
            ),
            (2.0, 4.0, 6.0, 8.0)
        );
        assert_eq!(f.epsilon, 0.1);
        let e = StribeckFriction::from_columns([&c, &s, &v, &vs], -1.0).unwrap_err();
        assert!(e.contains("epsilon"), "{e}");
    }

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

    /// Against libm's `exp` (itself within 1 ulp of `e^x`) over the range the friction
    /// uses (`2|q̇|/ε ≤ 38.2` for the tanh, `−(q̇/vs)²` for the Stribeck factor) and beyond:
    /// within 1 ulp of it (the bound of the doc comment, 2 ulp of `e^x`, less libm's 1).
    #[test]
    fn fast_exp_matches_libm_to_one_ulp() {
        let ulp = |y: f64| f64::from_bits(y.to_bits() + 1) - y;
        let mut worst = 0.0f64;
        let mut check = |x: f64| {
            let (a, b) = (fast_exp(x), x.exp());
            let e = (a - b).abs() / ulp(b);
            worst = worst.max(e);
            assert!(e <= 1.0, "x = {x:e}: {a:e} vs {b:e} ({e} ulp)");
        };
        for k in 0..=400_000 {
            // Dense on [−40, 40] (every table entry and reduction remainder many times).
            check(-40.0 + k as f64 * 2e-4);
        }
        let mut x = 1e-12;
        while x < 700.0 {
            check(x);
            check(-x);
            x *= 1.001;
        }
        for x in [0.0, -0.0, 700.0, -700.0, 1e-300, std::f64::consts::LN_2] {
            check(x);
        }
        assert!(worst > 0.0, "some results differ from libm's by rounding");
        // Outside the table's range: libm's exp itself.
        assert_eq!(fast_exp(701.0), 701f64.exp());
        assert_eq!(fast_exp(-800.0), 0.0);
        assert_eq!(fast_exp(f64::INFINITY), f64::INFINITY);
        assert!(fast_exp(f64::NAN).is_nan());
    }

    /// The table is `2^{j/32}` to within rounding (libm's `exp2` is within 1 ulp).
    #[test]
    fn exp2_table_is_two_to_the_j_over_32() {
        for (j, &t) in EXP2_32THS.iter().enumerate() {
            let e = (j as f64 / 32.0).exp2();
            assert!((t - e).abs() <= f64::EPSILON * e, "j = {j}: {t} vs {e}");
        }
    }

    /// The W-method's torque is the RK4 one to a few ulp of its size: the friction torque
    /// `Fs · sgn + …` with [`fast_tanh`]'s absolute error 2 ulp of 1 times Fs, and the
    /// Stribeck factor's relative 2 ulp, over stick and slip velocities.
    #[test]
    fn fast_torque_matches_the_libm_torque() {
        let f = paper(1e-3);
        let mut v = -2.0;
        while v < 2.0 {
            let q = Vector2::new(v, v * 1e-3);
            let (a, b) = (f.torque_fast(&q), f.torque(&q));
            for i in 0..2 {
                // Up to 3.5 N·m: 8 ulp of 4 is 7e-15.
                assert!(
                    (a[i] - b[i]).abs() <= 8.0 * f64::EPSILON * 4.0,
                    "v = {v}: {a} vs {b}"
                );
            }
            v += 1.37e-5;
        }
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
        // At rest: Fs/ε + Fv = 3500.15 (the stiffness docs/src/theory/stiff-integrator.md quotes).
        assert!((f.slope(&Vector2::zeros())[0] - 3500.15).abs() < 1e-9);
    }

    /// The branch-free torque equals [`StribeckFriction::torque_fast`] to a few ulp of the
    /// torque's size (the Stribeck factor by `fast_exp` instead of the polynomial, 2 ulp each),
    /// over stick and slip velocities, beyond `tanh`'s clamp at 19.1 ε and far into the slip
    /// (`(q̇/vs)² > 700`), and is exactly ±Fc ± Fv q̇ there.
    #[test]
    fn branch_free_torque_matches_the_fast_torque() {
        let f = paper(1e-3);
        let mut v = -2.0;
        while v < 2.0 {
            let q = Vector2::new(v, -v * 1e-3);
            let (a, b) = (f.torque_branch_free(&q), f.torque_fast(&q));
            for i in 0..2 {
                // Up to 3.5 N·m: 8 ulp of 4 is 7e-15.
                assert!(
                    (a[i] - b[i]).abs() <= 8.0 * f64::EPSILON * 4.0,
                    "v = {v}: {a} vs {b}"
                );
            }
            v += 1.37e-5;
        }
        // At the clamp and beyond: tanh is exactly ±1.
        for x in [19.1, 19.2, 25.0, 1e6] {
            let q = Vector2::new(x * 1e-3, -x * 1e-3);
            assert_eq!(f.torque_branch_free(&q), f.torque_fast(&q), "q̇/ε = {x}");
        }
        // (q̇/vs)² far above 700: the Stribeck term vanishes (Fc + Fv q̇ exactly).
        let q = Vector2::new(10.0, -10.0);
        let t = f.torque_branch_free(&q);
        assert_eq!(t[0], 0.49 + 0.15 * 10.0);
        assert_eq!(t, f.torque_fast(&q));
        // At rest: zero.
        assert_eq!(f.torque_branch_free(&Vector2::zeros()), Vector2::zeros());
        // The exact sign takes the fast torque.
        let f0 = paper(0.0);
        let q = Vector2::new(1e-4, -0.3);
        assert_eq!(f0.torque_branch_free(&q), f0.torque_fast(&q));
    }

    /// The shared evaluation gives [`StribeckFriction::torque_branch_free`] bit for bit and
    /// [`StribeckFriction::slope`] to rounding, over stick and slip velocities and with the
    /// exact sign (`ε = 0`).
    #[test]
    fn torque_and_slope_equal_the_separate_evaluations() {
        for eps in [1e-3, 0.0] {
            let f = paper(eps);
            let mut v = -2.0;
            while v < 2.0 {
                let q = Vector2::new(v, -v * 1e-3);
                let (t, s) = f.torque_and_slope_fast(&q);
                assert_eq!(t, f.torque_branch_free(&q), "v = {v}");
                let e = f.slope(&q);
                for i in 0..2 {
                    // Slopes up to Fs/ε = 3500: the factor 2q̇/vs² formed another way and
                    // the products differ by a few ulp of the largest term, 16 ulp of 3500.
                    assert!(
                        (s[i] - e[i]).abs() <= 16.0 * f64::EPSILON * e[i].abs().max(1.0),
                        "ε = {eps}, v = {v}: {s} vs {e}"
                    );
                }
                v += 1.37e-5;
            }
        }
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
