//! The plant's two loops around [`PlantCore`]: lockstep and realtime, with their timing and
//! allocation measurements. Only this file touches the ports and the clock.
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
//! in slices of at most 100 us (`nanosleep`: an iceoryx2 event wait with a timeout can
//! oversleep by milliseconds), and spinning for the last `loop.spin_us`. The command
//! answering the last sample (fresh) is applied as soon as it arrives: the tick is computed
//! then, while the process is awake and its caches are warm, and its sample published at the
//! deadline (the torque is held over the whole period either way: zero-order hold, the same
//! states as ticking at the deadline). The first fresh command counts; a second answer to the
//! same sample is timed and dropped, and a trial request that arrives after the tick was
//! computed is served right after its sample went out (at most a period later). Without a
//! fresh command the plant ticks at the deadline with the newest command of the trial: the
//! tick is counted late and an older command is applied as the newest
//! if it answers a sample at most [`bridge.max_late_ticks`](common::config::BridgeConfig::max_late_ticks)
//! ticks old and no fresher one was applied since it came (across a network a command
//! arrives a tick late at times; the plant uses it rather than nothing, but never goes back
//! to it after a newer command), while an older one is dropped (counted in `stale_commands`) and the
//! last torque held, towards the watchdog. A command is never waited for. A deadline that has already passed by more than a period
//! (the process was descheduled) is skipped and counted as an overrun instead of ticking
//! twice in a row.
//!
//! # Measured (into the report)
//! - tick-to-command latency: from publishing sample `k` to the arrival of the first command
//!   answering it (both modes; in realtime a late one is still measured);
//! - tick period: between the publications of consecutive samples of a trial (realtime;
//!   the ticks of a safe stop apart);
//! - the tick's own time: [`PlantCore::tick`] (apply the command, integrate, measure; the
//!   publish excluded), both modes, safe stops apart (in realtime mostly computed when the
//!   fresh command arrives, so that the sample goes out at the deadline, not a tick's compute
//!   after it);
//! - heap allocations on the loop thread per tick, ours apart from iceoryx2's
//!   ([`AllocMeter`]): every iceoryx2 call is wrapped, the rest is ours.
//!

use crate::core::{Effect, PlantCore};
use anyhow::Result;
use common::config::{Config, Mode, WakeMode};
use common::errln;
use common::ipc::{self, CommandWait, IpcError, PlantPorts};
use common::messages::{ERR_STOP_FAILED, TorqueCommand, TrialRequest, TrialResponse};
use common::reports::{BrakeReport, LastSample, PlantCounters, StopCause, StopRecord};
use common::runtime::{AllocMeter, AllocReport, LatencyHistogram, Percentiles};
use std::time::{Duration, Instant};

/// How long an idle plant (no trial running) blocks at most per wait.
const IDLE_WAIT: Duration = Duration::from_millis(10);

/// Longest single wait while running in lockstep (bounds how late a signal is noticed).
const LOCKSTEP_SLICE: Duration = Duration::from_millis(50);

/// Loop iterations between two checks for SIGINT / SIGTERM while running (an atomic read:
/// a signal is seen within 5 ms, and the robot braked at once).
const SIGNAL_POLL_TICKS: u32 = 5;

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

/// The wall-clock marks of one realtime tick.
#[derive(Debug, Clone, Copy)]
struct TickWindow {
    /// When the tick is due (its sample goes out).
    deadline: Instant,
    /// From here to the deadline the loop spins.
    wake_at: Instant,
    /// Until here (after the last publication) the loop watches for the answer, yielding.
    watch_until: Instant,
}

/// The loop state (one per process; lives on the thread that opened the ports).
#[derive(Debug)]
pub struct PlantLoop<'a> {
    core: PlantCore,
    ports: &'a PlantPorts,
    wake: WakeMode,
    period: Duration,
    spin: Duration,
    watch: Duration,
    peer_timeout: Duration,
    /// Realtime: the oldest sample (in ticks before the last one) a command may answer and
    /// still be applied.
    max_late_ticks: u64,
    /// `loop.watchdog_ticks`, for its message.
    watchdog_ticks: u64,
    latency: LatencyHistogram,
    periods: LatencyHistogram,
    /// The ticks' own time (`PlantCore::tick`), safe stops apart.
    ticks: LatencyHistogram,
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
    /// Every safe stop of a moving robot so far.
    stops: Vec<StopRecord>,
}

