//! `launch --plant-host`: the plant and this host's bridge to the controller's host.

use super::args::{LaunchArgs, Programs, Status, bridge_args, experiment_args, launcher_node};
use super::child::{ChildProc, POLL};
use anyhow::{Context, Result};
use common::config::{BridgeMode, Config};
use common::ipc;
use common::runtime::{InstanceLock, check_writable};
use common::{errln, outln};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A bridge that ran less than this long before exiting failed to start.
const BRIDGE_QUICK_EXIT: Duration = Duration::from_secs(2);
/// Quick bridge failures in a row after which the plant host gives up.
const BRIDGE_MAX_QUICK_EXITS: u32 = 3;
/// Wait before a bridge that exited is started again.
const BRIDGE_RESTART_DELAY: Duration = Duration::from_secs(1);

/// `launch --plant-host --bridge listen=ENDPOINT`: the plant and this host's bridge, until
/// the plant ends (the controller host's launch sends `REQ_SHUTDOWN` through the bridges at
/// its end) or a signal. A bridge that exits (killed, or its link failed) is started again
/// after a second, so the next launch from the controller's host finds the plant; three
/// bridges in a row that do not last two seconds end the run (the endpoint is unusable).
/// The plant's report is served to the controller's host over the link before the bridge
/// stops.
pub fn run_plant_host(args: &LaunchArgs, programs: &Programs) -> Result<Status> {
    let (cfg, scenario) = load_config(args)?;
    let instance = cfg.ipc.instance.clone();
    let out_dir = PathBuf::from(&cfg.output.dir);
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("creating the output directory {}", out_dir.display()))?;
    let _launch_lock = InstanceLock::acquire(&instance, "launch")?;
    for role in ["plant", "bridge-plant"] {
        InstanceLock::check_free(&instance, role)?;
    }
    let plant_report = out_dir.join(format!("{instance}-plant.report.json"));
    check_writable(&plant_report)
        .with_context(|| format!("--report {}", plant_report.display()))?;
    let _ = std::fs::remove_file(&plant_report);
    let node = launcher_node(&instance)?;
    let host = HostArgs::new(args, &cfg, &scenario, &plant_report);
    announce(&cfg, &scenario, &host.link);
    let mut plant = ChildProc::spawn("plant", &programs.plant, &host.plant, false, None)?;
    let mut bridge = ChildProc::spawn("bridge", &programs.bridge, &host.bridge, false, None)?;
    let grace = Duration::from_secs_f64(cfg.ipc.shutdown_timeout_s);
    let ended = supervise(&node, programs, &host, &mut plant, &mut bridge)?;
    shut_down(&node, grace, ended, &mut plant, &mut bridge)?;
    Ok(status(&plant, &bridge, ended))
}

/// The plant host's configuration with `--bridge` and the overrides applied, checked, and
/// the scenario it runs. With the `bridge` feature, the link's credentials are checked too.
fn load_config(args: &LaunchArgs) -> Result<(Config, String)> {
    let mut cfg = args
        .experiment
        .load()
        .context("loading the configuration")?;
    if let Some(spec) = &args.bridge {
        cfg.apply_bridge(spec);
    }
    cfg.apply(&args.experiment, &args.run);
    cfg.validate().context("the configuration")?;
    // The link's credentials (or the lack of them where they are needed) before anything
    // starts: the bridge would refuse the same way, again at every restart.
    #[cfg(feature = "bridge")]
    crate::bridge::auth::of_config(&cfg)?;
    let scenario = args.experiment.scenario_in(&cfg);
    cfg.scenario(&scenario)?;
    Ok((cfg, scenario))
}

/// The plant's and the bridge's command lines, and the link as the messages name it.
struct HostArgs {
    plant: Vec<String>,
    bridge: Vec<String>,
    link: String,
}

impl HostArgs {
    /// The arguments of the plant of `scenario` (writing its report to `plant_report`) and
    /// of its bridge (serving that report).
    fn new(args: &LaunchArgs, cfg: &Config, scenario: &str, plant_report: &Path) -> Self {
        let instance = &cfg.ipc.instance;
        let mut plant = experiment_args(&args.experiment, scenario, cfg.loop_.mode, instance);
        plant.extend(["--report".to_string(), plant_report.display().to_string()]);
        let bridge = bridge_args(
            &args.experiment,
            cfg,
            "plant",
            &[
                "--plant-report".to_string(),
                plant_report.display().to_string(),
                "--exit-after-report".to_string(),
            ],
        );
        let link = format!(
            "{} {}",
            cfg.bridge.mode.name(),
            cfg.bridge.endpoints.join(",")
        );
        Self {
            plant,
            bridge,
            link,
        }
    }
}

