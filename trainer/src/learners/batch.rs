//! A sampled batch of windows laid out for the agent networks (time-major, per role, split by
//! windows into chunks that run on separate threads), and the unrolled Q values of a set of
//! networks over it.

use rayon::prelude::*;

use soccer_world::{N_ACTIONS, N_ROLES, OBS_DIM, ROBOTS_PER_TEAM, STATE_DIM};

use crate::learners::replay::Window;
use crate::nets::agents::{write_input, AgentSet, INPUT_DIM, ROLE_SIZE, SLOT_ROLE};
use crate::nets::qnet::Tape;

/// Windows padded to `t` decisions.
#[derive(Debug, Clone)]
pub struct TrainBatch {
    pub b: usize,
    pub t: usize,
    pub chunks: usize,
    /// Episodes per chunk (the last chunk may hold fewer).
    pub per_chunk: usize,
    /// inputs[role][chunk]: (t + 1) × (windows in chunk · role size) × INPUT_DIM
    pub inputs: [Vec<Vec<f32>>; N_ROLES],
    /// b × t × 5
    pub actions: Vec<u8>,
    /// b × t × 3
    pub role_reward: Vec<f32>,
    /// b × t
    pub team_reward: Vec<f32>,
    pub total_reward: Vec<f32>,
    /// 1 where a decision exists, b × t
    pub mask: Vec<f32>,
    /// 1 where the decision ended in a terminal event, b × t
    pub terminal: Vec<f32>,
    /// b × (t + 1) × STATE_DIM
    pub state: Vec<f32>,
    /// true where the rules held the robot at that observation (it plays "stop" only),
    /// b × (t + 1) × 5
    pub frozen: Vec<bool>,
    /// The exploration rate each window was played with, b
    pub eps: Vec<f32>,
}

impl TrainBatch {
    /// Lays out `eps`; rewards are multiplied by `scale`.
    pub fn new(eps: &[&Window], chunks: usize, scale: f32) -> TrainBatch {
        let b = eps.len();
        let t = eps.iter().map(|e| e.len).max().unwrap_or(0);
        let chunks = chunks.clamp(1, b.max(1));
        let per_chunk = b.div_ceil(chunks);
        let inputs = std::array::from_fn(|r| {
            (0..chunks)
                .map(|c| {
                    let lo = c * per_chunk;
                    let hi = ((c + 1) * per_chunk).min(b);
                    let rows = (hi - lo) * ROLE_SIZE[r];
                    let mut x = vec![0.0; (t + 1) * rows * INPUT_DIM];
                    for (lb, e) in eps[lo..hi].iter().enumerate() {
                        for (slot, &(role, j)) in SLOT_ROLE.iter().enumerate() {
                            if role != r {
                                continue;
                            }
                            let row = lb * ROLE_SIZE[r] + j;
                            for step in 0..=e.len {
                                let o =
                                    &e.obs[(step * ROBOTS_PER_TEAM + slot) * OBS_DIM..][..OBS_DIM];
                                let last = (step > 0)
                                    .then(|| e.actions[(step - 1) * ROBOTS_PER_TEAM + slot]);
                                let at = (step * rows + row) * INPUT_DIM;
                                write_input(&mut x[at..at + INPUT_DIM], o, last);
                            }
                        }
                    }
                    x
                })
                .collect()
        });
        let mut batch = TrainBatch {
            b,
            t,
            chunks,
            per_chunk,
            inputs,
            actions: vec![0; b * t * ROBOTS_PER_TEAM],
            role_reward: vec![0.0; b * t * 3],
            team_reward: vec![0.0; b * t],
            total_reward: vec![0.0; b * t],
            mask: vec![0.0; b * t],
            terminal: vec![0.0; b * t],
            state: vec![0.0; b * (t + 1) * STATE_DIM],
            frozen: vec![false; b * (t + 1) * ROBOTS_PER_TEAM],
            eps: eps.iter().map(|e| e.eps).collect(),
        };
        for (i, e) in eps.iter().enumerate() {
            let n = e.len;
            batch.actions[i * t * ROBOTS_PER_TEAM..i * t * ROBOTS_PER_TEAM + n * ROBOTS_PER_TEAM]
                .copy_from_slice(&e.actions[..n * ROBOTS_PER_TEAM]);
            for s in 0..n {
                for k in 0..N_ROLES {
                    batch.role_reward[(i * t + s) * N_ROLES + k] =
                        scale * e.role_reward[s * N_ROLES + k];
                }
                batch.team_reward[i * t + s] = scale * e.team_reward[s];
                batch.total_reward[i * t + s] = scale * e.total_reward[s];
                batch.mask[i * t + s] = 1.0;
            }
            for s in 0..=n {
                for slot in 0..ROBOTS_PER_TEAM {
                    batch.frozen[(i * (t + 1) + s) * ROBOTS_PER_TEAM + slot] =
                        !e.is_active(s, slot);
                }
            }
            if e.terminated && n > 0 {
                batch.terminal[i * t + n - 1] = 1.0;
            }
            let st = &mut batch.state[i * (t + 1) * STATE_DIM..];
            st[..(n + 1) * STATE_DIM].copy_from_slice(&e.state[..(n + 1) * STATE_DIM]);
        }
        batch
    }

