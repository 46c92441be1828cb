//! The lockstep decision, what soccer.v1 (`service`) and dm_env_rpc both play a decision
//! through: work on a match under its lock with panics contained (`on_match`), one client team's
//! decision waiting for the other up to the deadline (`decide`), and the match's side of it:
//! orders stored, the decision played once every client team's are in (built-in teams'
//! commands computed then), the late team's stop after the deadline.

use std::sync::Arc;
use std::time::{Duration, Instant};

use rayon::prelude::*;
use soccer_proto::convert::Driver;
use soccer_world::scripted::builtin_commands;
use soccer_world::{
    panic_text, world_commands, Command, EnvStep, SoccerEnv, TeamId, N_ROBOTS, ROBOTS_PER_TEAM,
};
use tokio::sync::watch;

use super::error::ServerError;
use super::matches::{Match, Play, TeamPlays};

/// Runs `f` on match `arc` under its lock. A match of one world runs it in place: its work is
/// one world's (a decision ~0.1 ms), and a hand-off to a blocking thread and back cost more than
/// that on the critical path (docs/server.md, benchmark). A match of more worlds runs it on a
/// blocking thread, off the async runtime, so that stepping many worlds never holds up a tokio
/// worker. A panic inside `f` is contained: the call answers
/// INTERNAL naming the match, the match is marked failed (every later call on it answers
/// FAILED_PRECONDITION), and every other match goes on untouched.
pub(super) async fn on_match<T: Send + 'static>(
    arc: &Arc<tokio::sync::Mutex<Match>>,
    f: impl FnOnce(&mut Match) -> Result<T, ServerError> + Send + 'static,
) -> Result<T, ServerError> {
    let mut m = arc.clone().lock_owned().await;
    let inline = m.envs.len() == 1;
    let run = move || {
        m.check_failed()?;
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(&mut m))) {
            Ok(r) => r,
            Err(p) => {
                let why = format!("the server panicked while running it: {}", panic_text(&*p));
                tracing::error!(match_id = %m.id, %why, "match failed");
                m.failed = Some(why.clone());
                m.close();
                Err(ServerError::Internal(format!("match {}: {why}", m.id)))
            }
        }
    };
    if inline {
        return run();
    }
    tokio::task::spawn_blocking(run)
        .await
        .map_err(|e| ServerError::Internal(format!("the match's worker thread: {e}")))?
}

/// One decision of a client team: `submit` checks and stores its orders under the match's lock
/// and says which team it is and whether that played the decision (or answers at once,
/// `Err(answer)`, storing nothing); if it did not play it, the call waits in
/// lockstep for the other team up to the deadline (or, before its first Step, the join
/// timeout), after which the late team plays stop. `answer` is built under the lock from the
/// decision played. What soccer.v1's Step and Play and dm_env_rpc's Step share.
pub(super) async fn decide<T: Send + 'static>(
    arc: &Arc<tokio::sync::Mutex<Match>>,
    submit: impl FnOnce(&mut Match) -> Result<Result<(TeamId, bool), T>, ServerError> + Send + 'static,
    answer: impl Fn(&Match, TeamId) -> Result<T, ServerError> + Send + Sync + 'static,
) -> Result<T, ServerError> {
    let answer = Arc::new(answer);
    let first = answer.clone();
    let submitted = on_match(arc, move |m| {
        let generation = m.generation();
        let (team, advanced) = match submit(m)? {
            Ok(submitted) => submitted,
            Err(at_once) => return Ok(Submitted::Answered(at_once)),
        };
        if advanced {
            // this call played the decision: answer under the same lock, on the same thread
            // (one hand-off a decision, not two)
            return Ok(Submitted::Answered(first(m, team)?));
        }
        // subscribed under the lock: the other team's submission cannot come in between
        Ok(Submitted::Waiting {
            team,
            generation,
            rx: m.subscribe(),
            deadline: m.wait_for_other(team),
        })
    })
    .await?;
    let (team, generation, mut rx, deadline) = match submitted {
        Submitted::Answered(resp) => return Ok(resp),
        Submitted::Waiting {
            team,
            generation,
            rx,
            deadline,
        } => (team, generation, rx, deadline),
    };
    let waited = Instant::now();
    let timed_out = tokio::time::timeout(deadline, rx.wait_for(|g| *g > generation))
        .await
        .is_err();
    let waited = waited.elapsed().as_millis() as u64;
    on_match(arc, move |m| {
        // the wait is the other team's doing: how slow it plays (StepResponse.slow_ms)
        let other = team.other().index();
        m.slow_ms[other] = m.slow_ms[other].saturating_add(waited);
        if m.closed {
            return Err(ServerError::NotFound(format!(
                "match {} was closed while this Step waited for the other team",
                m.id
            )));
        }
        if timed_out {
            tracing::warn!(match_id = %m.id, ?team, "the other team missed the deadline: it plays stop");
            m.force(generation);
        }
        answer(m, team)
    })
    .await
}

