//! The controller process (`controller` binary, and `launch controller`): wakes on each state
//! sample, answers it with a torque command, runs the trials, learns between them, persists
//! the learning state, prints the per-trial table.
//!
//! # Per tick (the 1 kHz path)
//! Wait for the next sample of the running trial ([`ipc.controller_wake`](common::config::IpcConfig::controller_wake));
//! drain the diagnostics published with it (the plant publishes them first) into
//! [`TrialController::observe_deviation`]; [`TrialController::step`] estimates `(s, sdot)`,
//! picks the phase and the torque; push one [`Tick`] to the telemetry channel (and a
//! [`Pose`] every [`POSE_EVERY`] ticks); send the command. That is `run_trial`'s order, so a
//! lockstep run is bit-identical to it. Nothing on this path allocates, prints, locks or
//! calls rerun: counted per tick by [`AllocMeter`] (iceoryx2's calls apart) and reported.
//!
//! # Per trial
//! `REQ_RESET` to the path start at rest, `REQ_START`, ticks until the trial controller
//! reports the stop (`sdot <= 0`), `loop.max_trial_s`, a sample flagged fault or watchdog, no
//! sample for `ipc.peer_timeout_s`, or a signal; then `REQ_STOP`. Between trials: the table
//! row, the learner's update, the learning state written to
//! `output.dir/<scenario>-<learner>.json` (`--resume` continues from it), telemetry of the
//! trial (its switch points and end), a progress line on stderr.
//!
//! # End
//! The table ([`format_table`]) and the reference / learned times on stdout, the report
//! (`--report PATH`) as JSON; telemetry closed on every path (the `.rrd` footer). With
//! `--shutdown-plant` it also sends `REQ_SHUTDOWN` (the launcher does that itself).

use crate::experiment::{Experiment, Flow, History, Overrides, TrialEnd, TrialRecord, learn};
use crate::telemetry::{self, Event, Pose, Sink, Telemetry, TelemetryOptions, Tick};
use anyhow::{Context, Result, bail};
use clap::Parser;
use common::config::{Config, Learner as LearnerKind, Mode, parse_instance};
use common::ipc::{self, ControllerPorts, IpcError, IpcNode, WakeMode};
use common::learning::{Learner, MAX_PHASES, Plan, format_table};
use common::messages::{Diagnostics, FLAG_FAULT, FLAG_WATCHDOG, MAX_JOINTS, TrialKind};
use common::robot::Model;
use common::sim::TrialController;
use plant::alloc_count::{AllocMeter, AllocReport};
use plant::process::write_json;
use plant::rt::{RtStatus, configure_thread};
use plant::stats::{Histogram, Percentiles};
use serde::{Deserialize, Serialize};
use std::ffi::OsString;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A robot pose goes to the telemetry every this many ticks (20 ms at 1 kHz).
pub const POSE_EVERY: u64 = 20;
/// Ticks between two checks for SIGINT / SIGTERM.
const SIGNAL_POLL_TICKS: u64 = 200;
/// The first trial request may wait this long for the plant to come up.
const STARTUP_TIMEOUT: Duration = Duration::from_secs(15);
/// Version of the learning state file.
const STATE_VERSION: u32 = 1;

/// `controller`: learns the switch points of a time-optimal motion, trial by trial, driving
/// the plant over iceoryx2.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "controller",
    about = "The controller process: drives the plant over iceoryx2 and learns the switch points trial by trial",
    long_about = None
)]
pub struct ControllerArgs {
    /// Experiment configuration (default: ./launch.toml if present, else the built-in copy).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Scenario name from the configuration (default: its `default_scenario`).
    #[arg(long)]
    pub scenario: Option<String>,
    /// Learning law (default: the config's learning.learner).
    #[arg(long, value_parser = LearnerKind::parse)]
    pub learner: Option<LearnerKind>,
    /// Loop mode, for the report (the plant owns the clock; default: the config's loop.mode).
    #[arg(long, value_parser = Mode::parse)]
    pub mode: Option<Mode>,
    /// Largest number of trials, resumed ones included (default: the scenario's, else learning.trials).
    #[arg(long)]
    pub trials: Option<u32>,
    /// Telemetry sink: auto, off, save=PATH, connect=URL (default: the config's viewer.sink).
    #[arg(long)]
    pub rerun: Option<String>,
    /// Prefix of the iceoryx2 service names (default: the config's ipc.instance).
    #[arg(long, value_parser = parse_instance)]
    pub instance: Option<String>,
    /// Continue from the learning state in output.dir (or --state) instead of starting over.
    #[arg(long)]
    pub resume: bool,
    /// Learning state file (default: output.dir/<scenario>-<learner>.json).
    #[arg(long)]
    pub state: Option<PathBuf>,
    /// Run all --trials even after the learner has converged (a soak run).
    #[arg(long)]
    pub all_trials: bool,
    /// Write the controller's report (trials, timing, allocations) to this JSON file.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Send REQ_SHUTDOWN to the plant at the end (the launcher does this itself).
    #[arg(long)]
    pub shutdown_plant: bool,
    /// Test hook: hold back every Nth command by 2.5 tick periods (provokes late commands).
    #[arg(long, hide = true)]
    pub stall_every: Option<u64>,
}

