//! One arm with what it touches — the master with the operator's hand, or the slave with its
//! environment — as an ODE of its own under a held command.
//!
//! With the controller's commands held over a period (sampled mode, an FMU step), the two sites
//! are decoupled: each is `q' = q̇`, `(M + m_a JᵀJ) q̈ = τ + Jᵀ F(t, x, ẋ) − V − G − m_a Jᵀ J̇ q̇ −
//! τ_friction(q̇)` ([`crate::analytic_plant`]) and can be integrated alone. [`ArmSite`] is that
//! system: it evaluates the arm's response, its sensors, and the Jacobian approximation the
//! ROS34PW2 W-method needs ([`crate::integrator`]):
//!
//! `W = [[0, I], [−A⁻¹ Jᵀ K J, −A⁻¹ (D + Jᵀ B J)]]`
//!
//! with `D = diag(∂τ_friction/∂q̇)` (the stiff part), `K`, `B` the interaction's stiffness and
//! damping (hand: `kh I`, `bh I`; environment: [`Environment::linearization`]). The terms left
//! out (`∂M/∂q`, gravity, Coriolis and `∂(Jᵀ f)/∂q` of the held command) vary on the arm's own
//! slow time scale; a W-method keeps its order without them.

use crate::analytic_plant::{AffineResponse, AnalyticArm, JointState};
use crate::family::{ArmFamily, SizeVisitor};
use crate::integrator::{
    Integrator, MechanicalJacobian, StepControl, StepError, StiffSystem, ros34pw2_advance,
};
use crate::interaction::{Environment, Hand};
use crate::plant::SideSensors;
use crate::site::SiteCommand;
use nalgebra::SVector;
use nalgebra::{Const, DimMin};
use teleop_core::{ArmError, Matrix, Vector};

/// What acts on the arm's end effector besides its command.
#[derive(Debug, Clone, Copy)]
pub enum Interaction<'a, const N: usize> {
    /// The operator's hand on the master (`fh` is the force on the arm).
    Hand(&'a Hand<N>),
    /// The environment at the slave (the arm feels `−fe`).
    Environment(&'a Environment<N>),
}

impl<const N: usize> Interaction<'_, N> {
    /// Mass attached at the end effector as inertia only (kg).
    pub fn attached_mass(&self) -> f64 {
        match self {
            Self::Hand(h) => h.impedance.mass,
            Self::Environment(e) => e.attached_mass(),
        }
    }

    /// The inertia attached at the end effector, per axis (`diag(m, m, Jφ)`).
    pub fn attached(&self) -> crate::interaction::AttachedInertia {
        match self {
            Self::Hand(h) => h.attached(),
            Self::Environment(e) => e.attached(),
        }
    }

    /// The force on the end effector without the attached mass's inertia (N).
    pub fn force_on_arm(&self, t: f64, x: &Vector<N>, xd: &Vector<N>) -> Vector<N> {
        match self {
            Self::Hand(h) => h.force_without_inertia(t, x, xd),
            Self::Environment(e) => -e.force_without_inertia(t, x, xd),
        }
    }

    /// The measured interaction force (`fh` or `fe`) at acceleration `xdd`.
    pub fn measured_force(
        &self,
        t: f64,
        x: &Vector<N>,
        xd: &Vector<N>,
        xdd: &Vector<N>,
    ) -> Vector<N> {
        match self {
            Self::Hand(h) => h.force(t, x, xd, xdd),
            Self::Environment(e) => e.force(t, x, xd, xdd),
        }
    }

    /// `(K, B)` with `∂F/∂x = −K`, `∂F/∂ẋ = −B` for the force on the arm `F`.
    pub fn stiffness_damping(&self, x: &Vector<N>, xd: &Vector<N>) -> (Matrix<N>, Matrix<N>) {
        match self {
            Self::Hand(h) => h.stiffness_damping(),
            Self::Environment(e) => e.linearization(x, xd),
        }
    }
}

/// One arm, its interaction and its held command: an ODE in `[q, q̇]`.
#[derive(Debug, Clone, Copy)]
pub struct ArmSite<'a, const N: usize, F: ArmFamily<N>> {
    /// The arm's true model and specification.
    pub arm: &'a AnalyticArm<N, F>,
    /// Hand or environment.
    pub interaction: Interaction<'a, N>,
    /// The command held over the step.
    pub command: SiteCommand<N>,
}

