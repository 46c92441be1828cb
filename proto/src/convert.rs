//! soccer.v1 messages to and from the world's types: each mapping once, both directions side by
//! side.

use soccer_world::{KickoffGoalRule, RobotModel};

use crate::v1 as pb;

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

/// The kickoff rule a `Rules` message's field names; `None` for a number no form has.
pub fn kickoff_goal_rule(v: i32) -> Option<KickoffGoalRule> {
    pb::KickoffGoalRule::try_from(v).ok().map(Into::into)
}

impl From<RobotModel> for pb::RobotModel {
    fn from(m: RobotModel) -> Self {
        match m {
            RobotModel::Jointed => pb::RobotModel::Jointed,
            RobotModel::Simple => pb::RobotModel::Simple,
        }
    }
}

/// The robot model a `CreateMatchRequest` names (`ROBOT_MODEL_DEFAULT`: the world's default);
/// `None` for a number no model has.
pub fn robot_model(v: i32) -> Option<RobotModel> {
    match pb::RobotModel::try_from(v).ok()? {
        pb::RobotModel::Default => Some(RobotModel::default()),
        pb::RobotModel::Jointed => Some(RobotModel::Jointed),
        pb::RobotModel::Simple => Some(RobotModel::Simple),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_and_model_goes_there_and_back() {
        for r in KickoffGoalRule::ALL {
            let m: pb::KickoffGoalRule = r.into();
            assert_eq!(kickoff_goal_rule(m as i32), Some(r));
        }
        for m in RobotModel::ALL {
            let p: pb::RobotModel = m.into();
            assert_eq!(robot_model(p as i32), Some(m));
        }
        assert_eq!(robot_model(0), Some(RobotModel::default()));
        assert_eq!(
            kickoff_goal_rule(1),
            Some(KickoffGoalRule::Indirect),
            "the old `true`"
        );
        assert_eq!(kickoff_goal_rule(7), None);
        assert_eq!(robot_model(-1), None);
    }
}
