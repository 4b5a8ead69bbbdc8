//! What a trial produced and how it is recorded: the same types from the in-process runner and
//! from the processes, in the learning state and in the summary.

use super::identify::IdentReport;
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
    /// Largest distance from the path, path units (m, or rad for a joint-space path),
    /// measured by the controller from the joint readings through its model's kinematics
    /// (so every plant has it).
    pub max_path_deviation: f64,
    /// The same from the plant's own ground truth, where it publishes it (its diagnostics).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub true_path_deviation: Option<f64>,
    /// Why the trial failed, in words (`None`: it ran as a motion the learner may learn
    /// from, or it ended for a reason its record's `end` names).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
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

    /// Whether a learner learns from this outcome of a trial that ended so: a motion that
    /// stopped as planned ([`TrialEnd::learnable`]), or a contact, even one whose trial was
    /// stopped where it left the path (the learner learns where the contact was, not a
    /// motion).
    pub fn learnable(&self, end: TrialEnd) -> bool {
        end.learnable() || (end == TrialEnd::OffPath && self.contact())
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
    /// The motion came to rest before its final deceleration: the plant did not follow.
    Stalled,
    /// The motion left the path by more than `learning.path_tolerance`.
    OffPath,
    /// The plant's time did not fit its tick count and rate.
    PlantClock,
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
    /// Whether the learner learns from a trial that ended so: only a motion that came to
    /// rest in its final deceleration, within the path tolerance, on a plant whose clock fits.
    /// Every other end is a failed trial, whose outcome says nothing reliable about the
    /// switch points (the next trial repeats the plan).
    pub fn learnable(self) -> bool {
        self == TrialEnd::Stopped
    }

    /// Whether the trial failed (see [`TrialEnd::learnable`]).
    pub fn failed(self) -> bool {
        !self.learnable()
    }

    /// Why a trial that ended so failed, in general words (the trial controller and the
    /// session say more where they know more).
    pub fn general_cause(self) -> &'static str {
        match self {
            Self::Stopped => "",
            Self::Timeout => "the motion did not come to rest within loop.max_trial_s",
            Self::Fault => "the plant faulted (its message says why)",
            Self::Watchdog => {
                "the plant's watchdog stopped the motion (no valid command for \
                 loop.watchdog_ticks ticks)"
            }
            Self::NoSample => "no state sample from the plant within ipc.peer_timeout_s",
            Self::ControllerError => {
                "the controller could not answer a sample (its message says why)"
            }
            Self::Stalled => "the motion came to rest before its final deceleration",
            Self::OffPath => "the motion left the path by more than learning.path_tolerance",
            Self::PlantClock => "the plant's time did not fit its tick count and rate",
        }
    }

    /// The end in words, for tables and messages.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Stopped => "stopped",
            Self::Timeout => "timed out",
            Self::Fault => "plant fault",
            Self::Watchdog => "plant watchdog",
            Self::NoSample => "no sample",
            Self::ControllerError => "controller error",
            Self::Stalled => "stalled",
            Self::OffPath => "off the path",
            Self::PlantClock => "plant clock",
        }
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
    /// What the identification made of the trials up to this one (`None`: the model's kind
    /// is not identified; [`crate::learning::identify`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub identification: Option<IdentReport>,
}

impl TrialRecord {
    /// Records an outcome; a failed trial's outcome without a `failure` gets the general one
    /// of its end.
    pub fn new(mut outcome: TrialOutcome, end: TrialEnd) -> Self {
        if end != TrialEnd::Stopped && outcome.failure.is_none() {
            outcome.failure = Some(end.general_cause().to_string());
        }
        Self {
            contact: outcome.contact(),
            outcome,
            end,
            gap_percent: None,
            identification: None,
        }
    }

    /// With its percent above the optimum `optimal_time_s` (none for a failed trial: its
    /// time is not a trial time).
    #[must_use]
    pub fn with_gap(mut self, optimal_time_s: f64) -> Self {
        if optimal_time_s > 0.0 && optimal_time_s.is_finite() && self.end == TrialEnd::Stopped {
            self.gap_percent = Some(100.0 * (self.outcome.time_s / optimal_time_s - 1.0));
        }
        self
    }

    /// Whether a learner learns from the trial: a motion that stopped as planned
    /// ([`TrialEnd::learnable`]), or a contact, even one whose trial was stopped where it
    /// left the path (the learner learns where the contact was, not a motion).
    pub fn learnable(&self) -> bool {
        self.outcome.learnable(self.end)
    }

    /// Whether the trial failed: nothing to learn from it.
    pub fn failed(&self) -> bool {
        !self.learnable()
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

/// What a golden file pins of a trial (`tests/golden/*.json`): the fields a learning run's
/// result is made of, compared to the last bit ([`GoldenTrial::same_bits`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoldenTrial {
    /// Trial number.
    pub trial: u32,
    /// Switch points the trial ran with.
    pub switch_points: Vec<f64>,
    /// Where the motion stopped.
    pub s_end: f64,
    /// `s_end - sf`.
    pub delta: f64,
    /// Duration, s.
    pub time_s: f64,
    /// First contacts with the MVC.
    pub contacts: Vec<f64>,
    /// `sdot` at the first switch point.
    pub sdot_at_switch: f64,
    /// Ended by timeout or fault.
    pub aborted: bool,
}

impl From<TrialOutcome> for GoldenTrial {
    fn from(o: TrialOutcome) -> Self {
        Self {
            trial: o.trial,
            switch_points: o.switch_points,
            s_end: o.s_end,
            delta: o.delta,
            time_s: o.time_s,
            contacts: o.contacts,
            sdot_at_switch: o.sdot_at_switch,
            aborted: o.aborted,
        }
    }
}

impl GoldenTrial {
    /// Equal to the last bit (`==` on floats would call `0.0` and `-0.0` equal).
    pub fn same_bits(&self, other: &Self) -> bool {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        self.trial == other.trial
            && bits(&self.switch_points) == bits(&other.switch_points)
            && self.s_end.to_bits() == other.s_end.to_bits()
            && self.delta.to_bits() == other.delta.to_bits()
            && self.time_s.to_bits() == other.time_s.to_bits()
            && bits(&self.contacts) == bits(&other.contacts)
            && self.sdot_at_switch.to_bits() == other.sdot_at_switch.to_bits()
            && self.aborted == other.aborted
    }

    /// Two runs equal trial by trial, to the last bit.
    pub fn same_run(a: &[GoldenTrial], b: &[GoldenTrial]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.same_bits(y))
    }
}
