//! The schema of `launch.toml`: typed serde structs, `deny_unknown_fields`, units in every
//! field's doc. Ranges are checked in [`super::validate`], not here.

use crate::learning::LearnerKind;
use crate::model::DhTable;
use crate::path::{Arc, Line};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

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
    /// The Zenoh bridge to a plant on another host (optional section).
    #[serde(default)]
    pub bridge: BridgeConfig,
    /// Named scenarios.
    pub scenarios: BTreeMap<String, Scenario>,
    /// The directory relative file names in the config (a URDF robot's `file`) are read
    /// from: the config file's directory when loaded from a file ([`Config::load`]), else
    /// (text, the built-in copy) `None`, the working directory. Not a key of the file.
    #[serde(skip)]
    pub base_dir: Option<std::path::PathBuf>,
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
    /// Ticks without a command before the plant's safe stop, `1..=rate_hz` (at most one
    /// second: a longer watchdog is no safety).
    pub watchdog_ticks: u64,
    /// Ticks without a command during which the plant holds the last torque (zero-order
    /// hold, as for one late command); from the next tick on it applies its safe stop's
    /// brake until a command comes again, and the watchdog latches the stop at
    /// `watchdog_ticks`. So a controller that stops answering leaves a bang-bang torque on
    /// the robot for at most this many ticks. `0..=watchdog_ticks` (default 2).
    #[serde(default = "default_hold_ticks")]
    pub hold_ticks: u64,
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
    /// The CPU each control thread runs on ([`CpuPlacement`]): `"auto"` (the default),
    /// `"none"`, or `[plant_cpu, controller_cpu]`.
    #[serde(default)]
    pub cpus: CpuPlacement,
}

/// Where the plant's and the controller's control threads run (`loop.cpus`).
///
/// - `auto` (the default): both control threads on one CPU, the last one the process may
///   run on (its affinity mask, inherited from the shell: `taskset -c K launch ...` puts a
///   run on CPU `K`, so parallel sweeps can each have their own), in lockstep with both
///   wake-ups `event` and in realtime with the controller's wake-up `event`. Lockstep
///   strictly alternates the two processes, so they lose no parallelism, and each wake-up is
///   a context switch on the same CPU instead of a cross-CPU wake-up (an inter-processor
///   interrupt, and on a VM the wake-up of an idle virtual CPU). In realtime the two take
///   turns too (the plant's tick, then the controller's answer, within a period), and the
///   other CPUs are left to everything else (the telemetry and its viewer, the launcher,
///   the host): on a 2-CPU machine pinning cuts the tick-to-command p99 and the late
///   commands several-fold (`BENCHMARKS.md`, CPU placement). Elsewhere (a side that
///   spins all the time) nothing is pinned: a spinning side needs its own core.
/// - `none`: nothing is pinned.
/// - `[plant_cpu, controller_cpu]`: each control thread on the CPU named, in every mode (the
///   real-time setup of a machine with isolated cores).
///
/// The controller's telemetry (and rerun's threads, and a viewer it spawns) keeps off the
/// control threads' CPUs where another is left; other helper threads (iceoryx2's, the state
/// writer) are not pinned. A CPU the process may not run on is a warning, and the thread
/// runs unpinned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "CpuPlacementRepr", into = "CpuPlacementRepr")]
pub enum CpuPlacement {
    /// See the type's docs.
    #[default]
    Auto,
    /// Nothing pinned.
    None,
    /// The plant's and the controller's CPU.
    Fixed {
        /// The plant's control thread's CPU.
        plant: usize,
        /// The controller's control thread's CPU.
        controller: usize,
    },
}

/// `loop.cpus` as written in the file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
enum CpuPlacementRepr {
    Word(String),
    Pair(Vec<i64>),
    /// Anything else (a number, a table): refused with the expected forms.
    #[serde(skip_serializing)]
    Other(serde::de::IgnoredAny),
}

