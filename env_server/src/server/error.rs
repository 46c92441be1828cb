//! The server's error type and its one conversion into a gRPC status.

use soccer_proto::convert::ConvertError;
use soccer_world::{ActionError, WorldError};

/// What went wrong with a request; each maps to the gRPC code a client can act on.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error("{0}")]
    InvalidArgument(String),
    #[error("{0}")]
    NotFound(String),
    #[error("{0}")]
    PermissionDenied(String),
    #[error("{0}")]
    FailedPrecondition(String),
    #[error("{0}")]
    ResourceExhausted(String),
    #[error("{0}")]
    Internal(String),
    #[error("{0}")]
    Unimplemented(String),
}

/// Why the server could not start or stopped serving (what `serve` and the snapshot key's
/// loading return; a request's errors are [`ServerError`]s).
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The snapshot key file is unreadable or too short.
    #[error("the snapshot key {path}: {reason}")]
    SnapshotKey {
        path: std::path::PathBuf,
        reason: String,
    },
    /// An FMU named with --fmu could not be loaded (docs/fmi.md).
    #[error("{0}")]
    Fmu(String),
    /// The reflection service could not be built.
    #[error("server reflection: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
    /// The transport failed (binding, accepting).
    #[error("serving: {0}")]
    Transport(#[from] tonic::transport::Error),
}

impl From<ServerError> for tonic::Status {
    fn from(e: ServerError) -> tonic::Status {
        use tonic::Status;
        match e {
            ServerError::InvalidArgument(m) => Status::invalid_argument(m),
            ServerError::NotFound(m) => Status::not_found(m),
            ServerError::PermissionDenied(m) => Status::permission_denied(m),
            ServerError::FailedPrecondition(m) => Status::failed_precondition(m),
            ServerError::ResourceExhausted(m) => Status::resource_exhausted(m),
            ServerError::Internal(m) => Status::internal(m),
            ServerError::Unimplemented(m) => Status::unimplemented(m),
        }
    }
}

/// A message the world cannot take (a number no enum value has, an empty order).
impl From<ConvertError> for ServerError {
    fn from(e: ConvertError) -> ServerError {
        ServerError::InvalidArgument(e.to_string())
    }
}

impl From<ActionError> for ServerError {
    fn from(e: ActionError) -> ServerError {
        ServerError::InvalidArgument(e.to_string())
    }
}

impl From<WorldError> for ServerError {
    fn from(e: WorldError) -> ServerError {
        match e {
            WorldError::GameOver { .. } => ServerError::FailedPrecondition(e.to_string()),
            WorldError::Snapshot(_) | WorldError::Config(_) => {
                ServerError::InvalidArgument(e.to_string())
            }
            WorldError::Broken(_) => ServerError::Internal(e.to_string()),
        }
    }
}
