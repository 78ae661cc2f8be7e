//! The DOB 4-channel control laws (4)–(5) and disturbance observers (18)–(19).
//!
//! With (8)–(10) substituted, the laws reduce to (`Δx = xm − xs`, `Δf = fh − fe`,
//! `α = 1` with acceleration terms, `0` without, Remark 2):
//!
//! - `fm = M̂xm [α x''s − Kmv Δx' − Kmp Δx + Cmf Δf] + N̂xm − fh − d̂m`  (4)
//! - `fs = M̂xs [α x''m + Ksv Δx' + Ksp Δx + Csf Δf] + N̂xs + fe − d̂s`  (5)
//!
//! and the observers to
//!
//! - `d̂m' = −Lm d̂m + Lm [M̂xm x''m + N̂xm − fh − fm] + Ψxmᵀ (Δx' + γ Δx)`  (18)
//! - `d̂s' = −Ls d̂s + Ls [M̂xs x''s + N̂xs + fe − fs] − Ψxsᵀ (Δx' + γ Δx)`  (19)
//!
//! with `Ψ` of (16)–(17). Every model quantity (`M̂x`, `N̂x`, `Ψ`) is evaluated with the
//! **nominal** arm; measured positions, velocities, accelerations and forces are the true ones
//! (docs/src/paper/departures.md, item 5). `fm`, `fs` are affine in the measured accelerations and
//! forces ([`Feedthrough`]), which is what lets a simulator or FMI master solve the algebraic loop
//! of docs/src/theory/sampled-stability.md exactly.

use crate::arm::{ArmError, CartesianArm, CartesianModel, Matrix, Vector};
use crate::filter::{self, FilterCutoffs, FilterForm};
use crate::gains::{DerivedGains, GainError, Gains};
use crate::theorem::TheoremReport;
use std::sync::OnceLock;

/// What the controller measures on one side at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement<const N: usize> {
    /// Joint positions (rad), for the nominal `M̂x(q)`, `N̂x(q, qd)`.
    pub q: Vector<N>,
    /// Joint velocities (rad/s).
    pub qd: Vector<N>,
    /// End-effector position (m).
    pub x: Vector<N>,
    /// End-effector velocity (m/s).
    pub xd: Vector<N>,
    /// End-effector acceleration (m/s²).
    pub xdd: Vector<N>,
    /// Measured interaction force (N): `fh` on the master, `fe` on the slave.
    pub force: Vector<N>,
}

impl<const N: usize> Measurement<N> {
    /// A measurement with every signal zero.
    pub fn zeros() -> Self {
        Self {
            q: Vector::zeros(),
            qd: Vector::zeros(),
            x: Vector::zeros(),
            xd: Vector::zeros(),
            xdd: Vector::zeros(),
            force: Vector::zeros(),
        }
    }

    /// Whether every signal is finite ([`Self::first_non_finite`] is `None`), tested without a
    /// branch per value: the controller checks both measurements at every evaluation.
    #[inline]
    pub fn all_finite(&self) -> bool {
        let mut ok = true;
        for v in [&self.q, &self.qd, &self.x, &self.xd, &self.xdd, &self.force] {
            for e in v.iter() {
                ok &= e.is_finite();
            }
        }
        ok
    }

    /// The name of the first non-finite signal, if any.
    pub fn first_non_finite(&self) -> Option<&'static str> {
        let fields = [
            ("q", &self.q),
            ("qd", &self.qd),
            ("x", &self.x),
            ("xd", &self.xd),
            ("xdd", &self.xdd),
            ("force", &self.force),
        ];
        fields
            .into_iter()
            .find(|(_, v)| !v.iter().all(|e| e.is_finite()))
            .map(|(n, _)| n)
    }
}

/// Structural switches of the scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Switches {
    /// Use the disturbance observers; `false` is the paper's conventional scheme (`d̂ ≡ 0`).
    pub observer: bool,
    /// Keep the `s² I` terms of `C1`, `C4` in (10); `false` drops them (Remark 2).
    pub acceleration_terms: bool,
}

impl Default for Switches {
    fn default() -> Self {
        Self {
            observer: true,
            acceleration_terms: true,
        }
    }
}

/// Everything that defines a controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig<const N: usize, AM, AS> {
    /// Nominal master model (the hatted parameters).
    pub master: AM,
    /// Nominal slave model.
    pub slave: AS,
    /// Gains.
    pub gains: Gains<N>,
    /// Switches.
    pub switches: Switches,
    /// Measurement filters.
    pub filters: FilterCutoffs,
}

/// Why the controller could not be built or evaluated.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The gains do not define (14)–(17).
    #[error("gains: {0}")]
    Gains(#[from] GainError),
    /// A filter cutoff is not a positive finite frequency.
    #[error("filter cutoff {name} = {value} Hz is not a positive finite frequency")]
    Filter {
        /// Which cutoff.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The nominal master model cannot be evaluated at the measured pose.
    #[error("master: {0}")]
    Master(ArmError),
    /// The nominal slave model cannot be evaluated at the measured pose.
    #[error("slave: {0}")]
    Slave(ArmError),
    /// An input is NaN or infinite.
    #[error("non-finite input {side}.{signal}")]
    NonFinite {
        /// `"master"` or `"slave"`.
        side: &'static str,
        /// The signal.
        signal: &'static str,
    },
    /// A step size is not positive and finite.
    #[error("step size {0} is not positive and finite")]
    StepSize(f64),
    /// The digital filters' sample period is not positive and finite.
    #[error("digital filter sample period {0} s is not positive and finite")]
    FilterPeriod(f64),
    /// A controller with digital filters was advanced by a step other than their period.
    #[error("the digital filters run at a sample period of {period} s: cannot advance by {step} s")]
    SamplePeriod {
        /// The filters' period (s).
        period: f64,
        /// The step asked for (s).
        step: f64,
    },
    /// The digital filter form was asked for its continuous-time derivative.
    #[error(
        "the digital filter form is a discrete-time system with no continuous-time \
         derivative: simulate continuous time with the zoh_state form"
    )]
    DigitalFilterInContinuousTime,
}

/// The controller's continuous state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerState<const N: usize> {
    /// Master disturbance estimate `d̂m` (N).
    pub dhat_m: Vector<N>,
    /// Slave disturbance estimate `d̂s` (N).
    pub dhat_s: Vector<N>,
    /// Filtered master acceleration (unused when the acceleration filter is off).
    pub acc_m: Vector<N>,
    /// Filtered slave acceleration.
    pub acc_s: Vector<N>,
    /// Filtered hand force.
    pub fh: Vector<N>,
    /// Filtered environment force.
    pub fe: Vector<N>,
}

impl<const N: usize> ControllerState<N> {
    /// Observers at zero (the paper's `d̂0 = 0`), filters at the given measurements.
    pub fn initial(master: &Measurement<N>, slave: &Measurement<N>) -> Self {
        Self {
            dhat_m: Vector::zeros(),
            dhat_s: Vector::zeros(),
            acc_m: master.xdd,
            acc_s: slave.xdd,
            fh: master.force,
            fe: slave.force,
        }
    }

    /// Every state as one array, for integrators: `[d̂m, d̂s, acc_m, acc_s, fh, fe]`.
    pub fn parts(&self) -> [&Vector<N>; 6] {
        [
            &self.dhat_m,
            &self.dhat_s,
            &self.acc_m,
            &self.acc_s,
            &self.fh,
            &self.fe,
        ]
    }

