//! Torque rows of a square actuation (`m = n`): `tau = B^-1 (c u + d x + e)` inside the box
//! `tau_min <= tau <= tau_max`, two rows per actuator, `+-(B^-1 c)_i u + +-(B^-1 d)_i x <=
//! tau_max_i - (B^-1 e)_i` (and the lower bound's). For a serial arm `B = I`.
//!
//! With joint drives (`B = I`): a joint's static friction band (`band_i`, at a joint that
//! rests along the path) tightens both of its rows by `band_i`, so that they hold whichever
//! way the friction acts; its viscous term `v_i sdot` makes each of its rows one with
//! `+-v_i sqrt(x)`, whose rows [`super::viscous`] writes (exact at the speed given, or left
//! out where none is given: only for an estimate of the maximum velocity curve).

use super::error::ConstraintError;
use super::rows::Rows;
use super::viscous;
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
    /// The rows at `s` (coefficients `c` of equation (7) there) into `rows`; the viscous
    /// terms' rows exact at `sdot = viscous_at` (`None`: the viscous terms left out).
    pub fn rows(
        &self,
        c: &PathCoeffs,
        (tau_min, tau_max): (&[f64; MAX_DOF], &[f64; MAX_DOF]),
        s: f64,
        viscous_at: Option<f64>,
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
        // At most 2 m <= 16 rows, or 4 m with viscous friction: always within a `Rows`'
        // capacity beside the joint limits' 3 m.
        for i in 0..m {
            let (band, v) = if self.identity {
                (c.band[i], c.v[i])
            } else {
                (0.0, 0.0)
            };
            let (hi, lo) = if band != 0.0 {
                (tau_max[i] - ei[i] - band, ei[i] - band - tau_min[i])
            } else {
                (tau_max[i] - ei[i], ei[i] - tau_min[i])
            };
            match viscous_at {
                Some(y0) if v != 0.0 => {
                    viscous::push_rows(rows, (ci[i], di[i], hi), v, y0);
                    viscous::push_rows(rows, (-ci[i], -di[i], lo), -v, y0);
                }
                _ => {
                    rows.push(ci[i], di[i], hi);
                    rows.push(-ci[i], -di[i], lo);
                }
            }
        }
        Ok(())
    }
}
