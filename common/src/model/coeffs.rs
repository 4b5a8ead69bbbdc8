//! The coefficients of the paper's equation (7), `c(s) sddot + d(s) sdot^2 + e(s) = B(s) tau`,
//! at one `s`, and the generalized coordinates along a path: fixed-size arrays, no heap.

/// Largest number of equations `n` and of actuators `m`.
pub const MAX_DOF: usize = 8;

/// The coefficients of equation (7) at one `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathCoeffs {
    /// Number of equations.
    pub n: usize,
    /// Number of actuators.
    pub m: usize,
    /// `c(s)`.
    pub c: [f64; MAX_DOF],
    /// `d(s)`.
    pub d: [f64; MAX_DOF],
    /// `e(s)`.
    pub e: [f64; MAX_DOF],
    /// `B(s)`, row-major `n x m`.
    pub b: [[f64; MAX_DOF]; MAX_DOF],
}

impl PathCoeffs {
    /// Zeroed coefficients.
    pub fn zeros(n: usize, m: usize) -> Self {
        Self {
            n,
            m,
            c: [0.0; MAX_DOF],
            d: [0.0; MAX_DOF],
            e: [0.0; MAX_DOF],
            b: [[0.0; MAX_DOF]; MAX_DOF],
        }
    }
}

/// Generalized coordinates along the path and their `s`-derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenPoint {
    /// Dimension.
    pub n: usize,
    /// `g(s)`.
    pub g: [f64; MAX_DOF],
    /// `g'(s)`.
    pub dg: [f64; MAX_DOF],
    /// `g''(s)`.
    pub ddg: [f64; MAX_DOF],
}
