//! The plant's safe stop: brake to rest within the torque limits.
//!
//! The brake asks for the generalized acceleration `gdd = -k gd` (velocity decays with rate
//! `k`) while holding the robot against gravity: the generalized force
//! `w = M(g) gdd + C(g, gd) gd + G(g)` (the plant's own inverse dynamics: a drive's safe stop
//! knows its robot). The actuator torques realizing it are the limit-weighted least-norm
//! solution of `B(g) tau = w`, `tau = W B^T (B W B^T)^-1 w` with `W = diag(tau_max^2)`, so each
//! actuator takes a share proportional to its capacity; [`super::PlantSim::set_torque`]
//! then clamps it into the box. Clamped, the deceleration is smaller but still opposes the
//! motion: the robot comes to rest, then is held.
//!
//! Fixed-size arrays only: no allocation (it runs inside the 1 kHz tick while the watchdog is
//! active). At rest it is the static torque that holds the robot, what
//! [`super::PlantSim`] holds before a delayed first command acts.

use crate::messages::MAX_ACTUATORS;
use crate::model::{MAX_DOF, Model};
use nalgebra::{SMatrix, SVector};

/// Velocity decay rate of the safe stop, 1/s (velocities fall by e in 50 ms).
pub const BRAKE_RATE: f64 = 20.0;

/// Why no brake torque could be computed (the state left the model's domain).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BrakeError {
    /// Kinematics or dynamics failed (out of reach, singular).
    Model,
    /// `B W B^T` is not positive definite (`B` lost rank).
    Singular,
}

/// The brake torques for state `(g, gd)` of `model` into `tau` (first `m` entries).
pub fn brake_torque(
    model: &Model,
    g: &[f64],
    gd: &[f64],
    tau: &mut [f64; MAX_ACTUATORS],
) -> Result<(), BrakeError> {
    let (n, m) = (model.n(), model.m());
    if n > MAX_DOF || m > MAX_DOF || m > MAX_ACTUATORS || g.len() < n || gd.len() < n {
        return Err(BrakeError::Model);
    }
    let mut gdd = [0.0; MAX_DOF];
    for k in 0..n {
        gdd[k] = -BRAKE_RATE * gd[k];
    }
    let mut w = [0.0; MAX_DOF];
    model
        .inverse_dynamics(g, gd, &gdd[..n], 1.0, f64::NAN, &mut w)
        .map_err(|_| BrakeError::Model)?;
    let mut b = [[0.0; MAX_DOF]; MAX_DOF];
    model
        .input_matrix(g, f64::NAN, &mut b)
        .map_err(|_| BrakeError::Model)?;
    let hi = model.tau_max();
    let lo = model.tau_min();
    let mut wt = [0.0; MAX_DOF];
    for j in 0..m {
        let s = hi[j].abs().max(lo[j].abs()).max(1e-9);
        wt[j] = s * s;
    }
    // A = B W B^T (n x n, symmetric positive definite when B has full rank), padded to
    // MAX_DOF with the identity so that the fixed-size Cholesky factorization applies.
    let a = SMatrix::<f64, MAX_DOF, MAX_DOF>::from_fn(|r, c| {
        if r < n && c < n {
            (0..m).map(|j| b[r][j] * wt[j] * b[c][j]).sum()
        } else if r == c {
            1.0
        } else {
            0.0
        }
    });
    let rhs = SVector::<f64, MAX_DOF>::from_fn(|r, _| if r < n { w[r] } else { 0.0 });
    let y = a.cholesky().ok_or(BrakeError::Singular)?.solve(&rhs);
    tau.fill(0.0);
    for j in 0..m {
        tau[j] = wt[j] * (0..n).map(|r| b[r][j] * y[r]).sum::<f64>();
        if !tau[j].is_finite() {
            return Err(BrakeError::Singular);
        }
    }
    Ok(())
}
