//! Telemetry sink: the controller's live view and `.rrd` recording, through rerun.
//!
//! # What it is for
//! The control thread runs at 1 kHz and must not allocate, lock, print or call rerun (a
//! `log` call costs a few microseconds). It only pushes small `Copy` events ([`Tick`],
//! [`Pose`]) into a bounded channel with [`Telemetry::push`]; a background thread owned by
//! [`Telemetry`] drains the channel, batches the ticks into columns and hands them to rerun.
//! A full channel drops the event and counts it ([`Telemetry::dropped`]); the control thread
//! never blocks. Rare events (a trial's end, the MVC curve, the torque limits, ...) may carry
//! `Vec`s: they are sent between trials, not in the control cycle.
//!
//! This module is self-contained on purpose: plain `f64` slices and arrays, no type from
//! `common`, so that the controller wires it in wherever it likes.
//!
//! Without the `viewer` feature the same API exists and does nothing (no thread, no
//! channel), so that the controller code needs no `cfg`.
//!
//! # Sinks
//! [`Sink`] parses from the config / command line: `off`, `auto` (spawn a viewer), `save=PATH`
//! (write an `.rrd`), `connect=URL` (stream to a running viewer, e.g.
//! `connect=rerun+http://127.0.0.1:9876/proxy`; a bare `HOST:PORT` or `connect` alone is
//! completed to that form). `auto` spawns the `rerun` binary from `PATH`
//! (`pip install rerun-sdk==0.36.3`); when there is none, or no display, or it does not
//! start listening within [`TelemetryOptions::spawn_timeout`], it saves
//! [`TelemetryOptions::fallback_rrd`] instead and prints one line saying how to open it.
//! A viewer already listening on port 9876 is reused; a spawned one runs in its own session
//! with its output in `<fallback_rrd>.viewer.log` and stays open after the run.
//! The sink is the config's choice: rerun's `RERUN=off` environment variable does not
//! override it.
//!
//! # Timelines
//! - `time`: plant seconds (a duration timeline). If the plant restarts its clock at each
//!   reset (time goes backwards), the sink shifts the new trial so it starts one tick after
//!   the previous one ended: the timeline stays monotonic and the trials lie end to end
//!   (a time series cannot have two values at the same time without zig-zagging).
//! - `trial`: the trial number (a sequence timeline). Scrubbing it shows the trials' paths
//!   appear one by one in the phase plane and plots the learning curve against trial number.
//!   Ticks carry it too, but all ticks of a trial share one value: read torques on `time`.
//!
//! The default `log_time` timeline is switched off (it is wall-clock noise here).
//!
//! # Entity paths
//! | path | archetype | when |
//! | --- | --- | --- |
//! | `phase` | `Transform3D` (static) | scale `(k, -1)`: see "phase plane" below |
//! | `phase/axes`, `phase/axes/labels` | `LineStrips2D`, `Points2D` (static) | axes with ticks |
//! | `phase/mvc` | `LineStrips2D` (static) | [`Event::Mvc`]: boundary of the non-feasible region |
//! | `phase/optimal` | `LineStrips2D` (static) | [`Event::Optimal`]: reference profile |
//! | `phase/trial/<k>` | `LineStrips2D` | once per trial, at its end |
//! | `phase/current` | `Points2D` | latest `(s, sdot)`, once per batch (about 10 Hz wall) |
//! | `phase/switches` | `Points2D` | [`Event::Switches`] |
//! | `phase/contacts` | `Points2D` | a trial that touched the MVC ([`Event::TrialEnd`]) |
//! | `phase/legend` | `Points2D` (labels only) | when a curve or trial is added |
//! | `torque/<joint>` | `Scalars` + static `SeriesLines` | every tick |
//! | `torque/<joint>/max`, `.../min` | `Scalars` + static `SeriesLines` | the limits, see below |
//! | `plant/path_deviation` | `Scalars` | every tick |
//! | `learning/trial_time`, `learning/final_error` | `Scalars` + static `SeriesLines`, `SeriesPoints` | once per trial |
//! | `robot` | `Transform3D` (static) | scale `(1, -1)`: y up |
//! | `robot/arms`, `robot/joints`, `robot/payload` | `LineStrips2D`, `Points2D` | [`Event::Robot`], [`Pose`] (at most 50 Hz plant time) |
//!
//! # Choices
//! - The logging thread polls the channel (sleeping 2 ms when it is empty) instead of
//!   blocking in `recv`: with a parked receiver every push would pay a futex wake-up
//!   (measured: about 5 us a push instead of about 50 ns).
//! - Per-tick data is batched (up to [`BATCH_TICKS`] ticks or 100 ms wall) and sent with
//!   `send_columns`, one chunk per entity per batch, instead of one `log` per tick and entity.
//! - The phase path of a trial is buffered and logged once, as one line strip, at the trial's
//!   end (re-logging a growing strip every tick grows the file quadratically). A trial that
//!   never ends (timeout, abort, shutdown) is logged when the next trial starts or at close.
//!   The live position is the single point `phase/current`. Paths longer than
//!   [`MAX_TRIAL_POINTS`] are decimated by two, repeatedly.
//! - Torque limits are drawn as two extra series per joint, `torque/<joint>/max` and
//!   `.../min`, logged at the first and last tick of every batch: the lines span exactly the
//!   logged time, on every timeline, and need no blueprint support for constant lines.
//!   Joint names come from [`Event::TorqueLimits`] (send it before the first tick); without
//!   it the joints are called `j0`, `j1`, ...
//! - Phase plane: rerun's 2D view has y pointing down and one scale for both axes, while
//!   `s` spans about 1 and `sdot` about 10. The entity `phase` carries a static transform
//!   `scale = (k, -1, 1)`: sdot points up and the plane has a readable aspect; the logged
//!   positions stay the true `(s, sdot)` (hover shows them). Rerun's 2D view draws no axes,
//!   so `phase/axes` draws them with tick labels. Both are set from the MVC (or, lacking one,
//!   from the first curve or trial seen). The blueprint's phase view therefore has origin `/`
//!   and contents `/phase/**`: a transform at a view's own origin is not applied.
//! - Blueprint (supported by the 0.36 Rust SDK): phase plane and robot side by side, the
//!   learning curve and path deviation, and one time series per joint; the time panel opens
//!   on `time`. It is sent once the joint names are known and again if they change.
//! - Legend: rerun places a strip's label at the strip's middle, where the trials' labels
//!   pile up; `phase/legend` instead lists the curves as coloured labels right of the plane.
//! - Every row's time is set explicitly from the events; nothing depends on the wall clock
//!   except the batching period.
//! - Exit: [`Telemetry::close`] (and `Drop`) sends the rare events still held back, closes
//!   the channel and joins the logging thread, which flushes its batch and the recording
//!   stream and drops it, which writes the `.rrd` footer. It waits at most
//!   [`TelemetryOptions::close_timeout`] and then leaves the thread behind with a warning.
//! - gRPC: rerun 0.36.3's client queues 100 messages and then blocks for as long as it cannot
//!   connect, so `connect=` first checks that something listens at the URL's `HOST:PORT`
//!   and fails with [`TelemetryError::Connect`] otherwise.

use std::collections::VecDeque;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::mpsc::{SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::Duration;

/// Most actuators a [`Tick`] carries.
pub const MAX_JOINTS: usize = 12;
/// Most links a [`Pose`] carries.
pub const MAX_POSE_SEGMENTS: usize = 8;
/// Default channel capacity in events (about 4 s of ticks and poses at 1 kHz each; an
/// [`Event`] is about 300 bytes, so about 2.5 MB).
pub const DEFAULT_CAPACITY: usize = 8192;
/// Ticks per batch sent to rerun (also flushed every 100 ms wall time).
pub const BATCH_TICKS: usize = 256;
/// Points kept per trial path before decimating by two.
pub const MAX_TRIAL_POINTS: usize = 20_000;
/// The URL `connect` (alone) stands for: a viewer on this machine, rerun's default port.
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";
/// Rare events held back while the channel is full, beyond which they are dropped too.
const MAX_PENDING: usize = 256;

// ---------------------------------------------------------------------------------------
// Sink

/// Where telemetry goes. Parses from `off | auto | save=PATH | connect[=URL]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sink {
    /// No telemetry: no thread, pushes are no-ops.
    Off,
    /// Spawn a viewer (`auto`); falls back to saving an `.rrd` when none starts.
    Spawn,
    /// Write an `.rrd` file.
    Save(PathBuf),
    /// Stream to a running viewer at this URL (`rerun+http://HOST:PORT/proxy`).
    Connect(String),
}

/// A sink string that does not parse; each variant names the offending value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SinkParseError {
    /// Not one of `off`, `auto`, `save=PATH`, `connect[=URL]`.
    Unknown {
        /// The string given.
        value: String,
    },
    /// `save=` with no path.
    EmptyPath {
        /// The string given.
        value: String,
    },
    /// `connect=` with nothing after it.
    EmptyUrl {
        /// The string given.
        value: String,
    },
}

