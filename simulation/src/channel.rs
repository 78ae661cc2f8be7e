//! One direction of the network link between the master side and the slave side.
//!
//! The sender hands the channel a value (a side's [`teleop_core::split::Message`]) at every
//! controller period `h` (a *tick*); the receiver reads one value per tick. In between:
//!
//! - **Link rate.** The link carries a packet every `period` (a whole number of ticks; by
//!   default every tick). Values handed over between link ticks are not sent.
//! - **Delay.** Packet `j`, sent at tick `k`, takes `τ_j = delay + jitter_j` seconds and is
//!   seen by the receiver at the first tick at or after its arrival, tick
//!   `k + ⌈τ_j / h⌉`: the receiver samples the link at its own ticks, so a delay is felt in
//!   whole ticks (exactly for delays that are multiples of `h`).
//! - **Jitter** ([`Jitter`]): `jitter_j` drawn from a seeded distribution, uniform on
//!   `[0, max)` or exponential with a mean.
//! - **Order** ([`Order`]): `in_order` keeps packets first in, first out (a packet that would
//!   overtake an earlier one waits for it, as a FIFO queue does: arrival ticks are made
//!   non-decreasing); `out_of_order` lets them overtake, and the receiver keeps the packet that
//!   arrived last (so an old packet arriving late replaces a newer one; of packets arriving
//!   at the same tick the one sent last).
//! - **Loss** ([`Loss`]): independent with a probability, or bursty after Gilbert–Elliott (a
//!   two-state Markov chain, good and bad, stepped once per packet, each state with its own
//!   loss probability). A packet also is lost when `buffer` packets are in flight (tail drop).
//! - **Hold.** The receiver holds the last value delivered; before the first arrival it holds
//!   the value the channel was built with (the link is taken to have carried it since before
//!   the start: a constant history).
//!
//! Every draw is a pure function of `(seed, packet, stream)` ([`crate::random`]), so a
//! channel is deterministic by seed, and two channels with the same seed but different
//! streams (the two directions) draw independently.

use crate::random::uniforms;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// One direction of the link, as a scenario would write it (every field has a default: the
/// default channel is ideal, a zero-delay lossless link at the controller's rate).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// Constant one-way delay (s).
    #[serde(default)]
    pub delay: f64,
    /// Random extra delay per packet.
    #[serde(default)]
    pub jitter: Jitter,
    /// Whether packets may overtake each other.
    #[serde(default)]
    pub order: Order,
    /// Packet loss.
    #[serde(default)]
    pub loss: Loss,
    /// The link's sample period (s), a whole multiple of the controller period; `None`: the
    /// controller period.
    #[serde(default)]
    pub period: Option<f64>,
    /// The most packets in flight at once; a packet sent when this many are in flight is lost.
    #[serde(default = "default_buffer")]
    pub buffer: usize,
    /// Seed of the jitter and loss draws.
    #[serde(default)]
    pub seed: u64,
}

fn default_buffer() -> usize {
    100_000
}

impl Default for ChannelSpec {
    fn default() -> Self {
        Self {
            delay: 0.0,
            jitter: Jitter::None,
            order: Order::InOrder,
            loss: Loss::None,
            period: None,
            buffer: default_buffer(),
            seed: 0,
        }
    }
}

/// The random part of a packet's delay.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Jitter {
    /// No jitter.
    #[default]
    None,
    /// Uniform on `[0, max)` (s).
    Uniform {
        /// Upper bound (s).
        max: f64,
    },
    /// Exponential with mean `mean` (s): `−mean · ln(1 − u)`.
    Exponential {
        /// Mean (s).
        mean: f64,
    },
}

/// Whether packets may overtake each other (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Order {
    /// First in, first out.
    #[default]
    InOrder,
    /// Packets may overtake; the receiver keeps the one that arrived last.
    OutOfOrder,
}

/// Which packets are lost.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Loss {
    /// None.
    #[default]
    None,
    /// Each packet independently with `probability`.
    Independent {
        /// Loss probability per packet.
        probability: f64,
    },
    /// Gilbert–Elliott: before each packet the chain moves good → bad with `good_to_bad`,
    /// bad → good with `bad_to_good`; the packet is then lost with `loss_good` or `loss_bad`.
    /// It starts in the good state. Stationary loss rate
    /// `(bad_to_good · loss_good + good_to_bad · loss_bad) / (good_to_bad + bad_to_good)`;
    /// with `loss_good = 0`, `loss_bad = 1` bursts last `1 / bad_to_good` packets on average.
    GilbertElliott {
        /// Probability of moving from good to bad, per packet.
        good_to_bad: f64,
        /// Probability of moving from bad to good, per packet.
        bad_to_good: f64,
        /// Loss probability in the good state.
        #[serde(default)]
        loss_good: f64,
        /// Loss probability in the bad state.
        #[serde(default = "one")]
        loss_bad: f64,
    },
}

fn one() -> f64 {
    1.0
}