impl ControllerArgs {
    /// The overrides these arguments make.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            scenario: self.scenario.clone(),
            learner: self.learner,
            mode: self.mode,
            trials: self.trials,
            rerun: self.rerun.clone(),
            instance: self.instance.clone(),
        }
    }
}

/// The persisted learning state (`--resume` reads it back).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearningState {
    /// File format version.
    pub version: u32,
    /// Scenario learned.
    pub scenario: String,
    /// The learner after the last trial.
    pub learner: Learner,
    /// Every trial so far.
    pub history: History,
}

/// Telemetry facts for the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TelemetryReport {
    /// The sink used.
    pub sink: String,
    /// The `.rrd` written, if any.
    pub rrd: Option<String>,
    /// Events dropped because the channel was full.
    pub dropped: u64,
}

/// What the controller reports on exit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerReport {
    /// Process id.
    pub pid: u32,
    /// Scenario.
    pub scenario: String,
    /// Loop mode (as configured; the plant's report is authoritative).
    pub mode: Mode,
    /// Learning law.
    pub learner: LearnerKind,
    /// iceoryx2 instance.
    pub instance: String,
    /// Reference optimum of the controller's model, s.
    pub optimal_time_s: f64,
    /// The learned motion's time (latest trial stopped within beta, no contact), s.
    pub learned_time_s: Option<f64>,
    /// Trial of the learned motion.
    pub learned_trial: Option<u32>,
    /// `100 (learned / optimal - 1)`.
    pub gap_percent: Option<f64>,
    /// Whether the learner converged.
    pub converged: bool,
    /// Trials loaded from the learning state (`--resume`).
    pub resumed_trials: u32,
    /// Every trial (loaded ones included).
    pub trials: Vec<TrialRecord>,
    /// From waking on a sample to having sent its command, us.
    pub compute_us: Percentiles,
    /// Heap allocations of the control thread per tick.
    pub allocations: AllocReport,
    /// Telemetry.
    pub telemetry: TelemetryReport,
    /// Real-time setup of the control thread.
    pub rt: RtStatus,
    /// `done` or `interrupted`.
    pub end: String,
}

/// Entry point of the `controller` binary and of `launch controller`.
pub fn main_with(args: impl IntoIterator<Item = OsString>) -> std::process::ExitCode {
    plant::process::role_main(args, "controller", |a: &ControllerArgs| {
        run(a).map(|report| report.end == "done")
    })
}

