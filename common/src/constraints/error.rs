//! Errors of the constraint layer: each names the `s`, the actuator or the solver status.

use crate::model::KinematicsError;
use thiserror::Error;

/// Errors building or evaluating constraints.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConstraintError {
    /// Kinematics failed along the path.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// The actuation is neither square nor a 3-dimensional zonotope.
    #[error(
        "unsupported actuation: n = {n} equations, m = {m} actuators (need n = m, or n = 3 < m)"
    )]
    Unsupported { n: usize, m: usize },
    /// A square `B` is singular at `s`.
    #[error("input matrix B is singular at s = {s}")]
    SingularInput { s: f64 },
    /// The generators of the zonotope do not span the space at `s`.
    #[error("torque zonotope is degenerate at s = {s}: the columns of B do not span 3 dimensions")]
    DegenerateZonotope { s: f64 },
    /// The torque limits are inverted or not finite.
    #[error("torque limits of actuator {index} are invalid: min {min} > max {max} or not finite")]
    BadLimits { index: usize, min: f64, max: f64 },
    /// A joint velocity or acceleration limit is not finite and positive.
    #[error("joint {index}'s {what} limit {value} is invalid: it must be finite and > 0")]
    BadJointLimit {
        what: &'static str,
        index: usize,
        value: f64,
    },
    /// A non-finite number reached the torque allocation (`what`: `B`, `w` or the solution).
    #[error("non-finite {what} in the torque allocation at s = {s}")]
    NonFinite { s: f64, what: &'static str },
    /// The torque QP failed.
    #[error("torque QP failed at s = {s}: {status}")]
    Qp { s: f64, status: String },
}
