//! The real loop: `launch` runs (this binary started as `latency launch ...`, which is the
//! `launch` command line, whose plant and controller are this binary again in their roles),
//! in a scratch directory, their output in a log file there. What they measure comes from the
//! plant's report (`output.dir/<instance>-plant.report.json`: percentiles and distributions)
//! and the controller's (`<instance>-controller.report.json`: its compute per tick).
//! [`lockstep_speed`]: how much faster than real time lockstep runs, wall clock of the whole
//! `launch` (start-up and shutdown included, as a user sees it) against the robot time of its
//! ticks, for each way the two processes can wait for each other.

use super::measurement::Measurement;
use anyhow::{Context, Result, bail};
use common::config::{Config, CpuPlacement, WakeMode};
use common::reports::{ControllerReport, PlantReport};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// One `launch` run and what its plant measured.
#[derive(Debug, Clone)]
pub struct LoopRun {
    /// From a sample's publication to the command answering it.
    pub tick_to_command: Measurement,
    /// Realtime: the tick period.
    pub period: Option<Measurement>,
    /// The plant's simulation tick (the publish excluded).
    pub plant_tick: Measurement,
    /// The controller's compute per tick (wake-up to the command built).
    pub controller_compute: Measurement,
    /// Wall-clock time of the whole `launch`, s.
    pub wall_s: f64,
    /// Robot time integrated: ticks / rate, s.
    pub robot_s: f64,
}

/// The launch options of a run.
#[derive(Debug, Clone)]
pub struct RunSpec<'a> {
    /// `lockstep` or `realtime`.
    pub mode: &'a str,
    /// Trials to run (`--all-trials`: all of them, converged or not).
    pub trials: u32,
    /// Telemetry: `off`, or record to a file in the scratch directory.
    pub rerun: bool,
    /// A tag for the instance and the scratch directory.
    pub tag: &'a str,
    /// The scenario (`None`: the configuration's default).
    pub scenario: Option<&'a str>,
}

/// Runs `exe launch` with `spec` on the default scenario (the paper's line with the paper's
/// law), with `config` if given.
pub fn run(exe: &Path, config: Option<&Path>, spec: &RunSpec<'_>) -> Result<LoopRun> {
    let instance = format!("tol-latency-{}-{}", std::process::id(), spec.tag);
    let dir = std::env::temp_dir().join(&instance);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let log_path = dir.join("launch.log");
    let mut cmd = launch_command(exe, config, spec, (&instance, &dir), &log_path)?;
    let started = Instant::now();
    let status = cmd.status().context("running launch")?;
    let wall_s = started.elapsed().as_secs_f64();
    // A run of a few trials need not learn a motion (exit 2): its loop is what is measured.
    let ran =
        status.success() || status.code() == Some(i32::from(common::runtime::EXIT_NOT_LEARNED));
    if !ran {
        let text = std::fs::read_to_string(&log_path).unwrap_or_default();
        bail!(
            "launch --mode {} ({}) failed ({status}); its output:\n{text}",
            spec.mode,
            spec.tag
        );
    }
    let report: PlantReport = read_report(&dir, &instance, "plant")?;
    let controller: ControllerReport = read_report(&dir, &instance, "controller")?;
    let measured = loop_run(&report, &controller, wall_s);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(measured)
}

/// The `launch` command line of `spec` on `instance`, run in `dir`, its output to the file
/// `log_path` (created now).
fn launch_command(
    exe: &Path,
    config: Option<&Path>,
    spec: &RunSpec<'_>,
    (instance, dir): (&str, &Path),
    log_path: &Path,
) -> Result<Command> {
    let log = std::fs::File::create(log_path)?;
    let rrd = dir.join("telemetry.rrd");
    let trials = spec.trials.to_string();
    let sink = if spec.rerun {
        format!("save={}", rrd.display())
    } else {
        "off".to_string()
    };
    let mut cmd = Command::new(exe);
    cmd.arg("launch");
    if let Some(c) = config {
        cmd.arg("--config").arg(c);
    }
    cmd.args([
        "--mode",
        spec.mode,
        "--rerun",
        &sink,
        "--trials",
        &trials,
        "--all-trials",
        "--instance",
        instance,
    ])
    .current_dir(dir)
    .stdin(Stdio::null())
    .stdout(log.try_clone()?)
    .stderr(log);
    if let Some(s) = spec.scenario {
        cmd.args(["--scenario", s]);
    }
    Ok(cmd)
}

