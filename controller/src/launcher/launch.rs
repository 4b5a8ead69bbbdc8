//! The launch itself: checks, spawns the plant and the controller, supervises them, and
//! writes the summary (see the module docs of [`super`] for the life cycle).

use super::args::{
    LaunchArgs, PlantChoice, Programs, Status, already_served, bridge_args, experiment_args,
    signal_node,
};
use super::child::{ChildProc, POLL};
use super::figures::summary_text;
use super::hold;
use crate::experiment::Experiment;
use anyhow::{Context, Result, bail};
use common::config::Config;
use common::ipc::{self, TrialClient};
use common::messages::TrialKind;
use common::reports::{ControllerEnd, ControllerReport, PlantEnd, PlantReport, Processes, Summary};
use common::runtime::write_json;
use common::runtime::{InstanceLock, check_writable};
use common::{errln, out, outln};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Runs a process role when `args[1]` names one (`plant`, `controller`): `PROGRAM plant rest...`
/// is the plant process with the arguments `rest...`, so a binary that launches the experiment
/// can re-execute itself in both roles ([`Programs::this_executable`]). `None`: not a role.
/// This is the one place of the controller crate that runs the plant's code.
pub fn dispatch_role(args: &[OsString], program: &str) -> Option<std::process::ExitCode> {
    let role = args.get(1).and_then(|a| a.to_str())?;
    let role_args = |name: &str| -> Vec<OsString> {
        std::iter::once(OsString::from(format!("{program} {name}")))
            .chain(args.iter().skip(2).cloned())
            .collect()
    };
    match role {
        "plant" => Some(plant::process::main_with(role_args("plant"))),
        "controller" => Some(crate::process::main_with(role_args("controller"))),
        #[cfg(feature = "bridge")]
        "bridge" => Some(crate::bridge::main_with(role_args("bridge"))),
        #[cfg(not(feature = "bridge"))]
        "bridge" => {
            common::errln!(
                "{program} bridge: this build has no Zenoh bridge (build the controller crate \
                 with its `bridge` feature, on by default)"
            );
            Some(std::process::ExitCode::FAILURE)
        }
        _ => None,
    }
}

/// The controller's (and the launch's) exit status when the experiment learned no motion.
pub(super) const NOT_LEARNED: i32 = common::runtime::EXIT_NOT_LEARNED as i32;

/// The descriptors each process of a launch may hold at once (the launcher about 30, the
/// plant and the controller about 70, a bridge more), with room to spare.
pub(super) const OPEN_FILES: u64 = 256;

/// How long the launcher waits for a bridge that is exiting before it sends the remote plant's
/// shutdown through it.
const BRIDGE_EXIT: Duration = Duration::from_millis(200);

/// This process's doorbell, made and installed on first use (its own waits, the shutdown
/// client's, then sleep on it too), and the descriptor its children inherit. `None` (with a
/// warning: the processes then wake through iceoryx2's event, as without it) if the system
/// refuses one, or if this process holds one it inherited (it has no descriptor to pass on).
fn launch_doorbell() -> Option<std::os::fd::RawFd> {
    ipc::doorbell::install_new().unwrap_or_else(|e| {
        errln!("launch: warning: {e}; the processes wake through iceoryx2's event");
        None
    })
}