    /// Mutable counterpart of [`ControllerState::parts`].
    pub fn parts_mut(&mut self) -> [&mut Vector<N>; 6] {
        [
            &mut self.dhat_m,
            &mut self.dhat_s,
            &mut self.acc_m,
            &mut self.acc_s,
            &mut self.fh,
            &mut self.fe,
        ]
    }

    /// `self + k · rate`, component-wise (for explicit integrators).
    pub fn add_scaled(&self, rate: &Self, k: f64) -> Self {
        let mut out = *self;
        for (o, r) in out.parts_mut().into_iter().zip(rate.parts()) {
            *o += r * k;
        }
        out
    }
}

/// What the controller commands at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output<const N: usize> {
    /// Master Cartesian command force `fm` (4) (N).
    pub fm: Vector<N>,
    /// Slave Cartesian command force `fs` (5) (N).
    pub fs: Vector<N>,
    /// Master joint torques `Ĵmᵀ fm` through the nominal Jacobian (N·m).
    pub tau_m: Vector<N>,
    /// Slave joint torques `Ĵsᵀ fs` (N·m).
    pub tau_s: Vector<N>,
    /// Master disturbance estimate `d̂m` (N).
    pub dhat_m: Vector<N>,
    /// Slave disturbance estimate `d̂s` (N).
    pub dhat_s: Vector<N>,
    /// Position tracking error `Δx = xm − xs` (m).
    pub dx: Vector<N>,
    /// Velocity tracking error `Δx' = x'm − x's` (m/s).
    pub dxd: Vector<N>,
    /// Force tracking error `Δf = fh − fe` (N), of the signals the law uses (filtered if on).
    pub df: Vector<N>,
}

/// Partial derivatives of `fm`, `fs` with respect to the measured accelerations and forces.
///
/// The laws are affine in these inputs, so the blocks are exact. A signal filtered in the
/// `zoh_state` form has no feedthrough (its block is zero); in the `digital` form its block is
/// the unfiltered one times `α = 1 − e^{−ωc h}`. Torque blocks are `Ĵᵀ` times the force
/// blocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedthrough<const N: usize> {
    /// `∂fm/∂x''s = α M̂xm`.
    pub fm_acc_s: Matrix<N>,
    /// `∂fm/∂fh = M̂xm Cmf − I`.
    pub fm_fh: Matrix<N>,
    /// `∂fm/∂fe = −M̂xm Cmf`.
    pub fm_fe: Matrix<N>,
    /// `∂fs/∂x''m = α M̂xs`.
    pub fs_acc_m: Matrix<N>,
    /// `∂fs/∂fh = M̂xs Csf`.
    pub fs_fh: Matrix<N>,
    /// `∂fs/∂fe = I − M̂xs Csf`.
    pub fs_fe: Matrix<N>,
}

/// One evaluation of the controller: outputs plus what the observers need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation<const N: usize> {
    /// The commands.
    pub output: Output<N>,
    /// Nominal master model at the measured state.
    pub nominal_master: CartesianModel<N>,
    /// Nominal slave model at the measured state.
    pub nominal_slave: CartesianModel<N>,
    /// Master acceleration the law and observer use (filtered if on).
    pub acc_m: Vector<N>,
    /// Slave acceleration used.
    pub acc_s: Vector<N>,
    /// Hand force used.
    pub fh: Vector<N>,
    /// Environment force used.
    pub fe: Vector<N>,
}

/// The part of an evaluation that depends on the measurements only
/// ([`DobController::nominal_terms`]): the measurements and the nominal Cartesian models at
/// them. Built only by the controller, so the models always belong to the measurements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalTerms<const N: usize> {
    master: Measurement<N>,
    slave: Measurement<N>,
    nominal_master: CartesianModel<N>,
    nominal_slave: CartesianModel<N>,
}

impl<const N: usize> NominalTerms<N> {
    /// The master measurement the terms were computed for.
    pub fn master(&self) -> &Measurement<N> {
        &self.master
    }

    /// The slave measurement the terms were computed for.
    pub fn slave(&self) -> &Measurement<N> {
        &self.slave
    }

    /// Nominal master model at the measured state.
    pub fn nominal_master(&self) -> &CartesianModel<N> {
        &self.nominal_master
    }

    /// Nominal slave model at the measured state.
    pub fn nominal_slave(&self) -> &CartesianModel<N> {
        &self.nominal_slave
    }
}

/// The DOB 4-channel bilateral controller for arms `AM` (master) and `AS` (slave).
///
/// Equality compares the configuration (the derived gains follow from it); the cached step
/// constants are not part of it.
#[derive(Debug, Clone)]
pub struct DobController<const N: usize, AM, AS> {
    config: ControllerConfig<N, AM, AS>,
    derived: DerivedGains<N>,
    /// `α` of (4)–(5): 1 with the acceleration terms of `C1`, `C4`, 0 without (Remark 2).
    acc_terms: f64,
    /// The weight of the current sample in the signal the law reads: 1 unfiltered, 0 in the
    /// `zoh_state` form, `1 − e^{−ωc h}` in the `digital` form (accelerations, forces).
    feed: [f64; 2],
    /// The ZOH constants of [`Self::advance`] for the first step size it is called with: a
    /// sampled controller or an FMU repeats one `h`, and `e^{−Lh}`, `Φ(h)` and the filter
    /// blends cost more than the rest of the step. Other step sizes compute them afresh, with
    /// the same functions, so a cached and an uncached step give bit-identical results.
    step: OnceLock<StepConstants<N>>,
}

impl<const N: usize, AM: PartialEq, AS: PartialEq> PartialEq for DobController<N, AM, AS> {
    fn eq(&self, other: &Self) -> bool {
        self.config == other.config
    }
}

/// What [`DobController::advance`] needs for one step size `h`: `e^{−Lh}` and
/// `Φ(h) = ∫₀ʰ e^{−Ls} ds` of both observers and the filters' blends `1 − e^{−ωc h}`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct StepConstants<const N: usize> {
    /// The step size these are for (s).
    h: f64,
    /// `e^{−Lm h}`.
    em: Matrix<N>,
    /// `Φm(h)`.
    phim: Matrix<N>,
    /// `e^{−Ls h}`.
    es: Matrix<N>,
    /// `Φs(h)`.
    phis: Matrix<N>,
    /// Blend of the acceleration filters (0 when off).
    acc_blend: f64,
    /// Blend of the force filters (0 when off).
    force_blend: f64,
}

impl<const N: usize> StepConstants<N> {
    fn new(gains: &Gains<N>, filters: &FilterCutoffs, h: f64) -> Self {
        let (em, phim) = zoh_matrices(&gains.lm, h);
        // The paper's Lm = Ls: one computation serves both.
        let (es, phis) = if gains.ls == gains.lm {
            (em, phim)
        } else {
            zoh_matrices(&gains.ls, h)
        };
        // Only the zoh_state form moves its filters by h-dependent blends.
        let blend = |fc: Option<f64>| match (fc, filters.form) {
            (Some(fc), FilterForm::ZohState) => filter::zoh_blend(fc, h),
            _ => 0.0,
        };
        let acc_blend = blend(filters.acceleration_hz);
        let force_blend = if filters.force_hz == filters.acceleration_hz {
            acc_blend
        } else {
            blend(filters.force_hz)
        };
        Self {
            h,
            em,
            phim,
            es,
            phis,
            acc_blend,
            force_blend,
        }
    }
}

