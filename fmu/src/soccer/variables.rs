//! The soccer FMU's variables, one enum: its order is the value references, its specs are
//! modelDescription.xml and docs/fmi.md's table. Array sizes come from the world's own
//! constants (`OBS_DIM`, `STATE_DIM`, the robot counts), the layouts from
//! docs/observation_layout.md (the same writer fills both).

use soccer_world::{N_ACTIONS, N_ROBOTS, OBS_DIM, ROBOTS_PER_TEAM, STATE_DIM};

use crate::fmi3::{Causality, VarSpec, VarType};

/// Every variable, in value-reference order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Var {
    Time,
    Seed,
    RobotModel,
    RobotVersion,
    KickoffGoalRule,
    HalfFrames,
    FrameSkip,
    Away,
    Control,
    HomeActions,
    AwayActions,
    HomeWheels,
    AwayWheels,
    HomeKick,
    AwayKick,
    HomeJump,
    AwayJump,
    HomeDribble,
    AwayDribble,
    Frame,
    Half,
    Score,
    HomeResetReason,
    AwayResetReason,
    Ball,
    Robots,
    Active,
    HomeObs,
    AwayObs,
    HomeState,
    AwayState,
    HomeRobotRewards,
    AwayRobotRewards,
    HomeTeamReward,
    AwayTeamReward,
    HomeTotalReward,
    AwayTotalReward,
    Terminated,
    Truncated,
}

impl Var {
    pub const ALL: [Var; 39] = [
        Var::Time,
        Var::Seed,
        Var::RobotModel,
        Var::RobotVersion,
        Var::KickoffGoalRule,
        Var::HalfFrames,
        Var::FrameSkip,
        Var::Away,
        Var::Control,
        Var::HomeActions,
        Var::AwayActions,
        Var::HomeWheels,
        Var::AwayWheels,
        Var::HomeKick,
        Var::AwayKick,
        Var::HomeJump,
        Var::AwayJump,
        Var::HomeDribble,
        Var::AwayDribble,
        Var::Frame,
        Var::Half,
        Var::Score,
        Var::HomeResetReason,
        Var::AwayResetReason,
        Var::Ball,
        Var::Robots,
        Var::Active,
        Var::HomeObs,
        Var::AwayObs,
        Var::HomeState,
        Var::AwayState,
        Var::HomeRobotRewards,
        Var::AwayRobotRewards,
        Var::HomeTeamReward,
        Var::AwayTeamReward,
        Var::HomeTotalReward,
        Var::AwayTotalReward,
        Var::Terminated,
        Var::Truncated,
    ];

    /// The value reference (the index in the store).
    pub fn vr(self) -> usize {
        self as usize
    }

