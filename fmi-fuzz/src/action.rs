//! One recorded FMI call: which function, on which instance slot, with which (possibly bad)
//! arguments. Actions are what the generator produces, what the executor runs and what replay
//! files hold (one JSON object per line).
//!
//! Arguments are described, not stored as raw pointers: an instance is a slot number, an FMU
//! state a handle id the action that created it chose, a serialized state a blob id, and
//! pointer arguments say what kind of memory to pass (valid, NULL, uninitialised, aliased,
//! foreign). Times can be relative to the instance's tracked time, so a recorded sequence stays
//! meaningful when it is shortened. Every length the executor declares to the FMU is backed by
//! memory of that length.

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// A real number that survives JSON: finite values are numbers, NaN and ±∞ are the strings
/// `"NaN"`, `"inf"`, `"-inf"`. Equality is bitwise (so `-0.0 != 0.0`, NaN equals NaN).
#[derive(Debug, Clone, Copy)]
pub struct R(pub f64);

impl PartialEq for R {
    fn eq(&self, other: &Self) -> bool {
        self.0.to_bits() == other.0.to_bits() || (self.0.is_nan() && other.0.is_nan())
    }
}

impl Serialize for R {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let x = self.0;
        if x.is_finite() {
            s.serialize_f64(x)
        } else if x.is_nan() {
            s.serialize_str("NaN")
        } else if x > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

impl<'de> Deserialize<'de> for R {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = R;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number or one of \"NaN\", \"inf\", \"-inf\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<R, E> {
                Ok(R(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<R, E> {
                Ok(R(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<R, E> {
                Ok(R(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<R, E> {
                match v {
                    "NaN" => Ok(R(f64::NAN)),
                    "inf" => Ok(R(f64::INFINITY)),
                    "-inf" => Ok(R(f64::NEG_INFINITY)),
                    _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// A value-reference array argument.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Refs {
    /// This array (its length is the count passed).
    List(Vec<u32>),
    /// A NULL pointer with this count.
    Null(usize),
}

impl Refs {
    /// The count passed to the FMU.
    pub fn len(&self) -> usize {
        match self {
            Refs::List(v) => v.len(),
            Refs::Null(n) => *n,
        }
    }

    /// Whether the count is zero.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The listed references (empty for a NULL array).
    pub fn list(&self) -> &[u32] {
        match self {
            Refs::List(v) => v,
            Refs::Null(_) => &[],
        }
    }
}

/// A value array the FMU reads (`fmi2SetXXX`, seeds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Vals<T> {
    /// These values; the executor pads (with zeros / NULL) or cuts to the count it passes.
    List(Vec<T>),
    /// A NULL pointer.
    Null,
}

/// An output array the FMU writes (`fmi2GetXXX`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Out {
    /// Fresh memory pre-filled with a canary (NaN / an out-of-range integer / a sentinel
    /// string) that the FMU must overwrite.
    Canary,
    /// Fresh memory left uninitialised (checked by the C helpers only).
    Uninit,
    /// A NULL pointer.
    Null,
    /// The value array overlaps the value-reference array (same address).
    AliasRefs,
}

/// An `fmi2FMUstate` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StateRef {
    /// NULL.
    Null,
    /// The pointer the FMU returned for this handle id (live, or stale once freed).
    Handle(u32),
    /// A pointer into host memory filled with this byte: never an FMU state.
    Foreign(u8),
}

/// An `fmi2FMUstate*` argument (in/out).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Slot {
    /// The `fmi2FMUstate*` itself is NULL.
    NullPtr,
    /// Points to NULL: a new state, recorded under this handle id.
    Fresh(u32),
    /// Points to this existing value.
    Existing(StateRef),
}

/// The buffer of `fmi2SerializeFMUstate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SizeArg {
    /// The size the FMU reports (`fmi2SerializedFMUstateSize`, asked just before).
    Exact,
    /// That size minus this many bytes (a buffer too small; at least 0).
    Less(u32),
    /// That size plus this many bytes.
    More(u32),
    /// A NULL buffer declared to be this long.
    NullPtr(u32),
}

/// A change applied to a saved serialization before it is deserialized.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mutation {
    /// Unchanged.
    None,
    /// The last `n` bytes dropped.
    Truncate(u32),
    /// `n` zero bytes appended.
    Extend(u32),
    /// One bit flipped (byte index modulo the length).
    Flip {
        /// Byte index (modulo the length).
        at: u32,
        /// Bit 0–7.
        bit: u8,
    },
}

/// The byte source of `fmi2DeSerializeFMUstate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Blob {
    /// A serialization saved by an earlier `fmi2SerializeFMUstate` under this blob id.
    Saved {
        /// The blob id.
        blob: u32,
        /// What to change first.
        mutation: Mutation,
    },
    /// `len` pseudo-random bytes from `seed`.
    Garbage {
        /// Length.
        len: u32,
        /// Seed of the bytes.
        seed: u64,
    },
    /// A NULL pointer declared to be this long.
    NullPtr(u32),
}

/// `fmuGUID` of `fmi2Instantiate`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Guid {
    /// The GUID of the model description.
    Correct,
    /// NULL.
    Null,
    /// This text.
    Text(String),
}

/// `fmuResourceLocation` of `fmi2Instantiate`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Resources {
    /// `file://` URI of the unpacked archive's `resources/`.
    Unpacked,
    /// NULL.
    Null,
    /// This text.
    Text(String),
}

/// The `fmi2CallbackFunctions` of `fmi2Instantiate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Callbacks {
    /// Pass a NULL `functions` pointer.
    pub null_struct: bool,
    /// Provide the logger.
    pub logger: bool,
    /// Provide `allocateMemory` / `freeMemory`.
    pub memory: bool,
    /// Provide `stepFinished`.
    pub step_finished: bool,
}

impl Callbacks {
    /// Everything provided.
    pub const FULL: Callbacks = Callbacks {
        null_struct: false,
        logger: true,
        memory: true,
        step_finished: true,
    };
}

/// `currentCommunicationPoint` of `fmi2DoStep`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TimeArg {
    /// The instance's tracked time.
    Current,
    /// The tracked time plus this (a skipped or repeated communication point).
    Shift(R),
    /// This value.
    Abs(R),
}

