//! The launcher: starts the plant and the controller as two OS processes (re-executing its
//! own binary as `launch plant ...` / `launch controller ...`, or any binaries given), forwards
//! their output, stops both cleanly, and merges their reports into the summary.
//!
//! Life cycle:
//! 1. The configuration and the overrides are checked here first, so a typo fails before
//!    anything starts.
//! 2. Plant, then controller, are spawned with the same `--config`, `--scenario`, `--mode`
//!    and `--instance` (the controller also gets `--learner`, `--trials`, `--rerun`,
//!    `--resume`, `--all-trials`), each with `--report FILE` in `output.dir`. They exchange
//!    data only over iceoryx2 (services `{instance}/tol/...`); the report files are read after
//!    both have exited. Each child gets `PR_SET_PDEATHSIG = SIGTERM`: if the launcher dies, its
//!    children stop too.
//! 3. Their stdout and stderr are forwarded line by line: the controller's stdout (the
//!    table) as is, everything else prefixed with `[plant]` / `[controller]`.
//! 4. When the controller has exited, the plant gets `REQ_SHUTDOWN` (over iceoryx2) and
//!    `ipc.shutdown_timeout_s` to exit, then it is killed. If the plant exits first, or the
//!    launcher gets SIGINT / SIGTERM, the children get SIGTERM, the same time, then SIGKILL.
//! 5. The summary (printed, and written with `--summary PATH`) holds the controller's trials
//!    and times and the plant's loop figures. Exit status 0 only if both processes exited 0
//!    and both reports were read; 130 when interrupted (both processes still stop cleanly and
//!    report: the controller keeps the trials done, its learning state is on disk).
//!
//! With the plant on another host (feature `bridge`):
//! - `launch --bridge connect=tcp/HOST:PORT` (the controller's host) starts `launch bridge
//!   --side controller` in the plant's place: the same life cycle, with the bridge watched as
//!   the plant is (it exiting first, e.g. because the link was lost, fails the launch with a
//!   message naming the link); `REQ_SHUTDOWN` goes to the remote plant through the bridges,
//!   and the bridge then fetches the plant's report over the link and exits, so the summary
//!   is complete.
//! - `launch --plant-host [--bridge listen=tcp/HOST:PORT]` (the plant's host, [`run_plant_host`])
//!   starts the plant and `launch bridge --side plant`, restarts a bridge that exits, and ends
//!   with the plant.

use crate::experiment::Experiment;
use anyhow::{Context, Result, bail};
use common::config::{BridgeMode, BridgeSpec, Config, ExperimentArgs, Mode, RunArgs};
use common::ipc::{self, TrialClient};
use common::messages::TrialKind;
use common::reports::{ControllerReport, PlantReport, Processes, Summary};
use common::runtime::{InstanceLock, check_writable};
use common::runtime::{Percentiles, write_json};
use common::{errln, out, outln};
use std::ffi::OsString;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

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

/// How often the launcher looks at its children.
const POLL: Duration = Duration::from_millis(2);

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

/// One child process and its output forwarders.
struct ChildProc {
    name: String,
    child: Child,
    status: Option<ExitStatus>,
    forwarders: Vec<JoinHandle<()>>,
}

impl ChildProc {
    fn spawn(
        name: &str,
        program: &(PathBuf, Vec<String>),
        args: &[String],
        raw_stdout: bool,
    ) -> Result<Self> {
        let mut cmd = Command::new(&program.0);
        cmd.args(&program.1)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        #[cfg(target_os = "linux")]
        {
            use std::os::unix::process::CommandExt as _;
            // SAFETY: the closure runs in the forked child before exec and only makes the
            // async-signal-safe prctl system call.
            unsafe {
                cmd.pre_exec(|| {
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM, 0, 0, 0);
                    Ok(())
                });
            }
        }
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting the {name} ({})", program.0.display()))?;
        let mut forwarders = Vec::new();
        let prefix = format!("[{name}] ");
        if let Some(out) = child.stdout.take() {
            let prefix = if raw_stdout {
                String::new()
            } else {
                prefix.clone()
            };
            forwarders.push(forward(out, prefix, false));
        }
        if let Some(err) = child.stderr.take() {
            forwarders.push(forward(err, prefix, true));
        }
        Ok(Self {
            name: name.to_string(),
            child,
            status: None,
            forwarders,
        })
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Whether it has exited (records the status).
    fn exited(&mut self) -> Result<bool> {
        if self.status.is_none() {
            self.status = self
                .child
                .try_wait()
                .with_context(|| format!("waiting for the {}", self.name))?;
        }
        Ok(self.status.is_some())
    }