    pub fn spec(self) -> VarSpec {
        use Causality::{Independent, Input, Output, Parameter};
        use VarType::{Boolean, Float32, Float64, Int32, UInt64};
        let r = ROBOTS_PER_TEAM;
        let p = |name: &str, ty, d: &str| VarSpec::new(name, ty, Parameter, d);
        let i = |name: &str, ty, d: &str| VarSpec::new(name, ty, Input, d);
        let o = |name: &str, ty, d: &str| VarSpec::new(name, ty, Output, d);
        let max_action = (N_ACTIONS - 1) as f64;
        match self {
            Var::Time => VarSpec::new("time", Float64, Independent, "game time in seconds"),
            Var::Seed => p("seed", UInt64, "the world's seed (the first game's; docs/world.md)")
                .start(0.0),
            Var::RobotModel => p("robot_model", Int32, "0 jointed (default), 1 simple")
                .range(0.0, 1.0)
                .start(0.0),
            Var::RobotVersion => p("robot_version", Int32, "jointed robot build: 1 v1, 2 v2 (default)")
                .range(1.0, 2.0)
                .start(2.0),
            Var::KickoffGoalRule => p(
                "kickoff_goal_rule",
                Int32,
                "no goal from a kickoff: 0 off, 1 direct (default), 2 indirect",
            )
            .range(0.0, 2.0)
            .start(1.0),
            Var::HalfFrames => p("half_frames", Int32, "frames (50 ms) in a half; the game is two")
                .range(1.0, 1_000_000.0)
                .start(6000.0),
            Var::FrameSkip => p(
                "frame_skip",
                Int32,
                "frames a decision repeats its commands over; the communication step is frame_skip x 50 ms",
            )
            .range(1.0, 100.0)
            .start(2.0),
            Var::Away => p(
                "away",
                Int32,
                "who plays away: 0 the away_* inputs, 1 the scripted team (default), 2 random, 3 idle",
            )
            .range(0.0, 3.0)
            .start(1.0),
            Var::Control => p("control", Int32, "0 discrete actions (*_actions), 1 raw commands (*_wheels, *_kick, *_jump, *_dribble)")
                .range(0.0, 1.0)
                .start(0.0),
            Var::HomeActions => i("home_actions", Int32, "home's discrete action a robot, GK..F2 (docs/world.md, actions; 19 stop)")
                .dims(&[r])
                .range(0.0, max_action)
                .start(max_action),
            Var::AwayActions => i("away_actions", Int32, "away's discrete action a robot (used when away = 0)")
                .dims(&[r])
                .range(0.0, max_action)
                .start(max_action),
            Var::HomeWheels => i("home_wheels", Float64, "raw: left, right wheel a robot, fractions of the role's top speed")
                .dims(&[r, 2])
                .range(-1.0, 1.0)
                .start(0.0)
                .discrete(),
            Var::AwayWheels => i("away_wheels", Float64, "raw: away's left, right wheel a robot")
                .dims(&[r, 2])
                .range(-1.0, 1.0)
                .start(0.0)
                .discrete(),
            Var::HomeKick => i("home_kick", Float64, "raw: kick speed, kick angle a robot")
                .dims(&[r, 2])
                .range(0.0, 10.0)
                .start(0.0)
                .discrete(),
            Var::AwayKick => i("away_kick", Float64, "raw: away's kick speed, kick angle a robot")
                .dims(&[r, 2])
                .range(0.0, 10.0)
                .start(0.0)
                .discrete(),
            Var::HomeJump => i("home_jump", Float64, "raw: jump a robot")
                .dims(&[r])
                .range(0.0, 10.0)
                .start(0.0)
                .discrete(),
            Var::AwayJump => i("away_jump", Float64, "raw: away's jump a robot")
                .dims(&[r])
                .range(0.0, 10.0)
                .start(0.0)
                .discrete(),
            Var::HomeDribble => i("home_dribble", Boolean, "raw: dribble a robot").dims(&[r]),
            Var::AwayDribble => i("away_dribble", Boolean, "raw: away's dribble a robot").dims(&[r]),
            Var::Frame => o("frame", Int32, "frames played in this half"),
            Var::Half => o("half", Int32, "1 or 2"),
            Var::Score => o("score", Int32, "goals: home, away").dims(&[2]),
            Var::HomeResetReason => o("home_reset_reason", Int32, "the last decision's reset reason in home's view (docs/world.md; 0 none)"),
            Var::AwayResetReason => o("away_reset_reason", Int32, "the same in away's view"),
            Var::Ball => o("ball", Float32, "ball x, y, z (m) and vx, vy, vz (m/s), world frame").dims(&[6]),
            Var::Robots => o("robots", Float32, "x, y (m), heading (rad) a robot, home GK..F2 then away, world frame")
                .dims(&[N_ROBOTS, 3]),
            Var::Active => o("active", Boolean, "which robots the rules let move, home then away").dims(&[N_ROBOTS]),
            Var::HomeObs => o("home_obs", Float32, "home's partial observation a robot (docs/observation_layout.md)")
                .dims(&[r, OBS_DIM]),
            Var::AwayObs => o("away_obs", Float32, "away's partial observation a robot, away's view")
                .dims(&[r, OBS_DIM]),
            Var::HomeState => o("home_state", Float32, "the global state in home's view (docs/observation_layout.md)")
                .dims(&[STATE_DIM]),
            Var::AwayState => o("away_state", Float32, "the global state in away's view").dims(&[STATE_DIM]),
            Var::HomeRobotRewards => o("home_robot_rewards", Float32, "role reward a robot, summed over the step's decisions")
                .dims(&[r]),
            Var::AwayRobotRewards => o("away_robot_rewards", Float32, "away's role reward a robot").dims(&[r]),
            Var::HomeTeamReward => o("home_team_reward", Float32, "home's team reward, summed over the step"),
            Var::AwayTeamReward => o("away_team_reward", Float32, "away's team reward"),
            Var::HomeTotalReward => o("home_total_reward", Float32, "home's team reward plus its role rewards"),
            Var::AwayTotalReward => o("away_total_reward", Float32, "away's total reward"),
            Var::Terminated => o("terminated", Boolean, "the game is over"),
            Var::Truncated => o("truncated", Boolean, "the last decision ended a training window (goal, half time, window length)"),
        }
    }
}

/// Every variable's spec, value-reference order.
pub fn variables() -> Vec<VarSpec> {
    Var::ALL.iter().map(|v| v.spec()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_follow_the_enum() {
        for (i, v) in Var::ALL.iter().enumerate() {
            assert_eq!(v.vr(), i, "{v:?}");
        }
        let names: std::collections::HashSet<String> =
            variables().into_iter().map(|v| v.name).collect();
        assert_eq!(names.len(), Var::ALL.len(), "names are unique");
    }
}
