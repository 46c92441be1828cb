//! Robot soccer environment: the rapier3d 5 vs 5 world (`world`) and, in the binary, the
//! soccer.v1 gRPC server around it.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod server;
pub mod world;

pub use world::*;
