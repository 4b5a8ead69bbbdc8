//! The torque allocation of a redundant actuation (the dual arm): the least capacity-weighted
//! torque that produces a required generalized force, a clarabel QP built once and updated in
//! place every tick.
//!
//! Two settings: [`TorqueQp::new`] with clarabel's default tolerances (`1e-8` in the relative
//! gap and feasibility, `AlmostSolved` accepted), what the reference's torque check uses; and
//! [`TorqueQp::precise`] (`1e-12`, only `Solved` accepted), the reference the active-set
//! [`TorqueAllocator`](super::allocation::TorqueAllocator) is cross-checked against: at
//! clarabel's defaults the interior point's own error (up to ~2e-8 relative in the objective,
//! ~6e-7 of a limit outside the box where `w` is far outside the zonotope) is as large as the
//! agreement to be shown.

use super::error::ConstraintError;
use crate::model::{MAX_DOF, PathCoeffs};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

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
    /// Accept `AlmostSolved` (clarabel's reduced tolerances) as a solution.
    almost: bool,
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

/// Weight `rho` of the slack `sigma` in the torque QP (both solvers).
pub const QP_RHO: f64 = 1e6;

impl TorqueQp {
    /// Solver for `m` actuators with the given limits (`n = 3`), clarabel's default tolerances.
    pub fn new(tau_min: &[f64], tau_max: &[f64]) -> Result<Self, ConstraintError> {
        Self::build(tau_min, tau_max, false)
    }

    /// The same with tight tolerances (`1e-12` relative and absolute in the gap and
    /// feasibility, `AlmostSolved` refused): the cross-check's reference (module docs).
    pub fn precise(tau_min: &[f64], tau_max: &[f64]) -> Result<Self, ConstraintError> {
        Self::build(tau_min, tau_max, true)
    }

    fn build(tau_min: &[f64], tau_max: &[f64], precise: bool) -> Result<Self, ConstraintError> {
        let m = tau_min.len();
        if m != tau_max.len() || m == 0 || m > MAX_DOF {
            return Err(ConstraintError::Unsupported { n: 3, m });
        }
        let nv = m + 3;
        let p = objective(tau_min, tau_max);
        let (a, values, b_index) = constraint_matrix(m);
        let b = constraint_bounds(tau_min, tau_max);
        let cones = [
            SupportedConeT::ZeroConeT(3),
            SupportedConeT::NonnegativeConeT(2 * m),
        ];
        let settings = solver_settings(precise);
        let q = vec![0.0; nv];
        let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| {
            ConstraintError::Qp {
                s: f64::NAN,
                status: e.to_string(),
            }
        })?;
        Ok(Self {
            m,
            almost: !precise,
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
        let solved =
            status == SolverStatus::Solved || (self.almost && status == SolverStatus::AlmostSolved);
        if !solved {
            return Err(ConstraintError::Qp {
                s,
                status: format!("{status:?}"),
            });
        }
        let x = &self.solver.solution.x;
        let mut tau = [0.0; MAX_DOF];
        tau[..self.m].copy_from_slice(&x[..self.m]);
        let residual = nalgebra::Vector3::new(x[self.m], x[self.m + 1], x[self.m + 2]).norm();
        Ok(QpTorque { tau, residual })
    }
}

/// The QP's objective matrix `P` over `(tau, sigma)`: diagonal, `1 / scale^2` on each torque,
/// `rho` on the slack.
fn objective(tau_min: &[f64], tau_max: &[f64]) -> CscMatrix<f64> {
    let m = tau_min.len();
    let nv = m + 3;
    // P: diagonal, 1 / scale^2 on tau, rho on sigma.
    let mut p_diag = Vec::with_capacity(nv);
    for i in 0..m {
        let sc = tau_max[i].abs().max(tau_min[i].abs()).max(1e-9);
        p_diag.push(1.0 / (sc * sc));
    }
    p_diag.extend([QP_RHO; 3]);
    CscMatrix::new(nv, nv, (0..=nv).collect(), (0..nv).collect(), p_diag)
}

/// The QP's constraint matrix `A` for `m` actuators (placeholders where `B` goes), its values
/// and the positions of `B[r][j]` among them.
fn constraint_matrix(m: usize) -> (CscMatrix<f64>, Vec<f64>, [[usize; MAX_DOF]; 3]) {
    let nv = m + 3;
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
    (a, values, b_index)
}

/// The QP's constraint right-hand side `b`: `w` (zero until a solve) on the equality rows,
/// then the torque limits.
fn constraint_bounds(tau_min: &[f64], tau_max: &[f64]) -> Vec<f64> {
    let m = tau_min.len();
    let rows = 3 + 2 * m;
    let mut b = vec![0.0; rows];
    for j in 0..m {
        b[3 + j] = tau_max[j];
        b[3 + m + j] = -tau_min[j];
    }
    b
}

/// Clarabel's settings: its default tolerances, or tight ones where `precise`.
fn solver_settings(precise: bool) -> DefaultSettings<f64> {
    let mut settings = DefaultSettings {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        equilibrate_enable: false,
        ..DefaultSettings::default()
    };
    if precise {
        settings.tol_gap_abs = 1e-12;
        settings.tol_gap_rel = 1e-12;
        settings.tol_feas = 1e-12;
        settings.tol_ktratio = 1e-9;
        settings.max_iter = 400;
    }
    settings
}
