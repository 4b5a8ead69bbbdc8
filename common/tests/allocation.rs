//! The 1 kHz path allocates nothing after construction: path evaluation, path dynamics,
//! constraint rows, sddot bounds, MVC, the trial controller's step and the plant's tick. A
//! counting global allocator (per thread) checks it.
//!
//! One exception, outside our code: clarabel 0.11's `solve` allocates exactly one small block
//! per call (its timers reset the "solve" timer, dropping the nested sub-timer maps, which
//! the next solve re-creates). Clarabel's torque QP therefore costs one allocation per solve;
//! the tests measure it separately and require exactly that many. The active-set allocator
//! that solves the same QP (`TorqueAllocator`, the trial controller's default) allocates
//! nothing at all, so a dual-arm tick allocates nothing either.

use common::runtime::{CountingAlloc, thread_allocations};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

fn allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = thread_allocations();
    let r = f();
    (r, thread_allocations() - before)
}

use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::{Constraints, Rows, TorqueAllocator, TorqueQp};
use common::learning::{Plan, Sequence};
use common::model::PathCoeffs;
use common::path::PathPoint;
use common::sim::{Allocation, PlantConfig, PlantSim, TrialController};

#[test]
fn core_evaluation_does_not_allocate() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    for scenario in ["paper-circle", "arm3-joint"] {
        let model = cfg.model(scenario, false).expect("model");
        let path = cfg.path(scenario).expect("path");
        let mut cons = Constraints::new(model.clone(), path.clone()).expect("constraints");
        let mut rows = Rows::default();
        let mut point = PathPoint::zeros(path.dim());
        let mut coeffs = PathCoeffs::zeros(model.n(), model.m());
        let (lo, hi) = (model.tau_min().to_vec(), model.tau_max().to_vec());
        let mut qp = TorqueQp::new(&lo, &hi).ok();
        // Warm up once (first solves may size internal buffers lazily).
        cons.rows(0.3, &mut rows).expect("rows");
        if let (Some(q), false) = (qp.as_mut(), cons.is_square()) {
            let w = cons.required_force(0.0, 1.0);
            q.solve(cons.coeffs(), &w, 0.3).expect("qp");
        }
        let mut in_qp = 0;
        let (_, n) = allocations(|| {
            for i in 0..200 {
                let s = i as f64 / 200.0;
                path.eval(s, &mut point);
                model
                    .path_coeffs_at(&point, s, &mut coeffs)
                    .expect("coeffs");
                cons.rows(s, &mut rows).expect("rows");
                let b = rows.accel_bounds(4.0);
                let _ = rows.velocity_range().mvc();
                let w = cons.required_force(0.5 * (b.lo + b.hi), 4.0);
                if let (Some(q), false) = (qp.as_mut(), cons.is_square()) {
                    let (_, k) = allocations(|| q.solve(cons.coeffs(), &w, s).expect("qp"));
                    in_qp += k;
                } else {
                    let mut tau = [0.0; 8];
                    cons.square_torque(&w, s, &mut tau).expect("torque");
                }
            }
        });
        println!(
            "{scenario}: {n} allocations over 200 evaluations of rows, bounds, MVC and torque, {in_qp} of them in clarabel's solve"
        );
        assert_eq!(
            n - in_qp,
            0,
            "{scenario}: our per-tick evaluation allocated {} times",
            n - in_qp
        );
        if !cons.is_square() {
            assert_eq!(
                in_qp, 200,
                "{scenario}: clarabel's solve allocated {in_qp} times in 200 solves (expected exactly 1 each)"
            );
        }
    }
}

