//! The analytic plant: the arms' equations of motion (any number of joints `N`, any
//! [`crate::arm_model::TrueArm`]) integrated with fixed-step RK4
//! or the ROS34PW2 W-method ([`crate::integrator`]), each arm stepped as its own
//! [`ArmSite`] (the two are decoupled under held commands; see [`crate::site`]).
//!
//! Per arm, in joint space (docs/src/paper/departures.md, item 5), with a point mass `m_a`
//! (hand or environment mass) attached at the end effector as inertia only (it has no weight,
//! as in `Z = m s² + b s + k`):
//!
//! `(M + m_a JᵀJ) q'' = τ + Jᵀ f_ext − V − G − m_a Jᵀ J' q' − τ_friction(q')`
//!
//! where `f_ext` is the hand's (or environment's) spring–damper–exogenous force and `τ` the
//! command (`Jᵀ f` for a Cartesian command, through the **true** Jacobian). The end-effector
//! acceleration is affine in the command, `x'' = P u + c`, which [`crate::closed_loop`] uses to
//! solve the algebraic loop exactly in continuous mode.
//!
//! For `N = 3` the attached inertia is per axis, `diag(m_a, m_a, Jφ)`
//! ([`crate::interaction::AttachedInertia`]): `m_a Jₚᵀ Jₚ + Jφ J_φᵀ J_φ` with `Jₚ` the `(x, y)`
//! rows of `J` and `J_φ` its `φ` row, and `Jᵀ diag(m_a, m_a, Jφ) J' q'` in the bias (the
//! `φ` terms skipped when `Jφ = 0`).

use crate::arm_model::TrueArm;
use crate::arm_site::{ArmSite, Interaction, TrigBase};
use crate::family::ArmFamily;
use crate::integrator::Integrator;
use crate::interaction::{AttachedInertia, Environment, Hand, embed, planar};
use crate::plant::{
    ArmSpec, Command, Commands, ContactReport, Plant, PlantError, PlantSpec, Sensors, Side,
    SideSensors,
};
use teleop_core::{CartesianArm, Matrix, Vector};

/// Joint state of one arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState<const N: usize> {
    /// Joint positions (rad).
    pub q: Vector<N>,
    /// Joint velocities (rad/s).
    pub qd: Vector<N>,
}

/// The arm's acceleration as an affine function of its command at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineResponse<const N: usize> {
    /// True Jacobian.
    pub jacobian: Matrix<N>,
    /// `A = M + m_a JᵀJ`, inverted.
    pub inertia_inv: Matrix<N>,
    /// `b = Jᵀ f_ext − V − G − m_a Jᵀ J' q' − τ_friction`.
    pub bias: Vector<N>,
    /// `J' q'`.
    pub jdot_qd: Vector<N>,
    /// End-effector position.
    pub x: Vector<N>,
    /// End-effector velocity.
    pub xd: Vector<N>,
    /// The joint angles the response was evaluated at with their sines and cosines: the next
    /// W-method interval's base for angle addition ([`crate::arm_site`]).
    pub(crate) trig: TrigBase<N>,
    /// The friction's slope `∂τ_friction/∂q̇` at this state when the evaluation computed it
    /// with the torque (the W-method's end points, whose Jacobian needs it): `None` otherwise.
    pub(crate) friction_slope: Option<Vector<N>>,
}

impl AffineResponse<2> {
    /// All zero (a placeholder before the first evaluation).
    pub const ZERO: Self = Self {
        jacobian: nalgebra::Matrix2::new(0.0, 0.0, 0.0, 0.0),
        inertia_inv: nalgebra::Matrix2::new(0.0, 0.0, 0.0, 0.0),
        bias: nalgebra::Vector2::new(0.0, 0.0),
        jdot_qd: nalgebra::Vector2::new(0.0, 0.0),
        x: nalgebra::Vector2::new(0.0, 0.0),
        xd: nalgebra::Vector2::new(0.0, 0.0),
        trig: TrigBase::ZERO_2,
        friction_slope: None,
    };
}

impl<const N: usize> AffineResponse<N> {
    /// All zero ([`AffineResponse::ZERO`] for any `N`).
    pub fn zero() -> Self {
        Self {
            jacobian: Matrix::<N>::zeros(),
            inertia_inv: Matrix::<N>::zeros(),
            bias: Vector::<N>::zeros(),
            jdot_qd: Vector::<N>::zeros(),
            x: Vector::<N>::zeros(),
            xd: Vector::<N>::zeros(),
            trig: TrigBase::at(&Vector::<N>::zeros()),
            friction_slope: None,
        }
    }

