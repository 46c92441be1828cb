//! `EnvBatch`: many environments stepped together, spread over the cores — the unit of work of
//! the trainer and the server.

use rayon::prelude::*;

use super::action::{ActionError, Command, TeamAction};
use super::config::WorldConfig;
use super::env::{derive_seed, EnvStep, SoccerEnv, TeamStep};
use super::ids::N_ROBOTS;
use super::world::WorldError;

/// A batch of independent games.
#[derive(Debug)]
pub struct EnvBatch {
    envs: Vec<SoccerEnv>,
}

impl EnvBatch {
    /// `n` games; game `i` is seeded with `derive_seed(seed, i)`.
    pub fn new(cfg: &WorldConfig, n: usize, seed: u64) -> Result<EnvBatch, WorldError> {
        let envs = (0..n)
            .map(|i| SoccerEnv::new(cfg.clone(), derive_seed(seed, i as u64)))
            .collect::<Result<_, _>>()?;
        Ok(EnvBatch { envs })
    }

    /// A batch of existing games (restored from snapshots).
    pub fn from_envs(envs: Vec<SoccerEnv>) -> EnvBatch {
        EnvBatch { envs }
    }

    /// Number of games.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Is the batch empty?
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The games.
    pub fn envs(&self) -> &[SoccerEnv] {
        &self.envs
    }

    /// Mutable access to the games.
    pub fn envs_mut(&mut self) -> &mut [SoccerEnv] {
        &mut self.envs
    }

    /// Validates every world's orders (home, away); on any error nothing is stepped.
    pub fn commands(
        &self,
        orders: &[(TeamAction, TeamAction)],
    ) -> Result<Vec<[Command; N_ROBOTS]>, ActionError> {
        if orders.len() != self.envs.len() {
            return Err(ActionError::WrongWorldCount {
                expected: self.envs.len(),
                got: orders.len(),
            });
        }
        orders
            .iter()
            .enumerate()
            .map(|(world, (h, a))| {
                SoccerEnv::commands(h, a).map_err(|e| ActionError::InWorld {
                    world,
                    source: Box::new(e),
                })
            })
            .collect()
    }

    /// Steps every game one decision in parallel; a game that has ended is reset first, and
    /// its step reports the new game's first decision.
    pub fn step(&mut self, cmds: &[[Command; N_ROBOTS]]) -> Result<Vec<EnvStep>, WorldError> {
        assert_eq!(cmds.len(), self.envs.len(), "one command set per world");
        self.envs
            .par_iter_mut()
            .zip(cmds.par_iter())
            .with_min_len(1)
            .map(|(env, c)| {
                if env.game_over() {
                    env.reset()?;
                }
                env.step(c)
            })
            .collect()
    }

    /// Resets every game.
    pub fn reset(&mut self) -> Result<Vec<[TeamStep; 2]>, WorldError> {
        self.envs.par_iter_mut().map(|e| e.reset()).collect()
    }
}