impl fmt::Display for SinkParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unknown { value } => write!(
                f,
                "unknown telemetry sink {value:?}: expected off, auto, save=PATH or connect=URL"
            ),
            Self::EmptyPath { value } => {
                write!(f, "telemetry sink {value:?}: save= needs a file path")
            }
            Self::EmptyUrl { value } => write!(
                f,
                "telemetry sink {value:?}: connect= needs a URL such as {DEFAULT_CONNECT_URL}"
            ),
        }
    }
}

impl std::error::Error for SinkParseError {}

impl FromStr for Sink {
    type Err = SinkParseError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let value = text.trim();
        match value {
            "off" => return Ok(Self::Off),
            "auto" => return Ok(Self::Spawn),
            "connect" => return Ok(Self::Connect(DEFAULT_CONNECT_URL.to_owned())),
            _ => {}
        }
        if let Some(path) = value.strip_prefix("save=") {
            let path = path.trim();
            if path.is_empty() {
                return Err(SinkParseError::EmptyPath {
                    value: text.to_owned(),
                });
            }
            return Ok(Self::Save(PathBuf::from(path)));
        }
        if let Some(url) = value.strip_prefix("connect=") {
            let url = url.trim();
            if url.is_empty() {
                return Err(SinkParseError::EmptyUrl {
                    value: text.to_owned(),
                });
            }
            // A bare HOST:PORT is completed to rerun's proxy URL.
            let url = if url.contains("://") {
                url.to_owned()
            } else {
                format!("rerun+http://{url}/proxy")
            };
            return Ok(Self::Connect(url));
        }
        Err(SinkParseError::Unknown {
            value: text.to_owned(),
        })
    }
}

impl fmt::Display for Sink {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Off => f.write_str("off"),
            Self::Spawn => f.write_str("auto"),
            Self::Save(path) => write!(f, "save={}", path.display()),
            Self::Connect(url) => write!(f, "connect={url}"),
        }
    }
}

// ---------------------------------------------------------------------------------------
// Events

/// One control tick: what the control thread pushes at 1 kHz. `Copy`, no heap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// Trial number (1-based by convention; any `u32` works).
    pub trial: u32,
    /// Plant time, s.
    pub time: f64,
    /// Path parameter `s` (dimensionless, path units).
    pub s: f64,
    /// Path velocity `sdot`, 1/s.
    pub sdot: f64,
    /// Actuator torques, N m; the first `n_tau` are used.
    pub tau: [f64; MAX_JOINTS],
    /// How many entries of `tau` are valid (at most [`MAX_JOINTS`]).
    pub n_tau: u8,
    /// Distance of the plant from the path, m (simulation ground truth).
    pub path_deviation: f64,
}

/// The robot drawn in 2D at one instant, with fixed arrays (cheap enough to push per tick;
/// the logger keeps at most one per 20 ms of plant time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Trial number.
    pub trial: u32,
    /// Plant time, s.
    pub time: f64,
    /// Links as `[start, end]` points in the world plane, m; the first `n_segments` are used.
    pub segments: [[[f64; 2]; 2]; MAX_POSE_SEGMENTS],
    /// How many entries of `segments` are valid.
    pub n_segments: u8,
    /// The payload as `[start, end]`, m.
    pub payload: [[f64; 2]; 2],
}

/// Everything the sink understands. Only [`Event::Tick`] and [`Event::Pose`] belong in the
/// control cycle; the others carry `Vec`s and are sent between trials.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// One control tick.
    Tick(Tick),
    /// The robot's pose at one instant.
    Pose(Pose),
    /// A trial is over: logs its `(s, sdot)` path once and the learning curve. Send it before
    /// the next trial's first tick (a trial change logs the path too, but without the
    /// contact marker).
    TrialEnd {
        /// Trial number.
        trial: u32,
        /// Duration of the trial, s (the quantity the learning minimizes).
        time_s: f64,
        /// Final error `delta = s_end - sf`.
        final_error: f64,
        /// Where the trial touched the MVC, if it did (`s_c`).
        contact_s: Option<f64>,
    },
    /// The switch points `(s, sdot)` of a trial.
    Switches {
        /// Trial number.
        trial: u32,
        /// `(s, sdot)` of each switch.
        points: Vec<[f64; 2]>,
    },
    /// The maximum velocity curve `(s, MVC(s))`; non-finite values split the strip.
    Mvc(Vec<[f64; 2]>),
    /// The reference optimum's profile `(s, sdot(s))`.
    Optimal(Vec<[f64; 2]>),
    /// Joint names and torque limits, N m (same lengths; names become `torque/<name>`).
    TorqueLimits {
        /// One name per actuator.
        names: Vec<String>,
        /// Lower limits, N m.
        min: Vec<f64>,
        /// Upper limits, N m.
        max: Vec<f64>,
    },
    /// The robot at the latest tick's time: links and payload as `[start, end]`, m.
    Robot {
        /// Links.
        segments: Vec<[[f64; 2]; 2]>,
        /// Payload.
        payload: [[f64; 2]; 2],
    },
}

impl Event {
    /// Per-tick events are dropped when the channel is full; the others are held back.
    fn is_per_tick(&self) -> bool {
        matches!(self, Self::Tick(_) | Self::Pose(_))
    }
}

impl From<Tick> for Event {
    fn from(tick: Tick) -> Self {
        Self::Tick(tick)
    }
}

impl From<Pose> for Event {
    fn from(pose: Pose) -> Self {
        Self::Pose(pose)
    }
}

// ---------------------------------------------------------------------------------------
// Telemetry

/// How to start a [`Telemetry`].
#[derive(Debug, Clone)]
pub struct TelemetryOptions {
    /// Rerun application id (groups recordings in the viewer).
    pub application_id: String,
    /// Recording name shown in the viewer, if any.
    pub recording_name: Option<String>,
    /// Where `auto` saves when no viewer can be started.
    pub fallback_rrd: PathBuf,
    /// Channel capacity in events.
    pub capacity: usize,
    /// How long `auto` waits for a spawned viewer to listen.
    pub spawn_timeout: Duration,
    /// How long [`Telemetry::close`] waits for the logging thread to finish.
    pub close_timeout: Duration,
}

impl Default for TelemetryOptions {
    fn default() -> Self {
        Self {
            application_id: "controller".to_owned(),
            recording_name: None,
            fallback_rrd: PathBuf::from("telemetry.rrd"),
            capacity: DEFAULT_CAPACITY,
            spawn_timeout: Duration::from_secs(5),
            close_timeout: Duration::from_secs(20),
        }
    }
}

/// The sink could not be opened.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TelemetryError {
    /// The `.rrd` file could not be created.
    Save {
        /// The file.
        path: PathBuf,
        /// Rerun's message.
        reason: String,
    },
    /// The viewer URL was refused.
    Connect {
        /// The URL.
        url: String,
        /// Rerun's message.
        reason: String,
    },
    /// The logging thread could not be started.
    Thread {
        /// The OS message.
        reason: String,
    },
}

impl fmt::Display for TelemetryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Save { path, reason } => {
                write!(f, "telemetry: cannot save {}: {reason}", path.display())
            }
            Self::Connect { url, reason } => {
                write!(f, "telemetry: cannot connect to {url}: {reason}")
            }
            Self::Thread { reason } => {
                write!(f, "telemetry: cannot start the logging thread: {reason}")
            }
        }
    }
}

impl std::error::Error for TelemetryError {}

/// The telemetry sink: owns the logging thread; the control thread only calls
/// [`Telemetry::push`]. `Send`, so it can be built on one thread and moved to the control
/// thread.
pub struct Telemetry {
    tx: Option<SyncSender<Event>>,
    /// Rare events waiting for room in the channel, in order; ticks behind them are dropped.
    pending: VecDeque<Event>,
    dropped: u64,
    worker: Option<Worker>,
    rrd_path: Option<PathBuf>,
    close_timeout: Duration,
}

/// The logging thread; `done` disconnects when it exits (normally or by panic).
struct Worker {
    handle: JoinHandle<()>,
    done: std::sync::mpsc::Receiver<()>,
}

impl fmt::Debug for Telemetry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Telemetry")
            .field("active", &self.is_active())
            .field("pending", &self.pending.len())
            .field("dropped", &self.dropped)
            .field("rrd_path", &self.rrd_path)
            .finish()
    }
}

impl Telemetry {
    /// A sink that does nothing.
    pub fn off() -> Self {
        Self {
            tx: None,
            pending: VecDeque::new(),
            dropped: 0,
            worker: None,
            rrd_path: None,
            close_timeout: Duration::ZERO,
        }
    }

    /// Opens `sink` and starts the logging thread. `Sink::Off` (or a build without the
    /// `viewer` feature, which prints one line saying so) gives [`Telemetry::off`].
    pub fn start(sink: &Sink, options: &TelemetryOptions) -> Result<Self, TelemetryError> {
        if *sink == Sink::Off {
            return Ok(Self::off());
        }
        Self::start_impl(sink, options)
    }

