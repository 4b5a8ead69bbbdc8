//! The plant process: config, ports, and the two loops around [`PlantCore`].
//!
//! # Lockstep
//! One tick per command, as fast as the two processes go. After publishing sample `k` the
//! plant waits ([`ipc.plant_wake`](common::config::IpcConfig::plant_wake)) for the command
//! answering it (`state_seq == k`, same trial; others are stale and dropped), applies it,
//! integrates one tick and publishes the diagnostics, then the sample, of tick `k + 1`
//! (diagnostics first, so that a controller that drains them after each sample has this
//! tick's). No wall clock runs, so the watchdog is [`ipc.peer_timeout_s`](common::config::IpcConfig::peer_timeout_s)
//! without a command: then the plant brakes to rest (as fast as it can compute) and holds.
//!
//! # Realtime
//! The plant owns the wall clock: tick `k` is due at `t_start + k / rate_hz` (absolute
//! deadlines: no drift). Between two deadlines it looks at the command subscriber and the
//! trial service continuously: busy but yielding the core for the first 30 % of the period
//! (when the answer normally arrives: its arrival is timed to the microsecond), then sleeping
//! in slices of at most 100 us (`nanosleep`: an iceoryx2 event wait with a timeout oversleeps
//! by milliseconds on this machine), and spinning for the last `loop.spin_us`. At the
//! deadline it ticks with the newest command of the trial: fresh if it answers the last
//! sample, otherwise the tick is counted late and the older command (or the last torque) is
//! held; it is never waited for. A deadline that has already passed by more than a period
//! (the process was descheduled) is skipped and counted as an overrun instead of ticking
//! twice in a row.
//!
//! # Measured (into the report)
//! - tick-to-command latency: from publishing sample `k` to the arrival of the first command
//!   answering it (both modes; in realtime a late one is still measured);
//! - tick period: between the publications of consecutive samples of a trial (realtime);
//! - heap allocations on the loop thread per tick, ours apart from iceoryx2's
//!   ([`AllocMeter`]): every iceoryx2 call is wrapped, the rest is ours.
//!
//! # Ending
//! `REQ_SHUTDOWN` (acknowledged first), SIGINT or SIGTERM (iceoryx2's handler turns them into
//! a flag that the loops poll). The report is written (`--report PATH`, JSON) and one summary
//! line printed either way.

use crate::alloc_count::{AllocMeter, AllocReport};
use crate::core::{Counters, Effect, PlantCore};
use crate::rt::{RtStatus, configure_thread};
use crate::stats::{Histogram, Percentiles};
use anyhow::{Context, Result, bail};
use clap::Parser;
use common::config::{Config, Mode, parse_instance};
use common::ipc::{self, CommandWait, IpcError, IpcNode, PlantPorts, WakeMode};
use common::messages::TorqueCommand;
use serde::{Deserialize, Serialize};
use std::ffi::OsString;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How long an idle plant (no trial running) blocks at most per wait.
const IDLE_WAIT: Duration = Duration::from_millis(10);
/// Longest single wait while running in lockstep (bounds how late a signal is noticed).
const LOCKSTEP_SLICE: Duration = Duration::from_millis(50);
/// Loop iterations between two checks for SIGINT / SIGTERM while running.
const SIGNAL_POLL_TICKS: u32 = 200;
/// Most ticks of a lockstep safe stop (10 s of plant time at 1 kHz).
const MAX_BRAKE_TICKS: u32 = 10_000;
/// Realtime: longest single sleep between two looks at the command subscriber and the trial
/// service (a command arriving while the plant sleeps is timestamped this late at most).
const SLEEP_SLICE: Duration = Duration::from_micros(100);
/// Realtime: after publishing a sample the plant watches (busy, yielding the core to anyone
/// runnable) for the answer for this fraction of a period, so that its arrival is timed to
/// the microsecond; later answers are timed to [`SLEEP_SLICE`].
const WATCH_FRACTION: f64 = 0.3;
/// Publication times kept for the latency of late commands.
const PUB_RING: usize = 16;

