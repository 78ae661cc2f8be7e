//! The sites as [`fmi2_export::Model`]s, one generic model over the arm ([`SiteKind`]), the
//! backend ([`SiteBackend`]) and the number of joints `N`: [`MasterSiteModel`] (FMU
//! `master_site`), [`SlaveSiteModel`] (`slave_site`) on the analytic equations,
//! [`MasterSiteRapierModel`] (`master_site_rapier`), [`SlaveSiteRapierModel`]
//! (`slave_site_rapier`) on rapier, the three-link analytic
//! [`MasterSite3LinkModel`] (`master_site_3link`), [`SlaveSite3LinkModel`]
//! (`slave_site_3link`) and the three-link rapier [`MasterSiteRapier3LinkModel`]
//! (`master_site_rapier_3link`), [`SlaveSiteRapier3LinkModel`] (`slave_site_rapier_3link`).
//!
//! - The parameters are `fixed`: the site is (re)built from them when one changes, lazily,
//!   before any output is read and at `fmi2ExitInitializationMode` (which refuses values that
//!   define no site, naming the variable).
//! - Inputs `f`, `tau` are the command held over the next step (`τ = Jᵀ f + tau`).
//! - `fmi2DoStep(h)` integrates the site over `h` with its own integrator in internal steps
//!   of `integrator.step`; a step that is not a whole multiple ends with one shorter substep
//!   of the remainder ([`teleop_sim::site::substep_plan`]), so any step size is exact up to
//!   the integrator's error; one step of more than [`MAX_SUBSTEPS`] internal steps
//!   ([`MAX_RAPIER_SUBSTEPS`] on rapier) is refused
//!   (`fmi2Error` naming `integrator.step`).
//! - Outputs are those of the current state; `x''`, `fh`/`fe` and `contact.force` are those
//!   under the command held now (direct feedthrough, exact directional derivatives from the
//!   affine response [`teleop_sim::site::SiteFeedthrough`]). On rapier they are those
//!   realised by the last step once one has been taken (derivatives then exactly zero).

use crate::build::{ParameterValues, analytic_site_of, rapier_site_of};
use crate::start_values::Backend;
use crate::table::{Arms, Binding, InputId, OutputId, Table, build, build_for};
use fmi2_export::fmu_state::LayerState;
use fmi2_export::{Environment, Experiment, Log, Model, ModelError, Step};
use modeldesc::ModelDescription;
use plant_rapier::{RapierSite, RapierSiteState};
use std::marker::PhantomData;
use std::sync::LazyLock;
use teleop_core::Vector;
use teleop_sim::analytic_plant::JointState;
use teleop_sim::analytic_site::AnalyticSite;
use teleop_sim::family::{ArmFamily, ThreeLink, TwoLink};
use teleop_sim::plant::{ContactReport, Side, SideSensors};
use teleop_sim::site::{Site, SiteCommand, SiteSnapshot, SiteSpec, substep_plan};

/// Most internal steps one `fmi2DoStep` of an analytic site takes (100 s at the paper's
/// 1e-4 s, about 1 s of RK4): a larger communication step, or a tiny `integrator.step`, is
/// refused instead of running for hours.
pub const MAX_SUBSTEPS: usize = 1_000_000;

/// Most internal steps one `fmi2DoStep` of a rapier site takes (10 s at the paper's 1e-4 s):
/// a rapier internal step costs 10–25 µs through the FMU (`fmu_step` bench, loaded machine),
/// about 15 RK4 steps, so the analytic sites' bound would let one call run for tens of seconds
/// (the fuzzer's watchdog calls more than 5 s a hang); this one keeps a call to 1–2.5 s.
pub const MAX_RAPIER_SUBSTEPS: usize = 100_000;

/// Which site an FMU simulates.
pub trait SiteKind: Send + Sync + 'static {
    /// The arm.
    const SIDE: Side;
}

