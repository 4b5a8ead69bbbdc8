//! The plant's safe stop: brake to rest within the torque limits, then hold.
//!
//! In the words of IEC 61800-5-2 this is a stop of category SS2: a controlled deceleration
//! (the drive keeps power and control) to standstill, then a safe operating stop that holds
//! the robot against gravity. A torque-off stop (STO, or SS1 ending in STO) would let an arm
//! without mechanical brakes fall; the brake is the drives' own, so it acts at once, without
//! the command's transport delay.
//!
//! [`brake_torque`] decelerates along the motion: it asks for `gdd = -lambda gd` (the
//! generalized velocity keeps its direction and shrinks, so a robot moving along a path
//! leaves it only to second order) with the largest `lambda` the torque box allows, up to
//! half the velocity per tick (`lambda <= 1 / (2 dt)`: the torque is held over the tick, and a
//! larger step would reverse the motion). The generalized force is linear in `lambda`,
//! `w(lambda) = C(g, gd) gd + G(g) - lambda M(g) gd` (the plant's own inverse dynamics: a
//! drive's safe stop knows its robot), and so are the actuator torques realizing it, the
//! limit-weighted least-norm solution of `B(g) tau = w`: `tau = W B^T (B W B^T)^-1 w` with
//! `W = diag(tau_max^2)` (each actuator takes a share proportional to its capacity). Each
//! actuator's limits bound `lambda` from one side, so the largest admissible `lambda` is the
//! least of those bounds. Where not even `lambda = 0` fits (the robot moves so fast that
//! holding its velocity needs more than the limits), the `lambda` with the least violation of
//! the limits is taken and [`super::PlantSim::set_torque`] clamps it into the box: the
//! deceleration is then smaller than asked but still against the motion.
//!
//! Once slow, the stop holds position ([`hold_position_torque`]: a stiff, critically damped
//! hold around where the robot got slow), so that it comes to rest whatever the model does
//! not know. [`hold_torque`] is the same allocation at rest (`gd = 0`, no position error): the
//! static torque that holds the robot, what [`super::PlantSim`] holds before a delayed first
//! command acts.
//!
//! Fixed-size arrays only: no allocation (it runs inside the 1 kHz tick of a safe stop).

use crate::messages::MAX_ACTUATORS;
use crate::model::{MAX_DOF, Model};
use nalgebra::{SMatrix, SVector};

/// The velocity decay rate of the static hold, 1/s: the hold asks for `gdd = -BRAKE_RATE gd`,
/// which at rest is no acceleration at all.
pub const BRAKE_RATE: f64 = 20.0;

/// Why no brake torque could be computed (the state left the model's domain).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BrakeError {
    /// Kinematics or dynamics failed (out of reach, singular).
    Model,
    /// `B W B^T` is not positive definite (`B` lost rank).
    Singular,
}

/// The limit-weighted least-norm allocation of a generalized force: `W B^T (B W B^T)^-1`.
struct Allocation {
    n: usize,
    m: usize,
    b: [[f64; MAX_DOF]; MAX_DOF],
    wt: [f64; MAX_DOF],
    chol: nalgebra::Cholesky<f64, nalgebra::Const<MAX_DOF>>,
}

impl Allocation {
    fn new(model: &Model, g: &[f64]) -> Result<Self, BrakeError> {
        let (n, m) = (model.n(), model.m());
        if n > MAX_DOF || m > MAX_DOF || m > MAX_ACTUATORS || g.len() < n {
            return Err(BrakeError::Model);
        }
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
        let chol = a.cholesky().ok_or(BrakeError::Singular)?;
        Ok(Self { n, m, b, wt, chol })
    }

