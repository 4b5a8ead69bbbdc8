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
//! [scenarios.paper-line]   # robot, path, plant mismatch, learning overrides
//! ```
//!
//! The `[ipc]` and `[output]` sections and the realtime keys of `[loop]` (`spin_us`,
//! `rt_priority`) may be left out: each key then takes the default its doc names.

use crate::dual_arm::{DualArm, DualArmParams};
use crate::ipc::WakeMode;
use crate::learning::PaperParams;
use crate::path::{Arc, Line, Path, PathError, Shape, Spline};
use crate::robot::Model;
use crate::serial::{PathSpace, SerialArm};
use crate::sim::{PlantConfig, PlantSim};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use thiserror::Error;

/// Configuration errors: each names the key and what was wrong.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    /// TOML syntax or schema error (unknown key, wrong type).
    #[error("invalid config {path}: {message}")]
    Parse { path: String, message: String },
    /// A value is out of range.
    #[error("config key `{key}` = {value} is out of range: {expected}")]
    Range {
        key: String,
        value: String,
        expected: String,
    },
    /// Unknown scenario.
    #[error("unknown scenario `{name}`; the config has: {known}")]
    UnknownScenario { name: String, known: String },
    /// A path could not be built.
    #[error("scenario `{scenario}` path: {source}")]
    Path { scenario: String, source: PathError },
}

/// Loop timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// Plant tick rate, Hz (1000 for the paper's 1 kHz).
    pub rate_hz: f64,
    /// `realtime` (the plant owns the wall clock) or `lockstep` (one tick per command).
    pub mode: Mode,
    /// RK4 sub-steps of the plant integrator per tick.
    pub substeps: usize,
    /// Ticks without a command before the plant's safe stop.
    pub watchdog_ticks: u64,
    /// Longest trial, s (a trial that has not stopped by then is aborted).
    pub max_trial_s: f64,
    /// Realtime: the plant sleeps until this long before each tick's deadline, then spins,
    /// us (default 100; `0 ..= 0.9 / rate_hz`).
    #[serde(default = "default_spin_us")]
    pub spin_us: f64,
    /// `SCHED_FIFO` priority of the plant's and the controller's control threads, `1..=99`;
    /// 0 (the default) keeps normal scheduling. Needs `CAP_SYS_NICE` (or root); refused, it
    /// is a warning and the run goes on with normal scheduling.
    #[serde(default)]
    pub rt_priority: u32,
}

fn default_spin_us() -> f64 {
    100.0
}

/// Inter-process settings (`[ipc]`; the section and each key are optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IpcConfig {
    /// Prefix of every iceoryx2 service name (`{instance}/tol/...`), so that two launches with
    /// different instances never meet; `launch --instance` overrides it. 1..=64 characters
    /// from `A-Z a-z 0-9 - _ .` (default `tol`).
    pub instance: String,
    /// How the plant waits for a command in lockstep: `event` (block on the wake-up event,
    /// the default) or `spin` (busy-poll: one core busy). In realtime the plant keeps its own
    /// schedule (watch, sleep in slices, spin the last `loop.spin_us`: see `plant::process`).
    pub plant_wake: WakeMode,
    /// How the controller waits for each state sample: `event` (default) or `spin`.
    pub controller_wake: WakeMode,
    /// Longest wait for the peer, s (default 2): the controller's wait for a state sample
    /// and for a trial response, and the plant's watchdog in lockstep, where no wall clock
    /// runs and `loop.watchdog_ticks` cannot apply. `(0, 600]`.
    pub peer_timeout_s: f64,
    /// `launch`: how long a process may take to exit after `REQ_SHUTDOWN` (plant) or its own
    /// end (controller) before it is killed, s (default 5). `(0, 600]`.
    pub shutdown_timeout_s: f64,
}

