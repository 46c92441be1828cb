//! Crate tests of the soccer world: physics per role, one scenario per rule, mirroring,
//! determinism and snapshots, rewards, bad input. One binary (link time matters on 2 cores).

mod determinism;
mod legged;
mod mirror;
mod physics;
mod reference;
mod rules;
mod support;
