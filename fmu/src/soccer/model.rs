//! `SoccerModel`: one match of the soccer world behind the FMI layer. A step of h seconds
//! plays h / (frame_skip x 50 ms) decisions of `SoccerEnv::step`, each with the inputs as they
//! stand and the away team from the inputs or a built-in team, exactly as the env server plays
//! a match (the built-in team's RNG seeded the same way).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use soccer_world::scripted::builtin_commands;
use soccer_world::{
    derive_seed, BuiltIn, Command, EnvStep, KickoffGoalRule, RobotModel, RobotVersion, SoccerEnv,
    TeamId, TeamStep, WorldConfig, N_ROBOTS, ROBOTS_PER_TEAM,
};

use super::variables::{variables, Var};
use crate::fmi3::{FmuError, Model, ModelInfo, StepEnd, Store, VarSpec};

/// A frame in seconds, as the FMU's clock counts it (`TimingConfig::FRAME_S` is the f32 0.05;
/// a master's communication points are multiples of the f64 0.05).
const FRAME_S: f64 = 0.05;

/// Who plays away.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AwaySide {
    /// The master, through the `away_*` inputs.
    Inputs,
    BuiltIn(BuiltIn),
}

/// How the driven robots are commanded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Control {
    Discrete,
    Raw,
}

/// The parameters, read once at initialisation.
#[derive(Debug, Clone, PartialEq)]
pub struct SoccerParams {
    pub seed: u64,
    pub cfg: WorldConfig,
    pub away: AwaySide,
    pub control: Control,
}

impl SoccerParams {
    /// The parameters in `store` (already range-checked by the layer).
    pub fn read(store: &Store) -> Result<SoccerParams, FmuError> {
        let int = |v: Var| store.i32(v.vr()).first().copied().unwrap_or(0);
        let mut cfg = WorldConfig::default();
        cfg.robot_model = if int(Var::RobotModel) == 1 {
            RobotModel::Simple
        } else {
            RobotModel::Jointed
        };
        cfg.robot_version = if int(Var::RobotVersion) == 1 {
            RobotVersion::V1
        } else {
            RobotVersion::V2
        };
        cfg.rules.no_goal_from_kickoff = match int(Var::KickoffGoalRule) {
            0 => KickoffGoalRule::Off,
            2 => KickoffGoalRule::Indirect,
            _ => KickoffGoalRule::Direct,
        };
        cfg.timing.half_frames = int(Var::HalfFrames) as u32;
        cfg.timing.frame_skip = int(Var::FrameSkip) as u32;
        cfg.validate()
            .map_err(|e| FmuError::Value(format!("the parameters make no valid world: {e}")))?;
        let away = match int(Var::Away) {
            0 => AwaySide::Inputs,
            2 => AwaySide::BuiltIn(BuiltIn::Random),
            3 => AwaySide::BuiltIn(BuiltIn::Idle),
            _ => AwaySide::BuiltIn(BuiltIn::Scripted),
        };
        let control = if int(Var::Control) == 1 {
            Control::Raw
        } else {
            Control::Discrete
        };
        Ok(SoccerParams {
            seed: store.u64(Var::Seed.vr()).first().copied().unwrap_or(0),
            cfg,
            away,
            control,
        })
    }

    /// Seconds a decision lasts.
    pub fn decision_s(&self) -> f64 {
        self.cfg.timing.frame_skip as f64 * FRAME_S
    }
}

/// The seed of the built-in team's RNG, as the env server derives it for a match.
pub fn builtin_rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(derive_seed(seed, 0xB111))
}

/// One match.
#[derive(Debug)]
pub struct SoccerModel {
    params: SoccerParams,
    env: SoccerEnv,
    rng: ChaCha8Rng,
}

#[derive(Serialize, Deserialize)]
struct Saved {
    env: Vec<u8>,
    rng: ChaCha8Rng,
}

