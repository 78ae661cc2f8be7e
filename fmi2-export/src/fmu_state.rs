//! FMU states: the per-instance registry of live states and the serialized form.
//!
//! **Handles, not pointers.** The `fmi2FMUstate` a master receives is a handle: a number from
//! a process-wide counter, never an address. Every function taking an FMU state looks it up in
//! the instance's registry *before* anything else, so a stale (freed), foreign (another
//! instance's or made-up) or twice-freed state is refused with a message and nothing is ever
//! dereferenced; a handle is never reused. `fmi2FreeInstance` drops the registry with the
//! instance, in every state including `fatal`, so no state outlives its instance.
//!
//! **Serialized form** (all integers and reals little-endian):
//!
//! | offset | size | content                                                          |
//! |--------|------|------------------------------------------------------------------|
//! | 0      | 8    | magic `FMI2STAT`                                                 |
//! | 8      | 2    | layer format version ([`FORMAT_VERSION`])                        |
//! | 10     | 1    | GUID length `g`                                                  |
//! | 11     | g    | the model GUID (ASCII): another model's state is refused         |
//! | 11+g   | 4    | payload length `p`                                               |
//! | 15+g   | p    | payload: life-cycle code, time, start time, stop-time flag and stop time (the layer's, 26 bytes), model payload version (2), model payload |
//! | 15+g+p | 4    | CRC-32 (IEEE 802.3) of every preceding byte                      |
//!
//! Reals are stored as their IEEE-754 bit patterns (a round trip is bit-exact). Decoding
//! checks, in this order, length, magic, version, checksum, GUID, the layer's fields (a life
//! cycle a state can be taken in, finite and ordered times) and the model payload's version;
//! the model then validates its payload like the values of its setters and against the
//! layer's fields ([`crate::Model::decode_state`]: its own record of the life cycle and of
//! time must agree with them).

use crate::state_machine::State;
use std::sync::atomic::{AtomicU64, Ordering};

/// First bytes of every serialized state.
pub const MAGIC: [u8; 8] = *b"FMI2STAT";
/// Version of the layer's framing; bump it whenever the framing or the layer fields change.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes of the layer's fields at the start of the payload (life cycle 1, time 8, start 8,
/// stop flag 1, stop 8) plus the model payload version (2).
pub const LAYER_FIELDS: usize = 1 + 8 + 8 + 1 + 8 + 2;

/// An FMU state as the master sees it: an opaque, never reused number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct StateHandle(pub u64);

/// Handles start here, so that small integers a confused master passes are never live.
const FIRST_HANDLE: u64 = 0x5354_4154_0000_0001;
static NEXT_HANDLE: AtomicU64 = AtomicU64::new(FIRST_HANDLE);

impl StateHandle {
    fn fresh() -> Self {
        Self(NEXT_HANDLE.fetch_add(1, Ordering::Relaxed))
    }
}

/// What the layer itself keeps in an FMU state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayerState {
    /// Life-cycle state.
    pub lifecycle: State,
    /// The FMU's time (s).
    pub time: f64,
    /// `startTime` of `fmi2SetupExperiment` (s).
    pub start_time: f64,
    /// `stopTime`, if defined.
    pub stop_time: Option<f64>,
}

/// One FMU state: the layer's part and the model's.
#[derive(Debug, Clone)]
pub struct Snapshot<S> {
    /// Life cycle and time.
    pub layer: LayerState,
    /// The model's state.
    pub model: S,
}

/// The live states of one instance.
#[derive(Debug)]
pub struct Registry<S> {
    entries: Vec<(StateHandle, Snapshot<S>)>,
}

impl<S> Default for Registry<S> {
    fn default() -> Self {
        Self {
            entries: Vec::new(),
        }
    }
}

impl<S> Registry<S> {
    /// Stores a new state and returns its handle.
    pub fn insert(&mut self, snapshot: Snapshot<S>) -> StateHandle {
        let h = StateHandle::fresh();
        self.entries.push((h, snapshot));
        h
    }

    /// The live state `h`.
    pub fn get(&self, h: StateHandle) -> Option<&Snapshot<S>> {
        self.entries.iter().find(|(k, _)| *k == h).map(|(_, s)| s)
    }

