//! The world's typed configuration: timing, rule switches and reward coefficients, with the
//! defaults of docs/world.md (field and robots, rules, rewards). Deserialises from TOML or JSON and names any
//! unknown key.

use serde::{Deserialize, Serialize};

/// Everything a world needs besides its seed.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldConfig {
    /// How robots are built (docs/world.md, robot model): `jointed` (wheels and plates on
    /// rapier joints, the default), `simple` (one body with forces applied by hand) or
    /// `legged` (quadrupeds on motorised joints, docs/world.md, legged robots).
    pub robot_model: RobotModel,
    /// Which build of the jointed robot (docs/world.md, robot model): `v2` (the default) or
    /// `v1` (the robot the committed replication results ran on). No effect on the simple model.
    pub robot_version: RobotVersion,
    pub timing: TimingConfig,
    pub rules: RuleSwitches,
    pub reward: RewardConfig,
}

/// The robot models (docs/world.md, robot model; legged robots).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RobotModel {
    /// Chassis, two wheels on revolute joints with torque-limited velocity motors, kick and
    /// jump plates on prismatic joints with 200 N motors; kicks by contact. The default.
    #[default]
    Jointed,
    /// One rigid chassis; wheel traction and the jump as forces, the kick as an impulse on a
    /// ball in the plate's reach (docs/world.md, robot model).
    Simple,
    /// A quadruped: torso and four legs of two motorised revolute joints each, walked by a
    /// trot gait from the same commands (docs/world.md, legged robots).
    Legged,
}

impl RobotModel {
    pub const ALL: [RobotModel; 3] = [RobotModel::Jointed, RobotModel::Simple, RobotModel::Legged];
    /// The wheeled models (the AIWC robot, two builds of it).
    pub const WHEELED: [RobotModel; 2] = [RobotModel::Jointed, RobotModel::Simple];

    /// The name configs and settings use.
    pub fn name(self) -> &'static str {
        match self {
            RobotModel::Jointed => "jointed",
            RobotModel::Simple => "simple",
            RobotModel::Legged => "legged",
        }
    }

    /// The model named `s`.
    pub fn from_name(s: &str) -> Option<RobotModel> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// The builds of the jointed robot (docs/world.md, robot model).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RobotVersion {
    /// 0.15 kg wheels; each plate always a body on its prismatic joint, returned to rest by an
    /// unloaded spring-damper (the jump plate sags onto the floor under its weight). The robot
    /// the committed replication results ran on.
    V1,
    /// 0.4 kg wheels (the chassis lighter by as much: the role's total mass is unchanged); a
    /// preloaded return spring holds each plate against its end stop, and a plate at rest
    /// there rides on the chassis as part of it (its shape and mass at the rest pose) until its
    /// motor drives it, rejoining the chassis once back at the stop. The default.
    #[default]
    V2,
}

impl RobotVersion {
    pub const ALL: [RobotVersion; 2] = [RobotVersion::V1, RobotVersion::V2];

    /// The name configs use.
    pub fn name(self) -> &'static str {
        match self {
            RobotVersion::V1 => "v1",
            RobotVersion::V2 => "v2",
        }
    }

    /// The version named `s`.
    pub fn from_name(s: &str) -> Option<RobotVersion> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// Clock of the game: physics step, frame, decision and the lengths of halves and windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingConfig {
    /// Physics steps per 50 ms frame (physics step = 50 ms / this).
    pub physics_steps_per_frame: u32,
    /// Frames one decision is repeated over.
    pub frame_skip: u32,
    /// Decisions in one training window.
    pub window_decisions: u32,
    /// Length of one half in frames (5 minutes at 20 Hz = 6000).
    pub half_frames: u32,
    /// Rapier solver iterations per physics step.
    pub solver_iterations: u32,
}

impl Default for TimingConfig {
    fn default() -> Self {
        TimingConfig {
            physics_steps_per_frame: 5,
            frame_skip: 2,
            window_decisions: 40,
            half_frames: 6000,
            solver_iterations: 2,
        }
    }
}

impl TimingConfig {
    /// Seconds per frame (fixed by AIWC: 20 Hz).
    pub const FRAME_S: f32 = 0.05;

    /// Seconds per physics step.
    pub fn physics_dt(&self) -> f32 {
        Self::FRAME_S / self.physics_steps_per_frame as f32
    }

    /// Frames in `seconds` of game time, rounded.
    pub fn frames(seconds: f32) -> u32 {
        (seconds / Self::FRAME_S).round() as u32
    }
}

