//! The co-simulation master: one loop for the native sampled mode, the three-FMU system and
//! the couplings FMI hosts use.
//!
//! The system has three components behind one interface ([`Component`]): the controller
//! ([`ControllerComponent`]: both arms' measurements in, commands out) and the two sites
//! ([`SiteComponent`]: one arm with its hand or environment, command in, sensors out). The
//! connections are fixed by the system: each site's sensors go to the controller's inputs of
//! that side, and the controller's `f` (Cartesian actuation) or `tau` (joint-torque actuation)
//! of that side to the site's input of the same name. A component is built in
//! initialization mode at the start time (FMI: instantiated, set up, parameters set,
//! initialization mode entered); the master sets its inputs, reads its outputs, ends its
//! initialization and steps it, in the order the [`Coupling`] prescribes.
//!
//! At a communication point `t_k` the sites' feedthrough outputs `y` (accelerations, measured
//! forces) depend directly on their inputs `u` (the commands) and the controller's commands
//! on its inputs `y` (the laws (4)–(5) read `x''` and `fh`, `fe`): an algebraic loop
//! (docs/src/paper/departures.md, item 4). The couplings differ in which values each
//! component sees:
//!
//! | coupling | the controller reads at `t_k` | the sites apply over `[t_k, t_k+1)` | hosts |
//! |---|---|---|---|
//! | [`Coupling::Sampled`] | `y_k`: the sites' outputs under the command they held | `F(s_k, y_k)` | the native sampled loop; fmpy's container FMU with the plant→controller connections listed first |
//! | [`Coupling::Jacobi`] | `y_k` | `F(s_k, y_{k−1})`: the output read before the new inputs were set | Ecos, libcosim |
//! | [`Coupling::Exact`] | `y*` | `F(s_k, y*)`, with `y* = y(F(s_k, y*))` solved | none (this master only) |
//!
//! `s_k` is the controller's state at `t_k`. Jacobi adds one period of delay in the feedthrough
//! path; the sampled coupling none beyond the sampling itself (`y_k` was produced by the
//! previous command); the exact coupling none (`y*` is consistent with the command applied).
//!
//! **Initialization.** Sampled: one pass in connection order in initialization mode (the sites'
//! outputs at their start inputs to the controller, its commands to the sites), then every
//! component ends initialization — fmpy's container. Jacobi: the sites' outputs and the
//! controller's commands at their start inputs are exchanged `init_updates` times in
//! initialization mode (all inputs set from the values read in the previous sweep), then every
//! component ends initialization and the values read after it are the inputs of the first
//! step — Ecos and libcosim, which differ only in the number of sweeps. Exact: the loop is
//! solved in initialization mode with the components' directional derivatives there.
//!
//! **The exact loop** (issue 8 item 4). Around the current inputs `u_p` (held commands) and
//! outputs `y_p` the components are affine: `y(u) = y_p + D_s (u − u_p)` (site feedthrough:
//! `∂(x'', force)/∂(f or tau)`, block-diagonal over the two sites) and
//! `U(y) = U_p + D_c (y − y_p)` (controller feedthrough: `∂(commands)/∂(x'', fh, fe)`). The
//! fixed point `u = U(y(u))` is the `2N × 2N` linear system `(I − D_c D_s)(u − u_p) = U_p − u_p`
//! (4×4 for two links).
//! Exact for this system (the laws are affine in these inputs and the sites' outputs affine in
//! their commands), so the commands at the solution equal the prediction up to round-off
//! ([`CosimRun::max_loop_residual`]). The commands are then held over the period (zero-order
//! hold): the result approaches continuous mode at first order in the period.
//!
//! **Joints.** Every type is generic in the number of joints `N` of each arm, two by default
//! (so two-link code reads as before): [`ControllerInputs<N>`], [`ControllerFeedthrough<N>`]
//! (`4N × 4N`, as `N × N` blocks), [`SiteInputs<N>`], [`SiteOutputs<N>`],
//! [`SiteFeedthrough<N>`] (`2N × 2N`), [`ControllerComponent<N, A>`] (with the nominal arms
//! `A` of the lumped disturbance), [`SiteComponent<N>`], [`PlantSites`], [`NativeSite`],
//! [`SampledComponent`] and [`run`]. The sampled and Jacobi couplings run for any `N`; the
//! exact coupling's loop solve is dispatched for `N = 2, 3` (as continuous mode's), and the
//! two-link solve is the same arithmetic as before, bit for bit.

use crate::closed_loop::{
    Actuation, ControllerOutputs, NominalModels, SampledController, SimError, Trajectory, check,
    make_sample,
};
use crate::family::{ArmFamily, SizeVisitor};
use crate::plant::{Command, Commands, ContactReport, Plant, Sensors, SideSensors};
use crate::site::{Site, SiteCommand};
use nalgebra::{Const, DimMin, SMatrix, SVector};
use std::marker::PhantomData;
use teleop_core::{Matrix, Measurement, NominalTerms, Vector};

/// A component of the co-simulation: set inputs, get outputs, step; the directional
/// derivatives of its feedthrough outputs with respect to its feedthrough inputs.
///
/// A component starts in initialization mode at the run's start time. Outputs reflect the
/// inputs last set (direct feedthrough) and the state; [`Component::step`] advances the state
/// from `t` to `t + h` with the inputs held.
pub trait Component {
    /// What the component reads.
    type Inputs;
    /// What it produces.
    type Outputs;
    /// `∂(feedthrough outputs)/∂(feedthrough inputs)` at the current state and inputs.
    type Feedthrough;
    /// Sets the inputs.
    fn set_inputs(&mut self, inputs: &Self::Inputs) -> Result<(), SimError>;
    /// The outputs at the current state and inputs.
    fn outputs(&mut self) -> Result<Self::Outputs, SimError>;
    /// The feedthrough derivatives at the current state and inputs.
    fn feedthrough(&mut self) -> Result<Self::Feedthrough, SimError>;
    /// Ends initialization mode: the state starts from the current inputs.
    fn exit_initialization(&mut self) -> Result<(), SimError>;
    /// Advances from `t` to `t + h` with the inputs held.
    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError>;
}

/// The controller's inputs: both arms' measurements (`N` joints each).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerInputs<const N: usize> {
    /// Master measurement (`master.q`, …, `master.fh`).
    pub master: Measurement<N>,
    /// Slave measurement (`slave.q`, …, `slave.fe`).
    pub slave: Measurement<N>,
}

impl<const N: usize> ControllerInputs<N> {
    /// Both measurements zero.
    pub fn zeros() -> Self {
        Self {
            master: Measurement::zeros(),
            slave: Measurement::zeros(),
        }
    }

    /// The inputs the sites' sensors make.
    pub fn from_sensors(master: &SideSensors<N>, slave: &SideSensors<N>) -> Self {
        Self {
            master: master.measurement(),
            slave: slave.measurement(),
        }
    }