impl TryFrom<CpuPlacementRepr> for CpuPlacement {
    type Error = String;
    fn try_from(repr: CpuPlacementRepr) -> Result<Self, String> {
        const EXPECTED: &str = "expected \"auto\", \"none\" or [plant_cpu, controller_cpu]";
        match repr {
            CpuPlacementRepr::Word(w) if w == "auto" => Ok(Self::Auto),
            CpuPlacementRepr::Word(w) if w == "none" => Ok(Self::None),
            CpuPlacementRepr::Word(w) => Err(format!("loop.cpus = \"{w}\": {EXPECTED}")),
            CpuPlacementRepr::Pair(v) => match v[..] {
                [p, c] if (0..1024).contains(&p) && (0..1024).contains(&c) => Ok(Self::Fixed {
                    plant: p as usize,
                    controller: c as usize,
                }),
                _ => Err(format!(
                    "loop.cpus = {v:?}: {EXPECTED}, two CPU numbers in 0..1024"
                )),
            },
            CpuPlacementRepr::Other(_) => Err(format!("loop.cpus: {EXPECTED}")),
        }
    }
}

impl From<CpuPlacement> for CpuPlacementRepr {
    fn from(p: CpuPlacement) -> Self {
        match p {
            CpuPlacement::Auto => Self::Word("auto".into()),
            CpuPlacement::None => Self::Word("none".into()),
            CpuPlacement::Fixed { plant, controller } => {
                Self::Pair(vec![plant as i64, controller as i64])
            }
        }
    }
}

/// Which process's control thread ([`CpuPlacement::cpu_of`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlRole {
    /// The plant's loop.
    Plant,
    /// The controller's loop.
    Controller,
}

impl CpuPlacement {
    /// The CPU `role`'s control thread is to run on in `mode` with the wake-ups `ipc`, or
    /// `None` to leave it unpinned. `last_allowed` is the last CPU of the process's affinity
    /// mask (`auto`'s choice; `None` if it cannot be read).
    pub fn cpu_of(
        self,
        role: ControlRole,
        mode: Mode,
        ipc: &IpcConfig,
        last_allowed: Option<usize>,
    ) -> Option<usize> {
        match self {
            Self::None => None,
            Self::Fixed { plant, controller } => Some(match role {
                ControlRole::Plant => plant,
                ControlRole::Controller => controller,
            }),
            Self::Auto => {
                let one_cpu = match mode {
                    Mode::Lockstep => {
                        ipc.plant_wake == WakeMode::Event && ipc.controller_wake == WakeMode::Event
                    }
                    // The plant keeps its own schedule (`loop.spin_us`); only a controller
                    // that spins all the time needs a core of its own.
                    Mode::Realtime => ipc.controller_wake == WakeMode::Event,
                };
                one_cpu.then_some(last_allowed).flatten()
            }
        }
    }
}

fn default_hold_ticks() -> u64 {
    2
}

fn default_spin_us() -> f64 {
    100.0
}

fn default_spin_ahead_us() -> f64 {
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
    /// Realtime, `controller_wake = "event"`: the controller sleeps until this long before the
    /// next sample is due (the plant's clock, learned from the samples), warms its caches for
    /// the step (the constraint rows at the last estimate, about a microsecond) and busy-polls
    /// from there to as long after the due time, us (default 100: a few percent of a core at
    /// 1 kHz, for most of a spinning wait's latency). 0: block on the event for each sample. A sample after
    /// the window is met by the event. `[0, 0.45 / loop.rate_hz]`.
    #[serde(default = "default_spin_ahead_us")]
    pub controller_spin_ahead_us: f64,
    /// Longest wait for the peer, s (default 2): the controller's wait for a state sample
    /// and for a trial response, and the plant's watchdog in lockstep, where no wall clock
    /// runs and `loop.watchdog_ticks` cannot apply. `(0, 600]`.
    pub peer_timeout_s: f64,
    /// `launch`: how long a process may take to exit after `REQ_SHUTDOWN` (plant) or its own
    /// end (controller) before it is killed, s (default 5). `(0, 600]`.
    pub shutdown_timeout_s: f64,
    /// `launch`: the blocking waits of the plant and the controller it starts sleep on a
    /// futex doorbell it shares with them (`common::ipc::doorbell`: one system call a wait
    /// and one a wake-up, where iceoryx2's event socket costs about eight), woken by every
    /// notification as iceoryx2's listeners are (default true). false: iceoryx2's event
    /// alone. A plant or controller started on its own always uses iceoryx2's event.
    #[serde(default = "default_doorbell")]
    pub doorbell: bool,
}

