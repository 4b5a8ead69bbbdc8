//! Errors of the learning laws.

use super::sequence::SequenceError;
use thiserror::Error;

/// Invalid learning parameters.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LawError {
    /// A parameter is outside its range.
    #[error("learning parameter `{name}` = {value} is outside {range}")]
    Param {
        name: &'static str,
        value: f64,
        range: &'static str,
    },
    /// Sequence error.
    #[error(transparent)]
    Sequence(#[from] SequenceError),
    /// The reference profile has no usable structure.
    #[error("reference profile cannot seed a sequence: {0}")]
    Seed(String),
}
