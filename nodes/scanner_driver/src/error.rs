//! Errors of the scanner library.

use std::path::PathBuf;

/// Everything that can go wrong configuring or running the simulated scanner.
#[derive(Debug, thiserror::Error)]
pub enum ScannerError {
    /// A parameter is out of its allowed range.
    #[error("parameter `{name}` = {value}: {allowed}")]
    InvalidParameter {
        /// Parameter name as in `config/scanner_driver.yaml`.
        name: String,
        /// The offending value.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A scenario file could not be read.
    #[error("cannot read scenario {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// OS error.
        #[source]
        source: std::io::Error,
    },
    /// A scenario file is malformed or has an out-of-range value.
    #[error("scenario {path}: {message}")]
    Scenario {
        /// The file.
        path: PathBuf,
        /// What is wrong (field and value).
        message: String,
    },
    /// An object model failed to load.
    #[error(transparent)]
    Model(#[from] fts_models::ModelError),
    /// The ray-casting structure could not be built.
    #[error("model `{model}`: cannot build the ray-casting mesh: {message}")]
    Mesh {
        /// Model id.
        model: String,
        /// Parry's message.
        message: String,
    },
    /// The hardware backend failed.
    #[error("scanner backend: {0}")]
    Backend(String),
}

/// Shorthand for an [`ScannerError::InvalidParameter`].
pub(crate) fn invalid(name: &str, value: impl std::fmt::Display, allowed: &str) -> ScannerError {
    ScannerError::InvalidParameter {
        name: name.to_string(),
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}
