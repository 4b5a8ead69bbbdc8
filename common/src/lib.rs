//! Shared library of the time-optimal learning project: paths, robot models, path dynamics,
//! constraint rows, the reference optimum, the learning law, the in-process trial runner,
//! the inter-process messages and the experiment configuration.
//!
//! Everything here is pure (no IPC, clock or logging) except [`ipc`], which only builds
//! iceoryx2 services for the messages defined in [`messages`].

pub mod chain;
pub mod config;
pub mod constraints;
pub mod dual_arm;
pub mod ipc;
pub mod learning;
pub mod messages;
pub mod path;
pub mod reference;
pub mod robot;
pub mod serial;
pub mod sim;
pub mod socp;
