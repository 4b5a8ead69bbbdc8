//! Constraint rows against an LP over the torques, the MVC against bisection on that LP, and a
//! closed-form minimum time.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use common::constraints::{Constraints, Rows, TorqueQp};
use common::model::DualArm;
use common::model::{Model, PathCoeffs};
use common::model::{PathSpace, SerialArm};
use common::path::{Line, Path, Shape};

/// Optimize `sddot` over `(u, tau)`: `c u - B tau = -(d x + e)`, box on tau. `maximize` picks
/// the sign. Returns `None` when the LP is infeasible.
fn lp_accel(
    coeffs: &PathCoeffs,
    tmin: &[f64],
    tmax: &[f64],
    x: f64,
    maximize: bool,
) -> Option<f64> {
    let (n, m) = (coeffs.n, coeffs.m);
    let nv = 1 + m;
    let mut trip_i = Vec::new();
    let mut trip_j = Vec::new();
    let mut trip_v = Vec::new();
    for r in 0..n {
        trip_i.push(r);
        trip_j.push(0);
        trip_v.push(coeffs.c[r]);
        for j in 0..m {
            trip_i.push(r);
            trip_j.push(1 + j);
            trip_v.push(-coeffs.b[r][j]);
        }
    }
    let mut b = Vec::new();
    for r in 0..n {
        b.push(-(coeffs.d[r] * x + coeffs.e[r]));
    }
    // Rows n..n+m: tau <= tau_max; rows n+m..n+2m: -tau <= -tau_min.
    for j in 0..m {
        trip_i.push(n + j);
        trip_j.push(1 + j);
        trip_v.push(1.0);
        trip_i.push(n + m + j);
        trip_j.push(1 + j);
        trip_v.push(-1.0);
    }
    b.extend_from_slice(&tmax[..m]);
    b.extend(tmin[..m].iter().map(|v| -v));
    let a = CscMatrix::new_from_triplets(n + 2 * m, nv, trip_i, trip_j, trip_v);
    let p = CscMatrix::zeros((nv, nv));
    let mut q = vec![0.0; nv];
    q[0] = if maximize { -1.0 } else { 1.0 };
    let cones = [
        SupportedConeT::ZeroConeT(n),
        SupportedConeT::NonnegativeConeT(2 * m),
    ];
    let settings = DefaultSettings {
        verbose: false,
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        tol_feas: 1e-10,
        max_iter: 200,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).expect("LP setup");
    solver.solve();
    if std::env::var("LPDEBUG").is_ok() {
        let z = &solver.solution.x;
        let mut res = 0.0f64;
        for r in 0..n {
            let mut v = coeffs.c[r] * z[0] + coeffs.d[r] * x + coeffs.e[r];
            for j in 0..m {
                v -= coeffs.b[r][j] * z[1 + j];
            }
            res = res.max(v.abs());
        }
        eprintln!(
            "LP status {:?} u={} tau={:?} eq residual {res:e}",
            solver.solution.status,
            z[0],
            &z[1..]
        );
    }
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Some(solver.solution.x[0]),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => None,
        other => panic!("LP status {other:?} at x = {x}"),
    }
}