/// Why [`ArmSite::step`] failed, and at which evaluation time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepFailure {
    /// The model's error.
    pub source: ArmError,
    /// The time of the evaluation that failed (s): an RK4 stage's, or the interval's end.
    pub time: f64,
}

/// `[q, q̇]` as one vector (`D = 2N`).
pub fn pack<const N: usize, const D: usize>(s: &JointState<N>) -> SVector<f64, D> {
    debug_assert_eq!(D, 2 * N);
    SVector::<f64, D>::from_fn(|i, _| if i < N { s.q[i] } else { s.qd[i - N] })
}

/// The joint state of a packed vector (`D = 2N`).
pub fn unpack<const N: usize, const D: usize>(y: &SVector<f64, D>) -> JointState<N> {
    debug_assert_eq!(D, 2 * N);
    JointState {
        q: Vector::<N>::from_fn(|i, _| y[i]),
        qd: Vector::<N>::from_fn(|i, _| y[N + i]),
    }
}

/// `[q̇, q̈]` as one vector (`D = 2N`).
fn pack_rate<const N: usize, const D: usize>(qd: &Vector<N>, qdd: &Vector<N>) -> SVector<f64, D> {
    SVector::<f64, D>::from_fn(|i, _| if i < N { qd[i] } else { qdd[i - N] })
}