/// What the loop measured, for the plant's report.
#[derive(Debug, Clone)]
pub struct LoopFigures {
    /// Counters of the core.
    pub counters: PlantCounters,
    /// Realtime deadlines skipped.
    pub overruns: u64,
    /// Realtime: the tick period (`None` in lockstep).
    pub tick_period_us: Option<Percentiles>,
    /// From a sample's publication to the first command answering it.
    pub tick_to_command_us: Percentiles,
    /// Its distribution, `[us, cumulative fraction]`.
    pub tick_to_command_cdf: Vec<[f64; 2]>,
    /// One tick of the simulation (`PlantCore::tick`: apply, integrate, measure), safe stops
    /// apart.
    pub tick_us: Percentiles,
    /// Realtime: the tick period's distribution.
    pub tick_period_cdf: Option<Vec<[f64; 2]>>,
    /// Allocations per tick.
    pub allocations: AllocReport,
    /// `REQ_SHUTDOWN` (true) or a signal (false) ended it.
    pub shutdown: bool,
    /// Stopped mid-trial: the safe stop on the way out.
    pub braked: Option<BrakeReport>,
    /// Every safe stop of a moving robot, in order.
    pub stops: Vec<StopRecord>,
    /// The last sample published.
    pub last_sample: Option<LastSample>,
}

impl<'a> PlantLoop<'a> {
    /// A loop around `core` on `ports`, with the timing of `cfg` and the wake mode of
    /// `ipc.plant_wake`. The process's node must have installed iceoryx2's signal handler
    /// (`ipc::termination_requested`): the loop polls its flag.
    pub fn new(core: PlantCore, ports: &'a PlantPorts, cfg: &Config) -> Self {
        let period = Duration::from_secs_f64(1.0 / cfg.loop_.rate_hz);
        Self {
            core,
            ports,
            wake: cfg.ipc.plant_wake,
            period,
            spin: Duration::from_secs_f64(cfg.loop_.spin_us * 1e-6),
            watch: period.mul_f64(WATCH_FRACTION),
            peer_timeout: Duration::from_secs_f64(cfg.ipc.peer_timeout_s),
            max_late_ticks: cfg.bridge.max_late_ticks,
            watchdog_ticks: cfg.loop_.watchdog_ticks,
            latency: LatencyHistogram::new(),
            periods: LatencyHistogram::new(),
            ticks: LatencyHistogram::new(),
            meter: AllocMeter::new(),
            overruns: 0,
            pub_ring: [((u32::MAX, u64::MAX), None); PUB_RING],
            answered: None,
            last_publish: None,
            prev_tick_publish: None,
            epoch: 0,
            shutdown: false,
            interrupted: false,
            realtime: false,
            stops: Vec::new(),
        }
    }

    /// Runs in `mode` until `REQ_SHUTDOWN` or a signal, and returns what it measured.
    pub fn run(mut self, mode: Mode) -> Result<LoopFigures> {
        self.realtime = mode == Mode::Realtime;
        match mode {
            Mode::Lockstep => self.run_lockstep(),
            Mode::Realtime => self.run_realtime(),
        }?;
        let braked = self.brake_before_exit()?;
        let last_sample = self.last_publish.map(|_| {
            let s = self.core.sample();
            LastSample {
                trial: s.trial,
                seq: s.seq,
                plant_time: s.plant_time,
                qd: s.velocities().map(<[f64]>::to_vec).unwrap_or_default(),
                flags: s.flags,
            }
        });
        Ok(LoopFigures {
            counters: self.core.counters(),
            overruns: self.overruns,
            tick_period_us: self.realtime.then(|| self.periods.percentiles()),
            tick_to_command_us: self.latency.percentiles(),
            tick_to_command_cdf: self.latency.cdf(),
            tick_us: self.ticks.percentiles(),
            tick_period_cdf: self.realtime.then(|| self.periods.cdf()),
            allocations: self.meter.report(),
            shutdown: self.shutdown,
            braked,
            stops: std::mem::take(&mut self.stops),
            last_sample,
        })
    }

