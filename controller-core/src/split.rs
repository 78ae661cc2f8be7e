//! The 4-channel law split into a master-side and a slave-side controller that talk over a
//! network.
//!
//! The centralised controller ([`crate::DobController`]) reads both arms at one instant. Over a
//! network each side runs where its arm is: the master side evaluates (4) and its observer
//! (18), the slave side (5) and (19), each with its own nominal arm model and its own
//! measurement filters. They exchange only what the laws need of the other side
//! ([`Message`]): position and velocity (for `Δx`, `Δx'` in the law and the observer's
//! coupling `Ψᵀ (Δx' + γ Δx)`), the acceleration (the `s² I` terms of `C1`, `C4` in (10)) and
//! the interaction force (`Δf`), the last two after the sender's filters. A side's own
//! acceleration enters only its own observer; its joint state only its own nominal model.
//!
//! Each side filters its own measurements and sends the filtered values, so every signal is
//! filtered once, where it is measured, as in the centralised controller. With the other side's
//! message of the same instant (a zero-delay channel) the two sides compute what
//! [`crate::DobController`] computes, bit for bit: both run the arithmetic of
//! [`crate::law`].
//!
//! The direction of a message is in its type ([`MasterMessage`] goes to the slave,
//! [`SlaveMessage`] to the master), so a side cannot be handed its own message.

use crate::arm::{CartesianArm, Matrix, Vector};
use crate::controller::{
    ControllerConfig, ControllerError, Measurement, Switches, check_continuous, check_step,
    checked_derived,
};
use crate::filter::FilterCutoffs;
use crate::gains::Gains;
use crate::law::{self, SideName, SideStep, Signals};
use std::marker::PhantomData;
use std::sync::OnceLock;

mod sealed {
    pub trait Sealed {}
    impl Sealed for super::Master {}
    impl Sealed for super::Slave {}
}

/// A side of the system as a type: [`Master`] or [`Slave`].
pub trait Side:
    sealed::Sealed + Copy + Default + std::fmt::Debug + PartialEq + Send + Sync + 'static
{
    /// The other side.
    type Other: Side<Other = Self>;
    /// This side.
    const NAME: SideName;
}

/// The master side (the operator's).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Master;

/// The slave side (the environment's).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Slave;

impl Side for Master {
    type Other = Slave;
    const NAME: SideName = SideName::Master;
}

impl Side for Slave {
    type Other = Master;
    const NAME: SideName = SideName::Slave;
}

/// What side `From` sends to the other side at one instant: its position, velocity, and its
/// acceleration and interaction force after its filters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Message<const N: usize, From> {
    /// The signals.
    pub signals: Signals<N>,
    from: PhantomData<From>,
}

/// The master's message to the slave (`xm`, `x'm`, `x''m`, `fh`).
pub type MasterMessage<const N: usize> = Message<N, Master>;
/// The slave's message to the master (`xs`, `x's`, `x''s`, `fe`).
pub type SlaveMessage<const N: usize> = Message<N, Slave>;

impl<const N: usize, From: Side> Message<N, From> {
    /// A message carrying `signals`.
    pub fn new(signals: Signals<N>) -> Self {
        Self {
            signals,
            from: PhantomData,
        }
    }

    /// Every signal zero.
    pub fn zeros() -> Self {
        Self::new(Signals::zeros())
    }
}

/// Everything that defines one side's controller. The gains are the whole set: `Ψ` of (16)
/// or (17) weighs the two sides' force gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideConfig<const N: usize, A> {
    /// Nominal model of this side's arm.
    pub arm: A,
    /// Gains (both sides').
    pub gains: Gains<N>,
    /// Switches.
    pub switches: Switches,
    /// This side's measurement filters.
    pub filters: FilterCutoffs,
}

/// One side's continuous state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideState<const N: usize> {
    /// Disturbance estimate `d̂` of (18) or (19) (N).
    pub dhat: Vector<N>,
    /// Filtered acceleration (unused when the acceleration filter is off).
    pub acc: Vector<N>,
    /// Filtered interaction force.
    pub force: Vector<N>,
}

impl<const N: usize> SideState<N> {
    /// Observer at zero (the paper's `d̂0 = 0`), filters at the measurement.
    pub fn initial(own: &Measurement<N>) -> Self {
        Self {
            dhat: Vector::zeros(),
            acc: own.xdd,
            force: own.force,
        }
    }
}

/// One evaluation of a side's law: its command and what its observer needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideEvaluation<const N: usize, S> {
    /// `fm` of (4) or `fs` of (5) (N).
    pub f: Vector<N>,
    /// Joint torques `Ĵᵀ f` through the nominal Jacobian (N·m).
    pub tau: Vector<N>,
    /// The disturbance estimate the law used (zero without observers) (N).
    pub dhat: Vector<N>,
    /// `Δx = xm − xs` (m), from this side's position and the one received.
    pub dx: Vector<N>,
    /// `Δx' = x'm − x's` (m/s).
    pub dxd: Vector<N>,
    /// `Δf = fh − fe` (N), of the signals the law used.
    pub df: Vector<N>,
    /// Nominal model of this side's arm at its measured state.
    pub nominal: crate::arm::CartesianModel<N>,
    /// This side's signals as the law used them: what it sends to the other side.
    pub sent: Message<N, S>,
}