/// What simulates a site FMU of arms with `N` joints: its variable table, how its site is
/// built from the parameters, and what an FMU state holds of it.
pub trait SiteBackend<const N: usize>: Send + Sync + 'static {
    /// Which backend.
    const BACKEND: Backend;
    /// Most internal steps one `fmi2DoStep` takes ([`MAX_SUBSTEPS`],
    /// [`MAX_RAPIER_SUBSTEPS`]).
    const MAX_SUBSTEPS: usize;
    /// The site.
    type Site: Site<N> + Clone + Send + std::fmt::Debug + 'static;
    /// The site's dynamic state in an FMU state.
    type Dynamics: Clone + Send + 'static;
    /// The table of the FMU of `side`.
    fn table(side: Side) -> &'static Table;
    /// The site the parameters define, at rest in its initial pose at `start_time`.
    fn build(
        table: &Table,
        values: &ParameterValues,
        start_time: f64,
    ) -> Result<Self::Site, String>;
    /// Contact force and penetration given the site's current `sensors`.
    fn contact(site: &Self::Site, sensors: &SideSensors<N>) -> ContactReport<N>;
    /// The dynamic state now.
    fn dynamics(site: &Self::Site) -> Self::Dynamics;
    /// Back to `dynamics` with `command` held.
    fn restore(
        site: &mut Self::Site,
        dynamics: &Self::Dynamics,
        command: SiteCommand<N>,
    ) -> Result<(), String>;
    /// Appends the serialized FMU state.
    fn encode(state: &SiteState<Self::Dynamics, N>, out: &mut Vec<u8>);
    /// Reads a serialized FMU state whose layer part (life cycle, times) is `layer`.
    fn decode(
        table: &Table,
        bytes: &[u8],
        layer: &LayerState,
    ) -> Result<SiteState<Self::Dynamics, N>, String>;
}

/// The analytic equations of motion ([`AnalyticSite`]).
#[derive(Debug, Clone, Copy)]
pub struct Analytic;

/// The arms the analytic site FMUs are built for, by number of joints: the two-link point
/// masses (`N = 2`) and three planar links (`N = 3`, [`crate::three_link`]).
pub trait AnalyticArms<const N: usize> {
    /// The true arm's parameters.
    type Family: ArmFamily<N>;
    /// The table of the analytic FMU of `side`.
    fn table(side: Side) -> &'static Table;
    /// The site specification the parameters define, or why there is none (naming the
    /// variable).
    fn spec(table: &Table, values: &ParameterValues) -> Result<SiteSpec<N, Self::Family>, String>;
}

impl AnalyticArms<2> for Analytic {
    type Family = TwoLink;

    fn table(side: Side) -> &'static Table {
        match side {
            Side::Master => &MASTER_TABLE,
            Side::Slave => &SLAVE_TABLE,
        }
    }

    fn spec(table: &Table, values: &ParameterValues) -> Result<SiteSpec<2, TwoLink>, String> {
        crate::build::site_spec(table, values)
    }
}

impl AnalyticArms<3> for Analytic {
    type Family = ThreeLink;

    fn table(side: Side) -> &'static Table {
        match side {
            Side::Master => &MASTER_3LINK_TABLE,
            Side::Slave => &SLAVE_3LINK_TABLE,
        }
    }

    fn spec(table: &Table, values: &ParameterValues) -> Result<SiteSpec<3, ThreeLink>, String> {
        crate::three_link::site_spec(table, values)
    }
}

impl<const N: usize> SiteBackend<N> for Analytic
where
    Analytic: AnalyticArms<N>,
{
    const BACKEND: Backend = Backend::Analytic;
    const MAX_SUBSTEPS: usize = MAX_SUBSTEPS;
    type Site = AnalyticSite<N, <Analytic as AnalyticArms<N>>::Family>;
    type Dynamics = Dynamics<N>;

    fn table(side: Side) -> &'static Table {
        <Analytic as AnalyticArms<N>>::table(side)
    }

    fn build(table: &Table, values: &ParameterValues, t0: f64) -> Result<Self::Site, String> {
        let spec = <Analytic as AnalyticArms<N>>::spec(table, values)?;
        analytic_site_of(table, values, spec, t0)
    }

    fn contact(site: &Self::Site, sensors: &SideSensors<N>) -> ContactReport<N> {
        site.interaction().contact(sensors)
    }

    fn dynamics(site: &Self::Site) -> Dynamics<N> {
        let snap = site.snapshot();
        Dynamics {
            joints: snap.joints,
            time: snap.time,
            next_step: snap.next_step,
        }
    }

    fn restore(
        site: &mut Self::Site,
        d: &Dynamics<N>,
        command: SiteCommand<N>,
    ) -> Result<(), String> {
        site.restore_evaluated(d.joints, d.time, command, d.next_step)
            .map_err(|e| e.to_string())
    }

    fn encode(state: &SiteState<Dynamics<N>, N>, out: &mut Vec<u8>) {
        crate::state::encode(state, out);
    }

    fn decode(
        table: &Table,
        bytes: &[u8],
        layer: &LayerState,
    ) -> Result<SiteState<Dynamics<N>, N>, String> {
        crate::state::decode(table, bytes, layer)
    }
}

