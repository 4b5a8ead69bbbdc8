//! The `launch` command line: the learning experiment (against this project's plant or,
//! `--plant external`, a plant already serving the instance), `launch plan`, or `launch
//! check-plant`. The `launch` binary
//! is this module's [`main_with`]; the `latency` benchmark runs it too, as `latency launch`.

use crate::launcher::{LaunchArgs, PlantChoice, Programs, Status, dispatch_role};
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use common::config::{BridgeSpec, ExperimentArgs, Mode, RunArgs, parse_grid, parse_instance};
use common::errln;
use std::ffi::OsString;
use std::path::PathBuf;

/// The `launch` command line.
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
    /// The plant is on another host: start the bridge to it instead of a plant
    /// (`connect=tcp/HOST:PORT`, `listen=tcp/HOST:PORT`, or `on`: the config's [bridge]).
    /// With --plant-host: this host's bridge.
    #[arg(long, value_parser = BridgeSpec::parse)]
    bridge: Option<BridgeSpec>,
    /// This is the plant's host: run the plant and its bridge (the config's [bridge], or
    /// --bridge listen=tcp/HOST:PORT) until the controller host's launch ends.
    #[arg(long)]
    plant_host: bool,
    /// The plant: `sim` (this project's simulated plant, started by the launch) or
    /// `external` (a plant already serving the instance: your simulator or robot driver;
    /// the launch runs the controller only and leaves the plant running).
    #[arg(long, value_enum, default_value_t = PlantChoice::Sim)]
    plant: PlantChoice,
    /// With --plant external: send the plant REQ_SHUTDOWN at the end (without it the plant
    /// keeps running, as a robot driver should).
    #[arg(long)]
    shutdown_plant: bool,
    /// With --plant external: the longest wait for the plant to serve the instance before the
    /// controller starts, s (0.1..=600).
    #[arg(long, value_parser = parse_plant_timeout, default_value = "10")]
    plant_timeout: f64,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Check a plant serving the instance against the protocol, rule by rule (PASS / FAIL,
    /// with the value seen and the value expected); exit 0 only if every rule passes. The
    /// plant is shut down at the end (the last rule) unless --keep-plant.
    CheckPlant {
        /// The instance the plant serves (default: the config's ipc.instance).
        #[arg(long = "instance", id = "check_instance", value_parser = parse_instance)]
        instance: Option<String>,
        /// The plant's loop mode (default: the config's loop.mode).
        #[arg(long = "mode", id = "check_mode", value_enum)]
        mode: Option<Mode>,
        /// Leave the plant running: the shutdown rule is not checked.
        #[arg(long)]
        keep_plant: bool,
    },
    /// Print the reference optimum of the scenario without starting a plant.
    Plan {
        /// Grid intervals (default: the config's reference.grid; 2..=100000).
        #[arg(long, value_parser = parse_grid)]
        grid: Option<usize>,
        /// Print one JSON object instead of the report.
        #[arg(long)]
        json: bool,
        /// With --json: also the path's joint positions and their derivatives along `s` on
        /// the grid (`joints`; serial arms only).
        #[arg(long, requires = "json")]
        joints: bool,
        /// With --json: add the joint path, the coefficients of equation (7) at every grid
        /// point, the limits and the joint drives.
        #[arg(long, requires = "json")]
        detail: bool,
    },
}

/// `launch`'s `main`: `args` as from `std::env::args_os()`. The process roles (`launch plant`,
/// `launch controller`) are dispatched first ([`dispatch_role`]), then the command line is
/// parsed (help and bad arguments exit as clap decides).
pub fn main_with(args: Vec<OsString>) -> std::process::ExitCode {
    if let Some(code) = dispatch_role(&args, "launch") {
        return code;
    }
    match run(Cli::parse_from(args)) {
        Ok(Status::Success) => std::process::ExitCode::SUCCESS,
        Ok(Status::Failure) => std::process::ExitCode::FAILURE,
        Ok(Status::Interrupted) => std::process::ExitCode::from(130),
        Ok(Status::NotLearned) => std::process::ExitCode::from(common::runtime::EXIT_NOT_LEARNED),
        Err(e) => {
            errln!("error: {e:#}");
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

/// `--plant-timeout`: seconds in 0.1..=600.
fn parse_plant_timeout(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if (0.1..=600.0).contains(&v) => Ok(v),
        _ => Err(format!("`{text}`: seconds in 0.1..=600")),
    }
}

fn run(cli: Cli) -> Result<Status> {
    match cli.command {
        Some(Command::CheckPlant {
            instance,
            mode,
            keep_plant,
        }) => {
            let args = crate::check_plant::CheckArgs {
                experiment: ExperimentArgs {
                    instance: instance.or(cli.experiment.instance),
                    mode: mode.or(cli.experiment.mode),
                    ..cli.experiment
                },
                keep_plant,
            };
            Ok(if crate::check_plant::check_plant(&args)? {
                Status::Success
            } else {
                Status::Failure
            })
        }
        Some(Command::Plan {
            grid,
            json,
            joints,
            detail,
        }) => {
            let cfg = cli.experiment.load().context("loading the configuration")?;
            let scenario = cli.experiment.scenario_in(&cfg);
            cfg.scenario(&scenario)?;
            let grid = grid.unwrap_or(cfg.reference.grid);
            let path = cfg.path(&scenario)?;
            let solved =
                crate::plan::solve_model(cfg.model(&scenario, false)?, &path, grid, &scenario)?;
            let profile = &solved.profile;
            if json {
                let mut report = crate::plan::PlanReport::new(&scenario, grid, profile);
                if joints {
                    report.joints = Some(crate::plan::joint_path(&cfg, &scenario, &profile.s)?);
                }
                if detail {
                    report.detail = Some(crate::plan::PlanDetail::new(&solved, &path)?);
                }
                emit(&(serde_json::to_string(&report)? + "\n"))?;
            } else {
                emit(&crate::plan::report(
                    &scenario,
                    grid,
                    profile,
                    &solved.solve_times,
                ))?;
            }
            Ok(Status::Success)
        }
        None => {
            if cli.plant == PlantChoice::External && (cli.bridge.is_some() || cli.plant_host) {
                anyhow::bail!(
                    "--plant external runs the controller against a plant on this host; with \
                     the plant on another host, run `launch --plant-host` there and \
                     `launch --bridge connect=...` here"
                );
            }
            if cli.plant != PlantChoice::External && cli.shutdown_plant {
                anyhow::bail!(
                    "--shutdown-plant is for --plant external (a launch shuts its own plant \
                     down anyway)"
                );
            }
            if cfg!(not(feature = "bridge")) && (cli.bridge.is_some() || cli.plant_host) {
                anyhow::bail!(
                    "--bridge / --plant-host: this build has no Zenoh bridge (build the \
                     controller crate with its `bridge` feature, on by default)"
                );
            }
            let args = LaunchArgs {
                experiment: cli.experiment,
                run: cli.run,
                summary: cli.summary,
                bridge: cli.bridge,
                plant_host: cli.plant_host,
                plant: cli.plant,
                shutdown_plant: cli.shutdown_plant,
                plant_timeout: std::time::Duration::from_secs_f64(cli.plant_timeout),
            };
            crate::launcher::run(&args, &Programs::this_executable()?)
        }
    }
}
