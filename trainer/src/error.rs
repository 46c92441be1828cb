//! The trainer library's errors: one type with a variant per kind of failure, so that a caller
//! can tell a torn checkpoint from a lost server (binaries wrap it in `anyhow`).

use std::path::{Path, PathBuf};

use crate::config::ConfigError;

/// What went wrong in the trainer library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file or directory.
    #[error("{what} {path}: {source}")]
    Io {
        what: String,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A checkpoint refused: torn, corrupt, of another algorithm or another shape.
    #[error("checkpoint {path} refused: {reason}")]
    Checkpoint { path: PathBuf, reason: String },
    /// A policy snapshot refused.
    #[error("policy {path} refused: {reason}")]
    Policy { path: PathBuf, reason: String },
    /// Saved weights that lack a tensor or hold one of the wrong shape.
    #[error("{0}")]
    Tensors(String),
    /// A run configuration that is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A world configuration the world refuses.
    #[error(transparent)]
    WorldConfig(#[from] soccer_world::ConfigError),
    /// Settings that cannot go together (e.g. a remote opponent without a server).
    #[error("{0}")]
    Unsupported(String),
    /// Connecting to a soccer.v1 server failed.
    #[error("connecting to {url}: {source}")]
    Connect {
        url: String,
        #[source]
        source: tonic::transport::Error,
    },
    /// A soccer.v1 call was refused, or the server went away.
    #[error("server: {}", .0.message())]
    Rpc(#[from] tonic::Status),
    /// A named soccer.v1 call was refused.
    #[error("{call}: {}", .status.message())]
    Refused {
        call: String,
        #[source]
        status: tonic::Status,
    },
    /// A server answer this trainer cannot use.
    #[error("server answered: {0}")]
    Protocol(#[from] soccer_proto::convert::ConvertError),
    /// The in-process world refused a step or a reset.
    #[error(transparent)]
    World(#[from] soccer_world::WorldError),
    /// A tensor operation of the mixer or critic (candle).
    #[error("tensor operation: {0}")]
    Candle(#[from] candle_core::Error),
    /// A plot that could not be drawn.
    #[error("plot {path}: {reason}")]
    Plot { path: PathBuf, reason: String },
    /// Saved state, a metrics line or a snapshot that does not decode or encode.
    #[error("{what}: {reason}")]
    Corrupt { what: String, reason: String },
    /// A thread of the run panicked.
    #[error("{0} panicked")]
    Panicked(&'static str),
    /// Another attempt took this run folder's lease: this one stops without writing
    /// (`store::lease`, docs/cluster.md "Fencing").
    #[error("run folder lease {path} lost: this attempt ({attempt}) held epoch {epoch}, the folder's lease is now {now}; a newer attempt owns the run, this one stops without writing")]
    LeaseLost {
        path: PathBuf,
        epoch: u64,
        attempt: String,
        now: String,
    },
}

/// The trainer library's results.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A checkpoint at `path` refused for `reason`.
    pub(crate) fn checkpoint(path: &Path, reason: impl std::fmt::Display) -> Error {
        Error::Checkpoint {
            path: path.to_path_buf(),
            reason: reason.to_string(),
        }
    }

    /// A policy snapshot at `path` refused for `reason`.
    pub(crate) fn policy(path: &Path, reason: impl std::fmt::Display) -> Error {
        Error::Policy {
            path: path.to_path_buf(),
            reason: reason.to_string(),
        }
    }

    /// Bytes or text that do not decode as `what`.
    pub(crate) fn corrupt(what: impl Into<String>, reason: impl std::fmt::Display) -> Error {
        Error::Corrupt {
            what: what.into(),
            reason: reason.to_string(),
        }
    }
}

/// `.io("creating", path)` on an I/O result: the error names the action and the path (the
/// evaluator uses it too).
pub trait IoContext<T> {
    fn io(self, what: impl Into<String>, path: impl AsRef<Path>) -> Result<T>;
}

impl<T> IoContext<T> for std::io::Result<T> {
    fn io(self, what: impl Into<String>, path: impl AsRef<Path>) -> Result<T> {
        self.map_err(|source| Error::Io {
            what: what.into(),
            path: path.as_ref().to_path_buf(),
            source,
        })
    }
}

impl From<bincode::Error> for Error {
    fn from(e: bincode::Error) -> Error {
        Error::corrupt("binary state", e)
    }
}

impl From<serde_json::Error> for Error {
    fn from(e: serde_json::Error) -> Error {
        Error::corrupt("JSON", e)
    }
}
