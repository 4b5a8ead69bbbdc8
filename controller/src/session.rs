//! The controller's session with a plant: wires the iceoryx2 ports, the wall clock, the
//! telemetry channel and the allocation meter to the pure [`ControllerCore`], and runs the
//! learning loop ([`learn`]) over them.
//!
//! # Per tick (the 1 kHz path)
//! Wait for the next sample ([`ipc.controller_wake`](common::config::IpcConfig::controller_wake));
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
use crate::experiment::{Experiment, Flow, learn};
use crate::scene::robot_event;
use crate::state::{LearningState, StateWriter};
use crate::telemetry::{Event, Telemetry, Tick};
use anyhow::{Context, Result, bail};
use common::config::{ControlRole, WakeMode};
use common::errln;
use common::ipc::{self, ControllerPorts, IpcError, IpcNode};
use common::learning::{History, Learner, Plan, TrialEnd, TrialRecord};
use common::messages::{ERR_UNREACHABLE, MAX_JOINTS, TrialKind, error_text};
use common::model::Model;
use common::runtime::{AllocMeter, LatencyHistogram, RtStatus, configure_thread};
use std::time::{Duration, Instant};

/// A robot pose goes to the telemetry every this many ticks (20 ms at 1 kHz).
pub const POSE_EVERY: u64 = 20;
/// Ticks between two checks for SIGINT / SIGTERM.
const SIGNAL_POLL_TICKS: u64 = 200;
/// The first trial request may wait this long for the plant to come up.
/// Longest wait for the answer to the `REQ_STOP` sent after an interruption.
const INTERRUPTED_STOP_TIMEOUT: Duration = Duration::from_millis(25);

const STARTUP_TIMEOUT: Duration = Duration::from_secs(15);

