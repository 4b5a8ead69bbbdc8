//! The robot models behind one enum ([`Model`]): equation (7) for each, forward dynamics,
//! energy, and the map between joints and path coordinates.
//!
//! [`Model::Arm3d`], a serial arm in 3D from URDF, takes joint-space paths (`q = f(s)`, path
//! dimension = number of joints) or task-space paths of its tool ([`Arm3dSpace::Tool`],
//! [`crate::model::tool_path`]: position and roll-pitch-yaw, turned into `q(s)` by damped
//! least squares); its coefficients come from three RNEA passes on one set of joint
//! transforms ([`Arm3d::path_coeffs`]). Its `&self` evaluations (coefficients, inverse
//! dynamics) use an [`Arm3dWorkspace`] on the stack (fixed-size arrays, about 3 kB: no heap),
//! its forward dynamics the one in [`ModelWorkspace`].

use super::arm3d::{Arm3d, Arm3dWorkspace};
use super::coeffs::{GenPoint, MAX_DOF, PathCoeffs};
use super::dual_arm::{DualArm, DualArmCache};
use super::kinematics::KinematicsError;
use super::serial::{PathSpace, SerialArm, SerialWorkspace};
use super::tool_path::{ToolPath, rpy_of, rpy_rates};
use crate::path::{Path, PathPoint};

/// How a 3D arm's path is read.
#[derive(Debug, Clone, PartialEq)]
pub enum Arm3dSpace {
    /// Joint positions, one coordinate per joint.
    Joint,
    /// The tool's position (and orientation), with the inverse kinematics' continuation
    /// table along the scenario's path.
    Tool(Box<ToolPath>),
}

/// A robot model.
#[derive(Debug, Clone, PartialEq)]
#[expect(
    clippy::large_enum_variant,
    reason = "built once per process and never moved in the control loop; both variants are \
              fixed-size arrays by design (no heap on the 1 kHz path)"
)]
pub enum Model {
    /// A serial planar arm and how its paths are read.
    Serial { arm: SerialArm, space: PathSpace },
    /// The paper's two 3-link arms holding one payload.
    DualArm(DualArm),
    /// A serial arm in 3D loaded from URDF (`B = I`; paths in joint or task space).
    Arm3d { arm: Arm3d, space: Arm3dSpace },
}

/// Preallocated buffers for a model's forward dynamics, and the dual arm's last pose
/// ([`DualArmCache`]: what a repeated evaluation at the same pose reuses).
#[derive(Debug)]
pub struct ModelWorkspace {
    serial: Option<SerialWorkspace>,
    dual: DualArmCache,
    arm3d: Arm3dWorkspace,
}

impl Model {
    /// Number of equations `n` (= generalized coordinates).
    pub fn n(&self) -> usize {
        match self {
            Model::Serial { arm, .. } => arm.n(),
            Model::DualArm(_) => 3,
            Model::Arm3d { arm, .. } => arm.n(),
        }
    }

    /// Number of actuators `m`.
    pub fn m(&self) -> usize {
        match self {
            Model::Serial { arm, .. } => arm.n(),
            Model::DualArm(_) => 6,
            Model::Arm3d { arm, .. } => arm.n(),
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
            Model::Arm3d {
                space: Arm3dSpace::Tool(tool),
                ..
            } => tool.dim(),
            Model::Arm3d { arm, .. } => arm.n(),
        }
    }

    /// Whether the path coordinates are the generalized coordinates (the dual arm's pose, a
    /// joint-space path), so that a correction in path coordinates is one in `g`.
    pub fn path_is_gen(&self) -> bool {
        matches!(
            self,
            Model::DualArm(_)
                | Model::Serial {
                    space: PathSpace::Joint,
                    ..
                }
                | Model::Arm3d {
                    space: Arm3dSpace::Joint,
                    ..
                }
        )
    }

