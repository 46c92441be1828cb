//! The evaluator library's errors: a variant per kind of failure (binaries wrap it in `anyhow`).

use std::path::PathBuf;

/// What went wrong in the evaluator library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The trainer library failed: a checkpoint or policy refused, a game, a plot, or reading
    /// or writing a file (`trainer::Error::Io`, with its path).
    #[error(transparent)]
    Trainer(#[from] trainer::Error),
    /// A side (SPEC) that cannot play here.
    #[error("{spec}: {reason}")]
    Spec { spec: String, reason: String },
    /// Remote sides that cannot make one match.
    #[error("{0}")]
    Remote(String),
    /// A server answer this evaluator cannot use.
    #[error("server answered: {0}")]
    Protocol(#[from] soccer_proto::convert::ConvertError),
    /// A named soccer.v1 call was refused, or the server went away.
    #[error("{call}: {}", .status.message())]
    Refused {
        call: String,
        #[source]
        status: tonic::Status,
    },
    /// A replay file that is corrupt or not a replay.
    #[error("replay{}: {reason}", .path.as_ref().map(|p| format!(" {}", p.display())).unwrap_or_default())]
    Replay {
        path: Option<PathBuf>,
        reason: String,
    },
    /// A cell, table or header that does not decode or encode.
    #[error("{what}: {reason}")]
    Corrupt { what: String, reason: String },
    /// A figure that could not be drawn.
    #[error("plot: {0}")]
    Plot(String),
}

/// The evaluator library's results.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn replay(reason: impl Into<String>) -> Error {
        Error::Replay {
            path: None,
            reason: reason.into(),
        }
    }

    pub(crate) fn refused(call: impl Into<String>) -> impl FnOnce(tonic::Status) -> Error {
        let call = call.into();
        move |status| Error::Refused { call, status }
    }
}

impl<E: std::error::Error + Send + Sync> From<plotters::drawing::DrawingAreaErrorKind<E>>
    for Error
{
    fn from(e: plotters::drawing::DrawingAreaErrorKind<E>) -> Error {
        Error::Plot(e.to_string())
    }
}

impl From<serde_json::Error> for Error {
    fn from(e: serde_json::Error) -> Error {
        Error::Corrupt {
            what: "JSON".into(),
            reason: e.to_string(),
        }
    }
}
