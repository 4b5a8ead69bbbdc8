//! Second-order cone transcription of the time-optimal problem (Verscheure et al. 2009), solved
//! with clarabel: an independent check of [`crate::reference::Reachability`].
//!
//! Variables on the grid `s_0 .. s_N`: `a_i = sddot` per interval, `b_i = sdot^2` at the points,
//! and auxiliaries `c_i <= sqrt(b_i)`, `d_i >= 1 / (c_i + c_{i+1})`:
//!
//! ```text
//! minimize   sum_i 2 Delta_i d_i
//! subject to b_{i+1} - b_i = 2 Delta_i a_i,   b_0 = b_N = 0,
//!            rows at s_i on (a_i, b_i), rows at s_{i+1} on (a_i, b_{i+1})   (same as TOPP-RA)
//!            c_i^2 <= b_i                  as || (2 c_i, b_i - 1) || <= b_i + 1
//!            d_i (c_i + c_{i+1}) >= 1      as || (2, c_i + c_{i+1} - d_i) || <= c_i + c_{i+1} + d_i
//!            c_i >= 0
//! ```
//!
//! At the optimum `2 Delta_i d_i = 2 Delta_i / (sqrt(b_i) + sqrt(b_{i+1}))`, the exact time of
//! an interval with constant `sddot`, so both solvers minimize the same discrete problem.

use super::grid::{GridRows, ReferenceError, profile_time};
use super::profile::{Profile, build_profile};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// Solve the SOCP on `grid`; the profile's time is recomputed from `b` with the same formula as
/// the reachability solver (and the SOCP objective is returned beside it).
pub fn solve_socp(grid: &GridRows) -> Result<(Profile, f64), ReferenceError> {
    let n = grid.n();
    // Variable layout.
    let ia = |i: usize| i; // a_i, i < n
    let ib = |i: usize| n + i; // b_i, i <= n
    let ic = |i: usize| 2 * n + 1 + i; // c_i, i <= n
    let id = |i: usize| 3 * n + 2 + i; // d_i, i < n
    let nv = 4 * n + 2;

    let mut ti = Vec::new();
    let mut tj = Vec::new();
    let mut tv = Vec::new();
    let mut rhs = Vec::new();
    let mut row = 0usize;
    let entry = |r: usize,
                 c: usize,
                 v: f64,
                 ti: &mut Vec<usize>,
                 tj: &mut Vec<usize>,
                 tv: &mut Vec<f64>| {
        ti.push(r);
        tj.push(c);
        tv.push(v);
    };
    // Zero cone: dynamics and boundary conditions (A z + s = b, s = 0).
    for i in 0..n {
        let delta = grid.s[i + 1] - grid.s[i];
        entry(row, ib(i + 1), 1.0, &mut ti, &mut tj, &mut tv);
        entry(row, ib(i), -1.0, &mut ti, &mut tj, &mut tv);
        entry(row, ia(i), -2.0 * delta, &mut ti, &mut tj, &mut tv);
        rhs.push(0.0);
        row += 1;
    }
    for i in [0, n] {
        entry(row, ib(i), 1.0, &mut ti, &mut tj, &mut tv);
        rhs.push(0.0);
        row += 1;
    }
    let zero_rows = row;
    // Nonnegative cone: the constraint rows of both ends of each interval, and c_i >= 0.
    for i in 0..n {
        for (point, bvar) in [(i, ib(i)), (i + 1, ib(i + 1))] {
            let r = grid.point(point);
            for k in 0..r.len() {
                entry(row, ia(i), r.a[k], &mut ti, &mut tj, &mut tv);
                entry(row, bvar, r.b[k], &mut ti, &mut tj, &mut tv);
                rhs.push(r.g[k]);
                row += 1;
            }
        }
    }
    for i in 0..=n {
        entry(row, ic(i), -1.0, &mut ti, &mut tj, &mut tv);
        rhs.push(0.0);
        row += 1;
    }
    let nonneg_rows = row - zero_rows;
    // Second-order cones, s = b - A z in SOC(3).
    for i in 0..=n {
        // (b_i + 1, 2 c_i, b_i - 1)
        entry(row, ib(i), -1.0, &mut ti, &mut tj, &mut tv);
        rhs.push(1.0);
        entry(row + 1, ic(i), -2.0, &mut ti, &mut tj, &mut tv);
        rhs.push(0.0);
        entry(row + 2, ib(i), -1.0, &mut ti, &mut tj, &mut tv);
        rhs.push(-1.0);
        row += 3;
    }
    for i in 0..n {
        // (c_i + c_{i+1} + d_i, 2, c_i + c_{i+1} - d_i)
        entry(row, ic(i), -1.0, &mut ti, &mut tj, &mut tv);
        entry(row, ic(i + 1), -1.0, &mut ti, &mut tj, &mut tv);
        entry(row, id(i), -1.0, &mut ti, &mut tj, &mut tv);
        rhs.push(0.0);
        rhs.push(2.0);
        entry(row + 2, ic(i), -1.0, &mut ti, &mut tj, &mut tv);
        entry(row + 2, ic(i + 1), -1.0, &mut ti, &mut tj, &mut tv);
        entry(row + 2, id(i), 1.0, &mut ti, &mut tj, &mut tv);
        rhs.push(0.0);
        row += 3;
    }
    let a = CscMatrix::new_from_triplets(row, nv, ti, tj, tv);
    let p = CscMatrix::zeros((nv, nv));
    let mut q = vec![0.0; nv];
    for i in 0..n {
        q[id(i)] = 2.0 * (grid.s[i + 1] - grid.s[i]);
    }
    let mut cones = vec![
        SupportedConeT::ZeroConeT(zero_rows),
        SupportedConeT::NonnegativeConeT(nonneg_rows),
    ];
    cones.extend(std::iter::repeat_n(
        SupportedConeT::SecondOrderConeT(3),
        2 * n + 1,
    ));
    let settings = DefaultSettings {
        verbose: false,
        max_iter: 300,
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &a, &rhs, &cones, settings)
        .map_err(|e| ReferenceError::Socp(e.to_string()))?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return Err(ReferenceError::Socp(format!("status {:?}", sol.status)));
    }
    let x: Vec<f64> = (0..=n).map(|i| sol.x[ib(i)].max(0.0)).collect();
    let u: Vec<f64> = (0..n).map(|i| sol.x[ia(i)]).collect();
    let objective = sol.obj_val;
    let mut profile = build_profile(grid, &x, &u);
    profile.time = profile_time(&grid.s, &x);
    Ok((profile, objective))
}