    #[cfg(not(feature = "viewer"))]
    fn start_impl(sink: &Sink, _options: &TelemetryOptions) -> Result<Self, TelemetryError> {
        eprintln!(
            "telemetry: built without the `viewer` feature; sink {sink} ignored, telemetry is off"
        );
        Ok(Self::off())
    }

    #[cfg(feature = "viewer")]
    fn start_impl(sink: &Sink, options: &TelemetryOptions) -> Result<Self, TelemetryError> {
        let (rec, rrd_path) = viewer::open(sink, options)?;
        let (tx, rx) = std::sync::mpsc::sync_channel(options.capacity.max(1));
        let (done_tx, done) = std::sync::mpsc::channel::<()>();
        let handle = std::thread::Builder::new()
            .name("telemetry".to_owned())
            .spawn(move || {
                let _done = done_tx;
                viewer::Logger::new(rec).run(rx);
            })
            .map_err(|err| TelemetryError::Thread {
                reason: err.to_string(),
            })?;
        Ok(Self {
            tx: Some(tx),
            pending: VecDeque::new(),
            dropped: 0,
            worker: Some(Worker { handle, done }),
            rrd_path,
            close_timeout: options.close_timeout,
        })
    }

    /// Hands an event to the logging thread. Never blocks and, for [`Tick`] and [`Pose`],
    /// never allocates. A full channel drops a per-tick event (counted); a rare event is held
    /// back and sent, in order, at the next push or at close, and per-tick events behind it
    /// are dropped meanwhile.
    #[inline]
    pub fn push(&mut self, event: impl Into<Event>) {
        if self.tx.is_some() {
            self.push_event(event.into());
        }
    }

    fn push_event(&mut self, event: Event) {
        let Some(tx) = &self.tx else { return };
        while let Some(front) = self.pending.pop_front() {
            match tx.try_send(front) {
                Ok(()) => {}
                Err(TrySendError::Full(front)) => {
                    self.pending.push_front(front);
                    break;
                }
                Err(TrySendError::Disconnected(_)) => self.dropped += 1,
            }
        }
        if !self.pending.is_empty() {
            self.hold_or_drop(event);
            return;
        }
        match tx.try_send(event) {
            Ok(()) => {}
            Err(TrySendError::Full(event)) => self.hold_or_drop(event),
            Err(TrySendError::Disconnected(_)) => self.dropped += 1,
        }
    }

    fn hold_or_drop(&mut self, event: Event) {
        if event.is_per_tick() || self.pending.len() >= MAX_PENDING {
            self.dropped += 1;
        } else {
            self.pending.push_back(event);
        }
    }

    /// Events dropped so far because the channel was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Whether a logging thread is running (false for `off` and without `viewer`).
    pub fn is_active(&self) -> bool {
        self.tx.is_some()
    }

    /// The `.rrd` being written (for `save=`, and for `auto` when it fell back to saving).
    pub fn rrd_path(&self) -> Option<&Path> {
        self.rrd_path.as_deref()
    }

    /// Sends what is held back, closes the channel, waits for the logging thread to flush and
    /// close the recording (which writes the `.rrd` footer), and returns the number of
    /// dropped events (including rare events that could not be sent). Waits at most
    /// [`TelemetryOptions::close_timeout`]; past it the thread is left behind with a warning.
    /// `Drop` does the same.
    pub fn close(mut self) -> u64 {
        self.shutdown();
        self.dropped
    }

    fn shutdown(&mut self) {
        let deadline = std::time::Instant::now() + self.close_timeout;
        if let Some(tx) = self.tx.take() {
            while let Some(mut event) = self.pending.pop_front() {
                loop {
                    match tx.try_send(event) {
                        Ok(()) => break,
                        Err(TrySendError::Full(back)) if std::time::Instant::now() < deadline => {
                            event = back;
                            std::thread::sleep(Duration::from_millis(1));
                        }
                        Err(_) => {
                            self.dropped += 1;
                            break;
                        }
                    }
                }
            }
            drop(tx);
        }
        if let Some(worker) = self.worker.take() {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match worker.done.recv_timeout(left) {
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => eprintln!(
                    "telemetry: the logging thread did not finish within {} s (is the viewer \
                     still reachable?); leaving it behind, the recording may be incomplete",
                    self.close_timeout.as_secs_f64()
                ),
                Ok(()) | Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    if worker.handle.join().is_err() {
                        eprintln!(
                            "telemetry: the logging thread panicked; the recording may be incomplete"
                        );
                    }
                }
            }
        }
    }
}

impl Drop for Telemetry {
    fn drop(&mut self) {
        self.shutdown();
    }
}

#[cfg(test)]
impl Telemetry {
    /// A telemetry whose channel nobody drains: the test holds the receiver.
    fn with_channel(capacity: usize) -> (Self, std::sync::mpsc::Receiver<Event>) {
        let (tx, rx) = std::sync::mpsc::sync_channel(capacity);
        let mut telemetry = Self::off();
        telemetry.tx = Some(tx);
        (telemetry, rx)
    }
}

// ---------------------------------------------------------------------------------------
// The logging thread (rerun)

#[cfg(feature = "viewer")]
mod viewer {
    use std::net::{Ipv4Addr, SocketAddr, TcpStream};
    use std::path::PathBuf;
    use std::sync::mpsc::{Receiver, TryRecvError};
    use std::time::{Duration, Instant};

    use rerun::blueprint::components::PanelState;
    use rerun::blueprint::{
        Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal,
        SelectionPanel, Spatial2DView, TimePanel, TimeSeriesView, Vertical,
    };
    use rerun::components::{MarkerShape, Radius};
    use rerun::{
        ApplicationId, EntityPath, EntityPathPart, LineStrips2D, Points2D, RecordingStream,
        RecordingStreamBuilder, Scalars, SeriesLines, SeriesPoints, TimeCell, TimeColumn,
        Transform3D,
    };

    use super::{
        BATCH_TICKS, Event, MAX_JOINTS, MAX_TRIAL_POINTS, Pose, Sink, TelemetryError,
        TelemetryOptions, Tick,
    };

    const TIME: &str = "time";
    const TRIAL: &str = "trial";
    const FLUSH_PERIOD: Duration = Duration::from_millis(100);
    /// How long the logger sleeps when the channel is empty.
    const POLL_PERIOD: Duration = Duration::from_millis(2);
    /// Plant seconds between two logged poses.
    const POSE_PERIOD: f64 = 0.02;
    /// Width / height the phase plane is scaled to.
    const PHASE_ASPECT: f64 = 1.6;

    const MVC_COLOR: [u8; 3] = [235, 80, 70];
    const OPTIMAL_COLOR: [u8; 3] = [120, 220, 120];
    const SWITCH_COLOR: [u8; 3] = [255, 210, 60];
    const CONTACT_COLOR: [u8; 3] = [255, 70, 255];
    const AXIS_COLOR: [u8; 3] = [150, 150, 150];
    const LIMIT_COLOR: [u8; 3] = [140, 140, 140];
    const ARM_COLOR: [u8; 3] = [90, 160, 235];
    const PAYLOAD_COLOR: [u8; 3] = [255, 190, 40];
    /// Trial paths and joints cycle through these.
    const PALETTE: [[u8; 3]; 8] = [
        [80, 170, 255],
        [255, 150, 60],
        [180, 120, 255],
        [60, 210, 200],
        [255, 110, 150],
        [200, 200, 90],
        [140, 190, 255],
        [255, 200, 150],
    ];

    /// A "nice" tick step (1, 2 or 5 times a power of ten) giving about `count` ticks on `span`.
    pub(super) fn nice_step(span: f64, count: f64) -> f64 {
        if !(span.is_finite() && span > 0.0) {
            return 1.0;
        }
        let raw = span / count;
        let magnitude = 10f64.powf(raw.log10().floor());
        let fraction = raw / magnitude;
        let nice = if fraction < 1.5 {
            1.0
        } else if fraction < 3.5 {
            2.0
        } else if fraction < 7.5 {
            5.0
        } else {
            10.0
        };
        nice * magnitude
    }

    /// Seconds to integer nanoseconds (rerun's duration unit), saturating.
    fn secs_to_nanos(secs: f64) -> i64 {
        let nanos = (secs * 1e9).round();
        if nanos.is_nan() {
            0
        } else {
            // `as` saturates for out-of-range floats.
            nanos as i64
        }
    }

    // ----- opening the sink -------------------------------------------------------------

