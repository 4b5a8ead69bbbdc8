//! The active-set torque allocation (`TorqueAllocator`) against clarabel's (`TorqueQp`) on the
//! same problem, at random `(s, sdot, sddot)` along the paper's line and circle: `sddot` exactly
//! at the bounds (bang-bang: `w` on a facet of the zonotope), strictly inside, and outside (past
//! the bounds, above the MVC: the contacts). Besides the agreement of the objectives, every
//! active-set solution is certified by Lagrangian duality: for any `lambda`,
//!
//! `g(lambda) = lambda . w - |lambda|^2 / (2 rho) + sum_j min_{tau_j in box} (tau_j^2 / (2 s_j^2)
//! - (b_j . lambda) tau_j)`
//!
//! (the inner minimum at `tau_j = clamp(s_j^2 b_j . lambda)`) is a lower bound of the optimum, so
//! `f(tau) - g(lambda)` with `lambda = rho (w - B tau)` bounds how far `tau` is from optimal,
//! independently of either solver.
//!
//! A tiny xorshift generator keeps the points deterministic without a dependency.

use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::{ConstraintError, Constraints, QP_RHO, Rows, TorqueAllocator, TorqueQp};
use common::model::{MAX_DOF, PathCoeffs};
use nalgebra::{Matrix3, Vector3};

/// xorshift64* (Vigna), enough for test points.
struct XorShift(u64);

impl XorShift {
    fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `[0, 1)`.
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
}

/// One problem: `B` (3 x m), `w`, the box.
struct Problem<'a> {
    coeffs: &'a PathCoeffs,
    w: &'a [f64; MAX_DOF],
    lo: &'a [f64],
    hi: &'a [f64],
}