impl<const N: usize, F: ArmFamily<N>> ArmSite<'_, N, F> {
    /// The arm's affine acceleration response at `state`, time `t`.
    pub fn response(&self, state: &JointState<N>, t: f64) -> Result<AffineResponse<N>, ArmError> {
        self.arm
            .response(state, self.interaction.attached(), |x, xd| {
                self.interaction.force_on_arm(t, x, xd)
            })
    }

    /// [`Self::response`] with the joint angles' sines and cosines from `base` and the
    /// friction's [`crate::friction::fast_exp`] (the W-method's evaluations). Inlined into
    /// each caller, so that a stage keeps only what its rate needs in registers instead of
    /// returning the whole response through memory.
    /// With `SLOPE` the response carries the friction's slope for [`Self::jacobian`].
    #[inline(always)]
    fn response_near<const SLOPE: bool>(
        &self,
        state: &JointState<N>,
        t: f64,
        base: &TrigBase<N>,
    ) -> Result<AffineResponse<N>, ArmError> {
        let (trig, chain) = base.near(&state.q);
        self.arm.response_with_trig::<true, SLOPE>(
            state,
            &trig,
            chain,
            self.interaction.attached(),
            |x, xd| self.interaction.force_on_arm(t, x, xd),
        )
    }

    /// Joint accelerations under the held command.
    pub fn qdd(&self, resp: &AffineResponse<N>) -> Vector<N> {
        resp.qdd(&self.command.torque(&resp.jacobian))
    }

    /// The sensors at `state` with its response (acceleration under the held command).
    pub fn sensors(
        &self,
        state: &JointState<N>,
        resp: &AffineResponse<N>,
        t: f64,
    ) -> SideSensors<N> {
        let xdd = resp.xdd(&self.command.torque(&resp.jacobian));
        SideSensors {
            q: state.q,
            qd: state.qd,
            x: resp.x,
            xd: resp.xd,
            xdd,
            force: self.interaction.measured_force(t, &resp.x, &resp.xd, &xdd),
        }
    }

    /// The W-method's Jacobian approximation at `state` (see the module docs).
    pub fn jacobian(
        &self,
        state: &JointState<N>,
        resp: &AffineResponse<N>,
    ) -> MechanicalJacobian<N> {
        let j = resp.jacobian;
        let (k, b) = self.interaction.stiffness_damping(&resp.x, &resp.xd);
        // The slope the response computed with its torque, if it did (W-method end points).
        let slope = match resp.friction_slope {
            Some(s) => s,
            None => self.arm.spec.friction.slope(&state.qd),
        };
        let d = Matrix::<N>::from_diagonal(&slope);
        MechanicalJacobian {
            wvp: -(resp.inertia_inv * (j.transpose() * k * j)),
            wvv: -(resp.inertia_inv * (d + j.transpose() * b * j)),
        }
    }

    /// Advances `state` (with its response `resp` at time `t`) by `dt` with `integrator`;
    /// returns the new state and its response at `t + dt`. `next_step` carries the W-method's
    /// step-size proposal from one call to the next (start with `dt`; RK4 ignores it).
    pub fn step(
        &self,
        integrator: Integrator,
        state: &JointState<N>,
        resp: &AffineResponse<N>,
        t: f64,
        dt: f64,
        next_step: &mut f64,
    ) -> Result<(JointState<N>, AffineResponse<N>), StepFailure> {
        let (next, base) = self.next_state(integrator, state, resp, t, dt, next_step)?;
        let r = self.end_response(&next, t + dt, &base)?;
        Ok((next, r))
    }

    /// [`Self::step`] in place: `state` and `resp` become the new state and its response
    /// (no copy of the result on the plant's hot path). On an error both are unchanged.
    pub fn step_in_place(
        &self,
        integrator: Integrator,
        state: &mut JointState<N>,
        resp: &mut AffineResponse<N>,
        t: f64,
        dt: f64,
        next_step: &mut f64,
    ) -> Result<(), StepFailure> {
        let (next, base) = self.next_state(integrator, state, resp, t, dt, next_step)?;
        *resp = self.end_response(&next, t + dt, &base)?;
        *state = next;
        Ok(())
    }

    /// The response at the end point `next` (time `t`): near the W-method's base, or from
    /// `sin_cos` after RK4.
    #[inline(always)]
    fn end_response(
        &self,
        next: &JointState<N>,
        t: f64,
        base: &Option<TrigBase<N>>,
    ) -> Result<AffineResponse<N>, StepFailure> {
        match base {
            Some(b) => self.response_near::<true>(next, t, b),
            None => self.response(next, t),
        }
        .map_err(|source| StepFailure { source, time: t })
    }

    /// The state of [`Self::step`] at `t + dt`, with the W-method's trigonometric base (RK4:
    /// none) for its response.
    #[inline(always)]
    fn next_state(
        &self,
        integrator: Integrator,
        state: &JointState<N>,
        resp: &AffineResponse<N>,
        t: f64,
        dt: f64,
        next_step: &mut f64,
    ) -> Result<(JointState<N>, Option<TrigBase<N>>), StepFailure> {
        let at_time = |time: f64| move |source: ArmError| StepFailure { source, time };
        // The W-method's stage points and end point are within |q̇| dt of the start: their
        // sines and cosines follow from the start's by angle addition (`TrigBase`).
        let mut base = None;
        let next = match integrator {
            Integrator::Rk4 => {
                let rate = |s: &JointState<N>, r: &AffineResponse<N>| JointState {
                    q: s.qd,
                    qd: self.qdd(r),
                };
                let at = |s: &JointState<N>, d: &JointState<N>, k: f64| JointState {
                    q: s.q + d.q * k,
                    qd: s.qd + d.qd * k,
                };
                let half = t + dt / 2.0;
                let k1 = rate(state, resp);
                let s2 = at(state, &k1, dt / 2.0);
                let k2 = rate(&s2, &self.response(&s2, half).map_err(at_time(half))?);
                let s3 = at(state, &k2, dt / 2.0);
                let k3 = rate(&s3, &self.response(&s3, half).map_err(at_time(half))?);
                let s4 = at(state, &k3, dt);
                let k4 = rate(&s4, &self.response(&s4, t + dt).map_err(at_time(t + dt))?);
                JointState {
                    q: state.q + (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * (dt / 6.0),
                    qd: state.qd + (k1.qd + k2.qd * 2.0 + k3.qd * 2.0 + k4.qd) * (dt / 6.0),
                }
            }
            Integrator::Rosenbrock { tolerance } => {
                let b = resp.trig.base_for(&state.q);
                base = Some(b);
                let args = (state, resp, b, t, dt, tolerance);
                F::with_sizes(RosenbrockInterval {
                    site: self,
                    args,
                    next_step,
                })?
            }
        };
        Ok((next, base))
    }
}

/// The arguments of one W-method interval: the state, its response, the trigonometric base,
/// `t`, `dt` and the tolerance.
type IntervalArgs<'s, const N: usize> = (
    &'s JointState<N>,
    &'s AffineResponse<N>,
    TrigBase<N>,
    f64,
    f64,
    f64,
);

/// [`ArmSite::rosenbrock`] at the family's packed-state size `2N`.
struct RosenbrockInterval<'s, 'a, const N: usize, F: ArmFamily<N>> {
    site: &'s ArmSite<'a, N, F>,
    args: IntervalArgs<'s, N>,
    next_step: &'s mut f64,
}

