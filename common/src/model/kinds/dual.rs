//! The paper's two planar 3-link arms holding one payload ([`DualArm`]): `n = 3` generalized
//! coordinates (the payload's pose `(x, y, phi)`, the path's own coordinates), `m = 6`
//! actuators, both arms slaved to the payload by the rigid grasp.

use crate::model::coeffs::{GenPoint, MAX_DOF, PathCoeffs};
use crate::model::dual_arm::{DualArm, DualArmCache};
use crate::model::kinematics::{KinematicsError, two_link_sin_q2};
use crate::model::robot::{Drawing, MAX_DRAWN_SEGMENTS, Model, ModelWorkspace, Robot};
use crate::path::PathPoint;

impl Model {
    /// The model of the paper's dual arm.
    pub fn dual_arm(d: DualArm) -> Self {
        Model::new(d)
    }
}

impl Robot for DualArm {
    fn n(&self) -> usize {
        3
    }

    fn m(&self) -> usize {
        6
    }

    fn path_dim(&self) -> usize {
        3
    }

    fn path_is_gen(&self) -> bool {
        true
    }

    /// The joints are not the generalized coordinates (the payload's pose is).
    fn gen_are_joints(&self) -> bool {
        false
    }

    fn input_is_identity(&self) -> bool {
        false
    }

    fn tau_min(&self) -> &[f64] {
        &self.tau_min
    }

    fn tau_max(&self) -> &[f64] {
        &self.tau_max
    }

    fn workspace(&self) -> ModelWorkspace {
        ModelWorkspace::new(DualArmCache::default())
    }

    /// The pose itself; both arms must reach it, so that a path through an unreachable or
    /// singular pose fails with the `s` where it does.
    fn gen_on_path(&self, p: &PathPoint, s: f64) -> Result<GenPoint, KinematicsError> {
        let mut out = GenPoint {
            n: 3,
            g: [0.0; MAX_DOF],
            dg: [0.0; MAX_DOF],
            ddg: [0.0; MAX_DOF],
        };
        out.g[..3].copy_from_slice(&p.x[..3]);
        out.dg[..3].copy_from_slice(&p.dx[..3]);
        out.ddg[..3].copy_from_slice(&p.ddx[..3]);
        let mut q = [0.0; 6];
        self.inverse_kinematics(&p.x[..3], s, &mut q)?;
        Ok(out)
    }

    fn inverse_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        gdd: &[f64],
        gravity_scale: f64,
        s: f64,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        DualArm::inverse_dynamics(self, g, gd, gdd, gravity_scale, s, out)
    }

    fn input_matrix(
        &self,
        g: &[f64],
        s: f64,
        b: &mut [[f64; MAX_DOF]; MAX_DOF],
    ) -> Result<(), KinematicsError> {
        DualArm::input_matrix(self, g, s, b)
    }

    fn path_coeffs_at(
        &self,
        p: &PathPoint,
        s: f64,
        out: &mut PathCoeffs,
    ) -> Result<GenPoint, KinematicsError> {
        self.path_coeffs(&p.x[..3], &p.dx[..3], &p.ddx[..3], s, out)?;
        let mut gp = GenPoint {
            n: 3,
            g: [0.0; MAX_DOF],
            dg: [0.0; MAX_DOF],
            ddg: [0.0; MAX_DOF],
        };
        gp.g[..3].copy_from_slice(&p.x[..3]);
        gp.dg[..3].copy_from_slice(&p.dx[..3]);
        gp.ddg[..3].copy_from_slice(&p.ddx[..3]);
        Ok(gp)
    }

    fn forward_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        tau: &[f64],
        ws: &mut ModelWorkspace,
        gdd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let cache = ws
            .get_mut::<DualArmCache>()
            .ok_or(KinematicsError::NotFinite {
                what: "dual arm workspace",
                s: f64::NAN,
            })?;
        self.forward_dynamics_cached(g, gd, tau, cache, gdd)
    }

    fn energy(&self, g: &[f64], gd: &[f64]) -> Result<f64, KinematicsError> {
        DualArm::energy(self, g, gd)
    }

    fn energy_cached(
        &self,
        g: &[f64],
        gd: &[f64],
        ws: &mut ModelWorkspace,
    ) -> Result<f64, KinematicsError> {
        match ws.get_mut::<DualArmCache>() {
            Some(cache) => DualArm::energy_cached(self, g, gd, cache),
            None => DualArm::energy(self, g, gd),
        }
    }

    fn joints_from_gen(
        &self,
        g: &[f64],
        gd: &[f64],
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.joints_from_pose(g, gd, q, qd)
    }

    fn joints_from_gen_cached(
        &self,
        g: &[f64],
        gd: &[f64],
        ws: &mut ModelWorkspace,
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        match ws.get_mut::<DualArmCache>() {
            Some(cache) => self.joints_from_pose_cached(g, gd, cache, q, qd),
            None => self.joints_from_pose(g, gd, q, qd),
        }
    }

    /// The payload's pose from the left arm's grasp.
    fn path_coords_from_joints(&self, q: &[f64], qd: &[f64], x: &mut [f64], xd: &mut [f64]) {
        self.pose_from_joints(q, qd, x, xd);
    }

    /// The smaller elbow `|sin q2|` of the two arms.
    fn singularity_margin(&self, p: &PathPoint, _s: f64) -> Option<f64> {
        let mut worst = f64::INFINITY;
        for a in 0..2 {
            let ch = &self.arms[a];
            let m = two_link_sin_q2(
                ch.base,
                self.wrist(a, &p.x[..3]),
                ch.links[0].length,
                ch.links[1].length,
            )?;
            worst = worst.min(m);
        }
        Some(worst)
    }

    fn singular_at(&self, p: &PathPoint, s: f64, margin: f64) -> KinematicsError {
        KinematicsError::Singular {
            arm: "dual",
            pose: [p.x[0], p.x[1], p.x[2]],
            s,
            sin_q2: margin,
        }
    }

    fn drawing(&self, q: &[f64]) -> Option<Drawing> {
        if q.len() < 6 {
            return None;
        }
        let pts = self.arm_points(q);
        let mut segments = [[[0.0; 2]; 2]; MAX_DRAWN_SEGMENTS];
        let mut k = 0;
        for arm in &pts {
            for w in arm.windows(2) {
                if let Some(seg) = segments.get_mut(k) {
                    *seg = [w[0], w[1]];
                    k += 1;
                }
            }
        }
        Some(Drawing::Planar {
            segments,
            n_segments: k,
            payload: [pts[0][3], pts[1][3]],
        })
    }

    fn joint_names(&self) -> Vec<String> {
        [
            "left_q1", "left_q2", "left_q3", "right_q1", "right_q2", "right_q3",
        ]
        .iter()
        .map(|s| (*s).to_string())
        .collect()
    }
}
