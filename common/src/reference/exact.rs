//! The reference optimum of a model with viscous joint friction, made exact along itself.
//!
//! The viscous term `v_i sdot` is linear in `sdot`, not in `x = sdot^2`, so the constraint
//! rows bound it ([`crate::constraints::viscous`]): rows that imply the exact torque bound at
//! every speed and are exact at a speed reference `x0(s)`. [`solve_exact`] solves with the
//! rows exact at the maximum velocity curve, then again and again with the rows exact along
//! the last optimum (its `sdot^2` at the grid points: [`SpeedReference`]), until the time
//! stops falling (relative change at most [`TIME_TOL`], or [`MAX_SOLVES`] solves). This is a
//! majorization-minimization: every profile is feasible under the exact friction (the rows
//! imply it), each solve is at least as fast as the one before (the last profile satisfies
//! the next rows, which are exact on it), and at the end the rows are exact along the profile
//! (at its grid points, where the interpolation scheme imposes them), so the profile is the
//! optimum of the exact discrete problem up to the last step's change. The constraints are
//! left with the reference of the last solve: the rows the optimum was solved on, which the
//! learners then see.
//!
//! Without viscous friction it is one solve of [`Reachability`].

use super::grid::{GridRows, ReferenceError};
use super::profile::Profile;
use super::reachability::Reachability;
use crate::constraints::Constraints;
use crate::model::SpeedReference;

/// Relative change of the time at which [`solve_exact`] stops.
pub const TIME_TOL: f64 = 1e-12;

/// Most solves of [`solve_exact`].
pub const MAX_SOLVES: usize = 50;

/// The result of [`solve_exact`].
#[derive(Debug, Clone)]
pub struct ExactSolve {
    /// The optimum.
    pub profile: Profile,
    /// The time of each solve, s (one without viscous friction).
    pub times: Vec<f64>,
}

/// The reference optimum of `cons` on `n` intervals, with the viscous friction's rows made
/// exact along it (module docs); `cons` keeps the speed reference of the last solve.
pub fn solve_exact(cons: &mut Constraints, n: usize) -> Result<ExactSolve, ReferenceError> {
    let solve = |c: &mut Constraints| Reachability::new(GridRows::new(c, n)?).solve();
    let mut best = solve(cons)?;
    let mut times = vec![best.time];
    if !cons.has_viscous() {
        return Ok(ExactSolve {
            profile: best,
            times,
        });
    }
    let mut best_reference = cons.model().speed_reference().cloned();
    for _ in 1..MAX_SOLVES {
        let x: Vec<f64> = best.sdot.iter().map(|v| v * v).collect();
        let Some(reference) = SpeedReference::new(&best.s, &x) else {
            break;
        };
        cons.set_speed_reference(Some(reference.clone()));
        let next = solve(cons)?;
        times.push(next.time);
        // No faster (or not a number): the last profile stays the optimum.
        if next.time.partial_cmp(&best.time) != Some(std::cmp::Ordering::Less) {
            break;
        }
        let done = best.time - next.time <= TIME_TOL * next.time;
        best = next;
        best_reference = Some(reference);
        if done {
            break;
        }
    }
    cons.set_speed_reference(best_reference);
    Ok(ExactSolve {
        profile: best,
        times,
    })
}