/// Runs the experiment against a plant on the instance; returns (and writes) the report.
pub fn run(args: &ControllerArgs) -> Result<ControllerReport> {
    let cfg =
        Config::load_or_builtin(args.config.as_deref()).context("loading the configuration")?;
    let exp = Experiment::new(cfg, &args.overrides())?;
    let state_path = args.state.clone().unwrap_or_else(|| exp.state_path());
    let (mut learner, mut history) = if args.resume {
        let state = load_state(&state_path, &exp)?;
        (state.learner, state.history)
    } else {
        (exp.new_learner()?, History::default())
    };
    let resumed_trials = u32::try_from(history.trials.len()).unwrap_or(u32::MAX);
    let instance = exp.cfg.ipc.instance.clone();
    let mode = exp.cfg.loop_.mode;
    println!(
        "controller: scenario {}, learner {}, {}, instance {instance}, pid {}; reference optimum {:.6} s",
        exp.scenario,
        exp.learner.name(),
        mode.name(),
        std::process::id(),
        exp.profile.time
    );
    if resumed_trials > 0 {
        println!(
            "controller: resuming after trial {resumed_trials} from {}",
            state_path.display()
        );
    }

    // Telemetry first: its threads must not inherit a real-time policy.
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
        fallback_rrd: std::path::Path::new(&exp.cfg.output.dir)
            .join(format!("{}.rrd", exp.scenario)),
        ..TelemetryOptions::default()
    };
    if let Some(dir) = options.fallback_rrd.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut telemetry = Telemetry::start(&sink, &options).context("starting the telemetry")?;
    push_static_telemetry(&mut telemetry, &exp)?;

    let result = run_session(
        args,
        &exp,
        &instance,
        &mut learner,
        &mut history,
        &state_path,
        &mut telemetry,
    );
    let rrd = telemetry.rrd_path().map(|p| p.display().to_string());
    let dropped = telemetry.close();
    let session = result?;

    let learned = history.learned(exp.beta);
    let optimal = exp.profile.time;
    let report = ControllerReport {
        pid: std::process::id(),
        scenario: exp.scenario.clone(),
        mode,
        learner: exp.learner,
        instance,
        optimal_time_s: optimal,
        learned_time_s: learned.map(|t| t.outcome.time_s),
        learned_trial: learned.map(|t| t.outcome.trial),
        gap_percent: learned.map(|t| 100.0 * (t.outcome.time_s / optimal - 1.0)),
        converged: learner.converged(),
        resumed_trials,
        trials: history.trials.clone(),
        compute_us: session.compute.percentiles(),
        allocations: session.meter.report(),
        telemetry: TelemetryReport {
            sink: sink.to_string(),
            rrd: rrd.clone(),
            dropped,
        },
        rt: session.rt,
        end: if session.interrupted {
            "interrupted"
        } else {
            "done"
        }
        .to_string(),
    };
    print!("{}", final_text(&report, &history, &exp));
    if let Some(rrd) = &rrd {
        println!("telemetry: recording saved to {rrd} (open it with: rerun {rrd})");
    }
    if let Some(path) = &args.report {
        write_json(path, &report)?;
    }
    Ok(report)
}

fn load_state(path: &std::path::Path, exp: &Experiment) -> Result<LearningState> {
    let text = std::fs::read_to_string(path).with_context(|| {
        format!(
            "--resume: cannot read the learning state {} (run without --resume first)",
            path.display()
        )
    })?;
    let mut state: LearningState = serde_json::from_str(&text)
        .with_context(|| format!("--resume: invalid learning state {}", path.display()))?;
    if state.version != STATE_VERSION {
        bail!(
            "--resume: {} has version {}, this controller reads version {STATE_VERSION}",
            path.display(),
            state.version
        );
    }
    if state.scenario != exp.scenario {
        bail!(
            "--resume: {} learned scenario `{}`, not `{}`",
            path.display(),
            state.scenario,
            exp.scenario
        );
    }
    let kind = match state.learner {
        Learner::Paper(_) => LearnerKind::Paper,
        Learner::Seeded(_) => LearnerKind::Seeded,
    };
    if kind != exp.learner {
        bail!(
            "--resume: {} holds the {} learner, not {}",
            path.display(),
            kind.name(),
            exp.learner.name()
        );
    }
    if state.history.trials.len() != state.history.rows.len() {
        bail!(
            "--resume: {} is inconsistent ({} trials, {} table rows)",
            path.display(),
            state.history.trials.len(),
            state.history.rows.len()
        );
    }
    exp.attach(&mut state.learner)?;
    Ok(state)
}

fn joint_names(model: &Model) -> Vec<String> {
    match model {
        Model::DualArm(_) => [
            "left_q1", "left_q2", "left_q3", "right_q1", "right_q2", "right_q3",
        ]
        .iter()
        .map(|s| (*s).to_string())
        .collect(),
        Model::Serial { .. } => (1..=model.m()).map(|k| format!("q{k}")).collect(),
    }
}

