//! Controller and observer gains, and the gains they imply for the error dynamics.
//!
//! Local PD controllers (8): `Cm = Kmv s + Kmp`, `Cs = Ksv s + Ksp`; force reflection (9):
//! `C2 = Cmf`, `C3 = Csf`; observer gains `Lm`, `Ls` and `γ` of (18)–(19).
//! The position-error dynamics (13) have the stiffness and damping (14)–(15):
//!
//! `Kv = (Cmf^-1 + Csf^-1)^-1 (Cmf^-1 Kmv + Csf^-1 Ksv)`,
//! `Kp = (Cmf^-1 + Csf^-1)^-1 (Cmf^-1 Kmp + Csf^-1 Ksp)`.
//!
//! With the paper's gains these give `Kv = 10 I`, `Kp = 20 I`; the paper prints `5 I`, `10 I`
//! (docs/src/paper/departures.md, item 3). They are always computed here, never taken from the
//! text.

use crate::arm::Matrix;
use nalgebra::Matrix2;

/// All gains of the control laws (4)–(5) with (8)–(10) and of the observers (18)–(19).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains<const N: usize> {
    /// Master local velocity gain `Kmv` of (8).
    pub kmv: Matrix<N>,
    /// Master local position gain `Kmp` of (8).
    pub kmp: Matrix<N>,
    /// Slave local velocity gain `Ksv` of (8).
    pub ksv: Matrix<N>,
    /// Slave local position gain `Ksp` of (8).
    pub ksp: Matrix<N>,
    /// Master force reflection gain `Cmf` of (9).
    pub cmf: Matrix<N>,
    /// Slave force reflection gain `Csf` of (9).
    pub csf: Matrix<N>,
    /// Master observer gain `Lm` of (18).
    pub lm: Matrix<N>,
    /// Slave observer gain `Ls` of (19).
    pub ls: Matrix<N>,
    /// Observer coupling constant `γ > 0` of (18)–(19).
    pub gamma: f64,
}

impl Gains<2> {
    /// The gains of the paper's Section IV.
    pub fn paper() -> Self {
        let i = Matrix2::identity();
        Self {
            kmv: i * 10.0,
            kmp: i * 20.0,
            ksv: i * 10.0,
            ksp: i * 20.0,
            cmf: i,
            csf: i,
            lm: i * 20.0,
            ls: i * 20.0,
            gamma: 1.0,
        }
    }
}

/// Why the derived gains do not exist.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum GainError {
    /// A matrix that (14)–(17) invert is singular.
    #[error("{0} is not invertible")]
    Singular(&'static str),
    /// A gain has a NaN or infinite entry.
    #[error("gain {0} has a non-finite entry")]
    NonFinite(&'static str),
}

/// Gains derived from [`Gains`], computed once when the controller is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DerivedGains<const N: usize> {
    /// `Kv` of (14).
    pub kv: Matrix<N>,
    /// `Kp` of (15).
    pub kp: Matrix<N>,
    /// `(Cmf^-1 + Csf^-1)^-1 Cmf^-1`, the left factor of `Ψxm` in (16).
    pub psi_m_left: Matrix<N>,
    /// `(Cmf^-1 + Csf^-1)^-1 Csf^-1`, the left factor of `Ψxs` in (17).
    pub psi_s_left: Matrix<N>,
}

impl<const N: usize> Gains<N> {
    /// Names and values of every gain matrix, in a fixed order.
    pub fn matrices(&self) -> [(&'static str, &Matrix<N>); 8] {
        [
            ("Kmv", &self.kmv),
            ("Kmp", &self.kmp),
            ("Ksv", &self.ksv),
            ("Ksp", &self.ksp),
            ("Cmf", &self.cmf),
            ("Csf", &self.csf),
            ("Lm", &self.lm),
            ("Ls", &self.ls),
        ]
    }

    /// Computes (14)–(17)'s constant factors.
    pub fn derived(&self) -> Result<DerivedGains<N>, GainError> {
        for (name, m) in self.matrices() {
            if !m.iter().all(|v| v.is_finite()) {
                return Err(GainError::NonFinite(name));
            }
        }
        if !self.gamma.is_finite() {
            return Err(GainError::NonFinite("gamma"));
        }
        let cmf_inv = self.cmf.try_inverse().ok_or(GainError::Singular("Cmf"))?;
        let csf_inv = self.csf.try_inverse().ok_or(GainError::Singular("Csf"))?;
        let sum_inv = (cmf_inv + csf_inv)
            .try_inverse()
            .ok_or(GainError::Singular("Cmf^-1 + Csf^-1"))?;
        let psi_m_left = sum_inv * cmf_inv;
        let psi_s_left = sum_inv * csf_inv;
        Ok(DerivedGains {
            kv: psi_m_left * self.kmv + psi_s_left * self.ksv,
            kp: psi_m_left * self.kmp + psi_s_left * self.ksp,
            psi_m_left,
            psi_s_left,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn paper_gains_give_kv_10_and_kp_20_not_the_printed_5_and_10() {
        // (14) with Cmf = Csf = I: Kv = (2I)^-1 (Kmv + Ksv) = (10 + 10)/2 I.
        let d = Gains::paper().derived().unwrap();
        assert_relative_eq!(d.kv, Matrix2::identity() * 10.0, epsilon = 1e-15);
        assert_relative_eq!(d.kp, Matrix2::identity() * 20.0, epsilon = 1e-15);
        assert_relative_eq!(d.psi_m_left, Matrix2::identity() * 0.5, epsilon = 1e-15);
    }

    #[test]
    fn unequal_force_gains_weight_the_two_sides() {
        // Scalar case: Kv = (kmv/cmf + ksv/csf) / (1/cmf + 1/csf).
        let mut g = Gains::paper();
        g.cmf = Matrix2::identity() * 2.0;
        g.csf = Matrix2::identity() * 0.5;
        g.kmv = Matrix2::identity() * 4.0;
        g.ksv = Matrix2::identity() * 8.0;
        let d = g.derived().unwrap();
        let expect = (4.0 / 2.0 + 8.0 / 0.5) / (1.0 / 2.0 + 1.0 / 0.5);
        assert_relative_eq!(d.kv[(0, 0)], expect, epsilon = 1e-14);
        assert_relative_eq!(d.kv[(1, 1)], expect, epsilon = 1e-14);
    }

    #[test]
    fn singular_force_gain_is_named() {
        let mut g = Gains::paper();
        g.csf = Matrix2::zeros();
        assert_eq!(g.derived(), Err(GainError::Singular("Csf")));
        let mut g = Gains::paper();
        g.csf = -g.cmf;
        assert_eq!(g.derived(), Err(GainError::Singular("Cmf^-1 + Csf^-1")));
        let mut g = Gains::paper();
        g.lm[(0, 1)] = f64::NAN;
        assert_eq!(g.derived(), Err(GainError::NonFinite("Lm")));
    }
}
