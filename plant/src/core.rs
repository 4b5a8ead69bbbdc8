//! The plant's state machine between the IPC loop and [`PlantSim`]: trial requests, command
//! checks, the watchdog and its safe stop, faults, flags and counters. No IPC, no clock: the
//! loops in [`crate::loops`] feed it requests and commands and publish what it produces.
//!
//! Per tick ([`PlantCore::tick`]) it does what [`common::sim::run_trial`] does between two
//! samples, `apply(cmd)` then `tick()`, then `sample()` and `diagnostics()`, on the same
//! [`PlantSim`], so a lockstep run over IPC is bit-identical to the in-process runner.
//!
//! Rules:
//! - A command must carry the running trial's number (others are stale: the loop drops them)
//!   and pass [`TorqueCommand::torques`] with one torque per actuator; otherwise it is
//!   refused (counted, [`FLAG_REFUSED`] on the next sample) and the last torque is held.
//! - A tick without a fresh command is counted late ([`FLAG_LATE`]). For up to `hold_ticks`
//!   such ticks in a row the plant holds the last torque (zero-order hold: one late command
//!   is jitter, not a lost controller); after that it applies the safe stop's brake
//!   ([`crate::brake`], [`FLAG_STOPPING`]) until a valid command comes again, so a
//!   bang-bang torque is never driven on into the workspace; `watchdog_ticks` ticks in a row
//!   without a valid command trip the watchdog: the safe stop latches ([`FLAG_WATCHDOG`] on
//!   every sample, commands ignored until the next reset) and the loop brakes to rest.
//! - A stop request while the robot moves, a shutdown, a signal: the safe stop latches the
//!   same way ([`PlantCore::begin_stop`]) and the loop brakes to rest before it answers or
//!   exits; at rest the plant holds (not ticking) until the next reset.
//! - The integration failing (the state left the model's domain) is a fault: ticking stops,
//!   the last good state is published once more with [`FLAG_FAULT`] under the next sequence
//!   number (so that a controller that answered the last sample sees it), until the next
//!   reset; [`PlantCore::take_fault`] gives the cause.
//! - Reset accepts only the experiment this plant simulates (a reset carrying another
//!   fingerprint is refused with [`ERR_MISMATCH`], see `common::config::fingerprint`) and
//!   only the path start at rest (what [`PlantSim::reset_on_path`] offers):
//!   `q0` within 1e-6 rad of it, `qd0` within 1e-9 rad/s of zero; others are refused.

use crate::brake::{HOLD_SPEED, brake_torque, hold_position_torque};
use common::config::Fingerprint;
use common::messages::{
    Diagnostics, ERR_LENGTH_MISMATCH, ERR_MISMATCH, ERR_REFUSED, FLAG_FAULT, FLAG_LATE,
    FLAG_REFUSED, FLAG_STOPPING, FLAG_WATCHDOG, MAX_ACTUATORS, MAX_JOINTS, StateSample,
    TorqueCommand, TrialKind, TrialRequest, TrialResponse,
};
use common::model::MAX_DOF;
use common::path::Path;
use common::reports::{PlantCounters, StopCause};
use common::sim::{PlantSim, SimError};

/// How close a reset's `q0` must be to the path start, rad.
const RESET_Q_TOL: f64 = 1e-6;
/// How close a reset's `qd0` must be to rest, rad/s.
const RESET_QD_TOL: f64 = 1e-9;
/// Generalized speed below which the safe stop counts as at rest.
pub const REST_SPEED: f64 = 1e-4;

/// What the loop must do after a trial request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Effect {
    /// Nothing more.
    None,
    /// A trial started: publish [`PlantCore::diagnostics`] and [`PlantCore::sample`] (tick 0).
    Started,
    /// Acknowledged a shutdown: leave the loop (braking first if the robot moves).
    Shutdown,
    /// A stop while the robot moves: brake it to rest ([`PlantCore::safe_stop`] is set),
    /// then send the response.
    Brake,
}

/// The plant between the IPC loop and the simulation.
#[derive(Debug)]
pub struct PlantCore {
    sim: PlantSim,
    path: Path,
    start_q: [f64; MAX_JOINTS],
    joints: usize,
    actuators: usize,
    watchdog_ticks: u64,
    hold_ticks: u64,
    trial: u32,
    reset_done: bool,
    running: bool,
    /// The latched safe stop of this trial, and what started it.
    stopping: Option<StopCause>,
    /// Where a stop holds the robot once it got slow (generalized coordinates).
    hold_at: Option<[f64; MAX_DOF]>,
    fault: bool,
    /// Why the last fault happened, until the loop takes it.
    fault_cause: Option<SimError>,
    misses: u64,
    /// What this plant simulates ([`PlantCore::set_fingerprint`]).
    fingerprint: Option<Fingerprint>,
    /// A reset refused for another experiment's fingerprint: its trial and what differs.
    mismatch: Option<(u32, String)>,
    counters: PlantCounters,
    sample: StateSample,
    diag: Diagnostics,
}