/// The robot's links and payload for drawing (no allocation).
fn robot_pose(model: &Model, q: &[f64], trial: u32, time: f64) -> Option<Pose> {
    let mut pose = Pose {
        trial,
        time,
        segments: [[[0.0; 2]; 2]; telemetry::MAX_POSE_SEGMENTS],
        n_segments: 0,
        payload: [[0.0; 2]; 2],
    };
    match model {
        Model::DualArm(d) => {
            if q.len() < 6 {
                return None;
            }
            let pts = d.arm_points(q);
            let mut k = 0;
            for arm in &pts {
                for w in arm.windows(2) {
                    if let Some(seg) = pose.segments.get_mut(k) {
                        *seg = [w[0], w[1]];
                        k += 1;
                    }
                }
            }
            pose.n_segments = k as u8;
            pose.payload = [pts[0][3], pts[1][3]];
        }
        Model::Serial { arm, .. } => {
            let n = arm.chain.n;
            if q.len() < n {
                return None;
            }
            let (pts, _) = arm.chain.joint_points(q);
            let n = n.min(telemetry::MAX_POSE_SEGMENTS);
            for k in 0..n {
                pose.segments[k] = [pts[k], pts[k + 1]];
            }
            pose.n_segments = n as u8;
            pose.payload = [pts[n], pts[n]];
        }
    }
    Some(pose)
}

fn push_static_telemetry(telemetry: &mut Telemetry, exp: &Experiment) -> Result<()> {
    if !telemetry.is_active() {
        return Ok(());
    }
    let p = &exp.profile;
    telemetry.push(Event::TorqueLimits {
        names: joint_names(&exp.model),
        min: exp.model.tau_min().to_vec(),
        max: exp.model.tau_max().to_vec(),
    });
    telemetry.push(Event::Mvc(
        p.s.iter().zip(&p.mvc).map(|(s, v)| [*s, *v]).collect(),
    ));
    telemetry.push(Event::Optimal(
        p.s.iter().zip(&p.sdot).map(|(s, v)| [*s, *v]).collect(),
    ));
    let (q, n) = exp.start_joints()?;
    if let Some(pose) = robot_pose(&exp.model, &q[..n], 0, 0.0) {
        telemetry.push(Event::Robot {
            segments: pose.segments[..usize::from(pose.n_segments)].to_vec(),
            payload: pose.payload,
        });
    }
    Ok(())
}

/// What the session measured.
struct SessionResult {
    compute: Histogram,
    meter: AllocMeter,
    rt: RtStatus,
    interrupted: bool,
}

#[allow(clippy::too_many_arguments)]
fn run_session(
    args: &ControllerArgs,
    exp: &Experiment,
    instance: &str,
    learner: &mut Learner,
    history: &mut History,
    state_path: &std::path::Path,
    telemetry: &mut Telemetry,
) -> Result<SessionResult> {
    let node = ipc::make_node(&format!("tol-controller-{}", std::process::id()))?;
    let ports = ControllerPorts::open(&node, instance)
        .with_context(|| format!("opening the controller's ports on instance `{instance}`"))?;
    // Installs iceoryx2's SIGINT/SIGTERM handler: from here on the loop polls it.
    if ipc::termination_requested(&node) {
        bail!("interrupted while starting");
    }
    let rt = configure_thread(exp.cfg.loop_.rt_priority);
    for w in &rt.warnings {
        eprintln!("controller: warning: {w}");
    }
    let (q0, joints) = exp.start_joints()?;
    let mut session = Session {
        ports,
        node: &node,
        ctrl: exp.trial_controller()?,
        telemetry,
        model: &exp.model,
        wake: exp.cfg.ipc.controller_wake,
        peer_timeout: Duration::from_secs_f64(exp.cfg.ipc.peer_timeout_s),
        first_request: true,
        max_ticks: exp.max_ticks,
        q0,
        joints,
        compute: Histogram::new(),
        meter: AllocMeter::new(),
        stall_every: args.stall_every.filter(|n| *n > 0),
        stall: Duration::from_secs_f64(2.5 / exp.cfg.loop_.rate_hz),
        interrupted: false,
    };
    let optimal = exp.profile.time;
    learn(
        learner,
        history,
        exp.trials,
        args.all_trials,
        |trial, plan| session.trial(trial, plan),
        |record, learner, history| {
            let o = &record.outcome;
            eprintln!(
                "trial {:3}: t = {:.5} s ({:+.2} % vs optimum), delta = {:+.5}, contact {}, {:?}{}",
                o.trial,
                o.time_s,
                100.0 * (o.time_s / optimal - 1.0),
                o.delta,
                if record.contact { "yes" } else { "no" },
                record.end,
                if learner.converged() {
                    ", converged"
                } else {
                    ""
                }
            );
            let state = LearningState {
                version: STATE_VERSION,
                scenario: exp.scenario.clone(),
                learner: learner.clone(),
                history: history.clone(),
            };
            write_json(state_path, &state).context("saving the learning state")?;
            Ok(Flow::Continue)
        },
    )?;
    let interrupted = session.interrupted;
    if args.shutdown_plant && !interrupted {
        match session
            .ports
            .request(TrialKind::Shutdown, 0, &[], &[], session.peer_timeout)
        {
            Ok(r) if r.is_accepted() => {}
            Ok(r) => eprintln!(
                "controller: the plant refused the shutdown (code {})",
                r.error_code
            ),
            Err(e) => eprintln!("controller: shutting the plant down: {e}"),
        }
    }
    Ok(SessionResult {
        compute: session.compute,
        meter: session.meter,
        rt,
        interrupted,
    })
}