impl Problem<'_> {
    fn m(&self) -> usize {
        self.lo.len()
    }

    fn scale(&self, j: usize) -> f64 {
        self.hi[j].abs().max(self.lo[j].abs()).max(1e-9)
    }

    fn bdot(&self, j: usize, l: &[f64; 3]) -> f64 {
        (0..3).map(|r| self.coeffs.b[r][j] * l[r]).sum()
    }

    /// `w - B tau`.
    fn slack(&self, tau: &[f64]) -> [f64; 3] {
        let mut s = [0.0; 3];
        for (r, sr) in s.iter_mut().enumerate() {
            *sr = self.w[r]
                - (0..self.m())
                    .map(|j| self.coeffs.b[r][j] * tau[j])
                    .sum::<f64>();
        }
        s
    }

    /// `f(tau)` with `sigma = w - B tau` eliminated: the same function for both solvers.
    fn objective(&self, tau: &[f64]) -> f64 {
        let sig = self.slack(tau);
        let mut f = 0.5 * QP_RHO * sig.iter().map(|x| x * x).sum::<f64>();
        for j in 0..self.m() {
            f += 0.5 * (tau[j] / self.scale(j)).powi(2);
        }
        f
    }

    /// Largest bound violation relative to the limit's magnitude.
    fn box_violation(&self, tau: &[f64]) -> f64 {
        (0..self.m())
            .map(|j| {
                let v = (tau[j] - self.hi[j]).max(self.lo[j] - tau[j]).max(0.0);
                v / self.scale(j)
            })
            .fold(0.0, f64::max)
    }

    /// The dual function `g(lambda)` (module docs): a lower bound of the optimum.
    fn dual(&self, l: &[f64; 3]) -> f64 {
        let mut g = (0..3).map(|r| l[r] * self.w[r]).sum::<f64>()
            - l.iter().map(|x| x * x).sum::<f64>() / (2.0 * QP_RHO);
        for j in 0..self.m() {
            let (d, bl) = (self.scale(j).powi(2), self.bdot(j, l));
            let t = (d * bl).clamp(self.lo[j], self.hi[j]);
            g += t * t / (2.0 * d) - bl * t;
        }
        g
    }

    /// The best dual bound over a few `lambda` derived from `tau`: `rho (w - B tau)` (weak
    /// alone: rounding in `tau` is amplified by `rho`); the multiplier of the equality for the
    /// bounds `tau` touches (within `touch s_j`), held fixed, from the free torques' stationarity
    /// (`B_F D_F B_F^T + I / rho) lambda = w - B_A tau_A`); and two Newton steps on the concave
    /// piecewise quadratic dual from it (each the dual's maximizer on the piece the previous
    /// `lambda` lies in). Every `lambda` gives a valid bound (weak duality), so
    /// the maximum is one however these are computed.
    fn dual_bound(&self, tau: &[f64], touch: f64) -> f64 {
        let m = self.m();
        let col = |j: usize| {
            Vector3::new(
                self.coeffs.b[0][j],
                self.coeffs.b[1][j],
                self.coeffs.b[2][j],
            )
        };
        let wv = Vector3::new(self.w[0], self.w[1], self.w[2]);
        let g = |l: &Vector3<f64>| self.dual(&[l[0], l[1], l[2]]);
        let s = self.slack(tau);
        let mut best = g(&(Vector3::new(s[0], s[1], s[2]) * QP_RHO));
        // Free where strictly inside the box: the same Schur complement as the solver's.
        let reduced = |free: &dyn Fn(usize) -> bool, fixed: &dyn Fn(usize) -> f64| {
            let mut k = Matrix3::identity() / QP_RHO;
            let mut r = wv;
            for j in 0..m {
                let b = col(j);
                if free(j) {
                    k += b * b.transpose() * self.scale(j).powi(2);
                } else {
                    r -= b * fixed(j);
                }
            }
            k.cholesky().map(|c| (k, c.solve(&r)))
        };
        let at_bound = |j: usize| {
            let tol = touch * self.scale(j);
            tau[j] <= self.lo[j] + tol || tau[j] >= self.hi[j] - tol
        };
        let snap = |j: usize| {
            if tau[j] - self.lo[j] < self.hi[j] - tau[j] {
                self.lo[j]
            } else {
                self.hi[j]
            }
        };
        let Some((k, mut l)) = reduced(&|j| !at_bound(j), &snap) else {
            return best;
        };
        best = best.max(g(&l));
        // When the free columns do not span 3 dimensions, `K` has eigenvalues ~1 / rho on
        // their null space, where the solve above is poor (condition ~1e11) but `rho sigma` is
        // accurate (`B_F` does not reach it): take each part from where it is accurate.
        let eig = k.symmetric_eigen();
        let rho_sigma = Vector3::new(s[0], s[1], s[2]) * QP_RHO;
        let mut mixed = l;
        for (i, &ev) in eig.eigenvalues.iter().enumerate() {
            if ev < 1e3 / QP_RHO {
                let u = eig.eigenvectors.column(i);
                mixed += u * u.dot(&(rho_sigma - l));
            }
        }
        best = best.max(g(&mixed));
        for _ in 0..2 {
            let v: Vec<f64> = (0..m)
                .map(|j| self.scale(j).powi(2) * col(j).dot(&l))
                .collect();
            let inside = |j: usize| self.lo[j] < v[j] && v[j] < self.hi[j];
            let Some((_, next)) = reduced(&inside, &|j| v[j].clamp(self.lo[j], self.hi[j])) else {
                break;
            };
            l = next;
            best = best.max(g(&l));
        }
        best
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    BangBang,
    Inside,
    Outside,
}

/// Largest values seen, with where.
#[derive(Debug, Default)]
struct Worst {
    value: f64,
    at: String,
}

impl Worst {
    fn see(&mut self, v: f64, at: impl FnOnce() -> String) {
        if v > self.value || (v.is_nan() && !self.value.is_nan()) {
            self.value = v;
            self.at = at();
        }
    }
}

#[derive(Debug, Default)]
struct Stats {
    points: usize,
    kinds: [usize; 3],
    ref_failures: usize,
    compared: usize,
    obj_diff: Worst,
    /// Where clarabel's torques are in the box to 1e-9 of the limits.
    obj_diff_feasible: Worst,
    ref_infeasible: usize,
    new_worse: Worst,
    /// Against clarabel's torques clamped into the box (a feasible point).
    vs_clamped: Worst,
    new_gap: Worst,
    ref_gap: Worst,
    warm_cold: Worst,
    viol_new: Worst,
    viol_ref: Worst,
    iters_warm: usize,
    iters_cold: usize,
    iters_max: usize,
}

