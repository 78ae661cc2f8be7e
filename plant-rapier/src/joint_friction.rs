//! The Stribeck friction's slope, for the linearly implicit friction scheme.

use teleop_core::Vector;
use teleop_sim::friction::StribeckFriction;

/// `dτ_f/dq'` per joint of [`StribeckFriction::torque`] at `qd` (N·m·s/rad).
///
/// With `sgn = tanh(q'/ε)`, `s = exp(−q'²/vs²)`:
/// `τ = sgn (Fc + (Fs − Fc) s) + Fv q'`, so
/// `τ' = sgn' (Fc + (Fs − Fc) s) + sgn (Fs − Fc) s' + Fv` with `sgn' = (1 − sgn²)/ε` and
/// `s' = −2 q' s / vs²`. For `ε = 0` the sign's jump is left out (`sgn' = 0`).
pub fn friction_slope<const N: usize>(friction: &StribeckFriction<N>, qd: &Vector<N>) -> Vector<N> {
    Vector::<N>::from_fn(|i, _| {
        let j = &friction.joints[i];
        let v = qd[i];
        let (sgn, dsgn) = if friction.epsilon > 0.0 {
            let t = (v / friction.epsilon).tanh();
            (t, (1.0 - t * t) / friction.epsilon)
        } else {
            (if v == 0.0 { 0.0 } else { v.signum() }, 0.0)
        };
        let vs2 = j.stribeck_velocity * j.stribeck_velocity;
        let s = (-(v * v) / vs2).exp();
        let ds = -2.0 * v * s / vs2;
        dsgn * (j.coulomb + (j.r#static - j.coulomb) * s)
            + sgn * (j.r#static - j.coulomb) * ds
            + j.viscous
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use teleop_sim::friction::JointFriction;

    #[test]
    fn slope_matches_central_differences_of_the_torque() {
        let f = StribeckFriction {
            joints: [JointFriction::PAPER; 2],
            epsilon: 1e-3,
        };
        for v in [-0.5, -0.05, -2e-3, -1e-4, 0.0, 3e-4, 1e-3, 0.02, 0.189, 1.7] {
            let qd = Vector2::new(v, -v);
            // Central differences: truncation h²·τ'''/6 with |τ'''| ≲ 2 Fs/ε³ = 7e9 at
            // h = 1e-7 → 1e-5 (against a slope up to 3500), round-off eps·τ/h ≈ 1e-8.
            let h = 1e-7;
            let fd = (f.torque(&(qd + Vector2::repeat(h))) - f.torque(&(qd - Vector2::repeat(h))))
                / (2.0 * h);
            let s = friction_slope(&f, &qd);
            assert!(
                (s - fd).abs().max() < 1e-4 * (1.0 + fd.abs().max()),
                "{v}: {s} vs {fd}"
            );
        }
        // At rest the slope is Fs/ε + Fv = 3500.15.
        let s = friction_slope(&f, &Vector2::zeros());
        assert!((s[0] - (3.5 / 1e-3 + 0.15)).abs() < 1e-9);
    }
}
