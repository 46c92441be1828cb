//! Conversions between soccer.v1 messages and the world's types, and the spec.

use soccer_proto::v1 as pb;

use soccer_world::action::{ACTION_NAMES, ACTION_TABLE};
use soccer_world::observation::{observation_layout, state_layout, FieldSpec};
use soccer_world::{
    BuiltIn, Command, ConfigError, EnvStep, ResetReason, RewardConfig, RuleSwitches, TeamAction,
    TeamStep, WorldConfig, N_ACTIONS, OBS_DIM, ROBOTS_PER_TEAM, STATE_DIM,
};

use super::error::ServerError;

fn field(f: FieldSpec) -> pb::FieldSpec {
    pb::FieldSpec {
        index: f.index as u32,
        name: f.name,
        meaning: f.meaning.into(),
        low: f.low,
        high: f.high,
    }
}

/// A raw command's fields in order, with their ranges (dribble: on above 0.5 where a protocol
/// sends it as a number).
pub const RAW_COMMAND_FIELDS: [(&str, f32, f32); 6] = [
    ("left", -1.0, 1.0),
    ("right", -1.0, 1.0),
    ("kick_speed", 0.0, 10.0),
    ("kick_angle", 0.0, 10.0),
    ("jump", 0.0, 10.0),
    ("dribble", 0.0, 1.0),
];

/// The rule switches as soccer.v1 sends them.
pub fn rules_message(r: &RuleSwitches) -> pb::Rules {
    pb::Rules {
        kickoff: r.kickoff,
        deadlock: r.deadlock,
        out_of_play: r.out_of_play,
        penalty_area_crowding: r.penalty_area_crowding,
        reposition: r.reposition,
        foul_zone: r.foul_zone,
        no_kick_in_opponent_penalty_area: r.no_kick_in_opponent_penalty_area,
        halves: r.halves,
        no_goal_from_kickoff: pb::KickoffGoalRule::from(r.no_goal_from_kickoff) as i32,
    }
}

/// The reward coefficients as soccer.v1 sends them.
pub fn reward_message(r: &RewardConfig) -> pb::RewardCoefficients {
    pb::RewardCoefficients {
        target: r.target,
        bearing: r.bearing,
        approach: r.approach,
        bonus: r.bonus,
        team_ball_goal: r.team_ball_goal,
        team_ball_speed: r.team_ball_speed,
        score: r.score,
        concede: r.concede,
    }
}

/// The full spec a client builds its spaces from.
pub fn spec(max_worlds: u32) -> pb::Spec {
    let t = soccer_world::TimingConfig::default();
    pb::Spec {
        protocol: "soccer.v1".into(),
        robots_per_team: ROBOTS_PER_TEAM as u32,
        slot_names: soccer_world::ids::SLOT_NAMES
            .iter()
            .map(|s| s.to_string())
            .collect(),
        slot_roles: ["goalkeeper", "defender", "defender", "forward", "forward"]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        obs_dim: OBS_DIM as u32,
        observation: observation_layout().into_iter().map(field).collect(),
        state_dim: STATE_DIM as u32,
        state: state_layout().into_iter().map(field).collect(),
        actions: (0..N_ACTIONS)
            .map(|i| {
                let (l, r, ks, ka) = ACTION_TABLE[i];
                pb::ActionSpec {
                    id: i as u32,
                    name: ACTION_NAMES[i].into(),
                    left: l,
                    right: r,
                    kick_speed: ks,
                    kick_angle: ka,
                }
            })
            .collect(),
        raw_command: RAW_COMMAND_FIELDS
            .iter()
            .enumerate()
            .map(|(i, (n, lo, hi))| pb::FieldSpec {
                index: i as u32,
                name: n.to_string(),
                meaning: "raw command field".into(),
                low: *lo,
                high: *hi,
            })
            .collect(),
        reward_terms: ["robot_reward", "role_reward", "team_reward", "total_reward"]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        physics_dt_s: t.physics_dt(),
        frame_s: soccer_world::TimingConfig::FRAME_S,
        default_frame_skip: t.frame_skip,
        window_decisions: t.window_decisions,
        half_frames: t.half_frames,
        snapshot_restore: true,
        reset_reasons: (0..=10)
            .filter_map(|i| pb::ResetReason::try_from(i).ok())
            .map(|r| r.as_str_name().to_string())
            .collect(),
        max_worlds_per_match: max_worlds,
    }
}