    /// The torques realizing the generalized force `w` (first `n` entries) into `tau`.
    fn torques(&self, w: &[f64], tau: &mut [f64; MAX_ACTUATORS]) -> Result<(), BrakeError> {
        let n = self.n;
        let rhs = SVector::<f64, MAX_DOF>::from_fn(|r, _| if r < n { w[r] } else { 0.0 });
        let y = self.chol.solve(&rhs);
        tau.fill(0.0);
        for j in 0..self.m {
            tau[j] = self.wt[j] * (0..n).map(|r| self.b[r][j] * y[r]).sum::<f64>();
            if !tau[j].is_finite() {
                return Err(BrakeError::Singular);
            }
        }
        Ok(())
    }
}

/// The static torque that holds `model` at rest at `g` into `tau` (first `m` entries): the
/// limit-weighted allocation of `G(g)`.
pub fn hold_torque(
    model: &Model,
    g: &[f64],
    tau: &mut [f64; MAX_ACTUATORS],
) -> Result<(), BrakeError> {
    let n = model.n();
    if n > MAX_DOF || g.len() < n {
        return Err(BrakeError::Model);
    }
    // `-BRAKE_RATE * 0.0` (a negative zero) as the acceleration: the same bits as ever.
    let zero = [0.0; MAX_DOF];
    let mut gdd = [0.0; MAX_DOF];
    for k in 0..n {
        gdd[k] = -BRAKE_RATE * zero[k];
    }
    let mut w = [0.0; MAX_DOF];
    model
        .inverse_dynamics(g, &zero[..n], &gdd[..n], 1.0, f64::NAN, &mut w)
        .map_err(|_| BrakeError::Model)?;
    Allocation::new(model, g)?.torques(&w, tau)
}

/// The brake torques for state `(g, gd)` of `model`, ticking every `dt` seconds, into `tau`
/// (first `m` entries): the hardest deceleration along the motion the limits allow (module
/// docs). Returns the decay rate `lambda` used, 1/s.
pub fn brake_torque(
    model: &Model,
    g: &[f64],
    gd: &[f64],
    dt: f64,
    tau: &mut [f64; MAX_ACTUATORS],
) -> Result<f64, BrakeError> {
    let (n, m) = (model.n(), model.m());
    if n > MAX_DOF || gd.len() < n || !(dt.is_finite() && dt > 0.0) {
        return Err(BrakeError::Model);
    }
    let alloc = Allocation::new(model, g)?;
    let (w0, w1) = brake_forces(model, g, gd)?;
    let mut t0 = [0.0; MAX_ACTUATORS];
    let mut t1 = [0.0; MAX_ACTUATORS];
    alloc.torques(&w0, &mut t0)?;
    alloc.torques(&w1, &mut t1)?;
    let (lo, hi) = (model.tau_min(), model.tau_max());
    let cap = 0.5 / dt;
    let lambda = brake_rate(&t0[..m], &t1[..m], lo, hi, cap);
    for j in 0..m {
        tau[j] = t0[j] + lambda * t1[j];
        if !tau[j].is_finite() {
            return Err(BrakeError::Singular);
        }
    }
    for t in &mut tau[m..] {
        *t = 0.0;
    }
    Ok(lambda)
}

/// The generalized force of the brake at `(g, gd)`, `w(lambda) = w0 + lambda w1`, as
/// `(w0, w1)` (first `n` entries).
fn brake_forces(
    model: &Model,
    g: &[f64],
    gd: &[f64],
) -> Result<([f64; MAX_DOF], [f64; MAX_DOF]), BrakeError> {
    let n = model.n();
    // w0 = C(g, gd) gd + G(g); w1 = -M(g) gd (no velocity, no gravity: M times gd).
    let zero = [0.0; MAX_DOF];
    let mut w0 = [0.0; MAX_DOF];
    model
        .inverse_dynamics(g, &gd[..n], &zero[..n], 1.0, f64::NAN, &mut w0)
        .map_err(|_| BrakeError::Model)?;
    let mut w1 = [0.0; MAX_DOF];
    model
        .inverse_dynamics(g, &zero[..n], &gd[..n], 0.0, f64::NAN, &mut w1)
        .map_err(|_| BrakeError::Model)?;
    for v in &mut w1[..n] {
        *v = -*v;
    }
    Ok((w0, w1))
}

