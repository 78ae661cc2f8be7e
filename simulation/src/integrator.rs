//! Plant integrators: classic RK4 and a stiff-capable Rosenbrock–W method (ROS34PW2).
//!
//! ## Why a W-method
//!
//! The stiffness of the plant is one term: the regularised Stribeck friction
//! `Fs tanh(q'/ε)` has the slope `Fs/ε = 3500 N·m·s/rad` at rest (paper, ε = 1e-3 rad/s), so
//! the joint-velocity eigenvalue `−(Fs/ε) λ(A⁻¹)` reaches ≈ −1.6e4 1/s for the slave. RK4
//! (stability interval 2.79 on the negative real axis) must then step at ≤ 1.7e-4 s, and at
//! 1e-4 s it spends almost all its work resolving a transient that is over in 60 µs. Everything
//! else (arm and hand dynamics, observers, filters) is slow on a 1 ms scale.
//!
//! A linearly implicit method needs a Jacobian only for that stiff term, which is cheap and
//! exact: the friction slope per joint (a diagonal, [`crate::friction::StribeckFriction::slope`])
//! mapped through the (closed-loop) inverse inertia. A classical Rosenbrock method would lose
//! its order with such a partial Jacobian; a **W-method** keeps its order for *any* matrix `W`
//! in place of the Jacobian (Steihaug & Wolfbrandt 1979), so the partial Jacobian costs accuracy
//! constants only, and stability comes from `W` being right in the stiff directions.
//! ROS34PW2 (Rang & Angermann, BIT 45 (2005) 761–787) is such a method: 4 stages, order 3 (as a
//! W-method), an embedded order-2 solution, L-stable (`R(∞) = 0`, so the friction's stick
//! transient is damped in one step, not reflected as RK4's or trapezoidal oscillation), and
//! stiffly accurate. One linear solve per step shares the factorisation of `I − γ h W` over the
//! four stages; `W` has the block form of a mechanical system ([`MechanicalJacobian`]), so that
//! solve is an `N × N` inverse (`N` = 2 for one arm, 4 for the closed loop).
//!
//! The steps are error-controlled ([`ros34pw2_advance`], embedded order-2 estimate) inside
//! each interval of the scenario's `simulation.step` (1 ms in the project's fast scenarios, one
//! interval per controller period), landing on its end exactly: the output grid stays exact,
//! and a run is deterministic (the step sequence depends on the state only). On the paper
//! scenarios it takes about one step per millisecond after the initial transient, a few more
//! around the stick–slip transitions of the friction.
//!
//! ## The scheme
//!
//! For `y' = f(t, y)` and an approximation `W ≈ ∂f/∂y`, with stage values
//! `Yᵢ = y + Σ_{j<i} αᵢⱼ kⱼ`:
//!
//! `(I − γ h W) kᵢ = h f(t + αᵢ h, Yᵢ) + h W Σ_{j<i} γᵢⱼ kⱼ`,  `y₁ = y + Σ bᵢ kᵢ`.
//!
//! The time derivative `∂f/∂t` of the non-autonomous form is approximated by zero, which a
//! W-method allows (it is part of the Jacobian of the autonomised system).

use nalgebra::{SMatrix, SVector};

/// Which integrator advances the analytic plant (and the continuous closed loop).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Integrator {
    /// Classic fourth-order Runge–Kutta (explicit), fixed step: needs steps ≤ 1.7e-4 s with
    /// the paper's friction regularisation.
    #[default]
    Rk4,
    /// The ROS34PW2 Rosenbrock–W method with the friction (and interaction) Jacobian: stable
    /// at any step, third order, with error-controlled steps inside every scenario step.
    Rosenbrock {
        /// Local error tolerance: absolute on joint angles (rad), scaled for the other states
        /// (see [`crate::arm_site::site_tolerances`]).
        tolerance: f64,
    },
}

impl Integrator {
    /// Whether this is the W-method.
    pub fn is_rosenbrock(&self) -> bool {
        matches!(self, Self::Rosenbrock { .. })
    }
}