    fn terminate(&self) {
        if let Ok(pid) = libc::pid_t::try_from(self.child.id()) {
            // SAFETY: kill(2) with a pid we spawned and have not reaped yet.
            unsafe {
                libc::kill(pid, libc::SIGTERM);
            }
        }
    }

    /// Waits up to `timeout` for it to exit, then kills it. Returns whether it had to be
    /// killed.
    fn wait_or_kill(&mut self, timeout: Duration) -> Result<bool> {
        let start = Instant::now();
        while !self.exited()? {
            if start.elapsed() >= timeout {
                errln!(
                    "launch: the {} (pid {}) did not exit within {:.1} s; killing it",
                    self.name,
                    self.pid(),
                    timeout.as_secs_f64()
                );
                let _ = self.child.kill();
                self.status = Some(self.child.wait()?);
                return Ok(true);
            }
            std::thread::sleep(POLL);
        }
        Ok(false)
    }

    /// Waits (at most `timeout`) for the output forwarders to see the end of the child's
    /// pipes. A grandchild that inherited them (e.g. a viewer started by hand from a
    /// controller replaced by the user's own) can keep them open forever: then the
    /// remaining forwarders are left behind; they end with the launcher.
    fn join_output(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while self.forwarders.iter().any(|f| !f.is_finished()) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        for f in self.forwarders.drain(..) {
            if f.is_finished() {
                let _ = f.join();
            } else {
                errln!(
                    "launch: the {}'s output is still open (held by a process it started); not waiting for it",
                    self.name
                );
            }
        }
    }

    fn success(&self) -> bool {
        self.status.is_some_and(|s| s.success())
    }

    fn describe(&self) -> String {
        match self.status {
            Some(s) => match s.code() {
                Some(c) => format!("exit {c}"),
                None => format!("{s}"),
            },
            None => "still running".to_string(),
        }
    }
}

impl Drop for ChildProc {
    fn drop(&mut self) {
        if self.status.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Copies `input` to our stdout or stderr line by line with a prefix.
fn forward(input: impl Read + Send + 'static, prefix: String, to_stderr: bool) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut reader = BufReader::new(input);
        let mut line = Vec::new();
        loop {
            line.clear();
            match reader.read_until(b'\n', &mut line) {
                Ok(0) | Err(_) => break,
                Ok(_) => {
                    let text = String::from_utf8_lossy(&line);
                    let text = text.trim_end_matches(['\n', '\r']);
                    let result = if to_stderr {
                        writeln!(std::io::stderr().lock(), "{prefix}{text}")
                    } else {
                        writeln!(std::io::stdout().lock(), "{prefix}{text}")
                    };
                    if result.is_err() {
                        // Our output is gone (closed pipe): keep draining the child.
                        continue;
                    }
                }
            }
        }
    })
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
}

