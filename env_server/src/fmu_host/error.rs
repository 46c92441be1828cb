//! What can go wrong loading or running an FMU (the server turns it into a status in
//! `server::dm_env_rpc::fmu_world`).

/// What went wrong loading or running an FMU.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FmuHostError {
    /// The FMU (archive, description or library) cannot be served.
    #[error("{0}")]
    Malformed(String),
    /// The FMU refused a call (its own message follows).
    #[error("{0}")]
    Refused(String),
    /// A file could not be read or written.
    #[error("{0}")]
    Io(String),
    /// A request the FMU world cannot take (unknown name, wrong value).
    #[error("{0}")]
    Invalid(String),
}