impl Default for IpcConfig {
    fn default() -> Self {
        Self {
            instance: "tol".to_string(),
            plant_wake: WakeMode::Event,
            controller_wake: WakeMode::Event,
            peer_timeout_s: 2.0,
            shutdown_timeout_s: 5.0,
        }
    }
}

/// Where runs write their files (`[output]`; optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Directory, relative to the working directory unless absolute (default `tol-runs`):
    /// the controller's learning state `<scenario>-<learner>.json` (what `--resume` reads),
    /// the fallback `<scenario>.rrd` when no viewer starts, and the processes' reports.
    pub dir: String,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            dir: "tol-runs".to_string(),
        }
    }
}

/// Loop mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Wall-clock ticks with absolute deadlines.
    Realtime,
    /// The plant advances one tick per command.
    Lockstep,
}

impl Mode {
    /// The name the config and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Realtime => "realtime",
            Mode::Lockstep => "lockstep",
        }
    }

    /// Parses `realtime` / `lockstep` (for `--mode`).
    pub fn parse(text: &str) -> Result<Self, String> {
        match text {
            "realtime" => Ok(Mode::Realtime),
            "lockstep" => Ok(Mode::Lockstep),
            other => Err(format!(
                "unknown mode `{other}`: expected realtime or lockstep"
            )),
        }
    }
}

/// Which learning law runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Learner {
    /// The paper's law (section 3 and 4).
    Paper,
    /// Seeded from the reference optimum of the controller's model.
    Seeded,
}

impl Learner {
    /// The name the config and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            Learner::Paper => "paper",
            Learner::Seeded => "seeded",
        }
    }

    /// Parses `paper` / `seeded` (for `--learner`).
    pub fn parse(text: &str) -> Result<Self, String> {
        match text {
            "paper" => Ok(Learner::Paper),
            "seeded" => Ok(Learner::Seeded),
            other => Err(format!(
                "unknown learner `{other}`: expected paper or seeded"
            )),
        }
    }
}

/// Learning settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearningConfig {
    /// Learning law.
    pub learner: Learner,
    /// Largest number of trials.
    pub trials: u32,
    /// The paper's law: early step fraction of the path length.
    pub alpha: f64,
    /// The paper's law: late step fraction of the gap.
    pub gamma: f64,
    /// Final-error tolerance, path units.
    pub beta: f64,
    /// Cruise-length tolerance, path units.
    pub cruise_tol: f64,
    /// Step fraction near a contact after the split (Table 4: 0.005).
    pub alpha_near: f64,
    /// Seeded learner: fraction of the MVC given up after a contact (velocity margin).
    pub contact_backoff: f64,
}

/// Partial overrides of [`LearningConfig`] per scenario.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearningOverride {
    /// See [`LearningConfig::alpha`].
    pub alpha: Option<f64>,
    /// See [`LearningConfig::gamma`].
    pub gamma: Option<f64>,
    /// See [`LearningConfig::beta`].
    pub beta: Option<f64>,
    /// See [`LearningConfig::trials`].
    pub trials: Option<u32>,
}

/// Reference solver settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    /// Grid intervals (at least 2; 1000 by default).
    pub grid: usize,
}

/// Viewer sink: `auto`, `off`, `save=PATH`, `connect=URL`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewerConfig {
    /// Sink specification.
    pub sink: String,
}

/// A robot model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RobotConfig {
    /// The paper's dual arm, Table 1 (conventions of DESIGN.md).
    PaperDualArm,
    /// A planar serial arm of uniform rods, base at the origin.
    Serial {
        /// Link lengths, m.
        lengths: Vec<f64>,
        /// Link masses, kg.
        masses: Vec<f64>,
        /// Torque limits `+-tau_max`, N m.
        tau_max: Vec<f64>,
        /// `joint` or `task` (tip `(x, y)` for 2 links, `(x, y, theta)` for 3).
        space: SpaceConfig,
        /// Gravity along `-y`, m/s^2.
        gravity: f64,
    },
}

