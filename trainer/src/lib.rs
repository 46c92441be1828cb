//! The MARL trainer: hand-written recurrent agent networks, value-decomposition learners
//! (VDN, QMIX, TSHCT) and COMA, the environment back-ends, replay, self-play, checkpoints.
//!
//! # What other crates use
//!
//! The items re-exported on this page are the trainer's public surface: what the `trainer`
//! binary, `eval` and the end-to-end tests use. Another crate imports them from here
//! (`use trainer::{Run, TrainConfig}`), never through the modules below, which are the
//! trainer's inside: public, but hidden from the documentation, only so that the trainer's own
//! benchmarks, examples and integration tests can reach the learners and kernels they measure.
//!
//! - [`config`]: the run configuration and its presets;
//! - [`error`]: the one error type of the library's API;
//! - `nets`: the agent networks, the mixers and the matrix kernels under them;
//! - `learners`: replay, batches, target networks and the learners (VDN, QMIX, TSHCT, COMA);
//! - `running`: the run loop, the environment back-ends, evaluation games and plots;
//! - `store`: checkpoints and policy snapshots on disk;
//! - `tensor_dict`: named tensors, what the learners save into and the store writes.

pub mod config;
pub mod error;
#[doc(hidden)]
pub mod learners;
#[doc(hidden)]
pub mod nets;
#[doc(hidden)]
pub mod running;
#[doc(hidden)]
pub mod store;
#[doc(hidden)]
pub mod tensor_dict;

pub use error::{Error, IoContext, Result};

// a run: its configuration, where its games run, the run itself and what it leaves
pub use config::{Algo, OpponentSpec, TrainConfig, WarmupOpponent};
pub use running::runner::{
    bench_frames_per_s, config_of, folder_state, FinalMatch, FolderState, Games, Run, CONFIG_FILE,
    DONE_FILE,
};
pub use store::lease::{Lease, LeaseRecord, EXIT_LEASE_LOST, LEASE_FILE};

// the acting networks: their kinds and sizes, loading them from a checkpoint, acting greedily
pub use learners::agents_from;
pub use nets::agents::{argmax, Actor, AgentSet};
pub use nets::qnet::AgentKind;
pub use nets::NetConfig;

// games between policies in process, and what they measure
pub use running::evaluate::{
    game_config, max_consecutive_rate, mean_gain, play_games, play_games_recorded,
    play_games_rewards, wilson, window_return, Intervals, Policy, RateForm, Summary,
};

// metrics files and plots
pub use running::metrics::{metric_panels, read_metrics};
pub use running::plot::{plot_panels, register_font, Series};

// soccer.v1 clients: connecting, the seats a remote opponent joins, its command
pub use running::remote::{connect_client, finish_join, spawn_join, Seat};

// what a run keeps on disk: checkpoints, policy snapshots, atomic writes
pub use store::checkpoint::{
    fnv1a, load as load_checkpoint, write_atomic, Loaded as LoadedCheckpoint,
};
pub use store::policy::{
    is_policy, list as list_policies, load as load_policy, save as save_policy,
    snapshot_dir as policy_dir, PolicyMeta,
};