/// Why a channel cannot be built; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("channel {field} = {value}: {reason}")]
pub struct ChannelError {
    /// The field, as in the scenario (`delay`, `jitter.max`, `loss.probability`, …).
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What is wrong with it.
    pub reason: String,
}

fn bad(field: &'static str, value: f64, reason: impl Into<String>) -> ChannelError {
    ChannelError {
        field,
        value,
        reason: reason.into(),
    }
}

impl ChannelSpec {
    /// Checks every value on its own (the link period against the controller's is checked when
    /// a channel is built, [`Channel::new`]).
    pub fn validate(&self) -> Result<(), ChannelError> {
        let seconds = |field, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(field, v, "must be a finite time of at least 0 s"))
            }
        };
        let probability = |field, p: f64| {
            if (0.0..=1.0).contains(&p) {
                Ok(())
            } else {
                Err(bad(field, p, "must be a probability in [0, 1]"))
            }
        };
        seconds("delay", self.delay)?;
        match self.jitter {
            Jitter::None => {}
            Jitter::Uniform { max } => seconds("jitter.max", max)?,
            Jitter::Exponential { mean } => seconds("jitter.mean", mean)?,
        }
        match self.loss {
            Loss::None => {}
            Loss::Independent { probability: p } => probability("loss.probability", p)?,
            Loss::GilbertElliott {
                good_to_bad,
                bad_to_good,
                loss_good,
                loss_bad,
            } => {
                probability("loss.good_to_bad", good_to_bad)?;
                probability("loss.bad_to_good", bad_to_good)?;
                probability("loss.loss_good", loss_good)?;
                probability("loss.loss_bad", loss_bad)?;
            }
        }
        if let Some(p) = self.period
            && !(p.is_finite() && p > 0.0)
        {
            return Err(bad("period", p, "must be a positive finite time"));
        }
        if self.buffer == 0 {
            return Err(bad("buffer", 0.0, "must hold at least one packet"));
        }
        Ok(())
    }

    /// The largest delay the jitter can add (s): its bound, or for the exponential, the delay
    /// it exceeds with probability 1e-9 (`mean · ln 1e9`).
    pub fn jitter_bound(&self) -> f64 {
        match self.jitter {
            Jitter::None => 0.0,
            Jitter::Uniform { max } => max,
            Jitter::Exponential { mean } => mean * 1e9f64.ln(),
        }
    }
}

/// What happens to one packet, drawn when it is sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fate {
    /// The tick at which the receiver first sees it (after the order rule).
    pub arrival: u64,
    /// Whether it is lost (by the loss model; a full buffer drops it too).
    pub lost: bool,
}

/// What the receiver reads at a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Delivery<T> {
    /// The value it holds.
    pub value: T,
    /// Whether that value is the one handed over at this very tick (zero delay): the receiver
    /// then depends directly on the sender's current value.
    pub passes_through: bool,
}

/// A packet in flight.
#[derive(Debug, Clone, Copy)]
struct InFlight<T> {
    arrival: u64,
    seq: u64,
    value: T,
}

/// One direction of the link carrying values of type `T` (module docs).
#[derive(Debug, Clone)]
pub struct Channel<T> {
    spec: ChannelSpec,
    /// The controller period `h` (s).
    tick: f64,
    /// Ticks per link period.
    every: u64,
    /// Key of this direction's draws.
    stream: u64,
    /// Packets in flight, in the order sent.
    queue: VecDeque<InFlight<T>>,
    /// The value the receiver holds.
    held: T,
    /// Arrival tick and sequence number of the held value (`None`: the initial value).
    held_from: Option<(u64, u64)>,
    /// Packets sent so far (the next packet's sequence number).
    sent: u64,
    /// The next tick a value may be handed over at.
    next_tick: u64,
    /// Gilbert–Elliott: whether the chain is in the bad state.
    bad: bool,
    /// In order: the arrival tick of the last packet not lost.
    last_arrival: u64,
}

impl<T: Copy> Channel<T> {
    /// A channel after `spec`, read every `tick` seconds (the controller period), drawing on
    /// `stream` (0 and 1 for the two directions), holding `initial` until the first arrival.
    pub fn new(
        spec: &ChannelSpec,
        tick: f64,
        stream: u64,
        initial: T,
    ) -> Result<Self, ChannelError> {
        spec.validate()?;
        if !(tick.is_finite() && tick > 0.0) {
            return Err(bad(
                "tick",
                tick,
                "the controller period must be positive and finite",
            ));
        }
        let every = match spec.period {
            None => 1,
            Some(p) => {
                let r = p / tick;
                let n = r.round();
                if !(n >= 1.0 && (r - n).abs() <= 1e-9 * n) {
                    return Err(bad(
                        "period",
                        p,
                        format!("must be a whole multiple of the controller period {tick} s"),
                    ));
                }
                n as u64
            }
        };
        // The constant delay alone keeps ⌈delay / period⌉ packets in flight.
        let in_flight = (spec.delay / (every as f64 * tick)).ceil() + 1.0;
        if in_flight > spec.buffer as f64 {
            return Err(bad(
                "buffer",
                spec.buffer as f64,
                format!(
                    "a delay of {} s keeps {in_flight} packets in flight",
                    spec.delay
                ),
            ));
        }
        let expected = ((spec.delay + spec.jitter_bound()) / (every as f64 * tick)).ceil() + 2.0;
        Ok(Self {
            spec: spec.clone(),
            tick,
            every,
            stream,
            queue: VecDeque::with_capacity((expected as usize).min(spec.buffer)),
            held: initial,
            held_from: None,
            sent: 0,
            next_tick: 0,
            bad: false,
            last_arrival: 0,
        })
    }

