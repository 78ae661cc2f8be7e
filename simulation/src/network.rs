//! Teleoperation over a network: the split controller's two sides with a channel in each
//! direction, as one controller of the sampled loop.
//!
//! ```text
//!  master site ──x_m, ẋ_m, ẍ_m, f_h──▶ master side ──message──▶ [channel →] ──▶ slave side
//!   (arm, hand)  ◀───────── f_m ──────   (4), (18)                             (5), (19)
//!                                            ▲                                      │
//!                                            └──── [← channel] ◀──message───────────┘
//!  slave site ──x_s, ẋ_s, ẍ_s, f_e──▶ slave side;  slave side ── f_s ──▶ slave site
//! ```
//!
//! [`NetworkedController`] holds both sides ([`teleop_core::split`]) and both channels
//! ([`crate::channel`]) and is a [`SampledController`] (any plant, through
//! [`crate::closed_loop::run_sampled`]) and a co-simulation controller component (any
//! coupling of [`crate::cosim::run`], the exact one included). Every controller period `t_k`:
//! each side reads its own arm, forms its message; each channel delivers what the other side
//! receives at `t_k` ([`crate::channel::Channel::peek`]); each side evaluates its law; when the
//! period is stepped, the messages of `t_k` are handed to the channels and each side's state
//! advances. With ideal channels the run is the centralised controller's, bit for bit
//! ([`run_networked`] against [`crate::closed_loop::run_sampled`]).
//!
//! The channels start holding each side's first message (a constant history: the system is
//! taken to have rested in its initial state before the start).

use crate::channel::{Channel, ChannelError, ChannelSpec};
use crate::closed_loop::{
    ControllerOutputs, LoopSettings, NominalModels, SampledController, SimError, Trajectory,
    run_sampled,
};
use crate::cosim::{Component, ControllerComponent, ControllerFeedthrough, ControllerInputs};
use crate::family::ArmFamily;
use crate::plant::Plant;
use serde::{Deserialize, Serialize};
use teleop_core::split::{
    Master, MasterMessage, MasterSide, SideConfig, SideEvaluation, SideState, Slave, SlaveMessage,
    SlaveSide,
};
use teleop_core::{CartesianArm, ControllerError, Measurement};

/// Both directions of the link.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkSpec {
    /// Master → slave.
    #[serde(default)]
    pub to_slave: ChannelSpec,
    /// Slave → master.
    #[serde(default)]
    pub to_master: ChannelSpec,
}

impl NetworkSpec {
    /// A lossless link with constant one-way delays (s).
    pub fn constant(to_slave: f64, to_master: f64) -> Self {
        let delay = |delay| ChannelSpec {
            delay,
            ..ChannelSpec::default()
        };
        Self {
            to_slave: delay(to_slave),
            to_master: delay(to_master),
        }
    }
}

/// Draw streams of the two directions (independent draws with one seed).
const TO_SLAVE: u64 = 0;
const TO_MASTER: u64 = 1;

/// One period's evaluation of both sides.
#[derive(Debug, Clone, Copy)]
struct Evaluated<const N: usize> {
    master: SideEvaluation<N, Master>,
    slave: SideEvaluation<N, Slave>,
    /// Whether the slave read the master's message of this very period (zero delay), and the
    /// master the slave's.
    passes: [bool; 2],
}

/// Both sides of the split controller with a channel in each direction (module docs).
#[derive(Debug, Clone)]
pub struct NetworkedController<const N: usize, A> {
    master: MasterSide<N, A>,
    slave: SlaveSide<N, A>,
    /// The sides without filters: the feedthrough while the filters follow their inputs.
    unfiltered: (MasterSide<N, A>, SlaveSide<N, A>),
    spec: NetworkSpec,
    period: f64,
    to_slave: Channel<MasterMessage<N>>,
    to_master: Channel<SlaveMessage<N>>,
    states: (SideState<N>, SideState<N>),
    /// States to start from instead of the paper's (observers at zero, filters at the first
    /// measurements): an operating point.
    start: Option<(SideState<N>, SideState<N>)>,
    inputs: (Measurement<N>, Measurement<N>),
    evaluated: Option<Evaluated<N>>,
    /// The controller period being evaluated (the channels' tick).
    tick: u64,
    time: f64,
    initialized: bool,
}