    /// The inputs the controller FMU starts with (its input start values) for arms whose
    /// sensors read `master` and `slave`: their pose (`q`, `x`) at rest, with no velocity,
    /// acceleration or force. A master that reads the controller before setting any input
    /// (the Jacobi couplings' first sweep) then gets the FMU's commands; from zero inputs the
    /// pose would be singular (`|sin q2| = 0`).
    pub fn at_rest(master: &SideSensors<N>, slave: &SideSensors<N>) -> Self {
        let pose = |s: &SideSensors<N>| {
            let mut m = Measurement::zeros();
            m.q = s.q;
            m.x = s.x;
            m
        };
        Self {
            master: pose(master),
            slave: pose(slave),
        }
    }
}

/// `∂(commands)/∂(feedthrough measurements)` of the controller: a `4N × 4N` matrix held as
/// `4 × 4` blocks of `N × N` (stable Rust cannot size a matrix `4N`; no heap).
///
/// Block rows ([`ControllerFeedthrough::row_names`]): `master.f`, `slave.f`, `master.tau`,
/// `slave.tau`; block columns ([`ControllerFeedthrough::column_names`]): `master.xdd`,
/// `master.fh`, `slave.xdd`, `slave.fe`. Entry `(i, j)` of the whole matrix is entry
/// `(i mod N, j mod N)` of block `(i / N, j / N)`, so the rows and columns are the names in
/// order (`master.f[1..N]`, `slave.f[1..N]`, …).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerFeedthrough<const N: usize>(pub [[Matrix<N>; 4]; 4]);

/// The names `{side}.{signal}[1..n]` for each `(side, signal)`, in order.
fn indexed_names(parts: &[(&str, &str)], n: usize) -> Vec<String> {
    parts
        .iter()
        .flat_map(|(side, signal)| (1..=n).map(move |i| format!("{side}.{signal}[{i}]")))
        .collect()
}

impl ControllerFeedthrough<2> {
    /// Row names (the controller FMU's outputs) for two joints.
    pub const ROWS: [&'static str; 8] = [
        "master.f[1]",
        "master.f[2]",
        "slave.f[1]",
        "slave.f[2]",
        "master.tau[1]",
        "master.tau[2]",
        "slave.tau[1]",
        "slave.tau[2]",
    ];
    /// Column names (the controller FMU's inputs) for two joints.
    pub const COLUMNS: [&'static str; 8] = [
        "master.xdd[1]",
        "master.xdd[2]",
        "master.fh[1]",
        "master.fh[2]",
        "slave.xdd[1]",
        "slave.xdd[2]",
        "slave.fe[1]",
        "slave.fe[2]",
    ];

    /// The whole `8 × 8` matrix.
    pub fn matrix(&self) -> SMatrix<f64, 8, 8> {
        SMatrix::from_fn(|i, j| self.get(i, j))
    }
}

impl<const N: usize> ControllerFeedthrough<N> {
    /// All blocks zero.
    pub fn zeros() -> Self {
        Self([[Matrix::<N>::zeros(); 4]; 4])
    }

    /// Row names (the controller FMU's outputs), `4N` of them.
    pub fn row_names() -> Vec<String> {
        indexed_names(
            &[
                ("master", "f"),
                ("slave", "f"),
                ("master", "tau"),
                ("slave", "tau"),
            ],
            N,
        )
    }

    /// Column names (the controller FMU's inputs), `4N` of them.
    pub fn column_names() -> Vec<String> {
        indexed_names(
            &[
                ("master", "xdd"),
                ("master", "fh"),
                ("slave", "xdd"),
                ("slave", "fe"),
            ],
            N,
        )
    }

    /// Entry `(i, j)` of the `4N × 4N` matrix.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.0[i / N][j / N][(i % N, j % N)]
    }

    /// Sets entry `(i, j)` of the `4N × 4N` matrix.
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        self.0[i / N][j / N][(i % N, j % N)] = v;
    }

    /// The whole matrix on the heap (for diagnostics and tests, not the step path).
    pub fn to_dmatrix(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(4 * N, 4 * N, |i, j| self.get(i, j))
    }

    /// The native controller's blocks: [`teleop_core::Feedthrough`] for the forces, `Ĵᵀ` times
    /// them for the torques (`tau = Ĵᵀ f` through the nominal Jacobians `jm`, `js`).
    pub fn from_blocks(ft: &teleop_core::Feedthrough<N>, jm: &Matrix<N>, js: &Matrix<N>) -> Self {
        let mut d = Self::zeros();
        // fm = fm0 + Fm,fh fh + Fm,acc_s x''s + Fm,fe fe; fs likewise with x''m.
        d.0[0][1] = ft.fm_fh;
        d.0[0][2] = ft.fm_acc_s;
        d.0[0][3] = ft.fm_fe;
        d.0[1][0] = ft.fs_acc_m;
        d.0[1][1] = ft.fs_fh;
        d.0[1][3] = ft.fs_fe;
        let (jmt, jst) = (jm.transpose(), js.transpose());
        for k in 0..4 {
            d.0[2][k] = jmt * d.0[0][k];
            d.0[3][k] = jst * d.0[1][k];
        }
        d
    }
}

/// A site's inputs, named like the plant FMUs': the plant applies `τ = Jᵀ f + tau`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiteInputs<const N: usize> {
    /// Cartesian force on the end effector (N), mapped through the true Jacobian.
    pub f: Vector<N>,
    /// Joint torques (N·m), applied directly.
    pub tau: Vector<N>,
}

impl<const N: usize> Default for SiteInputs<N> {
    fn default() -> Self {
        Self {
            f: Vector::<N>::zeros(),
            tau: Vector::<N>::zeros(),
        }
    }
}

/// A site's outputs: the sensors (`q`, `qd`, `x`, `xd`, `xdd`, `fh` or `fe`) and, for the
/// slave, the contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiteOutputs<const N: usize> {
    /// Sensor readings.
    pub sensors: SideSensors<N>,
    /// Contact force and penetration (zero on the master).
    pub contact: ContactReport<N>,
}

/// `∂(x'', force)/∂(f, tau)` of a site, `2N × 2N` as `2 × 2` blocks of `N × N`: block rows
/// `xdd[1..N]`, `fh[1..N]` (or `fe`); block columns `f[1..N]`, `tau[1..N]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiteFeedthrough<const N: usize>(pub [[Matrix<N>; 2]; 2]);

impl<const N: usize> SiteFeedthrough<N> {
    /// All blocks zero.
    pub fn zeros() -> Self {
        Self([[Matrix::<N>::zeros(); 2]; 2])
    }

    /// Entry `(i, j)` of the `2N × 2N` matrix.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.0[i / N][j / N][(i % N, j % N)]
    }

    /// Sets entry `(i, j)` of the `2N × 2N` matrix.
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        self.0[i / N][j / N][(i % N, j % N)] = v;
    }
}

/// The controller as a component, with `N` joints per arm and nominal arm models `A`.
pub trait ControllerComponent<const N: usize, A>:
    Component<
        Inputs = ControllerInputs<N>,
        Outputs = ControllerOutputs<N>,
        Feedthrough = ControllerFeedthrough<N>,
    >
{
    /// The controller's nominal models of its last outputs
    /// ([`SampledController::nominal_terms`]); `None` by default (an FMU).
    fn nominal_terms(&self) -> Option<(NominalModels<N, A>, &NominalTerms<N>)> {
        None
    }
}

