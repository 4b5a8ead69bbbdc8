//! `launch check-plant`: a conformance check of a plant serving an instance (a user's
//! simulator or robot driver, or this project's plant, the reference), rule by rule. It opens
//! the services as the controller does, drives two short trials along the scenario's path
//! with the controller's own trial controller, and prints each rule as `PASS` or `FAIL` with
//! the value seen and the value expected (`SKIP` for a rule that could not be checked after
//! an earlier failure, or that `--keep-plant` leaves out). Exit 0 only if every rule checked
//! passed.
//!
//! The rules, in order (the ids are what the lines start with):
//! - `service tol/...`: each loop service exists and opens with the payload type and QoS the
//!   controller opens it with (state, command and trial are required; diagnostics, the
//!   plant's ground truth, and the wake-up events may be left to the controller to create);
//!   an iceoryx2 refusal is put in words, with what the controller asks for; the state
//!   service has a publisher, the command service a subscriber, the trial service a server.
//! - `reset`: a reset of trial 1 to the scenario's start pose at rest (with the experiment's
//!   fingerprint, which a plant that knows its own compares) is accepted with plant time 0.
//! - `start`: the start is accepted and publishes tick 0 of the trial: plant time 0, a
//!   sequence number not below the plant's last one, as many joints and actuators as the
//!   model; `reset-pose`: tick 0 is at the reset's pose (within 1e-3 rad) and at rest.
//! - `lockstep-step` (lockstep): each command is answered by exactly one new sample, whose
//!   sequence number is the command's `state_seq + 1` and whose plant time is one tick
//!   later; `rate` (realtime): the samples come every `1 / loop.rate_hz` (median within
//!   10 %), each sequence number one more than the last and its plant time one tick later.
//! - `echo`: each sample's applied torques are the command's, clamped to the plant model's
//!   limits (one command saturates the first joint on purpose), up to the scenario's command
//!   delay (`plant_noise.delay_ticks`, `command_delay_ticks`) late.
//! - `stop`: a stop of the moving robot is answered once the robot is at rest (the newest
//!   sample then below 1e-2 rad/s), and accepted.
//! - `hold-brake`: commands stop in the middle of trial 2. Realtime: the next
//!   `loop.hold_ticks` samples hold the last torque (flagged late), braking (`FLAG_STOPPING`)
//!   starts on the one after, the watchdog (`FLAG_WATCHDOG`) latches by
//!   `loop.watchdog_ticks`, and the robot comes to rest. Lockstep (no wall clock ticks): no
//!   sample until `ipc.peer_timeout_s` has passed, then the watchdog's braking to rest.
//! - `wake-ups`: the plant notifies `wake/controller` after its samples (event 1) and its
//!   responses (event 2). Without them the loop still works, slowly: the controller's event
//!   wait looks every millisecond, so a lockstep loop runs at most about 1000 ticks a second
//!   and realtime samples are met up to a millisecond late.
//! - `shutdown`: a shutdown is acknowledged and the plant then leaves the instance (no
//!   server on its trial service) within `ipc.shutdown_timeout_s`.
//!
//! The check uses the instance's controller places (one subscriber of the state service, the
//! command publisher): no controller may run on it meanwhile, and the plant is shut down at
//! the end unless `--keep-plant`.

use crate::core::{ControllerCore, Step};
use crate::experiment::Experiment;
use anyhow::{Context, Result, bail};
use common::config::{ExperimentArgs, Mode, RunArgs};
use common::ipc::{self, ControllerPorts, IpcNode, ServiceKind, WakeCounter, WakeCounts};
use common::messages::{
    ERR_MISMATCH, FLAG_LATE, FLAG_STOPPING, FLAG_WATCHDOG, MAX_JOINTS, StateSample, TorqueCommand,
    TrialKind, TrialResponse, error_text,
};
use common::outln;
use std::time::{Duration, Instant};

/// How close tick 0 must be to the reset's pose, rad.
const POSE_TOL: f64 = 1e-3;
/// The largest joint speed that counts as at rest, rad/s: this project's plant ends its
/// brake when every generalized speed is below 1e-4, which leaves the dual arm's joints up
/// to about 1e-3 rad/s; 1e-2 rad/s (0.6 degree a second) is at rest for a robot.
const REST_TOL: f64 = 1e-2;
/// How close two plant times one tick apart must be to one tick, s.
const TIME_TOL: f64 = 1e-9;
/// Ticks of trial 1 driven before the stop.
const DRIVE_TICKS: u64 = 150;
/// The tick of trial 1 whose command saturates the first joint.
const SATURATE_TICK: u64 = 20;
/// Ticks of trial 2 driven before the commands stop.
const HOLD_DRIVE_TICKS: u64 = 100;
/// Lockstep: how long the check watches for a second sample after each answer.
const EXTRA_WAIT: Duration = Duration::from_millis(2);
/// How long the braking of the hold-brake rule may take to come to rest.
const REST_WAIT: Duration = Duration::from_secs(10);

/// What `launch check-plant` is given.
#[derive(Debug, Clone, Default)]
pub struct CheckArgs {
    /// `--config`, `--scenario`, `--mode`, `--instance`: the experiment the plant is checked
    /// against (its start pose, its limits, its loop settings).
    pub experiment: ExperimentArgs,
    /// `--keep-plant`: leave the plant running (the shutdown rule is not checked).
    pub keep_plant: bool,
}

/// One rule's verdict.
#[derive(Debug, Clone)]
struct Verdict {
    rule: String,
    /// `Some(pass)`, or `None` when not checked.
    pass: Option<bool>,
    seen: String,
    expected: String,
}

/// The verdicts so far, printed as they come.
#[derive(Debug, Default)]
struct Verdicts {
    all: Vec<Verdict>,
    /// A rule was left unjudged because this check itself was too late (not a pass).
    unjudged: bool,
}

