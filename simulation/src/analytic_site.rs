//! [`AnalyticSite`]: one arm with its hand or environment on the analytic equations of motion
//! ([`crate::analytic_plant`]), integrated by RK4 or the ROS34PW2 W-method
//! ([`crate::integrator`]) in internal steps of its own.
//!
//! Outputs at time `t` are those of the current state: `x''` is the instantaneous acceleration
//! under the command held now, `x'' = J A⁻¹ (Jᵀ f + tau + b) + J' q'`, so `x''`, the measured
//! force and the contact force depend directly (and affinely) on the command
//! ([`Site::feedthrough`] gives the exact blocks). This is the same arithmetic as
//! [`crate::analytic_plant::AnalyticPlant`], whose two arms are [`ArmSite`]s too: a
//! [`crate::site::SitePair`] of two analytic sites gives the analytic plant's bits.

use crate::analytic_plant::{AffineResponse, AnalyticArm, JointState};
use crate::arm_site::ArmSite;
use crate::family::ArmFamily;
use crate::integrator::Integrator;
use crate::interaction::Environment;
use crate::plant::{ContactReport, PlantError, Side, SideSensors};
use crate::site::{Site, SiteCommand, SiteFeedthrough, SiteInteraction, SiteSnapshot, SiteSpec};
use teleop_core::{CartesianArm, Matrix, Vector};

/// One arm with its hand or environment, on the analytic equations of motion.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalyticSite<const N: usize, F: ArmFamily<N>> {
    arm: AnalyticArm<N, F>,
    interaction: SiteInteraction<N>,
    integrator: Integrator,
    step: f64,
    state: JointState<N>,
    /// The response at `(state, time)` (it does not depend on the command): the next step's
    /// first stage and the outputs.
    resp: AffineResponse<N>,
    time: f64,
    command: SiteCommand<N>,
    /// The W-method's step proposal for the next interval.
    next_step: f64,
}

/// The dynamic state of an [`AnalyticSite`] (its parameters stay with the site).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalyticSiteState<const N: usize> {
    /// Joint positions and velocities.
    pub joints: JointState<N>,
    /// Time (s).
    pub time: f64,
    /// The command held.
    pub command: SiteCommand<N>,
    /// The W-method's step proposal for the next interval (s).
    pub next_step: f64,
    /// The response at `(joints, time)`.
    pub response: AffineResponse<N>,
}

impl<const N: usize, F: ArmFamily<N>> AnalyticSite<N, F> {
    /// The site at rest in its initial pose at time 0 with no command, integrated by
    /// `integrator` in internal steps of `step`.
    ///
    /// Refuses a rigid wall (the analytic model has no contact solver), a `step` that is not
    /// positive and finite, a W-method tolerance that is not, and an initial state the model
    /// cannot evaluate.
    pub fn new(
        spec: &SiteSpec<N, F>,
        integrator: Integrator,
        step: f64,
    ) -> Result<Self, PlantError> {
        if matches!(
            spec.interaction,
            SiteInteraction::Environment(Environment::RigidWall(_))
        ) {
            return Err(PlantError::Unsupported(
                "the analytic site has no contact solver: use a compliant_wall environment or \
                 the rapier backend for a rigid wall"
                    .into(),
            ));
        }
        if !(step.is_finite() && step > 0.0) {
            return Err(PlantError::StepSize(step));
        }
        if let Integrator::Rosenbrock { tolerance } = integrator
            && !(tolerance.is_finite() && tolerance > 0.0)
        {
            return Err(PlantError::Unsupported(format!(
                "W-method tolerance {tolerance} must be positive and finite"
            )));
        }
        let arm = AnalyticArm::new(&spec.arm, spec.gravity);
        let state = JointState {
            q: spec.arm.initial_q,
            qd: Vector::<N>::zeros(),
        };
        let mut site = Self {
            arm,
            interaction: spec.interaction.clone(),
            integrator,
            step,
            state,
            resp: AffineResponse::zero(),
            time: 0.0,
            command: SiteCommand::zero(),
            next_step: step,
        };
        site.resp = site.response_at(&state, 0.0)?;
        Ok(site)
    }

