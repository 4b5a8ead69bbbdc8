//! Shared library of the time-optimal learning project: robot models, paths, path dynamics,
//! constraint rows, the reference optimum, the learning law, the in-process simulation, the
//! experiment configuration, the inter-process messages and services, the runtime pieces
//! every process uses, and the reports and summary the processes write.
//!
//! Layers, bottom up; a module imports only from the layers below it (see `ARCHITECTURE.md`):
//!
//! | layer | modules | what |
//! |---|---|---|
//! | 0 | [`path`], [`messages`], [`wire`], [`runtime`] | leaves: the path `f(s)`, the wire payloads (and their bytes for the network), generic process pieces |
//! | 1 | [`model`] | robots: kinematics, dynamics, equation (7) |
//! | 2 | [`constraints`] | rows `a u + b x <= g`, MVC, torque allocation |
//! | 3 | [`reference`] | the exact optimum (TOPP-RA, SOCP check) |
//! | 4 | [`learning`] | sequences, the paper's law, the seeded learner, trial records |
//! | 5 | [`config`] | `launch.toml`: schema, validation, scenario builders, shared CLI args |
//! | 6 | [`sim`], [`ipc`] | the pure plant and trial controller; iceoryx2 services and ports |
//! | 7 | [`reports`] | process reports and the launch summary |
//!
//! Everything here is pure (no IPC, clock or logging) except [`ipc`], which only builds
//! iceoryx2 services for the messages defined in [`messages`], and [`runtime`], which holds
//! the process-level helpers (allocation meter, latency statistics, real-time setup).

pub mod config;
pub mod constraints;
pub mod ipc;
pub mod learning;
pub mod messages;
pub mod model;
pub mod path;
pub mod reference;
pub mod reports;
pub mod runtime;
pub mod sim;
pub mod wire;
