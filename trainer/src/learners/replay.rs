//! Training windows ("episodes") of the learner team and the replay buffer that holds them.

use rand::Rng;
use serde::{Deserialize, Serialize};

use soccer_world::{N_ROLES, OBS_DIM, ROBOTS_PER_TEAM, STATE_DIM};

/// One training window of one team: `len` decisions, `len + 1` observations.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Window {
    pub len: usize,
    /// (len + 1) × 5 × OBS_DIM
    pub obs: Vec<f32>,
    /// (len + 1) × STATE_DIM
    pub state: Vec<f32>,
    /// len × 5
    pub actions: Vec<u8>,
    /// len × 3 (GK, D12, F12)
    pub role_reward: Vec<f32>,
    /// len
    pub team_reward: Vec<f32>,
    /// len
    pub total_reward: Vec<f32>,
    /// (len + 1) × 5: which robots the rules let move at each observation. A frozen robot
    /// plays "stop" whatever it is told, so that is the action stored for it, and at the next
    /// step "stop" is the only action its target may take (docs/trainer.md, frozen robots).
    pub active: Vec<bool>,
    /// The exploration rate the window was played with (COMA differentiates the policy that
    /// acted, ε-mixed).
    pub eps: f32,
    /// The last decision ended in a terminal event (no bootstrap).
    pub terminated: bool,
}

impl Window {
    /// A window that starts from `obs` (5 × OBS_DIM), `state` and who may move.
    pub fn start(
        obs: &[[f32; OBS_DIM]; ROBOTS_PER_TEAM],
        state: &[f32; STATE_DIM],
        active: &[bool; ROBOTS_PER_TEAM],
    ) -> Window {
        let mut e = Window::default();
        for o in obs {
            e.obs.extend_from_slice(o);
        }
        e.state.extend_from_slice(state);
        e.active.extend_from_slice(active);
        e
    }

    /// Appends one decision: the actions taken, the rewards, and what came after.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        actions: &[u8; ROBOTS_PER_TEAM],
        role: [f32; N_ROLES],
        team: f32,
        total: f32,
        obs: &[[f32; OBS_DIM]; ROBOTS_PER_TEAM],
        state: &[f32; STATE_DIM],
        active: &[bool; ROBOTS_PER_TEAM],
    ) {
        self.actions.extend_from_slice(actions);
        self.active.extend_from_slice(active);
        self.role_reward.extend_from_slice(&role);
        self.team_reward.push(team);
        self.total_reward.push(total);
        for o in obs {
            self.obs.extend_from_slice(o);
        }
        self.state.extend_from_slice(state);
        self.len += 1;
    }

    /// Could robot `slot` move at observation `step`? (A window built without the record,
    /// as some tests build them, counts every robot as free.)
    pub fn is_active(&self, step: usize, slot: usize) -> bool {
        self.active
            .get(step * ROBOTS_PER_TEAM + slot)
            .copied()
            .unwrap_or(true)
    }

    /// Sum of the total reward over the window.
    pub fn return_total(&self) -> f32 {
        self.total_reward.iter().sum()
    }
}

impl Window {
    /// A window of `t` decisions of random numbers in the right shapes (benchmarks, tests).
    pub fn random(rng: &mut impl Rng, t: usize) -> Window {
        Window {
            len: t,
            obs: (0..(t + 1) * ROBOTS_PER_TEAM * OBS_DIM)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect(),
            state: (0..(t + 1) * STATE_DIM)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect(),
            actions: (0..t * ROBOTS_PER_TEAM)
                .map(|_| rng.random_range(0..20))
                .collect(),
            role_reward: (0..t * 3).map(|_| rng.random_range(0.0..3.0)).collect(),
            team_reward: (0..t).map(|_| rng.random_range(0.0..5.0)).collect(),
            total_reward: (0..t).map(|_| rng.random_range(0.0..10.0)).collect(),
            active: vec![true; (t + 1) * ROBOTS_PER_TEAM],
            eps: 0.0,
            terminated: false,
        }
    }
}

