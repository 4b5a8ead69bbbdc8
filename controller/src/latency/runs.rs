//! The real loop: `launch` runs (this binary started as `latency launch ...`, which is the
//! `launch` command line, whose plant and controller are this binary again in their roles),
//! in a scratch directory, their output in a log file there. What they measure comes from the
//! plant's report (`output.dir/<instance>-plant.report.json`): percentiles and distributions.

use super::measurement::Measurement;
use anyhow::{Context, Result, bail};
use common::reports::PlantReport;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// One `launch` run and what its plant measured.
#[derive(Debug, Clone)]
pub struct LoopRun {
    /// From a sample's publication to the command answering it.
    pub tick_to_command: Measurement,
    /// Realtime: the tick period.
    pub period: Option<Measurement>,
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
}

/// Runs `exe launch` with `spec` on the default scenario (the paper's line with the paper's
/// law), with `config` if given.
pub fn run(exe: &Path, config: Option<&Path>, spec: &RunSpec<'_>) -> Result<LoopRun> {
    let instance = format!("tol-latency-{}-{}", std::process::id(), spec.tag);
    let dir = std::env::temp_dir().join(&instance);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let log_path = dir.join("launch.log");
    let log = std::fs::File::create(&log_path)?;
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
        &instance,
    ])
    .current_dir(&dir)
    .stdin(Stdio::null())
    .stdout(log.try_clone()?)
    .stderr(log);
    let status = cmd.status().context("running launch")?;
    if !status.success() {
        let text = std::fs::read_to_string(&log_path).unwrap_or_default();
        bail!(
            "launch --mode {} ({}) failed ({status}); its output:\n{text}",
            spec.mode,
            spec.tag
        );
    }
    let report_path = dir
        .join("tol-runs")
        .join(format!("{instance}-plant.report.json"));
    let text = std::fs::read_to_string(&report_path)
        .with_context(|| format!("reading {}", report_path.display()))?;
    let report: PlantReport = serde_json::from_str(&text)
        .with_context(|| format!("parsing {}", report_path.display()))?;
    let mut tick_to_command = Measurement::from_percentiles(
        &report.tick_to_command_us,
        report.tick_to_command_cdf.clone(),
    );
    tick_to_command.late_commands = Some(report.counters.late_commands);
    tick_to_command.ticks = Some(report.counters.ticks);
    let period = report.tick_period_us.map(|p| {
        let mut m =
            Measurement::from_percentiles(&p, report.tick_period_cdf.clone().unwrap_or_default());
        m.ticks = Some(report.counters.ticks);
        m
    });
    let _ = std::fs::remove_dir_all(&dir);
    Ok(LoopRun {
        tick_to_command,
        period,
    })
}

/// `./launch.toml` as an absolute path, if there is one (the runs happen elsewhere).
pub fn local_config() -> Option<PathBuf> {
    let p = Path::new("launch.toml");
    p.exists().then(|| p.canonicalize().ok()).flatten()
}