/// What the plant's and the controller's reports of a run measured, and its wall clock.
fn loop_run(report: &PlantReport, controller: &ControllerReport, wall_s: f64) -> LoopRun {
    let mut tick_to_command = Measurement::from_percentiles(
        &report.tick_to_command_us,
        report.tick_to_command_cdf.clone(),
    );
    tick_to_command.late_commands = Some(report.counters.late_commands);
    tick_to_command.ticks = Some(report.counters.ticks);
    tick_to_command.spin_window = controller.spin_window;
    let period = report.tick_period_us.map(|p| {
        let mut m =
            Measurement::from_percentiles(&p, report.tick_period_cdf.clone().unwrap_or_default());
        m.ticks = Some(report.counters.ticks);
        m
    });
    LoopRun {
        tick_to_command,
        period,
        plant_tick: Measurement::from_percentiles(&report.tick_us, Vec::new()),
        controller_compute: Measurement::from_percentiles(&controller.compute_us, Vec::new()),
        wall_s,
        robot_s: report.counters.ticks as f64 / report.rate_hz,
    }
}

/// The report `role` (`plant`, `controller`) of the run `instance` in `dir`.
fn read_report<T: serde::de::DeserializeOwned>(
    dir: &Path,
    instance: &str,
    role: &str,
) -> Result<T> {
    let path = dir
        .join("tol-runs")
        .join(format!("{instance}-{role}.report.json"));
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// One way of running lockstep, timed ([`lockstep_speed`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedRow {
    /// `event` (both wake-ups, `loop.cpus` auto: one shared CPU; the launcher's doorbell as
    /// configured, by default on), `event_iceoryx2` (the same with `ipc.doorbell = false`:
    /// iceoryx2's event socket), `event_unpinned` (`loop.cpus = "none"`), `spin` (both sides
    /// busy-poll, on two cores).
    pub wait: String,
    /// Runs timed.
    pub runs: usize,
    /// Wall clock of the whole `launch`: median, least, most, s.
    pub wall_median_s: f64,
    /// Least wall clock, s.
    pub wall_min_s: f64,
    /// Most wall clock, s.
    pub wall_max_s: f64,
    /// Robot time of a run (the same in every run: lockstep is deterministic), s.
    pub robot_s: f64,
    /// `robot_s / wall_median_s`.
    pub times_real_time: f64,
}

/// The scenario, learner and trials [`lockstep_speed`] runs: the paper circle, 30 trials
/// (`--all-trials`), the case.
pub const SPEED_SCENARIO: &str = "paper-circle";
/// Trials per timed run.
pub const SPEED_TRIALS: u32 = 30;

/// How a timed variant changes the configuration.
type Variant = fn(&mut Config);

/// Times `runs` lockstep runs of [`SPEED_SCENARIO`] for each wait (`event` with the
/// configuration's `loop.cpus`, the same without the doorbell, the same with `"none"`, and
/// `spin`), alternating between
/// them so that the machine's load falls on each alike. The variants are the configuration
/// in use (`config`, else the built-in one) with only those keys changed, written beside it
/// (relative file names in it keep their meaning) and removed afterwards.
pub fn lockstep_speed(exe: &Path, config: Option<&Path>, runs: usize) -> Result<Vec<SpeedRow>> {
    let base = Config::load_or_builtin(config).context("the configuration to time")?;
    let dir = variant_dir(config);
    let variants = speed_variants();
    let mut files = Vec::new();
    for (name, change) in &variants {
        files.push(write_variant(&base, &dir, name, *change)?);
    }
    let names = variants.map(|(name, _)| name);
    let timed = time_variants(exe, (&names, &files), runs);
    for f in &files {
        let _ = std::fs::remove_file(f);
    }
    timed
}

