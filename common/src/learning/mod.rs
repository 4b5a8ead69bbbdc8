//! The learning law: switching sequences, the paper's learning algorithm (single and multi
//! switch), a model-seeded learner, and what a trial produces. Pure: no IPC, clock or logging.
//!
//! Files, bottom up (each imports only the ones before it): [`sequence`] (phases, sequences,
//! plans), [`error`], [`table`] (the paper's table), [`outcome`] (trial outcome, record and
//! history), [`drives`] (armature and friction added to a robot kind), [`identify`] (what
//! the model got wrong, fitted to the trials' samples: shared by every law), [`law`] (the seam
//! a law implements, and the list of laws), [`paper`] (the paper's law), [`seeded`] (the
//! seeded learner), [`learner`] (the law of a run, and what builds each kind).

pub mod drives;
pub mod error;
pub mod identify;
pub mod law;
pub mod learner;
pub mod outcome;
pub mod paper;
pub mod seeded;
pub mod sequence;
pub mod table;

pub use drives::WithDrives;
pub use error::LawError;
pub use identify::{IdentReport, Identifier, LoggedSample, TrialLog};
pub use law::{LearnerKind, LearningLaw};
pub use learner::{LawContext, Learner};
pub use outcome::{GoldenTrial, History, TrialEnd, TrialOutcome, TrialRecord};
pub use paper::{
    FLOOR_SPEED_TOL, FloorSearch, OVERSHOOT_MARGIN, Pair, PaperLaw, PaperParams, Probe,
    SWITCH_BRACKET_TOL, Split, Stage, paper_step,
};
pub use seeded::{SeededLearner, SeededState, sequence_from_profile};
pub use sequence::{MAX_PHASES, Phase, Plan, Sequence, SequenceError, SequenceSpec, phase_target};
pub use table::{TableRow, format_table};
