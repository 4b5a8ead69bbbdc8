//! Criterion benches of the per-tick kernels on the paper's dual arm along its line, at a
//! state from the middle of the first trial of the paper's law (`cargo bench -p common --bench
//! kernels`):
//!
//! - `path_dynamics`: equation (7) at one `s` (`Model::path_coeffs_at`: both arms' inverse
//!   kinematics and three inverse-dynamics evaluations);
//! - `constraint_rows`: the rows at one `s` (`Constraints::rows`: the coefficients plus the
//!   zonotope's facets);
//! - `torque_allocation_clarabel` / `torque_allocation_active_set`: the redundant torque QP for
//!   one required force, clarabel's interior point (`TorqueQp::solve`, the cross-check) and the active set (`TorqueAllocator::solve`, warm-started from the
//!   previous call on the same force, as at 1 kHz);
//! - `controller_tick_clarabel` / `controller_tick_active_set`: `TrialController::step` on one
//!   state sample (estimate, phase, rows, target, tracking feedback, torque) with each
//!   allocation (`Allocation::Clarabel` / the default `Allocation::ActiveSet`);
//! - `accel_bounds`: the `sddot` bounds of that point's rows at a speed (per step of a plan,
//!   per tick of the law);
//! - `trial_plan`: `TrialController::begin_plan` of the paper's law on the line, its rows
//!   cached (every trial after the first integrates its 6000 steps), the plans of a learning
//!   run in their order (each after its predecessor, as in a run);
//! - `plant_tick`: the plant's tick from that state (`PlantSim::apply`, `tick` with its RK4
//!   substeps, `sample`, `diagnostics`).
//!
//! The reference solve (rows on the grid and the solve apart) is in the `reference` bench.

use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::{Constraints, Rows, TorqueAllocator, TorqueQp};
use common::learning::{Learner, PaperLaw, Plan};
use common::messages::StateSample;
use common::model::PathCoeffs;
use common::path::PathPoint;
use common::sim::{Allocation, PlantSim, TrialController, plant_sim, run_trial, run_trial_end};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

/// The middle of trial 1 of the paper's line: the plant's state there, the sample it gives,
/// and the trial controller that has answered every sample before it.
struct Midway {
    plant: PlantSim,
    ctrl: TrialController,
    sample: StateSample,
    g: Vec<f64>,
    gd: Vec<f64>,
    s: f64,
}

fn setup(cfg: &Config, allocation: Allocation) -> Midway {
    let path = cfg.path("paper-line").expect("path");
    let law = PaperLaw::new(cfg.paper_params(Some("paper-line")), path.s0(), path.sf())
        .expect("paper law");
    let plan = Plan::Sequence(law.sequence().expect("sequence"));
    let fresh = || {
        let (plant, _) = plant_sim(cfg, "paper-line").expect("plant");
        let model = cfg.model("paper-line", false).expect("model");
        let mut ctrl = TrialController::new(model, path.clone()).expect("trial controller");
        ctrl.set_allocation(allocation).expect("allocation");
        (plant, ctrl)
    };
    let (mut plant, mut ctrl) = fresh();
    let mut ticks = 0u64;
    run_trial(&mut plant, &mut ctrl, &path, 1, &plan, 2000, |_, _| {
        ticks += 1
    })
    .expect("trial");
    // Again, stopping halfway: the plant is at the state of tick `ticks / 2`.
    let (mut plant, mut ctrl) = fresh();
    let mut s = 0.0;
    run_trial(
        &mut plant,
        &mut ctrl,
        &path,
        1,
        &plan,
        ticks / 2,
        |_, info| s = info.s,
    )
    .expect("half a trial");
    let sample = plant.sample().expect("sample");
    let (g, gd) = plant.state();
    let (g, gd) = (g.to_vec(), gd.to_vec());
    Midway {
        plant,
        ctrl,
        sample,
        g,
        gd,
        s,
    }
}

/// The plans of the trials of a learning run of the paper line (the paper's law, the
/// in-process runner, until the law converges or 30 trials).
fn learning_run_plans(cfg: &Config) -> Vec<Plan> {
    let path = cfg.path("paper-line").expect("path");
    let model = cfg.model("paper-line", false).expect("model");
    let mut learner = Learner::from_law(Box::new(
        PaperLaw::new(cfg.paper_params(Some("paper-line")), path.s0(), path.sf())
            .expect("paper law"),
    ));
    let (mut plant, _) = plant_sim(cfg, "paper-line").expect("plant");
    let mut ctrl = TrialController::new(model, path.clone()).expect("trial controller");
    let mut plans = Vec::new();
    for k in 1..=30 {
        let plan = learner.plan().expect("plan");
        let (outcome, end) =
            run_trial_end(&mut plant, &mut ctrl, &path, k, &plan, 2000, |_, _| {}).expect("trial");
        plans.push(plan);
        if outcome.learnable(end) {
            learner.update(&outcome);
        }
        if learner.converged() {
            break;
        }
    }
    plans
}