impl Verdicts {
    fn add(&mut self, rule: &str, pass: bool, seen: String, expected: String) -> bool {
        let v = Verdict {
            rule: rule.to_string(),
            pass: Some(pass),
            seen,
            expected,
        };
        outln!(
            "{} {}: seen {}; expected {}",
            if pass { "PASS" } else { "FAIL" },
            v.rule,
            v.seen,
            v.expected
        );
        self.all.push(v);
        pass
    }

    fn skip(&mut self, rule: &str, why: &str) {
        outln!("SKIP {rule}: not checked ({why})");
        self.all.push(Verdict {
            rule: rule.to_string(),
            pass: None,
            seen: String::new(),
            expected: String::new(),
        });
    }

    fn failed(&self) -> Vec<&str> {
        self.all
            .iter()
            .filter(|v| v.pass == Some(false))
            .map(|v| v.rule.as_str())
            .collect()
    }
}

/// The rules after the services, in order (for the ones skipped after a failure); the
/// stepping rule's name is the mode's ([`step_rule`]).
const TRIAL_RULES: [&str; 7] = [
    "reset",
    "start",
    "reset-pose",
    "lockstep-step / rate",
    "echo",
    "stop",
    "hold-brake",
];

/// The stepping rule of `mode`.
fn step_rule(mode: Mode) -> &'static str {
    match mode {
        Mode::Lockstep => "lockstep-step",
        Mode::Realtime => "rate",
    }
}

/// Runs the check against the plant of the instance; whether every rule checked passed.
pub fn check_plant(args: &CheckArgs) -> Result<bool> {
    let cfg = args
        .experiment
        .load_own()
        .context("loading the configuration")?;
    let exp = Experiment::new(cfg, &args.experiment, &RunArgs::default())?;
    let instance = exp.cfg.ipc.instance.clone();
    let mode = exp.cfg.loop_.mode;
    outln!(
        "check-plant: instance {instance}, scenario {}, {} at {} Hz (loop.hold_ticks {}, \
         loop.watchdog_ticks {}, ipc.peer_timeout_s {})",
        exp.scenario,
        mode.name(),
        exp.cfg.loop_.rate_hz,
        exp.cfg.loop_.hold_ticks,
        exp.cfg.loop_.watchdog_ticks,
        exp.cfg.ipc.peer_timeout_s
    );
    let node = ipc::make_node(&format!("tol-check-plant-{}", std::process::id()))?;
    let _ = ipc::cleanup_dead_nodes();
    // Installs iceoryx2's signal handler: the waits below end on SIGINT / SIGTERM.
    if ipc::termination_requested(&node) {
        bail!("interrupted while starting");
    }
    let mut verdicts = Verdicts::default();
    if !services(&node, &instance, &mut verdicts)? {
        for rule in TRIAL_RULES.iter().chain(&["wake-ups", "shutdown"]) {
            verdicts.skip(rule, "the plant's services are not there");
        }
        return Ok(finish(&verdicts));
    }
    let mut probe = Probe::open(&node, &exp, &instance)?;
    let trials_ok = probe.trials(&mut verdicts)?;
    verdicts.unjudged |= probe.unjudged;
    probe.wake_rule(&mut verdicts);
    if args.keep_plant {
        verdicts.skip("shutdown", "--keep-plant");
    } else if !trials_ok && probe.gone {
        verdicts.skip("shutdown", "the plant no longer answers");
    } else {
        probe.shutdown_rule(&node, &instance, &mut verdicts)?;
    }
    Ok(finish(&verdicts))
}

/// The closing line; whether every rule checked passed.
fn finish(verdicts: &Verdicts) -> bool {
    let failed = verdicts.failed();
    let checked = verdicts.all.iter().filter(|v| v.pass.is_some()).count();
    if verdicts.unjudged {
        outln!(
            "check-plant: {} of {checked} rules checked failed{}; a rule could not be judged \
             (SKIP above): not a pass",
            failed.len(),
            if failed.is_empty() {
                String::new()
            } else {
                format!(": {}", failed.join(", "))
            }
        );
        return false;
    }
    if failed.is_empty() {
        outln!("check-plant: all {checked} rules checked passed");
    } else {
        outln!(
            "check-plant: {} of {checked} rules checked failed: {}",
            failed.len(),
            failed.join(", ")
        );
    }
    failed.is_empty()
}

/// The service rules; whether the required services are there to drive the plant.
fn services(node: &IpcNode, instance: &str, verdicts: &mut Verdicts) -> Result<bool> {
    use iceoryx2::service::port_factory::PortFactory as _;
    let mut required_ok = true;
    for (kind, required) in [
        (ServiceKind::State, true),
        (ServiceKind::Command, true),
        (ServiceKind::Trial, true),
        (ServiceKind::Diagnostics, false),
        (ServiceKind::ControllerWake, false),
        (ServiceKind::PlantWake, false),
    ] {
        let rule = format!("service {kind}");
        let expected = ipc::requested_qos(kind);
        if !ipc::service_exists(instance, kind)? {
            let pass = !required;
            verdicts.add(
                &rule,
                pass,
                format!("{instance}/{kind} does not exist"),
                if required {
                    format!("the plant creates or opens it: {expected}")
                } else {
                    format!(
                        "(optional: the controller creates it when the plant does not) {expected}"
                    )
                },
            );
            required_ok &= pass;
            continue;
        }
        // Opened as the controller opens it: a mismatch is iceoryx2's refusal.
        let peers = match kind {
            ServiceKind::State => ipc::state_service(node, instance)
                .map(|s| (s.dynamic_config().number_of_publishers(), "publisher")),
            ServiceKind::Command => ipc::command_service(node, instance)
                .map(|s| (s.dynamic_config().number_of_subscribers(), "subscriber")),
            ServiceKind::Trial => ipc::trial_service(node, instance)
                .map(|s| (s.dynamic_config().number_of_servers(), "server")),
            ServiceKind::Diagnostics => ipc::diagnostics_service(node, instance)
                .map(|s| (s.dynamic_config().number_of_publishers(), "publisher")),
            ServiceKind::ControllerWake => ipc::controller_wake_service(node, instance)
                .map(|s| (s.dynamic_config().number_of_notifiers(), "notifier")),
            _ => ipc::plant_wake_service(node, instance)
                .map(|s| (s.dynamic_config().number_of_listeners(), "listener")),
        };
        let pass = match peers {
            Err(e) => verdicts.add(&rule, false, open_refusal(&e.to_string()), expected),
            Ok((n, port)) if required && n == 0 => verdicts.add(
                &rule,
                false,
                format!("it opens, but has no {port} (is the plant running on it?)"),
                format!("the plant's {port} on it; {expected}"),
            ),
            Ok((n, port)) => verdicts.add(
                &rule,
                true,
                format!("it opens as the controller opens it, {n} {port}(s)"),
                expected,
            ),
        };
        required_ok &= pass || !required;
    }
    Ok(required_ok)
}