    pub(super) fn open(
        sink: &Sink,
        options: &TelemetryOptions,
    ) -> Result<(RecordingStream, Option<PathBuf>), TelemetryError> {
        let builder = || {
            let mut builder =
                RecordingStreamBuilder::new(ApplicationId::new_or_unknown(&options.application_id))
                    // The sink is chosen by config: the RERUN env var does not override it.
                    .enabled(true);
            if let Some(name) = &options.recording_name {
                builder = builder.recording_name(name.clone());
            }
            builder
        };
        let save = |path: &PathBuf| {
            builder()
                .save(path.clone())
                .map(|rec| (rec, Some(path.clone())))
                .map_err(|err| TelemetryError::Save {
                    path: path.clone(),
                    reason: err.to_string(),
                })
        };
        let connect = |url: &str| {
            probe(url).map_err(|reason| TelemetryError::Connect {
                url: url.to_owned(),
                reason,
            })?;
            builder()
                .connect_grpc_opts(url.to_owned())
                .map(|rec| (rec, None))
                .map_err(|err| TelemetryError::Connect {
                    url: url.to_owned(),
                    reason: err.to_string(),
                })
        };
        let (rec, path) = match sink {
            Sink::Save(path) => save(path)?,
            Sink::Connect(url) => connect(url)?,
            Sink::Spawn => match spawn_viewer(
                options.spawn_timeout,
                &options.fallback_rrd.with_extension("viewer.log"),
            ) {
                Ok(url) => connect(&url)?,
                Err(reason) => {
                    let opened = save(&options.fallback_rrd)?;
                    let file = options.fallback_rrd.display();
                    eprintln!(
                        "telemetry: no rerun viewer ({reason}); saving {file}, open it with: rerun {file}"
                    );
                    opened
                }
            },
            // `Telemetry::start` never gets here with `Off`; a disabled stream is harmless.
            Sink::Off => (RecordingStream::disabled(), None),
        };
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        Ok((rec, path))
    }

    /// Checks that something listens at the URL's `HOST:PORT`. Rerun 0.36.3's gRPC client
    /// queues 100 messages and then blocks for as long as it cannot connect, which would
    /// stall the logging thread (and its exit) forever. URLs we cannot parse are left to rerun.
    fn probe(url: &str) -> Result<(), String> {
        use std::net::ToSocketAddrs as _;
        let Some((_, rest)) = url.split_once("://") else {
            return Ok(());
        };
        let host_port = rest.split('/').next().unwrap_or(rest);
        let Ok(addrs) = host_port.to_socket_addrs() else {
            return Ok(());
        };
        for addr in addrs {
            if TcpStream::connect_timeout(&addr, Duration::from_millis(500)).is_ok() {
                return Ok(());
            }
        }
        Err(format!(
            "nothing listens at {host_port} (start a viewer first: rerun --port PORT)"
        ))
    }

    /// The port a spawned viewer listens on (rerun's default).
    const VIEWER_PORT: u16 = 9876;