    /// Joint accelerations for joint torques `tau`.
    pub fn qdd(&self, tau: &Vector<N>) -> Vector<N> {
        self.inertia_inv * (tau + self.bias)
    }

    /// Joint torques of a command.
    pub fn torque(&self, cmd: &Command<N>) -> Vector<N> {
        match cmd {
            Command::CartesianForce(f) => self.jacobian.transpose() * f,
            Command::JointTorque(t) => *t,
        }
    }

    /// End-effector acceleration for joint torques `tau`.
    pub fn xdd(&self, tau: &Vector<N>) -> Vector<N> {
        self.jacobian * self.qdd(tau) + self.jdot_qd
    }
}

/// One arm of the analytic plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalyticArm<const N: usize, F: ArmFamily<N>> {
    /// The true model (with payload).
    pub model: F::Arm,
    /// Its specification.
    pub spec: ArmSpec<N, F>,
}

/// `Jᵀ Jₚ`, with `Jₚ` the translational rows of `J`: the Gram matrix of a point mass at the
/// end effector (`JᵀJ` for `N = 2`).
#[inline]
fn point_mass_gram<const N: usize>(j: &Matrix<N>) -> Matrix<N> {
    let mut jp = *j;
    for r in 2..N {
        jp.row_mut(r).fill(0.0);
    }
    j.transpose() * jp
}

/// `Jᵀ diag(m, m, Jφ) J`: the attached inertia in joint space, the point-mass Gram matrix
/// alone (the same bits) when the rotation does not act.
#[inline]
fn attached_gram<const N: usize>(j: &Matrix<N>, attached: &AttachedInertia) -> Matrix<N> {
    let mut a = point_mass_gram(j) * attached.mass;
    if attached.has_rotation::<N>() {
        for r in 2..N {
            let row = j.row(r);
            a += row.transpose() * row * attached.rotational;
        }
    }
    a
}

impl<const N: usize, F: ArmFamily<N>> AnalyticArm<N, F> {
    /// The arm of a specification under gravity `g`.
    pub fn new(spec: &ArmSpec<N, F>, gravity: f64) -> Self {
        Self {
            model: spec.arm(gravity),
            spec: *spec,
        }
    }

    /// The affine acceleration response at `state`, with the inertia `attached` at the end
    /// effector and the external force `f_ext(x, x')` (without its inertial part).
    pub fn response(
        &self,
        state: &JointState<N>,
        attached: AttachedInertia,
        f_ext: impl Fn(&Vector<N>, &Vector<N>) -> Vector<N>,
    ) -> Result<AffineResponse<N>, teleop_core::ArmError> {
        let q = &state.q;
        self.response_with_trig::<false, false>(
            state,
            &std::array::from_fn(|i| q[i].sin_cos()),
            0,
            attached,
            f_ext,
        )
    }

    /// [`Self::response`] with the sines and cosines of the joint angles given,
    /// `trig[i] = (sin qᵢ, cos qᵢ)` ([`TrueArm::joint_terms_with_trig`]), `trig_chain` angle
    /// additions away from a `sin_cos`. With `FAST_EXP` the friction takes
    /// [`crate::friction::StribeckFriction::torque_branch_free`] (the W-method's stages), and with
    /// `SLOPE` as well its slope from the same exponentials
    /// ([`crate::friction::StribeckFriction::torque_and_slope_fast`], the W-method's end points).
    #[inline(always)]
    pub(crate) fn response_with_trig<const FAST_EXP: bool, const SLOPE: bool>(
        &self,
        state: &JointState<N>,
        trig: &[(f64, f64); N],
        trig_chain: u32,
        attached: AttachedInertia,
        f_ext: impl Fn(&Vector<N>, &Vector<N>) -> Vector<N>,
    ) -> Result<AffineResponse<N>, teleop_core::ArmError> {
        let (q, qd) = (&state.q, &state.qd);
        if !(q.iter().chain(qd.iter()).all(|v| v.is_finite())) {
            return Err(teleop_core::ArmError::NonFinite);
        }
        let t = self.model.joint_terms_with_trig(q, trig, qd);
        let j = t.jacobian;
        let jdot_qd = t.jdot_qd;
        let x = t.x;
        let xd = j * qd;
        let a = t.inertia + attached_gram(&j, &attached);
        let inertia_inv = a
            .try_inverse()
            .ok_or(teleop_core::ArmError::InertiaNotPositiveDefinite)?;
        let (friction, friction_slope) = match (FAST_EXP, SLOPE) {
            (true, true) => {
                let (tau, slope) = self.spec.friction.torque_and_slope_fast(qd);
                (tau, Some(slope))
            }
            (true, false) => (self.spec.friction.torque_branch_free(qd), None),
            (false, _) => (self.spec.friction.torque(qd), None),
        };
        let bias = j.transpose()
            * (f_ext(&x, &xd) + self.spec.disturbance - attached.times(&jdot_qd))
            - t.coriolis
            - t.gravity
            - friction;
        Ok(AffineResponse {
            jacobian: j,
            inertia_inv,
            bias,
            jdot_qd,
            x,
            xd,
            trig: TrigBase {
                q: *q,
                trig: *trig,
                chain: trig_chain,
            },
            friction_slope,
        })
    }
}

