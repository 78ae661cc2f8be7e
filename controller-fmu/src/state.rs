//! What an FMU state of the controller holds besides the layer's life cycle and time, and its
//! serialized payload (framed, versioned and checksummed by `fmi2_export::fmu_state`).
//!
//! Payload order (all reals little-endian IEEE-754 bit patterns, so a round trip is
//! bit-exact; flags one byte, 0 or 1): the gain matrices `Kmv, Kmp, Ksv, Ksp, Cmf, Csf, Lm,
//! Ls` (N² reals each, column-major), `γ`; the nominal master parameters in their
//! value-reference order (`m1, m2, l1, l2` for two links; per link `mass, length, com,
//! inertia` for planar links), the nominal slave's likewise; gravity, singularity tolerance; the flags `observer.enabled`,
//! `accelerationTerms`, `theorem.violationIsWarning`; the acceleration and force cutoffs; the
//! flag `filter.form` (1: digital) and `filter.samplePeriod`; master inputs `q, qd, x, xd,
//! xdd, fh`, slave inputs `q, qd, x, xd, xdd, fe` (N reals each);
//! the controller state `d̂m, d̂s, acc_m, acc_s, fh, fe`; the flags `initialized` and
//! `gainsChanged`. One private function (`visit`) lists the fields for both directions, so
//! writer and reader cannot disagree on the order. Decoding checks the length and every flag
//! byte; the model then validates the values like inputs ([`crate::ControllerModel`]).

use crate::binding::{InputSignal, Side};
use crate::family::ControllerFamily;
use crate::family::TwoLink;
use crate::parameters::Parameters;
use crate::table::DIM;
use teleop_core::{ControllerState, Measurement, Vector};
use teleop_sim::arm_model::ArmParameters;

/// Number of inputs of the two-link FMU: 2 sides × 6 signals × `DIM` components.
pub const INPUTS: usize = 2 * 6 * DIM;

/// Number of input vectors: 2 sides × 6 signals.
pub const INPUT_VECTORS: usize = 2 * 6;

/// Everything an FMU state of family `F` holds of the model (default: the two-link FMU's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot<const N: usize, F: ControllerFamily<N>> {
    /// Parameters.
    pub params: Parameters<N, F>,
    /// The held inputs in value-reference order, vector by vector (`side × 6 + signal`) and
    /// component by component: contiguous, so that the flat position `side × 6 N + signal ×
    /// N + component` of a value reference indexes [`Snapshot::flat_inputs`] directly.
    pub inputs: [[f64; N]; INPUT_VECTORS],
    /// Observer and filter states.
    pub state: ControllerState<N>,
    /// Whether `fmi2ExitInitializationMode` has completed since instantiation or reset.
    pub initialized: bool,
    /// Whether a tunable parameter changed since the theorem conditions were last checked.
    pub gains_changed: bool,
}

impl<const N: usize, F: ControllerFamily<N>> Snapshot<N, F> {
    /// Every field zero (the decoder's template, and the start before the table's start
    /// values are applied).
    pub fn zero() -> Self {
        Self {
            params: Parameters::zero(),
            inputs: [[0.0; N]; INPUT_VECTORS],
            state: ControllerState::initial(&Measurement::zeros(), &Measurement::zeros()),
            initialized: false,
            gains_changed: false,
        }
    }

    /// The held inputs of `side` as the controller reads them.
    #[inline]
    pub fn measurement(&self, side: Side) -> Measurement<N> {
        let o = match side {
            Side::Master => 0,
            Side::Slave => INPUT_VECTORS / 2,
        };
        let v = |k: usize| Vector::<N>::from(self.inputs[o + k]);
        Measurement {
            q: v(0),
            qd: v(1),
            x: v(2),
            xd: v(3),
            xdd: v(4),
            force: v(5),
        }
    }

    /// Both sides' held inputs, `(master, slave)`.
    #[inline]
    pub fn measurements(&self) -> (Measurement<N>, Measurement<N>) {
        (
            self.measurement(Side::Master),
            self.measurement(Side::Slave),
        )
    }

    /// The position in [`Snapshot::inputs`] of component `index` of `signal` of `side`.
    pub fn input_position(side: Side, signal: InputSignal, index: usize) -> usize {
        let side = Side::ALL.iter().position(|s| *s == side).unwrap_or(0);
        let signal = InputSignal::ALL
            .iter()
            .position(|s| *s == signal)
            .unwrap_or(0);
        side * InputSignal::ALL.len() * N + signal * N + index
    }

    /// The held inputs as one flat array in value-reference order.
    #[inline]
    pub fn flat_inputs(&self) -> &[f64] {
        self.inputs.as_flattened()
    }

