//! The controller's session with a plant: wires the iceoryx2 ports, the wall clock, the
//! telemetry channel and the allocation meter to the pure [`ControllerCore`], and runs the
//! learning loop ([`learn`]) over them.
//!
//! # Per tick (the 1 kHz path)
//! Wait for the next sample ([`ipc.controller_wake`](common::config::IpcConfig::controller_wake);
//! in realtime with `event`, asleep until shortly before the sample is due and spinning from
//! there, [`ipc.controller_spin_ahead_us`](common::config::IpcConfig::controller_spin_ahead_us),
//! with the due time from [`DuePredictor`]);
//! [`ControllerCore::admit`] it (or skip it); drain the diagnostics published with it into
//! [`ControllerCore::diagnostics`]; [`ControllerCore::step`]; send the command; push one
//! [`Tick`] to the telemetry channel (and a [`Pose`](crate::telemetry::Pose) every
//! [`POSE_EVERY`] ticks: after the send, so that the telemetry does not delay the plant; the
//! last tick of a trial sends nothing and is pushed all the same). Measured per tick: `compute`, from the wake-up on the sample to the command
//! built (admit, diagnostics, step: the controller's own work), and `tick`, to the command
//! sent (the publish and the plant's notification as well; with both control threads on one
//! CPU the notification may switch to the plant at once, whose tick then counts in this one).
//! That is `run_trial`'s order, so a lockstep run is bit-identical to it. Nothing
//! on this path allocates, prints, locks or calls rerun: counted per tick by [`AllocMeter`]
//! (iceoryx2's calls and the trial controller's step apart) and reported.
//!
//! # Per trial
//! `REQ_RESET` to the path start at rest, `REQ_START`, ticks until the core ends the trial (the
//! stop, `loop.max_trial_s`, a sample flagged fault or watchdog), no sample for
//! `ipc.peer_timeout_s`, or a signal; then `REQ_STOP`. Between trials: the learner's update and
//! the learning state handed to its writer thread ([`learn`]'s `after`, [`StateWriter`]: on
//! disk while the next trial runs), the trial's telemetry, a progress line.

use crate::core::{ControllerCore, Step};
use crate::experiment::{Experiment, Flow, Identification, TrialRun, learn};
use crate::scene::robot_event;
use crate::state::{LearningState, StateWriter};
use crate::telemetry::{Event, Telemetry, Tick};
use anyhow::{Context, Result, anyhow, bail};
use common::config::{Config, ControlRole, Fingerprint, Mode, WakeMode};
use common::errln;
use common::ipc::{self, ControllerPorts, IpcError, IpcNode, SpinWindow};
use common::learning::{History, Learner, Plan, TrialEnd, TrialRecord};
use common::messages::{
    ERR_BUSY, ERR_MISMATCH, ERR_STOP_FAILED, ERR_UNREACHABLE, MAX_JOINTS, StateSample,
    TorqueCommand, TrialKind, TrialResponse, error_text,
};
use common::model::Model;
use common::reports::SpinWindowCounts;
use common::runtime::{AllocMeter, LatencyHistogram, RtStatus, configure_thread};
use common::sim::{PlanRows, TickInfo, TrialController};
use std::ops::ControlFlow;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A robot pose goes to the telemetry every this many ticks (20 ms at 1 kHz).
pub const POSE_EVERY: u64 = 20;
/// Ticks between two checks for SIGINT / SIGTERM (an atomic read: a Ctrl-C ends the trial,
/// and so brings the robot to rest, within 5 ms).
const SIGNAL_POLL_TICKS: u64 = 5;
/// The first trial request may wait this long for the plant to come up.
const STARTUP_TIMEOUT: Duration = Duration::from_secs(15);

/// Longest wait for the answers to the stop and the shutdown a session sends when it ends
/// other than at a trial's normal end (an error, a signal, a lost plant): the plant answers
/// a stop once it has braked the robot to rest (well under a second in realtime), and a
/// plant that is gone must not hold the exit for the whole peer timeout.
const END_TIMEOUT: Duration = Duration::from_secs(1);

/// What the session measured.
#[derive(Debug)]
pub struct SessionResult {
    /// From waking on a sample to its command built (before the publish).
    pub compute: LatencyHistogram,
    /// From waking on a sample to its command sent (published and the plant notified).
    pub tick: LatencyHistogram,
    /// Allocations per tick.
    pub meter: AllocMeter,
    /// With the spin-ahead: how the samples were met.
    pub spin_window: Option<SpinWindowCounts>,
    /// Real-time setup of the control thread.
    pub rt: RtStatus,
    /// A signal ended the session.
    pub interrupted: bool,
    /// A plant fault ended it.
    pub faulted: bool,
}

