//! `Learner`: the algorithm behind one enum (VD methods or COMA), with acting, updating and
//! checkpointing in one place. Beside it: replay, training batches, target networks, the
//! target values kept between copies (`target_cache`), the TD helpers (`td`), and the learners
//! themselves.

pub mod batch;
pub mod coma;
pub mod replay;
pub mod target;
pub mod target_cache;
pub mod td;
pub mod value_decomposition;

use candle_core::Device;
use rand::Rng;

use soccer_world::{N_ACTIONS, N_ROLES};

use crate::config::{Algo, LearnConfig, TrainConfig};
use crate::learners::batch::TrainBatch;
use crate::learners::coma::{softmax, ComaLearner};
use crate::learners::replay::{Replay, Window};
use crate::learners::value_decomposition::{Mixing, UpdateStats, VdLearner};
use crate::nets::adam::Adam;
use crate::nets::agents::{epsilon_greedy, AgentSet};
use crate::nets::mixer::{sorted_vars, TensorAdam};
use crate::tensor_dict::TensorDict;

/// The algorithm being trained.
#[derive(Debug)]
pub enum Learner {
    Vd(Box<VdLearner>),
    Coma(Box<ComaLearner>),
}

fn save_adam(d: &mut TensorDict, name: &str, a: &Adam) -> crate::Result<()> {
    d.put_vec(format!("{name}.m"), &a.m)?;
    d.put_vec(format!("{name}.v"), &a.v)?;
    d.put_vec(format!("{name}.t"), &[a.t as f32])?;
    Ok(())
}

fn load_adam(d: &TensorDict, name: &str, a: &mut Adam) -> crate::Result<()> {
    a.m = d.get_vec(&format!("{name}.m"), a.m.len())?;
    a.v = d.get_vec(&format!("{name}.v"), a.v.len())?;
    a.t = d.get_vec(&format!("{name}.t"), 1)?[0] as u64;
    Ok(())
}

fn save_tensor_adam(d: &mut TensorDict, name: &str, a: &TensorAdam) -> crate::Result<()> {
    for (i, (m, v)) in a.m.iter().zip(&a.v).enumerate() {
        d.put(format!("{name}.m.{i}"), m);
        d.put(format!("{name}.v.{i}"), v);
    }
    d.put_vec(format!("{name}.t"), &[a.t as f32])
}

fn load_tensor_adam(d: &TensorDict, name: &str, a: &mut TensorAdam) -> crate::Result<()> {
    for i in 0..a.m.len() {
        a.m[i] = d.get(&format!("{name}.m.{i}"))?.clone();
        a.v[i] = d.get(&format!("{name}.v.{i}"))?.clone();
    }
    a.t = d.get_vec(&format!("{name}.t"), 1)?[0] as u64;
    Ok(())
}

fn save_map(d: &mut TensorDict, name: &str, map: &candle_nn::VarMap) {
    for (k, v) in sorted_vars(map) {
        d.put(format!("{name}.{k}"), v.as_tensor());
    }
}

fn load_map(d: &TensorDict, name: &str, map: &candle_nn::VarMap) -> crate::Result<()> {
    for (k, v) in sorted_vars(map) {
        let t = d.get(&format!("{name}.{k}"))?;
        if t.dims() != v.dims() {
            return Err(crate::Error::Tensors(format!(
                "tensor `{name}.{k}` has shape {:?}, this network needs {:?}",
                t.dims(),
                v.dims()
            )));
        }
        v.set(t)?;
    }
    Ok(())
}

/// Saves an agent set's three role networks under `name`.
/// An action from an agent's network output: ε-greedy on Q values, or (`on_policy`, COMA) a
/// sample of the policy mixed with ε of uniform.
pub fn act(on_policy: bool, out: &[f32], eps: f32, rng: &mut impl Rng) -> u8 {
    if !on_policy {
        return epsilon_greedy(out, eps, rng);
    }
    let mut p = [0.0; N_ACTIONS];
    softmax(out, &mut p);
    let x: f32 = rng.random();
    let mut acc = 0.0;
    for (k, pk) in p.iter().enumerate() {
        acc += (1.0 - eps) * pk + eps / N_ACTIONS as f32;
        if x < acc {
            return k as u8;
        }
    }
    (N_ACTIONS - 1) as u8
}

pub fn save_agents(d: &mut TensorDict, name: &str, a: &AgentSet) -> crate::Result<()> {
    for r in 0..N_ROLES {
        d.put_vec(format!("{name}.{}", AgentSet::role_name(r)), &a.params[r])?;
    }
    Ok(())
}

/// Loads an agent set's parameters saved by `save_agents`.
pub fn load_agents(d: &TensorDict, name: &str, a: &mut AgentSet) -> crate::Result<()> {
    for r in 0..N_ROLES {
        a.params[r] = d.get_vec(
            &format!("{name}.{}", AgentSet::role_name(r)),
            a.net.n_params(),
        )?;
    }
    Ok(())
}

