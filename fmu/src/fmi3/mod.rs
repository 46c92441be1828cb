//! A small FMI 3.0 Co-Simulation layer: a `Model` declares its variables and steps; the layer
//! runs the state machine, checks every value, seals FMU states, writes modelDescription.xml,
//! bundles the .fmu and (through `export_fmu!`) exports the C entry points.

pub mod bundle;
pub mod description;
pub mod export;
pub mod instance;
mod macros;
pub mod model;
pub mod types;
pub mod variable;

pub use bundle::{bundle, PLATFORM};
pub use description::{description, model_description, variables_markdown};
pub use instance::{FmuState, Instance, Logger, Mode, Values, ValuesMut};
pub use model::{FmuError, Model, ModelInfo, StepEnd};
pub use variable::{Buf, Causality, Store, VarSpec, VarType, Variability};
