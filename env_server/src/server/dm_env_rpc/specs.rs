//! What a joined dm_env_rpc connection sees and sends: the action and observation specs of a
//! team (docs/dm_env_rpc.md, specs), the observations of one decision, and the actions turned
//! into the team's order.

use std::collections::HashMap;

use soccer_proto::dm_env_rpc::v1 as dm;
use soccer_proto::v1 as pb;
use soccer_world::{
    Command, TeamAction, TeamStep, N_ACTIONS, N_ROLES, OBS_DIM, ROBOTS_PER_TEAM, STATE_DIM,
    STOP_ACTION,
};

use super::tensor::{self, Bounds};
use crate::server::error::ServerError;

/// How a connection sends its team's order, chosen when it joins (setting `actions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionForm {
    /// `action`: one discrete action id a robot.
    Discrete,
    /// `command`: one raw command a robot.
    Raw,
}

impl ActionForm {
    pub fn parse(s: &str) -> Result<ActionForm, ServerError> {
        match s {
            "discrete" => Ok(ActionForm::Discrete),
            "raw" => Ok(ActionForm::Raw),
            other => Err(ServerError::InvalidArgument(format!(
                "setting \"actions\": {other:?}, one of \"discrete\", \"raw\" wanted"
            ))),
        }
    }
}

/// Action UIDs (the two forms never share one).
pub const ACTION_UID: u64 = 1;
pub const COMMAND_UID: u64 = 2;

// the raw command's fields, in order, with their bounds
use crate::server::spec::RAW_COMMAND_FIELDS as COMMAND_FIELDS;

/// The observations, by UID.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Obs {
    Observation = 1,
    GlobalState = 2,
    Reward = 3,
    RewardRobot = 4,
    RewardRole = 5,
    RewardTeam = 6,
    Active = 7,
    ResetReason = 8,
    Score = 9,
    Frame = 10,
    GameOver = 11,
    LateDecisions = 12,
}

const ALL_OBS: [Obs; 12] = [
    Obs::Observation,
    Obs::GlobalState,
    Obs::Reward,
    Obs::RewardRobot,
    Obs::RewardRole,
    Obs::RewardTeam,
    Obs::Active,
    Obs::ResetReason,
    Obs::Score,
    Obs::Frame,
    Obs::GameOver,
    Obs::LateDecisions,
];

impl Obs {
    fn from_uid(uid: u64) -> Option<Obs> {
        ALL_OBS.iter().copied().find(|o| *o as u64 == uid)
    }

    fn spec(self) -> dm::TensorSpec {
        use dm::DataType::{Bool, Float, Int32, Int64};
        let r = ROBOTS_PER_TEAM;
        match self {
            Obs::Observation => tensor::spec("observation", &[r, OBS_DIM], Float, Bounds::None),
            Obs::GlobalState => tensor::spec("global_state", &[STATE_DIM], Float, Bounds::None),
            Obs::Reward => tensor::spec("reward", &[], Float, Bounds::None),
            Obs::RewardRobot => tensor::spec("reward_robot", &[r], Float, Bounds::None),
            Obs::RewardRole => tensor::spec("reward_role", &[N_ROLES], Float, Bounds::None),
            Obs::RewardTeam => tensor::spec("reward_team", &[], Float, Bounds::None),
            Obs::Active => tensor::spec("active", &[r], Bool, Bounds::None),
            Obs::ResetReason => tensor::spec("reset_reason", &[], Int32, Bounds::Int32(0, 10)),
            Obs::Score => tensor::spec("score", &[2], Int64, Bounds::Int64(0)),
            Obs::Frame => tensor::spec("frame", &[], Int64, Bounds::Int64(0)),
            Obs::GameOver => tensor::spec("game_over", &[], Bool, Bounds::None),
            Obs::LateDecisions => tensor::spec("late_decisions", &[], Int64, Bounds::Int64(0)),
        }
    }
}

/// The specs of a team joined with `form`.
pub fn specs(form: ActionForm) -> dm::ActionObservationSpecs {
    let r = ROBOTS_PER_TEAM;
    let action = match form {
        ActionForm::Discrete => (
            ACTION_UID,
            tensor::spec(
                "action",
                &[r],
                dm::DataType::Int32,
                Bounds::Int32(0, N_ACTIONS as i32 - 1),
            ),
        ),
        ActionForm::Raw => {
            let lo = (0..r).flat_map(|_| COMMAND_FIELDS.map(|f| f.1)).collect();
            let hi = (0..r).flat_map(|_| COMMAND_FIELDS.map(|f| f.2)).collect();
            (
                COMMAND_UID,
                tensor::spec(
                    "command",
                    &[r, COMMAND_FIELDS.len()],
                    dm::DataType::Float,
                    Bounds::Float(lo, hi),
                ),
            )
        }
    };
    dm::ActionObservationSpecs {
        actions: HashMap::from([action]),
        observations: ALL_OBS.iter().map(|o| (*o as u64, o.spec())).collect(),
    }
}

