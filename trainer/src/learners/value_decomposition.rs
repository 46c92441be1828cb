//! One value-decomposition learner with a swappable mixer: VDN (sum of the five agents), QMIX
//! (hypernetwork mixer over the five agents) and TSHCT (stage 1: one optimizer per role on
//! the role target; stage 2: the mixer over the three role values on the team target).

use std::time::Instant;

use candle_core::{Device, Tensor, Var};
use rand::Rng;
use rayon::prelude::*;

use soccer_world::{N_ACTIONS, N_ROLES, ROBOTS_PER_TEAM, STATE_DIM, STOP_ACTION};

use crate::config::{Algo, LearnConfig, Stage2, TargetUpdate};
use crate::learners::batch::{TrainBatch, Unroll};
use crate::learners::replay::Window;
use crate::learners::target::{follow_map, follow_vec};
use crate::learners::target_cache::TargetCache;
use crate::learners::td::{clip, sum_sq, summed_td};
use crate::nets::adam::Adam;
use crate::nets::agents::{argmax, AgentSet, ALL_SLOTS, SLOT_ROLE};
use crate::nets::flat_mixer::FlatMixer;
use crate::nets::mixer::{copy_vars, sorted_vars, MixerConfig, MixerNet, TensorAdam};
use crate::nets::qnet::AgentKind;
use crate::nets::NetConfig;

/// What one update measured.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateStats {
    /// Team (or VDN/QMIX total) TD loss.
    pub team_loss: f32,
    /// TSHCT stage-1 TD loss per role.
    pub role_loss: [f32; N_ROLES],
    /// Mean chosen Q_tot.
    pub q_mean: f32,
    /// Gradient norm before clipping (team stage).
    pub grad_norm: f32,
}

/// Wall-clock milliseconds of the updates so far, by phase: the agent networks' forward and
/// backward passes through time, the mixer (forward, target and backward), and in `total` the
/// whole updates (the rest is gathering, TD targets, clipping and Adam).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhaseTimes {
    pub forward: f64,
    pub backward: f64,
    pub mixer: f64,
    pub total: f64,
    pub updates: u64,
}

impl PhaseTimes {
    /// Mean milliseconds per update: (forward, backward, mixer, rest).
    pub fn per_update(&self) -> (f64, f64, f64, f64) {
        let n = self.updates.max(1) as f64;
        let rest = self.total - self.forward - self.backward - self.mixer;
        (
            self.forward / n,
            self.backward / n,
            self.mixer / n,
            rest / n,
        )
    }
}

/// Runs `f`, adding its wall-clock milliseconds to `acc`.
fn timed<R>(acc: &mut f64, f: impl FnOnce() -> R) -> R {
    let t0 = Instant::now();
    let out = f();
    *acc += t0.elapsed().as_secs_f64() * 1e3;
    out
}

/// How the agents' values combine, with the networks that combine them.
// one per learner: the size of the data-less variant does not matter
#[allow(clippy::large_enum_variant)]
pub enum Mixing {
    /// VDN: the sum of the five agents' values.
    Sum,
    /// QMIX (over the five agents) and TSHCT's team stage (over the three roles): a monotonic
    /// hypernetwork mixer, its target copy and its optimizer.
    Hyper {
        online: MixerNet,
        target: MixerNet,
        opt: TensorAdam,
    },
}

/// Online and target networks and the optimizers of a value-decomposition method.
pub struct VdLearner {
    pub algo: Algo,
    pub cfg: LearnConfig,
    pub online: AgentSet,
    pub target: AgentSet,
    pub mixing: Mixing,
    /// Agent optimizers of the team stage (VDN, QMIX, TSHCT stage 2), per role.
    pub team_opt: [Adam; N_ROLES],
    /// TSHCT stage-1 optimizers, one per role.
    pub role_opt: [Adam; N_ROLES],
    pub updates: u64,
    pub chunks: usize,
    /// Where the updates' time went (not saved in checkpoints).
    pub phases: PhaseTimes,
    /// Target networks' Q values of replay windows (not saved: recomputed on demand).
    pub target_cache: TargetCache,
    on: Unroll,
    tg: Unroll,
    /// The target networks' Q values at each (b, t, slot)'s next step, b × t × 5 × A.
    tnext: Vec<f32>,
}

impl std::fmt::Debug for VdLearner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VdLearner")
            .field("algo", &self.algo)
            .field("updates", &self.updates)
            .finish_non_exhaustive()
    }
}

