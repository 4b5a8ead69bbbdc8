//! The outputs others rely on: each process's report (written with `--report PATH`) and the
//! launcher's summary (`launch --summary PATH`), typed and serde both ways, so that the
//! launcher that merges the reports, the tests and a user's own tools read the same fields.
//!
//! Summary keys (kept stable; new ones may be added): `scenario`, `mode`, `learner`,
//! `optimal_time_s`, `learned_time_s`, `learned_trial`, `gap_percent`, `converged`,
//! (where the plant differs from the model: `plant_optimal_time_s`, `plant_gap_percent`,
//! `noise_seed`, `plant_noise`),
//! `trials_used`, `trials[]` (each with `trial`, `switch_points`, `delta`, `time_s`, `contact`,
//! `max_path_deviation`, ...), and `loop` with `ticks`, `late_commands`, `tick_to_command_us`,
//! `controller_compute_us` (the controller's own work per tick, to the command built),
//! `controller_tick_us` (to the command sent) and `plant_tick_us` (the simulation's tick)
//! (each with `p50`, `p99`, `max`, ...), and `plant_measured`.
//!
//! A launch against a user's plant (`launch --plant external`) has no plant report: its
//! summary has `loop.plant_measured = false`, and the plant's own figures are `null` in the
//! file (`loop.ticks`, `late_commands`, `refused_commands`, `stale_commands`,
//! `watchdog_trips`, `faults`, `overruns`, `tick_to_command_us`, `plant_tick_us`, and the
//! plant's entries of `allocations`, `rt` and `wake`; `tick_period_us` is absent), while the
//! controller's (`controller_compute_us`, `controller_tick_us`, `controller_spin_window`,
//! its `allocations`, `rt` and `wake`), the trials, the times and the plant's own optimum
//! (`plant_optimal_time_s`, where the scenario states the plant's model) are there as for
//! a local launch. Read back ([`Summary::read`]), those `null`s hold their defaults (zero).

use crate::config::{Mode, PlantNoise};
use crate::learning::LearnerKind;
use crate::learning::TrialRecord;
use crate::runtime::{AllocReport, Percentiles, RtStatus};
use serde::{Deserialize, Serialize};

/// The plant's counters over its life.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlantCounters {
    /// Ticks integrated.
    pub ticks: u64,
    /// Ticks without a fresh command (the last torque was held).
    pub late_commands: u64,
    /// Commands refused (malformed, non-finite, wrong actuator count).
    pub refused_commands: u64,
    /// Times the watchdog tripped.
    pub watchdog_trips: u64,
    /// Faults (integration or kinematics failed).
    pub faults: u64,
    /// Trials started.
    pub trials_started: u64,
    /// Trial requests refused.
    pub requests_refused: u64,
    /// Commands dropped because they arrived more than `bridge.max_late_ticks` ticks late
    /// (the tick held the last torque, and was counted late).
    #[serde(default)]
    pub stale_commands: u64,
    /// Ticks of the safe stop (braking to rest after a stop, a shutdown, a signal or the
    /// watchdog), apart from `ticks`.
    #[serde(default)]
    pub brake_ticks: u64,
}

/// Why the plant brought the robot to rest in the middle of a trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopCause {
    /// `REQ_STOP` while the robot moved (the normal end of a trial, with the little speed
    /// left at its last sample, or a controller that stopped mid-motion).
    Stop,
    /// `REQ_SHUTDOWN` while the robot moved.
    Shutdown,
    /// SIGINT, SIGTERM or SIGHUP while the robot moved.
    Signal,
    /// No valid command for `loop.watchdog_ticks` ticks (realtime) or `ipc.peer_timeout_s`
    /// (lockstep).
    Watchdog,
}

impl StopCause {
    /// The cause in words.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Stop => "stop request",
            Self::Shutdown => "shutdown request",
            Self::Signal => "signal",
            Self::Watchdog => "watchdog",
        }
    }
}

/// How the plant brought a moving robot to rest (its safe stop), once per trial that ended in
/// motion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StopRecord {
    /// The trial.
    pub trial: u32,
    /// What started the stop.
    pub cause: StopCause,
    /// The largest joint speed when the stop began, rad/s.
    pub from_speed: f64,
    /// Ticks of braking.
    pub ticks: u32,
    /// Plant time the stop took, s (`ticks` over the tick rate).
    pub seconds: f64,
    /// Wall-clock time it took, s (realtime: about `seconds`; lockstep: as fast as it
    /// computes).
    pub wall_s: f64,
    /// Whether the robot came to rest (else the brake gave up after its longest stop, or the
    /// simulation faulted).
    pub at_rest: bool,
    /// The largest joint speed of the last sample published, rad/s.
    pub final_speed: f64,
}

