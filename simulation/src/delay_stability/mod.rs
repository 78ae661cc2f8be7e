//! The critical delay of teleoperation over a network: the largest constant round-trip delay
//! for which the loop is stable about an operating point, predicted from the loop linearised
//! there and found in simulation.
//!
//! - [`linear`]: each side (arm, hand or environment, side controller) linearised at the
//!   operating point, as a continuous system (the continuous controller) or a sampled one
//!   (the sampled loop at its period);
//! - [`spectrum`]: the delayed loop's first root crossing: a frequency scan of the
//!   quasi-polynomial `det(I − L(s) e^{−sT})` checked with Padé approximants, its sampled
//!   counterpart with `z^{−d}`, and the neutral radius of the delayed acceleration and force
//!   feedthrough;
//! - [`simulate`]: the networked sampled loop started at the operating point with a small
//!   disturbance, the growth or decay of the disturbance measured, and the largest stable
//!   delay bisected.
//!
//! [`DelayLoop`] ties them together for one scenario: it finds the operating point (an
//! equilibrium of the loop, [`DelayLoop::equilibrium`]) and gives both predictions
//! ([`DelayLoop::continuous`], [`DelayLoop::sampled`]).

pub mod linear;
pub mod simulate;
pub mod spectrum;

use crate::analytic_plant::{AnalyticArm, JointState};
use crate::family::ArmFamily;
use crate::interaction::ForceProfile;
use crate::plant::{PlantSpec, Side as PlantSide};
use crate::site::SiteSpec;
use linear::{LinearError, SideLoop, SidePoint, StateSpace, jacobian};
use nalgebra::DVector;
use spectrum::Crossing;
use teleop_core::split::{
    Master, MasterSide, SideConfig, SideController, SideState, Slave, SlaveSide,
};
use teleop_core::{CartesianArm, FilterCutoffs, FilterForm, Vector};

/// Both sides' operating point, with the time at which the exogenous forces are held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint<const N: usize> {
    /// Time of the exogenous forces (s).
    pub time: f64,
    /// Master side.
    pub master: SidePoint<N>,
    /// Slave side.
    pub slave: SidePoint<N>,
}

/// The loop of one scenario at one time: both sides' arms, interactions and controllers.
#[derive(Debug, Clone)]
pub struct DelayLoop<const N: usize, F: ArmFamily<N>, A> {
    /// Master side.
    pub master: SideLoop<N, F, A, Master>,
    /// Slave side.
    pub slave: SideLoop<N, F, A, Slave>,
}

/// A prediction of the delayed loop's stability.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// At zero delay: the largest real part of the loop's eigenvalues (continuous, 1/s) or
    /// their largest modulus (sampled).
    pub zero_delay: f64,
    /// Spectral radius of the delayed message feedthrough `D_m D_s`.
    pub neutral_radius: f64,
    /// The first crossing (round-trip delay in s or periods, frequency in rad/s or rad per
    /// period); `None` if none in the scanned band.
    pub crossing: Option<Crossing>,
}

impl Prediction {
    /// Whether the loop is stable at zero delay.
    pub fn stable_at_zero(&self, sampled: bool) -> bool {
        if sampled {
            self.zero_delay < 1.0
        } else {
            self.zero_delay < 0.0
        }
    }
}

/// A side controller with its filters in the `zoh_state` form (the continuous controller).
fn continuous_controller<const N: usize, A: CartesianArm<N> + Copy, S: teleop_core::split::Side>(
    c: &SideController<N, A, S>,
) -> Result<SideController<N, A, S>, LinearError> {
    let mut cfg = *c.config();
    cfg.filters.form = FilterForm::ZohState;
    Ok(SideController::new(cfg)?)
}

/// The same side with both filters on in the `zoh_state` form: its messages then depend on
/// its state only, which the equilibrium search uses (at an equilibrium a filter's state is
/// its input, so the filters do not move it).
fn filtered_controller<const N: usize, A: CartesianArm<N> + Copy, S: teleop_core::split::Side>(
    c: &SideController<N, A, S>,
) -> Result<SideController<N, A, S>, LinearError> {
    let cfg = SideConfig {
        filters: FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(20.0),
            form: FilterForm::ZohState,
        },
        ..*c.config()
    };
    Ok(SideController::new(cfg)?)
}

