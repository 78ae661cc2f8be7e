//! A site: one arm with what it touches — the master with the operator's hand (and its
//! exogenous force), or the slave with its environment — simulated on its own under a held
//! command.
//!
//! With the controller's commands held over a period (sampled mode, an FMU step) the master and
//! the slave do not interact: each is a system of its own. A [`Site`] is that system with typed
//! inputs ([`SiteCommand`]: a Cartesian force through the true Jacobian plus joint torques) and
//! outputs ([`SideSensors`], [`ContactReport`], friction, exogenous force, energy), its own
//! integrator and internal step ([`Site::step`] is exact for held inputs up to that integrator's
//! error), the affine response of its outputs to its command where the backend has one
//! ([`Site::feedthrough`]), and snapshots ([`SiteSnapshot`]).
//!
//! Implementations: [`crate::analytic_site::AnalyticSite`] (the analytic equations of motion,
//! RK4 or the ROS34PW2 W-method) and `plant_rapier::RapierSite` (one rapier world per site).
//! [`SitePair`] makes a [`Plant`] of a master and a slave site; the analytic plant steps its
//! two [`crate::arm_site::ArmSite`]s the same way, so both give the same bits.

use crate::arm_site::Interaction;
use crate::family::ArmFamily;
use crate::interaction::{Environment, Hand, embed, planar};
use crate::plant::{
    ArmSpec, Command, Commands, ContactReport, Plant, PlantError, PlantSpec, Sensors, Side,
    SideSensors,
};
use teleop_core::{Matrix, Vector};

/// What a site's actuators apply: `τ = Jᵀ f + tau`, with `J` the arm's **true** Jacobian.
///
/// The controller's `cartesian_force` actuation sets `f` (equations (1)–(2) take the force),
/// the `joint_torque` actuation sets `tau` (`Ĵᵀ f` through the nominal Jacobian); both may be
/// non-zero at once (the plant FMUs have both inputs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiteCommand<const N: usize> {
    /// Cartesian force on the end effector (N), mapped through the true Jacobian.
    pub f: Vector<N>,
    /// Joint torques applied directly (N·m).
    pub tau: Vector<N>,
}

impl SiteCommand<2> {
    /// No force, no torque.
    pub const ZERO: Self = Self {
        f: nalgebra::Vector2::new(0.0, 0.0),
        tau: nalgebra::Vector2::new(0.0, 0.0),
    };
}

impl<const N: usize> SiteCommand<N> {
    /// No force, no torque ([`SiteCommand::ZERO`] for any `N`).
    pub fn zero() -> Self {
        Self {
            f: Vector::<N>::zeros(),
            tau: Vector::<N>::zeros(),
        }
    }

    /// The joint torques `Jᵀ f + tau` for the Jacobian `jacobian`.
    #[inline]
    pub fn torque(&self, jacobian: &Matrix<N>) -> Vector<N> {
        jacobian.transpose() * self.f + self.tau
    }
}

impl<const N: usize> From<Command<N>> for SiteCommand<N> {
    fn from(c: Command<N>) -> Self {
        match c {
            Command::CartesianForce(f) => Self {
                f,
                tau: Vector::<N>::zeros(),
            },
            Command::JointTorque(tau) => Self {
                f: Vector::<N>::zeros(),
                tau,
            },
        }
    }
}

/// The exact partial derivatives of the outputs that depend directly on the command, at the
/// current state: `x''` is affine in `(f, tau)` (`x'' = J A⁻¹ (Jᵀ f + tau + b) + J' q'`), and so
/// are the measured force (`fh = fh⁰ − mh x''`, `fe = fe⁰ + me x''`) and the contact force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiteFeedthrough<const N: usize> {
    /// `∂x''/∂f = J A⁻¹ Jᵀ` (1/kg).
    pub xdd_f: Matrix<N>,
    /// `∂x''/∂tau = J A⁻¹` (1/(kg·m)).
    pub xdd_tau: Matrix<N>,
    /// `∂force/∂f` of the measured `fh` (master) or `fe` (slave).
    pub force_f: Matrix<N>,
    /// `∂force/∂tau`.
    pub force_tau: Matrix<N>,
    /// `∂(contact force)/∂f` of [`ContactReport::force`].
    pub contact_f: Matrix<N>,
    /// `∂(contact force)/∂tau`.
    pub contact_tau: Matrix<N>,
}