impl PlantCore {
    /// A plant around `sim` for `path`; without a valid command it holds the last torque for
    /// `hold_ticks` ticks, then brakes, and the watchdog trips after `watchdog_ticks` ticks in
    /// a row.
    pub fn new(
        mut sim: PlantSim,
        path: Path,
        watchdog_ticks: u64,
        hold_ticks: u64,
    ) -> Result<Self, SimError> {
        sim.reset_on_path(&path, path.s0(), 0)?;
        // The true start (a reset request is checked against it), not a noisy measurement.
        let sample = sim.sample_exact()?;
        let joints = sim.model().joints();
        let actuators = sim.model().m();
        let mut start_q = [0.0; MAX_JOINTS];
        let q = sample
            .positions()
            .map_err(|e| SimError::Message(e.to_string()))?;
        start_q[..q.len()].copy_from_slice(q);
        Ok(Self {
            sim,
            path,
            start_q,
            joints,
            actuators,
            watchdog_ticks: watchdog_ticks.max(1),
            hold_ticks,
            trial: 0,
            reset_done: false,
            running: false,
            stopping: None,
            hold_at: None,
            fault: false,
            fault_cause: None,
            misses: 0,
            fingerprint: None,
            mismatch: None,
            counters: PlantCounters::default(),
            sample,
            diag: Diagnostics::default(),
        })
    }

    /// Whether a trial is ticking.
    pub fn running(&self) -> bool {
        self.running
    }

    /// The trial being run (or last reset).
    pub fn trial(&self) -> u32 {
        self.trial
    }

    /// The last sample produced (what the loop publishes).
    pub fn sample(&self) -> &StateSample {
        &self.sample
    }

    /// The diagnostics of the last sample.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// Counters so far.
    pub fn counters(&self) -> PlantCounters {
        self.counters
    }

    /// The latched safe stop of this trial, if any, and what started it.
    pub fn safe_stop(&self) -> Option<StopCause> {
        self.stopping
    }

    /// Whether the robot is at rest (every generalized speed below [`REST_SPEED`]).
    pub fn at_rest(&self) -> bool {
        let (_, gd) = self.sim.state();
        gd.iter().all(|v| v.abs() < REST_SPEED)
    }

    /// The largest joint speed of the last sample, rad/s (what the encoders last said).
    pub fn sample_speed(&self) -> f64 {
        self.sample
            .velocities()
            .map_or(f64::NAN, |qd| qd.iter().fold(0.0, |m, v| m.max(v.abs())))
    }

    /// The tick period, s.
    pub fn dt(&self) -> f64 {
        self.sim.dt()
    }

    /// What this plant simulates: a reset carrying another fingerprint is refused
    /// ([`ERR_MISMATCH`]), and every response carries this one.
    pub fn set_fingerprint(&mut self, fingerprint: Fingerprint) {
        self.fingerprint = Some(fingerprint);
    }

    /// The fingerprint of the last reset refused for being another experiment's, once (for
    /// the loop to say what differs; not on the per-tick path).
    pub fn take_mismatch(&mut self) -> Option<(u32, String)> {
        self.mismatch.take()
    }

    /// Handles one trial request (see the module docs for the rules).
    pub fn handle(&mut self, request: &TrialRequest) -> (TrialResponse, Effect) {
        let (response, effect) = self.handle_request(request);
        (self.stamp(response), effect)
    }

    /// `response` with this plant's fingerprint (every response carries it).
    pub fn stamp(&self, response: TrialResponse) -> TrialResponse {
        match self.fingerprint {
            Some(f) => response.with_fingerprint(f.0),
            None => response,
        }
    }

    fn handle_request(&mut self, request: &TrialRequest) -> (TrialResponse, Effect) {
        let now = self.sim.time();
        let kind = match request.kind() {
            Ok(kind) => kind,
            Err(e) => return self.refuse(request, e.code()),
        };
        match kind {
            TrialKind::Reset => self.reset(request),
            TrialKind::Start => self.start(request, now),
            TrialKind::Stop => self.stop(request, now),
            TrialKind::Shutdown => self.shutdown(request, now),
        }
    }

