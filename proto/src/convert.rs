//! soccer.v1 messages to and from the world's types: each mapping once, both directions side by
//! side, as `From`/`TryFrom` impls where the orphan rules allow them and as plainly named
//! functions where they do not (a wire number, a message with fields the world type lacks).
//! What a message can hold but the world cannot take is a [`ConvertError`]; the server's and the
//! trainer's error types take it with `From`.

use soccer_world::{
    BuiltIn, Command, EnvStep, KickoffGoalRule, RecordedFrame, ResetReason, RewardConfig, Rewards,
    RobotModel, RobotVersion, RuleSwitches, TeamAction, TeamStep, WorldConfig, N_ROBOTS, N_ROLES,
    OBS_DIM, ROBOTS_PER_TEAM, STATE_DIM,
};

use crate::v1 as pb;

/// A soccer.v1 message the world's types cannot take. The texts name the message's field as a
/// client wrote it; a caller adds where it was (`CreateMatch: `, `world 3: `).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConvertError {
    /// `Rules.no_goal_from_kickoff` is a number no kickoff form has.
    #[error("rules.no_goal_from_kickoff = {0}: no such form")]
    KickoffGoalRule(i32),
    /// `CreateMatchRequest.robot_model` is a number no robot model has.
    #[error("robot_model = {0}: no such model")]
    RobotModel(i32),
    /// `CreateMatchRequest.robot_version` is a number no robot build has.
    #[error("robot_version = {0}: no such version")]
    RobotVersion(i32),
    /// A `Driver` field is a number no driver has.
    #[error("unknown driver {0}")]
    Driver(i32),
    /// A `TeamActions` with neither discrete ids nor raw commands nor a built-in driver.
    #[error(
        "a world's actions are empty: send 5 discrete ids, 5 raw commands or a built-in driver"
    )]
    NoActions,
    /// A `TeamActions` with both discrete ids and raw commands.
    #[error("a world's actions hold both discrete ids and raw commands: send one kind")]
    BothActionKinds,
    /// `TeamActions.driver` is a number no driver has.
    #[error("TeamActions.driver = {0}: no such driver")]
    ActionsDriver(i32),
    /// A `TeamActions` that names a built-in driver and holds ids or raw commands too.
    #[error(
        "a world's actions name the built-in driver {0:?} and hold discrete ids or raw \
         commands: send one or the other"
    )]
    BuiltInWithActions(BuiltIn),
    /// A `WorldStep` whose observations or state are not the length this build's world has.
    #[error(
        "the server sent {obs} observation and {state} state values; this client needs {} and {}",
        ROBOTS_PER_TEAM * OBS_DIM,
        STATE_DIM
    )]
    ObservationSize { obs: usize, state: usize },
    /// A `WorldStep` with fewer robot (`robot`) or role (`role`) rewards than the team has.
    #[error("too few {0} rewards")]
    TooFewRewards(&'static str),
    /// A `RecordedFrame` whose ball, robots or active list is not the length the world's is.
    #[error("a recorded frame holds {0} values, not {1}")]
    FrameSize(&'static str, usize),
}

/// The world's value of wire enum `P`'s number `v`; `unknown(v)` for a number `P` has no value
/// for.
fn from_wire<P: TryFrom<i32>, W: From<P>>(
    v: i32,
    unknown: fn(i32) -> ConvertError,
) -> Result<W, ConvertError> {
    P::try_from(v).map(W::from).map_err(|_| unknown(v))
}

impl From<KickoffGoalRule> for pb::KickoffGoalRule {
    fn from(r: KickoffGoalRule) -> Self {
        match r {
            KickoffGoalRule::Off => pb::KickoffGoalRule::KickoffGoalOff,
            KickoffGoalRule::Direct => pb::KickoffGoalRule::KickoffGoalDirect,
            KickoffGoalRule::Indirect => pb::KickoffGoalRule::KickoffGoalIndirect,
        }
    }
}

impl From<pb::KickoffGoalRule> for KickoffGoalRule {
    fn from(r: pb::KickoffGoalRule) -> Self {
        match r {
            pb::KickoffGoalRule::KickoffGoalOff => KickoffGoalRule::Off,
            pb::KickoffGoalRule::KickoffGoalDirect => KickoffGoalRule::Direct,
            pb::KickoffGoalRule::KickoffGoalIndirect => KickoffGoalRule::Indirect,
        }
    }
}

/// The kickoff rule a `Rules` message's field names (1 is the old `true`: indirect).
pub fn kickoff_goal_rule(v: i32) -> Result<KickoffGoalRule, ConvertError> {
    from_wire::<pb::KickoffGoalRule, _>(v, ConvertError::KickoffGoalRule)
}

impl From<RobotModel> for pb::RobotModel {
    fn from(m: RobotModel) -> Self {
        match m {
            RobotModel::Jointed => pb::RobotModel::Jointed,
            RobotModel::Simple => pb::RobotModel::Simple,
            RobotModel::Legged => pb::RobotModel::Legged,
        }
    }
}

impl From<pb::RobotModel> for RobotModel {
    /// `ROBOT_MODEL_DEFAULT` is the world's default.
    fn from(m: pb::RobotModel) -> Self {
        match m {
            pb::RobotModel::Default => RobotModel::default(),
            pb::RobotModel::Jointed => RobotModel::Jointed,
            pb::RobotModel::Simple => RobotModel::Simple,
            pb::RobotModel::Legged => RobotModel::Legged,
        }
    }
}

/// The robot model a `CreateMatchRequest` names (0, `ROBOT_MODEL_DEFAULT`: the world's default).
pub fn robot_model(v: i32) -> Result<RobotModel, ConvertError> {
    from_wire::<pb::RobotModel, _>(v, ConvertError::RobotModel)
}

impl From<RobotVersion> for pb::RobotVersion {
    fn from(v: RobotVersion) -> Self {
        match v {
            RobotVersion::V1 => pb::RobotVersion::V1,
            RobotVersion::V2 => pb::RobotVersion::V2,
        }
    }
}

impl From<pb::RobotVersion> for RobotVersion {
    /// `ROBOT_VERSION_DEFAULT` is the world's default build.
    fn from(v: pb::RobotVersion) -> Self {
        match v {
            pb::RobotVersion::Default => RobotVersion::default(),
            pb::RobotVersion::V1 => RobotVersion::V1,
            pb::RobotVersion::V2 => RobotVersion::V2,
        }
    }
}

/// The jointed robot's build a `CreateMatchRequest` names (0, `ROBOT_VERSION_DEFAULT`: the
/// world's default).
pub fn robot_version(v: i32) -> Result<RobotVersion, ConvertError> {
    from_wire::<pb::RobotVersion, _>(v, ConvertError::RobotVersion)
}

impl From<&RuleSwitches> for pb::Rules {
    fn from(r: &RuleSwitches) -> Self {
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
}

impl TryFrom<&pb::Rules> for RuleSwitches {
    type Error = ConvertError;

    fn try_from(r: &pb::Rules) -> Result<Self, ConvertError> {
        Ok(RuleSwitches {
            kickoff: r.kickoff,
            deadlock: r.deadlock,
            out_of_play: r.out_of_play,
            penalty_area_crowding: r.penalty_area_crowding,
            reposition: r.reposition,
            foul_zone: r.foul_zone,
            no_kick_in_opponent_penalty_area: r.no_kick_in_opponent_penalty_area,
            halves: r.halves,
            no_goal_from_kickoff: kickoff_goal_rule(r.no_goal_from_kickoff)?,
        })
    }
}

impl From<&RewardConfig> for pb::RewardCoefficients {
    /// `bonus_touch_frames` is not on the wire.
    fn from(r: &RewardConfig) -> Self {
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
}

impl From<&pb::RewardCoefficients> for RewardConfig {
    /// What the message does not carry (`bonus_touch_frames`) is the default.
    fn from(r: &pb::RewardCoefficients) -> Self {
        RewardConfig {
            target: r.target,
            bearing: r.bearing,
            approach: r.approach,
            bonus: r.bonus,
            team_ball_goal: r.team_ball_goal,
            team_ball_speed: r.team_ball_speed,
            score: r.score,
            concede: r.concede,
            ..RewardConfig::default()
        }
    }
}

impl From<ResetReason> for pb::ResetReason {
    fn from(r: ResetReason) -> Self {
        match r {
            ResetReason::None => pb::ResetReason::None,
            ResetReason::GameStart => pb::ResetReason::GameStart,
            ResetReason::ScoreMyTeam => pb::ResetReason::ScoreMyteam,
            ResetReason::ScoreOpponent => pb::ResetReason::ScoreOpponent,
            ResetReason::GameEnd => pb::ResetReason::GameEnd,
            ResetReason::Deadlock => pb::ResetReason::Deadlock,
            ResetReason::GoalKick => pb::ResetReason::Goalkick,
            ResetReason::CornerKick => pb::ResetReason::Cornerkick,
            ResetReason::PenaltyKick => pb::ResetReason::Penaltykick,
            ResetReason::HalfTime => pb::ResetReason::Halftime,
            ResetReason::EpisodeEnd => pb::ResetReason::EpisodeEnd,
        }
    }
}

impl From<pb::ResetReason> for ResetReason {
    fn from(r: pb::ResetReason) -> Self {
        match r {
            pb::ResetReason::None => ResetReason::None,
            pb::ResetReason::GameStart => ResetReason::GameStart,
            pb::ResetReason::ScoreMyteam => ResetReason::ScoreMyTeam,
            pb::ResetReason::ScoreOpponent => ResetReason::ScoreOpponent,
            pb::ResetReason::GameEnd => ResetReason::GameEnd,
            pb::ResetReason::Deadlock => ResetReason::Deadlock,
            pb::ResetReason::Goalkick => ResetReason::GoalKick,
            pb::ResetReason::Cornerkick => ResetReason::CornerKick,
            pb::ResetReason::Penaltykick => ResetReason::PenaltyKick,
            pb::ResetReason::Halftime => ResetReason::HalfTime,
            pb::ResetReason::EpisodeEnd => ResetReason::EpisodeEnd,
        }
    }
}

/// Who drives a team of a match: a client that joins with the team's token, or one of the
/// server's built-in teams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Driver {
    Client,
    BuiltIn(BuiltIn),
}

impl From<Driver> for pb::Driver {
    fn from(d: Driver) -> Self {
        match d {
            Driver::Client => pb::Driver::Client,
            Driver::BuiltIn(BuiltIn::Idle) => pb::Driver::Idle,
            Driver::BuiltIn(BuiltIn::Random) => pb::Driver::Random,
            Driver::BuiltIn(BuiltIn::Scripted) => pb::Driver::Scripted,
            Driver::BuiltIn(BuiltIn::Reference) => pb::Driver::Reference,
        }
    }
}

impl From<pb::Driver> for Driver {
    fn from(d: pb::Driver) -> Self {
        match d {
            pb::Driver::Client => Driver::Client,
            pb::Driver::Idle => Driver::BuiltIn(BuiltIn::Idle),
            pb::Driver::Random => Driver::BuiltIn(BuiltIn::Random),
            pb::Driver::Scripted => Driver::BuiltIn(BuiltIn::Scripted),
            pb::Driver::Reference => Driver::BuiltIn(BuiltIn::Reference),
        }
    }
}

impl TryFrom<i32> for Driver {
    type Error = ConvertError;

    /// The driver a `home` or `away` field names.
    fn try_from(v: i32) -> Result<Self, ConvertError> {
        from_wire::<pb::Driver, _>(v, ConvertError::Driver)
    }
}

impl From<&Command> for pb::RawCommand {
    fn from(c: &Command) -> Self {
        pb::RawCommand {
            left: c.left,
            right: c.right,
            kick_speed: c.kick_speed,
            kick_angle: c.kick_angle,
            jump: c.jump,
            dribble: c.dribble,
        }
    }
}

impl From<&pb::RawCommand> for Command {
    fn from(r: &pb::RawCommand) -> Self {
        Command {
            left: r.left,
            right: r.right,
            kick_speed: r.kick_speed,
            kick_angle: r.kick_angle,
            jump: r.jump,
            dribble: r.dribble,
        }
    }
}

impl From<&TeamAction> for pb::TeamActions {
    fn from(a: &TeamAction) -> Self {
        match a {
            TeamAction::Discrete(ids) => pb::TeamActions {
                discrete: ids.clone(),
                ..Default::default()
            },
            TeamAction::Raw(cmds) => pb::TeamActions {
                raw: cmds.iter().map(Into::into).collect(),
                ..Default::default()
            },
        }
    }
}

/// What one team plays in one world on one decision, as a `TeamActions` says: its own actions,
/// or the commands a built-in team computes there from the world (`TeamActions.driver`).
#[derive(Debug, Clone, PartialEq)]
pub enum Order {
    Actions(TeamAction),
    BuiltIn(BuiltIn),
}

impl From<&Order> for pb::TeamActions {
    fn from(o: &Order) -> Self {
        match o {
            Order::Actions(a) => a.into(),
            Order::BuiltIn(b) => pb::TeamActions {
                driver: pb::Driver::from(Driver::BuiltIn(*b)) as i32,
                ..Default::default()
            },
        }
    }
}

impl TryFrom<&pb::TeamActions> for Order {
    type Error = ConvertError;

    /// One kind of order: discrete ids, raw commands or a built-in driver (an order's length
    /// and ranges are the world's to check).
    fn try_from(a: &pb::TeamActions) -> Result<Self, ConvertError> {
        let driver = from_wire::<pb::Driver, Driver>(a.driver, ConvertError::ActionsDriver)?;
        match (driver, a.discrete.is_empty(), a.raw.is_empty()) {
            (Driver::BuiltIn(b), true, true) => Ok(Order::BuiltIn(b)),
            (Driver::BuiltIn(b), _, _) => Err(ConvertError::BuiltInWithActions(b)),
            (Driver::Client, false, true) => {
                Ok(Order::Actions(TeamAction::Discrete(a.discrete.clone())))
            }
            (Driver::Client, true, false) => Ok(Order::Actions(TeamAction::Raw(
                a.raw.iter().map(Into::into).collect(),
            ))),
            (Driver::Client, true, true) => Err(ConvertError::NoActions),
            (Driver::Client, false, false) => Err(ConvertError::BothActionKinds),
        }
    }
}

/// One team's view of one world: `t`, with the window's end from `step` (none: outside a
/// decision), the game `frame`, whether the game is over, and the global state when the match
/// sends it.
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
        reason: pb::ResetReason::from(t.reason) as i32,
        score_mine: t.score[0],
        score_theirs: t.score[1],
        terminated: step.is_some_and(|s| s.terminated),
        truncated: step.is_some_and(|s| s.truncated),
        active: t.active.to_vec(),
        frame,
        game_over,
    }
}