/// A site (one arm with its hand or environment, `N` joints) as a component.
pub trait SiteComponent<const N: usize>:
    Component<Inputs = SiteInputs<N>, Outputs = SiteOutputs<N>, Feedthrough = SiteFeedthrough<N>>
{
}

impl<const N: usize, T> SiteComponent<N> for T where
    T: Component<
            Inputs = SiteInputs<N>,
            Outputs = SiteOutputs<N>,
            Feedthrough = SiteFeedthrough<N>,
        > + ?Sized
{
}

/// Which values each component sees at a communication point (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coupling {
    /// The controller reads the sites' outputs at `t_k`, and its command is applied over
    /// `[t_k, t_k+1)`: the native sampled loop, and fmpy's container FMU with the
    /// plant→controller connections listed first.
    Sampled,
    /// Every component reads the others' outputs of `t_k` read before any new input was set:
    /// the sites apply the command computed from the previous period's feedthrough outputs
    /// (Ecos, libcosim).
    Jacobi {
        /// Input updates in initialization mode (each a Jacobi sweep: every input set from the
        /// outputs read in the previous one): 2 in Ecos, 3 in libcosim for three components.
        init_updates: usize,
    },
    /// The acceleration/force loop solved at every communication point from the components'
    /// directional derivatives.
    Exact,
}

impl Coupling {
    /// Ecos 0.7.2 on a system of three FMUs: `N` initialization sweeps, the first without
    /// connection transfers (`N − 1` input updates).
    pub const ECOS: Self = Self::Jacobi { init_updates: 2 };
    /// libcosim 0.11 (libcosimpy 0.0.6) on three FMUs: `N + 1` sweeps, the first without
    /// transfers (`N` input updates).
    pub const LIBCOSIM: Self = Self::Jacobi { init_updates: 3 };
}

/// The time grid and options of a co-simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CosimSettings {
    /// The coupling.
    pub coupling: Coupling,
    /// Which controller output drives the sites (`f` or `tau`).
    pub actuation: Actuation,
    /// Start time (s).
    pub start_time: f64,
    /// Communication step (s): the controller period.
    pub period: f64,
    /// Communication steps in the run.
    pub periods: usize,
    /// Communication steps per recorded sample.
    pub record_every: usize,
    /// A recorded signal whose magnitude exceeds this stops the run as diverged.
    pub divergence_limit: f64,
}

/// What a co-simulation produced.
#[derive(Debug, Clone, PartialEq)]
pub struct CosimRun<const N: usize> {
    /// The recorded samples.
    pub trajectory: Trajectory<N>,
    /// Exact coupling: the largest difference (N or N·m) between the controller's commands
    /// at the solved feedthrough inputs and the affine prediction the solve used (zero up to
    /// round-off when the directional derivatives are exact); 0 for the other couplings.
    pub max_loop_residual: f64,
}

/// The three components of the system.
pub struct Components<'a, C: ?Sized, M: ?Sized, S: ?Sized> {
    /// The controller.
    pub controller: &'a mut C,
    /// The master site (master arm with the operator's hand).
    pub master: &'a mut M,
    /// The slave site (slave arm with its environment).
    pub slave: &'a mut S,
}

/// The sites' inputs made from the controller's commands under `actuation`.
pub fn site_inputs<const N: usize>(
    out: &ControllerOutputs<N>,
    actuation: Actuation,
) -> [SiteInputs<N>; 2] {
    let zero = Vector::<N>::zeros();
    match actuation {
        Actuation::Cartesian => [
            SiteInputs {
                f: out.fm,
                tau: zero,
            },
            SiteInputs {
                f: out.fs,
                tau: zero,
            },
        ],
        Actuation::JointTorque => [
            SiteInputs {
                f: zero,
                tau: out.tau_m,
            },
            SiteInputs {
                f: zero,
                tau: out.tau_s,
            },
        ],
    }
}

/// `(m, s)` stacked into one vector of `M = 2N`.
fn stack<const N: usize, const M: usize>(m: &Vector<N>, s: &Vector<N>) -> SVector<f64, M> {
    SVector::<f64, M>::from_fn(|i, _| if i < N { m[i] } else { s[i - N] })
}

/// The `2N` connected commands (master, slave; `f` or `tau`) as one vector.
fn connected<const N: usize, const M: usize>(
    out: &ControllerOutputs<N>,
    actuation: Actuation,
) -> SVector<f64, M> {
    let (m, s) = match actuation {
        Actuation::Cartesian => (out.fm, out.fs),
        Actuation::JointTorque => (out.tau_m, out.tau_s),
    };
    stack::<N, M>(&m, &s)
}

/// The connected commands as site inputs.
fn inputs_of<const N: usize, const M: usize>(
    u: &SVector<f64, M>,
    actuation: Actuation,
) -> [SiteInputs<N>; 2] {
    let m = Vector::<N>::from_fn(|i, _| u[i]);
    let s = Vector::<N>::from_fn(|i, _| u[N + i]);
    let zero = Vector::<N>::zeros();
    match actuation {
        Actuation::Cartesian => [
            SiteInputs { f: m, tau: zero },
            SiteInputs { f: s, tau: zero },
        ],
        Actuation::JointTorque => [
            SiteInputs { f: zero, tau: m },
            SiteInputs { f: zero, tau: s },
        ],
    }
}

/// The connected commands the sites hold, as one vector.
fn connected_inputs<const N: usize, const M: usize>(
    held: &[SiteInputs<N>; 2],
    actuation: Actuation,
) -> SVector<f64, M> {
    let pick = |i: &SiteInputs<N>| match actuation {
        Actuation::Cartesian => i.f,
        Actuation::JointTorque => i.tau,
    };
    stack::<N, M>(&pick(&held[0]), &pick(&held[1]))
}

/// The values read from the components at one instant.
#[derive(Debug, Clone, Copy)]
struct Read<const N: usize> {
    sites: [SiteOutputs<N>; 2],
    controller: ControllerOutputs<N>,
}

impl<const N: usize> Read<N> {
    fn sensors(&self) -> Sensors<N> {
        Sensors {
            master: self.sites[0].sensors,
            slave: self.sites[1].sensors,
        }
    }
}

/// The components with what the master knows about them: the inputs the sites hold.
struct Master<'c, 'a, const N: usize, C: ?Sized, M: ?Sized, S: ?Sized> {
    c: &'c mut Components<'a, C, M, S>,
    actuation: Actuation,
    /// The sites' inputs as last set (their start values, zero, before the first set).
    held: [SiteInputs<N>; 2],
}