/// Path space of a serial arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SpaceConfig {
    /// Joint angles.
    Joint,
    /// Task space.
    Task,
}

/// A path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PathConfig {
    /// The paper's line (13).
    PaperLine,
    /// The paper's circle (14).
    PaperCircle,
    /// A straight line between two points (task or joint units), `s in [0, 1]`.
    Line { start: Vec<f64>, end: Vec<f64> },
    /// A planar arc with varying orientation (see [`Arc`]), `s in [0, 1]`.
    Arc {
        centre: [f64; 2],
        radius: f64,
        theta0: f64,
        sweep: f64,
        phi0: f64,
        dphi: f64,
    },
    /// A natural cubic spline through waypoints, `s in [0, 1]`.
    Spline { waypoints: Vec<Vec<f64>> },
}

/// Plant parameters that differ from the controller's model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mismatch {
    /// Payload mass factor (dual arm; 1.2 = +20 %).
    pub payload_mass_scale: f64,
    /// Link inertia factor (0.9 = -10 %).
    pub inertia_scale: f64,
    /// Link mass factor.
    pub link_mass_scale: f64,
}

impl Default for Mismatch {
    fn default() -> Self {
        Self {
            payload_mass_scale: 1.0,
            inertia_scale: 1.0,
            link_mass_scale: 1.0,
        }
    }
}

/// A named scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The robot.
    pub robot: RobotConfig,
    /// The path.
    pub path: PathConfig,
    /// The plant's deviation from the model (none by default).
    #[serde(default)]
    pub plant_mismatch: Mismatch,
    /// Learning overrides.
    #[serde(default)]
    pub learning: LearningOverride,
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Scenario run when none is named.
    pub default_scenario: String,
    /// Loop timing.
    #[serde(rename = "loop")]
    pub loop_: LoopConfig,
    /// Learning.
    pub learning: LearningConfig,
    /// Reference optimum.
    pub reference: ReferenceConfig,
    /// Viewer.
    pub viewer: ViewerConfig,
    /// Inter-process settings (optional section).
    #[serde(default)]
    pub ipc: IpcConfig,
    /// Output files (optional section).
    #[serde(default)]
    pub output: OutputConfig,
    /// Named scenarios.
    pub scenarios: BTreeMap<String, Scenario>,
}

fn range<T: std::fmt::Display>(
    key: &str,
    value: T,
    ok: bool,
    expected: &str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::Range {
            key: key.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        })
    }
}

/// Whether `name` can prefix the iceoryx2 service names: 1..=64 characters from
/// `A-Z a-z 0-9 - _ .` (what `--instance` and `ipc.instance` accept).
pub fn valid_instance(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.'))
}

/// Checks an instance name for `--instance` (see [`valid_instance`]).
pub fn parse_instance(text: &str) -> Result<String, String> {
    if valid_instance(text) {
        Ok(text.to_string())
    } else {
        Err(format!(
            "instance `{text}`: expected 1..=64 characters from A-Z a-z 0-9 - _ ."
        ))
    }
}

impl Config {
    /// The experiment configuration the binaries use: `path` if given, else `./launch.toml`
    /// if it exists, else the copy built into them ([`DEFAULT_CONFIG`]).
    pub fn load_or_builtin(path: Option<&std::path::Path>) -> Result<Self, ConfigError> {
        match path {
            Some(p) => Self::load(p),
            None => {
                let local = std::path::Path::new("launch.toml");
                if local.exists() {
                    Self::load(local)
                } else {
                    Self::from_toml(DEFAULT_CONFIG, "built-in launch.toml")
                }
            }
        }
    }

    /// The plant's simulation of `scenario` (the plant's model, with the scenario's
    /// mismatch; `loop.rate_hz`, `loop.substeps`) and its path. The plant process and the
    /// in-process reference runner both build it here, so they simulate the same bits.
    pub fn plant_sim(&self, scenario: &str) -> Result<(PlantSim, Path), ConfigError> {
        let model = self.model(scenario, true)?;
        let path = self.path(scenario)?;
        let sim = PlantSim::new(
            model,
            path.clone(),
            PlantConfig {
                rate_hz: self.loop_.rate_hz,
                substeps: self.loop_.substeps,
            },
        );
        Ok((sim, path))
    }

