//! The experiment configuration (`launch.toml`): typed, `deny_unknown_fields`, validated, with
//! units in every field's doc. A typo is an error naming the key, never a silent default.
//!
//! ```toml
//! default_scenario = "paper-line"
//! [loop]        # rate_hz, mode, substeps, watchdog_ticks, max_trial_s
//! [learning]    # learner, trials, paper law parameters, seeded learner parameters
//! [reference]   # grid
//! [viewer]      # sink
//! [ipc]         # optional: instance, wake modes, peer and shutdown timeouts
//! [output]      # optional: dir (learning state, fallback .rrd, process reports)
//! [bridge]      # optional: the Zenoh bridge's mode, endpoints, max_late_ticks, link_timeout_s
//! [scenarios.paper-line]   # robot, path, plant mismatch, learning overrides
//! ```
//!
//! The `[ipc]`, `[output]` and `[bridge]` sections and the realtime keys of `[loop]` (`spin_us`,
//! `rt_priority`) may be left out: each key then takes the default its doc names.
//!
//! Files, bottom up: [`schema`] (the types), [`error`], [`validate`] (every range, and the
//! ranges the command line shares), [`build`] (a scenario's model, path and learning
//! parameters), [`load`] (file, text, built-in copy), [`cli`] (the shared clap arguments).
//! The configuration sits above the model, path and learning layers (it builds them) and
//! below the simulation and the IPC layer (they read it).

pub mod build;
pub mod cli;
pub mod error;
pub mod fingerprint;
pub mod load;
pub mod schema;
pub mod validate;

pub use build::SHIPPED_URDFS;
pub use cli::{BridgeSpec, ExperimentArgs, RunArgs};
pub use error::ConfigError;
pub use fingerprint::{FINGERPRINT_NAMES, Fingerprint};
pub use load::{Checked, DEFAULT_CONFIG};
pub use schema::{
    BridgeConfig, BridgeMode, Config, ControlRole, CpuPlacement, DEFAULT_PATH_TOLERANCE,
    FrictionConfig, IpcConfig, LearningConfig, LearningOverride, LoopConfig, MAX_DELAY_TICKS,
    Mismatch, Mode, OutputConfig, PathConfig, PayloadConfig, PlantNoise, ReferenceConfig,
    RobotConfig, Scenario, SpaceConfig, ViewerConfig, WakeMode,
};
pub use validate::{
    GRID, TRIALS, endpoint_problem, parse_grid, parse_instance, parse_trials, valid_instance,
};

#[cfg(test)]
mod tests;