/// A team's five commands from the inputs.
fn team_commands(store: &Store, team: TeamId, control: Control) -> [Command; ROBOTS_PER_TEAM] {
    let (actions, wheels, kick, jump, dribble) = match team {
        TeamId::Home => (
            Var::HomeActions,
            Var::HomeWheels,
            Var::HomeKick,
            Var::HomeJump,
            Var::HomeDribble,
        ),
        TeamId::Away => (
            Var::AwayActions,
            Var::AwayWheels,
            Var::AwayKick,
            Var::AwayJump,
            Var::AwayDribble,
        ),
    };
    std::array::from_fn(|r| match control {
        // in range: the layer checked 0..=19 on set
        Control::Discrete => {
            let a = store.i32(actions.vr())[r];
            Command::from_action(a as u32).unwrap_or(Command::STOP)
        }
        Control::Raw => {
            let w = store.f64(wheels.vr());
            let k = store.f64(kick.vr());
            Command {
                left: w[2 * r] as f32,
                right: w[2 * r + 1] as f32,
                kick_speed: k[2 * r] as f32,
                kick_angle: k[2 * r + 1] as f32,
                jump: store.f64(jump.vr())[r] as f32,
                dribble: store.bool(dribble.vr())[r],
            }
        }
    })
}

fn write_team(store: &mut Store, team: TeamId, t: &TeamStep) {
    let (obs, state, reason) = match team {
        TeamId::Home => (Var::HomeObs, Var::HomeState, Var::HomeResetReason),
        TeamId::Away => (Var::AwayObs, Var::AwayState, Var::AwayResetReason),
    };
    let o = store.f32_mut(obs.vr());
    for (r, row) in t.obs.iter().enumerate() {
        o[r * row.len()..(r + 1) * row.len()].copy_from_slice(row);
    }
    store.f32_mut(state.vr()).copy_from_slice(&t.state);
    store.i32_mut(reason.vr())[0] = t.reason as i32;
}

impl SoccerModel {
    pub fn params(&self) -> &SoccerParams {
        &self.params
    }

    pub fn env(&self) -> &SoccerEnv {
        &self.env
    }

    /// The ten commands of one decision: home's from the inputs, away's from the inputs or the
    /// built-in team.
    fn commands(&mut self, store: &Store) -> [Command; N_ROBOTS] {
        let home = team_commands(store, TeamId::Home, self.params.control);
        let away = match self.params.away {
            AwaySide::Inputs => team_commands(store, TeamId::Away, self.params.control),
            AwaySide::BuiltIn(kind) => {
                builtin_commands(kind, self.env.world(), TeamId::Away, &mut self.rng)
            }
        };
        soccer_world::world_commands(&home, &away)
    }

