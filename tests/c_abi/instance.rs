//! One instance of a model driven through the C functions of `fmi2-export`
//! (`fmi2_export::abi`), in this process: what the exported `fmi2…` symbols of each FMU
//! binary forward to, one line each (`export_fmu!`). Calling them directly lets one test
//! binary hold every model (the exported symbols of two FMU crates would clash at link time)
//! and lets a counting allocator see everything a call allocates.

use fmi2_export::abi;
use fmi2_export::sys::*;
use fmi2_import::logging::{LogSink, logger};
use modeldesc::Start;
use std::ffi::{CStr, CString};
use std::marker::PhantomData;
use std::sync::Arc;

/// A live instance of `M` with a logger recording its messages; freed on drop.
pub struct CInstance<M: fmi2_export::Model> {
    /// The component handle.
    pub c: fmi2Component,
    sink: Arc<LogSink>,
    _functions: Box<fmi2CallbackFunctions>,
    _model: PhantomData<M>,
}

/// The model's description.
pub fn description<M: fmi2_export::Model>() -> &'static modeldesc::ModelDescription {
    M::description()
}

/// The value reference of `name` in `M`'s description.
pub fn vr<M: fmi2_export::Model>(name: &str) -> u32 {
    M::description()
        .by_name(name)
        .unwrap_or_else(|| {
            panic!(
                "{}: no variable {name}",
                M::description().model_identifier()
            )
        })
        .value_reference
}

/// The value references of `M`'s variables of `causality`, in description order.
pub fn vrs_of<M: fmi2_export::Model>(causality: modeldesc::Causality) -> Vec<u32> {
    M::description()
        .variables()
        .iter()
        .filter(|v| v.causality == causality)
        .map(|v| v.value_reference)
        .collect()
}

