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
//!
//! What every kind whose generalized coordinates are its joints shares lives in [`Model`]:
//! the joint drives ([`Drives`]: armature and friction), added to the kind's inverse
//! dynamics, mass matrix, forward dynamics, energy and path coefficients, and the speed
//! profile the viscous friction's constraint rows are exact at ([`SpeedReference`]). Without
//! drives every number is the kind's own, bit for bit (the terms are added only where they
//! are non-zero).

use super::coeffs::{GenPoint, MAX_DOF, MassMatrix, PathCoeffs};
use super::drives::{Drives, DrivesError, SpeedReference};
use super::kinematics::KinematicsError;
use crate::path::{Path, PathPoint};
use nalgebra::{Cholesky, SVector};
use std::any::Any;
use std::sync::Arc;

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
    /// `e = ID(g, 0, 0)`. Returns the point's generalized coordinates (`g`, `g'`, `g''`).
    fn path_coeffs_at(
        &self,
        p: &PathPoint,
        s: f64,
        out: &mut PathCoeffs,
    ) -> Result<GenPoint, KinematicsError> {
        let gp = self.gen_on_path(p, s)?;
        let z = [0.0; MAX_DOF];
        self.inverse_dynamics(&gp.g, &z, &gp.dg, 0.0, s, &mut out.c)?;
        self.inverse_dynamics(&gp.g, &gp.dg, &gp.ddg, 0.0, s, &mut out.d)?;
        self.inverse_dynamics(&gp.g, &z, &z, 1.0, s, &mut out.e)?;
        self.input_matrix(&gp.g, s, &mut out.b)?;
        Ok(gp)
    }

    /// The mass matrix `M(g)` into the first `n` rows and columns of `out` (the rest is left);
    /// by default its columns `ID(g, 0, e_j)` without gravity. `ws` from
    /// [`Robot::workspace`].
    fn mass_matrix(
        &self,
        g: &[f64],
        s: f64,
        _ws: &mut ModelWorkspace,
        out: &mut MassMatrix,
    ) -> Result<(), KinematicsError> {
        let n = self.n();
        let z = [0.0; MAX_DOF];
        let mut col = [0.0; MAX_DOF];
        for j in 0..n {
            let mut e = [0.0; MAX_DOF];
            e[j] = 1.0;
            self.inverse_dynamics(g, &z, &e, 0.0, s, &mut col)?;
            for i in 0..n {
                out[(i, j)] = col[i];
            }
        }
        Ok(())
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

/// A robot model: one kind behind [`Robot`], its joint drives, and the speed profile its
/// viscous friction's rows are exact at (module docs).
#[derive(Debug)]
pub struct Model {
    robot: Box<dyn Robot>,
    drives: Drives,
    speed: Option<Arc<SpeedReference>>,
}

impl Clone for Model {
    fn clone(&self) -> Self {
        Self {
            robot: self.robot.clone_robot(),
            drives: self.drives,
            speed: self.speed.clone(),
        }
    }
}

impl PartialEq for Model {
    fn eq(&self, other: &Self) -> bool {
        self.robot.eq_robot(other.robot.as_ref())
            && self.drives == other.drives
            && self.speed.as_deref() == other.speed.as_deref()
    }
}

/// How each joint's Coulomb friction acts over a step of the plant's stick-slip simulation
/// ([`Model::forward_dynamics_stick`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionState {
    /// A slipping joint's direction of motion (`+1`, `-1`): its friction is `fc_i dir_i`.
    pub dir: [f64; MAX_DOF],
    /// Stuck joints: no acceleration, the friction whatever holds them.
    pub stuck: [bool; MAX_DOF],
}

