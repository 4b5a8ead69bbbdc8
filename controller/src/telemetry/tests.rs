//! Unit tests of the module telemetry.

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
        let result = Telemetry::start(&Sink::Connect(url.to_owned()), &TelemetryOptions::default());
        assert!(
            matches!(&result, Err(TelemetryError::Connect { url: u, .. }) if u == url),
            "{result:?}"
        );
    }

    #[test]
    fn save_writes_a_file_on_close() {
        let path = std::env::temp_dir().join(format!("telemetry_test_{}.rrd", std::process::id()));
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
