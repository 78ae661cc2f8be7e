//! Loading the FMU's shared library and resolving every FMI 2.0 function by name.
//!
//! Each function is looked up under its standard name and stored as the `fmi2-sys`
//! `…TYPE` typedef generated from the FMI headers, so a signature mismatch between host and
//! header is a compile error. A missing symbol is an error naming it; the set of names is
//! `fmi2_sys::COSIMULATION_FUNCTIONS` (checked by a test).

use crate::error::HostError;
use fmi2_sys::*;
use std::path::Path;

macro_rules! functions {
    ($($name:ident: $ty:ident,)*) => {
        /// Every FMI 2.0 common and co-simulation function of one loaded library. Each field
        /// is `Some` (checked by [`Library::load`]).
        #[allow(non_snake_case)]
        #[derive(Debug, Clone, Copy)]
        pub struct Functions {
            $(
                #[doc = concat!("`", stringify!($name), "`.")]
                pub $name: $ty,
            )*
        }

        /// The names resolved by [`Library::load`], in declaration order.
        pub const RESOLVED: &[&str] = &[$(stringify!($name)),*];

        impl Functions {
            /// Resolves every function of `lib`, or names the first one missing.
            fn resolve(lib: &libloading::Library, path: &Path) -> Result<Self, HostError> {
                Ok(Self {
                    $(
                        $name: {
                            // SAFETY: the symbol is looked up under its FMI 2.0 name, and the
                            // standard (fmi2Functions.h) gives it exactly the signature of the
                            // typedef `$ty` it is read as; a null address becomes `None`.
                            let f = unsafe { lib.get::<$ty>(stringify!($name)) }
                                .ok()
                                .and_then(|s| *s);
                            if f.is_none() {
                                return Err(HostError::MissingFunction {
                                    path: path.display().to_string(),
                                    function: stringify!($name),
                                });
                            }
                            f
                        },
                    )*
                })
            }
        }
    };
}

functions! {
    fmi2GetTypesPlatform: fmi2GetTypesPlatformTYPE,
    fmi2GetVersion: fmi2GetVersionTYPE,
    fmi2SetDebugLogging: fmi2SetDebugLoggingTYPE,
    fmi2Instantiate: fmi2InstantiateTYPE,
    fmi2FreeInstance: fmi2FreeInstanceTYPE,
    fmi2SetupExperiment: fmi2SetupExperimentTYPE,
    fmi2EnterInitializationMode: fmi2EnterInitializationModeTYPE,
    fmi2ExitInitializationMode: fmi2ExitInitializationModeTYPE,
    fmi2Terminate: fmi2TerminateTYPE,
    fmi2Reset: fmi2ResetTYPE,
    fmi2GetReal: fmi2GetRealTYPE,
    fmi2GetInteger: fmi2GetIntegerTYPE,
    fmi2GetBoolean: fmi2GetBooleanTYPE,
    fmi2GetString: fmi2GetStringTYPE,
    fmi2SetReal: fmi2SetRealTYPE,
    fmi2SetInteger: fmi2SetIntegerTYPE,
    fmi2SetBoolean: fmi2SetBooleanTYPE,
    fmi2SetString: fmi2SetStringTYPE,
    fmi2GetFMUstate: fmi2GetFMUstateTYPE,
    fmi2SetFMUstate: fmi2SetFMUstateTYPE,
    fmi2FreeFMUstate: fmi2FreeFMUstateTYPE,
    fmi2SerializedFMUstateSize: fmi2SerializedFMUstateSizeTYPE,
    fmi2SerializeFMUstate: fmi2SerializeFMUstateTYPE,
    fmi2DeSerializeFMUstate: fmi2DeSerializeFMUstateTYPE,
    fmi2GetDirectionalDerivative: fmi2GetDirectionalDerivativeTYPE,
    fmi2SetRealInputDerivatives: fmi2SetRealInputDerivativesTYPE,
    fmi2GetRealOutputDerivatives: fmi2GetRealOutputDerivativesTYPE,
    fmi2DoStep: fmi2DoStepTYPE,
    fmi2CancelStep: fmi2CancelStepTYPE,
    fmi2GetStatus: fmi2GetStatusTYPE,
    fmi2GetRealStatus: fmi2GetRealStatusTYPE,
    fmi2GetIntegerStatus: fmi2GetIntegerStatusTYPE,
    fmi2GetBooleanStatus: fmi2GetBooleanStatusTYPE,
    fmi2GetStringStatus: fmi2GetStringStatusTYPE,
}

/// A loaded FMU library with its resolved functions. The library stays loaded as long as
/// this value (and every instance, which holds an `Arc` of it) lives.
#[derive(Debug)]
pub struct Library {
    functions: Functions,
    // Dropped last: unloading invalidates every function pointer above.
    _lib: libloading::Library,
}

/// glibc's `RTLD_NODELETE` (`<dlfcn.h>`: `0x01000`): `dlclose` keeps the library mapped.
const RTLD_NODELETE: std::ffi::c_int = 0x01000;

impl Library {
    /// `dlopen`s `path` and resolves every FMI function.
    pub fn load(path: &Path) -> Result<Self, HostError> {
        // SAFETY: loading runs the library's initialisers. An FMU binary is trusted code by
        // the FMI model (the host executes it anyway); ours has no initialisers beyond Rust's.
        let lib = unsafe { libloading::Library::new(path) }.map_err(|e| HostError::Load {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::resolved(lib, path)
    }

    /// [`Self::load`] with `RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE`: the code and data of the
    /// FMU stay mapped after the last close, so that valgrind's leak check at exit still sees
    /// memory the FMU's globals point to (as still reachable, not as lost) and can name the
    /// FMU's functions on the stacks it prints (the fuzzer's memcheck).
    pub fn load_resident(path: &Path) -> Result<Self, HostError> {
        use libloading::os::unix;
        let flags = unix::RTLD_NOW | unix::RTLD_LOCAL | RTLD_NODELETE;
        // SAFETY: as in `load`: an FMU binary is code the host executes anyway.
        let lib =
            unsafe { unix::Library::open(Some(path), flags) }.map_err(|e| HostError::Load {
                path: path.display().to_string(),
                message: e.to_string(),
            })?;
        Self::resolved(libloading::Library::from(lib), path)
    }

    fn resolved(lib: libloading::Library, path: &Path) -> Result<Self, HostError> {
        let functions = Functions::resolve(&lib, path)?;
        Ok(Self {
            functions,
            _lib: lib,
        })
    }

    /// The resolved functions.
    pub fn functions(&self) -> &Functions {
        &self.functions
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_host_resolves_exactly_the_standard_cosimulation_set() {
        let mut ours: Vec<&str> = super::RESOLVED.to_vec();
        let mut standard: Vec<&str> = fmi2_sys::COSIMULATION_FUNCTIONS.to_vec();
        ours.sort_unstable();
        standard.sort_unstable();
        assert_eq!(ours, standard);
    }
}
