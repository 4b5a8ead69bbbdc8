//! The controller process and the launcher: `launch plan` (the reference optimum of a
//! scenario), the learning experiment, and the telemetry sink (rerun, behind the default-on
//! `viewer` feature).
//!
//! - [`experiment`]: what both the controller process and the in-process reference runner
//!   build from the config (trial controller, learner, trial loop, records).
//! - [`process`]: the controller process (the `controller` binary and `launch controller`).
//! - [`launcher`]: `launch`: starts the plant and the controller as OS processes, stops them,
//!   writes the summary.
//! - [`plan`]: the reference optimum; [`telemetry`]: the rerun sink.

pub mod experiment;
pub mod launcher;
pub mod plan;
pub mod process;
pub mod telemetry;
