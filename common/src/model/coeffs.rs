//! The coefficients of the paper's equation (7), `c(s) sddot + d(s) sdot^2 + e(s) = B(s) tau`,
//! at one `s`, with the joint drives' viscous friction `v(s) sdot` beside it and the band of
//! static friction at joints that rest along the path; the generalized coordinates along a
//! path; the joint-space matrix type: fixed-size arrays, no heap.

use nalgebra::SMatrix;

/// Largest number of equations `n` and of actuators `m`.
pub const MAX_DOF: usize = 8;

/// A joint-space matrix, [`MAX_DOF`] square; the first `n` rows and columns are used.
pub type MassMatrix = SMatrix<f64, MAX_DOF, MAX_DOF>;

/// The coefficients of equation (7) at one `s`. With joint drives
/// ([`crate::model::Drives`]) the torque of joint `i` along the path is
/// `c_i sddot + d_i sdot^2 + e_i + v_i sdot` (armature in `c` and `d`, Coulomb friction in `e`
/// where the joint moves along the path), and at a joint that rests there (`q_i' = 0`) any
/// torque within `band_i` of that (static friction may act either way).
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
    /// Viscous friction along the path, N m per unit `sdot`: `fv_i q_i'(s)` (zero without
    /// it; only where `B = I`).
    pub v: [f64; MAX_DOF],
    /// Static friction band, N m: `fc_i` at a joint with Coulomb friction that rests along
    /// the path (`q_i'(s) = 0`, where the friction may act either way), else zero.
    pub band: [f64; MAX_DOF],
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
            v: [0.0; MAX_DOF],
            band: [0.0; MAX_DOF],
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