impl<const N: usize, C, M, S> Master<'_, '_, N, C, M, S>
where
    C: Component<
            Inputs = ControllerInputs<N>,
            Outputs = ControllerOutputs<N>,
            Feedthrough = ControllerFeedthrough<N>,
        > + ?Sized,
    M: SiteComponent<N> + ?Sized,
    S: SiteComponent<N> + ?Sized,
{
    fn site_outputs(&mut self) -> Result<[SiteOutputs<N>; 2], SimError> {
        Ok([self.c.master.outputs()?, self.c.slave.outputs()?])
    }

    fn set_sites(&mut self, inputs: [SiteInputs<N>; 2]) -> Result<(), SimError> {
        self.c.master.set_inputs(&inputs[0])?;
        self.c.slave.set_inputs(&inputs[1])?;
        self.held = inputs;
        Ok(())
    }

    fn set_controller(&mut self, sites: &[SiteOutputs<N>; 2]) -> Result<(), SimError> {
        self.c
            .controller
            .set_inputs(&ControllerInputs::from_sensors(
                &sites[0].sensors,
                &sites[1].sensors,
            ))
    }

    /// One pass in connection order: the sites' outputs to the controller, its commands to
    /// the sites (fmpy's container with the plant→controller connections first).
    fn transfer_in_order(&mut self) -> Result<Read<N>, SimError> {
        let sites = self.site_outputs()?;
        self.set_controller(&sites)?;
        let controller = self.c.controller.outputs()?;
        self.set_sites(site_inputs(&controller, self.actuation))?;
        Ok(Read { sites, controller })
    }

    /// [`Self::transfer_in_order`] into `read` (each output written in its place, not
    /// returned and copied: the sampled loop's per-period pass). On an error `read` is partly
    /// overwritten.
    fn transfer_in_order_into(&mut self, read: &mut Read<N>) -> Result<(), SimError> {
        read.sites[0] = self.c.master.outputs()?;
        read.sites[1] = self.c.slave.outputs()?;
        self.set_controller(&read.sites)?;
        read.controller = self.c.controller.outputs()?;
        self.set_sites(site_inputs(&read.controller, self.actuation))
    }

    /// Every output, read before any input is set.
    fn read_all(&mut self) -> Result<Read<N>, SimError> {
        Ok(Read {
            sites: self.site_outputs()?,
            controller: self.c.controller.outputs()?,
        })
    }

    /// Every input, set from values read before (a Jacobi transfer).
    fn set_all(&mut self, read: &Read<N>) -> Result<(), SimError> {
        self.set_controller(&read.sites)?;
        self.set_sites(site_inputs(&read.controller, self.actuation))
    }

    fn exit_initialization(&mut self) -> Result<(), SimError> {
        self.c.master.exit_initialization()?;
        self.c.slave.exit_initialization()?;
        self.c.controller.exit_initialization()
    }

    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        self.c.master.step(t, h)?;
        self.c.slave.step(t, h)?;
        self.c.controller.step(t, h)
    }

    /// Solves the loop at the current state (module docs), leaves the consistent commands on
    /// the sites and the consistent measurements on the controller, and returns what was read
    /// there with the residual of the affine prediction. The loop is `2N × 2N`, at the sizes
    /// family `F` gives (stable Rust cannot compute `2N`, `4N` from `N`).
    fn solve_loop<F: ArmFamily<N>>(&mut self, time: f64) -> Result<(Read<N>, f64), SimError> {
        F::with_sizes(SolveExact { master: self, time })
    }

    /// [`Self::solve_loop`] with `L = 2N` (the connected commands) and `F4 = 4N` (the
    /// feedthrough measurements).
    fn solve_loop_sized<const L: usize, const F4: usize>(
        &mut self,
        time: f64,
    ) -> Result<(Read<N>, f64), SimError>
    where
        Const<L>: DimMin<Const<L>, Output = Const<L>>,
    {
        debug_assert!(L == 2 * N && F4 == 4 * N);
        let actuation = self.actuation;
        let u_p = connected_inputs::<N, L>(&self.held, actuation);
        let sites_p = self.site_outputs()?;
        self.set_controller(&sites_p)?;
        let out_p = self.c.controller.outputs()?;
        let dc = self.c.controller.feedthrough()?;
        let ds = [self.c.master.feedthrough()?, self.c.slave.feedthrough()?];
        // The site inputs the actuation connects (f: block column 0, tau: 1) and the
        // controller outputs that drive them (f: block rows 0–1, tau: 2–3).
        let (col, row) = match actuation {
            Actuation::Cartesian => (0, 0),
            Actuation::JointTorque => (1, 2),
        };
        // D_s: the 4N feedthrough outputs (x''m, fh, x''s, fe) per connected command,
        // block-diagonal over the sites.
        let dsm = SMatrix::<f64, F4, L>::from_fn(|i, j| {
            let site = i / (2 * N);
            if j / N == site {
                ds[site].0[(i % (2 * N)) / N][col][(i % N, j % N)]
            } else {
                0.0
            }
        });
        let dcm = SMatrix::<f64, L, F4>::from_fn(|i, j| dc.get(row * N + i, j));
        let loop_matrix = SMatrix::<f64, L, L>::identity() - dcm * dsm;
        let rhs = connected::<N, L>(&out_p, actuation) - u_p;
        let delta = loop_matrix.lu().solve(&rhs).ok_or(SimError::Diverged {
            time,
            signal: "algebraic loop matrix (singular)",
            value: 0.0,
            limit: 0.0,
        })?;
        let u_star = u_p + delta;
        self.set_sites(inputs_of::<N, L>(&u_star, actuation))?;
        let sites = self.site_outputs()?;
        self.set_controller(&sites)?;
        let controller = self.c.controller.outputs()?;
        let residual = (connected::<N, L>(&controller, actuation) - u_star).amax();
        // Hold the controller's own commands (equal to u* up to the residual).
        self.set_sites(site_inputs(&controller, actuation))?;
        Ok((Read { sites, controller }, residual))
    }
}

/// [`Master::solve_loop_sized`] at the family's sizes `2N`, `4N`.
struct SolveExact<'m, 'c, 'a, const N: usize, C: ?Sized, M: ?Sized, S: ?Sized> {
    master: &'m mut Master<'c, 'a, N, C, M, S>,
    time: f64,
}

impl<const N: usize, C, M, S> SizeVisitor<N> for SolveExact<'_, '_, '_, N, C, M, S>
where
    C: Component<
            Inputs = ControllerInputs<N>,
            Outputs = ControllerOutputs<N>,
            Feedthrough = ControllerFeedthrough<N>,
        > + ?Sized,
    M: SiteComponent<N> + ?Sized,
    S: SiteComponent<N> + ?Sized,
{
    type Output = Result<(Read<N>, f64), SimError>;
    fn visit<const N2: usize, const N4: usize, const N10: usize>(self) -> Self::Output
    where
        Const<N2>: DimMin<Const<N2>, Output = Const<N2>>,
        Const<N10>: DimMin<Const<N10>, Output = Const<N10>>,
    {
        self.master.solve_loop_sized::<N2, N4>(self.time)
    }
}