/// What the session is asked to do besides learning.
#[derive(Debug, Clone, Copy, Default)]
pub struct SessionOptions {
    /// Run every trial even after convergence.
    pub all_trials: bool,
    /// Send `REQ_SHUTDOWN` to the plant at the end.
    pub shutdown_plant: bool,
}

/// Runs the learning against the plant of `instance`, from the trial after the last one in
/// `history`; the learning state goes to `state_path` after every trial.
pub fn run_session(
    exp: &Experiment,
    instance: &str,
    options: SessionOptions,
    (learner, history): (&mut Learner, &mut History),
    state_path: &std::path::Path,
    telemetry: &mut Telemetry,
) -> Result<SessionResult> {
    let (mut ctrl, plan_rows) = start_plan_rows(exp)?;
    let node = ipc::make_node(&format!("tol-controller-{}", std::process::id()))?;
    let (ports, fingerprint) = open_ports(&node, exp, instance)?;
    // Installs iceoryx2's SIGINT/SIGTERM handler: from here on the loop polls it.
    if ipc::termination_requested(&node) {
        bail!("interrupted while starting");
    }
    // A closed terminal (SIGHUP) stops it like SIGTERM: cleanly, with its report.
    common::runtime::hangup_as_termination();
    // Before this thread pins itself: the writer runs beside the loop, not on its CPU.
    let writer = StateWriter::spawn(state_path.to_path_buf())?;
    let rt = pin_control_thread(exp);
    take_plan_rows(&mut ctrl, plan_rows)?;
    let start = exp.start_joints()?;
    let mut session = Session::new(
        exp,
        instance,
        &node,
        (ports, fingerprint),
        ctrl,
        telemetry,
        start,
    );
    let after = AfterTrial {
        exp,
        writer: &writer,
        optimal: exp.profile.time,
        faulted: std::cell::Cell::new(false),
    };
    let learned = learn(
        learner,
        history,
        Identification {
            identifier: exp.identifier(),
            path: &exp.path,
        },
        exp.trials,
        options.all_trials,
        after.optimal,
        |trial, plan, model| {
            if let Some(model) = model {
                session
                    .core
                    .controller_mut()
                    .set_model(model.clone())
                    .with_context(|| format!("the identified model before trial {trial}"))?;
            }
            Ok(session
                .trial(trial, plan)?
                .map(|record| TrialRun::new(record, session.core.controller_mut())))
        },
        |record, learner, history| after.after(record, learner, history),
    );
    // The loop is over: the rest (the plant's stop and shutdown, the last state, the ports'
    // teardown) may run on any CPU, beside the plant's own end.
    common::runtime::release_thread();
    // However the learning ended (done, an error, a signal, a lost plant), the plant is told:
    // a trial in progress is stopped (the plant brakes a moving robot to rest), and with
    // `--shutdown-plant` the plant is shut down.
    session.end_with_plant(options.shutdown_plant);
    let faulted = after.faulted.get();
    let written = writer.finish();
    learned?;
    written?;
    Ok(session.result(rt, faulted))
}

/// The trial controller, and the thread computing its plan rows (6001 points, 5-10 ms of
/// computing on the dual arm) while this one opens the node and the ports (mostly file
/// syncs): the first trial's plan takes them instead of computing them as it goes, with the
/// plant waiting. Spawned before this thread pins itself, so it may run on any CPU of the
/// process; `None` if it could not be started.
fn start_plan_rows(exp: &Experiment) -> Result<(TrialController, Option<JoinHandle<PlanRows>>)> {
    let ctrl = exp.trial_controller()?;
    let rows_job = ctrl.plan_rows_job();
    let plan_rows = std::thread::Builder::new()
        .name("plan-rows".to_string())
        .spawn(move || rows_job.run())
        .ok();
    Ok((ctrl, plan_rows))
}

/// The controller's ports on `instance`, with the fingerprint of the experiment they expect
/// the plant to simulate.
fn open_ports(
    node: &IpcNode,
    exp: &Experiment,
    instance: &str,
) -> Result<(ControllerPorts, Fingerprint)> {
    let mut ports = ControllerPorts::open(node, instance)
        .with_context(|| format!("opening the controller's ports on instance `{instance}`"))?;
    let fingerprint = exp.cfg.fingerprint(&exp.scenario)?;
    ports.set_fingerprint(fingerprint.0);
    Ok((ports, fingerprint))
}