/// The world configuration a CreateMatch asks for.
pub fn world_config(req: &pb::CreateMatchRequest) -> Result<WorldConfig, ServerError> {
    let mut cfg = WorldConfig::default();
    if req.frame_skip > 0 {
        cfg.timing.frame_skip = req.frame_skip;
    }
    if req.half_frames > 0 {
        cfg.timing.half_frames = req.half_frames;
    }
    if req.window_decisions > 0 {
        cfg.timing.window_decisions = req.window_decisions;
    }
    if let Some(r) = &req.rules {
        cfg.rules = RuleSwitches {
            kickoff: r.kickoff,
            deadlock: r.deadlock,
            out_of_play: r.out_of_play,
            penalty_area_crowding: r.penalty_area_crowding,
            reposition: r.reposition,
            foul_zone: r.foul_zone,
            no_kick_in_opponent_penalty_area: r.no_kick_in_opponent_penalty_area,
            halves: r.halves,
            no_goal_from_kickoff: soccer_proto::convert::kickoff_goal_rule(r.no_goal_from_kickoff)
                .map_err(|e| ServerError::InvalidArgument(format!("CreateMatch: {e}")))?,
        };
    }
    cfg.robot_model = soccer_proto::convert::robot_model(req.robot_model)
        .map_err(|e| ServerError::InvalidArgument(format!("CreateMatch: {e}")))?;
    if let Some(r) = &req.reward {
        cfg.reward = RewardConfig {
            target: r.target,
            bearing: r.bearing,
            approach: r.approach,
            bonus: r.bonus,
            team_ball_goal: r.team_ball_goal,
            team_ball_speed: r.team_ball_speed,
            score: r.score,
            concede: r.concede,
            ..RewardConfig::default()
        };
    }
    cfg.validate()
        .map_err(|e: ConfigError| ServerError::InvalidArgument(format!("CreateMatch: {e}")))?;
    Ok(cfg)
}

/// A team's driver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Driver {
    Client,
    BuiltIn(BuiltIn),
}

pub fn driver(d: i32) -> Result<Driver, ServerError> {
    match pb::Driver::try_from(d) {
        Ok(pb::Driver::Client) => Ok(Driver::Client),
        Ok(pb::Driver::Idle) => Ok(Driver::BuiltIn(BuiltIn::Idle)),
        Ok(pb::Driver::Random) => Ok(Driver::BuiltIn(BuiltIn::Random)),
        Ok(pb::Driver::Scripted) => Ok(Driver::BuiltIn(BuiltIn::Scripted)),
        Err(_) => Err(ServerError::InvalidArgument(format!("unknown driver {d}"))),
    }
}

/// One world's team order.
pub fn team_action(a: &pb::TeamActions) -> Result<TeamAction, ServerError> {
    match (a.discrete.is_empty(), a.raw.is_empty()) {
        (false, true) => Ok(TeamAction::Discrete(a.discrete.clone())),
        (true, false) => Ok(TeamAction::Raw(
            a.raw
                .iter()
                .map(|r| Command {
                    left: r.left,
                    right: r.right,
                    kick_speed: r.kick_speed,
                    kick_angle: r.kick_angle,
                    jump: r.jump,
                    dribble: r.dribble,
                })
                .collect(),
        )),
        (true, true) => Err(ServerError::InvalidArgument(
            "a world's actions are empty: send 5 discrete ids or 5 raw commands".into(),
        )),
        (false, false) => Err(ServerError::InvalidArgument(
            "a world's actions hold both discrete ids and raw commands: send one kind".into(),
        )),
    }
}

fn reason(r: ResetReason) -> i32 {
    r as i32
}

/// One team's view of one world.
pub fn world_step(
    t: &TeamStep,
    step: Option<&EnvStep>,
    frame: u32,
    game_over: bool,
    with_state: bool,
) -> pb::WorldStep {
    pb::WorldStep {
        obs: t.obs.iter().flat_map(|o| o.iter().copied()).collect(),
        state: if with_state {
            t.state.to_vec()
        } else {
            Vec::new()
        },
        robot_reward: t.rewards.robot.to_vec(),
        role_reward: t.rewards.role.to_vec(),
        team_reward: t.rewards.team,
        total_reward: t.rewards.total,
        reason: reason(t.reason),
        score_mine: t.score[0],
        score_theirs: t.score[1],
        terminated: step.is_some_and(|s| s.terminated),
        truncated: step.is_some_and(|s| s.truncated),
        active: t.active.to_vec(),
        frame,
        game_over,
    }
}