impl Learner {
    pub fn new(
        cfg: &TrainConfig,
        device: &Device,
        rng: &mut impl Rng,
    ) -> candle_core::Result<Learner> {
        let learn = LearnConfig {
            target: cfg.target_in_updates(),
            ..cfg.learn.clone()
        };
        Ok(match cfg.algo {
            Algo::Coma => Learner::Coma(Box::new(ComaLearner::new(
                cfg.agent, &cfg.net, &learn, device, rng,
            )?)),
            algo => Learner::Vd(Box::new(VdLearner::new(
                algo, cfg.agent, &cfg.net, &learn, device, rng,
            )?)),
        })
    }

    /// The acting networks.
    pub fn agents(&self) -> &AgentSet {
        match self {
            Learner::Vd(l) => &l.online,
            Learner::Coma(l) => &l.actor,
        }
    }

    /// Updates done.
    pub fn updates(&self) -> u64 {
        match self {
            Learner::Vd(l) => l.updates,
            Learner::Coma(l) => l.updates,
        }
    }

    /// Does it learn from the latest windows only?
    pub fn on_policy(&self) -> bool {
        matches!(self, Learner::Coma(_))
    }

    pub fn update(
        &mut self,
        replay: &Replay,
        batch: usize,
        scale: f32,
        rng: &mut impl Rng,
    ) -> crate::Result<UpdateStats> {
        Ok(match self {
            Learner::Vd(l) => {
                let ids = replay.sample_ids(batch, rng);
                let eps: Vec<&Window> = ids.iter().map(|(_, e)| *e).collect();
                l.update_windows(
                    &TrainBatch::new(&eps, l.chunks, scale),
                    &ids,
                    replay.oldest_id(),
                )?
            }
            Learner::Coma(l) => {
                l.update(&TrainBatch::new(&replay.latest(batch), l.chunks, scale))?
            }
        })
    }

    /// Every weight and optimizer moment.
    pub fn save(&self, d: &mut TensorDict) -> crate::Result<()> {
        match self {
            Learner::Vd(l) => {
                save_agents(d, "agents", &l.online)?;
                save_agents(d, "target", &l.target)?;
                for r in 0..N_ROLES {
                    save_adam(d, &format!("adam_team.{r}"), &l.team_opt[r])?;
                    save_adam(d, &format!("adam_role.{r}"), &l.role_opt[r])?;
                }
                if let Mixing::Hyper {
                    online: m,
                    target: t,
                    opt: o,
                } = &l.mixing
                {
                    save_map(d, "mixer", &m.map);
                    save_map(d, "target_mixer", &t.map);
                    save_tensor_adam(d, "adam_mixer", o)?;
                }
                d.put_vec("updates", &[l.updates as f32])?;
            }
            Learner::Coma(l) => {
                save_agents(d, "agents", &l.actor)?;
                for r in 0..N_ROLES {
                    save_adam(d, &format!("adam_actor.{r}"), &l.actor_opt[r])?;
                }
                let (c, t) = l.critic_maps();
                save_map(d, "critic", c);
                save_map(d, "target_critic", t);
                save_tensor_adam(d, "adam_critic", &l.critic_opt)?;
                d.put_vec("updates", &[l.updates as f32])?;
            }
        }
        Ok(())
    }

    /// Restores what `save` wrote; refuses tensors of the wrong shape.
    pub fn load(&mut self, d: &TensorDict) -> crate::Result<()> {
        let updates = d.get_vec("updates", 1)?[0] as u64;
        match self {
            Learner::Vd(l) => {
                load_agents(d, "agents", &mut l.online)?;
                load_agents(d, "target", &mut l.target)?;
                for r in 0..N_ROLES {
                    load_adam(d, &format!("adam_team.{r}"), &mut l.team_opt[r])?;
                    load_adam(d, &format!("adam_role.{r}"), &mut l.role_opt[r])?;
                }
                if let Mixing::Hyper {
                    online: m,
                    target: t,
                    opt: o,
                } = &mut l.mixing
                {
                    load_map(d, "mixer", &m.map)?;
                    load_map(d, "target_mixer", &t.map)?;
                    load_tensor_adam(d, "adam_mixer", o)?;
                }
                l.updates = updates;
                l.target_cache.clear();
            }
            Learner::Coma(l) => {
                load_agents(d, "agents", &mut l.actor)?;
                for r in 0..N_ROLES {
                    load_adam(d, &format!("adam_actor.{r}"), &mut l.actor_opt[r])?;
                }
                let (c, t) = l.critic_maps();
                load_map(d, "critic", c)?;
                load_map(d, "target_critic", t)?;
                load_tensor_adam(d, "adam_critic", &mut l.critic_opt)?;
                l.updates = updates;
            }
        }
        Ok(())
    }
}

/// Reads only the acting networks of a checkpoint (an opponent of any algorithm).
pub fn agents_from(d: &TensorDict, template: &AgentSet) -> crate::Result<AgentSet> {
    let mut a = template.clone();
    load_agents(d, "agents", &mut a)?;
    Ok(a)
}
