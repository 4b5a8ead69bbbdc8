//! Helpers of the system tests: find the real binaries next to the test executable, start
//! them in their own process group, kill the whole group on timeout or drop, give each test
//! its own iceoryx2 instance and working directory.
//!
//! The binaries are `target/<profile>/{launch,plant,controller}`: `cargo test --release
//! --workspace` builds them (the controller and plant crates have integration tests, which
//! makes cargo build their binaries first).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Error type of the helpers and tests.
pub type TestError = Box<dyn std::error::Error>;

/// The system tests of one test binary run one at a time (each starts two processes, and
/// the machine has two cores).
pub static SERIAL: Mutex<()> = Mutex::new(());

/// Takes [`SERIAL`] (a panicked test does not poison the others).
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// An instance name no other test (or run) uses.
pub fn unique(tag: &str) -> String {
    format!(
        "tol-st-{}-{}-{tag}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// A workspace binary, next to the test executable's `deps/` directory.
pub fn bin(name: &str) -> Result<PathBuf, TestError> {
    let exe = std::env::current_exe()?;
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .ok_or("test executable has no target directory")?;
    let path = dir.join(name);
    if path.exists() {
        Ok(path)
    } else {
        Err(format!(
            "{} not found: build the workspace first (cargo test --release --workspace builds it)",
            path.display()
        )
        .into())
    }
}

/// A scratch directory, removed on drop.
#[derive(Debug)]
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// A fresh directory under the system temp dir.
    pub fn new(tag: &str) -> Result<Self, TestError> {
        let dir = std::env::temp_dir().join(unique(tag));
        std::fs::create_dir_all(&dir)?;
        Ok(Self(dir))
    }

    /// A path inside it.
    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// What a finished process left.
#[derive(Debug)]
pub struct Finished {
    /// Exit status.
    pub status: ExitStatus,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

impl Finished {
    /// Fails with both outputs unless it exited 0.
    pub fn check(self, what: &str) -> Result<Self, TestError> {
        self.check_codes(what, &[0])
    }

    /// Fails with both outputs unless the experiment ran: exit 0 (it learned a motion) or 2
    /// (it ran, but learned none within its trials: what a test that runs a few trials on
    /// purpose expects).
    pub fn check_ran(self, what: &str) -> Result<Self, TestError> {
        self.check_codes(what, &[0, 2])
    }

    /// The exit code, if the process exited (rather than died of a signal).
    pub fn code(&self) -> Option<i32> {
        self.status.code()
    }

    fn check_codes(self, what: &str, codes: &[i32]) -> Result<Self, TestError> {
        if self.status.code().is_some_and(|c| codes.contains(&c)) {
            Ok(self)
        } else {
            Err(format!(
                "{what} failed ({}):\n--- stdout\n{}\n--- stderr\n{}",
                self.status, self.stdout, self.stderr
            )
            .into())
        }
    }
}

/// A process in its own process group; the group is killed on drop unless it finished.
#[derive(Debug)]
pub struct Proc {
    child: Option<Child>,
    readers: Vec<std::thread::JoinHandle<String>>,
}

impl Proc {
    /// Starts `program args` in `dir`, stdout and stderr captured.
    pub fn start(program: &Path, args: &[&str], dir: &Path) -> Result<Self, TestError> {
        Self::start_env(program, args, dir, &[])
    }

    /// [`Proc::start`] with extra environment variables (e.g. another iceoryx2 domain).
    pub fn start_env(
        program: &Path,
        args: &[&str],
        dir: &Path,
        env: &[(&str, &str)],
    ) -> Result<Self, TestError> {
        use std::os::unix::process::CommandExt as _;
        let mut child = Command::new(program)
            .args(args)
            .envs(env.iter().copied())
            .current_dir(dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0)
            .spawn()?;
        let mut readers = Vec::new();
        for pipe in [
            child
                .stdout
                .take()
                .map(|p| Box::new(p) as Box<dyn Read + Send>),
            child
                .stderr
                .take()
                .map(|p| Box::new(p) as Box<dyn Read + Send>),
        ]
        .into_iter()
        .flatten()
        {
            readers.push(std::thread::spawn(move || {
                let mut pipe = pipe;
                let mut text = String::new();
                let _ = pipe.read_to_string(&mut text);
                text
            }));
        }
        Ok(Self {
            child: Some(child),
            readers,
        })
    }

    /// Its pid.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    fn kill_group(child: &mut Child) {
        if let Ok(pid) = libc::pid_t::try_from(child.id()) {
            // SAFETY: kill(2) on the process group we created for this child.
            unsafe {
                libc::kill(-pid, libc::SIGKILL);
            }
        }
        let _ = child.kill();
        let _ = child.wait();
    }

    /// Waits for the exit (killing the group after `timeout`) and collects the output.
    pub fn finish(mut self, timeout: Duration) -> Result<Finished, TestError> {
        let mut child = self.child.take().ok_or("already finished")?;
        let start = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait()? {
                break status;
            }
            if start.elapsed() > timeout {
                Self::kill_group(&mut child);
                let out: Vec<String> = self
                    .readers
                    .drain(..)
                    .map(|r| r.join().unwrap_or_default())
                    .collect();
                return Err(format!(
                    "process did not exit within {timeout:?}; killed. Output:\n{}",
                    out.join("\n---\n")
                )
                .into());
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let mut out = self.readers.drain(..).map(|r| r.join().unwrap_or_default());
        Ok(Finished {
            status,
            stdout: out.next().unwrap_or_default(),
            stderr: out.next().unwrap_or_default(),
        })
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            Self::kill_group(&mut child);
        }
    }
}

/// Runs `launch args` in `dir` to completion (at most `timeout`).
pub fn launch(args: &[&str], dir: &Path, timeout: Duration) -> Result<Finished, TestError> {
    Proc::start(&bin("launch")?, args, dir)?.finish(timeout)
}

/// Reads a JSON file.
pub fn read_json(path: &Path) -> Result<serde_json::Value, TestError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
}

/// A `plant` and a `controller` started on their own (as in two terminals), on a fresh
/// instance, each writing its report into the test's directory.
#[derive(Debug)]
pub struct Standalone {
    /// The plant process.
    pub plant: Proc,
    /// The controller process.
    pub controller: Proc,
    /// Where the plant writes its report.
    pub plant_report: PathBuf,
    /// Where the controller writes its report.
    pub controller_report: PathBuf,
    /// The instance both run on.
    pub instance: String,
}

impl Standalone {
    /// Starts `plant --mode MODE` and `controller --mode MODE controller_args...` in `dir`.
    pub fn start(
        dir: &TempDir,
        tag: &str,
        mode: &str,
        controller_args: &[&str],
    ) -> Result<Self, TestError> {
        let instance = unique(tag);
        let plant_report = dir.join("plant.json");
        let controller_report = dir.join("controller.json");
        let common = ["--mode", mode, "--instance", &instance, "--report"];
        let mut plant_args = common.to_vec();
        plant_args.push(plant_report.to_str().ok_or("utf8")?);
        let plant = Proc::start(&bin("plant")?, &plant_args, &dir.0)?;
        let mut args = common.to_vec();
        args.push(controller_report.to_str().ok_or("utf8")?);
        args.extend_from_slice(controller_args);
        let controller = Proc::start(&bin("controller")?, &args, &dir.0)?;
        Ok(Self {
            plant,
            controller,
            plant_report,
            controller_report,
            instance,
        })
    }
}

/// Generous bound for one lockstep learning launch (they take a few seconds).
pub const LOCKSTEP_TIMEOUT: Duration = Duration::from_secs(180);

/// The trials of `scenario` with `learner` in the in-process runner
/// (`controller::experiment::run_in_process`, lockstep, the built-in configuration): what a
/// lockstep run over the processes must reproduce bit for bit.
pub fn in_process(
    scenario: &str,
    learner: common::learning::LearnerKind,
    trials: Option<u32>,
) -> Result<Vec<common::learning::TrialOutcome>, TestError> {
    in_process_with(common::config::DEFAULT_CONFIG, scenario, learner, trials)
}

/// [`in_process`] with the configuration `config_text` (what a `launch.toml` in the run's
/// directory holds).
pub fn in_process_with(
    config_text: &str,
    scenario: &str,
    learner: common::learning::LearnerKind,
    trials: Option<u32>,
) -> Result<Vec<common::learning::TrialOutcome>, TestError> {
    use common::config::{Config, ExperimentArgs, Mode, RunArgs};
    let cfg = Config::from_toml(config_text, "launch.toml")?;
    let exp = controller::experiment::Experiment::new(
        cfg,
        &ExperimentArgs {
            scenario: Some(scenario.to_string()),
            mode: Some(Mode::Lockstep),
            ..ExperimentArgs::default()
        },
        &RunArgs {
            learner: Some(learner),
            trials,
            ..RunArgs::default()
        },
    )?;
    Ok(controller::experiment::run_in_process(&exp)?
        .into_iter()
        .map(|r| r.outcome)
        .collect())
}

/// `launch --mode lockstep --rerun off` of `scenario` with `learner` on `instance` in `dir`
/// (plus `extra` arguments): its summary, typed and as JSON. The run must succeed and print
/// its per-trial table (printed here too). The learning state file is per instance: a resumed
/// run must use the instance of the run it resumes.
pub fn run_lockstep_as(
    dir: &TempDir,
    instance: &str,
    scenario: &str,
    learner: &str,
    extra: &[&str],
) -> Result<(common::reports::Summary, serde_json::Value), TestError> {
    run_lockstep_output(dir, instance, scenario, learner, extra).map(|(s, v, _)| (s, v))
}

/// [`run_lockstep_as`], with the launch's standard output too.
pub fn run_lockstep_output(
    dir: &TempDir,
    instance: &str,
    scenario: &str,
    learner: &str,
    extra: &[&str],
) -> Result<(common::reports::Summary, serde_json::Value, String), TestError> {
    let summary = dir.join("summary.json");
    let summary_arg = summary.to_str().ok_or("utf8")?.to_string();
    let mut args = vec![
        "--mode",
        "lockstep",
        "--rerun",
        "off",
        "--scenario",
        scenario,
        "--learner",
        learner,
        "--instance",
        instance,
        "--summary",
        &summary_arg,
    ];
    args.extend_from_slice(extra);
    let out = launch(&args, &dir.0, LOCKSTEP_TIMEOUT)?.check_ran("launch")?;
    assert!(
        out.stdout.contains("per trial:"),
        "no table in:\n{}",
        out.stdout
    );
    println!("{}", out.stdout);
    Ok((
        common::reports::Summary::read(&summary)?,
        read_json(&summary)?,
        out.stdout,
    ))
}

/// The pid of the `role` process (`plant`, `controller`, as its own binary or as `launch
/// ROLE`) of `instance`, from `/proc`.
pub fn pid_of(role: &str, instance: &str) -> Option<i64> {
    let own = bin(role).ok()?;
    let launch = bin("launch").ok()?;
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i64>() else {
            continue;
        };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmdline
            .split(|&b| b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let exe = args.first().map(PathBuf::from);
        let is_role = exe.as_ref() == Some(&own)
            || (exe.as_ref() == Some(&launch) && args.get(1).map(String::as_str) == Some(role));
        if is_role && args.iter().any(|a| a == instance) {
            return Some(pid);
        }
    }
    None
}

/// Waits until the plant of `instance` (in this process's iceoryx2 domain) publishes a sample
/// of trial `trial` on `tol/observe/state`, as any observer sees it; returns when that trial
/// started on this host's clock (the sample's arrival less its plant time).
pub fn wait_for_trial(instance: &str, trial: u32, timeout: Duration) -> Result<Instant, TestError> {
    use common::ipc;
    let node = ipc::make_node(&format!("tol-st-watch-{}", std::process::id()))?;
    let subscriber = ipc::observe_state_service(&node, instance)?
        .subscriber_builder()
        .create()
        .map_err(|e| format!("observe subscriber: {e:?}"))?;
    let start = Instant::now();
    while start.elapsed() < timeout {
        while let Some(sample) = subscriber
            .receive()
            .map_err(|e| format!("observe receive: {e:?}"))?
        {
            let s = *sample.payload();
            if s.trial == trial {
                let t = Duration::try_from_secs_f64(s.plant_time).unwrap_or_default();
                return Ok(Instant::now() - t);
            }
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    Err(format!("trial {trial} of instance {instance} did not start within {timeout:?}").into())
}

/// `kill(pid, sig)`.
pub fn signal(pid: i64, sig: libc::c_int) -> Result<(), TestError> {
    let pid = libc::pid_t::try_from(pid)?;
    // SAFETY: kill(2) on a process (or, negative, a process group) this test started.
    if unsafe { libc::kill(pid, sig) } != 0 {
        return Err(format!("kill({pid}, {sig}): {}", std::io::Error::last_os_error()).into());
    }
    Ok(())
}
