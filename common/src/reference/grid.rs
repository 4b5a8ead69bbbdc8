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

/// Precomputed rows on a grid, reusable by both solvers. Each point's used rows are stored
/// back to back (a whole [`Rows`] is 2.9 kB, a point of the dual arm uses 30 of its 120 rows:
/// the grid of 1001 points would be 2.9 MB to clear, and is 0.7 MB).
#[derive(Debug, Clone)]
pub struct GridRows {
    /// Grid points.
    pub s: Vec<f64>,
    /// `MVC(s_i)`.
    pub mvc: Vec<f64>,
    /// Rows of point `i` are `start[i]..start[i + 1]` of `a`, `b`, `g`.
    start: Vec<usize>,
    a: Vec<f64>,
    b: Vec<f64>,
    g: Vec<f64>,
}

/// The rows of one grid point, as slices of one length (`a_k u + b_k x <= g_k`).
#[derive(Debug, Clone, Copy)]
pub struct PointRows<'a> {
    /// Coefficients of `u = sddot`.
    pub a: &'a [f64],
    /// Coefficients of `x = sdot^2`.
    pub b: &'a [f64],
    /// Right-hand sides.
    pub g: &'a [f64],
}

impl PointRows<'_> {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }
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
        Self::from_fn(s0, sf, n, |s, rows| cons.rows(s, rows))
    }

    /// Rows at `n + 1` evenly spaced points of `[s0, sf]`, each from `rows_at(s, rows)` (which
    /// fills `rows` with the rows at `s`): for rows of more than one [`Constraints`], such as
    /// a torque margin on part of the path only.
    pub fn from_fn(
        s0: f64,
        sf: f64,
        n: usize,
        mut rows_at: impl FnMut(f64, &mut Rows) -> Result<(), ConstraintError>,
    ) -> Result<Self, ReferenceError> {
        let s = grid_points(s0, sf, n)?;
        let points = s.len();
        let mut grid = Self {
            s,
            mvc: Vec::with_capacity(points),
            start: Vec::with_capacity(points + 1),
            a: Vec::new(),
            b: Vec::new(),
            g: Vec::new(),
        };
        grid.start.push(0);
        let mut rows = Rows::default();
        for i in 0..points {
            rows_at(grid.s[i], &mut rows)?;
            // From the last point's upper end: the MVC changes little between grid points.
            let range = match grid.mvc.last() {
                Some(&v) if v > 0.0 && v < f64::INFINITY => rows.velocity_range_near(v * v),
                _ => rows.velocity_range(),
            };
            grid.mvc.push(range.mvc());
            let k = rows.count;
            if i == 0 {
                // Every point has about as many rows as the first.
                for v in [&mut grid.a, &mut grid.b, &mut grid.g] {
                    v.reserve(k * points);
                }
            }
            grid.a.extend_from_slice(&rows.a[..k]);
            grid.b.extend_from_slice(&rows.b[..k]);
            grid.g.extend_from_slice(&rows.g[..k]);
            grid.start.push(grid.a.len());
        }
        Ok(grid)
    }

    /// The rows of grid point `i`.
    pub fn point(&self, i: usize) -> PointRows<'_> {
        let r = self.start[i]..self.start[i + 1];
        PointRows {
            a: &self.a[r.clone()],
            b: &self.b[r.clone()],
            g: &self.g[r],
        }
    }

    /// Keep the profile below `kappa * MVC(s)` (`kappa` in `(0, 1]`): a row `x <= kappa^2
    /// MVC^2` at every grid point (after its own rows). Plans that touch the MVC only
    /// tangentially (the circle's critical point) leave no room for a real plant; this gives
    /// them a velocity margin.
    pub fn cap_velocity(&mut self, kappa: f64) {
        if !(kappa.is_finite() && kappa > 0.0 && kappa < 1.0) {
            return;
        }
        let points = self.s.len();
        let cap = self.a.len() + points;
        let (mut a, mut b, mut g) = (
            Vec::with_capacity(cap),
            Vec::with_capacity(cap),
            Vec::with_capacity(cap),
        );
        let mut start = Vec::with_capacity(points + 1);
        start.push(0);
        for i in 0..points {
            let p = self.point(i);
            a.extend_from_slice(p.a);
            b.extend_from_slice(p.b);
            g.extend_from_slice(p.g);
            let mvc = self.mvc[i];
            // The same bound as a [`Rows`] of the point would take: at most [`MAX_ROWS`].
            if mvc.is_finite() && p.len() < crate::constraints::MAX_ROWS {
                a.push(0.0);
                b.push(1.0);
                g.push(kappa * kappa * mvc * mvc);
            }
            start.push(a.len());
        }
        (self.a, self.b, self.g, self.start) = (a, b, g, start);
    }

    /// Number of intervals.
    pub fn n(&self) -> usize {
        self.s.len() - 1
    }

    /// Stage rows of interval `i` on `(u_i, x_i)`: rows at `s_i`, rows at `s_{i+1}` shifted
    /// by `x_{i+1} = x + 2 Delta u`, and `lo <= x + 2 Delta u <= hi` (the next set).
    pub fn stage(&self, i: usize, next: (f64, f64), out: &mut Rows) {
        let r = self.point(i + 1);
        let delta = self.s[i + 1] - self.s[i];
        // The shifted rows written by index (the rows of two points and two more fit in a
        // `Rows`), not pushed one by one: each push reads and writes the count.
        self.point_rows(i, out);
        let (n, m) = (out.count, r.len());
        if n + m + 2 > crate::constraints::MAX_ROWS {
            for k in 0..m {
                out.push(r.a[k] + 2.0 * delta * r.b[k], r.b[k], r.g[k]);
            }
        } else {
            for k in 0..m {
                let j = n + k;
                (out.a[j], out.b[j], out.g[j]) = (r.a[k] + 2.0 * delta * r.b[k], r.b[k], r.g[k]);
            }
            out.count = n + m;
        }
        out.push(2.0 * delta, 1.0, next.1);
        out.push(-2.0 * delta, -1.0, -next.0);
    }

    /// The largest `u` the rows of [`GridRows::stage`] `i` admit at `x`, without building the
    /// stage: the same divisions as [`Rows::accel_bounds`] of the stage, so the same number
    /// (a minimum does not depend on the order of its terms). `None` where that is not the
    /// whole answer: a row on `x` alone is violated, or no row bounds `u` from above.
    pub fn stage_upper_accel(&self, i: usize, next: (f64, f64), x: f64) -> Option<f64> {
        let delta = self.s[i + 1] - self.s[i];
        let mut hi = f64::INFINITY;
        let mut violated = false;
        let mut row = |a: f64, b: f64, g: f64| {
            let r = g - b * x;
            // The branches of `accel_bounds_of` (a row with `a` neither positive nor negative
            // is one on `x` alone), the lower rows left out.
            if a > 0.0 {
                hi = hi.min(r / a);
            } else if a < 0.0 {
            } else if r < 0.0 {
                violated = true;
            }
        };
        let own = self.point(i);
        for k in 0..own.len() {
            row(own.a[k], own.b[k], own.g[k]);
        }
        let r = self.point(i + 1);
        for k in 0..r.len() {
            row(r.a[k] + 2.0 * delta * r.b[k], r.b[k], r.g[k]);
        }
        row(2.0 * delta, 1.0, next.1);
        row(-2.0 * delta, -1.0, -next.0);
        (!violated && hi.is_finite()).then_some(hi)
    }

    /// The rows of grid point `i` into `out` (replacing what it held).
    pub fn point_rows(&self, i: usize, out: &mut Rows) {
        let own = self.point(i);
        let n = own.len().min(crate::constraints::MAX_ROWS);
        out.a[..n].copy_from_slice(&own.a[..n]);
        out.b[..n].copy_from_slice(&own.b[..n]);
        out.g[..n].copy_from_slice(&own.g[..n]);
        out.count = n;
    }
}

/// `n + 1` evenly spaced points of `[s0, sf]`.
fn grid_points(s0: f64, sf: f64, n: usize) -> Result<Vec<f64>, ReferenceError> {
    if n < 2 {
        return Err(ReferenceError::Grid(n));
    }
    if !(s0.is_finite() && sf.is_finite() && sf > s0) {
        return Err(ReferenceError::Infeasible { s: sf });
    }
    Ok((0..=n)
        .map(|i| s0 + (sf - s0) * i as f64 / n as f64)
        .collect())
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