impl<const N: usize, F: ArmFamily<N>> SizeVisitor<N> for RosenbrockInterval<'_, '_, N, F> {
    type Output = Result<JointState<N>, StepFailure>;
    fn visit<const N2: usize, const N4: usize, const N10: usize>(self) -> Self::Output
    where
        Const<N2>: DimMin<Const<N2>, Output = Const<N2>>,
        Const<N10>: DimMin<Const<N10>, Output = Const<N10>>,
    {
        self.site.rosenbrock::<N2>(self.args, self.next_step)
    }
}

impl<const N: usize, F: ArmFamily<N>> ArmSite<'_, N, F> {
    /// One W-method interval over the packed state of size `D = 2N`.
    fn rosenbrock<const D: usize>(
        &self,
        (state, resp, base, t, dt, tolerance): IntervalArgs<'_, N>,
        next_step: &mut f64,
    ) -> Result<JointState<N>, StepFailure> {
        let fail = |source: ArmError| StepFailure {
            source,
            time: t + dt,
        };
        let y = pack::<N, D>(state);
        let f0 = pack_rate::<N, D>(&state.qd, &self.qdd(resp));
        let w = self.jacobian(state, resp);
        let mut sys = Stages { site: *self, base };
        let control = StepControl {
            relative: 0.0,
            min_step: dt * 1e-9,
        };
        let h = if next_step.is_finite() && *next_step > 0.0 {
            *next_step
        } else {
            dt
        };
        let absolute = site_tolerances::<D>(tolerance);
        match ros34pw2_advance(&mut sys, t, t + dt, &y, &f0, &w, h, &absolute, &control) {
            Ok(a) => {
                *next_step = a.next_step;
                Ok(unpack::<N, D>(&a.y))
            }
            Err(StepError::System(e)) => Err(fail(e)),
            // I − γ h W is singular only for a non-positive-definite inertia; the error
            // control gives up only on a state the model cannot evaluate.
            Err(StepError::Singular) | Err(StepError::StepSizeUnderflow { .. }) => {
                Err(fail(ArmError::NonFinite))
            }
        }
    }
}

/// Absolute local-error tolerances of `[q, q̇]` for a tolerance `tol`: `tol` rad on the
/// angles and `0.2 tol` rad/s on the velocities. The velocities are the tighter ones because
/// the slave's environment turns them into force (`be = 800 N·s/m`) and, in the stick phase,
/// the friction slope `Fs/ε` into torque; the factor was chosen on the sampled paper scenario
/// (`simulation/examples/integrator_accuracy.rs`).
pub fn site_tolerances<const D: usize>(tol: f64) -> SVector<f64, D> {
    SVector::<f64, D>::from_fn(|i, _| if i < D / 2 { tol } else { 0.2 * tol })
}

/// The site's ODE over the packed state `[q, q̇]` of size `D = 2N`.
impl<const N: usize, const D: usize, F: ArmFamily<N>> StiffSystem<D> for ArmSite<'_, N, F> {
    type Jacobian = MechanicalJacobian<N>;
    type Error = ArmError;

    fn rate(&mut self, t: f64, y: &SVector<f64, D>) -> Result<SVector<f64, D>, ArmError> {
        let s = unpack::<N, D>(y);
        let q = self.qdd(&self.response(&s, t)?);
        Ok(pack_rate(&s.qd, &q))
    }

    fn jacobian(&mut self, t: f64, y: &SVector<f64, D>) -> Result<MechanicalJacobian<N>, ArmError> {
        let s = unpack::<N, D>(y);
        let r = self.response(&s, t)?;
        Ok(ArmSite::jacobian(self, &s, &r))
    }

    fn rate_and_jacobian(
        &mut self,
        t: f64,
        y: &SVector<f64, D>,
    ) -> Result<(SVector<f64, D>, MechanicalJacobian<N>), ArmError> {
        let s = unpack::<N, D>(y);
        let r = self.response(&s, t)?;
        let q = self.qdd(&r);
        Ok((pack_rate(&s.qd, &q), ArmSite::jacobian(self, &s, &r)))
    }
}

