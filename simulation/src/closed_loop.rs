//! The closed loop: controller, master, slave, hand and environment.
//!
//! Two modes:
//!
//! - **continuous** ([`run_continuous`], analytic plant only): controller and plant are one
//!   ODE integrated with RK4. The accelerations and forces form an algebraic loop
//!   (docs/src/theory/sampled-stability.md): `fm`, `fs` are affine in `x''m`, `x''s`, `fh`,
//!   `fe` ([`teleop_core::Feedthrough`]), the plant's accelerations are affine in the commands
//!   (`x'' = P u + c`), and the measured `fh = fh⁰ − mh x''m`, `fe = fe⁰ + me x''s`. At every
//!   evaluation the 4×4 linear system in `(x''m, x''s)` is solved exactly.
//! - **sampled** ([`run_sampled`], any [`Plant`] and any [`SampledController`]): every period
//!   `h` the controller reads the sensors (accelerations and forces as the plant last produced
//!   them), its outputs are held (zero-order hold) while the plant integrates with substeps, and
//!   the observers are advanced exactly over the period.
//!
//! Continuous mode is generic in the arm family (the loop solve is `2N × 2N`, at the sizes
//! the family gives, [`ArmFamily::with_sizes`]); sampled mode runs through [`crate::cosim`],
//! generic in it too.
//!
//! A run stops with [`SimError::Diverged`] naming the time and signal when any signal becomes
//! non-finite or exceeds the divergence limit; nothing non-finite is ever recorded.

use crate::analytic_plant::{AffineResponse, AnalyticPlant, JointState, add_scaled};
use crate::cosim::{Component, ControllerComponent, ControllerFeedthrough, ControllerInputs};
use crate::family::{ArmFamily, SizeVisitor};
use crate::integrator::{
    Integrator, MechanicalJacobian, StepControl, StepError, StiffSystem, ros34pw2_advance,
};
use crate::interaction::AttachedInertia;
use crate::plant::{Command, Commands, ContactReport, Plant, PlantError, Sensors};
use nalgebra::{Const, DimMin, SMatrix, SVector};
use teleop_core::{
    CartesianArm, ControllerError, ControllerState, DobController, Matrix, Measurement,
    NominalTerms, Vector,
};

/// The native controller of family `F`'s arms (nominal models of the family's arm type).
pub type NativeController<const N: usize, F> =
    DobController<N, <F as ArmFamily<N>>::Arm, <F as ArmFamily<N>>::Arm>;

/// How the controller's command reaches the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Actuation {
    /// Cartesian forces `fm`, `fs`, mapped by the plant through its true Jacobian (the paper).
    Cartesian,
    /// Joint torques `Ĵᵀ f` through the controller's nominal Jacobian (adds the Jacobian
    /// mismatch to the lumped disturbance).
    JointTorque,
}

/// Simulation mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Algebraic loop solved exactly at every evaluation; one RK4 ODE.
    Continuous,
    /// Controller sampled with period `controller_period`, outputs held.
    Sampled,
}

/// Time grid and options of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// Mode.
    pub mode: Mode,
    /// End time (s).
    pub duration: f64,
    /// Integration step (s): the RK4 step in continuous mode, the plant substep in sampled mode.
    pub step: f64,
    /// Controller period `h` (s), sampled mode.
    pub controller_period: f64,
    /// Interval between recorded samples (s).
    pub output_interval: f64,
    /// Actuation.
    pub actuation: Actuation,
    /// A signal whose magnitude exceeds this is declared diverged.
    pub divergence_limit: f64,
    /// The plant integrator (and in continuous mode the closed loop's).
    pub integrator: Integrator,
}

/// The time grid of a sampled run, checked for consistency.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampledGrid {
    /// Plant steps per controller period.
    pub substeps: usize,
    /// Controller periods per recorded sample.
    pub every: usize,
    /// Controller periods in the run.
    pub periods: usize,
}

impl LoopSettings {
    /// The sampled-mode grid, or an error if the step does not divide the period or the period
    /// the output interval.
    pub fn sampled_grid(&self) -> Result<SampledGrid, SimError> {
        let h = self.controller_period;
        self.size(Some(h))?;
        let substeps = Self::ratio(h, self.step).ok_or_else(|| {
            SimError::Settings(format!(
                "controller_period {h} s is not a whole multiple of step {} s",
                self.step
            ))
        })?;
        let every = Self::ratio(self.output_interval, h).ok_or_else(|| {
            SimError::Settings(format!(
                "output_interval {} s is not a whole multiple of controller_period {h} s",
                self.output_interval
            ))
        })?;
        Ok(SampledGrid {
            substeps,
            every,
            periods: (self.duration / h).round() as usize,
        })
    }

    /// Number of `small` intervals in `big`, if `big` is a whole multiple of `small` (never
    /// above 2⁵³, where every `f64` is a whole number and the test would mean nothing: a
    /// larger count is `None`, not saturated).
    pub fn ratio(big: f64, small: f64) -> Option<usize> {
        let r = big / small;
        let n = r.round();
        ((r - n).abs() <= 1e-9 * n.max(1.0) && (1.0..=9_007_199_254_740_992.0).contains(&n))
            .then_some(n as usize)
    }

    /// The run's integration steps and recorded samples within [`crate::grid`]'s limits;
    /// `period`: the controller period of a loop that advances period by period.
    pub fn size(&self, period: Option<f64>) -> Result<crate::grid::RunSize, SimError> {
        crate::grid::run_size(self.duration, self.step, self.output_interval, period)
            .map_err(|e| SimError::Settings(e.to_string()))
    }
}

/// One recorded instant of one arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideSample<const N: usize> {
    /// Joint positions (rad).
    pub q: Vector<N>,
    /// End-effector position (m).
    pub x: Vector<N>,
    /// Measured interaction force (`fh` or `fe`, N).
    pub force: Vector<N>,
    /// Cartesian command (N).
    pub f: Vector<N>,
    /// True lumped disturbance as the observer sees it (docs/src/paper/departures.md, item 5):
    /// `M̂x x'' + N̂x − fh − fm` (master), `M̂x x'' + N̂x + fe − fs` (slave), from the true
    /// acceleration and the command that produced it.
    pub d: Vector<N>,
    /// Disturbance estimate (N).
    pub dhat: Vector<N>,
}

/// One recorded instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<const N: usize> {
    /// Time (s).
    pub time: f64,
    /// Master.
    pub master: SideSample<N>,
    /// Slave.
    pub slave: SideSample<N>,
    /// `xm − xs` (m).
    pub dx: Vector<N>,
    /// `x'm − x's` (m/s).
    pub dxd: Vector<N>,
    /// `fh − fe` of the measured forces (N).
    pub df: Vector<N>,
    /// Contact at the slave.
    pub contact: ContactReport<N>,
}

impl<const N: usize> Sample<N> {
    /// Every value, in the order of [`crate::record::columns`]`(N)`: time, per arm `q`, `x`,
    /// the measured force, `f`, `d`, `d̂` (N each), then `Δx`, `Δf`, the contact force and
    /// the penetration. Allocates nothing (the divergence check reads it at every sample).
    pub fn values_iter(&self) -> impl Iterator<Item = f64> + '_ {
        fn side<const N: usize>(v: &SideSample<N>) -> impl Iterator<Item = f64> + '_ {
            [&v.q, &v.x, &v.force, &v.f, &v.d, &v.dhat]
                .into_iter()
                .flat_map(|part| part.iter().copied())
        }
        std::iter::once(self.time)
            .chain(side(&self.master))
            .chain(side(&self.slave))
            .chain(
                [&self.dx, &self.df, &self.contact.force]
                    .into_iter()
                    .flat_map(|part| part.iter().copied()),
            )
            .chain(std::iter::once(self.contact.penetration))
    }

    /// Whether `pred` holds for every value of [`Self::values_iter`], visited in the same
    /// order with plain loops: the divergence check runs at every recorded sample, and the
    /// iterator's chain of flat-maps cost 21M instructions per sampled paper run (callgrind),
    /// as much as the controller's nominal models. The destructuring names every field, so a
    /// field added to the sample does not compile until it is placed here.
    pub fn all_values(&self, mut pred: impl FnMut(f64) -> bool) -> bool {
        let Self {
            time,
            master,
            slave,
            dx,
            dxd: _, // not recorded
            df,
            contact: ContactReport { force, penetration },
        } = self;
        if !pred(*time) {
            return false;
        }
        let mut side = |s: &SideSample<N>| {
            let SideSample {
                q,
                x,
                force,
                f,
                d,
                dhat,
            } = s;
            [q, x, force, f, d, dhat]
                .iter()
                .all(|part| part.iter().all(|&v| pred(v)))
        };
        side(master)
            && side(slave)
            && [dx, df, force]
                .iter()
                .all(|part| part.iter().all(|&v| pred(v)))
            && pred(*penetration)
    }
}

