//! The seam a learning law implements ([`LearningLaw`]) and the one list of the laws there are
//! ([`LearnerKind`]): a new law is a file with a type that implements the trait, a variant of
//! the list, and its two lines in `super::learner` (build it, read its persisted state back).
//!
//! A law plans each trial ([`LearningLaw::plan`]), learns from its outcome
//! ([`LearningLaw::update`]: only a trial it can learn from, `TrialRecord::learnable`), says
//! when it is done ([`LearningLaw::converged`]) and what its table row is, and persists its
//! whole state as JSON ([`LearningLaw::state`]) so that a run can be resumed.

use super::error::LawError;
use super::outcome::TrialOutcome;
use super::sequence::Plan;
use super::table::TableRow;
use crate::constraints::Constraints;
use serde::{Deserialize, Serialize};
use std::any::Any;

/// A learning law: what the trial loop asks of it between trials.
pub trait LearningLaw: std::fmt::Debug + Send {
    /// Which law it is.
    fn kind(&self) -> LearnerKind;

    /// The plan of the next trial.
    fn plan(&self) -> Result<Plan, LawError>;

    /// Learns from a finished trial (one that `TrialRecord::learnable` admits).
    fn update(&mut self, outcome: &TrialOutcome);

    /// Whether the law has converged: its stop rule.
    fn converged(&self) -> bool;

    /// The table row of a trial that ran with the current state (called before
    /// [`LearningLaw::update`]).
    fn table_row(&self, outcome: &TrialOutcome) -> TableRow;

    /// What makes this (persisted) law unfit to continue in place of `fresh`, the law the
    /// current configuration would start (another kind, other parameters, a state out of its
    /// ranges or order). Empty when it can be resumed.
    fn resume_problems(&self, fresh: &dyn LearningLaw) -> Vec<String>;

    /// Re-attaches what its persisted state does not carry (the controller's model), after
    /// it was read back.
    fn attach(&mut self, _constraints: Constraints) {}

    /// Plans on `constraints` from now on: the rows of the model the identification adopted
    /// in place of the one before ([`crate::learning::identify`]). A law that plans on the
    /// model re-plans from the new one's optimum; one that does not keeps what it learned of
    /// the switch points (the trial controller integrates and tracks on the new model). Either
    /// way it is not converged until a trial on the new model says so.
    fn adopt_model(&mut self, constraints: Constraints);

    /// The whole state, as JSON (what the learning state file holds).
    fn state(&self) -> serde_json::Value;

    /// A copy of the law.
    fn clone_law(&self) -> Box<dyn LearningLaw>;

    /// The law as `Any` (for [`crate::learning::Learner::law`]).
    fn as_any(&self) -> &dyn Any;
}

/// The learning laws there are (`learning.learner`, `--learner`): the one list.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
#[value(rename_all = "lowercase")]
pub enum LearnerKind {
    /// The paper's law (its sections 3 and 4).
    Paper,
    /// Seeded from the reference optimum of the controller's model.
    Seeded,
}

impl LearnerKind {
    /// Every kind, in the order the documentation lists them.
    pub const ALL: [LearnerKind; 2] = [LearnerKind::Paper, LearnerKind::Seeded];

    /// The name the config, the command line and the state file use.
    pub fn name(self) -> &'static str {
        match self {
            LearnerKind::Paper => "paper",
            LearnerKind::Seeded => "seeded",
        }
    }
}
