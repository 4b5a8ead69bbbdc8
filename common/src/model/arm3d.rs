//! A serial arm in 3D loaded from URDF ([`Arm3d`]): inverse dynamics by the recursive
//! Newton-Euler algorithm, the mass matrix by the composite-rigid-body algorithm, forward
//! dynamics by Cholesky, energy, forward kinematics of every link and of the tool, and the
//! tool's geometric Jacobian.
//!
//! Conventions:
//! - Frames: the base frame is the URDF root link's frame; body `k` (`k = 0 .. n-1`) is the
//!   child link of moving joint `k`, with fixed children merged in ([`crate::model::urdf`]);
//!   its frame is that joint's frame, where the joint axis is given. At `q = 0` the frames
//!   are where the URDF's origins put them. Joint `k` moves body `k` relative to body
//!   `k - 1` (the base for `k = 0`) by a rotation `q_k` (rad) about its axis (revolute,
//!   continuous) or a translation `q_k` (m) along it (prismatic). The tool frame is the tip
//!   link's frame.
//! - Dynamics are Featherstone's spatial-vector algorithms (*Rigid Body Dynamics
//!   Algorithms*, 2008: RNEA table 5.1, CRBA table 6.2), in body coordinates
//!   ([`crate::model::spatial`]), rather than per-link Newton-Euler with centre-of-mass
//!   accelerations; gravity enters as a fictitious acceleration `-g` of the base.
//! - Gravity is a vector in the base frame, 9.81 m/s^2 along `-z` unless set
//!   ([`Arm3d::with_gravity`]); the potential energy is zero at the base origin and leaves
//!   out the fixed base. SI units throughout: rad, m, kg, s, N m, N, J.
//! - The Jacobian maps `qd` to the tool's `[v; w]`: the linear velocity of the tool frame's
//!   origin (rows 0-2) and the angular velocity (rows 3-5), both in base coordinates
//!   (pinocchio's `LOCAL_WORLD_ALIGNED`).
//! - Joint vectors are slices with at least `n` entries; fixed-size matrices are
//!   [`MAX_DOF`] square (or `6 x MAX_DOF`) with the first `n` rows and columns used.
//!
//! Evaluation never allocates: per-call buffers live in an [`Arm3dWorkspace`].

use super::coeffs::{MAX_DOF, MassMatrix};
use super::spatial::{Force, Mat3, Motion, Pose, SpatialInertia, Transform, Vec3, skew};
use super::urdf::{ChainSpec, JointKind, JointLimits, JointModel, UrdfLoadError, parse_chain_str};
use nalgebra::{Cholesky, SMatrix, SVector};

/// A geometric Jacobian `[v; w]`, `6 x MAX_DOF`; the first `n` columns are used.
pub type Jacobian = SMatrix<f64, 6, MAX_DOF>;

/// Default gravity: 9.81 m/s^2 along `-z` of the base frame.
pub const DEFAULT_GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// A serial arm with revolute and prismatic joints, loaded from URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct Arm3d {
    n: usize,
    joints: [JointModel; MAX_DOF],
    inertias: [SpatialInertia; MAX_DOF],
    tip_pose: Pose,
    gravity: Vec3,
    tau_min: [f64; MAX_DOF],
    tau_max: [f64; MAX_DOF],
    spec: ChainSpec,
}

/// Preallocated buffers for [`Arm3d`]'s algorithms (fixed-size: no heap at all).
#[derive(Debug, Clone)]
pub struct Arm3dWorkspace {
    x: [Transform; MAX_DOF],
    s: [Motion; MAX_DOF],
    f: [Force; MAX_DOF],
    ic: [SpatialInertia; MAX_DOF],
    mass: MassMatrix,
}

impl Default for Arm3dWorkspace {
    fn default() -> Self {
        let x = Transform::from_pose(&Pose::IDENTITY);
        Self {
            x: [x; MAX_DOF],
            s: [Motion::ZERO; MAX_DOF],
            f: [Force::ZERO; MAX_DOF],
            ic: [SpatialInertia::ZERO; MAX_DOF],
            mass: MassMatrix::identity(),
        }
    }
}