/// Gives this thread the control loop's priority and CPU (warnings said); how that went.
fn pin_control_thread(exp: &Experiment) -> RtStatus {
    let cpu = exp.cfg.loop_.cpus.cpu_of(
        ControlRole::Controller,
        exp.cfg.loop_.mode,
        &exp.cfg.ipc,
        common::runtime::last_allowed_cpu(),
    );
    let rt = configure_thread(exp.cfg.loop_.rt_priority, cpu);
    for w in &rt.warnings {
        errln!("controller: warning: {w}");
    }
    rt
}

/// Hands the plan rows of [`start_plan_rows`]'s thread to `ctrl`. Where the thread could not
/// be started or failed, the plans compute them as they reach them.
fn take_plan_rows(
    ctrl: &mut TrialController,
    plan_rows: Option<JoinHandle<PlanRows>>,
) -> Result<()> {
    match plan_rows.map(|t| t.join()) {
        Some(Ok(rows)) => {
            ctrl.set_plan_rows(rows)?;
        }
        Some(Err(_)) => errln!(
            "controller: warning: the plan rows' thread failed; the first plan computes them"
        ),
        None => {}
    }
    Ok(())
}

/// The progress line of a trial: how it failed, or its time against the optimum.
fn say_trial(record: &TrialRecord, learner: &Learner, optimal: f64) {
    let o = &record.outcome;
    if record.failed() {
        errln!(
            "trial {:3}: FAILED ({}): {}; {:.5} s of motion, up to s = {:.4}",
            o.trial,
            record.end.describe(),
            o.failure.as_deref().unwrap_or(""),
            o.time_s,
            o.s_end
        );
    } else {
        errln!(
            "trial {:3}: t = {:.5} s ({:+.2} % vs optimum), delta = {:+.5}, contact {}, \
             {:?}{}",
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
    }
}
/// What the learning does after each trial: the progress line, the learning state handed to
/// its writer, and the experiment's stop on a plant fault.
struct AfterTrial<'a> {
    exp: &'a Experiment,
    writer: &'a StateWriter,
    optimal: f64,
    /// A plant fault stopped the experiment.
    faulted: std::cell::Cell<bool>,
}

impl AfterTrial<'_> {
    /// Reports the trial `record` and saves the learning state; whether to go on.
    fn after(&self, record: &TrialRecord, learner: &Learner, history: &History) -> Result<Flow> {
        say_trial(record, learner, self.optimal);
        self.writer
            .save(LearningState::new(self.exp, learner, history))?;
        if record.end == TrialEnd::Fault {
            errln!(
                "controller: the plant faulted in trial {} (see the plant's message); the \
                 experiment stops here",
                record.outcome.trial
            );
            self.faulted.set(true);
            return Ok(Flow::Stop);
        }
        Ok(Flow::Continue)
    }
}

/// The spin-ahead of `cfg`'s realtime event wait: `(period, lead)`, or `None` in lockstep
/// (no clock to anticipate: the next sample follows the command), with a spinning wait, or
/// with `ipc.controller_spin_ahead_us = 0`.
fn spin_ahead(cfg: &Config) -> Option<(Duration, Duration)> {
    let lead = Duration::from_secs_f64(cfg.ipc.controller_spin_ahead_us * 1e-6);
    (cfg.loop_.mode == Mode::Realtime
        && cfg.ipc.controller_wake == WakeMode::Event
        && !lead.is_zero())
    .then(|| (Duration::from_secs_f64(1.0 / cfg.loop_.rate_hz), lead))
}

/// When the next sample of a realtime plant is due on this host's clock. The plant publishes
/// the sample of plant time `t` at `origin + t` (absolute deadlines); each sample seen at
/// `woke` bounds `origin` from above by `woke - t` (it cannot be seen before it is sent), so
/// the estimate is the least of the bounds of the last [`DuePredictor::RECENT`] samples: the
/// samples met at once by a spinning wait rather than the late ones. Only recent ones count,
/// so that the estimate follows a plant whose phase moved later (a deadline it skipped when
/// it was descheduled, or a clock slower than ours: a remote host's, through the bridges):
/// the samples after such a shift come after the window and are met by the event, and once
/// they are all the recent ones the window is around them again. A stretch of late samples
/// as long moves the estimate later too; then a sample on time comes before the window, waits
/// for its start, and brings the estimate back by the window's lead with each sample.
struct DuePredictor {
    period: Duration,
    lead: Duration,
    /// The bounds `woke - t` of the last samples (`count` of them, the newest at
    /// `next - 1`), and the last sample's plant time.
    recent: [Instant; Self::RECENT],
    count: usize,
    next: usize,
    last: Option<Duration>,
    /// The plant time between the last two samples, if it advanced: the next is expected
    /// that much later, or a period if that is sooner (a plant faster than `loop.rate_hz`
    /// is met at its own pace; a missed sample never pushes the window later).
    step: Option<Duration>,
}