/// iceoryx2's refusal to open a service, in words.
fn open_refusal(detail: &str) -> String {
    let why = if detail.contains("IncompatibleTypes")
        || detail.contains("IncompatibleRequestOrResponseType")
    {
        "its payload type is another (type name, size or alignment) than the controller's"
            .to_string()
    } else if detail.contains("IncompatibleMessagingPattern") {
        "it is a service of another messaging pattern".to_string()
    } else if let Some(name) = ["DoesNotSupportRequested", "Incompatible", "ExceedsMax"]
        .iter()
        .find_map(|p| detail.find(p).map(|i| &detail[i..]))
    {
        // `DoesNotSupportRequestedMinHistorySize` -> "does not support requested min history size"
        let name: String = name.chars().take_while(|c| c.is_alphanumeric()).collect();
        let mut words = String::new();
        for c in name.chars() {
            if c.is_uppercase() && !words.is_empty() {
                words.push(' ');
            }
            words.push(c.to_ascii_lowercase());
        }
        format!("it {words} (it offers less than the controller asks for)")
    } else {
        "it could not be opened".to_string()
    };
    format!("{why} (iceoryx2: {detail})")
}

/// A sample's largest joint speed, rad/s (`inf` if it carries none that are finite).
fn speed(s: &StateSample) -> f64 {
    s.velocities().map_or(f64::INFINITY, |qd| {
        qd.iter().fold(0.0, |m, v| m.max(v.abs()))
    })
}

/// How a lockstep or realtime trial's stepping went.
#[derive(Debug, Default)]
struct StepStats {
    answered: u64,
    /// The first sample that broke the stepping rule, in words.
    first_break: Option<String>,
    breaks: u64,
    /// Realtime: arrival intervals of consecutive samples, s.
    intervals: Vec<f64>,
    /// Echo: samples checked, mismatches, the first in words.
    echoed: u64,
    echo_breaks: u64,
    first_echo_break: Option<String>,
    /// The saturating command's sample: its applied torque on joint 0, and the limit.
    saturated: Option<(f64, f64)>,
    /// Realtime: samples braked by the plant (commands this check sent too late).
    braked: u64,
    /// Every sample received, tick 0 first.
    seen: Vec<StateSample>,
}

/// The check's side of the loop: the controller's ports, a wake-up counter, the trial
/// controller that drives the plant along the path.
struct Probe<'a> {
    exp: &'a Experiment,
    ports: ControllerPorts,
    wake: WakeCounter,
    wakes: WakeCounts,
    /// New samples and responses received, for the wake-up rule.
    samples: u64,
    responses: u64,
    last_seq: Option<u64>,
    mode: Mode,
    dt: f64,
    timeout: Duration,
    q0: ([f64; MAX_JOINTS], usize),
    /// The plant model's torque limits (the echo's clamp).
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// Ticks the applied torque may lag the command.
    delay: usize,
    /// The plant stopped answering.
    gone: bool,
    /// Realtime: samples this check missed (it looked too late).
    missed: u64,
    /// A rule could not be judged (this check too late on a busy host).
    unjudged: bool,
}

impl<'a> Probe<'a> {
    fn open(node: &IpcNode, exp: &'a Experiment, instance: &str) -> Result<Self> {
        let mut ports = ControllerPorts::open(node, instance)
            .with_context(|| format!("opening the controller's ports on instance `{instance}`"))?;
        ports.set_fingerprint(exp.cfg.fingerprint(&exp.scenario)?.0);
        let wake = WakeCounter::open(node, instance)?;
        let plant = exp.cfg.model(&exp.scenario, true)?;
        let sc = exp.cfg.scenario(&exp.scenario)?;
        let m = plant.m();
        Ok(Self {
            exp,
            ports,
            wake,
            wakes: WakeCounts::default(),
            samples: 0,
            responses: 0,
            last_seq: None,
            mode: exp.cfg.loop_.mode,
            dt: 1.0 / exp.cfg.loop_.rate_hz,
            timeout: Duration::from_secs_f64(exp.cfg.ipc.peer_timeout_s),
            q0: exp.start_joints()?,
            lo: plant.tau_min()[..m].to_vec(),
            hi: plant.tau_max()[..m].to_vec(),
            delay: sc.plant_noise.delay_ticks.max(sc.command_delay_ticks) as usize,
            gone: false,
            missed: 0,
            unjudged: false,
        })
    }

    /// Adds the wake-ups pending now to the counts.
    fn count_wakes(&mut self) {
        if let Ok(w) = self.wake.take() {
            self.wakes.samples += w.samples;
            self.wakes.responses += w.responses;
            self.wakes.other += w.other;
        }
    }

