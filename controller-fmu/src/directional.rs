//! Directional derivatives of the outputs with respect to the inputs
//! (`fmi2GetDirectionalDerivative`), without heap allocation.
//!
//! For a seed `s` (a change of the inputs of both sides) the result is `J s` for every output
//! at once, as a [`teleop_core::Output`] of changes. The laws (4)–(5) with (8)–(10) split the
//! inputs in two groups:
//!
//! - **affine**: `x`, `x'`, `x''`, `fh`, `fe` enter linearly with coefficients that depend on
//!   `q`, `qd` only. Their blocks are exact: `∂fm/∂Δx = −M̂xm Kmp`, `∂fm/∂Δx' = −M̂xm Kmv`,
//!   `∂fs/∂Δx = M̂xs Ksp`, `∂fs/∂Δx' = M̂xs Ksv`, and the acceleration and force blocks of
//!   [`teleop_core::Feedthrough`]; torques are `Ĵᵀ` times the force blocks; `error.dx`,
//!   `error.dxd`, `error.df` are differences of inputs; `d̂` does not depend on any input.
//! - **nonlinear**: `q`, `qd` enter through `M̂x(q)`, `N̂x(q, qd)` and `Ĵ(q)`. Their part
//!   `J_q s_q + J_qd s_qd` is the derivative along the seed direction `d = (s_q, s_qd)` of
//!   `g(t) = outputs(q + t s_q, qd + t s_qd)`, taken by the 4th-order central difference
//!   `g'(0) ≈ [−g(2τ) + 8 g(τ) − 8 g(−τ) + g(−2τ)] / (12 τ)` (four evaluations, whatever the
//!   number of knowns).
//!
//! Step choice: the nonlinearity's length scale is `|sin q2|` (`M̂x ∝ 1/sin² q2` near the
//! singularity, for two links and for three in `(x, y, φ)`, [`ControllerFamily::length_scale`]) and
//! about 1 rad elsewhere. With `τ ‖d‖∞ = η`, `η = 1e-3 · min(1, |sin q2m|,
//! |sin q2s|)`, the truncation error `η⁴ g⁽⁵⁾ / 30` is about `3e-14` relative to the output
//! scale on a unit length scale, and the round-off `1.5 ε |g| / η` about `3e-13`: together
//! well below the `1e-10` relative accuracy asked for (`η ≈ (45 ε / 4)^{1/5} ≈ 1e-3` balances
//! the two). The `qd` dependence is quadratic, for which the formula is exact.
#![deny(unsafe_code)]

use crate::family::ControllerFamily;
use crate::parameters::ControllerOf;
use teleop_core::{ControllerError, ControllerState, DobController, Measurement, Output, Vector};

/// Relative size of the central-difference step on the `q`, `qd` direction (see the module
/// documentation).
pub const STEP: f64 = 1e-3;

/// `J s` for every output: how the outputs change along the input change
/// `(seed_master, seed_slave)` at the given state and inputs.
///
/// `follow_inputs` is true before initialization is complete, when the filter states are set
/// from the inputs (`ControllerState::initial`): the filtered signals then pass the inputs
/// through, so their blocks are those of the unfiltered law.
pub fn output_derivative<const N: usize, F: ControllerFamily<N>>(
    controller: &ControllerOf<N, F>,
    state: &ControllerState<N>,
    follow_inputs: bool,
    master: &Measurement<N>,
    slave: &Measurement<N>,
    seed_master: &Measurement<N>,
    seed_slave: &Measurement<N>,
) -> Result<Output<N>, ControllerError> {
    let mut d = affine_part::<N, F>(
        controller,
        state,
        follow_inputs,
        master,
        slave,
        seed_master,
        seed_slave,
    )?;
    let nl = nonlinear_part::<N, F>(controller, state, master, slave, seed_master, seed_slave)?;
    for (a, b) in output_parts_mut(&mut d).into_iter().zip(output_parts(&nl)) {
        *a += b;
    }
    Ok(d)
}

