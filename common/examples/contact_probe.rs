//! Probe: the seeded plan on the circle; measured vs nominal state near the first contact.
use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::{Constraints, Rows};
use common::learning::SeededLearner;
use common::sim::{PlantConfig, PlantSim, TrialController, run_trial};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml")?;
    let model = cfg.model("paper-circle", false)?;
    let path = cfg.path("paper-circle")?;
    let mut plant = PlantSim::new(
        model.clone(),
        path.clone(),
        PlantConfig {
            rate_hz: 1000.0,
            substeps: 10,
        },
    );
    let mut ctrl = TrialController::new(model.clone(), path.clone())?;
    let mut cons = Constraints::new(model.clone(), path.clone())?;
    let learner = SeededLearner::new(Constraints::new(model, path.clone())?, 1000, 0.005, 0.005)?;
    let plan = learner.plan()?;
    let mut rows = Rows::default();
    let mut log = Vec::new();
    let o = run_trial(&mut plant, &mut ctrl, &path, 1, &plan, 3000, |_, info| {
        log.push(*info);
    })?;
    let mut c2 = TrialController::new(cfg.model("paper-circle", false)?, path.clone())?;
    c2.begin_plan(1, &plan);
    for info in log.iter().filter(|i| i.s > 0.40 && i.s < 0.56) {
        cons.rows(info.s, &mut rows)?;
        let b = rows.accel_bounds(info.sdot * info.sdot);
        let nom = c2.nominal(info.s).map(|x| x.sqrt()).unwrap_or(f64::NAN);
        println!(
            "s={:.4} sdot={:.4} nominal={:.4} mvc={:.4} lo={:8.3} hi={:8.3} u={:8.3} contact={}",
            info.s,
            info.sdot,
            nom,
            rows.velocity_range().mvc(),
            b.lo,
            b.hi,
            info.u,
            info.contact
        );
    }
    println!("contacts {:?} dev {}", o.contacts, o.max_path_deviation);
    Ok(())
}
