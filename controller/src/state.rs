//! The persisted learning state (`output.dir/<instance>-<scenario>-<learner>.json`): what
//! `--resume` reads back, checked against the experiment it is resumed into: same version,
//! scenario and learner, the same learning parameters and path as the configuration (an
//! edited launch.toml is not silently overridden by the file: the differing keys are named
//! and the resume refused), and a learner state inside its ranges (switch points within the
//! path and its overshoot margin, in order). A refused file is never modified.

use crate::experiment::Experiment;
use anyhow::{Context, Result, bail};
use common::config::Learner as LearnerKind;
use common::learning::{History, Learner};
use common::runtime::write_json;
use serde::{Deserialize, Serialize};

/// Version of the learning state file.
pub const STATE_VERSION: u32 = 1;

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

impl LearningState {
    /// The state after the trials of `history`.
    pub fn new(exp: &Experiment, learner: &Learner, history: &History) -> Self {
        Self {
            version: STATE_VERSION,
            scenario: exp.scenario.clone(),
            learner: learner.clone(),
            history: history.clone(),
        }
    }

    /// Writes it (atomically: a reader never sees half a file).
    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        write_json(path, self).context("saving the learning state")
    }

    /// Reads the state at `path` for `exp` (refused, and the file left alone, when it is from
    /// another version, scenario or learner, or inconsistent).
    pub fn load(path: &std::path::Path, exp: &Experiment) -> Result<Self> {
        load_state(path, exp)
    }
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
    let problems = state.learner.resume_problems(&exp.new_learner()?);
    if !problems.is_empty() {
        bail!(
            "--resume: {} cannot continue this experiment:\n  - {}\n(restore the \
             configuration it was learned with, or run without --resume to start over; the \
             file is left as it is)",
            path.display(),
            problems.join("\n  - ")
        );
    }
    Ok(state)
}

/// Checks that `exp`'s learning state can be resumed (what the controller will check, done by
/// the launcher before it starts anything); returns the number of trials it holds.
pub fn check_resumable(exp: &Experiment) -> Result<u32> {
    let state = load_state(&exp.state_path(), exp)?;
    Ok(u32::try_from(state.history.trials.len()).unwrap_or(u32::MAX))
}