impl<const N: usize, F: ArmFamily<N>, A: CartesianArm<N> + Copy> DelayLoop<N, F, A> {
    /// The loop of the plant `plant` with the sides `master`, `slave`, the exogenous forces
    /// taken at `time`.
    pub fn new(
        plant: &PlantSpec<N, F>,
        master: MasterSide<N, A>,
        slave: SlaveSide<N, A>,
        time: f64,
    ) -> Self {
        let side = |s: PlantSide| {
            let spec = SiteSpec::of(plant, s);
            (AnalyticArm::new(&spec.arm, spec.gravity), spec.interaction)
        };
        let (arm_m, hand) = side(PlantSide::Master);
        let (arm_s, env) = side(PlantSide::Slave);
        Self {
            master: SideLoop {
                arm: arm_m,
                interaction: hand,
                controller: master,
                time,
            },
            slave: SideLoop {
                arm: arm_s,
                interaction: env,
                controller: slave,
                time,
            },
        }
    }

    /// The same loop with other side controllers.
    fn with_controllers(&self, master: MasterSide<N, A>, slave: SlaveSide<N, A>) -> Self {
        let mut l = self.clone();
        l.master.controller = master;
        l.slave.controller = slave;
        l
    }

    /// The equilibrium of the loop nearest `guess` (Newton's method on the continuous loop at
    /// zero delay; the equilibrium does not depend on the delay or on the filters), with each
    /// side's command there.
    pub fn equilibrium(&self, guess: &OperatingPoint<N>) -> Result<OperatingPoint<N>, LinearError> {
        let f = self.with_controllers(
            filtered_controller(&self.master.controller)?,
            filtered_controller(&self.slave.controller)?,
        );
        let (tm, ts) = (guess.master.state, guess.slave.state);
        let xm0 = f.master.continuous_state(&guess.master.joints, &tm);
        let nm = xm0.len();
        let xs0 = f.slave.continuous_state(&guess.slave.joints, &ts);
        let mut x = DVector::from_iterator(nm + xs0.len(), xm0.iter().chain(xs0.iter()).copied());
        // Both sides' joints and controller states in `x`, and the messages they send there.
        let decode = |x: &DVector<f64>| -> Result<_, LinearError> {
            let (xm, xs) = (&x.as_slice()[..nm], &x.as_slice()[nm..]);
            let (jm, sm) = f.master.split_continuous(xm, &tm);
            let (js, ss) = f.slave.split_continuous(xs, &ts);
            let zero = Vector::<N>::zeros();
            let ym = f
                .master
                .controller
                .message(&sm, &f.master.measurement(&jm, &zero)?);
            let ys = f
                .slave
                .controller
                .message(&ss, &f.slave.measurement(&js, &zero)?);
            Ok(((jm, sm, ym), (js, ss, ys)))
        };
        let residual = |x: &DVector<f64>| -> Result<DVector<f64>, LinearError> {
            let (xm, xs) = (&x.as_slice()[..nm], &x.as_slice()[nm..]);
            let ((_, _, ym), (_, _, ys)) = decode(x)?;
            let rm = f.master.continuous(xm, &tm, &ys)?.0;
            let rs = f.slave.continuous(xs, &ts, &ym)?.0;
            Ok(DVector::from_iterator(
                x.len(),
                rm.iter().chain(rs.iter()).copied(),
            ))
        };
        let steps: Vec<f64> = (0..x.len()).map(|_| 1e-7).collect();
        let mut r = residual(&x)?;
        for _ in 0..60 {
            if r.amax() < 1e-10 {
                break;
            }
            let j = jacobian(&x, &steps, residual)?;
            let dx = j
                .lu()
                .solve(&r)
                .ok_or_else(|| LinearError::NoEquilibrium("singular Jacobian".into()))?;
            let mut alpha = 1.0;
            loop {
                let trial = &x - &dx * alpha;
                if let Ok(rt) = residual(&trial)
                    && rt.norm() < r.norm()
                {
                    x = trial;
                    r = rt;
                    break;
                }
                alpha *= 0.5;
                if alpha < 1e-8 {
                    return Err(LinearError::NoEquilibrium(format!(
                        "Newton stalled at residual {:e}",
                        r.amax()
                    )));
                }
            }
        }
        if r.amax() > 1e-8 {
            return Err(LinearError::NoEquilibrium(format!(
                "residual {:e}",
                r.amax()
            )));
        }
        let ((jm, sm, ym), (js, ss, ys)) = decode(&x)?;
        let point = |joints: JointState<N>, state: SideState<N>, command| SidePoint {
            joints: JointState {
                q: joints.q,
                qd: Vector::<N>::zeros(),
            },
            command,
            state,
        };
        Ok(OperatingPoint {
            time: guess.time,
            master: point(jm, sm, f.master.solve_local(&jm, &sm, &ys)?.1.f),
            slave: point(js, ss, f.slave.solve_local(&js, &ss, &ym)?.1.f),
        })
    }