/// Largest margin `t` such that some `(u, tau)` with `B tau = c u + d x + e` keeps every torque
/// at least `t` inside its limits: feasible iff `t >= 0`. Always solvable (t may be negative),
/// so bisection on its sign does not depend on how the solver reports infeasibility.
fn lp_margin(coeffs: &PathCoeffs, tmin: &[f64], tmax: &[f64], x: f64) -> f64 {
    let (n, m) = (coeffs.n, coeffs.m);
    let nv = 2 + m; // u, tau, t
    let (mut ti, mut tj, mut tv, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for r in 0..n {
        ti.push(r);
        tj.push(0);
        tv.push(coeffs.c[r]);
        for j in 0..m {
            ti.push(r);
            tj.push(1 + j);
            tv.push(-coeffs.b[r][j]);
        }
        b.push(-(coeffs.d[r] * x + coeffs.e[r]));
    }
    for j in 0..m {
        for (row, sign) in [(n + j, 1.0), (n + m + j, -1.0)] {
            ti.push(row);
            tj.push(1 + j);
            tv.push(sign);
            ti.push(row);
            tj.push(1 + m);
            tv.push(1.0);
        }
    }
    b.extend_from_slice(&tmax[..m]);
    b.extend(tmin[..m].iter().map(|v| -v));
    let a = CscMatrix::new_from_triplets(n + 2 * m, nv, ti, tj, tv);
    let p = CscMatrix::zeros((nv, nv));
    let mut q = vec![0.0; nv];
    q[1 + m] = -1.0;
    let cones = [
        SupportedConeT::ZeroConeT(n),
        SupportedConeT::NonnegativeConeT(2 * m),
    ];
    let settings = DefaultSettings {
        verbose: false,
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        tol_feas: 1e-10,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).expect("LP setup");
    solver.solve();
    assert!(
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        "margin LP status {:?} at x = {x}",
        solver.solution.status
    );
    solver.solution.x[1 + m]
}

/// Deterministic pseudo-random numbers in [0, 1) (xorshift), so the test is reproducible.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn zonotope_rows_match_lp_at_random_states() {
    let model = Model::dual_arm(DualArm::paper());
    let (tmin, tmax) = (model.tau_min().to_vec(), model.tau_max().to_vec());
    let mut rng = Rng(0x9e3779b97f4a7c15);
    let mut worst: f64 = 0.0;
    let mut infeasible = 0;
    for path in [Path::paper_line(), Path::paper_circle()] {
        let mut cons = Constraints::new(model.clone(), path).expect("constraints");
        let mut rows = Rows::default();
        for _ in 0..500 {
            let s = rng.next();
            cons.rows(s, &mut rows).expect("rows");
            let mvc = rows.velocity_range().mvc();
            // Up to 20% above the MVC, so that infeasible states are compared too.
            let sdot = 1.2 * mvc * rng.next();
            let x = sdot * sdot;
            let bounds = rows.accel_bounds(x);
            let coeffs = *cons.coeffs();
            let lo = lp_accel(&coeffs, &tmin, &tmax, x, false);
            let hi = lp_accel(&coeffs, &tmin, &tmax, x, true);
            match (lo, hi) {
                (Some(lo), Some(hi)) => {
                    assert!(
                        bounds.feasible(),
                        "rows infeasible but LP feasible at s={s}, sdot={sdot}"
                    );
                    let e_lo = (bounds.lo - lo).abs() / lo.abs().max(1.0);
                    let e_hi = (bounds.hi - hi).abs() / hi.abs().max(1.0);
                    worst = worst.max(e_lo).max(e_hi);
                    assert!(
                        e_lo < 1e-7 && e_hi < 1e-7,
                        "s={s} sdot={sdot}: rows [{}, {}] vs LP [{lo}, {hi}]",
                        bounds.lo,
                        bounds.hi
                    );
                }
                (None, None) => {
                    infeasible += 1;
                    // Within the LP's tolerance of the boundary both may disagree; away from it not.
                    assert!(
                        !bounds.feasible() || sdot > 0.999 * mvc,
                        "rows feasible, LP infeasible at s={s}, sdot={sdot}"
                    );
                }
                other => panic!("LP min/max disagree on feasibility: {other:?}"),
            }
        }
    }
    println!(
        "1000 states: largest relative difference rows vs LP = {worst:.2e}; {infeasible} beyond the MVC"
    );
    assert!(
        infeasible > 0,
        "the sample must include states beyond the MVC"
    );
}

#[test]
fn mvc_matches_bisection_on_the_lp() {
    let model = Model::dual_arm(DualArm::paper());
    let (tmin, tmax) = (model.tau_min().to_vec(), model.tau_max().to_vec());
    for path in [Path::paper_line(), Path::paper_circle()] {
        let mut cons = Constraints::new(model.clone(), path).expect("constraints");
        for i in 0..=10 {
            let s = i as f64 / 10.0;
            let mvc = cons.mvc(s).expect("mvc");
            let coeffs = *cons.coeffs();
            let feasible = |sdot: f64| lp_margin(&coeffs, &tmin, &tmax, sdot * sdot) >= 0.0;
            let (mut lo, mut hi) = (0.0, 100.0);
            assert!(feasible(lo) && !feasible(hi));
            for _ in 0..50 {
                let mid = 0.5 * (lo + hi);
                if feasible(mid) { lo = mid } else { hi = mid }
            }
            let bis = 0.5 * (lo + hi);
            assert!(
                (bis - mvc).abs() < 1e-6 * mvc,
                "s={s}: MVC rows {mvc} vs LP bisection {bis}"
            );
        }
    }
}