/// `plant`: the simulated robot, driven over iceoryx2.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "plant",
    about = "The plant process: simulates the robot of a scenario under the torques it receives over iceoryx2",
    long_about = None
)]
pub struct PlantArgs {
    /// Experiment configuration (default: ./launch.toml if present, else the built-in copy).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Scenario name from the configuration (default: its `default_scenario`).
    #[arg(long)]
    pub scenario: Option<String>,
    /// Loop mode (default: the config's loop.mode).
    #[arg(long, value_parser = Mode::parse)]
    pub mode: Option<Mode>,
    /// Prefix of the iceoryx2 service names (default: the config's ipc.instance).
    #[arg(long, value_parser = parse_instance)]
    pub instance: Option<String>,
    /// Write the plant's report (counters, timing, allocations) to this JSON file on exit.
    #[arg(long)]
    pub report: Option<PathBuf>,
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
    pub counters: Counters,
    /// Realtime: deadlines skipped because the loop was more than a period behind.
    pub overruns: u64,
    /// Realtime: period between consecutive samples of a trial, us.
    pub tick_period_us: Option<Percentiles>,
    /// From publishing a sample to the first command answering it, us.
    pub tick_to_command_us: Percentiles,
    /// Heap allocations of the loop thread per tick.
    pub allocations: AllocReport,
    /// Real-time setup of the loop thread.
    pub rt: RtStatus,
    /// How the plant ended: `shutdown` (REQ_SHUTDOWN) or `signal`.
    pub end: String,
}

/// Entry point of the `plant` binary and of `launch plant`: `args` as from
/// `std::env::args_os()` (the first is the program name).
pub fn main_with(args: impl IntoIterator<Item = OsString>) -> std::process::ExitCode {
    role_main(args, "plant", |a: &PlantArgs| {
        run(a).map(|report| report.end == "shutdown")
    })
}

