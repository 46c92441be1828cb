//! The MARL trainer: hand-written recurrent agent networks, value-decomposition learners
//! (VDN, QMIX, TSHCT) and COMA, the environment back-ends, replay, self-play, checkpoints.

pub mod agent_net;
pub mod agents;
pub mod backend;
pub mod batch;
pub mod checkpoint;
pub mod coma;
pub mod config;
pub mod evaluate;
pub mod flat_mixer;
pub mod learners;
pub mod linalg;
pub mod mixer;
pub mod plot;
pub mod policy;
pub mod remote;
pub mod replay;
pub mod runner;
pub mod target;
pub mod value_decomposition;