/// A side's configuration with its filters off.
fn without_filters<const N: usize, A: Copy>(c: &SideConfig<N, A>) -> SideConfig<N, A> {
    let mut c = *c;
    c.filters.acceleration_hz = None;
    c.filters.force_hz = None;
    c
}

fn channel_error(e: ChannelError) -> SimError {
    SimError::Settings(e.to_string())
}

impl<const N: usize, A: CartesianArm<N> + Copy> NetworkedController<N, A> {
    /// Both sides over the link `spec`, run at the controller period `period` (s).
    pub fn new(
        master: MasterSide<N, A>,
        slave: SlaveSide<N, A>,
        spec: NetworkSpec,
        period: f64,
    ) -> Result<Self, SimError> {
        let zero = Measurement::zeros();
        let (sm, ss) = (SideState::initial(&zero), SideState::initial(&zero));
        let to_slave = Channel::new(&spec.to_slave, period, TO_SLAVE, MasterMessage::zeros())
            .map_err(|e| SimError::Settings(format!("network to_slave: {e}")))?;
        let to_master = Channel::new(&spec.to_master, period, TO_MASTER, SlaveMessage::zeros())
            .map_err(|e| SimError::Settings(format!("network to_master: {e}")))?;
        let err = |source| SimError::Controller { time: 0.0, source };
        let unfiltered = (
            MasterSide::new(without_filters(master.config())).map_err(err)?,
            SlaveSide::new(without_filters(slave.config())).map_err(err)?,
        );
        Ok(Self {
            master,
            slave,
            unfiltered,
            spec,
            period,
            to_slave,
            to_master,
            states: (sm, ss),
            start: None,
            inputs: (zero, zero),
            evaluated: None,
            tick: 0,
            time: 0.0,
            initialized: false,
        })
    }

    /// Starts from these side states instead of the paper's (an operating point: the
    /// observers' estimates and the filters at their equilibrium values).
    pub fn starting_from(mut self, master: SideState<N>, slave: SideState<N>) -> Self {
        self.start = Some((master, slave));
        self
    }

    /// The sides' states.
    pub fn states(&self) -> &(SideState<N>, SideState<N>) {
        &self.states
    }

    /// The link.
    pub fn spec(&self) -> &NetworkSpec {
        &self.spec
    }

    /// Both sides' states at the start, from the first measurements.
    fn start_states(&self, m: &Measurement<N>, s: &Measurement<N>) -> (SideState<N>, SideState<N>) {
        self.start
            .unwrap_or((SideState::initial(m), SideState::initial(s)))
    }

    /// Starts at `t0` with the first measurements: the states, and the channels holding the
    /// first messages.
    fn start_at(
        &mut self,
        t0: f64,
        m: &Measurement<N>,
        s: &Measurement<N>,
    ) -> Result<(), SimError> {
        self.states = self.start_states(m, s);
        self.inputs = (*m, *s);
        let first_m = self.master.message(&self.states.0, m);
        let first_s = self.slave.message(&self.states.1, s);
        self.to_slave = Channel::new(&self.spec.to_slave, self.period, TO_SLAVE, first_m)
            .map_err(channel_error)?;
        self.to_master = Channel::new(&self.spec.to_master, self.period, TO_MASTER, first_s)
            .map_err(channel_error)?;
        self.evaluated = None;
        self.tick = 0;
        self.time = t0;
        Ok(())
    }