/// A fixed-capacity FIFO of windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Replay {
    capacity: usize,
    items: Vec<Window>,
    /// Where the next window goes once full.
    next: usize,
    /// Windows ever added.
    pub added: u64,
}

impl Replay {
    pub fn new(capacity: usize) -> Replay {
        Replay {
            capacity: capacity.max(1),
            items: Vec::new(),
            next: 0,
            added: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Adds a window, evicting the oldest when full.
    pub fn push(&mut self, e: Window) {
        if self.items.len() < self.capacity {
            self.items.push(e);
        } else {
            self.items[self.next] = e;
        }
        self.next = (self.next + 1) % self.capacity;
        self.added += 1;
    }

    /// `n` windows drawn uniformly with replacement.
    pub fn sample<'a>(&'a self, n: usize, rng: &mut impl Rng) -> Vec<&'a Window> {
        self.sample_ids(n, rng)
            .into_iter()
            .map(|(_, e)| e)
            .collect()
    }

    /// The same draw as [`sample`](Self::sample) (the same windows from the same RNG state),
    /// each with its [`id`](Self::id).
    pub fn sample_ids<'a>(&'a self, n: usize, rng: &mut impl Rng) -> Vec<(u64, &'a Window)> {
        (0..n)
            .map(|_| {
                let i = rng.random_range(0..self.items.len());
                (self.id(i), &self.items[i])
            })
            .collect()
    }

    /// Every window held, with its id.
    pub fn windows(&self) -> Vec<(u64, &Window)> {
        (0..self.items.len())
            .map(|i| (self.id(i), &self.items[i]))
            .collect()
    }

    /// The id of the window in slot `i`: its number in the order of `push`, from 0. A window
    /// keeps its id until it is evicted, and no other window ever has it.
    fn id(&self, i: usize) -> u64 {
        let len = self.items.len();
        // the oldest window sits at `next` (at 0 before the buffer is full)
        self.oldest_id() + ((i + len - self.next % len) % len) as u64
    }

    /// The id of the oldest window held: every id below it is gone.
    pub fn oldest_id(&self) -> u64 {
        self.added - self.items.len() as u64
    }

    /// The most recent `n` windows (on-policy batches).
    pub fn latest(&self, n: usize) -> Vec<&Window> {
        let k = n.min(self.items.len());
        (0..k)
            .map(|i| {
                let idx = (self.next + self.items.len() - 1 - i) % self.items.len();
                &self.items[idx]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;

    fn ep(tag: usize) -> Window {
        Window {
            len: tag,
            ..Window::default()
        }
    }

    proptest! {
        #[test]
        fn capacity_and_eviction(cap in 1usize..20, n in 0usize..60) {
            let mut r = Replay::new(cap);
            for i in 0..n {
                r.push(ep(i));
            }
            prop_assert_eq!(r.len(), n.min(cap));
            // exactly the newest min(n, cap) windows remain
            let mut lens: Vec<usize> = r.items.iter().map(|e| e.len).collect();
            lens.sort();
            let want: Vec<usize> = (n.saturating_sub(cap)..n).collect();
            prop_assert_eq!(lens, want);
            if n > 0 {
                prop_assert_eq!(r.latest(1)[0].len, n - 1);
                // a window's id is its push number (its `len` here), the draw that of `sample`
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(n as u64);
                let ids = r.sample_ids(30, &mut rng.clone());
                let plain = r.sample(30, &mut rng);
                for ((id, e), p) in ids.iter().zip(&plain) {
                    prop_assert_eq!(*id, e.len as u64);
                    prop_assert_eq!(e.len, p.len);
                }
                prop_assert_eq!(r.oldest_id(), n.saturating_sub(cap) as u64);
            }
        }
    }
}