    /// Mutable counterpart of [`Snapshot::flat_inputs`].
    #[inline]
    pub fn flat_inputs_mut(&mut self) -> &mut [f64] {
        self.inputs.as_flattened_mut()
    }
}

/// One direction of the payload codec: the writer reads each field, the reader fills it.
trait Fields {
    fn real(&mut self, name: &'static str, v: &mut f64);
    fn flag(&mut self, name: &'static str, v: &mut bool);

    fn vector<const N: usize>(&mut self, name: &'static str, v: &mut Vector<N>) {
        for e in v.iter_mut() {
            self.real(name, e);
        }
    }

    fn matrix<const N: usize>(&mut self, name: &'static str, m: &mut teleop_core::Matrix<N>) {
        // Column-major, nalgebra's storage order.
        for e in m.iter_mut() {
            self.real(name, e);
        }
    }
}

/// The payload fields, in their one fixed order.
fn visit<const N: usize, F: ControllerFamily<N>>(s: &mut Snapshot<N, F>, f: &mut impl Fields) {
    let p = &mut s.params;
    let g = &mut p.gains;
    f.matrix("gains.Kmv", &mut g.kmv);
    f.matrix("gains.Kmp", &mut g.kmp);
    f.matrix("gains.Ksv", &mut g.ksv);
    f.matrix("gains.Ksp", &mut g.ksp);
    f.matrix("gains.Cmf", &mut g.cmf);
    f.matrix("gains.Csf", &mut g.csf);
    f.matrix("gains.Lm", &mut g.lm);
    f.matrix("gains.Ls", &mut g.ls);
    f.real("gains.gamma", &mut g.gamma);
    for (name, n) in [
        ("master.nominal", &mut p.master_nominal),
        ("slave.nominal", &mut p.slave_nominal),
    ] {
        for index in 0..F::Params::PARAMETER_COUNT {
            if let Some(v) = n.value_mut(index) {
                f.real(name, v);
            }
        }
    }
    f.real("gravity", &mut p.gravity);
    f.real("singularityTolerance", &mut p.singularity_tolerance);
    f.flag("observer.enabled", &mut p.switches.observer);
    f.flag("accelerationTerms", &mut p.switches.acceleration_terms);
    f.flag("theorem.violationIsWarning", &mut p.violation_is_warning);
    f.real("filter.accelerationCutoff", &mut p.acceleration_cutoff_hz);
    f.real("filter.forceCutoff", &mut p.force_cutoff_hz);
    f.flag("filter.form", &mut p.digital_filters);
    f.real("filter.samplePeriod", &mut p.sample_period);
    for v in s.flat_inputs_mut() {
        f.real("inputs", v);
    }
    for v in s.state.parts_mut() {
        f.vector("controller state", v);
    }
    f.flag("initialized", &mut s.initialized);
    f.flag("gainsChanged", &mut s.gains_changed);
}

struct Writer<'a>(&'a mut Vec<u8>);

impl Fields for Writer<'_> {
    fn real(&mut self, _: &'static str, v: &mut f64) {
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    fn flag(&mut self, _: &'static str, v: &mut bool) {
        self.0.push(u8::from(*v));
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    error: Option<String>,
}

impl Reader<'_> {
    fn take<const K: usize>(&mut self) -> [u8; K] {
        let mut out = [0u8; K];
        if let Some(src) = self.bytes.get(self.pos..self.pos + K) {
            out.copy_from_slice(src);
        }
        self.pos += K;
        out
    }
}

impl Fields for Reader<'_> {
    fn real(&mut self, _: &'static str, v: &mut f64) {
        *v = f64::from_bits(u64::from_le_bytes(self.take()));
    }
    fn flag(&mut self, name: &'static str, v: &mut bool) {
        let [b] = self.take();
        match b {
            0 => *v = false,
            1 => *v = true,
            _ => {
                self.error
                    .get_or_insert(format!("field {name} holds the invalid byte {b}"));
            }
        }
    }
}

/// Length of the two-link FMU's payload.
pub fn payload_len() -> usize {
    payload_len_of::<2, TwoLink>()
}

/// Length of the payload of family `F`.
pub fn payload_len_of<const N: usize, F: ControllerFamily<N>>() -> usize {
    let mut buf = Vec::new();
    Snapshot::<N, F>::zero().encode(&mut buf);
    buf.len()
}