/// Partial derivatives of one side's command and message with respect to its measured
/// acceleration and force and the signals it received (the law is affine in them, so they are
/// exact). Composed over a zero-delay channel they give [`crate::Feedthrough`]:
/// `∂fm/∂x''s = received_acc(master) · sent_acc(slave)`, and so on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideFeedthrough<const N: usize> {
    /// `∂f/∂(own measured force)`: `(M̂xm Cmf − I) a_f` (master), `(I − M̂xs Csf) a_f`
    /// (slave), `a_f` the force filter's feedthrough ([`Self::sent_force`]).
    pub own_force: Matrix<N>,
    /// `∂f/∂(received acceleration) = α M̂x`.
    pub received_acc: Matrix<N>,
    /// `∂f/∂(received force)`: `−M̂xm Cmf` (master), `M̂xs Csf` (slave).
    pub received_force: Matrix<N>,
    /// `∂(sent acceleration)/∂(own measured acceleration)` (times `I`): 1 unfiltered, 0 in
    /// the `zoh_state` form, `1 − e^{−ωc h}` in the `digital` form.
    pub sent_acc: f64,
    /// `∂(sent force)/∂(own measured force)` (times `I`), likewise.
    pub sent_force: f64,
}

/// The controller of side `S` with nominal arm model `A`.
///
/// Equality compares the configuration; the cached step constants are not part of it.
#[derive(Debug, Clone)]
pub struct SideController<const N: usize, A, S> {
    config: SideConfig<N, A>,
    /// The left factor of `Ψ` in (16) or (17).
    psi_left: Matrix<N>,
    /// `α` of (4)–(5).
    acc_terms: f64,
    /// The current sample's weights in the signals the law reads ([`law::feed_weights`]).
    feed: [f64; 2],
    /// The constants of the first step size advanced with ([`law::with_step`]).
    step: OnceLock<SideStep<N>>,
    side: PhantomData<S>,
}

/// The master side's controller.
pub type MasterSide<const N: usize, A> = SideController<N, A, Master>;
/// The slave side's controller.
pub type SlaveSide<const N: usize, A> = SideController<N, A, Slave>;

impl<const N: usize, A: PartialEq, S> PartialEq for SideController<N, A, S> {
    fn eq(&self, other: &Self) -> bool {
        self.config == other.config
    }
}

/// The two sides of the centralised controller `config` describes (each with its own nominal
/// arm, both with the same gains, switches and filter settings).
pub fn split<const N: usize, AM: CartesianArm<N>, AS: CartesianArm<N>>(
    config: ControllerConfig<N, AM, AS>,
) -> Result<(MasterSide<N, AM>, SlaveSide<N, AS>), ControllerError> {
    let ControllerConfig {
        master,
        slave,
        gains,
        switches,
        filters,
    } = config;
    Ok((
        SideController::new(SideConfig {
            arm: master,
            gains,
            switches,
            filters,
        })?,
        SideController::new(SideConfig {
            arm: slave,
            gains,
            switches,
            filters,
        })?,
    ))
}