impl DuePredictor {
    /// Samples whose bounds count: 32 ms at 1 kHz, so that a skipped deadline costs 32 samples
    /// met by the event, not the rest of the trial.
    const RECENT: usize = 32;

    fn new(period: Duration, lead: Duration) -> Self {
        let now = Instant::now();
        Self {
            period,
            lead,
            recent: [now; Self::RECENT],
            count: 0,
            next: 0,
            last: None,
            step: None,
        }
    }

    /// Forgets the plant's clock (a new trial: the plant restarts its time).
    fn reset(&mut self) {
        self.count = 0;
        self.next = 0;
        self.last = None;
        self.step = None;
    }

    /// A sample of plant time `plant_time` (s; from the peer: anything) seen at `woke`.
    fn seen(&mut self, woke: Instant, plant_time: f64) {
        let bound = Duration::try_from_secs_f64(plant_time)
            .ok()
            .and_then(|t| Some((woke.checked_sub(t)?, t)));
        let Some((b, t)) = bound else {
            self.reset();
            return;
        };
        match self.last {
            Some(last) if t > last => self.step = Some(t - last),
            Some(_) => {}
            None => self.step = None,
        }
        self.last = Some(t);
        self.recent[self.next] = b;
        self.next = (self.next + 1) % Self::RECENT;
        self.count = (self.count + 1).min(Self::RECENT);
    }

    /// The busy-poll window around the next sample (`None` before the first).
    fn window(&self) -> Option<SpinWindow> {
        let t = self.last?;
        let origin = self.recent[..self.count].iter().min()?;
        let step = self.step.map_or(self.period, |s| s.min(self.period));
        let due = origin.checked_add(t)?.checked_add(step)?;
        SpinWindow::around(due, self.lead)
    }
}

/// The per-tick machinery of the controller (on the thread that opened the ports).
struct Session<'a> {
    ports: ControllerPorts,
    node: &'a IpcNode,
    core: ControllerCore,
    telemetry: &'a mut Telemetry,
    model: &'a Model,
    wake: WakeMode,
    /// In realtime with event wake-up: when the next sample is due, to busy-poll around it
    /// (`ipc.controller_spin_ahead_us`); `None`: the mode alone.
    due: Option<DuePredictor>,
    peer_timeout: Duration,
    first_request: bool,
    q0: [f64; MAX_JOINTS],
    joints: usize,
    compute: LatencyHistogram,
    tick: LatencyHistogram,
    meter: AllocMeter,
    spin_window: SpinWindowCounts,
    interrupted: bool,
    /// The trial the plant was asked to start and not yet to stop.
    in_trial: Option<u32>,
    /// The plant answered the last stop: it could not bring the robot to rest.
    stop_failed: bool,
    /// The instance and scenario, for messages.
    instance: &'a str,
    scenario: &'a str,
    /// What this controller expects the plant to simulate.
    fingerprint: Fingerprint,
}

/// The trial controller's answer to a sample.
struct Answer {
    /// The command answering the sample.
    command: TorqueCommand,
    /// What the trial controller did (estimate, phase, target).
    info: TickInfo,
    /// How many samples of this trial were answered before this one.
    tick: u64,
    /// The trial ended on this sample (it is not answered).
    end: Option<TrialEnd>,
}

impl<'a> Session<'a> {
    /// The session with the plant of `instance` over `ports`, driving `ctrl` from the path's
    /// start `(q0, joints)`.
    fn new(
        exp: &'a Experiment,
        instance: &'a str,
        node: &'a IpcNode,
        (ports, fingerprint): (ControllerPorts, Fingerprint),
        ctrl: TrialController,
        telemetry: &'a mut Telemetry,
        (q0, joints): ([f64; MAX_JOINTS], usize),
    ) -> Self {
        Self {
            ports,
            node,
            core: ControllerCore::new(ctrl, exp.max_ticks),
            telemetry,
            model: &exp.model,
            wake: exp.cfg.ipc.controller_wake,
            due: spin_ahead(&exp.cfg).map(|(period, lead)| DuePredictor::new(period, lead)),
            peer_timeout: Duration::from_secs_f64(exp.cfg.ipc.peer_timeout_s),
            first_request: true,
            q0,
            joints,
            compute: LatencyHistogram::new(),
            tick: LatencyHistogram::new(),
            meter: AllocMeter::new(),
            spin_window: SpinWindowCounts::default(),
            interrupted: false,
            in_trial: None,
            stop_failed: false,
            instance,
            scenario: &exp.scenario,
            fingerprint,
        }
    }