/// Says what the plant host starts (and notes a bridge that connects instead of listening).
fn announce(cfg: &Config, scenario: &str, link: &str) {
    if cfg.bridge.mode == BridgeMode::Connect {
        errln!(
            "launch: note: this plant host's bridge connects ({link}); a connecting bridge ends \
             when the link is lost (and is started again here)"
        );
    }
    outln!(
        "launch: plant host: scenario {scenario}, {}, instance {}: starting the plant \
         and its bridge (link {link}); the controller's host runs `launch --bridge \
         connect=tcp/THIS_HOST:PORT`",
        cfg.loop_.mode.name(),
        cfg.ipc.instance
    );
}

/// How the plant host's supervision ended.
#[derive(Clone, Copy)]
struct Ended {
    /// The launcher got SIGINT / SIGTERM.
    interrupted: bool,
    /// The bridge failed to start too often in a row.
    gave_up: bool,
}

/// Watches the plant and the bridge until the plant exits or the launcher is interrupted (both
/// are stopped); a bridge that exits is started again, until it fails to start too often.
fn supervise(
    node: &ipc::IpcNode,
    programs: &Programs,
    host: &HostArgs,
    plant: &mut ChildProc,
    bridge: &mut ChildProc,
) -> Result<Ended> {
    let mut bridge_started = Instant::now();
    let mut quick_exits = 0u32;
    loop {
        if ipc::termination_requested(node) {
            errln!("launch: interrupted; stopping the plant and the bridge");
            plant.terminate();
            bridge.terminate();
            return Ok(Ended {
                interrupted: true,
                gave_up: false,
            });
        }
        if plant.exited()? {
            return Ok(Ended {
                interrupted: false,
                gave_up: false,
            });
        }
        if bridge.exited()? {
            let ran = bridge_started.elapsed();
            quick_exits = if ran < BRIDGE_QUICK_EXIT {
                quick_exits + 1
            } else {
                0
            };
            if quick_exits >= BRIDGE_MAX_QUICK_EXITS {
                errln!(
                    "launch: the bridge (link {}) exited {quick_exits} times in a row within \
                     {:.0} s of its start ({}); giving up: stopping the plant",
                    host.link,
                    BRIDGE_QUICK_EXIT.as_secs_f64(),
                    bridge.describe()
                );
                plant.terminate();
                return Ok(Ended {
                    interrupted: false,
                    gave_up: true,
                });
            }
            restart_bridge(programs, host, bridge, ran)?;
            bridge_started = Instant::now();
            continue;
        }
        std::thread::sleep(POLL);
    }
}

/// Starts the bridge again (after [`BRIDGE_RESTART_DELAY`]) once it has exited after `ran`.
fn restart_bridge(
    programs: &Programs,
    host: &HostArgs,
    bridge: &mut ChildProc,
    ran: Duration,
) -> Result<()> {
    errln!(
        "launch: the bridge (link {}) exited ({}) after {:.1} s; starting it again in \
         {:.0} s (the plant brakes to rest by its watchdog meanwhile)",
        host.link,
        bridge.describe(),
        ran.as_secs_f64(),
        BRIDGE_RESTART_DELAY.as_secs_f64()
    );
    bridge.join_output(Duration::from_millis(200));
    std::thread::sleep(BRIDGE_RESTART_DELAY);
    *bridge = ChildProc::spawn("bridge", &programs.bridge, &host.bridge, false, None)?;
    Ok(())
}

/// Waits for the plant (killing it after `grace`), then for the bridge, which stops by itself
/// once the controller's host has the plant's report (it is stopped otherwise); then for both
/// processes' output.
fn shut_down(
    node: &ipc::IpcNode,
    grace: Duration,
    ended: Ended,
    plant: &mut ChildProc,
    bridge: &mut ChildProc,
) -> Result<()> {
    plant.wait_or_kill(grace)?;
    if !bridge.exited()? {
        let start = Instant::now();
        while !bridge.exited()? && start.elapsed() < grace && !ended.interrupted && !ended.gave_up {
            if ipc::termination_requested(node) {
                break;
            }
            std::thread::sleep(POLL);
        }
        if !bridge.exited()? {
            bridge.terminate();
        }
        bridge.wait_or_kill(grace)?;
    }
    plant.join_output(grace);
    bridge.join_output(grace);
    Ok(())
}

/// Names both processes and how they ended; the plant host's status.
fn status(plant: &ChildProc, bridge: &ChildProc, ended: Ended) -> Status {
    outln!(
        "launch: plant host: plant pid {} ({}), bridge pid {} ({})",
        plant.pid(),
        plant.describe(),
        bridge.pid(),
        bridge.describe()
    );
    if ended.interrupted {
        Status::Interrupted
    } else if plant.success() && !ended.gave_up {
        Status::Success
    } else {
        errln!("launch: plant host failed (plant {})", plant.describe());
        Status::Failure
    }
}