/// Runs the experiment in two processes (with `--bridge`: the controller and the bridge to
/// the plant's host; with `--plant-host`: [`run_plant_host`]).
pub fn run(args: &LaunchArgs, programs: &Programs) -> Result<Status> {
    if args.plant_host {
        return run_plant_host(args, programs);
    }
    // The run's own scenario first; the whole file below, beside the experiment's build.
    let mut cfg = args
        .experiment
        .load_own()
        .context("loading the configuration")?;
    if let Some(spec) = &args.bridge {
        cfg.apply_bridge(spec);
        cfg.validate_for(args.experiment.scenario.as_deref())
            .context("the configuration with --bridge")?;
    }
    let remote = args.bridge.is_some();
    // Check everything the children will check, before starting them: every scenario of the
    // file in depth (on a second thread: about 10 ms, as long as the reference solve of the
    // experiment's build) and the experiment.
    let whole = cfg.clone();
    let (checked, exp) = std::thread::scope(|s| {
        let checked = s.spawn(|| whole.validate());
        let exp = Experiment::new(cfg, &args.experiment, &args.run);
        (checked.join(), exp)
    });
    match checked {
        Ok(r) => r.context("loading the configuration")?,
        Err(_) => bail!("checking the configuration: the checking thread panicked"),
    }
    let exp = exp?;
    exp.cfg
        .viewer
        .sink
        .parse::<crate::telemetry::Sink>()
        .with_context(|| format!("telemetry sink `{}`", exp.cfg.viewer.sink))?;
    let instance = exp.cfg.ipc.instance.clone();
    let mode = exp.cfg.loop_.mode;
    let out_dir = PathBuf::from(&exp.cfg.output.dir);
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("creating the output directory {}", out_dir.display()))?;
    // One launch per instance: the lock is held until this process ends (however it ends), so
    // two launches started together cannot both pass; the plant's and the controller's locks
    // must be free too (a plant or controller started by hand on this instance).
    let _launch_lock = InstanceLock::acquire(&instance, "launch")?;
    let roles: &[&str] = if remote {
        &["controller", "bridge-controller"]
    } else {
        &["plant", "controller"]
    };
    for role in roles {
        InstanceLock::check_free(&instance, role)?;
    }
    // Everything the run will write is checked now: a run must not end in an error that was
    // known before it started (the controller checks its own outputs again before the robot
    // moves).
    let resumed_trials = if args.run.resume {
        if !exp.state_path().exists() {
            bail!(
                "--resume: no learning state at {} (run without --resume first)",
                exp.state_path().display()
            );
        }
        crate::state::check_resumable(&exp)?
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
    let plant_report = out_dir.join(format!("{instance}-plant.report.json"));
    let controller_report = out_dir.join(format!("{instance}-controller.report.json"));
    for p in [&plant_report, &controller_report] {
        let _ = std::fs::remove_file(p);
    }
    let node = launcher_node(&instance)?;

    let common_args = experiment_args(&args.experiment, &exp.scenario, mode, &instance);
    let mut plant_args = common_args.clone();
    plant_args.extend(["--report".to_string(), plant_report.display().to_string()]);
    let bridge_cfg = &exp.cfg.bridge;
    let link = format!(
        "{} {}",
        bridge_cfg.mode.name(),
        bridge_cfg.endpoints.join(",")
    );
    let bridge_args = bridge_args(
        &args.experiment,
        &exp.cfg,
        "controller",
        &[
            "--plant-report".to_string(),
            plant_report.display().to_string(),
        ],
    );
    let mut controller_args = common_args;
    controller_args.extend([
        "--learner".to_string(),
        exp.learner.name().to_string(),
        "--trials".to_string(),
        exp.trials.to_string(),
        "--rerun".to_string(),
        exp.cfg.viewer.sink.clone(),
        "--report".to_string(),
        controller_report.display().to_string(),
    ]);
    if args.run.resume {
        controller_args.push("--resume".to_string());
    }
    if args.run.all_trials {
        controller_args.push("--all-trials".to_string());
    }

    let mut plant = if remote {
        outln!(
            "launch: scenario {}, learner {}, {}, instance {instance}: starting the controller \
             and the bridge to the plant's host (link {link})",
            exp.scenario,
            exp.learner.name(),
            mode.name()
        );
        ChildProc::spawn("bridge", &programs.bridge, &bridge_args, false)?
    } else {
        outln!(
            "launch: scenario {}, learner {}, {}, instance {instance}: starting the plant and the controller",
            exp.scenario,
            exp.learner.name(),
            mode.name()
        );
        ChildProc::spawn("plant", &programs.plant, &plant_args, false)?
    };
    let mut controller =
        ChildProc::spawn("controller", &programs.controller, &controller_args, true)?;
    let grace = Duration::from_secs_f64(exp.cfg.ipc.shutdown_timeout_s);
    // The client of the plant's shutdown, opened while the children start (opening a port
    // costs a few ms of file syncs; at the end it would delay the plant's exit by as much).
    // If it cannot be opened now, it is opened at the end.
    let mut shutdown_client = TrialClient::open(&node, &instance).ok();

    let mut interrupted = false;
    let mut plant_first = false;
    loop {
        // The flag first: a terminal's SIGINT reaches the children too, and a plant that
        // exits on it is part of the interruption, not a failure.
        if ipc::termination_requested(&node) {
            interrupted = true;
            errln!("launch: interrupted; stopping both processes");
            controller.terminate();
            plant.terminate();
            controller.wait_or_kill(grace)?;
            break;
        }
        if controller.exited()? {
            break;
        }
        if plant.exited()? {
            interrupted = ipc::termination_requested(&node);
            plant_first = !interrupted;
            if plant_first && remote {
                errln!(
                    "launch: the bridge to the plant's host (link {link}) exited ({}) before \
                     the controller: the link to the plant is down; stopping the controller",
                    plant.describe()
                );
            } else if plant_first {
                errln!(
                    "launch: the plant exited ({}) before the controller; stopping the controller",
                    plant.describe()
                );
            }
            controller.terminate();
            controller.wait_or_kill(grace)?;
            break;
        }
        std::thread::sleep(POLL);
    }
    let mut plant_killed = false;
    if !plant.exited()? {
        let shut_down =
            !interrupted && shutdown_plant(&node, &instance, shutdown_client.take(), grace);
        if remote && !shut_down {
            // The bridge ends by itself only after the plant's shutdown.
            plant.terminate();
        }
        plant_killed = plant.wait_or_kill(grace)?;
    }
    controller.join_output(grace);
    plant.join_output(grace);

    let plant_rep: Option<PlantReport> = read_report(&plant_report, "plant");
    let controller_rep: Option<ControllerReport> = read_report(&controller_report, "controller");
    let plant_pid = match (&plant_rep, remote) {
        (Some(p), true) => p.pid,
        _ => plant.pid(),
    };
    let pids = (std::process::id(), plant_pid, controller.pid());
    let ok = plant.success()
        && controller.success()
        && !plant_killed
        && !plant_first
        && !interrupted
        && plant_rep.is_some()
        && controller_rep.is_some();
    let status = if interrupted {
        Status::Interrupted
    } else if ok {
        Status::Success
    } else {
        Status::Failure
    };
    if let (Some(p), Some(c)) = (&plant_rep, &controller_rep) {
        let summary = Summary::new(
            c,
            p,
            Processes {
                instance: instance.clone(),
                launch_pid: pids.0,
                plant_pid: pids.1,
                controller_pid: pids.2,
            },
        );
        out!("{}", summary_text(&summary));
        if let Some(path) = &args.summary {
            write_json(path, &summary)
                .with_context(|| format!("writing the summary {}", path.display()))?;
            outln!("launch: summary written to {}", path.display());
        }
    }
    let plant_name = if remote { "bridge" } else { "plant" };
    outln!(
        "launch: processes: launch pid {}, {plant_name} pid {} ({}), controller pid {} ({})",
        pids.0,
        plant.pid(),
        plant.describe(),
        pids.2,
        controller.describe()
    );
    if remote && plant_rep.is_some() {
        outln!("launch: the plant (pid {plant_pid}) ran on the other host, over link {link}");
    }
    if status == Status::Failure {
        errln!(
            "launch: failed ({plant_name} {}, controller {}{}{})",
            plant.describe(),
            controller.describe(),
            if interrupted { ", interrupted" } else { "" },
            if plant_rep.is_none() || controller_rep.is_none() {
                ", a report is missing"
            } else {
                ""
            }
        );
    }
    Ok(status)
}

