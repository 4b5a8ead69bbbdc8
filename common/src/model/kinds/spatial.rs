//! A serial arm in 3D ([`SpatialArm`]: an [`Arm3d`], from URDF, and how its paths are read):
//! `B = I`, generalized coordinates = joint positions; paths in joint space (`q = f(s)`) or
//! in the tool's task space ([`Arm3dSpace::Tool`], [`crate::model::tool_path`]: position and
//! roll-pitch-yaw, turned into `q(s)` by damped least squares). Its coefficients come from
//! three RNEA passes on one set of joint transforms ([`Arm3d::path_coeffs`]). Its `&self`
//! evaluations use an [`Arm3dWorkspace`] on the stack (fixed-size arrays, about 3 kB: no
//! heap), its forward dynamics the one in the [`ModelWorkspace`].

use crate::model::arm3d::{Arm3d, Arm3dWorkspace, Jacobian};
use crate::model::coeffs::{GenPoint, MAX_DOF, MassMatrix, PathCoeffs};
use crate::model::kinematics::{KinematicsError, SINGULAR_SIN_Q2};
use crate::model::robot::{Drawing, Model, ModelWorkspace, Robot};
use crate::model::spatial::{Pose, Vec3};
use crate::model::tool_path::{ToolPath, inverse_condition, rpy_of, rpy_rates};
use crate::path::PathPoint;

/// How a 3D arm's path is read.
#[derive(Debug, Clone, PartialEq)]
pub enum Arm3dSpace {
    /// Joint positions, one coordinate per joint.
    Joint,
    /// The tool's position (and orientation), with the inverse kinematics' continuation
    /// table along the scenario's path.
    Tool(Box<ToolPath>),
}

/// A serial arm in 3D and how its paths are read.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialArm {
    /// The arm.
    pub arm: Arm3d,
    /// Joint-space or tool paths.
    pub space: Arm3dSpace,
}

impl Model {
    /// The model of a serial arm in 3D.
    pub fn spatial(arm: Arm3d, space: Arm3dSpace) -> Self {
        Model::new(SpatialArm { arm, space })
    }
}

impl SpatialArm {
    /// `c, d, e, B` from the joint path at `s` (`gp`): three RNEA passes.
    fn coeffs_of(
        &self,
        gp: &GenPoint,
        s: f64,
        out: &mut PathCoeffs,
    ) -> Result<(), KinematicsError> {
        let arm = &self.arm;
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
}

impl Robot for SpatialArm {
    fn n(&self) -> usize {
        self.arm.n()
    }

    fn m(&self) -> usize {
        self.arm.n()
    }

    fn path_dim(&self) -> usize {
        match &self.space {
            Arm3dSpace::Tool(tool) => tool.dim(),
            Arm3dSpace::Joint => self.arm.n(),
        }
    }

    fn path_is_gen(&self) -> bool {
        self.space == Arm3dSpace::Joint
    }

    /// The tool's roll and yaw (read back from a rotation).
    fn wrapped_path_coords(&self) -> &'static [usize] {
        match &self.space {
            Arm3dSpace::Tool(tool) if tool.dim() == 6 => &[3, 5],
            _ => &[],
        }
    }

    fn velocity_limits(&self) -> [Option<f64>; MAX_DOF] {
        let mut v = [None; MAX_DOF];
        for (k, out) in v.iter_mut().enumerate().take(self.arm.n()) {
            *out = self.arm.limits(k).velocity;
        }
        v
    }

    fn acceleration_limits(&self) -> [Option<f64>; MAX_DOF] {
        let mut v = [None; MAX_DOF];
        for (k, out) in v.iter_mut().enumerate().take(self.arm.n()) {
            *out = self.arm.limits(k).acceleration;
        }
        v
    }

    fn tau_min(&self) -> &[f64] {
        self.arm.tau_min()
    }

    fn tau_max(&self) -> &[f64] {
        self.arm.tau_max()
    }

    fn workspace(&self) -> ModelWorkspace {
        ModelWorkspace::new(Arm3dWorkspace::default())
    }

    fn gen_on_path(&self, p: &PathPoint, s: f64) -> Result<GenPoint, KinematicsError> {
        match &self.space {
            Arm3dSpace::Tool(tool) => tool.joint_point(&self.arm, p, s),
            Arm3dSpace::Joint => {
                let n = self.n();
                let mut out = GenPoint {
                    n,
                    g: [0.0; MAX_DOF],
                    dg: [0.0; MAX_DOF],
                    ddg: [0.0; MAX_DOF],
                };
                out.g[..n].copy_from_slice(&p.x[..n]);
                out.dg[..n].copy_from_slice(&p.dx[..n]);
                out.ddg[..n].copy_from_slice(&p.ddx[..n]);
                Ok(out)
            }
        }
    }