    /// Both sides' evaluations at the current inputs (cached until the inputs or the state
    /// change). Before initialization ends the states follow the inputs and each side reads
    /// the other's current message (the channels' history is the first message).
    fn current(&mut self) -> Result<Evaluated<N>, SimError> {
        if let Some(e) = self.evaluated {
            return Ok(e);
        }
        let (m, s) = self.inputs;
        let (sm, ss) = if self.initialized {
            self.states
        } else {
            self.start_states(&m, &s)
        };
        let to_slave = self.master.message(&sm, &m);
        let to_master = self.slave.message(&ss, &s);
        let (at_slave, at_master) = if self.initialized {
            let k = self.tick;
            (
                self.to_slave.peek(k, &to_slave),
                self.to_master.peek(k, &to_master),
            )
        } else {
            (
                crate::channel::Delivery {
                    value: to_slave,
                    passes_through: true,
                },
                crate::channel::Delivery {
                    value: to_master,
                    passes_through: true,
                },
            )
        };
        let time = self.time;
        let err = |source: ControllerError| SimError::Controller { time, source };
        let e = Evaluated {
            master: self
                .master
                .evaluate(&sm, &m, &at_master.value)
                .map_err(err)?,
            slave: self.slave.evaluate(&ss, &s, &at_slave.value).map_err(err)?,
            passes: [at_slave.passes_through, at_master.passes_through],
        };
        self.evaluated = Some(e);
        Ok(e)
    }

    fn outputs_of(e: &Evaluated<N>) -> ControllerOutputs<N> {
        ControllerOutputs {
            fm: e.master.f,
            fs: e.slave.f,
            tau_m: e.master.tau,
            tau_s: e.slave.tau,
            dhat_m: e.master.dhat,
            dhat_s: e.slave.dhat,
        }
    }

    /// Hands this period's messages to the channels and advances both sides over `h`.
    fn advance(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        if (h - self.period).abs() > 1e-9 * self.period {
            return Err(SimError::Settings(format!(
                "the network's channels tick at the controller period {} s: cannot step by {h} s",
                self.period
            )));
        }
        self.time = t;
        let e = self.current()?;
        let k = self.tick;
        self.to_slave.send(k, e.master.sent);
        self.to_master.send(k, e.slave.sent);
        let (m, s) = &self.inputs;
        let err = |source| SimError::Controller { time: t, source };
        let sm = self
            .master
            .advance(&self.states.0, m, &e.master, h)
            .map_err(err)?;
        let ss = self
            .slave
            .advance(&self.states.1, s, &e.slave, h)
            .map_err(err)?;
        self.states = (sm, ss);
        self.evaluated = None;
        self.tick += 1;
        self.time = t + h;
        Ok(())
    }
}

