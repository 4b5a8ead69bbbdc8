//! [`Constraints`]: the rows of one model along one path, from equation (7) and the torque
//! box (the square case through `B^-1`, the redundant case through the zonotope's facets),
//! and from the joint velocity and acceleration limits of a serial arm.
//!
//! Joint limits (models whose generalized coordinates are the joints, [`Model::gen_are_joints`]),
//! with `qd_i = q_i'(s) sdot` and `qdd_i = q_i'(s) sddot + q_i''(s) sdot^2`:
//! - velocity `|qd_i| <= v_i`: one row on `x = sdot^2` alone, `0 u + q_i'^2 x <= v_i^2`,
//!   stored divided by `q_i'^2` (`b = 1`, `g = v_i^2 / q_i'^2`; no row where `q_i' = 0`);
//! - acceleration `|qdd_i| <= a_i`: two rows, `+-(q_i' u + q_i'' x) <= a_i`.
//!
//! They follow the torque rows in every [`Rows`] (at most `2 m + 3 m = 40` rows for `m = 8`,
//! within [`crate::constraints::rows::MAX_POINT_ROWS`]), so the reference solvers, the MVC and
//! the learners see them without knowing where each row came from.

use super::error::ConstraintError;
use super::rows::{AccelBounds, Rows};
use crate::model::{MAX_DOF, Model, PathCoeffs};
use crate::path::{Path, PathPoint};
use nalgebra::{SMatrix, Vector3};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Actuation {
    /// `B = I`.
    Identity,
    /// Square, invertible.
    Square,
    /// `n = 3 < m`.
    Zonotope,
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
    /// Joint velocity limits, rad/s (or m/s); `None`: no row.
    vel: [Option<f64>; MAX_DOF],
    /// Joint acceleration limits, rad/s^2 (or m/s^2); `None`: no rows.
    acc: [Option<f64>; MAX_DOF],
    point: PathPoint,
    coeffs: PathCoeffs,
}

