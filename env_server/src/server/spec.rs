//! The spec a client builds its spaces from (GetSpec). The soccer.v1 <-> world mappings are
//! `soccer_proto::convert`'s.

use soccer_proto::v1 as pb;

use soccer_world::action::{ACTION_NAMES, ACTION_TABLE};
use soccer_world::observation::{observation_layout, state_layout, FieldSpec};
use soccer_world::{N_ACTIONS, OBS_DIM, ROBOTS_PER_TEAM, STATE_DIM};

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