    /// The live state `h`, to overwrite.
    pub fn get_mut(&mut self, h: StateHandle) -> Option<&mut Snapshot<S>> {
        self.entries
            .iter_mut()
            .find(|(k, _)| *k == h)
            .map(|(_, s)| s)
    }

    /// Removes the live state `h`; `false` if it is not live.
    pub fn remove(&mut self, h: StateHandle) -> bool {
        let before = self.entries.len();
        self.entries.retain(|(k, _)| *k != h);
        self.entries.len() != before
    }

    /// The number of live states.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no state is live.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// CRC-32 of IEEE 802.3 (reflected polynomial `0xEDB88320`, initial and final XOR all ones),
/// the checksum of zip and PNG.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc = CRC_TABLE[((crc ^ u32::from(b)) & 0xff) as usize] ^ (crc >> 8);
    }
    !crc
}

const CRC_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// Writes the framed state into `out` (cleared first): header, the layer's fields, the model
/// payload version, the model payload written by `model`, checksum.
pub fn encode(
    guid: &str,
    layer: &LayerState,
    model_version: u16,
    out: &mut Vec<u8>,
    model: impl FnOnce(&mut Vec<u8>),
) {
    out.clear();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    // GUIDs are 38 ASCII characters; the description checks nothing longer is a GUID here,
    // and the decoder compares the whole stored GUID, so a cut one can never match.
    let g = &guid.as_bytes()[..guid.len().min(255)];
    out.push(g.len() as u8);
    out.extend_from_slice(g);
    let len_at = out.len();
    out.extend_from_slice(&[0; 4]);
    let payload_at = out.len();
    out.push(layer.lifecycle.code());
    out.extend_from_slice(&layer.time.to_bits().to_le_bytes());
    out.extend_from_slice(&layer.start_time.to_bits().to_le_bytes());
    out.push(u8::from(layer.stop_time.is_some()));
    out.extend_from_slice(&layer.stop_time.unwrap_or(0.0).to_bits().to_le_bytes());
    out.extend_from_slice(&model_version.to_le_bytes());
    model(out);
    let payload_len = (out.len() - payload_at) as u32;
    out[len_at..len_at + 4].copy_from_slice(&payload_len.to_le_bytes());
    let crc = crc32(out);
    out.extend_from_slice(&crc.to_le_bytes());
}

/// What is wrong with a serialized FMU state (the message of the refusal).
pub type FormatError = String;

fn real_at(b: &[u8], at: usize) -> f64 {
    let mut x = [0u8; 8];
    x.copy_from_slice(&b[at..at + 8]);
    f64::from_bits(u64::from_le_bytes(x))
}

