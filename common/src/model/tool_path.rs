//! Task-space paths for 3D arms ([`ToolPath`]): the tool's position and orientation along `s`,
//! turned into the joint path `q(s)`, `q'(s)`, `q''(s)` that equation (7) needs.
//!
//! Coordinates of a path point (what `launch.toml`'s `line` or `spline` gives, per waypoint):
//! - 6 joints: `[x, y, z, roll, pitch, yaw]`, the tool (tip link) frame's origin in the base
//!   frame (m) and its orientation `R = Rz(yaw) Ry(pitch) Rx(roll)` (rad), URDF's own `rpy`
//!   convention ([`crate::model::spatial::rpy_matrix`]);
//! - 3 joints: `[x, y, z]`, the tool frame's origin only.
//!
//! The orientation rates follow from the angles: `w = E(rpy) rpy'` (base frame) and
//! `w' = E rpy'' + E' rpy'` ([`rpy_rate_matrix`]). Reading the angles back from a measured
//! pose ([`rpy_of`], [`rpy_rates`]) fails at `pitch = +-pi/2` (gimbal lock), so a path must
//! keep `|pitch| <= pi/2 - GIMBAL_MARGIN`; roll and yaw may take any value (a projection
//! unwraps them to the path's turn: [`crate::sim::PathProjector::with_wrapped`]).
//!
//! Inverse kinematics: damped least squares (Levenberg-Marquardt: `dq = J^T (J J^T +
//! lambda^2 I)^-1 e`, `lambda` divided by 10 after a step that lowers the error and multiplied
//! by 10 after one that does not), for every URDF arm. A URDF arm has no closed form in
//! general (the UR5e has one, a general chain does not), so none is used; the planar arms of
//! [`crate::model::serial`] keep theirs. The error `e` is the position error and the rotation
//! vector of `R_target R(q)^T`, both in the base frame (the rows of the geometric Jacobian).
//! It converges when `|e| < 1e-12` (or stalls below `1e-9` at rounding level).
//!
//! The branch: the IK of a 6-joint arm has up to 16 solutions. The user gives a seed
//! (`ik_seed`, joint angles near the path's start); the solution from it at `s0` is continued
//! along the path on a table of [`KNOTS`] intervals (and half the path's length beyond each
//! end, as far as the arm reaches: a trial may overshoot), each knot solved from the previous
//! one. Any `s` is then solved from the table's cubic Hermite guess between its two knots, so
//! `q(s)` is a function of `s` alone (not of the order of the calls), on the seed's branch.
//! A step of more than [`MAX_KNOT_STEP`] rad on any joint between two knots (or between a
//! knot and a solution) is refused as a branch jump.
//!
//! Derivatives: `q' = J^-1 [p'; w]` and `q'' = J^-1 ([p''; w'] - J' q')`, with `J' q'` the
//! tool's acceleration at zero joint acceleration ([`jacobian_dot_times`]). Only square
//! Jacobians (3 or 6 joints) are taken: a redundant arm (7 joints) would need a choice of
//! null-space motion, which a path alone does not give.
//!
//! Singularity: the inverse condition number `sigma_min / sigma_max` of `J` (units mixed: m
//! per rad and rad per rad) below [`crate::model::SINGULAR_SIN_Q2`] is refused by the path
//! check ([`crate::model::check_path_kinematics`]).

use super::arm3d::{Arm3d, Jacobian};
use super::coeffs::{GenPoint, MAX_DOF};
use super::kinematics::KinematicsError;
use super::spatial::{Mat3, Vec3, rpy_matrix};
use super::urdf::JointKind;
use crate::path::{Path, PathPoint};
use nalgebra::{Const, DimMin, Rotation3, SMatrix, SVector, ToTypenum};

/// Intervals of the continuation table over `[s0, sf]`.
pub const KNOTS: usize = 256;

/// Largest joint step (rad or m) accepted between neighbouring knots, or between a knot and a
/// solution near it; more is a jump to another branch of the inverse kinematics.
pub const MAX_KNOT_STEP: f64 = 0.25;

/// Iterations of the damped least squares before it gives up.
const MAX_ITERATIONS: usize = 200;