fn default_doorbell() -> bool {
    true
}

impl Default for IpcConfig {
    fn default() -> Self {
        Self {
            instance: "tol".to_string(),
            plant_wake: WakeMode::Event,
            controller_wake: WakeMode::Event,
            controller_spin_ahead_us: default_spin_ahead_us(),
            peer_timeout_s: 2.0,
            shutdown_timeout_s: 5.0,
            doorbell: true,
        }
    }
}

/// The Zenoh bridge (`[bridge]`; the section and each key are optional): how the two hosts'
/// bridges meet, and how late a command the plant still applies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// `listen` (wait on `endpoints` for the other host's bridge: the plant host's default)
    /// or `connect` (to the other host's bridge at `endpoints`). `launch --bridge
    /// listen=ENDPOINT` / `connect=ENDPOINT` overrides this and `endpoints`.
    pub mode: BridgeMode,
    /// Zenoh endpoints, `tcp/HOST:PORT` (TCP is the one transport built in), 1..=8 of them
    /// (default `["tcp/0.0.0.0:7447"]`).
    pub endpoints: Vec<String>,
    /// The plant applies a command that arrives up to this many ticks late (it answers a
    /// sample that many ticks old) as the newest one, counted in `late_commands`; an older
    /// one is dropped and counted in `stale_commands`, and the tick holds the last torque
    /// (towards the watchdog). `0..=loop.watchdog_ticks` (default 2). Applies to every plant,
    /// bridged or not; in lockstep every applied command is fresh.
    pub max_late_ticks: u64,
    /// The connecting bridge's longest wait for the link (at start, and for a trial request
    /// while it is down), s; a link lost after it was up ends the connecting bridge at once.
    /// `(0, 600]` (default 10).
    pub link_timeout_s: f64,
    /// The link's credentials file (optional; relative to the config file's folder): lines
    /// `user:password`, private to its owner (`chmod 600`), the same file on both hosts. The
    /// listening bridge admits only a peer that proves one of its lines; the connecting one
    /// presents the first. Required to listen on any address but loopback (see
    /// `allow_anyone`).
    #[serde(default)]
    pub credentials: Option<String>,
    /// Listen on an address other hosts reach without credentials: any host that reaches the
    /// port may then drive the robot (default false: refused).
    #[serde(default)]
    pub allow_anyone: bool,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            mode: BridgeMode::Listen,
            endpoints: vec!["tcp/0.0.0.0:7447".to_string()],
            max_late_ticks: 2,
            link_timeout_s: 10.0,
            credentials: None,
            allow_anyone: false,
        }
    }
}

/// How a bridge meets the other host's (`bridge.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BridgeMode {
    /// Listen on the endpoints.
    #[default]
    Listen,
    /// Connect to the endpoints.
    Connect,
}

impl BridgeMode {
    /// The name the config and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Listen => "listen",
            Self::Connect => "connect",
        }
    }
}

/// How a receiving side waits for the next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WakeMode {
    /// Busy-poll the subscriber: lowest latency, one core busy while waiting.
    Spin,
    /// Block on the wake-up event listener: a context switch per wake-up, no CPU while idle.
    #[default]
    Event,
}

impl WakeMode {
    /// The name the config uses.
    pub fn name(self) -> &'static str {
        match self {
            WakeMode::Spin => "spin",
            WakeMode::Event => "event",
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

/// Loop mode (`loop.mode`, `--mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
#[value(rename_all = "lowercase")]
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
}

/// Learning settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearningConfig {
    /// Learning law.
    pub learner: LearnerKind,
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
    /// The largest distance from the path a trial without a contact may reach, path units (m,
    /// or rad for a joint-space path; default 0.02): a trial measured farther from it ends
    /// there as failed, and no learner learns from it. `(0, 1]`.
    #[serde(default = "default_path_tolerance")]
    pub path_tolerance: f64,
}

