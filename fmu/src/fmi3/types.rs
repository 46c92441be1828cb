//! The FMI 3.0 C types this crate's entry points take and return (fmi3PlatformTypes.h and
//! fmi3FunctionTypes.h of the standard), written out by hand: docs/fmi.md says why not `fmi-sys`.

use std::ffi::{c_char, c_void};

pub type Fmi3Instance = *mut c_void;
pub type Fmi3InstanceEnvironment = *mut c_void;
pub type Fmi3FmuState = *mut c_void;
pub type Fmi3ValueReference = u32;
pub type Fmi3String = *const c_char;
pub type Fmi3Byte = u8;
pub type Fmi3Binary = *const u8;
/// `fmi3Boolean` is C's `bool`: one byte, 0 or 1.
pub type Fmi3Boolean = bool;

/// `fmi3Status`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fmi3Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
}

/// `fmi3LogMessageCallback`.
pub type Fmi3LogMessageCallback = Option<
    unsafe extern "C" fn(
        env: Fmi3InstanceEnvironment,
        status: Fmi3Status,
        category: Fmi3String,
        message: Fmi3String,
    ),
>;

/// `fmi3IntermediateUpdateCallback` (taken, never called: no intermediate updates).
pub type Fmi3IntermediateUpdateCallback = Option<
    unsafe extern "C" fn(
        env: Fmi3InstanceEnvironment,
        time: f64,
        set_requested: Fmi3Boolean,
        get_allowed: Fmi3Boolean,
        step_finished: Fmi3Boolean,
        can_return_early: Fmi3Boolean,
        early_return_requested: *mut Fmi3Boolean,
        early_return_time: *mut f64,
    ),
>;

/// The FMI version string `fmi3GetVersion` answers.
pub const FMI_VERSION: &std::ffi::CStr = c"3.0";