/// Per-(b, t, slot) values gathered from an unroll.
struct Gathered {
    /// Q of the chosen action, b × t × 5.
    chosen: Vec<f32>,
    /// Target Q of the next step's (double-Q) greedy action, b × t × 5.
    next: Vec<f32>,
}

impl VdLearner {
    pub fn new(
        algo: Algo,
        agent: AgentKind,
        net: &NetConfig,
        cfg: &LearnConfig,
        device: &Device,
        rng: &mut impl Rng,
    ) -> candle_core::Result<VdLearner> {
        let online = AgentSet::new(agent, net, rng);
        let target = online.clone();
        let n_params = online.net.n_params();
        let n_in = match algo {
            Algo::Vdn => 0,
            Algo::Qmix => ROBOTS_PER_TEAM,
            Algo::Tshct => N_ROLES,
            Algo::Coma => {
                return Err(candle_core::Error::Msg(
                    "COMA has its own learner, not a value-decomposition one".into(),
                ))
            }
        };
        let mixing = if n_in > 0 {
            let mcfg = MixerConfig {
                n_agents: n_in,
                state_dim: STATE_DIM,
                embed: net.mixer_embed,
                hyper_hidden: net.hyper_hidden,
            };
            let m = MixerNet::new(mcfg, device, rng)?;
            let t = MixerNet::new(mcfg, device, rng)?;
            copy_vars(&m.map, &t.map)?;
            let vars: Vec<Var> = sorted_vars(&m.map).into_iter().map(|(_, v)| v).collect();
            let opt = TensorAdam::new(&vars, cfg.lr as f64)?;
            Mixing::Hyper {
                online: m,
                target: t,
                opt,
            }
        } else {
            Mixing::Sum
        };
        Ok(VdLearner {
            algo,
            cfg: cfg.clone(),
            online,
            target,
            mixing,
            team_opt: std::array::from_fn(|_| Adam::new(n_params, cfg.lr)),
            role_opt: std::array::from_fn(|_| Adam::new(n_params, cfg.lr)),
            updates: 0,
            // two chunks a thread: smaller jobs balance better over the threads (and beside
            // the games when acting overlaps) than one each; in paired runs here from 1.5%
            // slower to 3.5% faster (TSHCT), 2-3.5% faster (QMIX)
            chunks: 2 * rayon::current_num_threads().max(1),
            phases: PhaseTimes::default(),
            target_cache: TargetCache::default(),
            on: Unroll::default(),
            tg: Unroll::values_only(),
            tnext: Vec::new(),
        })
    }

    fn gather(&self, batch: &TrainBatch) -> Gathered {
        let (b, t) = (batch.b, batch.t);
        let mut chosen = vec![0.0; b * t * ROBOTS_PER_TEAM];
        let mut next = vec![0.0; b * t * ROBOTS_PER_TEAM];
        for e in 0..b {
            for s in 0..t {
                if batch.mask[e * t + s] == 0.0 {
                    continue;
                }
                for slot in 0..ROBOTS_PER_TEAM {
                    let i = (e * t + s) * ROBOTS_PER_TEAM + slot;
                    let u = batch.actions[i] as usize;
                    chosen[i] = self.on.q_at(batch, e, slot, s)[u];
                    let tq = &self.tnext[i * N_ACTIONS..(i + 1) * N_ACTIONS];
                    // a robot the rules hold next may only stop: its max runs over that alone
                    next[i] = if batch.is_frozen(e, s + 1, slot) {
                        tq[STOP_ACTION as usize]
                    } else if self.cfg.double_q {
                        tq[argmax(self.on.q_at(batch, e, slot, s + 1))]
                    } else {
                        tq[argmax(tq)]
                    };
                }
            }
        }
        Gathered { chosen, next }
    }

    /// Scatters ∂L/∂Q(chosen) into the unroll's layout.
    fn scatter(&self, batch: &TrainBatch, dchosen: &[f32]) -> [Vec<Vec<f32>>; N_ROLES] {
        let mut dq = self.on.zeros_like();
        let t = batch.t;
        for e in 0..batch.b {
            for s in 0..t {
                for slot in 0..ROBOTS_PER_TEAM {
                    let i = (e * t + s) * ROBOTS_PER_TEAM + slot;
                    if dchosen[i] == 0.0 {
                        continue;
                    }
                    let (r, c, row) = batch.row(e, slot);
                    let rows = batch.rows(r, c);
                    dq[r][c][(s * rows + row) * N_ACTIONS + batch.actions[i] as usize] +=
                        dchosen[i];
                }
            }
        }
        dq
    }