/// Default of `learning.path_tolerance`, path units (m, or rad for a joint-space path): 2 cm
/// (20 mrad), twice the most that a contact-free trial of the shipped scenarios leaves the
/// path by (the noisy circle's, with the encoder noise), well inside what a path through a
/// workspace keeps clear of obstacles.
pub const DEFAULT_PATH_TOLERANCE: f64 = 0.02;

fn default_path_tolerance() -> f64 {
    DEFAULT_PATH_TOLERANCE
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
    /// See [`LearningConfig::path_tolerance`].
    pub path_tolerance: Option<f64>,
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

/// A robot model. The kinds whose generalized coordinates are their joints (`serial`, `urdf`)
/// take joint drives ([`crate::model::Drives`]): `armature` and `friction`, one value per
/// joint each; the dual arm refuses them by name (its coordinates are the payload's pose).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RobotConfig {
    /// The paper's dual arm, Table 1 (the conventions of [`crate::model::dual_arm`]).
    PaperDualArm {
        /// Not for this kind: refused by [`Config::validate`] (the keys are read to name
        /// them in the error).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        armature: Option<Vec<f64>>,
        /// Not for this kind, as `armature`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        friction: Option<FrictionConfig>,
    },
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
        /// Optional joint velocity limits `|qd_i| <= v_i`, rad/s, one per link.
        #[serde(default)]
        velocity_limits: Option<Vec<f64>>,
        /// Optional joint acceleration limits `|qdd_i| <= a_i`, rad/s^2, one per link.
        #[serde(default)]
        acceleration_limits: Option<Vec<f64>>,
        /// Optional reflected rotor inertia of each joint's drive, kg m^2, one per link
        /// (finite, `>= 0`): added to the mass matrix's diagonal, as MuJoCo's and
        /// pinocchio's `armature`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        armature: Option<Vec<f64>>,
        /// Optional joint friction ([`FrictionConfig`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        friction: Option<FrictionConfig>,
    },
    /// A serial arm in 3D from a URDF file (revolute, continuous and prismatic joints; see
    /// [`crate::model::urdf`] for what is accepted). Paths are in joint space (one coordinate
    /// per moving joint, rad or m) or, with `space = "task"`, in the tool's task space
    /// (`[x, y, z, roll, pitch, yaw]` for 6 joints, `[x, y, z]` for 3: see
    /// [`crate::model::tool_path`]).
    Urdf {
        /// The URDF file. A relative name is read from the config file's directory (the
        /// working directory for the built-in config); if it is not there and names one of
        /// the URDFs shipped in the repository (`assets/urdf/ur5e.urdf`,
        /// `assets/urdf/planar3.urdf`), the copy compiled into the binaries is used.
        file: String,
        /// The tip (tool) link; optional when the URDF's tree has exactly one leaf link.
        #[serde(default)]
        tip: Option<String>,
        /// Gravity in the URDF's root frame, m/s^2 (default `[0, 0, -9.81]`).
        #[serde(default)]
        gravity: Option<[f64; 3]>,
        /// Optional payload rigidly held by the tool: a point mass (`plant_mismatch`'s
        /// `payload_mass_scale` scales it in the plant).
        #[serde(default)]
        payload: Option<PayloadConfig>,
        /// Optional joint velocity limits, rad/s (m/s), one per moving joint. Where the URDF
        /// gives a `velocity` too, the smaller of the two applies (the config can tighten the
        /// URDF's limits, never relax them).
        #[serde(default)]
        velocity_limits: Option<Vec<f64>>,
        /// Optional joint acceleration limits, rad/s^2 (m/s^2), one per moving joint, combined
        /// with a URDF 1.2 `acceleration` as the velocity limits are.
        #[serde(default)]
        acceleration_limits: Option<Vec<f64>>,
        /// `joint` (the default) or `task` (the tool's pose).
        #[serde(default = "SpaceConfig::joint")]
        space: SpaceConfig,
        /// For a task-space path: joint values near the path's start pose, one per moving
        /// joint, from which the inverse kinematics starts (they pick its branch: elbow up or
        /// down, wrist flipped or not).
        #[serde(default)]
        ik_seed: Option<Vec<f64>>,
        /// Optional reflected rotor inertia of each moving joint's drive, kg m^2 (kg for a
        /// prismatic joint), one per moving joint (finite, `>= 0`): added to the mass
        /// matrix's diagonal, as MuJoCo's and pinocchio's `armature`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        armature: Option<Vec<f64>>,
        /// Optional joint friction ([`FrictionConfig`]); each list given replaces what the
        /// URDF's `<dynamics friction=".." damping=".."/>` says for every joint (the config
        /// wins), a list not given keeps the URDF's values (zero where it has none).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        friction: Option<FrictionConfig>,
    },
    /// A serial arm in 3D given by its Denavit-Hartenberg table (standard convention), with
    /// the links' masses and the joints' torque limits; joint-space paths (see
    /// [`crate::model::kinds::dh`] for the keys and their frames).
    Dh(DhTable),
}