/// The `main` of a process role (plant, controller): parses `args` (help and version exit
/// 0, bad arguments 1 with clap's message), runs `run` and maps its result to the exit
/// status: 0 for a clean end (`Ok(true)`), 130 for an interrupted one (`Ok(false)`), 1 for an
/// error (printed as `NAME: error: ...` with its causes).
pub fn role_main<A: Parser>(
    args: impl IntoIterator<Item = OsString>,
    name: &str,
    run: impl FnOnce(&A) -> Result<bool>,
) -> std::process::ExitCode {
    let args = match A::try_parse_from(args) {
        Ok(args) => args,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                std::process::ExitCode::FAILURE
            } else {
                std::process::ExitCode::SUCCESS
            };
        }
    };
    match run(&args) {
        Ok(true) => std::process::ExitCode::SUCCESS,
        Ok(false) => std::process::ExitCode::from(130),
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Runs the plant until `REQ_SHUTDOWN` or a signal; returns (and writes) its report.
pub fn run(args: &PlantArgs) -> Result<PlantReport> {
    let cfg =
        Config::load_or_builtin(args.config.as_deref()).context("loading the configuration")?;
    let scenario = args
        .scenario
        .clone()
        .unwrap_or_else(|| cfg.default_scenario.clone());
    cfg.scenario(&scenario)?;
    let mode = args.mode.unwrap_or(cfg.loop_.mode);
    let instance = args
        .instance
        .clone()
        .unwrap_or_else(|| cfg.ipc.instance.clone());
    let (sim, path) = cfg
        .plant_sim(&scenario)
        .with_context(|| format!("the plant of scenario `{scenario}`"))?;
    let core = PlantCore::new(sim, path, cfg.loop_.watchdog_ticks)
        .with_context(|| format!("the start of scenario `{scenario}`'s path"))?;
    let node = ipc::make_node(&format!("tol-plant-{}", std::process::id()))?;
    let ports = PlantPorts::open(&node, &instance).with_context(|| {
        format!(
            "opening the plant's ports on instance `{instance}` (is another plant running on it?)"
        )
    })?;
    // Installs iceoryx2's SIGINT/SIGTERM handler: from here on the loops poll it.
    if ipc::termination_requested(&node) {
        bail!("interrupted while starting");
    }
    let rt = configure_thread(cfg.loop_.rt_priority);
    for w in &rt.warnings {
        eprintln!("plant: warning: {w}");
    }
    println!(
        "plant: scenario {scenario}, {} at {} Hz ({} substeps), instance {instance}, pid {}",
        mode.name(),
        cfg.loop_.rate_hz,
        cfg.loop_.substeps,
        std::process::id()
    );
    let period = Duration::from_secs_f64(1.0 / cfg.loop_.rate_hz);
    let mut lp = Loop {
        core,
        ports: &ports,
        node: &node,
        wake: cfg.ipc.plant_wake,
        period,
        spin: Duration::from_secs_f64(cfg.loop_.spin_us * 1e-6),
        watch: period.mul_f64(WATCH_FRACTION),
        peer_timeout: Duration::from_secs_f64(cfg.ipc.peer_timeout_s),
        latency: Histogram::new(),
        periods: Histogram::new(),
        meter: AllocMeter::new(),
        overruns: 0,
        pub_ring: [((u32::MAX, u64::MAX), None); PUB_RING],
        answered: None,
        last_publish: None,
        prev_tick_publish: None,
        epoch: 0,
        shutdown: false,
        interrupted: false,
        realtime: mode == Mode::Realtime,
    };
    match mode {
        Mode::Lockstep => lp.run_lockstep(),
        Mode::Realtime => lp.run_realtime(),
    }
    .context("plant loop")?;
    let report = PlantReport {
        pid: std::process::id(),
        scenario,
        mode,
        rate_hz: cfg.loop_.rate_hz,
        instance,
        counters: lp.core.counters(),
        overruns: lp.overruns,
        tick_period_us: (mode == Mode::Realtime).then(|| lp.periods.percentiles()),
        tick_to_command_us: lp.latency.percentiles(),
        allocations: lp.meter.report(),
        rt,
        end: if lp.shutdown { "shutdown" } else { "signal" }.to_string(),
    };
    print_summary(&report);
    if let Some(path) = &args.report {
        write_json(path, &report)?;
    }
    Ok(report)
}

fn print_summary(r: &PlantReport) {
    let c = &r.counters;
    let mut line = format!(
        "plant: {} ticks in {} trials, late commands {}, refused {}, watchdog trips {}, faults {}",
        c.ticks, c.trials_started, c.late_commands, c.refused_commands, c.watchdog_trips, c.faults
    );
    if let Some(p) = &r.tick_period_us {
        line += &format!(
            "; tick period p50 {:.1} / p99 {:.1} / max {:.1} us, overruns {}",
            p.p50, p.p99, p.max, r.overruns
        );
    }
    let l = &r.tick_to_command_us;
    line += &format!(
        "; tick->command p50 {:.1} / p99 {:.1} / max {:.1} us",
        l.p50, l.p99, l.max
    );
    let a = &r.allocations;
    if a.measured {
        line += &format!(
            "; heap allocations over {} ticks: ours {}, iceoryx2 send {} ({} sends), other iceoryx2 {}",
            a.ticks, a.ours, a.ipc_send, a.sends, a.ipc_other
        );
    }
    println!("{line}");
}

/// Writes `value` as pretty JSON to `path` (through a temporary file and a rename, so a
/// reader never sees half a file).
pub fn write_json<T: Serialize>(path: &std::path::Path, value: &T) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let text = serde_json::to_string_pretty(value)?;
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text + "\n").with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    Ok(())
}

/// The loop state (one per process; lives on the thread that opened the ports).
struct Loop<'a> {
    core: PlantCore,
    ports: &'a PlantPorts,
    node: &'a IpcNode,
    wake: WakeMode,
    period: Duration,
    spin: Duration,
    watch: Duration,
    peer_timeout: Duration,
    latency: Histogram,
    periods: Histogram,
    meter: AllocMeter,
    overruns: u64,
    /// `((trial, seq), publication time)` of the last samples, for the latency of late
    /// commands. (A trial's first sample has the seq of the previous trial's last one: the
    /// reset does not tick.)
    pub_ring: [((u32, u64), Option<Instant>); PUB_RING],
    /// Latest `(trial, seq)` whose answer has been timed.
    answered: Option<(u32, u64)>,
    last_publish: Option<Instant>,
    prev_tick_publish: Option<Instant>,
    /// Incremented at every trial start (the realtime loop re-anchors its deadlines).
    epoch: u64,
    shutdown: bool,
    interrupted: bool,
    realtime: bool,
}