/// The sines and cosines of the joint angles at a base pose, from which those of nearby
/// angles follow by angle addition: `sin(a + δ) = sin a · C(δ) + cos a · S(δ)`,
/// `cos(a + δ) = cos a · C(δ) − sin a · S(δ)` with `S`, `C` the Taylor polynomials of
/// `sin δ` (to `δ⁷`) and `cos δ` (to `δ⁸`). For `|δ| ≤ 1/32` their remainders,
/// `|δ|⁹/9! < 8e-20` and `δ¹⁰/10! < 3e-22`, are far below the rounding of the products
/// (≈ 1e-16), so the result equals `sin_cos(a + δ)` to a few ulp at a fifth of its cost;
/// farther away, `sin_cos` itself.
///
/// Each W-method interval starts from the base its start's response carries (the previous
/// interval's end point, itself by angle addition): a chain of additions whose rounding
/// errors add up, so the chain is restarted by `sin_cos` after [`Self::MAX_CHAIN`] links
/// (at most 16 roundings of a few ulp: ≈ 1e-15 on a sine or cosine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TrigBase<const N: usize> {
    /// The base joint angles (rad).
    pub(crate) q: Vector<N>,
    /// `(sin qᵢ, cos qᵢ)`.
    pub(crate) trig: [(f64, f64); N],
    /// Angle additions since the last `sin_cos` (0: `trig` is `sin_cos(q)`).
    pub(crate) chain: u32,
}

impl TrigBase<2> {
    /// The base at `q = 0`.
    pub(crate) const ZERO_2: Self = Self {
        q: nalgebra::Vector2::new(0.0, 0.0),
        trig: [(0.0, 1.0); 2],
        chain: 0,
    };
}

impl<const N: usize> TrigBase<N> {
    /// Largest angle offset served by angle addition (rad).
    const REACH: f64 = 1.0 / 32.0;
    /// Longest chain of angle additions before a base is computed by `sin_cos` again.
    const MAX_CHAIN: u32 = 16;

    /// The base at `q` by `sin_cos`.
    pub(crate) fn at(q: &Vector<N>) -> Self {
        Self {
            q: *q,
            trig: std::array::from_fn(|i| q[i].sin_cos()),
            chain: 0,
        }
    }

    /// This base if it is at `q` and its chain is not too long, else the base at `q` by
    /// `sin_cos`.
    #[inline]
    pub(crate) fn base_for(&self, q: &Vector<N>) -> Self {
        if self.chain < Self::MAX_CHAIN && self.q == *q {
            *self
        } else {
            Self::at(q)
        }
    }

    /// `[sin_cos(q[0]), …]` to a few ulp, and the chain length of the result.
    #[inline]
    fn near(&self, q: &Vector<N>) -> ([(f64, f64); N], u32) {
        let shift = |i: usize| {
            let d = q[i] - self.q[i];
            // NaN is not within reach and takes sin_cos (the response then refuses it).
            if d.abs() > Self::REACH || d.is_nan() {
                return q[i].sin_cos();
            }
            let d2 = d * d;
            // Horner forms of Σ (−1)ᵏ δ^{2k+1}/(2k+1)! and Σ (−1)ᵏ δ^{2k}/(2k)!, k = 0..3 / 0..4.
            let sd = d * (1.0 + d2 * (-1.0 / 6.0 + d2 * (1.0 / 120.0 + d2 * (-1.0 / 5040.0))));
            let cd =
                1.0 + d2 * (-0.5 + d2 * (1.0 / 24.0 + d2 * (-1.0 / 720.0 + d2 * (1.0 / 40320.0))));
            let (s, c) = self.trig[i];
            (s * cd + c * sd, c * cd - s * sd)
        };
        // A joint out of reach took sin_cos; the count stays conservative (the longest chain).
        (std::array::from_fn(shift), self.chain + 1)
    }
}

/// One W-method interval of a site: the site's ODE with the stage points' sines and cosines
/// from the interval's start ([`TrigBase`]).
struct Stages<'a, const N: usize, F: ArmFamily<N>> {
    site: ArmSite<'a, N, F>,
    base: TrigBase<N>,
}