/// Runs the system from its start time for `settings.periods` communication steps with the
/// coupling `settings.coupling` (module docs), recording every `settings.record_every` steps,
/// for arms of family `F` (whose sizes the exact coupling's loop solve takes).
///
/// The recorded command is the one the sites apply from that instant on, and the lumped
/// disturbance is the one realised by the command that produced the recorded accelerations
/// (the previous period's, except in the exact coupling, where they are consistent with the
/// current one), with the nominal models `nominal`. `progress` is called with the time after
/// each communication step.
pub fn run<const N: usize, F, C, M, S>(
    mut components: Components<'_, C, M, S>,
    nominal: &NominalModels<N, F::Arm>,
    settings: &CosimSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<CosimRun<N>, SimError>
where
    F: ArmFamily<N>,
    C: ControllerComponent<N, F::Arm> + ?Sized,
    M: SiteComponent<N> + ?Sized,
    S: SiteComponent<N> + ?Sized,
{
    let h = settings.period;
    if !(h.is_finite() && h > 0.0) || settings.record_every == 0 {
        return Err(SimError::Settings(format!(
            "communication step {h} s must be positive and the recording interval at least one \
             step (got {})",
            settings.record_every
        )));
    }
    crate::grid::check_counts(settings.periods, settings.record_every)
        .map_err(|e| SimError::Settings(e.to_string()))?;
    let t0 = settings.start_time;
    let limit = settings.divergence_limit;
    let mut m = Master {
        c: &mut components,
        actuation: settings.actuation,
        held: [SiteInputs::default(); 2],
    };
    let mut residual: f64 = 0.0;
    let mut read = match settings.coupling {
        Coupling::Sampled => {
            let r = m.transfer_in_order()?;
            m.exit_initialization()?;
            r
        }
        Coupling::Jacobi { init_updates } => {
            let mut r = m.read_all()?;
            for _ in 0..init_updates {
                m.set_all(&r)?;
                r = m.read_all()?;
            }
            m.exit_initialization()?;
            let r = m.read_all()?;
            m.set_all(&r)?;
            r
        }
        Coupling::Exact => {
            m.solve_loop::<F>(t0)?;
            m.exit_initialization()?;
            let (r, res) = m.solve_loop::<F>(t0)?;
            residual = res;
            r
        }
    };
    let zero = Vector::<N>::zeros();
    // The command that produced the sites' current accelerations and forces.
    let mut producing = match settings.coupling {
        Coupling::Exact => read.controller,
        _ => ControllerOutputs {
            fm: zero,
            fs: zero,
            tau_m: zero,
            tau_s: zero,
            dhat_m: zero,
            dhat_s: zero,
        },
    };
    let mut traj = Trajectory {
        samples: Vec::with_capacity(crate::grid::preallocation(
            settings.periods / settings.record_every + 1,
        )),
    };
    for k in 0..=settings.periods {
        let t = t0 + k as f64 * h;
        if k > 0 {
            match settings.coupling {
                Coupling::Sampled => m.transfer_in_order_into(&mut read)?,
                Coupling::Jacobi { .. } => {
                    read = m.read_all()?;
                    m.set_all(&read)?;
                }
                Coupling::Exact => {
                    let (r, res) = m.solve_loop::<F>(t)?;
                    residual = residual.max(res);
                    producing = r.controller;
                    read = r;
                }
            }
        }
        let sensors = read.sensors();
        let out = &read.controller;
        if k % settings.record_every == 0 {
            let reuse = m.c.controller.nominal_terms();
            let (d_m, d_s) = nominal.lumped_disturbance_reusing(
                &sensors,
                &producing.fm,
                &producing.fs,
                t,
                reuse,
            )?;
            let sample = make_sample(t, &sensors, out, d_m, d_s, read.sites[1].contact);
            check(&sample, limit)?;
            traj.samples.push(sample);
        } else {
            for v in [out.fm, out.fs] {
                if !v.iter().all(|x| x.is_finite() && x.abs() <= limit) {
                    let sample = make_sample(t, &sensors, out, v, v, read.sites[1].contact);
                    check(&sample, limit)?;
                }
            }
        }
        if k == settings.periods {
            break;
        }
        producing = read.controller;
        m.step(t, h)?;
        progress(t + h);
    }
    Ok(CosimRun {
        trajectory: traj,
        max_loop_residual: residual,
    })
}

/// A [`Plant`] (both arms integrated together, `N` joints each) as the two site components of
/// the sampled coupling: [`PlantSites::sites`] gives the master and the slave site, which
/// share the plant.
///
/// The commands the two sites are given are applied to the plant together, once both are
/// known (at the next read of an output or the next step), so that the plant sees the same
/// calls as in the loop without this master. The plant advances by `substeps` steps of
/// `step` when the first of the two sites is stepped over a period. Its readings are those
/// of [`Plant::sensors`] (`x''` and the forces realised by the last step), so there is no
/// feedthrough: [`Component::feedthrough`] is refused (the exact coupling of a native plant
/// is continuous mode).
pub struct PlantSites<'p, P: ?Sized, const N: usize> {
    plant: std::cell::RefCell<&'p mut P>,
    actuation: Actuation,
    commands: std::cell::Cell<Commands<N>>,
    dirty: std::cell::Cell<bool>,
    periods: std::cell::Cell<usize>,
    substeps: usize,
    step: f64,
    /// The plant's readings and contact since its last change (commands applied or a step):
    /// both sites' outputs and the contact come from one evaluation per communication point.
    readings: std::cell::RefCell<Option<(Sensors<N>, ContactReport<N>)>>,
}

/// One side of a [`PlantSites`].
pub struct PlantSite<'s, 'p, P: ?Sized, const N: usize> {
    shared: &'s PlantSites<'p, P, N>,
    side: usize,
    periods: usize,
}

impl<'p, const N: usize, P: Plant<N> + ?Sized> PlantSites<'p, P, N> {
    /// Shares `plant`, whose commands are `actuation`'s, advanced by `substeps` steps of
    /// `step` (s) per communication step. The plant's commands are zero until set.
    pub fn new(plant: &'p mut P, actuation: Actuation, substeps: usize, step: f64) -> Self {
        Self {
            plant: std::cell::RefCell::new(plant),
            actuation,
            commands: std::cell::Cell::new(Commands::zero()),
            dirty: std::cell::Cell::new(false),
            periods: std::cell::Cell::new(0),
            substeps,
            step,
            readings: std::cell::RefCell::new(None),
        }
    }

    /// The master and the slave site.
    pub fn sites(&self) -> [PlantSite<'_, 'p, P, N>; 2] {
        [0, 1].map(|side| PlantSite {
            shared: self,
            side,
            periods: 0,
        })
    }

    /// Applies the commands set since the last flush.
    fn flush(&self) {
        if self.dirty.replace(false) {
            self.plant.borrow_mut().set_commands(&self.commands.get());
            *self.readings.borrow_mut() = None;
        }
    }

