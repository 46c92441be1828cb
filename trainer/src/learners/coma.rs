//! COMA (Foerster et al.): the recurrent agents as actors (their outputs are the policy's
//! logits), a centralised critic in candle that gives Q(s, u⁻ᵃ, ·) for every action of agent a,
//! the counterfactual baseline Σ π(u') Q(s, (u⁻ᵃ, u')), TD(λ) critic targets, on-policy batches.

use candle_core::{DType, Device, Module, Tensor, Var};
use candle_nn::{Linear, VarBuilder, VarMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use soccer_world::{N_ACTIONS, N_ROLES, OBS_DIM, ROBOTS_PER_TEAM, STATE_DIM, STOP_ACTION};

use crate::config::LearnConfig;
use crate::learners::batch::{TrainBatch, Unroll};
use crate::learners::target::follow_map;
use crate::learners::td::clip;
use crate::learners::value_decomposition::UpdateStats;
use crate::nets::adam::Adam;
use crate::nets::agents::{AgentSet, INPUT_DIM};
use crate::nets::mixer::{copy_vars, seeded_init, sorted_vars, TensorAdam};
use crate::nets::qnet::AgentKind;
use crate::nets::NetConfig;

/// Critic input: state, the agent's observation, the other agents' actions (one-hot), agent id.
pub const CRITIC_IN: usize =
    STATE_DIM + OBS_DIM + (ROBOTS_PER_TEAM - 1) * N_ACTIONS + ROBOTS_PER_TEAM;

/// Softmax of `logits` into `out`.
pub fn softmax(logits: &[f32], out: &mut [f32]) {
    let m = logits.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
    let mut s = 0.0;
    for (o, l) in out.iter_mut().zip(logits) {
        *o = (l - m).exp();
        s += *o;
    }
    out.iter_mut().for_each(|o| *o /= s);
}

/// The counterfactual advantage of action `u`: Q(u) − Σ_u' π(u') Q(u').
pub fn counterfactual_advantage(q: &[f32], pi: &[f32], u: usize) -> f32 {
    let baseline: f32 = q.iter().zip(pi).map(|(a, b)| a * b).sum();
    q[u] - baseline
}

/// The policy that acted: `(1 − ε)·π + ε/|A|` (docs/trainer.md, COMA).
pub fn mixed_policy(pi: &[f32], eps: f32, out: &mut [f32]) {
    let u = eps / pi.len() as f32;
    for (o, p) in out.iter_mut().zip(pi) {
        *o = (1.0 - eps) * p + u;
    }
}

/// The action of probabilities `p` at the uniform draw `x` ∈ [0, 1).
pub fn sample(p: &[f32], x: f32) -> u8 {
    let mut acc = 0.0;
    for (u, &pu) in p.iter().enumerate() {
        acc += pu;
        if x < acc {
            return u as u8;
        }
    }
    (p.len() - 1) as u8
}

/// ∂(−adv · log p(u))/∂logits into `out`, where `p` is the ε-mixed policy over `π =
/// softmax(logits)`: `∂p(u)/∂l_k = (1 − ε) π_u (δ_uk − π_k)`, divided by `p(u)`.
pub fn mixed_log_prob_grad(pi: &[f32], eps: f32, u: usize, adv: f32, out: &mut [f32]) {
    let pu = (1.0 - eps) * pi[u] + eps / pi.len() as f32;
    let c = -adv * (1.0 - eps) * pi[u] / pu.max(1e-12);
    for (k, (o, p)) in out.iter_mut().zip(pi).enumerate() {
        let onehot = if k == u { 1.0 } else { 0.0 };
        *o = c * (onehot - p);
    }
}

/// TD(λ) returns for one window: `q_next[t]` is the target critic's value of step t + 1.
pub fn td_lambda(
    rewards: &[f32],
    q_next: &[f32],
    terminal_last: bool,
    gamma: f32,
    lambda: f32,
) -> Vec<f32> {
    let n = rewards.len();
    let mut g = vec![0.0; n];
    let mut next_g = 0.0;
    for t in (0..n).rev() {
        let last = t + 1 == n;
        let boot = if last && terminal_last {
            0.0
        } else {
            q_next[t]
        };
        let tail = if last {
            boot
        } else {
            (1.0 - lambda) * boot + lambda * next_g
        };
        g[t] = rewards[t] + gamma * tail;
        next_g = g[t];
    }
    g
}

struct Critic {
    map: VarMap,
    l1: Linear,
    l2: Linear,
    l3: Linear,
}

impl Critic {
    fn new(hidden: usize, device: &Device, rng: &mut impl Rng) -> candle_core::Result<Critic> {
        let map = VarMap::new();
        let vb = VarBuilder::from_varmap(&map, DType::F32, device);
        let l1 = candle_nn::linear(CRITIC_IN, hidden, vb.pp("fc1"))?;
        let l2 = candle_nn::linear(hidden, hidden, vb.pp("fc2"))?;
        let l3 = candle_nn::linear(hidden, N_ACTIONS, vb.pp("fc3"))?;
        seeded_init(&map, rng)?;
        Ok(Critic { map, l1, l2, l3 })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.l3
            .forward(&self.l2.forward(&self.l1.forward(x)?.relu()?)?.relu()?)
    }
}

/// Actor, critic and their optimizers.
pub struct ComaLearner {
    pub cfg: LearnConfig,
    pub actor: AgentSet,
    pub actor_opt: [Adam; N_ROLES],
    critic: Critic,
    target_critic: Critic,
    pub critic_opt: TensorAdam,
    pub updates: u64,
    pub chunks: usize,
    /// Seeds the actions drawn at a truncated window's bootstrap step (with `updates`).
    seed: u64,
    device: Device,
    on: Unroll,
}

impl std::fmt::Debug for ComaLearner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ComaLearner")
            .field("updates", &self.updates)
            .finish_non_exhaustive()
    }
}

