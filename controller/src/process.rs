//! The controller process (`controller` binary, and `launch controller`): loads the
//! experiment, opens the telemetry, runs the session against the plant (see
//! [`crate::session`]), and reports.
//!
//! # End
//! The table ([`format_table`]) and the reference / learned times on stdout, the report
//! (`--report PATH`) as JSON; telemetry closed on every path (the `.rrd` footer). With
//! `--shutdown-plant` it also sends `REQ_SHUTDOWN` (the launcher does that itself).

use crate::experiment::Experiment;
use crate::scene::push_static_telemetry;
use crate::session::{SessionOptions, SessionResult, run_session};
use crate::state::LearningState;
use crate::telemetry::{Sink, Telemetry, TelemetryOptions};
use anyhow::{Context, Result};
use clap::Parser;
use common::config::{ControlRole, ExperimentArgs, RunArgs};
use common::learning::{History, Learner, TrialRecord, format_table};
use common::reports::{ControllerEnd, ControllerReport, TelemetryReport, WakeReport};
use common::runtime::{InstanceLock, RoleEnd, check_writable, role_main, write_json};
use common::{errln, out, outln};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// `controller`: learns the switch points of a time-optimal motion, trial by trial, driving
/// the plant over iceoryx2.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "controller",
    about = "The controller process: drives the plant over iceoryx2 and learns the switch points trial by trial",
    long_about = None
)]
pub struct ControllerArgs {
    /// The experiment (configuration, scenario, mode, instance); the mode is for the report:
    /// the plant owns the clock.
    #[command(flatten)]
    pub experiment: ExperimentArgs,
    /// The learning run (learner, trials, telemetry sink, resume, all trials).
    #[command(flatten)]
    pub run: RunArgs,
    /// Learning state file (default: output.dir/<instance>-<scenario>-<learner>.json).
    #[arg(long)]
    pub state: Option<PathBuf>,
    /// Write the controller's report (trials, timing, allocations) to this JSON file.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Send REQ_SHUTDOWN to the plant at the end (the launcher does this itself).
    #[arg(long)]
    pub shutdown_plant: bool,
}

/// The descriptors the controller may hold at once: about 70 at its peak with a recording
/// (iceoryx2's segments, sockets and ports, the telemetry, the learning state, the report),
/// with room to spare.
const OPEN_FILES: u64 = 160;

/// Entry point of the `controller` binary and of `launch controller`.
pub fn main_with(args: impl IntoIterator<Item = OsString>) -> std::process::ExitCode {
    role_main(args, "controller", |a: &ControllerArgs| {
        run(a).map(|report| match report.end {
            ControllerEnd::Done => RoleEnd::Done,
            ControllerEnd::NotLearned => RoleEnd::NotLearned,
            ControllerEnd::Interrupted => RoleEnd::Interrupted,
            ControllerEnd::Fault => RoleEnd::Failed,
        })
    })
}

/// Runs the experiment against a plant on the instance; returns (and writes) the report.
pub fn run(args: &ControllerArgs) -> Result<ControllerReport> {
    common::runtime::ensure_open_files(OPEN_FILES, "controller")?;
    // Only this run's scenario is checked in depth (the launcher checked the whole file).
    let cfg = args
        .experiment
        .load_own()
        .context("loading the configuration")?;
    let exp = Experiment::new(cfg, &args.experiment, &args.run)?;
    // This process is the instance's controller (a second one is refused here, by name).
    let _lock = InstanceLock::acquire(&exp.cfg.ipc.instance, "controller")?;
    // The launcher's doorbell, if it started this controller (see `common::ipc::doorbell`).
    let wake = WakeReport {
        wait: exp.cfg.ipc.controller_wake,
        doorbell: common::ipc::doorbell::install_inherited()
            .context("the controller's wake-ups")?,
    };
    let state_path = args.state.clone().unwrap_or_else(|| exp.state_path());
    let (mut learner, mut history) = load_learning(args, &exp, &state_path)?;
    let resumed_trials = u32::try_from(history.trials.len()).unwrap_or(u32::MAX);
    announce(&exp, &wake, resumed_trials, &state_path);
    // Telemetry first: its threads must not inherit a real-time policy.
    let (sink, options) = telemetry_setup(&exp, resumed_trials)?;
    check_outputs(args, &state_path, &sink, &options)?;
    let mut telemetry = Telemetry::start(&sink, &options).context("starting the telemetry")?;
    push_static_telemetry(&mut telemetry, &exp)?;
    let result = run_session(
        &exp,
        &exp.cfg.ipc.instance,
        SessionOptions {
            all_trials: args.run.all_trials,
            shutdown_plant: args.shutdown_plant,
        },
        (&mut learner, &mut history),
        &state_path,
        &mut telemetry,
    );
    let recording = close_telemetry(telemetry, &sink);
    let session = result?;
    let ended = Ended {
        session,
        recording,
        wake,
        resumed_trials,
    };
    let report = build_report(&exp, &learner, &history, ended)?;
    out!("{}", final_text(&report, &history, &exp));
    if let Some(rrd) = &report.telemetry.rrd {
        outln!("telemetry: recording saved to {rrd} (open it with: rerun {rrd})");
    }
    if let Some(path) = &args.report {
        write_json(path, &report)?;
    }
    Ok(report)
}

