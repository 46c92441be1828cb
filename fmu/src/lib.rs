//! FMI 3.0 Co-Simulation FMUs (docs/fmi.md): a small FMI layer (`fmi3`), the soccer world as a
//! model (`soccer`), a bouncing ball (`ball`), and `export_fmu!`, which the two `cdylib`
//! crates under `fmu/cdylib/` invoke to become `soccer.fmu`'s and `bouncing_ball.fmu`'s
//! libraries. Unsafe code is allowed only in `fmi3::export` and the macro's output.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod ball;
pub mod fmi3;
pub mod soccer;

pub use ball::BouncingBall;
pub use soccer::SoccerModel;