impl SiteFeedthrough<2> {
    /// All blocks zero: outputs that do not depend on the current command (a realised
    /// acceleration, read after the step that produced it).
    pub const ZERO: Self = Self {
        xdd_f: nalgebra::Matrix2::new(0.0, 0.0, 0.0, 0.0),
        xdd_tau: nalgebra::Matrix2::new(0.0, 0.0, 0.0, 0.0),
        force_f: nalgebra::Matrix2::new(0.0, 0.0, 0.0, 0.0),
        force_tau: nalgebra::Matrix2::new(0.0, 0.0, 0.0, 0.0),
        contact_f: nalgebra::Matrix2::new(0.0, 0.0, 0.0, 0.0),
        contact_tau: nalgebra::Matrix2::new(0.0, 0.0, 0.0, 0.0),
    };
}

impl<const N: usize> SiteFeedthrough<N> {
    /// [`SiteFeedthrough::ZERO`] for any `N`.
    pub fn zero() -> Self {
        let z = Matrix::<N>::zeros();
        Self {
            xdd_f: z,
            xdd_tau: z,
            force_f: z,
            force_tau: z,
            contact_f: z,
            contact_tau: z,
        }
    }
}

/// The hand (master) or the environment (slave) a site owns.
#[derive(Debug, Clone, PartialEq)]
pub enum SiteInteraction<const N: usize> {
    /// The operator's hand on the master.
    Hand(Hand<N>),
    /// The environment at the slave.
    Environment(Environment<N>),
}

impl<const N: usize> SiteInteraction<N> {
    /// The borrowed view [`crate::arm_site::ArmSite`] integrates with.
    pub fn as_interaction(&self) -> Interaction<'_, N> {
        match self {
            Self::Hand(h) => Interaction::Hand(h),
            Self::Environment(e) => Interaction::Environment(e),
        }
    }

    /// The side this interaction belongs to.
    pub fn side(&self) -> Side {
        match self {
            Self::Hand(_) => Side::Master,
            Self::Environment(_) => Side::Slave,
        }
    }

    /// Mass attached at the end effector as inertia only (kg).
    pub fn attached_mass(&self) -> f64 {
        self.as_interaction().attached_mass()
    }

    /// `∂(measured force)/∂x''` on the translational axes: `−mh` for the hand
    /// (`fh = fh⁰ − mh x''`), `me` for a spring–damper environment (`fe = fe⁰ + me x''`), zero
    /// for walls and free space (the attached mass is a point mass: nothing on `φ`).
    pub fn force_acceleration_gain(&self) -> f64 {
        match self {
            Self::Hand(h) => -h.impedance.mass,
            Self::Environment(e) => e.attached_mass(),
        }
    }

    /// `∂(measured torque)/∂φ''` on `φ` (three links): `−Jφ` of the hand, `Jφ` of a
    /// spring–damper environment, zero for walls and free space.
    pub fn force_rotation_acceleration_gain(&self) -> f64 {
        match self {
            Self::Hand(h) => -h.rotation.inertia,
            Self::Environment(e) => e.attached().rotational,
        }
    }

    /// The exogenous force `fh*(t)` or `fe*(t)` (N); zero for walls and free space.
    pub fn exogenous_force(&self, t: f64) -> Vector<N> {
        match self {
            Self::Hand(h) => h.exogenous.at::<N>(t),
            Self::Environment(Environment::SpringDamper { exogenous, .. }) => exogenous.at::<N>(t),
            Self::Environment(_) => Vector::<N>::zeros(),
        }
    }

    /// Contact quantities for the given readings: for a compliant wall its penalty force and
    /// penetration; otherwise the force on the end effector, `−fe` (the master has none).
    /// A rigid wall's force comes from the contact solver, not from here.
    pub fn contact(&self, s: &SideSensors<N>) -> ContactReport<N> {
        match self {
            Self::Hand(_) => ContactReport::default(),
            Self::Environment(Environment::CompliantWall(w)) => {
                let (x, xd) = (planar(&s.x), planar(&s.xd));
                ContactReport {
                    force: embed(&w.contact_force(&x, &xd)),
                    penetration: w.penetration(&x, &xd).0.max(0.0),
                }
            }
            Self::Environment(_) => ContactReport {
                force: -s.force,
                penetration: 0.0,
            },
        }
    }

    /// Whether [`Self::contact`]'s force is `−fe` (and so shares `fe`'s dependence on the
    /// command): every environment but the walls.
    pub fn contact_is_minus_force(&self) -> bool {
        matches!(
            self,
            Self::Environment(Environment::SpringDamper { .. } | Environment::Free)
        )
    }
}

