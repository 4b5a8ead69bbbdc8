//! A planar serial n-link arm (revolute joints, uniform links, gravity along `-y`), fully
//! actuated: `B = I`, generalized coordinates are the joint angles.
//!
//! Paths for it are given in joint space (`q = f(s)`, any `n`) or in task space for `n = 2`
//! (`X = (x, y)` of the tip) and `n = 3` (`X = (x, y, theta)` of the last link), solved by
//! closed-form inverse kinematics with a chosen elbow sign. The mass matrix for forward
//! dynamics is a faer dense matrix factored in place by Cholesky in a preallocated workspace.

use super::chain::{Chain, Link, MAX_LINKS};
use super::coeffs::MAX_DOF;
use super::kinematics::{KinematicsError, two_link_ik};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::{Conj, Mat, Par};

/// How a path for the serial arm is to be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathSpace {
    /// `f(s)` gives the joint angles directly.
    Joint,
    /// `f(s)` gives the tip `(x, y)` (2 links) or `(x, y, theta)` of the last link (3 links).
    Task,
}

/// A planar serial arm.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialArm {
    /// Kinematics and inertia.
    pub chain: Chain,
    /// Torque limits, N m.
    pub tau_min: [f64; MAX_DOF],
    /// Torque limits, N m.
    pub tau_max: [f64; MAX_DOF],
    /// Sign of `q2` chosen by the inverse kinematics (+1 or -1).
    pub elbow: f64,
    /// Joint velocity limits `|qd_i| <= v_i`, rad/s (`None`: none).
    pub velocity: [Option<f64>; MAX_DOF],
    /// Joint acceleration limits `|qdd_i| <= a_i`, rad/s^2 (`None`: none).
    pub acceleration: [Option<f64>; MAX_DOF],
}

/// Preallocated buffers for the serial arm's forward dynamics.
pub struct SerialWorkspace {
    mass: Mat<f64>,
    rhs: Mat<f64>,
    stack: MemBuffer,
}

impl std::fmt::Debug for SerialWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialWorkspace")
            .field("n", &self.mass.nrows())
            .finish_non_exhaustive()
    }
}

impl SerialWorkspace {
    /// Buffers for an `n`-link arm.
    pub fn new(n: usize) -> Self {
        let req = llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default())
            .or(llt::solve::solve_in_place_scratch::<f64>(n, 1, Par::Seq));
        Self {
            mass: Mat::zeros(n, n),
            rhs: Mat::zeros(n, 1),
            stack: MemBuffer::new(req),
        }
    }
}

impl SerialArm {
    /// `n` uniform links of the given lengths and masses, base at the origin, limits `+-tau_max`.
    pub fn uniform(lengths: &[f64], masses: &[f64], tau_max: &[f64], gravity: f64) -> Option<Self> {
        let n = lengths.len();
        if n == 0 || n > MAX_LINKS || n > MAX_DOF || masses.len() != n || tau_max.len() != n {
            return None;
        }
        let mut links = [Link::rod(0.0, 0.0); MAX_LINKS];
        for k in 0..n {
            links[k] = Link::rod(lengths[k], masses[k]);
        }
        let chain = Chain::new(&links[..n], [0.0, 0.0], lengths[n - 1], gravity)?;
        let mut tmin = [0.0; MAX_DOF];
        let mut tmax = [0.0; MAX_DOF];
        for k in 0..n {
            tmin[k] = -tau_max[k];
            tmax[k] = tau_max[k];
        }
        Some(Self {
            chain,
            tau_min: tmin,
            tau_max: tmax,
            elbow: 1.0,
            velocity: [None; MAX_DOF],
            acceleration: [None; MAX_DOF],
        })
    }

    /// Number of joints.
    pub fn n(&self) -> usize {
        self.chain.n
    }

    /// Inverse kinematics of a task-space point: `(x, y)` for 2 links, `(x, y, theta)` for 3.
    pub fn inverse_kinematics(
        &self,
        x: &[f64],
        s: f64,
        q: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let n = self.chain.n;
        let l = &self.chain.links;
        match n {
            2 => {
                let (a, b) = two_link_ik(
                    self.chain.base,
                    [x[0], x[1]],
                    l[0].length,
                    l[1].length,
                    self.elbow,
                )
                .map_err(|k| k.at("arm", [x[0], x[1], 0.0], s))?;
                q[0] = a;
                q[1] = b;
                Ok(())
            }
            3 => {
                let (st, ct) = x[2].sin_cos();
                let wrist = [x[0] - self.chain.tool * ct, x[1] - self.chain.tool * st];
                let (a, b) =
                    two_link_ik(self.chain.base, wrist, l[0].length, l[1].length, self.elbow)
                        .map_err(|k| k.at("arm", [x[0], x[1], x[2]], s))?;
                q[0] = a;
                q[1] = b;
                q[2] = x[2] - a - b;
                Ok(())
            }
            _ => Err(KinematicsError::TaskSpaceUnsupported { links: n }),
        }
    }

