//! Self-play opponents: snapshots of the learner's networks, the pool that takes turns, and the
//! opponent a run plays now (docs/trainer.md, self-play).

use serde::{Deserialize, Serialize};

use soccer_world::{BuiltIn, N_ROLES};

use crate::config::{OpponentSpec, SelfPlayConfig, WarmupOpponent};
use crate::nets::agents::AgentSet;
use crate::running::evaluate::Policy;

/// A frozen copy of the learner's networks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub at: u64,
    pub params: [Vec<f32>; N_ROLES],
}

/// Self-play bookkeeping.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(super) struct Opponents {
    /// Recent snapshots (to pick the one `lag` windows back).
    pub(super) history: Vec<Snapshot>,
    /// Opponents taking turns.
    pub(super) pool: Vec<Snapshot>,
    pub(super) turn: usize,
    pub(super) schedule_next: usize,
}

impl Opponents {
    /// The opponent now under `cfg`: a built-in team or a set of networks (`fixed`: the
    /// checkpoint opponent's, loaded; a snapshot's weights go into a copy of `learner`).
    pub(super) fn current(
        &self,
        cfg: &SelfPlayConfig,
        fixed: Option<&AgentSet>,
        learner: &AgentSet,
    ) -> Policy {
        match &cfg.opponent {
            OpponentSpec::Scripted => Policy::BuiltIn(BuiltIn::Scripted),
            OpponentSpec::Random => Policy::BuiltIn(BuiltIn::Random),
            OpponentSpec::Idle => Policy::BuiltIn(BuiltIn::Idle),
            // not used to act: the joined client plays (see `step`)
            OpponentSpec::Remote => Policy::BuiltIn(BuiltIn::Idle),
            OpponentSpec::Checkpoint(_) => match fixed {
                Some(a) => Policy::Agents(Box::new(a.clone())),
                None => Policy::BuiltIn(BuiltIn::Idle),
            },
            OpponentSpec::SelfPlay => {
                let pool = &self.pool;
                // with `keep_warmup` the warm-up team takes the turn after the last snapshot
                let seats = pool.len() + usize::from(cfg.keep_warmup && !pool.is_empty());
                let turn = if seats == 0 { 0 } else { self.turn % seats };
                if turn == pool.len() {
                    Policy::BuiltIn(match cfg.warmup_opponent {
                        WarmupOpponent::Scripted => BuiltIn::Scripted,
                        WarmupOpponent::Random => BuiltIn::Random,
                        WarmupOpponent::Idle => BuiltIn::Idle,
                    })
                } else {
                    let s = &pool[turn];
                    let mut a = learner.clone();
                    a.params = s.params.clone();
                    Policy::Agents(Box::new(a))
                }
            }
        }
    }

    /// Self-play: keep a snapshot of `learner` at `windows`; at a scheduled window, the
    /// snapshot of `lag` windows before joins the pool of opponents; the pool takes turns at
    /// every snapshot interval. Returns true when the opponent changed.
    pub(super) fn snapshot(
        &mut self,
        cfg: &SelfPlayConfig,
        windows: u64,
        learner: &AgentSet,
    ) -> bool {
        if cfg.opponent != OpponentSpec::SelfPlay {
            return false;
        }
        let o = self;
        o.history.push(Snapshot {
            at: windows,
            params: learner.params.clone(),
        });
        let keep = (cfg.lag / cfg.snapshot_every.max(1)) as usize + 2;
        if o.history.len() > keep {
            o.history.remove(0);
        }
        let mut changed = false;
        if let Some(&due) = cfg.schedule.get(o.schedule_next) {
            if windows >= due {
                o.schedule_next += 1;
                let want = windows.saturating_sub(cfg.lag);
                if let Some(s) = o
                    .history
                    .iter()
                    .rev()
                    .find(|s| s.at <= want)
                    .or(o.history.first())
                {
                    o.pool.push(s.clone());
                    if o.pool.len() > cfg.pool.max(1) {
                        o.pool.remove(0);
                    }
                }
                changed = true;
            }
        }
        if o.pool.len() + usize::from(cfg.keep_warmup) > 1 {
            o.turn += 1;
            changed = true;
        }
        changed
    }
}