/// Solve one point with the reference, a warm-started and a cold allocator; record everything.
#[allow(clippy::too_many_arguments)]
fn check_point(
    p: &Problem,
    s: f64,
    label: impl Fn() -> String,
    kind: Kind,
    qp: &mut TorqueQp,
    warm: &mut TorqueAllocator,
    cold: &mut TorqueAllocator,
    st: &mut [Stats; 3],
) {
    let st = &mut st[kind as usize];
    let m = p.m();
    st.points += 1;
    st.kinds[kind as usize] += 1;
    let new = warm
        .solve(p.coeffs, p.w, s)
        .unwrap_or_else(|e| panic!("allocator failed at {}: {e}", label()));
    st.iters_warm += warm.last_iterations();
    st.iters_max = st.iters_max.max(warm.last_iterations());
    cold.reset();
    let new_cold = cold
        .solve(p.coeffs, p.w, s)
        .unwrap_or_else(|e| panic!("cold allocator failed at {}: {e}", label()));
    st.iters_cold += cold.last_iterations();
    st.iters_max = st.iters_max.max(cold.last_iterations());
    let f_new = p.objective(&new.tau[..m]);
    let f_cold = p.objective(&new_cold.tau[..m]);
    st.warm_cold.see(
        (f_new - f_cold).abs() / f_new.abs().max(f_cold.abs()),
        &label,
    );
    st.viol_new.see(p.box_violation(&new.tau[..m]), &label);
    st.viol_new.see(p.box_violation(&new_cold.tau[..m]), &label);
    // residual is |w - B tau|
    let sig = p.slack(&new.tau[..m]);
    let res = sig.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(
        (new.residual - res).abs() <= 1e-12 * (1.0 + res),
        "residual {} vs |w - B tau| {res} at {}",
        new.residual,
        label()
    );
    // The allocator's fixed torques sit exactly on their bounds; clarabel's (interior point)
    // only near them.
    let mut lower = p.dual_bound(&new.tau[..m], 0.0);
    match qp.solve(p.coeffs, p.w, s) {
        Ok(r) => {
            st.compared += 1;
            let f_ref = p.objective(&r.tau[..m]);
            lower = lower.max(p.dual_bound(&r.tau[..m], 1e-7));
            st.obj_diff
                .see((f_new - f_ref).abs() / f_ref.abs().max(f_new.abs()), || {
                    format!("{} (f_new {f_new:.15e}, f_ref {f_ref:.15e})", label())
                });
            st.new_worse.see((f_new - f_ref) / f_ref.abs(), &label);
            let rel = (f_new - f_ref).abs() / f_ref.abs().max(f_new.abs());
            if p.box_violation(&r.tau[..m]) <= 1e-9 {
                st.obj_diff_feasible.see(rel, &label);
            } else {
                st.ref_infeasible += 1;
            }
            let clamped: Vec<f64> = (0..m).map(|j| r.tau[j].clamp(p.lo[j], p.hi[j])).collect();
            st.vs_clamped
                .see((f_new - p.objective(&clamped)) / f_new.abs(), &label);
            st.ref_gap.see((f_ref - lower) / f_ref.abs(), &label);
            st.viol_ref.see(p.box_violation(&r.tau[..m]), &label);
        }
        Err(_) => st.ref_failures += 1,
    }
    st.new_gap.see((f_new - lower) / f_new.abs(), || {
        format!("{} (f_new {f_new:.15e}, dual {lower:.15e})", label())
    });
}

fn report(name: &str, st: &Stats) {
    println!(
        "{name}: {} points ({} bang-bang, {} inside, {} outside); clarabel failed on {}, compared on {}",
        st.points, st.kinds[0], st.kinds[1], st.kinds[2], st.ref_failures, st.compared
    );
    println!(
        "  max |f_new - f_ref| / f_ref = {:.3e} at {}",
        st.obj_diff.value, st.obj_diff.at
    );
    println!(
        "  where clarabel is in the box to 1e-9 ({} of {} not): max |f_new - f_ref| / f_ref = {:.3e} at {}",
        st.ref_infeasible, st.compared, st.obj_diff_feasible.value, st.obj_diff_feasible.at
    );
    println!(
        "  max (f_new - f_ref) / f_ref = {:.3e} (positive: active set worse than clarabel) at {}",
        st.new_worse.value, st.new_worse.at
    );
    println!(
        "  max (f_new - f(clamp(tau_ref))) / f_new = {:.3e} (positive: worse than clarabel's point made feasible) at {}",
        st.vs_clamped.value, st.vs_clamped.at
    );
    println!(
        "  certified optimality gap (f - dual bound) / f: active set {:.3e} at {}; clarabel {:.3e} at {}",
        st.new_gap.value, st.new_gap.at, st.ref_gap.value, st.ref_gap.at
    );
    println!(
        "  max box violation / limit: active set {:.3e}, clarabel {:.3e} at {}",
        st.viol_new.value, st.viol_ref.value, st.viol_ref.at
    );
    println!(
        "  warm vs cold start: max relative objective difference {:.3e}; iterations per solve: warm {:.2}, cold {:.2}, max {}",
        st.warm_cold.value,
        st.iters_warm as f64 / st.points as f64,
        st.iters_cold as f64 / st.points as f64,
        st.iters_max
    );
}