/// `communicationStepSize` of `fmi2DoStep`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum StepArg {
    /// This value.
    Abs(R),
    /// Up to the tracked stop time plus this (0: exactly to it; > 0: past it). Falls back to
    /// `1e-3` when no stop time is defined.
    ToStop(R),
}

/// The memory layout of `fmi2GetDirectionalDerivative`'s value arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DdLayout {
    /// `dvKnown` and `dvUnknown` are separate buffers.
    Separate,
    /// They are the same buffer (as long as the longer of the two).
    Aliased,
    /// `dvUnknown` is NULL.
    NullOut,
}

/// A call the logger makes back into the same instance while the FMU is logging.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ReCall {
    /// `fmi2GetReal` of one variable.
    GetReal {
        /// Its value reference.
        vr: u32,
    },
    /// `fmi2SetReal` of one variable.
    SetReal {
        /// Its value reference.
        vr: u32,
        /// The value.
        value: R,
    },
    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`.
    GetRealStatus,
}

/// One FMI call with its arguments. `inst` is an instance slot; `None` passes a NULL
/// `fmi2Component`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "fn", deny_unknown_fields)]
#[allow(missing_docs)] // the fields are the C arguments of the function named by the variant
pub enum Call {
    /// `fmi2GetTypesPlatform`.
    #[serde(rename = "fmi2GetTypesPlatform")]
    GetTypesPlatform,
    /// `fmi2GetVersion`.
    #[serde(rename = "fmi2GetVersion")]
    GetVersion,
    /// `fmi2Instantiate` into an empty slot.
    #[serde(rename = "fmi2Instantiate")]
    Instantiate {
        slot: u8,
        name: Option<String>,
        fmu_type: u32,
        guid: Guid,
        resources: Resources,
        callbacks: Callbacks,
        visible: bool,
        logging_on: bool,
    },
    /// `fmi2FreeInstance`.
    #[serde(rename = "fmi2FreeInstance")]
    FreeInstance { inst: Option<u8> },
    /// `fmi2SetDebugLogging`.
    #[serde(rename = "fmi2SetDebugLogging")]
    SetDebugLogging {
        inst: Option<u8>,
        logging_on: i32,
        categories: Vec<Option<String>>,
        null_array: bool,
    },
    /// `fmi2SetupExperiment`.
    #[serde(rename = "fmi2SetupExperiment")]
    SetupExperiment {
        inst: Option<u8>,
        tolerance_defined: i32,
        tolerance: R,
        start: R,
        stop_defined: i32,
        stop: R,
    },
    /// `fmi2EnterInitializationMode`.
    #[serde(rename = "fmi2EnterInitializationMode")]
    EnterInitializationMode { inst: Option<u8> },
    /// `fmi2ExitInitializationMode`.
    #[serde(rename = "fmi2ExitInitializationMode")]
    ExitInitializationMode { inst: Option<u8> },
    /// `fmi2Terminate`.
    #[serde(rename = "fmi2Terminate")]
    Terminate { inst: Option<u8> },
    /// `fmi2Reset`.
    #[serde(rename = "fmi2Reset")]
    Reset { inst: Option<u8> },
    /// `fmi2GetReal`.
    #[serde(rename = "fmi2GetReal")]
    GetReal {
        inst: Option<u8>,
        vrs: Refs,
        out: Out,
    },
    /// `fmi2GetInteger`.
    #[serde(rename = "fmi2GetInteger")]
    GetInteger {
        inst: Option<u8>,
        vrs: Refs,
        out: Out,
    },
    /// `fmi2GetBoolean`.
    #[serde(rename = "fmi2GetBoolean")]
    GetBoolean {
        inst: Option<u8>,
        vrs: Refs,
        out: Out,
    },
    /// `fmi2GetString` (`Out::Uninit` is treated as `Out::Canary`: the host reads the
    /// returned pointers).
    #[serde(rename = "fmi2GetString")]
    GetString {
        inst: Option<u8>,
        vrs: Refs,
        out: Out,
    },
    /// `fmi2SetReal`.
    #[serde(rename = "fmi2SetReal")]
    SetReal {
        inst: Option<u8>,
        vrs: Refs,
        values: Vals<R>,
    },
    /// `fmi2SetInteger`.
    #[serde(rename = "fmi2SetInteger")]
    SetInteger {
        inst: Option<u8>,
        vrs: Refs,
        values: Vals<i32>,
    },
    /// `fmi2SetBoolean`.
    #[serde(rename = "fmi2SetBoolean")]
    SetBoolean {
        inst: Option<u8>,
        vrs: Refs,
        values: Vals<i32>,
    },
    /// `fmi2SetString` (a `None` element is a NULL string).
    #[serde(rename = "fmi2SetString")]
    SetString {
        inst: Option<u8>,
        vrs: Refs,
        values: Vals<Option<String>>,
    },
    /// `fmi2GetFMUstate`.
    #[serde(rename = "fmi2GetFMUstate")]
    GetFMUstate { inst: Option<u8>, target: Slot },
    /// `fmi2SetFMUstate`.
    #[serde(rename = "fmi2SetFMUstate")]
    SetFMUstate { inst: Option<u8>, state: StateRef },
    /// `fmi2FreeFMUstate`.
    #[serde(rename = "fmi2FreeFMUstate")]
    FreeFMUstate { inst: Option<u8>, target: Slot },
    /// `fmi2SerializedFMUstateSize`.
    #[serde(rename = "fmi2SerializedFMUstateSize")]
    SerializedFMUstateSize {
        inst: Option<u8>,
        state: StateRef,
        null_size: bool,
    },
    /// `fmi2SerializeFMUstate`; a successful result is saved under blob id `blob`.
    #[serde(rename = "fmi2SerializeFMUstate")]
    SerializeFMUstate {
        inst: Option<u8>,
        state: StateRef,
        blob: u32,
        size: SizeArg,
    },
    /// `fmi2DeSerializeFMUstate`.
    #[serde(rename = "fmi2DeSerializeFMUstate")]
    DeSerializeFMUstate {
        inst: Option<u8>,
        source: Blob,
        target: Slot,
    },
    /// `fmi2GetDirectionalDerivative`.
    #[serde(rename = "fmi2GetDirectionalDerivative")]
    GetDirectionalDerivative {
        inst: Option<u8>,
        unknowns: Refs,
        knowns: Refs,
        seeds: Vals<R>,
        layout: DdLayout,
    },
    /// `fmi2SetRealInputDerivatives`.
    #[serde(rename = "fmi2SetRealInputDerivatives")]
    SetRealInputDerivatives {
        inst: Option<u8>,
        vrs: Refs,
        orders: Vals<i32>,
        values: Vals<R>,
    },
    /// `fmi2GetRealOutputDerivatives`.
    #[serde(rename = "fmi2GetRealOutputDerivatives")]
    GetRealOutputDerivatives {
        inst: Option<u8>,
        vrs: Refs,
        orders: Vals<i32>,
        out: Out,
    },
    /// `fmi2DoStep`.
    #[serde(rename = "fmi2DoStep")]
    DoStep {
        inst: Option<u8>,
        t: TimeArg,
        h: StepArg,
        no_set_prior: i32,
    },
    /// `fmi2CancelStep`.
    #[serde(rename = "fmi2CancelStep")]
    CancelStep { inst: Option<u8> },
    /// `fmi2GetStatus`.
    #[serde(rename = "fmi2GetStatus")]
    GetStatus {
        inst: Option<u8>,
        kind: u32,
        null_value: bool,
    },
    /// `fmi2GetRealStatus`.
    #[serde(rename = "fmi2GetRealStatus")]
    GetRealStatus {
        inst: Option<u8>,
        kind: u32,
        null_value: bool,
    },
    /// `fmi2GetIntegerStatus`.
    #[serde(rename = "fmi2GetIntegerStatus")]
    GetIntegerStatus {
        inst: Option<u8>,
        kind: u32,
        null_value: bool,
    },
    /// `fmi2GetBooleanStatus`.
    #[serde(rename = "fmi2GetBooleanStatus")]
    GetBooleanStatus {
        inst: Option<u8>,
        kind: u32,
        null_value: bool,
    },
    /// `fmi2GetStringStatus`.
    #[serde(rename = "fmi2GetStringStatus")]
    GetStringStatus {
        inst: Option<u8>,
        kind: u32,
        null_value: bool,
    },
}

impl Call {
    /// The FMI function called.
    pub fn func(&self) -> crate::oracle::Func {
        use crate::oracle::Func as F;
        match self {
            Call::GetTypesPlatform => F::GetTypesPlatform,
            Call::GetVersion => F::GetVersion,
            Call::Instantiate { .. } => F::Instantiate,
            Call::FreeInstance { .. } => F::FreeInstance,
            Call::SetDebugLogging { .. } => F::SetDebugLogging,
            Call::SetupExperiment { .. } => F::SetupExperiment,
            Call::EnterInitializationMode { .. } => F::EnterInitializationMode,
            Call::ExitInitializationMode { .. } => F::ExitInitializationMode,
            Call::Terminate { .. } => F::Terminate,
            Call::Reset { .. } => F::Reset,
            Call::GetReal { .. } => F::GetReal,
            Call::GetInteger { .. } => F::GetInteger,
            Call::GetBoolean { .. } => F::GetBoolean,
            Call::GetString { .. } => F::GetString,
            Call::SetReal { .. } => F::SetReal,
            Call::SetInteger { .. } => F::SetInteger,
            Call::SetBoolean { .. } => F::SetBoolean,
            Call::SetString { .. } => F::SetString,
            Call::GetFMUstate { .. } => F::GetFMUstate,
            Call::SetFMUstate { .. } => F::SetFMUstate,
            Call::FreeFMUstate { .. } => F::FreeFMUstate,
            Call::SerializedFMUstateSize { .. } => F::SerializedFMUstateSize,
            Call::SerializeFMUstate { .. } => F::SerializeFMUstate,
            Call::DeSerializeFMUstate { .. } => F::DeSerializeFMUstate,
            Call::GetDirectionalDerivative { .. } => F::GetDirectionalDerivative,
            Call::SetRealInputDerivatives { .. } => F::SetRealInputDerivatives,
            Call::GetRealOutputDerivatives { .. } => F::GetRealOutputDerivatives,
            Call::DoStep { .. } => F::DoStep,
            Call::CancelStep { .. } => F::CancelStep,
            Call::GetStatus { .. } => F::GetStatus,
            Call::GetRealStatus { .. } => F::GetRealStatus,
            Call::GetIntegerStatus { .. } => F::GetIntegerStatus,
            Call::GetBooleanStatus { .. } => F::GetBooleanStatus,
            Call::GetStringStatus { .. } => F::GetStringStatus,
        }
    }

    /// The instance slot the call addresses (`Some(None)`: a NULL component; `None`: the
    /// function takes no instance).
    pub fn inst(&self) -> Option<Option<u8>> {
        match self {
            Call::GetTypesPlatform | Call::GetVersion | Call::Instantiate { .. } => None,
            Call::FreeInstance { inst }
            | Call::SetDebugLogging { inst, .. }
            | Call::SetupExperiment { inst, .. }
            | Call::EnterInitializationMode { inst }
            | Call::ExitInitializationMode { inst }
            | Call::Terminate { inst }
            | Call::Reset { inst }
            | Call::GetReal { inst, .. }
            | Call::GetInteger { inst, .. }
            | Call::GetBoolean { inst, .. }
            | Call::GetString { inst, .. }
            | Call::SetReal { inst, .. }
            | Call::SetInteger { inst, .. }
            | Call::SetBoolean { inst, .. }
            | Call::SetString { inst, .. }
            | Call::GetFMUstate { inst, .. }
            | Call::SetFMUstate { inst, .. }
            | Call::FreeFMUstate { inst, .. }
            | Call::SerializedFMUstateSize { inst, .. }
            | Call::SerializeFMUstate { inst, .. }
            | Call::DeSerializeFMUstate { inst, .. }
            | Call::GetDirectionalDerivative { inst, .. }
            | Call::SetRealInputDerivatives { inst, .. }
            | Call::GetRealOutputDerivatives { inst, .. }
            | Call::DoStep { inst, .. }
            | Call::CancelStep { inst }
            | Call::GetStatus { inst, .. }
            | Call::GetRealStatus { inst, .. }
            | Call::GetIntegerStatus { inst, .. }
            | Call::GetBooleanStatus { inst, .. }
            | Call::GetStringStatus { inst, .. } => Some(*inst),
        }
    }
}

/// A call plus, optionally, a call the logger makes back into the same instance the first
/// time the FMU logs during the call.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Action {
    /// The call.
    pub call: Call,
    /// The re-entrant call, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reenter: Option<ReCall>,
}

impl Action {
    /// An action without re-entry.
    pub fn new(call: Call) -> Self {
        Self {
            call,
            reenter: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn special_reals_survive_a_json_round_trip() {
        for x in [
            0.00007426701309239288,
            1.0025338544645874,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -0.0,
            5e-324,
            f64::MAX,
            1e300,
            0.1,
        ] {
            let text = serde_json::to_string(&R(x)).unwrap();
            let back: R = serde_json::from_str(&text).unwrap();
            assert_eq!(back, R(x), "{x:e} via {text}");
            if !x.is_nan() {
                assert_eq!(back.0.to_bits(), x.to_bits(), "{text}");
            }
        }
        assert!(serde_json::from_str::<R>("\"nan\"").is_err());
    }

    #[test]
    fn actions_round_trip_and_unknown_fields_are_rejected() {
        let a = Action {
            call: Call::DoStep {
                inst: Some(2),
                t: TimeArg::Shift(R(-1e-3)),
                h: StepArg::ToStop(R(0.5)),
                no_set_prior: 0,
            },
            reenter: Some(ReCall::SetReal {
                vr: 3,
                value: R(f64::NAN),
            }),
        };
        let line = serde_json::to_string(&a).unwrap();
        assert!(line.contains("\"fn\":\"fmi2DoStep\""), "{line}");
        assert_eq!(serde_json::from_str::<Action>(&line).unwrap(), a);
        let bad = line.replace("\"no_set_prior\"", "\"no_set_prior_typo\"");
        assert!(serde_json::from_str::<Action>(&bad).is_err(), "{bad}");
        let null_inst = Action::new(Call::Reset { inst: None });
        let line = serde_json::to_string(&null_inst).unwrap();
        assert_eq!(line, r#"{"call":{"fn":"fmi2Reset","inst":null}}"#);
    }

    #[test]
    fn every_function_has_a_call_variant_named_after_it() {
        // The variant's serde tag is the C name, so a replay file reads like a C trace.
        let calls = [
            Call::GetTypesPlatform,
            Call::CancelStep { inst: Some(0) },
            Call::GetStringStatus {
                inst: None,
                kind: 0,
                null_value: false,
            },
        ];
        for c in calls {
            let v: serde_json::Value = serde_json::to_value(&c).unwrap();
            assert_eq!(v["fn"], c.func().name());
        }
    }
}