impl Sample<2> {
    /// Every value, in [`crate::record::COLUMNS`] order ([`Self::values_iter`] as an array).
    pub fn values(&self) -> [f64; crate::record::COLUMNS.len()] {
        let mut out = [0.0; crate::record::COLUMNS.len()];
        for (slot, v) in out.iter_mut().zip(self.values_iter()) {
            *slot = v;
        }
        out
    }
}

/// Why a run stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A signal became non-finite or too large.
    #[error("diverged at t = {time:.6} s: {signal} = {value:e} (limit {limit:e})")]
    Diverged {
        /// Time (s).
        time: f64,
        /// Signal name (CSV column).
        signal: &'static str,
        /// Its value.
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// The plant failed.
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    /// The controller failed.
    #[error("controller at t = {time:.6} s: {source}")]
    Controller {
        /// Time (s).
        time: f64,
        /// The controller's error.
        source: ControllerError,
    },
    /// An external controller (FMU) failed.
    #[error("controller at t = {time:.6} s: {message}")]
    External {
        /// Time (s).
        time: f64,
        /// What it said.
        message: String,
    },
    /// Inconsistent settings.
    #[error("settings: {0}")]
    Settings(String),
}

/// What a sampled controller outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerOutputs<const N: usize> {
    /// Master Cartesian command (N).
    pub fm: Vector<N>,
    /// Slave Cartesian command (N).
    pub fs: Vector<N>,
    /// Master joint torques through the nominal Jacobian (N·m).
    pub tau_m: Vector<N>,
    /// Slave joint torques (N·m).
    pub tau_s: Vector<N>,
    /// Master disturbance estimate (N).
    pub dhat_m: Vector<N>,
    /// Slave disturbance estimate (N).
    pub dhat_s: Vector<N>,
}

impl<const N: usize> ControllerOutputs<N> {
    /// The plant commands these outputs make under `actuation`.
    pub fn commands(&self, actuation: Actuation) -> Commands<N> {
        match actuation {
            Actuation::Cartesian => Commands {
                master: Command::CartesianForce(self.fm),
                slave: Command::CartesianForce(self.fs),
            },
            Actuation::JointTorque => Commands {
                master: Command::JointTorque(self.tau_m),
                slave: Command::JointTorque(self.tau_s),
            },
        }
    }
}

/// A controller run at sample instants: the native one or an FMU, for arms of `N` joints with
/// nominal arm models `A` (the two-link arms by default).
pub trait SampledController<const N: usize, A> {
    /// Initialises at time `t0` with the first measurements (observers at zero, filters at
    /// these measurements).
    fn initialize(
        &mut self,
        t0: f64,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<(), SimError>;
    /// Sets the inputs and returns the outputs at the current time.
    fn outputs(
        &mut self,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<ControllerOutputs<N>, SimError>;
    /// Advances from `t` to `t + h` with the inputs last set held.
    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError>;
    /// The nominal models the last outputs were computed with (with the measurements they
    /// belong to) and the arms they are of, if the controller exposes them: the recording
    /// reuses them for the lumped disturbance ([`NominalModels::lumped_disturbance_reusing`]).
    /// `None` by default (an FMU).
    fn nominal_terms(&self) -> Option<(NominalModels<N, A>, &NominalTerms<N>)> {
        None
    }
}

/// The native controller (`N` joints, nominal arms `A`; the two-link one by default) as a
/// [`SampledController`] and as a co-simulation component
/// ([`crate::cosim::ControllerComponent`]) with the FMU's semantics: until initialization ends
/// its state follows the inputs (observers at zero, filters at the measurements), and
/// [`Component::exit_initialization`] starts it there.
#[derive(Debug, Clone)]
pub struct NativeSampled<const N: usize, A> {
    controller: DobController<N, A, A>,
    /// The same laws without filters: the feedthrough before initialization ends, when the
    /// filters pass their inputs through.
    unfiltered: Option<DobController<N, A, A>>,
    state: ControllerState<N>,
    inputs: (Measurement<N>, Measurement<N>),
    evaluation: Option<teleop_core::Evaluation<N>>,
    /// The nominal models of the last evaluation (they hold their measurements).
    terms: Option<NominalTerms<N>>,
    initialized: bool,
    time: f64,
}

impl<const N: usize, A: CartesianArm<N> + Copy> NativeSampled<N, A> {
    /// Wraps a controller, in initialization mode at time 0.
    pub fn new(controller: DobController<N, A, A>) -> Self {
        let mut plain = *controller.config();
        plain.filters.acceleration_hz = None;
        plain.filters.force_hz = None;
        Self {
            unfiltered: DobController::new(plain).ok(),
            controller,
            state: ControllerState::initial(&Measurement::zeros(), &Measurement::zeros()),
            inputs: (Measurement::zeros(), Measurement::zeros()),
            evaluation: None,
            terms: None,
            initialized: false,
            time: 0.0,
        }
    }

    /// The same controller in initialization mode at `t0`.
    pub fn starting_at(mut self, t0: f64) -> Self {
        self.time = t0;
        self
    }

    /// The evaluation at the current state and inputs (cached until either changes).
    fn current(&mut self) -> Result<teleop_core::Evaluation<N>, SimError> {
        if let Some(ev) = self.evaluation {
            return Ok(ev);
        }
        let (m, s) = &self.inputs;
        let state = if self.initialized {
            self.state
        } else {
            ControllerState::initial(m, s)
        };
        let terms = self
            .controller
            .nominal_terms(m, s)
            .map_err(|source| SimError::Controller {
                time: self.time,
                source,
            })?;
        let ev = self.controller.evaluate_with(&terms, &state);
        self.terms = Some(terms);
        self.evaluation = Some(ev);
        Ok(ev)
    }

    /// The nominal models of the last evaluation with the controller's arms.
    fn last_terms(&self) -> Option<(NominalModels<N, A>, &NominalTerms<N>)> {
        let c = self.controller.config();
        self.terms.as_ref().map(|t| {
            (
                NominalModels {
                    master: c.master,
                    slave: c.slave,
                },
                t,
            )
        })
    }

    /// The controller state.
    pub fn state(&self) -> &ControllerState<N> {
        &self.state
    }
}

impl<const N: usize, A: CartesianArm<N> + Copy> SampledController<N, A> for NativeSampled<N, A> {
    fn initialize(
        &mut self,
        t0: f64,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<(), SimError> {
        self.state = ControllerState::initial(master, slave);
        self.inputs = (*master, *slave);
        self.evaluation = None;
        self.initialized = true;
        self.time = t0;
        Ok(())
    }

    fn outputs(
        &mut self,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<ControllerOutputs<N>, SimError> {
        self.inputs = (*master, *slave);
        // Built in place: the terms and the evaluation are a few hundred bytes each.
        let time = self.time;
        let error = |source| SimError::Controller { time, source };
        let terms = match &mut self.terms {
            Some(terms) => {
                self.controller
                    .nominal_terms_into(master, slave, terms)
                    .map_err(error)?;
                terms
            }
            None => self.terms.insert(
                self.controller
                    .nominal_terms(master, slave)
                    .map_err(error)?,
            ),
        };
        let ev = match &mut self.evaluation {
            Some(ev) => {
                *ev = self.controller.evaluate_with(terms, &self.state);
                ev
            }
            None => self
                .evaluation
                .insert(self.controller.evaluate_with(terms, &self.state)),
        };
        let o = &ev.output;
        Ok(ControllerOutputs {
            fm: o.fm,
            fs: o.fs,
            tau_m: o.tau_m,
            tau_s: o.tau_s,
            dhat_m: o.dhat_m,
            dhat_s: o.dhat_s,
        })
    }

    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        let (m, s) = self.inputs;
        if self.evaluation.is_none() {
            self.evaluation = Some(
                self.controller
                    .evaluate(&self.state, &m, &s)
                    .map_err(|source| SimError::Controller { time: t, source })?,
            );
        }
        // Borrowed, not copied: an evaluation is a few hundred bytes.
        let ev = self.evaluation.as_ref().expect("evaluated above");
        self.state = self
            .controller
            .advance(&self.state, &m, &s, ev, h)
            .map_err(|source| SimError::Controller { time: t, source })?;
        self.evaluation = None;
        self.time = t + h;
        Ok(())
    }

    fn nominal_terms(&self) -> Option<(NominalModels<N, A>, &NominalTerms<N>)> {
        self.last_terms()
    }
}

impl<const N: usize, A: CartesianArm<N> + Copy> Component for NativeSampled<N, A> {
    type Inputs = ControllerInputs<N>;
    type Outputs = ControllerOutputs<N>;
    type Feedthrough = ControllerFeedthrough<N>;

    fn set_inputs(&mut self, inputs: &ControllerInputs<N>) -> Result<(), SimError> {
        self.inputs = (inputs.master, inputs.slave);
        self.evaluation = None;
        Ok(())
    }

    fn outputs(&mut self) -> Result<ControllerOutputs<N>, SimError> {
        let o = self.current()?.output;
        Ok(ControllerOutputs {
            fm: o.fm,
            fs: o.fs,
            tau_m: o.tau_m,
            tau_s: o.tau_s,
            dhat_m: o.dhat_m,
            dhat_s: o.dhat_s,
        })
    }

    fn feedthrough(&mut self) -> Result<ControllerFeedthrough<N>, SimError> {
        let ev = self.current()?;
        let ft = if self.initialized {
            self.controller.feedthrough(&ev)
        } else {
            self.unfiltered
                .as_ref()
                .ok_or_else(|| {
                    SimError::Settings("the controller without filters cannot be built".into())
                })?
                .feedthrough(&ev)
        };
        Ok(ControllerFeedthrough::from_blocks(
            &ft,
            &ev.nominal_master.jacobian,
            &ev.nominal_slave.jacobian,
        ))
    }

    fn exit_initialization(&mut self) -> Result<(), SimError> {
        let (m, s) = &self.inputs;
        self.state = ControllerState::initial(m, s);
        // The evaluation in initialization mode was at this very state: it stays valid.
        self.initialized = true;
        Ok(())
    }

    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        if !self.initialized {
            return Err(SimError::Settings(
                "the controller is stepped before its initialization ended".into(),
            ));
        }
        self.time = t;
        let ev = self.current()?;
        let (m, s) = self.inputs;
        self.state = self
            .controller
            .advance(&self.state, &m, &s, &ev, h)
            .map_err(|source| SimError::Controller { time: t, source })?;
        self.evaluation = None;
        self.time = t + h;
        Ok(())
    }
}

impl<const N: usize, A: CartesianArm<N> + Copy> ControllerComponent<N, A> for NativeSampled<N, A> {
    fn nominal_terms(&self) -> Option<(NominalModels<N, A>, &NominalTerms<N>)> {
        self.last_terms()
    }
}

/// The nominal models the lumped disturbance is defined with (the controller's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalModels<const N: usize, A> {
    /// Nominal master.
    pub master: A,
    /// Nominal slave.
    pub slave: A,
}

impl<const N: usize, A: CartesianArm<N>> NominalModels<N, A> {
    /// `(d_m, d_s)` from true accelerations, measured forces and applied Cartesian commands.
    pub fn lumped_disturbance(
        &self,
        sensors: &Sensors<N>,
        fm: &Vector<N>,
        fs: &Vector<N>,
        time: f64,
    ) -> Result<(Vector<N>, Vector<N>), SimError> {
        let err = |source| SimError::Controller { time, source };
        let m = &sensors.master;
        let s = &sensors.slave;
        let nm = self
            .master
            .cartesian(&m.q, &m.qd)
            .map_err(|e| err(ControllerError::Master(e)))?;
        let ns = self
            .slave
            .cartesian(&s.q, &s.qd)
            .map_err(|e| err(ControllerError::Slave(e)))?;
        Ok((
            nm.mx * m.xdd + nm.nx - m.force - fm,
            ns.mx * s.xdd + ns.nx + s.force - fs,
        ))
    }

