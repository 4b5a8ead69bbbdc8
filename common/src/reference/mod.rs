//! The reference optimum: the exact time-optimal, rest-to-rest profile along the path on a grid,
//! by reachability analysis (TOPP-RA, Pham & Pham 2018) on the canonical constraint rows.
//!
//! Discretization (the "interpolation" scheme of toppra): grid `s_0 < .. < s_N`, `x_i = sdot^2`
//! at `s_i`, one constant `u_i = sddot` per interval, `x_{i+1} = x_i + 2 Delta_i u_i` (exact for
//! constant `sddot`), and the rows of *both* ends of the interval imposed on the interval:
//! rows at `s_i` on `(u_i, x_i)` and rows at `s_{i+1}` on `(u_i, x_i + 2 Delta_i u_i)`. This keeps
//! the torque inside the limits at the grid points on both sides of every interval.
//!
//! 1. Backward pass: controllable sets `K_N = {0}`, `K_i = {x_i : exists u_i, stage rows, x_i +
//!    2 Delta u_i in K_{i+1}}`; each is the `x`-projection of a polygon in `(u, x)`, computed
//!    exactly by [`Rows::velocity_range`] (a two-variable LP by Newton steps over the active
//!    pair of rows, a few passes over the rows, no allocation).
//! 2. Forward greedy pass from `x_0 = 0`: the largest `u_i` that keeps `x_{i+1}` in `K_{i+1}`.
//!
//! The greedy profile is pointwise the largest feasible one, so it minimizes the time
//! `T = sum_i 2 Delta_i / (sqrt(x_i) + sqrt(x_{i+1}))`. [`crate::socp`] solves the same discrete
//! problem as a second-order cone program with clarabel as an independent check.
//!
//! With viscous joint friction the rows bound the friction by a linearization about a speed
//! reference; [`exact`] solves again along the last optimum until the rows are exact along it.
//!
//! Files, bottom up: [`grid`] (the rows on the grid, [`ReferenceError`]), [`profile`] (what a
//! solution is), [`reachability`] (the solver), [`socp`] (the independent check), [`exact`]
//! (the optimum with the viscous friction's rows exact along it).

pub mod exact;
pub mod grid;
pub mod profile;
pub mod reachability;
pub mod socp;

pub use exact::{ExactSolve, solve_exact};
pub use grid::{DEFAULT_GRID, GridRows, PointRows, ReferenceError, profile_time};
pub use profile::{
    Arc, MVC_CONTACT_TOL, Profile, SWITCH_RUN, TorqueCheck, build_profile, check_torques,
};
pub use reachability::Reachability;
pub use socp::solve_socp;
