//! The target networks' values of replay windows kept between hard target copies (the
//! value-decomposition learner's cache, `learn.cache_targets`).

use std::collections::HashMap;

use rayon::prelude::*;
use soccer_world::{N_ACTIONS, ROBOTS_PER_TEAM};

use crate::learners::batch::{TrainBatch, Unroll};
use crate::learners::replay::Window;
use crate::nets::agents::AgentSet;

/// The target networks' Q values of replay windows, by window id, for as long as the target
/// networks stay the same: under a hard copy every N updates a window is sampled ~N·batch/replay
/// times between copies (~200 in the paper's setting) but its target values change only at a
/// copy. Each window's values are computed alone (its three role networks over its own rows),
/// so they are the same numbers whichever windows it was sampled with, and a run whose cache
/// starts empty (a resumed one) gives the same numbers as one whose cache is full.
#[derive(Debug, Default)]
pub struct TargetCache {
    /// The target networks the values belong to (hard copies so far).
    version: Option<u64>,
    /// Window id → (len + 1) × 5 × A values.
    map: HashMap<u64, Vec<f32>>,
    /// Windows of sampled batches found in the cache, and computed.
    pub hits: u64,
    pub misses: u64,
}

impl TargetCache {
    /// Forgets every value (the target networks were replaced).
    pub fn clear(&mut self) {
        self.version = None;
        self.map.clear();
    }

    /// Windows held.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// The values of window `id` (filled).
    pub fn values(&self, id: u64) -> &[f32] {
        &self.map[&id]
    }

    /// Drops what is stale (other target networks than `version`, windows older than
    /// `oldest`) and computes with `target` what `eps` lack, each window alone, the windows in
    /// parallel; returns how many were computed.
    pub fn fill(
        &mut self,
        target: &AgentSet,
        eps: &[(u64, &Window)],
        oldest: u64,
        version: u64,
    ) -> usize {
        let cache = self;
        if cache.version != Some(version) {
            cache.map.clear();
            cache.version = Some(version);
        }
        cache.map.retain(|id, _| *id >= oldest);
        let mut missing: Vec<(u64, &Window)> = eps
            .iter()
            .filter(|(id, _)| !cache.map.contains_key(id))
            .copied()
            .collect();
        missing.sort_by_key(|(id, _)| *id);
        missing.dedup_by_key(|(id, _)| *id);
        let fresh: Vec<(u64, Vec<f32>)> = missing
            .par_iter()
            .with_max_len(1)
            .map(|(id, ep)| (*id, window_target_q(target, ep)))
            .collect();
        let n = fresh.len();
        cache.misses += n as u64;
        cache.hits += (eps.len() - n) as u64;
        cache.map.extend(fresh);
        n
    }
}

/// The target networks' Q values of one window computed alone: (len + 1) × 5 × A.
pub fn window_target_q(target: &AgentSet, ep: &Window) -> Vec<f32> {
    let batch = TrainBatch::new(&[ep], 1, 1.0);
    let mut unroll = Unroll::values_only();
    unroll.forward(target, &batch);
    let mut out = Vec::with_capacity((ep.len + 1) * ROBOTS_PER_TEAM * N_ACTIONS);
    for s in 0..=ep.len {
        for slot in 0..ROBOTS_PER_TEAM {
            out.extend_from_slice(unroll.q_at(&batch, 0, slot, s));
        }
    }
    out
}