#[test]
fn torque_allocator_does_not_allocate() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    for scenario in ["paper-line", "paper-circle"] {
        let model = cfg.model(scenario, false).expect("model");
        let path = cfg.path(scenario).expect("path");
        let (s0, sf) = (path.s0(), path.sf());
        let mut cons = Constraints::new(model, path).expect("constraints");
        let mut rows = Rows::default();
        let (lo, hi) = cons.box_limits();
        let (lo, hi) = (lo.to_vec(), hi.to_vec());
        // Construction may allocate (reported, not asserted); the solves may not.
        let (al, at_new) = allocations(|| TorqueAllocator::new(&lo, &hi).expect("allocator"));
        let mut al = al;
        let mut solves = 0;
        let mut iterations = 0;
        let mut in_solve = 0;
        for i in 0..400 {
            let s = s0 + (sf - s0) * (i as f64 + 0.5) / 400.0;
            cons.rows(s, &mut rows).expect("rows");
            let xh = rows.velocity_range().x_hi.min(100.0);
            // Bang-bang at both bounds, inside, above the MVC (contact), and from a cold start.
            let x = if i % 4 == 3 { 1.5 * xh + 0.1 } else { 0.5 * xh };
            let b = rows.accel_bounds(x);
            let u = match i % 4 {
                0 => b.hi,
                1 => b.lo,
                _ => 0.5 * (b.lo + b.hi),
            };
            let w = cons.required_force(u, x);
            if i % 10 == 0 {
                al.reset();
            }
            let (r, k) = allocations(|| al.solve(cons.coeffs(), &w, s));
            r.expect("allocator");
            in_solve += k;
            solves += 1;
            iterations += al.last_iterations();
        }
        println!(
            "{scenario}: TorqueAllocator: {at_new} allocations in new, {in_solve} in {solves} solves ({iterations} active-set iterations)"
        );
        assert_eq!(
            in_solve, 0,
            "{scenario}: TorqueAllocator::solve allocated {in_solve} times in {solves} solves"
        );
    }
}

#[test]
fn controller_step_and_plant_tick_do_not_allocate() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    for (scenario, allocation, qp_per_tick) in [
        ("paper-line", Allocation::ActiveSet, 0),
        ("paper-line", Allocation::Clarabel, 1),
        ("arm3-joint", Allocation::ActiveSet, 0),
    ] {
        let model = cfg.model(scenario, false).expect("model");
        let path = cfg.path(scenario).expect("path");
        let mut plant = PlantSim::new(
            model.clone(),
            path.clone(),
            PlantConfig {
                rate_hz: 1000.0,
                substeps: 10,
            },
        );
        let mut ctrl = TrialController::new(model, path.clone()).expect("controller");
        ctrl.set_allocation(allocation).expect("allocation");
        plant.reset_on_path(&path, 0.0, 1).expect("reset");
        ctrl.begin_plan(
            1,
            &Plan::Sequence(Sequence::single(0.3, 0.6).expect("sequence")),
        );
        for _ in 0..5 {
            let sample = plant.sample().expect("sample");
            let (cmd, _) = ctrl.step(&sample).expect("step");
            plant.apply(&cmd).expect("apply");
            plant.tick().expect("tick");
        }
        let (ticks, n) = allocations(|| {
            let mut ticks = 0;
            for _ in 0..150 {
                let sample = plant.sample().expect("sample");
                let diag = plant.diagnostics().expect("diagnostics");
                ctrl.observe_deviation(diag.path_deviation);
                let (cmd, info) = ctrl.step(&sample).expect("step");
                ticks += 1;
                if info.done {
                    break;
                }
                plant.apply(&cmd).expect("apply");
                plant.tick().expect("tick");
            }
            ticks
        });
        println!(
            "{scenario} ({allocation:?}): {ticks} ticks of controller step + plant sample/diagnostics/tick: {n} allocations"
        );
        // With clarabel the dual arm's torque QP costs its one allocation per solve (module
        // docs); with the active set, and on the serial arm (no QP), nothing at all.
        assert_eq!(
            n,
            qp_per_tick * ticks,
            "{scenario} ({allocation:?}): {n} allocations in {ticks} ticks"
        );
    }
}