    /// Spawns `rerun` from PATH (or finds one already listening) and waits until it accepts
    /// connections. Returns the proxy URL, or why there is no viewer.
    ///
    /// Not `rerun::spawn`: that leaves the viewer on our stdout and stderr, and a viewer that
    /// outlives the run (as it should: the user is looking at it) would then hold the
    /// launcher's pipes open, so `launch` would never see the controller's output end. The
    /// viewer is started the same way (`--port`, memory limits, `--expect-data-soon`,
    /// `--hide-welcome-screen`) in its own session, with its output in `viewer_log`.
    fn spawn_viewer(timeout: Duration, viewer_log: &std::path::Path) -> Result<String, String> {
        #[cfg(target_os = "linux")]
        if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
            return Err("no DISPLAY to open a window on".to_owned());
        }
        let addr = SocketAddr::new(Ipv4Addr::LOCALHOST.into(), VIEWER_PORT);
        let url = format!("rerun+http://{addr}/proxy");
        if TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_ok() {
            return Ok(url); // a viewer is already running: reuse it
        }
        let log = std::fs::File::create(viewer_log)
            .map_err(|e| format!("cannot create {}: {e}", viewer_log.display()))?;
        let log_err = log
            .try_clone()
            .map_err(|e| format!("cannot share {}: {e}", viewer_log.display()))?;
        let mut cmd = std::process::Command::new("rerun");
        cmd.arg(format!("--port={VIEWER_PORT}"))
            .args([
                "--memory-limit=75%",
                "--server-memory-limit=1GiB",
                "--expect-data-soon",
                "--hide-welcome-screen",
            ])
            .stdin(std::process::Stdio::null())
            .stdout(log)
            .stderr(log_err);
        #[cfg(unix)]
        {
            use std::os::unix::process::CommandExt as _;
            // SAFETY: runs in the forked child before exec and only calls setsid(2), which
            // is async-signal-safe: the viewer gets its own session and outlives the run.
            unsafe {
                cmd.pre_exec(|| {
                    libc::setsid();
                    Ok(())
                });
            }
        }
        let mut child = cmd.spawn().map_err(|e| {
            format!("cannot start `rerun` from PATH ({e}); install it with: pip install rerun-sdk==0.36.3")
        })?;
        let deadline = Instant::now() + timeout;
        loop {
            if TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_ok() {
                return Ok(url);
            }
            // The `rerun` launcher script may exit after starting the viewer; an early
            // failure shows as a non-zero status.
            if let Ok(Some(status)) = child.try_wait()
                && !status.success()
            {
                return Err(format!(
                    "the viewer exited ({status}); see {}",
                    viewer_log.display()
                ));
            }
            if Instant::now() >= deadline {
                return Err(format!(
                    "the spawned viewer did not listen on {addr} within {} s (see {})",
                    timeout.as_secs_f64(),
                    viewer_log.display()
                ));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    // ----- the logger ---------------------------------------------------------------------

    /// Per-tick columns since the last flush.
    struct Batch {
        time_ns: Vec<i64>,
        trial: Vec<i64>,
        n_tau: usize,
        tau: Vec<Vec<f64>>,
        deviation: Vec<f64>,
        last_phase: Option<[f32; 2]>,
    }

    impl Batch {
        fn new() -> Self {
            Self {
                time_ns: Vec::with_capacity(BATCH_TICKS),
                trial: Vec::with_capacity(BATCH_TICKS),
                n_tau: 0,
                tau: (0..MAX_JOINTS)
                    .map(|_| Vec::with_capacity(BATCH_TICKS))
                    .collect(),
                deviation: Vec::with_capacity(BATCH_TICKS),
                last_phase: None,
            }
        }

        fn len(&self) -> usize {
            self.time_ns.len()
        }

        fn clear(&mut self) {
            self.time_ns.clear();
            self.trial.clear();
            self.tau.iter_mut().for_each(Vec::clear);
            self.deviation.clear();
            self.last_phase = None;
        }
    }

    /// The `(s, sdot)` path of the trial in progress, decimated by `stride`.
    struct TrialPath {
        trial: u32,
        points: Vec<[f32; 2]>,
        stride: usize,
        seen: usize,
    }

    impl TrialPath {
        fn push(&mut self, point: [f32; 2]) {
            if self.seen.is_multiple_of(self.stride) {
                if self.points.len() >= MAX_TRIAL_POINTS {
                    let mut keep = 0;
                    for i in (0..self.points.len()).step_by(2) {
                        self.points[keep] = self.points[i];
                        keep += 1;
                    }
                    self.points.truncate(keep);
                    self.stride *= 2;
                }
                if self.seen.is_multiple_of(self.stride) {
                    self.points.push(point);
                }
            }
            self.seen += 1;
        }
    }

    /// How the phase plane is drawn: `s` range and `sdot` maximum.
    #[derive(Clone, Copy, PartialEq)]
    struct PhaseFrame {
        s0: f64,
        s1: f64,
        sdot_max: f64,
    }

    pub(super) struct Logger {
        rec: RecordingStream,
        batch: Batch,
        last_flush: Instant,
        names: Vec<String>,
        torque_paths: Vec<EntityPath>,
        /// Limits per joint `(min, max)`, if known.
        limits: Vec<Option<(f64, f64)>>,
        styled_joints: usize,
        blueprint_names: Option<Vec<String>>,
        path: Option<TrialPath>,
        phase_frame: Option<(PhaseFrame, bool)>,
        /// Shift added to plant time so the `time` timeline stays monotonic.
        time_offset: f64,
        last_raw_time: Option<f64>,
        last_dt: f64,
        /// Latest logged time (ns) and trial, for events that carry none.
        now_ns: i64,
        now_trial: u32,
        last_pose_ns: Option<i64>,
        pose_trial: u32,
        /// Phase-plane legend: label and colour of each curve.
        legend: Vec<(String, [u8; 3])>,
        errors: u64,
    }

    impl PhaseFrame {
        /// `(kx, y_top)`: the x scale of the transform and the top of the sdot axis.
        fn scale(&self) -> (f64, f64) {
            let s_span = (self.s1 - self.s0).max(1e-9);
            let y_step = nice_step(self.sdot_max, 6.0);
            let y_top = ((self.sdot_max / y_step).ceil() * y_step).max(1e-9);
            // Display width = kx * s_span = PHASE_ASPECT * height.
            (PHASE_ASPECT * y_top / s_span, y_top)
        }
    }

    impl Logger {
        pub(super) fn new(rec: RecordingStream) -> Self {
            rec.log_static("robot", &Transform3D::from_scale([1.0_f32, -1.0, 1.0]))
                .ok();
            rec.log_static(
                "plant/path_deviation",
                &SeriesLines::new()
                    .with_names(["path deviation [m]"])
                    .with_colors([[230, 230, 230]])
                    .with_widths([1.5_f32]),
            )
            .ok();
            for (entity, name, color) in [
                ("learning/trial_time", "trial time [s]", PALETTE[0]),
                ("learning/final_error", "final error s_end - sf", PALETTE[1]),
            ] {
                // Lines and markers: there are only a few trials.
                rec.log_static(
                    entity,
                    &SeriesLines::new()
                        .with_names([name])
                        .with_colors([color])
                        .with_widths([2.0_f32]),
                )
                .ok();
                rec.log_static(
                    entity,
                    &SeriesPoints::new()
                        .with_names([name])
                        .with_colors([color])
                        .with_markers([MarkerShape::Circle])
                        .with_marker_sizes([4.0_f32]),
                )
                .ok();
            }
            Self {
                rec,
                batch: Batch::new(),
                last_flush: Instant::now(),
                names: Vec::new(),
                torque_paths: Vec::new(),
                limits: Vec::new(),
                styled_joints: 0,
                blueprint_names: None,
                path: None,
                phase_frame: None,
                time_offset: 0.0,
                last_raw_time: None,
                last_dt: 1e-3,
                now_ns: 0,
                now_trial: 0,
                last_pose_ns: None,
                pose_trial: 0,
                legend: Vec::new(),
                errors: 0,
            }
        }

        pub(super) fn run(mut self, rx: Receiver<Event>) {
            loop {
                match rx.try_recv() {
                    Ok(event) => {
                        self.handle(event);
                        if self.batch.len() >= BATCH_TICKS
                            || self.last_flush.elapsed() >= FLUSH_PERIOD
                        {
                            self.flush_batch();
                        }
                    }
                    Err(TryRecvError::Empty) => {
                        if self.last_flush.elapsed() >= FLUSH_PERIOD {
                            self.flush_batch();
                        }
                        // Poll rather than block in `recv`: a parked receiver makes every
                        // push pay a futex wake-up (about 5 us instead of 50 ns).
                        std::thread::sleep(POLL_PERIOD);
                    }
                    Err(TryRecvError::Disconnected) => break,
                }
            }
            self.finish();
        }

        /// Flushes everything and closes the stream (the last handle: writes the footer).
        pub(super) fn finish(mut self) {
            self.flush_batch();
            self.log_trial_path(None);
            self.ensure_blueprint();
            if let Err(err) = self.rec.flush_with_timeout(Duration::from_secs(10)) {
                eprintln!("telemetry: flushing the recording failed: {err}");
            }
            if self.errors > 0 {
                eprintln!("telemetry: {} rerun calls failed", self.errors);
            }
        }

        fn check<E: std::fmt::Display>(&mut self, result: Result<(), E>) {
            if let Err(err) = result {
                if self.errors == 0 {
                    eprintln!("telemetry: rerun call failed: {err}");
                }
                self.errors += 1;
            }
        }

        fn set_now(&self) {
            self.rec
                .set_time(TIME, TimeCell::from_duration_nanos(self.now_ns));
            self.rec.set_time_sequence(TRIAL, i64::from(self.now_trial));
        }

        /// Plant time to timeline nanoseconds, keeping the timeline monotonic.
        fn map_time(&mut self, raw: f64) -> i64 {
            if let Some(last) = self.last_raw_time {
                if raw < last {
                    self.time_offset += last - raw + self.last_dt;
                } else if raw > last {
                    self.last_dt = raw - last;
                }
            }
            self.last_raw_time = Some(raw);
            secs_to_nanos(raw + self.time_offset)
        }

        pub(super) fn handle(&mut self, event: Event) {
            match event {
                Event::Tick(tick) => self.on_tick(&tick),
                Event::Pose(pose) => self.on_pose(&pose),
                Event::TrialEnd {
                    trial,
                    time_s,
                    final_error,
                    contact_s,
                } => {
                    self.flush_batch();
                    self.on_trial_end(trial, time_s, final_error, contact_s);
                }
                Event::Switches { trial, points } => {
                    self.flush_batch();
                    self.set_now();
                    self.rec.set_time_sequence(TRIAL, i64::from(trial));
                    let positions = finite_points(&points);
                    let result = self.rec.log(
                        "phase/switches",
                        &Points2D::new(positions)
                            .with_colors([SWITCH_COLOR])
                            .with_radii([Radius::new_ui_points(5.0)])
                            .with_draw_order(30.0_f32),
                    );
                    self.check(result);
                }
                Event::Mvc(points) => {
                    // Under the trials: they run along it where they touch it.
                    self.log_curve("phase/mvc", &points, (MVC_COLOR, 2.0, 5.0), "MVC");
                    if let Some(frame) = frame_of(&points) {
                        self.set_phase_frame(frame, true);
                    }
                }
                Event::Optimal(points) => {
                    // Over the trials, thin: the reference they are compared against.
                    self.log_curve(
                        "phase/optimal",
                        &points,
                        (OPTIMAL_COLOR, 1.0, 15.0),
                        "optimal",
                    );
                    if let Some(frame) = frame_of(&points) {
                        self.set_phase_frame(frame, false);
                    }
                }
                Event::TorqueLimits { names, min, max } => {
                    self.flush_batch();
                    self.set_joints(&names);
                    self.limits = (0..names.len())
                        .map(|j| match (min.get(j), max.get(j)) {
                            (Some(&lo), Some(&hi)) if lo.is_finite() && hi.is_finite() => {
                                Some((lo, hi))
                            }
                            _ => None,
                        })
                        .collect();
                    self.style_limits();
                    self.ensure_blueprint();
                }
                Event::Robot { segments, payload } => {
                    self.flush_batch();
                    self.set_now();
                    self.log_robot(&segments, payload);
                }
            }
        }

        fn on_tick(&mut self, tick: &Tick) {
            let n_tau = usize::from(tick.n_tau).min(MAX_JOINTS);
            if self.batch.len() > 0 && n_tau != self.batch.n_tau {
                self.flush_batch();
            }
            if self.path.as_ref().is_some_and(|p| p.trial != tick.trial) {
                self.flush_batch();
                self.log_trial_path(None);
            }
            let time_ns = self.map_time(tick.time);
            self.now_ns = time_ns;
            self.now_trial = tick.trial;
            let batch = &mut self.batch;
            batch.n_tau = n_tau;
            batch.time_ns.push(time_ns);
            batch.trial.push(i64::from(tick.trial));
            for (column, &tau) in batch.tau.iter_mut().zip(&tick.tau[..n_tau]) {
                column.push(tau);
            }
            batch.deviation.push(tick.path_deviation);
            if tick.s.is_finite() && tick.sdot.is_finite() {
                let point = [tick.s as f32, tick.sdot as f32];
                batch.last_phase = Some(point);
                self.path
                    .get_or_insert_with(|| TrialPath {
                        trial: tick.trial,
                        points: Vec::with_capacity(4096),
                        stride: 1,
                        seen: 0,
                    })
                    .push(point);
            }
        }

        fn on_pose(&mut self, pose: &Pose) {
            let time_ns = secs_to_nanos(pose.time + self.time_offset);
            let due = match self.last_pose_ns {
                None => true,
                Some(last) => {
                    pose.trial != self.pose_trial
                        || time_ns < last
                        || time_ns - last >= secs_to_nanos(POSE_PERIOD)
                }
            };
            if !due {
                return;
            }
            self.last_pose_ns = Some(time_ns);
            self.pose_trial = pose.trial;
            self.rec
                .set_time(TIME, TimeCell::from_duration_nanos(time_ns));
            self.rec.set_time_sequence(TRIAL, i64::from(pose.trial));
            let n = usize::from(pose.n_segments).min(pose.segments.len());
            self.log_robot(&pose.segments[..n], pose.payload);
        }

        fn log_robot(&mut self, segments: &[[[f64; 2]; 2]], payload: [[f64; 2]; 2]) {
            let strips: Vec<[[f32; 2]; 2]> = segments.iter().map(|seg| to_f32_seg(*seg)).collect();
            let joints: Vec<[f32; 2]> = strips.iter().flat_map(|seg| [seg[0], seg[1]]).collect();
            let arms = LineStrips2D::new(strips)
                .with_colors([ARM_COLOR])
                .with_radii([0.015_f32]);
            let result = self.rec.log("robot/arms", &arms);
            self.check(result);
            let result = self.rec.log(
                "robot/joints",
                &Points2D::new(joints)
                    .with_colors([[230, 230, 230]])
                    .with_radii([0.022_f32])
                    .with_draw_order(20.0_f32),
            );
            self.check(result);
            let result = self.rec.log(
                "robot/payload",
                &LineStrips2D::new([to_f32_seg(payload)])
                    .with_colors([PAYLOAD_COLOR])
                    .with_radii([0.025_f32])
                    .with_draw_order(25.0_f32),
            );
            self.check(result);
        }

        fn on_trial_end(
            &mut self,
            trial: u32,
            time_s: f64,
            final_error: f64,
            contact_s: Option<f64>,
        ) {
            let contact = contact_s.and_then(|s_c| {
                let path = self.path.as_ref().filter(|p| p.trial == trial)?;
                let sc = s_c as f32;
                path.points
                    .iter()
                    .min_by(|a, b| (a[0] - sc).abs().total_cmp(&(b[0] - sc).abs()))
                    .copied()
            });
            self.log_trial_path(Some(trial));
            self.now_trial = trial;
            self.set_now();
            let result = self
                .rec
                .log("learning/trial_time", &Scalars::single(time_s));
            self.check(result);
            let result = self
                .rec
                .log("learning/final_error", &Scalars::single(final_error));
            self.check(result);
            if let Some(point) = contact {
                let result = self.rec.log(
                    "phase/contacts",
                    &Points2D::new([point])
                        .with_colors([CONTACT_COLOR])
                        .with_radii([Radius::new_ui_points(6.0)])
                        .with_labels([format!("contact, trial {trial}")])
                        .with_draw_order(40.0_f32),
                );
                self.check(result);
            }
        }

        /// Logs the buffered path of the trial in progress once, as `phase/trial/<k>`.
        /// `Some(k)` logs it only if it belongs to trial `k`; `None` logs whatever is there.
        fn log_trial_path(&mut self, trial: Option<u32>) {
            let Some(path) = self.path.take() else { return };
            if trial.is_some_and(|k| k != path.trial) {
                self.path = Some(path);
                return;
            }
            if path.points.is_empty() {
                return;
            }
            if self.phase_frame.is_none()
                && let Some(frame) = frame_of_f32(&path.points)
            {
                self.set_phase_frame(frame, false);
            }
            let k = path.trial;
            let color = PALETTE[k as usize % PALETTE.len()];
            let entity = EntityPath::new(vec![
                EntityPathPart::from("phase"),
                EntityPathPart::from("trial"),
                EntityPathPart::from(k.to_string()),
            ]);
            self.set_now();
            self.rec.set_time_sequence(TRIAL, i64::from(k));
            let result = self.rec.log(
                entity,
                &LineStrips2D::new([path.points])
                    .with_colors([color])
                    .with_radii([Radius::new_ui_points(1.25)])
                    .with_draw_order(10.0_f32),
            );
            self.check(result);
            self.add_legend(format!("trial {k}"), color);
        }

        fn add_legend(&mut self, label: String, color: [u8; 3]) {
            match self.legend.iter_mut().find(|(l, _)| *l == label) {
                Some(entry) => entry.1 = color,
                None => self.legend.push((label, color)),
            }
            self.log_legend();
        }

        /// The legend as coloured labels right of the phase plane (rerun's 2D view has
        /// none; labels placed by rerun on the strips themselves pile up in the middle).
        /// Temporal, so that scrubbing back hides the trials not yet run.
        fn log_legend(&mut self) {
            let Some((frame, _)) = self.phase_frame else {
                return;
            };
            if self.legend.is_empty() {
                return;
            }
            let (kx, y_top) = frame.scale();
            let height = y_top;
            let s_span = frame.s1 - frame.s0;
            const ROWS: usize = 14;
            let mut positions = Vec::with_capacity(self.legend.len());
            for i in 0..self.legend.len() {
                let (column, row) = (i / ROWS, i % ROWS);
                // Label centres: 0.18 of the plane's height right of the axis end, then
                // columns 0.35 height apart (display units, divided by kx into s units).
                let x = frame.s0 + 1.04 * s_span + (0.18 + 0.35 * column as f64) * height / kx;
                let y = y_top * (1.0 - 0.075 * row as f64);
                positions.push([x as f32, y as f32]);
            }
            let labels = self.legend.iter().map(|(l, _)| l.clone());
            let colors = self.legend.iter().map(|(_, c)| *c);
            self.set_now();
            let result = self.rec.log(
                "phase/legend",
                &Points2D::new(positions)
                    .with_labels(labels)
                    .with_show_labels(true)
                    .with_colors(colors)
                    .with_radii([Radius::new_ui_points(0.1)]),
            );
            self.check(result);
        }

        /// A static curve of the phase plane.
        fn log_curve(
            &mut self,
            entity: &str,
            points: &[[f64; 2]],
            (color, radius, draw_order): ([u8; 3], f32, f32),
            label: &str,
        ) {
            // Non-finite points split the curve.
            let mut strips: Vec<Vec<[f32; 2]>> = vec![Vec::new()];
            for p in points {
                if p[0].is_finite() && p[1].is_finite() {
                    if let Some(last) = strips.last_mut() {
                        last.push([p[0] as f32, p[1] as f32]);
                    }
                } else if strips.last().is_some_and(|s| !s.is_empty()) {
                    strips.push(Vec::new());
                }
            }
            strips.retain(|s| s.len() > 1);
            let result = self.rec.log_static(
                entity,
                &LineStrips2D::new(strips)
                    .with_colors([color])
                    .with_radii([Radius::new_ui_points(radius)])
                    .with_draw_order(draw_order),
            );
            self.check(result);
            self.add_legend(label.to_owned(), color);
        }

        fn set_joints(&mut self, names: &[String]) {
            if names == self.names.as_slice() {
                return;
            }
            self.names = names.to_vec();
            self.torque_paths = names
                .iter()
                .map(|name| {
                    EntityPath::new(vec![
                        EntityPathPart::from("torque"),
                        EntityPathPart::new(name.as_str()),
                    ])
                })
                .collect();
            self.styled_joints = 0;
            self.style_joints();
        }

        /// Default names `j0, j1, ...` for joints that no `TorqueLimits` named.
        fn ensure_joints(&mut self, n: usize) {
            if self.names.len() < n {
                let mut names = self.names.clone();
                names.extend((names.len()..n).map(|j| format!("j{j}")));
                self.set_joints(&names);
            }
        }

        fn style_joints(&mut self) {
            for j in self.styled_joints..self.names.len() {
                let result = self.rec.log_static(
                    self.torque_paths[j].clone(),
                    &SeriesLines::new()
                        .with_names([format!("{} [N m]", self.names[j])])
                        .with_colors([PALETTE[j % PALETTE.len()]])
                        .with_widths([1.5_f32]),
                );
                self.check(result);
            }
            self.styled_joints = self.names.len();
        }

        fn style_limits(&mut self) {
            for j in 0..self.limits.len().min(self.torque_paths.len()) {
                if self.limits[j].is_none() {
                    continue;
                }
                for bound in ["max", "min"] {
                    let entity = self.torque_paths[j].join(&EntityPath::from(bound));
                    let result = self.rec.log_static(
                        entity,
                        &SeriesLines::new()
                            .with_names([bound])
                            .with_colors([LIMIT_COLOR])
                            .with_widths([1.0_f32]),
                    );
                    self.check(result);
                }
            }
        }

        pub(super) fn flush_batch(&mut self) {
            self.last_flush = Instant::now();
            let len = self.batch.len();
            if len == 0 {
                return;
            }
            let n_tau = self.batch.n_tau;
            self.ensure_joints(n_tau);
            self.ensure_blueprint();
            let time = TimeColumn::new_duration_nanos(TIME, self.batch.time_ns.iter().copied());
            let trial = TimeColumn::new_sequence(TRIAL, self.batch.trial.iter().copied());
            for j in 0..n_tau {
                let result = send_scalars(
                    &self.rec,
                    self.torque_paths[j].clone(),
                    [time.clone(), trial.clone()],
                    self.batch.tau[j].iter().copied(),
                );
                self.check(result);
            }
            let result = send_scalars(
                &self.rec,
                EntityPath::from("plant/path_deviation"),
                [time, trial],
                self.batch.deviation.iter().copied(),
            );
            self.check(result);

            // The limits as two-point series spanning the batch.
            let ends_time = [self.batch.time_ns[0], self.batch.time_ns[len - 1]];
            let ends_trial = [self.batch.trial[0], self.batch.trial[len - 1]];
            for j in 0..n_tau.min(self.limits.len()) {
                let Some((lo, hi)) = self.limits[j] else {
                    continue;
                };
                for (bound, value) in [("max", hi), ("min", lo)] {
                    let result = send_scalars(
                        &self.rec,
                        self.torque_paths[j].join(&EntityPath::from(bound)),
                        [
                            TimeColumn::new_duration_nanos(TIME, ends_time),
                            TimeColumn::new_sequence(TRIAL, ends_trial),
                        ],
                        [value, value],
                    );
                    self.check(result);
                }
            }

            if let Some(point) = self.batch.last_phase {
                self.set_now();
                let result = self.rec.log(
                    "phase/current",
                    &Points2D::new([point])
                        .with_colors([[255, 255, 255]])
                        .with_radii([Radius::new_ui_points(4.0)])
                        .with_draw_order(50.0_f32),
                );
                self.check(result);
            }
            self.batch.clear();
        }

        /// Logs the phase plane's transform and axes. `authoritative` (the MVC) replaces an
        /// earlier frame; the others only set one when there is none.
        fn set_phase_frame(&mut self, frame: PhaseFrame, authoritative: bool) {
            if let Some((current, _)) = self.phase_frame
                && (!authoritative || current == frame)
            {
                if authoritative {
                    self.phase_frame = Some((frame, true));
                }
                return;
            }
            self.phase_frame = Some((frame, authoritative));
            let s_span = (frame.s1 - frame.s0).max(1e-9);
            let y_step = nice_step(frame.sdot_max, 6.0);
            let (kx, y_top) = frame.scale();
            let height = y_top;
            let result = self
                .rec
                .log_static("phase", &Transform3D::from_scale([kx as f32, -1.0, 1.0]));
            self.check(result);

            let x_step = nice_step(s_span, 5.0);
            let tick_y = 0.02 * height; // display units: same in data units along y
            let tick_x = tick_y / kx; // along x, data units
            let mut strips: Vec<Vec<[f32; 2]>> = vec![
                vec![
                    [frame.s0 as f32, 0.0],
                    [(frame.s0 + 1.04 * s_span) as f32, 0.0],
                ],
                vec![
                    [frame.s0 as f32, 0.0],
                    [frame.s0 as f32, (1.04 * y_top) as f32],
                ],
            ];
            let mut labels = Vec::new();
            let mut positions = Vec::new();
            let first = (frame.s0 / x_step).ceil() as i64;
            let last = (frame.s1 / x_step + 1e-9).floor() as i64;
            for i in first..=last {
                let x = i as f64 * x_step;
                strips.push(vec![[x as f32, 0.0], [x as f32, -tick_y as f32]]);
                positions.push([x as f32, (-3.0 * tick_y) as f32]);
                labels.push(trim_number(x, x_step));
            }
            let y_count = (y_top / y_step).round() as i64;
            for i in 1..=y_count {
                let y = i as f64 * y_step;
                strips.push(vec![
                    [frame.s0 as f32, y as f32],
                    [(frame.s0 - tick_x) as f32, y as f32],
                ]);
                positions.push([(frame.s0 - 4.0 * tick_x) as f32, y as f32]);
                labels.push(trim_number(y, y_step));
            }
            positions.push([(frame.s0 + 1.04 * s_span + 2.0 * tick_x) as f32, 0.0]);
            labels.push("s".to_owned());
            positions.push([frame.s0 as f32, (1.04 * y_top + 3.0 * tick_y) as f32]);
            labels.push("sdot [1/s]".to_owned());
            let result = self.rec.log_static(
                "phase/axes",
                &LineStrips2D::new(strips)
                    .with_colors([AXIS_COLOR])
                    .with_radii([Radius::new_ui_points(0.75)])
                    .with_draw_order(1.0_f32),
            );
            self.check(result);
            let result = self.rec.log_static(
                "phase/axes/labels",
                &Points2D::new(positions)
                    .with_labels(labels)
                    .with_show_labels(true)
                    .with_colors([AXIS_COLOR])
                    .with_radii([Radius::new_ui_points(0.1)])
                    .with_draw_order(1.0_f32),
            );
            self.check(result);
            self.log_legend();
        }

        /// Sends the blueprint when the joint names are known and whenever they change.
        fn ensure_blueprint(&mut self) {
            if self.names.is_empty() || self.blueprint_names.as_ref() == Some(&self.names) {
                return;
            }
            self.blueprint_names = Some(self.names.clone());
            let blueprint = blueprint(&self.names, &self.torque_paths);
            let result = blueprint.send(&self.rec, BlueprintActivation::default());
            self.check(result);
        }
    }

    fn blueprint(names: &[String], torque_paths: &[EntityPath]) -> Blueprint {
        let phase = Spatial2DView::new("phase plane (s, sdot)")
            .with_origin("/")
            .with_contents(["/phase/**"]);
        let robot = Spatial2DView::new("robot")
            .with_origin("/")
            .with_contents(["/robot/**"]);
        let learning = TimeSeriesView::new("learning (per trial)").with_origin("/learning");
        let deviation = TimeSeriesView::new("path deviation [m]").with_origin("/plant");
        let torques: Vec<ContainerLike> = names
            .iter()
            .zip(torque_paths)
            .map(|(name, path)| {
                TimeSeriesView::new(format!("torque {name} [N m]"))
                    .with_origin(path.clone())
                    .into()
            })
            .collect();
        let columns = u32::try_from(names.len().clamp(1, 6)).unwrap_or(6);
        let side = Vertical::new([robot.into(), learning.into(), deviation.into()])
            .with_row_shares([2.0_f32, 1.0, 1.0]);
        let top = Horizontal::new([phase.into(), side.into()]).with_column_shares([3.0_f32, 2.0]);
        let bottom = Grid::new(torques).with_grid_columns(columns);
        let root = Vertical::new([top.into(), bottom.into()]).with_row_shares([5.0_f32, 4.0]);
        Blueprint::new(root)
            .with_auto_views(false)
            .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
            .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
            .with_time_panel(
                TimePanel::new()
                    .with_state(PanelState::Collapsed)
                    .with_timeline(TIME),
            )
    }

    /// One `Scalars` row per index entry, as one chunk.
    fn send_scalars(
        rec: &RecordingStream,
        entity: EntityPath,
        indexes: [TimeColumn; 2],
        values: impl IntoIterator<Item = f64>,
    ) -> Result<(), String> {
        let columns = Scalars::new(values)
            .columns_of_unit_batches()
            .map_err(|err| err.to_string())?;
        rec.send_columns(entity, indexes, columns)
            .map_err(|err| err.to_string())
    }

    fn to_f32_seg(seg: [[f64; 2]; 2]) -> [[f32; 2]; 2] {
        [
            [seg[0][0] as f32, seg[0][1] as f32],
            [seg[1][0] as f32, seg[1][1] as f32],
        ]
    }

    fn finite_points(points: &[[f64; 2]]) -> Vec<[f32; 2]> {
        points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(|p| [p[0] as f32, p[1] as f32])
            .collect()
    }

    fn frame_of(points: &[[f64; 2]]) -> Option<PhaseFrame> {
        let mut frame: Option<PhaseFrame> = None;
        for p in points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
        {
            let f = frame.get_or_insert(PhaseFrame {
                s0: p[0],
                s1: p[0],
                sdot_max: 0.0,
            });
            f.s0 = f.s0.min(p[0]);
            f.s1 = f.s1.max(p[0]);
            f.sdot_max = f.sdot_max.max(p[1]);
        }
        frame.filter(|f| f.s1 > f.s0 && f.sdot_max > 0.0)
    }

    fn frame_of_f32(points: &[[f32; 2]]) -> Option<PhaseFrame> {
        let points: Vec<[f64; 2]> = points
            .iter()
            .map(|p| [f64::from(p[0]), f64::from(p[1])])
            .collect();
        frame_of(&points)
    }

    /// `value` printed with as many decimals as `step` needs.
    fn trim_number(value: f64, step: f64) -> String {
        let decimals = if step >= 1.0 {
            0
        } else {
            (-step.log10()).ceil().max(0.0) as usize
        };
        format!("{value:.decimals$}")
    }

    #[cfg(test)]
    pub(super) mod testing {
        use rerun::log::{Chunk, LogMsg};
        use rerun::{RecordingStream, RecordingStreamBuilder};

        /// A recording into memory, for tests.
        pub(crate) fn memory() -> (RecordingStream, rerun::sink::MemorySinkStorage) {
            RecordingStreamBuilder::new("telemetry_test")
                .enabled(true)
                .memory()
                .expect("a memory recording always opens")
        }

        /// `(entity path, rows, static)` of every data chunk of the recording.
        pub(crate) fn chunks(msgs: &[LogMsg]) -> Vec<(String, usize, bool)> {
            msgs.iter()
                .filter_map(|msg| match msg {
                    LogMsg::ArrowMsg(store, arrow) if store.is_recording() => {
                        Chunk::from_arrow_msg(arrow).ok()
                    }
                    _ => None,
                })
                .map(|chunk| {
                    (
                        chunk.entity_path().to_string(),
                        chunk.num_rows(),
                        chunk.is_static(),
                    )
                })
                .collect()
        }
    }
}

// ---------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(trial: u32, time: f64, s: f64) -> Tick {
        Tick {
            trial,
            time,
            s,
            sdot: 2.0 * s,
            tau: [1.0; MAX_JOINTS],
            n_tau: 2,
            path_deviation: 0.0,
        }
    }

