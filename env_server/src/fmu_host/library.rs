//! An FMU's shared library, loaded with `libloading`, and one Co-Simulation instance of it
//! with safe methods. Unsafe code is allowed in this module only: calling into a C library
//! through function pointers is unsafe by nature. Each call hands the library pointers to
//! buffers this module owns and sized from the model description; the library's answers are
//! read as plain integers (status as `i32`, booleans as `u8`), so that an FMU answering out
//! of range cannot make an invalid Rust value.
#![allow(unsafe_code)]

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::Path;
use std::sync::{Arc, Mutex};

use super::error::FmuHostError;

type Inst = *mut c_void;
type Status = i32;
type LogCb = unsafe extern "C" fn(*mut c_void, i32, *const c_char, *const c_char);

type InstantiateFn = unsafe extern "C" fn(
    *const c_char,
    *const c_char,
    *const c_char,
    u8,
    u8,
    u8,
    u8,
    *const u32,
    usize,
    *mut c_void,
    Option<LogCb>,
    *const c_void,
) -> Inst;
type FreeFn = unsafe extern "C" fn(Inst);
type EnterInitFn = unsafe extern "C" fn(Inst, u8, f64, f64, u8, f64) -> Status;
type InstFn = unsafe extern "C" fn(Inst) -> Status;
type DoStepFn =
    unsafe extern "C" fn(Inst, f64, f64, u8, *mut u8, *mut u8, *mut u8, *mut f64) -> Status;
type GetFn<T> = unsafe extern "C" fn(Inst, *const u32, usize, *mut T, usize) -> Status;
type SetFn<T> = unsafe extern "C" fn(Inst, *const u32, usize, *const T, usize) -> Status;

/// The entry points the server calls.
struct Api {
    instantiate: InstantiateFn,
    free: FreeFn,
    enter_init: EnterInitFn,
    exit_init: InstFn,
    terminate: InstFn,
    reset: InstFn,
    do_step: DoStepFn,
    get_f32: GetFn<f32>,
    get_f64: GetFn<f64>,
    get_i32: GetFn<i32>,
    get_u64: GetFn<u64>,
    get_bool: GetFn<u8>,
    set_f32: SetFn<f32>,
    set_f64: SetFn<f64>,
    set_i32: SetFn<i32>,
    set_u64: SetFn<u64>,
    set_bool: SetFn<u8>,
}

/// A loaded FMU library.
pub struct Library {
    api: Api,
    // kept last: the function pointers above are valid while the library stays loaded
    _lib: libloading::Library,
}

impl std::fmt::Debug for Library {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Library")
    }
}

impl Library {
    /// Loads `path` and resolves every entry point the server uses; a missing one is refused
    /// by name.
    pub fn load(path: &Path) -> Result<Library, FmuHostError> {
        // SAFETY: loading a library runs its initialisers; the server loads only the FMUs its
        // operator named with --fmu (docs/fmi.md, serving an FMU).
        let lib = unsafe { libloading::Library::new(path) }
            .map_err(|e| FmuHostError::Malformed(format!("loading {}: {e}", path.display())))?;
        fn sym<T: Copy>(lib: &libloading::Library, name: &str) -> Result<T, FmuHostError> {
            let c = format!("{name}\0");
            // SAFETY: T is the FMI 3.0 signature of `name` (fmi3FunctionTypes.h); the pointer
            // is copied out and used only while `lib` stays loaded (Library keeps it).
            unsafe { lib.get::<T>(c.as_bytes()) }
                .map(|s| *s)
                .map_err(|_| FmuHostError::Malformed(format!("the library has no {name}")))
        }
        let api = Api {
            instantiate: sym(&lib, "fmi3InstantiateCoSimulation")?,
            free: sym(&lib, "fmi3FreeInstance")?,
            enter_init: sym(&lib, "fmi3EnterInitializationMode")?,
            exit_init: sym(&lib, "fmi3ExitInitializationMode")?,
            terminate: sym(&lib, "fmi3Terminate")?,
            reset: sym(&lib, "fmi3Reset")?,
            do_step: sym(&lib, "fmi3DoStep")?,
            get_f32: sym(&lib, "fmi3GetFloat32")?,
            get_f64: sym(&lib, "fmi3GetFloat64")?,
            get_i32: sym(&lib, "fmi3GetInt32")?,
            get_u64: sym(&lib, "fmi3GetUInt64")?,
            get_bool: sym(&lib, "fmi3GetBoolean")?,
            set_f32: sym(&lib, "fmi3SetFloat32")?,
            set_f64: sym(&lib, "fmi3SetFloat64")?,
            set_i32: sym(&lib, "fmi3SetInt32")?,
            set_u64: sym(&lib, "fmi3SetUInt64")?,
            set_bool: sym(&lib, "fmi3SetBoolean")?,
        };
        Ok(Library { api, _lib: lib })
    }
}