    /// States s_t and s_{t+1} for every (b, t), rows of STATE_DIM.
    fn states(&self, batch: &TrainBatch) -> (Vec<f32>, Vec<f32>) {
        let (b, t) = (batch.b, batch.t);
        let mut now = Vec::with_capacity(b * t * STATE_DIM);
        let mut nxt = Vec::with_capacity(b * t * STATE_DIM);
        for e in 0..b {
            let base = e * (t + 1) * STATE_DIM;
            now.extend_from_slice(&batch.state[base..base + t * STATE_DIM]);
            nxt.extend_from_slice(&batch.state[base + STATE_DIM..base + (t + 1) * STATE_DIM]);
        }
        (now, nxt)
    }

    /// One training iteration on `batch`: (TSHCT) stage 1 then the team stage, in series.
    /// The target networks run over the whole batch.
    pub fn update(&mut self, batch: &TrainBatch) -> candle_core::Result<UpdateStats> {
        let started = Instant::now();
        self.forward_both(batch);
        self.update_after_forward(batch, started)
    }

    /// Does [`update_windows`](Self::update_windows) keep target values between updates? With
    /// `cache_targets`, under a hard copy every N > 1 updates (Polyak averaging changes the
    /// targets every update).
    pub fn caches_targets(&self) -> bool {
        self.target_version().is_some()
    }

    /// Hard copies of the online networks into the target ones so far (the target networks
    /// of update number `updates + 1` are the copy after update `every · version`, or the
    /// initial ones).
    fn target_version(&self) -> Option<u64> {
        if !self.cfg.cache_targets {
            return None;
        }
        match self.cfg.target {
            TargetUpdate::Hard { every } if every > 1 => Some(self.updates / every),
            _ => None,
        }
    }

    /// [`update`](Self::update) on the windows `eps` of a replay, by id, laid out in `batch`
    /// (`TrainBatch::new` of the same windows in the same order); `oldest` is the replay's
    /// oldest id. Where targets are cached, only the windows not in the cache run through the
    /// target networks, each alone; the numbers are those of computing every window alone.
    pub fn update_windows(
        &mut self,
        batch: &TrainBatch,
        eps: &[(u64, &Window)],
        oldest: u64,
    ) -> candle_core::Result<UpdateStats> {
        let Some(version) = self.target_version() else {
            return self.update(batch);
        };
        let started = Instant::now();
        let mut ms = 0.0;
        timed(&mut ms, || {
            self.cached_targets(batch, eps, oldest, version);
            self.on.forward(&self.online, batch);
        });
        self.phases.forward += ms;
        self.update_after_forward(batch, started)
    }

    /// Computes the target values of those of `eps` the cache lacks (where targets are
    /// cached; a warm start, as for a benchmark of the steady state); returns how many.
    pub fn prefetch_targets(&mut self, eps: &[(u64, &Window)], oldest: u64) -> usize {
        match self.target_version() {
            Some(version) => self.fill_cache(eps, oldest, version),
            None => 0,
        }
    }

    /// Fills `tnext` from the cache, computing the windows it lacks.
    fn cached_targets(
        &mut self,
        batch: &TrainBatch,
        eps: &[(u64, &Window)],
        oldest: u64,
        version: u64,
    ) {
        self.fill_cache(eps, oldest, version);
        let cache = &self.target_cache;
        let (t, a) = (batch.t, N_ACTIONS);
        self.tnext.resize(batch.b * t * ROBOTS_PER_TEAM * a, 0.0);
        for (e, (id, ep)) in eps.iter().enumerate() {
            let q = cache.values(*id);
            for s in 0..ep.len {
                let at = (e * t + s) * ROBOTS_PER_TEAM * a;
                let from = (s + 1) * ROBOTS_PER_TEAM * a;
                self.tnext[at..at + ROBOTS_PER_TEAM * a]
                    .copy_from_slice(&q[from..from + ROBOTS_PER_TEAM * a]);
            }
        }
    }

    /// Drops what is stale and computes what `eps` lack (`TargetCache::fill`).
    fn fill_cache(&mut self, eps: &[(u64, &Window)], oldest: u64, version: u64) -> usize {
        self.target_cache.fill(&self.target, eps, oldest, version)
    }

