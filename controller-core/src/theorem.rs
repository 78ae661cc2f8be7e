//! The sufficient conditions of Theorems 1 and 2 and the rate bound of Remark 4.
//!
//! Theorem 1 (global asymptotic stability of disturbance, position and force tracking):
//! 1. `Lm = Lmᵀ > 0`, `Ls = Lsᵀ > 0`;
//! 2. `Kv` of (14) exists, is symmetric positive definite and `Kv > γ I`;
//! 3. `Kp` of (15) exists and is symmetric positive definite;
//! 4. the disturbances vary slowly compared with the observers (an assumption on the plant,
//!    not a property of the gains: reported, never checked).
//!
//! Theorem 2 (exponential convergence) adds `γ ≤ sqrt(λmax(Kp + γ Kv))`. Remark 4 bounds the
//! rate from below by `κ2/κ1` with `κ1 = max{1, λmax(Kp + γ Kv)}` and
//! `κ2 = min{λmin(Kv − γ I), γ λmin(Kp), λmin(Lm), λmin(Ls)}`. With the paper's gains this is
//! `9/30 = 0.3`; the paper prints `4/15` from its misprinted `Kv`, `Kp`
//! (docs/src/paper/departures.md, item 3).

use crate::arm::{Matrix, Vector};
use crate::gains::{DerivedGains, Gains};
use serde::Serialize;

/// Relative tolerance for calling a gain matrix symmetric.
pub const SYMMETRY_TOLERANCE: f64 = 1e-12;

/// One checked condition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Condition {
    /// Short identifier, e.g. `"T1.2"`.
    pub id: &'static str,
    /// The condition as stated.
    pub statement: &'static str,
    /// The quantity compared, e.g. `λmin(Kv) − γ`; `None` where it does not exist.
    pub margin: Option<f64>,
    /// What `margin` is.
    pub margin_of: &'static str,
    /// Whether the condition holds.
    pub holds: bool,
}

/// All conditions and derived quantities, computed from the gains (allocation-free).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TheoremReport<const N: usize> {
    /// Conditions 1–3 of Theorem 1, `γ > 0`, and Theorem 2's extra condition.
    pub conditions: [Condition; 6],
    /// Condition 4 of Theorem 1, an assumption about the disturbances that gains cannot show.
    pub assumption: &'static str,
    /// `Kv` of (14); `None` if it does not exist.
    pub kv: Option<Matrix<N>>,
    /// `Kp` of (15); `None` if it does not exist.
    pub kp: Option<Matrix<N>>,
    /// `κ1 = max{1, λmax(Kp + γ Kv)}`.
    pub kappa1: Option<f64>,
    /// `κ2 = min{λmin(Kv − γI), γ λmin(Kp), λmin(Lm), λmin(Ls)}`.
    pub kappa2: Option<f64>,
    /// `κ2 / κ1`, the minimum exponential rate of Remark 4 (1/s).
    pub rate_bound: Option<f64>,
}

impl<const N: usize> TheoremReport<N> {
    /// Evaluates every condition for `gains`.
    pub fn new(gains: &Gains<N>) -> Self {
        let derived = gains.derived().ok();
        let gamma = gains.gamma;
        let sym = |m: &Matrix<N>| is_symmetric(m);
        let lm_min = sym_eig_min(&gains.lm);
        let ls_min = sym_eig_min(&gains.ls);
        let kv = derived.map(|d: DerivedGains<N>| d.kv);
        let kp = derived.map(|d| d.kp);
        let kv_min = kv.map(|m| sym_eig_min(&m));
        let kp_min = kp.map(|m| sym_eig_min(&m));
        let kv_sym = kv.is_some_and(|m| sym(&m));
        let kp_sym = kp.is_some_and(|m| sym(&m));
        let combo_max = match (kv, kp) {
            (Some(kv), Some(kp)) => Some(sym_eig_max(&(kp + kv * gamma))),
            _ => None,
        };
        let t2_margin = combo_max.map(|l| l.max(0.0).sqrt() - gamma);
        let conditions = [
            Condition {
                id: "T1.1m",
                statement: "Lm is symmetric positive definite",
                margin: Some(lm_min),
                margin_of: "λmin(Lm)",
                holds: sym(&gains.lm) && lm_min > 0.0,
            },
            Condition {
                id: "T1.1s",
                statement: "Ls is symmetric positive definite",
                margin: Some(ls_min),
                margin_of: "λmin(Ls)",
                holds: sym(&gains.ls) && ls_min > 0.0,
            },
            Condition {
                id: "T1.2",
                statement: "Kv of (14) exists, is symmetric and Kv > γ I",
                margin: kv_min.map(|l| l - gamma),
                margin_of: "λmin(Kv) − γ",
                holds: kv_sym && kv_min.is_some_and(|l| l - gamma > 0.0),
            },
            Condition {
                id: "T1.3",
                statement: "Kp of (15) exists and is symmetric positive definite",
                margin: kp_min,
                margin_of: "λmin(Kp)",
                holds: kp_sym && kp_min.is_some_and(|l| l > 0.0),
            },
            Condition {
                id: "gamma",
                statement: "γ is a positive constant",
                margin: Some(gamma),
                margin_of: "γ",
                holds: gamma.is_finite() && gamma > 0.0,
            },
            Condition {
                id: "T2",
                statement: "γ ≤ sqrt(λmax(Kp + γ Kv))",
                margin: t2_margin,
                margin_of: "sqrt(λmax(Kp + γ Kv)) − γ",
                holds: t2_margin.is_some_and(|m| m >= 0.0),
            },
        ];
        let kappa1 = combo_max.map(|l| l.max(1.0));
        let kappa2 = match (kv_min, kp_min) {
            (Some(kv_min), Some(kp_min)) => {
                Some((kv_min - gamma).min(gamma * kp_min).min(lm_min).min(ls_min))
            }
            _ => None,
        };
        let rate_bound = match (kappa1, kappa2) {
            (Some(k1), Some(k2)) => Some(k2 / k1),
            _ => None,
        };
        Self {
            conditions,
            assumption: "T1.4: the disturbances vary slowly compared with the observer error \
                         dynamics (not checkable from the gains)",
            kv,
            kp,
            kappa1,
            kappa2,
            rate_bound,
        }
    }