/// Checks the framing and the layer's fields of `bytes`; returns them and the model payload.
pub fn decode<'a>(
    bytes: &'a [u8],
    guid: &str,
    model_version: u16,
) -> Result<(LayerState, &'a [u8]), FormatError> {
    let truncated = |needed: usize| {
        format!(
            "serialized state truncated: {} bytes, at least {needed} needed",
            bytes.len()
        )
    };
    if bytes.len() < 8 {
        return Err(truncated(8));
    }
    if bytes[..8] != MAGIC {
        return Err(format!(
            "not a serialized FMU state of this layer: magic bytes {:02x?} instead of \"FMI2STAT\"",
            &bytes[..8]
        ));
    }
    if bytes.len() < 11 {
        return Err(truncated(11));
    }
    let version = u16::from_le_bytes([bytes[8], bytes[9]]);
    if version != FORMAT_VERSION {
        return Err(format!(
            "serialized state format version {version}, this FMU reads version {FORMAT_VERSION}"
        ));
    }
    let glen = usize::from(bytes[10]);
    let plen_at = 11 + glen;
    if bytes.len() < plen_at + 4 {
        return Err(truncated(plen_at + 4));
    }
    let mut p = [0u8; 4];
    p.copy_from_slice(&bytes[plen_at..plen_at + 4]);
    let plen = u32::from_le_bytes(p) as usize;
    let total = plen_at + 4 + plen + 4;
    if bytes.len() < total {
        return Err(truncated(total));
    }
    if bytes.len() > total {
        return Err(format!(
            "serialized state has {} bytes, but its header describes {total}",
            bytes.len()
        ));
    }
    let mut c = [0u8; 4];
    c.copy_from_slice(&bytes[total - 4..]);
    let stored = u32::from_le_bytes(c);
    let computed = crc32(&bytes[..total - 4]);
    if stored != computed {
        return Err(format!(
            "serialized state corrupted: CRC-32 {stored:#010x} stored, {computed:#010x} computed"
        ));
    }
    let found = &bytes[11..plen_at];
    if found != guid.as_bytes() {
        return Err(format!(
            "serialized state belongs to FMU {}, not to this FMU {guid}",
            String::from_utf8_lossy(found)
        ));
    }
    let payload = &bytes[plen_at + 4..total - 4];
    if payload.len() < LAYER_FIELDS {
        return Err(format!(
            "serialized state payload has {} bytes, less than the layer's {LAYER_FIELDS}",
            payload.len()
        ));
    }
    // `fatal` admits no fmi2GetFMUstate, and this layer never enters `stepCanceled` (its
    // steps are synchronous): a state claiming either was not written by it.
    let lifecycle = State::from_code(payload[0])
        .filter(|s| !matches!(s, State::Fatal | State::StepCanceled))
        .ok_or_else(|| {
            format!(
                "serialized state: life-cycle code {} is not a state an FMU state can be taken in",
                payload[0]
            )
        })?;
    let time = real_at(payload, 1);
    let start_time = real_at(payload, 9);
    let stop_time = match payload[17] {
        0 => None,
        1 => Some(real_at(payload, 18)),
        b => {
            return Err(format!(
                "serialized state: stop-time flag holds the invalid byte {b}"
            ));
        }
    };
    let layer = LayerState {
        lifecycle,
        time,
        start_time,
        stop_time,
    };
    check_layer(&layer)?;
    let mv = u16::from_le_bytes([payload[26], payload[27]]);
    if mv != model_version {
        return Err(format!(
            "serialized state: model payload version {mv}, this FMU reads version {model_version}"
        ));
    }
    Ok((layer, &payload[LAYER_FIELDS..]))
}