    /// [`Self::lumped_disturbance`] with the nominal models of `reuse` (a controller's last
    /// evaluation, [`SampledController::nominal_terms`]) when they are these models at these
    /// very joint states (bit for bit), which saves evaluating them again; otherwise
    /// evaluated here. Equal to [`Self::lumped_disturbance`] bit for bit either way.
    pub fn lumped_disturbance_reusing(
        &self,
        sensors: &Sensors<N>,
        fm: &Vector<N>,
        fs: &Vector<N>,
        time: f64,
        reuse: Option<(NominalModels<N, A>, &NominalTerms<N>)>,
    ) -> Result<(Vector<N>, Vector<N>), SimError>
    where
        A: PartialEq,
    {
        let same = |a: &Vector<N>, b: &Vector<N>| {
            a.iter()
                .zip(b.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits())
        };
        let (m, s) = (&sensors.master, &sensors.slave);
        match reuse {
            Some((arms, t))
                if arms == *self
                    && same(&t.master().q, &m.q)
                    && same(&t.master().qd, &m.qd)
                    && same(&t.slave().q, &s.q)
                    && same(&t.slave().qd, &s.qd) =>
            {
                let (nm, ns) = (t.nominal_master(), t.nominal_slave());
                Ok((
                    nm.mx * m.xdd + nm.nx - m.force - fm,
                    ns.mx * s.xdd + ns.nx + s.force - fs,
                ))
            }
            _ => self.lumped_disturbance(sensors, fm, fs, time),
        }
    }
}

/// The samples of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory<const N: usize> {
    /// Samples in time order.
    pub samples: Vec<Sample<N>>,
}

impl<const N: usize> Default for Trajectory<N> {
    fn default() -> Self {
        Self {
            samples: Vec::new(),
        }
    }
}

/// Checks every recorded value against the limit.
pub(crate) fn check<const N: usize>(sample: &Sample<N>, limit: f64) -> Result<(), SimError> {
    // With a finite limit `|v| ≤ limit` alone fails for NaN and ±∞ too: one comparison per
    // value, and-ed without a branch per value (the check runs at every recorded sample).
    let within = if limit.is_finite() {
        let mut ok = true;
        sample.all_values(|v| {
            ok &= v.abs() <= limit;
            true
        });
        ok
    } else {
        sample.all_values(|v| v.is_finite() && v.abs() <= limit)
    };
    if within {
        return Ok(());
    }
    // Only a failing sample pays for the walk that names the signal.
    let names = crate::record::columns(N).unwrap_or(&[]);
    for (name, v) in names.iter().zip(sample.values_iter()) {
        if !v.is_finite() || v.abs() > limit {
            return Err(SimError::Diverged {
                time: sample.time,
                signal: name,
                value: v,
                limit,
            });
        }
    }
    Ok(())
}

/// Runs the sampled loop on any plant of `N` joints per arm with any sampled controller: the
/// co-simulation master ([`crate::cosim::run`]) with the sampled coupling over the plant's two
/// sites ([`crate::cosim::PlantSites`]) and the controller
/// ([`crate::cosim::SampledComponent`]); `nominal` are the models of the recorded lumped
/// disturbance.
///
/// At each period `t_k` the controller reads the plant (its `x''` and forces realised over the
/// previous period), and its command is held over `[t_k, t_k+1)` while the plant takes its
/// substeps. `progress` is called with the current time after each controller period.
pub fn run_sampled<const N: usize, F, P, C>(
    plant: &mut P,
    controller: &mut C,
    nominal: &NominalModels<N, F::Arm>,
    settings: &LoopSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<N>, SimError>
where
    F: ArmFamily<N>,
    P: Plant<N> + ?Sized,
    C: SampledController<N, F::Arm> + ?Sized,
{
    use crate::cosim::{Components, CosimSettings, Coupling, PlantSites, SampledComponent};
    let SampledGrid {
        substeps,
        every,
        periods,
    } = settings.sampled_grid()?;
    let t0 = plant.time();
    let shared = PlantSites::<P, N>::new(plant, settings.actuation, substeps, settings.step);
    let [mut master, mut slave] = shared.sites();
    let mut controller = SampledComponent::<C, N, F::Arm>::new(controller, t0);
    let run = crate::cosim::run::<N, F, _, _, _>(
        Components {
            controller: &mut controller,
            master: &mut master,
            slave: &mut slave,
        },
        nominal,
        &CosimSettings {
            coupling: Coupling::Sampled,
            actuation: settings.actuation,
            start_time: t0,
            period: settings.controller_period,
            periods,
            record_every: every,
            divergence_limit: settings.divergence_limit,
        },
        progress,
    )?;
    Ok(run.trajectory)
}

/// A recorded sample from readings, controller outputs, disturbances and contact.
pub fn make_sample<const N: usize>(
    t: f64,
    sensors: &Sensors<N>,
    out: &ControllerOutputs<N>,
    d_m: Vector<N>,
    d_s: Vector<N>,
    contact: ContactReport<N>,
) -> Sample<N> {
    let (m, s) = (&sensors.master, &sensors.slave);
    Sample {
        time: t,
        master: SideSample {
            q: m.q,
            x: m.x,
            force: m.force,
            f: out.fm,
            d: d_m,
            dhat: out.dhat_m,
        },
        slave: SideSample {
            q: s.q,
            x: s.x,
            force: s.force,
            f: out.fs,
            d: d_s,
            dhat: out.dhat_s,
        },
        dx: m.x - s.x,
        dxd: m.xd - s.xd,
        df: m.force - s.force,
        contact,
    }
}

/// The continuous-mode state: both arms and the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopState<const N: usize> {
    /// Master and slave joint states.
    pub joints: [JointState<N>; 2],
    /// Controller state.
    pub ctrl: ControllerState<N>,
}

impl<const N: usize> LoopState<N> {
    /// `self + k·d`.
    pub fn add_scaled(&self, d: &Self, k: f64) -> Self {
        Self {
            joints: add_scaled(&self.joints, &d.joints, k),
            ctrl: self.ctrl.add_scaled(&d.ctrl, k),
        }
    }
}

