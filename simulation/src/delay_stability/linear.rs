//! The loop linearised at an operating point, one side at a time.
//!
//! A side is its arm with the hand or the environment and its half of the controller
//! ([`teleop_core::split`]); its input is the message it receives, its output the message it
//! sends. Linearised at the operating point each side is a linear system
//! `x' = A x + B w`, `y = C x + D w` (continuous) or `S_{k+1} = A S_k + B w_k`,
//! `y_k = C S_k + D w_k` (sampled), built here from the model's own functions: the arm's
//! equations of motion with the interaction ([`crate::arm_site::ArmSite`]: friction, hand or
//! environment forces, attached masses) and the side controller's law, observer and filters.
//! The derivatives are central differences (exact up to round-off for the parts that are
//! affine: the law in the measured signals, the observer, the filters; second order in the
//! step for the arm's dynamics and the friction, whose regularised `tanh(q̇/ε)` is linear for
//! `|q̇| ≪ ε`, so the steps in `q̇` are far below `ε`).
//!
//! The continuous model is the continuous controller: filters in the `zoh_state` form (their
//! only continuous form), the local acceleration–force loop solved exactly. The sampled model
//! is the sampled loop of [`crate::closed_loop::run_sampled`]: at `t_k` the side reads its arm
//! (acceleration and force realised under the previous command, so the previous command is a
//! state), evaluates its law with the message received, advances its observer and filters
//! exactly as the controller does, and the arm moves over the period under the held command:
//! the arm's linearised dynamics discretised exactly with the command held (matrix
//! exponential), independent of the simulator's integrator.

use crate::analytic_plant::{AnalyticArm, JointState};
use crate::arm_site::ArmSite;
use crate::family::ArmFamily;
use crate::site::{SiteCommand, SiteInteraction};
use nalgebra::{DMatrix, DVector};
use teleop_core::split::{Message, Side, SideController, SideEvaluation, SideState};
use teleop_core::{CartesianArm, ControllerError, Measurement, Signals, Vector};

/// Why a linearisation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinearError {
    /// The arm model cannot be evaluated there.
    #[error("{side} arm: {source}")]
    Arm {
        /// `"master"` or `"slave"`.
        side: &'static str,
        /// The model's error.
        source: teleop_core::ArmError,
    },
    /// The controller refused the state.
    #[error("{0}")]
    Controller(#[from] ControllerError),
    /// A linear solve failed.
    #[error("{0}")]
    Singular(String),
    /// The equilibrium search did not converge.
    #[error("no equilibrium found: {0}")]
    NoEquilibrium(String),
}

/// One side's linear model: `x' = A x + B w`, `y = C x + D w` (or the sampled counterpart).
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    /// `A`.
    pub a: DMatrix<f64>,
    /// `B`.
    pub b: DMatrix<f64>,
    /// `C`.
    pub c: DMatrix<f64>,
    /// `D`.
    pub d: DMatrix<f64>,
}

/// Which parts of a side's controller state evolve (an observer that is off, a signal without
/// a filter, keeps a constant state that is not part of the dynamics).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Parts {
    /// The observer estimate `d̂`.
    pub observer: bool,
    /// The acceleration filter state.
    pub acc: bool,
    /// The force filter state.
    pub force: bool,
}

impl Parts {
    /// The parts of a side controller.
    pub fn of<const N: usize, A, S>(c: &SideController<N, A, S>) -> Self
    where
        A: CartesianArm<N>,
        S: Side,
    {
        let cfg = c.config();
        Self {
            observer: cfg.switches.observer,
            acc: cfg.filters.acceleration_hz.is_some(),
            force: cfg.filters.force_hz.is_some(),
        }
    }

    fn flags(self) -> [bool; 3] {
        [self.observer, self.acc, self.force]
    }

    /// Number of state entries for `N` joints.
    pub fn len(self, n: usize) -> usize {
        self.flags().iter().filter(|&&f| f).count() * n
    }