    /// The world's state now into the outputs (observations, positions, score).
    fn write_world(&self, store: &mut Store) {
        let w = self.env.world();
        let r = w.referee();
        store.i32_mut(Var::Frame.vr())[0] = r.frame as i32;
        store.i32_mut(Var::Half.vr())[0] = r.half as i32;
        store
            .i32_mut(Var::Score.vr())
            .copy_from_slice(&[r.score[0] as i32, r.score[1] as i32]);
        let f = w.field_state();
        let b = &f.ball;
        store.f32_mut(Var::Ball.vr()).copy_from_slice(&[
            b.pos.x, b.pos.y, b.pos.z, b.linvel.x, b.linvel.y, b.linvel.z,
        ]);
        let robots = store.f32_mut(Var::Robots.vr());
        for (i, s) in f.robots.iter().enumerate() {
            let q = s.rot;
            let heading =
                (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
            robots[3 * i..3 * i + 3].copy_from_slice(&[s.pos.x, s.pos.y, heading]);
        }
        store.bool_mut(Var::Terminated.vr())[0] = self.env.game_over();
    }

    fn write_step(&self, store: &mut Store, teams: &[TeamStep; 2]) {
        for t in TeamId::BOTH {
            write_team(store, t, &teams[t.index()]);
        }
        let active = store.bool_mut(Var::Active.vr());
        for t in TeamId::BOTH {
            let a = &teams[t.index()].active;
            active[t.index() * ROBOTS_PER_TEAM..(t.index() + 1) * ROBOTS_PER_TEAM]
                .copy_from_slice(a);
        }
        self.write_world(store);
    }

    /// Plays one decision with the inputs in `store` (public for the benchmark and tests, which
    /// compare it with `SoccerEnv::step`).
    pub fn decide(&mut self, store: &Store) -> Result<EnvStep, FmuError> {
        let cmds = self.commands(store);
        self.env
            .step(&cmds)
            .map_err(|e| FmuError::Step(format!("the world failed: {e}")))
    }
}

fn add_rewards(sum: &mut [[f32; 7]; 2], step: &EnvStep) {
    for t in TeamId::BOTH {
        let r = &step.teams[t.index()].rewards;
        let s = &mut sum[t.index()];
        for i in 0..ROBOTS_PER_TEAM {
            s[i] += r.robot[i];
        }
        s[5] += r.team;
        s[6] += r.total;
    }
}

fn write_rewards(store: &mut Store, sum: &[[f32; 7]; 2]) {
    let slots = [
        (
            Var::HomeRobotRewards,
            Var::HomeTeamReward,
            Var::HomeTotalReward,
        ),
        (
            Var::AwayRobotRewards,
            Var::AwayTeamReward,
            Var::AwayTotalReward,
        ),
    ];
    for (t, (robot, team, total)) in slots.into_iter().enumerate() {
        store
            .f32_mut(robot.vr())
            .copy_from_slice(&sum[t][..ROBOTS_PER_TEAM]);
        store.f32_mut(team.vr())[0] = sum[t][5];
        store.f32_mut(total.vr())[0] = sum[t][6];
    }
}

impl Model for SoccerModel {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "soccer",
            identifier: "soccer",
            token: "{5ec0c3e7-0001-4f4d-8a51-50cce7f30a00}",
            description: "One 5 vs 5 robot soccer match of the rapier3d world (docs/fmi.md)",
            step_size: 2.0 * FRAME_S,
            stop_time: 2.0 * 6000.0 * FRAME_S,
        }
    }

    fn variables() -> Vec<VarSpec> {
        variables()
    }

    fn start(store: &mut Store) -> Result<Self, FmuError> {
        let params = SoccerParams::read(store)?;
        let env = SoccerEnv::new(params.cfg.clone(), params.seed)
            .map_err(|e| FmuError::Value(format!("the world could not be built: {e}")))?;
        let m = SoccerModel {
            rng: builtin_rng(params.seed),
            params,
            env,
        };
        let teams = m.env.observe();
        m.write_step(store, &teams);
        Ok(m)
    }

    fn do_step(&mut self, store: &mut Store, _t: f64, h: f64) -> Result<StepEnd, FmuError> {
        let d = self.params.decision_s();
        let n = (h / d).round();
        if n < 1.0 || (n * d - h).abs() > 1e-9 * h.max(1.0) {
            return Err(FmuError::Step(format!(
                "communicationStepSize {h}: a multiple of the decision, {d} s (frame_skip {} x 50 ms), wanted",
                self.params.cfg.timing.frame_skip
            )));
        }
        if self.env.game_over() {
            return Err(FmuError::Step(
                "the game is over: fmi3Reset (or a new instance) plays another".into(),
            ));
        }
        // from -0.0, the identity of addition: a one-decision step's rewards are that
        // decision's, bit for bit (0.0 + -0.0 would be +0.0)
        let mut sum = [[-0.0f32; 7]; 2];
        let mut played = 0u32;
        let mut last = None;
        for _ in 0..n as u32 {
            let step = self.decide(store)?;
            played += 1;
            add_rewards(&mut sum, &step);
            let over = step.terminated;
            last = Some(step);
            if over {
                break;
            }
        }
        if let Some(step) = &last {
            self.write_step(store, &step.teams);
            store.bool_mut(Var::Truncated.vr())[0] = step.truncated;
        }
        write_rewards(store, &sum);
        // all decisions played: the master's h exactly, so that its clock and the FMU's agree
        let early = played < n as u32;
        Ok(StepEnd {
            advanced: if early { played as f64 * d } else { h },
            terminate: self.env.game_over(),
            early,
        })
    }

    fn save(&self) -> Vec<u8> {
        let saved = Saved {
            env: self.env.snapshot(),
            rng: self.rng.clone(),
        };
        bincode::serialize(&saved).unwrap_or_default()
    }

    fn load(bytes: &[u8], store: &Store) -> Result<Self, FmuError> {
        let params = SoccerParams::read(store)?;
        let saved: Saved = bincode::deserialize(bytes)
            .map_err(|e| FmuError::Snapshot(format!("corrupt soccer state: {e}")))?;
        let env = SoccerEnv::restore(&saved.env)
            .map_err(|e| FmuError::Snapshot(format!("the world state is refused: {e}")))?;
        if env.world().config() != &params.cfg {
            return Err(FmuError::Snapshot(
                "the world state's config differs from the saved parameters".into(),
            ));
        }
        Ok(SoccerModel {
            params,
            env,
            rng: saved.rng,
        })
    }
}
