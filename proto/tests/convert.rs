//! Every soccer.v1 <-> world mapping of `soccer_proto::convert` goes there and back unchanged
//! (property tests over arbitrary values), keeps the wire numbers the server has always sent,
//! and refuses what the world cannot take with the texts clients see.

use proptest::prelude::*;
use soccer_proto::convert::{
    create_request, kickoff_goal_rule, robot_model, robot_version, team_obs, world_config,
    world_step, ConvertError, Driver, Order,
};
use soccer_proto::v1 as pb;
use soccer_world::{
    BuiltIn, Call, Command, EnvStep, KickoffGoalRule, RecordedFrame, ResetReason, RewardConfig,
    Rewards, RobotModel, RobotVersion, RuleSwitches, TeamAction, TeamStep, WorldConfig, N_ROBOTS,
    N_ROLES, OBS_DIM, ROBOTS_PER_TEAM, STATE_DIM,
};

const REASONS: [ResetReason; 11] = [
    ResetReason::None,
    ResetReason::GameStart,
    ResetReason::ScoreMyTeam,
    ResetReason::ScoreOpponent,
    ResetReason::GameEnd,
    ResetReason::Deadlock,
    ResetReason::GoalKick,
    ResetReason::CornerKick,
    ResetReason::PenaltyKick,
    ResetReason::HalfTime,
    ResetReason::EpisodeEnd,
];

const DRIVERS: [Driver; 5] = [
    Driver::Client,
    Driver::BuiltIn(BuiltIn::Idle),
    Driver::BuiltIn(BuiltIn::Random),
    Driver::BuiltIn(BuiltIn::Scripted),
    Driver::BuiltIn(BuiltIn::Reference),
];

/// Any float but NaN (NaN is copied too, but is not equal to itself).
fn num() -> impl Strategy<Value = f32> {
    use prop::num::f32;
    f32::NORMAL | f32::SUBNORMAL | f32::ZERO | f32::INFINITE
}

fn kickoff() -> impl Strategy<Value = KickoffGoalRule> {
    prop::sample::select(KickoffGoalRule::ALL.to_vec())
}

fn model() -> impl Strategy<Value = RobotModel> {
    prop::sample::select(RobotModel::ALL.to_vec())
}

fn reason() -> impl Strategy<Value = ResetReason> {
    prop::sample::select(REASONS.to_vec())
}

fn driver() -> impl Strategy<Value = Driver> {
    prop::sample::select(DRIVERS.to_vec())
}

fn recorded_frame() -> impl Strategy<Value = RecordedFrame> {
    (
        any::<[u32; 4]>(),
        prop::array::uniform3(num()),
        prop::collection::vec(num(), 3 * N_ROBOTS),
        any::<[bool; N_ROBOTS]>(),
    )
        .prop_map(|(n, ball, r, active)| RecordedFrame {
            frame: n[0],
            half: n[1],
            score: [n[2], n[3]],
            ball,
            robots: std::array::from_fn(|i| [r[3 * i], r[3 * i + 1], r[3 * i + 2]]),
            active,
        })
}

fn rules() -> impl Strategy<Value = RuleSwitches> {
    (any::<[bool; 8]>(), kickoff()).prop_map(|(b, k)| RuleSwitches {
        kickoff: b[0],
        deadlock: b[1],
        out_of_play: b[2],
        penalty_area_crowding: b[3],
        reposition: b[4],
        foul_zone: b[5],
        no_kick_in_opponent_penalty_area: b[6],
        halves: b[7],
        no_goal_from_kickoff: k,
    })
}

/// Reward coefficients as the wire carries them (`bonus_touch_frames` the default).
fn reward() -> impl Strategy<Value = RewardConfig> {
    prop::array::uniform8(num()).prop_map(|v| RewardConfig {
        target: v[0],
        bearing: v[1],
        approach: v[2],
        bonus: v[3],
        team_ball_goal: v[4],
        team_ball_speed: v[5],
        score: v[6],
        concede: v[7],
        ..RewardConfig::default()
    })
}

fn command() -> impl Strategy<Value = Command> {
    (prop::array::uniform5(num()), any::<bool>()).prop_map(|(v, dribble)| Command {
        left: v[0],
        right: v[1],
        kick_speed: v[2],
        kick_angle: v[3],
        jump: v[4],
        dribble,
    })
}