    /// On the way out (shutdown or signal) in the middle of a trial: the safe stop, ticking
    /// (paced at the tick rate in realtime, as fast as it computes in lockstep) and publishing
    /// until the robot is at rest, so that a robot is never left moving. `None` when it was
    /// not moving.
    fn brake_before_exit(&mut self) -> Result<Option<BrakeReport>> {
        if !self.core.running() {
            return Ok(None);
        }
        if self.core.at_rest() && self.core.safe_stop().is_none() {
            self.core.hold();
            return Ok(None);
        }
        self.core.begin_stop(if self.shutdown {
            StopCause::Shutdown
        } else {
            StopCause::Signal
        });
        let stop = self.brake_to_rest()?;
        errln!(
            "plant: stopped in the middle of trial {}: braked {} in {} ticks ({:.3} s)",
            stop.trial,
            if stop.at_rest {
                "to rest"
            } else {
                "(not yet at rest)"
            },
            stop.ticks,
            stop.wall_s
        );
        Ok(Some(BrakeReport {
            ticks: stop.ticks,
            at_rest: stop.at_rest,
            seconds: stop.wall_s,
        }))
    }

    /// The safe stop latched in the core ([`PlantCore::begin_stop`]): ticks with the brake
    /// (paced at the tick rate in realtime, as fast as it computes in lockstep), publishing
    /// every sample, until the robot is at rest (or [`MAX_BRAKE_TICKS`], or a fault), then
    /// holds it there (not ticking) until the next reset. Trial requests wait meanwhile
    /// (at most a few hundred milliseconds in realtime). Recorded in the report's stops.
    fn brake_to_rest(&mut self) -> Result<StopRecord> {
        let cause = self.core.safe_stop().unwrap_or(StopCause::Watchdog);
        let from_speed = self.core.sample_speed();
        let start = Instant::now();
        let mut deadline = self.last_publish.unwrap_or(start);
        let mut ticks = 0u32;
        while ticks < MAX_BRAKE_TICKS && self.core.running() && !self.core.at_rest() {
            if self.realtime {
                deadline += self.period;
                let now = Instant::now();
                if deadline > now {
                    // As the loop's ticks: asleep, then spinning for the last stretch.
                    let wake = deadline.checked_sub(self.spin).unwrap_or(deadline);
                    if wake > now {
                        std::thread::sleep(wake - now);
                    }
                    while Instant::now() < deadline {
                        std::hint::spin_loop();
                    }
                } else {
                    // Behind (descheduled): no catching up in a burst.
                    deadline = now;
                }
            }
            self.core.tick(None, false);
            self.publish()?;
            ticks += 1;
        }
        let at_rest = self.core.at_rest() && !self.core.faulted();
        self.core.hold();
        self.meter.discard();
        let record = StopRecord {
            trial: self.core.trial(),
            cause,
            from_speed,
            ticks,
            seconds: f64::from(ticks) * self.core.dt(),
            wall_s: start.elapsed().as_secs_f64(),
            at_rest,
            final_speed: self.core.sample_speed(),
        };
        self.stops.push(record);
        Ok(record)
    }
}

