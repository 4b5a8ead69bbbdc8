//! Rows of the joints' velocity and acceleration limits (models whose generalized coordinates
//! are the joints), with `qd_i = q_i'(s) sdot` and `qdd_i = q_i'(s) sddot + q_i''(s) sdot^2`:
//! - [`JointVelocity`]: `|qd_i| <= v_i` is one row on `x = sdot^2` alone, `0 u + q_i'^2 x <=
//!   v_i^2`, stored divided by `q_i'^2` (`b = 1`, `g = v_i^2 / q_i'^2`; no row where
//!   `q_i' = 0`): where this row is the MVC, `x_hi = g` exactly and `g - x_hi` is 0, not a
//!   rounding error below it (which would read as an empty `sddot` interval on the MVC);
//! - [`JointAcceleration`]: `|qdd_i| <= a_i` is two rows, `+-(q_i' u + q_i'' x) <= a_i`.
//!
//! Per joint, the velocity row comes before the acceleration rows (the order every solver
//! has always seen them in).

use super::rows::Rows;
use crate::model::{GenPoint, MAX_DOF};

/// Joint velocity limits, rad/s (m/s); `None`: no row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointVelocity(pub [Option<f64>; MAX_DOF]);

/// Joint acceleration limits, rad/s^2 (m/s^2); `None`: no rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAcceleration(pub [Option<f64>; MAX_DOF]);

impl JointVelocity {
    /// Joint `i`'s row at the point `gp` (its `q'` and `q''`) into `rows`.
    pub fn rows(&self, gp: &GenPoint, i: usize, rows: &mut Rows) {
        if let Some(v) = self.0[i] {
            let dq = gp.dg[i];
            let cap = v * v / (dq * dq);
            if cap.is_finite() {
                rows.push(0.0, 1.0, cap);
            }
        }
    }
}

impl JointAcceleration {
    /// Joint `i`'s rows at the point `gp` into `rows`.
    pub fn rows(&self, gp: &GenPoint, i: usize, rows: &mut Rows) {
        if let Some(a) = self.0[i] {
            let (dq, ddq) = (gp.dg[i], gp.ddg[i]);
            rows.push(dq, ddq, a);
            rows.push(-dq, -ddq, a);
        }
    }
}