/// An order of one kind, not empty (its length is the world's to check).
fn order() -> impl Strategy<Value = Order> {
    prop_oneof![
        prop::collection::vec(any::<u32>(), 1..8)
            .prop_map(|v| Order::Actions(TeamAction::Discrete(v))),
        prop::collection::vec(command(), 1..8).prop_map(|v| Order::Actions(TeamAction::Raw(v))),
        prop::sample::select(vec![
            BuiltIn::Idle,
            BuiltIn::Random,
            BuiltIn::Scripted,
            BuiltIn::Reference,
        ])
        .prop_map(Order::BuiltIn),
    ]
}

fn team_step() -> impl Strategy<Value = TeamStep> {
    (
        prop::collection::vec(num(), ROBOTS_PER_TEAM * OBS_DIM),
        prop::collection::vec(num(), STATE_DIM),
        prop::array::uniform5(num()),
        prop::array::uniform3(num()),
        (num(), num()),
        reason(),
        any::<[u32; 2]>(),
        any::<[bool; ROBOTS_PER_TEAM]>(),
    )
        .prop_map(
            |(obs, state, robot, role, (team, total), reason, score, active)| TeamStep {
                obs: std::array::from_fn(|s| std::array::from_fn(|k| obs[s * OBS_DIM + k])),
                state: std::array::from_fn(|k| state[k]),
                rewards: Rewards {
                    robot,
                    role,
                    team,
                    total,
                },
                reason,
                score,
                active,
            },
        )
}

/// A world config as the wire carries it: the timing a request sends (non-zero), the rest of
/// the timing and `bonus_touch_frames` the defaults.
fn world() -> impl Strategy<Value = WorldConfig> {
    (
        (model(), prop::sample::select(RobotVersion::ALL.to_vec())),
        (1u32..100, 1u32..1_000_000, 1u32..10_000),
        rules(),
        reward(),
    )
        .prop_map(
            |((robot_model, robot_version), (frame_skip, half_frames, window), rules, reward)| {
                let mut cfg = WorldConfig {
                    robot_model,
                    robot_version,
                    rules,
                    reward,
                    ..WorldConfig::default()
                };
                cfg.timing.frame_skip = frame_skip;
                cfg.timing.half_frames = half_frames;
                cfg.timing.window_decisions = window;
                cfg
            },
        )
}

#[test]
fn every_enum_goes_there_and_back() {
    for r in KickoffGoalRule::ALL {
        let p = pb::KickoffGoalRule::from(r);
        assert_eq!(KickoffGoalRule::from(p), r);
        assert_eq!(kickoff_goal_rule(p as i32), Ok(r));
    }
    for m in RobotModel::ALL {
        let p = pb::RobotModel::from(m);
        assert_eq!(RobotModel::from(p), m);
        assert_eq!(robot_model(p as i32), Ok(m));
    }
    for v in RobotVersion::ALL {
        let p = pb::RobotVersion::from(v);
        assert_eq!(RobotVersion::from(p), v);
        assert_eq!(robot_version(p as i32), Ok(v));
    }
    assert_eq!(robot_version(0), Ok(RobotVersion::default()));
    assert_eq!(robot_version(9), Err(ConvertError::RobotVersion(9)));
    for r in REASONS {
        assert_eq!(ResetReason::from(pb::ResetReason::from(r)), r);
    }
    for d in DRIVERS {
        let p = pb::Driver::from(d);
        assert_eq!(Driver::from(p), d);
        assert_eq!(Driver::try_from(p as i32), Ok(d));
    }
    // and from the wire's side: every value a field can hold
    for v in 0..3 {
        let p = pb::KickoffGoalRule::try_from(v).expect("a form");
        assert_eq!(pb::KickoffGoalRule::from(KickoffGoalRule::from(p)), p);
    }
    for v in 0..11 {
        let p = pb::ResetReason::try_from(v).expect("a reason");
        assert_eq!(pb::ResetReason::from(ResetReason::from(p)), p);
    }
    for v in 0..4 {
        let p = pb::Driver::try_from(v).expect("a driver");
        assert_eq!(pb::Driver::from(Driver::from(p)), p);
    }
}