    /// Joint path `q(s)`, `q'(s)`, `q''(s)` from a task-space path point `(x, x', x'')`
    /// (inputs, then the three outputs, as in pinocchio's `algorithm(model, data, q, v, a)`):
    /// `q' = J^-1 x'`, `q'' = J^-1 (x'' - Jdot(q, q') q')` (paper eqs. 4-6 with `s` as time).
    #[expect(clippy::too_many_arguments, reason = "three inputs, s, three outputs")]
    pub fn task_to_joint(
        &self,
        x: &[f64],
        dx: &[f64],
        ddx: &[f64],
        s: f64,
        q: &mut [f64],
        dq: &mut [f64],
        ddq: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.inverse_kinematics(x, s, q)?;
        let n = self.chain.n;
        let mut jac = [[0.0; MAX_LINKS]; 3];
        self.chain.tool_jacobian(q, &mut jac);
        let rows = n; // 2 -> (x, y); 3 -> (x, y, theta)
        let pose = [x[0], x[1], if n == 3 { x[2] } else { 0.0 }];
        let sing = |q2: f64| KinematicsError::Singular {
            arm: "arm",
            pose,
            s,
            sin_q2: q2.sin(),
        };
        let r1 = [dx[0], dx[1], if n == 3 { dx[2] } else { 0.0 }];
        if !solve_tool_rows(&jac, rows, r1, dq) {
            return Err(sing(q[1]));
        }
        let (_, bias) = self.chain.tool_rates(q, dq);
        let r2 = [
            ddx[0] - bias[0],
            ddx[1] - bias[1],
            if n == 3 { ddx[2] - bias[2] } else { 0.0 },
        ];
        if !solve_tool_rows(&jac, rows, r2, ddq) {
            return Err(sing(q[1]));
        }
        Ok(())
    }

    /// Generalized force `M qdd + C qd + gravity_scale g` (= joint torques, `B = I`).
    pub fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        gravity_scale: f64,
        out: &mut [f64],
    ) {
        self.chain.rnea(q, qd, qdd, gravity_scale, out);
    }

    /// Forward dynamics `qdd = M^-1 (tau - C qd - g)`; the mass matrix is built from `n`
    /// inverse-dynamics columns into the faer workspace and factored by Cholesky in place.
    /// Returns `false` when the mass matrix is not positive definite (cannot happen for
    /// positive link masses and inertias; reported instead of panicking).
    pub fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        ws: &mut SerialWorkspace,
        qdd: &mut [f64],
    ) -> bool {
        let n = self.chain.n;
        let zero = [0.0; MAX_DOF];
        let mut col = [0.0; MAX_DOF];
        for j in 0..n {
            let mut e = [0.0; MAX_DOF];
            e[j] = 1.0;
            self.chain.rnea(q, &zero, &e, 0.0, &mut col);
            for i in 0..n {
                ws.mass[(i, j)] = col[i];
            }
        }
        self.chain.rnea(q, qd, &zero, 1.0, &mut col);
        for i in 0..n {
            ws.rhs[(i, 0)] = tau[i] - col[i];
        }
        let stack = MemStack::new(&mut ws.stack);
        if llt::factor::cholesky_in_place(
            ws.mass.as_mut(),
            Default::default(),
            Par::Seq,
            stack,
            Default::default(),
        )
        .is_err()
        {
            return false;
        }
        let stack = MemStack::new(&mut ws.stack);
        llt::solve::solve_in_place_with_conj(
            ws.mass.as_ref(),
            Conj::No,
            ws.rhs.as_mut(),
            Par::Seq,
            stack,
        );
        for i in 0..n {
            qdd[i] = ws.rhs[(i, 0)];
        }
        true
    }

    /// Total mechanical energy, J.
    pub fn energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let (k, p) = self.chain.energy(q, qd);
        k + p
    }
}

/// Solves the square system of the first `rows` (2 or 3) rows and columns of the tool
/// Jacobian `jac` for `rhs` into `out`, by Cramer / 3x3 inverse (allocation-free); false if
/// it is singular.
fn solve_tool_rows(
    jac: &[[f64; MAX_LINKS]; 3],
    rows: usize,
    rhs: [f64; 3],
    out: &mut [f64],
) -> bool {
    if rows == 2 {
        let m = nalgebra::Matrix2::new(jac[0][0], jac[0][1], jac[1][0], jac[1][1]);
        match m.try_inverse() {
            Some(inv) => {
                let r = inv * nalgebra::Vector2::new(rhs[0], rhs[1]);
                out[0] = r[0];
                out[1] = r[1];
                true
            }
            None => false,
        }
    } else {
        let m = nalgebra::Matrix3::from_fn(|i, j| jac[i][j]);
        match m.try_inverse() {
            Some(inv) => {
                let r = inv * nalgebra::Vector3::from(rhs);
                out[..3].copy_from_slice(r.as_slice());
                true
            }
            None => false,
        }
    }
}
