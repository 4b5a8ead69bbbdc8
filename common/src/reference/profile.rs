//! The reference optimum's profile: `sdot(s)` on the grid, its arcs, switch points and MVC
//! contacts, and the torque check along it.

use super::grid::{GridRows, ReferenceError, profile_time};
use crate::constraints::{Constraints, QpTorque, Rows, TorqueQp};
use crate::model::MAX_DOF;
use serde::Serialize;

/// What `sddot` does on an interval of the optimal profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Arc {
    /// At its upper bound (maximum acceleration).
    Accel,
    /// At its lower bound (maximum deceleration).
    Decel,
    /// Strictly between the bounds: held back by the boundary of the non-feasible region.
    Boundary,
}

/// The time-optimal profile on the grid.
#[derive(Debug, Clone, Serialize)]
pub struct Profile {
    /// Grid points `s_i` (N + 1).
    pub s: Vec<f64>,
    /// `sdot` at the grid points.
    pub sdot: Vec<f64>,
    /// `sddot` on each interval (N).
    pub sddot: Vec<f64>,
    /// Time at each grid point, s.
    pub t: Vec<f64>,
    /// `MVC(s_i)`.
    pub mvc: Vec<f64>,
    /// Kind of each interval.
    pub arcs: Vec<Arc>,
    /// Optimal time, s.
    pub time: f64,
    /// `s` where `sddot` switches between its bounds (interval boundaries where the arc kind
    /// changes).
    pub switch_points: Vec<f64>,
    /// `s` where the profile touches the MVC (one per contact region: its closest point).
    pub mvc_contacts: Vec<f64>,
}

/// Longest run of Boundary intervals read as a switch inside the grid (see [`build_profile`]).
pub const SWITCH_RUN: usize = 3;

/// Relative closeness to the MVC counted as a contact.
pub const MVC_CONTACT_TOL: f64 = 2e-3;

/// Classify intervals, find switch points and MVC contacts.
pub fn build_profile(grid: &GridRows, x: &[f64], u: &[f64]) -> Profile {
    let n = grid.n();
    let sdot: Vec<f64> = x.iter().map(|v| v.max(0.0).sqrt()).collect();
    let t = point_times(grid, x);
    let mut arcs = classify_arcs(grid, x, u);
    merge_switch_runs(&mut arcs);
    let switch_points = switch_points(grid, &arcs);
    let mvc_contacts = mvc_contacts(grid, &sdot);
    Profile {
        s: grid.s.clone(),
        sdot,
        sddot: u.to_vec(),
        t: t.clone(),
        mvc: grid.mvc.clone(),
        arcs,
        time: t[n],
        switch_points,
        mvc_contacts,
    }
}

/// The time at each grid point of the profile `x = sdot^2`, from 0 at the first.
fn point_times(grid: &GridRows, x: &[f64]) -> Vec<f64> {
    let n = grid.n();
    let mut t = vec![0.0; n + 1];
    for i in 0..n {
        t[i + 1] = t[i] + profile_time(&grid.s[i..i + 2], &x[i..i + 2]);
    }
    t
}

/// The arc of each interval: `u_i` at the upper bound, at the lower bound of the point rows
/// (within a relative `1e-6`), or between them.
fn classify_arcs(grid: &GridRows, x: &[f64], u: &[f64]) -> Vec<Arc> {
    let n = grid.n();
    let mut arcs = Vec::with_capacity(n);
    let mut st = Rows::default();
    for i in 0..n {
        // Bounds of u_i from the point rows only (not the next controllable set).
        let delta = grid.s[i + 1] - grid.s[i];
        grid.point_rows(i, &mut st);
        let r = grid.point(i + 1);
        for k in 0..r.len() {
            st.push(r.a[k] + 2.0 * delta * r.b[k], r.b[k], r.g[k]);
        }
        let b = st.accel_bounds(x[i]);
        let scale = b.hi.abs().max(b.lo.abs()).max(1.0);
        let tol = 1e-6 * scale;
        arcs.push(if (u[i] - b.hi).abs() <= tol {
            Arc::Accel
        } else if (u[i] - b.lo).abs() <= tol {
            Arc::Decel
        } else {
            Arc::Boundary
        });
    }
    arcs
}