    /// Chunk and row of agent `slot` of window `b` in role `r`'s inputs.
    pub fn row(&self, b: usize, slot: usize) -> (usize, usize, usize) {
        let (r, j) = SLOT_ROLE[slot];
        let c = b / self.per_chunk;
        (r, c, (b - c * self.per_chunk) * ROLE_SIZE[r] + j)
    }

    /// Was robot `slot` of window `b` held by the rules at observation `step`?
    pub fn is_frozen(&self, b: usize, step: usize, slot: usize) -> bool {
        self.frozen[(b * (self.t + 1) + step) * ROBOTS_PER_TEAM + slot]
    }

    /// Rows of role `r` in chunk `c`.
    pub fn rows(&self, r: usize, c: usize) -> usize {
        self.inputs[r][c].len() / ((self.t + 1) * INPUT_DIM)
    }
}

/// Q values of one set of networks over a batch, with the tapes for backward.
#[derive(Debug, Default)]
pub struct Unroll {
    /// q[role][chunk]: (t + 1) × rows × A
    pub q: [Vec<Vec<f32>>; N_ROLES],
    tapes: [Vec<Tape>; N_ROLES],
    /// Keep no activations (a target network's unroll: no backward pass).
    values_only: bool,
}

impl Unroll {
    /// An unroll for the Q values alone, as a target network needs them.
    pub fn values_only() -> Unroll {
        Unroll {
            values_only: true,
            ..Unroll::default()
        }
    }

    /// Runs every (role, chunk) forward in parallel.
    pub fn forward(&mut self, agents: &AgentSet, batch: &TrainBatch) {
        Unroll::forward_all(&mut [(self, agents)], batch);
    }

