//! FMU worlds over dm_env_rpc (docs/fmi.md, serving an FMU): `CreateWorld` with the setting
//! `fmu` naming an FMU the server was started with (`--fmu NAME=PATH`) and the FMU's
//! parameters by name; its inputs are the actions, its outputs the observations (specs from
//! the model description, UIDs in declaration order), one `Step` one `fmi3DoStep` of the
//! default experiment's step. Every refusal names the variable and the value.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use soccer_proto::dm_env_rpc::v1 as dm;

use dm::environment_request::Payload as Req;
use dm::environment_response::Payload as Resp;
use dm::tensor::Payload;
use dm::tensor_spec::value::Payload as Bound;

use super::tensor;
use crate::fmu_host::{
    Catalog, FmuHostError, FmuWorld, HostCausality, HostType, HostValues, HostVar, LoadedFmu,
};
use crate::server::error::ServerError;

/// Most FMU worlds open at once.
pub const MAX_FMU_WORLDS: usize = 64;

impl From<FmuHostError> for ServerError {
    fn from(e: FmuHostError) -> Self {
        match e {
            FmuHostError::Invalid(m) => ServerError::InvalidArgument(m),
            FmuHostError::Refused(m) => {
                ServerError::InvalidArgument(format!("the FMU refused: {m}"))
            }
            FmuHostError::Malformed(m) => ServerError::FailedPrecondition(m),
            FmuHostError::Io(m) => ServerError::Internal(m),
        }
    }
}

type WorldArc = Arc<Mutex<FmuWorld>>;

/// The server's FMUs and the FMU worlds open now.
#[derive(Debug, Default)]
pub struct FmuWorlds {
    pub catalog: Catalog,
    worlds: Mutex<HashMap<String, WorldArc>>,
    next: std::sync::atomic::AtomicU64,
}

impl FmuWorlds {
    pub fn new(catalog: Catalog) -> FmuWorlds {
        FmuWorlds {
            catalog,
            ..FmuWorlds::default()
        }
    }

    fn get(&self, name: &str) -> Option<WorldArc> {
        self.worlds.lock().ok()?.get(name).cloned()
    }
}

/// A connection's FMU world.
struct FmuJoined {
    world: String,
    arc: WorldArc,
    running: bool,
}

/// One stream's FMU side: requests about FMU worlds are answered here, the rest pass on.
pub struct FmuConnection {
    worlds: Arc<FmuWorlds>,
    joined: Option<FmuJoined>,
}

/// A request answered here, or one for the soccer worlds.
pub enum Routed {
    Done(Result<Resp, ServerError>),
    Native(Req),
}

fn inputs(f: &LoadedFmu) -> Vec<&HostVar> {
    f.description
        .vars
        .iter()
        .filter(|v| v.causality == HostCausality::Input)
        .collect()
}

fn outputs(f: &LoadedFmu) -> Vec<&HostVar> {
    f.description
        .vars
        .iter()
        .filter(|v| v.causality == HostCausality::Output)
        .collect()
}

fn dtype(t: HostType) -> dm::DataType {
    match t {
        HostType::Float32 => dm::DataType::Float,
        HostType::Float64 => dm::DataType::Double,
        HostType::Int32 => dm::DataType::Int32,
        HostType::UInt64 => dm::DataType::Uint64,
        HostType::Boolean => dm::DataType::Bool,
    }
}

fn bound(t: HostType, v: f64) -> Option<dm::tensor_spec::Value> {
    let payload = match t {
        HostType::Float32 => Bound::Floats(dm::tensor::FloatArray {
            array: vec![v as f32],
        }),
        HostType::Float64 => Bound::Doubles(dm::tensor::DoubleArray { array: vec![v] }),
        HostType::Int32 => Bound::Int32s(dm::tensor::Int32Array {
            array: vec![v as i32],
        }),
        HostType::UInt64 => Bound::Uint64s(dm::tensor::Uint64Array {
            array: vec![v as u64],
        }),
        HostType::Boolean => return None,
    };
    Some(dm::tensor_spec::Value {
        payload: Some(payload),
    })
}