/// Relabels each short Boundary run between two different arcs as the switch between them:
/// its first half as the arc before, the rest as the arc after.
fn merge_switch_runs(arcs: &mut [Arc]) {
    let n = arcs.len();
    // A switch between the bounds falls inside one grid interval, where the greedy u is held
    // by the next controllable set rather than by a bound: short Boundary runs (at most
    // SWITCH_RUN intervals) between two different arcs are the switch itself. Relabel their
    // first half as the arc before and the rest as the arc after, so the switch is reported
    // once, at the run's middle. Longer Boundary runs ride the MVC and keep both ends.
    let mut i = 0;
    while i < n {
        if arcs[i] != Arc::Boundary {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && arcs[i] == Arc::Boundary {
            i += 1;
        }
        if i - start <= SWITCH_RUN && start > 0 && i < n {
            let (before, after) = (arcs[start - 1], arcs[i]);
            let mid = start + (i - start).div_ceil(2);
            for (k, arc) in arcs.iter_mut().enumerate().take(i).skip(start) {
                *arc = if k < mid { before } else { after };
            }
        }
    }
}

/// The grid points where the arc changes.
fn switch_points(grid: &GridRows, arcs: &[Arc]) -> Vec<f64> {
    let mut switch_points = Vec::new();
    for i in 1..arcs.len() {
        if arcs[i] != arcs[i - 1] {
            switch_points.push(grid.s[i]);
        }
    }
    switch_points
}

/// The profile's MVC contacts: one `s` per run of interior grid points within
/// [`MVC_CONTACT_TOL`] of the MVC, at its closest approach.
fn mvc_contacts(grid: &GridRows, sdot: &[f64]) -> Vec<f64> {
    let n = grid.n();
    // Contacts: maximal runs of grid points within MVC_CONTACT_TOL of the MVC (interior points
    // only: both ends are at rest), reported at their closest approach.
    let mut mvc_contacts = Vec::new();
    let mut i = 1;
    while i < n {
        let close =
            |k: usize| grid.mvc[k].is_finite() && sdot[k] >= (1.0 - MVC_CONTACT_TOL) * grid.mvc[k];
        if close(i) {
            let start = i;
            while i < n && close(i) {
                i += 1;
            }
            let best = (start..i)
                .min_by(|&a, &b| {
                    let ra = 1.0 - sdot[a] / grid.mvc[a];
                    let rb = 1.0 - sdot[b] / grid.mvc[b];
                    ra.total_cmp(&rb)
                })
                .unwrap_or(start);
            mvc_contacts.push(grid.s[best]);
        }
        i += 1;
    }
    mvc_contacts
}

/// Torques along a profile and the largest limit violation, at the grid points and at
/// `inner` points inside every interval (x linear in s: constant sddot on the interval).
#[derive(Debug, Clone, Serialize)]
pub struct TorqueCheck {
    /// Torques at the grid points (first `m` entries used; the interval's `sddot` on its left
    /// end, the last point with the last interval's).
    pub tau: Vec<Vec<f64>>,
    /// Largest violation of a torque limit (N m, 0 when all within).
    pub max_violation: f64,
    /// Largest violation relative to the limit.
    pub max_relative_violation: f64,
    /// Where the largest violation happens.
    pub worst_s: f64,
}

/// Recompute torques along `profile` (square `B`: exact solve; redundant: the torque QP) and
/// measure the largest limit violation at the grid points and `inner` points inside every
/// interval.
pub fn check_torques(
    cons: &mut Constraints,
    profile: &Profile,
    inner: usize,
) -> Result<TorqueCheck, ReferenceError> {
    let m = cons.model().m();
    let (tmin, tmax) = {
        let (a, b) = cons.box_limits();
        (a.to_vec(), b.to_vec())
    };
    let mut qp = if cons.is_square() {
        None
    } else {
        Some(TorqueQp::new(&tmin, &tmax)?)
    };
    let n = profile.s.len() - 1;
    let mut out = TorqueCheck {
        tau: Vec::with_capacity(n + 1),
        max_violation: 0.0,
        max_relative_violation: 0.0,
        worst_s: profile.s[0],
    };
    for i in 0..=n {
        let seg = i.min(n - 1);
        for j in 0..=inner {
            if i == n && j > 0 {
                break;
            }
            let (s, x) = check_point(profile, i, j, inner);
            let u = profile.sddot[seg];
            let tau = torque_at(cons, &mut qp, s, u, x)?;
            // Violation: for square B directly from the box (every torque within a joint's
            // static friction band of it, where one rests along the path); for the zonotope
            // from the rows (the QP cannot show it: it stays in the box), in units of
            // generalized force.
            let (viol, rel) = if cons.is_square() {
                box_violation(&tau[..m], &cons.coeffs().band[..m], &tmin, &tmax)
            } else {
                zonotope_violation(cons, s, u, x)?
            };
            if viol > out.max_violation {
                out.max_violation = viol;
                out.worst_s = s;
            }
            out.max_relative_violation = out.max_relative_violation.max(rel);
            if j == 0 {
                out.tau.push(tau[..m].to_vec());
            }
        }
    }
    Ok(out)
}

/// Point `j` of the `inner + 1` checked in interval `i` of `profile` (the last grid point for
/// `i = N`): its `(s, x)`, `x` linear in `s` under the interval's `sddot`.
fn check_point(profile: &Profile, i: usize, j: usize, inner: usize) -> (f64, f64) {
    let n = profile.s.len() - 1;
    let seg = i.min(n - 1);
    if i == n {
        (profile.s[n], profile.sdot[n] * profile.sdot[n])
    } else {
        let f = j as f64 / (inner + 1) as f64;
        let s = profile.s[i] + f * (profile.s[i + 1] - profile.s[i]);
        let x0 = profile.sdot[i] * profile.sdot[i];
        (s, x0 + 2.0 * (s - profile.s[i]) * profile.sddot[seg])
    }
}

/// The torques that realize `(s, x = sdot^2, u = sddot)`: the exact solve for a square `B`,
/// the torque QP `qp` for a redundant one.
fn torque_at(
    cons: &mut Constraints,
    qp: &mut Option<TorqueQp>,
    s: f64,
    u: f64,
    x: f64,
) -> Result<[f64; MAX_DOF], ReferenceError> {
    cons.eval_coeffs(s)?;
    let w = cons.required_force(u, x);
    let mut tau = [0.0; MAX_DOF];
    match qp.as_mut() {
        None => cons.square_torque(&w, s, &mut tau)?,
        Some(q) => {
            let QpTorque { tau: t, .. } = q.solve(cons.coeffs(), &w, s)?;
            tau = t;
            // The QP keeps tau in the box and moves any excess into its slack; measure the
            // excess as the generalized-force residual mapped back to torque units.
        }
    }
    Ok(tau)
}

/// The largest violation of the box `[tmin, tmax]` by the torques `tau +- band`: `(absolute,
/// relative to the limit)`.
fn box_violation(tau: &[f64], band: &[f64], tmin: &[f64], tmax: &[f64]) -> (f64, f64) {
    let mut viol: f64 = 0.0;
    let mut rel: f64 = 0.0;
    for k in 0..tau.len() {
        let v = if band[k] != 0.0 {
            (tau[k] + band[k] - tmax[k])
                .max(tmin[k] - (tau[k] - band[k]))
                .max(0.0)
        } else {
            (tau[k] - tmax[k]).max(tmin[k] - tau[k]).max(0.0)
        };
        viol = viol.max(v);
        rel = rel.max(v / tmax[k].abs().max(tmin[k].abs()));
    }
    (viol, rel)
}

/// The largest violation of the constraint rows at `s` by `(u, x)`, in units of generalized
/// force: `(absolute, relative to the facet's distance from the zonotope centre)`.
fn zonotope_violation(
    cons: &mut Constraints,
    s: f64,
    u: f64,
    x: f64,
) -> Result<(f64, f64), ReferenceError> {
    let mut viol: f64 = 0.0;
    let mut rel: f64 = 0.0;
    let mut rows = Rows::default();
    cons.rows(s, &mut rows)?;
    for k in 0..rows.count {
        let v = (rows.a[k] * u + rows.b[k] * x - rows.g[k]).max(0.0);
        viol = viol.max(v);
        // Facet normals are unit vectors: relative to the facet's distance from the
        // zonotope centre.
        let span = (rows.g[k] + rows.g[k ^ 1]).abs().max(1e-12) * 0.5;
        rel = rel.max(v / span);
    }
    Ok((viol, rel))
}
