//! The command-line arguments that pick and override an experiment, declared once and
//! flattened into `launch`, `plant` and `controller` (clap derive).

use super::schema::{Config, Learner, Mode};
use super::validate::{parse_instance, parse_trials};
use std::path::PathBuf;

/// Which experiment: the configuration file, the scenario, the loop mode, the iceoryx2
/// instance. All three binaries take these.
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
pub struct ExperimentArgs {
    /// Experiment configuration (default: ./launch.toml if present, else the built-in copy).
    #[arg(long, global = true)]
    pub config: Option<PathBuf>,
    /// Scenario name from the configuration (default: its `default_scenario`).
    #[arg(long, global = true)]
    pub scenario: Option<String>,
    /// Loop mode (default: the config's loop.mode).
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Prefix of the iceoryx2 service names (default: the config's ipc.instance).
    #[arg(long, value_parser = parse_instance)]
    pub instance: Option<String>,
}

/// How the learning runs. `launch` and `controller` take these.
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
pub struct RunArgs {
    /// Learning law (default: the config's learning.learner).
    #[arg(long, value_enum)]
    pub learner: Option<Learner>,
    /// Largest number of trials, resumed ones included (default: the scenario's, else
    /// learning.trials).
    #[arg(long, value_parser = parse_trials)]
    pub trials: Option<u32>,
    /// Telemetry sink: auto, off, save=PATH, connect=URL (default: the config's viewer.sink).
    #[arg(long)]
    pub rerun: Option<String>,
    /// Continue the learning from the state saved in output.dir by the last run.
    #[arg(long)]
    pub resume: bool,
    /// Run all --trials even after the learner has converged (a soak run).
    #[arg(long)]
    pub all_trials: bool,
}

impl ExperimentArgs {
    /// The configuration these arguments name (see [`Config::load_or_builtin`]).
    pub fn load(&self) -> Result<Config, super::ConfigError> {
        Config::load_or_builtin(self.config.as_deref())
    }

    /// The scenario these arguments name in `cfg`.
    pub fn scenario_in(&self, cfg: &Config) -> String {
        self.scenario
            .clone()
            .unwrap_or_else(|| cfg.default_scenario.clone())
    }
}

impl Config {
    /// Applies the command line's overrides of `loop.mode`, `ipc.instance`,
    /// `learning.learner` and `viewer.sink` (the scenario and the trials are kept apart: they
    /// select, they do not change the file's values).
    pub fn apply(&mut self, exp: &ExperimentArgs, run: &RunArgs) {
        if let Some(m) = exp.mode {
            self.loop_.mode = m;
        }
        if let Some(i) = &exp.instance {
            self.ipc.instance = i.clone();
        }
        if let Some(l) = run.learner {
            self.learning.learner = l;
        }
        if let Some(r) = &run.rerun {
            self.viewer.sink = r.clone();
        }
    }
}