/// The ROS34PW2 coefficients (Rang & Angermann 2005, Table 4.1 of the paper; `α`, `γ` in the
/// Hairer–Wanner form of the scheme in the module docs).
// The published digits are kept verbatim (some beyond f64 precision).
#[allow(clippy::excessive_precision)]
pub mod ros34pw2 {
    /// Diagonal `γ`.
    pub const GAMMA: f64 = 4.358_665_215_084_590e-1;
    /// `αᵢⱼ` (strictly lower triangular), row `i`.
    pub const ALPHA: [[f64; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [8.717_330_430_169_180_1e-1, 0.0, 0.0],
        [8.445_706_001_536_942_3e-1, -1.129_906_423_648_418_5e-1, 0.0],
        [0.0, 0.0, 1.0],
    ];
    /// `γᵢⱼ` below the diagonal, row `i`.
    pub const GAMMA_LOWER: [[f64; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [-8.717_330_430_169_180_1e-1, 0.0, 0.0],
        [-9.033_805_701_304_408_2e-1, 5.418_067_238_809_532_6e-2, 0.0],
        [
            2.421_238_070_609_534_6e-1,
            -1.223_250_583_904_514_7,
            5.452_602_553_351_021_4e-1,
        ],
    ];
    /// Weights `bᵢ` of the order-3 solution.
    pub const B: [f64; 4] = [
        2.421_238_070_609_534_6e-1,
        -1.223_250_583_904_514_7,
        1.545_260_255_335_102_0,
        4.358_665_215_084_590e-1,
    ];
    /// Weights `b̂ᵢ` of the embedded order-2 solution.
    pub const B_HAT: [f64; 4] = [
        3.781_090_314_581_936_9e-1,
        -9.604_229_221_242_317_8e-2,
        0.5,
        2.179_332_607_542_295e-1,
    ];
    /// Stage times `αᵢ = Σⱼ αᵢⱼ`.
    pub const C: [f64; 4] = [
        0.0,
        ALPHA[1][0],
        ALPHA[2][0] + ALPHA[2][1],
        ALPHA[3][0] + ALPHA[3][1] + ALPHA[3][2],
    ];
}

/// An approximation `W` of the Jacobian `∂f/∂y`, with the shifted solve the W-method needs.
pub trait JacobianApproximation<const D: usize> {
    /// `(I − c W)` factored for repeated solves.
    type Factored: ShiftedSolve<D>;
    /// `W v`.
    fn apply(&self, v: &SVector<f64, D>) -> SVector<f64, D>;
    /// Factors `I − c W`; `None` if it is singular.
    fn factor(&self, c: f64) -> Option<Self::Factored>;
}

/// A factored `I − c W`.
pub trait ShiftedSolve<const D: usize> {
    /// Solves `(I − c W) x = r`.
    fn solve(&self, r: &SVector<f64, D>) -> SVector<f64, D>;
}

/// An ODE `y' = f(t, y)` of dimension `D` with a Jacobian approximation.
pub trait StiffSystem<const D: usize> {
    /// The Jacobian approximation.
    type Jacobian: JacobianApproximation<D>;
    /// Why an evaluation failed (singular pose, non-finite state).
    type Error;
    /// `f(t, y)`.
    fn rate(&mut self, t: f64, y: &SVector<f64, D>) -> Result<SVector<f64, D>, Self::Error>;
    /// `W ≈ ∂f/∂y` at `(t, y)`.
    fn jacobian(&mut self, t: f64, y: &SVector<f64, D>) -> Result<Self::Jacobian, Self::Error>;
    /// `f(t, y)` and `W` together (systems that share work between them override this).
    #[allow(clippy::type_complexity)]
    fn rate_and_jacobian(
        &mut self,
        t: f64,
        y: &SVector<f64, D>,
    ) -> Result<(SVector<f64, D>, Self::Jacobian), Self::Error> {
        Ok((self.rate(t, y)?, self.jacobian(t, y)?))
    }
}

/// Step-size control of [`ros34pw2_advance`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepControl {
    /// Absolute tolerance per component: a step is accepted when every component of the
    /// embedded error estimate is below `absolute[i] + relative · |yᵢ|`.
    pub relative: f64,
    /// Smallest step tried before giving up (s).
    pub min_step: f64,
}

/// What [`ros34pw2_advance`] did over one interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Advance<const D: usize> {
    /// The state at the interval's end.
    pub y: SVector<f64, D>,
    /// The step size to try first on the next interval.
    pub next_step: f64,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
}

