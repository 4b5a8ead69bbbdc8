//! controller

pub mod telemetry;