/// The exact contribution of the `x`, `x'`, `x''`, `fh`, `fe` components of the seed.
fn affine_part<const N: usize, F: ControllerFamily<N>>(
    controller: &ControllerOf<N, F>,
    state: &ControllerState<N>,
    follow_inputs: bool,
    master: &Measurement<N>,
    slave: &Measurement<N>,
    sm: &Measurement<N>,
    ss: &Measurement<N>,
) -> Result<Output<N>, ControllerError> {
    let filtered = controller.config().filters;
    // Before initialization the filters pass the inputs through: use the unfiltered blocks.
    let local = if follow_inputs {
        let mut unfiltered = *controller.config();
        unfiltered.filters.acceleration_hz = None;
        unfiltered.filters.force_hz = None;
        DobController::new(unfiltered)?
    } else {
        controller.clone()
    };
    let ev = local.evaluate(state, master, slave)?;
    let ft = local.feedthrough(&ev);
    let g = &controller.config().gains;
    let mm = &ev.nominal_master.mx;
    let ms = &ev.nominal_slave.mx;
    let ddx = sm.x - ss.x;
    let ddxd = sm.xd - ss.xd;
    let dfm = mm * (-(g.kmv * ddxd) - g.kmp * ddx)
        + ft.fm_acc_s * ss.xdd
        + ft.fm_fh * sm.force
        + ft.fm_fe * ss.force;
    let dfs = ms * (g.ksv * ddxd + g.ksp * ddx)
        + ft.fs_acc_m * sm.xdd
        + ft.fs_fh * sm.force
        + ft.fs_fe * ss.force;
    let force_passes = follow_inputs || filtered.force_hz.is_none();
    Ok(Output {
        fm: dfm,
        fs: dfs,
        tau_m: ev.nominal_master.jacobian.transpose() * dfm,
        tau_s: ev.nominal_slave.jacobian.transpose() * dfs,
        dhat_m: Vector::zeros(),
        dhat_s: Vector::zeros(),
        dx: ddx,
        dxd: ddxd,
        // The filtered forces move by the digital form's α times the input (zoh_state: 0).
        df: if force_passes {
            sm.force - ss.force
        } else {
            match (filtered.form, filtered.force_hz) {
                (teleop_core::FilterForm::Digital { period }, Some(fc)) => {
                    (sm.force - ss.force) * teleop_core::filter::zoh_blend(fc, period)
                }
                _ => Vector::zeros(),
            }
        },
    })
}

/// The contribution of the `q`, `qd` components of the seed, by a 4th-order central
/// difference along the seed direction.
fn nonlinear_part<const N: usize, F: ControllerFamily<N>>(
    controller: &ControllerOf<N, F>,
    state: &ControllerState<N>,
    master: &Measurement<N>,
    slave: &Measurement<N>,
    sm: &Measurement<N>,
    ss: &Measurement<N>,
) -> Result<Output<N>, ControllerError> {
    let scale = [sm.q, sm.qd, ss.q, ss.qd]
        .iter()
        .map(|v| v.amax())
        .fold(0.0, f64::max);
    let mut out = zero_output();
    if scale == 0.0 {
        return Ok(out);
    }
    let length = F::length_scale(&master.q).min(F::length_scale(&slave.q));
    let tau = STEP * length / scale;
    let at = |t: f64| -> Result<Output<N>, ControllerError> {
        let (mut m, mut s) = (*master, *slave);
        m.q += sm.q * t;
        m.qd += sm.qd * t;
        s.q += ss.q * t;
        s.qd += ss.qd * t;
        Ok(controller.evaluate(state, &m, &s)?.output)
    };
    let (p2, p1, m1, m2) = (at(2.0 * tau)?, at(tau)?, at(-tau)?, at(-2.0 * tau)?);
    let parts = output_parts_mut(&mut out);
    let (p2, p1, m1, m2) = (
        output_parts(&p2),
        output_parts(&p1),
        output_parts(&m1),
        output_parts(&m2),
    );
    for (k, o) in parts.into_iter().enumerate() {
        *o = (-p2[k] + p1[k] * 8.0 - m1[k] * 8.0 + m2[k]) / (12.0 * tau);
    }
    Ok(out)
}

fn zero_output<const N: usize>() -> Output<N> {
    let z = Vector::zeros();
    Output {
        fm: z,
        fs: z,
        tau_m: z,
        tau_s: z,
        dhat_m: z,
        dhat_s: z,
        dx: z,
        dxd: z,
        df: z,
    }
}

fn output_parts<const N: usize>(o: &Output<N>) -> [Vector<N>; 9] {
    [
        o.fm, o.fs, o.tau_m, o.tau_s, o.dhat_m, o.dhat_s, o.dx, o.dxd, o.df,
    ]
}

fn output_parts_mut<const N: usize>(o: &mut Output<N>) -> [&mut Vector<N>; 9] {
    [
        &mut o.fm,
        &mut o.fs,
        &mut o.tau_m,
        &mut o.tau_s,
        &mut o.dhat_m,
        &mut o.dhat_s,
        &mut o.dx,
        &mut o.dxd,
        &mut o.df,
    ]
}
