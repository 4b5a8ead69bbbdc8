//! A fully actuated planar serial arm ([`PlanarArm`]: a [`SerialArm`] and how its paths are
//! read): `B = I`, generalized coordinates = joint angles; a task-space path is turned into
//! joint space by the arm's closed-form two-link inverse kinematics.

use crate::model::coeffs::{GenPoint, MAX_DOF};
use crate::model::kinematics::{KinematicsError, two_link_sin_q2};
use crate::model::robot::{Drawing, MAX_DRAWN_SEGMENTS, Model, ModelWorkspace, Robot};
use crate::model::serial::{PathSpace, SerialArm, SerialWorkspace};
use crate::path::{Path, PathPoint};

/// A planar serial arm and how its paths are read.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarArm {
    /// The arm.
    pub arm: SerialArm,
    /// Joint-space or task-space paths.
    pub space: PathSpace,
}

impl Model {
    /// The model of a planar serial arm.
    pub fn planar(arm: SerialArm, space: PathSpace) -> Self {
        Model::new(PlanarArm { arm, space })
    }
}

impl Robot for PlanarArm {
    fn n(&self) -> usize {
        self.arm.n()
    }

    fn m(&self) -> usize {
        self.arm.n()
    }

    fn path_dim(&self) -> usize {
        self.arm.n()
    }

    fn path_is_gen(&self) -> bool {
        self.space == PathSpace::Joint
    }

    fn velocity_limits(&self) -> [Option<f64>; MAX_DOF] {
        let mut v = [None; MAX_DOF];
        v[..self.arm.n()].copy_from_slice(&self.arm.velocity[..self.arm.n()]);
        v
    }

    fn acceleration_limits(&self) -> [Option<f64>; MAX_DOF] {
        let mut v = [None; MAX_DOF];
        v[..self.arm.n()].copy_from_slice(&self.arm.acceleration[..self.arm.n()]);
        v
    }

    fn tau_min(&self) -> &[f64] {
        &self.arm.tau_min[..self.arm.n()]
    }

    fn tau_max(&self) -> &[f64] {
        &self.arm.tau_max[..self.arm.n()]
    }

    fn workspace(&self) -> ModelWorkspace {
        ModelWorkspace::new(SerialWorkspace::new(self.arm.n()))
    }

    fn check_path_kind(&self, _path: &Path) -> Result<(), KinematicsError> {
        if self.space == PathSpace::Task && !(2..=3).contains(&self.arm.n()) {
            return Err(KinematicsError::TaskSpaceUnsupported {
                links: self.arm.n(),
            });
        }
        Ok(())
    }

    fn gen_on_path(&self, p: &PathPoint, s: f64) -> Result<GenPoint, KinematicsError> {
        let n = self.n();
        let mut out = GenPoint {
            n,
            g: [0.0; MAX_DOF],
            dg: [0.0; MAX_DOF],
            ddg: [0.0; MAX_DOF],
        };
        match self.space {
            PathSpace::Task => {
                self.arm.task_to_joint(
                    &p.x,
                    &p.dx,
                    &p.ddx,
                    s,
                    &mut out.g,
                    &mut out.dg,
                    &mut out.ddg,
                )?;
            }
            PathSpace::Joint => {
                out.g[..n].copy_from_slice(&p.x[..n]);
                out.dg[..n].copy_from_slice(&p.dx[..n]);
                out.ddg[..n].copy_from_slice(&p.ddx[..n]);
            }
        }
        Ok(out)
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
        self.arm.inverse_dynamics(g, gd, gdd, gravity_scale, out);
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
        let ok = match ws.get_mut::<SerialWorkspace>() {
            Some(w) => self.arm.forward_dynamics(g, gd, tau, w, gdd),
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

    fn energy(&self, g: &[f64], gd: &[f64]) -> Result<f64, KinematicsError> {
        Ok(self.arm.energy(g, gd))
    }

    /// Forward kinematics of the tip for a task-space path: `(x, y)`, and the last link's
    /// angle for 3 links.
    fn path_coords_from_joints(&self, q: &[f64], qd: &[f64], x: &mut [f64], xd: &mut [f64]) {
        if self.space == PathSpace::Joint {
            let n = self.n();
            x[..n].copy_from_slice(&q[..n]);
            xd[..n].copy_from_slice(&qd[..n]);
            return;
        }
        let pose = self.arm.chain.tool_pose(q);
        let (v, _) = self.arm.chain.tool_rates(q, qd);
        x[0] = pose.p[0];
        x[1] = pose.p[1];
        xd[0] = v[0];
        xd[1] = v[1];
        if self.arm.n() == 3 {
            x[2] = pose.theta;
            xd[2] = v[2];
        }
    }

    /// The elbow's `|sin q2|` of the task-space inverse kinematics.
    fn singularity_margin(&self, p: &PathPoint, _s: f64) -> Option<f64> {
        if self.space == PathSpace::Joint {
            return None;
        }
        let ch = &self.arm.chain;
        let target = if self.arm.n() == 3 {
            let (st, ct) = p.x[2].sin_cos();
            [p.x[0] - ch.tool * ct, p.x[1] - ch.tool * st]
        } else {
            [p.x[0], p.x[1]]
        };
        two_link_sin_q2(ch.base, target, ch.links[0].length, ch.links[1].length)
    }

    fn drawing(&self, q: &[f64]) -> Option<Drawing> {
        let n = self.arm.chain.n;
        if q.len() < n {
            return None;
        }
        let (pts, _) = self.arm.chain.joint_points(q);
        let n = n.min(MAX_DRAWN_SEGMENTS);
        let mut segments = [[[0.0; 2]; 2]; MAX_DRAWN_SEGMENTS];
        for k in 0..n {
            segments[k] = [pts[k], pts[k + 1]];
        }
        Some(Drawing::Planar {
            segments,
            n_segments: n,
            payload: [pts[n], pts[n]],
        })
    }
}
