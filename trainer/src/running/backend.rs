//! The one trait through which the trainer sees environments: a batch of games. In-process is
//! the default; `Remote` drives matches on one or more soccer.v1 servers. Both give the same
//! trajectory for the same seed and actions (the end-to-end tests check it).

use rand_chacha::ChaCha8Rng;
use soccer_world::scripted::builtin_commands;
use soccer_world::{
    world_commands, BuiltIn, Command, EnvBatch, EnvStep, SoccerEnv, TeamId, TeamStep, WorldConfig,
    N_ROBOTS, ROBOTS_PER_TEAM,
};

/// Observations, global state and who may move, of one team in one game (the type a soccer.v1
/// world step is read into).
pub use soccer_proto::convert::TeamObs;

/// Who plays the away team in a step.
#[derive(Debug, Clone, Copy)]
pub enum Away<'a> {
    /// Commands chosen by the trainer (an agent opponent), one set per game.
    Commands(&'a [[Command; ROBOTS_PER_TEAM]]),
    /// A built-in team.
    BuiltIn(BuiltIn),
    /// A client that joined the matches plays it (remote games only).
    Joined,
}

/// What the learner team gets from one decision of one game.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub home: TeamStep,
    pub frames: u32,
    pub terminated: bool,
    pub truncated: bool,
}

/// A seat that a remote client takes: the team it joins and the token that drives it.
#[derive(Debug, Clone, PartialEq)]
pub struct Seat {
    pub addr: String,
    pub match_id: String,
    /// `home` or `away`.
    pub team: &'static str,
    pub token: String,
}

/// A batch of games the learner plays in.
pub trait Backend: Send {
    /// Number of games.
    fn len(&self) -> usize;
    /// Is the batch empty?
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Current observations of `team` in game `i`.
    fn observe(&self, i: usize, team: TeamId) -> TeamObs;
    /// Has game `i` ended (only `reset` continues it)?
    fn game_over(&self, i: usize) -> bool;
    /// One decision in every game.
    fn step(
        &mut self,
        home: &[[Command; ROBOTS_PER_TEAM]],
        away: Away<'_>,
        rng: &mut ChaCha8Rng,
    ) -> crate::Result<Vec<Outcome>>;
    /// Starts a new game in slot `i`.
    fn reset(&mut self, i: usize) -> crate::Result<()>;
    /// The whole batch as bytes (checkpoints).
    fn snapshot(&mut self) -> crate::Result<Vec<u8>>;
    /// The seats a remote opponent joins (remote games with a joined away team).
    fn seats(&self) -> Vec<Seat> {
        Vec::new()
    }
}

fn outcome(s: EnvStep) -> Outcome {
    let [home, _] = s.teams;
    Outcome {
        home,
        frames: s.frames,
        terminated: s.terminated,
        truncated: s.truncated,
    }
}

/// Games stepped in this process, over the cores.
#[derive(Debug)]
pub struct InProcess {
    batch: EnvBatch,
}

impl InProcess {
    pub fn new(cfg: &WorldConfig, n: usize, seed: u64) -> crate::Result<InProcess> {
        Ok(InProcess {
            batch: EnvBatch::new(cfg, n, seed)?,
        })
    }

    /// Games restored from `snapshot`'s bytes (resume).
    pub fn restore(bytes: &[u8]) -> crate::Result<InProcess> {
        let worlds: Vec<Vec<u8>> = bincode::deserialize(bytes)
            .map_err(|e| crate::Error::corrupt("in-process games", e))?;
        let envs = worlds
            .iter()
            .map(|w| SoccerEnv::restore(w))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(InProcess {
            batch: EnvBatch::from_envs(envs),
        })
    }

    /// Game `i`.
    pub fn env(&self, i: usize) -> &SoccerEnv {
        &self.batch.envs()[i]
    }
}

impl Backend for InProcess {
    fn len(&self) -> usize {
        self.batch.len()
    }

    fn observe(&self, i: usize, team: TeamId) -> TeamObs {
        let s = &self.batch.envs()[i].observe()[team.index()];
        (s.obs, s.state, s.active)
    }

    fn game_over(&self, i: usize) -> bool {
        self.batch.envs()[i].game_over()
    }

    fn step(
        &mut self,
        home: &[[Command; ROBOTS_PER_TEAM]],
        away: Away<'_>,
        rng: &mut ChaCha8Rng,
    ) -> crate::Result<Vec<Outcome>> {
        if matches!(away, Away::Joined) {
            return Err(crate::Error::Unsupported(
                "a joined (remote) opponent needs the games on a server: train with --server"
                    .into(),
            ));
        }
        let cmds: Vec<[Command; N_ROBOTS]> = (0..self.len())
            .map(|i| {
                let a = match away {
                    Away::Commands(c) => c[i],
                    Away::BuiltIn(kind) => {
                        builtin_commands(kind, self.batch.envs()[i].world(), TeamId::Away, rng)
                    }
                    Away::Joined => [Command::STOP; ROBOTS_PER_TEAM],
                };
                world_commands(&home[i], &a)
            })
            .collect();
        Ok(self.batch.step(&cmds)?.into_iter().map(outcome).collect())
    }

    fn reset(&mut self, i: usize) -> crate::Result<()> {
        self.batch.envs_mut()[i].reset()?;
        Ok(())
    }

    fn snapshot(&mut self) -> crate::Result<Vec<u8>> {
        let worlds: Vec<Vec<u8>> = self.batch.envs().iter().map(|e| e.snapshot()).collect();
        Ok(bincode::serialize(&worlds)?)
    }
}