    #[test]
    fn sink_parses_each_form() {
        assert_eq!("off".parse::<Sink>(), Ok(Sink::Off));
        assert_eq!("auto".parse::<Sink>(), Ok(Sink::Spawn));
        assert_eq!(
            "save=/tmp/a.rrd".parse::<Sink>(),
            Ok(Sink::Save(PathBuf::from("/tmp/a.rrd")))
        );
        assert_eq!(
            "connect=rerun+http://10.0.0.2:9876/proxy".parse::<Sink>(),
            Ok(Sink::Connect("rerun+http://10.0.0.2:9876/proxy".to_owned()))
        );
        assert_eq!(
            "connect=localhost:9877".parse::<Sink>(),
            Ok(Sink::Connect(
                "rerun+http://localhost:9877/proxy".to_owned()
            ))
        );
        assert_eq!(
            "connect".parse::<Sink>(),
            Ok(Sink::Connect(DEFAULT_CONNECT_URL.to_owned()))
        );
    }

    #[test]
    fn sink_round_trips_through_display() {
        for sink in [
            Sink::Off,
            Sink::Spawn,
            Sink::Save(PathBuf::from("run.rrd")),
            Sink::Connect(DEFAULT_CONNECT_URL.to_owned()),
        ] {
            assert_eq!(sink.to_string().parse::<Sink>(), Ok(sink));
        }
    }

