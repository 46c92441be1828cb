//! The networks: the recurrent Q network (`qnet`, by hand over [`linalg`], from `dense` layers
//! and the `gru` cell, trained with `adam`), the role agents, and the mixers (QMIX's
//! hypernetwork in candle, and its flat hand-written twin); their sizes (`net_config`).

pub mod adam;
pub mod agents;
pub mod dense;
pub mod flat_mixer;
pub mod gru;
pub mod linalg;
pub mod mixer;
pub mod net_config;
pub mod qnet;

pub use net_config::NetConfig;