fn kernels(c: &mut Criterion) {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("built-in config");
    let Midway {
        mut plant,
        mut ctrl,
        sample,
        g,
        gd,
        s,
    } = setup(&cfg, Allocation::ActiveSet);
    let mut ctrl_clarabel = setup(&cfg, Allocation::Clarabel);
    let model = cfg.model("paper-line", false).expect("model");
    let path = cfg.path("paper-line").expect("path");
    let mut group = c.benchmark_group("kernels");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));

    let mut point = PathPoint::zeros(path.dim());
    path.eval(s, &mut point);
    let mut coeffs = PathCoeffs::zeros(model.n(), model.m());
    group.bench_function("path_dynamics", |b| {
        b.iter(|| {
            model
                .path_coeffs_at(black_box(&point), s, &mut coeffs)
                .expect("coefficients");
            black_box(coeffs.c[0])
        })
    });

    let mut cons = Constraints::new(model.clone(), path.clone()).expect("constraints");
    let mut rows = Rows::default();
    group.bench_function("constraint_rows", |b| {
        b.iter(|| {
            cons.rows(black_box(s), &mut rows).expect("rows");
            black_box(rows.count)
        })
    });

    let (lo, hi) = cons.box_limits();
    let mut qp = TorqueQp::new(lo, hi).expect("torque QP");
    let mut alloc = TorqueAllocator::new(lo, hi).expect("torque allocator");
    cons.rows(s, &mut rows).expect("rows");
    // The bang-bang case: the largest sddot at the MVC's speed there (on a zonotope facet).
    let x = rows.velocity_range().x_hi.min(1e4) * 0.95;
    let u = rows.accel_bounds(x).hi;
    // Per step of a trial's nominal plan and per tick of the law: the sddot bounds of one
    // point's rows at `x`.
    group.bench_function("accel_bounds", |b| {
        b.iter(|| black_box(rows.accel_bounds(black_box(x)).hi))
    });
    let w = cons.required_force(u, x);
    let at = *cons.coeffs();
    group.bench_function("torque_allocation_clarabel", |b| {
        b.iter(|| black_box(qp.solve(&at, black_box(&w), s).expect("QP").tau[0]))
    });
    group.bench_function("torque_allocation_active_set", |b| {
        b.iter(|| black_box(alloc.solve(&at, black_box(&w), s).expect("allocator").tau[0]))
    });

    let sample_c = ctrl_clarabel.sample;
    group.bench_function("controller_tick_clarabel", |b| {
        b.iter(|| {
            black_box(
                ctrl_clarabel
                    .ctrl
                    .step(black_box(&sample_c))
                    .expect("step")
                    .0
                    .tau[0],
            )
        })
    });
    group.bench_function("controller_tick_active_set", |b| {
        b.iter(|| black_box(ctrl.step(black_box(&sample)).expect("step").0.tau[0]))
    });

    // A trial's nominal plan (its 6000 steps) once its rows are cached: every trial's after
    // the first. The plans of a learning run of the paper line (the paper's law, in process),
    // in their order: each follows its predecessor (the last the first), as in a run.
    let plans = learning_run_plans(&cfg);
    let mut planner = TrialController::new(model.clone(), path.clone()).expect("trial controller");
    planner.begin_plan(1, &plans[plans.len() - 1]);
    let mut turn = 0;
    group.bench_function("trial_plan", |b| {
        b.iter(|| {
            turn = (turn + 1) % plans.len();
            planner.begin_plan(2, black_box(&plans[turn]));
            black_box(planner.nominal(path.s0()))
        })
    });

    let (cmd, _) = ctrl.step(&sample).expect("step");
    group.bench_function("plant_tick", |b| {
        b.iter(|| {
            plant.set_state(&g, &gd);
            plant.apply(black_box(&cmd)).expect("apply");
            plant.tick().expect("tick");
            let s = plant.sample().expect("sample");
            let d = plant.diagnostics().expect("diagnostics");
            black_box((s.q[0], d.path_deviation))
        })
    });
    group.finish();
}

criterion_group!(benches, kernels);
criterion_main!(benches);