    /// The messages both sides send at the operating point `op` (their filters at their
    /// inputs).
    pub fn messages(
        &self,
        op: &OperatingPoint<N>,
    ) -> Result<
        (
            teleop_core::split::MasterMessage<N>,
            teleop_core::split::SlaveMessage<N>,
        ),
        LinearError,
    > {
        let m = self
            .master
            .measurement(&op.master.joints, &op.master.command)?;
        let s = self
            .slave
            .measurement(&op.slave.joints, &op.slave.command)?;
        Ok((
            self.master.controller.message(&op.master.state, &m),
            self.slave.controller.message(&op.slave.state, &s),
        ))
    }

    /// Both sides' continuous models at `op` (the controllers' filters in the `zoh_state`
    /// form).
    pub fn continuous_models(
        &self,
        op: &OperatingPoint<N>,
    ) -> Result<(StateSpace, StateSpace), LinearError> {
        let c = self.with_controllers(
            continuous_controller(&self.master.controller)?,
            continuous_controller(&self.slave.controller)?,
        );
        let (ym, ys) = c.messages(op)?;
        Ok((
            c.master.continuous_model(&op.master, &ys)?,
            c.slave.continuous_model(&op.slave, &ym)?,
        ))
    }

    /// Both sides' sampled models at `op` for the period `h`.
    pub fn sampled_models(
        &self,
        op: &OperatingPoint<N>,
        h: f64,
    ) -> Result<(StateSpace, StateSpace), LinearError> {
        let (ym, ys) = self.messages(op)?;
        Ok((
            self.master.sampled_model(&op.master, &ys, h)?,
            self.slave.sampled_model(&op.slave, &ym, h)?,
        ))
    }

    /// The continuous prediction at `op`, scanning `ω ∈ [1e-3, 1e5]` rad/s.
    pub fn continuous(&self, op: &OperatingPoint<N>) -> Result<Prediction, LinearError> {
        let (m, s) = self.continuous_models(op)?;
        let zero = spectrum::zero_delay_loop(&m, &s)
            .ok_or_else(|| LinearError::Singular("zero-delay message loop".into()))?;
        Ok(Prediction {
            zero_delay: spectrum::max_real(&zero),
            neutral_radius: spectrum::neutral_radius(&m, &s),
            crossing: spectrum::first_crossing(&m, &s, 1e-3, 1e5),
        })
    }

    /// The sampled prediction at `op` for the period `h` (delay in periods).
    pub fn sampled(&self, op: &OperatingPoint<N>, h: f64) -> Result<Prediction, LinearError> {
        let (m, s) = self.sampled_models(op, h)?;
        Ok(Prediction {
            zero_delay: spectrum::sampled_radius(&m, &s, 0),
            neutral_radius: spectrum::neutral_radius(&m, &s),
            crossing: spectrum::first_crossing_sampled(&m, &s),
        })
    }
}

/// The plant specification started at the operating point: the arms at its joint angles
/// (at rest), the exogenous forces held at their values at its time.
pub fn plant_at<const N: usize, F: ArmFamily<N>>(
    spec: &PlantSpec<N, F>,
    op: &OperatingPoint<N>,
) -> PlantSpec<N, F> {
    let mut s = spec.clone();
    s.master.initial_q = op.master.joints.q;
    s.slave.initial_q = op.slave.joints.q;
    let held = |p: &ForceProfile| {
        let v = p.at::<N>(op.time);
        ForceProfile::Constant {
            value: [v[0], v[1]],
        }
    };
    s.hand.exogenous = held(&s.hand.exogenous);
    if let crate::interaction::Environment::SpringDamper { exogenous, .. } = &mut s.environment {
        *exogenous = held(exogenous);
    }
    s
}

impl<const N: usize> OperatingPoint<N> {
    /// A first guess from a recorded sample (a run near its rest): the joint angles, commands
    /// and estimates recorded, at rest, the filters at the recorded forces and zero
    /// acceleration.
    pub fn guess_from(sample: &crate::closed_loop::Sample<N>) -> Self {
        let side = |s: &crate::closed_loop::SideSample<N>| SidePoint {
            joints: JointState {
                q: s.q,
                qd: Vector::<N>::zeros(),
            },
            command: s.f,
            state: SideState {
                dhat: s.dhat,
                acc: Vector::<N>::zeros(),
                force: s.force,
            },
        };
        Self {
            time: sample.time,
            master: side(&sample.master),
            slave: side(&sample.slave),
        }
    }
}

#[cfg(test)]
mod tests;
