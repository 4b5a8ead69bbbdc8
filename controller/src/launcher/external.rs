//! `launch --plant external`: the learning experiment against a plant that is already
//! serving the instance (a user's simulator, a robot's driver, or this project's `launch
//! plant` started by hand). The launch runs the controller side only:
//!
//! 1. The configuration, the outputs and the instance's controller lock are checked as for a
//!    local launch; nothing of the instance is created (the plant's services are its own).
//! 2. It waits up to `--plant-timeout` (default 10 s) for a server on `{instance}/tol/trial`,
//!    and fails naming the instance and what to start when none comes (exit 1).
//! 3. It starts the controller (`launch controller`, without the launch's doorbell: the plant
//!    is not its child), forwards its output (the per-trial table), and on SIGINT / SIGTERM /
//!    SIGHUP stops it (the controller stops the trial it runs, so the plant brakes a moving
//!    robot to rest; a controller that must be killed after `ipc.shutdown_timeout_s` leaves
//!    that to the plant's watchdog).
//! 4. The summary is the controller's report alone ([`Summary::without_plant`]): the table's
//!    trials and times, the plant's own optimum where the scenario states the plant's model
//!    (`plant_robot`, `plant_mismatch`), the controller's loop figures; the plant's own tick
//!    figures (ticks, late and refused commands, tick to command, its simulation tick, its
//!    allocations and CPU) are not measured from this side and are `null` in the file.
//!
//! The plant is never shut down unless `--shutdown-plant` is given (then the controller sends
//! `REQ_SHUTDOWN` at its end): a robot's driver, or a simulator serving several experiments
//! in turn, keeps running between launches. Exit status as for a local launch: 0 learned, 2
//! no motion learned, 1 failed (no plant, the controller failed or its report is missing),
//! 130 interrupted.

use super::args::{LaunchArgs, Programs, Status, experiment_args};
use super::child::{ChildProc, POLL};
use super::launch::{
    NOT_LEARNED, check_and_prepare, check_outputs, controller_args, load_config, read_report,
    write_summary,
};
use anyhow::{Result, bail};
use common::ipc::{self, IpcNode, ServiceKind};
use common::reports::{ControllerEnd, ControllerReport, Processes, Summary};
use common::{errln, outln};
use std::time::{Duration, Instant};

/// How often the launcher looks for the user's plant while it waits for it.
const PLANT_POLL: Duration = Duration::from_millis(20);

/// Runs the controller against the plant already serving the instance (module docs).
pub(super) fn run_external(args: &LaunchArgs, programs: &Programs) -> Result<Status> {
    let cfg = load_config(args)?;
    let (exp, _launch_lock, node) = check_and_prepare(cfg, args, false)?;
    let instance = exp.cfg.ipc.instance.clone();
    let reports = check_outputs(&exp, args, &instance)?;
    let mode = exp.cfg.loop_.mode;
    let Some(plant_pid) = wait_for_plant(&node, &instance, args.plant_timeout)? else {
        errln!("launch: interrupted while waiting for the plant");
        return Ok(Status::Interrupted);
    };
    outln!(
        "launch: scenario {}, learner {}, {}, instance {instance}: starting the controller \
         against the plant already serving it ({}); the plant keeps running after the launch{}",
        exp.scenario,
        exp.learner.name(),
        mode.name(),
        plant_pid.map_or_else(|| "its pid unknown".to_string(), |p| format!("pid {p}")),
        if args.shutdown_plant {
            " unless shut down (--shutdown-plant: it is)"
        } else {
            ""
        }
    );
    let common_args = experiment_args(&args.experiment, &exp.scenario, mode, &instance);
    let child_args = controller_args(
        common_args,
        args,
        &exp,
        &reports.controller,
        args.shutdown_plant,
    );
    let mut controller =
        ChildProc::spawn("controller", &programs.controller, &child_args, true, None)?;
    let grace = Duration::from_secs_f64(exp.cfg.ipc.shutdown_timeout_s);
    let interrupted = supervise(&node, &mut controller, grace)?;
    controller.join_output(grace);
    let rep: Option<ControllerReport> = read_report(&reports.controller, "controller");
    let processes = Processes {
        instance: instance.clone(),
        launch_pid: std::process::id(),
        plant_pid: plant_pid.unwrap_or(0),
        controller_pid: controller.pid(),
    };
    if let Some(c) = &rep {
        write_summary(
            args,
            Summary::without_plant(c, mode, exp.cfg.loop_.rate_hz, processes.clone()),
        )?;
    }
    outln!(
        "launch: processes: launch pid {}, the plant (not started by this launch) {}, \
         controller pid {} ({})",
        processes.launch_pid,
        plant_pid.map_or_else(|| "pid unknown".to_string(), |p| format!("pid {p}")),
        processes.controller_pid,
        controller.describe()
    );
    let status = status_of(interrupted, &controller, rep.as_ref());
    explain(status, &controller, rep.as_ref());
    Ok(status)
}

