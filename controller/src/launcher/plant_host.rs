//! `launch --plant-host`: the plant and this host's bridge to the controller's host.

use super::args::{LaunchArgs, Programs, Status, bridge_args, experiment_args, launcher_node};
use super::child::{ChildProc, POLL};
use anyhow::{Context, Result};
use common::config::BridgeMode;
use common::ipc;
use common::runtime::{InstanceLock, check_writable};
use common::{errln, outln};
use std::path::PathBuf;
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
    let instance = cfg.ipc.instance.clone();
    let mode = cfg.loop_.mode;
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
    let mut plant_args = experiment_args(&args.experiment, &scenario, mode, &instance);
    plant_args.extend(["--report".to_string(), plant_report.display().to_string()]);
    let bridge_args = bridge_args(
        &args.experiment,
        &cfg,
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
    if cfg.bridge.mode == BridgeMode::Connect {
        errln!(
            "launch: note: this plant host's bridge connects ({link}); a connecting bridge ends \
             when the link is lost (and is started again here)"
        );
    }
    outln!(
        "launch: plant host: scenario {scenario}, {}, instance {instance}: starting the plant \
         and its bridge (link {link}); the controller's host runs `launch --bridge \
         connect=tcp/THIS_HOST:PORT`",
        mode.name()
    );
    let mut plant = ChildProc::spawn("plant", &programs.plant, &plant_args, false, None)?;
    let mut bridge = ChildProc::spawn("bridge", &programs.bridge, &bridge_args, false, None)?;
    let mut bridge_started = Instant::now();
    let mut quick_exits = 0u32;
    let grace = Duration::from_secs_f64(cfg.ipc.shutdown_timeout_s);
    let mut interrupted = false;
    let mut gave_up = false;
    loop {
        if ipc::termination_requested(&node) {
            interrupted = true;
            errln!("launch: interrupted; stopping the plant and the bridge");
            plant.terminate();
            bridge.terminate();
            break;
        }
        if plant.exited()? {
            break;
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
                    "launch: the bridge (link {link}) exited {quick_exits} times in a row within \
                     {:.0} s of its start ({}); giving up: stopping the plant",
                    BRIDGE_QUICK_EXIT.as_secs_f64(),
                    bridge.describe()
                );
                gave_up = true;
                plant.terminate();
                break;
            }
            errln!(
                "launch: the bridge (link {link}) exited ({}) after {:.1} s; starting it again in \
                 {:.0} s (the plant brakes to rest by its watchdog meanwhile)",
                bridge.describe(),
                ran.as_secs_f64(),
                BRIDGE_RESTART_DELAY.as_secs_f64()
            );
            bridge.join_output(Duration::from_millis(200));
            std::thread::sleep(BRIDGE_RESTART_DELAY);
            bridge = ChildProc::spawn("bridge", &programs.bridge, &bridge_args, false, None)?;
            bridge_started = Instant::now();
            continue;
        }
        std::thread::sleep(POLL);
    }
    plant.wait_or_kill(grace)?;
    // The bridge stops by itself once the controller's host has the plant's report.
    if !bridge.exited()? {
        let start = Instant::now();
        while !bridge.exited()? && start.elapsed() < grace && !interrupted && !gave_up {
            if ipc::termination_requested(&node) {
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
    outln!(
        "launch: plant host: plant pid {} ({}), bridge pid {} ({})",
        plant.pid(),
        plant.describe(),
        bridge.pid(),
        bridge.describe()
    );
    Ok(if interrupted {
        Status::Interrupted
    } else if plant.success() && !gave_up {
        Status::Success
    } else {
        errln!("launch: plant host failed (plant {})", plant.describe());
        Status::Failure
    })
}