#[test]
fn the_wire_numbers_stay_what_they_were() {
    // the server sent a reset reason as the world's discriminant
    for r in REASONS {
        assert_eq!(pb::ResetReason::from(r) as i32, r as i32, "{r:?}");
    }
    assert_eq!(
        kickoff_goal_rule(1),
        Ok(KickoffGoalRule::Indirect),
        "the old `true`"
    );
    assert_eq!(robot_model(0), Ok(RobotModel::default()));
    assert_eq!(
        pb::Driver::from(Driver::BuiltIn(BuiltIn::Scripted)),
        pb::Driver::Scripted
    );
}

#[test]
fn what_the_world_cannot_take_is_refused_with_the_clients_texts() {
    assert_eq!(kickoff_goal_rule(7), Err(ConvertError::KickoffGoalRule(7)));
    assert_eq!(
        ConvertError::KickoffGoalRule(7).to_string(),
        "rules.no_goal_from_kickoff = 7: no such form"
    );
    assert_eq!(robot_model(-1), Err(ConvertError::RobotModel(-1)));
    assert_eq!(
        ConvertError::RobotModel(-1).to_string(),
        "robot_model = -1: no such model"
    );
    assert_eq!(Driver::try_from(42), Err(ConvertError::Driver(42)));
    assert_eq!(ConvertError::Driver(42).to_string(), "unknown driver 42");
    let none = pb::TeamActions::default();
    assert_eq!(Order::try_from(&none), Err(ConvertError::NoActions));
    assert_eq!(
        ConvertError::NoActions.to_string(),
        "a world's actions are empty: send 5 discrete ids, 5 raw commands or a built-in driver"
    );
    let both = pb::TeamActions {
        discrete: vec![0; 5],
        raw: vec![pb::RawCommand::default(); 5],
        ..Default::default()
    };
    assert_eq!(Order::try_from(&both), Err(ConvertError::BothActionKinds));
    let bad_driver = pb::TeamActions {
        driver: 9,
        ..Default::default()
    };
    assert_eq!(
        Order::try_from(&bad_driver),
        Err(ConvertError::ActionsDriver(9))
    );
    assert_eq!(
        ConvertError::ActionsDriver(9).to_string(),
        "TeamActions.driver = 9: no such driver"
    );
    let scripted_and_ids = pb::TeamActions {
        discrete: vec![0; 5],
        driver: pb::Driver::Scripted as i32,
        ..Default::default()
    };
    assert_eq!(
        Order::try_from(&scripted_and_ids),
        Err(ConvertError::BuiltInWithActions(BuiltIn::Scripted))
    );
    assert_eq!(
        ConvertError::BuiltInWithActions(BuiltIn::Scripted).to_string(),
        "a world's actions name the built-in driver Scripted and hold discrete ids or raw \
         commands: send one or the other"
    );
    let mut req = create_request(&WorldConfig::default(), 1, 1, [Driver::Client; 2]);
    req.rules = Some(pb::Rules {
        no_goal_from_kickoff: 9,
        ..Default::default()
    });
    assert_eq!(world_config(&req), Err(ConvertError::KickoffGoalRule(9)));
    req.rules = None;
    req.robot_model = 5;
    assert_eq!(world_config(&req), Err(ConvertError::RobotModel(5)));
}

#[test]
fn a_world_step_without_the_state_or_short_rewards_is_refused() {
    let t = TeamStep {
        obs: [[0.5; OBS_DIM]; ROBOTS_PER_TEAM],
        state: [0.25; STATE_DIM],
        rewards: Rewards::default(),
        reason: ResetReason::None,
        score: [0, 0],
        active: [true; ROBOTS_PER_TEAM],
    };
    let no_state = world_step(&t, None, 0, false, false);
    assert!(no_state.state.is_empty());
    assert_eq!(
        team_obs(&no_state),
        Err(ConvertError::ObservationSize {
            obs: ROBOTS_PER_TEAM * OBS_DIM,
            state: 0
        })
    );
    let mut w = world_step(&t, None, 0, false, true);
    w.role_reward.truncate(N_ROLES - 1);
    assert_eq!(
        TeamStep::try_from(&w),
        Err(ConvertError::TooFewRewards("role"))
    );
    w.robot_reward.clear();
    assert_eq!(
        TeamStep::try_from(&w),
        Err(ConvertError::TooFewRewards("robot"))
    );
    // a robot the message does not name may move; a reason this build does not know is none
    let mut w = world_step(&t, None, 0, false, true);
    w.active.clear();
    w.reason = 99;
    let back = TeamStep::try_from(&w).expect("a team step");
    assert_eq!(back.active, [true; ROBOTS_PER_TEAM]);
    assert_eq!(back.reason, ResetReason::None);
}