/// Waits up to `timeout` for a server on the instance's trial service (nothing is created
/// meanwhile); the plant's pid as iceoryx2 names it (`None` inside: it cannot tell), or `None`
/// when interrupted. The error names the instance and what to start.
fn wait_for_plant(
    node: &IpcNode,
    instance: &str,
    timeout: Duration,
) -> Result<Option<Option<u32>>> {
    let start = Instant::now();
    let _ = ipc::cleanup_dead_nodes();
    let mut exists = false;
    loop {
        if ipc::termination_requested(node) {
            return Ok(None);
        }
        exists = exists || ipc::service_exists(instance, ServiceKind::Trial)?;
        if exists {
            let service = ipc::trial_service(node, instance)?;
            if ipc::trial_served(&service) {
                let pids = ipc::trial_server_pids(&service);
                return Ok(Some(pids.first().copied().filter(|_| pids.len() == 1)));
            }
        }
        if start.elapsed() >= timeout {
            bail!(no_plant(instance, timeout, exists));
        }
        std::thread::sleep(PLANT_POLL);
    }
}

/// The error of a launch against a plant that is not there.
fn no_plant(instance: &str, timeout: Duration, exists: bool) -> String {
    format!(
        "--plant external: no plant serves instance `{instance}` (service \
         {instance}/tol/trial {}) within {:.1} s (--plant-timeout); start your plant on \
         instance `{instance}` first (this project's simulated plant: `launch plant --instance \
         {instance}`, with the same --config, --scenario and --mode; your own: its driver with \
         instance `{instance}`, and `launch check-plant --instance {instance}` to check it), \
         and give both the same iceoryx2 config (TOL_IOX2_CONFIG) if you set one",
        if exists {
            "exists, but no plant serves it"
        } else {
            "does not exist"
        },
        timeout.as_secs_f64()
    )
}

/// Watches the controller until it exits, or stops it on SIGINT / SIGTERM / SIGHUP; whether
/// the launch was interrupted.
fn supervise(node: &IpcNode, controller: &mut ChildProc, grace: Duration) -> Result<bool> {
    loop {
        if ipc::termination_requested(node) {
            errln!("launch: interrupted; stopping the controller (it stops its trial)");
            controller.terminate();
            controller.wait_or_kill(grace)?;
            return Ok(true);
        }
        if controller.exited()? {
            return Ok(false);
        }
        std::thread::sleep(POLL);
    }
}

/// The launch's status from the controller's exit and report.
fn status_of(interrupted: bool, controller: &ChildProc, rep: Option<&ControllerReport>) -> Status {
    let ran = controller.success() || controller.exited_with(NOT_LEARNED);
    if interrupted || rep.is_some_and(|c| c.end == ControllerEnd::Interrupted) {
        Status::Interrupted
    } else if !ran || rep.is_none() {
        Status::Failure
    } else if controller.success() && rep.is_some_and(|c| c.end == ControllerEnd::Done) {
        Status::Success
    } else {
        Status::NotLearned
    }
}

/// Says why the experiment learned no motion, or how the launch failed.
fn explain(status: Status, controller: &ChildProc, rep: Option<&ControllerReport>) {
    match status {
        Status::NotLearned => errln!(
            "launch: the experiment learned no motion ({}); exit status {NOT_LEARNED}",
            if rep.is_some_and(|c| c.trials.last().is_some_and(|t| t.failed())) {
                "its last trial failed"
            } else {
                "the learner did not converge within its trials"
            }
        ),
        Status::Failure => errln!(
            "launch: failed (controller {}{})",
            controller.describe(),
            if rep.is_some() {
                ""
            } else {
                ", its report is missing"
            }
        ),
        Status::Success | Status::Interrupted => {}
    }
}
