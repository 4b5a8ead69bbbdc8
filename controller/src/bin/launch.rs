//! `launch`: the experiment's entry point (the workspace's default run target).
//!
//! - `launch plan [--grid N] [--json]`: the reference optimum of the configured scenario.
//! - `launch` (no subcommand): the learning experiment of issue 5 (plant and controller
//!   processes over iceoryx2) is not built yet; until then it reports that and exits non-zero.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use common::config::{Config, DEFAULT_CONFIG};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "launch",
    about = "Learn time-optimal motions along a path: plant and controller at 1 kHz"
)]
struct Cli {
    /// Experiment configuration (default: ./launch.toml if present, else the built-in copy).
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// Scenario name from the configuration (default: its `default_scenario`).
    #[arg(long, global = true)]
    scenario: Option<String>,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print the reference optimum of the scenario without starting a plant.
    Plan {
        /// Grid intervals (default: the config's reference.grid).
        #[arg(long)]
        grid: Option<usize>,
        /// Print one JSON object instead of the report.
        #[arg(long)]
        json: bool,
    },
}

fn load_config(path: Option<&PathBuf>) -> Result<Config> {
    match path {
        Some(p) => Ok(Config::load(p)?),
        None => {
            let local = PathBuf::from("launch.toml");
            if local.exists() {
                Ok(Config::load(&local)?)
            } else {
                Ok(Config::from_toml(DEFAULT_CONFIG, "built-in launch.toml")?)
            }
        }
    }
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Print to stdout; a closed pipe (`launch plan --json | head`) ends quietly.
fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

fn run(cli: Cli) -> Result<()> {
    let cfg = load_config(cli.config.as_ref()).context("loading the configuration")?;
    let scenario = cli
        .scenario
        .clone()
        .unwrap_or_else(|| cfg.default_scenario.clone());
    cfg.scenario(&scenario)?;
    match cli.command {
        Some(Command::Plan { grid, json }) => {
            let grid = grid.unwrap_or(cfg.reference.grid);
            if !(2..=100_000).contains(&grid) {
                bail!("--grid {grid} is out of range: 2..=100000 intervals");
            }
            let profile = controller::plan::solve(&cfg, &scenario, grid)?;
            if json {
                emit(
                    &(serde_json::to_string(&controller::plan::to_json(
                        &scenario, grid, &profile,
                    ))? + "\n"),
                )
            } else {
                emit(&controller::plan::report(&scenario, grid, &profile))
            }
        }
        None => bail!(
            "the learning experiment (plant and controller processes) is not implemented yet; \
             `launch plan` prints the reference optimum of scenario `{scenario}`"
        ),
    }
}