    /// Whether no part evolves.
    pub fn is_empty(self) -> bool {
        !self.flags().iter().any(|&f| f)
    }

    /// The evolving parts of `s` appended to `out`.
    fn pack<const N: usize>(self, s: &SideState<N>, out: &mut Vec<f64>) {
        for (on, v) in self.flags().into_iter().zip([&s.dhat, &s.acc, &s.force]) {
            if on {
                out.extend(v.iter());
            }
        }
    }

    /// `template` with its evolving parts read from `v` (from `start`); returns the next
    /// index.
    fn unpack<const N: usize>(
        self,
        v: &[f64],
        start: usize,
        template: &SideState<N>,
    ) -> (SideState<N>, usize) {
        let mut s = *template;
        let mut i = start;
        for (on, part) in self
            .flags()
            .into_iter()
            .zip([&mut s.dhat, &mut s.acc, &mut s.force])
        {
            if on {
                *part = Vector::<N>::from_fn(|r, _| v[i + r]);
                i += N;
            }
        }
        (s, i)
    }
}

/// A message as a vector `[x, x', x'', f]` (`4N`).
pub fn message_vector<const N: usize>(s: &Signals<N>) -> DVector<f64> {
    DVector::from_iterator(
        4 * N,
        s.named().into_iter().flat_map(|(_, v)| v.iter().copied()),
    )
}

/// The message of a vector `[x, x', x'', f]`.
pub fn vector_message<const N: usize, From: Side>(v: &[f64]) -> Message<N, From> {
    let part = |k: usize| Vector::<N>::from_fn(|r, _| v[k * N + r]);
    Message::new(Signals {
        x: part(0),
        xd: part(1),
        acc: part(2),
        force: part(3),
    })
}

/// One side at one operating point: its arm and what it touches, its controller, the time at
/// which the exogenous forces are taken (held constant from then on).
#[derive(Debug, Clone)]
pub struct SideLoop<const N: usize, F: ArmFamily<N>, A, S> {
    /// The true arm.
    pub arm: AnalyticArm<N, F>,
    /// Hand or environment.
    pub interaction: SiteInteraction<N>,
    /// The side's controller.
    pub controller: SideController<N, A, S>,
    /// Time of the exogenous forces (s).
    pub time: f64,
}

/// The side's operating point: joint state, the command it holds, its controller state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SidePoint<const N: usize> {
    /// Joint positions and velocities.
    pub joints: JointState<N>,
    /// The command (Cartesian force, N).
    pub command: Vector<N>,
    /// The controller state.
    pub state: SideState<N>,
}

/// Central differences of `f` at `x0` with steps `steps`.
pub fn jacobian(
    x0: &DVector<f64>,
    steps: &[f64],
    mut f: impl FnMut(&DVector<f64>) -> Result<DVector<f64>, LinearError>,
) -> Result<DMatrix<f64>, LinearError> {
    let mut cols = Vec::with_capacity(x0.len());
    for (j, &h) in steps.iter().enumerate() {
        let (mut xp, mut xm) = (x0.clone(), x0.clone());
        xp[j] += h;
        xm[j] -= h;
        cols.push((f(&xp)? - f(&xm)?) / (2.0 * h));
    }
    Ok(DMatrix::from_columns(&cols))
}

/// Difference steps: `1e-6` rad for angles, `1e-8` rad/s for joint velocities (far inside
/// the friction's linear range `|q̇| ≪ ε`), `1e-4` for forces, filter states and commands
/// (affine there), `1e-6` for message positions and velocities.
const STEP_Q: f64 = 1e-6;
const STEP_QD: f64 = 1e-8;
const STEP_AFFINE: f64 = 1e-4;

