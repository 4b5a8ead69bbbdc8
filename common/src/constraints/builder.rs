//! Canonical constraint rows `a_k(s) u + b_k(s) x <= g_k(s)` with `u = sddot`, `x = sdot^2`
//! (toppra's form), built from equation (7) and the torque box `tau_min <= tau <= tau_max`.
//!
//! - Square `B` (fully actuated, `n = m`): `tau = B^-1 (c u + d x + e)`, `2m` rows.
//! - Redundant `B` with `n = 3 < m` (the dual arm): the set of generalized forces the actuators
//!   can produce, `{B tau : tau in box}`, is a zonotope with generators `r_j b_j` (`b_j` the
//!   columns of `B`, `r_j` the half-widths of the box). Its facet normals are the cross products
//!   `b_i x b_j` of pairs of generators; for a normal `nu` the support value is
//!   `h(nu) = nu . B tau_mid + sum_k r_k |nu . b_k|`. Each facet pair gives the two rows
//!   `+-nu . (c u + d x + e) <= h(+-nu)`: exact, no LP at run time.
//!
//! From the rows: the `sddot` bounds at `(s, sdot)`, the maximum velocity curve `MVC(s)` (the
//! boundary of the non-feasible region: the largest `sdot` at which some `sddot` is
//! admissible), and the torque that realizes a chosen `sddot` (redundant case: a clarabel QP).
//!
//! Everything is evaluated allocation-free after construction; the QP solver is built once
//! and updated in place.

use crate::path::{Path, PathPoint};
use crate::robot::{KinematicsError, MAX_DOF, Model, PathCoeffs};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::SMatrix;
use thiserror::Error;

/// Largest number of rows of one path point (`2 * C(8, 2)` zonotope facets, or `2 m` box rows).
pub const MAX_POINT_ROWS: usize = 56;

/// Capacity of a [`Rows`] set: the rows of two adjacent grid points plus a few bounds (what a
/// reachability stage combines).
pub const MAX_ROWS: usize = 2 * MAX_POINT_ROWS + 8;

/// Constraint rows at one `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rows {
    /// Number of used rows.
    pub count: usize,
    /// Coefficient of `u = sddot`.
    pub a: [f64; MAX_ROWS],
    /// Coefficient of `x = sdot^2`.
    pub b: [f64; MAX_ROWS],
    /// Right-hand side.
    pub g: [f64; MAX_ROWS],
}

impl Default for Rows {
    fn default() -> Self {
        Self {
            count: 0,
            a: [0.0; MAX_ROWS],
            b: [0.0; MAX_ROWS],
            g: [0.0; MAX_ROWS],
        }
    }
}

/// Errors building or evaluating constraints.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConstraintError {
    /// Kinematics failed along the path.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// The actuation is neither square nor a 3-dimensional zonotope.
    #[error(
        "unsupported actuation: n = {n} equations, m = {m} actuators (need n = m, or n = 3 < m)"
    )]
    Unsupported { n: usize, m: usize },
    /// A square `B` is singular at `s`.
    #[error("input matrix B is singular at s = {s}")]
    SingularInput { s: f64 },
    /// The generators of the zonotope do not span the space at `s`.
    #[error("torque zonotope is degenerate at s = {s}: the columns of B do not span 3 dimensions")]
    DegenerateZonotope { s: f64 },
    /// The torque limits are inverted or not finite.
    #[error("torque limits of actuator {index} are invalid: min {min} > max {max} or not finite")]
    BadLimits { index: usize, min: f64, max: f64 },
    /// The torque QP failed.
    #[error("torque QP failed at s = {s}: {status}")]
    Qp { s: f64, status: String },
}

/// Admissible `sddot` interval at `(s, sdot)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelBounds {
    /// Smallest admissible `sddot`.
    pub lo: f64,
    /// Largest admissible `sddot`.
    pub hi: f64,
}

impl AccelBounds {
    /// Some `sddot` is admissible.
    pub fn feasible(&self) -> bool {
        self.lo <= self.hi
    }
}

/// The interval `[x_lo, x_hi]` of admissible `x = sdot^2` at one `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityRange {
    /// Smallest admissible `sdot^2` (0 when the robot can hold still at `s`).
    pub x_lo: f64,
    /// Largest admissible `sdot^2` (may be infinite).
    pub x_hi: f64,
}

impl VelocityRange {
    /// Non-empty.
    pub fn feasible(&self) -> bool {
        self.x_lo <= self.x_hi
    }

    /// `MVC(s) = sqrt(x_hi)` (0 when empty).
    pub fn mvc(&self) -> f64 {
        if self.feasible() {
            self.x_hi.max(0.0).sqrt()
        } else {
            0.0
        }
    }
}

impl Rows {
    /// Append one row `a u + b x <= g`; returns `false` (and appends nothing) when full.
    pub fn push(&mut self, a: f64, b: f64, g: f64) -> bool {
        if self.count >= MAX_ROWS {
            return false;
        }
        let k = self.count;
        self.a[k] = a;
        self.b[k] = b;
        self.g[k] = g;
        self.count += 1;
        true
    }