/// Runs the experiment in two processes on this host (with `--bridge`: the controller and
/// the bridge to the plant's host).
pub(super) fn run_local(args: &LaunchArgs, programs: &Programs) -> Result<Status> {
    let cfg = load_config(args)?;
    let remote = args.bridge.is_some();
    // The instance's services, created on a thread of their own beside the checks and held
    // until the children have ended (see `hold`).
    let instance = args.experiment.instance_in(&cfg);
    let mut services = hold::ServiceHold::start(&instance)?;
    let (exp, _launch_lock, node) = check_and_prepare(cfg, args, remote)?;
    if services.ready()? {
        bail!(already_served(&instance));
    }
    let reports = check_outputs(&exp, args, &instance)?;
    let child_args = ChildArgs::new(args, &exp, &instance, &reports, remote);
    let (mut plant, mut controller) =
        spawn_children(&exp, &instance, programs, &child_args, remote)?;
    let grace = Duration::from_secs_f64(exp.cfg.ipc.shutdown_timeout_s);
    // The client of a bridged plant's shutdown, opened while the children start (opening a
    // port costs a few ms of file syncs; at the end it would delay the plant's exit by as
    // much). If it cannot be opened now, it is opened at the end. A local plant is shut down
    // by its controller: the launcher opens one at the end only if it has to (a controller
    // that ended without), and has one port less to open beside the children's start and to
    // tear down at its end.
    let mut shutdown_client = if remote {
        TrialClient::open(&node, &instance).ok()
    } else {
        None
    };
    let launch = Launch {
        node: &node,
        instance: &instance,
        remote,
        grace,
        link: &child_args.link,
    };
    let ended = supervise(&launch, &mut plant, &mut controller, &reports.plant)?;
    // The children hold the services now as long as they need them: the holder lets go, and
    // its thread drops them beside the plant's end (joined when `services` is dropped).
    services.release();
    let outcome = shut_down(
        &launch,
        &mut plant,
        &mut controller,
        ended,
        &mut shutdown_client,
    )?;
    report(&launch, args, (&plant, &controller), &outcome, &reports)
}

/// The run's configuration: its own scenario (the whole file is checked beside the
/// experiment's build), with `--bridge` applied and checked, and the bridge's credentials
/// file read.
pub(super) fn load_config(args: &LaunchArgs) -> Result<Config> {
    let mut cfg = args
        .experiment
        .load_own()
        .context("loading the configuration")?;
    if let Some(spec) = &args.bridge {
        cfg.apply_bridge(spec);
        cfg.validate_for(args.experiment.scenario.as_deref())
            .context("the configuration with --bridge")?;
        // The bridge's credentials file, read and checked before anything starts.
        #[cfg(feature = "bridge")]
        crate::bridge::auth::of_config(&cfg)?;
    }
    Ok(cfg)
}

/// Checks everything the children will check, before starting them: every scenario of the
/// file in depth (on a second thread, 7-10 ms, beside the experiment's build and its
/// reference solve, the instance's locks and the launcher's iceoryx2 node, which leave
/// nothing behind if the check fails) and the experiment ([`prepare`]).
pub(super) fn check_and_prepare(
    cfg: Config,
    args: &LaunchArgs,
    remote: bool,
) -> Result<(Experiment, InstanceLock, ipc::IpcNode)> {
    // The processes of the instance that must not be running already: a launch's own, and
    // for a launch against a user's plant only the controller (the plant is theirs).
    let roles: &[&str] = if args.plant == PlantChoice::External {
        &["controller"]
    } else if remote {
        &["controller", "bridge-controller"]
    } else {
        &["plant", "controller"]
    };
    let whole = cfg.clone();
    let (checked, prepared) = std::thread::scope(|s| {
        let checked = s.spawn(|| whole.validate());
        let prepared = prepare(cfg, args, roles);
        (checked.join(), prepared)
    });
    match checked {
        Ok(r) => r.context("loading the configuration")?,
        Err(_) => bail!("checking the configuration: the checking thread panicked"),
    }
    prepared
}

/// Where the plant and the controller write their reports.
pub(super) struct ReportPaths {
    pub(super) plant: PathBuf,
    pub(super) controller: PathBuf,
}

/// Creates the output directory and checks everything the run will write: a run must not
/// end in an error that was known before it started (the controller checks its own outputs
/// again before the robot moves). Removes the reports of an earlier run of the instance.
pub(super) fn check_outputs(
    exp: &Experiment,
    args: &LaunchArgs,
    instance: &str,
) -> Result<ReportPaths> {
    let out_dir = PathBuf::from(&exp.cfg.output.dir);
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("creating the output directory {}", out_dir.display()))?;
    let resumed_trials = if args.run.resume {
        if !exp.state_path().exists() {
            bail!(
                "--resume: no learning state at {} (run without --resume first)",
                exp.state_path().display()
            );
        }
        crate::state::check_resumable(exp)?
    } else {
        0
    };
    let mut outputs = vec![
        ("the learning state", exp.state_path()),
        ("the fallback recording", exp.fallback_rrd(resumed_trials)),
    ];
    outputs.extend(args.summary.clone().map(|p| ("--summary", p)));
    if let Ok(crate::telemetry::Sink::Save(path)) = exp.cfg.viewer.sink.parse() {
        outputs.push(("--rerun save=", path));
    }
    for (what, path) in &outputs {
        check_writable(path).with_context(|| format!("{what} {}", path.display()))?;
    }
    let reports = ReportPaths {
        plant: out_dir.join(format!("{instance}-plant.report.json")),
        controller: out_dir.join(format!("{instance}-controller.report.json")),
    };
    for p in [&reports.plant, &reports.controller] {
        let _ = std::fs::remove_file(p);
    }
    Ok(reports)
}

