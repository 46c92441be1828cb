//! The MARL trainer: hand-written recurrent agent networks, value-decomposition learners
//! (VDN, QMIX, TSHCT) and COMA, the environment back-ends, replay, self-play, checkpoints.

pub mod agent_net;
pub mod linalg;