    /// The plant's readings and contact (computed once after each change), borrowed: each
    /// site copies only its own side out of them.
    fn readings(&self) -> std::cell::Ref<'_, (Sensors<N>, ContactReport<N>)> {
        self.flush();
        if self.readings.borrow().is_none() {
            let plant = self.plant.borrow();
            let sensors = plant.sensors();
            let contact = plant.contact_from(&sensors);
            *self.readings.borrow_mut() = Some((sensors, contact));
        }
        std::cell::Ref::map(self.readings.borrow(), |r| {
            r.as_ref().expect("the readings were computed above")
        })
    }
}

impl<const N: usize, P: Plant<N> + ?Sized> Component for PlantSite<'_, '_, P, N> {
    type Inputs = SiteInputs<N>;
    type Outputs = SiteOutputs<N>;
    type Feedthrough = SiteFeedthrough<N>;

    fn set_inputs(&mut self, inputs: &SiteInputs<N>) -> Result<(), SimError> {
        let command = match self.shared.actuation {
            Actuation::Cartesian => Command::CartesianForce(inputs.f),
            Actuation::JointTorque => Command::JointTorque(inputs.tau),
        };
        let mut c = self.shared.commands.get();
        if self.side == 0 {
            c.master = command;
        } else {
            c.slave = command;
        }
        self.shared.commands.set(c);
        self.shared.dirty.set(true);
        Ok(())
    }

    fn outputs(&mut self) -> Result<SiteOutputs<N>, SimError> {
        let r = self.shared.readings();
        let (sensors, contact) = &*r;
        Ok(if self.side == 0 {
            SiteOutputs {
                sensors: sensors.master,
                contact: ContactReport::default(),
            }
        } else {
            SiteOutputs {
                sensors: sensors.slave,
                contact: *contact,
            }
        })
    }

    fn feedthrough(&mut self) -> Result<SiteFeedthrough<N>, SimError> {
        Err(SimError::Settings(
            "a native plant's readings do not feed through its commands (x'' is the one \
             realised by the last step): the exact coupling of the native plant is continuous \
             mode"
                .into(),
        ))
    }

    fn exit_initialization(&mut self) -> Result<(), SimError> {
        Ok(())
    }

    fn step(&mut self, _t: f64, _h: f64) -> Result<(), SimError> {
        self.periods += 1;
        let shared = self.shared;
        if shared.periods.get() < self.periods {
            shared.flush();
            let mut plant = shared.plant.borrow_mut();
            *shared.readings.borrow_mut() = None;
            for _ in 0..shared.substeps {
                plant.step(shared.step)?;
            }
            shared.periods.set(self.periods);
        }
        Ok(())
    }
}

/// A [`Site`] of `N` joints (one arm with its hand or environment, integrated on its own) as a
/// site component: the command is the site's, its readings feed through the command with the
/// site's exact affine response ([`Site::feedthrough`]), and a step is [`Site::step`].
pub struct NativeSite<S, const N: usize> {
    site: S,
}

impl<const N: usize, S: Site<N>> NativeSite<S, N> {
    /// Wraps `site` (its time is the run's start time).
    pub fn new(site: S) -> Self {
        Self { site }
    }

    /// The site.
    pub fn site(&self) -> &S {
        &self.site
    }
}

impl<const N: usize, S: Site<N>> Component for NativeSite<S, N> {
    type Inputs = SiteInputs<N>;
    type Outputs = SiteOutputs<N>;
    type Feedthrough = SiteFeedthrough<N>;

    fn set_inputs(&mut self, inputs: &SiteInputs<N>) -> Result<(), SimError> {
        self.site.set_command(&SiteCommand {
            f: inputs.f,
            tau: inputs.tau,
        });
        Ok(())
    }

    fn outputs(&mut self) -> Result<SiteOutputs<N>, SimError> {
        Ok(SiteOutputs {
            sensors: self.site.sensors(),
            contact: self.site.contact(),
        })
    }

    fn feedthrough(&mut self) -> Result<SiteFeedthrough<N>, SimError> {
        let d = self.site.feedthrough();
        Ok(SiteFeedthrough([
            [d.xdd_f, d.xdd_tau],
            [d.force_f, d.force_tau],
        ]))
    }

    fn exit_initialization(&mut self) -> Result<(), SimError> {
        Ok(())
    }

    fn step(&mut self, _t: f64, h: f64) -> Result<(), SimError> {
        Ok(self.site.step(h)?)
    }
}

/// A [`SampledController`] (the native controller or the FMU) of `N` joints with nominal arms
/// `A` as the controller component of the sampled and Jacobi couplings.
///
/// In initialization mode the controller is initialized at the inputs whenever its outputs
/// are read (observers at zero, filters at the measurements), and again when initialization
/// ends if the inputs changed since; it has no feedthrough derivatives (the exact coupling
/// uses [`crate::closed_loop::NativeSampled`]'s or the FMU's).
pub struct SampledComponent<'c, C: ?Sized, const N: usize, A> {
    controller: &'c mut C,
    t0: f64,
    inputs: ControllerInputs<N>,
    /// The inputs the controller was last initialized at (None: not yet).
    initialized_at: Option<ControllerInputs<N>>,
    running: bool,
    arms: PhantomData<fn() -> A>,
}

impl<'c, const N: usize, A, C: SampledController<N, A> + ?Sized> SampledComponent<'c, C, N, A> {
    /// Wraps `controller`, in initialization mode at `t0`.
    pub fn new(controller: &'c mut C, t0: f64) -> Self {
        Self {
            controller,
            t0,
            inputs: ControllerInputs::zeros(),
            initialized_at: None,
            running: false,
            arms: PhantomData,
        }
    }

    fn initialize(&mut self) -> Result<(), SimError> {
        if self.initialized_at != Some(self.inputs) {
            let i = self.inputs;
            self.controller.initialize(self.t0, &i.master, &i.slave)?;
            self.initialized_at = Some(i);
        }
        Ok(())
    }
}

impl<const N: usize, A, C: SampledController<N, A> + ?Sized> Component
    for SampledComponent<'_, C, N, A>
{
    type Inputs = ControllerInputs<N>;
    type Outputs = ControllerOutputs<N>;
    type Feedthrough = ControllerFeedthrough<N>;

    fn set_inputs(&mut self, inputs: &ControllerInputs<N>) -> Result<(), SimError> {
        self.inputs = *inputs;
        Ok(())
    }

    fn outputs(&mut self) -> Result<ControllerOutputs<N>, SimError> {
        if !self.running {
            self.initialize()?;
        }
        // Borrowed, not copied: the fields are disjoint.
        self.controller
            .outputs(&self.inputs.master, &self.inputs.slave)
    }

    fn feedthrough(&mut self) -> Result<ControllerFeedthrough<N>, SimError> {
        Err(SimError::Settings(
            "a sampled controller has no feedthrough derivatives here: the exact coupling \
             needs the controller component of the native controller or of the FMU"
                .into(),
        ))
    }

    fn exit_initialization(&mut self) -> Result<(), SimError> {
        self.initialize()?;
        self.running = true;
        Ok(())
    }

    fn step(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        if !self.running {
            return Err(SimError::Settings(
                "the controller is stepped before its initialization ended".into(),
            ));
        }
        self.controller.step(t, h)
    }
}

