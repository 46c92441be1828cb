//! One FMU instance in safe Rust: the FMI 3.0 Co-Simulation state machine, every get and set
//! checked against the variables' declarations (type, causality, size, range, NaN), the step,
//! and the FMU state as sealed bytes. The C entry points (`export`) only translate pointers.

use serde::{Deserialize, Serialize};
use sha2::Digest;

use super::model::{FmuError, Model, StepEnd};
use super::variable::{Buf, Causality, Store, VarSpec, VarType};

/// Where the instance is in FMI 3.0's Co-Simulation state machine (no event mode).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    Instantiated,
    Initialization,
    Step,
    Terminated,
}

/// Values handed to a setter.
#[derive(Debug, Clone, Copy)]
pub enum Values<'a> {
    F32(&'a [f32]),
    F64(&'a [f64]),
    I32(&'a [i32]),
    U64(&'a [u64]),
    Bool(&'a [bool]),
}

/// Room for a getter's values.
#[derive(Debug)]
pub enum ValuesMut<'a> {
    F32(&'a mut [f32]),
    F64(&'a mut [f64]),
    I32(&'a mut [i32]),
    U64(&'a mut [u64]),
    Bool(&'a mut [bool]),
}

impl Values<'_> {
    fn ty(&self) -> VarType {
        match self {
            Values::F32(_) => VarType::Float32,
            Values::F64(_) => VarType::Float64,
            Values::I32(_) => VarType::Int32,
            Values::U64(_) => VarType::UInt64,
            Values::Bool(_) => VarType::Boolean,
        }
    }

    fn len(&self) -> usize {
        match self {
            Values::F32(v) => v.len(),
            Values::F64(v) => v.len(),
            Values::I32(v) => v.len(),
            Values::U64(v) => v.len(),
            Values::Bool(v) => v.len(),
        }
    }

    /// Element `i` as f64 for the range check (u64 past 2^53 rounds; no variable here
    /// declares a range there).
    fn at(&self, i: usize) -> f64 {
        match self {
            Values::F32(v) => v[i] as f64,
            Values::F64(v) => v[i],
            Values::I32(v) => v[i] as f64,
            Values::U64(v) => v[i] as f64,
            Values::Bool(v) => v[i] as u8 as f64,
        }
    }
}

impl ValuesMut<'_> {
    fn ty(&self) -> VarType {
        match self {
            ValuesMut::F32(_) => VarType::Float32,
            ValuesMut::F64(_) => VarType::Float64,
            ValuesMut::I32(_) => VarType::Int32,
            ValuesMut::U64(_) => VarType::UInt64,
            ValuesMut::Bool(_) => VarType::Boolean,
        }
    }

    fn len(&self) -> usize {
        match self {
            ValuesMut::F32(v) => v.len(),
            ValuesMut::F64(v) => v.len(),
            ValuesMut::I32(v) => v.len(),
            ValuesMut::U64(v) => v.len(),
            ValuesMut::Bool(v) => v.len(),
        }
    }
}

/// Header of a serialized FMU state; the model's token follows, then the body and a SHA-256
/// digest of all before it.
const STATE_MAGIC: &[u8; 8] = b"FMU3STAT";
const DIGEST: usize = 32;

/// An FMU state (`fmi3GetFMUState`): the sealed bytes, checked again when set.
#[derive(Debug, Clone)]
pub struct FmuState {
    bytes: Vec<u8>,
}

impl FmuState {
    /// The serialized form (`fmi3SerializeFMUState`).
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }
}

#[derive(Serialize, Deserialize)]
struct StateBody {
    mode: Mode,
    time: f64,
    store: Store,
    model: Option<Vec<u8>>,
}

/// Logs a refusal or a note: `(is_error, message)`.
pub type Logger = Box<dyn Fn(bool, &str) + Send>;

/// One instance of model `M`.
pub struct Instance<M: Model> {
    name: String,
    vars: Vec<VarSpec>,
    store: Store,
    mode: Mode,
    time: f64,
    model: Option<M>,
    logger: Option<Logger>,
}

impl<M: Model> std::fmt::Debug for Instance<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.name)
            .field("mode", &self.mode)
            .field("time", &self.time)
            .finish()
    }
}

impl<M: Model> Instance<M> {
    /// `fmi3InstantiateCoSimulation`: refuses a token that is not this model's.
    pub fn new(name: &str, token: &str, logger: Option<Logger>) -> Result<Self, FmuError> {
        let want = M::info().token;
        if token != want {
            return Err(FmuError::Value(format!(
                "instantiationToken {token:?} is not this FMU's ({want:?})"
            )));
        }
        let vars = M::variables();
        Ok(Instance {
            name: name.into(),
            store: Store::new(&vars),
            vars,
            mode: Mode::Instantiated,
            time: 0.0,
            model: None,
            logger,
        })
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn variables(&self) -> &[VarSpec] {
        &self.vars
    }

    /// The model, once initialised.
    pub fn model(&self) -> Option<&M> {
        self.model.as_ref()
    }

    /// Logs `e` (naming the instance) and hands it back.
    pub fn log_error(&self, e: FmuError) -> FmuError {
        if let Some(l) = &self.logger {
            l(true, &format!("{}: {e}", self.name));
        }
        e
    }

    fn expect_mode(&self, call: &str, ok: &[Mode]) -> Result<(), FmuError> {
        if ok.contains(&self.mode) {
            Ok(())
        } else {
            Err(FmuError::State(format!(
                "{call} is not allowed in {:?} mode (allowed in {ok:?})",
                self.mode
            )))
        }
    }

    /// `fmi3EnterInitializationMode`.
    pub fn enter_initialization(&mut self, start_time: f64) -> Result<(), FmuError> {
        self.expect_mode("fmi3EnterInitializationMode", &[Mode::Instantiated])?;
        if !start_time.is_finite() {
            return Err(FmuError::Value(format!(
                "startTime {start_time} is not finite"
            )));
        }
        self.time = start_time;
        self.mode = Mode::Initialization;
        Ok(())
    }

    /// `fmi3ExitInitializationMode`: the model is built from the parameters.
    pub fn exit_initialization(&mut self) -> Result<(), FmuError> {
        self.expect_mode("fmi3ExitInitializationMode", &[Mode::Initialization])?;
        self.model = Some(M::start(&mut self.store)?);
        self.mode = Mode::Step;
        Ok(())
    }

    /// `fmi3Terminate`.
    pub fn terminate(&mut self) -> Result<(), FmuError> {
        self.expect_mode("fmi3Terminate", &[Mode::Step, Mode::Terminated])?;
        self.mode = Mode::Terminated;
        Ok(())
    }

    /// `fmi3Reset`: back to instantiated, every variable at its start value.
    pub fn reset(&mut self) {
        self.store = Store::new(&self.vars);
        self.model = None;
        self.time = 0.0;
        self.mode = Mode::Instantiated;
    }

    fn var(&self, vr: u32) -> Result<&VarSpec, FmuError> {
        self.vars.get(vr as usize).ok_or_else(|| {
            FmuError::Value(format!(
                "value reference {vr} names no variable (this FMU has 0..{})",
                self.vars.len()
            ))
        })
    }

    /// `fmi3Set<Type>`: every value is checked before any is written.
    pub fn set(&mut self, vrs: &[u32], values: Values<'_>) -> Result<(), FmuError> {
        let mut total = 0;
        for &vr in vrs {
            let v = self.var(vr)?;
            if v.ty != values.ty() {
                return Err(FmuError::Value(format!(
                    "variable {:?} is {}, set as {}",
                    v.name,
                    v.ty.xml_name(),
                    values.ty().xml_name()
                )));
            }
            let settable = match v.causality {
                Causality::Parameter => {
                    matches!(self.mode, Mode::Instantiated | Mode::Initialization)
                }
                Causality::Input => {
                    matches!(
                        self.mode,
                        Mode::Instantiated | Mode::Initialization | Mode::Step
                    )
                }
                Causality::Output | Causality::Independent => false,
            };
            if !settable {
                return Err(FmuError::State(format!(
                    "variable {:?} ({}) cannot be set in {:?} mode",
                    v.name,
                    v.causality.xml_name(),
                    self.mode
                )));
            }
            let n = v.len();
            if total + n > values.len() {
                return Err(FmuError::Value(format!(
                    "{} values given for variables needing at least {} (variable {:?} has {} elements, {})",
                    values.len(),
                    total + n,
                    v.name,
                    n,
                    v.shape_text()
                )));
            }
            for i in 0..n {
                let x = values.at(total + i);
                let bad = x.is_nan()
                    || v.min.is_some_and(|lo| x < lo)
                    || v.max.is_some_and(|hi| x > hi)
                    || (matches!(v.ty, VarType::Float32 | VarType::Float64) && !x.is_finite());
                if bad {
                    let at = if v.dims.is_empty() {
                        String::new()
                    } else {
                        format!("[{i}]")
                    };
                    return Err(FmuError::Value(format!(
                        "variable {:?}{at} = {x}: outside {}..={}",
                        v.name,
                        v.min.unwrap_or(f64::NEG_INFINITY),
                        v.max.unwrap_or(f64::INFINITY)
                    )));
                }
            }
            total += n;
        }
        if total != values.len() {
            return Err(FmuError::Value(format!(
                "{} values given for variables of {total} elements in all",
                values.len()
            )));
        }
        let mut at = 0;
        for &vr in vrs {
            let n = self.vars[vr as usize].len();
            let buf = &mut self.store.bufs[vr as usize];
            match (buf, values) {
                (Buf::F32(b), Values::F32(v)) => b.copy_from_slice(&v[at..at + n]),
                (Buf::F64(b), Values::F64(v)) => b.copy_from_slice(&v[at..at + n]),
                (Buf::I32(b), Values::I32(v)) => b.copy_from_slice(&v[at..at + n]),
                (Buf::U64(b), Values::U64(v)) => b.copy_from_slice(&v[at..at + n]),
                (Buf::Bool(b), Values::Bool(v)) => b.copy_from_slice(&v[at..at + n]),
                _ => {}
            }
            at += n;
        }
        Ok(())
    }

    /// `fmi3Get<Type>`.
    pub fn get(&self, vrs: &[u32], mut out: ValuesMut<'_>) -> Result<(), FmuError> {
        let mut total = 0;
        for &vr in vrs {
            let v = self.var(vr)?;
            if v.ty != out.ty() {
                return Err(FmuError::Value(format!(
                    "variable {:?} is {}, read as {}",
                    v.name,
                    v.ty.xml_name(),
                    out.ty().xml_name()
                )));
            }
            total += v.len();
        }
        if total != out.len() {
            return Err(FmuError::Value(format!(
                "room for {} values given for variables of {total} elements in all",
                out.len()
            )));
        }
        let mut at = 0;
        for &vr in vrs {
            let n = self.vars[vr as usize].len();
            if self.vars[vr as usize].causality == Causality::Independent {
                if let ValuesMut::F64(o) = &mut out {
                    o[at] = self.time;
                }
                at += n;
                continue;
            }
            match (&self.store.bufs[vr as usize], &mut out) {
                (Buf::F32(b), ValuesMut::F32(o)) => o[at..at + n].copy_from_slice(b),
                (Buf::F64(b), ValuesMut::F64(o)) => o[at..at + n].copy_from_slice(b),
                (Buf::I32(b), ValuesMut::I32(o)) => o[at..at + n].copy_from_slice(b),
                (Buf::U64(b), ValuesMut::U64(o)) => o[at..at + n].copy_from_slice(b),
                (Buf::Bool(b), ValuesMut::Bool(o)) => o[at..at + n].copy_from_slice(b),
                _ => {}
            }
            at += n;
        }
        Ok(())
    }

    /// `fmi3DoStep` from `t` by `h`: `t` must be the instance's time.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<StepEnd, FmuError> {
        self.expect_mode("fmi3DoStep", &[Mode::Step])?;
        if !h.is_finite() || h <= 0.0 {
            return Err(FmuError::Step(format!(
                "communicationStepSize {h}: a positive finite step wanted"
            )));
        }
        if !t.is_finite() || (t - self.time).abs() > 1e-9 * (1.0 + self.time.abs()) {
            return Err(FmuError::Step(format!(
                "currentCommunicationPoint {t} is not the FMU's time {}",
                self.time
            )));
        }
        let model = self
            .model
            .as_mut()
            .ok_or_else(|| FmuError::State("no model (initialise first)".into()))?;
        let end = model.do_step(&mut self.store, self.time, h)?;
        self.time += end.advanced;
        Ok(end)
    }

    /// `fmi3GetFMUState`.
    pub fn get_state(&self) -> Result<FmuState, FmuError> {
        let body = StateBody {
            mode: self.mode,
            time: self.time,
            store: self.store.clone(),
            model: self.model.as_ref().map(M::save),
        };
        let token = M::info().token.as_bytes();
        let mut bytes = Vec::new();
        bytes.extend_from_slice(STATE_MAGIC);
        bytes.extend_from_slice(&(token.len() as u32).to_le_bytes());
        bytes.extend_from_slice(token);
        bincode::serialize_into(&mut bytes, &body)
            .map_err(|e| FmuError::Snapshot(format!("serialising the FMU state: {e}")))?;
        let d: [u8; DIGEST] = sha2::Sha256::digest(&bytes).into();
        bytes.extend_from_slice(&d);
        Ok(FmuState { bytes })
    }

    /// `fmi3DeserializeFMUState`: refuses bytes that are not this model's state or whose
    /// digest does not match (torn or tampered).
    pub fn deserialize_state(&self, bytes: &[u8]) -> Result<FmuState, FmuError> {
        Self::open(bytes)?;
        Ok(FmuState {
            bytes: bytes.to_vec(),
        })
    }

    fn open(bytes: &[u8]) -> Result<StateBody, FmuError> {
        let bad = |m: &str| FmuError::Snapshot(format!("FMU state refused: {m}"));
        let Some(body_len) = bytes.len().checked_sub(DIGEST).filter(|n| *n >= 12) else {
            return Err(bad(&format!("{} bytes is too short", bytes.len())));
        };
        let (body, d) = bytes.split_at(body_len);
        if &body[..8] != STATE_MAGIC {
            return Err(bad("not an FMU state of this library"));
        }
        let d_now: [u8; DIGEST] = sha2::Sha256::digest(body).into();
        if d_now != d {
            return Err(bad("its digest does not match (torn or tampered)"));
        }
        let n = u32::from_le_bytes([body[8], body[9], body[10], body[11]]) as usize;
        let token = M::info().token.as_bytes();
        if body.get(12..12 + n) != Some(token) {
            return Err(bad("it is another model's state"));
        }
        let state: StateBody = bincode::deserialize(&body[12 + n..])
            .map_err(|e| bad(&format!("corrupt body: {e}")))?;
        Ok(state)
    }

    /// `fmi3SetFMUState`: the instance becomes the saved one (bit for bit).
    pub fn set_state(&mut self, s: &FmuState) -> Result<(), FmuError> {
        let body = Self::open(&s.bytes)?;
        let fresh = Store::new(&self.vars);
        let shapes_ok = body.store.bufs.len() == fresh.bufs.len()
            && body
                .store
                .bufs
                .iter()
                .zip(&fresh.bufs)
                .all(|(a, b)| buf_shape(a) == buf_shape(b));
        if !shapes_ok || !body.time.is_finite() {
            return Err(FmuError::Snapshot(
                "FMU state refused: its variables do not match this FMU's".into(),
            ));
        }
        let model = match &body.model {
            Some(bytes) => Some(M::load(bytes, &body.store)?),
            None => None,
        };
        self.model = model;
        self.store = body.store;
        self.time = body.time;
        self.mode = body.mode;
        Ok(())
    }
}

fn buf_shape(b: &Buf) -> (u8, usize) {
    match b {
        Buf::F32(v) => (0, v.len()),
        Buf::F64(v) => (1, v.len()),
        Buf::I32(v) => (2, v.len()),
        Buf::U64(v) => (3, v.len()),
        Buf::Bool(v) => (4, v.len()),
    }
}