fn spec_of(v: &HostVar) -> dm::TensorSpec {
    // dm_env_rpc wants both bounds or neither
    let (min, max) = match (v.min, v.max) {
        (Some(lo), Some(hi)) => (bound(v.ty, lo), bound(v.ty, hi)),
        _ => (None, None),
    };
    dm::TensorSpec {
        name: v.name.clone(),
        shape: v.dims.iter().map(|d| *d as i32).collect(),
        dtype: dtype(v.ty) as i32,
        min,
        max,
    }
}

/// The specs of an FMU: inputs as actions, outputs as observations, UIDs from 1.
pub fn specs(f: &LoadedFmu) -> dm::ActionObservationSpecs {
    let map = |vs: Vec<&HostVar>| {
        vs.into_iter()
            .enumerate()
            .map(|(i, v)| (i as u64 + 1, spec_of(v)))
            .collect()
    };
    dm::ActionObservationSpecs {
        actions: map(inputs(f)),
        observations: map(outputs(f)),
    }
}

fn tensor_of(v: HostValues, shape: &[usize]) -> dm::Tensor {
    let shape = shape.to_vec();
    match v {
        HostValues::F32(a) => tensor::floats(a, &shape),
        HostValues::F64(a) => dm::Tensor {
            payload: Some(Payload::Doubles(dm::tensor::DoubleArray { array: a })),
            shape: shape.iter().map(|d| *d as i32).collect(),
        },
        HostValues::I32(a) => tensor::int32s(a, &shape),
        HostValues::U64(a) => dm::Tensor {
            payload: Some(Payload::Uint64s(dm::tensor::Uint64Array { array: a })),
            shape: shape.iter().map(|d| *d as i32).collect(),
        },
        HostValues::Bool(a) => tensor::bools(a, &shape),
    }
}

fn check_range(v: &HostVar, i: usize, x: f64) -> Result<(), ServerError> {
    if x.is_nan() || v.min.is_some_and(|lo| x < lo) || v.max.is_some_and(|hi| x > hi) {
        return Err(ServerError::InvalidArgument(format!(
            "{} = {x} (element {i}): outside {}..={}",
            v.name,
            v.min.unwrap_or(f64::NEG_INFINITY),
            v.max.unwrap_or(f64::INFINITY)
        )));
    }
    Ok(())
}

/// The values of an action (or a setting) for variable `v`: its type, shape (broadcast and
/// one inferred dimension as for the soccer worlds) and range.
fn values_of(v: &HostVar, t: &dm::Tensor) -> Result<HostValues, ServerError> {
    let what = format!("{:?}", v.name);
    let want: Vec<usize> = if v.dims.is_empty() {
        vec![]
    } else {
        v.dims.clone()
    };
    let wrong = || {
        ServerError::InvalidArgument(format!(
            "{what}: the spec's type is {}, the tensor holds another",
            dtype(v.ty).as_str_name()
        ))
    };
    let vals = match (v.ty, &t.payload) {
        (HostType::Float32, Some(Payload::Floats(a))) => {
            HostValues::F32(tensor::elements(&what, &a.array, &t.shape, &want)?)
        }
        (HostType::Float64, Some(Payload::Doubles(a))) => {
            HostValues::F64(tensor::elements(&what, &a.array, &t.shape, &want)?)
        }
        (HostType::Int32, Some(Payload::Int32s(a))) => {
            HostValues::I32(tensor::elements(&what, &a.array, &t.shape, &want)?)
        }
        (HostType::UInt64, Some(Payload::Uint64s(a))) => {
            HostValues::U64(tensor::elements(&what, &a.array, &t.shape, &want)?)
        }
        (HostType::Boolean, Some(Payload::Bools(a))) => {
            HostValues::Bool(tensor::elements(&what, &a.array, &t.shape, &want)?)
        }
        _ => return Err(wrong()),
    };
    let xs: Vec<f64> = match &vals {
        HostValues::F32(a) => a.iter().map(|x| *x as f64).collect(),
        HostValues::F64(a) => a.clone(),
        HostValues::I32(a) => a.iter().map(|x| *x as f64).collect(),
        HostValues::U64(a) => a.iter().map(|x| *x as f64).collect(),
        HostValues::Bool(_) => Vec::new(),
    };
    for (i, x) in xs.into_iter().enumerate() {
        if matches!(v.ty, HostType::Float32 | HostType::Float64) && !x.is_finite() {
            return Err(ServerError::InvalidArgument(format!(
                "{} = {x} (element {i}): not finite",
                v.name
            )));
        }
        check_range(v, i, x)?;
    }
    Ok(vals)
}

