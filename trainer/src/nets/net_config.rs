//! The networks' sizes: the one setting the nets read, beside them (the run configuration
//! above holds one, `TrainConfig::net`).

use serde::{Deserialize, Serialize};

/// Network sizes (defaults: the agents of docs/trainer.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetConfig {
    pub hidden: usize,
    pub rnn: usize,
    pub head: usize,
    pub mixer_embed: usize,
    pub hyper_hidden: usize,
    pub critic_hidden: usize,
}

impl Default for NetConfig {
    fn default() -> Self {
        NetConfig {
            hidden: 256,
            rnn: 128,
            head: 128,
            mixer_embed: 32,
            hyper_hidden: 32,
            critic_hidden: 128,
        }
    }
}