/// The team's order from a Step's actions: every robot stops when none is sent.
pub fn order(
    form: ActionForm,
    actions: &HashMap<u64, dm::Tensor>,
) -> Result<TeamAction, ServerError> {
    let uid = match form {
        ActionForm::Discrete => ACTION_UID,
        ActionForm::Raw => COMMAND_UID,
    };
    if let Some(bad) = actions.keys().find(|k| **k != uid) {
        return Err(ServerError::InvalidArgument(format!(
            "action UID {bad} is not in this connection's action spec (UID {uid})"
        )));
    }
    let r = ROBOTS_PER_TEAM;
    let Some(t) = actions.get(&uid) else {
        return Ok(TeamAction::Discrete(vec![STOP_ACTION; r]));
    };
    match form {
        ActionForm::Discrete => {
            let ids = tensor::int32_elements("action", t, &[r])?;
            if let Some((slot, id)) = ids
                .iter()
                .enumerate()
                .find(|(_, id)| **id < 0 || **id >= N_ACTIONS as i32)
            {
                return Err(ServerError::InvalidArgument(format!(
                    "action [{slot}]: {id} is outside 0..={}",
                    N_ACTIONS - 1
                )));
            }
            Ok(TeamAction::Discrete(
                ids.iter().map(|i| *i as u32).collect(),
            ))
        }
        ActionForm::Raw => {
            let k = COMMAND_FIELDS.len();
            let v = tensor::float_elements("command", t, &[r, k])?;
            for (i, x) in v.iter().enumerate() {
                let (name, lo, hi) = COMMAND_FIELDS[i % k];
                if !(lo..=hi).contains(x) {
                    return Err(ServerError::InvalidArgument(format!(
                        "command [{}, {}] ({name}): {x} is outside {lo}..={hi}",
                        i / k,
                        i % k
                    )));
                }
            }
            Ok(TeamAction::Raw(
                v.chunks(k)
                    .map(|c| Command {
                        left: c[0],
                        right: c[1],
                        kick_speed: c[2],
                        kick_angle: c[3],
                        jump: c[4],
                        dribble: c[5] > 0.5,
                    })
                    .collect(),
            ))
        }
    }
}

/// The requested observations, refused whole when one UID is unknown (duplicates answer once).
pub fn requested(uids: &[u64]) -> Result<Vec<u64>, ServerError> {
    let mut out: Vec<u64> = Vec::with_capacity(uids.len());
    for uid in uids {
        if Obs::from_uid(*uid).is_none() {
            return Err(ServerError::InvalidArgument(format!(
                "observation UID {uid} is not in the observation spec (UIDs 1..={})",
                ALL_OBS.len()
            )));
        }
        if !out.contains(uid) {
            out.push(*uid);
        }
    }
    Ok(out)
}

/// What one team sees of its world: after a decision, or outside one (a sequence's first step).
pub struct View<'a> {
    pub team: &'a TeamStep,
    pub frame: u32,
    pub game_over: bool,
    pub late: u64,
}

/// The tensors of `uids` (already checked by [`requested`]).
pub fn observations(uids: &[u64], v: &View) -> HashMap<u64, dm::Tensor> {
    let t = v.team;
    uids.iter()
        .filter_map(|uid| {
            let o = Obs::from_uid(*uid)?;
            let r = ROBOTS_PER_TEAM;
            let tensor = match o {
                Obs::Observation => tensor::floats(
                    t.obs.iter().flat_map(|o| o.iter().copied()).collect(),
                    &[r, OBS_DIM],
                ),
                Obs::GlobalState => tensor::floats(t.state.to_vec(), &[STATE_DIM]),
                Obs::Reward => tensor::floats(vec![t.rewards.total], &[]),
                Obs::RewardRobot => tensor::floats(t.rewards.robot.to_vec(), &[r]),
                Obs::RewardRole => tensor::floats(t.rewards.role.to_vec(), &[N_ROLES]),
                Obs::RewardTeam => tensor::floats(vec![t.rewards.team], &[]),
                Obs::Active => tensor::bools(t.active.to_vec(), &[r]),
                Obs::ResetReason => {
                    tensor::int32s(vec![pb::ResetReason::from(t.reason) as i32], &[])
                }
                Obs::Score => tensor::int64s(t.score.map(i64::from).to_vec(), &[2]),
                Obs::Frame => tensor::int64s(vec![v.frame as i64], &[]),
                Obs::GameOver => tensor::bools(vec![v.game_over], &[]),
                Obs::LateDecisions => tensor::int64s(vec![v.late as i64], &[]),
            };
            Some((*uid, tensor))
        })
        .collect()
}