/// Everything one continuous-mode evaluation produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluated<const N: usize> {
    /// Time derivative of the loop state.
    pub rate: LoopState<N>,
    /// Sensor readings consistent with the solved accelerations.
    pub sensors: Sensors<N>,
    /// Controller output.
    pub output: teleop_core::Output<N>,
}

/// The linear coupling of the accelerations through controller and plant at one state, for
/// `N` joints per arm (`M = 2N`: stable Rust cannot compute the size from `N`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopCoupling<const N: usize, const M: usize> {
    /// `G` such that `(x''m, x''s) = G (x''m, x''s) + r`: the accelerations' effect on
    /// themselves through the controller's feedthrough (`x''` directly, and `fh`, `fe` through
    /// the hand and environment masses) and the plant's response `x'' = P f + c`.
    pub gain: SMatrix<f64, M, M>,
    /// Master command-to-torque map `Kmᵀ` (`J` or the nominal `Ĵ`).
    pub km: Matrix<N>,
    /// Slave command-to-torque map.
    pub ks: Matrix<N>,
    /// Master `P = J A⁻¹ Kᵀ`.
    pub pm: Matrix<N>,
    /// Slave `P`.
    pub ps: Matrix<N>,
}

/// The `2N × 2N` matrix of four `N × N` blocks `[[a, b], [c, d]]`.
fn blocks<const N: usize, const M: usize>(
    a: &Matrix<N>,
    b: &Matrix<N>,
    c: &Matrix<N>,
    d: &Matrix<N>,
) -> SMatrix<f64, M, M> {
    debug_assert_eq!(M, 2 * N);
    SMatrix::<f64, M, M>::from_fn(|i, j| match (i < N, j < N) {
        (true, true) => a[(i, j)],
        (true, false) => b[(i, j - N)],
        (false, true) => c[(i - N, j)],
        (false, false) => d[(i - N, j - N)],
    })
}

/// `(u, v)` stacked.
fn stack<const N: usize, const M: usize>(u: &Vector<N>, v: &Vector<N>) -> SVector<f64, M> {
    SVector::<f64, M>::from_fn(|i, _| if i < N { u[i] } else { v[i - N] })
}

/// The point-mass projection `diag(1, 1, 0, …)` of the task space: the hand's and the
/// environment's mass act on `x, y` only (the identity for `N = 2`).
fn translational_projection<const N: usize>() -> Matrix<N> {
    Matrix::<N>::from_fn(|i, j| if i == j && i < 2 { 1.0 } else { 0.0 })
}

/// `m` times the point-mass projection, written for `N = 2` as `m` itself (the same bits as
/// the two-link code, where the projection is the identity).
#[inline]
fn project<const N: usize>(m: &Matrix<N>) -> Matrix<N> {
    if N == 2 {
        *m
    } else {
        m * translational_projection::<N>()
    }
}

/// `m` times the rotational projection `diag(0, 0, 1, …)`: the columns a rotational inertia
/// `Jφ` multiplies ([`crate::interaction::AttachedInertia`]).
fn rotational_part<const N: usize>(m: &Matrix<N>) -> Matrix<N> {
    m * Matrix::<N>::from_fn(|i, j| if i == j && i >= 2 { 1.0 } else { 0.0 })
}

/// The feedthrough blocks `F` of the loop with `fh = fh⁰ − diag(mh, mh, Jh) a_m`,
/// `fe = fe⁰ + diag(me, me, Je) a_s`: the point-mass terms as before (the same bits), the
/// rotational ones added only where `Jφ ≠ 0`.
fn inertial_feedthrough<const N: usize>(
    ft: &teleop_core::Feedthrough<N>,
    hand: &AttachedInertia,
    env: &AttachedInertia,
) -> [Matrix<N>; 4] {
    let (mh, me) = (hand.mass, env.mass);
    let (fm_fh, fm_fe) = (project(&ft.fm_fh), project(&ft.fm_fe));
    let (fs_fh, fs_fe) = (project(&ft.fs_fh), project(&ft.fs_fe));
    let mut f = [
        -(fm_fh * mh),
        ft.fm_acc_s + fm_fe * me,
        ft.fs_acc_m - fs_fh * mh,
        fs_fe * me,
    ];
    if hand.has_rotation::<N>() {
        f[0] -= rotational_part(&ft.fm_fh) * hand.rotational;
        f[2] -= rotational_part(&ft.fs_fh) * hand.rotational;
    }
    if env.has_rotation::<N>() {
        f[1] += rotational_part(&ft.fm_fe) * env.rotational;
        f[3] += rotational_part(&ft.fs_fe) * env.rotational;
    }
    f
}

/// Builds [`LoopCoupling`] from the arms' responses and a controller evaluation.
///
/// Continuous mode solves `(I − G) a = r`. A sampled controller that reads the previous
/// sample's accelerations and forces iterates `a_k = G a_{k−1} + r` instead, which diverges
/// when the spectral radius of `G` exceeds one (docs/src/theory/sampled-stability.md: for the
/// master alone `G = −mh (Mx + mh)⁻¹ (M̂x Cmf − I)`).
pub fn loop_coupling<const N: usize, const M: usize, F: ArmFamily<N>, A: CartesianArm<N>>(
    plant: &AnalyticPlant<N, F>,
    controller: &DobController<N, A, A>,
    actuation: Actuation,
    resp: &[AffineResponse<N>; 2],
    ev0: &teleop_core::Evaluation<N>,
) -> LoopCoupling<N, M> {
    let (hand, env) = (plant.hand.attached(), plant.environment.attached());
    let (mh, me) = (hand.mass, env.mass);
    let ft = controller.feedthrough(ev0);
    let k_of = |r: &AffineResponse<N>, nominal: &Matrix<N>| match actuation {
        Actuation::Cartesian => r.jacobian,
        Actuation::JointTorque => *nominal,
    };
    let km = k_of(&resp[0], &ev0.nominal_master.jacobian);
    let ks = k_of(&resp[1], &ev0.nominal_slave.jacobian);
    let pm = resp[0].jacobian * resp[0].inertia_inv * km.transpose();
    let ps = resp[1].jacobian * resp[1].inertia_inv * ks.transpose();
    // fm = fm0 + Fms a_s + Fmh (−mh a_m) + Fme (me a_s); fs = fs0 + Fsm a_m + Fsh (−mh a_m) + Fse (me a_s).
    // The masses act on the translational axes only ([`project`]).
    let (fm_fh, fm_fe) = (project(&ft.fm_fh), project(&ft.fm_fe));
    let (fs_fh, fs_fe) = (project(&ft.fs_fh), project(&ft.fs_fe));
    let gain = if hand.has_rotation::<N>() || env.has_rotation::<N>() {
        // The rotational inertia on φ: `G = P F` with the per-axis `F`.
        let f = inertial_feedthrough(&ft, &hand, &env);
        blocks::<N, M>(&(pm * f[0]), &(pm * f[1]), &(ps * f[2]), &(ps * f[3]))
    } else {
        blocks::<N, M>(
            &(-(pm * fm_fh) * mh),
            &(pm * (ft.fm_acc_s + fm_fe * me)),
            &(ps * (ft.fs_acc_m - fs_fh * mh)),
            &(ps * fs_fe * me),
        )
    };
    LoopCoupling {
        gain,
        km,
        ks,
        pm,
        ps,
    }
}

/// Spectral radius of the delayed acceleration loop at the plant's current state with zero
/// controller state: above one, a sampled controller without filters diverges.
pub fn delayed_loop_gain<const N: usize, F: ArmFamily<N>, A: CartesianArm<N>>(
    plant: &AnalyticPlant<N, F>,
    controller: &DobController<N, A, A>,
    actuation: Actuation,
) -> Result<f64, SimError> {
    let t = plant.time();
    let joints = plant.joint_states();
    let resp = plant.responses(&joints, t)?;
    let s0 = plant.sensors_at_zero_acceleration(&joints, &resp, t);
    let st = ControllerState::initial(&s0.master.measurement(), &s0.slave.measurement());
    let ev0 = controller
        .evaluate(&st, &s0.master.measurement(), &s0.slave.measurement())
        .map_err(|source| SimError::Controller { time: t, source })?;
    Ok(F::with_sizes(DelayedGain {
        plant,
        controller,
        actuation,
        resp: &resp,
        ev0: &ev0,
    }))
}

/// The spectral radius of [`loop_coupling`]'s gain at the family's size `2N`.
struct DelayedGain<'a, const N: usize, F: ArmFamily<N>, A> {
    plant: &'a AnalyticPlant<N, F>,
    controller: &'a DobController<N, A, A>,
    actuation: Actuation,
    resp: &'a [AffineResponse<N>; 2],
    ev0: &'a teleop_core::Evaluation<N>,
}

impl<const N: usize, F: ArmFamily<N>, A: CartesianArm<N>> SizeVisitor<N>
    for DelayedGain<'_, N, F, A>
{
    type Output = f64;
    fn visit<const N2: usize, const N4: usize, const N10: usize>(self) -> f64
    where
        Const<N2>: DimMin<Const<N2>, Output = Const<N2>>,
        Const<N10>: DimMin<Const<N10>, Output = Const<N10>>,
    {
        let g = loop_coupling::<N, N2, F, A>(
            self.plant,
            self.controller,
            self.actuation,
            self.resp,
            self.ev0,
        )
        .gain;
        // The dynamic matrix's eigenvalues: the static ones need size bounds no family states.
        nalgebra::DMatrix::from_column_slice(N2, N2, g.as_slice())
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max)
    }
}

