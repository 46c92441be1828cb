//! What a model provides to the FMI 3.0 layer: its description, its variables and how it
//! starts, steps, saves and restores. The layer (`Instance`) does the FMI state machine and
//! checks every value against the variables' declarations, so a model sees only valid values.

use super::variable::{Store, VarSpec};

/// A model's fixed facts, written into modelDescription.xml.
#[derive(Debug, Clone)]
pub struct ModelInfo {
    pub model_name: &'static str,
    /// The shared library's stem in `binaries/<platform>/` (FMI's `modelIdentifier`).
    pub identifier: &'static str,
    /// FMI's `instantiationToken`: `fmi3InstantiateCoSimulation` refuses any other.
    pub token: &'static str,
    pub description: &'static str,
    /// The communication step of `DefaultExperiment` (the model may accept others, e.g.
    /// multiples of it).
    pub step_size: f64,
    pub stop_time: f64,
}

/// A refusal, with a message that names what was wrong and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FmuError {
    /// A call the FMI state machine does not allow now.
    #[error("{0}")]
    State(String),
    /// A value out of range, NaN, of the wrong type or size, or naming no variable.
    #[error("{0}")]
    Value(String),
    /// A step the model cannot take.
    #[error("{0}")]
    Step(String),
    /// An FMU state that is not this model's, or damaged.
    #[error("{0}")]
    Snapshot(String),
}

/// How a step ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepEnd {
    /// Time advanced (the step size unless the model ended early).
    pub advanced: f64,
    /// The model ended (game over): the master should stop.
    pub terminate: bool,
    /// The step ended before `h` (FMI's `earlyReturn`).
    pub early: bool,
}

/// A model the FMI 3.0 Co-Simulation layer can serve.
pub trait Model: Sized + Send + 'static {
    fn info() -> ModelInfo;
    /// Every variable; a variable's value reference is its index here.
    fn variables() -> Vec<VarSpec>;
    /// Builds the model from the parameters in `store` (at `fmi3ExitInitializationMode`) and
    /// writes its first outputs there.
    fn start(store: &mut Store) -> Result<Self, FmuError>;
    /// Advances `h` seconds from `t` with the inputs in `store`, writing the outputs there.
    fn do_step(&mut self, store: &mut Store, t: f64, h: f64) -> Result<StepEnd, FmuError>;
    /// The model's state as bytes (the layer adds the variables, the time and a digest).
    fn save(&self) -> Vec<u8>;
    /// The model saved by `save`, with the variables saved beside it.
    fn load(bytes: &[u8], store: &Store) -> Result<Self, FmuError>;
}
