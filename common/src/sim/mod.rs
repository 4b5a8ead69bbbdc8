//! The plant simulation and the trial controller as pure state machines, and the in-process
//! trial runner that ticks them against each other exactly as the two processes do.
//!
//! Files, bottom up: [`error`], [`projector`] (the path projection both use), [`brake`] (the
//! drives' safe stop and static torque), [`plant`]
//! ([`PlantSim`]: the robot's true dynamics), [`nominal`] (the phase-plane plan of a trial),
//! [`observer`] (the model-based filter of noisy readings),
//! [`trial`] ([`TrialController`]: estimate, phase, torque), [`runner`] ([`run_trial`]: one
//! trial in process, no clock).

pub mod brake;
pub mod error;
pub mod integrate;
pub mod nominal;
pub mod observer;
pub mod plant;
pub mod projector;
pub mod runner;
pub mod trial;

pub use error::SimError;
pub use nominal::{NOMINAL_STEPS, PlanRows, PlanRowsJob};
pub use plant::{NoiseRng, PlantConfig, PlantSim, plant_sim};
pub use projector::PathProjector;
pub use runner::{run_trial, run_trial_end};
pub use trial::{Allocation, MAX_CONTACTS, PLAN_FEEDBACK, TRACKING_HZ, TickInfo, TrialController};