    /// The target and online networks over `batch`, together; `tnext` from the target's.
    fn forward_both(&mut self, batch: &TrainBatch) {
        let (on, tg) = (&mut self.on, &mut self.tg);
        let (online, target) = (&self.online, &self.target);
        timed(&mut self.phases.forward, || {
            Unroll::forward_all(&mut [(tg, target), (on, online)], batch)
        });
        let (t, a) = (batch.t, N_ACTIONS);
        self.tnext.resize(batch.b * t * ROBOTS_PER_TEAM * a, 0.0);
        for e in 0..batch.b {
            for s in 0..t {
                if batch.mask[e * t + s] == 0.0 {
                    continue;
                }
                for slot in 0..ROBOTS_PER_TEAM {
                    let at = ((e * t + s) * ROBOTS_PER_TEAM + slot) * a;
                    self.tnext[at..at + a].copy_from_slice(self.tg.q_at(batch, e, slot, s + 1));
                }
            }
        }
    }

    fn update_after_forward(
        &mut self,
        batch: &TrainBatch,
        started: Instant,
    ) -> candle_core::Result<UpdateStats> {
        let mut stats = UpdateStats::default();
        let mut before = None;
        if self.algo == Algo::Tshct {
            if self.cfg.stage2 == Stage2::Reuse {
                // stage 2 backpropagates through stage 1's pass: at stage 1's weights
                before = Some(self.online.params.clone());
            }
            stats.role_loss = self.stage_one_unrolled(batch, &[0, 1, 2]);
            if before.is_none() {
                timed(&mut self.phases.forward, || {
                    self.on.forward(&self.online, batch)
                });
            }
        }
        self.team_stage_at(batch, &mut stats, before)?;
        self.updates += 1;
        self.update_targets()?;
        self.phases.total += started.elapsed().as_secs_f64() * 1e3;
        self.phases.updates += 1;
        Ok(stats)
    }

    /// TSHCT stage 1 alone for `roles` (tests): returns each role's TD loss.
    pub fn stage_one(&mut self, batch: &TrainBatch, roles: &[usize]) -> [f32; N_ROLES] {
        self.forward_both(batch);
        self.stage_one_unrolled(batch, roles)
    }

    /// The team stage alone (tests): mixer (or sum) on the total reward, all agents.
    pub fn team_stage(&mut self, batch: &TrainBatch) -> candle_core::Result<UpdateStats> {
        self.forward_both(batch);
        let mut stats = UpdateStats::default();
        self.team_stage_at(batch, &mut stats, None)?;
        Ok(stats)
    }

    /// The team stage on the unroll in `self.on`; its gradient is taken at the agents' weights
    /// `at` (those the unroll ran with, when they are not the current ones) and applied to the
    /// current ones.
    fn team_stage_at(
        &mut self,
        batch: &TrainBatch,
        stats: &mut UpdateStats,
        at: Option<[Vec<f32>; N_ROLES]>,
    ) -> candle_core::Result<()> {
        let g = self.gather(batch);
        let mut mixer_ms = 0.0;
        let (loss, q_mean, dchosen, mixer_grads) =
            timed(&mut mixer_ms, || self.team_td(batch, &g))?;
        self.phases.mixer += mixer_ms;
        stats.team_loss = loss;
        stats.q_mean = q_mean;
        let dq = self.scatter(batch, &dchosen);
        let earlier = at.map(|params| AgentSet {
            net: self.online.net.clone(),
            params,
        });
        let (on, online) = (&mut self.on, earlier.as_ref().unwrap_or(&self.online));
        let grads = timed(&mut self.phases.backward, || {
            on.backward(online, batch, &dq, &[0, 1, 2])
        });
        // one clip over the agents and the mixer
        // per role in parallel, summed in role order
        let role_sq: Vec<f64> = grads.par_iter().map(|g| sum_sq(g)).collect();
        let mut sq: f64 = role_sq.iter().sum();
        if let Some((_, gs)) = &mixer_grads {
            for g in gs {
                sq += g.sqr()?.sum_all()?.to_scalar::<f32>()? as f64;
            }
        }
        let norm = sq.sqrt() as f32;
        stats.grad_norm = norm;
        let scale = if norm > self.cfg.grad_clip {
            self.cfg.grad_clip / norm
        } else {
            1.0
        };
        self.team_opt
            .par_iter_mut()
            .zip(self.online.params.par_iter_mut())
            .zip(grads.par_iter())
            .for_each(|((opt, params), g)| opt.step_scaled(params, g, scale));
        if let (Some((vars, gs)), Mixing::Hyper { opt, .. }) = (mixer_grads, &mut self.mixing) {
            opt.step(&vars, &gs, scale as f64)?;
        }
        Ok(())
    }

