//! Per-trial tables of both learning laws on the paper's line and circle (in-process runner),
//! and the seeded learner against a mismatched plant. `cargo run --release -p common --example
//! learning_tables`.
use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::Constraints;
use common::learning::{Learner, PaperLaw, SeededLearner, format_table};
use common::reference::{GridRows, Reachability};
use common::sim::{TrialController, run_trial};

fn run(
    cfg: &Config,
    scenario: &str,
    seeded: bool,
    trials: u32,
) -> Result<(), Box<dyn std::error::Error>> {
    let model = cfg.model(scenario, false)?;
    let plant_model = cfg.model(scenario, true)?;
    let path = cfg.path(scenario)?;
    let opt = |m: &common::model::Model| -> Result<f64, Box<dyn std::error::Error>> {
        let mut c = Constraints::new(m.clone(), path.clone())?;
        Ok(
            Reachability::new(GridRows::new(&mut c, cfg.reference.grid)?)
                .solve()?
                .time,
        )
    };
    let (model_opt, plant_opt) = (opt(&model)?, opt(&plant_model)?);
    let (mut plant, _) = common::sim::plant_sim(cfg, scenario)?;
    let mut ctrl = TrialController::new(model.clone(), path.clone())?;
    let mut learner = if seeded {
        Learner::Seeded(SeededLearner::new(
            Constraints::new(model, path.clone())?,
            cfg.reference.grid,
            cfg.learning.beta,
            cfg.learning.contact_backoff,
        )?)
    } else {
        Learner::Paper(PaperLaw::new(
            cfg.paper_params(Some(scenario)),
            path.s0(),
            path.sf(),
        )?)
    };
    let mut rows = Vec::new();
    let mut best = f64::INFINITY;
    for k in 1..=trials {
        let plan = learner.plan()?;
        let o = run_trial(&mut plant, &mut ctrl, &path, k, &plan, 3000, |_, _| {})?;
        rows.push(learner.table_row(&o));
        if !o.contact() && !o.aborted && o.delta.abs() < cfg.learning.beta {
            best = best.min(o.time_s);
        }
        learner.update(&o);
        if learner.converged() && !seeded {
            break;
        }
    }
    println!(
        "== {scenario}, {} law",
        if seeded { "seeded" } else { "paper's" }
    );
    print!("{}", format_table(&rows));
    println!(
        "reference optimum {model_opt:.5} s (plant's own {plant_opt:.5} s); best trial within beta {best:.5} s: {:+.2} % above the plant's optimum\n",
        100.0 * (best / plant_opt - 1.0)
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml")?;
    run(&cfg, "paper-line", false, 10)?;
    run(&cfg, "paper-circle", false, 30)?;
    run(&cfg, "paper-line", true, 4)?;
    run(&cfg, "paper-circle", true, 12)?;
    run(&cfg, "paper-line-mismatch", true, 8)?;
    Ok(())
}