/// A rapier2d-f64 multibody in a world of its own ([`RapierSite`]).
#[derive(Debug, Clone, Copy)]
pub struct Rapier;

/// The arms the rapier site FMUs are built for, by number of joints: the two-link point
/// masses (`N = 2`) and three planar links (`N = 3`, [`crate::three_link`]).
pub trait RapierArms<const N: usize> {
    /// The true arm's parameters.
    type Family: ArmFamily<N>;
    /// The table of the rapier FMU of `side`.
    fn table(side: Side) -> &'static Table;
    /// The site specification the parameters define, or why there is none (naming the
    /// variable).
    fn spec(table: &Table, values: &ParameterValues) -> Result<SiteSpec<N, Self::Family>, String>;
}

impl RapierArms<2> for Rapier {
    type Family = TwoLink;

    fn table(side: Side) -> &'static Table {
        match side {
            Side::Master => &MASTER_RAPIER_TABLE,
            Side::Slave => &SLAVE_RAPIER_TABLE,
        }
    }

    fn spec(table: &Table, values: &ParameterValues) -> Result<SiteSpec<2, TwoLink>, String> {
        crate::build::site_spec(table, values)
    }
}

impl RapierArms<3> for Rapier {
    type Family = ThreeLink;

    fn table(side: Side) -> &'static Table {
        match side {
            Side::Master => &MASTER_RAPIER_3LINK_TABLE,
            Side::Slave => &SLAVE_RAPIER_3LINK_TABLE,
        }
    }

    fn spec(table: &Table, values: &ParameterValues) -> Result<SiteSpec<3, ThreeLink>, String> {
        crate::three_link::site_spec(table, values)
    }
}

impl<const N: usize> SiteBackend<N> for Rapier
where
    Rapier: RapierArms<N>,
{
    const BACKEND: Backend = Backend::Rapier;
    const MAX_SUBSTEPS: usize = MAX_RAPIER_SUBSTEPS;
    type Site = RapierSite<N, <Rapier as RapierArms<N>>::Family>;
    type Dynamics = RapierSiteState<N>;

    fn table(side: Side) -> &'static Table {
        <Rapier as RapierArms<N>>::table(side)
    }

    fn build(table: &Table, values: &ParameterValues, t0: f64) -> Result<Self::Site, String> {
        let spec = <Rapier as RapierArms<N>>::spec(table, values)?;
        rapier_site_of(table, values, spec, t0)
    }

    fn contact(site: &Self::Site, _sensors: &SideSensors<N>) -> ContactReport<N> {
        site.contact()
    }

    fn dynamics(site: &Self::Site) -> RapierSiteState<N> {
        site.snapshot()
    }

    fn restore(
        site: &mut Self::Site,
        d: &RapierSiteState<N>,
        _: SiteCommand<N>,
    ) -> Result<(), String> {
        // The snapshot holds the command it was taken with, which is the state's.
        site.restore(d);
        Ok(())
    }

    fn encode(_state: &SiteState<RapierSiteState<N>, N>, _out: &mut Vec<u8>) {
        // Unreachable: `canSerializeFMUstate` is false (`table::RAPIER_CAPABILITIES`), and
        // the layer refuses fmi2SerializeFMUstate before asking the model.
    }

    fn decode(
        _table: &Table,
        _bytes: &[u8],
        _layer: &LayerState,
    ) -> Result<SiteState<RapierSiteState<N>, N>, String> {
        Err(
            "the rapier site FMUs do not deserialize FMU states (canSerializeFMUstate = \
             false: rapier's sets have no serialization in this build)"
                .into(),
        )
    }
}

/// The master site with the operator's hand.
#[derive(Debug, Clone, Copy)]
pub struct Master;
/// The slave site with its environment.
#[derive(Debug, Clone, Copy)]
pub struct Slave;

static MASTER_TABLE: LazyLock<Table> = LazyLock::new(|| build(Side::Master, Backend::Analytic));
static SLAVE_TABLE: LazyLock<Table> = LazyLock::new(|| build(Side::Slave, Backend::Analytic));
static MASTER_RAPIER_TABLE: LazyLock<Table> =
    LazyLock::new(|| build(Side::Master, Backend::Rapier));