    /// TSHCT stage 1: each role's summed Q against `r_role + c·r_team + γ Q̂_role(next)`;
    /// each role's network takes one step of its own optimizer.
    fn stage_one_unrolled(&mut self, batch: &TrainBatch, roles: &[usize]) -> [f32; N_ROLES] {
        let g = self.gather(batch);
        let bt = batch.b * batch.t;
        let mut dchosen = vec![0.0; bt * ROBOTS_PER_TEAM];
        let mut losses = [0.0f32; N_ROLES];
        for &r in roles {
            let slots: Vec<usize> = (0..ROBOTS_PER_TEAM)
                .filter(|s| SLOT_ROLE[*s].0 == r)
                .collect();
            let reward: Vec<f32> = (0..bt)
                .map(|i| {
                    batch.role_reward[i * N_ROLES + r] + self.cfg.team_coef * batch.team_reward[i]
                })
                .collect();
            let td = summed_td(
                &g.chosen,
                &g.next,
                &slots,
                &reward,
                &batch.terminal,
                &batch.mask,
                self.cfg.gamma,
            );
            losses[r] = td.loss;
            for (d, v) in dchosen.iter_mut().zip(&td.dchosen) {
                *d += v;
            }
        }
        let dq = self.scatter(batch, &dchosen);
        let (on, online) = (&mut self.on, &self.online);
        let mut grads = timed(&mut self.phases.backward, || {
            on.backward(online, batch, &dq, roles)
        });
        let max = self.cfg.grad_clip;
        self.role_opt
            .par_iter_mut()
            .zip(self.online.params.par_iter_mut())
            .zip(grads.par_iter_mut())
            .enumerate()
            .filter(|(r, _)| roles.contains(r))
            .for_each(|(_, ((opt, params), g))| {
                clip(g, max);
                opt.step(params, g);
            });
        losses
    }

    /// The team TD loss (VDN sum or the mixer), its ∂L/∂Q(chosen), and the mixer's gradients.
    #[allow(clippy::type_complexity)]
    fn team_td(
        &self,
        batch: &TrainBatch,
        g: &Gathered,
    ) -> candle_core::Result<(f32, f32, Vec<f32>, Option<(Vec<Var>, Vec<Tensor>)>)> {
        let bt = batch.b * batch.t;
        let n_mask: f32 = batch.mask.iter().sum::<f32>().max(1.0);
        let gamma = self.cfg.gamma;
        match &self.mixing {
            Mixing::Sum => {
                let td = summed_td(
                    &g.chosen,
                    &g.next,
                    &ALL_SLOTS,
                    &batch.total_reward,
                    &batch.terminal,
                    &batch.mask,
                    gamma,
                );
                Ok((td.loss, td.q_mean, td.dchosen, None))
            }
            Mixing::Hyper {
                online: mixer,
                target: target_mixer,
                ..
            } => {
                let flat = FlatMixer::new(mixer.mixer.cfg);
                let n_in = flat.cfg.n_agents;
                // inputs: the five agents (QMIX) or the three role sums (TSHCT)
                let fold = |v: &[f32]| -> Vec<f32> {
                    if n_in == ROBOTS_PER_TEAM {
                        return v.to_vec();
                    }
                    let mut out = vec![0.0; bt * 3];
                    for i in 0..bt {
                        for (s, (r, _)) in SLOT_ROLE.iter().enumerate() {
                            out[i * N_ROLES + r] += v[i * ROBOTS_PER_TEAM + s];
                        }
                    }
                    out
                };
                let (s_now, s_next) = self.states(batch);
                let (p, p_target) = (flat.pack(&mixer.map)?, flat.pack(&target_mixer.map)?);
                let (q_in, nq_in) = (fold(&g.chosen), fold(&g.next));
                let mut tapes = Vec::new();
                let q_tot = flat.forward_par(&p, &q_in, &s_now, bt, &mut tapes);
                let nq_tot = flat.forward_par(&p_target, &nq_in, &s_next, bt, &mut Vec::new());
                // L = Σ mask·(Q_tot − y)² / n, y = r + γ (1 − terminal) Q̂_tot(next)
                let (mut loss, mut q_mean) = (0.0f64, 0.0f64);
                let mut dq_tot = vec![0.0; bt];
                for i in 0..bt {
                    let m = batch.mask[i];
                    let y = batch.total_reward[i] + gamma * (1.0 - batch.terminal[i]) * nq_tot[i];
                    let delta = (q_tot[i] - y) * m;
                    loss += (delta * delta) as f64;
                    q_mean += (q_tot[i] * m) as f64;
                    dq_tot[i] = 2.0 * delta * m / n_mask;
                }
                let (gp, dq_in) = flat.backward_par(&p, &q_in, &s_now, &mut tapes, &dq_tot);
                let dchosen = if n_in == ROBOTS_PER_TEAM {
                    dq_in
                } else {
                    let mut out = vec![0.0; bt * 5];
                    for i in 0..bt {
                        for (s, (r, _)) in SLOT_ROLE.iter().enumerate() {
                            out[i * ROBOTS_PER_TEAM + s] = dq_in[i * N_ROLES + r];
                        }
                    }
                    out
                };
                let vars = sorted_vars(&mixer.map);
                let grads = flat.unpack(&gp, &vars)?;
                Ok((
                    (loss / n_mask as f64) as f32,
                    (q_mean / n_mask as f64) as f32,
                    dchosen,
                    Some((vars.into_iter().map(|(_, v)| v).collect(), grads)),
                ))
            }
        }
    }