/// The launcher's iceoryx2 node, with iceoryx2's SIGINT/SIGTERM handler installed (polled
/// by the caller) and a closed terminal (SIGHUP) taken as SIGTERM; refuses an instance whose
/// plant is already serving.
fn launcher_node(instance: &str) -> Result<ipc::IpcNode> {
    let node = ipc::make_node(&format!("tol-launch-{}", std::process::id()))?;
    let _ = ipc::termination_requested(&node);
    common::runtime::hangup_as_termination();
    if plant_serving(&node, instance)? {
        bail!(
            "a plant is already running on instance `{instance}` (another launch?); \
             choose another with --instance NAME"
        );
    }
    Ok(node)
}

/// Whether a plant already serves the trial service of `instance` (checked before starting
/// ours: its controller would otherwise talk to the other run's plant).
fn plant_serving(node: &ipc::IpcNode, instance: &str) -> Result<bool> {
    use iceoryx2::service::port_factory::PortFactory as _;
    let _ = ipc::cleanup_dead_nodes();
    let service = ipc::trial_service(node, instance)?;
    Ok(service.dynamic_config().number_of_servers() > 0)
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

/// The arguments of `launch bridge` for `side`, from the resolved configuration.
/// `--config` (if given), `--scenario`, `--mode`, `--instance`: what picks the experiment,
/// for a child process (plant, controller).
fn experiment_args(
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

fn bridge_args(exp: &ExperimentArgs, cfg: &Config, side: &str, extra: &[String]) -> Vec<String> {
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
    let mut plant = ChildProc::spawn("plant", &programs.plant, &plant_args, false)?;
    let mut bridge = ChildProc::spawn("bridge", &programs.bridge, &bridge_args, false)?;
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
            bridge = ChildProc::spawn("bridge", &programs.bridge, &bridge_args, false)?;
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

fn read_report<T: serde::de::DeserializeOwned>(path: &Path, who: &str) -> Option<T> {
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

fn per_tick(n: u64, ticks: u64) -> f64 {
    if ticks == 0 {
        0.0
    } else {
        n as f64 / ticks as f64
    }
}

/// The loop figures printed after the controller's table.
pub fn summary_text(s: &Summary) -> String {
    let lp = &s.loop_;
    let mut out = format!(
        "loop ({}, {} Hz): {} ticks, {} late commands ({} stale dropped), {} refused, {} watchdog trips, {} faults",
        s.mode.name(),
        lp.rate_hz,
        lp.ticks,
        lp.late_commands,
        lp.stale_commands,
        lp.refused_commands,
        lp.watchdog_trips,
        lp.faults
    );
    if s.mode == Mode::Realtime {
        out += &format!(", {} overruns", lp.overruns);
    }
    out.push('\n');
    let row = |name: &str, q: &Percentiles| {
        format!(
            "  {name:<18} p50 {:8.1} us   p99 {:8.1} us   max {:8.1} us   ({} samples)\n",
            q.p50, q.p99, q.max, q.count
        )
    };
    if let Some(period) = &lp.tick_period_us {
        out += &row("tick period", period);
    }
    out += &row("tick -> command", &lp.tick_to_command_us);
    out += &row("controller compute", &lp.controller_compute_us);
    out += &row("controller tick", &lp.controller_tick_us);
    out += &row("plant tick", &lp.plant_tick_us);
    let (pa, ca) = (&lp.allocations.plant, &lp.allocations.controller);
    if pa.measured && ca.measured {
        out += &format!(
            "  heap allocations   plant: ours {} in {} ticks, iceoryx2 {:.2} per sample sent; \
             controller: ours {} in {} ticks, iceoryx2 {:.2} per command sent, \
             TrialController::step {:.2} per tick\n",
            pa.ours + pa.lib,
            pa.ticks,
            per_tick(pa.ipc_send, pa.sends),
            ca.ours,
            ca.ticks,
            per_tick(ca.ipc_send, ca.sends),
            per_tick(ca.lib, ca.ticks),
        );
    }
    let cpu = |c: Option<usize>| c.map_or_else(|| "unpinned".to_string(), |c| format!("CPU {c}"));
    out += &format!(
        "  control threads    plant {}, controller {} (loop.cpus)\n",
        cpu(lp.rt.plant.cpu),
        cpu(lp.rt.controller.cpu)
    );
    out
}