    /// Forward of several unrolls (each with its networks) over one batch, their (role, chunk)
    /// jobs balanced over the threads together.
    pub fn forward_all(sets: &mut [(&mut Unroll, &AgentSet)], batch: &TrainBatch) {
        let steps = batch.t + 1;
        type Job<'a> = (
            usize,
            usize,
            &'a AgentSet,
            bool,
            &'a mut Vec<f32>,
            &'a mut Tape,
        );
        let mut jobs: Vec<Job> = Vec::new();
        for (unroll, agents) in sets.iter_mut() {
            let agents: &AgentSet = agents;
            let values_only = unroll.values_only;
            for r in 0..N_ROLES {
                unroll.q[r].resize(batch.chunks, Vec::new());
                unroll.tapes[r].resize(batch.chunks, Tape::default());
            }
            for (r, (qs, tapes)) in unroll.q.iter_mut().zip(unroll.tapes.iter_mut()).enumerate() {
                for (c, (q, tape)) in qs.iter_mut().zip(tapes.iter_mut()).enumerate() {
                    jobs.push((r, c, agents, values_only, q, tape));
                }
            }
        }
        let order = balanced_order(jobs, |j| batch.rows(j.0, j.1), false);
        order
            .into_par_iter()
            .with_max_len(1)
            .for_each(|(r, c, agents, values_only, q, tape)| {
                let rows = batch.rows(r, c);
                q.resize(steps * rows * N_ACTIONS, 0.0);
                let (p, x) = (&agents.params[r], &batch.inputs[r][c]);
                if values_only {
                    agents.net.forward_values(p, x, steps, rows, tape, q);
                } else {
                    agents.net.forward(p, x, steps, rows, None, tape, q);
                }
            });
    }

    /// Q of agent `slot` of window `b` at step `t`.
    pub fn q_at(&self, batch: &TrainBatch, b: usize, slot: usize, t: usize) -> &[f32] {
        let (r, c, row) = batch.row(b, slot);
        let rows = batch.rows(r, c);
        &self.q[r][c][(t * rows + row) * N_ACTIONS..][..N_ACTIONS]
    }

    /// Backward of `dq` (same layout as `q`) for the roles in `roles`; returns each role's
    /// parameter gradient (zero for the others).
    pub fn backward(
        &mut self,
        agents: &AgentSet,
        batch: &TrainBatch,
        dq: &[Vec<Vec<f32>>; N_ROLES],
        roles: &[usize],
    ) -> [Vec<f32>; N_ROLES] {
        let n = agents.net.n_params();
        let mut jobs: Vec<(usize, usize, &mut Tape)> = Vec::new();
        for (r, tapes) in self.tapes.iter_mut().enumerate() {
            if !roles.contains(&r) {
                continue;
            }
            for (c, tape) in tapes.iter_mut().enumerate() {
                jobs.push((r, c, tape));
            }
        }
        // one gradient a job, summed in the jobs' (fixed) order: the result does not depend on
        // which thread ran which job
        let order = balanced_order(jobs, |j| batch.rows(j.0, j.1), true);
        let parts: Vec<(usize, Vec<f32>)> = order
            .into_par_iter()
            .with_max_len(1)
            .map(|(r, c, tape)| {
                let mut g = vec![0.0; n];
                agents.net.backward(
                    &agents.params[r],
                    &batch.inputs[r][c],
                    tape,
                    &dq[r][c],
                    &mut g,
                );
                (r, g)
            })
            .collect();
        let mut by_role: [Vec<Vec<f32>>; N_ROLES] = std::array::from_fn(|_| Vec::new());
        for (r, g) in parts {
            by_role[r].push(g);
        }
        // each element summed over the role's jobs in their order, slices of elements on all
        // threads
        const SLICE: usize = 16 * 1024;
        by_role.map(|mut gs| {
            if gs.is_empty() {
                return vec![0.0; n];
            }
            let mut sum = gs.remove(0);
            if !gs.is_empty() {
                sum.par_chunks_mut(SLICE).enumerate().for_each(|(i, dst)| {
                    for g in &gs {
                        for (a, b) in dst.iter_mut().zip(&g[i * SLICE..]) {
                            *a += b;
                        }
                    }
                });
            }
            sum
        })
    }

    /// Zeroed gradient buffers shaped like `q`.
    pub fn zeros_like(&self) -> [Vec<Vec<f32>>; N_ROLES] {
        std::array::from_fn(|r| self.q[r].iter().map(|q| vec![0.0; q.len()]).collect())
    }
}

/// The jobs in an order whose halves (quarters, ...) carry equal work when rayon splits the list
/// between its threads: one bin per thread by LPT (largest job first onto the least loaded
/// bin), the bins one after another — each bin's jobs in reverse with `reverse`. A sorted list
/// split in halves gave one thread a third more work; a thread slowed by something else (the
/// games running beside an update) still has its remaining jobs stolen one by one.
fn balanced_order<T>(jobs: Vec<T>, weight: impl Fn(&T) -> usize, reverse: bool) -> Vec<T> {
    let mut bins = balance(jobs, rayon::current_num_threads(), weight);
    if reverse {
        // smallest first: the forward ran those last, so their tapes are the likeliest to be
        // still in the L3 cache
        bins.iter_mut().for_each(|b| b.reverse());
    }
    bins.into_iter().flatten().collect()
}