/// Report each kind apart, then all together; returns the merged statistics.
fn report_kinds(name: &str, st: [Stats; 3]) -> Stats {
    let mut total = Stats::default();
    for (k, s) in st.into_iter().enumerate() {
        if s.points > 0 {
            report(
                &format!("{name} [{}]", ["bang-bang", "inside", "outside"][k]),
                &s,
            );
        }
        merge(&mut total, s);
    }
    report(name, &total);
    total
}

/// The agreement the active set must reach against clarabel, asserted.
fn assert_stats(name: &str, st: &Stats) {
    assert_eq!(st.points, st.kinds.iter().sum::<usize>());
    assert!(
        st.obj_diff.value <= 1e-8,
        "{name}: objective differs by {:.3e} relative at {}",
        st.obj_diff.value,
        st.obj_diff.at
    );
    assert!(
        st.viol_new.value <= 1e-9,
        "{name}: active set violates the box by {:.3e}",
        st.viol_new.value
    );
    assert!(
        st.viol_ref.value <= 1e-9,
        "{name}: clarabel violates the box by {:.3e} at {}",
        st.viol_ref.value,
        st.viol_ref.at
    );
    // The duality certificate: the active-set solution is optimal to rounding.
    assert!(
        st.new_gap.value <= 1e-12,
        "{name}: active-set optimality gap {:.3e} at {}",
        st.new_gap.value,
        st.new_gap.at
    );
    assert!(
        st.warm_cold.value <= 1e-12,
        "{name}: warm and cold start differ by {:.3e} at {}",
        st.warm_cold.value,
        st.warm_cold.at
    );
}

const POINTS_PER_PATH: usize = 6000;

#[test]
fn active_set_matches_clarabel_on_the_paper_paths() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    let mut total = Stats::default();
    for scenario in ["paper-line", "paper-circle"] {
        let model = cfg.model(scenario, false).expect("model");
        let path = cfg.path(scenario).expect("path");
        let (s0, sf) = (path.s0(), path.sf());
        let mut cons = Constraints::new(model, path).expect("constraints");
        let (lo, hi) = cons.box_limits();
        let (lo, hi) = (lo.to_vec(), hi.to_vec());
        let mut qp = TorqueQp::precise(&lo, &hi).expect("qp");
        let mut warm = TorqueAllocator::new(&lo, &hi).expect("allocator");
        let mut cold = TorqueAllocator::new(&lo, &hi).expect("allocator");
        let mut rows = Rows::default();
        let mut st: [Stats; 3] = Default::default();
        for i in 0..POINTS_PER_PATH {
            let s = rng.range(s0, sf);
            cons.rows(s, &mut rows).expect("rows");
            let range = rows.velocity_range();
            let xmax = if range.x_hi.is_finite() {
                range.x_hi
            } else {
                100.0
            };
            let (xl, xh) = (range.x_lo.max(0.0), xmax.max(0.0));
            let feasible_sdot = |r: &mut XorShift| r.range(xl.sqrt(), xh.sqrt());
            // Eight recipes: bang-bang at the upper and lower bound, at the MVC itself, two
            // inside, above the MVC, past the bounds, far above the MVC (deep contact).
            let recipe = i % 8;
            let sdot = match recipe {
                2 => xh.sqrt(),
                5 => xh.sqrt() * rng.range(1.0, 1.3) + rng.range(0.0, 0.05),
                7 => xh.sqrt() * rng.range(1.5, 3.0) + 0.1,
                _ => feasible_sdot(&mut rng),
            };
            let x = sdot * sdot;
            let b = rows.accel_bounds(x);
            let finite = |v: f64, other: f64| if v.is_finite() { v } else { other };
            let (blo, bhi) = (finite(b.lo, -50.0), finite(b.hi, 50.0));
            let u = match recipe {
                0 => bhi,
                1 | 2 => blo,
                3 | 4 => blo + rng.range(1e-3, 1.0 - 1e-3) * (bhi - blo),
                5 | 7 => match rng.next_u64() % 3 {
                    0 => blo,
                    1 => bhi,
                    _ => 0.5 * (blo + bhi),
                },
                _ => {
                    let spread = (bhi - blo).abs() + 1.0;
                    if rng.uniform() < 0.5 {
                        bhi + rng.range(1e-4, 1.0) * spread
                    } else {
                        blo - rng.range(1e-4, 1.0) * spread
                    }
                }
            };
            let kind = if !b.feasible() || u > b.hi || u < b.lo {
                Kind::Outside
            } else if u == b.hi || u == b.lo {
                Kind::BangBang
            } else {
                Kind::Inside
            };
            let w = cons.required_force(u, x);
            let p = Problem {
                coeffs: cons.coeffs(),
                w: &w,
                lo: &lo,
                hi: &hi,
            };
            let label = || format!("{scenario} s={s} sdot={sdot} sddot={u} ({kind:?})");
            check_point(&p, s, label, kind, &mut qp, &mut warm, &mut cold, &mut st);
        }
        let st = report_kinds(scenario, st);
        assert_stats(scenario, &st);
        merge(&mut total, st);
    }
    report("both paths", &total);
    assert!(total.points >= 10_000);
    assert!(total.kinds.iter().all(|&k| k >= 1000), "{:?}", total.kinds);
}