    #[test]
    fn sink_errors_name_the_bad_value() {
        let Err(err) = "spawn-it".parse::<Sink>() else {
            panic!("spawn-it parsed");
        };
        assert_eq!(
            err,
            SinkParseError::Unknown {
                value: "spawn-it".to_owned()
            }
        );
        assert!(err.to_string().contains("\"spawn-it\""));
        assert!(matches!(
            "save=".parse::<Sink>(),
            Err(SinkParseError::EmptyPath { value }) if value == "save="
        ));
        assert!(matches!(
            "connect= ".parse::<Sink>(),
            Err(SinkParseError::EmptyUrl { .. })
        ));
    }

    #[test]
    fn events_stay_small() {
        // The channel preallocates `capacity` of these.
        assert!(
            std::mem::size_of::<Event>() <= 320,
            "{}",
            std::mem::size_of::<Event>()
        );
        assert!(std::mem::size_of::<Tick>() <= 160);
    }

    #[test]
    fn telemetry_is_send() {
        fn assert_send<T: Send>() {}
        assert_send::<Telemetry>();
    }

    #[test]
    fn off_accepts_everything_and_drops_nothing() {
        let mut telemetry =
            Telemetry::start(&Sink::Off, &TelemetryOptions::default()).expect("off always starts");
        assert!(!telemetry.is_active());
        for i in 0..1000 {
            telemetry.push(tick(1, f64::from(i) * 1e-3, 0.0));
        }
        telemetry.push(Event::Mvc(vec![[0.0, 1.0]]));
        assert_eq!(telemetry.close(), 0);
    }