impl Model {
    /// The model of a robot kind (no joint drives).
    pub fn new<R: Robot + 'static>(robot: R) -> Self {
        Self {
            robot: Box::new(robot),
            drives: Drives::NONE,
            speed: None,
        }
    }

    /// The same model with joint drives (armature, friction): refused for a kind whose
    /// generalized coordinates are not its joints, or whose actuators are not one per joint
    /// (unless `drives` is all zero), and for values beyond the joint count.
    pub fn with_drives(mut self, drives: Drives) -> Result<Self, DrivesError> {
        if drives.is_none() {
            self.drives = drives;
            return Ok(self);
        }
        if !(self.gen_are_joints() && self.input_is_identity() && self.n() == self.m()) {
            return Err(DrivesError::NotJoints);
        }
        let n = self.n();
        for (what, v) in [
            ("armature", &drives.armature),
            ("coulomb", &drives.coulomb),
            ("viscous", &drives.viscous),
        ] {
            if let Some(k) = (0..MAX_DOF).find(|&k| !(v[k].is_finite() && v[k] >= 0.0)) {
                return Err(DrivesError::Value {
                    what,
                    joint: k,
                    value: v[k],
                });
            }
            if v[n..].iter().any(|&x| x != 0.0) {
                return Err(DrivesError::Count {
                    what,
                    got: MAX_DOF,
                    expected: n,
                });
            }
        }
        self.drives = drives;
        Ok(self)
    }

    /// The joint drives.
    pub fn drives(&self) -> &Drives {
        &self.drives
    }

    /// Sets (or, with `None`, clears) the speed profile the viscous friction's constraint rows
    /// are exact at; without one they are exact at the maximum velocity curve of the rows
    /// without it (`crate::constraints::viscous`).
    pub fn set_speed_reference(&mut self, reference: Option<SpeedReference>) {
        self.speed = reference.map(Arc::new);
    }

    /// The speed profile the viscous friction's rows are exact at, if set.
    pub fn speed_reference(&self) -> Option<&SpeedReference> {
        self.speed.as_deref()
    }

    /// The kind behind it.
    pub fn robot(&self) -> &dyn Robot {
        self.robot.as_ref()
    }

    /// The kind, if it is an `R`.
    pub fn kind<R: Robot + 'static>(&self) -> Option<&R> {
        self.robot.as_any().downcast_ref::<R>()
    }

    /// The kind, if it is an `R`, to change its parameters (a test's, a tool's).
    pub fn kind_mut<R: Robot + 'static>(&mut self) -> Option<&mut R> {
        self.robot.as_any_mut().downcast_mut::<R>()
    }

    /// Number of equations `n` (= generalized coordinates).
    pub fn n(&self) -> usize {
        self.robot.n()
    }

    /// Number of actuators `m`.
    pub fn m(&self) -> usize {
        self.robot.m()
    }

    /// Number of measured joints.
    pub fn joints(&self) -> usize {
        self.robot.joints()
    }

    /// Dimension a path for this model must have.
    pub fn path_dim(&self) -> usize {
        self.robot.path_dim()
    }

    /// See [`Robot::path_is_gen`].
    pub fn path_is_gen(&self) -> bool {
        self.robot.path_is_gen()
    }

    /// See [`Robot::wrapped_path_coords`].
    pub fn wrapped_path_coords(&self) -> &'static [usize] {
        self.robot.wrapped_path_coords()
    }

    /// See [`Robot::gen_are_joints`].
    pub fn gen_are_joints(&self) -> bool {
        self.robot.gen_are_joints()
    }

    /// See [`Robot::input_is_identity`].
    pub fn input_is_identity(&self) -> bool {
        self.robot.input_is_identity()
    }

    /// Joint velocity limits (rad/s or m/s), one per joint, `None` where there is none.
    pub fn velocity_limits(&self) -> [Option<f64>; MAX_DOF] {
        self.robot.velocity_limits()
    }

    /// Joint acceleration limits (rad/s^2 or m/s^2), as [`Model::velocity_limits`].
    pub fn acceleration_limits(&self) -> [Option<f64>; MAX_DOF] {
        self.robot.acceleration_limits()
    }

    /// Lower torque limits, N m.
    pub fn tau_min(&self) -> &[f64] {
        self.robot.tau_min()
    }

    /// Upper torque limits, N m.
    pub fn tau_max(&self) -> &[f64] {
        self.robot.tau_max()
    }

    /// A forward-dynamics workspace sized for this model.
    pub fn workspace(&self) -> ModelWorkspace {
        self.robot.workspace()
    }

    /// Check that a path fits this model.
    pub fn check_path(&self, path: &Path) -> Result<(), KinematicsError> {
        if path.dim() != self.path_dim() {
            return Err(KinematicsError::PathDimension {
                expected: self.path_dim(),
                got: path.dim(),
            });
        }
        self.robot.check_path_kind(path)
    }

    /// Generalized coordinates `g(s)`, `g'(s)`, `g''(s)` for a path point at `s`.
    pub fn gen_on_path(&self, p: &PathPoint, s: f64) -> Result<GenPoint, KinematicsError> {
        if p.dim != self.path_dim() {
            return Err(KinematicsError::PathDimension {
                expected: self.path_dim(),
                got: p.dim,
            });
        }
        self.robot.gen_on_path(p, s)
    }

    /// Inverse dynamics in generalized coordinates: `M(g) gdd + C(g, gd) gd + gs * G(g)`, the
    /// drives' armature in `M` (friction is not in it: [`Model::joint_torques`]).
    pub fn inverse_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        gdd: &[f64],
        gravity_scale: f64,
        s: f64,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.robot
            .inverse_dynamics(g, gd, gdd, gravity_scale, s, out)?;
        if self.drives.has_armature() {
            for i in 0..self.n() {
                out[i] += self.drives.armature[i] * gdd[i];
            }
        }
        Ok(())
    }

    /// The torques the actuators give for the motion `(g, gd, gdd)` under full gravity: the
    /// inverse dynamics with armature, plus the joint friction (kinetic: none of the Coulomb
    /// friction at a joint at rest, where it may be anything within `+-fc`).
    pub fn joint_torques(
        &self,
        g: &[f64],
        gd: &[f64],
        gdd: &[f64],
        s: f64,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.inverse_dynamics(g, gd, gdd, 1.0, s, out)?;
        if self.drives.has_friction() {
            let n = self.n();
            let mut f = [0.0; MAX_DOF];
            self.drives.friction(n, gd, &mut f);
            for i in 0..n {
                out[i] += f[i];
            }
        }
        Ok(())
    }

    /// The mass matrix `M(g)` with the armature on its diagonal, into `out` (the identity
    /// outside the first `n` rows and columns).
    pub fn mass_matrix(
        &self,
        g: &[f64],
        s: f64,
        ws: &mut ModelWorkspace,
        out: &mut MassMatrix,
    ) -> Result<(), KinematicsError> {
        *out = MassMatrix::identity();
        self.robot.mass_matrix(g, s, ws, out)?;
        for i in 0..self.n() {
            out[(i, i)] += self.drives.armature[i];
        }
        Ok(())
    }

    /// The input matrix `B(g)` (row-major `n x m`).
    pub fn input_matrix(
        &self,
        g: &[f64],
        s: f64,
        b: &mut [[f64; MAX_DOF]; MAX_DOF],
    ) -> Result<(), KinematicsError> {
        self.robot.input_matrix(g, s, b)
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
        let gp = self.robot.path_coeffs_at(p, s, out)?;
        out.v = [0.0; MAX_DOF];
        out.band = [0.0; MAX_DOF];
        if !self.drives.is_none() {
            self.drives.add_path_terms(&gp, out);
        }
        Ok(())
    }

    /// Forward dynamics: `gdd` from `g`, `gd` and the actuator torques, with the drives'
    /// armature and friction (kinetic Coulomb friction: none at a joint at rest; the plant's
    /// stick-slip is [`Model::forward_dynamics_stick`]). Without drives, the kind's own.
    pub fn forward_dynamics(
        &self,
        g: &[f64],
        gd: &[f64],
        tau: &[f64],
        ws: &mut ModelWorkspace,
        gdd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        if self.drives.is_none() {
            return self.robot.forward_dynamics(g, gd, tau, ws, gdd);
        }
        let mut state = FrictionState {
            dir: [0.0; MAX_DOF],
            stuck: [false; MAX_DOF],
        };
        for i in 0..self.n() {
            state.dir[i] = if gd[i] > 0.0 {
                1.0
            } else if gd[i] < 0.0 {
                -1.0
            } else {
                0.0
            };
        }
        let mut hold = [0.0; MAX_DOF];
        self.forward_dynamics_stick(g, gd, tau, &state, ws, gdd, &mut hold)
    }

    /// Forward dynamics with each joint's Coulomb friction as `state` says: a slipping joint's
    /// friction is `fc_i dir_i` (plus the viscous `fv_i gd_i`), a stuck joint has no
    /// acceleration. `(M + A) gdd = tau - h(g, gd) - f` with `gdd_i = 0` at the stuck joints;
    /// `hold[i]` is the friction torque a stuck joint needs (`tau - h - f - (M + A) gdd` in its
    /// row: its static friction holds it while `|hold[i]| <= fc_i`), 0 elsewhere. The
    /// composite system is solved by Cholesky (the mass matrix with the stuck rows and
    /// columns replaced by the identity).
    #[expect(
        clippy::too_many_arguments,
        reason = "the state, its friction, two outputs"
    )]
    pub fn forward_dynamics_stick(
        &self,
        g: &[f64],
        gd: &[f64],
        tau: &[f64],
        state: &FrictionState,
        ws: &mut ModelWorkspace,
        gdd: &mut [f64],
        hold: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let n = self.n();
        let not_finite = KinematicsError::NotFinite {
            what: "forward dynamics with joint drives",
            s: f64::NAN,
        };
        let z = [0.0; MAX_DOF];
        let mut h = [0.0; MAX_DOF];
        self.robot
            .inverse_dynamics(g, gd, &z, 1.0, f64::NAN, &mut h)?;
        let mut mass = MassMatrix::identity();
        self.mass_matrix(g, f64::NAN, ws, &mut mass)?;
        let d = &self.drives;
        let mut rhs = [0.0; MAX_DOF];
        for i in 0..n {
            rhs[i] = tau[i] - h[i] - (d.coulomb[i] * state.dir[i] + d.viscous[i] * gd[i]);
        }
        let mut a = mass;
        let mut b = SVector::<f64, MAX_DOF>::zeros();
        for i in 0..n {
            if state.stuck[i] {
                for j in 0..MAX_DOF {
                    a[(i, j)] = 0.0;
                    a[(j, i)] = 0.0;
                }
                a[(i, i)] = 1.0;
            } else {
                b[i] = rhs[i];
            }
        }
        let chol = Cholesky::new(a).ok_or(not_finite.clone())?;
        let sol = chol.solve(&b);
        if !sol.iter().all(|x| x.is_finite()) {
            return Err(not_finite);
        }
        for i in 0..n {
            gdd[i] = if state.stuck[i] { 0.0 } else { sol[i] };
        }
        for i in 0..n {
            hold[i] = if state.stuck[i] {
                let mut r = rhs[i];
                for j in 0..n {
                    r -= mass[(i, j)] * gdd[j];
                }
                r
            } else {
                0.0
            };
        }
        Ok(())
    }

    /// The kinetic energy of the drives' rotors, `sum a_i gd_i^2 / 2`, J.
    fn armature_energy(&self, gd: &[f64]) -> f64 {
        let mut e = 0.0;
        for i in 0..self.n() {
            e += 0.5 * self.drives.armature[i] * gd[i] * gd[i];
        }
        e
    }

    /// Total mechanical energy (J) at `g`, `gd` (the rotors' with armature).
    pub fn energy(&self, g: &[f64], gd: &[f64]) -> Result<f64, KinematicsError> {
        let e = self.robot.energy(g, gd)?;
        Ok(if self.drives.has_armature() {
            e + self.armature_energy(gd)
        } else {
            e
        })
    }

    /// [`Model::energy`] reusing (and filling) `ws`'s pose cache.
    pub fn energy_cached(
        &self,
        g: &[f64],
        gd: &[f64],
        ws: &mut ModelWorkspace,
    ) -> Result<f64, KinematicsError> {
        let e = self.robot.energy_cached(g, gd, ws)?;
        Ok(if self.drives.has_armature() {
            e + self.armature_energy(gd)
        } else {
            e
        })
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
        self.robot.joints_from_gen_cached(g, gd, ws, q, qd)
    }

    /// Joint positions and velocities (what encoders report) from generalized coordinates.
    pub fn joints_from_gen(
        &self,
        g: &[f64],
        gd: &[f64],
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.robot.joints_from_gen(g, gd, q, qd)
    }

    /// Path-space coordinates and their rates (`X`, `Xdot`: what `f(s)` describes) from the
    /// measured joints.
    pub fn path_coords_from_joints(&self, q: &[f64], qd: &[f64], x: &mut [f64], xd: &mut [f64]) {
        self.robot.path_coords_from_joints(q, qd, x, xd);
    }

    /// See [`Robot::drawing`].
    pub fn drawing(&self, q: &[f64]) -> Option<Drawing> {
        self.robot.drawing(q)
    }

    /// See [`Robot::tool_point`].
    pub fn tool_point(&self, q: &[f64]) -> Option<[f64; 3]> {
        self.robot.tool_point(q)
    }

    /// See [`Robot::joint_names`].
    pub fn joint_names(&self) -> Vec<String> {
        self.robot.joint_names()
    }
}