    /// A trial request and its answer (`Err`: none within the timeout, in words).
    fn request(&mut self, kind: TrialKind, trial: u32) -> Result<Result<TrialResponse, String>> {
        let (q, j) = self.q0;
        let zero = [0.0; MAX_JOINTS];
        let (q0, qd0) = if kind == TrialKind::Reset {
            (&q[..j], &zero[..j])
        } else {
            (&[][..], &[][..])
        };
        let timeout = if kind == TrialKind::Stop {
            self.timeout.max(REST_WAIT)
        } else {
            self.timeout
        };
        match self.ports.request(kind, trial, q0, qd0, timeout) {
            Ok(r) => {
                self.responses += 1;
                // The notification follows the response: give it a moment.
                std::thread::sleep(Duration::from_micros(200));
                self.count_wakes();
                Ok(Ok(r))
            }
            Err(ipc::IpcError::Interrupted { .. }) => bail!("interrupted"),
            Err(e) => {
                self.gone = true;
                Ok(Err(e.to_string()))
            }
        }
    }

    /// The newest sample of `trial` newer than `after` (any, without), polling until
    /// `timeout`; `None` on timeout.
    fn next_sample(
        &mut self,
        trial: u32,
        after: Option<u64>,
        timeout: Duration,
    ) -> Result<Option<StateSample>> {
        let start = Instant::now();
        let mut spins = 0u32;
        loop {
            if let Some(s) = self.ports.try_receive_state()? {
                if self.last_seq != Some(s.seq) {
                    self.samples += 1;
                    self.last_seq = Some(s.seq);
                }
                self.count_wakes();
                if s.trial == trial && after.is_none_or(|a| s.seq > a) {
                    return Ok(Some(s));
                }
            }
            if start.elapsed() >= timeout {
                return Ok(None);
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(4096) && ipc::termination_flag() {
                bail!("interrupted");
            }
            std::thread::yield_now();
        }
    }

    /// Drains the sample left from before (the state service keeps the last one).
    fn drain(&mut self) -> Result<Option<u64>> {
        let mut last = None;
        while let Some(s) = self.ports.try_receive_state()? {
            last = Some(s.seq);
        }
        Ok(last)
    }

    /// The trial rules; whether they all passed.
    fn trials(&mut self, v: &mut Verdicts) -> Result<bool> {
        // The plan begun before the plant starts ticking (it takes milliseconds).
        let mut core = self.new_core(1)?;
        let before = self.drain()?;
        let Some(tick0) = self.reset_and_start(1, before, Some(v))? else {
            for rule in &TRIAL_RULES[3..] {
                v.skip(rule, "trial 1 could not be started");
            }
            return Ok(false);
        };
        let (stats, last) = self.drive(&mut core, 1, tick0, DRIVE_TICKS, true)?;
        let mut ok = self.step_rules(&stats, v);
        ok &= self.stop_rule(1, &last, v)?;
        ok &= self.hold_brake(v)?;
        Ok(ok)
    }

    /// A core with the learner's first plan begun for `trial` (its rows computed now, not
    /// while the plant waits).
    fn new_core(&self, trial: u32) -> Result<ControllerCore> {
        let mut ctrl = self.exp.trial_controller()?;
        ctrl.prefill_plan_rows();
        let plan = self
            .exp
            .new_learner()?
            .plan()
            .context("the learner's first plan")?;
        let mut core = ControllerCore::new(ctrl, self.exp.max_ticks);
        core.begin(trial, &plan);
        Ok(core)
    }

    /// The largest speed at rest and pose error the scenario's encoder noise allows.
    fn tolerances(&self) -> (f64, f64) {
        let noise = self
            .exp
            .cfg
            .scenario(&self.exp.scenario)
            .map(|sc| (sc.plant_noise.q_std, sc.plant_noise.qd_std))
            .unwrap_or_default();
        (POSE_TOL + 6.0 * noise.0, REST_TOL + 6.0 * noise.1)
    }

    /// Resets and starts `trial`; its tick 0. With `v`, the reset, start and reset-pose
    /// rules are recorded; without (trial 2), a failure is returned in words.
    fn reset_and_start(
        &mut self,
        trial: u32,
        before: Option<u64>,
        mut v: Option<&mut Verdicts>,
    ) -> Result<Option<StateSample>> {
        let peer = self.exp.cfg.ipc.peer_timeout_s;
        let fail = |v: &mut Option<&mut Verdicts>, rule: &str, seen: String, exp: String| {
            if let Some(v) = v.as_deref_mut() {
                v.add(rule, false, seen, exp);
                let at = TRIAL_RULES.iter().position(|r| *r == rule).unwrap_or(0);
                for r in &TRIAL_RULES[at + 1..3] {
                    v.skip(r, &format!("`{rule}` failed"));
                }
            } else {
                outln!("check-plant: trial {trial}: {rule}: {seen}");
            }
        };
        let reset_expected = format!(
            "the reset of trial {trial} to the scenario's start pose at rest accepted, with \
             plant_time 0 s, within ipc.peer_timeout_s = {peer} s"
        );
        let reset = match self.request(TrialKind::Reset, trial)? {
            Err(e) => {
                fail(&mut v, "reset", format!("no answer: {e}"), reset_expected);
                return Ok(None);
            }
            Ok(r) if !r.is_accepted() => {
                fail(&mut v, "reset", self.refusal(&r), reset_expected);
                return Ok(None);
            }
            Ok(r) => r,
        };
        let pass = reset.plant_time == 0.0;
        if let Some(v) = v.as_deref_mut() {
            v.add(
                "reset",
                pass,
                format!("accepted, plant_time {} s", reset.plant_time),
                reset_expected,
            );
        }
        let last_before = self.drain()?.or(before);
        let j = self.q0.1;
        let m = self.lo.len();
        let start_expected = format!(
            "the start accepted, then tick 0 of trial {trial}: plant_time 0 s, seq {}, {j} \
             joints, {m} actuators, within ipc.peer_timeout_s = {peer} s",
            last_before.map_or_else(
                || "any".to_string(),
                |b| format!(">= {b} (the plant's last)")
            )
        );
        match self.request(TrialKind::Start, trial)? {
            Err(e) => {
                fail(&mut v, "start", format!("no answer: {e}"), start_expected);
                return Ok(None);
            }
            Ok(r) if !r.is_accepted() => {
                fail(&mut v, "start", self.refusal(&r), start_expected);
                return Ok(None);
            }
            Ok(_) => {}
        }
        let Some(s) = self.next_sample(trial, None, self.timeout)? else {
            self.gone = true;
            fail(
                &mut v,
                "start",
                format!("the start was accepted, but no sample of trial {trial} came"),
                start_expected,
            );
            return Ok(None);
        };
        let (problems, seen) = tick0_problems(&s, last_before, j, m);
        let Some(v) = v else {
            if !problems.is_empty() {
                outln!("check-plant: trial {trial}: start: {seen}");
            }
            return Ok(problems.is_empty().then_some(s));
        };
        v.add("start", problems.is_empty(), seen, start_expected);
        self.check_reset_pose(v, &s, j);
        Ok(Some(s))
    }

    /// The `reset-pose` rule: tick 0 at the reset's pose, at rest.
    fn check_reset_pose(&self, v: &mut Verdicts, s: &StateSample, j: usize) {
        let (pose_tol, rest_tol) = self.tolerances();
        let worst = s.positions().map_or(f64::INFINITY, |q| {
            q.iter()
                .zip(&self.q0.0[..j])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        });
        let moving = speed(s);
        v.add(
            "reset-pose",
            worst <= pose_tol && moving <= rest_tol,
            format!("tick 0 {worst:.2e} rad from the reset's pose, at {moving:.2e} rad/s"),
            format!("within {pose_tol:.1e} rad of it, below {rest_tol:.1e} rad/s"),
        );
    }

    /// A refused request in words.
    fn refusal(&self, r: &TrialResponse) -> String {
        let mut text = format!(
            "refused (error code {}: {})",
            r.error_code,
            error_text(r.error_code)
        );
        if r.error_code == ERR_MISMATCH
            && let (Ok(ours), Some(theirs)) = (
                self.exp.cfg.fingerprint(&self.exp.scenario),
                r.fingerprint(),
            )
        {
            text += &format!(
                ": {} (is the plant running scenario `{}` of the same launch.toml?)",
                ours.difference(theirs),
                self.exp.scenario
            );
        }
        text
    }

    /// `tau` clamped to the plant model's limits.
    fn clamped(&self, tau: &[f64]) -> Vec<f64> {
        tau.iter()
            .zip(self.lo.iter().zip(&self.hi))
            .map(|(t, (lo, hi))| t.clamp(*lo, *hi))
            .collect()
    }

    /// Drives `trial` from `tick0` for up to `ticks` answered samples with `core`'s commands
    /// (with `saturate`, one of them saturates the first joint), checking the stepping and
    /// the echo of each; the stats and the last sample received (not answered).
    fn drive(
        &mut self,
        core: &mut ControllerCore,
        trial: u32,
        tick0: StateSample,
        ticks: u64,
        saturate: bool,
    ) -> Result<(StepStats, StateSample)> {
        let mut stats = StepStats {
            seen: vec![tick0],
            ..StepStats::default()
        };
        let mut sample = tick0;
        let mut sent: Vec<Vec<f64>> = Vec::new();
        let mut arrived = Instant::now();
        for k in 0..ticks {
            if !core.admit(&sample) {
                break;
            }
            let mut command: TorqueCommand = match core.step(&sample) {
                Step::Answer {
                    command, end: None, ..
                } => command,
                // The plan's end, a flagged sample or a failed step: the driving ends.
                _ => break,
            };
            let saturating = saturate && k == SATURATE_TICK && self.hi[0].is_finite();
            if saturating {
                command.tau[0] = 1.5 * self.hi[0];
            }
            self.ports.send_command(&command)?;
            sent.push(self.clamped(&command.tau[..self.lo.len()]));
            if sent.len() > self.delay + 3 + self.exp.cfg.bridge.max_late_ticks as usize {
                sent.remove(0);
            }
            let Some(mut next) = self.next_sample(trial, Some(sample.seq), self.timeout)? else {
                stats.breaks += 1;
                stats.first_break.get_or_insert(format!(
                    "no sample within {:.1} s after the command answering seq {}",
                    self.timeout.as_secs_f64(),
                    sample.seq
                ));
                self.gone = true;
                break;
            };
            let now = Instant::now();
            stats.intervals.push((now - arrived).as_secs_f64());
            arrived = now;
            if let Some(problem) = self.step_problem(&sample, &mut next, trial)? {
                stats.breaks += 1;
                stats.first_break.get_or_insert(problem);
            }
            self.echo(&mut stats, &sample, &next, &sent, saturating);
            stats.seen.push(next);
            stats.answered += 1;
            sample = next;
        }
        Ok((stats, sample))
    }

    /// What is wrong with `next` as the sample after `prev` (lockstep: also whether a
    /// second one follows without a command, which then becomes `next`).
    fn step_problem(
        &mut self,
        prev: &StateSample,
        next: &mut StateSample,
        trial: u32,
    ) -> Result<Option<String>> {
        let ticks = next.seq.saturating_sub(prev.seq);
        let dt = next.plant_time - prev.plant_time;
        let mut problem = None;
        if ticks != 1 && self.mode == Mode::Lockstep {
            problem = Some(format!(
                "after seq {} came seq {} ({} ticks on)",
                prev.seq, next.seq, ticks
            ));
        } else if (dt - ticks as f64 * self.dt).abs() > TIME_TOL * ticks as f64 {
            problem = Some(format!(
                "seq {} is {dt} s of plant time after seq {}, not {} s",
                next.seq,
                prev.seq,
                ticks as f64 * self.dt
            ));
        }
        // Realtime: samples this check did not see in time (the newest overwrote them) are
        // its own lateness, not the plant's; counted, not failed.
        self.missed += ticks.saturating_sub(1);
        if self.mode == Mode::Lockstep
            && let Some(extra) = self.next_sample(trial, Some(next.seq), EXTRA_WAIT)?
        {
            problem.get_or_insert(format!(
                "after seq {} (answering the command for seq {}) came seq {} without a command",
                next.seq, prev.seq, extra.seq
            ));
            *next = extra;
        }
        Ok(problem)
    }

    /// Checks `next`'s applied torques against the commands `sent` (the newest last). In
    /// realtime a command that came late is applied late or not at all (the plant holds the
    /// last torque, `FLAG_LATE`, and brakes after `loop.hold_ticks`, `FLAG_STOPPING`): a late
    /// sample may echo an older command or hold `prev`'s torque, and a braking one is not
    /// checked.
    fn echo(
        &self,
        stats: &mut StepStats,
        prev: &StateSample,
        next: &StateSample,
        sent: &[Vec<f64>],
        saturating: bool,
    ) {
        let realtime_late = self.mode == Mode::Realtime && next.has(FLAG_LATE);
        if self.mode == Mode::Realtime && next.has(FLAG_STOPPING) {
            stats.braked += 1;
            return;
        }
        let Ok(applied) = next.applied_torques() else {
            stats.echo_breaks += 1;
            stats
                .first_echo_break
                .get_or_insert(format!("seq {}: malformed tau_applied", next.seq));
            return;
        };
        stats.echoed += 1;
        let close = |a: &[f64], b: &[f64]| {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(x, y)| (x - y).abs() <= 1e-9 * y.abs().max(1.0))
        };
        if saturating && !realtime_late {
            stats.saturated = applied.first().map(|a| (*a, self.hi[0]));
        }
        let window = if realtime_late {
            self.delay + 2 + self.exp.cfg.bridge.max_late_ticks as usize
        } else {
            self.delay + 1
        };
        let held = realtime_late && prev.applied_torques().is_ok_and(|p| close(applied, p));
        if !held && !sent.iter().rev().take(window).any(|c| close(applied, c)) {
            stats.echo_breaks += 1;
            stats.first_echo_break.get_or_insert(format!(
                "seq {} (flags {:#x}): tau_applied {:?} for the command {:?}",
                next.seq,
                next.flags,
                applied,
                sent.last().map(Vec::as_slice).unwrap_or_default(),
            ));
        }
    }