static SLAVE_RAPIER_TABLE: LazyLock<Table> = LazyLock::new(|| build(Side::Slave, Backend::Rapier));
static MASTER_3LINK_TABLE: LazyLock<Table> =
    LazyLock::new(|| build_for(Side::Master, Backend::Analytic, Arms::ThreeLink));
static SLAVE_3LINK_TABLE: LazyLock<Table> =
    LazyLock::new(|| build_for(Side::Slave, Backend::Analytic, Arms::ThreeLink));
static MASTER_RAPIER_3LINK_TABLE: LazyLock<Table> =
    LazyLock::new(|| build_for(Side::Master, Backend::Rapier, Arms::ThreeLink));
static SLAVE_RAPIER_3LINK_TABLE: LazyLock<Table> =
    LazyLock::new(|| build_for(Side::Slave, Backend::Rapier, Arms::ThreeLink));

/// The table of the site FMU of `arms`, `side` and `backend`.
pub fn table_of(arms: Arms, side: Side, backend: Backend) -> &'static Table {
    match (arms, backend) {
        (Arms::TwoLink, Backend::Analytic) => <Analytic as SiteBackend<2>>::table(side),
        (Arms::TwoLink, Backend::Rapier) => <Rapier as SiteBackend<2>>::table(side),
        (Arms::ThreeLink, Backend::Analytic) => <Analytic as SiteBackend<3>>::table(side),
        (Arms::ThreeLink, Backend::Rapier) => <Rapier as SiteBackend<3>>::table(side),
    }
}

impl SiteKind for Master {
    const SIDE: Side = Side::Master;
}

impl SiteKind for Slave {
    const SIDE: Side = Side::Slave;
}

/// The `master_site` model.
pub type MasterSiteModel = SiteModel<Master, Analytic, 2>;
/// The `slave_site` model.
pub type SlaveSiteModel = SiteModel<Slave, Analytic, 2>;
/// The `master_site_rapier` model.
pub type MasterSiteRapierModel = SiteModel<Master, Rapier, 2>;
/// The `slave_site_rapier` model.
pub type SlaveSiteRapierModel = SiteModel<Slave, Rapier, 2>;
/// The `master_site_3link` model: a planar three-link master arm with the hand.
pub type MasterSite3LinkModel = SiteModel<Master, Analytic, 3>;
/// The `slave_site_3link` model: a planar three-link slave arm with its environment.
pub type SlaveSite3LinkModel = SiteModel<Slave, Analytic, 3>;
/// The `master_site_rapier_3link` model: the three-link master with the hand on rapier.
pub type MasterSiteRapier3LinkModel = SiteModel<Master, Rapier, 3>;
/// The `slave_site_rapier_3link` model: the three-link slave with its environment on rapier
/// (the rigid wall by rapier's contact solver).
pub type SlaveSiteRapier3LinkModel = SiteModel<Slave, Rapier, 3>;

/// One instance of a site FMU of an arm with `N` joints.
#[derive(Debug, Clone)]
pub struct SiteModel<K, B: SiteBackend<N>, const N: usize> {
    table: &'static Table,
    values: ParameterValues,
    command: SiteCommand<N>,
    start_time: f64,
    site: Result<B::Site, String>,
    /// A parameter or the start time changed since the site was built.
    dirty: bool,
    kind: PhantomData<(K, B)>,
}

/// The dynamic part of an FMU state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dynamics<const N: usize> {
    /// Joint positions and velocities.
    pub joints: JointState<N>,
    /// The site's time (s).
    pub time: f64,
    /// The W-method's step proposal (s).
    pub next_step: f64,
}

/// What `fmi2GetFMUstate` copies (`D`: the backend's [`SiteBackend::Dynamics`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SiteState<D, const N: usize> {
    /// Parameter values.
    pub values: ParameterValues,
    /// Held command.
    pub command: SiteCommand<N>,
    /// Start time of the experiment (s).
    pub start_time: f64,
    /// The site's dynamic state; `None` when the parameters define no site.
    pub dynamics: Option<D>,
}

impl<K: SiteKind, B: SiteBackend<N>, const N: usize> Default for SiteModel<K, B, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<K: SiteKind, B: SiteBackend<N>, const N: usize> SiteModel<K, B, N> {
    /// An instance with every variable at its start value.
    pub fn new() -> Self {
        let table = B::table(K::SIDE);
        let values = ParameterValues::start(table);
        Self {
            site: B::build(table, &values, 0.0),
            table,
            values,
            command: SiteCommand::zero(),
            start_time: 0.0,
            dirty: false,
            kind: PhantomData,
        }
    }

