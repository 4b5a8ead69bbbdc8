//! `launch`: the experiment's entry point (the workspace's default run target).
//!
//! - `launch [--config PATH] [--scenario NAME] [--learner paper|seeded]
//!   [--mode realtime|lockstep] [--trials N] [--summary PATH] [--rerun SINK]
//!   [--instance NAME] [--resume] [--all-trials]`: the learning experiment: the plant and the
//!   controller as two OS processes over iceoryx2 ([`controller::launcher`]).
//! - `launch plan [--grid N] [--json]`: the reference optimum of the configured scenario.
//! - `launch plant ...` / `launch controller ...` (hidden): the two processes themselves,
//!   the same code as the standalone `plant` and `controller` binaries; `launch` re-executes
//!   itself in these roles, so `cargo run --release` builds everything it needs. This is the
//!   one place that links the plant's code into the controller crate.

#[global_allocator]
static ALLOC: common::runtime::CountingAlloc = common::runtime::CountingAlloc;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use common::config::{ExperimentArgs, RunArgs, parse_grid};
use controller::launcher::{LaunchArgs, Programs, Status};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "launch",
    about = "Learn time-optimal motions along a path: plant and controller at 1 kHz over iceoryx2"
)]
struct Cli {
    #[command(flatten)]
    experiment: ExperimentArgs,
    #[command(flatten)]
    run: RunArgs,
    /// Write the summary (trials, times, loop figures) as JSON to this file.
    #[arg(long)]
    summary: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print the reference optimum of the scenario without starting a plant.
    Plan {
        /// Grid intervals (default: the config's reference.grid; 2..=100000).
        #[arg(long, value_parser = parse_grid)]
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
            let cfg = cli.experiment.load().context("loading the configuration")?;
            let scenario = cli.experiment.scenario_in(&cfg);
            cfg.scenario(&scenario)?;
            let grid = grid.unwrap_or(cfg.reference.grid);
            let profile = controller::plan::solve(&cfg, &scenario, grid)?;
            if json {
                let report = controller::plan::PlanReport::new(&scenario, grid, &profile);
                emit(&(serde_json::to_string(&report)? + "\n"))?;
            } else {
                emit(&controller::plan::report(&scenario, grid, &profile))?;
            }
            Ok(Status::Success)
        }
        None => {
            let args = LaunchArgs {
                experiment: cli.experiment,
                run: cli.run,
                summary: cli.summary,
            };
            controller::launcher::run(&args, &Programs::this_executable()?)
        }
    }
}
