//! Typed ids for teams, robots and roles, so that no bare index is passed around.

use serde::{Deserialize, Serialize};

/// Robots per team.
pub const ROBOTS_PER_TEAM: usize = 5;
/// Robots on the field.
pub const N_ROBOTS: usize = 2 * ROBOTS_PER_TEAM;

/// One of the two teams. `Home` attacks +x in the first half.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TeamId {
    Home,
    Away,
}

impl TeamId {
    /// Both teams, home first.
    pub const BOTH: [TeamId; 2] = [TeamId::Home, TeamId::Away];

    /// 0 for home, 1 for away.
    pub fn index(self) -> usize {
        match self {
            TeamId::Home => 0,
            TeamId::Away => 1,
        }
    }

    /// The other team.
    pub fn other(self) -> TeamId {
        match self {
            TeamId::Home => TeamId::Away,
            TeamId::Away => TeamId::Home,
        }
    }
}

/// Roles: goalkeeper, defenders, forwards.
pub const N_ROLES: usize = 3;

/// The three roles of the paper; each has its own body and its own network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Role {
    Goalkeeper,
    Defender,
    Forward,
}

impl Role {
    /// All roles in the order GK, D, F.
    pub const ALL: [Role; N_ROLES] = [Role::Goalkeeper, Role::Defender, Role::Forward];

    /// The role of the robot at `slot` (0 GK, 1-2 defenders, 3-4 forwards).
    pub fn of_slot(slot: usize) -> Role {
        match slot {
            0 => Role::Goalkeeper,
            1 | 2 => Role::Defender,
            _ => Role::Forward,
        }
    }

    /// 0 GK, 1 D, 2 F.
    pub fn index(self) -> usize {
        match self {
            Role::Goalkeeper => 0,
            Role::Defender => 1,
            Role::Forward => 2,
        }
    }

    /// Short name used in metrics and docs.
    pub fn short(self) -> &'static str {
        match self {
            Role::Goalkeeper => "gk",
            Role::Defender => "d12",
            Role::Forward => "f12",
        }
    }

    /// The slots (0..5) of this role within a team.
    pub fn slots(self) -> &'static [usize] {
        match self {
            Role::Goalkeeper => &[0],
            Role::Defender => &[1, 2],
            Role::Forward => &[3, 4],
        }
    }
}

/// A robot: its team and its slot within the team (0 GK, 1 D1, 2 D2, 3 F1, 4 F2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct RobotId {
    pub team: TeamId,
    pub slot: usize,
}

impl RobotId {
    /// The kickoff taker, F2.
    pub const F2: usize = 4;
    /// The goalkeeper slot.
    pub const GK: usize = 0;

    /// Index 0..10 into world arrays: home robots first.
    pub fn index(self) -> usize {
        self.team.index() * ROBOTS_PER_TEAM + self.slot
    }

    /// The robot at world index `i` (0..10).
    pub fn from_index(i: usize) -> RobotId {
        let team = if i < ROBOTS_PER_TEAM {
            TeamId::Home
        } else {
            TeamId::Away
        };
        RobotId {
            team,
            slot: i % ROBOTS_PER_TEAM,
        }
    }

    /// This robot's role.
    pub fn role(self) -> Role {
        Role::of_slot(self.slot)
    }

    /// A name such as `home.F2`.
    pub fn name(self) -> String {
        let team = match self.team {
            TeamId::Home => "home",
            TeamId::Away => "away",
        };
        format!("{team}.{}", SLOT_NAMES[self.slot])
    }
}

/// Names of the five slots.
pub const SLOT_NAMES: [&str; ROBOTS_PER_TEAM] = ["GK", "D1", "D2", "F1", "F2"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_index_round_trips() {
        for i in 0..N_ROBOTS {
            assert_eq!(RobotId::from_index(i).index(), i);
        }
        assert_eq!(RobotId::from_index(9).name(), "away.F2");
    }
}