#[test]
fn absent_and_zero_fields_of_a_create_match_are_the_defaults() {
    let req = pb::CreateMatchRequest::default();
    assert_eq!(world_config(&req), Ok(WorldConfig::default()));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn rules_go_there_and_back(r in rules()) {
        let p = pb::Rules::from(&r);
        prop_assert_eq!(RuleSwitches::try_from(&p), Ok(r));
        let back = pb::Rules::from(&RuleSwitches::try_from(&p).expect("valid"));
        prop_assert_eq!(back, p);
    }

    #[test]
    fn reward_coefficients_go_there_and_back(r in reward()) {
        let p = pb::RewardCoefficients::from(&r);
        prop_assert_eq!(&RewardConfig::from(&p), &r);
        prop_assert_eq!(pb::RewardCoefficients::from(&RewardConfig::from(&p)), p);
    }

    #[test]
    fn raw_commands_go_there_and_back(c in command()) {
        let p = pb::RawCommand::from(&c);
        prop_assert_eq!(Command::from(&p), c);
        prop_assert_eq!(pb::RawCommand::from(&Command::from(&p)), p);
    }

    #[test]
    fn team_actions_go_there_and_back(o in order()) {
        let p = pb::TeamActions::from(&o);
        prop_assert_eq!(Order::try_from(&p), Ok(o.clone()));
        prop_assert_eq!(pb::TeamActions::from(&Order::try_from(&p).expect("valid")), p.clone());
        if let Order::Actions(a) = &o {
            prop_assert_eq!(pb::TeamActions::from(a), p);
        }
    }

    #[test]
    fn team_steps_go_there_and_back(
        t in team_step(),
        frame in any::<u32>(),
        game_over in any::<bool>(),
        ends in any::<(bool, bool)>(),
    ) {
        let w = world_step(&t, None, frame, game_over, true);
        prop_assert_eq!((w.frame, w.game_over, w.terminated, w.truncated), (frame, game_over, false, false));
        prop_assert_eq!(TeamStep::try_from(&w), Ok(t.clone()));
        prop_assert_eq!(team_obs(&w), Ok((t.obs, t.state, t.active)));
        let step = EnvStep {
            teams: [t.clone(), t.clone()],
            terminated: ends.0,
            truncated: ends.1,
            call: Call::None,
            frames: 2,
        };
        let w = world_step(&t, Some(&step), frame, game_over, true);
        prop_assert_eq!((w.terminated, w.truncated), ends);
        prop_assert_eq!(TeamStep::try_from(&w), Ok(t));
    }

    #[test]
    fn recorded_frames_go_there_and_back(f in recorded_frame(), cut in 0usize..3) {
        let p = pb::RecordedFrame::from(&f);
        prop_assert_eq!(RecordedFrame::try_from(&p), Ok(f));
        prop_assert_eq!(pb::RecordedFrame::from(&RecordedFrame::try_from(&p).expect("valid")), p.clone());
        // a frame short of a value is refused, naming what
        let mut short = p;
        let what = match cut {
            0 => { short.ball.pop(); "ball" }
            1 => { short.robots.pop(); "robots" }
            _ => { short.active.pop(); "active" }
        };
        prop_assert!(matches!(RecordedFrame::try_from(&short), Err(ConvertError::FrameSize(w, _)) if w == what));
    }

    #[test]
    fn world_configs_go_there_and_back(
        cfg in world(),
        seed in any::<u64>(),
        worlds in 1usize..300,
        drivers in (driver(), driver()),
    ) {
        let req = create_request(&cfg, seed, worlds, [drivers.0, drivers.1]);
        prop_assert_eq!(world_config(&req), Ok(cfg));
        prop_assert_eq!((req.seed, req.worlds as usize), (seed, worlds));
        prop_assert_eq!(Driver::try_from(req.home), Ok(drivers.0));
        prop_assert_eq!(Driver::try_from(req.away), Ok(drivers.1));
        prop_assert!(req.global_state);
    }
}