/// Everything one site needs: its arm, gravity, and its hand or environment.
#[derive(Debug, Clone, PartialEq)]
pub struct SiteSpec<const N: usize, F: ArmFamily<N>> {
    /// Gravity along −y (m/s²).
    pub gravity: f64,
    /// The arm.
    pub arm: ArmSpec<N, F>,
    /// Hand (master) or environment (slave).
    pub interaction: SiteInteraction<N>,
}

impl<const N: usize, F: ArmFamily<N>> SiteSpec<N, F> {
    /// The site of `side` in a plant specification.
    pub fn of(plant: &PlantSpec<N, F>, side: Side) -> Self {
        match side {
            Side::Master => Self {
                gravity: plant.gravity,
                arm: plant.master,
                interaction: SiteInteraction::Hand(plant.hand.clone()),
            },
            Side::Slave => Self {
                gravity: plant.gravity,
                arm: plant.slave,
                interaction: SiteInteraction::Environment(plant.environment.clone()),
            },
        }
    }

    /// Which arm.
    pub fn side(&self) -> Side {
        self.interaction.side()
    }
}

/// How [`Site::step`] splits a step `dt` into the site's internal steps of length `h`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubstepPlan {
    /// Internal steps of length exactly `h`.
    pub full: usize,
    /// One more, shorter, last step (s), when `dt` is not a whole multiple of `h`.
    pub last: Option<f64>,
}

/// Relative tolerance within which a step counts as a whole multiple of the internal step
/// (the one `LoopSettings::ratio` uses): `n` steps of `h` then advance by `n h`, not by `dt`,
/// so that a master's `dt = 1e-3 ± 5e-16` (libcosim's nanosecond grid) takes the same steps as
/// `dt = 1e-3`.
pub const MULTIPLE_TOLERANCE: f64 = 1e-9;

/// Splits `dt` into steps of `h`: `n` steps if `dt` is `n h` to [`MULTIPLE_TOLERANCE`] · `n`,
/// else `⌊dt/h⌋` steps of `h` and a shorter last step of the remainder (a `dt` below `h` is
/// one step of `dt`). Refuses a `dt` or `h` that is not positive and finite.
pub fn substep_plan(dt: f64, h: f64) -> Result<SubstepPlan, PlantError> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(PlantError::StepSize(dt));
    }
    if !(h.is_finite() && h > 0.0) {
        return Err(PlantError::StepSize(h));
    }
    let r = dt / h;
    let n = r.round();
    if n >= 1.0 && (r - n).abs() <= MULTIPLE_TOLERANCE * n {
        return Ok(SubstepPlan {
            full: n as usize,
            last: None,
        });
    }
    let full = r.floor();
    let last = dt - full * h;
    Ok(SubstepPlan {
        full: full as usize,
        last: Some(last),
    })
}