    /// Parse TOML text (`origin` names the source in errors).
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Read and validate a file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Check every range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let l = &self.loop_;
        range(
            "loop.rate_hz",
            l.rate_hz,
            l.rate_hz.is_finite() && (10.0..=100_000.0).contains(&l.rate_hz),
            "10..=100000 Hz",
        )?;
        range(
            "loop.substeps",
            l.substeps,
            (1..=1000).contains(&l.substeps),
            "1..=1000",
        )?;
        range(
            "loop.watchdog_ticks",
            l.watchdog_ticks,
            l.watchdog_ticks >= 1,
            ">= 1",
        )?;
        range(
            "loop.max_trial_s",
            l.max_trial_s,
            l.max_trial_s > 0.0 && l.max_trial_s <= 600.0,
            "(0, 600] s",
        )?;
        range(
            "loop.spin_us",
            l.spin_us,
            l.spin_us.is_finite() && l.spin_us >= 0.0 && l.spin_us <= 0.9e6 / l.rate_hz,
            "0 ..= 0.9 / rate_hz, in us",
        )?;
        range(
            "loop.rt_priority",
            l.rt_priority,
            l.rt_priority <= 99,
            "0 (normal scheduling) or 1..=99 (SCHED_FIFO)",
        )?;
        let ipc = &self.ipc;
        range(
            "ipc.instance",
            &ipc.instance,
            valid_instance(&ipc.instance),
            "1..=64 characters from A-Z a-z 0-9 - _ .",
        )?;
        range(
            "ipc.peer_timeout_s",
            ipc.peer_timeout_s,
            ipc.peer_timeout_s > 0.0 && ipc.peer_timeout_s <= 600.0,
            "(0, 600] s",
        )?;
        range(
            "ipc.shutdown_timeout_s",
            ipc.shutdown_timeout_s,
            ipc.shutdown_timeout_s > 0.0 && ipc.shutdown_timeout_s <= 600.0,
            "(0, 600] s",
        )?;
        range(
            "output.dir",
            &self.output.dir,
            !self.output.dir.trim().is_empty(),
            "a directory path",
        )?;
        let g = &self.learning;
        range(
            "learning.trials",
            g.trials,
            (1..=1000).contains(&g.trials),
            "1..=1000",
        )?;
        self.paper_params(None)
            .validate()
            .map_err(|e| ConfigError::Range {
                key: "learning".into(),
                value: e.to_string(),
                expected: "see the message".into(),
            })?;
        range(
            "learning.contact_backoff",
            g.contact_backoff,
            g.contact_backoff > 0.0 && g.contact_backoff < 0.5,
            "(0, 0.5)",
        )?;
        range(
            "reference.grid",
            self.reference.grid,
            (2..=100_000).contains(&self.reference.grid),
            "2..=100000",
        )?;
        if !self.scenarios.contains_key(&self.default_scenario) {
            return Err(self.unknown(&self.default_scenario));
        }
        for (name, sc) in &self.scenarios {
            let m = &sc.plant_mismatch;
            for (k, v) in [
                ("payload_mass_scale", m.payload_mass_scale),
                ("inertia_scale", m.inertia_scale),
                ("link_mass_scale", m.link_mass_scale),
            ] {
                range(
                    &format!("scenarios.{name}.plant_mismatch.{k}"),
                    v,
                    v.is_finite() && v > 0.0 && v < 10.0,
                    "(0, 10)",
                )?;
            }
            if let RobotConfig::Serial {
                lengths,
                masses,
                tau_max,
                gravity,
                ..
            } = &sc.robot
            {
                let n = lengths.len();
                range(
                    &format!("scenarios.{name}.robot.lengths"),
                    n,
                    (1..=8).contains(&n),
                    "1..=8 links",
                )?;
                range(
                    &format!("scenarios.{name}.robot.masses"),
                    masses.len(),
                    masses.len() == n,
                    "one per link",
                )?;
                range(
                    &format!("scenarios.{name}.robot.tau_max"),
                    tau_max.len(),
                    tau_max.len() == n,
                    "one per link",
                )?;
                for (k, v) in lengths.iter().chain(masses).chain(tau_max).enumerate() {
                    range(
                        &format!("scenarios.{name}.robot[{k}]"),
                        v,
                        v.is_finite() && *v > 0.0,
                        "> 0",
                    )?;
                }
                range(
                    &format!("scenarios.{name}.robot.gravity"),
                    gravity,
                    gravity.is_finite() && *gravity >= 0.0,
                    ">= 0",
                )?;
            }
            let model = self.model(name, false)?;
            let path = self.path(name)?;
            model.check_path(&path).map_err(|e| ConfigError::Range {
                key: format!("scenarios.{name}.path"),
                value: format!("{} coordinates", path.dim()),
                expected: e.to_string(),
            })?;
        }
        Ok(())
    }

    fn unknown(&self, name: &str) -> ConfigError {
        ConfigError::UnknownScenario {
            name: name.to_string(),
            known: self
                .scenarios
                .keys()
                .cloned()
                .collect::<Vec<_>>()
                .join(", "),
        }
    }

    /// A scenario by name.
    pub fn scenario(&self, name: &str) -> Result<&Scenario, ConfigError> {
        self.scenarios.get(name).ok_or_else(|| self.unknown(name))
    }

    /// The robot model of a scenario: the controller's (`plant = false`) or the plant's
    /// (with the mismatch applied).
    pub fn model(&self, name: &str, plant: bool) -> Result<Model, ConfigError> {
        let sc = self.scenario(name)?;
        let mm = if plant {
            sc.plant_mismatch.clone()
        } else {
            Mismatch::default()
        };
        Ok(match &sc.robot {
            RobotConfig::PaperDualArm => {
                let mut p = DualArmParams::paper();
                p.payload_mass *= mm.payload_mass_scale;
                p.inertia_scale *= mm.inertia_scale;
                for m in &mut p.masses {
                    *m *= mm.link_mass_scale;
                }
                Model::DualArm(DualArm::new(p))
            }
            RobotConfig::Serial {
                lengths,
                masses,
                tau_max,
                space,
                gravity,
            } => {
                let masses: Vec<f64> = masses.iter().map(|m| m * mm.link_mass_scale).collect();
                let mut arm =
                    SerialArm::uniform(lengths, &masses, tau_max, *gravity).ok_or_else(|| {
                        ConfigError::Range {
                            key: format!("scenarios.{name}.robot"),
                            value: format!("{} links", lengths.len()),
                            expected: "1..=8 links with one mass and limit each".into(),
                        }
                    })?;
                for k in 0..arm.chain.n {
                    arm.chain.links[k].inertia *= mm.inertia_scale;
                }
                let space = match space {
                    SpaceConfig::Joint => PathSpace::Joint,
                    SpaceConfig::Task => PathSpace::Task,
                };
                Model::Serial { arm, space }
            }
        })
    }

    /// The path of a scenario.
    pub fn path(&self, name: &str) -> Result<Path, ConfigError> {
        let sc = self.scenario(name)?;
        let wrap = |source| ConfigError::Path {
            scenario: name.to_string(),
            source,
        };
        match &sc.path {
            PathConfig::PaperLine => Ok(Path::paper_line()),
            PathConfig::PaperCircle => Ok(Path::paper_circle()),
            PathConfig::Line { start, end } => Path::new(
                Shape::Line(Line {
                    start: start.clone(),
                    end: end.clone(),
                }),
                0.0,
                1.0,
            )
            .map_err(wrap),
            PathConfig::Arc {
                centre,
                radius,
                theta0,
                sweep,
                phi0,
                dphi,
            } => Path::new(
                Shape::Arc(Arc {
                    centre: *centre,
                    radius: *radius,
                    theta0: *theta0,
                    sweep: *sweep,
                    phi0: *phi0,
                    dphi: *dphi,
                }),
                0.0,
                1.0,
            )
            .map_err(wrap),
            PathConfig::Spline { waypoints } => Path::new(
                Shape::Spline(Spline::new(waypoints).map_err(wrap)?),
                0.0,
                1.0,
            )
            .map_err(wrap),
        }
    }

    /// The paper's law parameters, with a scenario's overrides.
    pub fn paper_params(&self, scenario: Option<&str>) -> PaperParams {
        let g = &self.learning;
        let o = scenario
            .and_then(|n| self.scenarios.get(n))
            .map(|s| s.learning.clone())
            .unwrap_or_default();
        PaperParams {
            alpha: o.alpha.unwrap_or(g.alpha),
            gamma: o.gamma.unwrap_or(g.gamma),
            beta: o.beta.unwrap_or(g.beta),
            cruise_tol: g.cruise_tol,
            alpha_near: g.alpha_near,
        }
    }

    /// Number of trials for a scenario.
    pub fn trials(&self, scenario: &str) -> u32 {
        self.scenarios
            .get(scenario)
            .and_then(|s| s.learning.trials)
            .unwrap_or(self.learning.trials)
    }
}

