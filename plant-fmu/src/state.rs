//! The serialized payload of a site FMU state (framed, versioned and checksummed by
//! `fmi2_export::fmu_state`).
//!
//! Layout, every real as its little-endian IEEE-754 bit pattern (a round trip is bit-exact),
//! every integer as little-endian `i32`: the Real parameters in table order, the integer
//! parameters in table order, the command `f[1..N], tau[1..N]` (`f[1], f[2], tau[1], tau[2]`
//! for two links), the start time, one byte (1: a site exists), then `q[1..N], qd[1..N]`, the
//! site's time and the W-method's step proposal (zeros when no site exists). Decoding checks the length, every value against
//! the table (finite, declared bounds, enumeration items) and the dynamic state (finite, a
//! positive step proposal); the model then rebuilds the site and evaluates it there.

use crate::build::ParameterValues;
use crate::model::{Dynamics, SiteState};
use crate::table::{Binding, Table, enum_item};
use fmi2_export::fmu_state::LayerState;
use modeldesc::ScalarType;
use teleop_core::Vector;
use teleop_sim::analytic_plant::JointState;
use teleop_sim::site::SiteCommand;

fn put(out: &mut Vec<u8>, v: f64) {
    out.extend_from_slice(&v.to_bits().to_le_bytes());
}

/// Appends the payload of `s` to `out`.
pub fn encode<const N: usize>(s: &SiteState<Dynamics<N>, N>, out: &mut Vec<u8>) {
    for &v in &s.values.reals {
        put(out, v);
    }
    for &v in &s.values.ints {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for v in s.command.f.iter().chain(s.command.tau.iter()) {
        put(out, *v);
    }
    put(out, s.start_time);
    let d = s.dynamics.unwrap_or(Dynamics {
        joints: JointState {
            q: Vector::<N>::zeros(),
            qd: Vector::<N>::zeros(),
        },
        time: 0.0,
        next_step: 0.0,
    });
    out.push(u8::from(s.dynamics.is_some()));
    for v in d.joints.q.iter().chain(d.joints.qd.iter()) {
        put(out, *v);
    }
    put(out, d.time);
    put(out, d.next_step);
}

/// The payload length for `table` (`N` joints: the command's `2N` reals and the start time,
/// the flag, the joint state's `2N` reals, the time and the step proposal).
pub fn payload_len(table: &Table) -> usize {
    let n = table.arms.joints();
    table.real_starts.len() * 8 + table.int_starts.len() * 4 + (2 * n + 1) * 8 + 1 + (2 * n + 2) * 8
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn take<const K: usize>(&mut self) -> [u8; K] {
        let mut out = [0u8; K];
        out.copy_from_slice(&self.bytes[self.pos..self.pos + K]);
        self.pos += K;
        out
    }
    fn real(&mut self) -> f64 {
        f64::from_bits(u64::from_le_bytes(self.take()))
    }
    fn finite(&mut self, what: &str) -> Result<f64, String> {
        let v = self.real();
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("FMU state: {what} = {v} is not finite"))
        }
    }
}

/// How far the site's own time may be from the layer's in a state (relative to
/// `max(1, |t|)`): the site adds its internal steps one by one (`t += h`), the layer takes the
/// master's `t + h`, so they part by round-off of about `n · ε · t` after `n` internal steps:
/// below 1.2e-7 relative even at the 10⁹ steps a run may take (`teleop_sim::grid`), while a
/// forged time is off by far more.
pub const SITE_TIME_TOLERANCE: f64 = 1e-6;

/// Reads a payload written by [`encode`] for `table`, validating every value and comparing
/// the site's start time and time with `layer`'s (the same FMU state's life cycle and times).
pub fn decode<const N: usize>(
    table: &Table,
    bytes: &[u8],
    layer: &LayerState,
) -> Result<SiteState<Dynamics<N>, N>, String> {
    let expected = payload_len(table);
    if bytes.len() != expected {
        return Err(format!(
            "model payload has {} bytes, this FMU's has {expected}",
            bytes.len()
        ));
    }
    let mut r = Reader { bytes, pos: 0 };
    let mut values = ParameterValues::start(table);
    let vars = table.description.variables();
    let var_of = |b: Binding| {
        table
            .bindings
            .iter()
            .position(|x| *x == b)
            .map(|i| &vars[i])
    };
    for p in 0..values.reals.len() {
        let v = r.real();
        let var = var_of(Binding::Real(p)).ok_or("FMU state: unbound Real parameter")?;
        let ok = v.is_finite() && var.min.is_none_or(|m| v >= m) && var.max.is_none_or(|m| v <= m);
        if !ok {
            return Err(format!(
                "FMU state: {} = {v} is not finite or outside its bounds",
                var.name
            ));
        }
        values.reals[p] = v;
    }
    for p in 0..values.ints.len() {
        let v = i32::from_le_bytes(r.take());
        let var = var_of(Binding::Int(p)).ok_or("FMU state: unbound integer parameter")?;
        let x = f64::from(v);
        let mut ok = var.min.is_none_or(|m| x >= m) && var.max.is_none_or(|m| x <= m);
        if var.kind == ScalarType::Enumeration {
            let ty = var.declared_type.as_deref().unwrap_or("");
            ok &= enum_item(ty, v).is_some();
        }
        if !ok {
            return Err(format!("FMU state: {} = {v} is not allowed", var.name));
        }
        values.ints[p] = v;
    }
    let mut command = SiteCommand::<N>::zero();
    for i in 0..N {
        command.f[i] = r.finite("f")?;
    }
    for i in 0..N {
        command.tau[i] = r.finite("tau")?;
    }
    let start_time = r.finite("start time")?;
    // Both copies come from the same fmi2SetupExperiment.
    if start_time.to_bits() != layer.start_time.to_bits() {
        return Err(format!(
            "FMU state: the site's start time {start_time} differs from the FMU's start time {}",
            layer.start_time
        ));
    }
    let [flag] = r.take();
    if flag > 1 {
        return Err(format!(
            "FMU state: the site flag holds the invalid byte {flag}"
        ));
    }
    let mut q = Vector::<N>::zeros();
    let mut qd = Vector::<N>::zeros();
    for v in q.iter_mut().chain(qd.iter_mut()) {
        *v = r.finite("joint state")?;
    }
    let time = r.finite("site time")?;
    let next_step = r.finite("step proposal")?;
    let dynamics = if flag == 1 {
        if next_step <= 0.0 {
            return Err(format!(
                "FMU state: step proposal {next_step} is not positive"
            ));
        }
        let tolerance = SITE_TIME_TOLERANCE * layer.time.abs().max(1.0);
        let apart = (time - layer.time).abs();
        if apart.is_nan() || apart > tolerance {
            return Err(format!(
                "FMU state: the site's time {time} differs from the FMU's time {} by more than \
                 {tolerance:e}",
                layer.time
            ));
        }
        Some(Dynamics {
            joints: JointState { q, qd },
            time,
            next_step,
        })
    } else {
        None
    };
    Ok(SiteState {
        values,
        command,
        start_time,
        dynamics,
    })
}