/// One arm with its hand or environment under a held command.
///
/// Outputs are read between steps: `q`, `q'`, `x`, `x'` of the current state; `x''` and the
/// measured force as the backend defines them (analytic: instantaneous, under the current
/// command; rapier: realised by the last step), see [`Site::feedthrough`].
pub trait Site<const N: usize> {
    /// Which arm.
    fn side(&self) -> Side;
    /// Short name of the backend (`"analytic"`, `"rapier"`).
    fn backend(&self) -> &'static str;
    /// Simulation time (s): the start time plus the internal steps taken.
    fn time(&self) -> f64;
    /// The internal step (s) [`Site::step`] splits a step into.
    fn step_size(&self) -> f64;
    /// The command held now.
    fn command(&self) -> SiteCommand<N>;
    /// Holds `command` from now on.
    fn set_command(&mut self, command: &SiteCommand<N>);
    /// One internal step of exactly `dt` with the command held.
    fn advance(&mut self, dt: f64) -> Result<(), PlantError>;
    /// Advances by `dt` with the command held, in internal steps of [`Site::step_size`]
    /// ([`substep_plan`]: a remainder becomes one shorter last step).
    fn step(&mut self, dt: f64) -> Result<(), PlantError> {
        let plan = substep_plan(dt, self.step_size())?;
        let h = self.step_size();
        for _ in 0..plan.full {
            self.advance(h)?;
        }
        if let Some(last) = plan.last {
            self.advance(last)?;
        }
        Ok(())
    }
    /// Sensor readings now.
    fn sensors(&self) -> SideSensors<N>;
    /// Contact force and penetration (zero for the master).
    fn contact(&self) -> ContactReport<N>;
    /// Joint friction torque at the current velocity (N·m; it opposes the motion).
    fn friction_torque(&self) -> Vector<N>;
    /// The exogenous force `fh*(t)` (master) or `fe*(t)` (slave) now (N).
    fn exogenous_force(&self) -> Vector<N>;
    /// Mechanical energy of the arm with its payload (J).
    fn energy(&self) -> f64;
    /// The exact response of `x''`, the measured force and the contact force to the command,
    /// at the current state: [`SiteFeedthrough::ZERO`] when those outputs do not depend on the
    /// current command (rapier's realised acceleration).
    fn feedthrough(&self) -> SiteFeedthrough<N>;
}

/// Saving and restoring a site's complete dynamic state.
pub trait SiteSnapshot {
    /// What a snapshot holds.
    type Snapshot: Clone + Send + 'static;
    /// The current state.
    fn snapshot(&self) -> Self::Snapshot;
    /// Back to a snapshot taken from this site (or one built identically): every later
    /// step gives the same bits as after the snapshot was taken.
    fn restore(&mut self, snapshot: &Self::Snapshot);
}

/// A master site and a slave site as one [`Plant`].
#[derive(Debug, Clone)]
pub struct SitePair<M, S> {
    /// The master with the hand.
    pub master: M,
    /// The slave with the environment.
    pub slave: S,
}

impl<const N: usize, M: Site<N>, S: Site<N>> Plant<N> for SitePair<M, S> {
    fn name(&self) -> &'static str {
        self.master.backend()
    }

    fn time(&self) -> f64 {
        self.master.time()
    }

    fn set_commands(&mut self, commands: &Commands<N>) {
        self.master.set_command(&commands.master.into());
        self.slave.set_command(&commands.slave.into());
    }

    fn step(&mut self, dt: f64) -> Result<(), PlantError> {
        self.master.step(dt)?;
        self.slave.step(dt)
    }

    fn sensors(&self) -> Sensors<N> {
        Sensors {
            master: self.master.sensors(),
            slave: self.slave.sensors(),
        }
    }

    fn contact(&self) -> ContactReport<N> {
        self.slave.contact()
    }

    fn energy(&self) -> f64 {
        self.master.energy() + self.slave.energy()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[allow(unused_imports)]
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn whole_multiples_take_full_steps_and_a_remainder_one_shorter_step() {
        let p = |dt, h| substep_plan(dt, h).unwrap();
        assert_eq!(
            p(1e-3, 1e-4),
            SubstepPlan {
                full: 10,
                last: None
            }
        );
        // libcosim's nanosecond grid: 1e-3 ± 5e-16 is still ten steps.
        assert_eq!(p(1e-3 + 5e-16, 1e-4).full, 10);
        assert_eq!(p(1e-3 - 5e-16, 1e-4).last, None);
        let q = p(2.5e-3, 1e-3);
        assert_eq!(q.full, 2);
        assert!((q.last.unwrap() - 5e-4).abs() < 1e-18);
        // Below one internal step: one step of dt.
        assert_eq!(
            p(3e-5, 1e-4),
            SubstepPlan {
                full: 0,
                last: Some(3e-5)
            }
        );
        for bad in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                substep_plan(bad, 1e-4),
                Err(PlantError::StepSize(_))
            ));
            assert!(matches!(
                substep_plan(1e-3, bad),
                Err(PlantError::StepSize(_))
            ));
        }
    }
}