impl<const N: usize, AM: CartesianArm<N>, AS: CartesianArm<N>> DobController<N, AM, AS> {
    /// Builds a controller; fails if (14)–(17) do not exist or a filter cutoff is invalid.
    ///
    /// Gains that violate the theorems' conditions are accepted: see [`Self::report`].
    pub fn new(config: ControllerConfig<N, AM, AS>) -> Result<Self, ControllerError> {
        let derived = config.gains.derived()?;
        config
            .filters
            .validate()
            .map_err(|(name, value)| match name {
                "period" => ControllerError::FilterPeriod(value),
                _ => ControllerError::Filter { name, value },
            })?;
        let f = &config.filters;
        let feed = [f.acceleration_hz, f.force_hz].map(|fc| match (fc, f.form) {
            (None, _) => 1.0,
            (Some(_), FilterForm::ZohState) => 0.0,
            (Some(fc), FilterForm::Digital { period }) => filter::zoh_blend(fc, period),
        });
        let acc_terms = if config.switches.acceleration_terms {
            1.0
        } else {
            0.0
        };
        Ok(Self {
            config,
            derived,
            acc_terms,
            feed,
            step: OnceLock::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig<N, AM, AS> {
        &self.config
    }

    /// Derived gains `Kv`, `Kp` and the constant factors of `Ψ`.
    pub fn derived(&self) -> &DerivedGains<N> {
        &self.derived
    }

    /// Theorems 1 and 2 evaluated for this controller's gains.
    pub fn report(&self) -> TheoremReport<N> {
        TheoremReport::new(&self.config.gains)
    }

    /// Evaluates the laws (4)–(5) at the measurements, with the current state.
    ///
    /// The same as [`Self::nominal_terms`] followed by [`Self::evaluate_with`] (bit for bit:
    /// it is implemented so).
    #[inline]
    pub fn evaluate(
        &self,
        state: &ControllerState<N>,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<Evaluation<N>, ControllerError> {
        let terms = self.nominal_terms(master, slave)?;
        Ok(self.evaluate_with(&terms, state))
    }

    /// The part of an evaluation that depends on the measurements only: the nominal models
    /// `M̂x`, `N̂x`, `Ĵ` (and so `Ψ` of (16)–(17)) at the measured joint state. Fails on a
    /// non-finite measurement or a pose where a nominal model cannot be evaluated.
    ///
    /// A host that evaluates the laws again with the same measurements after the state moved
    /// (an FMU reading its outputs after `fmi2DoStep`) keeps these and calls
    /// [`Self::evaluate_with`] only: the nominal models cost most of an evaluation.
    #[inline]
    pub fn nominal_terms(
        &self,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<NominalTerms<N>, ControllerError> {
        // The named search only when a value is not finite.
        if !(master.all_finite() && slave.all_finite()) {
            if let Some(signal) = master.first_non_finite() {
                return Err(ControllerError::NonFinite {
                    side: "master",
                    signal,
                });
            }
            if let Some(signal) = slave.first_non_finite() {
                return Err(ControllerError::NonFinite {
                    side: "slave",
                    signal,
                });
            }
        }
        let (nominal_master, nominal_slave) = self.nominal_models(master, slave)?;
        Ok(NominalTerms {
            master: *master,
            slave: *slave,
            nominal_master,
            nominal_slave,
        })
    }

    /// [`Self::nominal_terms`] written into `terms` (a sampled loop's per-period slot: the
    /// terms are a few hundred bytes, built in place instead of returned and copied). On an
    /// error `terms` is unchanged, so it still belongs to the measurements it holds.
    #[inline]
    pub fn nominal_terms_into(
        &self,
        master: &Measurement<N>,
        slave: &Measurement<N>,
        terms: &mut NominalTerms<N>,
    ) -> Result<(), ControllerError> {
        if !(master.all_finite() && slave.all_finite()) {
            // The named error of `nominal_terms` (which has it for every non-finite value).
            *terms = self.nominal_terms(master, slave)?;
            return Ok(());
        }
        let (nominal_master, nominal_slave) = self.nominal_models(master, slave)?;
        terms.master = *master;
        terms.slave = *slave;
        terms.nominal_master = nominal_master;
        terms.nominal_slave = nominal_slave;
        Ok(())
    }

    /// Both arms' nominal Cartesian models at the measured joint states (the measurements
    /// already checked finite), each failure named by its side.
    #[inline(always)]
    fn nominal_models(
        &self,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> Result<(CartesianModel<N>, CartesianModel<N>), ControllerError> {
        let nominal_master = self
            .config
            .master
            .cartesian(&master.q, &master.qd)
            .map_err(ControllerError::Master)?;
        let nominal_slave = self
            .config
            .slave
            .cartesian(&slave.q, &slave.qd)
            .map_err(ControllerError::Slave)?;
        Ok((nominal_master, nominal_slave))
    }

    /// The state-dependent part of an evaluation: the laws (4)–(5) with the nominal models
    /// of `terms` (computed by this controller for the measurements they hold) and the
    /// observer and filter states of `state`.
    #[inline]
    pub fn evaluate_with(
        &self,
        terms: &NominalTerms<N>,
        state: &ControllerState<N>,
    ) -> Evaluation<N> {
        let (master, slave) = (&terms.master, &terms.slave);
        let (nm, ns) = (&terms.nominal_master, &terms.nominal_slave);
        let [acc_m, acc_s, fh, fe] = self.filtered(state, master, slave);

        let g = &self.config.gains;
        let alpha = self.acc_terms;
        let (dhat_m, dhat_s) = if self.config.switches.observer {
            (state.dhat_m, state.dhat_s)
        } else {
            (Vector::zeros(), Vector::zeros())
        };
        let dx = master.x - slave.x;
        let dxd = master.xd - slave.xd;
        let df = fh - fe;
        // (4) and (5) with (8)-(10) substituted.
        let fm =
            nm.mx * (acc_s * alpha - g.kmv * dxd - g.kmp * dx + g.cmf * df) + nm.nx - fh - dhat_m;
        let fs =
            ns.mx * (acc_m * alpha + g.ksv * dxd + g.ksp * dx + g.csf * df) + ns.nx + fe - dhat_s;
        let output = Output {
            fm,
            fs,
            tau_m: nm.jacobian.transpose() * fm,
            tau_s: ns.jacobian.transpose() * fs,
            dhat_m,
            dhat_s,
            dx,
            dxd,
            df,
        };
        Evaluation {
            output,
            nominal_master: *nm,
            nominal_slave: *ns,
            acc_m,
            acc_s,
            fh,
            fe,
        }
    }

    /// The accelerations and forces the law and observers use, `[x''m, x''s, fh, fe]`: the
    /// measurements unfiltered, the filter states (`zoh_state`), or the digital filters'
    /// outputs `y_k = y_{k−1} + α (u_k − y_{k−1})` with the current sample (`digital`).
    fn filtered(
        &self,
        state: &ControllerState<N>,
        master: &Measurement<N>,
        slave: &Measurement<N>,
    ) -> [Vector<N>; 4] {
        let f = &self.config.filters;
        let pick = |on: Option<f64>, w: f64, y: &Vector<N>, u: &Vector<N>| match (on, f.form) {
            (None, _) => *u,
            (Some(_), FilterForm::ZohState) => *y,
            (Some(_), FilterForm::Digital { .. }) => y + (u - y) * w,
        };
        let [wa, wf] = self.feed;
        [
            pick(f.acceleration_hz, wa, &state.acc_m, &master.xdd),
            pick(f.acceleration_hz, wa, &state.acc_s, &slave.xdd),
            pick(f.force_hz, wf, &state.fh, &master.force),
            pick(f.force_hz, wf, &state.fe, &slave.force),
        ]
    }

    /// Exact partial derivatives of `fm`, `fs` with respect to the measured accelerations and
    /// forces at this evaluation.
    pub fn feedthrough(&self, ev: &Evaluation<N>) -> Feedthrough<N> {
        let g = &self.config.gains;
        let [alpha, force] = [self.acc_terms * self.feed[0], self.feed[1]];
        let eye = Matrix::<N>::identity();
        let mm = &ev.nominal_master.mx;
        let ms = &ev.nominal_slave.mx;
        Feedthrough {
            fm_acc_s: mm * alpha,
            fm_fh: (mm * g.cmf - eye) * force,
            fm_fe: -(mm * g.cmf) * force,
            fs_acc_m: ms * alpha,
            fs_fh: (ms * g.csf) * force,
            fs_fe: (eye - ms * g.csf) * force,
        }
    }

    /// `Ψxm` of (16) and `Ψxs` of (17) with the nominal models.
    pub fn psi(&self, ev: &Evaluation<N>) -> (Matrix<N>, Matrix<N>) {
        (
            self.derived.psi_m_left * ev.nominal_master.mx_inv,
            self.derived.psi_s_left * ev.nominal_slave.mx_inv,
        )
    }

    /// The observers' targets and couplings: `(wm, wn, cm, cs)` such that (18)–(19) read
    /// `d̂' = −L d̂ + L w + c`, for the commands `fm`, `fs` actually applied.
    fn observer_terms(
        &self,
        ev: &Evaluation<N>,
        applied_fm: &Vector<N>,
        applied_fs: &Vector<N>,
    ) -> [Vector<N>; 4] {
        let (psi_m, psi_s) = self.psi(ev);
        let e = ev.output.dxd + ev.output.dx * self.config.gains.gamma;
        let wm = ev.nominal_master.mx * ev.acc_m + ev.nominal_master.nx - ev.fh - applied_fm;
        let ws = ev.nominal_slave.mx * ev.acc_s + ev.nominal_slave.nx + ev.fe - applied_fs;
        [wm, ws, psi_m.transpose() * e, -(psi_s.transpose() * e)]
    }

    /// Time derivative of the state for continuous-time simulation: observers (18)–(19) with
    /// the evaluation's own commands, filters `y' = ωc (u − y)`. The `digital` filter form is
    /// discrete-time and has none: with a filter on in that form this is an error.
    pub fn state_derivative(
        &self,
        state: &ControllerState<N>,
        master: &Measurement<N>,
        slave: &Measurement<N>,
        ev: &Evaluation<N>,
    ) -> Result<ControllerState<N>, ControllerError> {
        let f = &self.config.filters;
        if matches!(f.form, FilterForm::Digital { .. })
            && (f.acceleration_hz.is_some() || f.force_hz.is_some())
        {
            return Err(ControllerError::DigitalFilterInContinuousTime);
        }
        let g = &self.config.gains;
        let mut rate = ControllerState {
            dhat_m: Vector::zeros(),
            dhat_s: Vector::zeros(),
            acc_m: Vector::zeros(),
            acc_s: Vector::zeros(),
            fh: Vector::zeros(),
            fe: Vector::zeros(),
        };
        if self.config.switches.observer {
            let [wm, ws, cm, cs] = self.observer_terms(ev, &ev.output.fm, &ev.output.fs);
            rate.dhat_m = g.lm * (wm - state.dhat_m) + cm;
            rate.dhat_s = g.ls * (ws - state.dhat_s) + cs;
        }
        if let Some(fc) = self.config.filters.acceleration_hz {
            let w = filter::angular(fc);
            rate.acc_m = (master.xdd - state.acc_m) * w;
            rate.acc_s = (slave.xdd - state.acc_s) * w;
        }
        if let Some(fc) = self.config.filters.force_hz {
            let w = filter::angular(fc);
            rate.fh = (master.force - state.fh) * w;
            rate.fe = (slave.force - state.fe) * w;
        }
        Ok(rate)
    }

    /// Advances the state exactly over `h` with the measurements and the evaluation's
    /// commands held (zero-order hold, as a sampled controller or an FMU step sees them).
    ///
    /// With `w`, `c` held, (18) is linear: `d̂(h) = E d̂ + Φ (L w + c)` with `E = e^{−Lh}` and
    /// `Φ = ∫₀ʰ e^{−Ls} ds` ([`zoh_matrices`]). Filters move by `1 − e^{−ωc h}` toward the input.
    /// `E`, `Φ` and the blends are cached for the first `h` this controller is advanced with
    /// (any other `h` computes them afresh with the same functions: same bits either way).
    ///
    /// Digital filters take their step `y_k` (the value the evaluation used): they are exact
    /// for `h` equal to their period and refuse any other `h` (to 1e-9 relative).
    pub fn advance(
        &self,
        state: &ControllerState<N>,
        master: &Measurement<N>,
        slave: &Measurement<N>,
        ev: &Evaluation<N>,
        h: f64,
    ) -> Result<ControllerState<N>, ControllerError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(ControllerError::StepSize(h));
        }
        let filters = &self.config.filters;
        if let FilterForm::Digital { period } = filters.form
            && (filters.acceleration_hz.is_some() || filters.force_hz.is_some())
            && (h - period).abs() > 1e-9 * period
        {
            return Err(ControllerError::SamplePeriod { period, step: h });
        }
        let g = &self.config.gains;
        let cached = self
            .step
            .get_or_init(|| StepConstants::new(g, &self.config.filters, h));
        let fresh;
        let c = if cached.h.to_bits() == h.to_bits() {
            cached
        } else {
            fresh = StepConstants::new(g, &self.config.filters, h);
            &fresh
        };
        let mut next = *state;
        if self.config.switches.observer {
            let [wm, ws, cm, cs] = self.observer_terms(ev, &ev.output.fm, &ev.output.fs);
            next.dhat_m = c.em * state.dhat_m + c.phim * (g.lm * wm + cm);
            next.dhat_s = c.es * state.dhat_s + c.phis * (g.ls * ws + cs);
        }
        match filters.form {
            FilterForm::ZohState => {
                if filters.acceleration_hz.is_some() {
                    let k = c.acc_blend;
                    next.acc_m += (master.xdd - state.acc_m) * k;
                    next.acc_s += (slave.xdd - state.acc_s) * k;
                }
                if filters.force_hz.is_some() {
                    let k = c.force_blend;
                    next.fh += (master.force - state.fh) * k;
                    next.fe += (slave.force - state.fe) * k;
                }
            }
            // y_k, computed as the evaluation computed it (the same expression, the same bits).
            FilterForm::Digital { .. } => {
                let [acc_m, acc_s, fh, fe] = self.filtered(state, master, slave);
                if filters.acceleration_hz.is_some() {
                    (next.acc_m, next.acc_s) = (acc_m, acc_s);
                }
                if filters.force_hz.is_some() {
                    (next.fh, next.fe) = (fh, fe);
                }
            }
        }
        Ok(next)
    }
}

/// `E = e^{−L h}` and `Φ = ∫₀ʰ e^{−L s} ds` for any square `L`, without allocation.
///
/// Scaling and squaring: a Taylor series at `h / 2^k` with `‖L‖ h / 2^k ≤ 1/2`, then
/// `E(2t) = E(t)²`, `Φ(2t) = Φ(t) + E(t) Φ(t)`. Sixteen terms put the truncation below
/// `0.5^17 / 17! ≈ 2e-20` relative; the number of squarings is capped, so the time is bounded.
pub fn zoh_matrices<const N: usize>(l: &Matrix<N>, h: f64) -> (Matrix<N>, Matrix<N>) {
    // Diagonal gains (the usual case) have the closed form e^{−λh}, (1 − e^{−λh})/λ.
    if (0..N).all(|i| (0..N).all(|j| i == j || l[(i, j)] == 0.0)) {
        let mut e = Matrix::<N>::zeros();
        let mut phi = Matrix::<N>::zeros();
        for i in 0..N {
            let lh = l[(i, i)] * h;
            e[(i, i)] = (-lh).exp();
            // (1 − e^{−λh})/λ = h (1 − e^{−λh})/(λh), and → h as λh → 0.
            phi[(i, i)] = if lh.abs() > 1e-300 {
                -(-lh).exp_m1() / lh * h
            } else {
                h
            };
        }
        return (e, phi);
    }
    let norm = l.abs().row_sum().max() * h; // ‖L h‖∞
    let mut squarings = 0u32;
    let mut t = h;
    while norm / f64::from(1u32 << squarings.min(31)) > 0.5 && squarings < 31 {
        squarings += 1;
    }
    t /= f64::from(1u32 << squarings);
    if squarings == 31 {
        t = h / 2f64.powi(31);
    }
    let a = -(l * t); // −L t
    let eye = Matrix::<N>::identity();
    // E = Σ A^k / k!, Φ = t Σ A^k / (k+1)!.
    let mut term = eye;
    let mut e = eye;
    let mut phi = eye;
    for k in 1..=16u32 {
        term = term * a / f64::from(k);
        e += term;
        phi += term / f64::from(k + 1);
    }
    phi *= t;
    for _ in 0..squarings {
        phi += e * phi;
        e = e * e;
    }
    (e, phi)
}

#[cfg(test)]
mod oracle;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::two_link::{TwoLinkArm, TwoLinkParams};
    use approx::assert_relative_eq;
    use nalgebra::{Matrix2, Vector2};

    fn arm(m: f64, l: f64) -> TwoLinkArm {
        TwoLinkArm::new(
            TwoLinkParams {
                m1: m,
                m2: m,
                l1: l,
                l2: l,
            },
            9.81,
        )
    }

    fn controller(
        switches: Switches,
        filters: FilterCutoffs,
    ) -> DobController<2, TwoLinkArm, TwoLinkArm> {
        DobController::new(ControllerConfig {
            master: arm(2.82, 0.62),
            slave: arm(1.16, 0.38),
            gains: Gains::paper(),
            switches,
            filters,
        })
        .unwrap()
    }

    fn meas(seed: f64) -> Measurement<2> {
        let v = |k: f64| Vector2::new((seed * k).sin(), (seed * k * 1.3).cos());
        Measurement {
            q: Vector2::new(0.4 + 0.1 * seed.sin(), 1.9 + 0.1 * seed.cos()),
            qd: v(1.0),
            x: v(2.0) * 0.3,
            xd: v(3.0),
            xdd: v(4.0) * 5.0,
            force: v(5.0) * 10.0,
        }
    }

    #[test]
    fn law_reduces_to_the_paper_closed_loop_when_the_plant_is_the_nominal_model() {
        // If the true plant equals the nominal model and d = d̂, then (6)-(7) hold:
        // x''m = x''s − Kmv Δx' − Kmp Δx + Cmf Δf, i.e. M̂ x''m + N̂ = fm + fh + d.
        let c = controller(Switches::default(), FilterCutoffs::default());
        let (m, s) = (meas(0.3), meas(1.7));
        let mut st = ControllerState::initial(&m, &s);
        st.dhat_m = Vector2::new(0.5, -0.2);
        let ev = c.evaluate(&st, &m, &s).unwrap();
        let g = Gains::paper();
        let nm = ev.nominal_master;
        let xdd_m = nm.mx_inv * (ev.output.fm + m.force + st.dhat_m - nm.nx);
        let dx = m.x - s.x;
        let dxd = m.xd - s.xd;
        let df = m.force - s.force;
        let expect = s.xdd - g.kmv * dxd - g.kmp * dx + g.cmf * df;
        assert_relative_eq!(xdd_m, expect, epsilon = 1e-10);
    }

    #[test]
    fn feedthrough_blocks_equal_finite_differences() {
        for filters in [
            FilterCutoffs::default(),
            FilterCutoffs {
                acceleration_hz: Some(20.0),
                force_hz: Some(30.0),
                form: FilterForm::ZohState,
            },
            FilterCutoffs {
                acceleration_hz: Some(20.0),
                force_hz: Some(30.0),
                form: FilterForm::Digital { period: 1e-3 },
            },
            FilterCutoffs {
                acceleration_hz: None,
                force_hz: Some(50.0),
                form: FilterForm::Digital { period: 2e-3 },
            },
        ] {
            let c = controller(Switches::default(), filters);
            let (m, s) = (meas(0.9), meas(2.2));
            // Filter states away from the measurements, so that a block that wrongly ignored
            // the state or the sample would show.
            let st = ControllerState::initial(&meas(0.3), &meas(1.1));
            let ev = c.evaluate(&st, &m, &s).unwrap();
            let ft = c.feedthrough(&ev);
            // Column k of ∂(fm, fs)/∂signal by a forward difference; the map is affine, so the
            // quotient is exact up to round-off.
            let fd = |perturb: &dyn Fn(&mut Measurement<2>, &mut Measurement<2>, usize, f64)| {
                let mut out = [Matrix2::zeros(); 2];
                let h = 1e-3;
                for k in 0..2 {
                    let (mut mp, mut sp) = (m, s);
                    perturb(&mut mp, &mut sp, k, h);
                    let e2 = c.evaluate(&st, &mp, &sp).unwrap().output;
                    out[0].set_column(k, &((e2.fm - ev.output.fm) / h));
                    out[1].set_column(k, &((e2.fs - ev.output.fs) / h));
                }
                out
            };
            let tol = 1e-9; // affine map, round-off of O(100 N) outputs over h = 1e-3
            let [fm, fs] = fd(&|_, sp, k, h| sp.xdd[k] += h);
            assert_relative_eq!(fm, ft.fm_acc_s, epsilon = tol);
            assert_relative_eq!(fs, Matrix2::zeros(), epsilon = tol);
            let [fm, fs] = fd(&|mp, _, k, h| mp.xdd[k] += h);
            assert_relative_eq!(fs, ft.fs_acc_m, epsilon = tol);
            assert_relative_eq!(fm, Matrix2::zeros(), epsilon = tol);
            let [fm, fs] = fd(&|mp, _, k, h| mp.force[k] += h);
            assert_relative_eq!(fm, ft.fm_fh, epsilon = tol);
            assert_relative_eq!(fs, ft.fs_fh, epsilon = tol);
            let [fm, fs] = fd(&|_, sp, k, h| sp.force[k] += h);
            assert_relative_eq!(fm, ft.fm_fe, epsilon = tol);
            assert_relative_eq!(fs, ft.fs_fe, epsilon = tol);
        }
    }

    #[test]
    fn zoh_matrices_match_the_scalar_closed_form_and_eigen_decomposition() {
        for (l, h) in [(20.0, 1e-3), (20.0, 1.0), (1e-6, 0.1), (5e4, 1e-3)] {
            let (e, phi) = zoh_matrices(&Matrix2::identity().scale(l), h);
            assert_relative_eq!(e[(0, 0)], (-l * h).exp(), max_relative = 1e-13);
            assert_relative_eq!(phi[(0, 0)], -(-l * h).exp_m1() / l, max_relative = 1e-13);
            assert_eq!(e[(0, 1)], 0.0);
        }
        // The Taylor path on a diagonal matrix (perturbed off-diagonal of 0 is exact) agrees
        // with the closed form: nudge one off-diagonal entry to force the general path.
        let mut l = Matrix2::identity().scale(20.0);
        l[(0, 1)] = 1e-300;
        let (e, phi) = zoh_matrices(&l, 1e-3);
        assert_relative_eq!(e[(1, 1)], (-20e-3f64).exp(), max_relative = 1e-14);
        assert_relative_eq!(
            phi[(1, 1)],
            -(-20e-3f64).exp_m1() / 20.0,
            max_relative = 1e-14
        );
        // Symmetric non-diagonal L: compare with V diag(e^{−λh}) Vᵀ.
        let l = Matrix2::new(20.0, 3.0, 3.0, 7.0);
        let h = 0.05;
        let eig = l.symmetric_eigen();
        let ex = eig.eigenvectors
            * Matrix2::from_diagonal(&eig.eigenvalues.map(|v: f64| (-v * h).exp()))
            * eig.eigenvectors.transpose();
        let px = eig.eigenvectors
            * Matrix2::from_diagonal(&eig.eigenvalues.map(|v: f64| -(-v * h).exp_m1() / v))
            * eig.eigenvectors.transpose();
        let (e, phi) = zoh_matrices(&l, h);
        assert_relative_eq!(e, ex, epsilon = 1e-14);
        assert_relative_eq!(phi, px, epsilon = 1e-14);
    }

    #[test]
    fn advance_with_held_inputs_converges_to_the_observer_fixed_point() {
        // With everything held, d̂ → w + L^-1 c: the observer's equilibrium of (18).
        let c = controller(Switches::default(), FilterCutoffs::default());
        let (m, s) = (meas(0.5), meas(0.5));
        let st0 = ControllerState::initial(&m, &s);
        let ev = c.evaluate(&st0, &m, &s).unwrap();
        let [wm, _, cm, _] = c.observer_terms(&ev, &ev.output.fm, &ev.output.fs);
        let target = wm + Gains::paper().lm.try_inverse().unwrap() * cm;
        // One long step equals many short ones (exactness), and both reach the target.
        let one = c.advance(&st0, &m, &s, &ev, 2.0).unwrap();
        let mut many = st0;
        for _ in 0..2000 {
            many = c.advance(&many, &m, &s, &ev, 1e-3).unwrap();
        }
        assert_relative_eq!(one.dhat_m, many.dhat_m, epsilon = 1e-9);
        assert_relative_eq!(one.dhat_m, target, epsilon = 1e-9 * target.norm().max(1.0));
    }

    #[test]
    fn observer_off_keeps_estimates_at_zero() {
        let sw = Switches {
            observer: false,
            acceleration_terms: true,
        };
        let c = controller(sw, FilterCutoffs::default());
        let (m, s) = (meas(0.5), meas(1.5));
        let mut st = ControllerState::initial(&m, &s);
        st.dhat_m = Vector2::new(3.0, 3.0); // ignored when the observer is off
        let ev = c.evaluate(&st, &m, &s).unwrap();
        assert_eq!(ev.output.dhat_m, Vector2::zeros());
        let next = c.advance(&st, &m, &s, &ev, 1e-3).unwrap();
        assert_eq!(next.dhat_m, st.dhat_m);
    }

    /// Deterministic uniform numbers in [0, 1) (SplitMix64).
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
        fn vec(&mut self, scale: f64) -> Vector2<f64> {
            Vector2::new(self.range(-scale, scale), self.range(-scale, scale))
        }
        /// A symmetric positive definite matrix, diagonal half of the time.
        fn spd(&mut self, lo: f64, hi: f64) -> Matrix2<f64> {
            let d = Matrix2::new(self.range(lo, hi), 0.0, 0.0, self.range(lo, hi));
            if self.next() < 0.5 {
                return d;
            }
            let r = nalgebra::Rotation2::new(self.range(0.0, 3.0)).into_inner();
            let m = r * d * r.transpose();
            (m + m.transpose()) * 0.5
        }
        fn arm(&mut self) -> TwoLinkArm {
            TwoLinkArm::new(
                TwoLinkParams {
                    m1: self.range(0.5, 4.0),
                    m2: self.range(0.5, 4.0),
                    l1: self.range(0.2, 1.0),
                    l2: self.range(0.2, 1.0),
                },
                9.81,
            )
        }
        fn measurement(&mut self) -> Measurement<2> {
            let mut q2 = self.range(-3.0, 3.0);
            while q2.sin().abs() < 0.05 {
                q2 = self.range(-3.0, 3.0);
            }
            Measurement {
                q: Vector2::new(self.range(-3.0, 3.0), q2),
                qd: self.vec(3.0),
                x: self.vec(0.8),
                xd: self.vec(1.0),
                xdd: self.vec(10.0),
                force: self.vec(30.0),
            }
        }
    }

    /// `|a − b|∞ / max(|a|∞, |b|∞)` (0 when both are 0).
    fn rel(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
        let scale = a.abs().max().max(b.abs().max());
        if scale == 0.0 {
            0.0
        } else {
            (a - b).abs().max() / scale
        }
    }

    #[test]
    fn fast_step_equals_the_straightforward_formulas_on_random_inputs() {
        // The fast path differs from the oracle only in the nominal Cartesian model (closed
        // form vs J⁻ᵀ M J⁻¹ with Cholesky: ≤ 5e-14 relative, see two_link) and in the order of
        // a few operations; the observers' ZOH constants come from the same functions, cached
        // or not. Through (4)–(5) the model's error grows by the ratio of the terms to the
        // result (a few for these inputs; 6e-13 measured over 12,000 steps, both filter
        // forms), so 1e-12.
        let mut rng = Rng(0x5EED);
        let mut worst = 0.0f64;
        for case in 0..4000 {
            let mut gains = Gains::paper();
            gains.kmv = rng.spd(2.0, 20.0);
            gains.kmp = rng.spd(2.0, 40.0);
            gains.ksv = rng.spd(2.0, 20.0);
            gains.ksp = rng.spd(2.0, 40.0);
            gains.cmf = rng.spd(0.5, 2.0);
            gains.csf = rng.spd(0.5, 2.0);
            gains.lm = rng.spd(5.0, 50.0);
            gains.ls = if rng.next() < 0.3 {
                gains.lm
            } else {
                rng.spd(5.0, 50.0)
            };
            gains.gamma = rng.range(0.5, 2.0);
            let cutoff = |rng: &mut Rng| (rng.next() < 0.5).then(|| rng.range(5.0, 100.0));
            let config = ControllerConfig {
                master: rng.arm(),
                slave: rng.arm(),
                gains,
                switches: Switches {
                    observer: rng.next() < 0.8,
                    acceleration_terms: rng.next() < 0.8,
                },
                filters: FilterCutoffs {
                    acceleration_hz: cutoff(&mut rng),
                    force_hz: cutoff(&mut rng),
                    form: if rng.next() < 0.5 {
                        FilterForm::ZohState
                    } else {
                        FilterForm::Digital {
                            period: rng.range(1e-4, 1e-2),
                        }
                    },
                },
            };
            let c = DobController::new(config).unwrap();
            let (m, s) = (rng.measurement(), rng.measurement());
            let mut st = ControllerState::initial(&rng.measurement(), &rng.measurement());
            st.dhat_m = rng.vec(20.0);
            st.dhat_s = rng.vec(20.0);
            // A repeated step (cached constants) and a different one (computed afresh); the
            // digital form steps by its period only.
            let steps = match config.filters.form {
                FilterForm::ZohState => [1e-3, 1e-3, rng.range(1e-5, 5e-2)],
                FilterForm::Digital { period } => [period; 3],
            };
            for h in steps {
                let a = c.evaluate(&st, &m, &s).unwrap();
                let b = oracle::evaluate(&config, &st, &m, &s).unwrap();
                let (ao, bo) = (&a.output, &b.output);
                for (x, y) in [
                    (&ao.fm, &bo.fm),
                    (&ao.fs, &bo.fs),
                    (&ao.tau_m, &bo.tau_m),
                    (&ao.tau_s, &bo.tau_s),
                ] {
                    worst = worst.max(rel(x, y));
                }
                assert_eq!((ao.dx, ao.dxd), (bo.dx, bo.dxd));
                // Digital filters: α from exp_m1 here, from exp in the oracle.
                worst = worst.max(rel(&ao.df, &bo.df));
                let next = c.advance(&st, &m, &s, &a, h).unwrap();
                let expect = oracle::advance(&config, &st, &m, &s, &b, h);
                for (x, y) in next.parts().into_iter().zip(expect.parts()) {
                    worst = worst.max(rel(x, y));
                }
                assert!(
                    worst < 1e-12,
                    "case {case}, h {h}: worst relative difference {worst:e}"
                );
            }
        }
        eprintln!(
            "fast vs straightforward step, random inputs: worst relative difference {worst:e}"
        );
    }

    #[test]
    fn reused_nominal_terms_give_the_evaluation_after_a_step() {
        // An FMU keeps the input-dependent terms across fmi2DoStep and evaluates only the
        // state-dependent part afterwards: that must equal a full evaluation at the new state
        // bit for bit, and the oracle's within the fast model's round-off (1e-12, see
        // fast_step_equals_the_straightforward_formulas_on_random_inputs), in every filter form.
        let mut rng = Rng(0xF00D);
        for form in [FilterForm::ZohState, FilterForm::Digital { period: 1e-3 }] {
            for case in 0..200 {
                let cutoff = |rng: &mut Rng| (rng.next() < 0.7).then(|| rng.range(5.0, 100.0));
                let config = ControllerConfig {
                    master: rng.arm(),
                    slave: rng.arm(),
                    gains: Gains::paper(),
                    switches: Switches::default(),
                    filters: FilterCutoffs {
                        acceleration_hz: cutoff(&mut rng),
                        force_hz: cutoff(&mut rng),
                        form,
                    },
                };
                let c = DobController::new(config).unwrap();
                let (m, s) = (rng.measurement(), rng.measurement());
                let mut st = ControllerState::initial(&rng.measurement(), &rng.measurement());
                st.dhat_m = rng.vec(20.0);
                let terms = c.nominal_terms(&m, &s).unwrap();
                assert_eq!((terms.master(), terms.slave()), (&m, &s));
                for _ in 0..3 {
                    let ev = c.evaluate_with(&terms, &st);
                    assert_eq!(ev, c.evaluate(&st, &m, &s).unwrap(), "case {case}");
                    let b = oracle::evaluate(&config, &st, &m, &s).unwrap();
                    for (x, y) in [(&ev.output.fm, &b.output.fm), (&ev.output.fs, &b.output.fs)] {
                        assert!(rel(x, y) < 1e-12, "case {case}: {:e}", rel(x, y));
                    }
                    st = c.advance(&st, &m, &s, &ev, 1e-3).unwrap();
                }
            }
        }
        let c = controller(Switches::default(), FilterCutoffs::default());
        let mut bad = meas(0.5);
        bad.q[1] = 0.0;
        assert!(matches!(
            c.nominal_terms(&meas(0.5), &bad).unwrap_err(),
            ControllerError::Slave(ArmError::Singular { .. })
        ));
    }

    #[test]
    fn cached_and_uncached_steps_are_bit_identical() {
        let c = controller(
            Switches::default(),
            FilterCutoffs {
                acceleration_hz: Some(20.0),
                force_hz: Some(30.0),
                form: FilterForm::ZohState,
            },
        );
        let (m, s) = (meas(0.9), meas(2.2));
        let st = ControllerState::initial(&meas(0.1), &meas(0.4));
        let ev = c.evaluate(&st, &m, &s).unwrap();
        // The first call caches h = 1 ms; a fresh controller stepping 2 ms first computes
        // 1 ms afresh.
        let cached = c.advance(&st, &m, &s, &ev, 1e-3).unwrap();
        assert_eq!(c.advance(&st, &m, &s, &ev, 1e-3).unwrap(), cached);
        let other = controller(Switches::default(), c.config().filters);
        other.advance(&st, &m, &s, &ev, 2e-3).unwrap();
        assert_eq!(other.advance(&st, &m, &s, &ev, 1e-3).unwrap(), cached);
    }

    #[test]
    fn filter_forms_follow_the_sampled_step_response_one_period_apart() {
        // A unit step in every acceleration and force from rest (filter states 0). The digital
        // form's output after k + 1 samples of the step is 1 − (1 − α)^{k+1} =
        // 1 − e^{−ωc h (k+1)} (it includes the current sample); the zoh_state form shows the
        // continuous filter's response at t_k, 1 − e^{−ωc h k}, one period later.
        let (fc, h) = (50.0, 1e-3);
        let w = 2.0 * std::f64::consts::PI * fc;
        let zero = Measurement::zeros();
        let mut unit = meas(0.7);
        unit.xdd = Vector2::new(1.0, 1.0);
        unit.force = Vector2::new(1.0, 1.0);
        for (form, lag) in [
            (FilterForm::Digital { period: h }, 1.0),
            (FilterForm::ZohState, 0.0),
        ] {
            let filters = FilterCutoffs {
                acceleration_hz: Some(fc),
                force_hz: Some(fc),
                form,
            };
            let c = controller(Switches::default(), filters);
            let mut st = ControllerState::initial(&zero, &zero);
            for k in 0..200 {
                let ev = c.evaluate(&st, &unit, &unit).unwrap();
                let expect = -(-w * h * (k as f64 + lag)).exp_m1();
                for y in [ev.acc_m, ev.acc_s, ev.fh, ev.fe] {
                    // α and the powers of (1 − α) accumulate a few ulp per step.
                    assert!(
                        (y[0] - expect).abs() < 1e-13,
                        "{form:?} k {k}: {} vs {expect}",
                        y[0]
                    );
                }
                st = c.advance(&st, &unit, &unit, &ev, h).unwrap();
            }
        }
    }

    #[test]
    fn digital_filters_equal_the_unfiltered_law_on_independently_filtered_signals() {
        // The digital form is exactly "filter the samples, then run the unfiltered law": the
        // recursion y_k = y_{k−1} + α (u_k − y_{k−1}) is run here outside the controller.
        let (fa, ff, h) = (30.0, 50.0, 1e-3);
        let alpha = |fc: f64| 1.0 - (-2.0 * std::f64::consts::PI * fc * h).exp();
        let digital = controller(
            Switches::default(),
            FilterCutoffs {
                acceleration_hz: Some(fa),
                force_hz: Some(ff),
                form: FilterForm::Digital { period: h },
            },
        );
        let plain = controller(Switches::default(), FilterCutoffs::default());
        let (m0, s0) = (meas(0.2), meas(0.6));
        let mut st_d = ControllerState::initial(&m0, &s0);
        let mut st_p = st_d;
        let (mut ym, mut ys) = (m0, s0);
        for k in 0..300 {
            let (m, s) = (meas(0.2 + 0.01 * k as f64), meas(0.6 + 0.013 * k as f64));
            for (y, u) in [(&mut ym, &m), (&mut ys, &s)] {
                y.xdd += (u.xdd - y.xdd) * alpha(fa);
                y.force += (u.force - y.force) * alpha(ff);
                (y.q, y.qd, y.x, y.xd) = (u.q, u.qd, u.x, u.xd);
            }
            let ev_d = digital.evaluate(&st_d, &m, &s).unwrap();
            let ev_p = plain.evaluate(&st_p, &ym, &ys).unwrap();
            let scale = ev_p.output.fm.abs().max().max(ev_p.output.fs.abs().max());
            let diff = (ev_d.output.fm - ev_p.output.fm)
                .abs()
                .max()
                .max((ev_d.output.fs - ev_p.output.fs).abs().max());
            // exp vs exp_m1 in α, and the recursions' order of operations: round-off only.
            assert!(diff <= 1e-11 * scale, "k {k}: {diff:e} of {scale:e}");
            st_d = digital.advance(&st_d, &m, &s, &ev_d, h).unwrap();
            st_p = plain.advance(&st_p, &ym, &ys, &ev_p, h).unwrap();
            let d_scale = st_p.dhat_m.abs().max().max(1.0);
            assert!((st_d.dhat_m - st_p.dhat_m).abs().max() <= 1e-11 * d_scale);
        }
    }

    #[test]
    fn digital_form_errors_are_named() {
        let digital = |period| FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: None,
            form: FilterForm::Digital { period },
        };
        let make = |f| {
            DobController::new(ControllerConfig {
                master: arm(2.82, 0.62),
                slave: arm(1.16, 0.38),
                gains: Gains::paper(),
                switches: Switches::default(),
                filters: f,
            })
        };
        assert_eq!(
            make(digital(-1e-3)).unwrap_err(),
            ControllerError::FilterPeriod(-1e-3)
        );
        let c = make(digital(1e-3)).unwrap();
        let (m, s) = (meas(0.5), meas(1.5));
        let st = ControllerState::initial(&m, &s);
        let ev = c.evaluate(&st, &m, &s).unwrap();
        assert_eq!(
            c.advance(&st, &m, &s, &ev, 2e-3).unwrap_err(),
            ControllerError::SamplePeriod {
                period: 1e-3,
                step: 2e-3
            }
        );
        // 1e-3 to the round-off of a period computed as a difference of times is accepted.
        assert!(c.advance(&st, &m, &s, &ev, 1e-3 * (1.0 + 1e-12)).is_ok());
        assert_eq!(
            c.state_derivative(&st, &m, &s, &ev).unwrap_err(),
            ControllerError::DigitalFilterInContinuousTime
        );
        let msg = ControllerError::DigitalFilterInContinuousTime.to_string();
        assert!(msg.contains("zoh_state"), "{msg}");
    }

    /// `all_finite` is `first_non_finite().is_none()`: a NaN or an infinity in any element
    /// of any signal makes it false.
    #[test]
    fn all_finite_agrees_with_the_named_search() {
        let m = meas(0.5);
        assert!(m.all_finite() && m.first_non_finite().is_none());
        for field in 0..6 {
            for elem in 0..2 {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut b = m;
                    let v = [
                        &mut b.q,
                        &mut b.qd,
                        &mut b.x,
                        &mut b.xd,
                        &mut b.xdd,
                        &mut b.force,
                    ];
                    let target = v.into_iter().nth(field).unwrap();
                    target[elem] = bad;
                    assert!(!b.all_finite(), "field {field}[{elem}] = {bad}");
                    assert!(b.first_non_finite().is_some());
                }
            }
        }
    }

