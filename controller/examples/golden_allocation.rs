//! How much the torque allocation changes the golden trials (`cargo run --release -p controller
//! --no-default-features --example golden_allocation [-- --bless]`).
//!
//! The golden test (`tests/tests/golden.rs`) runs `launch --mode lockstep` through the real
//! processes, which needs the whole workspace (rerun included). A lockstep run reproduces
//! [`run_in_process`] bit for bit (`tests/tests/lockstep.rs` checks it), so this runs the four
//! golden cases in process, once with each torque allocation ([`Allocation::Clarabel`], the
//! solver the files were blessed with, and [`Allocation::ActiveSet`], the controller's
//! default), and prints, per case: whether each run is bit-identical to `tests/golden/`, and
//! the largest differences between the two runs (trial time, final error, switch points,
//! `sdot` at the switch, contacts). Then, to separate the allocation from what the trials make
//! of it, the active-set run once more with a clarabel controller beside it answering the very
//! same state samples (same estimate, phase and required force): the largest torque difference
//! per tick is the allocation's own change, everything beyond it in the outcomes is the closed
//! loop amplifying it (the circle's contacts with the MVC are thresholds). Each run's wall
//! time is printed beside its robot time (a number for reports, machine- and load-dependent).
//! `--bless` writes the active-set run into the golden files
//! in the golden test's own format (what `TOL_BLESS=1` would write after a lockstep run).

use anyhow::{Context, Result};
use common::config::{Config, DEFAULT_CONFIG, ExperimentArgs, Mode, RunArgs};
use common::learning::LearnerKind;
use common::learning::{GoldenTrial, History, TrialEnd, TrialRecord};
use common::sim::Allocation;
use common::sim::plant_sim;
use controller::experiment::{Experiment, Flow, Identification, TrialRun, learn, run_in_process};
use std::path::PathBuf;

fn experiment(scenario: &str, learner: LearnerKind) -> Result<Experiment> {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml")?;
    Experiment::new(
        cfg,
        &ExperimentArgs {
            scenario: Some(scenario.to_string()),
            mode: Some(Mode::Lockstep),
            ..ExperimentArgs::default()
        },
        &RunArgs {
            learner: Some(learner),
            ..RunArgs::default()
        },
    )
}

/// The trials of one in-process learning run, and its wall time (the run alone, not the
/// experiment's reference solve).
fn run(
    scenario: &str,
    learner: LearnerKind,
    allocation: Allocation,
) -> Result<(Vec<GoldenTrial>, f64)> {
    let mut exp = experiment(scenario, learner)?;
    exp.allocation = allocation;
    let start = std::time::Instant::now();
    let records = run_in_process(&exp)?;
    let wall = start.elapsed().as_secs_f64();
    Ok((
        records
            .into_iter()
            .map(|r| GoldenTrial::from(r.outcome))
            .collect(),
        wall,
    ))
}

/// The learning run of the active set, with a clarabel controller answering each sample too:
/// the largest `|tau_active - tau_clarabel|` (N m) over all ticks and actuators where clarabel
/// solved, the ticks, and the ticks where clarabel failed (its controller then holds the last
/// torque, so the difference there is clarabel's failure, not the allocation).
fn torque_change(scenario: &str, learner: LearnerKind) -> Result<(f64, u64, u64)> {
    let exp = experiment(scenario, learner)?;
    let (mut plant, path) = plant_sim(&exp.cfg, &exp.scenario)?;
    let mut active = exp.trial_controller()?;
    let mut clarabel = exp.trial_controller()?;
    clarabel.set_allocation(Allocation::Clarabel)?;
    let mut lrn = exp.new_learner()?;
    let mut history = History::default();
    let (mut worst, mut ticks, mut failed): (f64, u64, u64) = (0.0, 0, 0);
    learn(
        &mut lrn,
        &mut history,
        Identification {
            identifier: None,
            path: &exp.path,
        },
        exp.trials,
        false,
        exp.profile.time,
        |trial, plan, _| {
            plant.reset_on_path(&path, path.s0(), trial)?;
            active.begin_plan(trial, plan);
            clarabel.begin_plan(trial, plan);
            for _ in 0..exp.max_ticks {
                let sample = plant.sample()?;
                let dev = plant.diagnostics()?.path_deviation;
                active.observe_deviation(dev);
                clarabel.observe_deviation(dev);
                let (cmd, info) = active.step(&sample)?;
                let before = clarabel.outcome().solver_failures;
                let (other, _) = clarabel.step(&sample)?;
                ticks += 1;
                if clarabel.outcome().solver_failures > before {
                    failed += 1;
                    continue_plant(&mut plant, &cmd, info.done)?;
                    if info.done {
                        break;
                    }
                    continue;
                }
                for (a, c) in cmd.torques()?.iter().zip(other.torques()?) {
                    worst = worst.max((a - c).abs());
                }
                continue_plant(&mut plant, &cmd, info.done)?;
                if info.done {
                    break;
                }
            }
            let outcome = active.outcome();
            let end = if outcome.aborted {
                TrialEnd::Timeout
            } else {
                TrialEnd::Stopped
            };
            Ok(Some(TrialRun::new(TrialRecord::new(outcome, end), &active)))
        },
        |_, _, _| Ok(Flow::Continue),
    )?;
    Ok((worst, ticks, failed))
}