/// Solves the algebraic loop at `y` and returns the state derivative and the signals
/// (the closed-loop right-hand side of continuous mode).
pub fn evaluate_continuous<const N: usize, F: ArmFamily<N>, A: CartesianArm<N>>(
    plant: &AnalyticPlant<N, F>,
    controller: &DobController<N, A, A>,
    actuation: Actuation,
    y: &LoopState<N>,
    t: f64,
) -> Result<Evaluated<N>, SimError> {
    F::with_sizes(EvaluateContinuous {
        plant,
        controller,
        actuation,
        y,
        t,
    })
}

/// [`solve_loop`] without the Jacobian at the family's size `2N`.
struct EvaluateContinuous<'a, const N: usize, F: ArmFamily<N>, A> {
    plant: &'a AnalyticPlant<N, F>,
    controller: &'a DobController<N, A, A>,
    actuation: Actuation,
    y: &'a LoopState<N>,
    t: f64,
}

impl<const N: usize, F: ArmFamily<N>, A: CartesianArm<N>> SizeVisitor<N>
    for EvaluateContinuous<'_, N, F, A>
{
    type Output = Result<Evaluated<N>, SimError>;
    fn visit<const N2: usize, const N4: usize, const N10: usize>(self) -> Self::Output
    where
        Const<N2>: DimMin<Const<N2>, Output = Const<N2>>,
        Const<N10>: DimMin<Const<N10>, Output = Const<N10>>,
    {
        let Self {
            plant,
            controller,
            actuation,
            y,
            t,
        } = self;
        solve_loop::<N, N2, F, A>(plant, controller, actuation, y, t, false).map(|(e, _)| e)
    }
}

/// [`evaluate_continuous`] and, on request, the W-method's Jacobian approximation of the
/// closed loop ([`loop_friction_jacobian`]).
fn solve_loop<const N: usize, const M: usize, F: ArmFamily<N>, A: CartesianArm<N>>(
    plant: &AnalyticPlant<N, F>,
    controller: &DobController<N, A, A>,
    actuation: Actuation,
    y: &LoopState<N>,
    t: f64,
    want_jacobian: bool,
) -> Result<(Evaluated<N>, Option<MechanicalJacobian<M>>), SimError>
where
    nalgebra::Const<M>: nalgebra::DimMin<nalgebra::Const<M>, Output = nalgebra::Const<M>>,
{
    let resp = plant.responses(&y.joints, t)?;
    let (hand, env) = (plant.hand.attached(), plant.environment.attached());
    // Measurements at zero acceleration: forces then equal their non-inertial parts.
    let zero_acc = plant.sensors_at_zero_acceleration(&y.joints, &resp, t);
    let m0 = zero_acc.master.measurement();
    let s0 = zero_acc.slave.measurement();
    let ctrl_err = |source| SimError::Controller { time: t, source };
    let ev0 = controller.evaluate(&y.ctrl, &m0, &s0).map_err(ctrl_err)?;
    let coupling = loop_coupling::<N, M, F, A>(plant, controller, actuation, &resp, &ev0);
    let (km, ks, pm, ps) = (coupling.km, coupling.ks, coupling.pm, coupling.ps);
    let cm = resp[0].xdd(&Vector::<N>::zeros());
    let cs = resp[1].xdd(&Vector::<N>::zeros());
    let lu = (SMatrix::<f64, M, M>::identity() - coupling.gain).lu();
    let rm = pm * ev0.output.fm + cm;
    let rs = ps * ev0.output.fs + cs;
    let rhs = stack::<N, M>(&rm, &rs);
    let singular = SimError::Diverged {
        time: t,
        signal: "algebraic loop matrix (singular)",
        value: 0.0,
        limit: 0.0,
    };
    let acc = lu.solve(&rhs).ok_or(singular.clone())?;
    let a_m = Vector::<N>::from_fn(|i, _| acc[i]);
    let a_s = Vector::<N>::from_fn(|i, _| acc[N + i]);
    let mut m1 = m0;
    m1.xdd = a_m;
    m1.force = m0.force - hand.times(&a_m);
    let mut s1 = s0;
    s1.xdd = a_s;
    s1.force = s0.force + env.times(&a_s);
    let ev = controller.evaluate(&y.ctrl, &m1, &s1).map_err(ctrl_err)?;
    let tau = [km.transpose() * ev.output.fm, ks.transpose() * ev.output.fs];
    let ctrl_rate = controller
        .state_derivative(&y.ctrl, &m1, &s1, &ev)
        .map_err(ctrl_err)?;
    let rate = LoopState {
        joints: std::array::from_fn(|i| JointState {
            q: y.joints[i].qd,
            qd: resp[i].qdd(&tau[i]),
        }),
        ctrl: ctrl_rate,
    };
    let mut sensors = zero_acc;
    sensors.master.xdd = a_m;
    sensors.master.force = m1.force;
    sensors.slave.xdd = a_s;
    sensors.slave.force = s1.force;
    let jacobian = if want_jacobian {
        let ft = controller.feedthrough(&ev0);
        Some(
            loop_friction_jacobian(plant, y, &resp, &coupling, &ft, &hand, &env, &lu)
                .ok_or(singular)?,
        )
    } else {
        None
    };
    Ok((
        Evaluated {
            rate,
            sensors,
            output: ev.output,
        },
        jacobian,
    ))
}

/// `∂q̈/∂b` of the closed loop: how both arms' joint accelerations respond to a change `δb` of
/// the joint-space bias torques (friction among them) once the algebraic loop is solved.
///
/// `q̈ᵢ = Aᵢ⁻¹ (Kᵢᵀ fᵢ + bᵢ)`, `aᵢ = Jᵢ q̈ᵢ + J̇ᵢ q̇ᵢ`, `f = f⁰ + F a` (the controller's
/// feedthrough with `fh = fh⁰ − diag(mh, mh, Jh) a_m`, `fe = fe⁰ + diag(me, me, Je) a_s`) and
/// `G = P F` give
/// `δa = (I − G)⁻¹ J A⁻¹ δb` and `δq̈ = A⁻¹ (Kᵀ F δa + δb)`, so
/// `R = A⁻¹ + A⁻¹ Kᵀ F (I − G)⁻¹ J A⁻¹` (block-diagonal `A⁻¹`, `K`, `J` over the two arms).
pub fn loop_bias_response<const N: usize, const M: usize>(
    resp: &[AffineResponse<N>; 2],
    coupling: &LoopCoupling<N, M>,
    ft: &teleop_core::Feedthrough<N>,
    hand: &AttachedInertia,
    env: &AttachedInertia,
    lu: &nalgebra::LU<f64, nalgebra::Const<M>, nalgebra::Const<M>>,
) -> Option<SMatrix<f64, M, M>>
where
    nalgebra::Const<M>: nalgebra::DimMin<nalgebra::Const<M>, Output = nalgebra::Const<M>>,
{
    let z = Matrix::<N>::zeros();
    let blk = |a: &Matrix<N>, b: &Matrix<N>| blocks::<N, M>(a, &z, &z, b);
    let ainv = blk(&resp[0].inertia_inv, &resp[1].inertia_inv);
    let kt = blk(&coupling.km.transpose(), &coupling.ks.transpose());
    let jac = blk(&resp[0].jacobian, &resp[1].jacobian);
    let [f11, f12, f21, f22] = inertial_feedthrough(ft, hand, env);
    let f = blocks::<N, M>(&f11, &f12, &f21, &f22);
    let da = lu.solve(&(jac * ainv))?;
    Some(ainv + ainv * kt * f * da)
}

/// The W-method's Jacobian approximation of the continuous closed loop at `y`: positions
/// `q' = q̇` exactly, and the stiff friction through the solved loop, `∂q̈/∂q̇ ≈ −R D` with
/// `D = diag(∂τ_friction/∂q̇)` of both arms and `R` of [`loop_bias_response`]. The
/// controller's states and the slow terms (gains, hand and environment, which the laws
/// largely cancel) are left to the method's explicit part.
#[allow(clippy::too_many_arguments)]
fn loop_friction_jacobian<const N: usize, const M: usize, F: ArmFamily<N>>(
    plant: &AnalyticPlant<N, F>,
    y: &LoopState<N>,
    resp: &[AffineResponse<N>; 2],
    coupling: &LoopCoupling<N, M>,
    ft: &teleop_core::Feedthrough<N>,
    hand: &AttachedInertia,
    env: &AttachedInertia,
    lu: &nalgebra::LU<f64, nalgebra::Const<M>, nalgebra::Const<M>>,
) -> Option<MechanicalJacobian<M>>
where
    nalgebra::Const<M>: nalgebra::DimMin<nalgebra::Const<M>, Output = nalgebra::Const<M>>,
{
    let r = loop_bias_response(resp, coupling, ft, hand, env, lu)?;
    let sm = plant.master.spec.friction.slope(&y.joints[0].qd);
    let ss = plant.slave.spec.friction.slope(&y.joints[1].qd);
    let d = SMatrix::<f64, M, M>::from_diagonal(&stack::<N, M>(&sm, &ss));
    Some(MechanicalJacobian {
        wvp: SMatrix::<f64, M, M>::zeros(),
        wvv: -(r * d),
    })
}

