//! Per-trial tables of both learning laws on the paper's line and circle (in-process runner),
//! the seeded learner against a mismatched plant, and both on the noisy plants. Each run stops
//! where a user's run stops (the learner's stop rule, or its trial budget).
//! `cargo run --release -p common --example learning_tables [-- FILTER]`: only the cases whose
//! `scenario/learner` name contains FILTER.
//!
//! Each headline gives the wall time of a run's trials against their robot time: a single run,
//! whose first trial computes the controller's plan rows as its plan reaches them (as the
//! processes do). For the paper's law also a sweep's run: the rows computed once per model and
//! path beforehand (`TrialController::prefill_plan_rows`), the same trials (checked). The
//! seeded learner's plans are ready profiles and need no plan rows; its first is the
//! reference optimum solved for the gaps before the clock starts (`remember_reference`, as the
//! controller process hands it the one it solves at its start).
use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::Constraints;
use common::learning::{
    Learner, PaperLaw, SeededLearner, TableRow, TrialEnd, TrialRecord, format_table,
};
use common::reference::{GridRows, Profile, Reachability};
use common::sim::{TrialController, run_trial_end};

/// The trials of one run.
struct Run {
    records: Vec<TrialRecord>,
    rows: Vec<TableRow>,
    wall: f64,
    converged: bool,
}

fn run(cfg: &Config, scenario: &str, seeded: bool) -> Result<(), Box<dyn std::error::Error>> {
    let trials = cfg.trials(scenario);
    let model = cfg.model(scenario, false)?;
    let plant_model = cfg.model(scenario, true)?;
    let path = cfg.path(scenario)?;
    let opt = |m: &common::model::Model| -> Result<Profile, Box<dyn std::error::Error>> {
        let mut c = Constraints::new(m.clone(), path.clone())?;
        Ok(Reachability::new(GridRows::new(&mut c, cfg.reference.grid)?).solve()?)
    };
    // The plant's own optimum: its model's (the mismatch applied) plus the command delay,
    // during which it holds the robot at rest.
    let delay = cfg
        .scenario(scenario)?
        .plant_noise
        .delay_s(cfg.loop_.rate_hz);
    let reference = opt(&model)?;
    let (model_opt, plant_opt) = (reference.time, opt(&plant_model)?.time + delay);
    let new_ctrl = || -> Result<TrialController, Box<dyn std::error::Error>> {
        let mut ctrl = TrialController::new(model.clone(), path.clone())?;
        ctrl.set_tick(1.0 / cfg.loop_.rate_hz);
        ctrl.set_command_delay(cfg.scenario(scenario)?.command_delay_ticks);
        ctrl.set_state_filter(cfg.scenario(scenario)?.state_filter);
        Ok(ctrl)
    };
    let beta = cfg.paper_params(Some(scenario)).beta;
    let new_learner = || -> Result<Learner, Box<dyn std::error::Error>> {
        Ok(if seeded {
            let mut learner = SeededLearner::new(
                Constraints::new(model.clone(), path.clone())?,
                cfg.reference.grid,
                beta,
                cfg.learning.contact_backoff,
            )?;
            // As the controller process: the first plan is the reference optimum solved for
            // the gaps above, not solved again.
            learner.remember_reference(&reference)?;
            Learner::from_law(Box::new(learner))
        } else {
            Learner::from_law(Box::new(PaperLaw::new(
                cfg.paper_params(Some(scenario)),
                path.s0(),
                path.sf(),
            )?))
        })
    };
    let max_ticks = (cfg.loop_.max_trial_s * cfg.loop_.rate_hz).ceil() as u64;
    // The trials of one run on a fresh plant: their records, table rows and wall time.
    let run_trials = |mut ctrl: TrialController,
                      mut learner: Learner|
     -> Result<Run, Box<dyn std::error::Error>> {
        let (mut plant, _) = common::sim::plant_sim(cfg, scenario)?;
        let mut rows = Vec::new();
        let mut records = Vec::new();
        let started = std::time::Instant::now();
        for k in 1..=trials {
            let plan = learner.plan()?;
            let (o, end) =
                run_trial_end(&mut plant, &mut ctrl, &path, k, &plan, max_ticks, |_, _| {})?;
            let record = TrialRecord::new(o, end).with_gap(model_opt);
            let mut row = learner.table_row(&record.outcome);
            row.gap_percent = record.gap_percent;
            rows.push(row);
            if record.learnable() {
                learner.update(&record.outcome);
            }
            records.push(record);
            if learner.converged() {
                break;
            }
        }
        let wall = started.elapsed().as_secs_f64();
        Ok(Run {
            records,
            rows,
            wall,
            converged: learner.converged(),
        })
    };
    // A single run, as the processes: its first trial computes the plan rows its plan reaches.
    let Run {
        records,
        rows,
        wall,
        converged,
    } = run_trials(new_ctrl()?, new_learner()?)?;
    let robot: f64 = records.iter().map(|r| r.outcome.time_s).sum();
    // The paper's law in a sweep: the plan rows computed once beforehand, the same trials.
    let sweep = if seeded {
        String::new()
    } else {
        let mut ctrl = new_ctrl()?;
        let t = std::time::Instant::now();
        ctrl.prefill_plan_rows();
        let fill = t.elapsed().as_secs_f64();
        let again = run_trials(ctrl, new_learner()?)?;
        let wall = again.wall;
        if again.records != records {
            return Err(format!("{scenario}: the prefilled controller's trials differ").into());
        }
        format!(
            "; in a sweep, the plan rows computed once before ({:.1} ms): {wall:.3} s, {:.0}x",
            fill * 1e3,
            robot / wall.max(1e-9)
        )
    };
    println!(
        "== {scenario}, {} law ({wall:.3} s of wall time for {robot:.2} s of robot time: {:.0}x{sweep})",
        if seeded { "seeded" } else { "paper's" },
        robot / wall.max(1e-9)
    );
    print!("{}", format_table(&rows));
    let learned = records.iter().rev().find(|t| {
        !t.contact
            && !t.outcome.aborted
            && t.end == TrialEnd::Stopped
            && t.outcome.delta.abs() < beta
    });
    match learned {
        Some(t) => println!(
            "stop after {} trials, converged {}: learned trial {} t {:.5} s: {:+.3} % above the model's optimum {model_opt:.5} s, {:+.3} % above the plant's own {plant_opt:.5} s\n",
            records.len(),
            converged,
            t.outcome.trial,
            t.outcome.time_s,
            100.0 * (t.outcome.time_s / model_opt - 1.0),
            100.0 * (t.outcome.time_s / plant_opt - 1.0),
        ),
        None => println!(
            "stop after {} trials, converged {}: no trial within beta without contact (optimum {model_opt:.5} s, plant's {plant_opt:.5} s)\n",
            records.len(),
            converged
        ),
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml")?;
    let filter = std::env::args().nth(1).unwrap_or_default();
    let cases = [
        ("paper-line", false),
        ("paper-circle", false),
        ("paper-line", true),
        ("paper-circle", true),
        ("paper-line-mismatch", true),
        ("paper-line-noisy", false),
        ("paper-line-noisy", true),
        ("paper-circle-noisy", false),
        ("paper-circle-noisy", true),
    ];
    for (scenario, seeded) in cases {
        let name = format!("{scenario}/{}", if seeded { "seeded" } else { "paper" });
        if !name.contains(&filter) || !cfg.scenarios.contains_key(scenario) {
            continue;
        }
        run(&cfg, scenario, seeded)?;
    }
    Ok(())
}
