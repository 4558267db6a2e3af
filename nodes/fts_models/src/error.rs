//! Errors of model loading: each names the file, the field and the offending value.

use std::path::PathBuf;

/// Everything that can go wrong while loading or deriving an object model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A file or directory could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The YAML is malformed, has an unknown field, a missing field or a value of the wrong type
    /// (the message from the YAML parser names field, line and column).
    #[error("{path}: {message}")]
    Yaml {
        /// The model file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A field parsed but its value is not acceptable (NaN, negative size, degenerate polygon, ...).
    #[error("{path}: field `{field}` = {value}: {reason}")]
    InvalidValue {
        /// The model file.
        path: PathBuf,
        /// Dotted path of the field, e.g. `parts[2].box.size`.
        field: String,
        /// The value as written (or as parsed).
        value: String,
        /// What is wrong and what is allowed.
        reason: String,
    },
    /// A mesh file referenced by a `mesh` part could not be loaded.
    #[error("{path}: field `{field}`: mesh file {mesh}: {message}")]
    Mesh {
        /// The model file.
        path: PathBuf,
        /// Dotted path of the field.
        field: String,
        /// The mesh file as resolved.
        mesh: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Two model files in one library declare the same `id`.
    #[error("model id `{id}` is declared twice: in {first} and in {second}")]
    DuplicateId {
        /// The repeated id.
        id: String,
        /// The first file.
        first: PathBuf,
        /// The second file.
        second: PathBuf,
    },
    /// A model yields more faces than a 16-bit label image can number.
    #[error("{path}: the model yields {count} faces; at most 65535 can be labelled")]
    TooManyFaces {
        /// The model file.
        path: PathBuf,
        /// Number of faces derived.
        count: usize,
    },
    /// A model library directory contains no model file.
    #[error("{path}: no *.yaml model file in this directory")]
    EmptyLibrary {
        /// The directory.
        path: PathBuf,
    },
}
