//! The plant interface shared by the analytic and the rapier plant.
//!
//! A plant holds the master and slave arms with their true parameters, friction, the hand on
//! the master and the environment at the slave. The controller loop applies commands, steps the
//! plant with the commands held, and reads sensors. The same loop, CLI and scenario files run on
//! any plant.

use nalgebra::Vector2;
use teleop_core::Measurement;

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The master (operator side).
    Master,
    /// The slave (environment side).
    Slave,
}

impl Side {
    /// `"master"` or `"slave"`, as in variable names.
    pub fn name(self) -> &'static str {
        match self {
            Self::Master => "master",
            Self::Slave => "slave",
        }
    }
}

/// How one arm is actuated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// A Cartesian force on the end effector (N), mapped by the plant through its **true**
    /// Jacobian: `τ = Jᵀ f` (equations (1)–(2) take the force directly).
    CartesianForce(Vector2<f64>),
    /// Joint torques (N·m), e.g. `Ĵᵀ f` through the controller's nominal Jacobian.
    JointTorque(Vector2<f64>),
}

/// Commands for both arms, held until the next call of [`Plant::set_commands`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commands {
    /// Master command.
    pub master: Command,
    /// Slave command.
    pub slave: Command,
}

impl Commands {
    /// Zero force on both arms.
    pub const ZERO: Self = Self {
        master: Command::CartesianForce(Vector2::new(0.0, 0.0)),
        slave: Command::CartesianForce(Vector2::new(0.0, 0.0)),
    };
}

/// What the sensors of one arm read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideSensors {
    /// Joint positions (rad).
    pub q: Vector2<f64>,
    /// Joint velocities (rad/s).
    pub qd: Vector2<f64>,
    /// End-effector position (m).
    pub x: Vector2<f64>,
    /// End-effector velocity (m/s).
    pub xd: Vector2<f64>,
    /// End-effector acceleration realised by the last step (m/s²).
    pub xdd: Vector2<f64>,
    /// Interaction force: `fh` on the master, `fe` on the slave (N), see
    /// [`crate::interaction`] for signs.
    pub force: Vector2<f64>,
}

impl SideSensors {
    /// The controller's view of these readings.
    pub fn measurement(&self) -> Measurement<2> {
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
pub struct Sensors {
    /// Master readings.
    pub master: SideSensors,
    /// Slave readings.
    pub slave: SideSensors,
}

/// Contact quantities for figures and summaries.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactReport {
    /// Force the environment exerts on the slave's end effector (N), `−fe`.
    pub force: Vector2<f64>,
    /// Penetration depth into the wall (m); 0 without a wall or out of contact.
    pub penetration: f64,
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

/// A simulated master–slave pair with hand and environment.
pub trait Plant {
    /// Short name for reports (`"analytic"`, `"rapier"`).
    fn name(&self) -> &'static str;
    /// Simulation time (s).
    fn time(&self) -> f64;
    /// Sets the commands held during the following steps.
    fn set_commands(&mut self, commands: &Commands);
    /// Advances the plant by `dt` with the commands held.
    fn step(&mut self, dt: f64) -> Result<(), PlantError>;
    /// Current readings. `xdd` and the forces are those realised by the last step (at time
    /// zero: those of the initial state under the current commands).
    fn sensors(&self) -> Sensors;
    /// Contact force and penetration at the slave.
    fn contact(&self) -> ContactReport;
    /// [`Self::contact`] given the current readings `sensors` (= [`Self::sensors`]), for
    /// plants that derive the contact from them without computing them again.
    fn contact_from(&self, sensors: &Sensors) -> ContactReport {
        let _ = sensors;
        self.contact()
    }
    /// Total mechanical energy of the arms (J), for integrator checks.
    fn energy(&self) -> f64;
}

/// The physical description of one arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSpec {
    /// True masses and lengths (without payload).
    pub params: teleop_core::TwoLinkParams,
    /// Extra point mass at the end effector (kg), unknown to the controller.
    pub payload: f64,
    /// Joint friction.
    pub friction: crate::friction::StribeckFriction<2>,
    /// Initial joint angles (rad); the arm starts at rest.
    pub initial_q: Vector2<f64>,
    /// A constant Cartesian force on the end effector that no sensor measures (N): the
    /// simplest lumped disturbance, for observer checks.
    pub disturbance: Vector2<f64>,
}

impl ArmSpec {
    /// The true arm model including the payload.
    pub fn arm(&self, gravity: f64) -> teleop_core::TwoLinkArm {
        teleop_core::TwoLinkArm::new(self.params.with_payload(self.payload), gravity)
    }
}

/// Everything a plant needs: both arms, gravity, hand and environment.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantSpec {
    /// Gravity along −y (m/s²).
    pub gravity: f64,
    /// Master arm.
    pub master: ArmSpec,
    /// Slave arm.
    pub slave: ArmSpec,
    /// Operator's hand on the master.
    pub hand: crate::interaction::Hand,
    /// Environment at the slave.
    pub environment: crate::interaction::Environment,
}
