//! [`export_fmu!`](crate::export_fmu): the 34 exported symbols of one FMU binary.

/// Exports the 34 FMI 2.0 common and co-simulation functions of the model type `$model`
/// (a [`Model`](crate::Model)) as `#[no_mangle] extern "C"` symbols, each checked at compile
/// time against its `fmi2-sys` `…TYPE` typedef and forwarding to [`crate::abi`].
///
/// Invoke it once, in a crate of its own (a thin `cdylib`): the symbols are global, so two
/// exports linked into one binary would clash, while any number of model crates (rlibs)
/// can be linked together.
///
/// ```ignore
/// fmi2_export::export_fmu!(my_model::MyModel);
/// ```
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {
        /// `fmi2GetTypesPlatform`: `"default"`.
        #[unsafe(no_mangle)]
        pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
            $crate::abi::get_types_platform()
        }
        const _: $crate::sys::fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);

        /// `fmi2GetVersion`: `"2.0"`.
        #[unsafe(no_mangle)]
        pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
            $crate::abi::get_version()
        }
        const _: $crate::sys::fmi2GetVersionTYPE = Some(fmi2GetVersion);

        /// `fmi2SetDebugLogging`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::set_debug_logging`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2SetDebugLogging(
            c: $crate::sys::fmi2Component,
            logging_on: $crate::sys::fmi2Boolean,
            n: usize,
            categories: *const $crate::sys::fmi2String,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::set_debug_logging::<$model>(c, logging_on, n, categories) }
        }
        const _: $crate::sys::fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);

        /// `fmi2Instantiate`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::instantiate`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2Instantiate(
            instance_name: $crate::sys::fmi2String,
            fmu_type: $crate::sys::fmi2Type,
            fmu_guid: $crate::sys::fmi2String,
            resource_location: $crate::sys::fmi2String,
            functions: *const $crate::sys::fmi2CallbackFunctions,
            visible: $crate::sys::fmi2Boolean,
            logging_on: $crate::sys::fmi2Boolean,
        ) -> $crate::sys::fmi2Component {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe {
                $crate::abi::instantiate::<$model>(
                    instance_name,
                    fmu_type,
                    fmu_guid,
                    resource_location,
                    functions,
                    visible,
                    logging_on,
                )
            }
        }
        const _: $crate::sys::fmi2InstantiateTYPE = Some(fmi2Instantiate);

        /// `fmi2FreeInstance`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::free_instance`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2FreeInstance(c: $crate::sys::fmi2Component) {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::free_instance::<$model>(c) }
        }
        const _: $crate::sys::fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);

        /// `fmi2SetupExperiment`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::setup_experiment`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2SetupExperiment(
            c: $crate::sys::fmi2Component,
            tolerance_defined: $crate::sys::fmi2Boolean,
            tolerance: $crate::sys::fmi2Real,
            start_time: $crate::sys::fmi2Real,
            stop_time_defined: $crate::sys::fmi2Boolean,
            stop_time: $crate::sys::fmi2Real,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe {
                $crate::abi::setup_experiment::<$model>(
                    c,
                    tolerance_defined,
                    tolerance,
                    start_time,
                    stop_time_defined,
                    stop_time,
                )
            }
        }
        const _: $crate::sys::fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);

        $crate::__export_plain!(
            $model,
            fmi2EnterInitializationMode,
            fmi2EnterInitializationModeTYPE,
            enter_initialization_mode
        );
        $crate::__export_plain!(
            $model,
            fmi2ExitInitializationMode,
            fmi2ExitInitializationModeTYPE,
            exit_initialization_mode
        );
        $crate::__export_plain!($model, fmi2Terminate, fmi2TerminateTYPE, terminate);
        $crate::__export_plain!($model, fmi2Reset, fmi2ResetTYPE, reset);
        $crate::__export_plain!($model, fmi2CancelStep, fmi2CancelStepTYPE, cancel_step);

        $crate::__export_values!(
            $model,
            fmi2GetReal,
            fmi2GetRealTYPE,
            get_real,
            *mut $crate::sys::fmi2Real
        );
        $crate::__export_values!(
            $model,
            fmi2GetInteger,
            fmi2GetIntegerTYPE,
            get_integer,
            *mut $crate::sys::fmi2Integer
        );
        $crate::__export_values!(
            $model,
            fmi2GetBoolean,
            fmi2GetBooleanTYPE,
            get_boolean,
            *mut $crate::sys::fmi2Boolean
        );
        $crate::__export_values!(
            $model,
            fmi2GetString,
            fmi2GetStringTYPE,
            get_string,
            *mut $crate::sys::fmi2String
        );
        $crate::__export_values!(
            $model,
            fmi2SetReal,
            fmi2SetRealTYPE,
            set_real,
            *const $crate::sys::fmi2Real
        );
        $crate::__export_values!(
            $model,
            fmi2SetInteger,
            fmi2SetIntegerTYPE,
            set_integer,
            *const $crate::sys::fmi2Integer
        );
        $crate::__export_values!(
            $model,
            fmi2SetBoolean,
            fmi2SetBooleanTYPE,
            set_boolean,
            *const $crate::sys::fmi2Boolean
        );
        $crate::__export_values!(
            $model,
            fmi2SetString,
            fmi2SetStringTYPE,
            set_string,
            *const $crate::sys::fmi2String
        );

        /// `fmi2GetFMUstate`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::get_fmu_state`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2GetFMUstate(
            c: $crate::sys::fmi2Component,
            state: *mut $crate::sys::fmi2FMUstate,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::get_fmu_state::<$model>(c, state) }
        }
        const _: $crate::sys::fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);

        /// `fmi2SetFMUstate`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::set_fmu_state`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2SetFMUstate(
            c: $crate::sys::fmi2Component,
            state: $crate::sys::fmi2FMUstate,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::set_fmu_state::<$model>(c, state) }
        }
        const _: $crate::sys::fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);

        /// `fmi2FreeFMUstate`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::free_fmu_state`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2FreeFMUstate(
            c: $crate::sys::fmi2Component,
            state: *mut $crate::sys::fmi2FMUstate,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::free_fmu_state::<$model>(c, state) }
        }
        const _: $crate::sys::fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);

        /// `fmi2SerializedFMUstateSize`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::serialized_fmu_state_size`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
            c: $crate::sys::fmi2Component,
            state: $crate::sys::fmi2FMUstate,
            size: *mut usize,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::serialized_fmu_state_size::<$model>(c, state, size) }
        }
        const _: $crate::sys::fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);

        /// `fmi2SerializeFMUstate`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::serialize_fmu_state`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2SerializeFMUstate(
            c: $crate::sys::fmi2Component,
            state: $crate::sys::fmi2FMUstate,
            serialized: *mut $crate::sys::fmi2Byte,
            size: usize,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::serialize_fmu_state::<$model>(c, state, serialized, size) }
        }
        const _: $crate::sys::fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);

        /// `fmi2DeSerializeFMUstate`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::deserialize_fmu_state`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
            c: $crate::sys::fmi2Component,
            serialized: *const $crate::sys::fmi2Byte,
            size: usize,
            state: *mut $crate::sys::fmi2FMUstate,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::deserialize_fmu_state::<$model>(c, serialized, size, state) }
        }
        const _: $crate::sys::fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);

        /// `fmi2GetDirectionalDerivative`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::get_directional_derivative`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
            c: $crate::sys::fmi2Component,
            v_unknown: *const $crate::sys::fmi2ValueReference,
            n_unknown: usize,
            v_known: *const $crate::sys::fmi2ValueReference,
            n_known: usize,
            dv_known: *const $crate::sys::fmi2Real,
            dv_unknown: *mut $crate::sys::fmi2Real,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe {
                $crate::abi::get_directional_derivative::<$model>(
                    c, v_unknown, n_unknown, v_known, n_known, dv_known, dv_unknown,
                )
            }
        }
        const _: $crate::sys::fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);

        /// `fmi2SetRealInputDerivatives`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::set_real_input_derivatives`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
            c: $crate::sys::fmi2Component,
            vr: *const $crate::sys::fmi2ValueReference,
            nvr: usize,
            order: *const $crate::sys::fmi2Integer,
            value: *const $crate::sys::fmi2Real,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::set_real_input_derivatives::<$model>(c, vr, nvr, order, value) }
        }
        const _: $crate::sys::fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);

        /// `fmi2GetRealOutputDerivatives`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::get_real_output_derivatives`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
            c: $crate::sys::fmi2Component,
            vr: *const $crate::sys::fmi2ValueReference,
            nvr: usize,
            order: *const $crate::sys::fmi2Integer,
            value: *mut $crate::sys::fmi2Real,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::get_real_output_derivatives::<$model>(c, vr, nvr, order, value) }
        }
        const _: $crate::sys::fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);

        /// `fmi2DoStep`.
        ///
        /// # Safety
        /// See [`fmi2_export::abi::do_step`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi2DoStep(
            c: $crate::sys::fmi2Component,
            current_communication_point: $crate::sys::fmi2Real,
            communication_step_size: $crate::sys::fmi2Real,
            no_set_fmu_state_prior: $crate::sys::fmi2Boolean,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe {
                $crate::abi::do_step::<$model>(
                    c,
                    current_communication_point,
                    communication_step_size,
                    no_set_fmu_state_prior,
                )
            }
        }
        const _: $crate::sys::fmi2DoStepTYPE = Some(fmi2DoStep);

        $crate::__export_status!(
            $model,
            fmi2GetStatus,
            fmi2GetStatusTYPE,
            get_status,
            $crate::sys::fmi2Status
        );
        $crate::__export_status!(
            $model,
            fmi2GetRealStatus,
            fmi2GetRealStatusTYPE,
            get_real_status,
            $crate::sys::fmi2Real
        );
        $crate::__export_status!(
            $model,
            fmi2GetIntegerStatus,
            fmi2GetIntegerStatusTYPE,
            get_integer_status,
            $crate::sys::fmi2Integer
        );
        $crate::__export_status!(
            $model,
            fmi2GetBooleanStatus,
            fmi2GetBooleanStatusTYPE,
            get_boolean_status,
            $crate::sys::fmi2Boolean
        );
        $crate::__export_status!(
            $model,
            fmi2GetStringStatus,
            fmi2GetStringStatusTYPE,
            get_string_status,
            $crate::sys::fmi2String
        );
    };
}