impl TryFrom<&pb::WorldStep> for TeamStep {
    type Error = ConvertError;

    /// A world step sent with the global state; a reset reason this build does not know reads
    /// as none.
    fn try_from(w: &pb::WorldStep) -> Result<Self, ConvertError> {
        let (obs, state, active) = team_obs(w)?;
        let mut rewards = Rewards {
            team: w.team_reward,
            total: w.total_reward,
            ..Rewards::default()
        };
        rewards.robot.copy_from_slice(
            w.robot_reward
                .get(..ROBOTS_PER_TEAM)
                .ok_or(ConvertError::TooFewRewards("robot"))?,
        );
        rewards.role.copy_from_slice(
            w.role_reward
                .get(..N_ROLES)
                .ok_or(ConvertError::TooFewRewards("role"))?,
        );
        let reason = pb::ResetReason::try_from(w.reason)
            .unwrap_or(pb::ResetReason::None)
            .into();
        Ok(TeamStep {
            obs,
            state,
            rewards,
            reason,
            score: [w.score_mine, w.score_theirs],
            active,
        })
    }
}

/// Observations (slot order), the global state and which robots may move, of one team in one
/// world.
pub type TeamObs = (
    [[f32; OBS_DIM]; ROBOTS_PER_TEAM],
    [f32; STATE_DIM],
    [bool; ROBOTS_PER_TEAM],
);