/// A 1 kHz-like sweep: consecutive `s` at the upper bound along the MVC-limited profile, the
/// way a trial calls it (the warm start's case).
#[test]
fn warm_start_along_a_sweep() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    for scenario in ["paper-line", "paper-circle"] {
        let model = cfg.model(scenario, false).expect("model");
        let path = cfg.path(scenario).expect("path");
        let (s0, sf) = (path.s0(), path.sf());
        let mut cons = Constraints::new(model, path).expect("constraints");
        let (lo, hi) = cons.box_limits();
        let (lo, hi) = (lo.to_vec(), hi.to_vec());
        let mut qp = TorqueQp::precise(&lo, &hi).expect("qp");
        let mut warm = TorqueAllocator::new(&lo, &hi).expect("allocator");
        let mut cold = TorqueAllocator::new(&lo, &hi).expect("allocator");
        let mut rows = Rows::default();
        let mut st: [Stats; 3] = Default::default();
        let n = 2000;
        for i in 0..n {
            let s = s0 + (sf - s0) * (i as f64 + 0.5) / n as f64;
            cons.rows(s, &mut rows).expect("rows");
            let x = 0.5 * rows.velocity_range().x_hi.min(100.0);
            let b = rows.accel_bounds(x);
            // The bound switches every 200 points, not every point: a phase rides a facet.
            let u = if (i / 200) % 2 == 0 { b.hi } else { b.lo };
            let w = cons.required_force(u, x);
            let p = Problem {
                coeffs: cons.coeffs(),
                w: &w,
                lo: &lo,
                hi: &hi,
            };
            let label = || format!("{scenario} sweep s={s:.6}");
            check_point(
                &p,
                s,
                label,
                Kind::BangBang,
                &mut qp,
                &mut warm,
                &mut cold,
                &mut st,
            );
        }
        let st = report_kinds(&format!("{scenario} sweep"), st);
        assert_stats(scenario, &st);
    }
}

/// Random `B` (3 x m, m = 4..=8) and boxes (some asymmetric, one actuator possibly of zero
/// width), `w` inside, on the boundary's neighbourhood and far outside the zonotope.
#[test]
fn active_set_matches_clarabel_on_random_problems() {
    let mut rng = XorShift(0xD1B5_4A32_D192_ED03);
    let mut total = Stats::default();
    for m in 4..=MAX_DOF {
        let mut st: [Stats; 3] = Default::default();
        for case in 0..400 {
            let mut coeffs = PathCoeffs::zeros(3, m);
            for r in 0..3 {
                for j in 0..m {
                    coeffs.b[r][j] = rng.range(-1.5, 1.5);
                }
            }
            let mut lo = vec![0.0; m];
            let mut hi = vec![0.0; m];
            for j in 0..m {
                let half = rng.range(5.0, 80.0);
                let mid = if case % 3 == 0 {
                    rng.range(-0.5, 0.5) * half
                } else {
                    0.0
                };
                lo[j] = mid - half;
                hi[j] = mid + half;
            }
            let mut qp = TorqueQp::precise(&lo, &hi).expect("qp");
            let mut warm = TorqueAllocator::new(&lo, &hi).expect("allocator");
            let mut cold = TorqueAllocator::new(&lo, &hi).expect("allocator");
            for k in 0..5 {
                // w = B tau0 for tau0 in (or, scaled, beyond) the box.
                let reach = [0.3, 0.9, 0.999, 1.2, 4.0][k];
                let mut w = [0.0; MAX_DOF];
                for j in 0..m {
                    let t = 0.5 * (lo[j] + hi[j]) + reach * rng.range(-0.5, 0.5) * (hi[j] - lo[j]);
                    for (r, wr) in w.iter_mut().enumerate().take(3) {
                        *wr += coeffs.b[r][j] * t;
                    }
                }
                let p = Problem {
                    coeffs: &coeffs,
                    w: &w,
                    lo: &lo,
                    hi: &hi,
                };
                let kind = if reach < 1.0 {
                    Kind::Inside
                } else {
                    Kind::Outside
                };
                let label = || format!("m={m} case={case} reach={reach}");
                check_point(&p, 0.0, label, kind, &mut qp, &mut warm, &mut cold, &mut st);
            }
        }
        let st = report_kinds(&format!("random m={m}"), st);
        assert_stats(&format!("random m={m}"), &st);
        merge(&mut total, st);
    }
    report("random, all m", &total);
}

