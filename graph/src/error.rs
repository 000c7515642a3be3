//! `OpError`: why a node failed, as operators and the node context report it (its own
//! module, below both `operator` and `context`, so neither imports the other for it).

use std::path::PathBuf;

/// Why a node failed.
#[derive(Debug, thiserror::Error)]
pub enum OpError {
    /// The operator could not do its work.
    #[error("{message}")]
    Failed {
        /// What went wrong.
        message: String,
        /// What the user can do about it.
        help: Option<String>,
    },
    /// A file could not be read or written.
    #[error("cannot {action} `{}`: {source}", path.display())]
    Io {
        /// `read`, `write`, `create` …
        action: &'static str,
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The run was cancelled because another node failed.
    #[error("cancelled because another node failed")]
    Cancelled,
}

impl OpError {
    /// A failure with a message.
    pub fn failed(message: impl Into<String>) -> Self {
        OpError::Failed { message: message.into(), help: None }
    }

    /// A failure with a message and a hint.
    pub fn with_help(message: impl Into<String>, help: impl Into<String>) -> Self {
        OpError::Failed { message: message.into(), help: Some(help.into()) }
    }

    /// An I/O failure on `path`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        OpError::Io { action, path: path.into(), source }
    }

    /// The hint, if any.
    pub fn help(&self) -> Option<&str> {
        match self {
            OpError::Failed { help, .. } => help.as_deref(),
            _ => None,
        }
    }
}