/// The messages an instance logged (the last few, each cut to 1 KiB).
#[derive(Debug, Default)]
struct LogSink {
    lines: Mutex<Vec<String>>,
}

const LOG_KEEP: usize = 16;

/// The log callback the server hands every instance.
///
/// # Safety
/// `env` is the `LogSink` the instance was created with (alive as long as the instance);
/// the strings are null or NUL-terminated (FMI 3.0).
unsafe extern "C" fn log_message(
    env: *mut c_void,
    _status: i32,
    _cat: *const c_char,
    msg: *const c_char,
) {
    // SAFETY: see the function's contract.
    let Some(sink) = (unsafe { env.cast::<LogSink>().as_ref() }) else {
        return;
    };
    let text = if msg.is_null() {
        String::new()
    } else {
        // SAFETY: see the function's contract.
        unsafe { CStr::from_ptr(msg) }
            .to_string_lossy()
            .chars()
            .take(1024)
            .collect()
    };
    tracing::warn!(fmu_log = %text, "an FMU logged");
    if let Ok(mut l) = sink.lines.lock() {
        if l.len() >= LOG_KEEP {
            l.remove(0);
        }
        l.push(text);
    }
}

/// Values for a typed get or set.
#[derive(Debug, Clone, PartialEq)]
pub enum HostValues {
    F32(Vec<f32>),
    F64(Vec<f64>),
    I32(Vec<i32>),
    U64(Vec<u64>),
    Bool(Vec<bool>),
}

/// How a step ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stepped {
    pub terminate: bool,
    pub last_time: f64,
}

/// One Co-Simulation instance.
pub struct Instance {
    lib: Arc<Library>,
    ptr: Inst,
    log: Box<LogSink>,
}

// SAFETY: an FMI instance may be used from any thread as long as calls are not concurrent
// (FMI 3.0, section 2.2.2); the server holds each instance behind a mutex.
unsafe impl Send for Instance {}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Instance")
    }
}

impl Instance {
    /// `fmi3InstantiateCoSimulation` with `token`; refused (with the FMU's log) when the FMU
    /// answers null.
    pub fn new(lib: Arc<Library>, name: &str, token: &str) -> Result<Instance, FmuHostError> {
        let log = Box::<LogSink>::default();
        let (name_c, token_c) = (cstring(name)?, cstring(token)?);
        let env: *const LogSink = &*log;
        // SAFETY: the strings live across the call; the log sink outlives the instance (freed
        // after fmi3FreeInstance in Drop); no intermediate variables are required.
        let ptr = unsafe {
            (lib.api.instantiate)(
                name_c.as_ptr(),
                token_c.as_ptr(),
                std::ptr::null(),
                0,
                1,
                0,
                0,
                std::ptr::null(),
                0,
                env as *mut c_void,
                Some(log_message),
                std::ptr::null(),
            )
        };
        let inst = Instance { lib, ptr, log };
        if inst.ptr.is_null() {
            return Err(FmuHostError::Refused(format!(
                "fmi3InstantiateCoSimulation returned null{}",
                inst.last_log()
            )));
        }
        Ok(inst)
    }

    fn last_log(&self) -> String {
        match self.log.lines.lock().ok().and_then(|l| l.last().cloned()) {
            Some(m) => format!(": {m}"),
            None => String::new(),
        }
    }

    fn check(&self, call: &str, status: Status) -> Result<(), FmuHostError> {
        match status {
            0 | 1 => Ok(()),
            s => Err(FmuHostError::Refused(format!(
                "{call} answered status {s}{}",
                self.last_log()
            ))),
        }
    }

    pub fn enter_initialization(&mut self, start: f64) -> Result<(), FmuHostError> {
        // SAFETY: a live instance of this library.
        let s = unsafe { (self.lib.api.enter_init)(self.ptr, 0, 0.0, start, 0, 0.0) };
        self.check("fmi3EnterInitializationMode", s)
    }

