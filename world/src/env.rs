//! `SoccerEnv`: the decision-level environment over one continuous game. A decision repeats the
//! teams' commands for `frame_skip` frames; a training window is `window_decisions` decisions
//! and ends early at a restart (goal, half time, game end); rewards, observations and the
//! global state come for both teams, each in its own view.

use serde::{Deserialize, Serialize};

use super::action::{world_commands, ActionError, Command, TeamAction};
use super::config::WorldConfig;
use super::ids::{RobotId, TeamId, N_ROBOTS, ROBOTS_PER_TEAM};
use super::observation::{global_state, observe, OBS_DIM, STATE_DIM};
use super::referee::{Call, ResetReason};
use super::reward::{self, Rewards};
use super::world::{World, WorldError};

/// What one team gets back from a decision.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamStep {
    /// Observation of each robot, slot order.
    pub obs: [[f32; OBS_DIM]; ROBOTS_PER_TEAM],
    /// The global state in this team's view.
    pub state: [f32; STATE_DIM],
    pub rewards: Rewards,
    pub reason: ResetReason,
    /// Goals for and against.
    pub score: [u32; 2],
    /// Which robots the rules let move now (a frozen robot's action is ignored).
    pub active: [bool; ROBOTS_PER_TEAM],
}

/// The result of one decision for both teams.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvStep {
    /// Home first.
    pub teams: [TeamStep; 2],
    /// The window ended in a terminal event: the end of the game, the only one (a learner
    /// does not bootstrap past it).
    pub terminated: bool,
    /// The window was cut while play goes on: its decision limit, a goal or half time (a
    /// learner bootstraps past it: a goal restarts play, it does not end the game).
    pub truncated: bool,
    /// The last referee call of the decision.
    pub call: Call,
    /// Frames played in this decision.
    pub frames: u32,
}

/// What a replay keeps of one game frame: positions on the field (home's view: home attacks
/// +x), robot headings, the ball's height, the score and who may move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedFrame {
    pub frame: u32,
    pub half: u32,
    /// Home, away.
    pub score: [u32; 2],
    /// x, y, z in metres.
    pub ball: [f32; 3],
    /// x, y in metres and heading in radians, home GK..F2 then away GK..F2.
    pub robots: [[f32; 3]; N_ROBOTS],
    pub active: [bool; N_ROBOTS],
}

/// Counters that make a window (plain data, part of a snapshot).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Progress {
    decision: u32,
    windows: u64,
    games: u64,
}

/// One continuous game seen as a sequence of training windows.
#[derive(Debug, Serialize, Deserialize)]
pub struct SoccerEnv {
    world: World,
    seed: u64,
    progress: Progress,
    prev_ball_goal: [f32; 2],
    window_done: bool,
    /// Every frame played since `record` was called, when recording.
    #[serde(skip)]
    recording: Option<Vec<RecordedFrame>>,
}

impl SoccerEnv {
    /// A new environment; its first game is seeded by `seed`, later games by seeds derived
    /// from it.
    pub fn new(cfg: WorldConfig, seed: u64) -> Result<SoccerEnv, WorldError> {
        let world = World::new(cfg, seed)?;
        let mut env = SoccerEnv {
            world,
            seed,
            progress: Progress {
                decision: 0,
                windows: 0,
                games: 0,
            },
            prev_ball_goal: [0.0; 2],
            window_done: false,
            recording: None,
        };
        env.prev_ball_goal = env.ball_goal_distances();
        Ok(env)
    }

    /// The game being played.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Mutable access for scripted scenarios and tests.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// Starts a new game (seed derived from the env's seed and the game count) and returns
    /// both teams' first observations.
    pub fn reset(&mut self) -> Result<[TeamStep; 2], WorldError> {
        self.progress.games += 1;
        let game_seed = derive_seed(self.seed, self.progress.games);
        self.world = World::new(self.world.config().clone(), game_seed)?;
        self.progress.decision = 0;
        self.window_done = false;
        self.prev_ball_goal = self.ball_goal_distances();
        Ok(TeamId::BOTH.map(|t| self.team_step(t, Rewards::default(), Call::GameStart)))
    }

    /// Re-seeds the env and starts its first game afresh.
    pub fn reseed(&mut self, seed: u64) -> Result<[TeamStep; 2], WorldError> {
        self.seed = seed;
        self.progress.games = 0;
        self.world = World::new(self.world.config().clone(), seed)?;
        self.progress.decision = 0;
        self.window_done = false;
        self.prev_ball_goal = self.ball_goal_distances();
        Ok(TeamId::BOTH.map(|t| self.team_step(t, Rewards::default(), Call::GameStart)))
    }

    /// Current observations without stepping.
    pub fn observe(&self) -> [TeamStep; 2] {
        TeamId::BOTH.map(|t| self.team_step(t, Rewards::default(), Call::None))
    }

    /// Validates both teams' orders into ten commands; nothing is stepped on error.
    pub fn commands(
        home: &TeamAction,
        away: &TeamAction,
    ) -> Result<[Command; N_ROBOTS], ActionError> {
        let h = home.to_commands(TeamId::Home)?;
        let a = away.to_commands(TeamId::Away)?;
        Ok(world_commands(&h, &a))
    }