/// The command lines of the children, and the bridge's link as the messages name it.
struct ChildArgs {
    plant: Vec<String>,
    bridge: Vec<String>,
    controller: Vec<String>,
    link: String,
}

impl ChildArgs {
    /// The plant's, the bridge's and the controller's arguments for `exp` on `instance`.
    fn new(
        args: &LaunchArgs,
        exp: &Experiment,
        instance: &str,
        reports: &ReportPaths,
        remote: bool,
    ) -> Self {
        let common_args = experiment_args(
            &args.experiment,
            &exp.scenario,
            exp.cfg.loop_.mode,
            instance,
        );
        let mut plant = common_args.clone();
        plant.extend(["--report".to_string(), reports.plant.display().to_string()]);
        let bridge_cfg = &exp.cfg.bridge;
        let link = format!(
            "{} {}",
            bridge_cfg.mode.name(),
            bridge_cfg.endpoints.join(",")
        );
        let bridge = bridge_args(
            &args.experiment,
            &exp.cfg,
            "controller",
            &[
                "--plant-report".to_string(),
                reports.plant.display().to_string(),
            ],
        );
        // A local plant is shut down by the controller at its end (step 4 of the module
        // docs); a remote one through the bridges, by the launcher.
        let controller = controller_args(common_args, args, exp, &reports.controller, !remote);
        Self {
            plant,
            bridge,
            controller,
            link,
        }
    }
}

/// The controller's arguments: `common_args` and the learner, the trials, the telemetry
/// sink, its report and the run's flags (`shutdown_plant`: it shuts the plant down at its
/// end).
pub(super) fn controller_args(
    common_args: Vec<String>,
    args: &LaunchArgs,
    exp: &Experiment,
    report: &Path,
    shutdown_plant: bool,
) -> Vec<String> {
    let mut controller_args = common_args;
    controller_args.extend([
        "--learner".to_string(),
        exp.learner.name().to_string(),
        "--trials".to_string(),
        exp.trials.to_string(),
        "--rerun".to_string(),
        exp.cfg.viewer.sink.clone(),
        "--report".to_string(),
        report.display().to_string(),
    ]);
    if args.run.resume {
        controller_args.push("--resume".to_string());
    }
    if args.run.all_trials {
        controller_args.push("--all-trials".to_string());
    }
    if shutdown_plant {
        controller_args.push("--shutdown-plant".to_string());
    }
    controller_args
}

/// Announces the run and starts the plant (with `remote`: the bridge to the plant's host),
/// then the controller.
fn spawn_children(
    exp: &Experiment,
    instance: &str,
    programs: &Programs,
    child_args: &ChildArgs,
    remote: bool,
) -> Result<(ChildProc, ChildProc)> {
    let mode = exp.cfg.loop_.mode;
    // The launch's doorbell (`ipc.doorbell`): only when both processes are ours and local.
    let doorbell = if !remote && exp.cfg.ipc.doorbell {
        launch_doorbell()
    } else {
        None
    };
    let plant = if remote {
        outln!(
            "launch: scenario {}, learner {}, {}, instance {instance}: starting the controller \
             and the bridge to the plant's host (link {})",
            exp.scenario,
            exp.learner.name(),
            mode.name(),
            child_args.link
        );
        ChildProc::spawn("bridge", &programs.bridge, &child_args.bridge, false, None)?
    } else {
        outln!(
            "launch: scenario {}, learner {}, {}, instance {instance}: starting the plant and the controller",
            exp.scenario,
            exp.learner.name(),
            mode.name()
        );
        ChildProc::spawn("plant", &programs.plant, &child_args.plant, false, doorbell)?
    };
    let controller = ChildProc::spawn(
        "controller",
        &programs.controller,
        &child_args.controller,
        true,
        doorbell,
    )?;
    Ok((plant, controller))
}