impl<const N: usize, A, C: SampledController<N, A> + ?Sized> ControllerComponent<N, A>
    for SampledComponent<'_, C, N, A>
{
    fn nominal_terms(&self) -> Option<(NominalModels<N, A>, &NominalTerms<N>)> {
        self.controller.nominal_terms()
    }
}

#[cfg(test)]
mod tests_support {
    use super::*;
    use crate::closed_loop::Sample;
    use crate::family::TwoLink;
    use nalgebra::{Matrix4, Vector2};
    use teleop_core::TwoLinkArm;

    /// A site on one axis: state `p`, outputs `x = p`, `x'' = f + tau + p`, force `2 x''`;
    /// `p' = f + tau` over a step (exact for held inputs: `p += h (f + tau)`).
    pub struct MockSite {
        p: f64,
        input: SiteInputs<2>,
        stepped_with: Vec<f64>,
    }

    impl MockSite {
        fn new(p: f64) -> Self {
            Self {
                p,
                input: SiteInputs::default(),
                stepped_with: Vec::new(),
            }
        }
        fn drive(&self) -> f64 {
            self.input.f[0] + self.input.tau[0]
        }
    }

    impl Component for MockSite {
        type Inputs = SiteInputs<2>;
        type Outputs = SiteOutputs<2>;
        type Feedthrough = SiteFeedthrough<2>;
        fn set_inputs(&mut self, inputs: &SiteInputs<2>) -> Result<(), SimError> {
            self.input = *inputs;
            Ok(())
        }
        fn outputs(&mut self) -> Result<SiteOutputs<2>, SimError> {
            let xdd = self.drive() + self.p;
            let v = |a: f64| Vector2::new(a, 0.0);
            Ok(SiteOutputs {
                sensors: SideSensors {
                    // q2 = 1 rad: a regular pose for the nominal models the recording uses.
                    q: Vector2::new(self.p, 1.0),
                    qd: v(0.0),
                    x: v(self.p),
                    xd: v(0.0),
                    xdd: v(xdd),
                    force: v(2.0 * xdd),
                },
                contact: ContactReport::default(),
            })
        }
        fn feedthrough(&mut self) -> Result<SiteFeedthrough<2>, SimError> {
            let mut d = Matrix4::zeros();
            // ∂x''[1]/∂f[1] = ∂x''[1]/∂tau[1] = 1, the force twice that.
            for c in [0, 2] {
                d[(0, c)] = 1.0;
                d[(2, c)] = 2.0;
            }
            let mut ft = SiteFeedthrough::zeros();
            for i in 0..4 {
                for j in 0..4 {
                    ft.set(i, j, d[(i, j)]);
                }
            }
            Ok(ft)
        }
        fn exit_initialization(&mut self) -> Result<(), SimError> {
            Ok(())
        }
        fn step(&mut self, _t: f64, h: f64) -> Result<(), SimError> {
            self.stepped_with.push(self.drive());
            self.p += h * self.drive();
            Ok(())
        }
    }

    /// A controller on one axis per side: states `z_m`, `z_s` (reported as `dHat`), commands
    /// `fm = z_m − 0.1 fh`, `fs = z_s − 0.1 fe`, torques `2 f`; `z' = ±(xm − xs)`; initialized at
    /// `z_m = xm`, `z_s = xs` of the inputs when initialization ends (before: following them).
    pub struct MockController {
        z: [f64; 2],
        inputs: ControllerInputs<2>,
        initialized: bool,
    }

    impl MockController {
        fn new() -> Self {
            Self {
                z: [0.0; 2],
                inputs: ControllerInputs {
                    master: Measurement::zeros(),
                    slave: Measurement::zeros(),
                },
                initialized: false,
            }
        }
        fn state(&self) -> [f64; 2] {
            if self.initialized {
                self.z
            } else {
                [self.inputs.master.x[0], self.inputs.slave.x[0]]
            }
        }
    }

    impl Component for MockController {
        type Inputs = ControllerInputs<2>;
        type Outputs = ControllerOutputs<2>;
        type Feedthrough = ControllerFeedthrough<2>;
        fn set_inputs(&mut self, inputs: &ControllerInputs<2>) -> Result<(), SimError> {
            self.inputs = *inputs;
            Ok(())
        }
        fn outputs(&mut self) -> Result<ControllerOutputs<2>, SimError> {
            let z = self.state();
            let fm = z[0] - 0.1 * self.inputs.master.force[0];
            let fs = z[1] - 0.1 * self.inputs.slave.force[0];
            let v = |a: f64| Vector2::new(a, 0.0);
            Ok(ControllerOutputs {
                fm: v(fm),
                fs: v(fs),
                tau_m: v(2.0 * fm),
                tau_s: v(2.0 * fs),
                dhat_m: v(z[0]),
                dhat_s: v(z[1]),
            })
        }
        fn feedthrough(&mut self) -> Result<ControllerFeedthrough<2>, SimError> {
            let mut d = SMatrix::<f64, 8, 8>::zeros();
            d[(0, 2)] = -0.1; // master.f[1] on master.fh[1]
            d[(2, 6)] = -0.1; // slave.f[1] on slave.fe[1]
            d[(4, 2)] = -0.2; // master.tau[1]
            d[(6, 6)] = -0.2; // slave.tau[1]
            let mut ft = ControllerFeedthrough::zeros();
            for i in 0..8 {
                for j in 0..8 {
                    ft.set(i, j, d[(i, j)]);
                }
            }
            Ok(ft)
        }
        fn exit_initialization(&mut self) -> Result<(), SimError> {
            self.z = self.state();
            self.initialized = true;
            Ok(())
        }
        fn step(&mut self, _t: f64, h: f64) -> Result<(), SimError> {
            let e = self.inputs.master.x[0] - self.inputs.slave.x[0];
            self.z[0] -= h * e;
            self.z[1] += h * e;
            Ok(())
        }
    }

    impl ControllerComponent<2, TwoLinkArm> for MockController {}

    pub fn nominal() -> NominalModels<2, TwoLinkArm> {
        let arm = TwoLinkArm::new(
            teleop_core::TwoLinkParams {
                m1: 1.0,
                m2: 1.0,
                l1: 1.0,
                l2: 1.0,
            },
            0.0,
        );
        NominalModels {
            master: arm,
            slave: arm,
        }
    }

    pub const H: f64 = 0.1;
    pub const STEPS: usize = 6;

    /// Runs the mock system; returns the commands each site stepped with and the samples.
    pub fn run_mock(
        coupling: Coupling,
        actuation: Actuation,
    ) -> ([Vec<f64>; 2], Vec<Sample<2>>, f64) {
        let (mut c, mut m, mut s) = (
            MockController::new(),
            MockSite::new(1.0),
            MockSite::new(3.0),
        );
        let settings = CosimSettings {
            coupling,
            actuation,
            start_time: 0.0,
            period: H,
            periods: STEPS,
            record_every: 1,
            divergence_limit: 1e6,
        };
        let run = run::<2, TwoLink, _, _, _>(
            Components {
                controller: &mut c,
                master: &mut m,
                slave: &mut s,
            },
            &nominal(),
            &settings,
            &mut |_| {},
        );
        let run = run.unwrap();
        (
            [m.stepped_with, s.stepped_with],
            run.trajectory.samples,
            run.max_loop_residual,
        )
    }
}

