//! The plant process: the simulated robot that the controller drives over iceoryx2.
//!
//! - [`core::PlantCore`]: the state machine around the pure [`common::sim::PlantSim`] (trial
//!   requests, command checks, late/refused counting, watchdog and safe stop, faults).
//! - [`process`]: the process itself (`plant` binary, and `launch plant`): loads the config,
//!   opens [`common::ipc::PlantPorts`], and runs the lockstep or the realtime loop.
//! - [`brake`]: the safe stop's torque; [`stats`]: allocation-free timing histograms;
//!   [`alloc_count`]: the counting global allocator our binaries install; [`rt`]: real-time
//!   thread setup.
//!
//! The controller crate uses [`stats`], [`alloc_count`] and [`rt`] too; the configuration and
//! the plant's simulation come from [`common::config::Config`] (`load_or_builtin`,
//! `plant_sim`), so that the controller's in-process reference runner simulates exactly what
//! this process simulates.

pub mod alloc_count;
pub mod brake;
pub mod core;
pub mod process;
pub mod rt;
pub mod stats;
