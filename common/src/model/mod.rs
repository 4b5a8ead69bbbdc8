//! The robot models behind one enum, and the path dynamics of the paper's equation (7):
//!
//! `c(s) sddot + d(s) sdot^2 + e(s) = B(s) tau`, `n` equations, `m` actuators.
//!
//! Every model has *generalized coordinates* `g` (the serial arm: its joint angles; the dual
//! arm: the payload pose `(x, y, phi)`, both arms being slaved to it by the rigid grasp), an
//! inverse dynamics `ID(g, gd, gdd) = M(g) gdd + h(g, gd)` in those coordinates and an input
//! matrix `B(g)`, so that the equations of motion are `ID(g, gd, gdd) = B(g) tau`. Along a
//! path `g = g(s)`, with `gd = g' sdot` and `gdd = g' sddot + g'' sdot^2`, this gives
//! (three inverse-dynamics calls, as in pinocchio's `rnea` identities):
//!
//! `c = ID(g, 0, g')` and `d = ID(g, g', g'')` without gravity, `e = ID(g, 0, 0)` with gravity.
//!
//! Evaluation is allocation-free; forward dynamics uses a preallocated [`ModelWorkspace`].

use crate::dual_arm::DualArm;
use crate::path::{Path, PathPoint};
use crate::serial::{PathSpace, SerialArm, SerialWorkspace};
use thiserror::Error;

/// Largest number of equations `n` and of actuators `m`.
pub const MAX_DOF: usize = 8;

/// Tolerance on `|sin q2|` below which a two-link inverse kinematics is called singular
/// (the arm is stretched or folded: its Jacobian loses rank).
pub const SINGULAR_SIN_Q2: f64 = 1e-5;

/// Errors of kinematics along a path: each names the arm, the pose and the `s` where it failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum KinematicsError {
    /// The pose is out of the arm's reach.
    #[error(
        "{arm} arm cannot reach pose (x = {:.4} m, y = {:.4} m, phi = {:.4} rad) at s = {s:.6}: \
         wrist distance {distance:.4} m outside [{min_reach:.4}, {max_reach:.4}] m",
        pose[0], pose[1], pose[2]
    )]
    Unreachable {
        arm: &'static str,
        pose: [f64; 3],
        s: f64,
        distance: f64,
        min_reach: f64,
        max_reach: f64,
    },
    /// The arm is at a singular configuration (stretched or folded elbow).
    #[error(
        "{arm} arm is singular at pose (x = {:.4} m, y = {:.4} m, phi = {:.4} rad) at s = {s:.6}: \
         |sin q2| = {:.2e} < {SINGULAR_SIN_Q2:e}",
        pose[0], pose[1], pose[2], sin_q2.abs()
    )]
    Singular {
        arm: &'static str,
        pose: [f64; 3],
        s: f64,
        sin_q2: f64,
    },
    /// Task-space paths need an arm with 2 or 3 links.
    #[error("task-space paths need a serial arm of 2 or 3 links, this one has {links}")]
    TaskSpaceUnsupported { links: usize },
    /// The path's dimension does not fit the robot.
    #[error("path has {got} coordinates but the robot needs {expected}")]
    PathDimension { expected: usize, got: usize },
    /// A non-finite value appeared (NaN state or torque).
    #[error("non-finite value in {what} at s = {s}")]
    NotFinite { what: &'static str, s: f64 },
}

/// Failure of the two-link inverse kinematics before it knows the arm, pose and `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkFail {
    /// Out of reach.
    Unreachable {
        distance: f64,
        min_reach: f64,
        max_reach: f64,
    },
    /// Singular.
    Singular { sin_q2: f64 },
}

impl IkFail {
    /// Attach the arm name, pose and path parameter.
    pub fn at(self, arm: &'static str, pose: [f64; 3], s: f64) -> KinematicsError {
        match self {
            IkFail::Unreachable {
                distance,
                min_reach,
                max_reach,
            } => KinematicsError::Unreachable {
                arm,
                pose,
                s,
                distance,
                min_reach,
                max_reach,
            },
            IkFail::Singular { sin_q2 } => KinematicsError::Singular {
                arm,
                pose,
                s,
                sin_q2,
            },
        }
    }
}

