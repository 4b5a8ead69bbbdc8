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
//! The logging thread opens the sink itself, at nice 19 (Linux), so that rerun's threads
//! and a viewer it spawns run at the lowest priority too: a control thread that wakes takes
//! the CPU from them at once, instead of waiting out a time slice (milliseconds) at equal
//! priority; under load the recording lags (and drops per-tick events, counted) rather than
//! the robot's loop. It also takes the control threads' CPUs out of its affinity mask
//! (`TelemetryOptions::avoid_cpus`, where another CPU is left), which rerun's threads and a
//! viewer inherit: with `loop.cpus = "auto"` the recording stays off the control loop's
//! CPU, which keeps the recording's cost off the loop's late commands and tick-to-command
//! tail (`BENCHMARKS.md`).
//!
//! This module is self-contained on purpose: plain `f64` slices and arrays, no type from
//! `common` (only its `MAX_JOINTS`, the actuator count a message carries, and
//! `runtime::avoid_cpus` for the logging thread's CPUs), so that the controller wires it in
//! wherever it likes.
//!
//! Files, bottom up: [`sink`] (where telemetry goes), [`event`] (what the control thread
//! pushes), [`options`] (how to start, and the errors), [`channel`] ([`Telemetry`]: the
//! bounded channel and its logging thread), and, with the `viewer` feature, `viewer/` (rerun:
//! `style` constants, `phase` geometry, `blueprint`, `open` the sink, the `logger` thread).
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
//! | `robot3d/path` | `LineStrips3D` (static) | [`Event::ToolPath3d`]: the specified path as the tool traces it (a 3D arm, joint- or task-space path) |
//! | `robot3d/links`, `robot3d/joints`, `robot3d/tool` | `LineStrips3D`, `Points3D`, `Arrows3D` | [`Event::Robot`], [`Pose3d`]: the same, for a 3D arm (URDF): skeleton through the joint frames' origins, tool frame axes (10 cm; x red, y green, z blue) |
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

pub mod channel;
pub mod event;
pub mod options;
pub mod sink;
#[cfg(feature = "viewer")]
mod viewer;

pub use channel::Telemetry;
pub use common::messages::MAX_JOINTS;
pub use event::{Event, MAX_POSE_POINTS3, MAX_POSE_SEGMENTS, Pose, Pose3d, Tick};
pub use options::{DEFAULT_CAPACITY, TelemetryError, TelemetryOptions};
pub use sink::{DEFAULT_CONNECT_URL, Sink, SinkParseError};

// ---------------------------------------------------------------------------------------

#[cfg(test)]
mod tests;
