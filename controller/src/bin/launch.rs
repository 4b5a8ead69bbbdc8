//! `launch`: the experiment's entry point (the workspace's default run target).
//!
//! - `launch [--config PATH] [--scenario NAME] [--learner paper|seeded]
//!   [--mode realtime|lockstep] [--trials N] [--summary PATH] [--rerun SINK]
//!   [--instance NAME] [--resume] [--all-trials]`: the learning experiment: the plant and the
//!   controller as two OS processes over iceoryx2 ([`controller::launcher`]).
//! - `launch plan [--grid N] [--json]`: the reference optimum of the configured scenario.
//! - `launch plant ...` / `launch controller ...` (hidden): the two processes themselves,
//!   the same code as the standalone `plant` and `controller` binaries; `launch` re-executes
//!   itself in these roles, so `cargo run --release` builds everything it needs.

#[global_allocator]
static ALLOC: plant::alloc_count::CountingAlloc = plant::alloc_count::CountingAlloc;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use common::config::{Config, Learner as LearnerKind, Mode, parse_instance};
use controller::experiment::Overrides;
use controller::launcher::{LaunchArgs, Programs, Status};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "launch",
    about = "Learn time-optimal motions along a path: plant and controller at 1 kHz over iceoryx2"
)]
struct Cli {
    /// Experiment configuration (default: ./launch.toml if present, else the built-in copy).
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// Scenario name from the configuration (default: its `default_scenario`).
    #[arg(long, global = true)]
    scenario: Option<String>,
    /// Learning law (default: the config's learning.learner).
    #[arg(long, value_parser = LearnerKind::parse)]
    learner: Option<LearnerKind>,
    /// Loop mode (default: the config's loop.mode).
    #[arg(long, value_parser = Mode::parse)]
    mode: Option<Mode>,
    /// Largest number of trials, resumed ones included (default: the scenario's, else learning.trials).
    #[arg(long)]
    trials: Option<u32>,
    /// Write the summary (trials, times, loop figures) as JSON to this file.
    #[arg(long)]
    summary: Option<PathBuf>,
    /// Telemetry sink: auto, off, save=PATH, connect=URL (default: the config's viewer.sink).
    #[arg(long)]
    rerun: Option<String>,
    /// Prefix of the iceoryx2 service names (default: the config's ipc.instance).
    #[arg(long, value_parser = parse_instance)]
    instance: Option<String>,
    /// Continue the learning from the state saved in output.dir by the last run.
    #[arg(long)]
    resume: bool,
    /// Run all --trials even after the learner has converged (a soak run).
    #[arg(long)]
    all_trials: bool,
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

fn main() -> std::process::ExitCode {
    // The process roles are dispatched before clap: their arguments are the roles' own.
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    match args.get(1).and_then(|a| a.to_str()) {
        Some("plant") => return plant::process::main_with(role_args(&args, "launch plant")),
        Some("controller") => {
            return controller::process::main_with(role_args(&args, "launch controller"));
        }
        _ => {}
    }
    match run(Cli::parse()) {
        Ok(Status::Success) => std::process::ExitCode::SUCCESS,
        Ok(Status::Failure) => std::process::ExitCode::FAILURE,
        Ok(Status::Interrupted) => std::process::ExitCode::from(130),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// `launch ROLE rest...` -> `["launch ROLE", rest...]` for the role's own parser.
fn role_args(args: &[std::ffi::OsString], name: &str) -> Vec<std::ffi::OsString> {
    std::iter::once(std::ffi::OsString::from(name))
        .chain(args.iter().skip(2).cloned())
        .collect()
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

fn run(cli: Cli) -> Result<Status> {
    match cli.command {
        Some(Command::Plan { grid, json }) => {
            let cfg = Config::load_or_builtin(cli.config.as_deref())
                .context("loading the configuration")?;
            let scenario = cli
                .scenario
                .clone()
                .unwrap_or_else(|| cfg.default_scenario.clone());
            cfg.scenario(&scenario)?;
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
                )?;
            } else {
                emit(&controller::plan::report(&scenario, grid, &profile))?;
            }
            Ok(Status::Success)
        }
        None => {
            let args = LaunchArgs {
                config: cli.config,
                overrides: Overrides {
                    scenario: cli.scenario,
                    learner: cli.learner,
                    mode: cli.mode,
                    trials: cli.trials,
                    rerun: cli.rerun,
                    instance: cli.instance,
                },
                summary: cli.summary,
                resume: cli.resume,
                all_trials: cli.all_trials,
            };
            controller::launcher::run(&args, &Programs::this_executable()?)
        }
    }
}
