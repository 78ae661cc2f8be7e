//! The loop inertia of the continuous closed loop.

use crate::interaction::AttachedInertia;
use teleop_core::{CartesianArm, Gains, Matrix, Vector};

/// The loop's acceleration matrix of the continuous closed loop (the "loop inertia"):
///
/// ```text
/// E = [[M̂xm⁻¹ Mxm + Cmf Ih,  −α I + Cmf Ie],
///      [−α I + Csf Ih,        M̂xs⁻¹ Mxs + Csf Ie]]
/// ```
///
/// with `Mx` the true and `M̂x` the nominal Cartesian inertias, `Ih = diag(mh, mh, Jh)`,
/// `Ie = diag(me, me, Je)` (the hand's and environment's point masses on `x, y`, their
/// rotational inertias on `φ`, [`crate::interaction::AttachedInertia`]) and
/// `α = 1` with the acceleration terms of `C1`, `C4`, else 0. From (1)–(5) with
/// `fh = fh⁰ − Ih x''m`, `fe = fe⁰ + Ie x''s`, the two laws premultiplied by `M̂x⁻¹`
/// give `E (x''m, x''s) = r(x, x', d, d̂)`, where `r` holds the damping
/// `D = [[Kmv + Cmf Bh, −Kmv + Cmf Be], [−Ksv + Csf Bh, Ksv + Csf Be]]` on the velocities.
/// The fast motion is `E v' = −D v`: an eigenvalue of `E` with a negative real part makes
/// it grow at about `‖D‖/|λ|` (the three-link divergence). With exact nominal models and
/// `α = 1` and `Jh = Je = 0`, `E` is singular along `φ` (the common rotation of both tips
/// has no inertia in the loop), so the nominal wrist errors decide the sign of the small
/// eigenvalue; a rotational inertia adds `Cmf Jh + Csf Je` there. Two links:
/// `Cmf mh = 11.6` keeps it far from zero.
pub fn loop_inertia<const N: usize, A: CartesianArm<N>>(
    true_arms: [&A; 2],
    nominal: [&A; 2],
    q: [&Vector<N>; 2],
    gains: &Gains<N>,
    acceleration_terms: bool,
    attached: (AttachedInertia, AttachedInertia),
) -> Result<nalgebra::DMatrix<f64>, teleop_core::ArmError> {
    let z = Vector::<N>::zeros();
    // M̂x⁻¹ Mx of one side.
    let ratio = |i: usize| -> Result<Matrix<N>, teleop_core::ArmError> {
        let t = true_arms[i].cartesian(q[i], &z)?;
        let n = nominal[i].cartesian(q[i], &z)?;
        Ok(n.mx_inv * t.mx)
    };
    let (rm, rs) = (ratio(0)?, ratio(1)?);
    let (ih, ie) = (attached.0.matrix::<N>(), attached.1.matrix::<N>());
    let alpha = if acceleration_terms { 1.0 } else { 0.0 };
    let eye = Matrix::<N>::identity();
    let blocks = [
        [rm + gains.cmf * ih, -eye * alpha + gains.cmf * ie],
        [-eye * alpha + gains.csf * ih, rs + gains.csf * ie],
    ];
    Ok(nalgebra::DMatrix::from_fn(2 * N, 2 * N, |i, j| {
        blocks[i / N][j / N][(i % N, j % N)]
    }))
}

/// The smallest real part among the eigenvalues of [`loop_inertia`]; NaN if they cannot be
/// computed (a non-finite entry, or no convergence in 10,000 QR sweeps): nalgebra's plain
/// `complex_eigenvalues` iterates without end on a matrix holding a NaN.
pub fn loop_inertia_margin(e: &nalgebra::DMatrix<f64>) -> f64 {
    if !e.iter().all(|x| x.is_finite()) {
        return f64::NAN;
    }
    nalgebra::linalg::Schur::try_new(e.clone(), f64::EPSILON, 10_000).map_or(f64::NAN, |s| {
        s.complex_eigenvalues()
            .iter()
            .map(|z| z.re)
            .fold(f64::INFINITY, f64::min)
    })
}