/// `fn(c) -> fmi2Status` functions of [`export_fmu!`](crate::export_fmu).
#[doc(hidden)]
#[macro_export]
macro_rules! __export_plain {
    ($model:ty, $name:ident, $ty:ident, $abi:ident) => {
        #[doc = concat!("`", stringify!($name), "`.")]
        ///
        /// # Safety
        /// `c` is null or a live instance of this FMU.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(c: $crate::sys::fmi2Component) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::$abi::<$model>(c) }
        }
        const _: $crate::sys::$ty = Some($name);
    };
}

/// The typed value accessors of [`export_fmu!`](crate::export_fmu).
#[doc(hidden)]
#[macro_export]
macro_rules! __export_values {
    ($model:ty, $name:ident, $ty:ident, $abi:ident, $values:ty) => {
        #[doc = concat!("`", stringify!($name), "`.")]
        ///
        /// # Safety
        /// `c` is null or a live instance of this FMU; `vr` and `value` point to `nvr` elements.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: $crate::sys::fmi2Component,
            vr: *const $crate::sys::fmi2ValueReference,
            nvr: usize,
            value: $values,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::$abi::<$model>(c, vr, nvr, value) }
        }
        const _: $crate::sys::$ty = Some($name);
    };
}

/// The status inquiries of [`export_fmu!`](crate::export_fmu).
#[doc(hidden)]
#[macro_export]
macro_rules! __export_status {
    ($model:ty, $name:ident, $ty:ident, $abi:ident, $value:ty) => {
        #[doc = concat!("`", stringify!($name), "`.")]
        ///
        /// # Safety
        /// `c` is null or a live instance of this FMU; `value` is writable.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: $crate::sys::fmi2Component,
            kind: $crate::sys::fmi2StatusKind,
            value: *mut $value,
        ) -> $crate::sys::fmi2Status {
            // SAFETY: the caller's contract is the forwarded function's.
            unsafe { $crate::abi::$abi::<$model>(c, kind, value) }
        }
        const _: $crate::sys::$ty = Some($name);
    };
}