/// What a team sees in a world step sent with the global state (the part of a [`TeamStep`] a
/// policy acts on); a robot missing from `active` may move.
pub fn team_obs(w: &pb::WorldStep) -> Result<TeamObs, ConvertError> {
    if w.obs.len() != ROBOTS_PER_TEAM * OBS_DIM || w.state.len() != STATE_DIM {
        return Err(ConvertError::ObservationSize {
            obs: w.obs.len(),
            state: w.state.len(),
        });
    }
    let mut obs = [[0.0; OBS_DIM]; ROBOTS_PER_TEAM];
    for (s, o) in obs.iter_mut().enumerate() {
        o.copy_from_slice(&w.obs[s * OBS_DIM..(s + 1) * OBS_DIM]);
    }
    let mut state = [0.0; STATE_DIM];
    state.copy_from_slice(&w.state);
    let mut active = [true; ROBOTS_PER_TEAM];
    for (a, v) in active.iter_mut().zip(&w.active) {
        *a = *v;
    }
    Ok((obs, state, active))
}

impl From<&RecordedFrame> for pb::RecordedFrame {
    fn from(f: &RecordedFrame) -> Self {
        pb::RecordedFrame {
            frame: f.frame,
            half: f.half,
            score_home: f.score[0],
            score_away: f.score[1],
            ball: f.ball.to_vec(),
            robots: f.robots.iter().flatten().copied().collect(),
            active: f.active.to_vec(),
        }
    }
}