    /// The table.
    pub fn table(&self) -> &'static Table {
        self.table
    }

    /// The site the parameters define (built now if they changed).
    pub fn site(&mut self) -> Result<&B::Site, ModelError> {
        self.ensure();
        self.site.as_ref().map_err(|m| ModelError::new(m.clone()))
    }

    fn ensure(&mut self) {
        if self.dirty {
            self.site = B::build(self.table, &self.values, self.start_time);
            if let Ok(s) = &mut self.site {
                s.set_command(&self.command);
            }
            self.dirty = false;
        }
    }

    fn output(site: &B::Site, id: OutputId, cache: &mut Option<Cache<N>>) -> f64 {
        let c = cache.get_or_insert_with(|| Cache::of::<B>(site));
        match id {
            OutputId::Q(i) => c.sensors.q[i],
            OutputId::Qd(i) => c.sensors.qd[i],
            OutputId::X(i) => c.sensors.x[i],
            OutputId::Xd(i) => c.sensors.xd[i],
            OutputId::Xdd(i) => c.sensors.xdd[i],
            OutputId::Force(i) => c.sensors.force[i],
            OutputId::ContactForce(i) => c.contact.force[i],
            OutputId::Penetration => c.contact.penetration,
            OutputId::Friction(i) => c.friction[i],
            OutputId::Exogenous(i) => c.exogenous[i],
            OutputId::Energy => site.energy(),
        }
    }
}

/// The outputs of one state, evaluated once per `fmi2GetReal`.
struct Cache<const N: usize> {
    sensors: SideSensors<N>,
    contact: ContactReport<N>,
    friction: Vector<N>,
    exogenous: Vector<N>,
}

impl<const N: usize> Cache<N> {
    fn of<B: SiteBackend<N>>(site: &B::Site) -> Self {
        let sensors = site.sensors();
        Self {
            contact: B::contact(site, &sensors),
            sensors,
            friction: site.friction_torque(),
            exogenous: site.exogenous_force(),
        }
    }
}

fn set_input<const N: usize>(command: &mut SiteCommand<N>, id: InputId, v: f64) {
    match id {
        InputId::F(i) => command.f[i] = v,
        InputId::Tau(i) => command.tau[i] = v,
    }
}

fn input<const N: usize>(command: &SiteCommand<N>, id: InputId) -> f64 {
    match id {
        InputId::F(i) => command.f[i],
        InputId::Tau(i) => command.tau[i],
    }
}

impl<K: SiteKind, B: SiteBackend<N>, const N: usize> Model for SiteModel<K, B, N> {
    type State = SiteState<B::Dynamics, N>;

