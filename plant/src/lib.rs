//! The plant process: the simulated robot that the controller drives over iceoryx2.
//!
//! - [`core::PlantCore`]: the state machine around the pure [`common::sim::PlantSim`] (trial
//!   requests, command checks, late/refused counting, watchdog and safe stop, faults).
//! - [`process`]: the process itself (`plant` binary, and `launch plant`): loads the config,
//!   opens [`common::ipc::PlantPorts`], and runs the lockstep or the realtime loop.
//! - [`brake`]: the safe stop's torque; [`stats`]: allocation-free timing histograms;
//!   [`alloc_count`]: the counting global allocator our binaries install; [`rt`]: real-time
//!   thread setup.
//!
//! The controller crate uses [`load_config`], [`build_sim`] (its in-process reference
//! runner must simulate exactly what this process simulates), [`stats`], [`alloc_count`] and
//! [`rt`] too.

pub mod alloc_count;
pub mod brake;
pub mod core;
pub mod process;
pub mod rt;
pub mod stats;

use anyhow::{Context, Result};
use common::config::{Config, DEFAULT_CONFIG};
use common::path::Path;
use common::sim::{PlantConfig, PlantSim};

/// The experiment configuration: `path` if given, else `./launch.toml` if it exists, else
/// the copy built into the binaries.
pub fn load_config(path: Option<&std::path::Path>) -> Result<Config> {
    match path {
        Some(p) => Ok(Config::load(p)?),
        None => {
            let local = std::path::Path::new("launch.toml");
            if local.exists() {
                Ok(Config::load(local)?)
            } else {
                Ok(Config::from_toml(DEFAULT_CONFIG, "built-in launch.toml")?)
            }
        }
    }
}

/// The plant's simulation of `scenario`: the plant's model (with the scenario's mismatch),
/// the path (for ground truth), `loop.rate_hz` and `loop.substeps`.
pub fn build_sim(cfg: &Config, scenario: &str) -> Result<(PlantSim, Path)> {
    let model = cfg
        .model(scenario, true)
        .with_context(|| format!("the plant model of scenario `{scenario}`"))?;
    let path = cfg.path(scenario)?;
    let sim = PlantSim::new(
        model,
        path.clone(),
        PlantConfig {
            rate_hz: cfg.loop_.rate_hz,
            substeps: cfg.loop_.substeps,
        },
    );
    Ok((sim, path))
}