/// The learner and the history to go on from: the saved learning state with `--resume`, a
/// new learner otherwise.
fn load_learning(
    args: &ControllerArgs,
    exp: &Experiment,
    state_path: &Path,
) -> Result<(Learner, History)> {
    Ok(if args.run.resume {
        let state = LearningState::load(state_path, exp)?;
        (state.learner, state.history)
    } else {
        (exp.new_learner()?, History::default())
    })
}

/// Says what this controller runs (and from which trial it resumes).
fn announce(exp: &Experiment, wake: &WakeReport, resumed_trials: u32, state_path: &Path) {
    outln!(
        "controller: scenario {}, learner {}, {}, instance {}, pid {}; reference optimum {:.6} s; wake-ups: {}",
        exp.scenario,
        exp.learner.name(),
        exp.cfg.loop_.mode.name(),
        exp.cfg.ipc.instance,
        std::process::id(),
        exp.profile.time,
        wake
    );
    if resumed_trials > 0 {
        outln!(
            "controller: resuming after trial {resumed_trials} from {}",
            state_path.display()
        );
    }
}

/// The telemetry's sink and its options: the recording's name, the fallback `.rrd`, and the
/// CPUs to keep off.
fn telemetry_setup(exp: &Experiment, resumed_trials: u32) -> Result<(Sink, TelemetryOptions)> {
    let mode = exp.cfg.loop_.mode;
    let sink: Sink = exp
        .cfg
        .viewer
        .sink
        .parse()
        .with_context(|| format!("telemetry sink `{}`", exp.cfg.viewer.sink))?;
    let options = TelemetryOptions {
        application_id: "tol".to_string(),
        recording_name: Some(format!(
            "{} {} {}",
            exp.scenario,
            exp.learner.name(),
            mode.name()
        )),
        fallback_rrd: exp.fallback_rrd(resumed_trials),
        // The control threads' CPUs (this process's and the plant's, as each pins itself):
        // the telemetry keeps off them.
        avoid_cpus: {
            let last = common::runtime::last_allowed_cpu();
            [ControlRole::Plant, ControlRole::Controller]
                .into_iter()
                .filter_map(|role| exp.cfg.loop_.cpus.cpu_of(role, mode, &exp.cfg.ipc, last))
                .collect()
        },
        ..TelemetryOptions::default()
    };
    Ok((sink, options))
}

/// Checks everything this run writes, before the robot moves.
fn check_outputs(
    args: &ControllerArgs,
    state_path: &Path,
    sink: &Sink,
    options: &TelemetryOptions,
) -> Result<()> {
    let mut outputs = vec![state_path.to_path_buf(), options.fallback_rrd.clone()];
    outputs.extend(args.report.clone());
    if let Sink::Save(path) = sink {
        outputs.push(path.clone());
    }
    for path in &outputs {
        check_writable(path).with_context(|| format!("output {}", path.display()))?;
    }
    Ok(())
}

/// Closes the telemetry; its part of the report. The recording is said to be saved only if
/// it is there now: a folder removed during the run takes the file with it while the sink
/// still writes to it.
fn close_telemetry(telemetry: Telemetry, sink: &Sink) -> TelemetryReport {
    let written = telemetry.rrd_path().map(Path::to_path_buf);
    let dropped = telemetry.close();
    let (rrd, rrd_lost) = match written {
        Some(p) => match std::fs::metadata(&p) {
            Ok(m) if m.len() > 0 => (Some(p.display().to_string()), None),
            Ok(_) => (None, Some(format!("{}: empty", p.display()))),
            Err(e) => (None, Some(format!("{}: {e}", p.display()))),
        },
        None => (None, None),
    };
    if let Some(lost) = &rrd_lost {
        errln!(
            "telemetry: the recording was lost: {lost} (was its folder removed during the run?)"
        );
    }
    TelemetryReport {
        sink: sink.to_string(),
        rrd,
        dropped,
        rrd_lost,
    }
}

/// What the run brings to its report besides the experiment and the learning.
struct Ended {
    session: SessionResult,
    recording: TelemetryReport,
    wake: WakeReport,
    resumed_trials: u32,
}

