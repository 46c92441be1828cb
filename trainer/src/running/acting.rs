//! One decision in every game of a run: the learner's team acts ε-greedily (or samples its
//! policy), the opponent as it is told, and finished windows are handed back for the replay.

use rand_chacha::ChaCha8Rng;

use soccer_world::{Command, TeamId, N_ROLES, ROBOTS_PER_TEAM, STOP_ACTION};

use crate::config::{OpponentSpec, TrainConfig};
use crate::learners::act;
use crate::learners::replay::Window;
use crate::nets::agents::{argmax, Actor, AgentSet};
use crate::running::backend::{Away, Backend};
use crate::running::evaluate::Policy;
use crate::running::metrics::Recent;

/// The acting side of a run, kept in its checkpoint: the learner's exploration generator, both
/// teams' recurrent states, the windows being collected, the counters of decisions and frames
/// and the sums since the last metrics line.
pub(super) struct ActingState {
    pub(super) rng: ChaCha8Rng,
    pub(super) actor: Actor,
    pub(super) opp_actor: Actor,
    pub(super) open_windows: Vec<Window>,
    pub(super) recent: Recent,
    pub(super) decisions: u64,
    pub(super) frames: u64,
}

/// One decision in every game: the games, and the acting state it borrows from the run.
pub(super) struct Acting<'a> {
    pub(super) cfg: &'a TrainConfig,
    pub(super) backend: &'a mut dyn Backend,
    pub(super) state: &'a mut ActingState,
    /// Windows that ended, in order (for the replay).
    pub(super) finished: Vec<Window>,
}

impl<'a> Acting<'a> {
    pub(super) fn new(
        cfg: &'a TrainConfig,
        backend: &'a mut dyn Backend,
        state: &'a mut ActingState,
    ) -> Acting<'a> {
        Acting {
            cfg,
            backend,
            state,
            finished: Vec::new(),
        }
    }

    /// One decision in every game: the learner team acts with `agents` (ε-greedy, or the
    /// policy's samples when on-policy), the opponent as `opponent` says.
    pub(super) fn decide(
        &mut self,
        agents: &AgentSet,
        opponent: &Policy,
        on_policy: bool,
    ) -> crate::Result<()> {
        let cfg = self.cfg;
        let n = cfg.envs;
        let eps = cfg.explore.at(self.state.decisions);
        let home: Vec<_> = (0..n)
            .map(|i| self.backend.observe(i, TeamId::Home))
            .collect();
        let refs: Vec<_> = home.iter().map(|h| &h.0).collect();
        let q = self.state.actor.q_values(agents, &refs);
        let mut actions = vec![[0u8; ROBOTS_PER_TEAM]; n];
        for i in 0..n {
            for s in 0..ROBOTS_PER_TEAM {
                let a = act(on_policy, &q[i][s], eps, &mut self.state.rng);
                // a robot the rules hold plays "stop" whatever it is told: that is what it did
                actions[i][s] = if home[i].2[s] { a } else { STOP_ACTION as u8 };
            }
            self.state.actor.record(i, &actions[i]);
        }
        let home_cmds: Vec<[Command; ROBOTS_PER_TEAM]> = actions
            .iter()
            .map(|a| a.map(|u| Command::from_action(u as u32).unwrap_or(Command::STOP)))
            .collect();
        let steps = match opponent {
            _ if cfg.selfplay.opponent == OpponentSpec::Remote => {
                self.backend
                    .step(&home_cmds, Away::Joined, &mut self.state.rng)?
            }
            Policy::BuiltIn(kind) => {
                self.backend
                    .step(&home_cmds, Away::BuiltIn(*kind), &mut self.state.rng)?
            }
            Policy::Agents(agents) => {
                let away = self.agent_commands(agents);
                self.backend
                    .step(&home_cmds, Away::Commands(&away), &mut self.state.rng)?
            }
        };
        self.state.decisions += n as u64;
        for (i, s) in steps.iter().enumerate() {
            let h = &s.home;
            self.state.frames += s.frames as u64;
            self.state.open_windows[i].push(
                &actions[i],
                h.rewards.role,
                h.rewards.team,
                h.rewards.total,
                &h.obs,
                &h.state,
                &h.active,
            );
            let r = &mut self.state.recent;
            r.decisions += 1;
            if s.terminated || s.truncated {
                let mut ep = std::mem::take(&mut self.state.open_windows[i]);
                r.windows += 1;
                r.total += ep.return_total() as f64;
                r.team += ep.team_reward.iter().sum::<f32>() as f64;
                for k in 0..N_ROLES {
                    r.role[k] += (0..ep.len).map(|t| ep.role_reward[t * 3 + k]).sum::<f32>() as f64;
                }
                ep.terminated = s.terminated;
                ep.eps = eps;
                self.finished.push(ep);
                self.state.actor.reset(i, cfg.net.rnn);
                self.state.opp_actor.reset(i, cfg.net.rnn);
                if self.backend.game_over(i) {
                    self.backend.reset(i)?;
                }
                let (o, st, a) = self.backend.observe(i, TeamId::Home);
                self.state.open_windows[i] = Window::start(&o, &st, &a);
            }
        }
        Ok(())
    }

    /// Greedy commands of an agent opponent for the away team of every game.
    fn agent_commands(&mut self, agents: &AgentSet) -> Vec<[Command; ROBOTS_PER_TEAM]> {
        let n = self.cfg.envs;
        let away: Vec<_> = (0..n)
            .map(|i| self.backend.observe(i, TeamId::Away))
            .collect();
        let refs: Vec<_> = away.iter().map(|a| &a.0).collect();
        let q = self.state.opp_actor.q_values(agents, &refs);
        (0..n)
            .map(|i| {
                let acts: [u8; ROBOTS_PER_TEAM] = std::array::from_fn(|s| {
                    if away[i].2[s] {
                        argmax(&q[i][s]) as u8
                    } else {
                        STOP_ACTION as u8
                    }
                });
                self.state.opp_actor.record(i, &acts);
                acts.map(|a| Command::from_action(a as u32).unwrap_or(Command::STOP))
            })
            .collect()
    }
}
