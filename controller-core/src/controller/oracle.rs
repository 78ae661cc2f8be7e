//! Test oracle: the control laws and observer step written the straightforward way, as they
//! were before the step path was optimised. Every model quantity comes from the trait's
//! generic Cartesian formula ([`Generic`]: `J⁻ᵀ M J⁻¹`, Cholesky), the derived gains are
//! recomputed and `e^{−Lh}`, `Φ(h)` and the filter blends are evaluated at every call. The
//! digital filter form is written out as its recursion `y_k = y_{k−1} + α (u_k − y_{k−1})`.

use super::{ControllerConfig, ControllerError, ControllerState, Evaluation, Measurement, Output};
use crate::arm::{CartesianArm, Generic, Vector};
use crate::filter::{self, FilterForm};

/// The laws (4)–(5) at the measurements.
pub(super) fn evaluate<const N: usize, AM: CartesianArm<N>, AS: CartesianArm<N>>(
    config: &ControllerConfig<N, AM, AS>,
    state: &ControllerState<N>,
    master: &Measurement<N>,
    slave: &Measurement<N>,
) -> Result<Evaluation<N>, ControllerError> {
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
    let nm = Generic(&config.master)
        .cartesian(&master.q, &master.qd)
        .map_err(ControllerError::Master)?;
    let ns = Generic(&config.slave)
        .cartesian(&slave.q, &slave.qd)
        .map_err(ControllerError::Slave)?;
    let f = &config.filters;
    let pick = |on: Option<f64>, filtered: &Vector<N>, raw: &Vector<N>| match (on, f.form) {
        (None, _) => *raw,
        (Some(_), FilterForm::ZohState) => *filtered,
        (Some(fc), FilterForm::Digital { period }) => {
            let alpha = 1.0 - (-2.0 * std::f64::consts::PI * fc * period).exp();
            filtered + (raw - filtered) * alpha
        }
    };
    let acc_m = pick(f.acceleration_hz, &state.acc_m, &master.xdd);
    let acc_s = pick(f.acceleration_hz, &state.acc_s, &slave.xdd);
    let fh = pick(f.force_hz, &state.fh, &master.force);
    let fe = pick(f.force_hz, &state.fe, &slave.force);
    let g = &config.gains;
    let alpha = if config.switches.acceleration_terms {
        1.0
    } else {
        0.0
    };
    let (dhat_m, dhat_s) = if config.switches.observer {
        (state.dhat_m, state.dhat_s)
    } else {
        (Vector::zeros(), Vector::zeros())
    };
    let dx = master.x - slave.x;
    let dxd = master.xd - slave.xd;
    let df = fh - fe;
    let fm = nm.mx * (acc_s * alpha - g.kmv * dxd - g.kmp * dx + g.cmf * df) + nm.nx - fh - dhat_m;
    let fs = ns.mx * (acc_m * alpha + g.ksv * dxd + g.ksp * dx + g.csf * df) + ns.nx + fe - dhat_s;
    Ok(Evaluation {
        output: Output {
            fm,
            fs,
            tau_m: nm.jacobian.transpose() * fm,
            tau_s: ns.jacobian.transpose() * fs,
            dhat_m,
            dhat_s,
            dx,
            dxd,
            df,
        },
        nominal_master: nm,
        nominal_slave: ns,
        acc_m,
        acc_s,
        fh,
        fe,
    })
}

/// The observers (18)–(19) and filters advanced exactly over `h` with everything held.
pub(super) fn advance<const N: usize, AM, AS>(
    config: &ControllerConfig<N, AM, AS>,
    state: &ControllerState<N>,
    master: &Measurement<N>,
    slave: &Measurement<N>,
    ev: &Evaluation<N>,
    h: f64,
) -> ControllerState<N> {
    let g = &config.gains;
    let derived = g.derived().unwrap();
    let mut next = *state;
    if config.switches.observer {
        let psi_m = derived.psi_m_left * ev.nominal_master.mx_inv;
        let psi_s = derived.psi_s_left * ev.nominal_slave.mx_inv;
        let e = ev.output.dxd + ev.output.dx * g.gamma;
        let wm = ev.nominal_master.mx * ev.acc_m + ev.nominal_master.nx - ev.fh - ev.output.fm;
        let ws = ev.nominal_slave.mx * ev.acc_s + ev.nominal_slave.nx + ev.fe - ev.output.fs;
        let (cm, cs) = (psi_m.transpose() * e, -(psi_s.transpose() * e));
        let (em, phim) = super::zoh_matrices(&g.lm, h);
        let (es, phis) = super::zoh_matrices(&g.ls, h);
        next.dhat_m = em * state.dhat_m + phim * (g.lm * wm + cm);
        next.dhat_s = es * state.dhat_s + phis * (g.ls * ws + cs);
    }
    if let FilterForm::Digital { .. } = config.filters.form {
        // The filters' new states are the outputs the law used.
        if config.filters.acceleration_hz.is_some() {
            (next.acc_m, next.acc_s) = (ev.acc_m, ev.acc_s);
        }
        if config.filters.force_hz.is_some() {
            (next.fh, next.fe) = (ev.fh, ev.fe);
        }
        return next;
    }
    if let Some(fc) = config.filters.acceleration_hz {
        let k = filter::zoh_blend(fc, h);
        next.acc_m += (master.xdd - state.acc_m) * k;
        next.acc_s += (slave.xdd - state.acc_s) * k;
    }
    if let Some(fc) = config.filters.force_hz {
        let k = filter::zoh_blend(fc, h);
        next.fh += (master.force - state.fh) * k;
        next.fe += (slave.force - state.fe) * k;
    }
    next
}
