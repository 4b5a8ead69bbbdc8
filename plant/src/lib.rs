//! The plant process: the simulated robot that the controller drives over iceoryx2.
//!
//! Files, bottom up: [`brake`] (the safe stop's torque), [`core`] ([`core::PlantCore`], the
//! pure state machine around [`common::sim::PlantSim`]: trial requests, command checks,
//! watchdog, faults; no IPC, no clock), [`loops`] (the lockstep and realtime loops: the only
//! place with ports and a clock), [`process`] (arguments, setup, report).
//!
//! Everything generic (allocation meter, latency statistics, real-time setup, the report
//! types) comes from [`common`]; the controller crate never reaches in here except through
//! the launcher, which runs this process's [`process::main_with`] as `launch plant`.

pub mod brake;
pub mod core;
pub mod loops;
pub mod process;