/// What the session measured.
#[derive(Debug)]
pub struct SessionResult {
    /// From waking on a sample to its command built (before the publish).
    pub compute: LatencyHistogram,
    /// From waking on a sample to its command sent (published and the plant notified).
    pub tick: LatencyHistogram,
    /// Allocations per tick.
    pub meter: AllocMeter,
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
    let node = ipc::make_node(&format!("tol-controller-{}", std::process::id()))?;
    let ports = ControllerPorts::open(&node, instance)
        .with_context(|| format!("opening the controller's ports on instance `{instance}`"))?;
    // Installs iceoryx2's SIGINT/SIGTERM handler: from here on the loop polls it.
    if ipc::termination_requested(&node) {
        bail!("interrupted while starting");
    }
    // A closed terminal (SIGHUP) stops it like SIGTERM: cleanly, with its report.
    common::runtime::hangup_as_termination();
    // Before this thread pins itself: the writer runs beside the loop, not on its CPU.
    let writer = StateWriter::spawn(state_path.to_path_buf())?;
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
    let (q0, joints) = exp.start_joints()?;
    let mut session = Session {
        ports,
        node: &node,
        core: ControllerCore::new(exp.trial_controller()?, exp.max_ticks),
        telemetry,
        model: &exp.model,
        wake: exp.cfg.ipc.controller_wake,
        peer_timeout: Duration::from_secs_f64(exp.cfg.ipc.peer_timeout_s),
        first_request: true,
        q0,
        joints,
        compute: LatencyHistogram::new(),
        tick: LatencyHistogram::new(),
        meter: AllocMeter::new(),
        interrupted: false,
    };
    let optimal = exp.profile.time;
    let faulted = std::cell::Cell::new(false);
    learn(
        learner,
        history,
        exp.trials,
        options.all_trials,
        optimal,
        |trial, plan| session.trial(trial, plan),
        |record, learner, history| {
            let o = &record.outcome;
            errln!(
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
            writer.save(LearningState::new(exp, learner, history))?;
            if record.end == TrialEnd::Fault {
                errln!(
                    "controller: the plant faulted in trial {} (see the plant's message); the \
                     experiment stops here",
                    o.trial
                );
                faulted.set(true);
                return Ok(Flow::Stop);
            }
            Ok(Flow::Continue)
        },
    )?;
    let interrupted = session.interrupted;
    if options.shutdown_plant && !interrupted {
        match session
            .ports
            .request(TrialKind::Shutdown, 0, &[], &[], session.peer_timeout)
        {
            Ok(r) if r.is_accepted() => {}
            Ok(r) => errln!(
                "controller: the plant refused the shutdown (code {})",
                r.error_code
            ),
            Err(e) => errln!("controller: shutting the plant down: {e}"),
        }
    }
    writer.finish()?;
    Ok(SessionResult {
        compute: session.compute,
        tick: session.tick,
        meter: session.meter,
        rt,
        interrupted,
        faulted: faulted.get(),
    })
}

/// The per-tick machinery of the controller (on the thread that opened the ports).
struct Session<'a> {
    ports: ControllerPorts,
    node: &'a IpcNode,
    core: ControllerCore,
    telemetry: &'a mut Telemetry,
    model: &'a Model,
    wake: WakeMode,
    peer_timeout: Duration,
    first_request: bool,
    q0: [f64; MAX_JOINTS],
    joints: usize,
    compute: LatencyHistogram,
    tick: LatencyHistogram,
    meter: AllocMeter,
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
            if response.error_code == ERR_UNREACHABLE {
                bail!(
                    "trial {trial}: the {kind:?} request did not reach the plant: {} (error \
                     code {}); is the link to the plant's host up?",
                    error_text(response.error_code),
                    response.error_code
                );
            }
            bail!(
                "trial {trial}: the plant refused the {kind:?} request (error code {}: {}); is \
                 it simulating the same scenario?",
                response.error_code,
                error_text(response.error_code)
            );
        }
        Ok(true)
    }

    /// Runs one trial over IPC; `None` when a signal interrupted it (nothing to learn from).
    fn trial(&mut self, trial: u32, plan: &Plan) -> Result<Option<TrialRecord>> {
        if self.signalled() {
            return Ok(None);
        }
        self.core.begin(trial, plan);
        if !self.request(TrialKind::Reset, trial)? || !self.request(TrialKind::Start, trial)? {
            return Ok(None);
        }
        let end = self.ticks(trial)?;
        self.push_switches(trial);
        let Some(end) = end else {
            // Leave the plant holding, not ticking; a failure here changes nothing (without
            // commands the plant's watchdog stops it anyway). Bounded short: a live plant
            // answers within a tick or two, and a dead one (the launcher stops us because it
            // died) must not hold the exit for the whole peer timeout.
            let _ = self
                .ports
                .request(TrialKind::Stop, trial, &[], &[], INTERRUPTED_STOP_TIMEOUT);
            return Ok(None);
        };
        if !self.request(TrialKind::Stop, trial)? {
            return Ok(None);
        }
        let outcome = self.core.outcome();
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
        loop {
            let ports = &self.ports;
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
            if !self.core.admit(&state) {
                continue; // another trial's, or already answered
            }
            self.meter.begin();
            while let Some(d) = self.meter.ipc(|| ports.try_receive_diagnostics())? {
                self.core.diagnostics(&d);
            }
            let core = &mut self.core;
            let (command, info, tick, end) = match self.meter.lib(|| core.step(&state)) {
                Step::Answer {
                    command,
                    info,
                    tick,
                    end,
                } => (command, info, tick, end),
                Step::Flagged(end) => {
                    self.meter.discard();
                    return Ok(Some(end));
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
                    return Ok(Some(TrialEnd::ControllerError));
                }
            };
            let computed = woke.elapsed();
            // The command goes out first; the telemetry after it does not delay the plant.
            let ports = &self.ports;
            if end.is_none() {
                self.meter.send(|| ports.send_command(&command))?;
            }
            let sent = woke.elapsed();
            let mut tau = [0.0; MAX_JOINTS];
            for (t, c) in tau.iter_mut().zip(&command.tau).take(m) {
                *t = *c;
            }
            self.telemetry.push(Tick {
                trial,
                time: state.plant_time,
                s: info.s,
                sdot: info.sdot,
                tau,
                n_tau: m.min(MAX_JOINTS) as u8,
                path_deviation: self.core.deviation(),
            });
            if tick.is_multiple_of(POSE_EVERY)
                && self.telemetry.is_active()
                && let Ok(q) = state.positions()
                && let Some(pose) = robot_event(self.model, q, trial, state.plant_time)
            {
                self.telemetry.push(pose);
            }
            self.meter.end();
            if let Some(end) = end {
                return Ok(Some(end));
            }
            self.compute.record(computed);
            self.tick.record(sent);
            if (tick + 1).is_multiple_of(SIGNAL_POLL_TICKS) && ipc::termination_requested(self.node)
            {
                self.interrupted = true;
                return Ok(None);
            }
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