    /// The stepping and echo rules from trial 1's stats.
    fn step_rules(&self, stats: &StepStats, v: &mut Verdicts) -> bool {
        let rule = step_rule(self.mode);
        let ms = 1e3 * self.dt;
        let ok = match self.mode {
            Mode::Lockstep => v.add(
                rule,
                stats.breaks == 0 && stats.answered > 0,
                match &stats.first_break {
                    None => format!(
                        "{} commands, each answered by one new sample (seq + 1, plant time + \
                         {ms} ms)",
                        stats.answered
                    ),
                    Some(first) => {
                        format!("{} of {} commands: {first}", stats.breaks, stats.answered)
                    }
                },
                format!(
                    "each command answered by exactly one new sample: seq = its state_seq + 1, \
                     plant_time {ms} ms later"
                ),
            ),
            Mode::Realtime => {
                let mut iv = stats.intervals.clone();
                iv.sort_by(f64::total_cmp);
                let median = iv.get(iv.len() / 2).copied().unwrap_or(f64::NAN);
                let on_rate = (median - self.dt).abs() <= 0.1 * self.dt;
                v.add(
                    rule,
                    stats.breaks == 0 && on_rate && stats.answered > 0,
                    format!(
                        "{} samples, median interval {:.3} ms ({} samples missed and {} braked \
                         because this check answered late: not the plant's){}",
                        stats.answered,
                        1e3 * median,
                        self.missed,
                        stats.braked,
                        stats
                            .first_break
                            .as_ref()
                            .map(|f| format!("; {} breaks, the first: {f}", stats.breaks))
                            .unwrap_or_default()
                    ),
                    format!(
                        "a sample every {ms} ms (median within 10 %), its plant_time {ms} ms per \
                         seq later than the last"
                    ),
                )
            }
        };
        let sat = stats
            .saturated
            .is_none_or(|(a, hi)| (a - hi).abs() <= 1e-9 * hi.abs());
        let echo = v.add(
            "echo",
            stats.echo_breaks == 0 && stats.echoed > 0 && sat,
            format!(
                "{} of {} samples' tau_applied as commanded{}{}",
                stats.echoed - stats.echo_breaks.min(stats.echoed),
                stats.echoed,
                stats
                    .saturated
                    .map(|(a, hi)| format!(
                        "; the command of {:.1} N m on joint 1 applied as {a:.1} N m",
                        1.5 * hi
                    ))
                    .unwrap_or_default(),
                stats
                    .first_echo_break
                    .as_ref()
                    .map(|f| format!("; the first wrong: {f}"))
                    .unwrap_or_default()
            ),
            format!(
                "tau_applied = the command clamped to the plant model's limits (joint 1: +-{:.1} \
                 N m){}",
                self.hi[0],
                if self.delay > 0 {
                    format!(", up to {} ticks late", self.delay)
                } else {
                    String::new()
                }
            ),
        );
        ok && echo
    }