    fn description() -> &'static ModelDescription {
        &B::table(K::SIDE).description
    }

    fn instantiate(_env: &Environment) -> Result<Self, ModelError> {
        Ok(Self::new())
    }

    fn setup_experiment(&mut self, e: &Experiment, _log: &mut Log) -> Result<(), ModelError> {
        self.start_time = e.start_time;
        self.dirty = true;
        Ok(())
    }

    fn exit_initialization_mode(&mut self, _log: &mut Log) -> Result<(), ModelError> {
        self.site().map(|_| ())
    }

    fn do_step(&mut self, step: &Step, _log: &mut Log) -> Result<(), ModelError> {
        self.ensure();
        let site = self.site.as_mut().map_err(|m| ModelError::new(m.clone()))?;
        let plan = substep_plan(step.size, site.step_size())
            .map_err(|e| ModelError::new(e.to_string()))?;
        if plan.full >= B::MAX_SUBSTEPS {
            return Err(ModelError::new(format!(
                "communication step {} s is {} internal steps of integrator.step = {} s; at most \
                 {} per fmi2DoStep",
                step.size,
                plan.full,
                site.step_size(),
                B::MAX_SUBSTEPS
            )));
        }
        site.step(step.size)
            .map_err(|e| ModelError::new(e.to_string()))
    }

    fn get_real(
        &mut self,
        vars: &[usize],
        values: &mut [f64],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        self.ensure();
        let mut cache = None;
        for (&k, out) in vars.iter().zip(values.iter_mut()) {
            *out = match self.table.bindings[k] {
                Binding::Input(id) => input(&self.command, id),
                Binding::Real(p) => self.values.reals[p],
                Binding::Output(id) => match &self.site {
                    Ok(site) => Self::output(site, id, &mut cache),
                    Err(m) => return Err(ModelError::new(m.clone())),
                },
                Binding::Int(_) => return Err(ModelError::new("not a Real variable")),
            };
        }
        Ok(())
    }

    fn set_real(
        &mut self,
        vars: &[usize],
        values: &[f64],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        for (&k, &v) in vars.iter().zip(values) {
            match self.table.bindings[k] {
                Binding::Input(id) => set_input(&mut self.command, id, v),
                Binding::Real(p) => {
                    self.values.reals[p] = v;
                    self.dirty = true;
                }
                _ => return Err(ModelError::new("not a settable Real variable")),
            }
        }
        if let Ok(site) = &mut self.site {
            site.set_command(&self.command);
        }
        Ok(())
    }

    fn get_integer(
        &mut self,
        vars: &[usize],
        values: &mut [i32],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        for (&k, out) in vars.iter().zip(values.iter_mut()) {
            match self.table.bindings[k] {
                Binding::Int(p) => *out = self.values.ints[p],
                _ => return Err(ModelError::new("not an Integer variable")),
            }
        }
        Ok(())
    }

    fn set_integer(
        &mut self,
        vars: &[usize],
        values: &[i32],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        for (&k, &v) in vars.iter().zip(values) {
            match self.table.bindings[k] {
                Binding::Int(p) => {
                    self.values.ints[p] = v;
                    self.dirty = true;
                }
                _ => return Err(ModelError::new("not an Integer variable")),
            }
        }
        Ok(())
    }

    fn directional_derivative(
        &mut self,
        unknowns: &[usize],
        knowns: &[usize],
        seed: &[f64],
        out: &mut [f64],
        _log: &mut Log,
    ) -> Result<(), ModelError> {
        self.ensure();
        let site = self.site.as_ref().map_err(|m| ModelError::new(m.clone()))?;
        let ft = site.feedthrough();
        for (&u, o) in unknowns.iter().zip(out.iter_mut()) {
            let Binding::Output(id) = self.table.bindings[u] else {
                return Err(ModelError::new("an unknown is not an output"));
            };
            let mut acc = 0.0;
            for (&k, &s) in knowns.iter().zip(seed) {
                let Binding::Input(input) = self.table.bindings[k] else {
                    return Err(ModelError::new("a known is not an input"));
                };
                let (f_block, tau_block, row) = match id {
                    OutputId::Xdd(i) => (&ft.xdd_f, &ft.xdd_tau, i),
                    OutputId::Force(i) => (&ft.force_f, &ft.force_tau, i),
                    OutputId::ContactForce(i) => (&ft.contact_f, &ft.contact_tau, i),
                    _ => continue,
                };
                acc += s * match input {
                    InputId::F(j) => f_block[(row, j)],
                    InputId::Tau(j) => tau_block[(row, j)],
                };
            }
            *o = acc;
        }
        Ok(())
    }

    fn get_state(&mut self) -> Result<Self::State, ModelError> {
        self.ensure();
        Ok(SiteState {
            values: self.values.clone(),
            command: self.command,
            start_time: self.start_time,
            dynamics: self.site.as_ref().ok().map(B::dynamics),
        })
    }

    fn set_state(&mut self, s: &Self::State, _log: &mut Log) -> Result<(), ModelError> {
        let mut site = if s.values == self.values && s.start_time == self.start_time {
            self.ensure();
            self.site.clone()
        } else {
            B::build(self.table, &s.values, s.start_time)
        };
        if let (Ok(site), Some(d)) = (&mut site, &s.dynamics) {
            B::restore(site, d, s.command)
                .map_err(|e| ModelError::new(format!("FMU state: {e}")))?;
        }
        self.values = s.values.clone();
        self.command = s.command;
        self.start_time = s.start_time;
        self.site = site;
        self.dirty = false;
        Ok(())
    }

    fn encode_state(s: &Self::State, out: &mut Vec<u8>) {
        B::encode(s, out);
    }

    fn decode_state(
        bytes: &[u8],
        layer: &LayerState,
        _log: &mut Log,
    ) -> Result<Self::State, ModelError> {
        B::decode(B::table(K::SIDE), bytes, layer).map_err(ModelError::new)
    }
}
