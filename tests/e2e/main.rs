//! End-to-end tests: a real server on 127.0.0.1:0, clients over gRPC, the trainer.

mod dm_env_rpc;
mod eval;
mod fmu;
mod server;
mod support;
mod trainer;