/// Rest to rest over the path with sddot at its bounds: forward from s0 with the upper bound,
/// backward from sf with the lower bound, meeting where the two curves cross (one switch).
fn bang_bang_time(cons: &mut Constraints, steps: usize) -> f64 {
    let (s0, sf) = (cons.path().s0(), cons.path().sf());
    let h = (sf - s0) / steps as f64;
    let mut rows = Rows::default();
    // x = sdot^2 satisfies dx/ds = 2 u; integrate both curves on the grid (exact for constant u).
    let mut fwd = vec![0.0; steps + 1];
    let mut bwd = vec![0.0; steps + 1];
    for i in 0..steps {
        cons.rows(s0 + (i as f64 + 0.5) * h, &mut rows)
            .expect("rows");
        fwd[i + 1] = fwd[i] + 2.0 * h * rows.accel_bounds(fwd[i]).hi;
    }
    for i in (0..steps).rev() {
        cons.rows(s0 + (i as f64 + 0.5) * h, &mut rows)
            .expect("rows");
        bwd[i] = bwd[i + 1] - 2.0 * h * rows.accel_bounds(bwd[i + 1]).lo;
    }
    let mut t = 0.0;
    for i in 0..steps {
        let (a, b) = (fwd[i].min(bwd[i]), fwd[i + 1].min(bwd[i + 1]));
        // Time over a segment with x linear in s: dt = 2 h / (sqrt(x_a) + sqrt(x_b)).
        t += 2.0 * h / (a.sqrt() + b.sqrt());
    }
    t
}

#[test]
fn one_link_arm_minimum_time_closed_form() {
    // A rod of length l and mass m about its end: I = m l^2 / 3; no gravity; rest to rest
    // through angle L with |tau| <= tau: T = 2 sqrt(L I / tau).
    let (l, m, tau, big_l) = (0.8, 2.5, 7.0, 1.3);
    let arm = SerialArm::uniform(&[l], &[m], &[tau], 0.0).expect("arm");
    let path = Path::new(
        Shape::Line(Line {
            start: vec![0.2],
            end: vec![0.2 + big_l],
        }),
        0.0,
        1.0,
    )
    .expect("path");
    let mut cons =
        Constraints::new(Model::planar(arm, PathSpace::Joint), path).expect("constraints");
    let inertia = m * l * l / 3.0;
    let exact = 2.0 * (big_l * inertia / tau).sqrt();
    let t = bang_bang_time(&mut cons, 2000);
    println!("1-link arm: bang-bang {t:.9} s, closed form {exact:.9} s");
    assert!((t - exact).abs() < 1e-6 * exact, "{t} vs {exact}");
    // The MVC is unbounded (no velocity-dependent torque on a 1-link arm without gravity).
    assert!(cons.mvc(0.5).expect("mvc").is_infinite());
}

#[test]
fn torque_qp_realizes_the_chosen_acceleration_within_the_box() {
    let model = Model::dual_arm(DualArm::paper());
    let (tmin, tmax) = (model.tau_min().to_vec(), model.tau_max().to_vec());
    let mut qp = TorqueQp::new(&tmin, &tmax).expect("qp");
    let mut cons = Constraints::new(model, Path::paper_circle()).expect("constraints");
    let mut rows = Rows::default();
    for i in 0..=20 {
        let s = i as f64 / 20.0;
        cons.rows(s, &mut rows).expect("rows");
        let sdot = 0.7 * rows.velocity_range().mvc();
        let b = rows.accel_bounds(sdot * sdot);
        for u in [b.lo, 0.5 * (b.lo + b.hi), b.hi] {
            let w = cons.required_force(u, sdot * sdot);
            let sol = qp.solve(cons.coeffs(), &w, s).expect("qp");
            let c = cons.coeffs();
            for r in 0..3 {
                let bt: f64 = (0..6).map(|j| c.b[r][j] * sol.tau[j]).sum();
                assert!(
                    (bt - w[r]).abs() < 1e-5 * (1.0 + w[r].abs()),
                    "s={s} u={u}: B tau {bt} vs w {}",
                    w[r]
                );
            }
            for j in 0..6 {
                assert!(
                    sol.tau[j] <= tmax[j] + 1e-6 && sol.tau[j] >= tmin[j] - 1e-6,
                    "tau {j} = {}",
                    sol.tau[j]
                );
            }
        }
    }
}
