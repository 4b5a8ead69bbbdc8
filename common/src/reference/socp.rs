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
    let v = Layout { n };
    let nv = v.count();
    let mut t = Triplets::default();
    zero_cone_rows(grid, v, &mut t);
    let zero_rows = t.row;
    nonnegative_cone_rows(grid, v, &mut t);
    let nonneg_rows = t.row - zero_rows;
    second_order_cone_rows(v, &mut t);
    let a = CscMatrix::new_from_triplets(t.row, nv, t.ti, t.tj, t.tv);
    let p = CscMatrix::zeros((nv, nv));
    let q = time_objective(grid, v);
    let cones = cone_list(n, zero_rows, nonneg_rows);
    let settings = DefaultSettings {
        verbose: false,
        max_iter: 300,
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &a, &t.rhs, &cones, settings)
        .map_err(|e| ReferenceError::Socp(e.to_string()))?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return Err(ReferenceError::Socp(format!("status {:?}", sol.status)));
    }
    let x: Vec<f64> = (0..=n).map(|i| sol.x[v.b(i)].max(0.0)).collect();
    let u: Vec<f64> = (0..n).map(|i| sol.x[v.a(i)]).collect();
    let objective = sol.obj_val;
    let mut profile = build_profile(grid, &x, &u);
    profile.time = profile_time(&grid.s, &x);
    Ok((profile, objective))
}

/// Variable layout of the SOCP on a grid of `n` intervals.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
}

impl Layout {
    /// Index of `a_i`, `i < n`.
    fn a(self, i: usize) -> usize {
        i
    }

    /// Index of `b_i`, `i <= n`.
    fn b(self, i: usize) -> usize {
        self.n + i
    }

    /// Index of `c_i`, `i <= n`.
    fn c(self, i: usize) -> usize {
        2 * self.n + 1 + i
    }

    /// Index of `d_i`, `i < n`.
    fn d(self, i: usize) -> usize {
        3 * self.n + 2 + i
    }

    /// Number of variables.
    fn count(self) -> usize {
        4 * self.n + 2
    }
}

/// The constraints `A z + s = b` as they are built: `A`'s triplets, `b` and the rows so far.
#[derive(Debug, Default)]
struct Triplets {
    ti: Vec<usize>,
    tj: Vec<usize>,
    tv: Vec<f64>,
    rhs: Vec<f64>,
    row: usize,
}

impl Triplets {
    /// Appends the entry `v` of `A` at row `r`, column `c`.
    fn entry(&mut self, r: usize, c: usize, v: f64) {
        self.ti.push(r);
        self.tj.push(c);
        self.tv.push(v);
    }
}

/// The zero cone's rows: the dynamics `b_{i+1} - b_i = 2 Delta_i a_i` and `b_0 = b_N = 0`.
fn zero_cone_rows(grid: &GridRows, v: Layout, t: &mut Triplets) {
    let n = v.n;
    // Zero cone: dynamics and boundary conditions (A z + s = b, s = 0).
    for i in 0..n {
        let delta = grid.s[i + 1] - grid.s[i];
        t.entry(t.row, v.b(i + 1), 1.0);
        t.entry(t.row, v.b(i), -1.0);
        t.entry(t.row, v.a(i), -2.0 * delta);
        t.rhs.push(0.0);
        t.row += 1;
    }
    for i in [0, n] {
        t.entry(t.row, v.b(i), 1.0);
        t.rhs.push(0.0);
        t.row += 1;
    }
}

/// The nonnegative cone's rows: the constraint rows at both ends of each interval, and
/// `c_i >= 0`.
fn nonnegative_cone_rows(grid: &GridRows, v: Layout, t: &mut Triplets) {
    let n = v.n;
    // Nonnegative cone: the constraint rows of both ends of each interval, and c_i >= 0.
    for i in 0..n {
        for (point, bvar) in [(i, v.b(i)), (i + 1, v.b(i + 1))] {
            let r = grid.point(point);
            for k in 0..r.len() {
                t.entry(t.row, v.a(i), r.a[k]);
                t.entry(t.row, bvar, r.b[k]);
                t.rhs.push(r.g[k]);
                t.row += 1;
            }
        }
    }
    for i in 0..=n {
        t.entry(t.row, v.c(i), -1.0);
        t.rhs.push(0.0);
        t.row += 1;
    }
}

/// The second-order cones' rows: `c_i^2 <= b_i` and `d_i (c_i + c_{i+1}) >= 1`.
fn second_order_cone_rows(v: Layout, t: &mut Triplets) {
    let n = v.n;
    // Second-order cones, s = b - A z in SOC(3).
    for i in 0..=n {
        // (b_i + 1, 2 c_i, b_i - 1)
        t.entry(t.row, v.b(i), -1.0);
        t.rhs.push(1.0);
        t.entry(t.row + 1, v.c(i), -2.0);
        t.rhs.push(0.0);
        t.entry(t.row + 2, v.b(i), -1.0);
        t.rhs.push(-1.0);
        t.row += 3;
    }
    for i in 0..n {
        // (c_i + c_{i+1} + d_i, 2, c_i + c_{i+1} - d_i)
        t.entry(t.row, v.c(i), -1.0);
        t.entry(t.row, v.c(i + 1), -1.0);
        t.entry(t.row, v.d(i), -1.0);
        t.rhs.push(0.0);
        t.rhs.push(2.0);
        t.entry(t.row + 2, v.c(i), -1.0);
        t.entry(t.row + 2, v.c(i + 1), -1.0);
        t.entry(t.row + 2, v.d(i), 1.0);
        t.rhs.push(0.0);
        t.row += 3;
    }
}

/// The objective's linear term: `2 Delta_i` on each `d_i`.
fn time_objective(grid: &GridRows, v: Layout) -> Vec<f64> {
    let mut q = vec![0.0; v.count()];
    for i in 0..v.n {
        q[v.d(i)] = 2.0 * (grid.s[i + 1] - grid.s[i]);
    }
    q
}

/// The cones of the rows in order: zero, nonnegative, then `2 n + 1` second-order cones.
fn cone_list(n: usize, zero_rows: usize, nonneg_rows: usize) -> Vec<SupportedConeT<f64>> {
    let mut cones = vec![
        SupportedConeT::ZeroConeT(zero_rows),
        SupportedConeT::NonnegativeConeT(nonneg_rows),
    ];
    cones.extend(std::iter::repeat_n(
        SupportedConeT::SecondOrderConeT(3),
        2 * n + 1,
    ));
    cones
}
