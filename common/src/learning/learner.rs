//! [`Learner`]: the learning law of a run behind one interface ([`LearningLaw`]), and what
//! builds each kind of law and reads its persisted state back (the second half of the list
//! [`LearnerKind`]). Serialized as the law's state tagged with its kind (`"learner":
//! "paper"`), so that the learning state can be persisted and resumed.

use super::error::LawError;
use super::law::{LearnerKind, LearningLaw};
use super::outcome::TrialOutcome;
use super::paper::{PaperLaw, PaperParams};
use super::seeded::SeededLearner;
use super::sequence::{Plan, Sequence};
use super::table::TableRow;
use crate::constraints::Constraints;
use crate::reference::Profile;
use serde::{Deserialize, Serialize};

/// The learning law of a run.
#[derive(Debug)]
pub struct Learner(Box<dyn LearningLaw>);

impl Learner {
    /// A law of `kind`, built from `ctx`.
    pub fn new(kind: LearnerKind, ctx: &LawContext<'_>) -> Result<Self, LawError> {
        kind.build(ctx).map(Self)
    }

    /// Any law.
    pub fn from_law(law: Box<dyn LearningLaw>) -> Self {
        Self(law)
    }

    /// Which law it is.
    pub fn kind(&self) -> LearnerKind {
        self.0.kind()
    }

    /// The law, if it is a `T` (for tests and tools that look inside one law).
    pub fn law<T: 'static>(&self) -> Option<&T> {
        self.0.as_any().downcast_ref::<T>()
    }

    /// Plan of the next trial.
    pub fn plan(&self) -> Result<Plan, LawError> {
        self.0.plan()
    }

    /// Switching sequence of the next trial.
    pub fn sequence(&self) -> Result<Sequence, LawError> {
        Ok(self.plan()?.sequence())
    }

    /// Learn from a finished trial.
    pub fn update(&mut self, outcome: &TrialOutcome) {
        self.0.update(outcome);
    }

    /// Whether the law has converged.
    pub fn converged(&self) -> bool {
        self.0.converged()
    }

    /// The table row of a trial that ran with the current state (call before [`Self::update`]).
    pub fn table_row(&self, outcome: &TrialOutcome) -> TableRow {
        self.0.table_row(outcome)
    }

    /// What makes this (persisted) learner unfit to continue in place of `fresh`, the learner
    /// the current configuration would start ([`LearningLaw::resume_problems`]). Empty when
    /// it can be resumed.
    pub fn resume_problems(&self, fresh: &Learner) -> Vec<String> {
        self.0.resume_problems(fresh.0.as_ref())
    }

    /// Re-attaches what a learner read back does not carry (the controller's model).
    pub fn attach(&mut self, constraints: Constraints) {
        self.0.attach(constraints);
    }

    /// Plans on the identified model's `constraints` from now on ([`LearningLaw::adopt_model`]).
    pub fn adopt_model(&mut self, constraints: Constraints) {
        self.0.adopt_model(constraints);
    }
}

impl Clone for Learner {
    fn clone(&self) -> Self {
        Self(self.0.clone_law())
    }
}

impl PartialEq for Learner {
    /// The same kind with the same state.
    fn eq(&self, other: &Self) -> bool {
        self.kind() == other.kind() && self.0.state() == other.0.state()
    }
}

impl Serialize for Learner {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut state = self.0.state();
        match state.as_object_mut() {
            Some(fields) => {
                fields.insert(
                    "learner".to_string(),
                    serde_json::Value::String(self.kind().name().to_string()),
                );
            }
            None => return Err(serde::ser::Error::custom("a learner's state is not a map")),
        }
        state.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Learner {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let mut state = serde_json::Value::deserialize(deserializer)?;
        let tag = state
            .as_object_mut()
            .and_then(|fields| fields.remove("learner"))
            .ok_or_else(|| serde::de::Error::missing_field("learner"))?;
        let kind: LearnerKind = serde_json::from_value(tag).map_err(serde::de::Error::custom)?;
        kind.restore(state)
            .map(Self)
            .map_err(serde::de::Error::custom)
    }
}

/// What a law is built from: the scenario's parameters and the controller's model.
#[derive(Debug, Clone, Copy)]
pub struct LawContext<'a> {
    /// The paper's law's parameters (with the scenario's overrides).
    pub params: PaperParams,
    /// The path's ends.
    pub s0: f64,
    /// See `s0`.
    pub sf: f64,
    /// The controller's constraints (model and path), for a law that plans on the model.
    pub constraints: &'a Constraints,
    /// The reference solver's grid.
    pub grid: usize,
    /// The seeded learner's velocity margin after a contact (`learning.contact_backoff`).
    pub contact_backoff: f64,
    /// The reference optimum of the model, solved already (a law seeded from it takes it
    /// instead of solving it again).
    pub reference: Option<&'a Profile>,
}

impl LearnerKind {
    /// A fresh law of this kind.
    pub fn build(self, ctx: &LawContext<'_>) -> Result<Box<dyn LearningLaw>, LawError> {
        Ok(match self {
            LearnerKind::Paper => Box::new(PaperLaw::new(ctx.params, ctx.s0, ctx.sf)?),
            LearnerKind::Seeded => {
                let mut learner = SeededLearner::new(
                    ctx.constraints.clone(),
                    ctx.grid,
                    ctx.params.beta,
                    ctx.contact_backoff,
                )?;
                if let Some(reference) = ctx.reference {
                    learner.remember_reference(reference)?;
                }
                Box::new(learner)
            }
        })
    }

    /// A law of this kind read back from its persisted state ([`LearningLaw::state`]).
    pub fn restore(self, state: serde_json::Value) -> Result<Box<dyn LearningLaw>, String> {
        fn read<T: LearningLaw + serde::de::DeserializeOwned + 'static>(
            state: serde_json::Value,
        ) -> Result<Box<dyn LearningLaw>, String> {
            serde_json::from_value::<T>(state)
                .map(|law| Box::new(law) as Box<dyn LearningLaw>)
                .map_err(|e| e.to_string())
        }
        match self {
            LearnerKind::Paper => read::<PaperLaw>(state),
            LearnerKind::Seeded => read::<SeededLearner>(state),
        }
    }
}
