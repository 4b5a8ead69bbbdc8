//! The seam a robot kind implements ([`Robot`]): its dynamics along a path, and [`Model`], the
//! one type the rest of the crate uses. As pinocchio splits `Model` and `Data`, a kind is
//! immutable (`&self` everywhere), and the buffers a forward-dynamics call needs live in a
//! [`ModelWorkspace`] the kind makes once.
//!
//! A kind gives the numbers of equations `n` (generalized coordinates), actuators `m` and
//! measured joints; how its paths are read ([`Robot::gen_on_path`]: `g(s)`, `g'(s)`,
//! `g''(s)`); its inverse dynamics `ID(g, gd, gdd) = M(g) gdd + C(g, gd) gd + gs G(g)` and
//! input matrix `B(g)`; the coefficients of equation (7) (by default the three
//! inverse-dynamics calls of `super`'s docs); forward dynamics and energy; the maps between
//! joints, generalized and path coordinates; its limits; what its path check measures; and
//! its drawing for the viewer. The kinds are in `super::kinds` (one file each); a new kind is
//! a file there and its table in the configuration schema.

use super::coeffs::{GenPoint, MAX_DOF, PathCoeffs};
use super::kinematics::KinematicsError;
use crate::path::{Path, PathPoint};
use std::any::Any;

/// Most link segments a planar robot's [`Drawing`] holds.
pub const MAX_DRAWN_SEGMENTS: usize = 8;

/// What a robot looks like at a pose, for a viewer (fixed-size: no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drawing {
    /// A planar robot: its links as segments in the plane, and its payload's segment (a
    /// point, twice, for a tool without payload).
    Planar {
        /// The links, `[from, to]`.
        segments: [[[f64; 2]; 2]; MAX_DRAWN_SEGMENTS],
        /// Used entries of `segments`.
        n_segments: usize,
        /// The payload's ends.
        payload: [[f64; 2]; 2],
    },
    /// A robot in 3D: its base, joint frame origins and tool, and the tool frame's axes.
    Spatial {
        /// The points, base first, tool last.
        points: [[f64; 3]; MAX_DOF + 2],
        /// Used entries of `points`.
        n_points: usize,
        /// The tool frame's x, y and z axes (unit vectors in the base frame).
        tool_axes: [[f64; 3]; 3],
    },
}

/// Preallocated buffers of one kind's forward dynamics ([`Robot::workspace`]), and any pose
/// cache a repeated evaluation at the same pose reuses. Made once; the 1 kHz path only
/// borrows it.
#[derive(Debug)]
pub struct ModelWorkspace(Box<dyn Any + Send>);

impl ModelWorkspace {
    /// A workspace holding `buffers`.
    pub fn new<T: Any + Send>(buffers: T) -> Self {
        Self(Box::new(buffers))
    }

    /// The buffers, if they are a `T` (a kind's own).
    pub fn get_mut<T: Any>(&mut self) -> Option<&mut T> {
        self.0.downcast_mut::<T>()
    }
}

/// What a [`Model`] needs of any kind besides [`Robot`]: copies, equality, downcasts.
/// Implemented for every `Robot + Clone + PartialEq` type.
pub trait RobotObject {
    /// A boxed copy.
    fn clone_robot(&self) -> Box<dyn Robot>;
    /// Whether `other` is the same kind with the same parameters.
    fn eq_robot(&self, other: &dyn Robot) -> bool;
    /// As `Any`, for [`Model::kind`].
    fn as_any(&self) -> &dyn Any;
    /// As `Any`, for [`Model::kind_mut`].
    fn as_any_mut(&mut self) -> &mut dyn Any;
}

impl<T: Robot + Clone + PartialEq + 'static> RobotObject for T {
    fn clone_robot(&self) -> Box<dyn Robot> {
        Box::new(self.clone())
    }

    fn eq_robot(&self, other: &dyn Robot) -> bool {
        other.as_any().downcast_ref::<T>() == Some(self)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}

/// A robot kind (module docs). Every method is allocation-free unless its doc says otherwise.
pub trait Robot: RobotObject + std::fmt::Debug + Send + Sync {
    /// Number of equations `n` (generalized coordinates).
    fn n(&self) -> usize;

    /// Number of actuators `m`.
    fn m(&self) -> usize;

    /// Number of measured joints (what a state sample carries).
    fn joints(&self) -> usize {
        self.m()
    }

    /// Dimension a path for this robot must have.
    fn path_dim(&self) -> usize;