    #[test]
    fn full_channel_drops_ticks_and_counts_them() {
        let (mut telemetry, rx) = Telemetry::with_channel(4);
        for i in 0..10 {
            telemetry.push(tick(1, f64::from(i) * 1e-3, 0.0));
        }
        assert_eq!(telemetry.dropped(), 6);
        assert_eq!(rx.try_iter().count(), 4);
        drop(rx);
        telemetry.push(tick(1, 1.0, 0.0));
        assert_eq!(telemetry.close(), 7);
    }

    #[test]
    fn rare_events_wait_for_room_and_keep_their_order() {
        let (mut telemetry, rx) = Telemetry::with_channel(2);
        telemetry.push(tick(1, 0.000, 0.0));
        telemetry.push(tick(1, 0.001, 0.0));
        telemetry.push(Event::TrialEnd {
            trial: 1,
            time_s: 0.002,
            final_error: 0.0,
            contact_s: None,
        });
        // Held back: the tick behind it is dropped rather than overtaking it.
        telemetry.push(tick(2, 0.0, 0.0));
        assert_eq!(telemetry.dropped(), 1);
        assert_eq!(rx.try_iter().count(), 2);
        telemetry.push(tick(2, 0.001, 0.0));
        let got: Vec<Event> = rx.try_iter().collect();
        assert!(matches!(got[0], Event::TrialEnd { trial: 1, .. }));
        assert!(matches!(got[1], Event::Tick(Tick { trial: 2, .. })));
        assert_eq!(telemetry.dropped(), 1);
    }

    #[cfg(feature = "viewer")]
    mod with_rerun {
        use super::super::viewer::{Logger, nice_step, testing};
        use super::*;

        #[test]
        fn nice_steps() {
            assert!((nice_step(1.0, 5.0) - 0.2).abs() < 1e-12);
            assert!((nice_step(14.0, 6.0) - 2.0).abs() < 1e-12);
            assert!((nice_step(140.0, 6.0) - 20.0).abs() < 1e-12);
            assert!((nice_step(0.0, 5.0) - 1.0).abs() < 1e-12);
        }

        fn count(chunks: &[(String, usize, bool)], entity: &str) -> (usize, usize) {
            chunks
                .iter()
                .filter(|(path, _, _)| path == entity)
                .fold((0, 0), |(n, rows), (_, r, _)| (n + 1, rows + r))
        }

        #[test]
        fn logs_the_documented_entities_once_per_trial() {
            let (rec, storage) = testing::memory();
            let mut logger = Logger::new(rec);
            logger.handle(Event::TorqueLimits {
                names: vec!["a".to_owned(), "b".to_owned()],
                min: vec![-5.0, -2.0],
                max: vec![5.0, 2.0],
            });
            logger.handle(Event::Mvc(vec![
                [0.0, 3.0],
                [0.5, f64::INFINITY],
                [1.0, 3.0],
            ]));
            logger.handle(Event::Optimal(vec![[0.0, 0.0], [1.0, 0.0]]));
            for trial in 1..=2 {
                for i in 0..600 {
                    // The plant clock restarts at every trial.
                    logger.handle(Event::Tick(tick(
                        trial,
                        f64::from(i) * 1e-3,
                        f64::from(i) / 600.0,
                    )));
                    if i % 256 == 255 {
                        logger.flush_batch();
                    }
                }
                logger.handle(Event::Switches {
                    trial,
                    points: vec![[0.3, 1.0], [0.7, 1.0]],
                });
                logger.handle(Event::TrialEnd {
                    trial,
                    time_s: 0.6,
                    final_error: 0.01,
                    contact_s: (trial == 2).then_some(0.5),
                });
            }
            logger.handle(Event::Robot {
                segments: vec![[[0.0, 0.0], [0.5, 0.5]]],
                payload: [[0.4, 0.5], [0.6, 0.5]],
            });
            logger.finish();
            let chunks = testing::chunks(&storage.take());
            assert_eq!(count(&chunks, "/torque/a").1, 1200 + 1, "ticks + style row");
            assert_eq!(count(&chunks, "/torque/b").1, 1200 + 1);
            assert_eq!(count(&chunks, "/plant/path_deviation").1, 1200 + 1);
            assert!(count(&chunks, "/torque/a/max").1 >= 2);
            assert!(count(&chunks, "/torque/b/min").1 >= 2);
            // One strip per trial, not one per tick.
            assert_eq!(count(&chunks, "/phase/trial/1"), (1, 1));
            assert_eq!(count(&chunks, "/phase/trial/2"), (1, 1));
            for entity in [
                "/phase",
                "/phase/mvc",
                "/phase/optimal",
                "/phase/axes",
                "/phase/axes/labels",
                "/phase/switches",
                "/phase/current",
                "/phase/contacts",
                "/phase/legend",
                "/learning/trial_time",
                "/learning/final_error",
                "/robot",
                "/robot/arms",
                "/robot/payload",
            ] {
                assert!(count(&chunks, entity).1 > 0, "{entity} missing");
            }
        }

        #[test]
        fn connect_fails_when_nothing_listens() {
            // Port 1 on the loopback: nothing of ours listens there.
            let url = "rerun+http://127.0.0.1:1/proxy";
            let result =
                Telemetry::start(&Sink::Connect(url.to_owned()), &TelemetryOptions::default());
            assert!(
                matches!(&result, Err(TelemetryError::Connect { url: u, .. }) if u == url),
                "{result:?}"
            );
        }

        #[test]
        fn save_writes_a_file_on_close() {
            let path =
                std::env::temp_dir().join(format!("telemetry_test_{}.rrd", std::process::id()));
            let mut telemetry =
                Telemetry::start(&Sink::Save(path.clone()), &TelemetryOptions::default())
                    .expect("save starts");
            assert_eq!(telemetry.rrd_path(), Some(path.as_path()));
            for i in 0..100 {
                telemetry.push(tick(1, f64::from(i) * 1e-3, f64::from(i) / 100.0));
            }
            telemetry.push(Event::TrialEnd {
                trial: 1,
                time_s: 0.1,
                final_error: 0.0,
                contact_s: None,
            });
            assert_eq!(telemetry.close(), 0);
            let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            std::fs::remove_file(&path).ok();
            assert!(size > 1000, "rrd is {size} bytes");
        }
    }
}
