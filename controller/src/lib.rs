//! The controller process and the launcher: `launch plan` (the reference optimum of a
//! scenario), the learning experiment, and the telemetry sink (rerun, behind the default-on
//! `viewer` feature).

pub mod plan;
pub mod telemetry;
