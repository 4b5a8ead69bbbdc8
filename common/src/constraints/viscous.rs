//! Rows of a torque bound with a viscous friction term. Along a path the viscous friction of
//! joint `i` is `v_i sdot` (`v_i = fv_i q_i'`), linear in `sdot`, not in `x = sdot^2`: a torque
//! bound is `a u + b x + w sqrt(x) <= g` (`w = +-v_i`), which the rows `a u + b x <= g` cannot
//! say. Each such bound becomes rows that imply it for every `x >= 0` (conservative: every
//! `(u, x)` they admit keeps the exact torque within its limit) and are exact at one speed
//! `x0 = y0^2` (the bound's value there is the exact one):
//!
//! - `w > 0` (friction works against the bound: the upper torque row of a joint moving
//!   forward): `sqrt` is concave, so its tangent at `x0` lies above it, `sqrt(x) <= y0 / 2 + x
//!   / (2 y0)`: one row, `a u + (b + w / (2 y0)) x <= g - w y0 / 2`, exact in value and slope
//!   at `x0`;
//! - `w < 0` (friction helps: the lower torque row, braking): `sqrt(x) >= L(x)`, the
//!   piecewise-linear interpolant of `sqrt` through `0`, `x0` and `RHO^2 x0`, flat beyond
//!   (concave, so the minimum of its three lines): three rows, one per line, `a u + (b + w
//!   l_k) x <= g - w m_k` for the lines `l_k x + m_k`. Exact at `x0`; just above it the
//!   secant's slope is `1 / ((1 + RHO) y0)`, 95 % of the tangent's.
//!
//! The reference solver ([`crate::reference`]) makes the rows exact along its optimum by
//! solving again with `x0` its last profile ([`crate::model::SpeedReference`]) until the time
//! stops changing: each profile is feasible under the exact friction (the rows imply it),
//! each solve is at least as fast as the last (the last profile is feasible for the next
//! rows), and at the end the rows are exact along the profile. Without a reference `x0` is
//! the maximum velocity curve of the rows without the viscous terms (a speed the motion
//! cannot exceed there by much).

use super::rows::Rows;

/// The second knot of the helping side's interpolant, as a factor of `sdot` at the first.
pub const RHO: f64 = 1.1;

/// Pushes the rows of `a u + b x + w sqrt(x) <= g` made exact at `x0 = y0^2` (`y0 > 0`) onto
/// `rows` (one row for `w >= 0`, three for `w < 0`; the plain row for `w = 0`).
pub fn push_rows(rows: &mut Rows, (a, b, g): (f64, f64, f64), w: f64, y0: f64) {
    if w > 0.0 {
        rows.push(a, b + w / (2.0 * y0), g - 0.5 * w * y0);
    } else if w < 0.0 {
        // L(x) = min(x / y0, (x + RHO x0) / ((1 + RHO) y0), RHO y0).
        rows.push(a, b + w / y0, g);
        rows.push(
            a,
            b + w / ((1.0 + RHO) * y0),
            g - w * RHO * y0 / (1.0 + RHO),
        );
        rows.push(a, b, g - w * RHO * y0);
    } else {
        rows.push(a, b, g);
    }
}

/// How many rows [`push_rows`] pushes for a term `w`.
pub fn row_count(w: f64) -> usize {
    if w < 0.0 { 3 } else { 1 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rows admit no `(u, x)` that breaks the exact bound (a grid of `x` over six decades,
    /// the largest `u` the rows allow) and are tight at `x0`.
    #[test]
    fn the_rows_imply_the_exact_bound_and_are_exact_at_x0() {
        for w in [2.0, -2.0, 0.7, -0.7] {
            for &(a, b) in &[(1.0, 0.3), (1.0, -0.3), (-1.0, 0.2), (2.0, 0.0)] {
                let (g, y0) = (5.0, 1.5);
                let mut rows = Rows::default();
                push_rows(&mut rows, (a, b, g), w, y0);
                assert_eq!(rows.count, row_count(w));
                for k in 0..=600 {
                    let x = 1e-3 * 10f64.powf(k as f64 / 100.0);
                    let lim = rows.accel_bounds(x);
                    let u = if a > 0.0 { lim.hi } else { lim.lo };
                    let exact = a * u + b * x + w * x.sqrt();
                    assert!(
                        exact <= g + 1e-12 * g.abs().max(1.0),
                        "w {w} a {a} b {b} x {x}"
                    );
                }
                let x0 = y0 * y0;
                let lim = rows.accel_bounds(x0);
                let u = if a > 0.0 { lim.hi } else { lim.lo };
                let exact = a * u + b * x0 + w * y0;
                assert!((exact - g).abs() < 1e-12, "not tight at x0: {exact} vs {g}");
            }
        }
    }
}