/// What the stages after the children's start share.
struct Launch<'a> {
    /// The launcher's node (its termination flag, the plant's shutdown client).
    node: &'a ipc::IpcNode,
    instance: &'a str,
    /// Whether the plant runs on another host (the "plant" child is the bridge to it).
    remote: bool,
    /// How long a child gets to exit before it is killed.
    grace: Duration,
    /// The bridge's link as the messages name it.
    link: &'a str,
}

/// How the supervision ended.
#[derive(Clone, Copy)]
struct Ended {
    /// The launcher got SIGINT / SIGTERM.
    interrupted: bool,
    /// The plant (or the bridge) exited before the controller for another reason.
    plant_first: bool,
}

/// Watches both children until the controller exits, the plant exits (the controller is then
/// stopped, or followed when the plant was shut down on its request) or the launcher is
/// interrupted (both are stopped).
fn supervise(
    launch: &Launch,
    plant: &mut ChildProc,
    controller: &mut ChildProc,
    plant_report: &Path,
) -> Result<Ended> {
    let grace = launch.grace;
    loop {
        // The flag first: a terminal's SIGINT reaches the children too, and a plant that
        // exits on it is part of the interruption, not a failure.
        if ipc::termination_requested(launch.node) {
            errln!("launch: interrupted; stopping both processes");
            controller.terminate();
            plant.terminate();
            controller.wait_or_kill(grace)?;
            return Ok(Ended {
                interrupted: true,
                plant_first: false,
            });
        }
        if controller.exited()? {
            return Ok(Ended {
                interrupted: false,
                plant_first: false,
            });
        }
        if plant.exited()? {
            return plant_exited(launch, plant, controller, plant_report);
        }
        std::thread::sleep(POLL);
    }
}

/// The plant (or the bridge) has exited while the controller runs: the controller follows a
/// plant shut down on its request, and is stopped otherwise.
fn plant_exited(
    launch: &Launch,
    plant: &ChildProc,
    controller: &mut ChildProc,
    plant_report: &Path,
) -> Result<Ended> {
    let interrupted = ipc::termination_requested(launch.node);
    if !launch.remote && !interrupted && shut_down_on_request(plant_report) {
        // The controller's REQ_SHUTDOWN at its end: it follows.
        controller.wait_or_kill(launch.grace)?;
        return Ok(Ended {
            interrupted,
            plant_first: false,
        });
    }
    let plant_first = !interrupted;
    if plant_first && launch.remote {
        errln!(
            "launch: the bridge to the plant's host (link {}) exited ({}) before \
             the controller: the link to the plant is down; stopping the controller",
            launch.link,
            plant.describe()
        );
    } else if plant_first {
        errln!(
            "launch: the plant exited ({}) before the controller; stopping the controller",
            plant.describe()
        );
    }
    controller.terminate();
    controller.wait_or_kill(launch.grace)?;
    Ok(Ended {
        interrupted,
        plant_first,
    })
}

/// How the children ended, for the launch's status.
struct Outcome {
    ended: Ended,
    /// The controller ran to its end (exit 0, or "not learned").
    controller_ran: bool,
    /// The plant (or the bridge) had to be killed.
    plant_killed: bool,
}