impl RobotConfig {
    /// The joint drives' keys of the table: `armature`, `friction.coulomb`,
    /// `friction.viscous`, each with its list if given.
    pub fn drive_lists(&self) -> [(&'static str, Option<&[f64]>); 3] {
        let (armature, friction) = match self {
            RobotConfig::PaperDualArm { armature, friction }
            | RobotConfig::Serial {
                armature, friction, ..
            }
            | RobotConfig::Urdf {
                armature, friction, ..
            } => (armature, friction),
            RobotConfig::Dh(_) => (&None, &None),
        };
        let f = friction.as_ref();
        [
            ("armature", armature.as_deref()),
            ("friction.coulomb", f.and_then(|f| f.coulomb.as_deref())),
            ("friction.viscous", f.and_then(|f| f.viscous.as_deref())),
        ]
    }
}

/// Joint friction of a robot table, `friction = { coulomb = [..], viscous = [..] }` (each list
/// optional; one value per joint, finite and `>= 0`). The torque a joint needs gains
/// `coulomb_i sign(qd_i) + viscous_i qd_i`; at rest the Coulomb friction holds the joint
/// against any torque up to `coulomb_i` (static friction as large as the kinetic). The
/// planner's rows are exact for the Coulomb friction of a joint that moves along the path and
/// hold whichever way it acts at one that rests there; the viscous term is bounded by rows
/// made exact along the optimum ([`crate::constraints::viscous`]). The plant simulates both,
/// the Coulomb friction as stick-slip ([`crate::sim::PlantSim`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionConfig {
    /// Coulomb friction of each joint, N m (N for a prismatic joint), against the motion.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coulomb: Option<Vec<f64>>,
    /// Viscous friction of each joint, N m s/rad (N s/m for a prismatic joint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscous: Option<Vec<f64>>,
}

/// A payload held by a URDF arm's tool.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadConfig {
    /// Mass, kg (`>= 0`).
    pub mass: f64,
    /// Centre of mass in the tool (tip link) frame, m.
    pub com: [f64; 3],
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

impl SpaceConfig {
    /// Joint space (serde's default for a URDF arm).
    pub fn joint() -> Self {
        SpaceConfig::Joint
    }
}

/// A path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PathConfig {
    /// The paper's line (13).
    PaperLine,
    /// The paper's circle (14).
    PaperCircle,
    /// A straight line between two points (task or joint units), `s in [0, 1]`: `start`,
    /// `end` (see [`Line`]).
    Line(Line),
    /// A planar arc with varying orientation, `s in [0, 1]`: `centre`, `radius`, `theta0`,
    /// `sweep`, `phi0`, `dphi` (see [`Arc`]).
    Arc(Arc),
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