/// Dimension of the two-link continuous loop's state vector: both arms' `q`, `q̇` and the
/// controller's twelve states (`10 N` for `N` joints).
pub const LOOP_DIM: usize = 20;

impl<const N: usize> LoopState<N> {
    /// `[q_m, q_s, q̇_m, q̇_s, d̂m, d̂s, acc_m, acc_s, fh, fe]` (`L = 10 N` entries).
    pub fn to_vector<const L: usize>(&self) -> SVector<f64, L> {
        debug_assert_eq!(L, 10 * N);
        let mut v = SVector::<f64, L>::zeros();
        let [m, s] = &self.joints;
        for (i, part) in [m.q, s.q, m.qd, s.qd].iter().enumerate() {
            v.fixed_rows_mut::<N>(N * i).copy_from(part);
        }
        for (i, part) in self.ctrl.parts().iter().enumerate() {
            v.fixed_rows_mut::<N>(4 * N + N * i).copy_from(*part);
        }
        v
    }

    /// The inverse of [`Self::to_vector`].
    pub fn from_vector<const L: usize>(v: &SVector<f64, L>) -> Self {
        debug_assert_eq!(L, 10 * N);
        let p = |i: usize| Vector::<N>::from_fn(|r, _| v[N * i + r]);
        let mut ctrl = ControllerState::initial(&Measurement::zeros(), &Measurement::zeros());
        for (i, part) in ctrl.parts_mut().into_iter().enumerate() {
            *part = p(4 + i);
        }
        Self {
            joints: [
                JointState { q: p(0), qd: p(2) },
                JointState { q: p(1), qd: p(3) },
            ],
            ctrl,
        }
    }
}

/// Absolute local-error tolerances of the loop state for a tolerance `tol`: `tol` on the joint
/// angles (rad) and velocities (rad/s), `30 tol` on the controller's states (N, m/s²), whose
/// errors reach the forces without amplification. With the default `tol = 1e-6` the W-method
/// takes about one step per millisecond on the paper scenario (tighter controller tolerances
/// cost steps without changing the error signals, `simulation/examples/integrator_accuracy.rs`).
pub fn loop_tolerances<const L: usize>(tol: f64) -> SVector<f64, L> {
    // The first 4N = 0.4 L entries are the joints'.
    SVector::<f64, L>::from_fn(|i, _| if 10 * i < 4 * L { tol } else { 30.0 * tol })
}

/// The continuous closed loop as a [`StiffSystem`] for the W-method (`M = 2N`, `L = 10N`).
struct ContinuousLoop<'a, const N: usize, const M: usize, F: ArmFamily<N>, A> {
    plant: &'a AnalyticPlant<N, F>,
    controller: &'a DobController<N, A, A>,
    actuation: Actuation,
}

impl<const N: usize, const M: usize, const L: usize, F: ArmFamily<N>, A: CartesianArm<N>>
    StiffSystem<L> for ContinuousLoop<'_, N, M, F, A>
where
    nalgebra::Const<M>: nalgebra::DimMin<nalgebra::Const<M>, Output = nalgebra::Const<M>>,
{
    type Jacobian = MechanicalJacobian<M>;
    type Error = SimError;

    fn rate(&mut self, t: f64, y: &SVector<f64, L>) -> Result<SVector<f64, L>, SimError> {
        let y = LoopState::<N>::from_vector(y);
        solve_loop::<N, M, F, A>(self.plant, self.controller, self.actuation, &y, t, false)
            .map(|(e, _)| e.rate.to_vector())
    }

    fn jacobian(&mut self, t: f64, y: &SVector<f64, L>) -> Result<MechanicalJacobian<M>, SimError> {
        Ok(self.rate_and_jacobian(t, y)?.1)
    }

    fn rate_and_jacobian(
        &mut self,
        t: f64,
        y: &SVector<f64, L>,
    ) -> Result<(SVector<f64, L>, MechanicalJacobian<M>), SimError> {
        let y = LoopState::<N>::from_vector(y);
        let (e, w) =
            solve_loop::<N, M, F, A>(self.plant, self.controller, self.actuation, &y, t, true)?;
        Ok((e.rate.to_vector(), w.expect("requested")))
    }
}