impl PlantLoop<'_> {
    /// Serves the waiting trial requests; a start publishes tick 0, a stop of a moving
    /// robot brakes it to rest before it is acknowledged.
    fn serve(&mut self) -> Result<()> {
        let mut effect = Effect::None;
        let ports = self.ports;
        let mut served = 0;
        while let Some(pending) = self.meter.ipc(|| ports.receive_trial_request())? {
            let (mut response, e) = self.core.handle(pending.request());
            if let Some((trial, difference)) = self.core.take_mismatch() {
                errln!(
                    "plant: refused the reset of trial {trial}: the controller runs another \
                     experiment than this plant ({difference}); run both with the same \
                     launch.toml scenario"
                );
            }
            if e == Effect::Brake {
                response = self.brake_for_stop(pending.request())?;
            }
            self.meter.ipc(|| pending.answer(response))?;
            served += 1;
            match (effect, e) {
                (_, Effect::Shutdown) => effect = Effect::Shutdown,
                (Effect::None, Effect::Started) => effect = Effect::Started,
                _ => {}
            }
            if effect == Effect::Shutdown {
                break;
            }
        }
        if served > 0 {
            self.meter.ipc(|| ports.notify_trial_response())?;
        }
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
            Effect::None | Effect::Brake => {}
        }
        Ok(())
    }

    /// A stop request found the robot moving: brakes it to rest, and answers `request`
    /// accepted once at rest, refused with [`ERR_STOP_FAILED`] if it did not get there.
    fn brake_for_stop(&mut self, request: &TrialRequest) -> Result<TrialResponse> {
        let stop = self.brake_to_rest()?;
        let time = self.core.sample().plant_time;
        Ok(self.core.stamp(if stop.at_rest {
            TrialResponse::accept(request, time)
        } else {
            errln!(
                "plant: trial {}: the stop request found the robot moving at {:.3} rad/s; \
                 braked {} ticks without bringing it to rest{}",
                stop.trial,
                stop.from_speed,
                stop.ticks,
                if self.core.faulted() {
                    " (the simulation faulted)"
                } else {
                    ""
                }
            );
            TrialResponse::refuse(request, ERR_STOP_FAILED, time)
        }))
    }

    /// Publishes the core's diagnostics, then its sample; closes the tick's allocation
    /// window and opens the next.
    fn publish(&mut self) -> Result<(), IpcError> {
        let ports = self.ports;
        let diag = *self.core.diagnostics();
        let sample = *self.core.sample();
        self.meter.send(|| ports.publish_diagnostics(&diag))?;
        // Timed before the publish call: it also notifies the controller, whose answer can
        // arrive before the call returns.
        let now = Instant::now();
        self.meter.send(|| ports.publish_state(&sample))?;
        // The tick period of the loop's own ticks (a safe stop's are apart, as in `ticks`).
        if let Some(prev) = self
            .prev_tick_publish
            .filter(|_| self.realtime && self.core.safe_stop().is_none())
        {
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
        if let Some(cause) = self.core.take_fault() {
            // The fault path (not a tick): printing is fine here.
            errln!(
                "plant: trial {}: {cause}; holding until the next reset",
                sample.trial
            );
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
        if ipc::termination_flag() {
            self.interrupted = true;
        }
        self.interrupted
    }

    /// Runs the lockstep loop until `REQ_SHUTDOWN` or a signal.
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
                self.timed_tick(Some(&c), true);
                self.publish()?;
            }
        }
        Ok(())
    }

    /// Lockstep watchdog: brake to rest as fast as we can compute, publishing every tick,
    /// then hold (not ticking) until the next reset.
    fn lockstep_safe_stop(&mut self) -> Result<()> {
        self.core.trip_watchdog();
        errln!(
            "plant: watchdog: no command for {:.1} s in trial {}; braking to rest",
            self.peer_timeout.as_secs_f64(),
            self.core.trial()
        );
        self.report_stop()
    }

    /// Brakes to rest after the watchdog tripped, and says how it went (the fault path, not
    /// a tick's: printing is fine here).
    fn report_stop(&mut self) -> Result<()> {
        let stop = self.brake_to_rest()?;
        errln!(
            "plant: watchdog: {} in {} ticks ({:.3} s, from {:.3} rad/s); holding until the \
             next reset",
            if stop.at_rest {
                "braked to rest"
            } else {
                "braked (not yet at rest)"
            },
            stop.ticks,
            stop.seconds,
            stop.from_speed
        );
        Ok(())
    }

    /// Runs the realtime loop until `REQ_SHUTDOWN` or a signal.
    fn run_realtime(&mut self) -> Result<()> {
        let mut deadline = Instant::now();
        let mut epoch = self.epoch;
        // The newest late command of the trial (answering an older sample), for a tick
        // without a fresh one.
        let mut late: Option<TorqueCommand> = None;
        let mut polls = 0u32;
        while !self.shutdown && !self.interrupted {
            if !self.core.running() {
                if self.serve_idle()? {
                    break;
                }
                continue;
            }
            if epoch != self.epoch {
                // A trial started: tick 1 is due a period after tick 0 went out.
                epoch = self.epoch;
                deadline = self.last_publish.unwrap_or_else(Instant::now) + self.period;
                late = None;
            }
            let window = self.tick_window(deadline);
            let Some(staged) = self.await_deadline(window, &mut late, epoch)? else {
                continue;
            };
            // The tick: computed already, or now with the newest (late) command or none.
            if !staged {
                let held = late.take();
                self.timed_tick(held.as_ref(), false);
            }
            self.publish()?;
            if self.core.safe_stop() == Some(StopCause::Watchdog) {
                self.realtime_watchdog_stop()?;
                continue;
            }
            if !self.core.running() {
                // A fault ended the trial (the flagged sample went out).
                continue;
            }
            deadline = self.next_deadline(deadline);
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(SIGNAL_POLL_TICKS) && self.poll_signal() {
                break;
            }
        }
        Ok(())
    }

    /// Realtime, no trial running: serves trial requests, then waits for one; true when the
    /// loop is to end (a shutdown or a signal).
    fn serve_idle(&mut self) -> Result<bool> {
        self.serve()?;
        if self.shutdown || self.poll_signal() {
            return Ok(true);
        }
        if !self.core.running() {
            self.wait(WakeMode::Event, IDLE_WAIT)?;
        }
        Ok(false)
    }

    /// The wall-clock marks of the tick due at `deadline`: when the final spin starts, and
    /// until when the answer to the last sample is watched for busily.
    fn tick_window(&self, deadline: Instant) -> TickWindow {
        let wake_at = deadline.checked_sub(self.spin).unwrap_or(deadline);
        let watch_until = self
            .last_publish
            .map_or(wake_at, |t| (t + self.watch).min(wake_at));
        TickWindow {
            deadline,
            wake_at,
            watch_until,
        }
    }

    /// Until the deadline: watches for the answer (yielding), sleeps in slices, spins; a
    /// fresh command's tick is computed as it arrives, and trial requests are served while
    /// none is. Whether the tick is computed already (staged), or `None` when a request
    /// ended the trial, started another or shut the plant down.
    fn await_deadline(
        &mut self,
        w: TickWindow,
        late: &mut Option<TorqueCommand>,
        epoch: u64,
    ) -> Result<Option<bool>> {
        let ports = self.ports;
        // Whether the tick due at `deadline` is computed already (a fresh command came).
        let mut staged = false;
        loop {
            let now = Instant::now();
            if now >= w.deadline {
                return Ok(Some(staged));
            }
            if let Some(c) = self.meter.ipc(|| ports.try_receive_command())? {
                if staged {
                    // Answers a sample already answered (or older): the fresh command
                    // is applied; this one is only timed.
                    if c.trial == self.core.trial() {
                        self.time_answer(&c, now);
                    }
                } else if let Some(fresh) = self.sort_command(late, c, now) {
                    // Computed now, while the process is awake and its caches warm;
                    // published at the deadline.
                    self.timed_tick(Some(&fresh), true);
                    staged = true;
                    // A late command kept from before answers an older sample than this
                    // one: a later tick without a fresh command holds this one, never
                    // goes back to that.
                    *late = None;
                }
            }
            // A trial request waits for the staged tick to go out (at most a period).
            if !staged && self.meter.ipc(|| ports.trial_request_pending())? {
                self.serve()?;
                if !self.core.running() || self.shutdown || epoch != self.epoch {
                    return Ok(None);
                }
            }
            if now >= w.wake_at {
                std::hint::spin_loop();
            } else if now < w.watch_until && !staged {
                std::thread::yield_now();
            } else {
                std::thread::sleep(SLEEP_SLICE.min(w.wake_at - now));
            }
        }
    }

    /// Realtime watchdog (no valid command for `loop.watchdog_ticks` ticks): says so, then
    /// brakes to rest and holds until the next reset.
    fn realtime_watchdog_stop(&mut self) -> Result<()> {
        errln!(
            "plant: watchdog: no valid command for {} ticks in trial {}; braking to rest",
            self.watchdog_ticks,
            self.core.trial()
        );
        self.report_stop()
    }

    /// The deadline a period after `deadline`; a deadline already passed by more than a
    /// period is skipped (counted as an overrun) instead of ticking twice in a row.
    fn next_deadline(&mut self, mut deadline: Instant) -> Instant {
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
        deadline
    }

    /// One tick of the core, timed (the loops' ticks; the safe stops tick untimed).
    fn timed_tick(&mut self, cmd: Option<&TorqueCommand>, fresh: bool) {
        let start = Instant::now();
        self.core.tick(cmd, fresh);
        self.ticks.record(start.elapsed());
    }

    /// Sorts a command that arrived before the deadline: one of the running trial answering
    /// the last sample (fresh) is returned, to be applied now; one answering an older sample
    /// within `max_late_ticks` becomes the newest `late` command; others are dropped (a
    /// later one answering no sample published, or an older one: counted stale).
    fn sort_command(
        &mut self,
        late: &mut Option<TorqueCommand>,
        c: TorqueCommand,
        at: Instant,
    ) -> Option<TorqueCommand> {
        if c.trial != self.core.trial() {
            return None;
        }
        self.time_answer(&c, at);
        let seq = self.core.sample().seq;
        if c.state_seq > seq || seq - c.state_seq > self.max_late_ticks {
            // Answers no sample published (a peer's bug) or one too old: dropped, counted.
            self.core.count_stale();
            return None;
        }
        if c.state_seq == seq {
            return Some(c);
        }
        *late = Some(c);
        None
    }
}