    /// The in-place terms are the returned ones, bit for bit (the same models, written in
    /// place); an error leaves the slot as it was and is the same named error.
    #[test]
    fn nominal_terms_into_equals_nominal_terms_and_keeps_the_slot_on_error() {
        let c = controller(Switches::default(), FilterCutoffs::default());
        let (m, s) = (meas(0.5), meas(1.5));
        let mut slot = c.nominal_terms(&meas(0.2), &meas(0.9)).unwrap();
        c.nominal_terms_into(&m, &s, &mut slot).unwrap();
        assert_eq!(slot, c.nominal_terms(&m, &s).unwrap());
        let before = slot;
        let mut bad = s;
        bad.xdd[0] = f64::NAN;
        assert_eq!(
            c.nominal_terms_into(&m, &bad, &mut slot),
            c.nominal_terms(&m, &bad).map(|_| ())
        );
        assert!(c.nominal_terms_into(&m, &bad, &mut slot).is_err());
        assert_eq!(slot, before);
    }

    #[test]
    fn non_finite_inputs_and_bad_steps_are_named() {
        let c = controller(Switches::default(), FilterCutoffs::default());
        let (m, mut s) = (meas(0.5), meas(1.5));
        s.force[1] = f64::INFINITY;
        let st = ControllerState::initial(&m, &m);
        assert_eq!(
            c.evaluate(&st, &m, &s).unwrap_err(),
            ControllerError::NonFinite {
                side: "slave",
                signal: "force"
            }
        );
        let ev = c.evaluate(&st, &m, &m).unwrap();
        assert_eq!(
            c.advance(&st, &m, &m, &ev, 0.0).unwrap_err(),
            ControllerError::StepSize(0.0)
        );
        let mut bad = m;
        bad.q[1] = 0.0;
        assert!(matches!(
            c.evaluate(&st, &bad, &m).unwrap_err(),
            ControllerError::Master(ArmError::Singular { .. })
        ));
    }
}