/// Closed-form inverse kinematics of a planar two-link arm from `base` to `target`:
/// returns `(q1, q2)` with `q1` absolute and `sign(q2) = elbow`.
pub fn two_link_ik(
    base: [f64; 2],
    target: [f64; 2],
    l1: f64,
    l2: f64,
    elbow: f64,
) -> Result<(f64, f64), IkFail> {
    let dx = target[0] - base[0];
    let dy = target[1] - base[1];
    let r2 = dx * dx + dy * dy;
    let c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    let tol = 1e-12;
    if !c2.is_finite() || !(-1.0 - tol..=1.0 + tol).contains(&c2) {
        return Err(IkFail::Unreachable {
            distance: r2.sqrt(),
            min_reach: (l1 - l2).abs(),
            max_reach: l1 + l2,
        });
    }
    let c2 = c2.clamp(-1.0, 1.0);
    let s2 = elbow.signum() * (1.0 - c2 * c2).sqrt();
    if s2.abs() < SINGULAR_SIN_Q2 {
        return Err(IkFail::Singular { sin_q2: s2 });
    }
    let q2 = s2.atan2(c2);
    let q1 = dy.atan2(dx) - (l2 * s2).atan2(l1 + l2 * c2);
    Ok((q1, q2))
}

/// `|sin q2|` of a two-link arm reaching from `base` to `target` (`None` when out of reach):
/// the distance from a stretched or folded elbow, without the singularity check.
pub fn two_link_sin_q2(base: [f64; 2], target: [f64; 2], l1: f64, l2: f64) -> Option<f64> {
    let (dx, dy) = (target[0] - base[0], target[1] - base[1]);
    let c2 = (dx * dx + dy * dy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if !c2.is_finite() || !(-1.0 - 1e-12..=1.0 + 1e-12).contains(&c2) {
        return None;
    }
    let c2 = c2.clamp(-1.0, 1.0);
    Some((1.0 - c2 * c2).sqrt())
}

/// Wrap an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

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

/// A robot model.
#[derive(Debug, Clone, PartialEq)]
pub enum Model {
    /// A serial planar arm and how its paths are read.
    Serial { arm: SerialArm, space: PathSpace },
    /// The paper's two 3-link arms holding one payload.
    DualArm(DualArm),
}

/// Preallocated buffers for a model's forward dynamics.
#[derive(Debug)]
pub struct ModelWorkspace {
    serial: Option<SerialWorkspace>,
}

/// Largest number of joints reported by the encoders.
pub const MAX_JOINTS: usize = 12;

impl Model {
    /// Number of equations `n` (= generalized coordinates).
    pub fn n(&self) -> usize {
        match self {
            Model::Serial { arm, .. } => arm.n(),
            Model::DualArm(_) => 3,
        }
    }

    /// Number of actuators `m`.
    pub fn m(&self) -> usize {
        match self {
            Model::Serial { arm, .. } => arm.n(),
            Model::DualArm(_) => 6,
        }
    }

    /// Number of measured joints.
    pub fn joints(&self) -> usize {
        self.m()
    }

    /// Dimension a path for this model must have.
    pub fn path_dim(&self) -> usize {
        match self {
            Model::Serial { arm, .. } => arm.n(),
            Model::DualArm(_) => 3,
        }
    }

    /// Lower torque limits, N m.
    pub fn tau_min(&self) -> &[f64] {
        match self {
            Model::Serial { arm, .. } => &arm.tau_min[..arm.n()],
            Model::DualArm(d) => &d.tau_min,
        }
    }

    /// Upper torque limits, N m.
    pub fn tau_max(&self) -> &[f64] {
        match self {
            Model::Serial { arm, .. } => &arm.tau_max[..arm.n()],
            Model::DualArm(d) => &d.tau_max,
        }
    }

    /// A forward-dynamics workspace sized for this model.
    pub fn workspace(&self) -> ModelWorkspace {
        ModelWorkspace {
            serial: match self {
                Model::Serial { arm, .. } => Some(SerialWorkspace::new(arm.n())),
                Model::DualArm(_) => None,
            },
        }
    }

    /// Check that a path fits this model.
    pub fn check_path(&self, path: &Path) -> Result<(), KinematicsError> {
        if path.dim() != self.path_dim() {
            return Err(KinematicsError::PathDimension {
                expected: self.path_dim(),
                got: path.dim(),
            });
        }
        if let Model::Serial {
            arm,
            space: PathSpace::Task,
        } = self
        {
            if !(2..=3).contains(&arm.n()) {
                return Err(KinematicsError::TaskSpaceUnsupported { links: arm.n() });
            }
        }
        Ok(())
    }

    /// Generalized coordinates `g(s)`, `g'(s)`, `g''(s)` for a path point at `s`.
    pub fn gen_on_path(&self, p: &PathPoint, s: f64) -> Result<GenPoint, KinematicsError> {
        let n = self.n();
        if p.dim != self.path_dim() {
            return Err(KinematicsError::PathDimension {
                expected: self.path_dim(),
                got: p.dim,
            });
        }
        let mut out = GenPoint {
            n,
            g: [0.0; MAX_DOF],
            dg: [0.0; MAX_DOF],
            ddg: [0.0; MAX_DOF],
        };
        match self {
            Model::Serial {
                arm,
                space: PathSpace::Task,
            } => {
                arm.task_to_joint(
                    &p.x,
                    &p.dx,
                    &p.ddx,
                    s,
                    &mut out.g,
                    &mut out.dg,
                    &mut out.ddg,
                )?;
            }
            Model::Serial {
                space: PathSpace::Joint,
                ..
            }
            | Model::DualArm(_) => {
                out.g[..n].copy_from_slice(&p.x[..n]);
                out.dg[..n].copy_from_slice(&p.dx[..n]);
                out.ddg[..n].copy_from_slice(&p.ddx[..n]);
                if let Model::DualArm(d) = self {
                    // Both arms must reach the pose: checked here so that a path through an
                    // unreachable or singular pose fails with the s where it does.
                    let mut q = [0.0; 6];
                    d.inverse_kinematics(&p.x[..3], s, &mut q)?;
                }
            }
        }
        Ok(out)
    }

    /// Inverse dynamics in generalized coordinates: `M(g) gdd + C(g, gd) gd + gs * G(g)`.
    pub fn inverse_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        gdd: &[f64],
        gravity_scale: f64,
        s: f64,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        match self {
            Model::Serial { arm, .. } => {
                arm.inverse_dynamics(g, gd, gdd, gravity_scale, out);
                Ok(())
            }
            Model::DualArm(d) => d.inverse_dynamics(g, gd, gdd, gravity_scale, s, out),
        }
    }

    /// The input matrix `B(g)` (row-major `n x m`).
    pub fn input_matrix(
        &self,
        g: &[f64],
        s: f64,
        b: &mut [[f64; MAX_DOF]; MAX_DOF],
    ) -> Result<(), KinematicsError> {
        match self {
            Model::Serial { arm, .. } => {
                for (i, row) in b.iter_mut().enumerate().take(arm.n()) {
                    row.fill(0.0);
                    row[i] = 1.0;
                }
                Ok(())
            }
            Model::DualArm(d) => d.input_matrix(g, s, b),
        }
    }

    /// Coefficients `c, d, e, B` of equation (7) at `s`.
    pub fn path_coeffs(
        &self,
        path: &Path,
        s: f64,
        out: &mut PathCoeffs,
    ) -> Result<(), KinematicsError> {
        let mut p = PathPoint::zeros(path.dim());
        path.eval(s, &mut p);
        self.path_coeffs_at(&p, s, out)
    }

    /// Coefficients of equation (7) for an already evaluated path point.
    pub fn path_coeffs_at(
        &self,
        p: &PathPoint,
        s: f64,
        out: &mut PathCoeffs,
    ) -> Result<(), KinematicsError> {
        out.n = self.n();
        out.m = self.m();
        match self {
            Model::DualArm(d) => d.path_coeffs(&p.x[..3], &p.dx[..3], &p.ddx[..3], s, out),
            Model::Serial { .. } => {
                let gp = self.gen_on_path(p, s)?;
                let z = [0.0; MAX_DOF];
                self.inverse_dynamics(&gp.g, &z, &gp.dg, 0.0, s, &mut out.c)?;
                self.inverse_dynamics(&gp.g, &gp.dg, &gp.ddg, 0.0, s, &mut out.d)?;
                self.inverse_dynamics(&gp.g, &z, &z, 1.0, s, &mut out.e)?;
                self.input_matrix(&gp.g, s, &mut out.b)
            }
        }
    }

    /// Forward dynamics: `gdd` from `g`, `gd` and the actuator torques.
    pub fn forward_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        tau: &[f64],
        ws: &mut ModelWorkspace,
        gdd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        match self {
            Model::Serial { arm, .. } => {
                let ok = match ws.serial.as_mut() {
                    Some(w) => arm.forward_dynamics(g, gd, tau, w, gdd),
                    None => false,
                };
                if ok {
                    Ok(())
                } else {
                    Err(KinematicsError::NotFinite {
                        what: "serial mass matrix factorization",
                        s: f64::NAN,
                    })
                }
            }
            Model::DualArm(d) => d.forward_dynamics(g, gd, tau, gdd),
        }
    }

    /// Total mechanical energy (J) at `g`, `gd`.
    pub fn energy(&self, g: &[f64], gd: &[f64]) -> Result<f64, KinematicsError> {
        match self {
            Model::Serial { arm, .. } => Ok(arm.energy(g, gd)),
            Model::DualArm(d) => d.energy(g, gd),
        }
    }

    /// Joint positions and velocities (what encoders report) from generalized coordinates.
    pub fn joints_from_gen(
        &self,
        g: &[f64],
        gd: &[f64],
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        match self {
            Model::Serial { arm, .. } => {
                let n = arm.n();
                q[..n].copy_from_slice(&g[..n]);
                qd[..n].copy_from_slice(&gd[..n]);
                Ok(())
            }
            Model::DualArm(d) => d.joints_from_pose(g, gd, q, qd),
        }
    }

    /// Path-space coordinates and their rates (`X`, `Xdot`: what `f(s)` describes) from the
    /// measured joints: forward kinematics (dual arm: the left arm's grasp; serial task space:
    /// the tip), or the joints themselves for a joint-space path.
    pub fn path_coords_from_joints(&self, q: &[f64], qd: &[f64], x: &mut [f64], xd: &mut [f64]) {
        match self {
            Model::Serial {
                arm,
                space: PathSpace::Joint,
            } => {
                let n = arm.n();
                x[..n].copy_from_slice(&q[..n]);
                xd[..n].copy_from_slice(&qd[..n]);
            }
            Model::Serial {
                arm,
                space: PathSpace::Task,
            } => {
                let pose = arm.chain.tool_pose(q);
                let (v, _) = arm.chain.tool_rates(q, qd);
                x[0] = pose.p[0];
                x[1] = pose.p[1];
                xd[0] = v[0];
                xd[1] = v[1];
                if arm.n() == 3 {
                    x[2] = pose.theta;
                    xd[2] = v[2];
                }
            }
            Model::DualArm(d) => d.pose_from_joints(q, qd, x, xd),
        }
    }
}