/// The last state sample the plant published (what an observer last saw of the robot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LastSample {
    /// Its trial.
    pub trial: u32,
    /// Its sequence number.
    pub seq: u64,
    /// Its plant time, s.
    pub plant_time: f64,
    /// Its joint velocities, rad/s.
    pub qd: Vec<f64>,
    /// Its flags (`FLAG_*`).
    pub flags: u32,
}

/// How the plant process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantEnd {
    /// It acknowledged `REQ_SHUTDOWN`.
    Shutdown,
    /// SIGINT or SIGTERM.
    Signal,
}

/// The plant's safe stop on its way out, when it was stopped in the middle of a trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BrakeReport {
    /// Ticks of braking.
    pub ticks: u32,
    /// Whether the robot came to rest (else the brake gave up after its longest stop).
    pub at_rest: bool,
    /// Wall-clock seconds it took.
    pub seconds: f64,
}

/// What the plant reports on exit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantReport {
    /// Process id.
    pub pid: u32,
    /// Scenario simulated.
    pub scenario: String,
    /// Loop mode.
    pub mode: Mode,
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// iceoryx2 instance.
    pub instance: String,
    /// Counters (ticks, late and refused commands, watchdog trips, faults, ...).
    #[serde(flatten)]
    pub counters: PlantCounters,
    /// Realtime: deadlines skipped because the loop was more than a period behind.
    pub overruns: u64,
    /// Realtime: period between consecutive samples of a trial, us.
    pub tick_period_us: Option<Percentiles>,
    /// From publishing a sample to the first command answering it, us.
    pub tick_to_command_us: Percentiles,
    /// One tick of the simulation (apply the command, integrate, measure; the publish
    /// excluded), us. Safe stops apart.
    #[serde(default)]
    pub tick_us: Percentiles,
    /// The distribution of `tick_to_command_us`: `[us, fraction of samples at or below]`,
    /// log-spaced (what the `latency` benchmark plots).
    #[serde(default)]
    pub tick_to_command_cdf: Vec<[f64; 2]>,
    /// Realtime: the distribution of `tick_period_us`, likewise.
    #[serde(default)]
    pub tick_period_cdf: Option<Vec<[f64; 2]>>,
    /// Heap allocations of the loop thread per tick.
    pub allocations: AllocReport,
    /// Real-time setup of the loop thread.
    pub rt: RtStatus,
    /// How it waited for commands.
    #[serde(default)]
    pub wake: WakeReport,
    /// Stopped mid-trial (shutdown or signal): how it braked to rest before exiting.
    #[serde(default)]
    pub braked_on_exit: Option<BrakeReport>,
    /// Every safe stop of a moving robot, in order (the normal end of each trial among them).
    #[serde(default)]
    pub stops: Vec<StopRecord>,
    /// The last sample published.
    #[serde(default)]
    pub last_sample: Option<LastSample>,
    /// How the plant ended.
    pub end: PlantEnd,
}

/// Telemetry facts of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TelemetryReport {
    /// The sink used.
    pub sink: String,
    /// The `.rrd` written, if any (and still there when the run ended).
    pub rrd: Option<String>,
    /// Events dropped because the channel was full.
    pub dropped: u64,
    /// A recording that was written but is gone at the end (its folder was removed during
    /// the run, say): its path and why it is lost.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rrd_lost: Option<String>,
}

/// How the controller process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerEnd {
    /// The learner converged and the last trial was a motion it could learn from.
    Done,
    /// The trials ran, but no motion was learned: the learner did not converge within them,
    /// or the last trial failed (exit status 2).
    NotLearned,
    /// SIGINT, SIGTERM or SIGHUP: the trials done so far are kept.
    Interrupted,
    /// The plant faulted (its state left the model's domain): the experiment stopped after
    /// that trial, which is recorded; exit status 1.
    Fault,
}