/// The analytic master–slave plant with `N` joints per arm.
#[derive(Debug, Clone)]
pub struct AnalyticPlant<const N: usize, F: ArmFamily<N>> {
    /// Master arm.
    pub master: AnalyticArm<N, F>,
    /// Slave arm.
    pub slave: AnalyticArm<N, F>,
    /// Hand on the master.
    pub hand: Hand<N>,
    /// Environment at the slave.
    pub environment: Environment<N>,
    state: [JointState<N>; 2],
    time: f64,
    commands: Commands<N>,
    /// Both arms' responses at `(state, time)` (they do not depend on the commands): the next
    /// step's first RK4 stage and the sensors, computed once at the end of each step.
    resp: [AffineResponse<N>; 2],
    /// How [`Plant::step`] integrates.
    integrator: Integrator,
    /// Each site's W-method step proposal for the next call (NaN: start with the step).
    next_step: [f64; 2],
}

impl<const N: usize, F: ArmFamily<N>> AnalyticPlant<N, F> {
    /// Builds the plant at its initial state (at rest, zero commands).
    pub fn new(spec: &PlantSpec<N, F>) -> Result<Self, PlantError> {
        if matches!(spec.environment, Environment::RigidWall(_)) {
            return Err(PlantError::Unsupported(
                "the analytic plant has no contact solver: use a compliant_wall environment or \
                 plant = \"rapier\" for a rigid wall"
                    .into(),
            ));
        }
        let arm = |s: &ArmSpec<N, F>| AnalyticArm::new(s, spec.gravity);
        let rest = |s: &ArmSpec<N, F>| JointState {
            q: s.initial_q,
            qd: Vector::<N>::zeros(),
        };
        let mut plant = Self {
            master: arm(&spec.master),
            slave: arm(&spec.slave),
            hand: spec.hand.clone(),
            environment: spec.environment.clone(),
            state: [rest(&spec.master), rest(&spec.slave)],
            time: 0.0,
            commands: Commands::zero(),
            resp: [AffineResponse::zero(); 2],
            integrator: Integrator::Rk4,
            next_step: [f64::NAN; 2],
        };
        plant.resp = plant.responses(&plant.state, plant.time)?;
        Ok(plant)
    }

    /// The same plant stepped by `integrator` (RK4 by default).
    pub fn with_integrator(mut self, integrator: Integrator) -> Self {
        self.integrator = integrator;
        self
    }