    pub fn exit_initialization(&mut self) -> Result<(), FmuHostError> {
        // SAFETY: a live instance of this library.
        let s = unsafe { (self.lib.api.exit_init)(self.ptr) };
        self.check("fmi3ExitInitializationMode", s)
    }

    pub fn terminate(&mut self) -> Result<(), FmuHostError> {
        // SAFETY: a live instance of this library.
        let s = unsafe { (self.lib.api.terminate)(self.ptr) };
        self.check("fmi3Terminate", s)
    }

    pub fn reset(&mut self) -> Result<(), FmuHostError> {
        // SAFETY: a live instance of this library.
        let s = unsafe { (self.lib.api.reset)(self.ptr) };
        self.check("fmi3Reset", s)
    }

    /// `fmi3DoStep` from `t` by `h`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<Stepped, FmuHostError> {
        let (mut event, mut term, mut early, mut last) = (0u8, 0u8, 0u8, t);
        // SAFETY: a live instance; the four out-pointers are locals that live across the call.
        let s = unsafe {
            (self.lib.api.do_step)(
                self.ptr, t, h, 0, &mut event, &mut term, &mut early, &mut last,
            )
        };
        self.check("fmi3DoStep", s)?;
        Ok(Stepped {
            terminate: term != 0,
            last_time: if early != 0 { last } else { t + h },
        })
    }

    /// `fmi3Set<Type>` of the variables `vrs` (their elements in order in `values`).
    pub fn set(&mut self, vrs: &[u32], values: &HostValues) -> Result<(), FmuHostError> {
        let api = &self.lib.api;
        let (p, n) = (vrs.as_ptr(), vrs.len());
        // SAFETY: a live instance; `vrs` and the value buffer live across the call and their
        // lengths are passed with them.
        let s = unsafe {
            match values {
                HostValues::F32(v) => (api.set_f32)(self.ptr, p, n, v.as_ptr(), v.len()),
                HostValues::F64(v) => (api.set_f64)(self.ptr, p, n, v.as_ptr(), v.len()),
                HostValues::I32(v) => (api.set_i32)(self.ptr, p, n, v.as_ptr(), v.len()),
                HostValues::U64(v) => (api.set_u64)(self.ptr, p, n, v.as_ptr(), v.len()),
                HostValues::Bool(v) => {
                    let b: Vec<u8> = v.iter().map(|x| *x as u8).collect();
                    (api.set_bool)(self.ptr, p, n, b.as_ptr(), b.len())
                }
            }
        };
        self.check("fmi3Set", s)
    }

    /// `fmi3Get<Type>` into `out` (sized by the caller to the variables' elements).
    pub fn get(&mut self, vrs: &[u32], out: &mut HostValues) -> Result<(), FmuHostError> {
        let api = &self.lib.api;
        let (p, n) = (vrs.as_ptr(), vrs.len());
        // SAFETY: a live instance; `vrs` and the output buffer live across the call, the
        // buffer's length is passed with it.
        let s = unsafe {
            match out {
                HostValues::F32(v) => (api.get_f32)(self.ptr, p, n, v.as_mut_ptr(), v.len()),
                HostValues::F64(v) => (api.get_f64)(self.ptr, p, n, v.as_mut_ptr(), v.len()),
                HostValues::I32(v) => (api.get_i32)(self.ptr, p, n, v.as_mut_ptr(), v.len()),
                HostValues::U64(v) => (api.get_u64)(self.ptr, p, n, v.as_mut_ptr(), v.len()),
                HostValues::Bool(v) => {
                    let mut b = vec![0u8; v.len()];
                    let s = (api.get_bool)(self.ptr, p, n, b.as_mut_ptr(), b.len());
                    for (d, x) in v.iter_mut().zip(&b) {
                        *d = *x != 0;
                    }
                    s
                }
            }
        };
        self.check("fmi3Get", s)
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: the instance is live and this is its last call; the log sink is dropped
        // after it (a field dropped after this body runs).
        unsafe { (self.lib.api.free)(self.ptr) }
    }
}

fn cstring(s: &str) -> Result<CString, FmuHostError> {
    CString::new(s).map_err(|_| FmuHostError::Refused(format!("{s:?} holds a NUL byte")))
}