/// Runs continuous mode on the analytic plant with the native controller, fixed steps of
/// RK4 or of the ROS34PW2 W-method (`settings.integrator`), for arms of 2 or 3 joints.
///
/// The controller starts with its observers at zero and its filters at the readings the loop
/// gives at `t0` under the command of the controller whose filtered signals are still zero.
/// A sampled controller ([`run_sampled`]) starts its filters at the readings under zero
/// command instead, and the exact co-simulation coupling at the loop's fixed point (filters
/// passing their inputs through): with filters on, these initial states differ by `O(1)`, and
/// so do the runs, whatever the period. [`run_continuous_from`] takes the initial state.
pub fn run_continuous<const N: usize, F: ArmFamily<N>, A: CartesianArm<N> + Copy>(
    plant: &mut AnalyticPlant<N, F>,
    controller: &DobController<N, A, A>,
    settings: &LoopSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<N>, SimError> {
    run_continuous_with(plant, controller, None, settings, progress)
}

/// [`run_continuous`] from the controller state `initial` at the plant's time (the filters'
/// and observers' initial conditions): [`sampled_initial_state`] makes it the state a sampled
/// controller starts from, so that sampled mode converges to this run as the period shrinks.
pub fn run_continuous_from<const N: usize, F: ArmFamily<N>, A: CartesianArm<N> + Copy>(
    plant: &mut AnalyticPlant<N, F>,
    controller: &DobController<N, A, A>,
    initial: &ControllerState<N>,
    settings: &LoopSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<N>, SimError> {
    run_continuous_with(plant, controller, Some(*initial), settings, progress)
}

/// The controller state a sampled controller ([`run_sampled`]) starts from on `plant`:
/// observers at zero, filters at the plant's current readings under its current (held)
/// commands, zero for a plant just built.
pub fn sampled_initial_state<const N: usize, F: ArmFamily<N>>(
    plant: &AnalyticPlant<N, F>,
) -> ControllerState<N> {
    let s = plant.sensors();
    ControllerState::initial(&s.master.measurement(), &s.slave.measurement())
}

/// The controller state the exact co-simulation coupling starts from on `plant`
/// ([`crate::cosim::Coupling::Exact`]: the loop solved in initialization mode, where the
/// filters pass their inputs through): observers at zero, filters at the readings of the loop
/// solved with the filters off, the fixed point of "filter state = reading". With it,
/// [`run_continuous_from`] is what the exact coupling converges to as the period shrinks.
pub fn coupled_initial_state<const N: usize, F: ArmFamily<N>, A: CartesianArm<N> + Copy>(
    plant: &AnalyticPlant<N, F>,
    controller: &DobController<N, A, A>,
    actuation: Actuation,
) -> Result<ControllerState<N>, SimError> {
    let t0 = plant.time();
    let mut config = *controller.config();
    config.filters.acceleration_hz = None;
    config.filters.force_hz = None;
    let unfiltered =
        DobController::new(config).map_err(|source| SimError::Controller { time: t0, source })?;
    let y0 = LoopState {
        joints: plant.joint_states(),
        ctrl: ControllerState::initial(&Measurement::zeros(), &Measurement::zeros()),
    };
    let s = evaluate_continuous(plant, &unfiltered, actuation, &y0, t0)?.sensors;
    Ok(ControllerState::initial(
        &s.master.measurement(),
        &s.slave.measurement(),
    ))
}

/// [`run_continuous`] (`initial = None`) or [`run_continuous_from`] at the family's sizes.
fn run_continuous_with<const N: usize, F: ArmFamily<N>, A: CartesianArm<N> + Copy>(
    plant: &mut AnalyticPlant<N, F>,
    controller: &DobController<N, A, A>,
    initial: Option<ControllerState<N>>,
    settings: &LoopSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<N>, SimError> {
    F::with_sizes(RunContinuous {
        plant,
        controller,
        initial,
        settings,
        progress,
    })
}

/// [`run_continuous_sized`] at the family's sizes `2N`, `10N`.
struct RunContinuous<'a, 'p, const N: usize, F: ArmFamily<N>, A> {
    plant: &'a mut AnalyticPlant<N, F>,
    controller: &'a DobController<N, A, A>,
    initial: Option<ControllerState<N>>,
    settings: &'a LoopSettings,
    progress: &'a mut (dyn FnMut(f64) + 'p),
}

impl<const N: usize, F: ArmFamily<N>, A: CartesianArm<N> + Copy> SizeVisitor<N>
    for RunContinuous<'_, '_, N, F, A>
{
    type Output = Result<Trajectory<N>, SimError>;
    fn visit<const N2: usize, const N4: usize, const N10: usize>(self) -> Self::Output
    where
        Const<N2>: DimMin<Const<N2>, Output = Const<N2>>,
        Const<N10>: DimMin<Const<N10>, Output = Const<N10>>,
    {
        run_continuous_sized::<N, N2, N10, F, A>(
            self.plant,
            self.controller,
            self.initial,
            self.settings,
            self.progress,
        )
    }
}

/// [`run_continuous`] with the loop sizes `M = 2N`, `L = 10N` given, from `initial` (None:
/// [`run_continuous`]'s initial state).
fn run_continuous_sized<
    const N: usize,
    const M: usize,
    const L: usize,
    F: ArmFamily<N>,
    A: CartesianArm<N> + Copy,
>(
    plant: &mut AnalyticPlant<N, F>,
    controller: &DobController<N, A, A>,
    initial: Option<ControllerState<N>>,
    settings: &LoopSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<N>, SimError>
where
    nalgebra::Const<M>: nalgebra::DimMin<nalgebra::Const<M>, Output = nalgebra::Const<M>>,
{
    let dt = settings.step;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(SimError::Settings(format!("step {dt} s must be positive")));
    }
    let steps = settings.size(None)?.steps as usize;
    let every = LoopSettings::ratio(settings.output_interval, dt).ok_or_else(|| {
        SimError::Settings(format!(
            "output_interval {} s is not a whole multiple of step {dt} s",
            settings.output_interval
        ))
    })?;
    let t0 = plant.time();
    // Initial controller state: observers at zero, filters at the initial measurements.
    let y0 = LoopState {
        joints: plant.joint_states(),
        ctrl: ControllerState::initial(&Measurement::zeros(), &Measurement::zeros()),
    };
    let ctrl = match initial {
        Some(c) => c,
        None => {
            let first = evaluate_continuous(plant, controller, settings.actuation, &y0, t0)?;
            ControllerState::initial(
                &first.sensors.master.measurement(),
                &first.sensors.slave.measurement(),
            )
        }
    };
    let mut y = LoopState { ctrl, ..y0 };
    let nominal = NominalModels {
        master: controller.config().master,
        slave: controller.config().slave,
    };
    let mut traj = Trajectory {
        samples: Vec::with_capacity(crate::grid::preallocation(steps / every + 1)),
    };
    let limit = settings.divergence_limit;
    let w_method = settings.integrator.is_rosenbrock();
    let tolerance = match settings.integrator {
        Integrator::Rosenbrock { tolerance } => tolerance,
        Integrator::Rk4 => 0.0,
    };
    let absolute = loop_tolerances::<L>(tolerance);
    let control = StepControl {
        relative: 0.0,
        min_step: dt * 1e-9,
    };
    let mut next_step = dt;
    for k in 0..=steps {
        let t = t0 + k as f64 * dt;
        let (k1, w) =
            solve_loop::<N, M, F, A>(plant, controller, settings.actuation, &y, t, w_method)?;
        if k % every == 0 {
            let o = &k1.output;
            let (d_m, d_s) = nominal.lumped_disturbance(&k1.sensors, &o.fm, &o.fs, t)?;
            let out = ControllerOutputs {
                fm: o.fm,
                fs: o.fs,
                tau_m: o.tau_m,
                tau_s: o.tau_s,
                dhat_m: o.dhat_m,
                dhat_s: o.dhat_s,
            };
            let contact = plant.contact_at(&k1.sensors.slave);
            let sample = make_sample(t, &k1.sensors, &out, d_m, d_s, contact);
            check(&sample, limit)?;
            traj.samples.push(sample);
        }
        if k == steps {
            break;
        }
        if let Some(w) = w {
            let mut system = ContinuousLoop::<N, M, F, A> {
                plant,
                controller,
                actuation: settings.actuation,
            };
            let yv = y.to_vector::<L>();
            let f0 = k1.rate.to_vector::<L>();
            let adv = ros34pw2_advance(
                &mut system,
                t,
                t + dt,
                &yv,
                &f0,
                &w,
                next_step,
                &absolute,
                &control,
            );
            y = match adv {
                Ok(a) => {
                    next_step = a.next_step;
                    LoopState::from_vector(&a.y)
                }
                Err(StepError::System(e)) => return Err(e),
                Err(StepError::Singular) | Err(StepError::StepSizeUnderflow { .. }) => {
                    return Err(SimError::Diverged {
                        time: t,
                        signal: "W-method step (no step size meets the tolerance)",
                        value: 0.0,
                        limit: 0.0,
                    });
                }
            };
        } else {
            let h2 = dt / 2.0;
            let k2 = evaluate_continuous(
                plant,
                controller,
                settings.actuation,
                &y.add_scaled(&k1.rate, h2),
                t + h2,
            )?;
            let k3 = evaluate_continuous(
                plant,
                controller,
                settings.actuation,
                &y.add_scaled(&k2.rate, h2),
                t + h2,
            )?;
            let k4 = evaluate_continuous(
                plant,
                controller,
                settings.actuation,
                &y.add_scaled(&k3.rate, dt),
                t + dt,
            )?;
            y = y
                .add_scaled(&k1.rate, dt / 6.0)
                .add_scaled(&k2.rate, dt / 3.0)
                .add_scaled(&k3.rate, dt / 3.0)
                .add_scaled(&k4.rate, dt / 6.0);
        }
        if let Some((i, v)) = y
            .joints
            .iter()
            .flat_map(|j| j.q.iter().chain(j.qd.iter()))
            .enumerate()
            .find(|(_, v)| !v.is_finite() || v.abs() > limit)
        {
            const NAMES: [&str; 12] = [
                "master.q[1]",
                "master.q[2]",
                "master.q[3]",
                "master.qd[1]",
                "master.qd[2]",
                "master.qd[3]",
                "slave.q[1]",
                "slave.q[2]",
                "slave.q[3]",
                "slave.qd[1]",
                "slave.qd[2]",
                "slave.qd[3]",
            ];
            // The i-th of [q_m, q̇_m, q_s, q̇_s] (N each) named for up to three joints.
            let (block, joint) = (i / N, i % N);
            return Err(SimError::Diverged {
                time: t + dt,
                signal: NAMES
                    .get(3 * block + joint)
                    .copied()
                    .unwrap_or("joint state"),
                value: *v,
                limit,
            });
        }
        if k % every == 0 {
            progress(t + dt);
        }
    }
    plant.set_joint_states(t0 + steps as f64 * dt, y.joints)?;
    Ok(traj)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::family::TwoLink;
    use crate::scenario::Scenario;
    #[allow(unused_imports)]
    use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};

    /// A sample of three joints whose every field holds distinct values (counting up).
    fn numbered_sample() -> Sample<3> {
        let mut k = 0.0;
        let mut next = || {
            k += 1.0;
            k
        };
        let mut v = || Vector::<3>::from_fn(|_, _| next());
        let mut side = || SideSample {
            q: v(),
            x: v(),
            force: v(),
            f: v(),
            d: v(),
            dhat: v(),
        };
        let (master, slave) = (side(), side());
        let mut v = || Vector::<3>::from_fn(|_, _| next());
        Sample {
            time: -1.0,
            master,
            slave,
            dx: v(),
            dxd: v(),
            df: v(),
            contact: ContactReport {
                force: v(),
                penetration: -2.0,
            },
        }
    }

    /// The divergence check's fast path visits exactly the recorded values, in their order:
    /// every value the CSV has, so a diverging signal cannot slip past it.
    #[test]
    fn all_values_visits_the_recorded_values_in_column_order() {
        let s = numbered_sample();
        let mut seen = Vec::new();
        assert!(s.all_values(|v| {
            seen.push(v);
            true
        }));
        assert_eq!(seen, s.values_iter().collect::<Vec<_>>());
        assert_eq!(seen.len(), crate::record::COLUMNS_3.len());
        // Stops at the first failing value.
        let mut visited = 0;
        assert!(!s.all_values(|v| {
            visited += 1;
            v != 5.0
        }));
        assert_eq!(visited, 6, "time, then q[1..3], x[1..2]");
    }

    /// A NaN anywhere among the recorded values (here the last one) is found and named.
    #[test]
    fn check_names_a_nan_in_the_last_recorded_value() {
        let mut s = numbered_sample();
        assert!(check(&s, 1e6).is_ok());
        s.contact.penetration = f64::NAN;
        match check(&s, 1e6) {
            Err(SimError::Diverged { signal, .. }) => assert_eq!(signal, "contact.penetration"),
            other => panic!("{other:?}"),
        }
    }

    /// The branch-free test with a finite limit and the test with an infinite one agree with
    /// the definition (finite and `|v| ≤ limit`): an infinity, a value just above the limit
    /// and a NaN in the middle of the sample each fail and are named; the limit itself passes.
    #[test]
    fn check_finds_infinities_and_excess_with_finite_and_infinite_limits() {
        let base = numbered_sample();
        let largest = base.values_iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(check(&base, largest).is_ok(), "the limit itself is allowed");
        for limit in [largest, f64::INFINITY] {
            for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, largest * 2.0] {
                let mut s = base;
                s.slave.d[1] = bad;
                let r = check(&s, limit);
                if bad == largest * 2.0 && limit.is_infinite() {
                    assert!(r.is_ok(), "a finite value under an infinite limit: {r:?}");
                    continue;
                }
                match r {
                    Err(SimError::Diverged { signal, .. }) => assert_eq!(signal, "slave.d[2]"),
                    other => panic!("limit {limit}, value {bad}: {other:?}"),
                }
            }
        }
    }

    /// The master block of the delayed loop's gain equals the scalar estimate of
    /// docs/src/theory/sampled-stability.md, `G_m = −mh (Mx + mh I)⁻¹ (M̂x Cmf − I)`, computed here
    /// from the true and nominal Cartesian models directly (for Cartesian actuation `P = J A⁻¹ Jᵀ =
    /// (Mx + mh I)⁻¹`), with the paper's `Cmf = I` and with a non-identity `Cmf` that a formula
    /// without it would miss.
    #[test]
    fn delayed_loop_gain_exceeds_one_for_the_paper_and_matches_the_scalar_estimate() {
        let s = Scenario::<2, TwoLink>::parse(include_str!("../../scenarios/paper.toml")).unwrap();
        let plant = AnalyticPlant::new(&s.plant).unwrap();
        let q = s.plant.master.initial_q;
        let z = Vector2::zeros();
        let mx = s.plant.master.arm(9.81).cartesian(&q, &z).unwrap().mx;
        let mhat = s.controller.master.cartesian(&q, &z).unwrap().mx;
        let mh = 11.6;
        let radius = |g: &Matrix2<f64>| {
            g.complex_eigenvalues()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max)
        };
        for cmf in [Matrix2::identity(), Matrix2::new(0.5, 0.0, 0.0, 1.5)] {
            let mut cfg = s.controller;
            cfg.gains.cmf = cmf;
            let c = NativeController::<2, TwoLink>::new(cfg).unwrap();
            let estimate = -(mx + Matrix2::identity() * mh).try_inverse().unwrap()
                * (mhat * cmf - Matrix2::identity())
                * mh;
            // The code's master block, at the same state delayed_loop_gain uses.
            let joints = plant.joint_states();
            let resp = plant.responses(&joints, 0.0).unwrap();
            let s0 = plant.sensors_at_zero_acceleration(&joints, &resp, 0.0);
            let (m0, sl0) = (s0.master.measurement(), s0.slave.measurement());
            let ev0 = c
                .evaluate(&ControllerState::initial(&m0, &sl0), &m0, &sl0)
                .unwrap();
            let g = loop_coupling::<2, 4, _, _>(&plant, &c, Actuation::Cartesian, &resp, &ev0).gain;
            let block: Matrix2<f64> = g.fixed_view::<2, 2>(0, 0).into_owned();
            // Same products in another order: round-off of entries of order 10.
            assert!(
                (block - estimate).norm() < 1e-9 * estimate.norm(),
                "Cmf = {cmf}: block {block} vs estimate {estimate}"
            );
            let (rho_m, rho_block) = (radius(&estimate), radius(&block));
            assert!(
                (rho_m - rho_block).abs() < 1e-9 * rho_m,
                "{rho_m} vs {rho_block}"
            );
            assert!(rho_m > 1.0, "master-only loop gain {rho_m}");
            // The full loop also couples the arms through the acceleration terms (x''s in fm,
            // x''m in fs); its spectral radius is above one too (3.1 for the paper).
            let rho = delayed_loop_gain(&plant, &c, Actuation::Cartesian).unwrap();
            assert!(rho > 1.0, "full delayed-loop spectral radius {rho}");
        }
        // With filters on every measured signal the feedthrough, hence G, vanishes.
        let mut cfg = s.controller;
        cfg.filters = teleop_core::FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(20.0),
            form: teleop_core::FilterForm::ZohState,
        };
        let cf = NativeController::<2, TwoLink>::new(cfg).unwrap();
        assert_eq!(
            delayed_loop_gain(&plant, &cf, Actuation::Cartesian).unwrap(),
            0.0
        );
    }

    /// The W-method's closed-loop Jacobian `−R D` is the velocity Jacobian of the solved
    /// loop's joint accelerations up to the terms it leaves out: at rest (stick, `D` =
    /// `Fs/ε + Fv` = 3500 per joint) against central differences of `q̈(q̇)` through
    /// [`evaluate_continuous`]. The left-out terms (gains through `Δx'`, hand and environment
    /// damping, Coriolis) are of order 10²–10³ against entries of order 10⁴–10⁵: 5 % of the
    /// matrix norm.
    #[test]
    fn loop_friction_jacobian_matches_finite_differences_in_the_stick_phase() {
        let s = Scenario::<2, TwoLink>::parse(include_str!("../../scenarios/paper.toml")).unwrap();
        let plant = AnalyticPlant::new(&s.plant).unwrap();
        let c = NativeController::<2, TwoLink>::new(s.controller).unwrap();
        let y = LoopState {
            joints: plant.joint_states(),
            ctrl: ControllerState::initial(&Measurement::zeros(), &Measurement::zeros()),
        };
        let (_, w) = solve_loop(&plant, &c, Actuation::Cartesian, &y, 0.0, true).unwrap();
        let w = w.unwrap().wvv;
        let mut fd = Matrix4::zeros();
        // δ = 1e-9 rad/s ≪ ε = 1e-3: tanh's curvature error ~ δ²/ε² relative.
        let d = 1e-9;
        for j in 0..4 {
            let at = |sign: f64| {
                let mut yp = y;
                yp.joints[j / 2].qd[j % 2] += sign * d;
                let e = evaluate_continuous(&plant, &c, Actuation::Cartesian, &yp, 0.0).unwrap();
                let [m, sl] = e.rate.joints;
                Vector4::new(m.qd[0], m.qd[1], sl.qd[0], sl.qd[1])
            };
            fd.set_column(j, &((at(1.0) - at(-1.0)) / (2.0 * d)));
        }
        assert!(
            (w - fd).norm() < 0.05 * fd.norm(),
            "W {w} vs finite differences {fd}"
        );
        // The cross-arm blocks (the loop's coupling through the acceleration terms) are there.
        assert!(w.fixed_view::<2, 2>(0, 2).norm() > 0.05 * w.norm());
    }

    /// The loop solve's accelerations satisfy all three relations at once: the plant's
    /// `x'' = J q'' + J' q'` under the controller's command, the hand's `fh = fh⁰ − mh x''m`,
    /// and the controller evaluated at those very accelerations and forces.
    #[test]
    fn continuous_loop_solution_is_self_consistent() {
        let text = include_str!("../../scenarios/paper.toml");
        for actuation in ["cartesian", "joint_torque"] {
            let text = text.replace(
                "actuation = \"cartesian\"",
                &format!("actuation = \"{actuation}\""),
            );
            let s = Scenario::<2, TwoLink>::parse(&text).unwrap();
            let plant = AnalyticPlant::new(&s.plant).unwrap();
            let c = NativeController::<2, TwoLink>::new(s.controller).unwrap();
            let mut y = LoopState {
                joints: plant.joint_states(),
                ctrl: ControllerState::initial(&Measurement::zeros(), &Measurement::zeros()),
            };
            // A moving, non-trivial state.
            y.joints[0].qd = Vector2::new(0.3, -0.7);
            y.joints[1].qd = Vector2::new(-0.2, 0.4);
            y.ctrl.dhat_m = Vector2::new(1.0, -2.0);
            let e = evaluate_continuous(&plant, &c, s.settings.actuation, &y, 0.3).unwrap();
            let resp = plant.responses(&y.joints, 0.3).unwrap();
            for (i, side) in [e.sensors.master, e.sensors.slave].iter().enumerate() {
                let xdd = resp[i].jacobian * e.rate.joints[i].qd + resp[i].jdot_qd;
                assert!(
                    (xdd - side.xdd).norm() < 1e-9 * (1.0 + xdd.norm()),
                    "{actuation} {i}"
                );
            }
            let fh0 =
                plant
                    .hand
                    .force_without_inertia(0.3, &e.sensors.master.x, &e.sensors.master.xd);
            let fh = fh0 - e.sensors.master.xdd * plant.hand.impedance.mass;
            assert!((fh - e.sensors.master.force).norm() < 1e-12 * (1.0 + fh.norm()));
            let ev = c
                .evaluate(
                    &y.ctrl,
                    &e.sensors.master.measurement(),
                    &e.sensors.slave.measurement(),
                )
                .unwrap();
            assert!((ev.output.fm - e.output.fm).norm() < 1e-12 * (1.0 + ev.output.fm.norm()));
        }
    }
}