    fn update_targets(&mut self) -> candle_core::Result<()> {
        let (rule, n) = (self.cfg.target, self.updates);
        for r in 0..N_ROLES {
            follow_vec(&mut self.target.params[r], &self.online.params[r], rule, n);
        }
        if let Mixing::Hyper {
            online: m,
            target: t,
            ..
        } = &self.mixing
        {
            follow_map(&t.map, &m.map, rule, n)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A robot the rules hold at the next step may only stop: its target is the target
    /// network's value of "stop", not the max over all 20 actions (the online network's
    /// argmax under double Q); a free robot's is the usual one.
    #[test]
    fn a_frozen_robots_target_takes_only_stop() {
        let net = NetConfig {
            hidden: 16,
            rnn: 8,
            head: 8,
            ..NetConfig::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut l = VdLearner::new(
            Algo::Vdn,
            AgentKind::Drqn,
            &net,
            &LearnConfig::default(),
            &Device::Cpu,
            &mut rng,
        )
        .expect("learner");
        let mut eps: Vec<Window> = (0..2).map(|_| Window::random(&mut rng, 6)).collect();
        // window 0: F1 (slot 3) held by the rules at observation 2
        eps[0].active[2 * ROBOTS_PER_TEAM + 3] = false;
        let refs: Vec<&Window> = eps.iter().collect();
        let batch = TrainBatch::new(&refs, 1, 1.0);
        assert!(batch.is_frozen(0, 2, 3) && !batch.is_frozen(0, 2, 4) && !batch.is_frozen(1, 2, 3));
        l.forward_both(&batch);
        let g = l.gather(&batch);
        let t = batch.t;
        let tq = |e: usize, s: usize, slot: usize| {
            let i = (e * t + s) * ROBOTS_PER_TEAM + slot;
            l.tnext[i * N_ACTIONS..(i + 1) * N_ACTIONS].to_vec()
        };
        // decision 1 of window 0 leads to observation 2, where F1 is held
        let i = ROBOTS_PER_TEAM + 3;
        assert_eq!(g.next[i], tq(0, 1, 3)[STOP_ACTION as usize]);
        let greedy = argmax(l.on.q_at(&batch, 0, 3, 2));
        assert_ne!(
            greedy, STOP_ACTION as usize,
            "pick another seed: the test needs a difference"
        );
        assert_ne!(g.next[i], tq(0, 1, 3)[greedy]);
        // F2 beside it and F1 in window 1 take the online network's greedy action
        assert_eq!(
            g.next[ROBOTS_PER_TEAM + 4],
            tq(0, 1, 4)[argmax(l.on.q_at(&batch, 0, 4, 2))]
        );
        let j = (t + 1) * ROBOTS_PER_TEAM + 3;
        assert_eq!(g.next[j], tq(1, 1, 3)[argmax(l.on.q_at(&batch, 1, 3, 2))]);
    }
}