    /// The specification.
    pub fn spec(&self) -> &ChannelSpec {
        &self.spec
    }

    /// The fate of packet `seq` sent at tick `k`, and the Gilbert–Elliott state after it,
    /// from the channel's state before it (does not change the channel).
    fn fate(&self, seq: u64, k: u64) -> (Fate, bool) {
        let s = &self.spec;
        let (u_jitter, _) = uniforms(s.seed, seq, 2 * self.stream);
        let (u_move, u_loss) = uniforms(s.seed, seq, 2 * self.stream + 1);
        let jitter = match s.jitter {
            Jitter::None => 0.0,
            Jitter::Uniform { max } => max * u_jitter,
            Jitter::Exponential { mean } => -mean * (-u_jitter).ln_1p(),
        };
        // The first receiver tick at or after the arrival; 1e-9 absorbs the round-off of a
        // delay that is a whole number of ticks.
        let ticks = ((s.delay + jitter) / self.tick - 1e-9).ceil().max(0.0) as u64;
        let mut arrival = k + ticks;
        if s.order == Order::InOrder {
            arrival = arrival.max(self.last_arrival);
        }
        let (lost, bad) = match s.loss {
            Loss::None => (false, false),
            Loss::Independent { probability } => (u_loss < probability, false),
            Loss::GilbertElliott {
                good_to_bad,
                bad_to_good,
                loss_good,
                loss_bad,
            } => {
                let bad = if self.bad {
                    u_move >= bad_to_good
                } else {
                    u_move < good_to_bad
                };
                (u_loss < if bad { loss_bad } else { loss_good }, bad)
            }
        };
        let lost = lost || self.queue.len() >= s.buffer;
        (Fate { arrival, lost }, bad)
    }

    /// Delivers every packet that has arrived by tick `k`: the receiver ends with the one
    /// that arrived last (of those arriving together, the one sent last).
    fn arrive(&mut self, k: u64) {
        let mut latest = self.held_from;
        let mut value = None;
        for p in self.queue.iter().filter(|p| p.arrival <= k) {
            let key = (p.arrival, p.seq);
            if latest.is_none_or(|l| key > l) {
                latest = Some(key);
                value = Some(p.value);
            }
        }
        if let Some(v) = value {
            self.held = v;
            self.held_from = latest;
        }
        self.queue.retain(|p| p.arrival > k);
    }

    /// Whether a packet leaves at tick `k`.
    fn is_link_tick(&self, k: u64) -> bool {
        k.is_multiple_of(self.every)
    }

    /// What the receiver reads at tick `k` if the value handed over at `k` is `candidate`
    /// (the value is not sent: [`Self::send`] does that). Ticks must not decrease.
    pub fn peek(&mut self, k: u64, candidate: &T) -> Delivery<T> {
        self.arrive(k);
        if k >= self.next_tick && self.is_link_tick(k) {
            let (fate, _) = self.fate(self.sent, k);
            if !fate.lost && fate.arrival == k {
                return Delivery {
                    value: *candidate,
                    passes_through: true,
                };
            }
        }
        Delivery {
            value: self.held,
            passes_through: false,
        }
    }

    /// Hands `value` over at tick `k` (sent if `k` is a link tick) and returns what the
    /// receiver reads at `k`. Once per tick, ticks increasing; a second hand-over at the same
    /// or an earlier tick is ignored.
    pub fn send(&mut self, k: u64, value: T) -> T {
        self.arrive(k);
        if k < self.next_tick {
            debug_assert!(false, "channel: tick {k} handed over twice or out of order");
            return self.held;
        }
        self.next_tick = k + 1;
        if self.is_link_tick(k) {
            let seq = self.sent;
            let (fate, bad) = self.fate(seq, k);
            self.sent += 1;
            self.bad = bad;
            if !fate.lost {
                self.last_arrival = fate.arrival;
                if fate.arrival == k {
                    self.held = value;
                    self.held_from = Some((k, seq));
                } else {
                    self.queue.push_back(InFlight {
                        arrival: fate.arrival,
                        seq,
                        value,
                    });
                }
            }
        }
        self.held
    }

    /// What the receiver holds at tick `k` (packets arrived by then delivered).
    pub fn receive(&mut self, k: u64) -> T {
        self.arrive(k);
        self.held
    }

    /// Packets sent so far.
    pub fn packets_sent(&self) -> u64 {
        self.sent
    }

    /// Packets in flight.
    pub fn in_flight(&self) -> usize {
        self.queue.len()
    }
}

#[cfg(test)]
mod tests;