/// Smallest `|sin q2|` over the arms at path parameter `s` (how far from a stretched or
/// folded elbow); `None` for joint-space paths, which have no inverse kinematics.
pub fn singularity_margin(model: &Model, path: &Path, s: f64) -> Option<f64> {
    let mut p = PathPoint::zeros(path.dim());
    path.eval(s, &mut p);
    match model {
        Model::Serial {
            space: PathSpace::Joint,
            ..
        } => None,
        Model::Serial {
            arm,
            space: PathSpace::Task,
        } => {
            let ch = &arm.chain;
            let target = if arm.n() == 3 {
                let (st, ct) = p.x[2].sin_cos();
                [p.x[0] - ch.tool * ct, p.x[1] - ch.tool * st]
            } else {
                [p.x[0], p.x[1]]
            };
            two_link_sin_q2(ch.base, target, ch.links[0].length, ch.links[1].length)
        }
        Model::DualArm(d) => {
            let mut worst = f64::INFINITY;
            for a in 0..2 {
                let ch = &d.arms[a];
                let m = two_link_sin_q2(
                    ch.base,
                    d.wrist(a, &p.x[..3]),
                    ch.links[0].length,
                    ch.links[1].length,
                )?;
                worst = worst.min(m);
            }
            Some(worst)
        }
    }
}

