//! The soccer world as an FMI 3.0 Co-Simulation model (docs/fmi.md).

pub mod model;
pub mod variables;

pub use model::{builtin_rng, AwaySide, Control, SoccerModel, SoccerParams};
pub use variables::{variables, Var};