    /// The stop rule: `last` is the newest sample of the moving trial (not answered).
    fn stop_rule(&mut self, trial: u32, last: &StateSample, v: &mut Verdicts) -> Result<bool> {
        let (_, rest_tol) = self.tolerances();
        let moving = speed(last);
        let start = Instant::now();
        let answer = self.request(TrialKind::Stop, trial)?;
        let took = start.elapsed().as_secs_f64();
        let newest = self.next_sample(trial, Some(last.seq), Duration::ZERO)?;
        let expected = format!(
            "the stop answered once the robot is at rest (the newest sample then below \
             {rest_tol:.1e} rad/s), accepted"
        );
        Ok(match answer {
            Err(e) => v.add("stop", false, format!("no answer: {e}"), expected),
            Ok(r) if !r.is_accepted() => v.add("stop", false, self.refusal(&r), expected),
            Ok(_) => {
                let end = newest.unwrap_or(*last);
                let at_rest = speed(&end);
                v.add(
                    "stop",
                    at_rest <= rest_tol,
                    format!(
                        "the robot at {moving:.3} rad/s when stopped; answered after \
                         {:.1} ms, the newest sample then (seq {}{}) at {at_rest:.2e} rad/s",
                        1e3 * took,
                        end.seq,
                        if newest.is_none() {
                            ", no sample since the stop request"
                        } else {
                            ""
                        }
                    ),
                    expected,
                )
            }
        })
    }