    /// The same site starting at time `t0` (the exogenous forces are functions of time).
    pub fn starting_at(mut self, t0: f64) -> Result<Self, PlantError> {
        self.set_joint_state(t0, self.state)?;
        Ok(self)
    }

    fn view(&self) -> ArmSite<'_, N, F> {
        ArmSite {
            arm: &self.arm,
            interaction: self.interaction.as_interaction(),
            command: self.command,
        }
    }

    fn response_at(&self, state: &JointState<N>, t: f64) -> Result<AffineResponse<N>, PlantError> {
        self.view()
            .response(state, t)
            .map_err(|source| PlantError::Arm {
                side: self.side().name(),
                time: t,
                source,
            })
    }

    /// The arm (true model and specification).
    pub fn arm(&self) -> &AnalyticArm<N, F> {
        &self.arm
    }

    /// The hand or environment.
    pub fn interaction(&self) -> &SiteInteraction<N> {
        &self.interaction
    }

    /// The integrator.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// Joint positions and velocities.
    pub fn joint_state(&self) -> JointState<N> {
        self.state
    }

    /// The affine response at the current state.
    pub fn response(&self) -> &AffineResponse<N> {
        &self.resp
    }

    /// Moves the site to `state` at time `t` (outputs re-evaluated there).
    pub fn set_joint_state(&mut self, t: f64, state: JointState<N>) -> Result<(), PlantError> {
        self.resp = self.response_at(&state, t)?;
        self.state = state;
        self.time = t;
        Ok(())
    }
}

impl<const N: usize, F: ArmFamily<N>> Site<N> for AnalyticSite<N, F> {
    fn side(&self) -> Side {
        self.interaction.side()
    }

    fn backend(&self) -> &'static str {
        "analytic"
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn step_size(&self) -> f64 {
        self.step
    }

    fn command(&self) -> SiteCommand<N> {
        self.command
    }

    fn set_command(&mut self, command: &SiteCommand<N>) {
        self.command = *command;
    }

    fn advance(&mut self, dt: f64) -> Result<(), PlantError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PlantError::StepSize(dt));
        }
        let mut h = self.next_step;
        let (next, resp) = self
            .view()
            .step(
                self.integrator,
                &self.state,
                &self.resp,
                self.time,
                dt,
                &mut h,
            )
            .map_err(|f| PlantError::Arm {
                side: self.side().name(),
                time: f.time,
                source: f.source,
            })?;
        self.state = next;
        self.resp = resp;
        self.next_step = h;
        self.time += dt;
        Ok(())
    }

    fn sensors(&self) -> SideSensors<N> {
        self.view().sensors(&self.state, &self.resp, self.time)
    }

    fn contact(&self) -> ContactReport<N> {
        self.interaction.contact(&self.sensors())
    }

    fn friction_torque(&self) -> Vector<N> {
        self.arm.spec.friction.torque(&self.state.qd)
    }

    fn exogenous_force(&self) -> Vector<N> {
        self.interaction.exogenous_force(self.time)
    }

    fn energy(&self) -> f64 {
        self.arm.model.energy(&self.state.q, &self.state.qd)
    }

    fn feedthrough(&self) -> SiteFeedthrough<N> {
        affine_feedthrough(&self.resp, &self.interaction)
    }
}

