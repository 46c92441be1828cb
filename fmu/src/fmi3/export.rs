//! The FMI 3.0 C entry points, generic over a `Model`; `export_fmu!` emits the `fmi3*` symbols
//! of one shared library over them. Each function checks its pointers, turns them into
//! slices and calls the safe `Instance`; a panic is caught and answered `fmi3Fatal`.
//!
//! Unsafe code is allowed in this module only: a C ABI hands over raw pointers (the instance,
//! value arrays, the state, out-parameters) that Rust cannot check. Each unsafe block turns one
//! pointer into a reference or slice, with the FMI 3.0 rule that makes it valid beside it.
#![allow(unsafe_code)]

use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::instance::{FmuState, Instance, Logger, Values, ValuesMut};
use super::model::{FmuError, Model};
use super::types::*;

/// The master's log callback and its environment pointer, callable from the instance.
struct MasterLog {
    cb: unsafe extern "C" fn(Fmi3InstanceEnvironment, Fmi3Status, Fmi3String, Fmi3String),
    env: Fmi3InstanceEnvironment,
}

// SAFETY: the master's environment pointer is only passed back to the master's own callback,
// on the thread the master calls the FMU from (FMI 3.0 forbids concurrent calls to one
// instance).
unsafe impl Send for MasterLog {}

impl MasterLog {
    fn log(&self, error: bool, msg: &str) {
        let (status, cat) = if error {
            (Fmi3Status::Error, c"logStatusError")
        } else {
            (Fmi3Status::Ok, c"logAll")
        };
        let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
        // SAFETY: the callback and its environment came together from the master at
        // instantiation; both strings live across the call.
        unsafe { (self.cb)(self.env, status, cat.as_ptr(), text.as_ptr()) }
    }
}

/// Runs `f`, turning a panic into `fmi3Fatal`.
fn guard(f: impl FnOnce() -> Fmi3Status) -> Fmi3Status {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(Fmi3Status::Fatal)
}

/// The instance behind `ptr`, or None for null.
///
/// # Safety
/// `ptr` is null or came from `instantiate_co_simulation::<M>` and was not freed (FMI 3.0:
/// the master passes back the pointer it got).
unsafe fn instance<'a, M: Model>(ptr: Fmi3Instance) -> Option<&'a mut Instance<M>> {
    // SAFETY: see the function's contract.
    unsafe { ptr.cast::<Instance<M>>().as_mut() }
}

/// A C string as &str ("" for null or non-UTF-8).
///
/// # Safety
/// `s` is null or a NUL-terminated string that lives across the call.
unsafe fn text<'a>(s: *const c_char) -> &'a str {
    if s.is_null() {
        return "";
    }
    // SAFETY: see the function's contract.
    unsafe { CStr::from_ptr(s) }.to_str().unwrap_or("")
}

/// `n` elements at `p` as a slice (empty for n = 0, whatever p is).
///
/// # Safety
/// For n > 0, `p` points at `n` valid elements that live across the call.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        return Some(&[]);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: see the function's contract.
    Some(unsafe { std::slice::from_raw_parts(p, n) })
}

/// # Safety
/// As `slice`, and nothing else refers to the elements during the call.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        return Some(&mut []);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: see the function's contract.
    Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

fn answer<M: Model>(inst: &Instance<M>, r: Result<(), FmuError>) -> Fmi3Status {
    match r {
        Ok(()) => Fmi3Status::Ok,
        Err(e) => {
            inst.log_error(e);
            Fmi3Status::Error
        }
    }
}

pub fn get_version() -> *const c_char {
    FMI_VERSION.as_ptr()
}

/// # Safety
/// FMI 3.0's `fmi3InstantiateCoSimulation` contract: strings NUL-terminated or null.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Model>(
    name: Fmi3String,
    token: Fmi3String,
    env: Fmi3InstanceEnvironment,
    log: Fmi3LogMessageCallback,
) -> Fmi3Instance {
    let made = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the master's strings, per the contract.
        let (name, token) = unsafe { (text(name), text(token)) };
        let logger: Option<Logger> = log.map(|cb| {
            let m = MasterLog { cb, env };
            Box::new(move |e: bool, s: &str| m.log(e, s)) as Logger
        });
        let direct = log.map(|cb| MasterLog { cb, env });
        match Instance::<M>::new(name, token, logger) {
            Ok(i) => Box::into_raw(Box::new(i)).cast(),
            Err(e) => {
                if let Some(l) = direct {
                    l.log(true, &format!("{name}: {e}"));
                }
                std::ptr::null_mut()
            }
        }
    }));
    made.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// `ptr` is null or a live instance of `M`; it is not used again.
