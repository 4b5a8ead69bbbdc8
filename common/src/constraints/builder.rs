//! [`Constraints`]: the rows of one model along one path, from equation (7), each kind of
//! constraint by its own producer: the torque box of a square actuation
//! ([`super::torque_box`]), the torque zonotope of a redundant one ([`super::zonotope`]), the
//! joints' velocity and acceleration limits ([`super::joint_limits`], for models whose
//! generalized coordinates are the joints, [`Model::gen_are_joints`]).
//!
//! The joint rows follow the torque rows in every [`Rows`] (at most `2 m + 3 m = 40` rows for
//! `m = 8`, `4 m + 3 m = 56` with viscous friction, within
//! [`crate::constraints::rows::MAX_POINT_ROWS`]), so the reference solvers, the MVC and the
//! learners see them without knowing where each row came from. A new kind of constraint is a
//! producer of rows in a file of its own, called from [`Constraints::rows`].
//!
//! The model's joint drives enter through equation (7)'s coefficients (armature in `c` and
//! `d`, Coulomb friction in `e` and its static band) and, for viscous friction, through the
//! rows of [`super::viscous`], exact at the model's speed reference
//! ([`crate::model::SpeedReference`]: the reference optimum once it is solved) or, without
//! one, at the maximum velocity curve of the rows without the viscous terms.

use super::error::ConstraintError;
use super::joint_limits::{JointAcceleration, JointVelocity};
use super::rows::{AccelBounds, Rows};
use super::torque_box::{TorqueBox, padded_square};
use super::zonotope::Zonotope;
use crate::model::{MAX_DOF, Model, PathCoeffs, SpeedReference};
use crate::path::{Path, PathPoint};

/// The torque rows' producer of the actuation.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Actuation {
    /// Square: `B = I` or invertible.
    Square(TorqueBox),
    /// `n = 3 < m`.
    Zonotope(Zonotope),
}

/// Constraint-row builder for one model and path. Immutable after construction apart from
/// its scratch buffers.
#[derive(Debug, Clone)]
pub struct Constraints {
    model: Model,
    path: Path,
    kind: Actuation,
    tau_min: [f64; MAX_DOF],
    tau_max: [f64; MAX_DOF],
    /// Joint velocity limits, rad/s (or m/s).
    vel: JointVelocity,
    /// Joint acceleration limits, rad/s^2 (or m/s^2).
    acc: JointAcceleration,
    point: PathPoint,
    coeffs: PathCoeffs,
}

