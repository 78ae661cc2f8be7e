//! The plant interface shared by the analytic and the rapier plant.
//!
//! A plant holds the master and slave arms with their true parameters, friction, the hand on
//! the master and the environment at the slave. The controller loop applies commands, steps the
//! plant with the commands held, and reads sensors. The same loop, CLI and scenario files run on
//! any plant.
//!
//! Every type is generic in the number of joints `N` (the task-space dimension) and, where it
//! holds arm parameters, in the arm family `F` ([`crate::family`]), as are the rapier plant
//! (`plant_rapier::RapierPlant<N, F>`) and the co-simulation components ([`crate::cosim`]).

use crate::arm_model::ArmParameters;
use crate::family::ArmFamily;
use teleop_core::{Measurement, Vector};

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The master (operator side).
    Master,
    /// The slave (environment side).
    Slave,
}

impl Side {
    /// Both sides, master first (the order of every table that lists both).
    pub const ALL: [Side; 2] = [Side::Master, Side::Slave];

    /// `"master"` or `"slave"`, as in variable names.
    pub fn name(self) -> &'static str {
        match self {
            Self::Master => "master",
            Self::Slave => "slave",
        }
    }
}

/// Which plant simulates the arms (its spelling in scenario files: `plant = "analytic"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// The analytic equations of motion.
    Analytic,
    /// rapier2d multibodies.
    Rapier,
}

/// How one arm is actuated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command<const N: usize> {
    /// A Cartesian force on the end effector (N; for `N = 3` a torque on `φ`, N·m, last),
    /// mapped by the plant through its **true** Jacobian: `τ = Jᵀ f` (equations (1)–(2) take
    /// the force directly).
    CartesianForce(Vector<N>),
    /// Joint torques (N·m), e.g. `Ĵᵀ f` through the controller's nominal Jacobian.
    JointTorque(Vector<N>),
}

/// Commands for both arms, held until the next call of [`Plant::set_commands`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commands<const N: usize> {
    /// Master command.
    pub master: Command<N>,
    /// Slave command.
    pub slave: Command<N>,
}

impl Commands<2> {
    /// Zero force on both arms.
    pub const ZERO: Self = Self {
        master: Command::CartesianForce(nalgebra::Vector2::new(0.0, 0.0)),
        slave: Command::CartesianForce(nalgebra::Vector2::new(0.0, 0.0)),
    };
}

impl<const N: usize> Commands<N> {
    /// Zero force on both arms ([`Commands::ZERO`] for any `N`).
    pub fn zero() -> Self {
        Self {
            master: Command::CartesianForce(Vector::<N>::zeros()),
            slave: Command::CartesianForce(Vector::<N>::zeros()),
        }
    }
}

/// What the sensors of one arm read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideSensors<const N: usize> {
    /// Joint positions (rad).
    pub q: Vector<N>,
    /// Joint velocities (rad/s).
    pub qd: Vector<N>,
    /// End-effector position (m; `φ` in rad).
    pub x: Vector<N>,
    /// End-effector velocity (m/s).
    pub xd: Vector<N>,
    /// End-effector acceleration realised by the last step (m/s²).
    pub xdd: Vector<N>,
    /// Interaction force: `fh` on the master, `fe` on the slave (N), see
    /// [`crate::interaction`] for signs.
    pub force: Vector<N>,
}

impl<const N: usize> SideSensors<N> {
    /// The controller's view of these readings.
    pub fn measurement(&self) -> Measurement<N> {
        Measurement {
            q: self.q,
            qd: self.qd,
            x: self.x,
            xd: self.xd,
            xdd: self.xdd,
            force: self.force,
        }
    }
}

/// Sensor readings of both arms at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors<const N: usize> {
    /// Master readings.
    pub master: SideSensors<N>,
    /// Slave readings.
    pub slave: SideSensors<N>,
}

/// Contact quantities for figures and summaries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactReport<const N: usize> {
    /// Force the environment exerts on the slave's end effector (N), `−fe`.
    pub force: Vector<N>,
    /// Penetration depth into the wall (m); 0 without a wall or out of contact.
    pub penetration: f64,
}

impl<const N: usize> Default for ContactReport<N> {
    fn default() -> Self {
        Self {
            force: Vector::<N>::zeros(),
            penetration: 0.0,
        }
    }
}

/// Why a plant step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// The true arm model cannot be evaluated (singular pose, non-finite state).
    #[error("{side} arm at t = {time:.6} s: {source}")]
    Arm {
        /// Which arm.
        side: &'static str,
        /// Simulation time (s).
        time: f64,
        /// The model's error.
        source: teleop_core::ArmError,
    },
    /// A configuration the plant cannot simulate.
    #[error("{0}")]
    Unsupported(String),
    /// The step size is not positive and finite.
    #[error("plant step {0} is not positive and finite")]
    StepSize(f64),
}

/// A simulated master–slave pair with hand and environment, with `N` joints per arm.
pub trait Plant<const N: usize> {
    /// Short name for reports (`"analytic"`, `"rapier"`).
    fn name(&self) -> &'static str;
    /// Simulation time (s).
    fn time(&self) -> f64;
    /// Sets the commands held during the following steps.
    fn set_commands(&mut self, commands: &Commands<N>);
    /// Advances the plant by `dt` with the commands held.
    fn step(&mut self, dt: f64) -> Result<(), PlantError>;
    /// Current readings. `xdd` and the forces are those realised by the last step (at time
    /// zero: those of the initial state under the current commands).
    fn sensors(&self) -> Sensors<N>;
    /// Contact force and penetration at the slave.
    fn contact(&self) -> ContactReport<N>;
    /// [`Self::contact`] given the current readings `sensors` (= [`Self::sensors`]), for
    /// plants that derive the contact from them without computing them again.
    fn contact_from(&self, sensors: &Sensors<N>) -> ContactReport<N> {
        let _ = sensors;
        self.contact()
    }
    /// Total mechanical energy of the arms (J), for integrator checks.
    fn energy(&self) -> f64;
}

/// The physical description of one arm of family `F` with `N` joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSpec<const N: usize, F: ArmFamily<N>> {
    /// True masses and lengths (without payload).
    pub params: F::Params,
    /// Extra point mass at the end effector (kg), unknown to the controller.
    pub payload: f64,
    /// Joint friction.
    pub friction: crate::friction::StribeckFriction<N>,
    /// Initial joint angles (rad); the arm starts at rest.
    pub initial_q: Vector<N>,
    /// A constant Cartesian force on the end effector that no sensor measures (N): the
    /// simplest lumped disturbance, for observer checks.
    pub disturbance: Vector<N>,
}

impl<const N: usize, F: ArmFamily<N>> ArmSpec<N, F> {
    /// The true arm model including the payload.
    pub fn arm(&self, gravity: f64) -> F::Arm {
        self.params.model(self.payload, gravity)
    }
}

/// Everything a plant needs: both arms, gravity, hand and environment.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantSpec<const N: usize, F: ArmFamily<N>> {
    /// Gravity along −y (m/s²).
    pub gravity: f64,
    /// Master arm.
    pub master: ArmSpec<N, F>,
    /// Slave arm.
    pub slave: ArmSpec<N, F>,
    /// Operator's hand on the master.
    pub hand: crate::interaction::Hand<N>,
    /// Environment at the slave.
    pub environment: crate::interaction::Environment<N>,
}