/// Integrates from `(t0, y0)` (with `f0 = f(t0, y0)` and `w0` its Jacobian approximation) to
/// `t1` with error-controlled ROS34PW2 steps, starting with step `h`.
///
/// The local error is estimated by the embedded order-2 solution; a step is accepted when
/// `max_i |errᵢ| / (absoluteᵢ + relative |yᵢ|) ≤ 1`, and the next step is
/// `h · min(4, max(0.2, 0.9 err^{−1/3}))` (the estimate is `O(h³)`). Steps are clipped to land
/// on `t1` exactly; the unclipped proposal is returned for the next interval. The system is
/// evaluated at every accepted point inside the interval, not at `t1`.
#[allow(clippy::too_many_arguments)]
pub fn ros34pw2_advance<const D: usize, S: StiffSystem<D>>(
    system: &mut S,
    t0: f64,
    t1: f64,
    y0: &SVector<f64, D>,
    f0: &SVector<f64, D>,
    w0: &S::Jacobian,
    h: f64,
    absolute: &SVector<f64, D>,
    control: &StepControl,
) -> Result<Advance<D>, StepError<S::Error>> {
    let mut t = t0;
    let mut y = *y0;
    let mut f = *f0;
    let mut owned_w: Option<S::Jacobian> = None;
    let mut h = h.max(control.min_step);
    let (mut steps, mut rejected) = (0, 0);
    // The last step ends exactly at t1 (no sliver steps below 1e-9 of the interval).
    let slack = 1e-9 * (t1 - t0);
    loop {
        let remaining = t1 - t;
        let last = h >= remaining - slack;
        let hs = if last { remaining } else { h };
        let w = owned_w.as_ref().unwrap_or(w0);
        let step = match ros34pw2_step(system, t, &y, &f, w, hs) {
            Ok(s) => Some(s),
            // A stage outside the model's domain (e.g. a singular pose): try a smaller step.
            Err(StepError::System(e)) if hs <= control.min_step => {
                return Err(StepError::System(e));
            }
            Err(_) => None,
        };
        let err = step.as_ref().map_or(f64::INFINITY, |s| {
            (0..D)
                .map(|i| s.error[i].abs() / (absolute[i] + control.relative * s.y[i].abs()))
                .fold(0.0, f64::max)
        });
        let err = if err.is_finite() { err } else { f64::INFINITY };
        // 0.9 err^{−1/3} ≥ 4 below err = (0.9/4)³: skip the cube root on easy steps.
        let factor = if err <= 0.011_390_625 {
            4.0
        } else {
            (0.9 / cube_root(err)).clamp(0.2, 4.0)
        };
        if err <= 1.0 {
            let s = step.expect("an accepted step exists");
            steps += 1;
            let proposal = h * factor;
            if last {
                return Ok(Advance {
                    y: s.y,
                    next_step: if hs < h {
                        h * factor.min(1.0)
                    } else {
                        proposal
                    },
                    steps,
                    rejected,
                });
            }
            t += hs;
            y = s.y;
            let (fi, wi) = system.rate_and_jacobian(t, &y).map_err(StepError::System)?;
            f = fi;
            owned_w = Some(wi);
            h = proposal;
        } else {
            rejected += 1;
            if hs <= control.min_step {
                return Err(StepError::StepSizeUnderflow { time: t, step: hs });
            }
            h = (hs * factor).max(control.min_step);
        }
    }
}

/// `x^{1/3}` to a few ulp for the step-size factor: a first guess from the bits (the
/// exponent divided by 3; relative error below 4 %) and four Newton steps on `y³ = x`, whose
/// relative error squares each time (4e-2, 2e-3, 3e-6, 1e-11, 1e-22). A fifth of the
/// instructions of `f64::cbrt` (compiler-builtins' correctly rounded one), which took 2 % of
/// a sampled run. Zero, negative and non-finite `x` go to `f64::cbrt`.
#[inline]
fn cube_root(x: f64) -> f64 {
    if !(x.is_finite() && x >= f64::MIN_POSITIVE) {
        return x.cbrt();
    }
    // Kahan's constant: (1023 − 1023/3) << 52, adjusted for the mantissa's mean error.
    let mut y = f64::from_bits(x.to_bits() / 3 + 0x2A9F_7625_3119_D328);
    for _ in 0..4 {
        y -= (y - x / (y * y)) * (1.0 / 3.0);
    }
    y
}