/// A parameter setting: a scalar of the parameter's type, any integer payload for integer
/// parameters and any number for float ones.
fn parameter(v: &HostVar, key: &str, t: &dm::Tensor) -> Result<HostValues, ServerError> {
    if !v.dims.is_empty() {
        return values_of(v, t);
    }
    let x: f64 = match v.ty {
        HostType::Boolean => return Ok(HostValues::Bool(vec![tensor::setting_bool(key, t)?])),
        HostType::UInt64 => return Ok(HostValues::U64(vec![tensor::setting_u64(key, t)?])),
        HostType::Int32 => match &t.payload {
            Some(Payload::Int32s(a)) if a.array.len() == 1 => a.array[0] as f64,
            Some(Payload::Int64s(a)) if a.array.len() == 1 => a.array[0] as f64,
            _ => tensor::setting_u64(key, t)? as f64,
        },
        HostType::Float32 | HostType::Float64 => match &t.payload {
            Some(Payload::Doubles(a)) if a.array.len() == 1 => a.array[0],
            _ => tensor::setting_f32(key, t)? as f64,
        },
    };
    if !x.is_finite() {
        return Err(ServerError::InvalidArgument(format!(
            "setting {key:?}: {x} is not finite"
        )));
    }
    check_range(v, 0, x)?;
    Ok(match v.ty {
        HostType::Int32 => {
            let i = i32::try_from(x as i64).map_err(|_| {
                ServerError::InvalidArgument(format!("setting {key:?}: {x} does not fit Int32"))
            })?;
            HostValues::I32(vec![i])
        }
        HostType::Float32 => HostValues::F32(vec![x as f32]),
        _ => HostValues::F64(vec![x]),
    })
}

impl FmuConnection {
    pub fn new(worlds: Arc<FmuWorlds>) -> FmuConnection {
        FmuConnection {
            worlds,
            joined: None,
        }
    }

    /// Is this connection on an FMU world?
    pub fn joined(&self) -> bool {
        self.joined.is_some()
    }

    /// Answers `req` when it is about an FMU world; `native_joined` says whether the
    /// connection has joined a soccer world.
    pub async fn route(&mut self, req: Req, native_joined: bool) -> Routed {
        let ours = match &req {
            Req::CreateWorld(r) => r.settings.contains_key("fmu"),
            Req::JoinWorld(r) => self.worlds.get(&r.world_name).is_some(),
            Req::Step(_) | Req::Reset(_) | Req::LeaveWorld(_) => self.joined.is_some(),
            Req::ResetWorld(r) => self.worlds.get(&r.world_name).is_some(),
            Req::DestroyWorld(r) => self.worlds.get(&r.world_name).is_some(),
            Req::Extension(_) => false,
        };
        if !ours {
            return Routed::Native(req);
        }
        let worlds = self.worlds.clone();
        let out = match req {
            Req::CreateWorld(r) => self.create(r).await.map(Resp::CreateWorld),
            Req::JoinWorld(r) => self.join(r, native_joined).map(Resp::JoinWorld),
            Req::Step(r) => self.step(r).await.map(Resp::Step),
            Req::Reset(r) => self.reset(r).await.map(Resp::Reset),
            Req::LeaveWorld(_) => {
                self.leave();
                Ok(Resp::LeaveWorld(dm::LeaveWorldResponse {}))
            }
            Req::ResetWorld(r) => self.reset_world(r).await.map(Resp::ResetWorld),
            Req::DestroyWorld(r) => self.destroy(&worlds, r).map(Resp::DestroyWorld),
            Req::Extension(_) => Err(ServerError::Internal("unrouted extension".into())),
        };
        if let Err(e) = &out {
            tracing::warn!(error = %e, "FMU world request refused");
        }
        Routed::Done(out)
    }

