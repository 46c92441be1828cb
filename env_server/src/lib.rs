//! The soccer.v1 gRPC server around the soccer world (the `soccer_world` crate).

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod fmu_host;
pub mod server;