    /// Whether the path coordinates are the generalized coordinates (a joint-space path, the
    /// dual arm's pose), so that a correction in path coordinates is one in `g`.
    fn path_is_gen(&self) -> bool;

    /// Path coordinates that are angles read back from a rotation (`(-pi, pi]`), which a
    /// projection onto the path unwraps to the path's own branch.
    fn wrapped_path_coords(&self) -> &'static [usize] {
        &[]
    }

    /// Whether the generalized coordinates are the joint positions (then `g(s)`, `g'(s)`,
    /// `g''(s)` are `q(s)`, `q'(s)`, `q''(s)`, what joint limits constrain).
    fn gen_are_joints(&self) -> bool {
        true
    }

    /// Whether `B = I` (each actuator drives one generalized coordinate).
    fn input_is_identity(&self) -> bool {
        true
    }

    /// Joint velocity limits, one per joint (`None`: none).
    fn velocity_limits(&self) -> [Option<f64>; MAX_DOF] {
        [None; MAX_DOF]
    }

    /// Joint acceleration limits, one per joint (`None`: none).
    fn acceleration_limits(&self) -> [Option<f64>; MAX_DOF] {
        [None; MAX_DOF]
    }

    /// Lower torque limits, N m (N for a prismatic joint).
    fn tau_min(&self) -> &[f64];

    /// Upper torque limits.
    fn tau_max(&self) -> &[f64];

    /// The buffers of this kind's forward dynamics (allocates: call once).
    fn workspace(&self) -> ModelWorkspace;

    /// What this kind asks of a path beyond its dimension (checked by [`Model::check_path`]).
    fn check_path_kind(&self, _path: &Path) -> Result<(), KinematicsError> {
        Ok(())
    }

    /// Generalized coordinates `g(s)`, `g'(s)`, `g''(s)` of a path point at `s` (its
    /// dimension checked already); by default the path's own coordinates.
    fn gen_on_path(&self, p: &PathPoint, _s: f64) -> Result<GenPoint, KinematicsError> {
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

    /// Inverse dynamics: `M(g) gdd + C(g, gd) gd + gravity_scale G(g)` into `out`.
    fn inverse_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        gdd: &[f64],
        gravity_scale: f64,
        s: f64,
        out: &mut [f64],
    ) -> Result<(), KinematicsError>;

    /// The input matrix `B(g)` (row-major `n x m`); by default the identity.
    fn input_matrix(
        &self,
        _g: &[f64],
        _s: f64,
        b: &mut [[f64; MAX_DOF]; MAX_DOF],
    ) -> Result<(), KinematicsError> {
        for (i, row) in b.iter_mut().enumerate().take(self.n()) {
            row.fill(0.0);
            row[i] = 1.0;
        }
        Ok(())
    }

    /// Coefficients `c, d, e, B` of equation (7) at an evaluated path point (`out.n`, `out.m`
    /// set already); by default `c = ID(g, 0, g')`, `d = ID(g, g', g'')` without gravity,
    /// `e = ID(g, 0, 0)`.
    fn path_coeffs_at(
        &self,
        p: &PathPoint,
        s: f64,
        out: &mut PathCoeffs,
    ) -> Result<(), KinematicsError> {
        let gp = self.gen_on_path(p, s)?;
        let z = [0.0; MAX_DOF];
        self.inverse_dynamics(&gp.g, &z, &gp.dg, 0.0, s, &mut out.c)?;
        self.inverse_dynamics(&gp.g, &gp.dg, &gp.ddg, 0.0, s, &mut out.d)?;
        self.inverse_dynamics(&gp.g, &z, &z, 1.0, s, &mut out.e)?;
        self.input_matrix(&gp.g, s, &mut out.b)
    }

    /// Forward dynamics: `gdd` from `g`, `gd` and the actuator torques, with `ws` from
    /// [`Robot::workspace`].
    fn forward_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        tau: &[f64],
        ws: &mut ModelWorkspace,
        gdd: &mut [f64],
    ) -> Result<(), KinematicsError>;

    /// Total mechanical energy (J) at `g`, `gd`.
    fn energy(&self, g: &[f64], gd: &[f64]) -> Result<f64, KinematicsError>;

    /// [`Robot::energy`] reusing (and filling) a pose cache in `ws`.
    fn energy_cached(
        &self,
        g: &[f64],
        gd: &[f64],
        _ws: &mut ModelWorkspace,
    ) -> Result<f64, KinematicsError> {
        self.energy(g, gd)
    }

    /// Joint positions and velocities (what encoders report) from generalized coordinates;
    /// by default the same numbers.
    fn joints_from_gen(
        &self,
        g: &[f64],
        gd: &[f64],
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let n = self.n();
        q[..n].copy_from_slice(&g[..n]);
        qd[..n].copy_from_slice(&gd[..n]);
        Ok(())
    }

    /// [`Robot::joints_from_gen`] reusing (and filling) a pose cache in `ws`.
    fn joints_from_gen_cached(
        &self,
        g: &[f64],
        gd: &[f64],
        _ws: &mut ModelWorkspace,
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.joints_from_gen(g, gd, q, qd)
    }

    /// Path coordinates and their rates (`X`, `Xdot`: what `f(s)` describes) from the measured
    /// joints; by default the joints themselves (a joint-space path).
    fn path_coords_from_joints(&self, q: &[f64], qd: &[f64], x: &mut [f64], xd: &mut [f64]) {
        let n = self.n();
        x[..n].copy_from_slice(&q[..n]);
        xd[..n].copy_from_slice(&qd[..n]);
    }

    /// How far the pose at a path point is from a singular one, in the kind's own measure
    /// (two-link arms: the smallest `|sin q2|`; a tool path: the Jacobian's
    /// `sigma_min / sigma_max`); `None` where there is no inverse kinematics to fail.
    fn singularity_margin(&self, _p: &PathPoint, _s: f64) -> Option<f64> {
        None
    }

    /// One sample of the path check: the coefficients of equation (7) at `p` into `coeffs`,
    /// the kind's checks of the pose (joint position limits, a tool singular at once), and
    /// the singularity margin there (`f64::INFINITY` where there is none).
    fn check_sample(
        &self,
        p: &PathPoint,
        s: f64,
        coeffs: &mut PathCoeffs,
    ) -> Result<f64, KinematicsError> {
        self.path_coeffs_at(p, s, coeffs)?;
        Ok(self.singularity_margin(p, s).unwrap_or(f64::INFINITY))
    }

    /// The error of a path whose margin falls to `margin` at `s` (the pose `p`), between two
    /// samples of the check.
    fn singular_at(&self, p: &PathPoint, s: f64, margin: f64) -> KinematicsError {
        KinematicsError::Singular {
            arm: "arm",
            pose: [p.x[0], p.x[1], if p.dim > 2 { p.x[2] } else { 0.0 }],
            s,
            sin_q2: margin,
        }
    }

    /// The robot at joint positions `q` for a viewer (`None`: nothing to draw).
    fn drawing(&self, _q: &[f64]) -> Option<Drawing> {
        None
    }

    /// The tool's position at joint positions `q`, in 3D (`None` for a planar robot), for a
    /// viewer's trace of the path.
    fn tool_point(&self, _q: &[f64]) -> Option<[f64; 3]> {
        None
    }

    /// The joints' names, for tables and the viewer (allocates).
    fn joint_names(&self) -> Vec<String> {
        (1..=self.joints()).map(|k| format!("q{k}")).collect()
    }
}