/// The plant's side of a tick (nothing once the trial is done).
fn continue_plant(
    plant: &mut common::sim::PlantSim,
    cmd: &common::messages::TorqueCommand,
    done: bool,
) -> Result<()> {
    if !done {
        plant.apply(cmd)?;
        plant.tick()?;
    }
    Ok(())
}

/// Largest absolute difference of each field over the trials both runs have.
fn differences(a: &[GoldenTrial], b: &[GoldenTrial]) -> String {
    let mut time: f64 = 0.0;
    let mut delta: f64 = 0.0;
    let mut switch: f64 = 0.0;
    let mut sdot: f64 = 0.0;
    let mut contact: f64 = 0.0;
    let mut shape = 0;
    for (x, y) in a.iter().zip(b) {
        time = time.max((x.time_s - y.time_s).abs());
        delta = delta.max((x.delta - y.delta).abs());
        sdot = sdot.max((x.sdot_at_switch - y.sdot_at_switch).abs());
        if x.switch_points.len() == y.switch_points.len() && x.contacts.len() == y.contacts.len() {
            for (p, q) in x.switch_points.iter().zip(&y.switch_points) {
                switch = switch.max((p - q).abs());
            }
            for (p, q) in x.contacts.iter().zip(&y.contacts) {
                contact = contact.max((p - q).abs());
            }
        } else {
            shape += 1;
        }
    }
    format!(
        "trials {} vs {}; max |diff|: time_s {time:.3e} s, delta {delta:.3e}, switch points \
         {switch:.3e}, sdot_at_switch {sdot:.3e}, contacts {contact:.3e}; trials with a \
         different number of switches or contacts: {shape}",
        a.len(),
        b.len()
    )
}

fn main() -> Result<()> {
    let bless = std::env::args().any(|a| a == "--bless");
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/golden");
    for (scenario, learner, name) in [
        ("paper-line", LearnerKind::Paper, "paper"),
        ("paper-circle", LearnerKind::Paper, "paper"),
        ("paper-line", LearnerKind::Seeded, "seeded"),
        ("paper-circle", LearnerKind::Seeded, "seeded"),
    ] {
        let file = dir.join(format!("{scenario}-{name}.json"));
        let text = std::fs::read_to_string(&file).with_context(|| format!("{}", file.display()))?;
        let golden: Vec<GoldenTrial> = serde_json::from_str(&text)?;
        let (clarabel, wall_c) = run(scenario, learner, Allocation::Clarabel)?;
        let (active, wall_a) = run(scenario, learner, Allocation::ActiveSet)?;
        let robot: f64 = active.iter().map(|t| t.time_s).sum();
        println!("{scenario}-{name}:");
        println!(
            "  in-process wall time: clarabel {wall_c:.3} s, active set {wall_a:.3} s \
             ({robot:.3} s of robot time: {:.0}x and {:.0}x faster than real time)",
            robot / wall_c,
            robot / wall_a
        );
        println!(
            "  clarabel   == golden file: {}",
            GoldenTrial::same_run(&clarabel, &golden)
        );
        println!(
            "  active set == golden file: {}",
            GoldenTrial::same_run(&active, &golden)
        );
        println!(
            "  active set vs clarabel: {}",
            differences(&active, &clarabel)
        );
        for (label, a, b) in [("active set", &active, &clarabel)] {
            for (x, y) in a.iter().zip(b.iter()) {
                if !x.same_bits(y)
                    && (x.contacts.len() != y.contacts.len() || (x.time_s - y.time_s).abs() > 1e-6)
                {
                    println!(
                        "    trial {}: {label} time {:.6} s, contacts {:?}; clarabel time {:.6} s, contacts {:?}",
                        x.trial, x.time_s, x.contacts, y.time_s, y.contacts
                    );
                }
            }
        }
        println!(
            "  learned (last trial): active set {:.12} s, clarabel {:.12} s",
            active.last().map_or(f64::NAN, |t| t.time_s),
            clarabel.last().map_or(f64::NAN, |t| t.time_s)
        );
        let (dtau, ticks, failed) = torque_change(scenario, learner)?;
        println!(
            "  same samples, both allocations: max |tau_active - tau_clarabel| = {dtau:.3e} N m \
             over the {} of {ticks} ticks clarabel solved ({failed} failed: the clarabel \
             controller holds its last torque there)",
            ticks - failed
        );
        if bless && !GoldenTrial::same_run(&active, &golden) {
            std::fs::write(&file, serde_json::to_string_pretty(&active)? + "\n")?;
            println!("  wrote {} trials to {}", active.len(), file.display());
        }
    }
    Ok(())
}