impl<const N: usize, const D: usize, F: ArmFamily<N>> StiffSystem<D> for Stages<'_, N, F> {
    type Jacobian = MechanicalJacobian<N>;
    type Error = ArmError;

    fn rate(&mut self, t: f64, y: &SVector<f64, D>) -> Result<SVector<f64, D>, ArmError> {
        let s = unpack::<N, D>(y);
        let q = self
            .site
            .qdd(&self.site.response_near::<false>(&s, t, &self.base)?);
        Ok(pack_rate(&s.qd, &q))
    }

    fn jacobian(&mut self, t: f64, y: &SVector<f64, D>) -> Result<MechanicalJacobian<N>, ArmError> {
        let s = unpack::<N, D>(y);
        let r = self.site.response_near::<true>(&s, t, &self.base)?;
        Ok(self.site.jacobian(&s, &r))
    }

    fn rate_and_jacobian(
        &mut self,
        t: f64,
        y: &SVector<f64, D>,
    ) -> Result<(SVector<f64, D>, MechanicalJacobian<N>), ArmError> {
        let s = unpack::<N, D>(y);
        let r = self.site.response_near::<true>(&s, t, &self.base)?;
        let q = self.site.qdd(&r);
        Ok((pack_rate(&s.qd, &q), self.site.jacobian(&s, &r)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::family::TwoLink;
    use crate::friction::{JointFriction, StribeckFriction};
    use crate::interaction::{ForceProfile, Impedance};
    use crate::plant::ArmSpec;
    #[allow(unused_imports)]
    use nalgebra::{Matrix2, Vector2};
    use teleop_core::TwoLinkParams;

    fn slave_arm() -> AnalyticArm<2, TwoLink> {
        let spec = ArmSpec {
            params: TwoLinkParams {
                m1: 1.5,
                m2: 1.5,
                l1: 0.5,
                l2: 0.5,
            },
            payload: 0.0,
            friction: StribeckFriction {
                joints: [JointFriction::PAPER; 2],
                epsilon: 1e-3,
            },
            initial_q: Vector2::new(0.0, 90f64.to_radians()),
            disturbance: Vector2::zeros(),
        };
        AnalyticArm {
            model: spec.arm(9.81),
            spec,
        }
    }

    fn environment() -> Environment<2> {
        Environment::SpringDamper {
            impedance: Impedance::PAPER_ENVIRONMENT,
            rest: Vector2::new(0.45, 0.5),
            exogenous: ForceProfile::Zero,
            rotation: crate::interaction::RotationalImpedance::NONE,
        }
    }

    #[test]
    fn angle_addition_equals_sin_cos_to_a_few_ulp() {
        // Bases over several turns and offsets up to the reach and a little beyond (sin_cos
        // itself): the products' rounding is 2–3 ulp of 1 in the worst case.
        for k in 0..400 {
            let a = -7.0 + k as f64 * 0.0353;
            let base = TrigBase::at(&Vector2::new(a, -a * 0.7));
            for m in -40..=40 {
                let d = m as f64 * (1.1 * TrigBase::<2>::REACH / 40.0);
                let q = Vector2::new(a + d, -a * 0.7 - d);
                let (got, chain) = base.near(&q);
                assert_eq!(chain, 1);
                for (i, (s, c)) in got.iter().enumerate() {
                    let (es, ec) = q[i].sin_cos();
                    assert!(
                        (s - es).abs() <= 4.0 * f64::EPSILON
                            && (c - ec).abs() <= 4.0 * f64::EPSILON,
                        "a = {a}, δ = {d}: ({s}, {c}) vs ({es}, {ec})"
                    );
                }
            }
        }
        let base = TrigBase::at(&Vector2::new(0.3, 0.4));
        assert!(base.near(&Vector2::new(f64::NAN, 0.4)).0[0].0.is_nan());
    }

    /// Chained bases (each interval's start is the previous end, by angle addition) stay
    /// within `MAX_CHAIN` times the single-link bound (4 ulp of 1, test above) of `sin_cos`,
    /// and [`TrigBase::base_for`] restarts the chain by `sin_cos` after `MAX_CHAIN` links or
    /// when asked for another pose.
    #[test]
    fn chained_bases_restart_and_stay_close() {
        let mut base = TrigBase::at(&Vector2::new(0.2, 2.0));
        let mut q = base.q;
        let mut worst = 0.0f64;
        for k in 0..1000 {
            // Steps of up to 0.03 rad, a deterministic irregular walk over several radians.
            q += Vector2::new(
                0.03 * (k as f64 * 0.77).sin(),
                0.029 * (k as f64 * 1.3).cos(),
            );
            let (trig, chain) = base.near(&q);
            assert!(chain <= TrigBase::<2>::MAX_CHAIN);
            for (i, (s, c)) in trig.iter().enumerate() {
                let (es, ec) = q[i].sin_cos();
                worst = worst.max((s - es).abs()).max((c - ec).abs());
            }
            let next = TrigBase { q, trig, chain };
            base = next.base_for(&q);
            if chain == TrigBase::<2>::MAX_CHAIN {
                assert_eq!(base, TrigBase::at(&q), "restarted after MAX_CHAIN links");
            } else {
                assert_eq!(base, next, "the chain continues");
            }
        }
        let bound = TrigBase::<2>::MAX_CHAIN as f64 * 4.0 * f64::EPSILON;
        assert!(worst <= bound, "{worst:e} > {bound:e}");
        // Another pose than the base's: sin_cos.
        let other = Vector2::new(0.1, 0.2);
        assert_eq!(base.base_for(&other), TrigBase::at(&other));
    }

    /// The approximation equals the exact Jacobian in the terms it keeps: the velocity block
    /// against central differences of the rate with gravity and Coriolis switched off
    /// (zero gravity, at rest the Coriolis terms' velocity derivative vanishes).
    #[test]
    fn jacobian_velocity_block_matches_finite_differences_at_rest() {
        let mut arm = slave_arm();
        arm.model = arm.spec.arm(0.0);
        let env = environment();
        let site = ArmSite {
            arm: &arm,
            interaction: Interaction::Environment(&env),
            command: SiteCommand {
                f: Vector2::new(3.0, -2.0),
                tau: Vector2::zeros(),
            },
        };
        let s = JointState {
            q: arm.spec.initial_q,
            qd: Vector2::zeros(),
        };
        let w = site.jacobian(&s, &site.response(&s, 0.0).unwrap());
        let mut sys = site;
        for k in 0..2 {
            // δ = 1e-9 rad/s ≪ ε: friction's curvature error δ² Fs/ε³ ~ 3.5e-9, round-off
            // 1e-16 · |q̈| / δ ~ 1e-5 against entries of 1e3–1e4.
            let d = 1e-9;
            let mut yp = pack::<2, 4>(&s);
            let mut ym = yp;
            yp[2 + k] += d;
            ym[2 + k] -= d;
            let col = (sys.rate(0.0, &yp).unwrap() - sys.rate(0.0, &ym).unwrap()) / (2.0 * d);
            for i in 0..2 {
                let exact = col[2 + i];
                assert!(
                    (w.wvv[(i, k)] - exact).abs() < 1e-6 * exact.abs().max(1.0),
                    "W[{i},{k}] = {} vs {exact}",
                    w.wvv[(i, k)]
                );
            }
        }
    }

    /// Both integrators on one site converge to the same solution: the error-controlled
    /// W-method (1 ms intervals) against RK4 at 1e-5 s over 1 s of a slave pushed by a 20 N step
    /// into its environment (joint 2 slides, joint 1 sticks). The global error follows the
    /// tolerance (about proportionally: local error per unit step is held at the tolerance).
    #[test]
    fn rosenbrock_converges_to_fine_rk4_with_the_tolerance() {
        let arm = slave_arm();
        let env = environment();
        let site = ArmSite {
            arm: &arm,
            interaction: Interaction::Environment(&env),
            command: SiteCommand {
                f: Vector2::new(8.0, 20.0),
                tau: Vector2::zeros(),
            },
        };
        let run = |integ: Integrator, dt: f64| {
            let n = (1.0 / dt).round() as usize;
            let mut s = JointState {
                q: arm.spec.initial_q,
                qd: Vector2::zeros(),
            };
            let mut r = site.response(&s, 0.0).unwrap();
            let mut out = Vec::new();
            let every = n / 1000;
            let mut h = dt;
            for k in 0..n {
                (s, r) = site.step(integ, &s, &r, k as f64 * dt, dt, &mut h).unwrap();
                if (k + 1) % every == 0 {
                    out.push(r.x);
                }
            }
            out
        };
        let fine = run(Integrator::Rk4, 1e-5);
        let err = |tolerance: f64| {
            fine.iter()
                .zip(&run(Integrator::Rosenbrock { tolerance }, 1e-3))
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max)
        };
        let (e5, e7) = (err(1e-5), err(1e-7));
        eprintln!("max |Δx|: tolerance 1e-5: {e5:e} m, 1e-7: {e7:e} m");
        assert!(e7 < 1e-7, "tolerance 1e-7: max |Δx| = {e7:e}");
        assert!(e7 < e5 / 10.0, "1e-5: {e5:e}, 1e-7: {e7:e}");
        let moved = (fine[999] - fine[0]).norm();
        assert!(moved > 1e-3, "the slave must move: {moved}");
    }
}