/// A robot model: one kind behind [`Robot`].
#[derive(Debug)]
pub struct Model(Box<dyn Robot>);

impl Clone for Model {
    fn clone(&self) -> Self {
        Self(self.0.clone_robot())
    }
}

impl PartialEq for Model {
    fn eq(&self, other: &Self) -> bool {
        self.0.eq_robot(other.0.as_ref())
    }
}

impl Model {
    /// The model of a robot kind.
    pub fn new<R: Robot + 'static>(robot: R) -> Self {
        Self(Box::new(robot))
    }

    /// The kind behind it.
    pub fn robot(&self) -> &dyn Robot {
        self.0.as_ref()
    }

    /// The kind, if it is an `R`.
    pub fn kind<R: Robot + 'static>(&self) -> Option<&R> {
        self.0.as_any().downcast_ref::<R>()
    }

    /// The kind, if it is an `R`, to change its parameters (a test's, a tool's).
    pub fn kind_mut<R: Robot + 'static>(&mut self) -> Option<&mut R> {
        self.0.as_any_mut().downcast_mut::<R>()
    }

    /// Number of equations `n` (= generalized coordinates).
    pub fn n(&self) -> usize {
        self.0.n()
    }

    /// Number of actuators `m`.
    pub fn m(&self) -> usize {
        self.0.m()
    }

    /// Number of measured joints.
    pub fn joints(&self) -> usize {
        self.0.joints()
    }

    /// Dimension a path for this model must have.
    pub fn path_dim(&self) -> usize {
        self.0.path_dim()
    }

    /// See [`Robot::path_is_gen`].
    pub fn path_is_gen(&self) -> bool {
        self.0.path_is_gen()
    }

    /// See [`Robot::wrapped_path_coords`].
    pub fn wrapped_path_coords(&self) -> &'static [usize] {
        self.0.wrapped_path_coords()
    }

    /// See [`Robot::gen_are_joints`].
    pub fn gen_are_joints(&self) -> bool {
        self.0.gen_are_joints()
    }

    /// See [`Robot::input_is_identity`].
    pub fn input_is_identity(&self) -> bool {
        self.0.input_is_identity()
    }

    /// Joint velocity limits (rad/s or m/s), one per joint, `None` where there is none.
    pub fn velocity_limits(&self) -> [Option<f64>; MAX_DOF] {
        self.0.velocity_limits()
    }

    /// Joint acceleration limits (rad/s^2 or m/s^2), as [`Model::velocity_limits`].
    pub fn acceleration_limits(&self) -> [Option<f64>; MAX_DOF] {
        self.0.acceleration_limits()
    }

    /// Lower torque limits, N m.
    pub fn tau_min(&self) -> &[f64] {
        self.0.tau_min()
    }

    /// Upper torque limits, N m.
    pub fn tau_max(&self) -> &[f64] {
        self.0.tau_max()
    }

    /// A forward-dynamics workspace sized for this model.
    pub fn workspace(&self) -> ModelWorkspace {
        self.0.workspace()
    }

    /// Check that a path fits this model.
    pub fn check_path(&self, path: &Path) -> Result<(), KinematicsError> {
        if path.dim() != self.path_dim() {
            return Err(KinematicsError::PathDimension {
                expected: self.path_dim(),
                got: path.dim(),
            });
        }
        self.0.check_path_kind(path)
    }

    /// Generalized coordinates `g(s)`, `g'(s)`, `g''(s)` for a path point at `s`.
    pub fn gen_on_path(&self, p: &PathPoint, s: f64) -> Result<GenPoint, KinematicsError> {
        if p.dim != self.path_dim() {
            return Err(KinematicsError::PathDimension {
                expected: self.path_dim(),
                got: p.dim,
            });
        }
        self.0.gen_on_path(p, s)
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
        self.0.inverse_dynamics(g, gd, gdd, gravity_scale, s, out)
    }

    /// The input matrix `B(g)` (row-major `n x m`).
    pub fn input_matrix(
        &self,
        g: &[f64],
        s: f64,
        b: &mut [[f64; MAX_DOF]; MAX_DOF],
    ) -> Result<(), KinematicsError> {
        self.0.input_matrix(g, s, b)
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
        self.0.path_coeffs_at(p, s, out)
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
        self.0.forward_dynamics(g, gd, tau, ws, gdd)
    }

    /// Total mechanical energy (J) at `g`, `gd`.
    pub fn energy(&self, g: &[f64], gd: &[f64]) -> Result<f64, KinematicsError> {
        self.0.energy(g, gd)
    }

    /// [`Model::energy`] reusing (and filling) `ws`'s pose cache.
    pub fn energy_cached(
        &self,
        g: &[f64],
        gd: &[f64],
        ws: &mut ModelWorkspace,
    ) -> Result<f64, KinematicsError> {
        self.0.energy_cached(g, gd, ws)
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
        self.0.joints_from_gen_cached(g, gd, ws, q, qd)
    }

    /// Joint positions and velocities (what encoders report) from generalized coordinates.
    pub fn joints_from_gen(
        &self,
        g: &[f64],
        gd: &[f64],
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.0.joints_from_gen(g, gd, q, qd)
    }

    /// Path-space coordinates and their rates (`X`, `Xdot`: what `f(s)` describes) from the
    /// measured joints.
    pub fn path_coords_from_joints(&self, q: &[f64], qd: &[f64], x: &mut [f64], xd: &mut [f64]) {
        self.0.path_coords_from_joints(q, qd, x, xd);
    }

    /// See [`Robot::drawing`].
    pub fn drawing(&self, q: &[f64]) -> Option<Drawing> {
        self.0.drawing(q)
    }

    /// See [`Robot::tool_point`].
    pub fn tool_point(&self, q: &[f64]) -> Option<[f64; 3]> {
        self.0.tool_point(q)
    }

    /// See [`Robot::joint_names`].
    pub fn joint_names(&self) -> Vec<String> {
        self.0.joint_names()
    }
}