    /// True when every checkable condition of Theorems 1 and 2 holds.
    pub fn all_hold(&self) -> bool {
        self.conditions.iter().all(|c| c.holds)
    }

    /// The first condition that fails, if any.
    pub fn first_failure(&self) -> Option<&Condition> {
        self.conditions.iter().find(|c| !c.holds)
    }
}

/// Serialises a matrix as a list of rows.
struct Rows<'a, const N: usize>(&'a Matrix<N>);

impl<const N: usize> Serialize for Rows<'_, N> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq((0..N).map(|i| Row(self.0, i)))
    }
}

struct Row<'a, const N: usize>(&'a Matrix<N>, usize);

impl<const N: usize> Serialize for Row<'_, N> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq((0..N).map(|j| self.0[(self.1, j)]))
    }
}

impl<const N: usize> Serialize for TheoremReport<N> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("TheoremReport", 8)?;
        st.serialize_field("all_hold", &self.all_hold())?;
        st.serialize_field("conditions", &self.conditions)?;
        st.serialize_field("assumption", self.assumption)?;
        st.serialize_field("Kv", &self.kv.as_ref().map(Rows))?;
        st.serialize_field("Kp", &self.kp.as_ref().map(Rows))?;
        st.serialize_field("kappa1", &self.kappa1)?;
        st.serialize_field("kappa2", &self.kappa2)?;
        st.serialize_field("rate_bound", &self.rate_bound)?;
        st.end()
    }
}

impl<const N: usize> std::fmt::Display for TheoremReport<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for c in &self.conditions {
            write!(
                f,
                "{:6} {:4} {} ({} = ",
                c.id,
                if c.holds { "ok" } else { "FAIL" },
                c.statement,
                c.margin_of,
            )?;
            match c.margin {
                Some(m) => writeln!(f, "{m:.6})")?,
                None => writeln!(f, "does not exist)")?,
            }
        }
        let opt = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.6}"));
        writeln!(f, "       note {}", self.assumption)?;
        write!(
            f,
            "κ1 = {}, κ2 = {}, κ2/κ1 = {} 1/s",
            opt(self.kappa1),
            opt(self.kappa2),
            opt(self.rate_bound)
        )
    }
}

/// `‖A − Aᵀ‖max ≤ tol · max(1, ‖A‖max)`.
pub fn is_symmetric<const N: usize>(m: &Matrix<N>) -> bool {
    (m - m.transpose()).abs().max() <= SYMMETRY_TOLERANCE * m.abs().max().max(1.0)
}

/// Smallest eigenvalue of the symmetric part of `m`.
pub fn sym_eig_min<const N: usize>(m: &Matrix<N>) -> f64 {
    symmetric_eigenvalues(&((m + m.transpose()) * 0.5)).min()
}

/// Largest eigenvalue of the symmetric part of `m`.
pub fn sym_eig_max<const N: usize>(m: &Matrix<N>) -> f64 {
    symmetric_eigenvalues(&((m + m.transpose()) * 0.5)).max()
}