/// Ends the plant once the controller has exited: a local plant its controller shut down is
/// waited for; otherwise it gets `REQ_SHUTDOWN` (a bridge that is leaving is not asked), the
/// grace period, then it is killed. Then waits for both children's output.
fn shut_down(
    launch: &Launch,
    plant: &mut ChildProc,
    controller: &mut ChildProc,
    ended: Ended,
    shutdown_client: &mut Option<TrialClient>,
) -> Result<Outcome> {
    let (remote, grace, interrupted) = (launch.remote, launch.grace, ended.interrupted);
    let mut plant_killed = false;
    // A local controller that ran to its end has shut the plant down: it is on its way out.
    let controller_ran = controller.success() || controller.exited_with(NOT_LEARNED);
    let on_its_way = !remote && !interrupted && controller_ran && plant.wait_for(grace)?;
    // A bridge that is on its way out (it failed, and the controller with it) takes no
    // request: the remote plant's shutdown is not sent through it.
    let bridge_leaving = remote && !controller_ran && plant.wait_for(BRIDGE_EXIT)?;
    if !on_its_way && !bridge_leaving && !plant.exited()? {
        let shut_down = !interrupted
            && shutdown_plant(launch.node, launch.instance, shutdown_client.take(), grace);
        if remote && !shut_down {
            // The bridge ends by itself only after the plant's shutdown.
            plant.terminate();
        }
        plant_killed = plant.wait_or_kill(grace)?;
    }
    controller.join_output(grace);
    plant.join_output(grace);
    Ok(Outcome {
        ended,
        controller_ran,
        plant_killed,
    })
}

/// Reads both reports, prints the summary (and writes it with `--summary`), names the
/// processes and explains a status other than success; the launch's status.
fn report(
    launch: &Launch,
    args: &LaunchArgs,
    (plant, controller): (&ChildProc, &ChildProc),
    outcome: &Outcome,
    reports: &ReportPaths,
) -> Result<Status> {
    let plant_rep: Option<PlantReport> = read_report(&reports.plant, "plant");
    let controller_rep: Option<ControllerReport> = read_report(&reports.controller, "controller");
    let plant_pid = match (&plant_rep, launch.remote) {
        (Some(p), true) => p.pid,
        _ => plant.pid(),
    };
    let processes = Processes {
        instance: launch.instance.to_string(),
        launch_pid: std::process::id(),
        plant_pid,
        controller_pid: controller.pid(),
    };
    let status = status_of(
        outcome,
        (plant, controller),
        plant_rep.is_some(),
        controller_rep.as_ref(),
    );
    if let (Some(p), Some(c)) = (&plant_rep, &controller_rep) {
        write_summary(args, Summary::new(c, p, processes.clone()))?;
    }
    let plant_name = if launch.remote { "bridge" } else { "plant" };
    outln!(
        "launch: processes: launch pid {}, {plant_name} pid {} ({}), controller pid {} ({})",
        processes.launch_pid,
        plant.pid(),
        plant.describe(),
        processes.controller_pid,
        controller.describe()
    );
    if launch.remote && plant_rep.is_some() {
        outln!(
            "launch: the plant (pid {plant_pid}) ran on the other host, over link {}",
            launch.link
        );
    }
    let reports_read = plant_rep.is_some() && controller_rep.is_some();
    explain_status(
        status,
        (plant_name, plant, controller),
        outcome,
        reports_read,
        controller_rep.as_ref(),
    );
    Ok(status)
}

/// The launch's status from how the children ended and which reports were read.
fn status_of(
    outcome: &Outcome,
    (plant, controller): (&ChildProc, &ChildProc),
    plant_report: bool,
    controller_rep: Option<&ControllerReport>,
) -> Status {
    let ok = plant.success()
        && outcome.controller_ran
        && !outcome.plant_killed
        && !outcome.ended.plant_first
        && !outcome.ended.interrupted
        && plant_report
        && controller_rep.is_some();
    let learned =
        controller.success() && controller_rep.is_some_and(|c| c.end == ControllerEnd::Done);
    if outcome.ended.interrupted {
        Status::Interrupted
    } else if ok && learned {
        Status::Success
    } else if ok {
        Status::NotLearned
    } else {
        Status::Failure
    }
}

/// Prints the summary, and writes it to the `--summary` file if one was given.
pub(super) fn write_summary(args: &LaunchArgs, summary: Summary) -> Result<()> {
    out!("{}", summary_text(&summary));
    if let Some(path) = &args.summary {
        write_json(path, &summary)
            .with_context(|| format!("writing the summary {}", path.display()))?;
        outln!("launch: summary written to {}", path.display());
    }
    Ok(())
}

