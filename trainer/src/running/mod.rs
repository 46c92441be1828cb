//! Running a training job: the run loop, the environment back-ends (in process or a
//! `soccer.v1` server), evaluation games and the metric plots.

pub mod acting;
pub mod backend;
pub mod evaluate;
pub mod metrics;
pub mod opponents;
pub mod plot;
pub mod remote;
pub mod runner;
pub mod state;