impl<M: fmi2_export::Model> CInstance<M> {
    /// `fmi2Instantiate` (co-simulation, the model's GUID, `name`); panics if refused.
    pub fn instantiate(name: &CStr) -> Self {
        let sink = LogSink::new();
        let functions = Box::new(fmi2CallbackFunctions {
            logger: logger(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: sink.environment(),
        });
        let guid = CString::new(M::description().guid()).unwrap();
        // SAFETY: valid NUL-terminated strings; the callbacks are boxed in the instance, so
        // they outlive the component.
        let c = unsafe {
            abi::instantiate::<M>(
                name.as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &*functions,
                fmi2False,
                fmi2False,
            )
        };
        assert!(
            !c.is_null(),
            "fmi2Instantiate refused: {}",
            Self::text(&sink)
        );
        Self {
            c,
            sink,
            _functions: functions,
            _model: PhantomData,
        }
    }

    /// Instantiated, set up at t = 0 and initialized with `starts` set in initialization
    /// mode (Reals with fmi2SetReal, Integers and Enumerations with fmi2SetInteger).
    pub fn initialized(starts: &[(String, Start)]) -> Self {
        let i = Self::instantiate(c"c-abi");
        assert_eq!(i.setup_experiment(None), fmi2OK, "{}", i.log());
        assert_eq!(i.enter_initialization_mode(), fmi2OK, "{}", i.log());
        for (name, start) in starts {
            let r = [vr::<M>(name)];
            let status = match start {
                Start::Real(v) => i.set_real(&r, &[*v]),
                Start::Integer(v) | Start::Enumeration(v) => i.set_integer(&r, &[*v]),
                other => panic!("{name}: unexpected start {other:?}"),
            };
            assert_eq!(status, fmi2OK, "setting {name}: {}", i.log());
        }
        assert_eq!(i.exit_initialization_mode(), fmi2OK, "{}", i.log());
        i
    }

    fn text(sink: &LogSink) -> String {
        sink.messages()
            .iter()
            .map(|m| m.message.clone())
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// Every message logged so far, one per line.
    pub fn log(&self) -> String {
        Self::text(&self.sink)
    }

    /// `fmi2SetupExperiment` from t = 0, with a stop time if given.
    pub fn setup_experiment(&self, stop: Option<f64>) -> fmi2Status {
        // SAFETY: live instance.
        unsafe {
            abi::setup_experiment::<M>(
                self.c,
                fmi2False,
                0.0,
                0.0,
                fmi2Boolean::from(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        }
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&self) -> fmi2Status {
        // SAFETY: live instance.
        unsafe { abi::enter_initialization_mode::<M>(self.c) }
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&self) -> fmi2Status {
        // SAFETY: live instance.
        unsafe { abi::exit_initialization_mode::<M>(self.c) }
    }

    /// `fmi2SetReal`.
    pub fn set_real(&self, vrs: &[u32], values: &[f64]) -> fmi2Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: live instance; both arrays hold `vrs.len()` elements.
        unsafe { abi::set_real::<M>(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    /// `fmi2GetReal`.
    pub fn get_real(&self, vrs: &[u32], out: &mut [f64]) -> fmi2Status {
        assert_eq!(vrs.len(), out.len());
        // SAFETY: live instance; both arrays hold `vrs.len()` elements.
        unsafe { abi::get_real::<M>(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) }
    }

    /// `fmi2SetInteger`.
    pub fn set_integer(&self, vrs: &[u32], values: &[i32]) -> fmi2Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: live instance; both arrays hold `vrs.len()` elements.
        unsafe { abi::set_integer::<M>(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    /// `fmi2GetInteger`.
    pub fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> fmi2Status {
        assert_eq!(vrs.len(), out.len());
        // SAFETY: live instance; both arrays hold `vrs.len()` elements.
        unsafe { abi::get_integer::<M>(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) }
    }

    /// `fmi2SetBoolean`.
    pub fn set_boolean(&self, vrs: &[u32], values: &[fmi2Boolean]) -> fmi2Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: live instance; both arrays hold `vrs.len()` elements.
        unsafe { abi::set_boolean::<M>(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    /// `fmi2GetBoolean`.
    pub fn get_boolean(&self, vrs: &[u32], out: &mut [fmi2Boolean]) -> fmi2Status {
        assert_eq!(vrs.len(), out.len());
        // SAFETY: live instance; both arrays hold `vrs.len()` elements.
        unsafe { abi::get_boolean::<M>(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) }
    }

    /// `fmi2DoStep` from `t` over `h` (`noSetFMUStatePriorToCurrentPoint` true).
    pub fn do_step(&self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: live instance.
        unsafe { abi::do_step::<M>(self.c, t, h, fmi2True) }
    }

    /// `fmi2GetDirectionalDerivative` of `unknowns` along `seed` on `knowns`.
    pub fn directional_derivative(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        out: &mut [f64],
    ) -> fmi2Status {
        assert_eq!((knowns.len(), unknowns.len()), (seed.len(), out.len()));
        // SAFETY: live instance; every array holds the number of elements passed with it.
        unsafe {
            abi::get_directional_derivative::<M>(
                self.c,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                seed.as_ptr(),
                out.as_mut_ptr(),
            )
        }
    }

    /// `fmi2GetRealStatus`.
    pub fn real_status(&self, kind: fmi2StatusKind, out: &mut f64) -> fmi2Status {
        // SAFETY: live instance; `out` is writable.
        unsafe { abi::get_real_status::<M>(self.c, kind, out) }
    }

    /// `fmi2GetFMUstate` into `state` (null: a new one).
    pub fn get_fmu_state(&self, state: &mut fmi2FMUstate) -> fmi2Status {
        // SAFETY: live instance; `state` is writable and null or a state of this instance.
        unsafe { abi::get_fmu_state::<M>(self.c, state) }
    }

    /// `fmi2SetFMUstate`.
    pub fn set_fmu_state(&self, state: fmi2FMUstate) -> fmi2Status {
        // SAFETY: live instance; the layer checks that `state` is one of its own.
        unsafe { abi::set_fmu_state::<M>(self.c, state) }
    }

    /// `fmi2FreeFMUstate`.
    pub fn free_fmu_state(&self, state: &mut fmi2FMUstate) -> fmi2Status {
        // SAFETY: live instance; `state` is writable.
        unsafe { abi::free_fmu_state::<M>(self.c, state) }
    }

    /// `fmi2SerializedFMUstateSize`.
    pub fn serialized_fmu_state_size(&self, state: fmi2FMUstate, size: &mut usize) -> fmi2Status {
        // SAFETY: live instance; `size` is writable.
        unsafe { abi::serialized_fmu_state_size::<M>(self.c, state, size) }
    }

    /// `fmi2DeSerializeFMUstate` with a NULL buffer said to hold `size` bytes.
    pub fn deserialize_null_fmu_state(&self, size: usize, state: &mut fmi2FMUstate) -> fmi2Status {
        // SAFETY: live instance; the NULL buffer is the case under test (the layer must
        // refuse it without reading), `state` is writable.
        unsafe { abi::deserialize_fmu_state::<M>(self.c, std::ptr::null(), size, state) }
    }
}

impl<M: fmi2_export::Model> Drop for CInstance<M> {
    fn drop(&mut self) {
        // SAFETY: the instance is live and freed once, here.
        unsafe { abi::free_instance::<M>(self.c) };
        self.sink.unregister();
    }
}