/// What the controller reports on exit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerReport {
    /// Process id.
    pub pid: u32,
    /// Scenario.
    pub scenario: String,
    /// Loop mode (as configured; the plant's report is authoritative).
    pub mode: Mode,
    /// Learning law.
    pub learner: LearnerKind,
    /// iceoryx2 instance.
    pub instance: String,
    /// Reference optimum of the controller's model, s.
    pub optimal_time_s: f64,
    /// The learned motion's time (latest trial stopped within beta, no contact), s.
    pub learned_time_s: Option<f64>,
    /// Trial of the learned motion.
    pub learned_trial: Option<u32>,
    /// `100 (learned / optimal - 1)`.
    pub gap_percent: Option<f64>,
    /// Where the plant differs from the model (mismatch, noise): the reference optimum of the
    /// plant's own model, s.
    #[serde(default)]
    pub plant_optimal_time_s: Option<f64>,
    /// `100 (learned / plant_optimal - 1)`.
    #[serde(default)]
    pub plant_gap_percent: Option<f64>,
    /// The plant's noise, delay and ripple, when any.
    #[serde(default)]
    pub plant_noise: Option<PlantNoise>,
    /// Whether the learner converged.
    pub converged: bool,
    /// Trials loaded from the learning state (`--resume`).
    pub resumed_trials: u32,
    /// Every trial (loaded ones included).
    pub trials: Vec<TrialRecord>,
    /// From waking on a sample to its command built (the publish excluded), us.
    pub compute_us: Percentiles,
    /// From waking on a sample to its command sent (published, the plant notified), us.
    #[serde(default)]
    pub tick_us: Percentiles,
    /// Heap allocations of the control thread per tick.
    pub allocations: AllocReport,
    /// Realtime with `ipc.controller_spin_ahead_us > 0`: how the samples were met.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spin_window: Option<SpinWindowCounts>,
    /// Telemetry.
    pub telemetry: TelemetryReport,
    /// Real-time setup of the control thread.
    pub rt: RtStatus,
    /// How it waited for state samples.
    #[serde(default)]
    pub wake: WakeReport,
    /// How the controller ended.
    pub end: ControllerEnd,
}

/// Realtime, the controller sleeping until shortly before each sample is due
/// (`ipc.controller_spin_ahead_us`): how many samples came while it busy-polled around the
/// due time, and how many after (met by the event: a wake-up, tens of us later).
/// A trial's first sample has no due time yet and counts in neither.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SpinWindowCounts {
    /// Seen before the window's end (busy-polled; one that came early waited for its start).
    pub in_window: u64,
    /// Seen after the window (woken by the event).
    pub by_event: u64,
}

impl SpinWindowCounts {
    /// The share met in the window, percent (`None` without samples).
    pub fn in_window_percent(&self) -> Option<f64> {
        let n = self.in_window + self.by_event;
        (n > 0).then(|| 100.0 * self.in_window as f64 / n as f64)
    }
}

/// One value per process.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PerProcess<T> {
    /// The plant's.
    pub plant: T,
    /// The controller's.
    pub controller: T,
}

/// How a process waited for its peer: the configured wait and whether it held the launch's
/// doorbell (`common::ipc::doorbell`: a blocking wait sleeps on its futex word).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct WakeReport {
    /// `ipc.plant_wake` / `ipc.controller_wake` (the realtime plant keeps its own schedule).
    pub wait: crate::config::WakeMode,
    /// It held the launcher's doorbell (a process started on its own never does).
    pub doorbell: bool,
}

/// `spin`, or `event (the launcher's doorbell)` / `event (iceoryx2 event)`: what the
/// processes' start lines and the printed figures say.
impl std::fmt::Display for WakeReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.wait, self.doorbell) {
            (crate::config::WakeMode::Spin, _) => f.write_str("spin"),
            (crate::config::WakeMode::Event, true) => {
                f.write_str("event (the launcher's doorbell)")
            }
            (crate::config::WakeMode::Event, false) => f.write_str("event (iceoryx2 event)"),
        }
    }
}