/// The invariants of the layer's fields: finite times, `start ≤ time`, `time ≤ stop` (within
/// the communication-point tolerance), and `time = start` before the first step.
pub fn check_layer(l: &LayerState) -> Result<(), FormatError> {
    let tolerance = crate::TIME_TOLERANCE * l.start_time.abs().max(1.0);
    if !(l.time.is_finite() && l.start_time.is_finite()) {
        return Err(format!(
            "serialized state: time {} / start time {} not finite",
            l.time, l.start_time
        ));
    }
    if l.time < l.start_time - tolerance {
        return Err(format!(
            "serialized state: time {} is before the start time {}",
            l.time, l.start_time
        ));
    }
    if let Some(stop) = l.stop_time {
        let tol = crate::TIME_TOLERANCE * stop.abs().max(1.0);
        if !(stop.is_finite() && stop >= l.start_time && l.time <= stop + tol) {
            return Err(format!(
                "serialized state: stop time {stop} is not finite, before the start time {} or \
                 before the time {}",
                l.start_time, l.time
            ));
        }
    }
    if matches!(l.lifecycle, State::Instantiated | State::InitializationMode)
        && l.time != l.start_time
    {
        return Err(format!(
            "serialized state: time {} differs from the start time {} in state {}",
            l.time, l.start_time, l.lifecycle
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GUID: &str = "{01234567-89ab-cdef-0123-456789abcdef}";

    fn layer() -> LayerState {
        LayerState {
            lifecycle: State::StepComplete,
            time: 0.1 + 0.2,
            start_time: 0.0,
            stop_time: Some(10.0),
        }
    }

    fn encoded(l: &LayerState, payload: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        encode(GUID, l, 3, &mut out, |b| b.extend_from_slice(payload));
        out
    }

    /// Recomputes the trailing CRC after a deliberate edit.
    fn reseal(mut b: Vec<u8>) -> Vec<u8> {
        let n = b.len() - 4;
        let crc = crc32(&b[..n]);
        b[n..].copy_from_slice(&crc.to_le_bytes());
        b
    }

    #[test]
    fn crc32_matches_the_published_check_value() {
        // The standard check value of CRC-32/ISO-HDLC for the ASCII digits "123456789".
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn header_layout_is_as_documented_and_the_round_trip_bit_exact() {
        let b = encoded(&layer(), b"model!");
        assert_eq!(&b[..8], b"FMI2STAT");
        assert_eq!(u16::from_le_bytes([b[8], b[9]]), 1);
        assert_eq!(usize::from(b[10]), 38);
        assert_eq!(&b[11..49], GUID.as_bytes());
        let plen = u32::from_le_bytes(b[49..53].try_into().unwrap()) as usize;
        assert_eq!(plen, 28 + 6);
        assert_eq!(b.len(), 53 + plen + 4);
        assert_eq!(b[53], State::StepComplete.code());
        let (l, payload) = decode(&b, GUID, 3).unwrap();
        assert_eq!(payload, b"model!");
        assert_eq!(l.time.to_bits(), (0.1f64 + 0.2).to_bits());
        assert_eq!(l, layer());
    }

    #[test]
    fn every_corruption_is_named() {
        let good = encoded(&layer(), b"abc");
        let err = |b: &[u8]| decode(b, GUID, 3).unwrap_err();
        let mut flipped = good.clone();
        flipped[60] ^= 0x10;
        assert!(err(&flipped).contains("corrupted: CRC-32"));
        assert!(err(&good[..good.len() - 1]).contains("truncated"));
        assert!(err(&good[..5]).contains("truncated: 5 bytes, at least 8"));
        let mut longer = good.clone();
        longer.push(0);
        assert!(err(&longer).contains("header describes"));
        let mut magic = good.clone();
        magic[0] = b'X';
        assert!(err(&magic).contains("magic"));
        let mut version = good.clone();
        version[8] = 2;
        assert!(err(&reseal(version)).contains("format version 2"));
        let other = "{ffffffff-89ab-cdef-0123-456789abcdef}";
        let mut o = Vec::new();
        encode(other, &layer(), 3, &mut o, |_| {});
        assert!(err(&o).contains(other));
        assert!(
            decode(&good, GUID, 4)
                .unwrap_err()
                .contains("model payload version 3")
        );
        let mut fatal = good.clone();
        fatal[53] = State::Fatal.code();
        assert!(err(&reseal(fatal)).contains("life-cycle code 7"));
        // Was accepted: a life cycle this layer never has.
        let mut canceled = good.clone();
        canceled[53] = State::StepCanceled.code();
        assert!(err(&reseal(canceled)).contains("life-cycle code 4"));
        let mut flag = good.clone();
        flag[53 + 17] = 2;
        assert!(err(&reseal(flag)).contains("stop-time flag"));
    }

    #[test]
    fn impossible_life_cycles_and_times_are_refused() {
        let bad = |l: LayerState| decode(&encoded(&l, b""), GUID, 3).unwrap_err();
        let l = layer();
        assert!(
            bad(LayerState {
                time: f64::NAN,
                ..l
            })
            .contains("not finite")
        );
        assert!(bad(LayerState { time: -1.0, ..l }).contains("before the start time"));
        assert!(bad(LayerState { time: 11.0, ..l }).contains("stop time 10"));
        assert!(
            bad(LayerState {
                stop_time: Some(-1.0),
                ..l
            })
            .contains("stop time -1")
        );
        assert!(
            bad(LayerState {
                lifecycle: State::Instantiated,
                ..l
            })
            .contains("differs from the start time")
        );
    }

    #[test]
    fn handles_are_unique_and_the_registry_finds_only_live_ones() {
        let mut r = Registry::default();
        let snap = |t: f64| Snapshot {
            layer: LayerState { time: t, ..layer() },
            model: (),
        };
        let a = r.insert(snap(1.0));
        let b = r.insert(snap(2.0));
        assert_ne!(a, b);
        assert!(a.0 >= FIRST_HANDLE);
        assert_eq!(r.get(b).unwrap().layer.time, 2.0);
        assert!(r.remove(a));
        assert!(!r.remove(a), "a freed handle is not live");
        assert!(r.get(a).is_none());
        let c = r.insert(snap(3.0));
        assert_ne!(c, a, "handles are never reused");
        assert_eq!(r.len(), 2);
    }
}
