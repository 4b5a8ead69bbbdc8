//! Benchmarks of the reference optimum (`cargo bench -p common --bench reference`).
//!
//! - `reachability/{line,circle}/N`: `Reachability::solve_into` (allocation-free kernel: backward
//!   controllable sets and forward greedy pass) on prebuilt `GridRows`, dual arm of the paper,
//!   N = 250, 1000, 4000 intervals.
//! - `socp/{line,circle}/N`: `solve_socp` (clarabel) on the same prebuilt rows.
//! - `grid_rows/{line,circle}/1000`: building the rows (`GridRows::new`, N = 1000).
//! - `rows_and_solve/{line,circle}/1000`: both, from the model and the path.
//! - `copp_shared/...`: our reachability against the `copp` crate's TOPP2-RA on the shared problem
//!   of `tests/copp_agreement.rs` (3-link serial arm, joint-space spline, N = 1000, rest to rest,
//!   same dynamics, limits, grid and discretization): the solve alone, and setup plus solve.
//!
//! Before the criterion groups, a plain timing loop (20 repetitions each, median) prints both
//! optimal times of the shared problem, their relative difference and the time ratio copp / ours,
//! so the ratio is read directly and not only from criterion's reports.

use common::constraints::Constraints;
use common::model::DualArm;
use common::model::Model;
use common::path::Path;
use common::reference::solve_socp;
use common::reference::{GridRows, Reachability};
use criterion::{BenchmarkId, Criterion, SamplingMode, criterion_group};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// The shared problem (arm, path, copp setup), one definition for the test and the bench.
#[path = "../tests/copp_agreement.rs"]
#[allow(dead_code)]
mod shared;

const GRIDS: [usize; 3] = [250, 1000, 4000];

fn paper_paths() -> [(&'static str, Path); 2] {
    [
        ("line", Path::paper_line()),
        ("circle", Path::paper_circle()),
    ]
}

fn paper_constraints(path: Path) -> Constraints {
    Constraints::new(Model::dual_arm(DualArm::paper()), path).expect("paper constraints")
}

fn reachability(c: &mut Criterion) {
    let mut group = c.benchmark_group("reachability");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for (name, path) in paper_paths() {
        let mut cons = paper_constraints(path);
        for n in GRIDS {
            let mut solver = Reachability::new(GridRows::new(&mut cons, n).expect("grid rows"));
            let mut x = vec![0.0; n + 1];
            let mut u = vec![0.0; n];
            group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| {
                    solver.solve_into(&mut x, &mut u).expect("reachability");
                    black_box(x[n / 2])
                })
            });
        }
    }
    group.finish();
}

fn socp(c: &mut Criterion) {
    let mut group = c.benchmark_group("socp");
    // Flat sampling (every sample the same iteration count): with seconds per solve, linear
    // sampling would need 55 solves for 10 samples.
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(500));
    for (name, path) in paper_paths() {
        let mut cons = paper_constraints(path);
        for n in GRIDS {
            let grid = GridRows::new(&mut cons, n).expect("grid rows");
            // 10 samples; at N = 4000 one solve takes seconds, so criterion extends the
            // measurement to fit 10 solves (it warns that the target time is too short).
            group.measurement_time(Duration::from_secs(if n >= 4000 { 5 } else { 3 }));
            group.bench_with_input(BenchmarkId::new(name, n), &grid, |b, grid| {
                b.iter(|| black_box(solve_socp(grid).expect("socp").0.time))
            });
        }
    }
    group.finish();
}

fn grid_rows(c: &mut Criterion) {
    let mut group = c.benchmark_group("grid_rows");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for (name, path) in paper_paths() {
        let mut cons = paper_constraints(path);
        group.bench_function(BenchmarkId::new(name, 1000), |b| {
            b.iter(|| black_box(GridRows::new(&mut cons, 1000).expect("grid rows").mvc[500]))
        });
    }
    group.finish();
}

/// The figure for the reference: the rows and the solve together, from the model and
/// the path (`GridRows::new` then `Reachability::solve_into`, N = 1000).
fn rows_and_solve(c: &mut Criterion) {
    let mut group = c.benchmark_group("rows_and_solve");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for (name, path) in paper_paths() {
        let mut cons = paper_constraints(path);
        let n = 1000;
        let mut x = vec![0.0; n + 1];
        let mut u = vec![0.0; n];
        group.bench_function(BenchmarkId::new(name, n), |b| {
            b.iter(|| {
                let mut solver = Reachability::new(GridRows::new(&mut cons, n).expect("grid rows"));
                solver.solve_into(&mut x, &mut u).expect("reachability");
                black_box(x[n / 2])
            })
        });
    }
    group.finish();
}