/// One ROS34PW2 step from `(t, y)` with `f0 = f(t, y)` and `w ≈ ∂f/∂y(t, y)` already known.
///
/// Returns `y(t + h)` (order 3) and the difference to the embedded order-2 solution (an
/// estimate of the local error), or `None` in the error slot's place when `I − γ h W` is
/// singular (then the second field is `Err(None)`).
pub fn ros34pw2_step<const D: usize, S: StiffSystem<D>>(
    system: &mut S,
    t: f64,
    y: &SVector<f64, D>,
    f0: &SVector<f64, D>,
    w: &S::Jacobian,
    h: f64,
) -> Result<WStep<D>, StepError<S::Error>> {
    use ros34pw2::{ALPHA, B, B_HAT, C, GAMMA, GAMMA_LOWER};
    let lu = w.factor(GAMMA * h).ok_or(StepError::Singular)?;
    // The stages written out: the first needs no `W Σ γᵢⱼ kⱼ` (an empty sum), and the last
    // stage point is `y + k₃` (`α₄ = (0, 0, 1)`, stiffly accurate). The sums run in the
    // order of the general form, so the bits are those of the loop over the tableau.
    let mut rate =
        |i: usize, yi: &SVector<f64, D>| system.rate(t + C[i] * h, yi).map_err(StepError::System);
    let k0 = lu.solve(&(f0 * h));
    let f1 = rate(1, &(y + k0 * ALPHA[1][0]))?;
    let k1 = lu.solve(&((f1 + w.apply(&(k0 * GAMMA_LOWER[1][0]))) * h));
    let f2 = rate(2, &(y + k0 * ALPHA[2][0] + k1 * ALPHA[2][1]))?;
    let g2 = k0 * GAMMA_LOWER[2][0] + k1 * GAMMA_LOWER[2][1];
    let k2 = lu.solve(&((f2 + w.apply(&g2)) * h));
    debug_assert!(ALPHA[3] == [0.0, 0.0, 1.0]);
    let f3 = rate(3, &(y + k2))?;
    let g3 = k0 * GAMMA_LOWER[3][0] + k1 * GAMMA_LOWER[3][1] + k2 * GAMMA_LOWER[3][2];
    let k3 = lu.solve(&((f3 + w.apply(&g3)) * h));
    let k = [k0, k1, k2, k3];
    let mut next = *y;
    let mut err = SVector::<f64, D>::zeros();
    for i in 0..4 {
        next += k[i] * B[i];
        err += k[i] * (B[i] - B_HAT[i]);
    }
    Ok(WStep {
        y: next,
        error: err,
    })
}

/// The result of one W-method step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WStep<const D: usize> {
    /// The order-3 solution at `t + h`.
    pub y: SVector<f64, D>,
    /// Order-3 minus embedded order-2 solution (local error estimate).
    pub error: SVector<f64, D>,
}

/// Why a W-method step failed.
#[derive(Debug, Clone, PartialEq)]
pub enum StepError<E> {
    /// `I − γ h W` is singular.
    Singular,
    /// The system could not be evaluated at a stage.
    System(E),
    /// The error control rejected a step at the smallest allowed size.
    StepSizeUnderflow {
        /// Where (s).
        time: f64,
        /// The rejected step (s).
        step: f64,
    },
}

/// The Jacobian approximation of a mechanical system with `N` positions `p` and `N`
/// velocities `v` stored first (`y = [p, v, z]`, `z` the remaining `D − 2N` states):
///
/// `W = [[0, I, 0], [Wvp, Wvv, 0], [0, 0, 0]]`, i.e. `p' = v` exactly, the accelerations'
/// dependence on positions and velocities by `Wvp`, `Wvv`, and the other states treated as
/// non-stiff. `(I − c W) x = r` then reduces to one `N × N` solve:
/// `(I − c Wvv − c² Wvp) xv = rv + c Wvp rp`, `xp = rp + c xv`, `xz = rz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MechanicalJacobian<const N: usize> {
    /// `∂v'/∂p`.
    pub wvp: SMatrix<f64, N, N>,
    /// `∂v'/∂v`.
    pub wvv: SMatrix<f64, N, N>,
}

/// [`MechanicalJacobian`] factored for a shift `c`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MechanicalFactored<const N: usize> {
    c: f64,
    wvp: SMatrix<f64, N, N>,
    inv: SMatrix<f64, N, N>,
}