impl ComaLearner {
    pub fn new(
        agent: AgentKind,
        net: &NetConfig,
        cfg: &LearnConfig,
        device: &Device,
        rng: &mut impl Rng,
    ) -> candle_core::Result<ComaLearner> {
        let actor = AgentSet::new(agent, net, rng);
        let n = actor.net.n_params();
        let critic = Critic::new(net.critic_hidden, device, rng)?;
        let target_critic = Critic::new(net.critic_hidden, device, rng)?;
        copy_vars(&critic.map, &target_critic.map)?;
        let vars: Vec<Var> = sorted_vars(&critic.map)
            .into_iter()
            .map(|(_, v)| v)
            .collect();
        Ok(ComaLearner {
            cfg: cfg.clone(),
            actor,
            actor_opt: std::array::from_fn(|_| Adam::new(n, cfg.lr)),
            critic_opt: TensorAdam::new(&vars, cfg.critic_lr as f64)?,
            critic,
            target_critic,
            updates: 0,
            chunks: rayon::current_num_threads().max(1),
            seed: rng.random(),
            device: device.clone(),
            on: Unroll::default(),
        })
    }

    /// The critic's and target critic's variables (checkpoints).
    pub fn critic_maps(&self) -> (&VarMap, &VarMap) {
        (&self.critic.map, &self.target_critic.map)
    }