    /// What the session measured, with the control thread's setup `rt`.
    fn result(self, rt: RtStatus, faulted: bool) -> SessionResult {
        let interrupted = self.interrupted;
        SessionResult {
            compute: self.compute,
            tick: self.tick,
            spin_window: self.due.is_some().then_some(self.spin_window),
            meter: self.meter,
            rt,
            interrupted,
            faulted,
        }
    }
}

impl Session<'_> {
    /// The session's end with the plant: `REQ_STOP` for a trial still running (the plant
    /// brakes a moving robot to rest before it answers), then, if `shutdown`, `REQ_SHUTDOWN`.
    /// Each waits at most [`END_TIMEOUT`]; a failure is said, never fatal (without commands
    /// the plant's watchdog stops the robot anyway).
    fn end_with_plant(&mut self, shutdown: bool) {
        if let Some(trial) = self.in_trial.take() {
            match self
                .ports
                .request(TrialKind::Stop, trial, &[], &[], END_TIMEOUT)
            {
                Ok(r) if r.is_accepted() => {}
                Ok(r) => errln!(
                    "controller: the plant refused the stop of trial {trial} (code {}: {})",
                    r.error_code,
                    error_text(r.error_code)
                ),
                Err(e) => errln!(
                    "controller: the stop of trial {trial} got no answer: {e}; the plant's \
                     watchdog stops the robot"
                ),
            }
        }
        if shutdown {
            match self
                .ports
                .request(TrialKind::Shutdown, 0, &[], &[], END_TIMEOUT)
            {
                Ok(r) if r.is_accepted() => {}
                Ok(r) => errln!(
                    "controller: the plant refused the shutdown (code {}: {})",
                    r.error_code,
                    error_text(r.error_code)
                ),
                Err(e) => errln!("controller: shutting the plant down: {e}"),
            }
        }
    }

    /// Whether SIGINT / SIGTERM arrived (latched).
    fn signalled(&mut self) -> bool {
        if !self.interrupted && ipc::termination_requested(self.node) {
            self.interrupted = true;
        }
        self.interrupted
    }

    /// One trial request; `Ok(false)` when a signal interrupted it.
    fn request(&mut self, kind: TrialKind, trial: u32) -> Result<bool> {
        let Some(response) = self.send_request(kind, trial)? else {
            return Ok(false);
        };
        self.first_request = false;
        if kind == TrialKind::Stop && response.error_code == ERR_STOP_FAILED {
            // Answered: the plant braked, but could not bring the robot to rest. The trial is
            // recorded as the plant's fault, and the experiment stops there.
            self.stop_failed = true;
            return Ok(true);
        }
        if !response.is_accepted() {
            return Err(self.refusal(kind, trial, &response));
        }
        Ok(true)
    }

    /// Sends the request and waits for its answer (the first one long enough for the plant
    /// to come up); `Ok(None)` when a signal interrupted it.
    fn send_request(&mut self, kind: TrialKind, trial: u32) -> Result<Option<TrialResponse>> {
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
        match self.ports.request(kind, trial, q0, qd0, timeout) {
            Ok(r) => Ok(Some(r)),
            Err(IpcError::Interrupted { .. }) => {
                self.interrupted = true;
                Ok(None)
            }
            // A signal may also have taken the plant down meanwhile: then this is the
            // interruption, not a failure.
            Err(_) if self.signalled() => Ok(None),
            Err(IpcError::NoServer { waited, .. }) => bail!(
                "trial {trial}: no plant serves instance `{}` (service {}/tol/trial): none \
                 answered the {kind:?} request within {:.1} s; is a plant running with \
                 --instance {} (and the same TOL_IOX2_CONFIG, if one is set)?",
                self.instance,
                self.instance,
                waited.as_secs_f64(),
                self.instance
            ),
            Err(e) => {
                Err(e).with_context(|| format!("trial {trial}: {kind:?} request to the plant"))
            }
        }
    }

    /// The error a refused request ends the session with, naming the refusal's cause.
    fn refusal(&self, kind: TrialKind, trial: u32, response: &TrialResponse) -> anyhow::Error {
        if response.error_code == ERR_MISMATCH {
            let what = response.fingerprint().map_or_else(
                || "the experiment differs".to_string(),
                |f| self.fingerprint.difference(f),
            );
            return anyhow!(
                "trial {trial}: the plant on instance `{}` refused the reset: it simulates \
                 another experiment than this controller's scenario `{}` ({what}); run \
                 both with the same launch.toml scenario",
                self.instance,
                self.scenario
            );
        }
        if response.error_code == ERR_BUSY {
            return anyhow!(
                "trial {trial}: the plant on instance `{}` refused the {kind:?} request: \
                 another controller drives it (across the bridges: another controller \
                 host holds its link); wait for that experiment to end",
                self.instance
            );
        }
        if response.error_code == ERR_UNREACHABLE {
            return anyhow!(
                "trial {trial}: the {kind:?} request did not reach the plant: {} (error \
                 code {}); is the link to the plant's host up?",
                error_text(response.error_code),
                response.error_code
            );
        }
        anyhow!(
            "trial {trial}: the plant refused the {kind:?} request (error code {}: {}); is \
             it simulating the same scenario?",
            response.error_code,
            error_text(response.error_code)
        )
    }

    /// Runs one trial over IPC; `None` when a signal interrupted it (nothing to learn from).
    fn trial(&mut self, trial: u32, plan: &Plan) -> Result<Option<TrialRecord>> {
        if self.signalled() {
            return Ok(None);
        }
        self.core.begin(trial, plan);
        if !self.request(TrialKind::Reset, trial)? {
            return Ok(None);
        }
        // From the start request on, the session's end stops this trial if it has not.
        self.in_trial = Some(trial);
        if !self.request(TrialKind::Start, trial)? {
            return Ok(None);
        }
        let end = self.ticks(trial)?;
        self.push_switches(trial);
        let Some(end) = end else {
            // Interrupted: the session's end stops the trial.
            return Ok(None);
        };
        self.stop_failed = false;
        if !self.request(TrialKind::Stop, trial)? {
            return Ok(None);
        }
        self.in_trial = None;
        let mut outcome = self.core.outcome();
        let end = if self.stop_failed {
            let before = outcome
                .failure
                .take()
                .map(|f| format!("{f}; then "))
                .unwrap_or_default();
            outcome.failure = Some(format!(
                "{before}the plant could not bring the robot to rest after the trial (its \
                 message says why)"
            ));
            TrialEnd::Fault
        } else {
            end
        };
        if end == TrialEnd::NoSample && outcome.failure.is_none() {
            let within = self.peer_timeout.as_secs_f64();
            outcome.failure = Some(match self.core.ticks() {
                0 => format!(
                    "the plant accepted the start but published no sample of the trial within \
                     ipc.peer_timeout_s = {within:.1} s"
                ),
                n => format!(
                    "the plant's samples stopped after {n} ticks: none within \
                     ipc.peer_timeout_s = {within:.1} s"
                ),
            });
        }
        self.telemetry.push(Event::TrialEnd {
            trial: outcome.trial,
            time_s: outcome.time_s,
            final_error: outcome.delta,
            contact_s: outcome.contacts.first().copied(),
        });
        Ok(Some(TrialRecord::new(outcome, end)))
    }

    /// The 1 kHz loop of one trial (`None`: interrupted). No allocation except on its error
    /// paths.
    fn ticks(&mut self, trial: u32) -> Result<Option<TrialEnd>> {
        let m = self.model.m();
        if let Some(d) = &mut self.due {
            d.reset();
        }
        loop {
            let window = self.due.as_ref().and_then(DuePredictor::window);
            let state = match self.wait_sample(window)? {
                ControlFlow::Continue(state) => state,
                ControlFlow::Break(end) => return Ok(end),
            };
            let woke = Instant::now();
            if !self.core.admit(&state) {
                continue; // another trial's, or already answered
            }
            self.count_wake(window, woke, state.plant_time);
            self.meter.begin();
            self.drain_diagnostics()?;
            let answer = match self.step(trial, &state)? {
                ControlFlow::Continue(answer) => answer,
                ControlFlow::Break(end) => return Ok(Some(end)),
            };
            let computed = woke.elapsed();
            // The command goes out first; the telemetry after it does not delay the plant.
            let ports = &self.ports;
            if answer.end.is_none() {
                self.meter.send(|| ports.send_command(&answer.command))?;
            }
            let sent = woke.elapsed();
            self.push_tick(trial, m, &state, &answer);
            self.meter.end();
            if let Some(end) = answer.end {
                return Ok(Some(end));
            }
            self.compute.record(computed);
            self.tick.record(sent);
            if (answer.tick + 1).is_multiple_of(SIGNAL_POLL_TICKS) && ipc::termination_flag() {
                self.interrupted = true;
                return Ok(None);
            }
        }
    }

    /// Waits for the next sample: with a spin `window`, asleep to its start (at most a
    /// period after the last sample: see `DuePredictor::window`) and the caches warmed for
    /// the step while the sample is on its way (a process that slept finds them cold).
    /// `Break`: the trial ends without one (`None`: interrupted).
    #[inline]
    fn wait_sample(
        &mut self,
        window: Option<SpinWindow>,
    ) -> Result<ControlFlow<Option<TrialEnd>, StateSample>> {
        if let Some(w) = window {
            w.sleep_to_start();
            self.core.warm();
        }
        match self
            .ports
            .wait_state_in(self.wake, self.peer_timeout, window)
        {
            Ok(Some(state)) => Ok(ControlFlow::Continue(state)),
            Ok(None) => Ok(ControlFlow::Break(Some(TrialEnd::NoSample))),
            Err(IpcError::Interrupted { .. }) => {
                self.interrupted = true;
                Ok(ControlFlow::Break(None))
            }
            Err(e) => Err(e).context("waiting for a state sample"),
        }
    }

    /// Counts how an admitted sample seen at `woke` was met (in the spin `window` or by the
    /// event) and tells the due time's predictor.
    #[inline]
    fn count_wake(&mut self, window: Option<SpinWindow>, woke: Instant, plant_time: f64) {
        if let Some(w) = window {
            if woke < w.until {
                self.spin_window.in_window += 1;
            } else {
                self.spin_window.by_event += 1;
            }
        }
        if let Some(d) = &mut self.due {
            d.seen(woke, plant_time);
        }
    }

    /// Hands the diagnostics published with the sample to the core.
    #[inline]
    fn drain_diagnostics(&mut self) -> Result<()> {
        let ports = &self.ports;
        while let Some(d) = self.meter.ipc(|| ports.try_receive_diagnostics())? {
            self.core.diagnostics(&d);
        }
        Ok(())
    }

    /// The trial controller's step on `state`: its answer, or (`Break`) the trial's end on a
    /// flagged sample or a failed step.
    #[inline]
    fn step(&mut self, trial: u32, state: &StateSample) -> Result<ControlFlow<TrialEnd, Answer>> {
        let core = &mut self.core;
        match self.meter.lib(|| core.step(state)) {
            Step::Answer {
                command,
                info,
                tick,
                end,
            } => Ok(ControlFlow::Continue(Answer {
                command,
                info,
                tick,
                end,
            })),
            Step::Flagged(end) => {
                self.meter.discard();
                Ok(ControlFlow::Break(end))
            }
            Step::Failed { error, first: true } => {
                bail!(
                    "trial {trial}: the first sample does not fit the controller's model: \
                     {error}"
                )
            }
            Step::Failed { error, .. } => {
                self.meter.discard();
                errln!(
                    "controller: trial {trial}, tick {}: {error}",
                    self.core.ticks()
                );
                Ok(ControlFlow::Break(TrialEnd::ControllerError))
            }
        }
    }

    /// Pushes the tick's telemetry (the first `m` torques), and a robot pose every
    /// [`POSE_EVERY`] ticks.
    #[inline]
    fn push_tick(&mut self, trial: u32, m: usize, state: &StateSample, answer: &Answer) {
        let mut tau = [0.0; MAX_JOINTS];
        for (t, c) in tau.iter_mut().zip(&answer.command.tau).take(m) {
            *t = *c;
        }
        self.telemetry.push(Tick {
            trial,
            time: state.plant_time,
            s: answer.info.s,
            sdot: answer.info.sdot,
            tau,
            n_tau: m.min(MAX_JOINTS) as u8,
            path_deviation: self.core.deviation(),
        });
        if answer.tick.is_multiple_of(POSE_EVERY)
            && self.telemetry.is_active()
            && let Ok(q) = state.positions()
            && let Some(pose) = robot_event(self.model, q, trial, state.plant_time)
        {
            self.telemetry.push(pose);
        }
    }

    /// The switch points the trial went through (after the loop: this allocates).
    fn push_switches(&mut self, trial: u32) {
        let points = self.core.switches();
        if self.telemetry.is_active() && !points.is_empty() {
            self.telemetry.push(Event::Switches {
                trial,
                points: points.to_vec(),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD: Duration = Duration::from_millis(1);
    const LEAD: Duration = Duration::from_micros(100);

    fn us(n: u64) -> Duration {
        Duration::from_micros(n)
    }

    #[test]
    fn the_window_is_around_the_earliest_bound_of_the_plants_clock() {
        let t0 = Instant::now() + Duration::from_secs(1);
        let mut d = DuePredictor::new(PERIOD, LEAD);
        assert_eq!(d.window(), None, "no window before the first sample");
        // Plant time 0.010 s seen 30 us late (an event wake-up), the next two at once.
        d.seen(t0 + us(10_030), 0.010);
        let w = d.window().expect("a window");
        assert_eq!((w.from, w.until), (t0 + us(10_930), t0 + us(11_130)));
        d.seen(t0 + us(11_001), 0.011);
        let w = d.window().expect("a window");
        assert_eq!((w.from, w.until), (t0 + us(11_901), t0 + us(12_101)));
        // A late sample does not move the estimate later.
        d.seen(t0 + us(12_080), 0.012);
        let w = d.window().expect("a window");
        assert_eq!(w.from, t0 + us(12_901));
        // A plant clock that runs slower than ours (the bound moves 0.05 us a sample, 50 ppm)
        // is followed, not lost.
        let mut late = 0.0;
        for k in 13..20013u64 {
            late += 0.05;
            d.seen(
                t0 + us(k * 1000 + 1) + Duration::from_secs_f64(late * 1e-6),
                k as f64 * 1e-3,
            );
        }
        let w = d.window().expect("a window");
        let due = t0 + us(20013 * 1000 + 1) + Duration::from_secs_f64(late * 1e-6);
        assert!(w.from < due && due < w.until, "{w:?} against {due:?}");
        d.reset();
        assert_eq!(d.window(), None, "a new trial starts without a window");
    }

    #[test]
    fn a_faster_plant_is_met_at_its_pace_and_a_missed_sample_does_not_delay_the_window() {
        let t0 = Instant::now() + Duration::from_secs(1);
        // A plant at 2 kHz against loop.rate_hz = 1000: samples every 0.5 ms.
        let mut d = DuePredictor::new(PERIOD, LEAD);
        d.seen(t0 + us(10_000), 0.010);
        d.seen(t0 + us(10_500), 0.0105);
        let w = d.window().expect("a window");
        let due = t0 + us(11_000);
        assert!(w.from < due && due < w.until, "{w:?} against {due:?}");
        // At 1 kHz a sample missed (the next seen is two periods on): the window stays a
        // period after the last one seen, never two.
        let mut d = DuePredictor::new(PERIOD, LEAD);
        d.seen(t0 + us(10_000), 0.010);
        d.seen(t0 + us(12_000), 0.012);
        let w = d.window().expect("a window");
        assert_eq!((w.from, w.until), (t0 + us(12_900), t0 + us(13_100)));
        // The same plant time twice (a fault's flagged repeat) keeps the step and the window.
        d.seen(t0 + us(12_010), 0.012);
        let w = d.window().expect("a window");
        assert_eq!((w.from, w.until), (t0 + us(12_900), t0 + us(13_100)));
    }

    #[test]
    fn a_plant_whose_phase_moved_later_is_met_in_the_window_again_after_the_recent_samples() {
        let t0 = Instant::now() + Duration::from_secs(1);
        let mut d = DuePredictor::new(PERIOD, LEAD);
        for k in 0..100u64 {
            d.seen(t0 + us(k * 1000 + 2), k as f64 * 1e-3);
        }
        // The plant skipped a deadline: from plant time 0.100 s on, each sample goes out a
        // period later than before, and is met by the event 40 us after the window.
        let mut met_in_window = None;
        for k in 100..200u64 {
            let sent = t0 + us(k * 1000 + 1000);
            let w = d.window().expect("a window");
            if w.from <= sent && sent < w.until {
                met_in_window = Some(k);
                break;
            }
            d.seen(sent + us(40), k as f64 * 1e-3);
        }
        let k = met_in_window.expect("never in the window again");
        assert!(
            k <= 100 + DuePredictor::RECENT as u64,
            "in the window again after {} samples",
            k - 100
        );
        // A sample on time after a stretch of late ones comes before the window, is seen at
        // its start, and brings the estimate back by the lead.
        let mut d = DuePredictor::new(PERIOD, LEAD);
        for k in 0..100u64 {
            d.seen(t0 + us(k * 1000 + 300), k as f64 * 1e-3);
        }
        let w = d.window().expect("a window");
        let on_time = t0 + us(100_000);
        assert!(on_time < w.from, "{w:?}");
        d.seen(w.from, 0.1);
        let w2 = d.window().expect("a window");
        assert_eq!(w2.from + LEAD, w.from + PERIOD, "back by the lead");
    }

    #[test]
    fn a_plant_time_that_is_no_time_gives_no_window() {
        let t0 = Instant::now() + Duration::from_secs(1);
        for bad in [f64::NAN, -1.0, f64::INFINITY, 1e300] {
            let mut d = DuePredictor::new(PERIOD, LEAD);
            d.seen(t0, bad);
            assert_eq!(d.window(), None, "{bad}");
            // A good sample after it starts the estimate again; a bad one drops it.
            d.seen(t0 + us(1000), 0.001);
            assert!(d.window().is_some(), "{bad}");
            d.seen(t0 + us(2000), bad);
            assert_eq!(d.window(), None, "{bad}");
        }
        let mut d = DuePredictor::new(PERIOD, Duration::ZERO);
        d.seen(t0, 0.001);
        assert_eq!(d.window(), None, "a zero lead spins nowhere");
    }
}