impl<const N: usize, A: CartesianArm<N>, S: Side> SideController<N, A, S> {
    /// Builds one side; fails as [`crate::DobController::new`] does.
    pub fn new(config: SideConfig<N, A>) -> Result<Self, ControllerError> {
        let derived = checked_derived(&config.gains, &config.filters)?;
        Ok(Self {
            psi_left: match S::NAME {
                SideName::Master => derived.psi_m_left,
                SideName::Slave => derived.psi_s_left,
            },
            acc_terms: if config.switches.acceleration_terms {
                1.0
            } else {
                0.0
            },
            feed: law::feed_weights(&config.filters),
            step: OnceLock::new(),
            side: PhantomData,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SideConfig<N, A> {
        &self.config
    }

    /// This side's gains `(observer L, force reflection C)`: `(Lm, Cmf)` or `(Ls, Csf)`.
    fn side_gains(&self) -> (&Matrix<N>, &Matrix<N>) {
        let g = &self.config.gains;
        match S::NAME {
            SideName::Master => (&g.lm, &g.cmf),
            SideName::Slave => (&g.ls, &g.csf),
        }
    }

    /// What this side sends at the measurement `own` with its state `state`: its position,
    /// velocity and its filters' outputs. Needs nothing from the other side.
    #[inline]
    pub fn message(&self, state: &SideState<N>, own: &Measurement<N>) -> Message<N, S> {
        let f = &self.config.filters;
        let [wa, wf] = self.feed;
        Message::new(Signals {
            x: own.x,
            xd: own.xd,
            acc: law::filter_read(f.form, f.acceleration_hz, wa, &state.acc, &own.xdd),
            force: law::filter_read(f.form, f.force_hz, wf, &state.force, &own.force),
        })
    }

    /// Evaluates this side's law at its measurement `own` with the message last received
    /// from the other side. Fails on a non-finite measurement or message, or a pose where
    /// the nominal model cannot be evaluated.
    #[inline]
    pub fn evaluate(
        &self,
        state: &SideState<N>,
        own: &Measurement<N>,
        received: &Message<N, S::Other>,
    ) -> Result<SideEvaluation<N, S>, ControllerError> {
        let side = S::NAME.name();
        if !own.all_finite()
            && let Some(signal) = own.first_non_finite()
        {
            return Err(ControllerError::NonFinite { side, signal });
        }
        if let Some(signal) = received.signals.first_non_finite() {
            return Err(ControllerError::NonFiniteMessage {
                from: S::NAME.other().name(),
                signal,
            });
        }
        let nominal = self
            .config
            .arm
            .cartesian(&own.q, &own.qd)
            .map_err(|e| match S::NAME {
                SideName::Master => ControllerError::Master(e),
                SideName::Slave => ControllerError::Slave(e),
            })?;
        let sent = self.message(state, own);
        let dhat = if self.config.switches.observer {
            state.dhat
        } else {
            Vector::zeros()
        };
        let out = law::command(
            S::NAME,
            &self.config.gains,
            self.acc_terms,
            &nominal,
            &sent.signals,
            &received.signals,
            &dhat,
        );
        Ok(SideEvaluation {
            f: out.f,
            tau: nominal.jacobian.transpose() * out.f,
            dhat,
            dx: out.dx,
            dxd: out.dxd,
            df: out.df,
            nominal,
            sent,
        })
    }

    /// Exact partial derivatives of the command and the message at this evaluation.
    pub fn feedthrough(&self, ev: &SideEvaluation<N, S>) -> SideFeedthrough<N> {
        let (_, cf) = self.side_gains();
        let [acc, force] = self.feed;
        let eye = Matrix::<N>::identity();
        let mx = &ev.nominal.mx;
        let (own_force, received_force) = match S::NAME {
            SideName::Master => ((mx * cf - eye) * force, -(mx * cf)),
            SideName::Slave => ((eye - mx * cf) * force, mx * cf),
        };
        SideFeedthrough {
            own_force,
            received_acc: mx * self.acc_terms,
            received_force,
            sent_acc: acc,
            sent_force: force,
        }
    }

    /// `Ψ` of (16) or (17) with the nominal model.
    pub fn psi(&self, ev: &SideEvaluation<N, S>) -> Matrix<N> {
        self.psi_left * ev.nominal.mx_inv
    }

    /// The observer's `(w, c)` for the evaluation's own command.
    fn observer_terms(&self, ev: &SideEvaluation<N, S>) -> (Vector<N>, Vector<N>) {
        let sent = &ev.sent.signals;
        law::observer_terms(
            S::NAME,
            self.config.gains.gamma,
            &self.psi(ev),
            &ev.nominal,
            (&sent.acc, &sent.force),
            &ev.f,
            (&ev.dx, &ev.dxd),
        )
    }

    /// Advances the state exactly over `h` with the measurement, the received message and the
    /// command held, as [`crate::DobController::advance`] does for both sides.
    pub fn advance(
        &self,
        state: &SideState<N>,
        own: &Measurement<N>,
        ev: &SideEvaluation<N, S>,
        h: f64,
    ) -> Result<SideState<N>, ControllerError> {
        let filters = &self.config.filters;
        check_step(filters, h)?;
        let (l, _) = self.side_gains();
        Ok(law::with_step(
            &self.step,
            h,
            |c| c.h,
            || SideStep::new(l, filters, h),
            |c| {
                let mut next = *state;
                if self.config.switches.observer {
                    let (w, cpl) = self.observer_terms(ev);
                    next.dhat = law::observer_step(c, l, &state.dhat, (&w, &cpl));
                }
                let sent = &ev.sent.signals;
                [next.acc, next.force] = law::filters_advance(
                    filters,
                    c,
                    [&state.acc, &state.force],
                    [&own.xdd, &own.force],
                    [&sent.acc, &sent.force],
                );
                next
            },
        ))
    }

    /// Time derivative of the state in continuous time: the observer with the evaluation's
    /// own command, the filters `y' = ωc (u − y)` (the `zoh_state` form only, as
    /// [`crate::DobController::state_derivative`]).
    pub fn state_derivative(
        &self,
        state: &SideState<N>,
        own: &Measurement<N>,
        ev: &SideEvaluation<N, S>,
    ) -> Result<SideState<N>, ControllerError> {
        let f = &self.config.filters;
        check_continuous(f)?;
        let (l, _) = self.side_gains();
        let dhat = if self.config.switches.observer {
            let (w, c) = self.observer_terms(ev);
            law::observer_rate(l, &state.dhat, (&w, &c))
        } else {
            Vector::zeros()
        };
        let rate = |fc: Option<f64>, y: &Vector<N>, u: &Vector<N>| match fc {
            Some(fc) => (u - y) * crate::filter::angular(fc),
            None => Vector::zeros(),
        };
        Ok(SideState {
            dhat,
            acc: rate(f.acceleration_hz, &state.acc, &own.xdd),
            force: rate(f.force_hz, &state.force, &own.force),
        })
    }
}

#[cfg(test)]
mod tests;