    fn inverse_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        gdd: &[f64],
        gravity_scale: f64,
        _s: f64,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let mut ws = Arm3dWorkspace::default();
        let grav = self.arm.gravity() * gravity_scale;
        self.arm.rnea(&mut ws, g, gd, gdd, &grav, out);
        Ok(())
    }

    fn path_coeffs_at(
        &self,
        p: &PathPoint,
        s: f64,
        out: &mut PathCoeffs,
    ) -> Result<GenPoint, KinematicsError> {
        let gp = self.gen_on_path(p, s)?;
        self.coeffs_of(&gp, s, out)?;
        Ok(gp)
    }

    /// By CRBA.
    fn mass_matrix(
        &self,
        g: &[f64],
        _s: f64,
        ws: &mut ModelWorkspace,
        out: &mut MassMatrix,
    ) -> Result<(), KinematicsError> {
        let n = self.arm.n();
        let mut m = MassMatrix::identity();
        match ws.get_mut::<Arm3dWorkspace>() {
            Some(w) => self.arm.mass_matrix(w, g, &mut m),
            None => self
                .arm
                .mass_matrix(&mut Arm3dWorkspace::default(), g, &mut m),
        }
        out.view_mut((0, 0), (n, n))
            .copy_from(&m.view((0, 0), (n, n)));
        Ok(())
    }

    fn forward_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        tau: &[f64],
        ws: &mut ModelWorkspace,
        gdd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let ok = match ws.get_mut::<Arm3dWorkspace>() {
            Some(w) => self.arm.forward_dynamics(w, g, gd, tau, gdd),
            None => false,
        };
        if ok {
            Ok(())
        } else {
            Err(KinematicsError::NotFinite {
                what: "3D arm forward dynamics",
                s: f64::NAN,
            })
        }
    }

    fn energy(&self, g: &[f64], gd: &[f64]) -> Result<f64, KinematicsError> {
        let (k, p) = self.arm.energy(g, gd);
        Ok(k + p)
    }

    /// The tool's position and roll-pitch-yaw, and their rates, for a tool path.
    fn path_coords_from_joints(&self, q: &[f64], qd: &[f64], x: &mut [f64], xd: &mut [f64]) {
        let Arm3dSpace::Tool(tool) = &self.space else {
            let n = self.n();
            x[..n].copy_from_slice(&q[..n]);
            xd[..n].copy_from_slice(&qd[..n]);
            return;
        };
        let arm = &self.arm;
        let mut jac = Jacobian::zeros();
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
            let w = Vec3::new(twist[3], twist[4], twist[5]);
            x[3..6].copy_from_slice(&rpy);
            xd[3..6].copy_from_slice(&rpy_rates(rpy, &w));
        }
    }

    /// The tool Jacobian's `sigma_min / sigma_max` (0 where the inverse kinematics fails).
    fn singularity_margin(&self, p: &PathPoint, s: f64) -> Option<f64> {
        let Arm3dSpace::Tool(tool) = &self.space else {
            return None;
        };
        Some(match self.gen_on_path(p, s) {
            Ok(gp) => inverse_condition(&self.arm, &gp.g, tool.dim()),
            Err(_) => 0.0,
        })
    }

    /// One inverse kinematics for the coefficients, the joint position limits and the margin
    /// (a pure function of the point: the same bits as three); a tool that is singular at a
    /// sample fails there.
    fn check_sample(
        &self,
        p: &PathPoint,
        s: f64,
        coeffs: &mut PathCoeffs,
    ) -> Result<f64, KinematicsError> {
        let gp = self.gen_on_path(p, s)?;
        self.coeffs_of(&gp, s, coeffs)?;
        for (k, j) in self.arm.joints().iter().enumerate() {
            let q = gp.g[k];
            if !(j.limits.lower..=j.limits.upper).contains(&q) {
                return Err(KinematicsError::JointLimit {
                    joint: k,
                    q,
                    lower: j.limits.lower,
                    upper: j.limits.upper,
                    s,
                });
            }
        }
        let margin = match &self.space {
            Arm3dSpace::Tool(tool) => inverse_condition(&self.arm, &gp.g, tool.dim()),
            Arm3dSpace::Joint => f64::INFINITY,
        };
        if margin < SINGULAR_SIN_Q2 {
            return Err(KinematicsError::ToolSingular {
                s,
                inverse_condition: margin,
            });
        }
        Ok(margin)
    }

    fn singular_at(&self, _p: &PathPoint, s: f64, margin: f64) -> KinematicsError {
        KinematicsError::ToolSingular {
            s,
            inverse_condition: margin,
        }
    }

    fn drawing(&self, q: &[f64]) -> Option<Drawing> {
        let arm = &self.arm;
        let n = arm.n();
        if q.len() < n {
            return None;
        }
        let mut frames = [Pose::IDENTITY; MAX_DOF + 1];
        let tool = arm.link_frames(q, &mut frames);
        let mut points = [[0.0; 3]; MAX_DOF + 2];
        for (dst, f) in points.iter_mut().zip(&frames[..=n]) {
            *dst = [f.pos[0], f.pos[1], f.pos[2]];
        }
        points[n + 1] = [tool.pos[0], tool.pos[1], tool.pos[2]];
        let mut tool_axes = [[0.0; 3]; 3];
        for (k, axis) in tool_axes.iter_mut().enumerate() {
            *axis = [tool.rot[(0, k)], tool.rot[(1, k)], tool.rot[(2, k)]];
        }
        Some(Drawing::Spatial {
            points,
            n_points: n + 2,
            tool_axes,
        })
    }

    fn tool_point(&self, q: &[f64]) -> Option<[f64; 3]> {
        let n = self.arm.n();
        let p = self.arm.forward_kinematics(q.get(..n)?).pos;
        Some([p.x, p.y, p.z])
    }

    fn joint_names(&self) -> Vec<String> {
        self.arm.spec().joint_names.clone()
    }
}