/// How close (rad) a path's pitch may come to `+-pi/2`, where roll and yaw rates read back
/// from a measured pose are undefined (gimbal lock: a projection divides by `cos pitch`), and
/// past which the angles read back are another triple for the same rotation.
pub const GIMBAL_MARGIN: f64 = 0.01;

/// The rate matrix of URDF's roll-pitch-yaw angles: `w = E(rpy) rpy'`, the base-frame angular
/// velocity of `R = Rz(yaw) Ry(pitch) Rx(roll)`, and `E'(rpy, rpy') rpy'`, the term of `w'`
/// that does not hold `rpy''`.
pub fn rpy_rate_matrix(rpy: [f64; 3], drpy: [f64; 3]) -> (Mat3, Vec3) {
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    let e = Mat3::new(cy * cp, -sy, 0.0, sy * cp, cy, 0.0, -sp, 0.0, 1.0);
    let (dr, dp, dy) = (drpy[0], drpy[1], drpy[2]);
    let dcol_r = Vec3::new(
        -sy * cp * dy - cy * sp * dp,
        cy * cp * dy - sy * sp * dp,
        -cp * dp,
    );
    let dcol_p = Vec3::new(-cy * dy, -sy * dy, 0.0);
    (e, dcol_r * dr + dcol_p * dp)
}

/// Roll, pitch, yaw of a rotation matrix (`R = Rz(yaw) Ry(pitch) Rx(roll)`), with
/// `pitch in [-pi/2, pi/2]` and roll, yaw in `(-pi, pi]`.
pub fn rpy_of(r: &Mat3) -> [f64; 3] {
    let pitch = (-r[(2, 0)]).atan2(r[(2, 1)].hypot(r[(2, 2)]));
    [
        r[(2, 1)].atan2(r[(2, 2)]),
        pitch,
        r[(1, 0)].atan2(r[(0, 0)]),
    ]
}

/// The roll-pitch-yaw rates `rpy'` of an angular velocity `w` (base frame) at `rpy`
/// (`cos pitch != 0`).
pub fn rpy_rates(rpy: [f64; 3], w: &Vec3) -> [f64; 3] {
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    let dr = (cy * w.x + sy * w.y) / cp;
    [dr, -sy * w.x + cy * w.y, w.z + sp * dr]
}