/// Each rule of docs/world.md, rules can be switched off (for curricula and for tests of one rule alone).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuleSwitches {
    pub kickoff: bool,
    pub deadlock: bool,
    pub out_of_play: bool,
    pub penalty_area_crowding: bool,
    pub reposition: bool,
    pub foul_zone: bool,
    pub no_kick_in_opponent_penalty_area: bool,
    pub halves: bool,
    /// Which goals a kickoff cannot score (docs/world.md, rules): `off`, `direct` (the
    /// standard form: the kicker's own shot is no goal; any other robot's touch ends it) or
    /// `indirect` (no goal until a second robot of the kicking team has touched the ball).
    pub no_goal_from_kickoff: KickoffGoalRule,
}

/// The forms of the rule "no goal straight from a kickoff" (docs/world.md, rules).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum KickoffGoalRule {
    /// A kickoff may score at once.
    Off,
    /// Football's form before 2016 and the robot leagues': the kicker's own shot cannot score
    /// (the ball in the goal is a goal kick); a touch by any other robot, of either team, ends
    /// the spell. The default.
    #[default]
    Direct,
    /// No goal until a second robot of the kicking team (one other than its F2) has touched the
    /// ball: a deflection off a defender does not count (docs/world.md, rules).
    Indirect,
}

impl KickoffGoalRule {
    pub const ALL: [KickoffGoalRule; 3] = [
        KickoffGoalRule::Off,
        KickoffGoalRule::Direct,
        KickoffGoalRule::Indirect,
    ];

    /// The name configs and settings use.
    pub fn name(self) -> &'static str {
        match self {
            KickoffGoalRule::Off => "off",
            KickoffGoalRule::Direct => "direct",
            KickoffGoalRule::Indirect => "indirect",
        }
    }

    /// The form named `s` (`off`, `direct`, `indirect`).
    pub fn from_name(s: &str) -> Option<KickoffGoalRule> {
        Self::ALL.into_iter().find(|r| r.name() == s)
    }
}

impl<'de> Deserialize<'de> for KickoffGoalRule {
    /// A name, or the boolean of configs written before the rule had forms (`true` was
    /// today's `indirect`, `false` is `off`).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Form {
            Bool(bool),
            Name(String),
        }
        #[derive(Deserialize)]
        #[serde(rename_all = "lowercase")]
        enum Stored {
            Off,
            Direct,
            Indirect,
        }
        if !d.is_human_readable() {
            // snapshots (bincode): the variant as serialised
            return Ok(match Stored::deserialize(d)? {
                Stored::Off => KickoffGoalRule::Off,
                Stored::Direct => KickoffGoalRule::Direct,
                Stored::Indirect => KickoffGoalRule::Indirect,
            });
        }
        match Form::deserialize(d)? {
            Form::Bool(true) => Ok(KickoffGoalRule::Indirect),
            Form::Bool(false) => Ok(KickoffGoalRule::Off),
            Form::Name(n) => KickoffGoalRule::from_name(&n).ok_or_else(|| {
                serde::de::Error::custom(format!(
                    "no_goal_from_kickoff = {n:?}: expected \"off\", \"direct\" or \"indirect\""
                ))
            }),
        }
    }
}

impl RuleSwitches {
    /// Every rule off: pure physics (tests, calibration).
    pub fn none() -> RuleSwitches {
        RuleSwitches {
            kickoff: false,
            deadlock: false,
            out_of_play: false,
            penalty_area_crowding: false,
            reposition: false,
            foul_zone: false,
            no_kick_in_opponent_penalty_area: false,
            halves: false,
            no_goal_from_kickoff: KickoffGoalRule::Off,
        }
    }
}

impl Default for RuleSwitches {
    fn default() -> Self {
        RuleSwitches {
            kickoff: true,
            deadlock: true,
            out_of_play: true,
            penalty_area_crowding: true,
            reposition: true,
            foul_zone: true,
            no_kick_in_opponent_penalty_area: true,
            halves: true,
            no_goal_from_kickoff: KickoffGoalRule::default(),
        }
    }
}