    /// The hold-brake rule, on trial 2.
    fn hold_brake(&mut self, v: &mut Verdicts) -> Result<bool> {
        let rule = "hold-brake";
        // Realtime: judged on a trial whose last command the plant applied fresh, with no
        // braking before it (a check that answered late makes the plant hold and brake on its
        // own); up to this many trials are tried on a busy host.
        let tries = if self.mode == Mode::Realtime { 4 } else { 1 };
        for k in 0..tries {
            let trial = 2 + k;
            let mut core = self.new_core(trial)?;
            let before = self.drain()?;
            let Some(tick0) = self.reset_and_start(trial, before, None)? else {
                return Ok(v.add(
                    rule,
                    false,
                    format!("trial {trial} could not be reset and started (see above)"),
                    "a further trial after the stop".to_string(),
                ));
            };
            let (stats, last) = self.drive(&mut core, trial, tick0, HOLD_DRIVE_TICKS, false)?;
            let pass = match self.mode {
                Mode::Lockstep => Some(self.hold_brake_lockstep(&last, v)?),
                Mode::Realtime => {
                    let clean = stats.braked == 0
                        && !last.has(FLAG_LATE)
                        && stats.seen.iter().all(|s| !s.has(FLAG_STOPPING));
                    if clean {
                        Some(self.hold_brake_realtime(&last, v)?)
                    } else {
                        None
                    }
                }
            };
            // The trial's end: the robot is brought to rest, the plant holds it.
            let _ = self.request(TrialKind::Stop, trial)?;
            if let Some(pass) = pass {
                return Ok(pass);
            }
            outln!(
                "check-plant: trial {trial}: this check's commands came late (the plant held \
                 and braked on its own); trying again"
            );
        }
        v.skip(
            rule,
            &format!(
                "this check's own commands came late in {tries} trials: the host is too busy to \
                 judge the plant's hold (run it again, or with loop.rt_priority)"
            ),
        );
        // Not judged is not passed.
        self.unjudged = true;
        Ok(false)
    }

    /// Realtime: the samples after `last`, whose command (the last one sent) the plant
    /// applied fresh on `last`'s tick, tick by tick (a sample this check missed is left out:
    /// braking first seen a tick after the one it should start on passes when that one was
    /// not seen).
    fn hold_brake_realtime(&mut self, last: &StateSample, v: &mut Verdicts) -> Result<bool> {
        let (_, rest_tol) = self.tolerances();
        let hold = self.exp.cfg.loop_.hold_ticks;
        let watchdog = self.exp.cfg.loop_.watchdog_ticks;
        let start = Instant::now();
        let mut after = Vec::new();
        let mut newest = last.seq;
        while let Some(s) = self.next_sample(last.trial, Some(newest), self.timeout)? {
            after.push(s);
            newest = s.seq;
            if (s.has(FLAG_WATCHDOG) && speed(&s) <= rest_tol) || start.elapsed() > REST_WAIT {
                break;
            }
        }
        let took = start.elapsed().as_secs_f64();
        let expected = format!(
            "the {hold} ticks after the last command's hold its torque flagged late \
             (loop.hold_ticks = {hold}), braking (FLAG_STOPPING) from tick {} after it, the \
             watchdog (FLAG_WATCHDOG) by tick {} (loop.watchdog_ticks = {watchdog}), then at \
             rest (below {rest_tol:.1e} rad/s)",
            hold + 1,
            watchdog + 1
        );
        let held = last.applied_torques().ok();
        let at = |s: &StateSample| s.seq - last.seq;
        let hold_breaks: Vec<u64> = after
            .iter()
            .filter(|s| at(s) <= hold)
            .filter(|s| {
                s.applied_torques().ok() != held || s.has(FLAG_STOPPING) || !s.has(FLAG_LATE)
            })
            .map(at)
            .collect();
        let seen: Vec<u64> = after.iter().map(at).collect();
        let first = |flag: u32| after.iter().find(|s| s.has(flag)).map(at);
        let (first_brake, first_watchdog) = (first(FLAG_STOPPING), first(FLAG_WATCHDOG));
        let brake_ok = first_brake == Some(hold + 1)
            || (first_brake == Some(hold + 2) && !seen.contains(&(hold + 1)));
        let watchdog_ok = first_watchdog.is_some_and(|w| w <= watchdog + 1);
        let at_rest = after.last().map_or(f64::INFINITY, speed);
        let tick = |t: Option<u64>| t.map_or_else(|| "never".to_string(), |t| format!("tick {t}"));
        Ok(v.add(
            "hold-brake",
            hold_breaks.is_empty() && brake_ok && watchdog_ok && at_rest <= rest_tol,
            format!(
                "after the last command (applied on seq {}): {}, braking from {}, the watchdog \
                 from {}, then {at_rest:.2e} rad/s after {took:.2} s",
                last.seq,
                if hold_breaks.is_empty() {
                    format!("ticks 1..={hold} held its torque flagged late")
                } else {
                    format!("ticks {hold_breaks:?} did not hold its torque flagged late")
                },
                tick(first_brake),
                tick(first_watchdog),
            ),
            expected,
        ))
    }

