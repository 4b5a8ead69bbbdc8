//! Torque rows of a square actuation (`m = n`): `tau = B^-1 (c u + d x + e)` inside the box
//! `tau_min <= tau <= tau_max`, two rows per actuator, `+-(B^-1 c)_i u + +-(B^-1 d)_i x <=
//! tau_max_i - (B^-1 e)_i` (and the lower bound's). For a serial arm `B = I`.

use super::error::ConstraintError;
use super::rows::Rows;
use crate::model::{MAX_DOF, PathCoeffs};
use nalgebra::SMatrix;

/// The torque box of a square actuation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueBox {
    /// `B = I` (a serial arm: the torques are the generalized forces).
    pub identity: bool,
}

/// `B` padded to `MAX_DOF` with the identity (so that the fixed-size LU applies).
pub(super) fn padded_square(c: &PathCoeffs) -> SMatrix<f64, MAX_DOF, MAX_DOF> {
    let n = c.n;
    SMatrix::<f64, MAX_DOF, MAX_DOF>::from_fn(|i, j| {
        if i < n && j < n {
            c.b[i][j]
        } else if i == j {
            1.0
        } else {
            0.0
        }
    })
}

impl TorqueBox {
    /// The rows at `s` (coefficients `c` of equation (7) there) into `rows`.
    pub fn rows(
        &self,
        c: &PathCoeffs,
        (tau_min, tau_max): (&[f64; MAX_DOF], &[f64; MAX_DOF]),
        s: f64,
        rows: &mut Rows,
    ) -> Result<(), ConstraintError> {
        let (n, m) = (c.n, c.m);
        // tau = B^-1 (c u + d x + e): transform c, d, e by B^-1 (identity for serial arms).
        let (mut ci, mut di, mut ei) = ([0.0; MAX_DOF], [0.0; MAX_DOF], [0.0; MAX_DOF]);
        if self.identity {
            ci[..n].copy_from_slice(&c.c[..n]);
            di[..n].copy_from_slice(&c.d[..n]);
            ei[..n].copy_from_slice(&c.e[..n]);
        } else {
            let lu = padded_square(c).lu();
            let v = |src: &[f64; MAX_DOF]| {
                nalgebra::SVector::<f64, MAX_DOF>::from_fn(|i, _| if i < n { src[i] } else { 0.0 })
            };
            for (src, dst) in [(&c.c, &mut ci), (&c.d, &mut di), (&c.e, &mut ei)] {
                let sol = lu
                    .solve(&v(src))
                    .ok_or(ConstraintError::SingularInput { s })?;
                dst[..n].copy_from_slice(&sol.as_slice()[..n]);
            }
        }
        // At most 2 m <= 16 rows: always within a `Rows`' capacity.
        for i in 0..m {
            rows.push(ci[i], di[i], tau_max[i] - ei[i]);
            rows.push(-ci[i], -di[i], ei[i] - tau_min[i]);
        }
        Ok(())
    }
}
