//! What a trial produced and how it is recorded: the same types from the in-process runner and
//! from the processes, in the learning state and in the summary.

use super::table::TableRow;
use serde::{Deserialize, Serialize};

/// What a trial produced (the same type from the in-process runner and from the processes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialOutcome {
    /// Trial number (1-based).
    pub trial: u32,
    /// Switch points the trial ran with.
    pub switch_points: Vec<f64>,
    /// `s` where the motion stopped (interpolated inside the last tick).
    pub s_end: f64,
    /// Final error `delta = s_end - sf`.
    pub delta: f64,
    /// Duration until `sdot <= 0` (interpolated inside the last tick), s.
    pub time_s: f64,
    /// `s` where the state first went above the MVC, per contact region.
    pub contacts: Vec<f64>,
    /// Largest distance of the plant from the path (ground truth), path units.
    pub max_path_deviation: f64,
    /// Largest `|tau_i| / tau_max_i` applied.
    pub peak_torque_ratio: f64,
    /// `sdot` at the first switch point (the paper's `sdot^i` column).
    pub sdot_at_switch: f64,
    /// Measured `s` where each phase of the sequence ended, in order (interpolated inside the
    /// tick; a phase left on its speed end ends where `sdot` reached that speed); phases never
    /// left are missing at the end.
    #[serde(default)]
    pub switch_s: Vec<f64>,
    /// Measured `sdot` where each phase ended (same entries as `switch_s`).
    #[serde(default)]
    pub switch_sdot: Vec<f64>,
    /// Whether each ended phase was left on its speed end (same entries as `switch_s`).
    #[serde(default)]
    pub switch_by_speed: Vec<bool>,
    /// Ended by timeout or fault rather than by stopping.
    pub aborted: bool,
    /// Ticks on which the torque QP failed and the last torque was held.
    pub solver_failures: u32,
}

impl TrialOutcome {
    /// Whether the trial touched the non-feasible region.
    pub fn contact(&self) -> bool {
        !self.contacts.is_empty()
    }
}

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialEnd {
    /// The final deceleration brought `sdot` to zero.
    Stopped,
    /// `loop.max_trial_s` passed first.
    Timeout,
    /// The plant flagged a fault.
    Fault,
    /// The plant's watchdog stopped it.
    Watchdog,
    /// No state sample within `ipc.peer_timeout_s`.
    NoSample,
    /// The trial controller failed on a sample (kinematics, constraints, malformed sample).
    ControllerError,
}

impl TrialEnd {
    /// Whether the learner learns from a trial that ended so: a stop or a timeout (what the
    /// in-process runner produces too); not from a fault, a watchdog stop, a lost plant or a
    /// controller error, whose outcome says nothing about the switch points (the next trial
    /// repeats the plan).
    pub fn learnable(self) -> bool {
        matches!(self, TrialEnd::Stopped | TrialEnd::Timeout)
    }
}

/// One trial as recorded (the summary's `trials` entries and the learning state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// The outcome, field for field (`trial`, `switch_points`, `delta`, `time_s`, ...).
    #[serde(flatten)]
    pub outcome: TrialOutcome,
    /// Whether the trial touched the non-feasible region.
    pub contact: bool,
    /// How it ended.
    pub end: TrialEnd,
    /// Percent above the reference optimum (the controller's model), `100 (t / t_opt - 1)`.
    #[serde(default)]
    pub gap_percent: Option<f64>,
}

impl TrialRecord {
    /// Records an outcome.
    pub fn new(outcome: TrialOutcome, end: TrialEnd) -> Self {
        Self {
            contact: outcome.contact(),
            outcome,
            end,
            gap_percent: None,
        }
    }

    /// With its percent above the optimum `optimal_time_s`.
    #[must_use]
    pub fn with_gap(mut self, optimal_time_s: f64) -> Self {
        if optimal_time_s > 0.0 && optimal_time_s.is_finite() {
            self.gap_percent = Some(100.0 * (self.outcome.time_s / optimal_time_s - 1.0));
        }
        self
    }
}

/// Trials run so far and their table rows (also the persisted learning state's history).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct History {
    /// One record per trial, in order.
    pub trials: Vec<TrialRecord>,
    /// The table row of each trial (taken before the learner's update).
    pub rows: Vec<TableRow>,
}

impl History {
    /// The outcomes, in order.
    pub fn outcomes(&self) -> Vec<TrialOutcome> {
        self.trials.iter().map(|t| t.outcome.clone()).collect()
    }

    /// The learned motion: the latest trial that stopped within `beta` of `sf` without
    /// contact.
    pub fn learned(&self, beta: f64) -> Option<&TrialRecord> {
        self.trials.iter().rev().find(|t| {
            !t.contact
                && !t.outcome.aborted
                && t.end == TrialEnd::Stopped
                && t.outcome.delta.abs() < beta
        })
    }
}