/// Longest command delay of a plant, ticks.
pub const MAX_DELAY_TICKS: u32 = 16;

/// What makes the simulated plant a real one (`plant_noise = { .. }` of a scenario; every key
/// optional, all off by default): measurement noise on the encoders, a transport delay of the
/// commands, a torque ripple of the drives. Seeded: a run is reproducible, and the plant
/// process and the in-process runner simulate the same bits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantNoise {
    /// Standard deviation of the white Gaussian noise on each measured joint position, rad.
    pub q_std: f64,
    /// Standard deviation of the white Gaussian noise on each measured joint velocity, rad/s.
    pub qd_std: f64,
    /// Whole ticks between a command's arrival and its application (0..=[`MAX_DELAY_TICKS`]).
    pub delay_ticks: u32,
    /// Torque ripple amplitude of each drive, as a fraction of its torque limit: the drive
    /// adds `ripple * tau_max * sin(ripple_periods * q + phase)` to the commanded torque
    /// (unmeasured: the sample reports the commanded, saturated torque).
    pub ripple: f64,
    /// Ripple periods per radian of joint rotation.
    pub ripple_periods: f64,
    /// Seed of the noise (each trial draws from `(seed, trial)`).
    pub seed: u64,
}

impl Default for PlantNoise {
    fn default() -> Self {
        Self {
            q_std: 0.0,
            qd_std: 0.0,
            delay_ticks: 0,
            ripple: 0.0,
            ripple_periods: 0.0,
            seed: 0,
        }
    }
}

impl PlantNoise {
    /// Whether any disturbance is on.
    pub fn any(&self) -> bool {
        self.q_std > 0.0 || self.qd_std > 0.0 || self.delay_ticks > 0 || self.ripple > 0.0
    }

    /// The command delay in seconds at the tick rate `rate_hz`: the plant holds the robot at
    /// rest that long before the first command acts, so no trial can be faster than the
    /// plant model's optimum plus this.
    pub fn delay_s(&self, rate_hz: f64) -> f64 {
        if rate_hz > 0.0 {
            f64::from(self.delay_ticks) / rate_hz
        } else {
            0.0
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
    /// The plant's own model, when it is not `robot` (optional; the same keys as `robot`):
    /// the robot a user's plant simulates or drives (their simulator's model, a robot's
    /// identified parameters) while the controller learns with `robot`. The plant's own
    /// optimum (`plant_optimal_time_s` in the reports and the summary) is solved for it, so
    /// the table says how far from the plant's optimum the learner got, for any plant. The
    /// simulated plant of this project simulates it too (a model error to learn against
    /// without another simulator), and it is part of the plant's fingerprint. It must drive
    /// the same joints and actuators as `robot` and start at the same joint pose (checked);
    /// `plant_mismatch` then scales it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_robot: Option<RobotConfig>,
    /// The plant's deviation from the model (none by default): scales `plant_robot` when
    /// given, else `robot`.
    #[serde(default)]
    pub plant_mismatch: Mismatch,
    /// The plant's measurement noise, command delay and torque ripple (none by default).
    #[serde(default)]
    pub plant_noise: PlantNoise,
    /// Learning overrides.
    #[serde(default)]
    pub learning: LearningOverride,
    /// The command delay the controller predicts over, whole ticks (0..=[`MAX_DELAY_TICKS`],
    /// default 0): what a user knows of the plant's command path (the simulated plant's
    /// `plant_noise.delay_ticks`, a robot driver's cycle, a network link). The law computes each
    /// command at the state predicted that far ahead ([`crate::sim::TrialController::set_command_delay`]).
    #[serde(default)]
    pub command_delay_ticks: u32,
    /// Whether the controller filters the measured state where it measures noise at rest
    /// (default true; [`crate::sim::observer`], [`crate::sim::TrialController::set_state_filter`]).
    /// `false`: the law uses the raw readings (an exact plant is unaffected either way).
    #[serde(default = "default_true")]
    pub state_filter: bool,
}

fn default_true() -> bool {
    true
}