impl Constraints {
    /// Rows for `model` along `path`.
    pub fn new(model: Model, path: Path) -> Result<Self, ConstraintError> {
        model.check_path(&path)?;
        let (n, m) = (model.n(), model.m());
        let kind = if n == m {
            match &model {
                Model::Serial { .. } | Model::Arm3d { .. } => Actuation::Identity,
                Model::DualArm(_) => Actuation::Square,
            }
        } else if n == 3 && m > 3 && m <= MAX_DOF {
            Actuation::Zonotope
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
            vel,
            acc,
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
            c.vel[i] = c.vel[i].map(|v| v * f);
            c.acc[i] = c.acc[i].map(|a| a * f);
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
        self.vel.iter().chain(&self.acc).any(Option::is_some)
    }

    /// Joint velocity limits (`None`: none), one per joint.
    pub fn velocity_limits(&self) -> &[Option<f64>] {
        &self.vel[..self.model.n()]
    }

    /// Joint acceleration limits (`None`: none), one per joint.
    pub fn acceleration_limits(&self) -> &[Option<f64>] {
        &self.acc[..self.model.n()]
    }

    /// Constraint rows at `s`: the torque rows, then the joint velocity and acceleration rows.
    pub fn rows(&mut self, s: f64, rows: &mut Rows) -> Result<(), ConstraintError> {
        self.eval_coeffs(s)?;
        rows_from_coeffs(
            &self.coeffs,
            self.kind,
            &self.tau_min,
            &self.tau_max,
            s,
            rows,
        )?;
        if self.has_joint_limits() {
            // q'(s), q''(s): the path's own derivatives in joint space, through the inverse
            // kinematics in task space.
            let gp = self.model.gen_on_path(&self.point, s)?;
            for i in 0..gp.n {
                let (dq, ddq) = (gp.dg[i], gp.ddg[i]);
                if let Some(v) = self.vel[i] {
                    // `q_i'^2 x <= v_i^2`, divided by `q_i'^2` so that `b = 1`: where this row
                    // is the MVC, `x_hi = g` exactly and `g - x_hi` is 0, not a rounding error
                    // below it (which would read as an empty `sddot` interval on the MVC).
                    let cap = v * v / (dq * dq);
                    if cap.is_finite() {
                        rows.push(0.0, 1.0, cap);
                    }
                }
                if let Some(a) = self.acc[i] {
                    rows.push(dq, ddq, a);
                    rows.push(-dq, -ddq, a);
                }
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
    /// `sdot^2 = x` (at the last evaluated `s`).
    pub fn required_force(&self, u: f64, x: f64) -> [f64; MAX_DOF] {
        let c = &self.coeffs;
        let mut w = [0.0; MAX_DOF];
        for i in 0..c.n {
            w[i] = c.c[i] * u + c.d[i] * x + c.e[i];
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
        self.kind != Actuation::Zonotope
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
            Actuation::Identity => {
                tau[..n].copy_from_slice(&w[..n]);
                Ok(())
            }
            Actuation::Square => {
                let (bm, _) = padded_square(&self.coeffs);
                let lu = bm.lu();
                let rhs =
                    nalgebra::SVector::<f64, MAX_DOF>::from_fn(
                        |i, _| if i < n { w[i] } else { 0.0 },
                    );
                let sol = lu.solve(&rhs).ok_or(ConstraintError::SingularInput { s })?;
                tau[..n].copy_from_slice(&sol.as_slice()[..n]);
                Ok(())
            }
            Actuation::Zonotope => Err(ConstraintError::Unsupported {
                n,
                m: self.coeffs.m,
            }),
        }
    }
}

fn padded_square(c: &PathCoeffs) -> (SMatrix<f64, MAX_DOF, MAX_DOF>, usize) {
    let n = c.n;
    let m = SMatrix::<f64, MAX_DOF, MAX_DOF>::from_fn(|i, j| {
        if i < n && j < n {
            c.b[i][j]
        } else if i == j {
            1.0
        } else {
            0.0
        }
    });
    (m, n)
}

/// Most facet pairs of a zonotope: `C(8, 2)` (its rows, twice that, fit in a [`Rows`]).
const MAX_FACETS: usize = MAX_DOF * (MAX_DOF - 1) / 2;

fn rows_from_coeffs(
    c: &PathCoeffs,
    kind: Actuation,
    tau_min: &[f64; MAX_DOF],
    tau_max: &[f64; MAX_DOF],
    s: f64,
    rows: &mut Rows,
) -> Result<(), ConstraintError> {
    let (n, m) = (c.n, c.m);
    rows.count = 0;
    // At most 2 m <= 16 box rows or 2 C(m, 2) <= 56 facet rows: always within capacity.
    let mut push = |a: f64, b: f64, g: f64| {
        rows.push(a, b, g);
    };
    match kind {
        Actuation::Identity | Actuation::Square => {
            // tau = B^-1 (c u + d x + e): transform c, d, e by B^-1 (identity for serial arms).
            let (mut ci, mut di, mut ei) = ([0.0; MAX_DOF], [0.0; MAX_DOF], [0.0; MAX_DOF]);
            if kind == Actuation::Identity {
                ci[..n].copy_from_slice(&c.c[..n]);
                di[..n].copy_from_slice(&c.d[..n]);
                ei[..n].copy_from_slice(&c.e[..n]);
            } else {
                let (bm, _) = padded_square(c);
                let lu = bm.lu();
                let v = |src: &[f64; MAX_DOF]| {
                    nalgebra::SVector::<f64, MAX_DOF>::from_fn(
                        |i, _| if i < n { src[i] } else { 0.0 },
                    )
                };
                for (src, dst) in [(&c.c, &mut ci), (&c.d, &mut di), (&c.e, &mut ei)] {
                    let sol = lu
                        .solve(&v(src))
                        .ok_or(ConstraintError::SingularInput { s })?;
                    dst[..n].copy_from_slice(&sol.as_slice()[..n]);
                }
            }
            for i in 0..m {
                push(ci[i], di[i], tau_max[i] - ei[i]);
                push(-ci[i], -di[i], ei[i] - tau_min[i]);
            }
        }
        Actuation::Zonotope => {
            let col = |j: usize| Vector3::new(c.b[0][j], c.b[1][j], c.b[2][j]);
            let head = |v: &[f64; MAX_DOF]| Vector3::new(v[0], v[1], v[2]);
            let (cc, cd, ce) = (head(&c.c), head(&c.d), head(&c.e));
            let mut centre = Vector3::zeros();
            let mut half = [0.0; MAX_DOF];
            let mut scale: f64 = 0.0;
            for j in 0..m {
                let mid = 0.5 * (tau_min[j] + tau_max[j]);
                half[j] = 0.5 * (tau_max[j] - tau_min[j]);
                let bj = col(j);
                centre += bj * mid;
                scale = scale.max(bj.norm());
            }
            // The facet normals first, then their rows written in place: the square roots and
            // divisions of one pair no longer wait on the rows of the last (the same
            // operations in the same order, so the same bits).
            let cols: [Vector3<f64>; MAX_DOF] =
                std::array::from_fn(|j| if j < m { col(j) } else { Vector3::zeros() });
            let mut normals = [Vector3::zeros(); MAX_FACETS];
            let mut facets = 0;
            for i in 0..m {
                for j in (i + 1)..m {
                    let nu = cols[i].cross(&cols[j]);
                    let len = nu.norm();
                    if len <= 1e-12 * scale * scale {
                        continue; // parallel generators: no facet
                    }
                    normals[facets] = nu / len;
                    facets += 1;
                }
            }
            for (f, nu) in normals[..facets].iter().enumerate() {
                let mut spread = 0.0;
                for k in 0..m {
                    spread += half[k] * nu.dot(&cols[k]).abs();
                }
                let (nc, nd, ne, nw) = (nu.dot(&cc), nu.dot(&cd), nu.dot(&ce), nu.dot(&centre));
                let r = 2 * f;
                (rows.a[r], rows.b[r], rows.g[r]) = (nc, nd, nw + spread - ne);
                (rows.a[r + 1], rows.b[r + 1], rows.g[r + 1]) = (-nc, -nd, -nw + spread + ne);
            }
            rows.count = 2 * facets;
            if rows.count == 0 {
                return Err(ConstraintError::DegenerateZonotope { s });
            }
        }
    }
    Ok(())
}