    /// Lockstep: nothing until the peer timeout, then the watchdog's braking to rest.
    fn hold_brake_lockstep(&mut self, last: &StateSample, v: &mut Verdicts) -> Result<bool> {
        let (_, rest_tol) = self.tolerances();
        let peer = self.timeout;
        let start = Instant::now();
        let first = self.next_sample(last.trial, Some(last.seq), peer * 3)?;
        let quiet = start.elapsed();
        let mut end = first;
        while let Some(e) = end
            && let Some(s) =
                self.next_sample(last.trial, Some(e.seq), Duration::from_millis(300))?
        {
            end = Some(s);
        }
        let expected = format!(
            "no sample without a command until ipc.peer_timeout_s = {:.1} s, then the \
             watchdog's braking (FLAG_WATCHDOG) to rest (below {rest_tol:.1e} rad/s)",
            peer.as_secs_f64()
        );
        let (Some(first), Some(end)) = (first, end) else {
            return Ok(v.add(
                "hold-brake",
                false,
                format!(
                    "no sample in {:.1} s after the last command",
                    quiet.as_secs_f64()
                ),
                expected,
            ));
        };
        let pass =
            quiet >= peer.mul_f64(0.8) && first.has(FLAG_WATCHDOG) && speed(&end) <= rest_tol;
        Ok(v.add(
            "hold-brake",
            pass,
            format!(
                "no sample for {:.2} s, then seq {}{}, the last (seq {}) at {:.2e} rad/s",
                quiet.as_secs_f64(),
                first.seq,
                if first.has(FLAG_WATCHDOG) {
                    " flagged watchdog"
                } else {
                    " not flagged watchdog"
                },
                end.seq,
                speed(&end)
            ),
            expected,
        ))
    }

    /// The wake-up rule from the counts of the whole check.
    fn wake_rule(&mut self, v: &mut Verdicts) {
        self.count_wakes();
        let w = self.wakes;
        let ok = |events: u64, n: u64| n > 0 && 2 * events >= n;
        v.add(
            "wake-ups",
            ok(w.samples, self.samples) && ok(w.responses, self.responses),
            format!(
                "{} sample wake-ups for {} samples, {} response wake-ups for {} responses \
                 (notifications of one kind coalesce until the check looks)",
                w.samples, self.samples, w.responses, self.responses
            ),
            "wake/controller notified after each sample (event 1) and each response (event 2), \
             at least one per two; without them the loop still works, slowly: the controller \
             looks every 1 ms (lockstep at most about 1000 ticks/s, realtime samples met up to \
             1 ms late)"
                .to_string(),
        );
    }

    /// The shutdown rule: acknowledged, and the plant's trial server gone.
    fn shutdown_rule(&mut self, node: &IpcNode, instance: &str, v: &mut Verdicts) -> Result<()> {
        let grace = Duration::from_secs_f64(self.exp.cfg.ipc.shutdown_timeout_s);
        let expected = format!(
            "REQ_SHUTDOWN acknowledged, then the plant leaves the instance (no server on \
             {instance}/tol/trial) within ipc.shutdown_timeout_s = {:.1} s",
            grace.as_secs_f64()
        );
        match self.request(TrialKind::Shutdown, 0)? {
            Err(e) => {
                v.add("shutdown", false, format!("no answer: {e}"), expected);
            }
            Ok(r) if !r.is_accepted() => {
                v.add("shutdown", false, self.refusal(&r), expected);
            }
            Ok(_) => {
                let service = ipc::trial_service(node, instance)?;
                let start = Instant::now();
                while ipc::trial_served(&service) && start.elapsed() < grace {
                    std::thread::sleep(Duration::from_millis(5));
                }
                let gone = !ipc::trial_served(&service);
                v.add(
                    "shutdown",
                    gone,
                    if gone {
                        format!(
                            "acknowledged; the plant left after {:.0} ms",
                            1e3 * start.elapsed().as_secs_f64()
                        )
                    } else {
                        format!(
                            "acknowledged, but still serving after {:.1} s",
                            grace.as_secs_f64()
                        )
                    },
                    expected,
                );
            }
        }
        Ok(())
    }
}

/// What is wrong with a trial's tick 0 (its plant time, its `seq` against the plant's last
/// before the start, its joint and actuator counts, its values), and the sample in words.
fn tick0_problems(
    s: &StateSample,
    last_before: Option<u64>,
    j: usize,
    m: usize,
) -> (Vec<String>, String) {
    let mut problems = Vec::new();
    if s.plant_time != 0.0 {
        problems.push(format!("plant_time {} s", s.plant_time));
    }
    if let Some(b) = last_before
        && s.seq < b
    {
        problems.push(format!("seq {} below the plant's last {b}", s.seq));
    }
    if s.joint_count as usize != j || s.actuator_count as usize != m {
        problems.push(format!(
            "{} joints and {} actuators",
            s.joint_count, s.actuator_count
        ));
    }
    if let Err(e) = s.validate() {
        problems.push(format!("a malformed sample: {e}"));
    }
    let seen = format!(
        "tick 0: seq {}, plant_time {} s, {} joints, {} actuators{}",
        s.seq,
        s.plant_time,
        s.joint_count,
        s.actuator_count,
        if problems.is_empty() {
            String::new()
        } else {
            format!(" (wrong: {})", problems.join("; "))
        }
    );
    (problems, seen)
}
