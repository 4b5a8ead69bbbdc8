//! Errors of the simulation and the trial controller.

use crate::constraints::ConstraintError;
use thiserror::Error;

/// Errors of the simulation or the controller.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// Constraint rows or kinematics failed.
    #[error(transparent)]
    Constraints(#[from] ConstraintError),
    /// The plant's state left the model's domain (out of reach, singular, non-finite).
    #[error("plant fault at t = {t:.4} s: {what}")]
    Fault { t: f64, what: String },
    /// A message could not be built or read.
    #[error("message error: {0}")]
    Message(String),
}
