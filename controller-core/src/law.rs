//! One side of the 4-channel law: the arithmetic of (4) or (5), of (18) or (19) and of one
//! side's measurement filters, written once.
//!
//! The centralised controller ([`crate::DobController`]) evaluates both sides at one instant;
//! the split controller ([`crate::split`]) evaluates each side where its arm is, with the other
//! side's signals received over a network. Both call these functions, so with the same inputs
//! they produce the same bits.
//!
//! A side's law reads its own signals and the other side's ([`Signals`]): position, velocity,
//! and the acceleration and interaction force after that side's filters. Only the other side's
//! acceleration enters the law (through `C1` or `C4` of (10)); a side's own acceleration
//! enters only its observer.

use crate::arm::{CartesianModel, Matrix, Vector};
use crate::controller::zoh_matrices;
use crate::filter::{self, FilterCutoffs, FilterForm};
use crate::gains::Gains;

/// Which side of the teleoperation system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SideName {
    /// The master arm, held by the operator's hand.
    Master,
    /// The slave arm, touching the environment.
    Slave,
}

impl SideName {
    /// `"master"` or `"slave"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Master => "master",
            Self::Slave => "slave",
        }
    }

    /// The other side.
    pub fn other(self) -> Self {
        match self {
            Self::Master => Self::Slave,
            Self::Slave => Self::Master,
        }
    }
}

/// What one side contributes to the laws at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Signals<const N: usize> {
    /// End-effector position (m).
    pub x: Vector<N>,
    /// End-effector velocity (m/s).
    pub xd: Vector<N>,
    /// End-effector acceleration after the side's acceleration filter (m/s²).
    pub acc: Vector<N>,
    /// Interaction force after the side's force filter (N): `fh` on the master, `fe` on the
    /// slave.
    pub force: Vector<N>,
}

impl<const N: usize> Signals<N> {
    /// Every signal zero.
    pub fn zeros() -> Self {
        Self {
            x: Vector::zeros(),
            xd: Vector::zeros(),
            acc: Vector::zeros(),
            force: Vector::zeros(),
        }
    }

    /// The signals by name, in a fixed order.
    pub fn named(&self) -> [(&'static str, &Vector<N>); 4] {
        [
            ("x", &self.x),
            ("xd", &self.xd),
            ("acc", &self.acc),
            ("force", &self.force),
        ]
    }

    /// The name of the first non-finite signal, if any.
    pub fn first_non_finite(&self) -> Option<&'static str> {
        self.named()
            .into_iter()
            .find(|(_, v)| !v.iter().all(|e| e.is_finite()))
            .map(|(n, _)| n)
    }
}

/// A side's command and the tracking errors it was computed with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LawOutput<const N: usize> {
    /// `fm` of (4) or `fs` of (5) (N).
    pub f: Vector<N>,
    /// `Δx = xm − xs` (m), whichever side computed it.
    pub dx: Vector<N>,
    /// `Δx' = x'm − x's` (m/s).
    pub dxd: Vector<N>,
    /// `Δf = fh − fe` (N).
    pub df: Vector<N>,
}

/// The command of `side`, (4) or (5) with (8)–(10) substituted (module docs of
/// [`crate::controller`]), for the nominal model `model` of that side's arm, `α = alpha` and
/// the side's observer estimate `dhat` (zero without observers).
#[inline(always)]
pub(crate) fn command<const N: usize>(
    side: SideName,
    g: &Gains<N>,
    alpha: f64,
    model: &CartesianModel<N>,
    own: &Signals<N>,
    remote: &Signals<N>,
    dhat: &Vector<N>,
) -> LawOutput<N> {
    match side {
        SideName::Master => {
            let dx = own.x - remote.x;
            let dxd = own.xd - remote.xd;
            let df = own.force - remote.force;
            let f = model.mx * (remote.acc * alpha - g.kmv * dxd - g.kmp * dx + g.cmf * df)
                + model.nx
                - own.force
                - dhat;
            LawOutput { f, dx, dxd, df }
        }
        SideName::Slave => {
            let dx = remote.x - own.x;
            let dxd = remote.xd - own.xd;
            let df = remote.force - own.force;
            let f = model.mx * (remote.acc * alpha + g.ksv * dxd + g.ksp * dx + g.csf * df)
                + model.nx
                + own.force
                - dhat;
            LawOutput { f, dx, dxd, df }
        }
    }
}

/// The observer's target and coupling `(w, c)` of `side`, from its own filtered acceleration
/// and force, such that (18) or (19) reads
/// `d̂' = −L d̂ + L w + c`: `w = M̂x x'' + N̂x ∓ f − f_applied`, `c = ±Ψᵀ (Δx' + γ Δx)`, with
/// `Ψ` of (16) or (17).
#[inline(always)]
pub(crate) fn observer_terms<const N: usize>(
    side: SideName,
    gamma: f64,
    psi: &Matrix<N>,
    model: &CartesianModel<N>,
    (acc, force): (&Vector<N>, &Vector<N>),
    applied: &Vector<N>,
    (dx, dxd): (&Vector<N>, &Vector<N>),
) -> (Vector<N>, Vector<N>) {
    let e = dxd + dx * gamma;
    match side {
        SideName::Master => (
            model.mx * acc + model.nx - force - applied,
            psi.transpose() * e,
        ),
        SideName::Slave => (
            model.mx * acc + model.nx + force - applied,
            -(psi.transpose() * e),
        ),
    }
}