/// The controller's report: the learned time against both optima, the trials, the loop's
/// figures and how the run ended.
fn build_report(
    exp: &Experiment,
    learner: &Learner,
    history: &History,
    ended: Ended,
) -> Result<ControllerReport> {
    let Ended {
        session,
        recording,
        wake,
        resumed_trials,
    } = ended;
    let learned = history.learned(exp.beta);
    let optimal = exp.profile.time;
    let plant_optimal = plant_optimal(exp);
    let noise = exp.cfg.scenario(&exp.scenario)?.plant_noise.clone();
    // Converged only if the last trial was a motion too: "converged" is never said over a
    // failed trial.
    let last_failed = history.trials.last().is_some_and(|t| t.failed());
    let converged = learner.converged() && !last_failed;
    let end = end_of(&session, converged);
    Ok(ControllerReport {
        pid: std::process::id(),
        scenario: exp.scenario.clone(),
        mode: exp.cfg.loop_.mode,
        learner: exp.learner,
        instance: exp.cfg.ipc.instance.clone(),
        optimal_time_s: optimal,
        learned_time_s: learned.map(|t| t.outcome.time_s),
        learned_trial: learned.map(|t| t.outcome.trial),
        gap_percent: learned.map(|t| 100.0 * (t.outcome.time_s / optimal - 1.0)),
        plant_optimal_time_s: plant_optimal,
        plant_gap_percent: plant_optimal
            .zip(learned)
            .map(|(p, t)| 100.0 * (t.outcome.time_s / p - 1.0)),
        plant_noise: noise.any().then_some(noise),
        converged,
        resumed_trials,
        trials: history.trials.clone(),
        compute_us: session.compute.percentiles(),
        tick_us: session.tick.percentiles(),
        allocations: session.meter.report(),
        spin_window: session.spin_window,
        telemetry: recording,
        rt: session.rt,
        wake,
        end,
    })
}

/// The plant's own optimum: a figure of the report, never a reason to lose it (a plant model
/// with no feasible motion, a heavy mismatch, has none).
fn plant_optimal(exp: &Experiment) -> Option<f64> {
    match crate::plan::plant_optimal_time(&exp.cfg, &exp.scenario, exp.cfg.reference.grid) {
        Ok(p) => p,
        Err(e) => {
            errln!("controller: the plant's own optimum is not defined: {e:#}");
            None
        }
    }
}

/// How the run ended: interrupted, on a plant fault, learned, or not.
fn end_of(session: &SessionResult, converged: bool) -> ControllerEnd {
    if session.interrupted {
        ControllerEnd::Interrupted
    } else if session.faulted {
        ControllerEnd::Fault
    } else if converged {
        ControllerEnd::Done
    } else {
        ControllerEnd::NotLearned
    }
}

/// The table and the summary lines printed at the end.
pub fn final_text(report: &ControllerReport, history: &History, exp: &Experiment) -> String {
    let mut out = String::new();
    out += &format!(
        "\n{} with the {} learner ({}), per trial:\n",
        report.scenario,
        report.learner.name(),
        report.mode.name()
    );
    out += &format_table(&history.rows);
    out += &times_text(report, exp);
    let failed: Vec<&TrialRecord> = history.trials.iter().filter(|t| t.failed()).collect();
    out += &failures_text(&failed);
    let last_failed = history.trials.last().is_some_and(|t| t.failed());
    out += &format!(
        "trials used         {} of {} ({} failed), converged: {}\n",
        history.trials.len(),
        exp.trials,
        failed.len(),
        if report.converged {
            "yes"
        } else if last_failed {
            "no (the last trial failed)"
        } else {
            "no"
        }
    );
    if !report.converged && report.end == ControllerEnd::NotLearned {
        out += "result              no motion learned (exit status 2)\n";
    }
    out
}

/// The reference optimum, the learned time, the plant's own optimum and the plant's noise.
fn times_text(report: &ControllerReport, exp: &Experiment) -> String {
    let mut out = format!(
        "reference optimum   {:.6} s (the controller's model, grid {})\n",
        report.optimal_time_s, exp.cfg.reference.grid
    );
    match (
        report.learned_time_s,
        report.learned_trial,
        report.gap_percent,
    ) {
        (Some(t), Some(k), Some(gap)) => {
            out +=
                &format!("learned time        {t:.6} s (trial {k}), {gap:+.3} % vs the optimum\n");
        }
        _ => {
            out += &format!(
                "learned time        none yet (no trial stopped within beta = {} without contact)\n",
                exp.beta
            );
        }
    }
    if let Some(p) = report.plant_optimal_time_s {
        out += &format!(
            "plant's optimum     {p:.6} s (the plant's own model){}\n",
            report
                .plant_gap_percent
                .map(|g| format!(", learned {g:+.3} % vs it"))
                .unwrap_or_default()
        );
    }
    if let Some(n) = &report.plant_noise {
        out += &format!(
            "plant noise         q {:.1e} rad, qd {:.1e} rad/s, delay {} ticks, ripple {} (seed {})\n",
            n.q_std, n.qd_std, n.delay_ticks, n.ripple, n.seed
        );
    }
    out
}

/// One line a failed trial: the first few failures, and the last (a long run that fails
/// throughout says the same thing thirty times).
fn failures_text(failed: &[&TrialRecord]) -> String {
    const SHOWN: usize = 4;
    let mut out = String::new();
    for (k, t) in failed.iter().enumerate() {
        if k < SHOWN || k + 1 == failed.len() {
            out += &format!(
                "trial {:<3} failed    {}: {}\n",
                t.outcome.trial,
                t.end.describe(),
                t.outcome.failure.as_deref().unwrap_or("")
            );
        } else if k == SHOWN {
            out += &format!(
                "...                 ({} more failed trials)\n",
                failed.len() - SHOWN - 1
            );
        }
    }
    out
}