pub unsafe fn free_instance<M: Model>(ptr: Fmi3Instance) {
    if ptr.is_null() {
        return;
    }
    let _ = catch_unwind(|| {
        // SAFETY: the pointer came from Box::into_raw in instantiate and is freed once (FMI
        // 3.0: fmi3FreeInstance is the instance's last call).
        drop(unsafe { Box::from_raw(ptr.cast::<Instance<M>>()) })
    });
}

/// Calls `f` on the instance behind `ptr`; null answers fmi3Error.
///
/// # Safety
/// As `instance`.
pub unsafe fn with<M: Model>(
    ptr: Fmi3Instance,
    f: impl FnOnce(&mut Instance<M>) -> Result<(), FmuError>,
) -> Fmi3Status {
    guard(|| {
        // SAFETY: the caller's contract.
        let Some(inst) = (unsafe { instance::<M>(ptr) }) else {
            return Fmi3Status::Error;
        };
        let r = f(inst);
        answer(inst, r)
    })
}

/// A setter for one type.
///
/// # Safety
/// FMI 3.0's `fmi3Set<Type>` contract: `vrs` holds `nvr` references, `values` `n` values.
pub unsafe fn set<M: Model, T>(
    ptr: Fmi3Instance,
    vrs: *const u32,
    nvr: usize,
    values: *const T,
    n: usize,
    wrap: impl for<'a> FnOnce(&'a [T]) -> Values<'a>,
) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |inst| {
            let (Some(vrs), Some(vals)) = (slice(vrs, nvr), slice(values, n)) else {
                return Err(FmuError::Value("a null array with a nonzero length".into()));
            };
            inst.set(vrs, wrap(vals))
        })
    }
}

/// A getter for one type.
///
/// # Safety
/// FMI 3.0's `fmi3Get<Type>` contract: `vrs` holds `nvr` references, `values` room for `n`.
pub unsafe fn get<M: Model, T>(
    ptr: Fmi3Instance,
    vrs: *const u32,
    nvr: usize,
    values: *mut T,
    n: usize,
    wrap: impl for<'a> FnOnce(&'a mut [T]) -> ValuesMut<'a>,
) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |inst| {
            let (Some(vrs), Some(vals)) = (slice(vrs, nvr), slice_mut(values, n)) else {
                return Err(FmuError::Value("a null array with a nonzero length".into()));
            };
            inst.get(vrs, wrap(vals))
        })
    }
}

/// A getter or setter of a type no variable of this FMU has: only an empty call succeeds.
///
/// # Safety
/// As `instance`.
pub unsafe fn no_such_type<M: Model>(ptr: Fmi3Instance, nvr: usize, ty: &str) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |_| {
            if nvr == 0 {
                Ok(())
            } else {
                Err(FmuError::Value(format!("this FMU has no {ty} variables")))
            }
        })
    }
}

/// A function this FMU does not provide (its interface is not declared in
/// modelDescription.xml): fmi3Error with a message.
///
/// # Safety
/// As `instance`.
pub unsafe fn unsupported<M: Model>(ptr: Fmi3Instance, what: &str) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |_| {
            Err(FmuError::State(format!(
                "{what} is not supported by this FMU (Co-Simulation without event mode, docs/fmi.md)"
            )))
        })
    }
}

