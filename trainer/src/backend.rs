//! The one trait through which the trainer sees environments: a batch of games. In-process is
//! the default; the remote back-end (gRPC) implements the same trait.

use env_server::world::{Command, EnvBatch, EnvStep, SoccerEnv, WorldConfig, N_ROBOTS};

/// A batch of games the learner plays in.
pub trait Backend: Send {
    /// Number of games.
    fn len(&self) -> usize;
    /// Is the batch empty?
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Game `i` (its observations, world and snapshot).
    fn env(&self, i: usize) -> &SoccerEnv;
    /// One decision in every game.
    fn step(&mut self, cmds: &[[Command; N_ROBOTS]]) -> anyhow::Result<Vec<EnvStep>>;
    /// Starts a new game in slot `i`.
    fn reset(&mut self, i: usize) -> anyhow::Result<()>;
}

/// Games stepped in this process, over the cores.
#[derive(Debug)]
pub struct InProcess {
    batch: EnvBatch,
}

impl InProcess {
    pub fn new(cfg: &WorldConfig, n: usize, seed: u64) -> anyhow::Result<InProcess> {
        Ok(InProcess {
            batch: EnvBatch::new(cfg, n, seed)?,
        })
    }

    /// Games restored from snapshots (resume).
    pub fn from_envs(envs: Vec<SoccerEnv>) -> InProcess {
        InProcess {
            batch: EnvBatch::from_envs(envs),
        }
    }
}

impl Backend for InProcess {
    fn len(&self) -> usize {
        self.batch.len()
    }

    fn env(&self, i: usize) -> &SoccerEnv {
        &self.batch.envs()[i]
    }

    fn step(&mut self, cmds: &[[Command; N_ROBOTS]]) -> anyhow::Result<Vec<EnvStep>> {
        Ok(self.batch.step(cmds)?)
    }

    fn reset(&mut self, i: usize) -> anyhow::Result<()> {
        self.batch.envs_mut()[i].reset()?;
        Ok(())
    }
}
