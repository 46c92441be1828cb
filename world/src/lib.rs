//! The soccer world: physics, rules, observations and rewards. Nothing here knows about
//! gRPC, tokio or candle, and the crate's dependencies say so.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod action;
pub mod batch;
pub mod config;
pub mod env;
pub mod field;
pub mod ids;
pub mod jointed;
pub mod legged;
pub mod observation;
pub mod referee;
pub mod reference;
pub mod reward;
pub mod robot;
pub mod scripted;
pub mod testing;
#[allow(clippy::module_inception)]
pub mod world;

pub use action::{world_commands, ActionError, Command, TeamAction, N_ACTIONS, STOP_ACTION};
pub use batch::EnvBatch;
pub use config::{
    ConfigError, KickoffGoalRule, RewardConfig, RobotModel, RobotVersion, RuleSwitches,
    TimingConfig, WorldConfig,
};
pub use env::{derive_seed, EnvStep, RecordedFrame, SoccerEnv, TeamStep};
pub use ids::{RobotId, Role, TeamId, N_ROBOTS, N_ROLES, ROBOTS_PER_TEAM};
pub use observation::{OBS_DIM, STATE_DIM};
pub use referee::{Call, ResetReason};
pub use reference::{reference_action, reference_actions};
pub use reward::Rewards;
pub use scripted::BuiltIn;
pub use world::field_state::{BodyState, FieldState};
pub use world::{panic_text, World, WorldError};