// The expected sequences below are written from the coupling definitions alone, as scalar
// recursions of the mock system (module docs of the mocks): site `i` has position `p_i`,
// `x''_i = u_i + p_i`, force `2 x''_i`, `p_i += h u_i`; the controller commands
// `F_i = z_i − 0.1 force_i` (the site applies `u_i = g F_i`, `g = 1` through `f`, `g = 2` through
// `tau`), `z_m −= h e`, `z_s += h e` with `e = x_m − x_s` of its inputs, `z_i = x_i` of its inputs
// until initialization ends.
#[cfg(test)]
mod expected {
    /// State of the mock system as the recursions see it.
    #[derive(Clone, Copy)]
    pub struct Mock {
        pub p: [f64; 2],
        pub z: [f64; 2],
        /// The controller's inputs: positions and forces.
        pub x_in: [f64; 2],
        pub f_in: [f64; 2],
        /// The sites' held commands.
        pub u: [f64; 2],
        pub initialized: bool,
        pub g: f64,
    }

    impl Mock {
        pub fn new(g: f64) -> Self {
            Self {
                p: [1.0, 3.0],
                z: [0.0; 2],
                x_in: [0.0; 2],
                f_in: [0.0; 2],
                u: [0.0; 2],
                initialized: false,
                g,
            }
        }
        fn z_now(&self) -> [f64; 2] {
            if self.initialized { self.z } else { self.x_in }
        }
        /// Site outputs (x, force) at the held commands.
        pub fn site_out(&self) -> ([f64; 2], [f64; 2]) {
            (self.p, [0, 1].map(|i| 2.0 * (self.u[i] + self.p[i])))
        }
        /// The commands the sites would apply, at the controller's inputs.
        pub fn ctrl_out(&self) -> [f64; 2] {
            let z = self.z_now();
            [0, 1].map(|i| self.g * (z[i] - 0.1 * self.f_in[i]))
        }
        pub fn exit(&mut self) {
            self.z = self.z_now();
            self.initialized = true;
        }
        /// Steps everything; returns the commands the sites stepped with.
        pub fn step(&mut self, h: f64) -> [f64; 2] {
            let e = self.x_in[0] - self.x_in[1];
            self.z[0] -= h * e;
            self.z[1] += h * e;
            for i in 0..2 {
                self.p[i] += h * self.u[i];
            }
            self.u
        }
    }

    /// The commands each site steps with, per step, for `steps` steps.
    pub fn sampled(g: f64, h: f64, steps: usize) -> Vec<[f64; 2]> {
        let mut m = Mock::new(g);
        let transfer = |m: &mut Mock| {
            (m.x_in, m.f_in) = m.site_out();
            m.u = m.ctrl_out();
        };
        transfer(&mut m);
        m.exit();
        let mut out = Vec::new();
        for _ in 0..steps {
            out.push(m.step(h));
            transfer(&mut m);
        }
        out
    }

    pub fn jacobi(g: f64, h: f64, steps: usize, updates: usize) -> Vec<[f64; 2]> {
        let mut m = Mock::new(g);
        let sweep = |m: &mut Mock| {
            let (x, f) = m.site_out();
            let u = m.ctrl_out();
            (m.x_in, m.f_in, m.u) = (x, f, u);
        };
        for _ in 0..updates {
            sweep(&mut m);
        }
        m.exit();
        sweep(&mut m);
        let mut out = Vec::new();
        for _ in 0..steps {
            out.push(m.step(h));
            sweep(&mut m);
        }
        out
    }

    /// The loop in closed form: `u = g (z − 0.1·2 (u/g·g… ))`, i.e. with the site applying `u`,
    /// `u_i = g (z_i − 0.2 (u_i + p_i))`, so `u_i = g (z_i − 0.2 p_i) / (1 + 0.2 g)`.
    pub fn exact(g: f64, h: f64, steps: usize) -> Vec<[f64; 2]> {
        let mut m = Mock::new(g);
        let solve = |m: &mut Mock| {
            m.x_in = m.p;
            let z = m.z_now();
            m.u = [0, 1].map(|i| g * (z[i] - 0.2 * m.p[i]) / (1.0 + 0.2 * g));
        };
        solve(&mut m);
        m.exit();
        let mut out = Vec::new();
        for _ in 0..steps {
            solve(&mut m);
            out.push(m.step(h));
        }
        out
    }
}

#[cfg(test)]
mod coupling_tests {
    use super::tests_support::*;
    use super::*;

    fn check_against(coupling: Coupling, expected: impl Fn(f64) -> Vec<[f64; 2]>) {
        for (actuation, g) in [(Actuation::Cartesian, 1.0), (Actuation::JointTorque, 2.0)] {
            let (stepped, samples, residual) = run_mock(coupling, actuation);
            let want = expected(g);
            assert_eq!(stepped[0].len(), want.len());
            for (k, w) in want.iter().enumerate() {
                for i in 0..2 {
                    // The master runs the same few operations in another order: round-off of
                    // values of order 1.
                    assert!(
                        (stepped[i][k] - w[i]).abs() < 1e-12,
                        "{coupling:?} {actuation:?} step {k} site {i}: {} vs {}",
                        stepped[i][k],
                        w[i]
                    );
                }
            }
            // The recorded command at t_k is the one the sites then apply.
            for (k, w) in want.iter().enumerate() {
                let applied = match actuation {
                    Actuation::Cartesian => samples[k].master.f[0],
                    Actuation::JointTorque => 2.0 * samples[k].master.f[0],
                };
                assert!((applied - w[0]).abs() < 1e-12, "{coupling:?} sample {k}");
            }
            assert_eq!(samples.len(), STEPS + 1);
            if coupling == Coupling::Exact {
                assert!(residual < 1e-14, "loop residual {residual:e}");
            }
        }
    }

    #[test]
    fn sampled_coupling_applies_the_command_of_the_current_outputs() {
        check_against(Coupling::Sampled, |g| expected::sampled(g, H, STEPS));
    }

    #[test]
    fn jacobi_coupling_applies_the_command_read_before_the_new_inputs() {
        for updates in [0, 1, 2, 3] {
            check_against(
                Coupling::Jacobi {
                    init_updates: updates,
                },
                |g| expected::jacobi(g, H, STEPS, updates),
            );
        }
        // The couplings differ: one period of delay in the feedthrough path.
        let (a, _, _) = run_mock(Coupling::ECOS, Actuation::Cartesian);
        let (b, _, _) = run_mock(Coupling::Sampled, Actuation::Cartesian);
        assert!((a[0][3] - b[0][3]).abs() > 1e-3, "{a:?} vs {b:?}");
    }

    #[test]
    fn exact_coupling_solves_the_loop_at_every_communication_point() {
        check_against(Coupling::Exact, |g| expected::exact(g, H, STEPS));
    }
}