/// `J'(q, qd) qd`: the tool's linear (rows 0-2, of the tool frame's origin) and angular
/// (rows 3-5) acceleration at zero joint acceleration, base frame. Column `k` of the
/// geometric Jacobian is `[z_k x (p - o_k); z_k]` (revolute) or `[z_k; 0]` (prismatic), and
/// `z_k' = w_k x z_k`, `(p - o_k)' = v_p - v_{o_k}`, with `w_k` body `k`'s angular velocity.
pub fn jacobian_dot_times(arm: &Arm3d, q: &[f64], qd: &[f64]) -> SVector<f64, 6> {
    let n = arm.n();
    let mut frames = [super::spatial::Pose::IDENTITY; MAX_DOF + 1];
    let tool = arm.link_frames(q, &mut frames);
    let joints = arm.joints();
    let mut z = [Vec3::zeros(); MAX_DOF];
    let mut o = [Vec3::zeros(); MAX_DOF];
    for k in 0..n {
        z[k] = frames[k + 1].rot * joints[k].axis;
        o[k] = frames[k + 1].pos;
    }
    let revolute = |k: usize| !matches!(joints[k].kind, JointKind::Prismatic);
    // Velocity of a point `x` fixed to body `last` (joints `0..=last` move it); `o_k` rides
    // on body `k` for a prismatic joint and on its axis for a revolute one.
    let point_velocity = |x: &Vec3, last: usize| {
        let mut v = Vec3::zeros();
        for j in 0..=last {
            v += if revolute(j) {
                z[j].cross(&(x - o[j])) * qd[j]
            } else {
                z[j] * qd[j]
            };
        }
        v
    };
    let vp = if n > 0 {
        point_velocity(&tool.pos, n - 1)
    } else {
        Vec3::zeros()
    };
    let (mut lin, mut ang) = (Vec3::zeros(), Vec3::zeros());
    let mut w = Vec3::zeros();
    for k in 0..n {
        if revolute(k) {
            w += z[k] * qd[k];
        }
        let dz = w.cross(&z[k]);
        if revolute(k) {
            let vo = if k > 0 {
                point_velocity(&o[k], k - 1)
            } else {
                Vec3::zeros()
            };
            lin += (dz.cross(&(tool.pos - o[k])) + z[k].cross(&(vp - vo))) * qd[k];
            ang += dz * qd[k];
        } else {
            lin += dz * qd[k];
        }
    }
    SVector::<f64, 6>::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

/// A target of the tool: position and, for 6 joints, orientation.
#[derive(Debug, Clone, Copy)]
struct Target {
    pos: Vec3,
    rot: Option<Mat3>,
}

impl Target {
    fn of(p: &PathPoint) -> Self {
        Self {
            pos: Vec3::new(p.x[0], p.x[1], p.x[2]),
            rot: (p.dim == 6).then(|| rpy_matrix([p.x[3], p.x[4], p.x[5]])),
        }
    }
}

/// The task-space path of a 3D arm: its dimension and the continuation table of the inverse
/// kinematics (built once, with the model; read-only afterwards).
#[derive(Debug, Clone, PartialEq)]
pub struct ToolPath {
    /// 3 (position) or 6 (position and roll-pitch-yaw).
    dim: usize,
    /// `s` of knot 0 and the knot spacing.
    s_lo: f64,
    ds: f64,
    /// Joint positions and their `s`-derivatives at the knots (first `n` entries).
    q: Vec<[f64; MAX_DOF]>,
    dq: Vec<[f64; MAX_DOF]>,
}

impl ToolPath {
    /// Solves the inverse kinematics of `path` for `arm` from `seed` at `s0`, and continues it
    /// over the path (and as far as the arm reaches up to half the path's length beyond each
    /// end). Errors name the `s` where the path fails on `[s0, sf]`.
    pub fn new(arm: &Arm3d, path: &Path, seed: &[f64]) -> Result<Self, KinematicsError> {
        let n = arm.n();
        let dim = path.dim();
        if !matches!((n, dim), (3, 3) | (6, 6)) {
            return Err(KinematicsError::ToolSpaceUnsupported { joints: n, dim });
        }
        if seed.len() != n || !seed.iter().all(|v| v.is_finite()) {
            return Err(KinematicsError::IkSeed {
                expected: n,
                got: seed.len(),
            });
        }
        let (s0, sf) = (path.s0(), path.sf());
        let ds = (sf - s0) / KNOTS as f64;
        let extra = KNOTS / 2;
        let mut me = Self {
            dim,
            s_lo: s0 - extra as f64 * ds,
            ds,
            q: Vec::new(),
            dq: Vec::new(),
        };
        let mut p = PathPoint::zeros(dim);
        let mut q0 = [0.0; MAX_DOF];
        q0[..n].copy_from_slice(seed);
        path.eval(s0, &mut p);
        let start = me.solve(arm, &p, &q0, s0)?;
        // Forward over [s0, sf + L/2], then backward over [s0 - L/2, s0).
        let forward = me.continue_forward(arm, path, start, &mut p)?;
        let mut backward = me.continue_backward(arm, path, start, &mut p);
        me.s_lo = s0 - backward.len() as f64 * ds;
        backward.reverse();
        backward.extend(forward);
        me.q = backward;
        me.dq = me.knot_tangents(arm, path, &mut p)?;
        Ok(me)
    }

    /// The knots from `start` at `s0` forward over `[s0, sf]`, then on over half the path's
    /// length as far as the arm reaches; a failure on `[s0, sf]` is an error.
    fn continue_forward(
        &self,
        arm: &Arm3d,
        path: &Path,
        start: [f64; MAX_DOF],
        p: &mut PathPoint,
    ) -> Result<Vec<[f64; MAX_DOF]>, KinematicsError> {
        let (n, s0, ds, extra) = (arm.n(), path.s0(), self.ds, KNOTS / 2);
        let mut forward = vec![start];
        for i in 1..=KNOTS + extra {
            let s = s0 + i as f64 * ds;
            path.eval(s, p);
            let prev = forward[forward.len() - 1];
            match self
                .solve(arm, p, &prev, s)
                .and_then(|q| self.check_step(&prev, &q, n, s))
            {
                Ok(q) => forward.push(q),
                Err(e) if i <= KNOTS => return Err(e),
                Err(_) => break,
            }
        }
        Ok(forward)
    }

    /// The knots before `s0`, nearest first, over half the path's length as far as the arm
    /// reaches from `start`.
    fn continue_backward(
        &self,
        arm: &Arm3d,
        path: &Path,
        start: [f64; MAX_DOF],
        p: &mut PathPoint,
    ) -> Vec<[f64; MAX_DOF]> {
        let (n, s0, ds, extra) = (arm.n(), path.s0(), self.ds, KNOTS / 2);
        let mut backward = Vec::new();
        for i in 1..=extra {
            let s = s0 - i as f64 * ds;
            path.eval(s, p);
            let prev = *backward.last().unwrap_or(&start);
            match self
                .solve(arm, p, &prev, s)
                .and_then(|q| self.check_step(&prev, &q, n, s))
            {
                Ok(q) => backward.push(q),
                Err(_) => break,
            }
        }
        backward
    }

    /// The knot tangents `q'(s)` of the table, for the Hermite guess.
    fn knot_tangents(
        &self,
        arm: &Arm3d,
        path: &Path,
        p: &mut PathPoint,
    ) -> Result<Vec<[f64; MAX_DOF]>, KinematicsError> {
        let n = arm.n();
        let mut dq = Vec::with_capacity(self.q.len());
        for (i, q) in self.q.iter().enumerate() {
            let s = self.s_lo + i as f64 * self.ds;
            path.eval(s, p);
            let mut jac = Jacobian::zeros();
            arm.jacobian(q, &mut jac);
            let mut d = [0.0; MAX_DOF];
            self.tangent(&jac, p, n, s, &mut d)?;
            dq.push(d);
        }
        Ok(dq)
    }

    /// The path dimension: 3 or 6.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The `s` range of the continuation table (the arm reaches every knot of it).
    pub fn range(&self) -> (f64, f64) {
        (
            self.s_lo,
            self.s_lo + (self.q.len().saturating_sub(1)) as f64 * self.ds,
        )
    }

    /// The joint path at a path point: `q(s)` on the seed's branch, `q'(s)`, `q''(s)`.
    pub fn joint_point(
        &self,
        arm: &Arm3d,
        p: &PathPoint,
        s: f64,
    ) -> Result<GenPoint, KinematicsError> {
        let n = arm.n();
        let (lo, hi) = self.range();
        if !(lo..=hi).contains(&s) || self.q.len() < 2 {
            return Err(KinematicsError::ToolOutsideTable { s, lo, hi });
        }
        // Cubic Hermite guess between the two knots around `s`.
        let i = (((s - self.s_lo) / self.ds).floor() as usize).min(self.q.len() - 2);
        let t = ((s - (self.s_lo + i as f64 * self.ds)) / self.ds).clamp(0.0, 1.0);
        let (h00, h10) = (
            2.0 * t * t * t - 3.0 * t * t + 1.0,
            t * t * t - 2.0 * t * t + t,
        );
        let (h01, h11) = (-2.0 * t * t * t + 3.0 * t * t, t * t * t - t * t);
        let mut guess = [0.0; MAX_DOF];
        for k in 0..n {
            guess[k] = h00 * self.q[i][k]
                + h10 * self.ds * self.dq[i][k]
                + h01 * self.q[i + 1][k]
                + h11 * self.ds * self.dq[i + 1][k];
        }
        let q = self.solve(arm, p, &guess, s)?;
        let near = if t < 0.5 { &self.q[i] } else { &self.q[i + 1] };
        let q = self.check_step(near, &q, n, s)?;
        let mut out = GenPoint {
            n,
            g: q,
            dg: [0.0; MAX_DOF],
            ddg: [0.0; MAX_DOF],
        };
        let mut jac = Jacobian::zeros();
        arm.jacobian(&q, &mut jac);
        self.tangent(&jac, p, n, s, &mut out.dg)?;
        // q'' = J^-1 ([p''; w'] - J' q').
        let bias = jacobian_dot_times(arm, &q, &out.dg);
        let mut rhs = [0.0; 6];
        for k in 0..3 {
            rhs[k] = p.ddx[k] - bias[k];
        }
        if self.dim == 6 {
            let rpy = [p.x[3], p.x[4], p.x[5]];
            let (e, de) = rpy_rate_matrix(rpy, [p.dx[3], p.dx[4], p.dx[5]]);
            let dw = e * Vec3::new(p.ddx[3], p.ddx[4], p.ddx[5]) + de;
            for k in 0..3 {
                rhs[3 + k] = dw[k] - bias[3 + k];
            }
        }
        self.solve_jacobian(&jac, &rhs, n, s, &mut out.ddg)?;
        Ok(out)
    }

    /// `q' = J^-1 [p'; w]` at a solved `q`.
    fn tangent(
        &self,
        jac: &Jacobian,
        p: &PathPoint,
        n: usize,
        s: f64,
        out: &mut [f64; MAX_DOF],
    ) -> Result<(), KinematicsError> {
        let mut rhs = [0.0; 6];
        rhs[..3].copy_from_slice(&p.dx[..3]);
        if self.dim == 6 {
            let (e, _) = rpy_rate_matrix([p.x[3], p.x[4], p.x[5]], [0.0; 3]);
            let w = e * Vec3::new(p.dx[3], p.dx[4], p.dx[5]);
            rhs[3..6].copy_from_slice(w.as_slice());
        }
        self.solve_jacobian(jac, &rhs, n, s, out)
    }

    /// Solves the square system of the task rows of `jac`: `J x = rhs`.
    fn solve_jacobian(
        &self,
        jac: &Jacobian,
        rhs: &[f64; 6],
        n: usize,
        s: f64,
        out: &mut [f64; MAX_DOF],
    ) -> Result<(), KinematicsError> {
        let ok = match self.dim {
            6 => solve_square::<6>(jac, rhs, &mut out[..n]),
            _ => solve_square::<3>(jac, rhs, &mut out[..n]),
        };
        if ok {
            Ok(())
        } else {
            Err(KinematicsError::NotFinite {
                what: "tool Jacobian solve (singular pose)",
                s,
            })
        }
    }

    /// A step from a knot to a solution must stay on the branch.
    fn check_step(
        &self,
        from: &[f64; MAX_DOF],
        to: &[f64; MAX_DOF],
        n: usize,
        s: f64,
    ) -> Result<[f64; MAX_DOF], KinematicsError> {
        for k in 0..n {
            let jump = (to[k] - from[k]).abs();
            if jump > MAX_KNOT_STEP {
                return Err(KinematicsError::IkBranchJump { joint: k, jump, s });
            }
        }
        Ok(*to)
    }

    /// Damped least squares from `q0` to the tool target of `p`.
    fn solve(
        &self,
        arm: &Arm3d,
        p: &PathPoint,
        q0: &[f64; MAX_DOF],
        s: f64,
    ) -> Result<[f64; MAX_DOF], KinematicsError> {
        if self.dim == 6 && p.x[4].abs() > std::f64::consts::FRAC_PI_2 - GIMBAL_MARGIN {
            return Err(KinematicsError::ToolGimbal { pitch: p.x[4], s });
        }
        let n = arm.n();
        let target = Target::of(p);
        let mut q = *q0;
        let mut jac = Jacobian::zeros();
        let (mut e, mut err) = self.residual(arm, &target, &q, &mut jac);
        let mut lambda = 1e-2;
        for _ in 0..MAX_ITERATIONS {
            if err < 1e-12 {
                return Ok(q);
            }
            let mut dq = [0.0; MAX_DOF];
            match self.dim {
                6 => dls_step::<6>(&jac, &e, lambda, &mut dq[..n]),
                _ => dls_step::<3>(&jac, &e, lambda, &mut dq[..n]),
            }
            let mut trial = q;
            for k in 0..n {
                trial[k] += dq[k];
            }
            let mut jac_t = Jacobian::zeros();
            let (e_t, err_t) = self.residual(arm, &target, &trial, &mut jac_t);
            if err_t < err {
                (q, e, err, jac) = (trial, e_t, err_t, jac_t);
                lambda = (lambda * 0.1).max(1e-12);
            } else if err < 1e-9 {
                // Rounding level: no step lowers the error any more.
                return Ok(q);
            } else {
                lambda *= 10.0;
                if lambda > 1e6 {
                    break;
                }
            }
        }
        let mut pose = [0.0; 6];
        pose[..self.dim].copy_from_slice(&p.x[..self.dim]);
        Err(KinematicsError::ToolUnreachable {
            s,
            pose,
            residual: err,
        })
    }

    /// The tool error `[p_target - p(q); log(R_target R(q)^T)]` (task rows), its norm, and
    /// the Jacobian at `q` (into `jac`).
    fn residual(
        &self,
        arm: &Arm3d,
        target: &Target,
        q: &[f64; MAX_DOF],
        jac: &mut Jacobian,
    ) -> ([f64; 6], f64) {
        let tool = arm.jacobian(q, jac);
        let mut e = [0.0; 6];
        let dp = target.pos - tool.pos;
        e[..3].copy_from_slice(dp.as_slice());
        if let Some(rt) = &target.rot {
            let w = rotation_vector(&(rt * tool.rot.transpose()));
            e[3..6].copy_from_slice(w.as_slice());
        }
        let err = e.iter().map(|v| v * v).sum::<f64>().sqrt();
        (e, if err.is_finite() { err } else { f64::INFINITY })
    }
}

/// The rotation vector (axis times angle) of a rotation matrix, accurate to rounding near the
/// identity (where `acos` of the trace loses half the digits): `angle = atan2(|v|, (tr - 1) / 2)`
/// with `v = vee(R - R^T) / 2 = sin(angle) axis`; near a half turn, nalgebra's eigen-axis.
fn rotation_vector(r: &Mat3) -> Vec3 {
    let v = Vec3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let sin = v.norm();
    let cos = 0.5 * (r.trace() - 1.0);
    if cos < -0.9 {
        return Rotation3::from_matrix_unchecked(*r).scaled_axis();
    }
    if sin < 1e-300 {
        return Vec3::zeros();
    }
    v * (sin.atan2(cos) / sin)
}

/// The task rows of a Jacobian as a square matrix (first `N` rows and columns).
fn task_rows<const N: usize>(jac: &Jacobian) -> SMatrix<f64, N, N> {
    SMatrix::<f64, N, N>::from_fn(|i, j| jac[(i, j)])
}

/// Solves `J x = rhs` on the first `N` rows and columns; false if `J` is singular.
fn solve_square<const N: usize>(jac: &Jacobian, rhs: &[f64; 6], out: &mut [f64]) -> bool
where
    Const<N>: ToTypenum + DimMin<Const<N>, Output = Const<N>>,
{
    let j = task_rows::<N>(jac);
    let b = SVector::<f64, N>::from_fn(|i, _| rhs[i]);
    match j.lu().solve(&b) {
        Some(x) if x.iter().all(|v| v.is_finite()) => {
            out.copy_from_slice(x.as_slice());
            true
        }
        _ => false,
    }
}

/// One damped least-squares step `dq = J^T (J J^T + lambda^2 I)^-1 e`.
fn dls_step<const N: usize>(jac: &Jacobian, e: &[f64; 6], lambda: f64, out: &mut [f64]) {
    let j = task_rows::<N>(jac);
    let a = j * j.transpose() + SMatrix::<f64, N, N>::identity() * (lambda * lambda);
    let b = SVector::<f64, N>::from_fn(|i, _| e[i]);
    let y = a
        .cholesky()
        .map(|c| c.solve(&b))
        .unwrap_or_else(SVector::<f64, N>::zeros);
    out.copy_from_slice((j.transpose() * y).as_slice());
}

/// Inverse condition number `sigma_min / sigma_max` of the task rows of the tool Jacobian at
/// `q` (0 at a singular pose).
pub fn inverse_condition(arm: &Arm3d, q: &[f64], dim: usize) -> f64 {
    let mut jac = Jacobian::zeros();
    arm.jacobian(q, &mut jac);
    let ratio = |sv: &[f64]| {
        let max = sv.iter().copied().fold(0.0, f64::max);
        let min = sv.iter().copied().fold(f64::INFINITY, f64::min);
        if max > 0.0 { min / max } else { 0.0 }
    };
    match dim {
        6 => ratio(task_rows::<6>(&jac).singular_values().as_slice()),
        _ => ratio(task_rows::<3>(&jac).singular_values().as_slice()),
    }
}

#[cfg(test)]
mod tests;