/// The decay rate `lambda` of the brake torques `t0 + lambda t1`: the largest in `[0, cap]`
/// that keeps them in the box `[lo, hi]`, else the one that leaves it the least.
fn brake_rate(t0: &[f64], t1: &[f64], lo: &[f64], hi: &[f64], cap: f64) -> f64 {
    // The admissible interval of lambda: each actuator's limits bound it from both sides.
    let (mut from, mut to) = (0.0_f64, cap);
    for j in 0..t0.len() {
        let (a, b) = (t1[j], t0[j]);
        if a > 0.0 {
            to = to.min((hi[j] - b) / a);
            from = from.max((lo[j] - b) / a);
        } else if a < 0.0 {
            to = to.min((lo[j] - b) / a);
            from = from.max((hi[j] - b) / a);
        } else if b > hi[j] || b < lo[j] {
            to = f64::NEG_INFINITY;
        }
    }
    if from <= to && to.is_finite() {
        to
    } else {
        least_violation(t0, t1, lo, hi, cap)
    }
}

/// Bandwidth of the position hold that ends a stop, Hz (critically damped).
pub const HOLD_HZ: f64 = 10.0;

/// Generalized speed below which a stop holds position instead of braking, 1/s (rad/s, m/s).
pub const HOLD_SPEED: f64 = 1e-2;

/// The torques that hold `model` at `g_hold` from state `(g, gd)` into `tau` (first `m`
/// entries): the end of a stop, once slow ([`HOLD_SPEED`]). A drive's safe operating stop
/// holds position: `gdd = -w^2 (g - g_hold) - 2 w gd` ([`HOLD_HZ`]) through the plant's
/// inverse dynamics, allocated as [`brake_torque`] allocates (the plant clamps it into the
/// box). Unlike braking alone (a velocity decay), it comes to rest under a disturbance that
/// the model does not know (a torque ripple): a constant one leaves an offset in position,
/// not a drift.
pub fn hold_position_torque(
    model: &Model,
    g: &[f64],
    gd: &[f64],
    g_hold: &[f64],
    tau: &mut [f64; MAX_ACTUATORS],
) -> Result<(), BrakeError> {
    let n = model.n();
    if n > MAX_DOF || gd.len() < n || g_hold.len() < n || g.len() < n {
        return Err(BrakeError::Model);
    }
    let w = std::f64::consts::TAU * HOLD_HZ;
    let mut gdd = [0.0; MAX_DOF];
    for k in 0..n {
        gdd[k] = -w * w * (g[k] - g_hold[k]) - 2.0 * w * gd[k];
    }
    let mut force = [0.0; MAX_DOF];
    model
        .inverse_dynamics(g, &gd[..n], &gdd[..n], 1.0, f64::NAN, &mut force)
        .map_err(|_| BrakeError::Model)?;
    Allocation::new(model, g)?.torques(&force, tau)
}

/// The `lambda` in `[0, cap]` whose torques `t0 + lambda t1` leave the box `[lo, hi]` the
/// least (the largest excess over a limit, relative to the limit): a convex function of
/// `lambda`, minimized by golden-section search.
fn least_violation(t0: &[f64], t1: &[f64], lo: &[f64], hi: &[f64], cap: f64) -> f64 {
    let excess = |lambda: f64| -> f64 {
        let mut worst = 0.0_f64;
        for j in 0..t0.len() {
            let t = t0[j] + lambda * t1[j];
            let scale = hi[j].abs().max(lo[j].abs()).max(1e-9);
            worst = worst.max((t - hi[j]) / scale).max((lo[j] - t) / scale);
        }
        worst
    };
    let ratio = 0.5 * (5.0_f64.sqrt() - 1.0);
    let (mut a, mut b) = (0.0, cap);
    for _ in 0..80 {
        let c = b - ratio * (b - a);
        let d = a + ratio * (b - a);
        if excess(c) <= excess(d) {
            b = d;
        } else {
            a = c;
        }
    }
    0.5 * (a + b)
}