    /// Critic inputs for every (b, step ≤ t, agent), with the agents' actions at each step
    /// (`acts[b][step][slot]`; the bootstrap step takes actions drawn from the policy).
    fn critic_inputs(&self, batch: &TrainBatch, acts: &[u8]) -> Vec<f32> {
        let (b, t) = (batch.b, batch.t);
        let steps = t + 1;
        let mut x = vec![0.0; b * steps * ROBOTS_PER_TEAM * CRITIC_IN];
        for e in 0..b {
            for s in 0..steps {
                let st = &batch.state[(e * steps + s) * STATE_DIM..][..STATE_DIM];
                for a in 0..ROBOTS_PER_TEAM {
                    let row =
                        &mut x[((e * steps + s) * ROBOTS_PER_TEAM + a) * CRITIC_IN..][..CRITIC_IN];
                    row[..STATE_DIM].copy_from_slice(st);
                    let (r, c, rr) = batch.row(e, a);
                    let rows = batch.rows(r, c);
                    let inp = &batch.inputs[r][c][(s * rows + rr) * INPUT_DIM..][..OBS_DIM];
                    row[STATE_DIM..STATE_DIM + OBS_DIM].copy_from_slice(inp);
                    let mut k = 0;
                    for other in 0..ROBOTS_PER_TEAM {
                        if other == a {
                            continue;
                        }
                        let u = acts[(e * steps + s) * ROBOTS_PER_TEAM + other] as usize;
                        row[STATE_DIM + OBS_DIM + k * N_ACTIONS + u] = 1.0;
                        k += 1;
                    }
                    row[CRITIC_IN - ROBOTS_PER_TEAM + a] = 1.0;
                }
            }
        }
        x
    }

    /// One on-policy update: critic on TD(λ) targets, then the actors on the counterfactual
    /// advantages of the critic's values before its step.
    /// One COMA update on an on-policy batch: the critic's TD(λ) step, then the actors' policy
    /// gradient step against the counterfactual baseline (docs/trainer.md, COMA's policy).
    pub fn update(&mut self, batch: &TrainBatch) -> candle_core::Result<UpdateStats> {
        let (b, steps) = (batch.b, batch.t + 1);
        self.on.forward(&self.actor, batch);
        let (acts, pis) = self.policies_and_actions(batch);
        let x = Tensor::from_vec(
            self.critic_inputs(batch, &acts),
            (b * steps * ROBOTS_PER_TEAM, CRITIC_IN),
            &self.device,
        )?;
        let q_all: Vec<f32> = self.critic.forward(&x)?.flatten_all()?.to_vec1()?;
        let q_tgt: Vec<f32> = self.target_critic.forward(&x)?.flatten_all()?.to_vec1()?;
        let (loss, norm, n_mask) = self.train_critic(batch, &x, &acts, &q_tgt)?;
        let adv_sum = self.train_actors(batch, &acts, &pis, &q_all, n_mask);
        self.updates += 1;
        follow_map(
            &self.target_critic.map,
            &self.critic.map,
            self.cfg.target,
            self.updates,
        )?;
        Ok(UpdateStats {
            team_loss: loss,
            role_loss: [0.0; N_ROLES],
            q_mean: adv_sum,
            grad_norm: norm,
        })
    }