    /// `sddot` bounds at `x = sdot^2`. Rows with `a = 0` only restrict `x`; if one is
    /// violated the interval is returned empty (`lo > hi`).
    pub fn accel_bounds(&self, x: f64) -> AccelBounds {
        let mut lo = f64::NEG_INFINITY;
        let mut hi = f64::INFINITY;
        for k in 0..self.count {
            let (a, b, g) = (self.a[k], self.b[k], self.g[k]);
            let r = g - b * x;
            if a > 0.0 {
                hi = hi.min(r / a);
            } else if a < 0.0 {
                lo = lo.max(r / a);
            } else if r < 0.0 {
                return AccelBounds {
                    lo: f64::INFINITY,
                    hi: f64::NEG_INFINITY,
                };
            }
        }
        AccelBounds { lo, hi }
    }

    /// Range of admissible `x = sdot^2`: the projection of the polygon `{(u, x) : rows}` on
    /// `x`, exactly, from every pair of an upper row (`a_j > 0`) and a lower row (`a_k < 0`):
    /// `(g_k - b_k x) / a_k <= (g_j - b_j x) / a_j`, i.e. `alpha - beta x >= 0` with
    /// `alpha = g_j |a_k| + g_k a_j`, `beta = b_j |a_k| + b_k a_j`.
    pub fn velocity_range(&self) -> VelocityRange {
        let mut x_lo: f64 = 0.0;
        let mut x_hi = f64::INFINITY;
        let mut half_line = |alpha: f64, beta: f64| {
            if beta > 0.0 {
                x_hi = x_hi.min(alpha / beta);
            } else if beta < 0.0 {
                x_lo = x_lo.max(alpha / beta);
            } else if alpha < 0.0 {
                x_lo = f64::INFINITY;
            }
        };
        for j in 0..self.count {
            let (aj, bj, gj) = (self.a[j], self.b[j], self.g[j]);
            if aj == 0.0 {
                half_line(gj, bj);
                continue;
            }
            if aj < 0.0 {
                continue;
            }
            for k in 0..self.count {
                let (ak, bk, gk) = (self.a[k], self.b[k], self.g[k]);
                if ak >= 0.0 {
                    continue;
                }
                half_line(gj * -ak + gk * aj, bj * -ak + bk * aj);
            }
        }
        VelocityRange { x_lo, x_hi }
    }
}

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
                Model::Serial { .. } => Actuation::Identity,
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
        let point = PathPoint::zeros(path.dim());
        let coeffs = PathCoeffs::zeros(n, m);
        Ok(Self {
            model,
            path,
            kind,
            tau_min,
            tau_max,
            point,
            coeffs,
        })
    }

    /// A copy whose torque box is scaled by `factor` (in `(0, 1]`: plan with a margin).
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

    /// Constraint rows at `s`.
    pub fn rows(&mut self, s: f64, rows: &mut Rows) -> Result<(), ConstraintError> {
        self.eval_coeffs(s)?;
        rows_from_coeffs(
            &self.coeffs,
            self.kind,
            &self.tau_min,
            &self.tau_max,
            s,
            rows,
        )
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
            let col = |j: usize| [c.b[0][j], c.b[1][j], c.b[2][j]];
            let mut centre = [0.0; 3];
            let mut half = [0.0; MAX_DOF];
            let mut scale: f64 = 0.0;
            for j in 0..m {
                let mid = 0.5 * (tau_min[j] + tau_max[j]);
                half[j] = 0.5 * (tau_max[j] - tau_min[j]);
                let bj = col(j);
                for r in 0..3 {
                    centre[r] += bj[r] * mid;
                }
                scale = scale.max(norm3(bj));
            }
            for i in 0..m {
                for j in (i + 1)..m {
                    let nu = cross3(col(i), col(j));
                    let len = norm3(nu);
                    if len <= 1e-12 * scale * scale {
                        continue; // parallel generators: no facet
                    }
                    let nu = [nu[0] / len, nu[1] / len, nu[2] / len];
                    let mut spread = 0.0;
                    for k in 0..m {
                        spread += half[k] * dot3(nu, col(k)).abs();
                    }
                    let nc = dot3(nu, [c.c[0], c.c[1], c.c[2]]);
                    let nd = dot3(nu, [c.d[0], c.d[1], c.d[2]]);
                    let ne = dot3(nu, [c.e[0], c.e[1], c.e[2]]);
                    let nw = dot3(nu, centre);
                    push(nc, nd, nw + spread - ne);
                    push(-nc, -nd, -nw + spread + ne);
                }
            }
            if rows.count == 0 {
                return Err(ConstraintError::DegenerateZonotope { s });
            }
        }
    }
    Ok(())
}

#[inline]
fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn norm3(a: [f64; 3]) -> f64 {
    dot3(a, a).sqrt()
}