/// `d̂(t + h) = e^{−Lh} d̂ + Φ(h) (L w + c)`: (18) or (19) advanced exactly over `h` with `w`,
/// `c` held ([`zoh_matrices`]).
#[inline(always)]
pub(crate) fn observer_step<const N: usize>(
    step: &SideStep<N>,
    l: &Matrix<N>,
    dhat: &Vector<N>,
    (w, c): (&Vector<N>, &Vector<N>),
) -> Vector<N> {
    step.e * dhat + step.phi * (l * w + c)
}

/// `d̂' = L (w − d̂) + c`, (18) or (19) in continuous time.
#[inline(always)]
pub(crate) fn observer_rate<const N: usize>(
    l: &Matrix<N>,
    dhat: &Vector<N>,
    (w, c): (&Vector<N>, &Vector<N>),
) -> Vector<N> {
    l * (w - dhat) + c
}

/// The value the law reads from a signal's filter: the sample itself when the filter is off,
/// the filter's state in the `zoh_state` form, `y + α (u − y)` in the `digital` form
/// (`weight = α`).
#[inline(always)]
pub(crate) fn filter_read<const N: usize>(
    form: FilterForm,
    cutoff: Option<f64>,
    weight: f64,
    state: &Vector<N>,
    sample: &Vector<N>,
) -> Vector<N> {
    match (cutoff, form) {
        (None, _) => *sample,
        (Some(_), FilterForm::ZohState) => *state,
        (Some(_), FilterForm::Digital { .. }) => state + (sample - state) * weight,
    }
}

/// The weights of the current sample in the signals the law reads, `[accelerations, forces]`:
/// 1 unfiltered, 0 in the `zoh_state` form, `α = 1 − e^{−ωc h}` in the `digital` form.
pub(crate) fn feed_weights(filters: &FilterCutoffs) -> [f64; 2] {
    [filters.acceleration_hz, filters.force_hz].map(|fc| match (fc, filters.form) {
        (None, _) => 1.0,
        (Some(_), FilterForm::ZohState) => 0.0,
        (Some(fc), FilterForm::Digital { period }) => filter::zoh_blend(fc, period),
    })
}

/// Runs `f` with the step constants for `h`: those cached in `cache` for the first step size
/// the controller was advanced with (a sampled controller or an FMU repeats one `h`, and the
/// constants cost more than the rest of the step), or, for another `h`, computed afresh by the
/// same `make`, so a cached and an uncached step give the same bits.
#[inline(always)]
pub(crate) fn with_step<T, R>(
    cache: &std::sync::OnceLock<T>,
    h: f64,
    step_of: impl Fn(&T) -> f64,
    make: impl Fn() -> T,
    f: impl FnOnce(&T) -> R,
) -> R {
    let cached = cache.get_or_init(&make);
    if step_of(cached).to_bits() == h.to_bits() {
        f(cached)
    } else {
        f(&make())
    }
}

/// What advancing one side over a step `h` needs: `e^{−Lh}`, `Φ(h) = ∫₀ʰ e^{−Ls} ds` of its
/// observer and its filters' blends `1 − e^{−ωc h}` (0 when off or not in the `zoh_state`
/// form, whose filters are the only ones that move by `h`-dependent blends).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SideStep<const N: usize> {
    /// The step size these are for (s).
    pub h: f64,
    /// `e^{−L h}`.
    pub e: Matrix<N>,
    /// `Φ(h)`.
    pub phi: Matrix<N>,
    /// Blend of the acceleration filter.
    pub acc_blend: f64,
    /// Blend of the force filter.
    pub force_blend: f64,
}

impl<const N: usize> SideStep<N> {
    /// The constants for the observer gain `l` and the filters `filters` over `h`.
    pub fn new(l: &Matrix<N>, filters: &FilterCutoffs, h: f64) -> Self {
        let (e, phi) = zoh_matrices(l, h);
        Self::with_observer(e, phi, filters, h)
    }

    /// The constants with `e^{−Lh}`, `Φ(h)` already computed (the other side's, when both
    /// observers have the same gain).
    pub fn with_observer(e: Matrix<N>, phi: Matrix<N>, filters: &FilterCutoffs, h: f64) -> Self {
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
            e,
            phi,
            acc_blend,
            force_blend,
        }
    }
}

/// One side's filter states advanced over a step: in the `zoh_state` form each state moves by
/// its blend toward the held sample; in the `digital` form the new state is the value the law
/// read (`read`). Signals without a filter keep their (unused) state.
#[inline(always)]
pub(crate) fn filters_advance<const N: usize>(
    filters: &FilterCutoffs,
    step: &SideStep<N>,
    state: [&Vector<N>; 2],
    sample: [&Vector<N>; 2],
    read: [&Vector<N>; 2],
) -> [Vector<N>; 2] {
    let on = [filters.acceleration_hz, filters.force_hz];
    let blends = [step.acc_blend, step.force_blend];
    std::array::from_fn(|i| match (on[i], filters.form) {
        (None, _) => *state[i],
        (Some(_), FilterForm::ZohState) => state[i] + (sample[i] - state[i]) * blends[i],
        (Some(_), FilterForm::Digital { .. }) => *read[i],
    })
}