/// The exact blocks of [`SiteFeedthrough`] from an affine response: `∂x''/∂tau = J A⁻¹`,
/// `∂x''/∂f = J A⁻¹ Jᵀ`, the measured force `gain · ∂x''` with the interaction's
/// [`SiteInteraction::force_acceleration_gain`] on the translational rows and
/// [`SiteInteraction::force_rotation_acceleration_gain`] on `φ` (zero rows without a
/// rotational inertia), and the contact force `−∂fe` where it is `−fe`.
pub fn affine_feedthrough<const N: usize>(
    resp: &AffineResponse<N>,
    interaction: &SiteInteraction<N>,
) -> SiteFeedthrough<N> {
    let xdd_tau = resp.jacobian * resp.inertia_inv;
    let xdd_f = xdd_tau * resp.jacobian.transpose();
    let gain = interaction.force_acceleration_gain();
    let (mut force_f, mut force_tau) = (xdd_f * gain, xdd_tau * gain);
    let rot_gain = interaction.force_rotation_acceleration_gain();
    for r in 2..N {
        if rot_gain == 0.0 {
            force_f.row_mut(r).fill(0.0);
            force_tau.row_mut(r).fill(0.0);
        } else {
            force_f.set_row(r, &(xdd_f.row(r) * rot_gain));
            force_tau.set_row(r, &(xdd_tau.row(r) * rot_gain));
        }
    }
    let (contact_f, contact_tau) = if interaction.contact_is_minus_force() {
        (-force_f, -force_tau)
    } else {
        (Matrix::<N>::zeros(), Matrix::<N>::zeros())
    };
    SiteFeedthrough {
        xdd_f,
        xdd_tau,
        force_f,
        force_tau,
        contact_f,
        contact_tau,
    }
}

impl<const N: usize, F: ArmFamily<N>> SiteSnapshot for AnalyticSite<N, F> {
    type Snapshot = AnalyticSiteState<N>;

    fn snapshot(&self) -> AnalyticSiteState<N> {
        AnalyticSiteState {
            joints: self.state,
            time: self.time,
            command: self.command,
            next_step: self.next_step,
            response: self.resp,
        }
    }

    fn restore(&mut self, s: &AnalyticSiteState<N>) {
        self.state = s.joints;
        self.time = s.time;
        self.command = s.command;
        self.next_step = s.next_step;
        self.resp = s.response;
    }
}

impl<const N: usize, F: ArmFamily<N>> AnalyticSite<N, F> {
    /// Restores a dynamic state given without its response (e.g. decoded from bytes): the
    /// response is evaluated at `(joints, time)`, and a state the model cannot evaluate is
    /// refused with the site unchanged.
    pub fn restore_evaluated(
        &mut self,
        joints: JointState<N>,
        time: f64,
        command: SiteCommand<N>,
        next_step: f64,
    ) -> Result<(), PlantError> {
        if !(next_step.is_finite() && next_step > 0.0) {
            return Err(PlantError::StepSize(next_step));
        }
        let resp = self.response_at(&joints, time)?;
        self.restore(&AnalyticSiteState {
            joints,
            time,
            command,
            next_step,
            response: resp,
        });
        Ok(())
    }
}

impl<const N: usize, F: ArmFamily<N>> crate::scenario::Scenario<N, F> {
    /// The analytic site of `side` at its initial state, with the scenario's integrator and
    /// its `simulation.step` as the internal step.
    pub fn analytic_site(&self, side: Side) -> Result<AnalyticSite<N, F>, PlantError> {
        AnalyticSite::new(
            &SiteSpec::of(&self.plant, side),
            self.settings.integrator,
            self.settings.step,
        )
    }

