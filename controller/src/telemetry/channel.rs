//! [`Telemetry`]: the bounded channel from the control thread to the logging thread, and the
//! thread's life (start, flush on close, the `.rrd` footer).

use super::event::Event;
use super::options::{TelemetryError, TelemetryOptions};
use super::sink::Sink;
use common::errln;
use std::collections::VecDeque;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::Duration;

/// Rare events held back while the channel is full, beyond which they are dropped too.
const MAX_PENDING: usize = 256;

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
        errln!(
            "telemetry: built without the `viewer` feature; sink {sink} ignored, telemetry is off"
        );
        Ok(Self::off())
    }

    #[cfg(feature = "viewer")]
    fn start_impl(sink: &Sink, options: &TelemetryOptions) -> Result<Self, TelemetryError> {
        let (tx, rx) = std::sync::mpsc::sync_channel(options.capacity.max(1));
        let (done_tx, done) = std::sync::mpsc::channel::<()>();
        let (opened_tx, opened) = std::sync::mpsc::channel();
        let (sink, opts) = (sink.clone(), options.clone());
        let handle = std::thread::Builder::new()
            .name("telemetry".to_owned())
            .spawn(move || {
                let _done = done_tx;
                // Before rerun starts anything: its threads (and a spawned viewer) inherit
                // this thread's nice value and CPUs.
                lower_priority();
                let _ = common::runtime::avoid_cpus(&opts.avoid_cpus);
                match super::viewer::open(&sink, &opts) {
                    Ok((rec, rrd_path)) => {
                        let _ = opened_tx.send(Ok(rrd_path));
                        super::viewer::Logger::new(rec).run(rx);
                    }
                    Err(e) => {
                        let _ = opened_tx.send(Err(e));
                    }
                }
            })
            .map_err(|err| TelemetryError::Thread {
                reason: err.to_string(),
            })?;
        let rrd_path = opened.recv().map_err(|_| TelemetryError::Thread {
            reason: "the logging thread ended before opening the sink".to_owned(),
        })??;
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
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => errln!(
                    "telemetry: the logging thread did not finish within {} s (is the viewer \
                     still reachable?); leaving it behind, the recording may be incomplete",
                    self.close_timeout.as_secs_f64()
                ),
                Ok(()) | Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    if worker.handle.join().is_err() {
                        errln!(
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
    pub(super) fn with_channel(capacity: usize) -> (Self, std::sync::mpsc::Receiver<Event>) {
        let (tx, rx) = std::sync::mpsc::sync_channel(capacity);
        let mut telemetry = Self::off();
        telemetry.tx = Some(tx);
        (telemetry, rx)
    }
}

/// The nice value of the logging thread, and so of rerun's threads and of a viewer it
/// spawns: the lowest priority, so that a control thread that wakes takes its CPU at once
/// (at equal priority it may wait out the other's time slice, milliseconds: on two cores
/// with a recording on, the realtime loop missed deadlines by that much).
#[cfg(feature = "viewer")]
const TELEMETRY_NICE: libc::c_int = 19;

/// Lowers the calling thread's priority to [`TELEMETRY_NICE`] (Linux: the nice value is per
/// thread, and threads and processes started from it inherit it). A refusal changes nothing
/// but the priority, so it is ignored.
#[cfg(feature = "viewer")]
fn lower_priority() {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: gettid and setpriority on the calling thread only, plain integers.
        unsafe {
            let tid = libc::gettid();
            let _ = libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, TELEMETRY_NICE);
        }
    }
}