/// # Safety
/// FMI 3.0's `fmi3DoStep` contract: the out-pointers are null or writable.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    ptr: Fmi3Instance,
    t: f64,
    h: f64,
    event_needed: *mut Fmi3Boolean,
    terminate: *mut Fmi3Boolean,
    early: *mut Fmi3Boolean,
    last_time: *mut f64,
) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |inst| {
            let end = inst.do_step(t, h)?;
            let now = inst.time();
            // SAFETY: each out-pointer is null or writable, per the contract.
            if let Some(p) = event_needed.as_mut() {
                *p = false;
            }
            if let Some(p) = terminate.as_mut() {
                *p = end.terminate;
            }
            if let Some(p) = early.as_mut() {
                *p = end.early;
            }
            if let Some(p) = last_time.as_mut() {
                *p = now;
            }
            Ok(())
        })
    }
}

/// # Safety
/// `out` is writable; the state written there is freed by `free_state`.
pub unsafe fn get_state<M: Model>(ptr: Fmi3Instance, out: *mut Fmi3FmuState) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |inst| {
            let Some(slot) = out.as_mut() else {
                return Err(FmuError::Value("fmi3GetFMUState: FMUState is null".into()));
            };
            let s = inst.get_state()?;
            if !slot.is_null() {
                // FMI 3.0: a non-null state is overwritten in place
                *slot.cast::<FmuState>() = s;
            } else {
                *slot = Box::into_raw(Box::new(s)).cast();
            }
            Ok(())
        })
    }
}

/// # Safety
/// `state` is null or a live state from `get_state`/`deserialize_state` of this library.
pub unsafe fn set_state<M: Model>(ptr: Fmi3Instance, state: Fmi3FmuState) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |inst| {
            let Some(s) = state.cast::<FmuState>().as_ref() else {
                return Err(FmuError::Value("fmi3SetFMUState: FMUState is null".into()));
            };
            inst.set_state(s)
        })
    }
}

/// # Safety
/// `state` is null or points at null or a live state of this library, freed once.
pub unsafe fn free_state<M: Model>(ptr: Fmi3Instance, state: *mut Fmi3FmuState) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |_| {
            if let Some(slot) = state.as_mut() {
                if !slot.is_null() {
                    drop(Box::from_raw(slot.cast::<FmuState>()));
                    *slot = std::ptr::null_mut();
                }
            }
            Ok(())
        })
    }
}

/// # Safety
/// As `set_state`; `size` writable.
pub unsafe fn state_size<M: Model>(
    ptr: Fmi3Instance,
    state: Fmi3FmuState,
    size: *mut usize,
) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |_| {
            let (Some(s), Some(n)) = (state.cast::<FmuState>().as_ref(), size.as_mut()) else {
                return Err(FmuError::Value(
                    "fmi3SerializedFMUStateSize: a null pointer".into(),
                ));
            };
            *n = s.bytes().len();
            Ok(())
        })
    }
}

/// # Safety
/// As `set_state`; `out` has room for `size` bytes.
pub unsafe fn serialize_state<M: Model>(
    ptr: Fmi3Instance,
    state: Fmi3FmuState,
    out: *mut u8,
    size: usize,
) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |_| {
            let Some(s) = state.cast::<FmuState>().as_ref() else {
                return Err(FmuError::Value(
                    "fmi3SerializeFMUState: FMUState is null".into(),
                ));
            };
            let b = s.bytes();
            if size != b.len() {
                return Err(FmuError::Value(format!(
                    "fmi3SerializeFMUState: size {size}, the state has {} bytes",
                    b.len()
                )));
            }
            let Some(dst) = slice_mut(out, size) else {
                return Err(FmuError::Value(
                    "fmi3SerializeFMUState: buffer is null".into(),
                ));
            };
            dst.copy_from_slice(b);
            Ok(())
        })
    }
}

/// # Safety
/// `bytes` holds `size` bytes; `out` writable.
pub unsafe fn deserialize_state<M: Model>(
    ptr: Fmi3Instance,
    bytes: *const u8,
    size: usize,
    out: *mut Fmi3FmuState,
) -> Fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(ptr, |inst| {
            let (Some(src), Some(slot)) = (slice(bytes, size), out.as_mut()) else {
                return Err(FmuError::Value(
                    "fmi3DeserializeFMUState: a null pointer".into(),
                ));
            };
            let s = inst.deserialize_state(src)?;
            if !slot.is_null() {
                *slot.cast::<FmuState>() = s;
            } else {
                *slot = Box::into_raw(Box::new(s)).cast();
            }
            Ok(())
        })
    }
}
