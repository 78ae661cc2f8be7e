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
//! (README "Departures from the paper", item 4). The couplings differ in which values each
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
//! fixed point `u = U(y(u))` is the 4×4 linear system `(I − D_c D_s)(u − u_p) = U_p − u_p`.
//! Exact for this system (the laws are affine in these inputs and the sites' outputs affine in
//! their commands), so the commands at the solution equal the prediction up to round-off
//! ([`CosimRun::max_loop_residual`]). The commands are then held over the period (zero-order
//! hold): the result approaches continuous mode at first order in the period.

use crate::closed_loop::{
    Actuation, ControllerOutputs, NominalModels, SampledController, SimError, Trajectory, check,
    make_sample,
};
use crate::plant::{Command, Commands, ContactReport, Plant, Sensors, SideSensors};
use crate::site::{Site, SiteCommand};
use nalgebra::{Matrix4, SMatrix, Vector2, Vector4};
use teleop_core::Measurement;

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

/// The controller's inputs: both arms' measurements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerInputs {
    /// Master measurement (`master.q`, …, `master.fh`).
    pub master: Measurement<2>,
    /// Slave measurement (`slave.q`, …, `slave.fe`).
    pub slave: Measurement<2>,
}

impl ControllerInputs {
    /// The inputs the sites' sensors make.
    pub fn from_sensors(master: &SideSensors, slave: &SideSensors) -> Self {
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
    pub fn at_rest(master: &SideSensors, slave: &SideSensors) -> Self {
        let pose = |s: &SideSensors| {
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

/// `∂(commands)/∂(feedthrough measurements)` of the controller.
///
/// Rows ([`ControllerFeedthrough::ROWS`]): `master.f[1..2]`, `slave.f[1..2]`,
/// `master.tau[1..2]`, `slave.tau[1..2]`; columns ([`ControllerFeedthrough::COLUMNS`]):
/// `master.xdd[1..2]`, `master.fh[1..2]`, `slave.xdd[1..2]`, `slave.fe[1..2]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerFeedthrough(pub SMatrix<f64, 8, 8>);

impl ControllerFeedthrough {
    /// Row names (the controller FMU's outputs).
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
    /// Column names (the controller FMU's inputs).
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

    /// The native controller's blocks: [`teleop_core::Feedthrough`] for the forces, `Ĵᵀ` times
    /// them for the torques (`tau = Ĵᵀ f` through the nominal Jacobians `jm`, `js`).
    pub fn from_blocks(
        ft: &teleop_core::Feedthrough<2>,
        jm: &nalgebra::Matrix2<f64>,
        js: &nalgebra::Matrix2<f64>,
    ) -> Self {
        let mut d = SMatrix::<f64, 8, 8>::zeros();
        // fm = fm0 + Fm,fh fh + Fm,acc_s x''s + Fm,fe fe; fs likewise with x''m.
        d.fixed_view_mut::<2, 2>(0, 2).copy_from(&ft.fm_fh);
        d.fixed_view_mut::<2, 2>(0, 4).copy_from(&ft.fm_acc_s);
        d.fixed_view_mut::<2, 2>(0, 6).copy_from(&ft.fm_fe);
        d.fixed_view_mut::<2, 2>(2, 0).copy_from(&ft.fs_acc_m);
        d.fixed_view_mut::<2, 2>(2, 2).copy_from(&ft.fs_fh);
        d.fixed_view_mut::<2, 2>(2, 6).copy_from(&ft.fs_fe);
        let fm_rows: SMatrix<f64, 2, 8> = d.fixed_view::<2, 8>(0, 0).into_owned();
        let fs_rows: SMatrix<f64, 2, 8> = d.fixed_view::<2, 8>(2, 0).into_owned();
        d.fixed_view_mut::<2, 8>(4, 0)
            .copy_from(&(jm.transpose() * fm_rows));
        d.fixed_view_mut::<2, 8>(6, 0)
            .copy_from(&(js.transpose() * fs_rows));
        Self(d)
    }
}

/// A site's inputs, named like the plant FMUs': the plant applies `τ = Jᵀ f + tau`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SiteInputs {
    /// Cartesian force on the end effector (N), mapped through the true Jacobian.
    pub f: Vector2<f64>,
    /// Joint torques (N·m), applied directly.
    pub tau: Vector2<f64>,
}

/// A site's outputs: the sensors (`q`, `qd`, `x`, `xd`, `xdd`, `fh` or `fe`) and, for the
/// slave, the contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiteOutputs {
    /// Sensor readings.
    pub sensors: SideSensors,
    /// Contact force and penetration (zero on the master).
    pub contact: ContactReport,
}

/// `∂(x'', force)/∂(f, tau)` of a site: rows `xdd[1..2]`, `fh[1..2]` (or `fe`); columns
/// `f[1..2]`, `tau[1..2]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiteFeedthrough(pub Matrix4<f64>);

/// The controller as a component.
pub trait ControllerComponent:
    Component<
        Inputs = ControllerInputs,
        Outputs = ControllerOutputs,
        Feedthrough = ControllerFeedthrough,
    >
{
}

impl<T> ControllerComponent for T where
    T: Component<
            Inputs = ControllerInputs,
            Outputs = ControllerOutputs,
            Feedthrough = ControllerFeedthrough,
        > + ?Sized
{
}

/// A site (one arm with its hand or environment) as a component.
pub trait SiteComponent:
    Component<Inputs = SiteInputs, Outputs = SiteOutputs, Feedthrough = SiteFeedthrough>
{
}

impl<T> SiteComponent for T where
    T: Component<Inputs = SiteInputs, Outputs = SiteOutputs, Feedthrough = SiteFeedthrough>
        + ?Sized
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
pub struct CosimRun {
    /// The recorded samples.
    pub trajectory: Trajectory,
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
pub fn site_inputs(out: &ControllerOutputs, actuation: Actuation) -> [SiteInputs; 2] {
    match actuation {
        Actuation::Cartesian => [
            SiteInputs {
                f: out.fm,
                tau: Vector2::zeros(),
            },
            SiteInputs {
                f: out.fs,
                tau: Vector2::zeros(),
            },
        ],
        Actuation::JointTorque => [
            SiteInputs {
                f: Vector2::zeros(),
                tau: out.tau_m,
            },
            SiteInputs {
                f: Vector2::zeros(),
                tau: out.tau_s,
            },
        ],
    }
}

/// The four connected commands (master, slave; `f` or `tau`) as one vector.
fn connected(out: &ControllerOutputs, actuation: Actuation) -> Vector4<f64> {
    let (m, s) = match actuation {
        Actuation::Cartesian => (out.fm, out.fs),
        Actuation::JointTorque => (out.tau_m, out.tau_s),
    };
    Vector4::new(m[0], m[1], s[0], s[1])
}

/// The connected commands as site inputs.
fn inputs_of(u: &Vector4<f64>, actuation: Actuation) -> [SiteInputs; 2] {
    let m = Vector2::new(u[0], u[1]);
    let s = Vector2::new(u[2], u[3]);
    match actuation {
        Actuation::Cartesian => [
            SiteInputs {
                f: m,
                tau: Vector2::zeros(),
            },
            SiteInputs {
                f: s,
                tau: Vector2::zeros(),
            },
        ],
        Actuation::JointTorque => [
            SiteInputs {
                f: Vector2::zeros(),
                tau: m,
            },
            SiteInputs {
                f: Vector2::zeros(),
                tau: s,
            },
        ],
    }
}

/// The values read from the components at one instant.
#[derive(Debug, Clone, Copy)]
struct Read {
    sites: [SiteOutputs; 2],
    controller: ControllerOutputs,
}

impl Read {
    fn sensors(&self) -> Sensors {
        Sensors {
            master: self.sites[0].sensors,
            slave: self.sites[1].sensors,
        }
    }
}

/// The components with what the master knows about them: the inputs the sites hold.
struct Master<'c, 'a, C: ?Sized, M: ?Sized, S: ?Sized> {
    c: &'c mut Components<'a, C, M, S>,
    actuation: Actuation,
    /// The sites' inputs as last set (their start values, zero, before the first set).
    held: [SiteInputs; 2],
}

impl<C, M, S> Master<'_, '_, C, M, S>
where
    C: ControllerComponent + ?Sized,
    M: SiteComponent + ?Sized,
    S: SiteComponent + ?Sized,
{
    fn site_outputs(&mut self) -> Result<[SiteOutputs; 2], SimError> {
        Ok([self.c.master.outputs()?, self.c.slave.outputs()?])
    }

    fn set_sites(&mut self, inputs: [SiteInputs; 2]) -> Result<(), SimError> {
        self.c.master.set_inputs(&inputs[0])?;
        self.c.slave.set_inputs(&inputs[1])?;
        self.held = inputs;
        Ok(())
    }

    fn set_controller(&mut self, sites: &[SiteOutputs; 2]) -> Result<(), SimError> {
        self.c
            .controller
            .set_inputs(&ControllerInputs::from_sensors(
                &sites[0].sensors,
                &sites[1].sensors,
            ))
    }

    /// One pass in connection order: the sites' outputs to the controller, its commands to
    /// the sites (fmpy's container with the plant→controller connections first).
    fn transfer_in_order(&mut self) -> Result<Read, SimError> {
        let sites = self.site_outputs()?;
        self.set_controller(&sites)?;
        let controller = self.c.controller.outputs()?;
        self.set_sites(site_inputs(&controller, self.actuation))?;
        Ok(Read { sites, controller })
    }

    /// Every output, read before any input is set.
    fn read_all(&mut self) -> Result<Read, SimError> {
        Ok(Read {
            sites: self.site_outputs()?,
            controller: self.c.controller.outputs()?,
        })
    }

    /// Every input, set from values read before (a Jacobi transfer).
    fn set_all(&mut self, read: &Read) -> Result<(), SimError> {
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
    /// there with the residual of the affine prediction.
    fn solve_loop(&mut self, time: f64) -> Result<(Read, f64), SimError> {
        let actuation = self.actuation;
        let u_p = connected_inputs(&self.held, actuation);
        let sites_p = self.site_outputs()?;
        self.set_controller(&sites_p)?;
        let out_p = self.c.controller.outputs()?;
        let dc = self.c.controller.feedthrough()?.0;
        let ds = [
            self.c.master.feedthrough()?.0,
            self.c.slave.feedthrough()?.0,
        ];
        // The site inputs the actuation connects (f: columns 0..2, tau: 2..4) and the
        // controller outputs that drive them (f: rows 0..4, tau: 4..8).
        let (col, row) = match actuation {
            Actuation::Cartesian => (0, 0),
            Actuation::JointTorque => (2, 4),
        };
        // D_s: the eight feedthrough outputs (x''m, fh, x''s, fe) per connected command.
        let mut dsm = SMatrix::<f64, 8, 4>::zeros();
        for (i, d) in ds.iter().enumerate() {
            dsm.fixed_view_mut::<4, 2>(4 * i, 2 * i)
                .copy_from(&d.fixed_view::<4, 2>(0, col));
        }
        let dcm: SMatrix<f64, 4, 8> = dc.fixed_view::<4, 8>(row, 0).into_owned();
        let loop_matrix = Matrix4::identity() - dcm * dsm;
        let rhs = connected(&out_p, actuation) - u_p;
        let delta = loop_matrix.lu().solve(&rhs).ok_or(SimError::Diverged {
            time,
            signal: "algebraic loop matrix (singular)",
            value: 0.0,
            limit: 0.0,
        })?;
        let u_star = u_p + delta;
        self.set_sites(inputs_of(&u_star, actuation))?;
        let sites = self.site_outputs()?;
        self.set_controller(&sites)?;
        let controller = self.c.controller.outputs()?;
        let residual = (connected(&controller, actuation) - u_star).amax();
        // Hold the controller's own commands (equal to u* up to the residual).
        self.set_sites(site_inputs(&controller, actuation))?;
        Ok((Read { sites, controller }, residual))
    }
}

/// The connected commands the sites hold, as one vector.
fn connected_inputs(held: &[SiteInputs; 2], actuation: Actuation) -> Vector4<f64> {
    let pick = |i: &SiteInputs| match actuation {
        Actuation::Cartesian => i.f,
        Actuation::JointTorque => i.tau,
    };
    let (m, s) = (pick(&held[0]), pick(&held[1]));
    Vector4::new(m[0], m[1], s[0], s[1])
}

/// Runs the system from its start time for `settings.periods` communication steps with the
/// coupling `settings.coupling` (module docs), recording every `settings.record_every` steps.
///
/// The recorded command is the one the sites apply from that instant on, and the lumped
/// disturbance is the one realised by the command that produced the recorded accelerations
/// (the previous period's, except in the exact coupling, where they are consistent with the
/// current one). `progress` is called with the time after each communication step.
pub fn run<C, M, S>(
    mut components: Components<'_, C, M, S>,
    nominal: &NominalModels,
    settings: &CosimSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<CosimRun, SimError>
where
    C: ControllerComponent + ?Sized,
    M: SiteComponent + ?Sized,
    S: SiteComponent + ?Sized,
{
    let h = settings.period;
    if !(h.is_finite() && h > 0.0) || settings.record_every == 0 {
        return Err(SimError::Settings(format!(
            "communication step {h} s must be positive and the recording interval at least one \
             step (got {})",
            settings.record_every
        )));
    }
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
            m.solve_loop(t0)?;
            m.exit_initialization()?;
            let (r, res) = m.solve_loop(t0)?;
            residual = res;
            r
        }
    };
    let zero = Vector2::zeros();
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
        samples: Vec::with_capacity(settings.periods / settings.record_every + 1),
    };
    for k in 0..=settings.periods {
        let t = t0 + k as f64 * h;
        if k > 0 {
            read = match settings.coupling {
                Coupling::Sampled => m.transfer_in_order()?,
                Coupling::Jacobi { .. } => {
                    let r = m.read_all()?;
                    m.set_all(&r)?;
                    r
                }
                Coupling::Exact => {
                    let (r, res) = m.solve_loop(t)?;
                    residual = residual.max(res);
                    producing = r.controller;
                    r
                }
            };
        }
        let sensors = read.sensors();
        let out = &read.controller;
        if k % settings.record_every == 0 {
            let (d_m, d_s) =
                nominal.lumped_disturbance(&sensors, &producing.fm, &producing.fs, t)?;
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

/// A [`Plant`] (both arms integrated together) as the two site components of the sampled
/// coupling: [`PlantSites::sites`] gives the master and the slave site, which share the plant.
///
/// The commands the two sites are given are applied to the plant together, once both are
/// known (at the next read of an output or the next step), so that the plant sees the same
/// calls as in the loop without this master. The plant advances by `substeps` steps of
/// `step` when the first of the two sites is stepped over a period. Its readings are those
/// of [`Plant::sensors`] (`x''` and the forces realised by the last step), so there is no
/// feedthrough: [`Component::feedthrough`] is refused (the exact coupling of a native plant
/// is continuous mode).
pub struct PlantSites<'p, P: Plant + ?Sized> {
    plant: std::cell::RefCell<&'p mut P>,
    actuation: Actuation,
    commands: std::cell::Cell<Commands>,
    dirty: std::cell::Cell<bool>,
    periods: std::cell::Cell<usize>,
    substeps: usize,
    step: f64,
}

/// One side of a [`PlantSites`].
pub struct PlantSite<'s, 'p, P: Plant + ?Sized> {
    shared: &'s PlantSites<'p, P>,
    side: usize,
    periods: usize,
}

impl<'p, P: Plant + ?Sized> PlantSites<'p, P> {
    /// Shares `plant`, whose commands are `actuation`'s, advanced by `substeps` steps of
    /// `step` (s) per communication step. The plant's commands are zero until set.
    pub fn new(plant: &'p mut P, actuation: Actuation, substeps: usize, step: f64) -> Self {
        Self {
            plant: std::cell::RefCell::new(plant),
            actuation,
            commands: std::cell::Cell::new(Commands {
                master: Command::CartesianForce(Vector2::zeros()),
                slave: Command::CartesianForce(Vector2::zeros()),
            }),
            dirty: std::cell::Cell::new(false),
            periods: std::cell::Cell::new(0),
            substeps,
            step,
        }
    }

    /// The master and the slave site.
    pub fn sites(&self) -> [PlantSite<'_, 'p, P>; 2] {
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
        }
    }
}

impl<P: Plant + ?Sized> Component for PlantSite<'_, '_, P> {
    type Inputs = SiteInputs;
    type Outputs = SiteOutputs;
    type Feedthrough = SiteFeedthrough;

    fn set_inputs(&mut self, inputs: &SiteInputs) -> Result<(), SimError> {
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

    fn outputs(&mut self) -> Result<SiteOutputs, SimError> {
        self.shared.flush();
        let plant = self.shared.plant.borrow();
        let sensors = plant.sensors();
        Ok(if self.side == 0 {
            SiteOutputs {
                sensors: sensors.master,
                contact: ContactReport::default(),
            }
        } else {
            SiteOutputs {
                sensors: sensors.slave,
                contact: plant.contact(),
            }
        })
    }

    fn feedthrough(&mut self) -> Result<SiteFeedthrough, SimError> {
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
            for _ in 0..shared.substeps {
                plant.step(shared.step)?;
            }
            shared.periods.set(self.periods);
        }
        Ok(())
    }
}

/// A [`Site`] (one arm with its hand or environment, integrated on its own) as a site
/// component: the command is the site's, its readings feed through the command with the
/// site's exact affine response ([`Site::feedthrough`]), and a step is [`Site::step`].
pub struct NativeSite<S: Site> {
    site: S,
}

impl<S: Site> NativeSite<S> {
    /// Wraps `site` (its time is the run's start time).
    pub fn new(site: S) -> Self {
        Self { site }
    }

    /// The site.
    pub fn site(&self) -> &S {
        &self.site
    }
}

impl<S: Site> Component for NativeSite<S> {
    type Inputs = SiteInputs;
    type Outputs = SiteOutputs;
    type Feedthrough = SiteFeedthrough;

    fn set_inputs(&mut self, inputs: &SiteInputs) -> Result<(), SimError> {
        self.site.set_command(&SiteCommand {
            f: inputs.f,
            tau: inputs.tau,
        });
        Ok(())
    }

    fn outputs(&mut self) -> Result<SiteOutputs, SimError> {
        Ok(SiteOutputs {
            sensors: self.site.sensors(),
            contact: self.site.contact(),
        })
    }

    fn feedthrough(&mut self) -> Result<SiteFeedthrough, SimError> {
        let d = self.site.feedthrough();
        let mut m = Matrix4::zeros();
        m.fixed_view_mut::<2, 2>(0, 0).copy_from(&d.xdd_f);
        m.fixed_view_mut::<2, 2>(0, 2).copy_from(&d.xdd_tau);
        m.fixed_view_mut::<2, 2>(2, 0).copy_from(&d.force_f);
        m.fixed_view_mut::<2, 2>(2, 2).copy_from(&d.force_tau);
        Ok(SiteFeedthrough(m))
    }

    fn exit_initialization(&mut self) -> Result<(), SimError> {
        Ok(())
    }

    fn step(&mut self, _t: f64, h: f64) -> Result<(), SimError> {
        Ok(self.site.step(h)?)
    }
}

/// A [`SampledController`] (the native controller or the FMU) as the controller component of
/// the sampled and Jacobi couplings.
///
/// In initialization mode the controller is initialized at the inputs whenever its outputs
/// are read (observers at zero, filters at the measurements), and again when initialization
/// ends if the inputs changed since; it has no feedthrough derivatives (the exact coupling
/// uses [`crate::closed_loop::NativeSampled`]'s or the FMU's).
pub struct SampledComponent<'c, C: SampledController + ?Sized> {
    controller: &'c mut C,
    t0: f64,
    inputs: ControllerInputs,
    /// The inputs the controller was last initialized at (None: not yet).
    initialized_at: Option<ControllerInputs>,
    running: bool,
}

impl<'c, C: SampledController + ?Sized> SampledComponent<'c, C> {
    /// Wraps `controller`, in initialization mode at `t0`.
    pub fn new(controller: &'c mut C, t0: f64) -> Self {
        Self {
            controller,
            t0,
            inputs: ControllerInputs {
                master: Measurement::zeros(),
                slave: Measurement::zeros(),
            },
            initialized_at: None,
            running: false,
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

impl<C: SampledController + ?Sized> Component for SampledComponent<'_, C> {
    type Inputs = ControllerInputs;
    type Outputs = ControllerOutputs;
    type Feedthrough = ControllerFeedthrough;

    fn set_inputs(&mut self, inputs: &ControllerInputs) -> Result<(), SimError> {
        self.inputs = *inputs;
        Ok(())
    }

    fn outputs(&mut self) -> Result<ControllerOutputs, SimError> {
        if !self.running {
            self.initialize()?;
        }
        let i = self.inputs;
        self.controller.outputs(&i.master, &i.slave)
    }

    fn feedthrough(&mut self) -> Result<ControllerFeedthrough, SimError> {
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

#[cfg(test)]
mod tests_support {
    use super::*;
    use crate::closed_loop::Sample;
    use teleop_core::TwoLinkArm;

    /// A site on one axis: state `p`, outputs `x = p`, `x'' = f + tau + p`, force `2 x''`;
    /// `p' = f + tau` over a step (exact for held inputs: `p += h (f + tau)`).
    pub struct MockSite {
        p: f64,
        input: SiteInputs,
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
        type Inputs = SiteInputs;
        type Outputs = SiteOutputs;
        type Feedthrough = SiteFeedthrough;
        fn set_inputs(&mut self, inputs: &SiteInputs) -> Result<(), SimError> {
            self.input = *inputs;
            Ok(())
        }
        fn outputs(&mut self) -> Result<SiteOutputs, SimError> {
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
        fn feedthrough(&mut self) -> Result<SiteFeedthrough, SimError> {
            let mut d = Matrix4::zeros();
            // ∂x''[1]/∂f[1] = ∂x''[1]/∂tau[1] = 1, the force twice that.
            for c in [0, 2] {
                d[(0, c)] = 1.0;
                d[(2, c)] = 2.0;
            }
            Ok(SiteFeedthrough(d))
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
        inputs: ControllerInputs,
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
        type Inputs = ControllerInputs;
        type Outputs = ControllerOutputs;
        type Feedthrough = ControllerFeedthrough;
        fn set_inputs(&mut self, inputs: &ControllerInputs) -> Result<(), SimError> {
            self.inputs = *inputs;
            Ok(())
        }
        fn outputs(&mut self) -> Result<ControllerOutputs, SimError> {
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
        fn feedthrough(&mut self) -> Result<ControllerFeedthrough, SimError> {
            let mut d = SMatrix::<f64, 8, 8>::zeros();
            d[(0, 2)] = -0.1; // master.f[1] on master.fh[1]
            d[(2, 6)] = -0.1; // slave.f[1] on slave.fe[1]
            d[(4, 2)] = -0.2; // master.tau[1]
            d[(6, 6)] = -0.2; // slave.tau[1]
            Ok(ControllerFeedthrough(d))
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

    pub fn nominal() -> NominalModels {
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
    pub fn run_mock(coupling: Coupling, actuation: Actuation) -> ([Vec<f64>; 2], Vec<Sample>, f64) {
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
        let run = run(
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