/// Torque that realizes a required generalized force `w = B tau` for a redundant `B`:
///
/// `min 1/2 sum_i (tau_i / tau_scale_i)^2 + rho/2 |sigma|^2` s.t. `B tau + sigma = w`,
/// `tau_min <= tau <= tau_max`,
///
/// i.e. the least torque normalized by each actuator's capacity (spreads the load evenly over
/// the actuators relative to their limits). The slack `sigma` (weight `rho = 1e6`) keeps the
/// problem feasible when `w` lies on or a hair outside the zonotope (bang-bang commands sit on
/// its boundary); its size is returned so a caller can see how far `w` was outside.
/// Built once with a fixed sparsity pattern and updated in place (`update_A`, `update_b`).
pub struct TorqueQp {
    m: usize,
    solver: DefaultSolver<f64>,
    a_values: Vec<f64>,
    b_values: Vec<f64>,
    /// Positions in `a_values` of `B[r][j]`.
    b_index: [[usize; MAX_DOF]; 3],
}

impl std::fmt::Debug for TorqueQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TorqueQp")
            .field("m", &self.m)
            .finish_non_exhaustive()
    }
}

/// Result of a torque QP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpTorque {
    /// Torques (first `m` used).
    pub tau: [f64; MAX_DOF],
    /// Norm of the slack `|B tau - w|`.
    pub residual: f64,
}

const QP_RHO: f64 = 1e6;

impl TorqueQp {
    /// Solver for `m` actuators with the given limits (`n = 3`).
    pub fn new(tau_min: &[f64], tau_max: &[f64]) -> Result<Self, ConstraintError> {
        let m = tau_min.len();
        if m != tau_max.len() || m == 0 || m > MAX_DOF {
            return Err(ConstraintError::Unsupported { n: 3, m });
        }
        let nv = m + 3;
        // P: diagonal, 1 / scale^2 on tau, rho on sigma.
        let mut p_diag = Vec::with_capacity(nv);
        for i in 0..m {
            let sc = tau_max[i].abs().max(tau_min[i].abs()).max(1e-9);
            p_diag.push(1.0 / (sc * sc));
        }
        p_diag.extend([QP_RHO; 3]);
        let p = CscMatrix::new(nv, nv, (0..=nv).collect(), (0..nv).collect(), p_diag);
        // A rows: 0..3 equality [B I3], then 3..3+m: tau <= max, 3+m..3+2m: -tau <= -min.
        let rows = 3 + 2 * m;
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut values = Vec::new();
        let mut b_index = [[0usize; MAX_DOF]; 3];
        for j in 0..m {
            for (r, idx) in b_index.iter_mut().enumerate() {
                idx[j] = values.len();
                rowval.push(r);
                values.push(1.0); // placeholder, overwritten by update (kept nonzero)
            }
            rowval.push(3 + j);
            values.push(1.0);
            rowval.push(3 + m + j);
            values.push(-1.0);
            colptr.push(values.len());
        }
        for r in 0..3 {
            rowval.push(r);
            values.push(1.0);
            colptr.push(values.len());
        }
        let a = CscMatrix::new(rows, nv, colptr, rowval, values.clone());
        let mut b = vec![0.0; rows];
        for j in 0..m {
            b[3 + j] = tau_max[j];
            b[3 + m + j] = -tau_min[j];
        }
        let cones = [
            SupportedConeT::ZeroConeT(3),
            SupportedConeT::NonnegativeConeT(2 * m),
        ];
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            equilibrate_enable: false,
            ..DefaultSettings::default()
        };
        let q = vec![0.0; nv];
        let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| {
            ConstraintError::Qp {
                s: f64::NAN,
                status: e.to_string(),
            }
        })?;
        Ok(Self {
            m,
            solver,
            a_values: values,
            b_values: b,
            b_index,
        })
    }

    /// Solve for `B` (3 x m, from `coeffs`) and required force `w`.
    pub fn solve(
        &mut self,
        coeffs: &PathCoeffs,
        w: &[f64; MAX_DOF],
        s: f64,
    ) -> Result<QpTorque, ConstraintError> {
        for r in 0..3 {
            for j in 0..self.m {
                self.a_values[self.b_index[r][j]] = coeffs.b[r][j];
            }
            self.b_values[r] = w[r];
        }
        self.solver
            .update_A(&self.a_values)
            .and_then(|_| self.solver.update_b(&self.b_values))
            .map_err(|e| ConstraintError::Qp {
                s,
                status: e.to_string(),
            })?;
        self.solver.solve();
        let status = self.solver.solution.status;
        if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            return Err(ConstraintError::Qp {
                s,
                status: format!("{status:?}"),
            });
        }
        let x = &self.solver.solution.x;
        let mut tau = [0.0; MAX_DOF];
        tau[..self.m].copy_from_slice(&x[..self.m]);
        let residual = norm3([x[self.m], x[self.m + 1], x[self.m + 2]]);
        Ok(QpTorque { tau, residual })
    }
}