impl TryFrom<&pb::RecordedFrame> for RecordedFrame {
    type Error = ConvertError;

    fn try_from(f: &pb::RecordedFrame) -> Result<Self, Self::Error> {
        let size = |what, n: usize, want: usize| {
            if n == want {
                Ok(())
            } else {
                Err(ConvertError::FrameSize(what, n))
            }
        };
        size("ball", f.ball.len(), 3)?;
        size("robots", f.robots.len(), 3 * N_ROBOTS)?;
        size("active", f.active.len(), N_ROBOTS)?;
        Ok(RecordedFrame {
            frame: f.frame,
            half: f.half,
            score: [f.score_home, f.score_away],
            ball: [f.ball[0], f.ball[1], f.ball[2]],
            robots: std::array::from_fn(|i| {
                [f.robots[3 * i], f.robots[3 * i + 1], f.robots[3 * i + 2]]
            }),
            active: std::array::from_fn(|i| f.active[i]),
        })
    }
}

/// The CreateMatch request that plays `worlds` games of `cfg` as in process (world `i` seeded
/// with `derive_seed(seed, i)`), `drivers` home and away, with the global state.
pub fn create_request(
    cfg: &WorldConfig,
    seed: u64,
    worlds: usize,
    drivers: [Driver; 2],
) -> pb::CreateMatchRequest {
    let [home, away] = drivers.map(|d| pb::Driver::from(d) as i32);
    pb::CreateMatchRequest {
        seed,
        worlds: worlds as u32,
        frame_skip: cfg.timing.frame_skip,
        home,
        away,
        global_state: true,
        half_frames: cfg.timing.half_frames,
        window_decisions: cfg.timing.window_decisions,
        rules: Some((&cfg.rules).into()),
        reward: Some((&cfg.reward).into()),
        deadline_ms: 0,
        join_timeout_ms: 0,
        robot_model: pb::RobotModel::from(cfg.robot_model) as i32,
        robot_version: pb::RobotVersion::from(cfg.robot_version) as i32,
        record: false,
    }
}

/// The world configuration a CreateMatch asks for: a zero or an absent field is the default
/// (the timing the request does not carry too). Not validated: that is the world's
/// (`WorldConfig::validate`).
pub fn world_config(req: &pb::CreateMatchRequest) -> Result<WorldConfig, ConvertError> {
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
        cfg.rules = r.try_into()?;
    }
    cfg.robot_model = robot_model(req.robot_model)?;
    cfg.robot_version = robot_version(req.robot_version)?;
    if let Some(r) = &req.reward {
        cfg.reward = r.into();
    }
    Ok(cfg)
}