/// The default `launch.toml` shipped with the project (also compiled in, so `launch` works
/// from any directory).
pub const DEFAULT_CONFIG: &str = include_str!("../../launch.toml");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_is_valid_and_has_the_paper_scenarios() {
        let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("valid");
        assert!(cfg.scenarios.contains_key("paper-line"));
        assert!(cfg.scenarios.contains_key("paper-circle"));
        assert_eq!(cfg.default_scenario, "paper-line");
    }

    #[test]
    fn unknown_key_is_named() {
        let bad = DEFAULT_CONFIG.replace("rate_hz", "rate_hzz");
        let err = Config::from_toml(&bad, "x.toml").expect_err("typo");
        assert!(err.to_string().contains("rate_hzz"), "{err}");
    }

    #[test]
    fn out_of_range_value_is_named() {
        let bad = DEFAULT_CONFIG.replace("substeps = 10", "substeps = 0");
        let err = Config::from_toml(&bad, "x.toml").expect_err("range");
        assert!(err.to_string().contains("loop.substeps"), "{err}");
    }

    #[test]
    fn ipc_and_output_sections_are_optional_and_checked() {
        let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("valid");
        let mut text = String::new();
        let mut skip = false;
        for line in DEFAULT_CONFIG.lines() {
            if line.starts_with('[') {
                skip = line.starts_with("[ipc]") || line.starts_with("[output]");
            }
            if !skip {
                text += line;
                text.push('\n');
            }
        }
        let bare = Config::from_toml(&text, "x.toml").expect("sections are optional");
        assert_eq!(bare.ipc, IpcConfig::default());
        assert_eq!(bare.output, OutputConfig::default());
        assert_eq!(cfg.ipc.instance, "tol");
        let bad = DEFAULT_CONFIG.replace("instance = \"tol\"", "instance = \"a/b\"");
        let err = Config::from_toml(&bad, "x.toml").expect_err("bad instance");
        assert!(err.to_string().contains("ipc.instance"), "{err}");
        assert!(valid_instance("tol-test_1.x") && !valid_instance("") && !valid_instance("a b"));
    }

    #[test]
    fn unknown_scenario_lists_the_known_ones() {
        let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("valid");
        let err = cfg.scenario("paper-lin").expect_err("unknown");
        assert!(err.to_string().contains("paper-line"), "{err}");
    }
}
