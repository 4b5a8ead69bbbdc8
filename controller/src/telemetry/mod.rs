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
//! CPU. Paper line, realtime, recording on, 5 alternations in a quiet stretch: late commands
//! 0-5 a run against 4-9, tick to command p99 41-64 against 41-108 us (`BENCHMARKS.md`,
//! stop 24).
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
mod tests {
    use super::*;
    use std::path::PathBuf;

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
        use super::*;
        use crate::telemetry::viewer::{Logger, testing};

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
                points3: Vec::new(),
                tool_axes: [[0.0; 3]; 3],
            });
            // A 3D arm: its skeleton and tool frame, at most one pose per POSE_PERIOD.
            let mut points = [[0.0_f32; 3]; super::MAX_POSE_POINTS3];
            points[1] = [0.0, 0.0, 0.4];
            points[2] = [0.3, 0.0, 0.6];
            for k in 0..3 {
                logger.handle(Event::Pose3d(super::Pose3d {
                    trial: 3,
                    time: 0.001 * f64::from(k),
                    points,
                    n_points: 3,
                    tool_axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                }));
            }
            logger.handle(Event::ToolPath3d(vec![[0.3, 0.0, 0.6], [0.4, 0.1, 0.6]]));
            logger.finish();
            let chunks = testing::chunks(&storage.take());
            assert_eq!(count(&chunks, "/robot3d/path").1, 1, "the tool path, once");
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
            // Three poses within one POSE_PERIOD: one drawn.
            for entity in ["/robot3d/links", "/robot3d/joints", "/robot3d/tool"] {
                assert_eq!(count(&chunks, entity).1, 1, "{entity}");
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