/// Scan a path on `samples + 1` evenly spaced points for kinematic errors, and refine every
/// local minimum of the singularity margin between samples (a path can pass a stretched or
/// folded elbow between two grid points); returns the first failure, which names the `s`.
pub fn check_path_kinematics(
    model: &Model,
    path: &Path,
    samples: usize,
) -> Result<(), KinematicsError> {
    model.check_path(path)?;
    let mut p = PathPoint::zeros(path.dim());
    let mut coeffs = PathCoeffs::zeros(model.n(), model.m());
    let samples = samples.max(2);
    let grid = |i: usize| path.s0() + (path.sf() - path.s0()) * i as f64 / samples as f64;
    let mut margins = [f64::INFINITY; 3];
    for i in 0..=samples {
        let s = grid(i);
        path.eval(s, &mut p);
        model.path_coeffs_at(&p, s, &mut coeffs)?;
        margins = [
            margins[1],
            margins[2],
            singularity_margin(model, path, s).unwrap_or(f64::INFINITY),
        ];
        if i >= 2 && margins[1] <= margins[0] && margins[1] <= margins[2] && margins[1].is_finite()
        {
            // Golden-section search for the smallest margin in [s_{i-2}, s_i].
            let (mut lo, mut hi) = (grid(i - 2), s);
            let phi = 0.5 * (5f64.sqrt() - 1.0);
            let f = |s: f64| singularity_margin(model, path, s).unwrap_or(f64::INFINITY);
            for _ in 0..80 {
                let a = hi - phi * (hi - lo);
                let b = lo + phi * (hi - lo);
                if f(a) < f(b) { hi = b } else { lo = a }
            }
            let sm = 0.5 * (lo + hi);
            if f(sm) < SINGULAR_SIN_Q2 {
                path.eval(sm, &mut p);
                model.path_coeffs_at(&p, sm, &mut coeffs)?;
                // Refinement got close but the exact point is between floats: report it anyway.
                let pose = [p.x[0], p.x[1], if p.dim > 2 { p.x[2] } else { 0.0 }];
                let arm = if matches!(model, Model::DualArm(_)) {
                    "dual"
                } else {
                    "arm"
                };
                return Err(KinematicsError::Singular {
                    arm,
                    pose,
                    s: sm,
                    sin_q2: f(sm),
                });
            }
        }
    }
    Ok(())
}