/// Rotation by `q` about the unit `axis` (Rodrigues).
fn axis_rotation(axis: &Vec3, q: f64) -> Mat3 {
    let k = skew(axis);
    let (s, c) = q.sin_cos();
    Mat3::identity() + k * s + k * k * (1.0 - c)
}

impl Arm3d {
    /// The arm of a URDF document, from its root link to `tip` (or its only leaf link).
    pub fn from_urdf_str(xml: &str, tip: Option<&str>) -> Result<Self, UrdfLoadError> {
        Ok(Self::from_spec(parse_chain_str(xml, tip)?))
    }

    /// The arm of a URDF file, from its root link to `tip` (or its only leaf link).
    pub fn from_urdf_file(
        path: impl AsRef<std::path::Path>,
        tip: Option<&str>,
    ) -> Result<Self, UrdfLoadError> {
        let path = path.as_ref();
        let xml = std::fs::read_to_string(path).map_err(|e| UrdfLoadError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_urdf_str(&xml, tip)
    }

    /// The arm of a chain already found ([`crate::model::urdf::parse_chain`]); it has 1 to
    /// [`MAX_DOF`] joints and one inertia per joint.
    pub(crate) fn from_spec(spec: ChainSpec) -> Self {
        let n = spec.joints.len().min(MAX_DOF);
        let mut joints = [spec.joints[0]; MAX_DOF];
        joints[..n].copy_from_slice(&spec.joints[..n]);
        let mut inertias = [SpatialInertia::ZERO; MAX_DOF];
        inertias[..n].copy_from_slice(&spec.inertias[..n]);
        let (mut tau_min, mut tau_max) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        for k in 0..n {
            tau_min[k] = -joints[k].limits.effort;
            tau_max[k] = joints[k].limits.effort;
        }
        Self {
            n,
            joints,
            inertias,
            tip_pose: spec.tip_pose,
            gravity: Vec3::from(DEFAULT_GRAVITY),
            tau_min,
            tau_max,
            spec,
        }
    }

    /// The same arm under gravity `g` (m/s^2, base frame).
    pub fn with_gravity(mut self, g: Vec3) -> Self {
        self.gravity = g;
        self
    }

    /// Gravity, m/s^2, base frame.
    pub fn gravity(&self) -> Vec3 {
        self.gravity
    }

    /// Number of joints.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The chain as loaded: robot, root, tip, joint and link names, inertias.
    pub fn spec(&self) -> &ChainSpec {
        &self.spec
    }

    /// The moving joints, base to tip.
    pub fn joints(&self) -> &[JointModel] {
        &self.joints[..self.n]
    }

    /// Limits of joint `k` (`k < n`).
    pub fn limits(&self, k: usize) -> &JointLimits {
        &self.joints[k].limits
    }

    /// Sets joint `k`'s velocity limit (rad/s or m/s; `None`: unknown).
    pub fn set_velocity_limit(&mut self, k: usize, v: Option<f64>) {
        self.joints[k].limits.velocity = v;
    }

    /// Sets joint `k`'s acceleration limit (rad/s^2 or m/s^2; `None`: unknown).
    pub fn set_acceleration_limit(&mut self, k: usize, a: Option<f64>) {
        self.joints[k].limits.acceleration = a;
    }

    /// Upper actuator limits `effort` (N m or N), one per joint.
    pub fn tau_max(&self) -> &[f64] {
        &self.tau_max[..self.n]
    }

    /// Lower actuator limits `-effort` (N m or N), one per joint.
    pub fn tau_min(&self) -> &[f64] {
        &self.tau_min[..self.n]
    }

    /// The same arm carrying a payload rigidly fixed to the tool: a point mass `mass` (kg) at
    /// `com` (m, tool frame), added to the last body's inertia. Returns `None` for a mass that
    /// is not finite and non-negative or a non-finite `com`.
    pub fn with_payload(mut self, mass: f64, com: [f64; 3]) -> Option<Self> {
        if !(mass.is_finite() && mass >= 0.0 && com.iter().all(|x| x.is_finite())) {
            return None;
        }
        let load = SpatialInertia::from_com(mass, &Vec3::from(com), &Mat3::zeros());
        let up = Transform::from_pose(&self.tip_pose).inertia_to_parent(&load);
        self.inertias[self.n - 1] += up;
        Some(self)
    }

    /// The same arm with every body's mass scaled by `mass_scale` and its rotational inertia
    /// about its centre of mass by `inertia_scale` (centres of mass kept): a plant that
    /// differs from the model, as the planar arm's `link_mass_scale` and `inertia_scale` do.
    /// Factors must be finite and positive (the config checks them); others leave the arm.
    pub fn with_body_scales(mut self, mass_scale: f64, inertia_scale: f64) -> Self {
        let ok = |f: f64| f.is_finite() && f > 0.0;
        if !(ok(mass_scale) && ok(inertia_scale)) {
            return self;
        }
        for i in &mut self.inertias[..self.n] {
            let c = i.com();
            let sc = skew(&c);
            let ic = i.ibar - sc * sc.transpose() * i.mass;
            *i = SpatialInertia::from_com(i.mass * mass_scale, &c, &(ic * inertia_scale));
        }
        self
    }

    /// Body `k`'s inertia in its frame (fixed children merged in).
    pub fn body_inertia(&self, k: usize) -> &SpatialInertia {
        &self.inertias[k]
    }

    /// The same arm with body `k`'s inertia (in its frame) replaced by `inertia`: an
    /// identified model ([`crate::learning::identify`]); `k >= n` leaves the arm.
    pub fn with_body_inertia(mut self, k: usize, inertia: SpatialInertia) -> Self {
        if k < self.n {
            self.inertias[k] = inertia;
        }
        self
    }

    /// A workspace for this arm's algorithms.
    pub fn workspace(&self) -> Arm3dWorkspace {
        Arm3dWorkspace::default()
    }

    /// Body `k`'s pose in body `k - 1`'s frame (the base's for `k = 0`) at `q_k`.
    #[inline]
    fn joint_pose(&self, k: usize, q: f64) -> Pose {
        let j = &self.joints[k];
        match j.kind {
            JointKind::Revolute | JointKind::Continuous => Pose {
                rot: j.origin.rot * axis_rotation(&j.axis, q),
                pos: j.origin.pos,
            },
            JointKind::Prismatic => Pose {
                rot: j.origin.rot,
                pos: j.origin.pos + j.origin.rot * (j.axis * q),
            },
        }
    }

    /// Joint `k`'s motion subspace `S_k` in body `k`'s frame.
    #[inline]
    fn subspace(&self, k: usize) -> Motion {
        let j = &self.joints[k];
        match j.kind {
            JointKind::Revolute | JointKind::Continuous => Motion {
                w: j.axis,
                v: Vec3::zeros(),
            },
            JointKind::Prismatic => Motion {
                w: Vec3::zeros(),
                v: j.axis,
            },
        }
    }

    /// Fills the workspace's joint transforms and subspaces for `q`.
    fn joint_transforms(&self, ws: &mut Arm3dWorkspace, q: &[f64]) {
        for k in 0..self.n {
            ws.x[k] = Transform::from_pose(&self.joint_pose(k, q[k]));
            ws.s[k] = self.subspace(k);
        }
    }

    /// Inverse dynamics by RNEA under gravity `gravity` (m/s^2, base frame; zero for the
    /// inertial terms alone): `tau = M(q) qdd + C(q, qd) qd + g(q)`, `tau[k]` for `k < n`.
    pub fn rnea(
        &self,
        ws: &mut Arm3dWorkspace,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        gravity: &Vec3,
        tau: &mut [f64],
    ) {
        self.joint_transforms(ws, q);
        self.rnea_pass(ws, qd, qdd, gravity, tau);
    }

    /// The two sweeps of RNEA on the workspace's joint transforms (already filled for `q`).
    fn rnea_pass(
        &self,
        ws: &mut Arm3dWorkspace,
        qd: &[f64],
        qdd: &[f64],
        gravity: &Vec3,
        tau: &mut [f64],
    ) {
        let mut vp = Motion::ZERO;
        let mut ap = Motion {
            w: Vec3::zeros(),
            v: -gravity,
        };
        for k in 0..self.n {
            let x = &ws.x[k];
            let vj = ws.s[k].scale(qd[k]);
            let v = x.motion_to_child(&vp) + vj;
            let a = x.motion_to_child(&ap) + ws.s[k].scale(qdd[k]) + v.cross_motion(&vj);
            let i = &self.inertias[k];
            ws.f[k] = i.apply(&a) + v.cross_force(&i.apply(&v));
            (vp, ap) = (v, a);
        }
        for k in (0..self.n).rev() {
            tau[k] = ws.s[k].dot(&ws.f[k]);
            if k > 0 {
                let fp = ws.x[k].force_to_parent(&ws.f[k]);
                ws.f[k - 1] += fp;
            }
        }
    }

    /// The coefficients of the paper's equation (7) along a joint-space path `q(s)` with
    /// `q' = dq`, `q'' = ddq` (`B = I`): `c = rnea(q, 0, q')` and `d = rnea(q, q', q'')`
    /// without gravity, `e = rnea(q, 0, 0)` with it; the joint transforms are computed once.
    #[expect(clippy::too_many_arguments, reason = "three inputs, three outputs")]
    pub fn path_coeffs(
        &self,
        ws: &mut Arm3dWorkspace,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        c: &mut [f64],
        d: &mut [f64],
        e: &mut [f64],
    ) {
        let zero = [0.0; MAX_DOF];
        let g0 = Vec3::zeros();
        self.joint_transforms(ws, q);
        self.rnea_pass(ws, &zero, dq, &g0, c);
        self.rnea_pass(ws, dq, ddq, &g0, d);
        self.rnea_pass(ws, &zero, &zero, &self.gravity, e);
    }

    /// [`Arm3d::rnea`] under the arm's gravity.
    pub fn inverse_dynamics(
        &self,
        ws: &mut Arm3dWorkspace,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) {
        self.rnea(ws, q, qd, qdd, &self.gravity, tau);
    }

    /// The gravity torque `g(q) = rnea(q, 0, 0)`.
    pub fn gravity_torque(&self, ws: &mut Arm3dWorkspace, q: &[f64], tau: &mut [f64]) {
        let zero = [0.0; MAX_DOF];
        self.rnea(ws, q, &zero, &zero, &self.gravity, tau);
    }

    /// The workspace's mass matrix for `q` by CRBA; outside the first `n` rows and columns
    /// it is the identity (so that a fixed-size Cholesky factors it).
    fn crba(&self, ws: &mut Arm3dWorkspace, q: &[f64]) {
        self.joint_transforms(ws, q);
        let n = self.n;
        ws.ic[..n].copy_from_slice(&self.inertias[..n]);
        for k in (1..n).rev() {
            let up = ws.x[k].inertia_to_parent(&ws.ic[k]);
            ws.ic[k - 1] += up;
        }
        ws.mass = MassMatrix::identity();
        for i in 0..n {
            let mut f = ws.ic[i].apply(&ws.s[i]);
            ws.mass[(i, i)] = ws.s[i].dot(&f);
            for j in (0..i).rev() {
                f = ws.x[j + 1].force_to_parent(&f);
                let mij = ws.s[j].dot(&f);
                ws.mass[(i, j)] = mij;
                ws.mass[(j, i)] = mij;
            }
        }
    }

    /// The joint-space mass matrix `M(q)` (kg m^2, kg m or kg) by CRBA, into `out`; outside
    /// the first `n` rows and columns `out` is the identity.
    pub fn mass_matrix(&self, ws: &mut Arm3dWorkspace, q: &[f64], out: &mut MassMatrix) {
        self.crba(ws, q);
        *out = ws.mass;
    }

    /// Forward dynamics `qdd = M^-1 (tau - h)`, `h = C(q, qd) qd + g(q)` (RNEA at `qdd = 0`),
    /// `M` by CRBA, factored by Cholesky. Returns `false` when `M` is not positive definite
    /// (only for non-finite inputs: the loader makes every body massive) and leaves `qdd`.
    pub fn forward_dynamics(
        &self,
        ws: &mut Arm3dWorkspace,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        qdd: &mut [f64],
    ) -> bool {
        let n = self.n;
        let mut h = [0.0; MAX_DOF];
        self.rnea(ws, q, qd, &[0.0; MAX_DOF], &self.gravity, &mut h);
        let rhs = SVector::<f64, MAX_DOF>::from_fn(|i, _| if i < n { tau[i] - h[i] } else { 0.0 });
        self.crba(ws, q);
        let Some(chol) = Cholesky::new(ws.mass) else {
            return false;
        };
        let sol = chol.solve(&rhs);
        if !sol.iter().all(|x| x.is_finite()) {
            return false;
        }
        qdd[..n].copy_from_slice(&sol.as_slice()[..n]);
        true
    }

    /// Kinetic and potential energy (J) at `q`, `qd`: `sum v_k^T I_k v_k / 2` and
    /// `-sum m_k g . c_k` over the moving bodies (`c_k` the centre of mass in the base frame).
    pub fn energy(&self, q: &[f64], qd: &[f64]) -> (f64, f64) {
        let mut pose = Pose::IDENTITY;
        let mut v = Motion::ZERO;
        let (mut kin, mut pot) = (0.0, 0.0);
        for k in 0..self.n {
            let p = self.joint_pose(k, q[k]);
            pose = pose.compose(&p);
            v = Transform::from_pose(&p).motion_to_child(&v) + self.subspace(k).scale(qd[k]);
            let i = &self.inertias[k];
            kin += i.kinetic_energy(&v);
            pot -= i.mass * self.gravity.dot(&pose.point(&i.com()));
        }
        (kin, pot)
    }

    /// The frames for drawing: `frames[0]` is the base, `frames[k + 1]` body `k` (for `k < n`),
    /// all in the base frame; returns the tool frame.
    pub fn link_frames(&self, q: &[f64], frames: &mut [Pose; MAX_DOF + 1]) -> Pose {
        frames[0] = Pose::IDENTITY;
        for k in 0..self.n {
            frames[k + 1] = frames[k].compose(&self.joint_pose(k, q[k]));
        }
        frames[self.n].compose(&self.tip_pose)
    }

    /// Forward kinematics: the tool (tip link) frame in the base frame.
    pub fn forward_kinematics(&self, q: &[f64]) -> Pose {
        let mut frames = [Pose::IDENTITY; MAX_DOF + 1];
        self.link_frames(q, &mut frames)
    }

    /// The tool's geometric Jacobian `[v; w] = J(q) qd` (base coordinates), into `jac`;
    /// columns from `n` on are zero. Returns the tool frame.
    pub fn jacobian(&self, q: &[f64], jac: &mut Jacobian) -> Pose {
        let mut frames = [Pose::IDENTITY; MAX_DOF + 1];
        let tool = self.link_frames(q, &mut frames);
        jac.fill(0.0);
        for k in 0..self.n {
            let body = &frames[k + 1];
            let z = body.rot * self.joints[k].axis;
            let (lin, ang) = match self.joints[k].kind {
                JointKind::Revolute | JointKind::Continuous => (z.cross(&(tool.pos - body.pos)), z),
                JointKind::Prismatic => (z, Vec3::zeros()),
            };
            jac.fixed_view_mut::<3, 1>(0, k).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, k).copy_from(&ang);
        }
        tool
    }
}

#[cfg(test)]
mod tests;