    /// The integrator [`Plant::step`] uses.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// The master with the hand, or the slave with the environment, under the held command:
    /// the system each arm's step integrates (the two are decoupled given the commands).
    pub fn site(&self, side: Side) -> ArmSite<'_, N, F> {
        match side {
            Side::Master => ArmSite {
                arm: &self.master,
                interaction: Interaction::Hand(&self.hand),
                command: self.commands.master.into(),
            },
            Side::Slave => ArmSite {
                arm: &self.slave,
                interaction: Interaction::Environment(&self.environment),
                command: self.commands.slave.into(),
            },
        }
    }

    /// Joint states `[master, slave]`.
    pub fn joint_states(&self) -> [JointState<N>; 2] {
        self.state
    }

    /// Sets time and joint states (for tests and the continuous-mode integrator).
    pub fn set_joint_states(
        &mut self,
        time: f64,
        state: [JointState<N>; 2],
    ) -> Result<(), PlantError> {
        self.resp = self.responses(&state, time)?;
        self.time = time;
        self.state = state;
        Ok(())
    }

    /// Both arms' affine responses at `state` and time `t`.
    pub fn responses(
        &self,
        state: &[JointState<N>; 2],
        t: f64,
    ) -> Result<[AffineResponse<N>; 2], PlantError> {
        let m = self
            .master
            .response(&state[0], self.hand.attached(), |x, xd| {
                self.hand.force_without_inertia(t, x, xd)
            })
            .map_err(|source| PlantError::Arm {
                side: "master",
                time: t,
                source,
            })?;
        // The environment's force on the slave is −fe.
        let s = self
            .slave
            .response(&state[1], self.environment.attached(), |x, xd| {
                -self.environment.force_without_inertia(t, x, xd)
            })
            .map_err(|source| PlantError::Arm {
                side: "slave",
                time: t,
                source,
            })?;
        Ok([m, s])
    }

    /// Sensor readings for given responses and applied joint torques.
    pub fn sensors_from(
        &self,
        state: &[JointState<N>; 2],
        resp: &[AffineResponse<N>; 2],
        tau: &[Vector<N>; 2],
        t: f64,
    ) -> Sensors<N> {
        let xdd_m = resp[0].xdd(&tau[0]);
        let xdd_s = resp[1].xdd(&tau[1]);
        Sensors {
            master: SideSensors {
                q: state[0].q,
                qd: state[0].qd,
                x: resp[0].x,
                xd: resp[0].xd,
                xdd: xdd_m,
                force: self.hand.force(t, &resp[0].x, &resp[0].xd, &xdd_m),
            },
            slave: SideSensors {
                q: state[1].q,
                qd: state[1].qd,
                x: resp[1].x,
                xd: resp[1].xd,
                xdd: xdd_s,
                force: self.environment.force(t, &resp[1].x, &resp[1].xd, &xdd_s),
            },
        }
    }

    /// Readings with both accelerations set to zero: the forces are then their non-inertial
    /// parts (the base point of the continuous-mode loop solve).
    pub fn sensors_at_zero_acceleration(
        &self,
        state: &[JointState<N>; 2],
        resp: &[AffineResponse<N>; 2],
        t: f64,
    ) -> Sensors<N> {
        let side = |i: usize, force: Vector<N>| SideSensors {
            q: state[i].q,
            qd: state[i].qd,
            x: resp[i].x,
            xd: resp[i].xd,
            xdd: Vector::<N>::zeros(),
            force,
        };
        Sensors {
            master: side(
                0,
                self.hand.force_without_inertia(t, &resp[0].x, &resp[0].xd),
            ),
            slave: side(
                1,
                self.environment
                    .force_without_inertia(t, &resp[1].x, &resp[1].xd),
            ),
        }
    }

    /// Contact force on the slave's end effector and wall penetration for given readings.
    pub fn contact_at(&self, s: &SideSensors<N>) -> ContactReport<N> {
        match &self.environment {
            Environment::CompliantWall(w) => {
                let (x, xd) = (planar(&s.x), planar(&s.xd));
                ContactReport {
                    force: embed(&w.contact_force(&x, &xd)),
                    penetration: w.penetration(&x, &xd).0.max(0.0),
                }
            }
            _ => ContactReport {
                force: -s.force,
                penetration: 0.0,
            },
        }
    }
}

/// `s + k·d` for a pair of joint states.
pub fn add_scaled<const N: usize>(
    s: &[JointState<N>; 2],
    d: &[JointState<N>; 2],
    k: f64,
) -> [JointState<N>; 2] {
    std::array::from_fn(|i| JointState {
        q: s[i].q + d[i].q * k,
        qd: s[i].qd + d[i].qd * k,
    })
}

impl<const N: usize, F: ArmFamily<N>> Plant<N> for AnalyticPlant<N, F> {
    fn name(&self) -> &'static str {
        "analytic"
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn set_commands(&mut self, commands: &Commands<N>) {
        self.commands = *commands;
    }