impl<const N: usize, A: CartesianArm<N> + Copy> SampledController<N, A>
    for NetworkedController<N, A>
{
    fn initialize(
        &mut self,
        t0: f64,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<(), SimError> {
        self.start_at(t0, master, slave)?;
        self.initialized = true;
        Ok(())
    }

    fn outputs(
        &mut self,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<ControllerOutputs<N>, SimError> {
        self.inputs = (*master, *slave);
        self.evaluated = None;
        Ok(Self::outputs_of(&self.current()?))
    }

    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        self.advance(t, h)
    }
}

impl<const N: usize, A: CartesianArm<N> + Copy> Component for NetworkedController<N, A> {
    type Inputs = ControllerInputs<N>;
    type Outputs = ControllerOutputs<N>;
    type Feedthrough = ControllerFeedthrough<N>;

    fn set_inputs(&mut self, inputs: &ControllerInputs<N>) -> Result<(), SimError> {
        self.inputs = (inputs.master, inputs.slave);
        self.evaluated = None;
        Ok(())
    }

    fn outputs(&mut self) -> Result<ControllerOutputs<N>, SimError> {
        Ok(Self::outputs_of(&self.current()?))
    }

    /// Each side's own force feeds through its command; the other side's acceleration and
    /// force only when its message of this period arrives in this period (zero delay). Before
    /// initialization ends from the paper's start the filters follow their inputs, so their
    /// feedthrough is one: the blocks are those of the sides without filters.
    fn feedthrough(&mut self) -> Result<ControllerFeedthrough<N>, SimError> {
        let e = self.current()?;
        let follows_inputs = !self.initialized && self.start.is_none();
        let (master, slave) = if follows_inputs {
            (&self.unfiltered.0, &self.unfiltered.1)
        } else {
            (&self.master, &self.slave)
        };
        let (fm, fs) = (master.feedthrough(&e.master), slave.feedthrough(&e.slave));
        let mut d = ControllerFeedthrough::<N>::zeros();
        d.0[0][1] = fm.own_force;
        d.0[1][3] = fs.own_force;
        if e.passes[1] {
            d.0[0][2] = fm.received_acc * fs.sent_acc;
            d.0[0][3] = fm.received_force * fs.sent_force;
        }
        if e.passes[0] {
            d.0[1][0] = fs.received_acc * fm.sent_acc;
            d.0[1][1] = fs.received_force * fm.sent_force;
        }
        let (jmt, jst) = (
            e.master.nominal.jacobian.transpose(),
            e.slave.nominal.jacobian.transpose(),
        );
        for k in 0..4 {
            d.0[2][k] = jmt * d.0[0][k];
            d.0[3][k] = jst * d.0[1][k];
        }
        Ok(d)
    }

    fn exit_initialization(&mut self) -> Result<(), SimError> {
        let (m, s) = self.inputs;
        let t0 = self.time;
        self.start_at(t0, &m, &s)?;
        self.initialized = true;
        Ok(())
    }

    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        if !self.initialized {
            return Err(SimError::Settings(
                "the controller is stepped before its initialization ended".into(),
            ));
        }
        self.advance(t, h)
    }
}

impl<const N: usize, A: CartesianArm<N> + Copy> ControllerComponent<N, A>
    for NetworkedController<N, A>
{
}

/// Runs the sampled loop ([`run_sampled`]) on `plant` with the networked controller in
/// place of the centralised one; `nominal` are the models of the recorded lumped disturbance
/// (the controller's).
pub fn run_networked<const N: usize, F, P>(
    plant: &mut P,
    controller: &mut NetworkedController<N, F::Arm>,
    nominal: &NominalModels<N, F::Arm>,
    settings: &LoopSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<N>, SimError>
where
    F: crate::family::ArmFamily<N>,
    P: Plant<N> + ?Sized,
{
    if (settings.controller_period - controller.period).abs() > 1e-9 * controller.period {
        return Err(SimError::Settings(format!(
            "the network ticks at {} s but the loop's controller period is {} s",
            controller.period, settings.controller_period
        )));
    }
    run_sampled::<N, F, _, _>(plant, controller, nominal, settings, progress)
}

/// Runs scenario `s` over the link `spec` on `plant` (built from `s`, any plant): the
/// scenario's controller split into its two sides, its sampled loop settings. What a sweep
/// runs for each drawn link once the scenario carries one; with [`NetworkSpec::default`] it is
/// the scenario's own sampled run, bit for bit.
pub fn run_scenario<const N: usize, F: ArmFamily<N>, P: Plant<N> + ?Sized>(
    s: &crate::scenario::Scenario<N, F>,
    spec: &NetworkSpec,
    plant: &mut P,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<N>, SimError> {
    if s.settings.mode != crate::closed_loop::Mode::Sampled {
        return Err(SimError::Settings(
            "a networked run is a sampled loop: set simulation.mode = \"sampled\"".into(),
        ));
    }
    let (master, slave) = teleop_core::split::split(s.controller)
        .map_err(|source| SimError::Controller { time: 0.0, source })?;
    let h = s.settings.controller_period;
    let mut c = NetworkedController::new(master, slave, spec.clone(), h)?;
    let nominal = NominalModels {
        master: s.controller.master,
        slave: s.controller.slave,
    };
    run_networked::<N, F, _>(plant, &mut c, &nominal, &s.settings, progress)
}

#[cfg(test)]
mod tests;