/// Reward coefficients of docs/world.md, rewards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Weight of `exp(-distance to the role's expected position)`.
    pub target: f32,
    /// Weight of `exp(-|bearing error to the ball|)`.
    pub bearing: f32,
    /// Weight of `clip(1 - exp(-approach speed), 0, 1)`.
    pub approach: f32,
    /// Weight of the ball-progress bonus (`-bonus * Δ ball-to-goal distance`).
    pub bonus: f32,
    /// Frames after a touch during which the bonus is paid.
    pub bonus_touch_frames: u32,
    /// Weight of `exp(-d(ball, opponent goal))` in the team reward.
    pub team_ball_goal: f32,
    /// Weight of `clip(1 - exp(-v_ball→goal), 0, 1)` in the team reward.
    pub team_ball_speed: f32,
    /// Paid to the team on scoring.
    pub score: f32,
    /// Subtracted from the team on conceding (default 0).
    pub concede: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            target: 1.0,
            bearing: 0.5,
            approach: 0.5,
            bonus: 50.0,
            bonus_touch_frames: 10,
            team_ball_goal: 5.0,
            team_ball_speed: 5.0,
            score: 100.0,
            concede: 0.0,
        }
    }
}

/// A configuration value that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("config `{key}` = {value}: {why}")]
    Invalid {
        key: &'static str,
        value: String,
        why: &'static str,
    },
    #[error("config file: {0}")]
    Parse(String),
}

impl WorldConfig {
    /// Parses a TOML document; an unknown key is named in the error.
    pub fn from_toml(text: &str) -> Result<WorldConfig, ConfigError> {
        let cfg: WorldConfig =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks the values that serde cannot.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let t = &self.timing;
        let checks: [(&'static str, u32, u32, u32); 5] = [
            (
                "timing.physics_steps_per_frame",
                t.physics_steps_per_frame,
                1,
                50,
            ),
            ("timing.frame_skip", t.frame_skip, 1, 100),
            ("timing.window_decisions", t.window_decisions, 1, 100_000),
            ("timing.half_frames", t.half_frames, 20, 10_000_000),
            ("timing.solver_iterations", t.solver_iterations, 1, 16),
        ];
        for (key, value, lo, hi) in checks {
            if value < lo || value > hi {
                return Err(ConfigError::Invalid {
                    key,
                    value: value.to_string(),
                    why: "out of range",
                });
            }
        }
        let r = &self.reward;
        let coefs = [
            ("reward.target", r.target),
            ("reward.bearing", r.bearing),
            ("reward.approach", r.approach),
            ("reward.bonus", r.bonus),
            ("reward.team_ball_goal", r.team_ball_goal),
            ("reward.team_ball_speed", r.team_ball_speed),
            ("reward.score", r.score),
            ("reward.concede", r.concede),
        ];
        for (key, value) in coefs {
            if !value.is_finite() {
                return Err(ConfigError::Invalid {
                    key,
                    value: value.to_string(),
                    why: "must be finite",
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_key_is_named() {
        let err = WorldConfig::from_toml("[timing]\nframe_skipp = 3\n").unwrap_err();
        assert!(err.to_string().contains("frame_skipp"), "{err}");
    }

    #[test]
    fn partial_file_keeps_defaults() {
        let cfg = WorldConfig::from_toml("[timing]\nframe_skip = 3\n").unwrap();
        assert_eq!(cfg.timing.frame_skip, 3);
        assert_eq!(cfg.timing.window_decisions, 40);
        assert_eq!(cfg.reward, RewardConfig::default());
    }

    #[test]
    fn kickoff_rule_takes_a_form_or_the_old_boolean() {
        for (text, want) in [
            ("\"off\"", KickoffGoalRule::Off),
            ("\"direct\"", KickoffGoalRule::Direct),
            ("\"indirect\"", KickoffGoalRule::Indirect),
            ("true", KickoffGoalRule::Indirect),
            ("false", KickoffGoalRule::Off),
        ] {
            let cfg = WorldConfig::from_toml(&format!("[rules]\nno_goal_from_kickoff = {text}\n"))
                .unwrap();
            assert_eq!(cfg.rules.no_goal_from_kickoff, want, "{text}");
        }
        let err =
            WorldConfig::from_toml("[rules]\nno_goal_from_kickoff = \"sideways\"\n").unwrap_err();
        assert!(err.to_string().contains("sideways"), "{err}");
        assert_eq!(
            RuleSwitches::default().no_goal_from_kickoff,
            KickoffGoalRule::Direct,
            "the standard form is the default"
        );
        assert_eq!(WorldConfig::default().robot_model, RobotModel::Jointed);
    }

    #[test]
    fn bad_value_is_named() {
        let err = WorldConfig::from_toml("[timing]\nframe_skip = 0\n").unwrap_err();
        assert!(err.to_string().contains("timing.frame_skip"), "{err}");
    }
}
