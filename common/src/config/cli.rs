//! The command-line arguments that pick and override an experiment, declared once and
//! flattened into `launch`, `plant` and `controller` (clap derive).

use super::schema::{Config, Mode};
use super::validate::{parse_instance, parse_trials};
use crate::learning::LearnerKind;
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
    pub learner: Option<LearnerKind>,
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

    /// [`Self::load`] for a process that runs only the scenario these arguments name (the
    /// plant, the controller): the costly checks for that one alone (see
    /// [`Config::validate_for`]).
    pub fn load_own(&self) -> Result<Config, super::ConfigError> {
        Config::load_or_builtin_checked(
            self.config.as_deref(),
            super::Checked::Only(self.scenario.as_deref()),
        )
    }

    /// The instance these arguments name in `cfg` (`--instance`, else `ipc.instance`: what
    /// [`Config::apply`] sets).
    pub fn instance_in(&self, cfg: &Config) -> String {
        self.instance
            .clone()
            .unwrap_or_else(|| cfg.ipc.instance.clone())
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

/// `--bridge SPEC`: `on` (the config's `[bridge]` mode and endpoints), `listen=ENDPOINT[,..]`
/// or `connect=ENDPOINT[,..]` (endpoints `tcp/HOST:PORT`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgeSpec {
    /// The mode, when given (`None`: the config's).
    pub mode: Option<super::schema::BridgeMode>,
    /// The endpoints, when given.
    pub endpoints: Option<Vec<String>>,
}

impl BridgeSpec {
    /// Parses a `--bridge` value (for clap's `value_parser`).
    pub fn parse(text: &str) -> Result<Self, String> {
        use super::schema::BridgeMode;
        let text = text.trim();
        if text == "on" {
            return Ok(Self {
                mode: None,
                endpoints: None,
            });
        }
        let (mode, list) = text.split_once('=').ok_or_else(|| {
            format!("`{text}`: expected on, listen=tcp/HOST:PORT or connect=tcp/HOST:PORT")
        })?;
        let mode = match mode {
            "listen" => BridgeMode::Listen,
            "connect" => BridgeMode::Connect,
            other => {
                return Err(format!(
                    "`{other}` is not a bridge mode: expected on, listen=tcp/HOST:PORT or \
                     connect=tcp/HOST:PORT"
                ));
            }
        };
        let endpoints: Vec<String> = list.split(',').map(|e| e.trim().to_string()).collect();
        if endpoints.len() > 8 {
            return Err(format!("{} endpoints: at most 8", endpoints.len()));
        }
        for e in &endpoints {
            if let Some(why) = super::validate::endpoint_problem(e) {
                return Err(format!("endpoint `{e}`: {why}"));
            }
        }
        Ok(Self {
            mode: Some(mode),
            endpoints: Some(endpoints),
        })
    }
}

impl Config {
    /// Applies a `--bridge` value to `[bridge]`.
    pub fn apply_bridge(&mut self, spec: &BridgeSpec) {
        if let Some(m) = spec.mode {
            self.bridge.mode = m;
        }
        if let Some(e) = &spec.endpoints {
            self.bridge.endpoints = e.clone();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BridgeMode;

    #[test]
    fn bridge_spec_parses_and_names_errors() {
        let spec = BridgeSpec::parse("connect=tcp/10.0.0.2:7447").expect("valid");
        assert_eq!(spec.mode, Some(BridgeMode::Connect));
        assert_eq!(spec.endpoints, Some(vec!["tcp/10.0.0.2:7447".to_string()]));
        assert_eq!(BridgeSpec::parse("on").map(|s| s.mode), Ok(None));
        let e = BridgeSpec::parse("dial=tcp/h:1").expect_err("mode");
        assert!(e.contains("`dial` is not a bridge mode"), "{e}");
        let e = BridgeSpec::parse("listen=udp/h:1").expect_err("transport");
        assert!(e.contains("udp/h:1") && e.contains("tcp/HOST:PORT"), "{e}");
        let e = BridgeSpec::parse("tcp/h:1").expect_err("no mode");
        assert!(e.contains("expected on"), "{e}");
    }
}