    /// A reset: to the path start at rest, for this plant's experiment only.
    fn reset(&mut self, request: &TrialRequest) -> (TrialResponse, Effect) {
        let (q0, qd0) = match request.initial_state() {
            Ok(state) => state,
            Err(e) => return self.refuse(request, e.code()),
        };
        match (request.fingerprint(), self.fingerprint) {
            (Err(e), _) => return self.refuse(request, e.code()),
            (Ok(Some(theirs)), Some(ours)) if theirs != &ours.0 => {
                self.mismatch = Some((request.trial, ours.difference(theirs)));
                return self.refuse(request, ERR_MISMATCH);
            }
            _ => {}
        }
        if q0.len() != self.joints {
            return self.refuse(request, ERR_LENGTH_MISMATCH);
        }
        let near_start = q0
            .iter()
            .zip(&self.start_q)
            .all(|(a, b)| (a - b).abs() <= RESET_Q_TOL);
        let at_rest = qd0.iter().all(|v| v.abs() <= RESET_QD_TOL);
        if !(near_start && at_rest) {
            return self.refuse(request, ERR_REFUSED);
        }
        if self
            .sim
            .reset_on_path(&self.path, self.path.s0(), request.trial)
            .is_err()
        {
            self.counters.faults += 1;
            return self.refuse(request, ERR_REFUSED);
        }
        self.trial = request.trial;
        self.reset_done = true;
        self.running = false;
        self.stopping = None;
        self.hold_at = None;
        self.fault = false;
        self.misses = 0;
        (TrialResponse::accept(request, 0.0), Effect::None)
    }

    /// A start of the trial last reset: samples tick 0 (`now`: the plant time).
    fn start(&mut self, request: &TrialRequest, now: f64) -> (TrialResponse, Effect) {
        if !self.reset_done || request.trial != self.trial || self.fault {
            return self.refuse(request, ERR_REFUSED);
        }
        if self.running {
            return (TrialResponse::accept(request, now), Effect::None);
        }
        // Tick 0: what `run_trial` samples right after the reset.
        if self.measure(0).is_err() {
            return self.refuse(request, ERR_REFUSED);
        }
        self.running = true;
        self.counters.trials_started += 1;
        (TrialResponse::accept(request, now), Effect::Started)
    }

    /// A stop: braking a moving robot first, holding one at rest (`now`: the plant time).
    fn stop(&mut self, request: &TrialRequest, now: f64) -> (TrialResponse, Effect) {
        // A robot in motion is brought to rest first (the response waits for it);
        // at rest it is held where it is.
        if self.running && !self.at_rest() {
            self.begin_stop(StopCause::Stop);
            return (TrialResponse::accept(request, now), Effect::Brake);
        }
        self.running = false;
        (TrialResponse::accept(request, now), Effect::None)
    }

    /// A shutdown: acknowledged, with the safe stop latched if the robot moves (`now`: the
    /// plant time).
    fn shutdown(&mut self, request: &TrialRequest, now: f64) -> (TrialResponse, Effect) {
        // Mid-trial the robot is moving: the loop brakes it to rest before it exits
        // (safe stop), whoever asked; at rest it just stops.
        if self.running && !self.at_rest() {
            self.begin_stop(StopCause::Shutdown);
        } else {
            self.running = false;
        }
        (TrialResponse::accept(request, now), Effect::Shutdown)
    }

    fn refuse(&mut self, request: &TrialRequest, code: u32) -> (TrialResponse, Effect) {
        self.counters.requests_refused += 1;
        (
            TrialResponse::refuse(request, code, self.sim.time()),
            Effect::None,
        )
    }

    /// Counts a command dropped by the loop as too late (more than `bridge.max_late_ticks`).
    pub fn count_stale(&mut self) {
        self.counters.stale_commands += 1;
    }

    /// Trips the watchdog now (lockstep: no command within the peer timeout).
    pub fn trip_watchdog(&mut self) {
        self.begin_stop(StopCause::Watchdog);
    }

    /// Latches the safe stop for `cause` (the first cause of a trial is kept): from the next
    /// tick on the plant brakes, and commands are ignored until the next reset.
    pub fn begin_stop(&mut self, cause: StopCause) {
        if self.stopping.is_none() {
            self.stopping = Some(cause);
            if cause == StopCause::Watchdog {
                self.counters.watchdog_trips += 1;
            }
        }
    }

