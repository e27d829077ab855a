//! Errors of scene loading and building.

use std::path::PathBuf;

/// A scene that cannot be read or used, with where and why.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// The file could not be read.
    #[error("cannot read scene file {path}: {source}")]
    Read {
        /// The scene file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax error, unknown field, wrong type or missing field (as reported by toml).
    #[error("{path}: {}{message}", field.as_ref().map_or(String::new(), |f| format!("field `{f}`: ")))]
    Parse {
        /// The scene file.
        path: PathBuf,
        /// The dotted field at the error, when it lies in one.
        field: Option<String>,
        /// toml's message, which names line, column and field.
        message: String,
    },
    /// A value with the right type but not a usable value.
    #[error("{path}:{line}:{column}: field `{field}` = {value}: {reason}")]
    Invalid {
        /// The scene file.
        path: PathBuf,
        /// 1-based line of the value.
        line: usize,
        /// 1-based column of the value.
        column: usize,
        /// Dotted field name, e.g. `body[0].material.density`.
        field: String,
        /// The value as written.
        value: String,
        /// What is wrong.
        reason: String,
    },
    /// The simulation refused the scene (e.g. a fixed dt above the stable limit).
    #[error("{path}: {source}")]
    Sim {
        /// The scene file.
        path: PathBuf,
        /// The simulation's error.
        source: firn_sim::SimError,
    },
}