impl<const N: usize> MechanicalJacobian<N> {
    fn split<const D: usize>(v: &SVector<f64, D>) -> (SVector<f64, N>, SVector<f64, N>) {
        debug_assert!(
            D >= 2 * N,
            "state of dimension {D} holds {N} positions and velocities"
        );
        (
            v.fixed_rows::<N>(0).into_owned(),
            v.fixed_rows::<N>(N).into_owned(),
        )
    }
}

impl<const N: usize, const D: usize> JacobianApproximation<D> for MechanicalJacobian<N> {
    type Factored = MechanicalFactored<N>;

    fn apply(&self, v: &SVector<f64, D>) -> SVector<f64, D> {
        let (p, vel) = Self::split(v);
        let mut out = SVector::<f64, D>::zeros();
        out.fixed_rows_mut::<N>(0).copy_from(&vel);
        out.fixed_rows_mut::<N>(N)
            .copy_from(&(self.wvp * p + self.wvv * vel));
        out
    }

    fn factor(&self, c: f64) -> Option<MechanicalFactored<N>> {
        let m = SMatrix::<f64, N, N>::identity() - self.wvv * c - self.wvp * (c * c);
        let inv = m.try_inverse()?;
        inv.iter()
            .all(|x| x.is_finite())
            .then_some(MechanicalFactored {
                c,
                wvp: self.wvp,
                inv,
            })
    }
}

impl<const N: usize, const D: usize> ShiftedSolve<D> for MechanicalFactored<N> {
    fn solve(&self, r: &SVector<f64, D>) -> SVector<f64, D> {
        let (rp, rv) = MechanicalJacobian::<N>::split(r);
        let xv = self.inv * (rv + self.wvp * rp * self.c);
        let xp = rp + xv * self.c;
        let mut out = *r;
        out.fixed_rows_mut::<N>(0).copy_from(&xp);
        out.fixed_rows_mut::<N>(N).copy_from(&xv);
        out
    }
}

/// A dense Jacobian approximation (for tests and small systems without structure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DenseJacobian<const D: usize>(pub SMatrix<f64, D, D>);

/// [`DenseJacobian`] factored: the inverse of `I − c W`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DenseFactored<const D: usize>(SMatrix<f64, D, D>);

impl<const D: usize> JacobianApproximation<D> for DenseJacobian<D> {
    type Factored = DenseFactored<D>;

    fn apply(&self, v: &SVector<f64, D>) -> SVector<f64, D> {
        self.0 * v
    }

    fn factor(&self, c: f64) -> Option<DenseFactored<D>> {
        (SMatrix::<f64, D, D>::identity() - self.0 * c)
            .try_inverse()
            .map(DenseFactored)
    }
}

impl<const D: usize> ShiftedSolve<D> for DenseFactored<D> {
    fn solve(&self, r: &SVector<f64, D>) -> SVector<f64, D> {
        self.0 * r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector1, Vector2};