/// Says why the experiment learned no motion, or how the launch failed.
fn explain_status(
    status: Status,
    (plant_name, plant, controller): (&str, &ChildProc, &ChildProc),
    outcome: &Outcome,
    reports_read: bool,
    controller_rep: Option<&ControllerReport>,
) {
    if status == Status::NotLearned {
        errln!(
            "launch: the experiment learned no motion ({}); exit status {NOT_LEARNED}",
            controller_rep.map_or("no controller report", |c| {
                if c.trials.last().is_some_and(|t| t.failed()) {
                    "its last trial failed"
                } else {
                    "the learner did not converge within its trials"
                }
            })
        );
    }
    if status == Status::Failure {
        errln!(
            "launch: failed ({plant_name} {}, controller {}{}{})",
            plant.describe(),
            controller.describe(),
            if outcome.ended.interrupted {
                ", interrupted"
            } else {
                ""
            },
            if reports_read {
                ""
            } else {
                ", a report is missing"
            }
        );
    }
}

/// The experiment, the launch's lock of its instance and the launcher's node: what comes
/// before the children start and leaves nothing behind (the lock goes with this process, the
/// node when dropped).
fn prepare(
    cfg: Config,
    args: &LaunchArgs,
    roles: &[&str],
) -> Result<(Experiment, InstanceLock, ipc::IpcNode)> {
    let exp = Experiment::new(cfg, &args.experiment, &args.run)?;
    exp.cfg
        .viewer
        .sink
        .parse::<crate::telemetry::Sink>()
        .with_context(|| format!("telemetry sink `{}`", exp.cfg.viewer.sink))?;
    let instance = &exp.cfg.ipc.instance;
    // One launch per instance: the lock is held until this process ends (however it ends), so
    // two launches started together cannot both pass; the plant's and the controller's locks
    // must be free too (a plant or controller started by hand on this instance).
    let lock = InstanceLock::acquire(instance, "launch")?;
    for role in roles {
        InstanceLock::check_free(instance, role)?;
    }
    // Whether a plant serves the instance already is asked of the services' holder, which
    // opens the trial service anyway (`run`).
    let node = signal_node()?;
    Ok((exp, lock, node))
}

/// Whether the plant's report at `path` says it ended on a `REQ_SHUTDOWN` (read quietly: a
/// missing or unreadable report is `false`, and is named when the reports are read).
fn shut_down_on_request(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|text| serde_json::from_str::<PlantReport>(&text).ok())
        .is_some_and(|r| r.end == PlantEnd::Shutdown)
}

/// `REQ_SHUTDOWN` to the plant of `instance` through `client` (opened now if `None`; best
/// effort: the plant is killed after the grace period anyway); whether the plant accepted it.
fn shutdown_plant(
    node: &ipc::IpcNode,
    instance: &str,
    client: Option<TrialClient>,
    timeout: Duration,
) -> bool {
    let client = client.map_or_else(
        || {
            // A controller that was killed leaves its ports behind; remove them first
            // (quietly, instead of iceoryx2 warning about them when the service is opened).
            let _ = ipc::cleanup_dead_nodes();
            TrialClient::open(node, instance)
        },
        Ok,
    );
    match client {
        Ok(mut client) => match client.request(TrialKind::Shutdown, 0, &[], &[], timeout) {
            Ok(r) if r.is_accepted() => return true,
            Ok(r) => errln!(
                "launch: the plant refused REQ_SHUTDOWN (code {}: {})",
                r.error_code,
                common::messages::error_text(r.error_code)
            ),
            Err(e) => errln!("launch: REQ_SHUTDOWN to the plant: {e}"),
        },
        Err(e) => errln!("launch: opening the trial service for REQ_SHUTDOWN: {e}"),
    }
    false
}

/// The report of the `who` at `path`, or `None` (named on stderr) if it is missing or unreadable.
pub(super) fn read_report<T: serde::de::DeserializeOwned>(path: &Path, who: &str) -> Option<T> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            errln!("launch: no {who} report at {}: {e}", path.display());
            return None;
        }
    };
    match serde_json::from_str(&text) {
        Ok(r) => Some(r),
        Err(e) => {
            errln!("launch: unreadable {who} report {}: {e}", path.display());
            None
        }
    }
}