impl<const N: usize, F, A, S> SideLoop<N, F, A, S>
where
    F: ArmFamily<N>,
    A: CartesianArm<N>,
    S: Side,
{
    fn site(&self, f: &Vector<N>) -> ArmSite<'_, N, F> {
        ArmSite {
            arm: &self.arm,
            interaction: self.interaction.as_interaction(),
            command: SiteCommand {
                f: *f,
                tau: Vector::<N>::zeros(),
            },
        }
    }

    fn arm_error(&self, source: teleop_core::ArmError) -> LinearError {
        LinearError::Arm {
            side: S::NAME.name(),
            source,
        }
    }

    /// The reading of the side's sensors at `joints` under the command `f`.
    pub fn measurement(
        &self,
        joints: &JointState<N>,
        f: &Vector<N>,
    ) -> Result<Measurement<N>, LinearError> {
        let site = self.site(f);
        let resp = site
            .response(joints, self.time)
            .map_err(|e| self.arm_error(e))?;
        Ok(site.sensors(joints, &resp, self.time).measurement())
    }

    /// Joint accelerations at `joints` under the command `f`.
    pub fn qdd(&self, joints: &JointState<N>, f: &Vector<N>) -> Result<Vector<N>, LinearError> {
        let site = self.site(f);
        let resp = site
            .response(joints, self.time)
            .map_err(|e| self.arm_error(e))?;
        Ok(site.qdd(&resp))
    }

    /// The command and measurement of the continuous loop at `joints` with the controller
    /// state `state` and the message `w`: the acceleration–force loop solved exactly (the
    /// command is affine in the measured force, the measured force in the command).
    pub fn solve_local(
        &self,
        joints: &JointState<N>,
        state: &SideState<N>,
        w: &Message<N, S::Other>,
    ) -> Result<(Measurement<N>, SideEvaluation<N, S>), LinearError> {
        let command =
            |f: &Vector<N>| -> Result<(Measurement<N>, SideEvaluation<N, S>), LinearError> {
                let m = self.measurement(joints, f)?;
                Ok((m, self.controller.evaluate(state, &m, w)?))
            };
        let zero = Vector::<N>::zeros();
        let u0 = command(&zero)?.1.f;
        let mut d = DMatrix::<f64>::zeros(N, N);
        for j in 0..N {
            let mut e = zero;
            e[j] = 1.0;
            let uj = command(&e)?.1.f;
            for i in 0..N {
                d[(i, j)] = uj[i] - u0[i];
            }
        }
        let lhs = DMatrix::<f64>::identity(N, N) - d;
        let rhs = DVector::from_iterator(N, u0.iter().copied());
        let f = lhs
            .lu()
            .solve(&rhs)
            .ok_or_else(|| LinearError::Singular(format!("{} local loop", S::NAME.name())))?;
        command(&Vector::<N>::from_fn(|i, _| f[i]))
    }

    /// The continuous model's state `[q, q', parts]` at `(joints, state)`.
    pub fn continuous_state(&self, joints: &JointState<N>, state: &SideState<N>) -> DVector<f64> {
        let mut v: Vec<f64> = joints.q.iter().chain(joints.qd.iter()).copied().collect();
        Parts::of(&self.controller).pack(state, &mut v);
        DVector::from_vec(v)
    }

    /// `(joints, state)` of a continuous state vector, the parts that do not evolve taken
    /// from `template`.
    pub fn split_continuous(
        &self,
        x: &[f64],
        template: &SideState<N>,
    ) -> (JointState<N>, SideState<N>) {
        let joints = JointState {
            q: Vector::<N>::from_fn(|r, _| x[r]),
            qd: Vector::<N>::from_fn(|r, _| x[N + r]),
        };
        (
            joints,
            Parts::of(&self.controller).unpack(x, 2 * N, template).0,
        )
    }

    /// The continuous loop's rate and the message sent, at state `x` (with `template` for
    /// the parts that do not evolve) and message received `w`.
    pub fn continuous(
        &self,
        x: &[f64],
        template: &SideState<N>,
        w: &Message<N, S::Other>,
    ) -> Result<(DVector<f64>, Signals<N>), LinearError> {
        let (joints, state) = self.split_continuous(x, template);
        let (m, ev) = self.solve_local(&joints, &state, w)?;
        let qdd = self.qdd(&joints, &ev.f)?;
        let rate = self.controller.state_derivative(&state, &m, &ev)?;
        let mut v: Vec<f64> = joints.qd.iter().chain(qdd.iter()).copied().collect();
        Parts::of(&self.controller).pack(&rate, &mut v);
        Ok((DVector::from_vec(v), ev.sent.signals))
    }

    /// Difference steps for a continuous state.
    fn continuous_steps(&self) -> Vec<f64> {
        let parts = Parts::of(&self.controller).len(N);
        let mut s = vec![STEP_Q; N];
        s.extend(std::iter::repeat_n(STEP_QD, N));
        s.extend(std::iter::repeat_n(STEP_AFFINE, parts));
        s
    }

    /// Difference steps for a message.
    fn message_steps() -> Vec<f64> {
        let mut s = vec![STEP_Q; 2 * N];
        s.extend(std::iter::repeat_n(STEP_AFFINE, 2 * N));
        s
    }

    /// The continuous model linearised at `point` with the message `w0` received there.
    pub fn continuous_model(
        &self,
        point: &SidePoint<N>,
        w0: &Message<N, S::Other>,
    ) -> Result<StateSpace, LinearError> {
        let x0 = self.continuous_state(&point.joints, &point.state);
        let t = &point.state;
        let w0v = message_vector(&w0.signals);
        let a = jacobian(&x0, &self.continuous_steps(), |x| {
            Ok(self.continuous(x.as_slice(), t, w0)?.0)
        })?;
        let c = jacobian(&x0, &self.continuous_steps(), |x| {
            Ok(message_vector(&self.continuous(x.as_slice(), t, w0)?.1))
        })?;
        let b = jacobian(&w0v, &Self::message_steps(), |w| {
            Ok(self
                .continuous(x0.as_slice(), t, &vector_message(w.as_slice()))?
                .0)
        })?;
        let d = jacobian(&w0v, &Self::message_steps(), |w| {
            let sent = self
                .continuous(x0.as_slice(), t, &vector_message(w.as_slice()))?
                .1;
            Ok(message_vector(&sent))
        })?;
        Ok(StateSpace { a, b, c, d })
    }

    /// One sampled period's controller step at the sampled state `[q, q', u_prev, parts]`:
    /// `(u, parts after the step, message sent)`.
    fn controller_step(
        &self,
        s: &[f64],
        template: &SideState<N>,
        w: &Message<N, S::Other>,
        h: f64,
    ) -> Result<(Vector<N>, SideState<N>, Signals<N>), LinearError> {
        let joints = JointState {
            q: Vector::<N>::from_fn(|r, _| s[r]),
            qd: Vector::<N>::from_fn(|r, _| s[N + r]),
        };
        let u_prev = Vector::<N>::from_fn(|r, _| s[2 * N + r]);
        let (state, _) = Parts::of(&self.controller).unpack(s, 3 * N, template);
        let m = self.measurement(&joints, &u_prev)?;
        let ev = self.controller.evaluate(&state, &m, w)?;
        let next = self.controller.advance(&state, &m, &ev, h)?;
        Ok((ev.f, next, ev.sent.signals))
    }

    /// The sampled model's state at the operating point.
    pub fn sampled_state(&self, point: &SidePoint<N>) -> DVector<f64> {
        let mut v: Vec<f64> = point
            .joints
            .q
            .iter()
            .chain(point.joints.qd.iter())
            .chain(point.command.iter())
            .copied()
            .collect();
        Parts::of(&self.controller).pack(&point.state, &mut v);
        DVector::from_vec(v)
    }

    /// The sampled loop at period `h` linearised at `point` with the message `w0` received
    /// there: state `[q, q', u_prev, parts]`.
    pub fn sampled_model(
        &self,
        point: &SidePoint<N>,
        w0: &Message<N, S::Other>,
        h: f64,
    ) -> Result<StateSpace, LinearError> {
        let parts = Parts::of(&self.controller);
        let np = parts.len(N);
        let dim = 3 * N + np;
        // The arm: z' = Ap z + Bp u about (joints, command), discretised exactly with u held.
        let z0 = DVector::from_iterator(
            2 * N,
            point.joints.q.iter().chain(point.joints.qd.iter()).copied(),
        );
        let rate = |z: &DVector<f64>, u: &Vector<N>| -> Result<DVector<f64>, LinearError> {
            let j = JointState {
                q: Vector::<N>::from_fn(|r, _| z[r]),
                qd: Vector::<N>::from_fn(|r, _| z[N + r]),
            };
            let qdd = self.qdd(&j, u)?;
            Ok(DVector::from_iterator(
                2 * N,
                j.qd.iter().chain(qdd.iter()).copied(),
            ))
        };
        let mut zsteps = vec![STEP_Q; N];
        zsteps.extend(std::iter::repeat_n(STEP_QD, N));
        let ap = jacobian(&z0, &zsteps, |z| rate(z, &point.command))?;
        let u0 = DVector::from_iterator(N, point.command.iter().copied());
        let bp = jacobian(&u0, &vec![STEP_AFFINE; N], |u| {
            rate(&z0, &Vector::<N>::from_fn(|r, _| u[r]))
        })?;
        let mut aug = DMatrix::<f64>::zeros(3 * N, 3 * N);
        aug.view_mut((0, 0), (2 * N, 2 * N)).copy_from(&(&ap * h));
        aug.view_mut((0, 2 * N), (2 * N, N)).copy_from(&(&bp * h));
        let e = aug.exp();
        let phi = e.view((0, 0), (2 * N, 2 * N)).into_owned();
        let gamma = e.view((0, 2 * N), (2 * N, N)).into_owned();

        // The controller's step, differentiated in the sampled state and the message.
        let s0 = self.sampled_state(point);
        let t = &point.state;
        let mut ssteps = zsteps.clone();
        ssteps.extend(std::iter::repeat_n(STEP_AFFINE, N + np));
        let outputs = |s: &[f64], w: &Message<N, S::Other>| -> Result<DVector<f64>, LinearError> {
            let (u, next, y) = self.controller_step(s, t, w, h)?;
            let mut v: Vec<f64> = u.iter().copied().collect();
            parts.pack(&next, &mut v);
            v.extend(message_vector(&y).iter());
            Ok(DVector::from_vec(v))
        };
        let ds = jacobian(&s0, &ssteps, |s| outputs(s.as_slice(), w0))?;
        let w0v = message_vector(&w0.signals);
        let dw = jacobian(&w0v, &Self::message_steps(), |w| {
            outputs(s0.as_slice(), &vector_message(w.as_slice()))
        })?;
        // Rows of `outputs`: u (N), parts (np), message (4N).
        let (us, uw) = (ds.rows(0, N), dw.rows(0, N));
        let mut a = DMatrix::<f64>::zeros(dim, dim);
        let mut b = DMatrix::<f64>::zeros(dim, 4 * N);
        // Joints: z_{k+1} = Φ z_k + Γ u_k.
        a.view_mut((0, 0), (2 * N, 2 * N)).copy_from(&phi);
        let gu = &gamma * us;
        let mut top = a.rows_mut(0, 2 * N);
        top += gu;
        b.rows_mut(0, 2 * N).copy_from(&(&gamma * uw));
        // The command becomes the held one.
        a.rows_mut(2 * N, N).copy_from(&us);
        b.rows_mut(2 * N, N).copy_from(&uw);
        // The controller's parts.
        a.rows_mut(3 * N, np).copy_from(&ds.rows(N, np));
        b.rows_mut(3 * N, np).copy_from(&dw.rows(N, np));
        Ok(StateSpace {
            a,
            b,
            c: ds.rows(N + np, 4 * N).into_owned(),
            d: dw.rows(N + np, 4 * N).into_owned(),
        })
    }
}