    /// Plays one decision with validated commands. After a window ends the next call starts a
    /// new window of the same game; after the game ends, call `reset`.
    pub fn step(&mut self, cmds: &[Command; N_ROBOTS]) -> Result<EnvStep, WorldError> {
        if self.window_done {
            self.progress.decision = 0;
            self.progress.windows += 1;
            self.window_done = false;
        }
        let timing = self.world.config().timing.clone();
        let mut last = Call::None;
        let mut scored = [false; 2];
        let mut frames = 0;
        for _ in 0..timing.frame_skip {
            let call = self.world.step_frame(cmds)?;
            frames += 1;
            if self.recording.is_some() {
                let f = self.recorded_frame();
                if let Some(rec) = self.recording.as_mut() {
                    rec.push(f);
                }
            }
            if call != Call::None {
                last = call;
            }
            if let Call::Goal { scorer } = call {
                scored[scorer.index()] = true;
            }
            if call.ends_window() {
                break;
            }
        }
        self.progress.decision += 1;
        // only the end of the game is terminal; a goal or half time is a restart that ends the
        // window as a truncation (docs/trainer.md, windows)
        let terminated = last == Call::GameEnd;
        let truncated = !terminated
            && (matches!(last, Call::Goal { .. } | Call::HalfTime)
                || self.progress.decision >= timing.window_decisions);
        self.window_done = terminated || truncated;
        let cfg = self.world.config().reward.clone();
        let teams = TeamId::BOTH.map(|t| {
            let (me, them) = (t.index(), t.other().index());
            let r = reward::compute(
                &self.world,
                t,
                &cfg,
                self.prev_ball_goal[me],
                scored[me],
                scored[them],
            );
            let mut step = self.team_step(t, r, last);
            if truncated && step.reason == ResetReason::None {
                step.reason = ResetReason::EpisodeEnd;
            }
            step
        });
        self.prev_ball_goal = self.ball_goal_distances();
        Ok(EnvStep {
            teams,
            terminated,
            truncated,
            call: last,
            frames,
        })
    }

    /// Has the game ended (only `reset` continues)?
    pub fn game_over(&self) -> bool {
        self.world.referee().ended()
    }

    /// Decisions played in the current window.
    pub fn decision_in_window(&self) -> u32 {
        self.progress.decision
    }

    fn ball_goal_distances(&self) -> [f32; 2] {
        TeamId::BOTH.map(|t| reward::ball_goal_distance(&self.world, t))
    }

    fn team_step(&self, team: TeamId, rewards: Rewards, call: Call) -> TeamStep {
        let mut obs = [[0.0; OBS_DIM]; ROBOTS_PER_TEAM];
        let mut active = [false; ROBOTS_PER_TEAM];
        for slot in 0..ROBOTS_PER_TEAM {
            let id = RobotId { team, slot };
            observe(&self.world, id, &mut obs[slot]);
            active[slot] = self.world.referee().active(id);
        }
        let mut state = [0.0; STATE_DIM];
        global_state(&self.world, team, &mut state);
        let s = self.world.referee().score;
        TeamStep {
            obs,
            state,
            rewards,
            reason: call.reason_for(team),
            score: [s[team.index()], s[team.other().index()]],
            active,
        }
    }

    /// The env's state as versioned bytes (world, counters, seed).
    pub fn snapshot(&self) -> Vec<u8> {
        let mut out = self.world.snapshot();
        let tail = bincode::serialize(&(
            self.seed,
            self.progress,
            self.prev_ball_goal,
            self.window_done,
        ))
        .unwrap_or_default();
        out.extend_from_slice(&tail);
        out.extend_from_slice(&(tail.len() as u32).to_le_bytes());
        out
    }

    /// Restores an env from `snapshot`'s bytes.
    pub fn restore(bytes: &[u8]) -> Result<SoccerEnv, WorldError> {
        let bad = || WorldError::Snapshot("truncated env snapshot".into());
        if bytes.len() < 4 {
            return Err(bad());
        }
        let n = bytes.len();
        let tail_len =
            u32::from_le_bytes([bytes[n - 4], bytes[n - 3], bytes[n - 2], bytes[n - 1]]) as usize;
        let split = n.checked_sub(4 + tail_len).ok_or_else(bad)?;
        let world = World::restore(&bytes[..split])?;
        let (seed, progress, prev_ball_goal, window_done) =
            bincode::deserialize(&bytes[split..n - 4])
                .map_err(|e| WorldError::Snapshot(format!("corrupt env snapshot: {e}")))?;
        Ok(SoccerEnv {
            world,
            seed,
            progress,
            prev_ball_goal,
            window_done,
            recording: None,
        })
    }

    /// Starts recording every frame (from the current one), forgetting any earlier recording.
    pub fn record(&mut self) {
        self.recording = Some(vec![self.recorded_frame()]);
    }

    /// The frames recorded so far; recording goes on.
    pub fn recorded(&self) -> &[RecordedFrame] {
        self.recording.as_deref().unwrap_or(&[])
    }

    fn recorded_frame(&self) -> RecordedFrame {
        let f = self.world.field_state();
        let r = self.world.referee();
        let pos = |b: &super::world::field_state::BodyState| [b.pos.x, b.pos.y, b.pos.z];
        let heading = |b: &super::world::field_state::BodyState| {
            let q = b.rot;
            (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        };
        RecordedFrame {
            frame: r.frame,
            half: r.half,
            score: r.score,
            ball: pos(&f.ball),
            robots: std::array::from_fn(|i| {
                let p = pos(&f.robots[i]);
                [p[0], p[1], heading(&f.robots[i])]
            }),
            active: std::array::from_fn(|i| {
                r.active(RobotId {
                    team: if i < ROBOTS_PER_TEAM {
                        TeamId::Home
                    } else {
                        TeamId::Away
                    },
                    slot: i % ROBOTS_PER_TEAM,
                })
            }),
        }
    }
}

/// A seed for the `n`-th item derived from `base` (SplitMix64), so that worlds of a batch and
/// successive games are independent but reproducible.
pub fn derive_seed(base: u64, n: u64) -> u64 {
    let mut z = base.wrapping_add(n.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