impl<const N: usize, F: ControllerFamily<N>> Snapshot<N, F> {
    /// Appends the payload to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        let mut copy = *self;
        visit(&mut copy, &mut Writer(out));
    }

    /// Reads a payload, checking its length and every flag byte.
    pub fn decode(bytes: &[u8]) -> Result<Self, String> {
        let expected = payload_len_of::<N, F>();
        if bytes.len() != expected {
            return Err(format!(
                "model payload has {} bytes, this FMU's has {expected}",
                bytes.len()
            ));
        }
        let mut reader = Reader {
            bytes,
            pos: 0,
            error: None,
        };
        let mut s = Self::zero();
        visit(&mut s, &mut reader);
        match reader.error {
            Some(e) => Err(e),
            None => Ok(s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Snapshot<2, TwoLink> {
        let mut s = Snapshot::zero();
        // Values whose bit patterns a decimal round trip would not preserve.
        s.flat_inputs_mut()[0] = std::f64::consts::PI / 7.0;
        s.flat_inputs_mut()[23] = -1.0e-300;
        s.state.dhat_s[0] = f64::MIN_POSITIVE / 3.0; // subnormal
        s.params.gains.kmv[(0, 1)] = -0.0;
        s.params.switches.observer = false;
        s.initialized = true;
        s
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let s = sample();
        let mut bytes = Vec::new();
        s.encode(&mut bytes);
        let back = Snapshot::<2, TwoLink>::decode(&bytes).unwrap();
        assert_eq!(back.state.dhat_s[0].to_bits(), s.state.dhat_s[0].to_bits());
        assert_eq!(back.params.gains.kmv[(0, 1)].to_bits(), (-0.0f64).to_bits());
        assert_eq!(back, s);
        // Equal bytes on re-encoding: every real has the same bit pattern (stronger than ==,
        // which identifies -0.0 with 0.0).
        let mut again = Vec::new();
        back.encode(&mut again);
        assert_eq!(again, bytes);
    }

    #[test]
    fn three_link_layout_is_as_documented_and_round_trips() {
        use crate::family::ThreeLink;
        // 8 gain matrices of 9 reals + γ + 2 × 3 links × 4 fields + g + tol + 2 cutoffs + the
        // sample period + 36 inputs + 6 state vectors × 3; 3 + 1 + 2 flags.
        let reals = 8 * 9 + 1 + 24 + 2 + 2 + 1 + 36 + 18;
        assert_eq!(payload_len_of::<3, ThreeLink>(), reals * 8 + 6);
        let mut s = Snapshot::<3, ThreeLink>::zero();
        s.params.master_nominal[2].inertia = f64::MIN_POSITIVE / 5.0; // subnormal
        s.params.slave_nominal[1].com = -0.0;
        s.flat_inputs_mut()[35] = std::f64::consts::E;
        s.state.dhat_m[2] = -1.0e-300;
        s.gains_changed = true;
        let mut bytes = Vec::new();
        s.encode(&mut bytes);
        let back = Snapshot::<3, ThreeLink>::decode(&bytes).unwrap();
        let mut again = Vec::new();
        back.encode(&mut again);
        assert_eq!(again, bytes);
        assert_eq!(back.flat_inputs()[35], std::f64::consts::E);
        // The nominal master's link-3 inertia is real number 72 + 1 + 11 (0-based 84).
        let at = 84 * 8;
        assert_eq!(
            f64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()).to_bits(),
            (f64::MIN_POSITIVE / 5.0).to_bits()
        );
        // A two-link payload is refused by length.
        let mut two = Vec::new();
        Snapshot::<2, TwoLink>::zero().encode(&mut two);
        assert!(
            Snapshot::<3, ThreeLink>::decode(&two)
                .unwrap_err()
                .contains("has 662 bytes")
        );
    }

    #[test]
    fn layout_is_as_documented() {
        // 8 gain matrices of 4 reals + γ + 8 nominal + g + tol + 3 flags + 2 cutoffs
        // + the form flag and the sample period + 24 inputs + 12 states, then 2 flags.
        let reals = 8 * 4 + 1 + 8 + 2 + 2 + 1 + 24 + 12;
        assert_eq!(payload_len(), reals * 8 + 3 + 1 + 2);
        let mut bytes = Vec::new();
        sample().encode(&mut bytes);
        // The first flag (observer.enabled) follows 43 reals: false in the sample.
        assert_eq!(bytes[43 * 8], 0);
        let mut bad = bytes.clone();
        bad[43 * 8] = 2;
        assert_eq!(
            Snapshot::<2, TwoLink>::decode(&bad).unwrap_err(),
            "field observer.enabled holds the invalid byte 2"
        );
        assert!(
            Snapshot::<2, TwoLink>::decode(&bytes[1..])
                .unwrap_err()
                .contains("has 661 bytes, this FMU's has 662")
        );
    }
}
