//! The rerun side of the telemetry (the `viewer` feature): the look ([`style`]), the phase
//! plane's geometry ([`phase`]), the layout ([`blueprint`]), opening the recording ([`open`])
//! and the logging thread ([`logger`]).

pub(super) mod blueprint;
pub(super) mod logger;
pub(super) mod open;
pub(super) mod phase;
pub(super) mod style;

pub(super) use logger::Logger;
pub(super) use open::open;

#[cfg(test)]
pub(super) mod testing;