/// Splits `jobs` into bins, largest job first onto the least loaded bin (LPT); deterministic
/// for given weights.
fn balance<T>(jobs: Vec<T>, threads: usize, weight: impl Fn(&T) -> usize) -> Vec<Vec<T>> {
    let threads = threads.max(1);
    let mut jobs: Vec<(usize, T)> = jobs.into_iter().map(|j| (weight(&j), j)).collect();
    jobs.sort_by_key(|j| std::cmp::Reverse(j.0));
    let mut bins: Vec<(usize, Vec<T>)> = (0..threads.min(jobs.len()))
        .map(|_| (0, Vec::new()))
        .collect();
    for (w, job) in jobs {
        let lightest = (0..bins.len()).min_by_key(|&i| (bins[i].0, i)).unwrap_or(0);
        bins[lightest].0 += w;
        bins[lightest].1.push(job);
    }
    bins.into_iter().map(|(_, b)| b).collect()
}

#[cfg(test)]
mod tests {
    use super::{balance, AgentSet, TrainBatch, Unroll};
    use crate::learners::replay::Window;
    use crate::nets::qnet::AgentKind;
    use crate::nets::NetConfig;
    use rand::{Rng, SeedableRng};

    /// The role gradients of a batch split into 1 and into 5 chunks: the same sums, grouped
    /// differently (the per-role sum over jobs runs in slices of elements on all threads).
    #[test]
    fn chunked_backward_sums_every_job() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let net = NetConfig {
            hidden: 64,
            rnn: 32,
            head: 32,
            ..NetConfig::default()
        };
        let agents = AgentSet::new(AgentKind::Drqn, &net, &mut rng);
        assert!(
            agents.net.n_params() > 16 * 1024,
            "spans more than one slice"
        );
        let eps: Vec<Window> = (0..10).map(|i| Window::random(&mut rng, 6 + i)).collect();
        let refs: Vec<&Window> = eps.iter().collect();
        let grads = |chunks: usize, rng: &mut rand_chacha::ChaCha8Rng| {
            let batch = TrainBatch::new(&refs, chunks, 1.0);
            let mut u = Unroll::default();
            u.forward(&agents, &batch);
            // the same ∂L/∂Q for every (window, slot, step) in either layout
            let mut dq = u.zeros_like();
            let per: Vec<f32> = (0..batch.b * 5 * batch.t * 20)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            for e in 0..batch.b {
                for slot in 0..5 {
                    let (r, c, row) = batch.row(e, slot);
                    let rows = batch.rows(r, c);
                    for s in 0..eps[e].len {
                        for a in 0..20 {
                            dq[r][c][(s * rows + row) * 20 + a] =
                                per[((e * 5 + slot) * batch.t + s) * 20 + a];
                        }
                    }
                }
            }
            u.backward(&agents, &batch, &dq, &[0, 1, 2])
        };
        let one = grads(1, &mut rand_chacha::ChaCha8Rng::seed_from_u64(7));
        let five = grads(5, &mut rand_chacha::ChaCha8Rng::seed_from_u64(7));
        for r in 0..3 {
            let scale = one[r].iter().fold(0.0f32, |m, v| m.max(v.abs()));
            assert!(scale > 0.0);
            for (a, b) in one[r].iter().zip(&five[r]) {
                assert!((a - b).abs() <= 1e-5 * scale, "role {r}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn balance_evens_out_the_bins() {
        // rows of the three roles' two chunks each, as a 64-window batch gives them
        let loads = |threads| -> Vec<usize> {
            let bins = balance(vec![32, 32, 64, 64, 64, 64], threads, |w| *w);
            bins.iter().map(|b| b.iter().sum()).collect()
        };
        assert_eq!(loads(2), vec![160, 160]);
        assert_eq!(loads(3), vec![128, 96, 96]);
        assert_eq!(loads(1), vec![320]);
        assert_eq!(loads(8).len(), 6);
    }
}
