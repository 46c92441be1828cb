//! `export_fmu!`: the `fmi3*` symbols of one shared library, each a thin `extern "C"` shim
//! over `fmi3::export` for the given model. Every function of fmi3Functions.h is exported (FMI
//! masters such as FMPy bind them all); those of interfaces this FMU does not declare answer
//! `fmi3Error` with a log message.

/// Emits every FMI 3.0 entry point for `$model` (a type implementing `fmu::fmi3::Model`).
/// Invoke once, at the root of a `cdylib` crate.
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {
        // The C ABI needs `#[no_mangle] extern "C"` functions over raw pointers; each is one
        // call into `fmu::fmi3::export`, whose functions state and check the FMI contract.
        #[allow(unsafe_code, clippy::missing_safety_doc, clippy::too_many_arguments)]
        mod fmi3_entry_points {
            use super::*;
            use std::ffi::c_void;
            use $crate::fmi3::export as x;
            use $crate::fmi3::types::*;
            use $crate::fmi3::{Values as V, ValuesMut as VM};
            type M = $model;
            type Vr = *const Fmi3ValueReference;

            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const std::ffi::c_char {
                x::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                i: Fmi3Instance, _on: Fmi3Boolean, _n: usize, _c: *const Fmi3String,
            ) -> Fmi3Status {
                unsafe { x::with::<M>(i, |_| Ok(())) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                _n: Fmi3String, _t: Fmi3String, _r: Fmi3String, _v: Fmi3Boolean,
                _l: Fmi3Boolean, _e: Fmi3InstanceEnvironment, _cb: Fmi3LogMessageCallback,
            ) -> Fmi3Instance {
                std::ptr::null_mut()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: Fmi3String, token: Fmi3String, _res: Fmi3String, _vis: Fmi3Boolean,
                _log_on: Fmi3Boolean, _event_mode: Fmi3Boolean, _early: Fmi3Boolean,
                _req: Vr, _nreq: usize, env: Fmi3InstanceEnvironment,
                log: Fmi3LogMessageCallback, _upd: Fmi3IntermediateUpdateCallback,
            ) -> Fmi3Instance {
                unsafe { x::instantiate_co_simulation::<M>(name, token, env, log) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                _n: Fmi3String, _t: Fmi3String, _r: Fmi3String, _v: Fmi3Boolean,
                _l: Fmi3Boolean, _e: Fmi3InstanceEnvironment, _cb: Fmi3LogMessageCallback,
                _cu: *const c_void, _lp: *const c_void, _up: *const c_void,
            ) -> Fmi3Instance {
                std::ptr::null_mut()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(i: Fmi3Instance) {
                unsafe { x::free_instance::<M>(i) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                i: Fmi3Instance, _td: Fmi3Boolean, _tol: f64, start: f64, _sd: Fmi3Boolean,
                _stop: f64,
            ) -> Fmi3Status {
                unsafe { x::with::<M>(i, |s| s.enter_initialization(start)) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(i: Fmi3Instance) -> Fmi3Status {
                unsafe { x::with::<M>(i, |s| s.exit_initialization()) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(i: Fmi3Instance) -> Fmi3Status {
                unsafe { x::unsupported::<M>(i, "fmi3EnterEventMode") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(i: Fmi3Instance) -> Fmi3Status {
                unsafe { x::with::<M>(i, |s| s.terminate()) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(i: Fmi3Instance) -> Fmi3Status {
                unsafe {
                    x::with::<M>(i, |s| {
                        s.reset();
                        Ok(())
                    })
                }
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat32(
                i: Fmi3Instance, vr: Vr, nvr: usize, v: *mut f32, n: usize,
            ) -> Fmi3Status {
                unsafe { x::get::<M, f32>(i, vr, nvr, v, n, |v| VM::F32(v)) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(
                i: Fmi3Instance, vr: Vr, nvr: usize, v: *mut f64, n: usize,
            ) -> Fmi3Status {
                unsafe { x::get::<M, f64>(i, vr, nvr, v, n, |v| VM::F64(v)) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(
                i: Fmi3Instance, vr: Vr, nvr: usize, v: *mut i32, n: usize,
            ) -> Fmi3Status {
                unsafe { x::get::<M, i32>(i, vr, nvr, v, n, |v| VM::I32(v)) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt64(
                i: Fmi3Instance, vr: Vr, nvr: usize, v: *mut u64, n: usize,
            ) -> Fmi3Status {
                unsafe { x::get::<M, u64>(i, vr, nvr, v, n, |v| VM::U64(v)) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(
                i: Fmi3Instance, vr: Vr, nvr: usize, v: *mut bool, n: usize,
            ) -> Fmi3Status {
                unsafe { x::get::<M, bool>(i, vr, nvr, v, n, |v| VM::Bool(v)) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat32(
                i: Fmi3Instance, vr: Vr, nvr: usize, v: *const f32, n: usize,
            ) -> Fmi3Status {
                unsafe { x::set::<M, f32>(i, vr, nvr, v, n, |v| V::F32(v)) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(
                i: Fmi3Instance, vr: Vr, nvr: usize, v: *const f64, n: usize,
            ) -> Fmi3Status {
                unsafe { x::set::<M, f64>(i, vr, nvr, v, n, |v| V::F64(v)) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(
                i: Fmi3Instance, vr: Vr, nvr: usize, v: *const i32, n: usize,
            ) -> Fmi3Status {
                unsafe { x::set::<M, i32>(i, vr, nvr, v, n, |v| V::I32(v)) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt64(
                i: Fmi3Instance, vr: Vr, nvr: usize, v: *const u64, n: usize,
            ) -> Fmi3Status {
                unsafe { x::set::<M, u64>(i, vr, nvr, v, n, |v| V::U64(v)) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(
                i: Fmi3Instance, vr: Vr, nvr: usize, v: *const bool, n: usize,
            ) -> Fmi3Status {
                unsafe { x::set::<M, bool>(i, vr, nvr, v, n, |v| V::Bool(v)) }
            }
            $crate::__fmi3_no_such_type!(
                fmi3GetInt8, fmi3GetUInt8, fmi3GetInt16, fmi3GetUInt16, fmi3GetUInt32,
                fmi3GetInt64, fmi3GetString, fmi3SetInt8, fmi3SetUInt8, fmi3SetInt16,
                fmi3SetUInt16, fmi3SetUInt32, fmi3SetInt64, fmi3SetString
            );
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(
                i: Fmi3Instance, _vr: Vr, nvr: usize, _s: *mut usize, _v: *mut c_void,
                _n: usize,
            ) -> Fmi3Status {
                unsafe { x::no_such_type::<M>(i, nvr, "Binary") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(
                i: Fmi3Instance, _vr: Vr, nvr: usize, _s: *const usize, _v: *const c_void,
                _n: usize,
            ) -> Fmi3Status {
                unsafe { x::no_such_type::<M>(i, nvr, "Binary") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(
                i: Fmi3Instance, _vr: Vr, nvr: usize, _v: *mut bool,
            ) -> Fmi3Status {
                unsafe { x::no_such_type::<M>(i, nvr, "Clock") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(
                i: Fmi3Instance, _vr: Vr, nvr: usize, _v: *const bool,
            ) -> Fmi3Status {
                unsafe { x::no_such_type::<M>(i, nvr, "Clock") }
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(
                i: Fmi3Instance, s: *mut Fmi3FmuState,
            ) -> Fmi3Status {
                unsafe { x::get_state::<M>(i, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(i: Fmi3Instance, s: Fmi3FmuState) -> Fmi3Status {
                unsafe { x::set_state::<M>(i, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(
                i: Fmi3Instance, s: *mut Fmi3FmuState,
            ) -> Fmi3Status {
                unsafe { x::free_state::<M>(i, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                i: Fmi3Instance, s: Fmi3FmuState, size: *mut usize,
            ) -> Fmi3Status {
                unsafe { x::state_size::<M>(i, s, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                i: Fmi3Instance, s: Fmi3FmuState, out: *mut u8, size: usize,
            ) -> Fmi3Status {
                unsafe { x::serialize_state::<M>(i, s, out, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                i: Fmi3Instance, b: *const u8, size: usize, s: *mut Fmi3FmuState,
            ) -> Fmi3Status {
                unsafe { x::deserialize_state::<M>(i, b, size, s) }
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterStepMode(i: Fmi3Instance) -> Fmi3Status {
                unsafe { x::unsupported::<M>(i, "fmi3EnterStepMode (no event mode)") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                i: Fmi3Instance, t: f64, h: f64, _no_prior: Fmi3Boolean,
                event: *mut Fmi3Boolean, term: *mut Fmi3Boolean, early: *mut Fmi3Boolean,
                last: *mut f64,
            ) -> Fmi3Status {
                unsafe { x::do_step::<M>(i, t, h, event, term, early, last) }
            }

            $crate::__fmi3_unsupported!(
                fmi3GetNumberOfVariableDependencies(a: *const c_void, b: *const c_void),
                fmi3GetVariableDependencies(a: *const c_void, b: *const c_void, c: *const c_void, d: *const c_void, e: *const c_void, f: usize),
                fmi3GetDirectionalDerivative(a: Vr, b: usize, c: Vr, d: usize, e: *const f64, f: usize, g: *mut f64, h: usize),
                fmi3GetAdjointDerivative(a: Vr, b: usize, c: Vr, d: usize, e: *const f64, f: usize, g: *mut f64, h: usize),
                fmi3EnterConfigurationMode(),
                fmi3ExitConfigurationMode(),
                fmi3GetIntervalDecimal(a: Vr, b: usize, c: *mut f64, d: *mut c_void),
                fmi3GetIntervalFraction(a: Vr, b: usize, c: *mut u64, d: *mut u64, e: *mut c_void),
                fmi3GetShiftDecimal(a: Vr, b: usize, c: *mut f64),
                fmi3GetShiftFraction(a: Vr, b: usize, c: *mut u64, d: *mut u64),
                fmi3SetIntervalDecimal(a: Vr, b: usize, c: *const f64),
                fmi3SetIntervalFraction(a: Vr, b: usize, c: *const u64, d: *const u64),
                fmi3SetShiftDecimal(a: Vr, b: usize, c: *const f64),
                fmi3SetShiftFraction(a: Vr, b: usize, c: *const u64, d: *const u64),
                fmi3EvaluateDiscreteStates(),
                fmi3UpdateDiscreteStates(a: *mut bool, b: *mut bool, c: *mut bool, d: *mut bool, e: *mut bool, f: *mut f64),
                fmi3EnterContinuousTimeMode(),
                fmi3CompletedIntegratorStep(a: bool, b: *mut bool, c: *mut bool),
                fmi3SetTime(a: f64),
                fmi3SetContinuousStates(a: *const f64, b: usize),
                fmi3GetContinuousStateDerivatives(a: *mut f64, b: usize),
                fmi3GetEventIndicators(a: *mut f64, b: usize),
                fmi3GetContinuousStates(a: *mut f64, b: usize),
                fmi3GetNominalsOfContinuousStates(a: *mut f64, b: usize),
                fmi3GetNumberOfEventIndicators(a: *mut usize),
                fmi3GetNumberOfContinuousStates(a: *mut usize),
                fmi3GetOutputDerivatives(a: Vr, b: usize, c: *const i32, d: *mut f64, e: usize),
                fmi3ActivateModelPartition(a: u32, b: f64)
            );
        }
    };
}

/// Getters and setters of types this FMU has no variables of (internal to `export_fmu!`).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_no_such_type {
    ($($name:ident),*) => {
        $(
            #[no_mangle]
            pub unsafe extern "C" fn $name(
                i: Fmi3Instance, _vr: Vr, nvr: usize, _v: *mut c_void, _n: usize,
            ) -> Fmi3Status {
                unsafe { x::no_such_type::<M>(i, nvr, &stringify!($name)[7..]) }
            }
        )*
    };
}

/// Functions of interfaces this FMU does not declare (internal to `export_fmu!`).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_unsupported {
    ($($name:ident($($arg:ident: $ty:ty),*)),*) => {
        $(
            #[no_mangle]
            pub unsafe extern "C" fn $name(i: Fmi3Instance, $(_: $ty),*) -> Fmi3Status {
                unsafe { x::unsupported::<M>(i, stringify!($name)) }
            }
        )*
    };
}