    /// One tick: `cmd` is the newest command of the running trial received since the last
    /// tick (`None`: none), `fresh` whether it answers the last published sample. Holds,
    /// applies or refuses it, runs the watchdog, integrates, and prepares the next sample and
    /// diagnostics. Does nothing unless running. No allocation.
    pub fn tick(&mut self, cmd: Option<&TorqueCommand>, fresh: bool) {
        if !self.running {
            return;
        }
        let mut flags = 0;
        if self.stopping.is_none() {
            flags |= self.take_command(cmd, fresh);
            if self.misses >= self.watchdog_ticks {
                self.trip_watchdog();
            }
        }
        // Braking: the latched safe stop, or more than `hold_ticks` ticks without a command.
        let braking = self.stopping.is_some() || self.misses > self.hold_ticks;
        if braking {
            flags |= FLAG_STOPPING;
            self.set_brake_torque();
        }
        if let Err(e) = self.sim.tick() {
            self.enter_fault(e);
            return;
        }
        if self.stopping.is_some() {
            self.counters.brake_ticks += 1;
        } else {
            self.counters.ticks += 1;
        }
        if let Err(e) = self.measure(flags) {
            self.enter_fault(e);
        }
    }

    /// Applies `cmd` if it is valid, or counts it refused, or counts the tick late without
    /// one; returns the sample's flags for it. No allocation.
    fn take_command(&mut self, cmd: Option<&TorqueCommand>, fresh: bool) -> u32 {
        let mut flags = 0;
        match cmd {
            Some(c) => {
                let valid = c.torques().is_ok_and(|t| t.len() == self.actuators);
                // Checked above: `apply` cannot fail (and would only allocate if it did).
                if valid && self.sim.apply(c).is_ok() {
                    self.misses = 0;
                    self.hold_at = None;
                    if !fresh {
                        flags |= FLAG_LATE;
                        self.counters.late_commands += 1;
                    }
                } else {
                    flags |= FLAG_REFUSED;
                    self.counters.refused_commands += 1;
                    self.misses += 1;
                }
            }
            None => {
                flags |= FLAG_LATE;
                self.counters.late_commands += 1;
                self.misses += 1;
            }
        }
        flags
    }

    /// Sets the safe stop's torque on the simulation. No allocation.
    fn set_brake_torque(&mut self) {
        let mut tau = [0.0; MAX_ACTUATORS];
        let (g, gd) = self.sim.state();
        let n = g.len().min(MAX_DOF);
        // Braking along the motion, then, once slow, holding where it got slow.
        if self.hold_at.is_none() && gd.iter().all(|v| v.abs() < HOLD_SPEED) {
            let mut at = [0.0; MAX_DOF];
            at[..n].copy_from_slice(&g[..n]);
            self.hold_at = Some(at);
        }
        let brake = match &self.hold_at {
            Some(at) => hold_position_torque(self.sim.model(), g, gd, &at[..n], &mut tau),
            None => brake_torque(self.sim.model(), g, gd, self.sim.dt(), &mut tau).map(drop),
        };
        if brake.is_ok() {
            self.sim.set_torque(&tau[..self.actuators]);
        } else {
            // Out of the model's domain: zero torque is all that is left.
            self.sim.set_torque(&[0.0; MAX_ACTUATORS][..self.actuators]);
        }
    }

    /// Samples and diagnoses the current state, in `run_trial`'s order.
    fn measure(&mut self, flags: u32) -> Result<(), SimError> {
        let mut sample = self.sim.sample()?;
        let diag = self.sim.diagnostics()?;
        sample.flags |= flags;
        if self.stopping == Some(StopCause::Watchdog) {
            sample.flags |= FLAG_WATCHDOG;
        }
        sample.late_commands = self.counters.late_commands;
        sample.refused_commands = self.counters.refused_commands;
        self.sample = sample;
        self.diag = diag;
        Ok(())
    }

    /// Fault: stop ticking; the last good state goes out once more, flagged, as a new sample
    /// (the next sequence number: a controller that already answered the last one must see
    /// it), and the cause is kept for the loop to report ([`PlantCore::take_fault`]).
    fn enter_fault(&mut self, cause: SimError) {
        self.fault = true;
        self.running = false;
        self.counters.faults += 1;
        self.fault_cause = Some(cause);
        self.sample.seq += 1;
        self.sample.flags |= FLAG_FAULT;
        self.sample.late_commands = self.counters.late_commands;
        self.sample.refused_commands = self.counters.refused_commands;
    }

    /// Stops ticking (keeps the state and the safe stop latched) until the next request.
    pub fn hold(&mut self) {
        self.running = false;
    }

    /// Whether the last tick faulted (the loop publishes the flagged sample once).
    pub fn faulted(&self) -> bool {
        self.fault
    }

    /// The cause of the last fault, once (for the loop to print; not on the per-tick path).
    pub fn take_fault(&mut self) -> Option<SimError> {
        self.fault_cause.take()
    }
}