/// Eigenvalues of a symmetric matrix by cyclic Jacobi rotations (any `N`, no allocation).
///
/// `nalgebra`'s symmetric eigen-solver needs type-level dimensions; Jacobi converges
/// quadratically and 64 sweeps bound the time far beyond what `N ≤ 6` needs.
pub fn symmetric_eigenvalues<const N: usize>(m: &Matrix<N>) -> Vector<N> {
    let mut a = *m;
    for _ in 0..64 {
        let mut off = 0.0;
        for p in 0..N {
            for q in (p + 1)..N {
                off += a[(p, q)] * a[(p, q)];
            }
        }
        if off <= f64::EPSILON * f64::EPSILON * (a.norm_squared() + f64::MIN_POSITIVE) {
            break;
        }
        for p in 0..N {
            for q in (p + 1)..N {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                // Rotation angle that annihilates a[p][q] (Golub & Van Loan, Alg. 8.4.1).
                let tau = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
                let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
                let t = if tau == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = t * c;
                for k in 0..N {
                    let akp = a[(k, p)];
                    let akq = a[(k, q)];
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..N {
                    let apk = a[(p, k)];
                    let aqk = a[(q, k)];
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
            }
        }
    }
    a.diagonal()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Matrix2;

    #[test]
    fn paper_gains_satisfy_both_theorems_with_rate_bound_0_3() {
        let r = TheoremReport::new(&Gains::paper());
        assert!(r.all_hold(), "{r}");
        // κ1 = max(1, 20 + 1·10) = 30; κ2 = min(10 − 1, 1·20, 20, 20) = 9
        // (docs/src/paper/departures.md, item 3).
        assert_relative_eq!(r.kappa1.unwrap(), 30.0, epsilon = 1e-12);
        assert_relative_eq!(r.kappa2.unwrap(), 9.0, epsilon = 1e-12);
        assert_relative_eq!(r.rate_bound.unwrap(), 0.3, epsilon = 1e-12);
        assert_eq!(r.kv.unwrap(), Matrix2::identity() * 10.0);
    }

    #[test]
    fn jacobi_eigenvalues_match_nalgebra_and_the_characteristic_polynomial() {
        let m = Matrix2::new(20.0, 3.0, 3.0, 7.0);
        // λ = (a + d)/2 ± sqrt(((a − d)/2)² + b²)
        let (mid, rad) = (13.5, (6.5f64 * 6.5 + 9.0).sqrt());
        let ev = symmetric_eigenvalues(&m);
        assert_relative_eq!(ev.min(), mid - rad, epsilon = 1e-13);
        assert_relative_eq!(ev.max(), mid + rad, epsilon = 1e-13);
        let m3 = nalgebra::Matrix3::new(4.0, 1.0, -2.0, 1.0, 2.0, 0.5, -2.0, 0.5, 3.0);
        let mut a: Vec<f64> = symmetric_eigenvalues(&m3).iter().copied().collect();
        let mut b: Vec<f64> = m3.symmetric_eigenvalues().iter().copied().collect();
        a.sort_by(f64::total_cmp);
        b.sort_by(f64::total_cmp);
        for (x, y) in a.iter().zip(&b) {
            assert_relative_eq!(x, y, epsilon = 1e-13);
        }
    }

    #[test]
    fn kv_not_above_gamma_fails_t1_2() {
        let mut g = Gains::paper();
        g.gamma = 12.0; // Kv = 10 I < 12 I
        let r = TheoremReport::new(&g);
        let f = r.first_failure().unwrap();
        assert_eq!(f.id, "T1.2");
        assert_relative_eq!(f.margin.unwrap(), -2.0, epsilon = 1e-12);
    }

    #[test]
    fn non_symmetric_observer_gain_fails_t1_1() {
        let mut g = Gains::paper();
        g.ls = Matrix2::new(20.0, 1.0, 0.0, 20.0);
        let r = TheoremReport::new(&g);
        assert_eq!(r.first_failure().unwrap().id, "T1.1s");
    }

    #[test]
    fn theorem2_margin_follows_its_formula_and_fails_for_large_gamma() {
        // T1.2 and T1.3 imply T2: λmax(Kp + γKv) > γ λmin(Kv) > γ². So T2 can only fail
        // together with T1.2, e.g. γ = 50 with Kv = 10 I, Kp = 20 I: sqrt(20 + 500) < 50.
        let mut g = Gains::paper();
        g.gamma = 9.0;
        let r = TheoremReport::new(&g);
        let t2 = r.conditions.iter().find(|c| c.id == "T2").unwrap();
        assert_relative_eq!(
            t2.margin.unwrap(),
            (20.0f64 + 90.0).sqrt() - 9.0,
            epsilon = 1e-12
        );
        assert!(t2.holds);
        g.gamma = 50.0;
        let r = TheoremReport::new(&g);
        let t2 = r.conditions.iter().find(|c| c.id == "T2").unwrap();
        assert_relative_eq!(t2.margin.unwrap(), 520.0f64.sqrt() - 50.0, epsilon = 1e-12);
        assert!(!t2.holds);
    }

    #[test]
    fn missing_kv_is_reported_not_nan() {
        let mut g = Gains::paper();
        g.csf = -g.cmf;
        let r = TheoremReport::new(&g);
        assert_eq!(r.first_failure().unwrap().id, "T1.2");
        assert!(r.kv.is_none() && r.rate_bound.is_none());
        assert!(
            r.conditions
                .iter()
                .all(|c| c.margin.is_none_or(|m| m.is_finite()))
        );
    }
}
