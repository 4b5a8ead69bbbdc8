//! What a launch is given and what it gives its children: the command line's choices
//! ([`LaunchArgs`]), the programs to start ([`Programs`]), how a launch ended ([`Status`]),
//! the children's arguments, and the launcher's iceoryx2 node.

use anyhow::{Context, Result, bail};
use common::config::{BridgeSpec, Config, ExperimentArgs, Mode, RunArgs};
use common::ipc;
use std::path::PathBuf;

/// What `launch` (without a subcommand) was asked to do.
#[derive(Debug, Clone, Default)]
pub struct LaunchArgs {
    /// `--config`, `--scenario`, `--mode`, `--instance`.
    pub experiment: ExperimentArgs,
    /// `--learner`, `--trials`, `--rerun`, `--resume`, `--all-trials`.
    pub run: RunArgs,
    /// `--summary`.
    pub summary: Option<PathBuf>,
    /// `--bridge SPEC`: the plant is on another host, reached through a bridge that the
    /// launcher starts (with `plant_host`: this is that host).
    pub bridge: Option<BridgeSpec>,
    /// `--plant-host`: run the plant and its host's bridge (no controller).
    pub plant_host: bool,
    /// `--plant`: this project's simulated plant, started by the launch, or a user's plant
    /// already serving the instance.
    pub plant: PlantChoice,
    /// `--shutdown-plant` (with `--plant external`): send the user's plant `REQ_SHUTDOWN` at
    /// the end; without it the plant keeps running.
    pub shutdown_plant: bool,
    /// `--plant-timeout` (with `--plant external`): the longest wait for the plant to serve
    /// the instance before the controller starts.
    pub plant_timeout: std::time::Duration,
}

/// Which plant a launch drives (`--plant`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
#[value(rename_all = "lowercase")]
pub enum PlantChoice {
    /// This project's simulated plant, started by the launch (or, with `--bridge`, on the
    /// plant's host).
    #[default]
    Sim,
    /// A plant already serving the instance (a user's simulator, a robot's driver): the
    /// launch starts the controller only, and leaves the plant running.
    External,
}

/// The programs to start: `program args...` for each role.
#[derive(Debug, Clone)]
pub struct Programs {
    /// The plant: program and leading arguments (e.g. `launch`, `["plant"]`).
    pub plant: (PathBuf, Vec<String>),
    /// The controller: program and leading arguments.
    pub controller: (PathBuf, Vec<String>),
    /// The bridge: program and leading arguments.
    pub bridge: (PathBuf, Vec<String>),
}

impl Programs {
    /// This executable in both roles (`launch plant`, `launch controller`).
    pub fn this_executable() -> Result<Self> {
        let exe = std::env::current_exe().context("locating the launch executable")?;
        Ok(Self {
            plant: (exe.clone(), vec!["plant".to_string()]),
            controller: (exe.clone(), vec!["controller".to_string()]),
            bridge: (exe, vec!["bridge".to_string()]),
        })
    }
}

/// How a launch ended (the caller maps it to the exit status: 0, 1, 130).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Both processes exited 0 and reported.
    Success,
    /// A process failed, was killed, or did not report.
    Failure,
    /// SIGINT / SIGTERM: both were stopped.
    Interrupted,
    /// Both processes ran and reported, but the experiment learned no motion: the learner did
    /// not converge within its trials, or the last trial failed (exit status 2).
    NotLearned,
}

/// The launcher's iceoryx2 node, with iceoryx2's SIGINT/SIGTERM handler installed (polled
/// by the caller) and a closed terminal (SIGHUP) taken as SIGTERM; refuses an instance whose
/// plant is already serving.
pub(super) fn launcher_node(instance: &str) -> Result<ipc::IpcNode> {
    let node = signal_node()?;
    let _ = ipc::cleanup_dead_nodes();
    let service = ipc::trial_service(&node, instance)?;
    if ipc::trial_served(&service) {
        bail!(already_served(instance));
    }
    Ok(node)
}

/// The launcher's iceoryx2 node and its signal handlers (see [`launcher_node`]), unchecked.
pub(super) fn signal_node() -> Result<ipc::IpcNode> {
    let node = ipc::make_node(&format!("tol-launch-{}", std::process::id()))?;
    let _ = ipc::termination_requested(&node);
    common::runtime::hangup_as_termination();
    Ok(node)
}

/// The refusal of an instance whose plant is already serving.
pub(super) fn already_served(instance: &str) -> String {
    format!(
        "a plant is already running on instance `{instance}` (another launch?); \
         choose another with --instance NAME"
    )
}

/// The arguments of `launch bridge` for `side`, from the resolved configuration.
/// `--config` (if given), `--scenario`, `--mode`, `--instance`: what picks the experiment,
/// for a child process (plant, controller).
pub(super) fn experiment_args(
    exp: &ExperimentArgs,
    scenario: &str,
    mode: Mode,
    instance: &str,
) -> Vec<String> {
    let mut a = config_arg(exp);
    a.extend([
        "--scenario".to_string(),
        scenario.to_string(),
        "--mode".to_string(),
        mode.name().to_string(),
        "--instance".to_string(),
        instance.to_string(),
    ]);
    a
}

/// `--config FILE` when the launch was given one, else nothing.
fn config_arg(exp: &ExperimentArgs) -> Vec<String> {
    exp.config
        .iter()
        .flat_map(|c| ["--config".to_string(), c.display().to_string()])
        .collect()
}

pub(super) fn bridge_args(
    exp: &ExperimentArgs,
    cfg: &Config,
    side: &str,
    extra: &[String],
) -> Vec<String> {
    let mut a = config_arg(exp);
    a.extend([
        "--side".to_string(),
        side.to_string(),
        "--instance".to_string(),
        cfg.ipc.instance.clone(),
        "--bridge".to_string(),
        format!(
            "{}={}",
            cfg.bridge.mode.name(),
            cfg.bridge.endpoints.join(",")
        ),
    ]);
    a.extend(extra.iter().cloned());
    a
}
