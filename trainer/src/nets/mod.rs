//! The networks: the recurrent agent networks (by hand over [`linalg`]), the role agents, and
//! the mixers (QMIX's hypernetwork in candle, and its flat hand-written twin).

pub mod agent_net;
pub mod agents;
pub mod flat_mixer;
pub mod linalg;
pub mod mixer;
