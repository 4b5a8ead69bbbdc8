//! Probe: the circle's trial 2 of the paper law; state and bounds at the first contact.
use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::Rows;
use common::learning::Sequence;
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
    let mut cons = common::constraints::Constraints::new(model, path.clone())?;
    let mut rows = Rows::default();
    let mut printed = 0;
    let o = run_trial(
        &mut plant,
        &mut ctrl,
        &path,
        2,
        Sequence::single(0.16, 0.8282)?,
        3000,
        |_, info| {
            if (info.contact && printed < 3) || (info.s > 0.2 && info.s < 0.3 && printed < 1) {
                cons.rows(info.s, &mut rows).ok();
                let b = rows.accel_bounds(info.sdot * info.sdot);
                println!(
                    "s={:.4} sdot={:.4} mvc={:.4} lo={:.3} hi={:.3} u={:.3} phase={} contact={}",
                    info.s,
                    info.sdot,
                    rows.velocity_range().mvc(),
                    b.lo,
                    b.hi,
                    info.u,
                    info.phase,
                    info.contact
                );
                if info.contact {
                    printed += 1;
                }
            }
        },
    )?;
    println!("{o:?}");
    Ok(())
}