    /// Each agent's policy at every step of the batch (from the actors' forward pass) and the
    /// action it took. The step after a window's last decision stores no action: there each
    /// agent's action is drawn from the ε-mixed policy that acts (the critic's bootstrap is the
    /// value of the policy, not of the greedy action), and a robot the rules hold takes "stop",
    /// the only action it can play (docs/trainer.md, COMA).
    fn policies_and_actions(&self, batch: &TrainBatch) -> (Vec<u8>, Vec<f32>) {
        let (b, t) = (batch.b, batch.t);
        let steps = t + 1;
        let mut acts = vec![0u8; b * steps * ROBOTS_PER_TEAM];
        let mut pis = vec![0.0; b * steps * ROBOTS_PER_TEAM * N_ACTIONS];
        let mut rng =
            ChaCha8Rng::seed_from_u64(self.seed ^ self.updates.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        for e in 0..b {
            let len = (0..t).filter(|s| batch.mask[e * t + s] > 0.0).count();
            for s in 0..steps {
                for a in 0..ROBOTS_PER_TEAM {
                    let i = (e * steps + s) * ROBOTS_PER_TEAM + a;
                    let logits = self.on.q_at(batch, e, a, s);
                    let pi = &mut pis[i * N_ACTIONS..(i + 1) * N_ACTIONS];
                    softmax(logits, pi);
                    acts[i] = if s < len {
                        batch.actions[(e * t + s) * ROBOTS_PER_TEAM + a]
                    } else if s > len {
                        // padding: never read
                        STOP_ACTION as u8
                    } else if batch.is_frozen(e, s, a) {
                        STOP_ACTION as u8
                    } else {
                        let mut mixed = [0.0; N_ACTIONS];
                        mixed_policy(pi, batch.eps[e], &mut mixed);
                        sample(&mixed, rng.random())
                    };
                }
            }
        }
        (acts, pis)
    }

    /// The critic's step on TD(λ) targets of the chosen actions (the target critic's values
    /// `q_tgt`); returns the loss, the gradient norm before clipping, and the number of agent
    /// steps the losses are averaged over.
    fn train_critic(
        &mut self,
        batch: &TrainBatch,
        x: &Tensor,
        acts: &[u8],
        q_tgt: &[f32],
    ) -> candle_core::Result<(f32, f32, f32)> {
        let (b, t) = (batch.b, batch.t);
        let steps = t + 1;
        // TD(λ) targets on the chosen actions, per agent
        let mut targets = vec![0.0; b * t * ROBOTS_PER_TEAM];
        let mut sel = vec![0.0f32; b * steps * ROBOTS_PER_TEAM * N_ACTIONS];
        let mut n_mask = 0.0f32;
        for e in 0..b {
            let len = (0..t).filter(|s| batch.mask[e * t + s] > 0.0).count();
            n_mask += len as f32;
            let terminal = len > 0 && batch.terminal[e * t + len - 1] > 0.0;
            for a in 0..ROBOTS_PER_TEAM {
                let qn: Vec<f32> = (0..len)
                    .map(|s| {
                        let i = (e * steps + s + 1) * ROBOTS_PER_TEAM + a;
                        q_tgt[i * N_ACTIONS + acts[i] as usize]
                    })
                    .collect();
                let r: Vec<f32> = (0..len).map(|s| batch.total_reward[e * t + s]).collect();
                let g = td_lambda(&r, &qn, terminal, self.cfg.gamma, self.cfg.td_lambda);
                for s in 0..len {
                    targets[(e * t + s) * ROBOTS_PER_TEAM + a] = g[s];
                    let i = (e * steps + s) * ROBOTS_PER_TEAM + a;
                    sel[i * N_ACTIONS + acts[i] as usize] = 1.0;
                }
            }
        }
        let n_mask = n_mask.max(1.0) * ROBOTS_PER_TEAM as f32;
        // critic step
        let mut tgt_full = vec![0.0; b * steps * ROBOTS_PER_TEAM];
        for e in 0..b {
            for s in 0..t {
                for a in 0..ROBOTS_PER_TEAM {
                    tgt_full[(e * steps + s) * ROBOTS_PER_TEAM + a] =
                        targets[(e * t + s) * ROBOTS_PER_TEAM + a];
                }
            }
        }
        let rows = b * steps * ROBOTS_PER_TEAM;
        let sel_t = Tensor::from_vec(sel, (rows, N_ACTIONS), &self.device)?;
        let tgt_t = Tensor::from_vec(tgt_full, rows, &self.device)?;
        let used = sel_t.sum(1)?;
        let q_chosen = (self.critic.forward(x)? * &sel_t)?.sum(1)?;
        let loss = (((q_chosen - tgt_t)? * &used)?.sqr()?.sum_all()? / n_mask as f64)?;
        let grads = loss.backward()?;
        let vars: Vec<Var> = sorted_vars(&self.critic.map)
            .into_iter()
            .map(|(_, v)| v)
            .collect();
        let gs = vars
            .iter()
            .map(|v| match grads.get(v.as_tensor()) {
                Some(g) => Ok(g.clone()),
                None => v.as_tensor().zeros_like(),
            })
            .collect::<candle_core::Result<Vec<_>>>()?;
        let mut sq = 0.0f64;
        for g in &gs {
            sq += g.sqr()?.sum_all()?.to_scalar::<f32>()? as f64;
        }
        let norm = sq.sqrt() as f32;
        let scale = if norm > self.cfg.grad_clip {
            self.cfg.grad_clip / norm
        } else {
            1.0
        };
        self.critic_opt.step(&vars, &gs, scale as f64)?;
        Ok((loss.to_scalar::<f32>()?, norm, n_mask))
    }

    /// The actors' step: each agent's gradient of −A·log π(u) through the ε-mixed policy that
    /// acted, A the counterfactual advantage from the critic's values `q_all`; returns the
    /// mean advantage.
    fn train_actors(
        &mut self,
        batch: &TrainBatch,
        acts: &[u8],
        pis: &[f32],
        q_all: &[f32],
        n_mask: f32,
    ) -> f32 {
        let (b, t) = (batch.b, batch.t);
        let steps = t + 1;
        // d(−A log π(u))/d logits = −A (onehot(u) − π)
        let mut dq = self.on.zeros_like();
        let mut adv_sum = 0.0;
        for e in 0..b {
            for s in 0..t {
                if batch.mask[e * t + s] == 0.0 {
                    continue;
                }
                for a in 0..ROBOTS_PER_TEAM {
                    let i = (e * steps + s) * ROBOTS_PER_TEAM + a;
                    // a robot the rules held played "stop" whatever its policy said: nothing
                    // to learn from its step
                    if batch.is_frozen(e, s, a) {
                        continue;
                    }
                    let q = &q_all[i * N_ACTIONS..(i + 1) * N_ACTIONS];
                    let pi = &pis[i * N_ACTIONS..(i + 1) * N_ACTIONS];
                    let u = acts[i] as usize;
                    // the policy that acted is the ε-mixed one: baseline and gradient use it
                    let eps = batch.eps[e];
                    let mut mixed = [0.0; N_ACTIONS];
                    mixed_policy(pi, eps, &mut mixed);
                    let adv = counterfactual_advantage(q, &mixed, u);
                    adv_sum += adv / n_mask;
                    let (r, c, row) = batch.row(e, a);
                    let rows = batch.rows(r, c);
                    let d = &mut dq[r][c][(s * rows + row) * N_ACTIONS..][..N_ACTIONS];
                    mixed_log_prob_grad(pi, eps, u, adv / n_mask, d);
                }
            }
        }
        let mut agrads = self.on.backward(&self.actor, batch, &dq, &[0, 1, 2]);
        for r in 0..3 {
            clip(&mut agrads[r], self.cfg.grad_clip);
            self.actor_opt[r].step(&mut self.actor.params[r], &agrads[r]);
        }
        adv_sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gradient of −adv·log p(u) for the ε-mixed policy against central differences;
    /// with ε = 0 it is the plain softmax policy's −adv·(onehot − π).
    #[test]
    fn mixed_policy_gradient_matches_finite_differences() {
        let logits = [0.3f32, -1.2, 0.8, 0.05, 2.0];
        let (eps, u, adv) = (0.4f32, 1usize, 1.7f32);
        let f = |l: &[f32]| -> f64 {
            let mut pi = [0.0; 5];
            softmax(l, &mut pi);
            let mut p = [0.0; 5];
            mixed_policy(&pi, eps, &mut p);
            -(adv as f64) * (p[u] as f64).ln()
        };
        let mut pi = [0.0; 5];
        softmax(&logits, &mut pi);
        let mut g = [0.0; 5];
        mixed_log_prob_grad(&pi, eps, u, adv, &mut g);
        for k in 0..5 {
            let h = 1e-3;
            let (mut up, mut dn) = (logits, logits);
            up[k] += h;
            dn[k] -= h;
            let fd = (f(&up) - f(&dn)) / (2.0 * h as f64);
            assert!(
                (fd - g[k] as f64).abs() < 2e-3,
                "logit {k}: fd {fd} vs {}",
                g[k]
            );
        }
        // ε = 0: the plain policy's gradient; ε > 0 differs from it
        let mut g0 = [0.0; 5];
        mixed_log_prob_grad(&pi, 0.0, u, adv, &mut g0);
        for k in 0..5 {
            let plain = -adv * (if k == u { 1.0 } else { 0.0 } - pi[k]);
            assert!((g0[k] - plain).abs() < 1e-6);
        }
        assert!((g[u] - g0[u]).abs() > 0.1);
    }

    /// At a truncated window's bootstrap step a held robot takes "stop" and the others draw
    /// from the ε-mixed policy (with ε = 1, uniform: not always the greedy action).
    #[test]
    fn the_bootstrap_step_draws_from_the_policy_and_held_robots_stop() {
        use crate::learners::replay::Window;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut l = ComaLearner::new(
            AgentKind::Drqn,
            &NetConfig::default(),
            &LearnConfig::default(),
            &Device::Cpu,
            &mut rng,
        )
        .expect("learner");
        let mut w = Window::random(&mut rng, 6);
        w.terminated = false;
        w.eps = 1.0;
        w.active.fill(true);
        w.active[6 * ROBOTS_PER_TEAM] = false; // robot 0 held at the bootstrap observation
        let batch = TrainBatch::new(&[&w], 1, 1.0);
        l.on.forward(&l.actor, &batch);
        let mut drawn = std::collections::BTreeSet::new();
        for u in 0..20 {
            l.updates = u;
            let (acts, _) = l.policies_and_actions(&batch);
            let boot = &acts[6 * ROBOTS_PER_TEAM..7 * ROBOTS_PER_TEAM];
            assert_eq!(boot[0], STOP_ACTION as u8, "a held robot stops");
            assert_eq!(
                &acts[..6 * ROBOTS_PER_TEAM],
                &w.actions[..],
                "stored actions kept"
            );
            drawn.insert(boot[1]);
        }
        assert!(
            drawn.len() > 3,
            "drawn from the policy, not greedy: {drawn:?}"
        );
    }

    #[test]
    fn counterfactual_baseline_by_hand() {
        // Q = [1, 2, 4], π = [0.5, 0.25, 0.25]: baseline = 0.5 + 0.5 + 1 = 2; A(u=2) = 4 − 2 = 2
        let q = [1.0, 2.0, 4.0];
        let pi = [0.5, 0.25, 0.25];
        assert!((counterfactual_advantage(&q, &pi, 2) - 2.0).abs() < 1e-6);
        assert!((counterfactual_advantage(&q, &pi, 0) + 1.0).abs() < 1e-6);
    }

    #[test]
    fn td_lambda_by_hand() {
        // r = [1, 1], Q̂(next) = [10, 20], γ = 0.5, λ = 0.5, not terminal:
        // G1 = 1 + 0.5·20 = 11; G0 = 1 + 0.5·(0.5·10 + 0.5·11) = 6.25
        let g = td_lambda(&[1.0, 1.0], &[10.0, 20.0], false, 0.5, 0.5);
        assert!(
            (g[1] - 11.0).abs() < 1e-6 && (g[0] - 6.25).abs() < 1e-6,
            "{g:?}"
        );
        // terminal: G1 = 1; G0 = 1 + 0.5·(0.5·10 + 0.5·1) = 3.75
        let g = td_lambda(&[1.0, 1.0], &[10.0, 20.0], true, 0.5, 0.5);
        assert!(
            (g[1] - 1.0).abs() < 1e-6 && (g[0] - 3.75).abs() < 1e-6,
            "{g:?}"
        );
    }

    #[test]
    fn softmax_sums_to_one() {
        let mut p = [0.0; 3];
        softmax(&[1.0, 2.0, 3.0], &mut p);
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6 && p[2] > p[1]);
    }
}