/// The per-tick machinery of the controller (on the thread that opened the ports).
struct Session<'a> {
    ports: ControllerPorts,
    node: &'a IpcNode,
    ctrl: TrialController,
    telemetry: &'a mut Telemetry,
    model: &'a Model,
    wake: WakeMode,
    peer_timeout: Duration,
    first_request: bool,
    max_ticks: u64,
    q0: [f64; MAX_JOINTS],
    joints: usize,
    compute: Histogram,
    meter: AllocMeter,
    stall_every: Option<u64>,
    stall: Duration,
    interrupted: bool,
}

impl Session<'_> {
    /// Whether SIGINT / SIGTERM arrived (latched).
    fn signalled(&mut self) -> bool {
        if !self.interrupted && ipc::termination_requested(self.node) {
            self.interrupted = true;
        }
        self.interrupted
    }

    /// One trial request; `Ok(false)` when a signal interrupted it.
    fn request(&mut self, kind: TrialKind, trial: u32) -> Result<bool> {
        let timeout = if self.first_request {
            STARTUP_TIMEOUT.max(self.peer_timeout)
        } else {
            self.peer_timeout
        };
        let (q0, qd0) = if kind == TrialKind::Reset {
            (&self.q0[..self.joints], &[0.0; MAX_JOINTS][..self.joints])
        } else {
            (&[][..], &[][..])
        };
        let response = match self.ports.request(kind, trial, q0, qd0, timeout) {
            Ok(r) => r,
            Err(IpcError::Interrupted { .. }) => {
                self.interrupted = true;
                return Ok(false);
            }
            // A signal may also have taken the plant down meanwhile: then this is the
            // interruption, not a failure.
            Err(_) if self.signalled() => return Ok(false),
            Err(e) => {
                return Err(e)
                    .with_context(|| format!("trial {trial}: {kind:?} request to the plant"));
            }
        };
        self.first_request = false;
        if !response.is_accepted() {
            bail!(
                "trial {trial}: the plant refused the {kind:?} request (error code {}); is it \
                 simulating the same scenario?",
                response.error_code
            );
        }
        Ok(true)
    }

    /// Runs one trial over IPC; `None` when a signal interrupted it (nothing to learn from).
    fn trial(&mut self, trial: u32, plan: &Plan) -> Result<Option<TrialRecord>> {
        if self.signalled() {
            return Ok(None);
        }
        self.ctrl.begin_plan(trial, plan);
        if !self.request(TrialKind::Reset, trial)? || !self.request(TrialKind::Start, trial)? {
            return Ok(None);
        }
        let Some(end) = self.ticks(trial)? else {
            // Leave the plant holding, not ticking; a failure here changes nothing.
            let _ = self
                .ports
                .request(TrialKind::Stop, trial, &[], &[], self.peer_timeout);
            return Ok(None);
        };
        if !self.request(TrialKind::Stop, trial)? {
            return Ok(None);
        }
        let outcome = self.ctrl.outcome();
        self.trial_telemetry(&outcome);
        Ok(Some(TrialRecord::new(outcome, end)))
    }

    /// The 1 kHz loop of one trial (`None`: interrupted). No allocation except on its error
    /// paths and at its end.
    fn ticks(&mut self, trial: u32) -> Result<Option<TrialEnd>> {
        let ports = &self.ports;
        let mut last_seq: Option<u64> = None;
        let mut pending: Option<Diagnostics> = None;
        let mut deviation = 0.0;
        let mut steps = 0u64;
        let mut phase = 0usize;
        let mut switches = [[0.0f64; 2]; MAX_PHASES];
        let mut n_switches = 0usize;
        let m = self.model.m();
        loop {
            let state = match ports.wait_state(self.wake, self.peer_timeout) {
                Ok(Some(state)) => state,
                Ok(None) => return Ok(Some(TrialEnd::NoSample)),
                Err(IpcError::Interrupted { .. }) => {
                    self.interrupted = true;
                    return Ok(None);
                }
                Err(e) => return Err(e).context("waiting for a state sample"),
            };
            let woke = Instant::now();
            if state.trial != trial || last_seq.is_some_and(|l| state.seq <= l) {
                continue; // another trial's, or already answered
            }
            last_seq = Some(state.seq);
            self.meter.begin();
            // This tick's diagnostics (published before the sample); a newer one waits.
            if let Some(d) = pending.take() {
                if d.seq <= state.seq {
                    self.ctrl.observe_deviation(d.path_deviation);
                    deviation = d.path_deviation;
                } else {
                    pending = Some(d);
                }
            }
            while let Some(d) = self.meter.ipc(|| ports.try_receive_diagnostics())? {
                if d.trial != trial {
                    continue;
                }
                if d.seq <= state.seq {
                    self.ctrl.observe_deviation(d.path_deviation);
                    deviation = d.path_deviation;
                } else if let Some(older) = pending.replace(d) {
                    self.ctrl.observe_deviation(older.path_deviation);
                }
            }
            if state.flags & FLAG_FAULT != 0 {
                self.meter.discard();
                return Ok(Some(TrialEnd::Fault));
            }
            if state.flags & FLAG_WATCHDOG != 0 {
                self.meter.discard();
                return Ok(Some(TrialEnd::Watchdog));
            }
            let ctrl = &mut self.ctrl;
            let (cmd, info) = match self.meter.lib(|| ctrl.step(&state)) {
                Ok(step) => step,
                Err(e) if steps == 0 => {
                    bail!(
                        "trial {trial}: the first sample does not fit the controller's model: {e}"
                    )
                }
                Err(e) => {
                    self.meter.discard();
                    eprintln!("controller: trial {trial}, tick {steps}: {e}");
                    return Ok(Some(TrialEnd::ControllerError));
                }
            };
            let mut tau = [0.0; telemetry::MAX_JOINTS];
            for (t, c) in tau.iter_mut().zip(&cmd.tau).take(m) {
                *t = *c;
            }
            self.telemetry.push(Tick {
                trial,
                time: state.plant_time,
                s: info.s,
                sdot: info.sdot,
                tau,
                n_tau: m.min(telemetry::MAX_JOINTS) as u8,
                path_deviation: deviation,
            });
            if steps.is_multiple_of(POSE_EVERY)
                && let Ok(q) = state.positions()
                && let Some(pose) = robot_pose(self.model, q, trial, state.plant_time)
            {
                self.telemetry.push(pose);
            }
            if info.phase != phase {
                phase = info.phase;
                if let Some(slot) = switches.get_mut(n_switches) {
                    *slot = [info.s, info.sdot];
                    n_switches += 1;
                }
            }
            steps += 1;
            if info.done {
                self.meter.end();
                self.push_switches(trial, &switches[..n_switches]);
                return Ok(Some(TrialEnd::Stopped));
            }
            if steps >= self.max_ticks {
                self.meter.end();
                self.push_switches(trial, &switches[..n_switches]);
                return Ok(Some(TrialEnd::Timeout));
            }
            if self.stall_every.is_some_and(|n| steps.is_multiple_of(n)) {
                std::thread::sleep(self.stall);
            }
            self.meter.send(|| ports.send_command(&cmd))?;
            self.meter.end();
            self.compute.record(woke.elapsed());
            if steps.is_multiple_of(SIGNAL_POLL_TICKS) && ipc::termination_requested(self.node) {
                self.interrupted = true;
                return Ok(None);
            }
        }
    }

    /// The switch points the trial went through (after the loop: this allocates).
    fn push_switches(&mut self, trial: u32, points: &[[f64; 2]]) {
        if self.telemetry.is_active() && !points.is_empty() {
            self.telemetry.push(Event::Switches {
                trial,
                points: points.to_vec(),
            });
        }
    }

    fn trial_telemetry(&mut self, outcome: &common::learning::TrialOutcome) {
        self.telemetry.push(Event::TrialEnd {
            trial: outcome.trial,
            time_s: outcome.time_s,
            final_error: outcome.delta,
            contact_s: outcome.contacts.first().copied(),
        });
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
    out += &format!(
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
    out += &format!(
        "trials used         {} of {}, converged: {}\n",
        history.trials.len(),
        exp.trials,
        if report.converged { "yes" } else { "no" }
    );
    out
}
