//! Benchmarks of the redundant torque allocation (`cargo bench -p common --bench allocation`):
//! clarabel's `TorqueQp` against the active-set `TorqueAllocator`, one solve per iteration, on
//! the same precomputed points of the paper's dual arm along the line and the circle.
//!
//! - `{line,circle}/bang_bang`: 256 random `(s, sdot)` below the MVC, `sddot` at its upper or
//!   lower bound (`w` on a facet of the zonotope), visited in random order, so the warm start
//!   comes from an unrelated point (the allocator's pessimistic case).
//! - `{line,circle}/interior`: the same with `sddot` strictly inside the bounds.
//! - `{line,circle}/sweep`: 1000 consecutive `s` at the upper bound along half the MVC, the way
//!   a trial calls it at 1 kHz (the warm start's case).
//!
//! Before the criterion groups, a plain loop prints the median time per solve of each set (31
//! passes over the set) for both solvers and the mean number of active-set iterations.

use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::{Constraints, Rows, TorqueAllocator, TorqueQp};
use common::model::{MAX_DOF, PathCoeffs};
use criterion::{BenchmarkId, Criterion, criterion_group};
use std::hint::black_box;
use std::time::{Duration, Instant};

struct XorShift(u64);

impl XorShift {
    fn uniform(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// One solve's input.
#[derive(Clone, Copy)]
struct Point {
    coeffs: PathCoeffs,
    w: [f64; MAX_DOF],
    s: f64,
}

/// A point set of one path, with the box.
struct Set {
    path: &'static str,
    name: &'static str,
    lo: Vec<f64>,
    hi: Vec<f64>,
    points: Vec<Point>,
}

#[derive(Clone, Copy)]
enum Recipe {
    BangBang,
    Interior,
    Sweep,
}

fn point_set(path: &'static str, name: &'static str, recipe: Recipe) -> Set {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    let scenario = format!("paper-{path}");
    let model = cfg.model(&scenario, false).expect("model");
    let p = cfg.path(&scenario).expect("path");
    let (s0, sf) = (p.s0(), p.sf());
    let mut cons = Constraints::new(model, p).expect("constraints");
    let (lo, hi) = cons.box_limits();
    let (lo, hi) = (lo.to_vec(), hi.to_vec());
    let mut rng = XorShift(0x5DEE_CE66_D1CE_4E5B);
    let mut rows = Rows::default();
    let n = match recipe {
        Recipe::Sweep => 1000,
        _ => 256,
    };
    let mut points = Vec::with_capacity(n);
    for i in 0..n {
        let s = match recipe {
            Recipe::Sweep => s0 + (sf - s0) * (i as f64 + 0.5) / n as f64,
            _ => s0 + (sf - s0) * rng.uniform(),
        };
        cons.rows(s, &mut rows).expect("rows");
        let range = rows.velocity_range();
        let (xl, xh) = (range.x_lo.max(0.0), range.x_hi.min(100.0));
        let x = match recipe {
            Recipe::Sweep => 0.5 * xh,
            _ => {
                let sdot = xl.sqrt() + (xh.sqrt() - xl.sqrt()) * rng.uniform();
                sdot * sdot
            }
        };
        let b = rows.accel_bounds(x);
        let u = match recipe {
            Recipe::BangBang if rng.uniform() < 0.5 => b.lo,
            Recipe::BangBang | Recipe::Sweep => b.hi,
            Recipe::Interior => b.lo + (0.01 + 0.98 * rng.uniform()) * (b.hi - b.lo),
        };
        let w = cons.required_force(u, x);
        points.push(Point {
            coeffs: *cons.coeffs(),
            w,
            s,
        });
    }
    Set {
        path,
        name,
        lo,
        hi,
        points,
    }
}

fn sets() -> Vec<Set> {
    let mut v = Vec::new();
    for path in ["line", "circle"] {
        v.push(point_set(path, "bang_bang", Recipe::BangBang));
        v.push(point_set(path, "interior", Recipe::Interior));
        v.push(point_set(path, "sweep", Recipe::Sweep));
    }
    v
}

/// Median over `passes` passes of the time per solve of one pass over the set.
fn median_per_solve(passes: usize, n: usize, mut pass: impl FnMut()) -> f64 {
    pass();
    let mut t: Vec<f64> = (0..passes)
        .map(|_| {
            let start = Instant::now();
            pass();
            start.elapsed().as_secs_f64() / n as f64
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[passes / 2]
}

fn report(sets: &[Set]) {
    eprintln!("== median time per solve (31 passes over each set), dual arm m = 6 ==");
    eprintln!(
        "{:8} {:10} {:>6} {:>12} {:>12} {:>8} {:>10}",
        "path", "set", "points", "clarabel us", "active us", "ratio", "iters/solve"
    );
    for set in sets {
        let n = set.points.len();
        let mut qp = TorqueQp::new(&set.lo, &set.hi).expect("qp");
        let mut al = TorqueAllocator::new(&set.lo, &set.hi).expect("allocator");
        let old = median_per_solve(31, n, || {
            for p in &set.points {
                black_box(qp.solve(&p.coeffs, &p.w, p.s).expect("qp").tau[0]);
            }
        });
        let new = median_per_solve(31, n, || {
            for p in &set.points {
                black_box(al.solve(&p.coeffs, &p.w, p.s).expect("allocator").tau[0]);
            }
        });
        let mut iters = 0;
        for p in &set.points {
            al.solve(&p.coeffs, &p.w, p.s).expect("allocator");
            iters += al.last_iterations();
        }
        eprintln!(
            "{:8} {:10} {:>6} {:>12.3} {:>12.3} {:>8.1} {:>10.2}",
            set.path,
            set.name,
            n,
            old * 1e6,
            new * 1e6,
            old / new,
            iters as f64 / n as f64
        );
    }
}

fn allocation(c: &mut Criterion) {
    let sets = sets();
    report(&sets);
    for set in &sets {
        let mut group = c.benchmark_group(format!("allocation/{}", set.path));
        group
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(2));
        let n = set.points.len();
        let mut qp = TorqueQp::new(&set.lo, &set.hi).expect("qp");
        let mut k = 0;
        group.bench_function(BenchmarkId::new("clarabel", set.name), |b| {
            b.iter(|| {
                let p = &set.points[k];
                k = (k + 1) % n;
                black_box(qp.solve(&p.coeffs, &p.w, p.s).expect("qp").tau[0])
            })
        });
        let mut al = TorqueAllocator::new(&set.lo, &set.hi).expect("allocator");
        let mut k = 0;
        group.bench_function(BenchmarkId::new("active_set", set.name), |b| {
            b.iter(|| {
                let p = &set.points[k];
                k = (k + 1) % n;
                black_box(al.solve(&p.coeffs, &p.w, p.s).expect("allocator").tau[0])
            })
        });
        group.finish();
    }
}

criterion_group!(benches, allocation);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