    /// Path coordinates that are angles read back from a rotation (`(-pi, pi]`), which a
    /// projection onto the path unwraps to the path's own branch: a 3D arm's tool roll and
    /// yaw.
    pub fn wrapped_path_coords(&self) -> &'static [usize] {
        match self {
            Model::Arm3d {
                space: Arm3dSpace::Tool(tool),
                ..
            } if tool.dim() == 6 => &[3, 5],
            _ => &[],
        }
    }

    /// Whether the generalized coordinates are the joint positions (serial arms: then
    /// `g(s)`, `g'(s)`, `g''(s)` are `q(s)`, `q'(s)`, `q''(s)`, what joint velocity and
    /// acceleration limits constrain).
    pub fn gen_are_joints(&self) -> bool {
        !matches!(self, Model::DualArm(_))
    }

    /// Joint velocity limits (rad/s or m/s), one per joint, `None` where there is none; the
    /// dual arm has none (its joints are not its generalized coordinates).
    pub fn velocity_limits(&self) -> [Option<f64>; MAX_DOF] {
        let mut v = [None; MAX_DOF];
        match self {
            Model::Arm3d { arm, .. } => {
                for (k, out) in v.iter_mut().enumerate().take(arm.n()) {
                    *out = arm.limits(k).velocity;
                }
            }
            Model::Serial { arm, .. } => v[..arm.n()].copy_from_slice(&arm.velocity[..arm.n()]),
            Model::DualArm(_) => {}
        }
        v
    }

    /// Joint acceleration limits (rad/s^2 or m/s^2), as [`Model::velocity_limits`].
    pub fn acceleration_limits(&self) -> [Option<f64>; MAX_DOF] {
        let mut v = [None; MAX_DOF];
        match self {
            Model::Arm3d { arm, .. } => {
                for (k, out) in v.iter_mut().enumerate().take(arm.n()) {
                    *out = arm.limits(k).acceleration;
                }
            }
            Model::Serial { arm, .. } => {
                v[..arm.n()].copy_from_slice(&arm.acceleration[..arm.n()]);
            }
            Model::DualArm(_) => {}
        }
        v
    }

    /// Lower torque limits, N m.
    pub fn tau_min(&self) -> &[f64] {
        match self {
            Model::Serial { arm, .. } => &arm.tau_min[..arm.n()],
            Model::DualArm(d) => &d.tau_min,
            Model::Arm3d { arm, .. } => arm.tau_min(),
        }
    }

    /// Upper torque limits, N m.
    pub fn tau_max(&self) -> &[f64] {
        match self {
            Model::Serial { arm, .. } => &arm.tau_max[..arm.n()],
            Model::DualArm(d) => &d.tau_max,
            Model::Arm3d { arm, .. } => arm.tau_max(),
        }
    }

    /// A forward-dynamics workspace sized for this model.
    pub fn workspace(&self) -> ModelWorkspace {
        ModelWorkspace {
            serial: match self {
                Model::Serial { arm, .. } => Some(SerialWorkspace::new(arm.n())),
                Model::DualArm(_) | Model::Arm3d { .. } => None,
            },
            dual: DualArmCache::default(),
            arm3d: Arm3dWorkspace::default(),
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
            && !(2..=3).contains(&arm.n())
        {
            return Err(KinematicsError::TaskSpaceUnsupported { links: arm.n() });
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
            Model::Arm3d {
                space: Arm3dSpace::Tool(tool),
                arm,
            } => return tool.joint_point(arm, p, s),
            Model::Serial {
                space: PathSpace::Joint,
                ..
            }
            | Model::Arm3d {
                space: Arm3dSpace::Joint,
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
            Model::Arm3d { arm, .. } => {
                let mut ws = Arm3dWorkspace::default();
                let grav = arm.gravity() * gravity_scale;
                arm.rnea(&mut ws, g, gd, gdd, &grav, out);
                Ok(())
            }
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
            Model::Serial { .. } | Model::Arm3d { .. } => {
                for (i, row) in b.iter_mut().enumerate().take(self.n()) {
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
            Model::Arm3d { .. } => {
                let gp = self.gen_on_path(p, s)?;
                self.arm3d_coeffs_of(&gp, s, out)
            }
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

    /// A 3D arm's `c, d, e, B` from its joint path at `s` (`gp`, from [`Model::gen_on_path`]):
    /// [`Model::path_coeffs_at`] after its inverse kinematics, for a caller that needs `gp`
    /// too (the path check). A no-op for the other models (`out` untouched).
    pub(crate) fn arm3d_coeffs_of(
        &self,
        gp: &GenPoint,
        s: f64,
        out: &mut PathCoeffs,
    ) -> Result<(), KinematicsError> {
        let Model::Arm3d { arm, .. } = self else {
            return Ok(());
        };
        out.n = self.n();
        out.m = self.m();
        let mut ws = Arm3dWorkspace::default();
        arm.path_coeffs(
            &mut ws, &gp.g, &gp.dg, &gp.ddg, &mut out.c, &mut out.d, &mut out.e,
        );
        for (k, v) in [&out.c, &out.d, &out.e].iter().enumerate() {
            if !v[..arm.n()].iter().all(|x| x.is_finite()) {
                return Err(KinematicsError::NotFinite {
                    what: ["c(s)", "d(s)", "e(s)"][k],
                    s,
                });
            }
        }
        self.input_matrix(&gp.g, s, &mut out.b)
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
            Model::DualArm(d) => d.forward_dynamics_cached(g, gd, tau, &mut ws.dual, gdd),
            Model::Arm3d { arm, .. } => {
                if arm.forward_dynamics(&mut ws.arm3d, g, gd, tau, gdd) {
                    Ok(())
                } else {
                    Err(KinematicsError::NotFinite {
                        what: "3D arm forward dynamics",
                        s: f64::NAN,
                    })
                }
            }
        }
    }

    /// Total mechanical energy (J) at `g`, `gd`.
    pub fn energy(&self, g: &[f64], gd: &[f64]) -> Result<f64, KinematicsError> {
        match self {
            Model::Serial { arm, .. } => Ok(arm.energy(g, gd)),
            Model::DualArm(d) => d.energy(g, gd),
            Model::Arm3d { arm, .. } => {
                let (k, p) = arm.energy(g, gd);
                Ok(k + p)
            }
        }
    }

    /// [`Model::energy`] reusing (and filling) `ws`'s pose cache.
    pub fn energy_cached(
        &self,
        g: &[f64],
        gd: &[f64],
        ws: &mut ModelWorkspace,
    ) -> Result<f64, KinematicsError> {
        match self {
            Model::Serial { .. } | Model::Arm3d { .. } => self.energy(g, gd),
            Model::DualArm(d) => d.energy_cached(g, gd, &mut ws.dual),
        }
    }

    /// [`Model::joints_from_gen`] reusing (and filling) `ws`'s pose cache.
    pub fn joints_from_gen_cached(
        &self,
        g: &[f64],
        gd: &[f64],
        ws: &mut ModelWorkspace,
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        match self {
            Model::DualArm(d) => d.joints_from_pose_cached(g, gd, &mut ws.dual, q, qd),
            Model::Serial { .. } | Model::Arm3d { .. } => self.joints_from_gen(g, gd, q, qd),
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
            Model::Serial { .. } | Model::Arm3d { .. } => {
                let n = self.n();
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
                space: PathSpace::Joint,
                ..
            }
            | Model::Arm3d {
                space: Arm3dSpace::Joint,
                ..
            } => {
                let n = self.n();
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
            Model::Arm3d {
                arm,
                space: Arm3dSpace::Tool(tool),
            } => {
                let mut jac = super::arm3d::Jacobian::zeros();
                let pose = arm.jacobian(q, &mut jac);
                let n = arm.n();
                let mut twist = [0.0; 6];
                for (r, t) in twist.iter_mut().enumerate() {
                    *t = (0..n).map(|k| jac[(r, k)] * qd[k]).sum();
                }
                x[..3].copy_from_slice(pose.pos.as_slice());
                xd[..3].copy_from_slice(&twist[..3]);
                if tool.dim() == 6 {
                    let rpy = rpy_of(&pose.rot);
                    let w = super::spatial::Vec3::new(twist[3], twist[4], twist[5]);
                    x[3..6].copy_from_slice(&rpy);
                    xd[3..6].copy_from_slice(&rpy_rates(rpy, &w));
                }
            }
            Model::DualArm(d) => d.pose_from_joints(q, qd, x, xd),
        }
    }
}