/// The loop figures of a run (the plant's clock, the controller's compute).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopSummary {
    /// Whether the plant's own figures were measured (its report was read): false for a
    /// launch against a user's plant (`launch --plant external`), whose summary file has
    /// them `null` (module docs); here they then hold their defaults.
    #[serde(default = "measured")]
    pub plant_measured: bool,
    /// Tick rate, Hz (the configuration's, for a user's plant).
    pub rate_hz: f64,
    /// Ticks integrated.
    #[serde(default)]
    pub ticks: u64,
    /// Ticks without a fresh command.
    #[serde(default)]
    pub late_commands: u64,
    /// Commands refused.
    #[serde(default)]
    pub refused_commands: u64,
    /// Commands dropped as more than `bridge.max_late_ticks` ticks late.
    #[serde(default)]
    pub stale_commands: u64,
    /// Watchdog trips.
    #[serde(default)]
    pub watchdog_trips: u64,
    /// Plant faults.
    #[serde(default)]
    pub faults: u64,
    /// Realtime deadlines skipped.
    #[serde(default)]
    pub overruns: u64,
    /// Realtime only: the tick period, us.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tick_period_us: Option<Percentiles>,
    /// From a sample's publication to its command's arrival (measured by the plant), us.
    #[serde(default)]
    pub tick_to_command_us: Percentiles,
    /// From the controller's wake-up on a sample to its command built, us: the controller's
    /// own work per tick (the publish and notification are in `controller_tick_us`).
    pub controller_compute_us: Percentiles,
    /// From the controller's wake-up on a sample to its command sent, us (with both control
    /// threads on one CPU this may include the plant's tick: the notification switches to it).
    #[serde(default)]
    pub controller_tick_us: Percentiles,
    /// The plant's tick (apply, integrate, measure; the publish excluded), us.
    #[serde(default)]
    pub plant_tick_us: Percentiles,
    /// Realtime with the controller's spin-ahead: how its samples were met.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_spin_window: Option<SpinWindowCounts>,
    /// Heap allocations per tick of both loops.
    pub allocations: PerProcess<AllocReport>,
    /// Real-time setup of both control threads.
    pub rt: PerProcess<RtStatus>,
    /// How each waited for the other.
    #[serde(default)]
    pub wake: PerProcess<WakeReport>,
}

fn measured() -> bool {
    true
}

/// The keys of `loop` that only the plant measures (`null` in a summary without them).
const PLANT_LOOP_KEYS: [&str; 9] = [
    "ticks",
    "late_commands",
    "refused_commands",
    "stale_commands",
    "watchdog_trips",
    "faults",
    "overruns",
    "tick_to_command_us",
    "plant_tick_us",
];

/// The keys of `loop` with an entry per process (the plant's is `null` without it).
const PER_PROCESS_KEYS: [&str; 3] = ["allocations", "rt", "wake"];

/// `loop` as the summary file has it: the plant's figures `null` where it was not measured.
fn loop_out<S: serde::Serializer>(lp: &LoopSummary, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::Error as _;
    let mut v = serde_json::to_value(lp).map_err(S::Error::custom)?;
    if !lp.plant_measured
        && let Some(map) = v.as_object_mut()
    {
        for key in PLANT_LOOP_KEYS {
            map.insert(key.to_string(), serde_json::Value::Null);
        }
        for key in PER_PROCESS_KEYS {
            if let Some(per) = map.get_mut(key).and_then(|p| p.as_object_mut()) {
                per.insert("plant".to_string(), serde_json::Value::Null);
            }
        }
    }
    v.serialize(s)
}

/// `loop` from a summary file: a `null` figure of the plant's (not measured) reads as its
/// default.
fn loop_in<'de, D: serde::Deserializer<'de>>(d: D) -> Result<LoopSummary, D::Error> {
    use serde::de::Error as _;
    let mut v = serde_json::Value::deserialize(d)?;
    if let Some(map) = v.as_object_mut() {
        map.retain(|_, value| !value.is_null());
        for key in PER_PROCESS_KEYS {
            if let Some(per) = map.get_mut(key).and_then(|p| p.as_object_mut())
                && per.get("plant").is_some_and(serde_json::Value::is_null)
            {
                let default = match key {
                    "allocations" => serde_json::to_value(AllocReport::default()),
                    "rt" => serde_json::to_value(RtStatus::default()),
                    _ => serde_json::to_value(WakeReport::default()),
                }
                .map_err(D::Error::custom)?;
                per.insert("plant".to_string(), default);
            }
        }
    }
    serde_json::from_value(v).map_err(D::Error::custom)
}