    /// Both analytic sites as one plant ([`crate::site::SitePair`]).
    pub fn analytic_sites(
        &self,
    ) -> Result<crate::site::SitePair<AnalyticSite<N, F>, AnalyticSite<N, F>>, PlantError> {
        Ok(crate::site::SitePair {
            master: self.analytic_site(Side::Master)?,
            slave: self.analytic_site(Side::Slave)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analytic_plant::AnalyticPlant;
    use crate::closed_loop::{NativeSampled, Trajectory, run_sampled};
    use crate::family::TwoLink;
    use crate::plant::{Command, Commands, Plant};
    use crate::run::{native_controller, nominal_models};
    use crate::scenario::Scenario;
    #[allow(unused_imports)]
    use nalgebra::{Matrix2, Vector2};

    const PAPER: &str = include_str!("../../scenarios/paper.toml");

    /// The paper scenario sampled at 1 kHz with 20 Hz filters, `extra` replacements applied.
    fn sampled(duration: f64, replace: &[(&str, &str)]) -> Scenario<2, TwoLink> {
        let mut text = PAPER
            .replace("mode = \"continuous\"", "mode = \"sampled\"")
            .replace("duration = 10.0", &format!("duration = {duration}"))
            .replace(
                "[controller.filters]",
                "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n",
            );
        for (a, b) in replace {
            assert!(text.contains(a), "{a}");
            text = text.replacen(a, b, 1);
        }
        Scenario::<2, TwoLink>::parse(&text).unwrap()
    }

    fn run(s: &Scenario<2, TwoLink>, plant: &mut dyn Plant<2>) -> Trajectory<2> {
        let mut c = NativeSampled::new(native_controller(s).unwrap());
        run_sampled::<2, TwoLink, _, _>(plant, &mut c, &nominal_models(s), &s.settings, &mut |_| {})
            .unwrap()
    }

    /// Two analytic sites make the analytic plant, bit for bit, with both integrators and
    /// both actuations (the same `ArmSite` arithmetic in the same order).
    #[test]
    fn a_pair_of_sites_is_the_analytic_plant_bit_for_bit() {
        for replace in [
            vec![],
            vec![
                ("integrator = \"rk4\"", "integrator = \"rosenbrock\""),
                ("step = 1e-4", "step = 1e-3"),
            ],
            vec![("actuation = \"cartesian\"", "actuation = \"joint_torque\"")],
        ] {
            let s = sampled(1.0, &replace);
            let a = run(&s, &mut s.analytic_plant().unwrap());
            let b = run(&s, &mut s.analytic_sites().unwrap());
            assert_eq!(a.samples.len(), 1001);
            for (x, y) in a.samples.iter().zip(&b.samples) {
                let (u, v) = (x.values(), y.values());
                for (k, (p, q)) in u.iter().zip(&v).enumerate() {
                    assert_eq!(
                        p.to_bits(),
                        q.to_bits(),
                        "{replace:?} column {k} at {}",
                        x.time
                    );
                }
            }
        }
    }

    fn site(side: Side) -> AnalyticSite<2, TwoLink> {
        sampled(1.0, &[]).analytic_site(side).unwrap()
    }

    /// One step of `2.5 h` is two internal steps of `h` and one of `h / 2`, bit for bit, and
    /// ten steps of `h` equal one of `10 h` (the plan of `crate::site::substep_plan`).
    #[test]
    fn a_step_is_its_internal_steps() {
        let cmd = SiteCommand {
            f: Vector2::new(3.0, -4.0),
            tau: Vector2::new(0.5, 0.2),
        };
        let mut a = site(Side::Slave);
        let mut b = a.clone();
        a.set_command(&cmd);
        b.set_command(&cmd);
        a.step(2.5e-4).unwrap();
        b.advance(1e-4).unwrap();
        b.advance(1e-4).unwrap();
        b.advance(2.5e-4 - 2.0 * 1e-4).unwrap();
        assert_eq!(a, b);
        a.step(1e-3).unwrap();
        for _ in 0..10 {
            b.advance(1e-4).unwrap();
        }
        assert_eq!(a, b);
        assert!(a.joint_state().qd.norm() > 0.0, "the command moves the arm");
    }

    /// The blocks of the feedthrough against the responses to unit commands: `x''` and the
    /// measured force are affine in `(f, tau)`, so a difference of two evaluations is exact
    /// up to round-off (entries of order 1, sums of a few products: 1e-12).
    #[test]
    fn feedthrough_is_the_affine_response_to_the_command() {
        for side in [Side::Master, Side::Slave] {
            let mut s = site(side);
            s.set_joint_state(
                0.2,
                JointState {
                    q: s.joint_state().q + Vector2::new(0.1, -0.2),
                    qd: Vector2::new(0.3, -0.4),
                },
            )
            .unwrap();
            let ft = s.feedthrough();
            let base = s.sensors();
            for k in 0..4 {
                let mut c = SiteCommand::ZERO;
                if k < 2 {
                    c.f[k] = 1.0;
                } else {
                    c.tau[k - 2] = 1.0;
                }
                s.set_command(&c);
                let got = s.sensors();
                let (dxdd, dforce) = (got.xdd - base.xdd, got.force - base.force);
                let (cx, cf) = if k < 2 {
                    (ft.xdd_f.column(k), ft.force_f.column(k))
                } else {
                    (ft.xdd_tau.column(k - 2), ft.force_tau.column(k - 2))
                };
                assert!(
                    (dxdd - cx).norm() < 1e-12 * (1.0 + cx.norm()),
                    "{side:?} {k}"
                );
                assert!(
                    (dforce - cf).norm() < 1e-12 * (1.0 + cf.norm()),
                    "{side:?} {k}"
                );
            }
            // The master's hand has mass 11.6 kg: fh moves; the paper's environment is
            // massless: fe does not.
            match side {
                Side::Master => assert!(ft.force_f.norm() > 1.0),
                Side::Slave => assert_eq!(ft.force_f, Matrix2::zeros()),
            }
        }
    }

    #[test]
    fn snapshot_restores_an_identical_future() {
        let mut s = site(Side::Master);
        s.set_command(&SiteCommand {
            f: Vector2::new(5.0, 1.0),
            tau: Vector2::zeros(),
        });
        s.step(0.05).unwrap();
        let snap = s.snapshot();
        let mut future = s.clone();
        future.step(0.1).unwrap();
        s.step(0.02).unwrap();
        s.restore(&snap);
        s.step(0.1).unwrap();
        assert_eq!(s, future);
        // Rebuilt from its parts, the response is evaluated afresh: the same bits.
        let mut t = site(Side::Master);
        t.restore_evaluated(snap.joints, snap.time, snap.command, snap.next_step)
            .unwrap();
        assert_eq!(t.snapshot(), snap);
    }

    #[test]
    fn a_rigid_wall_and_a_bad_step_are_refused() {
        let s = sampled(1.0, &[]);
        let mut spec = SiteSpec::of(&s.plant, Side::Slave);
        spec.interaction =
            SiteInteraction::Environment(Environment::RigidWall(crate::interaction::Wall {
                point: Vector2::zeros(),
                normal: Vector2::x(),
                stiffness: 0.0,
                damping: 0.0,
            }));
        assert!(matches!(
            AnalyticSite::new(&spec, Integrator::Rk4, 1e-4),
            Err(PlantError::Unsupported(_))
        ));
        let spec = SiteSpec::of(&s.plant, Side::Slave);
        assert!(matches!(
            AnalyticSite::new(&spec, Integrator::Rk4, 0.0),
            Err(PlantError::StepSize(_))
        ));
        assert!(
            AnalyticSite::new(&spec, Integrator::Rosenbrock { tolerance: -1.0 }, 1e-3).is_err()
        );
    }

    /// The command type of the plant maps onto a site's two inputs.
    #[test]
    fn plant_commands_are_site_commands() {
        let f = Vector2::new(1.0, 2.0);
        assert_eq!(
            SiteCommand::from(Command::CartesianForce(f)),
            SiteCommand {
                f,
                tau: Vector2::zeros()
            }
        );
        let mut p = sampled(1.0, &[]).analytic_sites().unwrap();
        p.set_commands(&Commands {
            master: Command::CartesianForce(f),
            slave: Command::JointTorque(f),
        });
        assert_eq!(p.slave.command().tau, f);
        assert_eq!(p.master.command().f, f);
    }

    /// The analytic plant and a site pair read the same contact (compliant wall).
    #[test]
    fn contact_and_energy_match_the_plant() {
        let s = Scenario::<2, TwoLink>::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/contact-compliant.toml"
        )))
        .unwrap();
        let mut p = AnalyticPlant::new(&s.plant).unwrap();
        let mut q = s.analytic_sites().unwrap();
        let cmds = Commands {
            master: Command::CartesianForce(Vector2::new(30.0, 0.0)),
            slave: Command::CartesianForce(Vector2::new(30.0, 0.0)),
        };
        p.set_commands(&cmds);
        q.set_commands(&cmds);
        for _ in 0..3000 {
            p.step(s.settings.step).unwrap();
            q.step(s.settings.step).unwrap();
        }
        assert_eq!(p.contact(), q.contact());
        assert!(p.contact().penetration > 0.0, "the slave reaches the wall");
        assert_eq!(p.energy(), q.energy());
        assert_eq!(
            q.master.friction_torque(),
            s.plant.master.friction.torque(&q.master.joint_state().qd)
        );
    }
}
