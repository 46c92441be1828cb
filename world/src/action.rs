//! Robot commands: the raw AIWC command and the 20 discrete actions of docs/world.md, actions, with
//! validation that names the robot and the bad value.

use serde::{Deserialize, Serialize};

use super::ids::{RobotId, N_ROBOTS, ROBOTS_PER_TEAM};

/// Number of discrete actions.
pub const N_ACTIONS: usize = 20;
/// Discrete action "stop" (the default for a frozen robot or a late client).
pub const STOP_ACTION: u32 = 19;

/// A raw command: wheels as fractions of the role's max velocity (-1..1), kick speed and angle
/// (0..10), jump (0..10), dribble (0 or 1).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Command {
    pub left: f32,
    pub right: f32,
    pub kick_speed: f32,
    pub kick_angle: f32,
    pub jump: f32,
    pub dribble: bool,
}

impl Command {
    /// Stand still, no kick, no jump.
    pub const STOP: Command = Command {
        left: 0.0,
        right: 0.0,
        kick_speed: 0.0,
        kick_angle: 0.0,
        jump: 0.0,
        dribble: false,
    };

    /// The command of discrete action `a`, or None past 19.
    pub fn from_action(a: u32) -> Option<Command> {
        let (left, right, kick_speed, kick_angle) = *ACTION_TABLE.get(a as usize)?;
        Some(Command {
            left,
            right,
            kick_speed,
            kick_angle,
            jump: 0.0,
            dribble: true,
        })
    }

    /// Checks ranges; `robot` names the robot in the error.
    pub fn validate(&self, robot: RobotId) -> Result<(), ActionError> {
        let fields = [
            ("left", self.left, -1.0, 1.0),
            ("right", self.right, -1.0, 1.0),
            ("kick_speed", self.kick_speed, 0.0, 10.0),
            ("kick_angle", self.kick_angle, 0.0, 10.0),
            ("jump", self.jump, 0.0, 10.0),
        ];
        for (field, value, lo, hi) in fields {
            if !value.is_finite() || value < lo || value > hi {
                return Err(ActionError::RawOutOfRange {
                    robot: robot.name(),
                    field,
                    value,
                    lo,
                    hi,
                });
            }
        }
        Ok(())
    }
}

/// `(left, right, kick speed, kick angle)` of each discrete action.
pub const ACTION_TABLE: [(f32, f32, f32, f32); N_ACTIONS] = [
    (1.0, 1.0, 0.0, 0.0),
    (-0.7, -0.7, 0.0, 0.0),
    (1.0, 0.5, 0.0, 0.0),
    (0.5, 1.0, 0.0, 0.0),
    (0.65, 0.2, 0.0, 0.0),
    (0.2, 0.65, 0.0, 0.0),
    (0.5, 0.1, 0.0, 0.0),
    (0.1, 0.5, 0.0, 0.0),
    (-0.65, -0.2, 0.0, 0.0),
    (-0.2, -0.65, 0.0, 0.0),
    (-1.0, -0.5, 0.0, 0.0),
    (-0.5, -1.0, 0.0, 0.0),
    (0.23, -0.23, 0.0, 0.0),
    (-0.23, 0.23, 0.0, 0.0),
    (1.0, 0.85, 2.0, 2.0),
    (0.85, 1.0, 2.0, 2.0),
    (0.5, 0.5, 5.0, 0.0),
    (0.5, 0.5, 8.0, 8.0),
    (0.0, 0.0, 8.0, 8.0),
    (0.0, 0.0, 0.0, 0.0),
];

/// Names of the discrete actions, for specs and docs.
pub const ACTION_NAMES: [&str; N_ACTIONS] = [
    "forward",
    "backward",
    "turn",
    "turn",
    "turn",
    "turn",
    "turn",
    "turn",
    "back-turn",
    "back-turn",
    "back-turn",
    "back-turn",
    "spin cw",
    "spin ccw",
    "turn+kick",
    "turn+kick",
    "fwd+kick",
    "fwd+kick",
    "stop+kick",
    "stop",
];

/// The ten commands of one world in robot order (`RobotId::index`: home's five, then away's),
/// from each team's five.
pub fn world_commands(
    home: &[Command; ROBOTS_PER_TEAM],
    away: &[Command; ROBOTS_PER_TEAM],
) -> [Command; N_ROBOTS] {
    let mut cmds = [Command::STOP; N_ROBOTS];
    cmds[..ROBOTS_PER_TEAM].copy_from_slice(home);
    cmds[ROBOTS_PER_TEAM..].copy_from_slice(away);
    cmds
}