/// The processes of a run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Processes {
    /// iceoryx2 instance.
    pub instance: String,
    /// The launcher's pid.
    pub launch_pid: u32,
    /// The plant's pid (a user's plant: the process iceoryx2 names as the trial service's
    /// server; 0 where it cannot tell).
    pub plant_pid: u32,
    /// The controller's pid.
    pub controller_pid: u32,
}

/// The summary of a launch (`launch --summary PATH`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario.
    pub scenario: String,
    /// Loop mode (the plant's).
    pub mode: Mode,
    /// Learning law.
    pub learner: LearnerKind,
    /// Reference optimum of the controller's model, s.
    pub optimal_time_s: f64,
    /// The learned motion's time, s (none when no trial stopped within beta without contact).
    pub learned_time_s: Option<f64>,
    /// Its trial.
    pub learned_trial: Option<u32>,
    /// `100 (learned / optimal - 1)`.
    pub gap_percent: Option<f64>,
    /// Where the plant differs from the model (mismatch, noise): the reference optimum of the
    /// plant's own model, s.
    #[serde(default)]
    pub plant_optimal_time_s: Option<f64>,
    /// `100 (learned / plant_optimal - 1)`.
    #[serde(default)]
    pub plant_gap_percent: Option<f64>,
    /// The seed of the plant's noise, when it has any.
    #[serde(default)]
    pub noise_seed: Option<u64>,
    /// The plant's noise, delay and ripple, when any.
    #[serde(default)]
    pub plant_noise: Option<PlantNoise>,
    /// Whether the learner converged.
    pub converged: bool,
    /// Trials in `trials`.
    pub trials_used: usize,
    /// Trials loaded from the learning state (`--resume`).
    pub resumed_trials: u32,
    /// Every trial.
    pub trials: Vec<TrialRecord>,
    /// The loop figures.
    #[serde(
        rename = "loop",
        serialize_with = "loop_out",
        deserialize_with = "loop_in"
    )]
    pub loop_: LoopSummary,
    /// Telemetry.
    pub telemetry: TelemetryReport,
    /// The processes.
    pub processes: Processes,
}

impl Summary {
    /// Merges the two reports of a run.
    pub fn new(c: &ControllerReport, p: &PlantReport, processes: Processes) -> Self {
        let k = &p.counters;
        Self {
            scenario: c.scenario.clone(),
            mode: p.mode,
            learner: c.learner,
            optimal_time_s: c.optimal_time_s,
            learned_time_s: c.learned_time_s,
            learned_trial: c.learned_trial,
            gap_percent: c.gap_percent,
            plant_optimal_time_s: c.plant_optimal_time_s,
            plant_gap_percent: c.plant_gap_percent,
            noise_seed: c.plant_noise.as_ref().map(|n| n.seed),
            plant_noise: c.plant_noise.clone(),
            converged: c.converged,
            trials_used: c.trials.len(),
            resumed_trials: c.resumed_trials,
            trials: c.trials.clone(),
            loop_: LoopSummary {
                plant_measured: true,
                rate_hz: p.rate_hz,
                ticks: k.ticks,
                late_commands: k.late_commands,
                refused_commands: k.refused_commands,
                stale_commands: k.stale_commands,
                watchdog_trips: k.watchdog_trips,
                faults: k.faults,
                overruns: p.overruns,
                tick_period_us: p.tick_period_us,
                tick_to_command_us: p.tick_to_command_us,
                controller_compute_us: c.compute_us,
                controller_tick_us: c.tick_us,
                plant_tick_us: p.tick_us,
                controller_spin_window: c.spin_window,
                allocations: PerProcess {
                    plant: p.allocations,
                    controller: c.allocations,
                },
                rt: PerProcess {
                    plant: p.rt.clone(),
                    controller: c.rt.clone(),
                },
                wake: PerProcess {
                    plant: p.wake,
                    controller: c.wake,
                },
            },
            telemetry: c.telemetry.clone(),
            processes,
        }
    }