fn copp_shared(c: &mut Criterion) {
    let n = shared::SHARED_N;
    let grid = shared::our_grid(n);
    let s = grid.s.clone();
    let robot = shared::copp_robot(&s).expect("copp robot");
    let options = shared::copp_options();
    let mut solver = Reachability::new(grid);
    let mut x = vec![0.0; n + 1];
    let mut u = vec![0.0; n];

    let mut group = c.benchmark_group("copp_shared");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    group.bench_function(BenchmarkId::new("ours_solve", n), |b| {
        b.iter(|| {
            solver.solve_into(&mut x, &mut u).expect("reachability");
            black_box(x[n / 2])
        })
    });
    group.bench_function(BenchmarkId::new("copp_solve", n), |b| {
        b.iter(|| black_box(shared::copp_solve(&robot, &options).expect("copp")[n / 2]))
    });
    group.bench_function(BenchmarkId::new("ours_setup_and_solve", n), |b| {
        b.iter(|| black_box(ours_setup_and_solve(n)))
    });
    group.bench_function(BenchmarkId::new("copp_setup_and_solve", n), |b| {
        b.iter(|| {
            let robot = shared::copp_robot(&s).expect("copp robot");
            black_box(shared::copp_solve(&robot, &options).expect("copp")[n / 2])
        })
    });
    group.finish();
}

/// What `copp_setup_and_solve` does on our side: rows from the model and path, then the
/// solve into freshly allocated `x`, `u` (copp allocates its output too); no profile building.
fn ours_setup_and_solve(n: usize) -> f64 {
    let mut solver = Reachability::new(shared::our_grid(n));
    let mut x = vec![0.0; n + 1];
    let mut u = vec![0.0; n];
    solver.solve_into(&mut x, &mut u).expect("reachability");
    x[n / 2]
}

/// Median wall time of `reps` calls of `f`, after two warm-up calls.
fn median_time(reps: usize, mut f: impl FnMut()) -> Duration {
    f();
    f();
    let mut t: Vec<Duration> = (0..reps)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed()
        })
        .collect();
    t.sort();
    t[reps / 2]
}

/// Both optimal times of the shared problem and the median time ratio copp / ours, printed
/// outside any timed region.
fn report_shared() {
    const REPS: usize = 20;
    let n = shared::SHARED_N;
    let r = shared::agreement(n);
    let rel = (r.copp - r.ours).abs() / r.ours;
    eprintln!("== shared problem: 3-link serial arm, joint-space spline, N = {n}, rest to rest ==");
    eprintln!(
        "optimal time: ours {:.9} s, copp TOPP2-RA {:.9} s, difference {:.2e} s (relative {rel:.2e}); \
         largest profile difference {:.2e} of max sdot^2",
        r.ours,
        r.copp,
        r.copp - r.ours,
        r.profile_rel_diff
    );

    let grid = shared::our_grid(n);
    let s = grid.s.clone();
    let robot = shared::copp_robot(&s).expect("copp robot");
    let options = shared::copp_options();
    let mut solver = Reachability::new(grid);
    let mut x = vec![0.0; n + 1];
    let mut u = vec![0.0; n];
    let ours = median_time(REPS, || {
        solver.solve_into(&mut x, &mut u).expect("reachability");
        black_box(x[n / 2]);
    });
    let ours_profile = median_time(REPS, || {
        black_box(solver.solve().expect("reachability").time);
    });
    let copp = median_time(REPS, || {
        black_box(shared::copp_solve(&robot, &options).expect("copp")[n / 2]);
    });
    let ours_full = median_time(REPS, || {
        black_box(ours_setup_and_solve(n));
    });
    let copp_full = median_time(REPS, || {
        let robot = shared::copp_robot(&s).expect("copp robot");
        black_box(shared::copp_solve(&robot, &options).expect("copp")[n / 2]);
    });
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    eprintln!("median of {REPS} (solve on prebuilt rows):");
    eprintln!("  ours solve_into        {:9.1} us", us(ours));
    eprintln!("  ours solve (+profile)  {:9.1} us", us(ours_profile));
    eprintln!("  copp topp2_ra          {:9.1} us", us(copp));
    eprintln!(
        "  ratio copp / ours: {:.2} (vs solve_into), {:.2} (vs solve with profile)",
        copp.as_secs_f64() / ours.as_secs_f64(),
        copp.as_secs_f64() / ours_profile.as_secs_f64()
    );
    eprintln!("median of {REPS} (setup from the model and path, then solve):");
    eprintln!(
        "  ours GridRows::new + solve_into                   {:9.1} us",
        us(ours_full)
    );
    eprintln!(
        "  copp Robot + with_q + with_axial_torque + solve   {:9.1} us",
        us(copp_full)
    );
    eprintln!(
        "  ratio copp / ours: {:.2}",
        copp_full.as_secs_f64() / ours_full.as_secs_f64()
    );
}

criterion_group!(
    benches,
    copp_shared,
    reachability,
    grid_rows,
    rows_and_solve,
    socp
);

fn main() {
    let start = Instant::now();
    report_shared();
    benches();
    Criterion::default().configure_from_args().final_summary();
    eprintln!("bench run: {:.1} s", start.elapsed().as_secs_f64());
}
