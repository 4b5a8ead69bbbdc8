//! The controller process and the launcher: `launch plan` (the reference optimum of a
//! scenario), the learning experiment, and the telemetry sink (rerun, behind the default-on
//! `viewer` feature).
//!
//! Files, bottom up (each imports only the ones before it, and [`common`]):
//! - [`telemetry`]: the rerun sink (a channel to a logging thread; no `common` types);
//! - [`core`]: [`core::ControllerCore`], the pure per-trial protocol: sample in, command out;
//! - [`plan`]: the reference optimum of a scenario;
//! - [`experiment`]: what the controller process and the in-process runner both build from
//!   the config (trial controller, learner, trial loop);
//! - [`scene`]: the experiment's static telemetry and the robot's pose for drawing;
//! - [`state`]: the persisted learning state (`--resume`);
//! - [`session`]: the IPC session: ports, wall clock, telemetry and meter around the core;
//! - [`process`]: the controller process (the `controller` binary and `launch controller`);
//! - [`check_plant`]: `launch check-plant`: a plant's conformance to the protocol, rule by
//!   rule (the controller's ports and trial controller against the plant of an instance);
//! - [`launcher`]: `launch`: starts the plant and the controller as OS processes, stops them,
//!   writes the summary (or, `--plant external`, runs the controller against a plant already
//!   serving); the one module that runs the plant's code (the `plant` role);
//! - [`cli`]: the `launch` command line;
//! - [`latency`]: the `latency` benchmark (round trips against bare iceoryx2 and sockets, and
//!   `launch` runs through [`cli`]).

#[cfg(feature = "bridge")]
pub mod bridge;
pub mod check_plant;
pub mod cli;
pub mod core;
pub mod experiment;
pub mod latency;
pub mod launcher;
pub mod plan;
pub mod process;
pub mod scene;
pub mod session;
pub mod state;
pub mod telemetry;