    /// The summary of a launch against a user's plant (`launch --plant external`): the
    /// controller's report alone, at the configured `mode` and `rate_hz`; the plant's own
    /// figures not measured (module docs).
    pub fn without_plant(
        c: &ControllerReport,
        mode: Mode,
        rate_hz: f64,
        processes: Processes,
    ) -> Self {
        Self {
            scenario: c.scenario.clone(),
            mode,
            learner: c.learner,
            optimal_time_s: c.optimal_time_s,
            learned_time_s: c.learned_time_s,
            learned_trial: c.learned_trial,
            gap_percent: c.gap_percent,
            plant_optimal_time_s: c.plant_optimal_time_s,
            plant_gap_percent: c.plant_gap_percent,
            noise_seed: c.plant_noise.as_ref().map(|n| n.seed),
            plant_noise: c.plant_noise.clone(),
            converged: c.converged,
            trials_used: c.trials.len(),
            resumed_trials: c.resumed_trials,
            trials: c.trials.clone(),
            loop_: LoopSummary {
                plant_measured: false,
                rate_hz,
                ticks: 0,
                late_commands: 0,
                refused_commands: 0,
                stale_commands: 0,
                watchdog_trips: 0,
                faults: 0,
                overruns: 0,
                tick_period_us: None,
                tick_to_command_us: Percentiles::default(),
                controller_compute_us: c.compute_us,
                controller_tick_us: c.tick_us,
                plant_tick_us: Percentiles::default(),
                controller_spin_window: c.spin_window,
                allocations: PerProcess {
                    plant: AllocReport::default(),
                    controller: c.allocations,
                },
                rt: PerProcess {
                    plant: RtStatus::default(),
                    controller: c.rt.clone(),
                },
                wake: PerProcess {
                    plant: WakeReport::default(),
                    controller: c.wake,
                },
            },
            telemetry: c.telemetry.clone(),
            processes,
        }
    }

    /// Reads a summary file.
    pub fn read(path: &std::path::Path) -> anyhow::Result<Self> {
        use anyhow::Context as _;
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the summary {}", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("parsing the summary {}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn controller_report() -> ControllerReport {
        ControllerReport {
            pid: 7,
            scenario: "paper-line".to_string(),
            mode: Mode::Lockstep,
            learner: LearnerKind::Paper,
            instance: "lab".to_string(),
            optimal_time_s: 0.5,
            learned_time_s: Some(0.51),
            learned_trial: Some(3),
            gap_percent: Some(2.0),
            plant_optimal_time_s: Some(0.55),
            plant_gap_percent: Some(-7.3),
            plant_noise: None,
            converged: true,
            resumed_trials: 0,
            trials: Vec::new(),
            compute_us: Percentiles {
                count: 100,
                p50: 3.0,
                ..Percentiles::default()
            },
            tick_us: Percentiles::default(),
            allocations: AllocReport::default(),
            spin_window: None,
            telemetry: TelemetryReport {
                sink: "off".to_string(),
                rrd: None,
                dropped: 0,
                rrd_lost: None,
            },
            rt: RtStatus::default(),
            wake: WakeReport::default(),
            end: ControllerEnd::Done,
        }
    }

    /// Without the plant's report the plant's figures are `null` in the file, the
    /// controller's are there, and the file reads back with the flag.
    #[test]
    fn a_summary_without_the_plant_has_its_figures_null_and_reads_back() {
        let processes = Processes {
            instance: "lab".to_string(),
            launch_pid: 1,
            plant_pid: 0,
            controller_pid: 7,
        };
        let s = Summary::without_plant(&controller_report(), Mode::Lockstep, 1000.0, processes);
        let v = serde_json::to_value(&s).expect("json");
        let lp = &v["loop"];
        assert_eq!(lp["plant_measured"], serde_json::json!(false));
        for key in PLANT_LOOP_KEYS {
            assert!(lp[key].is_null(), "loop.{key}: {}", lp[key]);
        }
        for key in PER_PROCESS_KEYS {
            assert!(lp[key]["plant"].is_null(), "loop.{key}.plant");
            assert!(lp[key]["controller"].is_object(), "loop.{key}.controller");
        }
        assert!(lp.get("tick_period_us").is_none());
        assert_eq!(lp["controller_compute_us"]["p50"], serde_json::json!(3.0));
        assert_eq!(v["plant_optimal_time_s"], serde_json::json!(0.55));
        let back: Summary = serde_json::from_value(v).expect("reads back");
        assert_eq!(back, s);
        // A summary with the plant's figures keeps them.
        let mut with = s.clone();
        with.loop_.plant_measured = true;
        with.loop_.ticks = 42;
        let v = serde_json::to_value(&with).expect("json");
        assert_eq!(v["loop"]["ticks"], serde_json::json!(42));
        assert_eq!(serde_json::from_value::<Summary>(v).expect("back"), with);
    }
}