impl Loop<'_> {
    /// Serves the waiting trial requests; a start publishes tick 0.
    fn serve(&mut self) -> Result<(), IpcError> {
        let mut effect = Effect::None;
        let ports = self.ports;
        let core = &mut self.core;
        self.meter.ipc(|| {
            ports.serve_trial_requests(|request| {
                let (response, e) = core.handle(request);
                match (effect, e) {
                    (_, Effect::Shutdown) => effect = Effect::Shutdown,
                    (Effect::None, Effect::Started) => effect = Effect::Started,
                    _ => {}
                }
                response
            })
        })?;
        if !self.core.running() {
            self.meter.discard();
        }
        match effect {
            Effect::Shutdown => self.shutdown = true,
            Effect::Started => {
                self.epoch += 1;
                self.prev_tick_publish = None;
                self.publish()?;
            }
            Effect::None => {}
        }
        Ok(())
    }

    /// Publishes the core's diagnostics, then its sample; closes the tick's allocation
    /// window and opens the next.
    fn publish(&mut self) -> Result<(), IpcError> {
        let ports = self.ports;
        let diag = *self.core.diagnostics();
        let sample = *self.core.sample();
        self.meter.send(|| ports.publish_diagnostics(&diag))?;
        self.meter.send(|| ports.publish_state(&sample))?;
        let now = Instant::now();
        if let Some(prev) = self.prev_tick_publish.filter(|_| self.realtime) {
            self.periods.record(now - prev);
        }
        self.prev_tick_publish = Some(now);
        self.last_publish = Some(now);
        let slot = (sample.seq as usize) % PUB_RING;
        self.pub_ring[slot] = ((sample.trial, sample.seq), Some(now));
        self.meter.end();
        if self.core.running() {
            self.meter.begin();
        }
        Ok(())
    }

    /// Times the first command answering each sample.
    fn time_answer(&mut self, command: &TorqueCommand, arrived: Instant) {
        let key = (command.trial, command.state_seq);
        if self.answered.is_some_and(|done| key <= done) {
            return;
        }
        let slot = (command.state_seq as usize) % PUB_RING;
        if let (k, Some(published)) = self.pub_ring[slot]
            && k == key
        {
            self.latency
                .record(arrived.saturating_duration_since(published));
            self.answered = Some(key);
        }
    }

    /// Waits for a command; `None` when a signal interrupted the wait.
    fn wait(&mut self, mode: WakeMode, timeout: Duration) -> Result<Option<CommandWait>> {
        let ports = self.ports;
        match self.meter.ipc(|| ports.wait_command(mode, timeout)) {
            Ok(w) => Ok(Some(w)),
            Err(IpcError::Interrupted { .. }) => {
                self.interrupted = true;
                Ok(None)
            }
            Err(e) => Err(e.into()),
        }
    }

    fn poll_signal(&mut self) -> bool {
        let node = self.node;
        if self.meter.ipc(|| ipc::termination_requested(node)) {
            self.interrupted = true;
        }
        self.interrupted
    }

    fn run_lockstep(&mut self) -> Result<()> {
        let mut polls = 0u32;
        while !self.shutdown && !self.interrupted {
            self.serve()?;
            if self.shutdown {
                break;
            }
            polls = polls.wrapping_add(1);
            if (!self.core.running() || polls.is_multiple_of(SIGNAL_POLL_TICKS))
                && self.poll_signal()
            {
                break;
            }
            if !self.core.running() {
                // Idle: commands are stale; trial requests end the wait early.
                self.wait(self.wake, IDLE_WAIT)?;
                continue;
            }
            let since = self.last_publish.map_or(Duration::ZERO, |t| t.elapsed());
            if since >= self.peer_timeout {
                self.lockstep_safe_stop()?;
                continue;
            }
            let timeout = (self.peer_timeout - since).min(LOCKSTEP_SLICE);
            if let Some(CommandWait::Command(c)) = self.wait(self.wake, timeout)? {
                let arrived = Instant::now();
                if c.trial != self.core.trial() || c.state_seq != self.core.sample().seq {
                    continue; // stale: answers another sample
                }
                self.time_answer(&c, arrived);
                self.core.tick(Some(&c), true);
                self.publish()?;
            }
        }
        Ok(())
    }

    /// Lockstep watchdog: brake to rest as fast as we can compute, publishing every tick,
    /// then hold (not ticking) until the next reset.
    fn lockstep_safe_stop(&mut self) -> Result<()> {
        self.core.trip_watchdog();
        for _ in 0..MAX_BRAKE_TICKS {
            if !self.core.running() {
                break;
            }
            self.core.tick(None, false);
            self.publish()?;
            if self.core.at_rest() {
                break;
            }
        }
        self.core.hold();
        self.meter.discard();
        Ok(())
    }

    fn run_realtime(&mut self) -> Result<()> {
        let mut deadline = Instant::now();
        let mut epoch = self.epoch;
        let mut stash: Option<(TorqueCommand, bool)> = None;
        let mut polls = 0u32;
        'outer: while !self.shutdown && !self.interrupted {
            if !self.core.running() {
                self.serve()?;
                if self.shutdown || self.poll_signal() {
                    break;
                }
                if !self.core.running() {
                    self.wait(WakeMode::Event, IDLE_WAIT)?;
                }
                continue;
            }
            if epoch != self.epoch {
                // A trial started: tick 1 is due a period after tick 0 went out.
                epoch = self.epoch;
                deadline = self.last_publish.unwrap_or_else(Instant::now) + self.period;
                stash = None;
            }
            // Until the deadline: watch for the answer (yielding), sleep in slices, spin.
            let ports = self.ports;
            let wake_at = deadline.checked_sub(self.spin).unwrap_or(deadline);
            let watch_until = self
                .last_publish
                .map_or(wake_at, |t| (t + self.watch).min(wake_at));
            loop {
                let now = Instant::now();
                if now >= deadline {
                    break;
                }
                if let Some(c) = self.meter.ipc(|| ports.try_receive_command())? {
                    self.stash(&mut stash, c, now);
                }
                if self.meter.ipc(|| ports.trial_request_pending())? {
                    self.serve()?;
                    if !self.core.running() || self.shutdown || epoch != self.epoch {
                        continue 'outer;
                    }
                }
                if now >= wake_at {
                    std::hint::spin_loop();
                } else if now < watch_until && !matches!(stash, Some((_, true))) {
                    std::thread::yield_now();
                } else {
                    std::thread::sleep(SLEEP_SLICE.min(wake_at - now));
                }
            }
            // The tick.
            let held = stash.take();
            self.core
                .tick(held.as_ref().map(|(c, _)| c), held.is_some_and(|(_, f)| f));
            self.publish()?;
            if !self.core.running() {
                // A fault ended the trial (the flagged sample went out).
                continue;
            }
            deadline += self.period;
            let now = Instant::now();
            if now > deadline {
                let behind = (now - deadline).as_nanos() / self.period.as_nanos().max(1);
                let skip = u32::try_from(behind).unwrap_or(u32::MAX);
                if skip > 0 {
                    self.overruns += u64::from(skip);
                    deadline += self.period * skip;
                }
            }
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(SIGNAL_POLL_TICKS) && self.poll_signal() {
                break;
            }
        }
        Ok(())
    }

    /// Keeps the newest command of the running trial for the coming tick (a fresh one, i.e.
    /// answering the last sample, is not displaced by an older one).
    fn stash(&mut self, slot: &mut Option<(TorqueCommand, bool)>, c: TorqueCommand, at: Instant) {
        if c.trial != self.core.trial() {
            return;
        }
        self.time_answer(&c, at);
        let fresh = c.state_seq == self.core.sample().seq;
        let keep_fresh = matches!(slot, Some((_, true))) && !fresh;
        if !keep_fresh {
            *slot = Some((c, fresh));
        }
    }
}
