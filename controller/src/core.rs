//! [`ControllerCore`]: the controller's per-trial protocol as a pure state machine, beside the
//! plant's `PlantCore`: a state sample in, a torque command (or the trial's end) out. No IPC, no wall clock, no telemetry, no allocation.
//!
//! What it decides, in the order the session feeds it:
//! 1. [`ControllerCore::admit`]: a sample of another trial, or one already answered (the
//!    plant re-publishes its last sample while it waits), is skipped.
//! 2. [`ControllerCore::diagnostics`]: the plant publishes each tick's ground truth (path
//!    deviation) just before the tick's sample; records up to the admitted sample's sequence
//!    number are paired with it, a newer one waits for its own sample.
//! 3. [`ControllerCore::step`]: a sample flagged fault or watchdog ends the trial; otherwise
//!    [`TrialController::step`] estimates `(s, sdot)`, picks the phase and the torque. The
//!    trial ends when the final deceleration reaches `sdot <= 0` (that sample is not
//!    answered) or after `max_ticks` answered samples (a timeout).
//!
//! Time: the only clock the core sees is the plant's (`plant_time` and the count of samples);
//! waiting for samples, the peer timeout and latency measurements are the session's, on the
//! wall clock. So the same samples give the same commands, bit for bit, in lockstep, in
//! realtime and in the in-process runner.

use common::learning::{MAX_PHASES, Plan, TrialEnd, TrialOutcome};
use common::messages::{Diagnostics, FLAG_FAULT, FLAG_WATCHDOG, StateSample, TorqueCommand};
use common::sim::{SimError, TickInfo, TrialController};

/// What the core makes of an admitted sample.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// The trial controller answered the sample. Send `command` unless `end` is set (the
    /// trial ended on this sample: it is not answered).
    Answer {
        /// The command answering the sample.
        command: TorqueCommand,
        /// What the trial controller did (estimate, phase, target).
        info: TickInfo,
        /// How many samples of this trial were answered before this one.
        tick: u64,
        /// The trial ended on this sample.
        end: Option<TrialEnd>,
    },
    /// The plant flagged the sample (fault, watchdog): the trial is over.
    Flagged(TrialEnd),
    /// The trial controller failed on the sample; the trial ends with
    /// [`TrialEnd::ControllerError`]. `first`: it was the trial's first sample, which means
    /// the plant simulates something else than the controller's model.
    Failed {
        /// The error.
        error: SimError,
        /// It was the first sample of the trial.
        first: bool,
    },
}

/// The controller's protocol state for one trial at a time.
#[derive(Debug)]
pub struct ControllerCore {
    ctrl: TrialController,
    max_ticks: u64,
    trial: u32,
    /// Sequence number of the admitted (current) sample.
    current: Option<u64>,
    /// A diagnostics record newer than the current sample, kept for its own sample.
    pending: Option<Diagnostics>,
    /// Path deviation paired with the current sample, path units.
    deviation: f64,
    ticks: u64,
    phase: usize,
    switches: [[f64; 2]; MAX_PHASES],
    n_switches: usize,
}

impl ControllerCore {
    /// A core around `ctrl` whose trials end after at most `max_ticks` answered samples.
    pub fn new(ctrl: TrialController, max_ticks: u64) -> Self {
        Self {
            ctrl,
            max_ticks,
            trial: 0,
            current: None,
            pending: None,
            deviation: 0.0,
            ticks: 0,
            phase: 0,
            switches: [[0.0; 2]; MAX_PHASES],
            n_switches: 0,
        }
    }

    /// The trial controller (between trials: its log, a new model).
    pub fn controller_mut(&mut self) -> &mut TrialController {
        &mut self.ctrl
    }

    /// Starts trial `trial` with `plan`.
    pub fn begin(&mut self, trial: u32, plan: &Plan) {
        self.ctrl.begin_plan(trial, plan);
        self.trial = trial;
        self.current = None;
        self.pending = None;
        self.deviation = 0.0;
        self.ticks = 0;
        self.phase = 0;
        self.n_switches = 0;
    }

    /// Whether `sample` is the next one to answer (this trial's, newer than the last admitted);
    /// if so it becomes the current sample, and a held-back diagnostics record that belongs to
    /// it is paired now.
    pub fn admit(&mut self, sample: &StateSample) -> bool {
        if sample.trial != self.trial || self.current.is_some_and(|c| sample.seq <= c) {
            return false;
        }
        self.current = Some(sample.seq);
        if let Some(d) = self.pending.take() {
            if d.seq <= sample.seq {
                self.observe(&d);
            } else {
                self.pending = Some(d);
            }
        }
        true
    }

    /// One diagnostics record (call for each one received after [`Self::admit`]).
    pub fn diagnostics(&mut self, d: &Diagnostics) {
        if d.trial != self.trial {
            return;
        }
        if self.current.is_some_and(|c| d.seq <= c) {
            self.observe(d);
        } else if let Some(older) = self.pending.replace(*d) {
            self.ctrl.observe_deviation(older.path_deviation);
        }
    }

    fn observe(&mut self, d: &Diagnostics) {
        self.ctrl.observe_deviation(d.path_deviation);
        self.deviation = d.path_deviation;
    }

    /// Answers the admitted `sample` (see the module docs). No allocation except on the
    /// error path.
    pub fn step(&mut self, sample: &StateSample) -> Step {
        if sample.flags & FLAG_FAULT != 0 {
            return Step::Flagged(TrialEnd::Fault);
        }
        if sample.flags & FLAG_WATCHDOG != 0 {
            return Step::Flagged(TrialEnd::Watchdog);
        }
        let (command, info) = match self.ctrl.step(sample) {
            Ok(answer) => answer,
            Err(error) => {
                return Step::Failed {
                    error,
                    first: self.ticks == 0,
                };
            }
        };
        if info.phase != self.phase {
            self.phase = info.phase;
            if let Some(slot) = self.switches.get_mut(self.n_switches) {
                *slot = [info.s, info.sdot];
                self.n_switches += 1;
            }
        }
        let tick = self.ticks;
        self.ticks += 1;
        let end = if info.end.is_some() {
            info.end
        } else if self.ticks >= self.max_ticks {
            Some(TrialEnd::Timeout)
        } else {
            None
        };
        Step::Answer {
            command,
            info,
            tick,
            end,
        }
    }

    /// Warms the caches for the next step ([`TrialController::warm`]); the commands are the
    /// same bits with or without it.
    pub fn warm(&mut self) {
        self.ctrl.warm();
    }

    /// The path deviation paired with the current sample (ground truth, for telemetry).
    pub fn deviation(&self) -> f64 {
        self.deviation
    }

    /// The `(s, sdot)` where the trial switched phases so far.
    pub fn switches(&self) -> &[[f64; 2]] {
        &self.switches[..self.n_switches]
    }

    /// The trial's outcome so far.
    pub fn outcome(&self) -> TrialOutcome {
        self.ctrl.outcome()
    }

    /// Samples of this trial answered so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The trial being run.
    pub fn trial(&self) -> u32 {
        self.trial
    }
}
