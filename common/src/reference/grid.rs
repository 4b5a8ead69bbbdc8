//! The constraint rows on a grid, computed once and shared by both solvers, and the time of
//! a profile on it.

use crate::constraints::{ConstraintError, Constraints, Rows};
use thiserror::Error;

/// Default grid size (intervals).
pub const DEFAULT_GRID: usize = 1000;

/// Errors of the reference solvers.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ReferenceError {
    /// Constraint rows could not be built.
    #[error(transparent)]
    Constraints(#[from] ConstraintError),
    /// Grid too small.
    #[error("grid must have at least 2 intervals, got {0}")]
    Grid(usize),
    /// No rest-to-rest motion exists.
    #[error("no feasible rest-to-rest motion: the controllable set is empty at s = {s}")]
    Infeasible { s: f64 },
    /// The SOCP solver did not converge.
    #[error("SOCP solver failed: {0}")]
    Socp(String),
}

/// Precomputed rows on a grid, reusable by both solvers.
#[derive(Debug, Clone)]
pub struct GridRows {
    /// Grid points.
    pub s: Vec<f64>,
    /// Rows at each grid point.
    pub rows: Vec<Rows>,
    /// `MVC(s_i)`.
    pub mvc: Vec<f64>,
}

impl GridRows {
    /// Rows at `n + 1` evenly spaced points of the path.
    pub fn new(cons: &mut Constraints, n: usize) -> Result<Self, ReferenceError> {
        let (s0, sf) = (cons.path().s0(), cons.path().sf());
        Self::new_range(cons, s0, sf, n)
    }

    /// Rows at `n + 1` evenly spaced points of `[s0, sf]`, which may reach beyond the path's
    /// own end (paths are defined a little beyond it): a rest-to-rest motion to another end.
    pub fn new_range(
        cons: &mut Constraints,
        s0: f64,
        sf: f64,
        n: usize,
    ) -> Result<Self, ReferenceError> {
        if n < 2 {
            return Err(ReferenceError::Grid(n));
        }
        if !(s0.is_finite() && sf.is_finite() && sf > s0) {
            return Err(ReferenceError::Infeasible { s: sf });
        }
        let s: Vec<f64> = (0..=n)
            .map(|i| s0 + (sf - s0) * i as f64 / n as f64)
            .collect();
        let mut rows = vec![Rows::default(); n + 1];
        let mut mvc = vec![0.0; n + 1];
        for i in 0..=n {
            cons.rows(s[i], &mut rows[i])?;
            mvc[i] = rows[i].velocity_range().mvc();
        }
        Ok(Self { s, rows, mvc })
    }

    /// Keep the profile below `kappa * MVC(s)` (`kappa` in `(0, 1]`): a row `x <= kappa^2
    /// MVC^2` at every grid point. Plans that touch the MVC only tangentially (the circle's
    /// critical point) leave no room for a real plant; this gives them a velocity margin.
    pub fn cap_velocity(&mut self, kappa: f64) {
        if !(kappa.is_finite() && kappa > 0.0 && kappa < 1.0) {
            return;
        }
        for (rows, mvc) in self.rows.iter_mut().zip(&self.mvc) {
            if mvc.is_finite() {
                rows.push(0.0, 1.0, kappa * kappa * mvc * mvc);
            }
        }
    }

    /// Number of intervals.
    pub fn n(&self) -> usize {
        self.s.len() - 1
    }

    /// Stage rows of interval `i` on `(u_i, x_i)`: rows at `s_i`, rows at `s_{i+1}` shifted
    /// by `x_{i+1} = x + 2 Delta u`, and `lo <= x + 2 Delta u <= hi` (the next set).
    pub fn stage(&self, i: usize, next: (f64, f64), out: &mut Rows) {
        let delta = self.s[i + 1] - self.s[i];
        // The used rows only (a whole `Rows` is 2.9 kB, the used ones about a quarter).
        let own = &self.rows[i];
        let n = own.count;
        out.a[..n].copy_from_slice(&own.a[..n]);
        out.b[..n].copy_from_slice(&own.b[..n]);
        out.g[..n].copy_from_slice(&own.g[..n]);
        out.count = n;
        let r = &self.rows[i + 1];
        for k in 0..r.count {
            out.push(r.a[k] + 2.0 * delta * r.b[k], r.b[k], r.g[k]);
        }
        out.push(2.0 * delta, 1.0, next.1);
        out.push(-2.0 * delta, -1.0, -next.0);
    }
}

/// Time of a profile `x_i` on grid `s_i`: `sum 2 Delta / (sqrt(x_i) + sqrt(x_{i+1}))`.
pub fn profile_time(s: &[f64], x: &[f64]) -> f64 {
    let mut t = 0.0;
    for i in 0..s.len().saturating_sub(1) {
        let den = x[i].max(0.0).sqrt() + x[i + 1].max(0.0).sqrt();
        t += 2.0 * (s[i + 1] - s[i]) / den;
    }
    t
}