    fn step(&mut self, dt: f64) -> Result<(), PlantError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PlantError::StepSize(dt));
        }
        // Each site on its own: the arms are decoupled under held commands (per arm, RK4 takes
        // the same stages as on both arms at once, so the bits are those of a joint RK4).
        // Each side's result is written in place of its own state and response (no copy of
        // the result); if the slave fails, the master has advanced already (the run ends).
        let t = self.time;
        let Self {
            master,
            slave,
            hand,
            environment,
            state,
            commands,
            resp,
            integrator,
            next_step,
            ..
        } = self;
        let sites = [
            (
                Side::Master,
                ArmSite {
                    arm: &*master,
                    interaction: Interaction::Hand(hand),
                    command: commands.master.into(),
                },
            ),
            (
                Side::Slave,
                ArmSite {
                    arm: &*slave,
                    interaction: Interaction::Environment(environment),
                    command: commands.slave.into(),
                },
            ),
        ];
        for (i, (side, site)) in sites.iter().enumerate() {
            site.step_in_place(
                *integrator,
                &mut state[i],
                &mut resp[i],
                t,
                dt,
                &mut next_step[i],
            )
            .map_err(|f| PlantError::Arm {
                side: side.name(),
                time: f.time,
                source: f.source,
            })?;
        }
        self.time = t + dt;
        Ok(())
    }

    fn sensors(&self) -> Sensors<N> {
        let tau = [
            self.resp[0].torque(&self.commands.master),
            self.resp[1].torque(&self.commands.slave),
        ];
        self.sensors_from(&self.state, &self.resp, &tau, self.time)
    }

    fn contact(&self) -> ContactReport<N> {
        self.contact_at(&self.sensors().slave)
    }

    fn contact_from(&self, sensors: &Sensors<N>) -> ContactReport<N> {
        self.contact_at(&sensors.slave)
    }

    fn energy(&self) -> f64 {
        let [m, s] = self.state;
        self.master.model.energy(&m.q, &m.qd) + self.slave.model.energy(&s.q, &s.qd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::family::TwoLink;
    use crate::friction::{JointFriction, StribeckFriction};
    use crate::interaction::{ForceProfile, Impedance};
    #[allow(unused_imports)]
    use nalgebra::{Matrix2, Vector2};
    use teleop_core::TwoLinkParams;

    fn free_spec() -> PlantSpec<2, TwoLink> {
        let arm = |m: f64, q: [f64; 2]| ArmSpec {
            params: TwoLinkParams {
                m1: m,
                m2: m,
                l1: 0.5,
                l2: 0.5,
            },
            payload: 0.0,
            friction: StribeckFriction {
                joints: [JointFriction::NONE; 2],
                epsilon: 1e-3,
            },
            initial_q: Vector2::new(q[0].to_radians(), q[1].to_radians()),
            disturbance: Vector2::zeros(),
        };
        PlantSpec {
            gravity: 9.81,
            master: arm(2.3, [30.0, 135.0]),
            slave: arm(1.5, [0.0, 90.0]),
            hand: Hand {
                impedance: Impedance {
                    mass: 0.0,
                    damping: 0.0,
                    stiffness: 0.0,
                },
                rest: Vector2::zeros(),
                exogenous: ForceProfile::Zero,
                rotation: crate::interaction::RotationalImpedance::NONE,
            },
            environment: Environment::Free,
        }
    }

    #[test]
    fn free_arms_conserve_energy_to_1e_6_over_2_s() {
        // RK4 at 1e-4 s: local error O(h^5), the pendulum's time scale ~0.3 s; energy drift
        // over 2 s is far below 1e-6 relative to the potential-energy swing.
        let mut p = AnalyticPlant::new(&free_spec()).unwrap();
        let e0 = p.energy();
        // Scale: the energy variation available (kinetic energy reached) is O(m g l) ~ 20 J.
        let scale = (2.3 + 1.5) * 2.0 * 9.81 * 0.5;
        let mut max_dev: f64 = 0.0;
        let mut moved = 0.0f64;
        for _ in 0..20_000 {
            p.step(1e-4).unwrap_or_else(|e| panic!("{e}"));
            max_dev = max_dev.max((p.energy() - e0).abs());
            moved = moved.max(p.joint_states()[0].qd.norm());
        }
        assert!(moved > 1.0, "the arms must actually swing");
        assert!(
            max_dev / scale < 1e-6,
            "relative energy drift {}",
            max_dev / scale
        );
    }

    #[test]
    fn hand_mass_is_inertia_without_weight() {
        // A massless-spring hand with mass only: at rest the master's acceleration equals
        // that of the arm with a weightless point mass added: xdd = -(Mx + mh I)^-1 Gx.
        let mut spec = free_spec();
        spec.hand.impedance.mass = 11.6;
        let p = AnalyticPlant::new(&spec).unwrap();
        let arm = spec.master.arm(9.81);
        let cm = arm
            .cartesian(&spec.master.initial_q, &Vector2::zeros())
            .unwrap();
        let expect = -(cm.mx + Matrix2::identity() * 11.6).try_inverse().unwrap() * cm.nx;
        let got = p.sensors().master.xdd;
        assert!(
            (got - expect).norm() < 1e-10 * expect.norm(),
            "{got} vs {expect}"
        );
        // The hand feels the inertial force −mh x''.
        assert!((p.sensors().master.force + got * 11.6).norm() < 1e-10);
    }

    #[test]
    fn rigid_wall_is_rejected_by_the_analytic_plant() {
        let mut spec = free_spec();
        spec.environment = Environment::RigidWall(crate::interaction::Wall {
            point: Vector2::zeros(),
            normal: Vector2::x(),
            stiffness: 0.0,
            damping: 0.0,
        });
        assert!(matches!(
            AnalyticPlant::new(&spec),
            Err(PlantError::Unsupported(_))
        ));
    }
}