/// What a Step's first visit to its match left: the answer, when the call played the decision,
/// or what to wait on for the other team.
enum Submitted<T> {
    Answered(T),
    Waiting {
        team: TeamId,
        generation: u64,
        rx: tokio::sync::watch::Receiver<u64>,
        deadline: Duration,
    },
}

type TeamCommands = Vec<[Command; ROBOTS_PER_TEAM]>;

impl Match {
    /// Stores a team's orders; steps when every client-driven team has sent its own.
    /// Returns true when this call advanced the match.
    pub fn submit(&mut self, team: TeamId, cmds: TeamPlays) -> bool {
        self.pending[team.index()] = Some(cmds);
        self.joined[team.index()] = true;
        self.last_used = Instant::now();
        if self.ready() {
            self.advance();
            true
        } else {
            false
        }
    }

    fn ready(&self) -> bool {
        TeamId::BOTH
            .iter()
            .all(|t| self.drivers[t.index()] != Driver::Client || self.pending[t.index()].is_some())
    }

    /// Plays the decision with what is pending; a client team with nothing pending plays stop.
    /// Built-in commands (a built-in team's, or a client team's that asked for a built-in's)
    /// are computed here, home's worlds then away's, in world order: a client team that asks
    /// for a built-in in every world draws from the match's generator as a match created with
    /// that built-in team does.
    fn advance(&mut self) {
        if self.panic_on_step {
            panic!("test hook: match {} panics in its first decision", self.id);
        }
        let n = self.envs.len();
        let mut team_cmds: [TeamCommands; 2] = [Vec::new(), Vec::new()];
        for t in TeamId::BOTH {
            let plays = match self.drivers[t.index()] {
                Driver::Client => match self.pending[t.index()].take() {
                    Some(p) => p,
                    None => {
                        self.late[t.index()] += 1;
                        vec![Play::Commands([Command::STOP; ROBOTS_PER_TEAM]); n]
                    }
                },
                Driver::BuiltIn(kind) => vec![Play::BuiltIn(kind); n],
            };
            team_cmds[t.index()] = plays
                .iter()
                .zip(&self.envs)
                .map(|(p, e)| match p {
                    Play::Commands(c) => *c,
                    Play::BuiltIn(kind) => builtin_commands(*kind, e.world(), t, &mut self.rng),
                })
                .collect();
        }
        let cmds: Vec<[Command; N_ROBOTS]> = (0..n)
            .map(|i| world_commands(&team_cmds[0][i], &team_cmds[1][i]))
            .collect();
        // a world whose game is over stays as it is until Reset (its orders are ignored); the
        // commands are validated, so stepping a live world cannot fail
        let play = |(e, c): (&mut SoccerEnv, &[Command; N_ROBOTS])| {
            if e.game_over() {
                Ok(None)
            } else {
                e.step(c).map(Some)
            }
        };
        // one world is stepped on this thread: handing it to the pool and waiting costs more
        // than the parallelism gives
        let steps: Vec<Result<Option<EnvStep>, soccer_world::WorldError>> = if n == 1 {
            self.envs.iter_mut().zip(cmds.iter()).map(play).collect()
        } else {
            self.envs
                .par_iter_mut()
                .zip(cmds.par_iter())
                .map(play)
                .collect()
        };
        // the orders are validated, so only a broken world (its physics panicked) fails here
        if let Some((i, e)) = steps
            .iter()
            .enumerate()
            .find_map(|(i, s)| s.as_ref().err().map(|e| (i, e)))
        {
            panic!("world {i}: {e}");
        }
        let steps = steps.into_iter().map(|s| s.ok().flatten()).collect();
        self.last = Some(Arc::new(steps));
        self.generation += 1;
        self.tx.send_replace(self.generation);
    }

    /// The result of the last decision.
    pub fn last(&self) -> Option<Arc<Vec<Option<EnvStep>>>> {
        self.last.clone()
    }

    pub fn generation(&self) -> u64 {
        self.generation
    }

    pub fn subscribe(&self) -> watch::Receiver<u64> {
        self.tx.subscribe()
    }

    /// How long `team`'s Step waits for the other team: the lockstep deadline, or the join
    /// timeout while the other team has not sent a Step yet.
    pub fn wait_for_other(&self, team: TeamId) -> Duration {
        if self.joined[team.other().index()] {
            self.deadline
        } else {
            self.join_timeout
        }
    }

    /// After the deadline (or the join timeout): the missing team plays stop.
    pub fn force(&mut self, generation: u64) {
        if self.generation == generation {
            // a team that let the join timeout pass is now simply late: the next decisions
            // wait for it only up to the deadline
            for t in TeamId::BOTH {
                if self.pending[t.index()].is_none() {
                    self.joined[t.index()] = true;
                }
            }
            self.advance();
        }
    }
}