/// The waits [`lockstep_speed`] times, each as the change it makes to the configuration.
fn speed_variants() -> [(&'static str, Variant); 4] {
    [
        ("event", |c| {
            c.ipc.plant_wake = WakeMode::Event;
            c.ipc.controller_wake = WakeMode::Event;
        }),
        ("event_iceoryx2", |c| {
            c.ipc.plant_wake = WakeMode::Event;
            c.ipc.controller_wake = WakeMode::Event;
            c.ipc.doorbell = false;
        }),
        ("event_unpinned", |c| {
            c.ipc.plant_wake = WakeMode::Event;
            c.ipc.controller_wake = WakeMode::Event;
            c.loop_.cpus = CpuPlacement::None;
        }),
        ("spin", |c| {
            c.ipc.plant_wake = WakeMode::Spin;
            c.ipc.controller_wake = WakeMode::Spin;
        }),
    ]
}

/// Runs each variant (its `names`, its configuration `files`) `runs` times, one of each in
/// turn; a row per variant.
fn time_variants(
    exe: &Path,
    (names, files): (&[&str], &[PathBuf]),
    runs: usize,
) -> Result<Vec<SpeedRow>> {
    let mut walls = vec![Vec::new(); names.len()];
    let mut robot = vec![0.0; names.len()];
    for i in 0..runs {
        for (k, name) in names.iter().enumerate() {
            let tag = format!("speed-{name}-{i}");
            let r = run(
                exe,
                Some(&files[k]),
                &RunSpec {
                    mode: "lockstep",
                    trials: SPEED_TRIALS,
                    rerun: false,
                    tag: &tag,
                    scenario: Some(SPEED_SCENARIO),
                },
            )?;
            walls[k].push(r.wall_s);
            robot[k] = r.robot_s;
        }
    }
    Ok(names
        .iter()
        .zip(walls)
        .zip(robot)
        .map(|((name, w), robot_s)| speed_row(name, w, robot_s))
        .collect())
}

/// The row of the wait `name` from its runs' wall clocks `w` and the robot time of a run.
fn speed_row(name: &str, mut w: Vec<f64>, robot_s: f64) -> SpeedRow {
    w.sort_by(f64::total_cmp);
    let median = if w.is_empty() {
        f64::NAN
    } else if w.len() % 2 == 1 {
        w[w.len() / 2]
    } else {
        0.5 * (w[w.len() / 2 - 1] + w[w.len() / 2])
    };
    SpeedRow {
        wait: name.to_string(),
        runs: w.len(),
        wall_median_s: median,
        wall_min_s: w.first().copied().unwrap_or(f64::NAN),
        wall_max_s: w.last().copied().unwrap_or(f64::NAN),
        robot_s,
        times_real_time: robot_s / median,
    }
}

/// The folder of the variants of `config` (beside it: its relative file names keep their
/// meaning), the system's temporary folder for the built-in one.
fn variant_dir(config: Option<&Path>) -> PathBuf {
    config
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_else(std::env::temp_dir)
}

/// Writes `base` changed by `change` as `.tol-latency-<pid>-<name>.toml` in `dir`; its path.
fn write_variant(base: &Config, dir: &Path, name: &str, change: Variant) -> Result<PathBuf> {
    let mut cfg = base.clone();
    change(&mut cfg);
    let path = dir.join(format!(".tol-latency-{}-{name}.toml", std::process::id()));
    let text = toml::to_string(&cfg).context("writing a variant of the configuration")?;
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// [`run`] on the configuration in use (`config`, else the built-in one) with
/// `ipc.controller_wake = "spin"`: the controller busy-polls for each sample instead of
/// blocking on its event (a core spent on it; in realtime the plant's wait is its own).
pub fn run_controller_spinning(
    exe: &Path,
    config: Option<&Path>,
    spec: &RunSpec<'_>,
) -> Result<LoopRun> {
    run_changed(exe, config, spec, |c| {
        c.ipc.controller_wake = WakeMode::Spin
    })
}

/// [`run`] on the configuration in use with `ipc.controller_wake = "event"` and
/// `ipc.controller_spin_ahead_us = 0`: the controller blocks on its event for each sample
/// (a wake-up across CPUs), no busy-poll before it is due.
pub fn run_controller_blocking(
    exe: &Path,
    config: Option<&Path>,
    spec: &RunSpec<'_>,
) -> Result<LoopRun> {
    run_changed(exe, config, spec, |c| {
        c.ipc.controller_wake = WakeMode::Event;
        c.ipc.controller_spin_ahead_us = 0.0;
    })
}

/// [`run`] on the configuration in use (`config`, else the built-in one) changed by
/// `change`, written beside it for the run and removed afterwards.
fn run_changed(
    exe: &Path,
    config: Option<&Path>,
    spec: &RunSpec<'_>,
    change: Variant,
) -> Result<LoopRun> {
    let base = Config::load_or_builtin(config).context("the configuration to time")?;
    let file = write_variant(&base, &variant_dir(config), spec.tag, change)?;
    let r = run(exe, Some(&file), spec);
    let _ = std::fs::remove_file(&file);
    r
}

/// `./launch.toml` as an absolute path, if there is one (the runs happen elsewhere).
pub fn local_config() -> Option<PathBuf> {
    let p = Path::new("launch.toml");
    p.exists().then(|| p.canonicalize().ok()).flatten()
}