/// One team's order for one frame: either discrete ids or raw commands, one per robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TeamAction {
    Discrete(Vec<u32>),
    Raw(Vec<Command>),
}

impl TeamAction {
    /// Every robot stops (`Command::STOP`: what a late team and the idle team play).
    pub fn stop() -> TeamAction {
        TeamAction::Raw(vec![Command::STOP; ROBOTS_PER_TEAM])
    }

    /// Validates and turns the order into five commands.
    pub fn to_commands(
        &self,
        team: super::ids::TeamId,
    ) -> Result<[Command; ROBOTS_PER_TEAM], ActionError> {
        let n = match self {
            TeamAction::Discrete(v) => v.len(),
            TeamAction::Raw(v) => v.len(),
        };
        if n != ROBOTS_PER_TEAM {
            return Err(ActionError::WrongRobotCount { got: n });
        }
        let mut out = [Command::STOP; ROBOTS_PER_TEAM];
        for (slot, cmd) in out.iter_mut().enumerate() {
            let robot = RobotId { team, slot };
            *cmd = match self {
                TeamAction::Discrete(v) => {
                    Command::from_action(v[slot]).ok_or_else(|| ActionError::BadActionId {
                        robot: robot.name(),
                        id: v[slot],
                    })?
                }
                TeamAction::Raw(v) => {
                    v[slot].validate(robot)?;
                    v[slot]
                }
            };
        }
        Ok(out)
    }
}

/// A bad order; nothing was stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActionError {
    #[error("robot {robot}: action id {id} is out of range (0..{N_ACTIONS})")]
    BadActionId { robot: String, id: u32 },
    #[error("robot {robot}: raw command {field} = {value} is outside {lo}..={hi}")]
    RawOutOfRange {
        robot: String,
        field: &'static str,
        value: f32,
        lo: f32,
        hi: f32,
    },
    #[error("expected actions for {ROBOTS_PER_TEAM} robots, got {got}")]
    WrongRobotCount { got: usize },
    #[error("world {world}: {source}")]
    InWorld {
        world: usize,
        #[source]
        source: Box<ActionError>,
    },
    #[error("expected actions for {expected} worlds, got {got}")]
    WrongWorldCount { expected: usize, got: usize },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ids::TeamId;

    #[test]
    fn bad_action_id_names_robot_and_value() {
        let err = TeamAction::Discrete(vec![0, 1, 2, 20, 0])
            .to_commands(TeamId::Away)
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "robot away.F1: action id 20 is out of range (0..20)"
        );
    }

    #[test]
    fn nan_raw_command_is_refused() {
        let mut cmds = vec![Command::STOP; 5];
        cmds[2].left = f32::NAN;
        let err = TeamAction::Raw(cmds).to_commands(TeamId::Home).unwrap_err();
        assert!(err.to_string().contains("home.D2"), "{err}");
        assert!(err.to_string().contains("left"), "{err}");
    }

    #[test]
    fn wrong_count_is_refused() {
        let err = TeamAction::Discrete(vec![0; 4])
            .to_commands(TeamId::Home)
            .unwrap_err();
        assert_eq!(err, ActionError::WrongRobotCount { got: 4 });
    }

    #[test]
    fn world_commands_put_each_robot_at_its_index() {
        let team = |t: TeamId| {
            std::array::from_fn(|slot| Command {
                left: (t.index() * 10 + slot) as f32,
                ..Command::STOP
            })
        };
        let cmds = world_commands(&team(TeamId::Home), &team(TeamId::Away));
        for t in TeamId::BOTH {
            for slot in 0..ROBOTS_PER_TEAM {
                let i = RobotId { team: t, slot }.index();
                assert_eq!(cmds[i].left, (t.index() * 10 + slot) as f32);
            }
        }
    }

    #[test]
    fn table_matches_design() {
        assert_eq!(Command::from_action(17).unwrap().kick_speed, 8.0);
        assert_eq!(Command::from_action(STOP_ACTION).unwrap().left, 0.0);
        assert!(Command::from_action(20).is_none());
    }
}