fn merge(total: &mut Stats, st: Stats) {
    total.points += st.points;
    for k in 0..3 {
        total.kinds[k] += st.kinds[k];
    }
    total.ref_failures += st.ref_failures;
    total.ref_infeasible += st.ref_infeasible;
    total.compared += st.compared;
    for (t, s) in [
        (&mut total.obj_diff, st.obj_diff),
        (&mut total.obj_diff_feasible, st.obj_diff_feasible),
        (&mut total.new_worse, st.new_worse),
        (&mut total.vs_clamped, st.vs_clamped),
        (&mut total.new_gap, st.new_gap),
        (&mut total.ref_gap, st.ref_gap),
        (&mut total.warm_cold, st.warm_cold),
        (&mut total.viol_new, st.viol_new),
        (&mut total.viol_ref, st.viol_ref),
    ] {
        t.see(s.value, || s.at);
    }
    total.iters_warm += st.iters_warm;
    total.iters_cold += st.iters_cold;
    total.iters_max = total.iters_max.max(st.iters_max);
}

#[test]
fn non_finite_and_mismatched_input_are_typed_errors() {
    let (lo, hi) = ([-70.0, -50.0, -20.0, -70.0], [70.0, 50.0, 20.0, 70.0]);
    let mut a = TorqueAllocator::new(&lo, &hi).expect("allocator");
    let mut coeffs = PathCoeffs::zeros(3, 4);
    for r in 0..3 {
        for j in 0..4 {
            coeffs.b[r][j] = if r == j || j == 3 { 1.0 } else { 0.2 };
        }
    }
    let good = [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert!(a.solve(&coeffs, &good, 0.1).is_ok());
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut w = good;
        w[1] = bad;
        assert!(matches!(
            a.solve(&coeffs, &w, 0.2),
            Err(ConstraintError::NonFinite { what: "w", .. })
        ));
        let mut c = coeffs;
        c.b[2][3] = bad;
        assert!(matches!(
            a.solve(&c, &good, 0.3),
            Err(ConstraintError::NonFinite { what: "B", .. })
        ));
    }
    // Overflow inside the solve: typed, not a panic.
    let mut c = coeffs;
    c.b[0][0] = 1e300;
    c.b[1][0] = 1e300;
    let r = a.solve(&c, &good, 0.4);
    assert!(r.is_err() || r.is_ok_and(|t| t.tau.iter().all(|x| x.is_finite())));
    // Still usable after errors.
    assert!(a.solve(&coeffs, &good, 0.5).is_ok());
    let wrong = PathCoeffs::zeros(3, 5);
    assert!(matches!(
        a.solve(&wrong, &good, 0.6),
        Err(ConstraintError::Unsupported { n: 3, m: 5 })
    ));
    assert!(matches!(
        TorqueAllocator::new(&[-1.0, f64::NAN], &[1.0, 1.0]),
        Err(ConstraintError::BadLimits { index: 1, .. })
    ));
    assert!(matches!(
        TorqueAllocator::new(&[-1.0, 2.0], &[1.0, 1.0]),
        Err(ConstraintError::BadLimits { index: 1, .. })
    ));
    assert!(matches!(
        TorqueAllocator::new(&[-1.0], &[1.0, 1.0]),
        Err(ConstraintError::Unsupported { .. })
    ));
    assert!(matches!(
        TorqueAllocator::new(&[], &[]),
        Err(ConstraintError::Unsupported { .. })
    ));
}