    async fn create(
        &mut self,
        r: dm::CreateWorldRequest,
    ) -> Result<dm::CreateWorldResponse, ServerError> {
        let name_t = &r.settings["fmu"];
        let fmu = self
            .worlds
            .catalog
            .get(tensor::setting_str("fmu", name_t)?)?;
        let mut keys: Vec<&String> = r.settings.keys().filter(|k| *k != "fmu").collect();
        keys.sort();
        let mut params = Vec::new();
        for key in keys {
            let var = fmu
                .description
                .vars
                .iter()
                .find(|v| &v.name == key && v.causality == HostCausality::Parameter)
                .ok_or_else(|| {
                    let known: Vec<&str> = fmu
                        .description
                        .vars
                        .iter()
                        .filter(|v| v.causality == HostCausality::Parameter)
                        .map(|v| v.name.as_str())
                        .collect();
                    ServerError::InvalidArgument(format!(
                        "CreateWorld: unknown setting {key:?} for FMU {} (known: fmu, {})",
                        fmu.name,
                        known.join(", ")
                    ))
                })?;
            params.push((var.vr, parameter(var, key, &r.settings[key])?));
        }
        let n = self
            .worlds
            .next
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let id = format!("fmu-{}-{n}", fmu.name);
        if self.worlds.worlds.lock().map(|w| w.len()).unwrap_or(0) >= MAX_FMU_WORLDS {
            return Err(ServerError::ResourceExhausted(format!(
                "{MAX_FMU_WORLDS} FMU worlds are open: destroy one first"
            )));
        }
        let inst_name = id.clone();
        let world = tokio::task::spawn_blocking(move || FmuWorld::new(fmu, &inst_name, params))
            .await
            .map_err(|e| ServerError::Internal(format!("CreateWorld: {e}")))??;
        if let Ok(mut w) = self.worlds.worlds.lock() {
            w.insert(id.clone(), Arc::new(Mutex::new(world)));
        }
        tracing::info!(world = %id, "FMU world created over dm_env_rpc");
        Ok(dm::CreateWorldResponse { world_name: id })
    }

    fn join(
        &mut self,
        r: dm::JoinWorldRequest,
        native_joined: bool,
    ) -> Result<dm::JoinWorldResponse, ServerError> {
        if native_joined || self.joined.is_some() {
            return Err(ServerError::FailedPrecondition(
                "this connection has joined a world already: one world a connection (leave it first)"
                    .into(),
            ));
        }
        if let Some(k) = r.settings.keys().min() {
            return Err(ServerError::InvalidArgument(format!(
                "JoinWorld: unknown setting {k:?} (an FMU world takes none)"
            )));
        }
        let arc = self
            .worlds
            .get(&r.world_name)
            .ok_or_else(|| ServerError::NotFound(format!("no world {:?}", r.world_name)))?;
        let specs = {
            let w = lock(&arc)?;
            specs(&w.fmu)
        };
        self.joined = Some(FmuJoined {
            world: r.world_name,
            arc,
            running: false,
        });
        Ok(dm::JoinWorldResponse { specs: Some(specs) })
    }

