//! The MARL trainer: hand-written recurrent agent networks, value-decomposition learners
//! (VDN, QMIX, TSHCT) and COMA, the environment back-ends, replay, self-play, checkpoints.
//!
//! - [`nets`]: the agent networks, the mixers and the matrix kernels under them;
//! - [`learners`]: replay, batches, target networks and the learners (VDN, QMIX, TSHCT, COMA);
//! - [`running`]: the run loop, the environment back-ends, evaluation games and plots;
//! - [`store`]: checkpoints and policy snapshots on disk;
//! - [`tensor_dict`]: named tensors, what the learners save into and the store writes;
//! - [`config`]: the run configuration and its presets;
//! - [`error`]: the one error type of the library's API.

pub mod config;
pub mod error;
pub mod learners;
pub mod nets;
pub mod running;
pub mod store;
pub mod tensor_dict;

pub use error::{Error, Result};
