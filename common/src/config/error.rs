//! Configuration errors: each names the key and what was wrong.

use crate::model::UrdfLoadError;
use crate::path::PathError;
use thiserror::Error;

/// Configuration errors: each names the key and what was wrong.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    /// TOML syntax or schema error (unknown key, wrong type).
    #[error("invalid config {path}: {message}")]
    Parse { path: String, message: String },
    /// A value is out of range.
    #[error("config key `{key}` = {value} is out of range: {expected}")]
    Range {
        key: String,
        value: String,
        expected: String,
    },
    /// A robot table that describes no robot (the key within it, and what was wrong).
    #[error("config key `{key}`: {detail}")]
    Robot { key: String, detail: String },
    /// Unknown scenario.
    #[error("unknown scenario `{name}`; the config has: {known}")]
    UnknownScenario { name: String, known: String },
    /// The robot cannot follow a scenario's path (out of reach or through a singular pose).
    #[error(
        "config key `{key}`: the robot cannot follow this path: {detail} (every pose on the \
         path must be reachable and away from singular ones)"
    )]
    Unfollowable { key: String, detail: String },
    /// A URDF robot's file is missing or is not a URDF this project accepts (the error
    /// names the link or joint).
    #[error("config key `{key}`: URDF file {file}: {error}")]
    Urdf {
        key: String,
        file: String,
        /// Boxed: the loader's error is large, and every config call returns this enum. (Not
        /// a `source`: the message already holds it, and an error chain would print it twice.)
        error: Box<UrdfLoadError>,
    },
    /// A path could not be built.
    #[error("scenario `{scenario}` path: {error}")]
    Path { scenario: String, error: PathError },
}