impl Constraints {
    /// Rows for `model` along `path`.
    pub fn new(model: Model, path: Path) -> Result<Self, ConstraintError> {
        model.check_path(&path)?;
        let (n, m) = (model.n(), model.m());
        let kind = if n == m {
            Actuation::Square(TorqueBox {
                identity: model.input_is_identity(),
            })
        } else if n == 3 && m > 3 && m <= MAX_DOF {
            Actuation::Zonotope(Zonotope)
        } else {
            return Err(ConstraintError::Unsupported { n, m });
        };
        let mut tau_min = [0.0; MAX_DOF];
        let mut tau_max = [0.0; MAX_DOF];
        for i in 0..m {
            let (lo, hi) = (model.tau_min()[i], model.tau_max()[i]);
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(ConstraintError::BadLimits {
                    index: i,
                    min: lo,
                    max: hi,
                });
            }
            tau_min[i] = lo;
            tau_max[i] = hi;
        }
        let (mut vel, mut acc) = ([None; MAX_DOF], [None; MAX_DOF]);
        if model.gen_are_joints() {
            for (what, src, dst) in [
                ("velocity", model.velocity_limits(), &mut vel),
                ("acceleration", model.acceleration_limits(), &mut acc),
            ] {
                for i in 0..n {
                    if let Some(v) = src[i] {
                        if !(v.is_finite() && v > 0.0) {
                            return Err(ConstraintError::BadJointLimit {
                                what,
                                index: i,
                                value: v,
                            });
                        }
                        dst[i] = Some(v);
                    }
                }
            }
        }
        let point = PathPoint::zeros(path.dim());
        let coeffs = PathCoeffs::zeros(n, m);
        Ok(Self {
            model,
            path,
            kind,
            tau_min,
            tau_max,
            vel: JointVelocity(vel),
            acc: JointAcceleration(acc),
            point,
            coeffs,
        })
    }

    /// A copy whose torque box and joint velocity and acceleration limits are scaled by
    /// `factor` (in `(0, 1]`: plan with a margin).
    pub fn with_limit_scale(&self, factor: f64) -> Self {
        let mut c = self.clone();
        let f = if factor.is_finite() && factor > 0.0 {
            factor
        } else {
            1.0
        };
        for i in 0..MAX_DOF {
            c.tau_min[i] *= f;
            c.tau_max[i] *= f;
            c.vel.0[i] = c.vel.0[i].map(|v| v * f);
            c.acc.0[i] = c.acc.0[i].map(|a| a * f);
        }
        c
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Coefficients of equation (7) at the last evaluated `s`.
    pub fn coeffs(&self) -> &PathCoeffs {
        &self.coeffs
    }

    /// Evaluate equation (7) at `s` into the internal buffer and return it.
    pub fn eval_coeffs(&mut self, s: f64) -> Result<&PathCoeffs, ConstraintError> {
        self.path.eval(s, &mut self.point);
        self.model
            .path_coeffs_at(&self.point, s, &mut self.coeffs)?;
        Ok(&self.coeffs)
    }

    /// Whether any joint velocity or acceleration limit is set.
    pub fn has_joint_limits(&self) -> bool {
        self.vel.0.iter().chain(&self.acc.0).any(Option::is_some)
    }

    /// Joint velocity limits (`None`: none), one per joint.
    pub fn velocity_limits(&self) -> &[Option<f64>] {
        &self.vel.0[..self.model.n()]
    }

    /// Joint acceleration limits (`None`: none), one per joint.
    pub fn acceleration_limits(&self) -> &[Option<f64>] {
        &self.acc.0[..self.model.n()]
    }

    /// Sets (or clears) the speed profile the viscous friction's rows are exact at, on this
    /// builder's model (see [`Model::set_speed_reference`]).
    pub fn set_speed_reference(&mut self, reference: Option<SpeedReference>) {
        self.model.set_speed_reference(reference);
    }

    /// Whether the model has viscous friction (whose rows depend on a speed reference).
    pub fn has_viscous(&self) -> bool {
        self.model.drives().has_viscous()
    }

    /// Constraint rows at `s`: the torque rows, then each joint's velocity and acceleration
    /// rows.
    pub fn rows(&mut self, s: f64, rows: &mut Rows) -> Result<(), ConstraintError> {
        self.eval_coeffs(s)?;
        let n = self.coeffs.n;
        let viscous_at = if self.coeffs.v[..n].iter().any(|&v| v != 0.0) {
            Some(self.viscous_speed(s, rows)?)
        } else {
            None
        };
        rows.count = 0;
        self.torque_rows(s, viscous_at, rows)?;
        self.joint_rows(s, rows)
    }

    /// The speed `sdot` at `s` the viscous rows are exact at: the model's speed reference
    /// there, else the maximum velocity curve of the rows without the viscous terms (written
    /// into `rows` to find it), else 1 where that is unbounded.
    fn viscous_speed(&mut self, s: f64, rows: &mut Rows) -> Result<f64, ConstraintError> {
        if let Some(r) = self.model.speed_reference() {
            return Ok(r.at(s).sqrt());
        }
        rows.count = 0;
        self.torque_rows(s, None, rows)?;
        self.joint_rows(s, rows)?;
        let x = rows.velocity_range().x_hi;
        Ok(if x.is_finite() && x > 0.0 {
            x.sqrt()
        } else if x > 0.0 {
            1.0
        } else {
            1e-6
        })
    }

    /// The torque rows at `s` (coefficients evaluated there), appended to `rows`.
    fn torque_rows(
        &self,
        s: f64,
        viscous_at: Option<f64>,
        rows: &mut Rows,
    ) -> Result<(), ConstraintError> {
        let limits = (&self.tau_min, &self.tau_max);
        match &self.kind {
            Actuation::Square(b) => b.rows(&self.coeffs, limits, s, viscous_at, rows),
            Actuation::Zonotope(z) => z.rows(&self.coeffs, limits, s, rows),
        }
    }

    /// Each joint's velocity and acceleration rows at `s` (the point evaluated there),
    /// appended to `rows`.
    fn joint_rows(&self, s: f64, rows: &mut Rows) -> Result<(), ConstraintError> {
        if self.has_joint_limits() {
            // q'(s), q''(s): the path's own derivatives in joint space, through the inverse
            // kinematics in task space.
            let gp = self.model.gen_on_path(&self.point, s)?;
            for i in 0..gp.n {
                self.vel.rows(&gp, i, rows);
                self.acc.rows(&gp, i, rows);
            }
        }
        Ok(())
    }

    /// `sddot` bounds at `(s, sdot)`.
    pub fn accel_bounds(&mut self, s: f64, sdot: f64) -> Result<AccelBounds, ConstraintError> {
        let mut rows = Rows::default();
        self.rows(s, &mut rows)?;
        Ok(rows.accel_bounds(sdot * sdot))
    }

    /// `MVC(s)`: the largest `sdot` at which some `sddot` is admissible.
    pub fn mvc(&mut self, s: f64) -> Result<f64, ConstraintError> {
        let mut rows = Rows::default();
        self.rows(s, &mut rows)?;
        Ok(rows.velocity_range().mvc())
    }

    /// Generalized force `w = c u + d x + e` the actuators must produce for `sddot = u` at
    /// `sdot^2 = x` (at the last evaluated `s`), with the viscous friction `v sqrt(x)` where
    /// the model has it (exact: no row's bound).
    pub fn required_force(&self, u: f64, x: f64) -> [f64; MAX_DOF] {
        let c = &self.coeffs;
        let mut w = [0.0; MAX_DOF];
        for i in 0..c.n {
            w[i] = c.c[i] * u + c.d[i] * x + c.e[i];
            if c.v[i] != 0.0 {
                w[i] += c.v[i] * x.max(0.0).sqrt();
            }
        }
        w
    }

    /// Half-widths and centre of the torque box.
    pub fn box_limits(&self) -> (&[f64], &[f64]) {
        let m = self.model.m();
        (&self.tau_min[..m], &self.tau_max[..m])
    }

    /// Whether `B` is square (torque follows from `sddot` uniquely).
    pub fn is_square(&self) -> bool {
        matches!(self.kind, Actuation::Square(_))
    }

    /// Torque realizing `w` for a square `B` (at the last evaluated `s`).
    pub fn square_torque(
        &self,
        w: &[f64; MAX_DOF],
        s: f64,
        tau: &mut [f64],
    ) -> Result<(), ConstraintError> {
        let n = self.coeffs.n;
        match self.kind {
            Actuation::Square(TorqueBox { identity: true }) => {
                tau[..n].copy_from_slice(&w[..n]);
                Ok(())
            }
            Actuation::Square(TorqueBox { identity: false }) => {
                let lu = padded_square(&self.coeffs).lu();
                let rhs =
                    nalgebra::SVector::<f64, MAX_DOF>::from_fn(
                        |i, _| if i < n { w[i] } else { 0.0 },
                    );
                let sol = lu.solve(&rhs).ok_or(ConstraintError::SingularInput { s })?;
                tau[..n].copy_from_slice(&sol.as_slice()[..n]);
                Ok(())
            }
            Actuation::Zonotope(_) => Err(ConstraintError::Unsupported {
                n,
                m: self.coeffs.m,
            }),
        }
    }
}