    /// The tableau satisfies the W-method order conditions up to order 3 for any `W`, and the
    /// embedded solution those up to order 2. Derived by expanding the stages in powers of `h`
    /// with `W` and `∂f/∂y` kept apart (every elementary differential with a `W` must have a
    /// zero coefficient). With `αᵢ = Σⱼ αᵢⱼ`, `γᵢ' = Σ_{j<i} γᵢⱼ` and `βᵢⱼ = αᵢⱼ + γᵢⱼ`,
    /// they are equivalent to: order 1: `Σ bᵢ = 1`; order 2: `Σ bᵢ αᵢ = 1/2`,
    /// `Σ bᵢ βᵢ' = 1/2 − γ`; order 3: `Σ bᵢ αᵢ² = 1/3`, `Σ bᵢ αᵢⱼ αⱼ = 1/6`,
    /// `Σ bᵢ αᵢⱼ βⱼ' = 1/6 − γ/2`, `Σ bᵢ βᵢⱼ αⱼ = 1/6 − γ/2`, `Σ bᵢ βᵢⱼ βⱼ' = 1/6 − γ + γ²`.
    #[test]
    #[allow(clippy::needless_range_loop)] // the sums read like the conditions
    fn tableau_satisfies_the_w_method_order_conditions() {
        use ros34pw2::*;
        let g = GAMMA;
        let a = |i: usize, j: usize| if j < i { ALPHA[i][j] } else { 0.0 };
        let beta = |i: usize, j: usize| {
            if j < i {
                ALPHA[i][j] + GAMMA_LOWER[i][j]
            } else {
                0.0
            }
        };
        let alpha_i = |i: usize| (0..4).map(|j| a(i, j)).sum::<f64>();
        let beta_i = |i: usize| (0..4).map(|j| beta(i, j)).sum::<f64>();
        let check = |b: &[f64; 4], order: usize| {
            let s1: f64 = b.iter().sum();
            let s2a: f64 = (0..4).map(|i| b[i] * alpha_i(i)).sum();
            let s2b: f64 = (0..4).map(|i| b[i] * beta_i(i)).sum();
            assert!((s1 - 1.0).abs() < 1e-14, "order 1: {s1}");
            assert!((s2a - 0.5).abs() < 1e-14, "order 2 (α): {s2a}");
            assert!((s2b - (0.5 - g)).abs() < 1e-14, "order 2 (β): {s2b}");
            if order < 3 {
                return;
            }
            let mut t = [0.0; 5];
            for i in 0..4 {
                t[0] += b[i] * alpha_i(i).powi(2);
                for j in 0..4 {
                    t[1] += b[i] * a(i, j) * alpha_i(j);
                    t[2] += b[i] * a(i, j) * beta_i(j);
                    t[3] += b[i] * beta(i, j) * alpha_i(j);
                    t[4] += b[i] * beta(i, j) * beta_i(j);
                }
            }
            let expect = [
                1.0 / 3.0,
                1.0 / 6.0,
                1.0 / 6.0 - g / 2.0,
                1.0 / 6.0 - g / 2.0,
                1.0 / 6.0 - g + g * g,
            ];
            for (k, (got, want)) in t.iter().zip(expect).enumerate() {
                // The published coefficients carry 17 significant digits.
                assert!(
                    (got - want).abs() < 1e-13,
                    "order-3 condition {k}: {got} vs {want}"
                );
            }
        };
        check(&B, 3);
        check(&B_HAT, 2);
    }

    /// `y' = λ y` with `W = λ`: the stability function is L-stable, `R(z) → 0` as `z → −∞`,
    /// and `|R(z)| ≤ 1` on the negative real axis.
    #[test]
    fn l_stable_on_the_linear_test_equation() {
        struct Lin(f64);
        impl StiffSystem<1> for Lin {
            type Jacobian = DenseJacobian<1>;
            type Error = ();
            fn rate(&mut self, _: f64, y: &Vector1<f64>) -> Result<Vector1<f64>, ()> {
                Ok(y * self.0)
            }
            fn jacobian(&mut self, _: f64, _: &Vector1<f64>) -> Result<DenseJacobian<1>, ()> {
                Ok(DenseJacobian(nalgebra::Matrix1::new(self.0)))
            }
        }
        for z in [-1e-3, -0.5, -2.0, -10.0, -1e3, -1e8] {
            let mut s = Lin(z);
            let y = Vector1::new(1.0);
            let w = s.jacobian(0.0, &y).unwrap();
            let r = ros34pw2_step(&mut s, 0.0, &y, &(y * z), &w, 1.0).unwrap().y[0];
            assert!(r.abs() <= 1.0, "|R({z})| = {}", r.abs());
            if z < -1e7 {
                // R(z) = O(1/z) with a stiffly accurate method.
                assert!(r.abs() < 1e-6, "R({z}) = {r}");
            }
            if z > -1e-2 {
                // R(z) = e^z + O(z⁴).
                assert!((r - z.exp()).abs() < 1e-10, "R({z}) = {r}");
            }
        }
    }

