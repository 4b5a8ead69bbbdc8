//! TOPP-RA: backward controllable sets, then the greedy forward pass.

use super::grid::{GridRows, ReferenceError};
use super::profile::{Profile, build_profile};
use crate::constraints::Rows;

/// Reachability solver.
#[derive(Debug, Clone)]
pub struct Reachability {
    grid: GridRows,
    /// Controllable sets `[lo_i, hi_i]`.
    sets: Vec<(f64, f64)>,
    stage: Rows,
}

impl Reachability {
    /// A solver on `grid`.
    pub fn new(grid: GridRows) -> Self {
        let n = grid.n();
        Self {
            grid,
            sets: vec![(0.0, 0.0); n + 1],
            stage: Rows::default(),
        }
    }

    /// The rows it works on.
    pub fn grid(&self) -> &GridRows {
        &self.grid
    }

    /// Controllable sets from the last solve.
    pub fn controllable_sets(&self) -> &[(f64, f64)] {
        &self.sets
    }

    /// Solve: returns `x_i = sdot_i^2` and `u_i`, rest to rest. Allocation-free (writes into
    /// the given vectors, which must have lengths N + 1 and N).
    pub fn solve_into(&mut self, x: &mut [f64], u: &mut [f64]) -> Result<(), ReferenceError> {
        let n = self.grid.n();
        self.sets[n] = (0.0, 0.0);
        for i in (0..n).rev() {
            self.grid.stage(i, self.sets[i + 1], &mut self.stage);
            // Started near the next set's upper end: the sets change little from one grid
            // point to the next.
            let vr = self.stage.velocity_range_near(self.sets[i + 1].1);
            if !vr.feasible() {
                return Err(ReferenceError::Infeasible { s: self.grid.s[i] });
            }
            self.sets[i] = (vr.x_lo, vr.x_hi);
        }
        if self.sets[0].0 > 0.0 {
            return Err(ReferenceError::Infeasible { s: self.grid.s[0] });
        }
        x[0] = 0.0;
        for i in 0..n {
            // x_i is in K_i, so the interval is non-empty up to rounding: take its top, and
            // keep x_{i+1} inside K_{i+1}.
            let delta = self.grid.s[i + 1] - self.grid.s[i];
            let ui = match self.grid.stage_upper_accel(i, self.sets[i + 1], x[i]) {
                Some(hi) => hi,
                None => {
                    self.grid.stage(i, self.sets[i + 1], &mut self.stage);
                    let b = self.stage.accel_bounds(x[i]);
                    if b.hi.is_finite() { b.hi } else { b.lo }
                }
            };
            if !ui.is_finite() {
                return Err(ReferenceError::Infeasible { s: self.grid.s[i] });
            }
            let (lo, hi) = self.sets[i + 1];
            let next = (x[i] + 2.0 * delta * ui).clamp(lo, hi);
            u[i] = (next - x[i]) / (2.0 * delta);
            x[i + 1] = next;
        }
        Ok(())
    }

    /// Solve and build the full profile.
    pub fn solve(&mut self) -> Result<Profile, ReferenceError> {
        let n = self.grid.n();
        let mut x = vec![0.0; n + 1];
        let mut u = vec![0.0; n];
        self.solve_into(&mut x, &mut u)?;
        Ok(build_profile(&self.grid, &x, &u))
    }
}