    async fn step(&mut self, r: dm::StepRequest) -> Result<dm::StepResponse, ServerError> {
        let j = self
            .joined
            .as_mut()
            .ok_or_else(|| ServerError::FailedPrecondition("not joined".into()))?;
        let arc = j.arc.clone();
        let running = j.running;
        let (state, observations) = tokio::task::spawn_blocking(move || {
            let mut w = lock(&arc)?;
            let outs: Vec<HostVar> = outputs(&w.fmu).into_iter().cloned().collect();
            let mut uids = Vec::new();
            for uid in &r.requested_observations {
                if *uid == 0 || *uid as usize > outs.len() {
                    return Err(ServerError::InvalidArgument(format!(
                        "observation UID {uid} is not in the observation spec (UIDs 1..={})",
                        outs.len()
                    )));
                }
                if !uids.contains(uid) {
                    uids.push(*uid);
                }
            }
            let state = if !running {
                // a new sequence: actions are not looked at; an ended FMU starts again
                if w.over() {
                    w.restart()?;
                }
                dm::EnvironmentStateType::Running
            } else {
                let ins: Vec<HostVar> = inputs(&w.fmu).into_iter().cloned().collect();
                let mut sets = Vec::new();
                let mut keys: Vec<&u64> = r.actions.keys().collect();
                keys.sort();
                for uid in keys {
                    let v = uid
                        .checked_sub(1)
                        .and_then(|i| ins.get(i as usize))
                        .ok_or_else(|| {
                            ServerError::InvalidArgument(format!(
                                "action UID {uid} is not in the action spec (UIDs 1..={})",
                                ins.len()
                            ))
                        })?;
                    sets.push((v.vr, values_of(v, &r.actions[uid])?));
                }
                for (vr, vals) in &sets {
                    w.set(*vr, vals)?;
                }
                if w.step()? {
                    dm::EnvironmentStateType::Terminated
                } else {
                    dm::EnvironmentStateType::Running
                }
            };
            let mut obs = HashMap::new();
            for uid in uids {
                let v = &outs[uid as usize - 1];
                obs.insert(uid, tensor_of(w.get(v)?, &v.dims));
            }
            Ok((state, obs))
        })
        .await
        .map_err(|e| ServerError::Internal(format!("Step: {e}")))??;
        if let Some(j) = self.joined.as_mut() {
            j.running = state == dm::EnvironmentStateType::Running;
        }
        Ok(dm::StepResponse {
            state: state as i32,
            observations,
        })
    }

    async fn reset(&mut self, r: dm::ResetRequest) -> Result<dm::ResetResponse, ServerError> {
        if let Some(k) = r.settings.keys().min() {
            return Err(ServerError::InvalidArgument(format!(
                "Reset: unknown setting {k:?} (known: none)"
            )));
        }
        let j = self
            .joined
            .as_mut()
            .ok_or_else(|| ServerError::FailedPrecondition("not joined".into()))?;
        let arc = j.arc.clone();
        let specs = tokio::task::spawn_blocking(move || {
            let mut w = lock(&arc)?;
            w.restart()?;
            Ok::<_, ServerError>(specs(&w.fmu))
        })
        .await
        .map_err(|e| ServerError::Internal(format!("Reset: {e}")))??;
        if let Some(j) = self.joined.as_mut() {
            j.running = false;
        }
        Ok(dm::ResetResponse { specs: Some(specs) })
    }

    async fn reset_world(
        &mut self,
        r: dm::ResetWorldRequest,
    ) -> Result<dm::ResetWorldResponse, ServerError> {
        if let Some(k) = r.settings.keys().min() {
            return Err(ServerError::InvalidArgument(format!(
                "ResetWorld: unknown setting {k:?} (known: none)"
            )));
        }
        let arc = self
            .worlds
            .get(&r.world_name)
            .ok_or_else(|| ServerError::NotFound(format!("no world {:?}", r.world_name)))?;
        tokio::task::spawn_blocking(move || lock(&arc)?.restart().map_err(ServerError::from))
            .await
            .map_err(|e| ServerError::Internal(format!("ResetWorld: {e}")))??;
        if let Some(j) = self.joined.as_mut().filter(|j| j.world == r.world_name) {
            j.running = false;
        }
        Ok(dm::ResetWorldResponse {})
    }

    fn destroy(
        &mut self,
        worlds: &FmuWorlds,
        r: dm::DestroyWorldRequest,
    ) -> Result<dm::DestroyWorldResponse, ServerError> {
        if self
            .joined
            .as_ref()
            .is_some_and(|j| j.world == r.world_name)
        {
            return Err(ServerError::FailedPrecondition(format!(
                "this connection has joined world {:?}: leave it before destroying it",
                r.world_name
            )));
        }
        if let Ok(mut w) = worlds.worlds.lock() {
            w.remove(&r.world_name);
        }
        tracing::info!(world = %r.world_name, "FMU world destroyed over dm_env_rpc");
        Ok(dm::DestroyWorldResponse {})
    }

    /// Leaves the joined FMU world, if any.
    pub fn leave(&mut self) {
        self.joined = None;
    }
}

fn lock(arc: &WorldArc) -> Result<std::sync::MutexGuard<'_, FmuWorld>, ServerError> {
    arc.lock()
        .map_err(|_| ServerError::Internal("an FMU world's lock is poisoned".into()))
}