    /// A damped pendulum with a stiff tanh friction, `θ'' = −sin θ − F tanh(θ'/ε)`, integrated
    /// with the exact Jacobian and with deliberately poor approximations: the global error
    /// falls by ≈ 2³ per halving of the step in every case (order 3 of the W-method).
    #[test]
    fn third_order_with_exact_and_approximate_jacobians() {
        #[derive(Clone, Copy)]
        enum Wk {
            Exact,
            Zero,
            HalfWrong,
        }
        struct Pendulum(Wk);
        impl StiffSystem<2> for Pendulum {
            type Jacobian = MechanicalJacobian<1>;
            type Error = ();
            fn rate(&mut self, t: f64, y: &Vector2<f64>) -> Result<Vector2<f64>, ()> {
                Ok(Vector2::new(
                    y[1],
                    -y[0].sin() - 0.3 * (y[1] / 0.5).tanh() + 0.2 * t.cos(),
                ))
            }
            fn jacobian(&mut self, _: f64, y: &Vector2<f64>) -> Result<MechanicalJacobian<1>, ()> {
                let th = (y[1] / 0.5).tanh();
                let (p, v) = (-y[0].cos(), -0.3 * (1.0 - th * th) / 0.5);
                let m = |x: f64| nalgebra::Matrix1::new(x);
                Ok(match self.0 {
                    Wk::Exact => MechanicalJacobian {
                        wvp: m(p),
                        wvv: m(v),
                    },
                    Wk::Zero => MechanicalJacobian {
                        wvp: m(0.0),
                        wvv: m(0.0),
                    },
                    Wk::HalfWrong => MechanicalJacobian {
                        wvp: m(0.5 * p + 1.0),
                        wvv: m(3.0 * v),
                    },
                })
            }
        }
        let solve = |wk: Wk, n: usize| {
            let mut s = Pendulum(wk);
            let h = 4.0 / n as f64;
            let mut y = Vector2::new(1.0, 0.0);
            for k in 0..n {
                let t = k as f64 * h;
                let f0 = s.rate(t, &y).unwrap();
                let w = s.jacobian(t, &y).unwrap();
                y = ros34pw2_step(&mut s, t, &y, &f0, &w, h).unwrap().y;
            }
            y
        };
        let reference = solve(Wk::Exact, 1 << 14);
        for wk in [Wk::Exact, Wk::Zero, Wk::HalfWrong] {
            let errs: Vec<f64> = [40, 80, 160]
                .iter()
                .map(|&n| (solve(wk, n) - reference).norm())
                .collect();
            for w in errs.windows(2) {
                let order = (w[0] / w[1]).log2();
                assert!(
                    (2.6..3.6).contains(&order),
                    "observed order {order} ({errs:?})"
                );
            }
        }
    }

    /// Against `f64::cbrt` over the step controller's whole range (and far beyond): within
    /// 4 ulp (the rounding of the last Newton step's three operations; 3 ulp seen).
    #[test]
    fn cube_root_matches_cbrt() {
        let mut x = 1e-300;
        while x < 1e300 {
            let (a, b) = (cube_root(x), x.cbrt());
            assert!(
                (a - b).abs() <= 4.0 * f64::EPSILON * b,
                "x = {x:e}: {a} vs {b}"
            );
            x *= 1.0123;
        }
        for x in [0.011_390_625, 0.729, 1.0, 8.0, 27.0] {
            assert!((cube_root(x) - x.cbrt()).abs() <= 4.0 * f64::EPSILON * x.cbrt());
        }
        assert_eq!(cube_root(f64::INFINITY), f64::INFINITY);
        assert_eq!(cube_root(0.0), 0.0);
    }

    #[test]
    fn mechanical_solve_equals_the_dense_solve() {
        let j = MechanicalJacobian::<2> {
            wvp: Matrix2::new(-3.0, 0.5, 0.2, -7.0),
            wvv: Matrix2::new(-40.0, 3.0, -1.0, -900.0),
        };
        let mut dense = SMatrix::<f64, 5, 5>::zeros();
        dense[(0, 2)] = 1.0;
        dense[(1, 3)] = 1.0;
        dense.fixed_view_mut::<2, 2>(2, 0).copy_from(&j.wvp);
        dense.fixed_view_mut::<2, 2>(2, 2).copy_from(&j.wvv);
        let r = SVector::<f64, 5>::from_column_slice(&[1.0, -2.0, 0.3, 4.0, 5.0]);
        let c = 0.01;
        let x = <MechanicalJacobian<2> as JacobianApproximation<5>>::factor(&j, c)
            .unwrap()
            .solve(&r);
        let xd = DenseJacobian(dense).factor(c).unwrap().solve(&r);
        assert!((x - xd).norm() < 1e-13 * xd.norm(), "{x} vs {xd}");
        let v = SVector::<f64, 5>::from_column_slice(&[0.1, 0.2, 0.3, 0.4, 0.5]);
        let wv = <MechanicalJacobian<2> as JacobianApproximation<5>>::apply(&j, &v);
        assert!((wv - dense * v).norm() < 1e-14);
    }
}
